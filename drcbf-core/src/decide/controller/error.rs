//! Typed errors of building and running a controller; each names what is at fault.

use core::fmt;

use crate::decide::cascade::BarrierError;
use crate::decide::clf::ClfError;
use crate::decide::qp::QpError;
use crate::derive::DeriveError;
use crate::estimate::EstimatorError;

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
    /// The jump limit of one state ([`super::MeasurementChecks::max_jump`]).
    MaxJump {
        /// The state.
        state: &'static str,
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
            Field::MaxJump { state } => write!(f, "max_jump[{state}]"),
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
    /// `|u_j| <= t_j`: the auxiliary rows of the measurement-robust rows
    /// ([`crate::decide::cascade::RobustRow`]).
    InputMagnitude(&'static str),
}

impl fmt::Display for Row {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Row::Barrier(b) => write!(f, "barrier `{b}`"),
            Row::Clf => f.write_str("clf"),
            Row::InputMax(u) => write!(f, "u_max[{u}]"),
            Row::InputMin(u) => write!(f, "u_min[{u}]"),
            Row::InputMagnitude(u) => write!(f, "|{u}| <= t[{u}]"),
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
    /// An input's cost weight ([`super::ControllerBuilder::input_weight`]) is not finite
    /// and positive.
    #[error("input_weight[{input}]: {value} must be finite and > 0")]
    InputWeight {
        /// The input.
        input: &'static str,
        /// The weight given.
        value: f64,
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
    /// Disturbance settings were given but no source of disturbance information was
    /// chosen: the build would otherwise be the baseline that ignores them.
    #[error(
        "disturbance `{channel}` has settings but no source reads them: choose `.observers(..)` (the DRCBF) or `.worst_case()` (the robust controller), or `.ignore_disturbance()` to ignore the disturbance"
    )]
    NoSourceChosen {
        /// The first channel with settings.
        channel: &'static str,
    },
    /// [`super::OnAlarm::WorstCase`] needs the alarm bounds of every observed channel
    /// ([`super::ControllerBuilder::alarm_bounds`]).
    #[error(
        "disturbance `{channel}`: on_alarm(WorstCase) needs its alarm bounds (`.alarm_bounds({channel}, ..)`)"
    )]
    AlarmBoundsMissing {
        /// The channel.
        channel: &'static str,
    },
    /// A custom QP solver was given together with a setting it does not read.
    #[error(
        "`qp_solver` makes the QP back-end with its own settings; `{setting}` would be ignored: give one or the other"
    )]
    QpSolverConflict {
        /// `"qp_settings"` or `"qp_backend"`.
        setting: &'static str,
    },
    /// The noise bound of a state was given twice.
    #[error("state `{state}`: its noise bound was given twice; give it once")]
    DuplicateStateNoise {
        /// The state.
        state: &'static str,
    },
    /// A state-noise bound is negative or not finite.
    #[error("state `{state}`: the noise bound {value} must be finite and >= 0")]
    StateNoise {
        /// The state.
        state: &'static str,
        /// The value given.
        value: f64,
    },
    /// An observed channel's nominal rate reads a state with declared noise, and the
    /// channel declares no bound on the rate's error.
    #[error(
        "disturbance `{channel}`: its observer's nominal rate reads the noisy state `{state}`; declare a bound on the rate's error with ChannelSpec::rate_noise"
    )]
    RateNoiseMissing {
        /// The channel.
        channel: &'static str,
        /// A noisy state its rate reads.
        state: &'static str,
    },
    /// An observed channel's measurement noise is below the noise declared on its state.
    #[error(
        "disturbance `{channel}`: its measurement noise {declared} is below the noise {state_noise} declared on its state `{state}`; omit it (the state's is used) or raise it"
    )]
    MeasurementNoiseBelowStateNoise {
        /// The channel.
        channel: &'static str,
        /// Its state.
        state: &'static str,
        /// The channel's `measurement_noise`.
        declared: f64,
        /// The state's noise bound.
        state_noise: f64,
    },
    /// The alarm bounds of a channel were given twice.
    #[error("disturbance `{channel}`: its alarm bounds were given twice; give them once")]
    DuplicateAlarmBounds {
        /// The channel.
        channel: &'static str,
    },
    /// The alarm bounds of a channel: one per declared Assumption-1 bound.
    #[error(
        "disturbance `{channel}`: {needed} alarm bounds (one per declared delta_j) are needed, {given} given"
    )]
    AlarmBoundCount {
        /// The channel.
        channel: &'static str,
        /// Entries needed.
        needed: usize,
        /// Entries given.
        given: usize,
    },
    /// An alarm bound is not finite, not positive, or below the declared `delta_order`
    /// (a disturbance that left its declared bounds is larger than them).
    #[error(
        "disturbance `{channel}`: alarm bound {order} = {value} must be finite, > 0 and at least \
         the declared delta_{order} = {declared}"
    )]
    AlarmBound {
        /// The channel.
        channel: &'static str,
        /// The derivative order.
        order: usize,
        /// The value.
        value: f64,
        /// The declared Assumption-1 bound.
        declared: f64,
    },
    /// The jump limits of [`super::MeasurementChecks::max_jump`]: one per state.
    #[error("measurement checks: {given} jump limits given, the model has {states} states")]
    MaxJumpCount {
        /// Entries given.
        given: usize,
        /// States declared.
        states: usize,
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
    Estimate(#[from] EstimatorError),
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
    /// The step's time is not finite.
    #[error("step time t = {t} is not finite")]
    NonFiniteTime {
        /// The time given.
        t: f64,
    },
    /// The step's time is before the last step's (or the start's): time went back.
    /// Nothing changed; the next step must be at `from` or later.
    #[error(
        "time went back: the last step (or the start) was at t = {from}, this step is at t = {to}"
    )]
    TimeWentBack {
        /// The time of the last successful step, or of the start.
        from: f64,
        /// The time given.
        to: f64,
    },
    /// Sampled observers ([`crate::estimate::Estimator::is_sampled`]) advance one sample
    /// per step: this step is later than the next sample (`expected`, the last step's
    /// time plus `T`, or the start time for the first step), so at least one sample was
    /// dropped and the discrete observers, which did not see it, would no longer be
    /// covered by their certified bound. Nothing changed: call again at `expected`, or
    /// restart with [`super::Controller::start`] at the current time and state.
    #[error(
        "sample skipped: the sampled observers expect the next step at t = {expected}, \
         this step is at t = {got} (restart the controller, or step at t = {expected})"
    )]
    SampleSkipped {
        /// The time of the next sample.
        expected: f64,
        /// The time given.
        got: f64,
    },
    /// Sampled observers: this step is after the last step but before the next sample
    /// (`expected`), or repeats the last step's time; stepping would advance the discrete
    /// observers by a sample that did not elapse. Nothing changed.
    #[error(
        "off sample: the sampled observers expect the next step at t = {expected}, this step \
         is at t = {got}, between the last step and the next sample"
    )]
    OffSample {
        /// The time of the next sample.
        expected: f64,
        /// The time given.
        got: f64,
    },
    /// An observer proved the disturbance outside its declared bounds and the rule is
    /// [`super::OnAlarm::Stop`]: the raw estimate of `d^(order)` of `channel` is beyond
    /// `limit = delta_order + eps_order` at time `t`. Nothing was applied; the step
    /// returns this error while the alarm fires.
    #[error(
        "assumption 1 violated on `{channel}` at t = {t}: |estimate of d^({order})| = {} > \
         delta + eps = {limit} (on_alarm: Stop)",
        estimate.abs()
    )]
    AssumptionViolated {
        /// The channel.
        channel: &'static str,
        /// The first derivative order at fault.
        order: usize,
        /// The step time.
        t: f64,
        /// The raw estimate.
        estimate: f64,
        /// `delta_order + eps_order`.
        limit: f64,
    },
    /// The measured state `state` repeated bit-for-bit over `samples` steps in a row while
    /// its nominal rate, beyond the declared disturbance bound, says it moved: a stuck
    /// sensor ([`super::checks`]). Nothing was applied.
    #[error(
        "state `{state}` stuck at {value} for {samples} steps up to t = {t}, while its rate says it moves"
    )]
    StuckMeasurement {
        /// The state.
        state: &'static str,
        /// The repeated value.
        value: f64,
        /// Steps in a row with the same value.
        samples: usize,
        /// The step time.
        t: f64,
    },
    /// The measured state `state` is off its one-step prediction from the last accepted
    /// measurement by more than the declared limit: a jump or spike
    /// ([`super::checks`]). Nothing was applied.
    #[error(
        "state `{state}` jumped at t = {t}: measured {value}, predicted {predicted}, |residual| > max_jump = {limit}"
    )]
    MeasurementJump {
        /// The state.
        state: &'static str,
        /// The step time.
        t: f64,
        /// The measurement.
        value: f64,
        /// The prediction from the last accepted measurement.
        predicted: f64,
        /// The declared limit.
        limit: f64,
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
    Estimate(#[from] EstimatorError),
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
