//! # drcbf
//!
//! Safety-critical control of nonlinear systems under unmatched disturbances with
//! disturbance-rejection control barrier functions (DRCBF).
//!
//! This crate re-exports [`drcbf_core`] (the machinery) and the [`system!`] macro.
pub use drcbf_core::*;
pub use drcbf_macros::system;

/// The names most programs need.
pub mod prelude {
    pub use drcbf_core::{Model, Scalar, System};
    pub use drcbf_macros::system;
}
