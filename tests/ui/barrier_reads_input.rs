// Barriers and the Lyapunov function are functions of the state only.
drcbf::system! {
    pub struct Reads {
        states { px, py }
        inputs { u }
        disturbances { wx -> px }
        dynamics { dot(px) = py + wx; dot(py) = u; }
        barriers { b = 1.0 - px - u; }
        lyapunov = px * px + wx;
    }
}

fn main() {}
