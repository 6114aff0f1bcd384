// Only the elementary functions of `Scalar` are available, in method syntax.
drcbf::system! {
    pub struct Funcs {
        states { x, v }
        inputs { u }
        dynamics {
            dot(x) = v.floor();
            dot(v) = sin(x) + atan2(x, v) + u;
        }
    }
}

fn main() {}
