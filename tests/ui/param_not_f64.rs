// Parameters are f64.
drcbf::system! {
    pub struct Types {
        params { k: f32 = 1.0, n: usize = 3, m: f64 = 2.0 }
        states { x }
        inputs { u }
        dynamics { dot(x) = k * m * u; }
    }
}

fn main() {}
