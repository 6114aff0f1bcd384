//! Decide: from the derivative split and the disturbance information to the input.
//!
//! - [`cascade`]: the eta cascade (15)-(18), the DRCBF row (20) and Theorem 2's start
//!   condition;
//! - [`clf`]: control Lyapunov function rows, the ISS-CLF of (21);
//! - [`qp`]: the quadratic program (21), its solvers and the Appendix's closed form
//!   (34)-(37);
//! - [`controller`]: the controller that runs the pipeline at every sample;
//! - [`extended`]: the controller of a dynamic extension, which owns the extended
//!   inputs' states.

pub mod cascade;
pub mod clf;
pub mod controller;
pub mod extended;
pub mod qp;
