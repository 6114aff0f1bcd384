// A disturbance enters its channel as a single `+ d` term.
drcbf::system! {
    pub struct Scaled {
        states { px, py, pz, pw }
        inputs { u }
        disturbances { wx -> px, wy -> py, wz -> pz, ww -> pw }
        dynamics {
            dot(px) = u + 2.0 * wx;
            dot(py) = u + wy * px;
            dot(pz) = u + wz.sin();
            dot(pw) = u - ww;
        }
    }
}

fn main() {}
