//! Derive: the high-order derivative split (7), the input and disturbance relative
//! degrees and the bounds `Gamma_i` of (19), from one forward pass of a small
//! Taylor-series autodiff.
//!
//! - [`taylor`]: truncated Taylor series in time whose coefficients are polynomials in the
//!   estimation errors and the inputs (DESIGN §2.2);
//! - [`split`]: the structure of every barrier and the split `alpha_i`, `beta_i`,
//!   `beta_u`, `Gamma_i` at a state.

pub mod split;
pub mod taylor;

pub use split::{BarrierStructure, Derivation, DeriveError, Split};
