// A disturbance may appear only in the equation of the state it is declared on.
drcbf::system! {
    pub struct Channel {
        states { px, py }
        inputs { u }
        disturbances { wx -> px }
        dynamics {
            dot(px) = py + wx;
            dot(py) = u + wx;
        }
    }
}

fn main() {}
