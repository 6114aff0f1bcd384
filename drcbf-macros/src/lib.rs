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
//! # Grammar
//!
//! ```text
//! system!   { outer-attr* vis struct Name { section* } }
//! params       { (doc* name: f64 = const),* }        optional; one pub f64 field each
//! states       { name,* }                            required, at least one
//! inputs       { name,* }                            required, at least one
//! disturbances { (name -> state),* }                 optional; d enters `state` additively
//! dynamics     { (dot(state) = expr);* }             required, one equation per state
//! barriers     { (name = expr);* }                   optional; b(x), safe where b >= 0
//! lyapunov     = expr;                               optional; V(x)
//!
//! expr  := literal | name | PI | E | (expr) | -expr | expr (+ - * /) expr
//!        | expr.powi(INT) | expr.powf(const) | expr.sqrt() | .exp() | .ln() | .sin()
//!        | .cos() | .tan() | .atan() | .sinh() | .cosh() | .tanh()
//!        | expr.atan2(expr) | expr.hypot(expr)
//! const := an expr of literals, PI, E and parameters (defaults: literals, PI, E only)
//! ```
//!
//! Sections may come in any order. Derivatives are written `dot(px)` because Rust's lexer
//! cannot take `px'`. Doc comments are allowed on every item; those on parameters become
//! field docs (followed by the default), the others are documentation of the source only.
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
//!
//! # Compile-time checks
//!
//! All of these are reported together, each with a span on the offending token: unknown
//! or duplicate names; missing, duplicate or unknown-state dynamics; an input that
//! enters non-affinely (`u * u`, `u.sin()`, `x / u`, `u.powi(2)`, `u1 * u2`) or enters no
//! equation; a disturbance that is not a single `+ d` term of its own channel, appears in
//! another channel, is missing from its channel or is declared on an unknown state (or on
//! a state that already has one); a barrier or Lyapunov function that reads an input or a
//! disturbance; a barrier no input can reach (its states, closed under the states read
//! by their `f` and `g`, contain no state driven by an input); unsupported functions,
//! operators or free-function syntax (`sin(x)`: write `x.sin()`); `powi` without an
//! integer literal; `powf` with a non-constant exponent; a parameter type other than
//! `f64`; a parameter without default.

mod check;
mod expand;
mod expr;
mod parse;

#[cfg(test)]
mod fuzz;

use proc_macro::TokenStream;

/// Declares a control-affine system with disturbances and safety functions.
///
/// See the [crate documentation](crate) for the syntax, the generated code and the
/// checks.
#[proc_macro]
pub fn system(input: TokenStream) -> TokenStream {
    let declaration = syn::parse_macro_input!(input as parse::Declaration);
    match check::analyze(declaration) {
        Ok(analysis) => expand::expand(&analysis).into(),
        Err(errors) => errors.to_compile_error().into(),
    }
}
