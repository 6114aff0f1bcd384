// Mistakes of different kinds are reported in one compile.
drcbf::system! {
    pub struct Many {
        params { k: f32 = 1.0, q: f64 }
        states { x, y, z }
        inputs { u }
        disturbances { w -> x }
        dynamics {
            dot(x) = 2.0 * w + u * u;
            dot(y) = x.floor() + yy;
            dot(q2) = 0.0;
        }
        barriers { b = x + u; }
    }
}

fn main() {}
