// No input can ever influence `temperature`: z' = -z reads only z, and z is not driven.
drcbf::system! {
    pub struct Unreachable {
        states { x, v, z }
        inputs { u }
        dynamics { dot(x) = v; dot(v) = u; dot(z) = -z; }
        barriers { position = 1.0 - x; temperature = 2.0 - z; constant = 1.0; }
    }
}

fn main() {}
