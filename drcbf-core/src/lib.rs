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
//! disturbances". The modules follow it:
//!
//! ```text
//! model        ->  derive            ->  estimate              ->  decide              ->  simulate
//! System,          taylor, split         observer, bound,          cascade, clf, qp,       signals, RK4,
//! Scalar, names    (7), (19)             estimates (9)-(13)        controller (15)-(21)    records
//! ```
//!
//! Every function of a declaration is generic over [`Scalar`], so one declaration
//! evaluates on `f64` and on the truncated Taylor series of [`derive::taylor`], which
//! yield the derivative split `b^(i) = alpha_i + beta_i (+ beta_u u)` and the bounds
//! `Gamma_i` in one forward pass.
#![deny(missing_docs)]

pub mod decide;
pub mod derive;
pub mod estimate;
pub mod model;
pub mod simulate;

pub use model::{BarrierDecl, Disturbance, InputEntry, Model, Scalar, StaticModel, System};
