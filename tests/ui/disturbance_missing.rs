// A declared disturbance must appear in its channel.
drcbf::system! {
    pub struct Forgotten {
        states { px, py }
        inputs { u }
        disturbances { wx -> px, wy -> py }
        dynamics {
            dot(px) = py + wx;
            dot(py) = u;
        }
    }
}

fn main() {}
