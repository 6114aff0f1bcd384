//! The declaration grammar of drcbf's `system!` macro, as an ordinary library.
//!
//! A declaration describes a control-affine system with additive disturbances (the
//! paper's (4)), its safety functions (2) and optionally a Lyapunov function:
//!
//! ```text
//! x' = f(x) + g(x) u + d,      b_k(x) >= 0,      V(x)
//! ```
//!
//! The same front end serves two callers: the `drcbf::system!` macro (crate
//! `drcbf-macros`), which parses the tokens it is given into a [`Declaration`], checks
//! it with [`analyze`] and generates code from the [`Analysis`]; and programs that read
//! a declaration at run time, through [`parse()`], which takes the text that goes inside
//! `system! { ... }` and reports every mistake as a [`Diagnostic`] with its line and
//! column. Both reject the same declarations with the same messages.
//!
//! ```
//! let analysis = drcbf_grammar::parse(
//!     "pub struct Cart {
//!          params { k: f64 = 2.0 }
//!          states { x, v }
//!          inputs { u }
//!          dynamics { dot(x) = v; dot(v) = -k * x + u; }
//!          barriers { wall = 1.0 - x; }
//!      }",
//! )?;
//! assert_eq!(analysis.states.len(), 2);
//! assert_eq!(analysis.drift_reads, [vec![1], vec![0]]);
//! assert_eq!(analysis.barriers[0].reads, [0]);
//!
//! let error = drcbf_grammar::parse("struct Cart { states { x } inputs { u } dynamics { dot(x) = u * u; } }")
//!     .unwrap_err();
//! assert_eq!(error.diagnostics()[0].line, 1);
//! assert!(error.to_string().contains("non-affinely"));
//! # Ok::<(), drcbf_grammar::ParseError>(())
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
//! The token-level grammar is that of [`Declaration`]'s parser; the expression language
//! is lowered to [`Node`] trees.
//!
//! # What the checker computes
//!
//! Each equation is split symbolically into `f_i(x) + sum_j g_ij(x) u_j` (+ its
//! disturbance, which is removed from `f`: the library adds `d`). The [`Analysis`] holds
//! the drift `f_i` of every state and the states it reads, the structurally non-zero
//! entries of `g` in row-major order with the states they read ([`Entry`]), the barriers
//! and the Lyapunov function with their reads ([`Function`]), and the parameters with
//! their constant defaults ([`ParamInfo`]).
//!
//! # Checks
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
//! `f64`; a parameter without default; two states, inputs, disturbances or barriers
//! whose names differ only in case (the macro gives each an upper-case constant).

#![deny(missing_docs)]

mod check;
mod expr;
mod parse;
mod text;

#[cfg(test)]
mod fuzz;

pub use check::{Analysis, Entry, Function, ParamInfo, analyze};
pub use expr::{Const, Func1, Func2, Kind, Loc, Node, Op, SUPPORTED, Var};
pub use parse::{
    BarrierDef, Declaration, DisturbanceDecl, Equation, Named, Param, SECTIONS, Section,
    SectionBody,
};
pub use text::{Diagnostic, MAX_NESTING, MAX_TEXT_LEN, ParseError, parse};
