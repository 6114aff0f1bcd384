//! The cart several tests share: a double integrator pushed by a disturbance on its
//! position, with a wall at `p = 1` (relative degree 2, the disturbance enters at order 1).

drcbf::system! {
    /// A cart pushed by a bounded force on its position, a wall at `p = 1`.
    pub struct Cart {
        states { p, v }
        inputs { a }
        disturbances { w -> p }
        dynamics {
            dot(p) = v + w;
            dot(v) = a;
        }
        barriers { wall = 1.0 - p; }
    }
}
