// Two equations for the same state.
drcbf::system! {
    pub struct Twice {
        states { x, v }
        inputs { u }
        dynamics { dot(x) = v; dot(v) = u; dot(x) = -v; }
    }
}

fn main() {}
