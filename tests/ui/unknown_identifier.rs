// A name that is not a parameter, state, input or disturbance.
drcbf::system! {
    pub struct Uav {
        params { va: f64 = 15.0 }
        states { px, psi }
        inputs { u_psi }
        dynamics {
            dot(px) = vb * psi.cos();
            dot(psi) = u_psi + gain;
        }
    }
}

fn main() {}
