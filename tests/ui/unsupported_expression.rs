// Operators and expression forms outside the language.
drcbf::system! {
    pub struct Exprs {
        params { k: f64 = 1.0 }
        states { x, v }
        inputs { u }
        dynamics {
            dot(x) = v % 2.0;
            dot(v) = if x > 0.0 { u } else { -u } + self.k + x.sin(1.0) + 2u8;
        }
    }
}

fn main() {}
