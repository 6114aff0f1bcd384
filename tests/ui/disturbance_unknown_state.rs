// A disturbance declared on a state that does not exist.
drcbf::system! {
    pub struct Nowhere {
        states { px, py }
        inputs { u }
        disturbances { wz -> pz }
        dynamics { dot(px) = py; dot(py) = u; }
    }
}

fn main() {}
