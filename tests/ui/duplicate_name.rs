// Names are unique across parameters, states, inputs, disturbances and barriers.
drcbf::system! {
    pub struct Dup {
        params { k: f64 = 1.0 }
        states { x, k }
        inputs { u, x }
        disturbances { u -> x }
        dynamics { dot(x) = u; }
        barriers { x = 1.0 - x; }
    }
}

fn main() {}
