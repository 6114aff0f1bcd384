// Every declared input must enter some equation.
drcbf::system! {
    pub struct Unused {
        states { x, v }
        inputs { u, spare }
        dynamics { dot(x) = v; dot(v) = u; }
    }
}

fn main() {}
