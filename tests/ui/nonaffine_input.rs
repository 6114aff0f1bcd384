// Inputs must enter affinely: x' = f(x) + g(x) u.
drcbf::system! {
    pub struct NonAffine {
        states { a, b, c, d, e }
        inputs { u, v }
        dynamics {
            dot(a) = u * u;
            dot(b) = u.sin();
            dot(c) = a / (1.0 + u);
            dot(d) = u.powi(2) + v;
            dot(e) = (a + u) * (b - v);
        }
    }
}

fn main() {}
