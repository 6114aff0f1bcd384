// At most one disturbance per state.
drcbf::system! {
    pub struct Shared {
        states { px, py }
        inputs { u }
        disturbances { wx -> px, gust -> px }
        dynamics { dot(px) = py + wx + gust; dot(py) = u; }
    }
}

fn main() {}
