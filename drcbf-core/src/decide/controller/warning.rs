//! What the controller says about its barriers without refusing to run:
//! [`Controller::warnings`](super::Controller::warnings).
//!
//! - At build: every input a barrier's row ignores. The row (20) of a barrier of relative
//!   degree `r` holds `beta_u u` of (7), the inputs whose own relative degree `rho_j`
//!   ([`crate::derive::BarrierStructure::input_orders`]) is `r`; an input with
//!   `rho_j > r` acts on the barrier only through higher derivatives, which the row never
//!   sees ([`Warning::InputAboveRow`]), and an input that does not reach the barrier at
//!   all cannot help it ([`Warning::InputUnreached`]).
//! - At each start: every barrier whose input gain nearly vanishes at the start state
//!   ([`Warning::WeakGainAtStart`]). The measure is the barrier's
//!   [`crate::derive::Split::input_authority`] at `x0`,
//!
//!   ```text
//!   max_j |beta_u,j(x0)| / max(s_r(x0), s_g)
//!   ```
//!
//!   with `s_r(x0)` the largest coefficient of `b^(r)` at `x0` as a polynomial in the
//!   estimation errors and the input (the row's own scale) and `s_g` the largest gain at
//!   the generic points of construction; it is compared with the builder's
//!   [`start_authority`](super::ControllerBuilder::start_authority) threshold
//!   ([`DEFAULT_START_AUTHORITY`]).
//!
//!   And every input of a row whose own share of that authority,
//!   `authority |beta_u,j(x0)| / max_i |beta_u,i(x0)|`, is below the threshold while the
//!   row's is not ([`Warning::InputGainLostAtStart`]): the other inputs carry the row
//!   there (an extended unicycle started at zero speed has no turn authority).
//!
//! A weak gain at the start is a warning, not an error: the start already fails when the
//! QP cannot be solved at `x0` ([`super::ControlError::InfeasibleAtStart`]), and a gain
//! that vanishes at the start state while the row holds is not wrong in itself (a
//! pendulum released from rest, a vehicle started level, far from the barrier, leave the
//! singular state at once). What it announces is a row that constrains the input little
//! or not at all near `x0`, where a run can meet states at which no input satisfies it
//! (the fallback then runs). Whether that happens depends on where the run goes, which
//! the start cannot know; the warning names the barrier so that the caller can decide.

use core::fmt;

/// The default threshold of the start check: a barrier whose
/// [`crate::derive::Split::input_authority`] at the start state is below it gets a
/// [`Warning::WeakGainAtStart`]. At `1e-3` the inputs move `b^(r)` a thousand times less,
/// per unit of input, than the largest of the row's terms (or of the gain at generic
/// states) does.
pub const DEFAULT_START_AUTHORITY: f64 = 1e-3;

/// A fact about a barrier that does not stop the controller (see the
/// [module docs](self)).
#[derive(Clone, Debug, PartialEq)]
pub enum Warning {
    /// An input first appears in `b^(order)`, above the barrier's relative degree: the
    /// row of order `relative_degree` ignores it. A dynamic extension (the input made a
    /// state, its rate the new input) raises the other inputs' orders to `order` so that
    /// all act in one row.
    InputAboveRow {
        /// The barrier.
        barrier: &'static str,
        /// The input.
        input: &'static str,
        /// The input's own relative degree `rho_j`.
        order: usize,
        /// The barrier's relative degree `r` (the row's order).
        relative_degree: usize,
    },
    /// An input does not reach the barrier up to order `max`
    /// ([`crate::derive::taylor::MAX_ORDER`]): by the dependency graph, or its terms
    /// cancel at every order.
    InputUnreached {
        /// The barrier.
        barrier: &'static str,
        /// The input.
        input: &'static str,
        /// The highest order examined.
        max: usize,
    },
    /// At the start state the barrier's input gain (nearly) vanishes: its
    /// [`crate::derive::Split::input_authority`] is below the threshold.
    WeakGainAtStart {
        /// The barrier.
        barrier: &'static str,
        /// The start time.
        t: f64,
        /// The input authority at the start state.
        authority: f64,
        /// The threshold it falls below.
        threshold: f64,
        /// The barrier's relative degree `r` (the order of the row).
        relative_degree: usize,
    },
    /// At the start state one input of the row has (nearly) no gain although the row has:
    /// its share `authority |beta_u,j| / max_i |beta_u,i|` of the barrier's
    /// [`crate::derive::Split::input_authority`] is below the threshold. An input that
    /// acts only through a state, such as a turn rate whose gain is proportional to a
    /// speed that a dynamic extension made a state, has no authority while that state is
    /// 0: the extension does not cure it.
    InputGainLostAtStart {
        /// The barrier.
        barrier: &'static str,
        /// The input.
        input: &'static str,
        /// The start time.
        t: f64,
        /// The input's share of the authority at the start state.
        authority: f64,
        /// The threshold it falls below.
        threshold: f64,
    },
}

