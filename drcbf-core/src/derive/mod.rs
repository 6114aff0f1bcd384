//! Derive: the high-order derivative split (7), the input and disturbance relative
//! degrees and the bounds `Gamma_i` of (19), from one forward pass of a small
//! Taylor-series autodiff.
//!
//! - [`taylor`]: truncated Taylor series in time whose coefficients are polynomials in the
//!   estimation errors and the inputs (see (7));
//! - `plan` (private): the expansion of a declaration traced once into straight-line code and
//!   replayed at every state (the generic expansion stays the reference it is checked
//!   against);
//! - [`structure`]: each barrier's relative degree (from the dependency graph, raised
//!   where the input terms cancel in the expansion), the disturbance derivatives it needs
//!   and the degrees of its `beta_i`;
//! - [`extension`]: the integrator counts of a dynamic extension
//!   ([`crate::model::Extended`]) that make the chosen inputs act in each barrier;
//! - [`split`]: the split `alpha_i`, `beta_i`, `beta_u`, `Gamma_i` of (7) and (19) at a
//!   state, from one expansion shared by all barriers;
//! - [`error`]: construction-time ([`ModelError`], [`StructureError`]) and
//!   evaluation-time ([`EvaluationError`]) errors under the umbrella [`DeriveError`].

mod derivation;
mod elementary;
pub mod enclose;
mod engine;
pub mod error;
pub mod extension;
mod plan;
pub mod split;
pub mod structure;
pub mod taylor;

pub use derivation::Derivation;
pub use enclose::SplitEnclosure;
pub use error::{DeriveError, EvaluationError, ModelError, StructureError};
pub use extension::{
    BarrierExtension, DEFAULT_ADDED_POLE, DEFAULT_KAPPA, Extension, ExtensionError, ExtensionReport,
};
pub use split::Split;
pub use structure::{AUTHORITY_THRESHOLD, BarrierStructure};
