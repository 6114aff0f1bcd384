// Every state needs an equation.
drcbf::system! {
    pub struct Missing {
        states { x, v, theta }
        inputs { u }
        dynamics { dot(x) = v; dot(v) = u; }
    }
}

fn main() {}