impl Warning {
    /// The barrier the warning is about.
    pub fn barrier(&self) -> &'static str {
        match self {
            Warning::InputAboveRow { barrier, .. }
            | Warning::InputUnreached { barrier, .. }
            | Warning::WeakGainAtStart { barrier, .. }
            | Warning::InputGainLostAtStart { barrier, .. } => barrier,
        }
    }

    /// The input the warning is about, if it is about one.
    pub fn input(&self) -> Option<&'static str> {
        match self {
            Warning::InputAboveRow { input, .. }
            | Warning::InputUnreached { input, .. }
            | Warning::InputGainLostAtStart { input, .. } => Some(input),
            Warning::WeakGainAtStart { .. } => None,
        }
    }

    /// Whether the warning comes from the start (else from the build).
    pub fn at_start(&self) -> bool {
        matches!(
            self,
            Warning::WeakGainAtStart { .. } | Warning::InputGainLostAtStart { .. }
        )
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Warning::InputAboveRow {
                barrier,
                input,
                order,
                relative_degree,
            } => write!(
                f,
                "barrier `{barrier}` ignores input `{input}`: it appears at order {order}, \
                 the row is of order {relative_degree} (dynamic extension makes it act)"
            ),
            Warning::InputUnreached {
                barrier,
                input,
                max,
            } => write!(
                f,
                "barrier `{barrier}` ignores input `{input}`: it does not reach the barrier \
                 up to order {max}"
            ),
            Warning::WeakGainAtStart {
                barrier,
                t,
                authority,
                threshold,
                relative_degree,
            } => write!(
                f,
                "barrier `{barrier}`: the input gain of its row (order {relative_degree}) \
                 vanishes at the start (t = {t}): authority {authority:e} < {threshold:e}; \
                 the row barely constrains the input there"
            ),
            Warning::InputGainLostAtStart {
                barrier,
                input,
                t,
                authority,
                threshold,
            } => write!(
                f,
                "barrier `{barrier}`: input `{input}` has no gain in the row at the start \
                 (t = {t}): its authority {authority:e} < {threshold:e}, the other inputs \
                 carry the row"
            ),
        }
    }
}

/// The build warnings of a derivation: every input each barrier's row ignores, in
/// barrier then input order.
pub(super) fn of_structures(
    structures: &[crate::derive::BarrierStructure],
    inputs: &[&'static str],
) -> Vec<Warning> {
    use crate::derive::taylor::MAX_ORDER;
    structures
        .iter()
        .flat_map(|st| {
            st.ignored_inputs().map(move |(j, rho)| match rho {
                Some(order) => Warning::InputAboveRow {
                    barrier: st.name,
                    input: inputs[j],
                    order,
                    relative_degree: st.relative_degree,
                },
                None => Warning::InputUnreached {
                    barrier: st.name,
                    input: inputs[j],
                    max: MAX_ORDER,
                },
            })
        })
        .collect()
}
