// Inside a declaration only doc comments are allowed as attributes.
drcbf::system! {
    pub struct Attrs {
        params {
            /// A documented gain.
            #[serde(default)]
            k: f64 = 1.0,
        }
        states { /// Position.
                 x }
        inputs { #[cfg(test)] u }
        dynamics { dot(x) = k * u; }
    }
}

fn main() {}
