// `powi` takes an integer literal.
drcbf::system! {
    pub struct Powi {
        params { n: f64 = 2.0 }
        states { x, v }
        inputs { u }
        dynamics {
            dot(x) = v.powi(2.0);
            dot(v) = x.powi(n) + u;
        }
    }
}

fn main() {}
