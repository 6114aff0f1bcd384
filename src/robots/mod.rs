//! Reference systems, declared once with [`crate::system!`] and shared by the examples,
//! the tests and the benchmarks.
//!
//! - [`uav`]: the fixed-wing UAV path-following problem of the paper's Section IV, with
//!   its wind, its path-following CLF (25)-(28) and the four compared controllers.

pub mod uav;
