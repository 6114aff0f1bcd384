//! # drcbf
//!
//! Safety-critical control of nonlinear systems under unmatched disturbances with
//! disturbance-rejection control barrier functions (DRCBF).
//!
//! Declare a system once with [`system!`]; the library derives, for any relative degree,
//! the split `b^(i) = alpha_i + beta_i (+ beta_u u)` of every barrier, the bounds
//! `Gamma_i` on the effect of disturbance-estimation error, runs one high-order
//! disturbance observer per disturbed channel with certified error bounds, and solves the
//! DRCBF quadratic program (21) with an ISS-CLF:
//!
//! ```text
//! declare (system!)  ->  derive (derivatives)  ->  estimate (observer, bound)
//!                    ->  decide (barrier, clf, qp, controller)  ->  simulate (sim)
//! ```
//!
//! ```
//! use drcbf::derive::Derivation;
//! use drcbf::estimate::Estimates;
//!
//! drcbf::system! {
//!     /// A unicycle with wind on both position channels and a round obstacle.
//!     pub struct Unicycle {
//!         params { v: f64 = 1.0, xo: f64 = 2.0, yo: f64 = 0.0, r: f64 = 0.5 }
//!         states { px, py, th }
//!         inputs { omega }
//!         disturbances { wx -> px, wy -> py }
//!         dynamics {
//!             dot(px) = v * th.cos() + wx;
//!             dot(py) = v * th.sin() + wy;
//!             dot(th) = omega;
//!         }
//!         barriers { obstacle = (px - xo).powi(2) + (py - yo).powi(2) - r * r; }
//!     }
//! }
//!
//! let sys = Unicycle::default();
//! let mut derivation = Derivation::new(&sys)?;
//! let structure = derivation.structure(0);
//! assert_eq!(structure.relative_degree, 2);
//! assert_eq!(structure.disturbance_relative_degree, Some(1));
//! // Estimates of wx, wx', wy, wy' and bounds on their errors.
//! let mut est = Estimates::new(2, 2);
//! est.set(0, 0, 0.2, 0.05).unwrap();
//! let split = derivation.evaluate(&sys, 0, &[0.0, 0.3, 0.1], &est)?;
//! assert!(split.gamma[1] > 0.0 && split.beta_u[0] != 0.0);
//! # Ok::<(), drcbf::derive::DeriveError>(())
//! ```
pub use drcbf_core::*;

pub mod guide;

/// Declares a control-affine system `x' = f(x) + g(x) u + d` (4) with its safety
/// functions `b_k(x) >= 0` (2) and an optional Lyapunov function; writes the parameter
/// struct and its `impl System`. The grammar and the checks are documented in the
/// `drcbf_grammar` crate (which also reads a declaration at run time:
/// [`model::DynamicSystem`]), the generated code in the `drcbf_macros` crate.
///
/// ```
/// use drcbf::{StaticModel, System};
///
/// drcbf::system! {
///     /// Fixed-wing UAV in the horizontal plane with a virtual path parameter.
///     pub struct Uav {
///         params {
///             /// Airspeed (m/s).
///             va: f64 = 15.0,
///             xb: f64 = 230.0,
///             yb: f64 = 40.0,
///         }
///         states { px, py, psi, theta, theta_dot }
///         inputs { u_psi, u_theta }
///         disturbances { wx -> px, wy -> py }
///         dynamics {
///             dot(px) = va * psi.cos() + wx;
///             dot(py) = va * psi.sin() + wy;
///             dot(psi) = u_psi;
///             dot(theta) = theta_dot;
///             dot(theta_dot) = u_theta;
///         }
///         barriers { x_low = xb + px; x_high = xb - px; y_low = yb + py; y_high = yb - py; }
///         lyapunov = px * px + py * py;
///     }
/// }
///
/// let uav = Uav::default();
/// assert_eq!(uav.va, 15.0);
/// let model = Uav::MODEL;
/// assert_eq!(model.states, ["px", "py", "psi", "theta", "theta_dot"]);
/// assert_eq!(model.disturbances[1].state, 1); // wy -> py
/// assert_eq!(model.drift_reads[0], [2]); // f_px = va cos(psi) reads psi
///
/// let x = [10.0, -5.0, 0.3, 0.0, 0.1];
/// let mut f = [0.0; 5];
/// uav.drift(&x, &mut f); // the disturbance is not part of f
/// assert_eq!(f, [15.0 * 0.3_f64.cos(), 15.0 * 0.3_f64.sin(), 0.0, 0.1, 0.0]);
/// let mut g = [0.0; 2]; // one value per entry of model.input_entries
/// uav.input_gain(&x, &mut g);
/// assert_eq!((model.input_entries[0].state, model.input_entries[0].input), (2, 0));
/// assert_eq!(g, [1.0, 1.0]);
/// let y_high = model.barrier_index("y_high").unwrap();
/// assert_eq!(uav.barrier(y_high, &x), 45.0);
/// assert_eq!(uav.lyapunov(&x), Some(125.0));
/// ```
pub use drcbf_macros::system;

/// The names most programs need: declare, derive, estimate, decide, simulate.
pub mod prelude {
    pub use drcbf_core::decide::clf::{Clf, IssClf};
    pub use drcbf_core::decide::controller::{
        BuildError, ControlError, Controller, ControllerBuilder, Fallback, OnAlarm, StepResult,
        StepStatus,
    };
    pub use drcbf_core::decide::extended::{ExtendedControlError, ExtendedController};
    pub use drcbf_core::derive::{Derivation, Extension, ExtensionError, Split};
    pub use drcbf_core::estimate::{
        BoundMethod, ChannelSpec, Enclosure, Estimates, ObserverDesign, ObserverUpdate, SourceKind,
    };
    pub use drcbf_core::model::{Barrier, Channel, Extended, ExtendedError, Input, State};
    pub use drcbf_core::simulate::{
        DisturbanceSignal, ExtendedPolicy, NoDisturbance, Policy, Record, SimError, SimSettings,
        Sinusoids, simulate,
    };
    pub use drcbf_core::{Model, Scalar, StaticModel, System};
    pub use drcbf_macros::system;
}
