// An equation for a state that is not declared.
drcbf::system! {
    pub struct Unknown {
        states { px, py }
        inputs { u }
        dynamics { dot(px) = u; dot(py) = px; dot(pz) = py; }
    }
}

fn main() {}
