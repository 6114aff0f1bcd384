drcbf::system! {
    pub struct Plant {
        states { x, v }
        inputs { u }
        dynamics { dot(x) = v; dot(v) = u; }
        barriers { V = 1.0 - x; }
    }
}

fn main() {}
