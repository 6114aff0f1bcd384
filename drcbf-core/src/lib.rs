//! # drcbf-core
//!
//! The machinery behind `drcbf`: a declared control-affine system with additive,
//! unmatched disturbances
//!
//! ```text
//! x' = f(x) + g(x) u + d                                                   (4)
//! ```
//!
//! becomes a safety-critical controller through the pipeline of the paper
//! "Safety-critical disturbance rejection control of nonlinear systems with unmatched
//! disturbances":
//!
//! ```text
//! declare (system!)  ->  derive        ->  estimate            ->  decide       ->  simulate
//! System trait           taylor,           observer, bound         barrier, clf,     sim
//!                        derivatives       (9)-(13)                qp, controller
//!                        (7), (19)                                 (15)-(21)
//! ```
//!
//! Every function of a declaration is generic over [`Scalar`], so one declaration
//! evaluates on `f64` and on the truncated Taylor series of [`taylor`], which yield the
//! derivative split `b^(i) = alpha_i + beta_i (+ beta_u u)` and the bounds `Gamma_i` in
//! one forward pass.
#![deny(missing_docs)]

pub mod barrier;
pub mod bound;
pub mod clf;
pub mod controller;
pub mod derivatives;
pub mod observer;
pub mod qp;
pub mod scalar;
pub mod sim;
pub mod system;
pub mod taylor;

pub use scalar::Scalar;
pub use system::{BarrierDecl, Disturbance, InputEntry, Model, System};
