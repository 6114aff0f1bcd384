// The exponent of `powf` is a constant: parameters and literals only.
drcbf::system! {
    pub struct Powf {
        params { p: f64 = 1.5 }
        states { x, v }
        inputs { u }
        dynamics {
            dot(x) = v.powf(p / 2.0);
            dot(v) = x.powf(v) + u;
        }
        barriers { b = 1.0 - x.powf(p * x); }
    }
}

fn main() {}
