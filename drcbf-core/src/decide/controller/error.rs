//! Typed errors of building and running a controller; each names what is at fault.

use core::fmt;

use crate::decide::cascade::BarrierError;
use crate::decide::clf::ClfError;
use crate::decide::qp::QpError;
use crate::derive::DeriveError;
use crate::estimate::EstimateError;

/// A setting of the controller builder.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Field {
    /// The sample time `T`.
    SampleTime,
    /// The CLF slack weight `m` of (21).
    SlackWeight,
    /// The default cascade pole.
    DefaultPole,
    /// The threshold of the start check on the input gain.
    StartAuthority,
    /// The input range of the authority report.
    InputRange,
    /// The input bounds of one input.
    InputBound {
        /// The input.
        input: &'static str,
    },
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Field::SampleTime => f.write_str("sample_time"),
            Field::SlackWeight => f.write_str("slack_weight"),
            Field::DefaultPole => f.write_str("default_pole"),
            Field::StartAuthority => f.write_str("start_authority"),
            Field::InputRange => f.write_str("input_range"),
            Field::InputBound { input } => write!(f, "input_bounds[{input}]"),
        }
    }
}

/// One row of the QP (21), by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Row {
    /// The DRCBF row (20) of a barrier.
    Barrier(&'static str),
    /// The CLF row.
    Clf,
    /// `u_j <= u_max_j`.
    InputMax(&'static str),
    /// `u_j >= u_min_j`.
    InputMin(&'static str),
}

impl fmt::Display for Row {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Row::Barrier(b) => write!(f, "barrier `{b}`"),
            Row::Clf => f.write_str("clf"),
            Row::InputMax(u) => write!(f, "u_max[{u}]"),
            Row::InputMin(u) => write!(f, "u_min[{u}]"),
        }
    }
}

/// The rows of an infeasibility certificate, by name.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Rows(pub Vec<Row>);

impl fmt::Display for Rows {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_empty() {
            return f.write_str("-");
        }
        for (i, r) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{r}")?;
        }
        Ok(())
    }
}

/// Why a controller could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// A setting must be finite and positive.
    #[error("controller setting `{field}` = {value} must be finite and > 0")]
    NotPositive {
        /// The setting.
        field: Field,
        /// Its value.
        value: f64,
    },
    /// A setting must be a fraction: finite and in `[0, 1]`.
    #[error("controller setting `{field}` = {value} must be in [0, 1]")]
    NotAFraction {
        /// The setting.
        field: Field,
        /// Its value.
        value: f64,
    },
    /// The cascade poles given for a barrier do not match its relative degree.
    #[error(
        "barrier `{barrier}` has relative degree {relative_degree}: it needs {relative_degree} cascade poles, {given} given"
    )]
    PoleCount {
        /// The barrier.
        barrier: &'static str,
        /// Its relative degree.
        relative_degree: usize,
        /// Poles given.
        given: usize,
    },
    /// Input bounds that no finite input satisfies: a NaN bound, `lower > upper`, `lower
    /// = +inf` or `upper = -inf` (so also `[+inf, +inf]` and `[-inf, -inf]`). `[-inf,
    /// +inf]` (no bound) and `lower == upper` finite (a fixed input) are intervals.
    #[error("input_bounds[{input}]: [{lower}, {upper}] is not an interval of inputs: {reason}")]
    InputInterval {
        /// The input.
        input: &'static str,
        /// Lower bound.
        lower: f64,
        /// Upper bound.
        upper: f64,
        /// Why: `"a bound is NaN"`, `"lower > upper"`, `"lower = +inf: no finite input is
        /// above it"` or `"upper = -inf: no finite input is below it"`.
        reason: &'static str,
    },
    /// The settings of one disturbance channel were given twice
    /// ([`super::ControllerBuilder::disturbance`]); the second would silently replace the
    /// first.
    #[error(
        "disturbance `{channel}`: its settings were given twice (`.disturbance({channel}, ..)` \
         called again); give them once"
    )]
    DuplicateDisturbance {
        /// The channel.
        channel: &'static str,
    },
    /// The QP back-end was built for another size.
    #[error(
        "the {problem} solver was built for {built:?} (variables, rows), the problem is {needed:?}"
    )]
    SolverSize {
        /// `"QP"` or `"safest-input QP"`.
        problem: &'static str,
        /// The size the solver reports.
        built: (usize, usize),
        /// The size of the problem.
        needed: (usize, usize),
    },
    /// The derivation of the barriers failed.
    #[error(transparent)]
    Derive(#[from] DeriveError),
    /// A cascade could not be built.
    #[error(transparent)]
    Cascade(#[from] BarrierError),
    /// The estimation stage could not be built.
    #[error(transparent)]
    Estimate(#[from] EstimateError),
    /// The QP could not be set up.
    #[error("QP set-up: {0}")]
    Qp(#[from] QpError),
}

/// Why a control step (or the start) failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// `step` was called before a successful `start`.
    #[error("the controller was not started: call `start(t0, x0)` first (and check its result)")]
    NotStarted,
    /// The state vector has the wrong length.
    #[error("state vector has {got} entries, model `{model}` has {want} states")]
    StateDimension {
        /// The model.
        model: &'static str,
        /// Entries given.
        got: usize,
        /// States declared.
        want: usize,
    },
    /// A state is not finite.
    #[error("state `{state}` is not finite ({value})")]
    NonFiniteState {
        /// The state.
        state: &'static str,
        /// Its value.
        value: f64,
    },
    /// The reference input has the wrong length.
    #[error("reference input has {got} entries, the model has {want} inputs")]
    ReferenceDimension {
        /// Entries given.
        got: usize,
        /// Inputs declared.
        want: usize,
    },
    /// A reference input is not finite.
    #[error("reference input `{input}` is not finite ({value})")]
    NonFiniteReference {
        /// The input.
        input: &'static str,
        /// Its value.
        value: f64,
    },
    /// The derivative split failed.
    #[error(transparent)]
    Derive(#[from] DeriveError),
    /// A barrier's cascade failed, including Theorem 2's start condition.
    #[error(transparent)]
    Cascade(#[from] BarrierError),
    /// The CLF row failed.
    #[error(transparent)]
    Clf(#[from] ClfError),
    /// The estimation stage failed.
    #[error(transparent)]
    Estimate(#[from] EstimateError),
    /// The QP data could not be set (non-finite rows).
    #[error("QP set-up: {0}")]
    QpSetup(#[from] QpError),
    /// At the start, the QP has no solution under the input bounds.
    #[error("at the start (t = {t}) the QP cannot be solved: {source} (rows: {rows})")]
    InfeasibleAtStart {
        /// The start time.
        t: f64,
        /// The solver's error.
        source: QpError,
        /// The rows of the certificate, by name.
        rows: Rows,
    },
    /// The QP failed and the fallback is [`super::Fallback::Error`], or the fallback
    /// failed too.
    #[error("QP at t = {t}: {source} (rows: {rows})")]
    Qp {
        /// The sample time.
        t: f64,
        /// The solver's error.
        source: QpError,
        /// The rows of the certificate, by name.
        rows: Rows,
    },
}
