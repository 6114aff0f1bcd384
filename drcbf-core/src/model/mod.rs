//! Declare: the traits a declaration implements and the scalar its functions run on.
//!
//! ```text
//! x' = f(x) + g(x) u + d,   b_k(x) >= 0,   V(x)                        (4), (2)
//! ```
//!
//! `drcbf::system!` writes an implementation of [`System`] and the typed [`names`] of
//! what it declares; every function of it is
//! generic over [`Scalar`], so one declaration evaluates on `f64` and on the Taylor series
//! of [`crate::derive::taylor`].

pub mod dynamic;
pub mod extended;
pub mod frozen;
pub mod interval;
pub mod names;
pub mod scalar;
pub mod system;

pub use dynamic::DynamicSystem;
pub use extended::{Extended, ExtendedError};
pub use frozen::Frozen;
pub use interval::{Interval, Slope};
pub use names::{Barrier, Channel, Input, Name, NameError, State};
pub use scalar::Scalar;
pub use system::{BarrierDecl, Disturbance, InputEntry, Model, ModelParts, StaticModel, System};
