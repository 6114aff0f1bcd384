//! The `system!` declaration macro of drcbf.
//!
//! One invocation declares a control-affine system with additive disturbances (the
//! paper's (4)), its safety functions (2) and optionally a Lyapunov function:
//!
//! ```text
//! x' = f(x) + g(x) u + d,      b_k(x) >= 0,      V(x)
//! ```
//!
//! Use it through the `drcbf` crate (`drcbf::system!`); the generated code refers to
//! `::drcbf::System`, `::drcbf::Scalar` and `::drcbf::Model`.
//!
//! ```ignore
//! drcbf::system! {
//!     /// Fixed-wing UAV in the horizontal plane with a virtual path parameter.
//!     pub struct Uav {
//!         params {
//!             /// Airspeed (m/s).
//!             va: f64 = 15.0,
//!             xb: f64 = 230.0,
//!             yb: f64 = 40.0,
//!         }
//!         states { px, py, psi, theta, theta_dot }
//!         inputs { u_psi, u_theta }
//!         disturbances { wx -> px, wy -> py }
//!         dynamics {
//!             dot(px) = va * psi.cos() + wx;
//!             dot(py) = va * psi.sin() + wy;
//!             dot(psi) = u_psi;
//!             dot(theta) = theta_dot;
//!             dot(theta_dot) = u_theta;
//!         }
//!         barriers { x_low = xb + px; x_high = xb - px; y_low = yb + py; y_high = yb - py; }
//!         lyapunov = px * px + py * py;
//!     }
//! }
//! ```
//!
//! # Grammar and checks
//!
//! The grammar, the expression language and the checks are those of the
//! [`drcbf_grammar`] crate, which parses and checks the declaration; this crate only
//! generates code from its [`Analysis`](drcbf_grammar::Analysis). Every mistake is a
//! compile error with a span on the offending token, all reported together; the same
//! declarations are rejected, with the same messages, by the run-time parser
//! `drcbf_grammar::parse`.
//!
//! # What is generated
//!
//! - `struct Name { pub va: f64, ... }` with `#[derive(Clone, Debug, PartialEq)]`, the
//!   attributes written on the declaration and `impl Default` from the declared defaults;
//!   without parameters a unit struct deriving `Default`;
//! - `impl ::drcbf::System for Name`: `const MODEL: ::drcbf::Model` (names, the states each
//!   drift `f_i` reads, the structurally non-zero entries of `g` in row-major order with
//!   the states they read, the barriers with their reads, the Lyapunov reads), and
//!   `drift`, `input_gain`, `barrier` (index out of range: NaN) and `lyapunov`, generic
//!   over `S: ::drcbf::Scalar`.
//!
//! Each equation is split symbolically into `f_i(x) + sum_j g_ij(x) u_j` (+ its
//! disturbance, which is removed from `f`: the library adds `d`). A sub-expression of
//! parameters and literals is evaluated once as `f64` and lifted with
//! `Scalar::constant`; states are read as `x[i]`.

mod expand;

use proc_macro::TokenStream;

/// Declares a control-affine system with disturbances and safety functions.
///
/// See the [crate documentation](crate) for the syntax, the generated code and the
/// checks.
#[proc_macro]
pub fn system(input: TokenStream) -> TokenStream {
    let declaration = syn::parse_macro_input!(input as drcbf_grammar::Declaration);
    match drcbf_grammar::analyze(declaration) {
        Ok(analysis) => expand::expand(&analysis).into(),
        Err(errors) => errors.to_compile_error().into(),
    }
}

/// What the expansion tests of [`expand`] take from the checker: [`analyze`] and the UAV
/// declaration.
#[cfg(test)]
mod check {
    pub(crate) use drcbf_grammar::analyze;

    pub(crate) mod tests {
        /// The UAV of Section IV with a Lyapunov function.
        pub(crate) const UAV: &str = "pub struct Uav {
            params { va: f64 = 15.0, xb: f64 = 230.0, yb: f64 = 40.0 }
            states { px, py, psi, theta, theta_dot }
            inputs { u_psi, u_theta }
            disturbances { wx -> px, wy -> py }
            dynamics {
                dot(px) = va * psi.cos() + wx;
                dot(py) = va * psi.sin() + wy;
                dot(psi) = u_psi;
                dot(theta) = theta_dot;
                dot(theta_dot) = u_theta;
            }
            barriers { x_low = xb + px; x_high = xb - px; y_low = yb + py; y_high = yb - py; }
            lyapunov = px * px + py * py;
        }";
    }
}
