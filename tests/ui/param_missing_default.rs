// Parameters need a constant default.
drcbf::system! {
    pub struct Defaults {
        params { k: f64, m: f64 = 2.0, c: f64 = m / 2.0 }
        states { x }
        inputs { u }
        dynamics { dot(x) = k * m * c * u; }
    }
}

fn main() {}
