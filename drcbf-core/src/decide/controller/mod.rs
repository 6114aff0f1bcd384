//! The controller: the DRCBF QP step (21) at every sample.
//!
//! At every sample the [`Controller`]
//!
//! 1. asks its estimation stage ([`crate::estimate::Estimator`]) for the disturbance
//!    information: nothing (the disturbance ignored), the Assumption-1 worst case, or the observers'
//!    saturated estimates and bounds (12)-(13);
//! 2. splits every barrier (7) and bounds the estimation error (19) in one expansion;
//! 3. builds each barrier's DRCBF row (20) with its eta cascade (15)-(18);
//! 4. adds the CLF row with slack (DRCBF objective), the input bounds, and solves
//!
//! ```text
//! min_(u, delta)  1/2 |u - u_ref|^2 + m/2 delta^2                               (21)
//! s.t.  phi_0,k + phi_1,k u - mu_k >= 0     for every barrier k
//!       gain . u - delta <= bound            (the CLF row, DRCBF objective only)
//!       u_min <= u <= u_max                  (if given)
//! ```
//!
//! with `u_ref = 0` in [`Controller::step`] and the caller's reference in
//! [`Controller::step_with_reference`]; 5. advances sampled observers.
//!
//! Build it by name with [`Controller::builder`] (a declaration made with `drcbf::system!`
//! emits the names as constants, `Cart::WALL`, `Cart::W`, `Cart::A`; see the guide of the
//! `drcbf` crate):
//!
//! ```
//! use drcbf_core::decide::controller::Controller;
//! use drcbf_core::estimate::{ChannelSpec, ObserverUpdate};
//! use drcbf_core::model::{Barrier, Channel, Input};
//! use drcbf_core::{BarrierDecl, Disturbance, InputEntry, Model, Scalar, StaticModel, System};
//!
//! /// `p' = v`, `v' = a + w`: a cart pushed by wind, kept below a wall at 1 (what
//! /// `drcbf::system!` writes for such a declaration, by hand).
//! struct Cart;
//! impl StaticModel for Cart {
//!     const MODEL: Model = Model {
//!         name: "Cart", states: &["p", "v"], inputs: &["a"], parameters: &[],
//!         disturbances: &[Disturbance { name: "w", state: 1 }],
//!         drift_reads: &[&[1], &[]],
//!         input_entries: &[InputEntry { state: 1, input: 0, reads: &[] }],
//!         barriers: &[BarrierDecl { name: "wall", reads: &[0] }], lyapunov_reads: None,
//!     };
//! }
//!
//! impl System for Cart {
//!     fn model(&self) -> &Model {
//!         &Self::MODEL
//!     }
//!     fn drift<S: Scalar>(&self, x: &[S], f: &mut [S]) { f[0] = x[1]; f[1] = x[0].constant(0.0); }
//!     fn input_gain<S: Scalar>(&self, x: &[S], g: &mut [S]) { g[0] = x[0].constant(1.0); }
//!     fn barrier<S: Scalar>(&self, _: usize, x: &[S]) -> S { x[0].constant(1.0) - x[0] }
//! }
//! let (wall, w, a) = (Barrier::<Cart>::named("wall")?, Channel::<Cart>::named("w")?, Input::<Cart>::named("a")?);
//!
//! let mut ctl = Controller::builder(Cart)
//!     .barrier(wall, &[2.0, 2.0])
//!     .observers(ObserverUpdate::Continuous)
//!     .disturbance(w, ChannelSpec::bounds(&[0.5, 1.0]).poles(&[-30.0]))
//!     .input_bounds(a, -5.0, 5.0)
//!     .build()?;
//! ctl.start(0.0, &[0.0, 0.0])?;
//! // The row b'' + 4 b' + 4 b - mu >= 0 allows a <= 4 - mu, with mu = eps_0 = 0.5 at the start.
//! let step = ctl.step_with_reference(0.0, &[0.0, 0.0], &[5.0])?;
//! assert!(step.status.is_solved() && (step.u[0] - 3.5).abs() < 1e-6); // held back
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Time
//!
//! Each step's time `t` must be finite ([`ControlError::NonFiniteTime`]) and not before
//! the last successful step's (or the start's): [`ControlError::TimeWentBack`] names both
//! times. What else is allowed depends on the observers:
//!
//! - continuous observers, the worst-case source and the ignored disturbance: any `t` at or after
//!   the last step. An equal time re-evaluates the step at the same instant (a new
//!   reference input, say; the continuous observer states are the integrator's). A gap
//!   of more than one sample is not an error, the observers having been integrated over
//!   it, and is reported in [`StepResult::missed_samples`];
//! - sampled observers ([`crate::estimate::Estimator::is_sampled`]): the discrete
//!   observers advance one sample per step, so the first step after the start is at the
//!   start time and every next one at the last step's time plus `T`, within
//!   [`SAMPLE_TOLERANCE`]. A later step means dropped samples the observers did not see
//!   ([`ControlError::SampleSkipped`]); an earlier one, or the last step's time repeated,
//!   a sample that did not elapse ([`ControlError::OffSample`]).
//!
//! A failed step changes no clock: the next step is checked against the same last time.
//! With sampled observers the controller carries on either by a step at the expected
//! time (a retry after a refused measurement: the first-order hold does not advance twice)
//! or by a restart ([`Controller::start`]) at the current time and state, which resets the
//! observers and the time origin of their bounds.
//!
//! A failed solve is a typed outcome: the [`Fallback`] rule gives the input, which is
//! never NaN, and the step says so in [`StepResult::status`] and counts it in
//! [`Controller::counts`]. After construction a step allocates nothing in the
//! controller's own code.
//!
//! While an observer proves a disturbance outside its declared bounds, the [`OnAlarm`]
//! rule chosen at build acts: keep going, switch the alarmed channels to a declared worst
//! case, or stop with a typed error. The [`checks`] refuse a stuck or jumping measurement
//! before the observers or the QP see it.
//!
//! What is suspect but not wrong is a [`Warning`] in [`Controller::warnings`]: from the
//! build, every input a barrier's row ignores (its own relative degree is above the
//! barrier's, or it never reaches the barrier); from each start, every barrier whose
//! input gain nearly vanishes at the start state ([`warning`] has the measure and the
//! threshold). `Display` of the controller lists each barrier's structure and the
//! warnings.

mod builder;
pub mod checks;
mod error;
mod problem;
mod report;
pub mod warning;

pub use builder::{
    ControllerBuilder, DEFAULT_CASCADE_POLE, DEFAULT_INPUT_RANGE, DEFAULT_SAMPLE_TIME,
};
pub use checks::MeasurementChecks;
pub use error::{BuildError, ControlError, Field, Row, Rows};
pub use problem::{SAFEST_WEIGHT, SolverFactory};
pub use report::{BarrierReport, StepCounts, StepResult, StepStatus};
pub use warning::{DEFAULT_START_AUTHORITY, Warning};

use crate::decide::cascade::Cascade;
use crate::decide::clf::Clf;
use crate::decide::qp::RowSet;
use crate::derive::Derivation;
use crate::estimate::Estimator;
use crate::{Model, System};
use problem::Problem;

/// The tolerance of a sampled step's time, relative to `T`: a step is at the next
/// sample when `|t - (t_last + T)| <= SAMPLE_TOLERANCE T` (plus four rounding units of
/// `t`).
pub const SAMPLE_TOLERANCE: f64 = 1e-9;

/// What the controller applies when the QP fails (infeasible rows, or a numerical
/// failure of the solver). Every such step reports [`StepStatus::Fallback`] with the
/// solver's error and is counted in [`StepCounts::fallbacks`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fallback {
    /// Return [`ControlError::Qp`] with the rows at fault; the caller decides.
    Error,
    /// Apply the previous input (zero before the first solved step).
    HoldLast,
    /// The safest input: minimise `1/2 |u|^2 + 10^6/2 s^2` subject to every barrier row
    /// relaxed by one common slack `s` and the input bounds: the input that violates the
    /// barrier rows least. If even this fails, the step returns [`ControlError::Qp`].
    Safest,
}

/// What a step does while an observer proves a disturbance outside its declared bounds
/// ([`crate::estimate::Estimator::alarms`]: the raw estimate of `d^(j)` is beyond
/// `delta_j + eps_j`, which Assumption 1 and Theorem 1 together exclude). Chosen with
/// [`ControllerBuilder::on_alarm`]; the rule that acted is in [`StepResult::alarm`] and
/// the steps with an alarm are counted in [`StepCounts::alarms`].
///
/// While the alarm fires the saturated estimates (12)-(13) and bounds of the alarmed
/// channel are not certified, so the rows (20) built from them do not guarantee
/// `b >= 0` any more:
///
/// - [`OnAlarm::Continue`] keeps them (the behaviour without a rule): for a transient the
///   user accepts, or a controller that only logs;
/// - [`OnAlarm::WorstCase`] replaces them, on the alarmed channels only, by the worst case
///   of bounds the user declares for a disturbance outside its nominal ones
///   ([`ControllerBuilder::alarm_bounds`], at least the Assumption-1 `delta`): estimate
///   0, bound `delta_fallback_j`, the robust rows of \[14\]. Conservative, but the
///   barrier holds for any disturbance within the fallback bounds; if the input bounds
///   cannot satisfy those rows, the [`Fallback`] rule acts and is counted;
/// - [`OnAlarm::Stop`] returns [`ControlError::AssumptionViolated`] naming the channel,
///   the order and the time at every step while the alarm fires: the caller's own safe
///   action (a landing, a stop) takes over.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum OnAlarm {
    /// Keep the observer estimates and bounds (the default).
    #[default]
    Continue,
    /// Switch the alarmed channels' rows to the worst case of their alarm bounds.
    WorstCase,
    /// Return [`ControlError::AssumptionViolated`].
    Stop,
}

/// A DRCBF controller (or safety filter) for a declared system.
pub struct Controller<Sys: System> {
    sys: Sys,
    derivation: Derivation<Sys>,
    cascades: Vec<Cascade>,
    estimator: Estimator,
    clf: Option<Box<dyn Clf<Sys>>>,
    problem: Problem,
    fallback: Fallback,
    on_alarm: OnAlarm,
    checks: checks::CheckState,
    sample_time: f64,
    started: bool,
    /// The time of the last successful step, or of the start.
    last_t: f64,
    /// Whether a step succeeded since the start.
    stepped: bool,
    counts: StepCounts,
    /// The build's warnings, then those of the last start.
    warnings: Vec<Warning>,
    /// How many of `warnings` come from the build.
    build_warnings: usize,
    /// The threshold of the start check on the input authority.
    start_authority: f64,
    /// The input range of the authority report.
    input_range: f64,
    /// Per state: the noise bound of the measurement (all 0: rows at the measured state).
    state_noise: Vec<f64>,
    /// Per input: its bounds (`(-inf, +inf)` where none was given).
    input_bounds: Vec<(f64, f64)>,
    last_u: Vec<f64>,
    /// Nominal rate `f(x) + g(x) u` and the entries of `g` (sampled observers).
    rate: Vec<f64>,
    scratch: Vec<f64>,
    result: StepResult,
}

impl<Sys: System> core::fmt::Debug for Controller<Sys> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Controller")
            .field("model", &self.sys.model().name)
            .field("source", &self.estimator.kind())
            .field("sample_time", &self.sample_time)
            .field("fallback", &self.fallback)
            .field("on_alarm", &self.on_alarm)
            .field("measurement_checks", &self.checks.settings)
            .field("counts", &self.counts)
            .field(
                "input_orders",
                &self
                    .derivation
                    .structures()
                    .iter()
                    .map(|st| (st.name, &st.input_orders))
                    .collect::<Vec<_>>(),
            )
            .field("warnings", &self.warnings)
            .finish()
    }
}

/// The model, the source, the sample time; then each barrier's structure (relative
/// degree, each input's own order) and each warning, one a line.
impl<Sys: System> core::fmt::Display for Controller<Sys> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "controller of `{}`: source {:?}, T = {} s, fallback {:?}, on alarm {:?}",
            self.sys.model().name,
            self.estimator.kind(),
            self.sample_time,
            self.fallback,
            self.on_alarm
        )?;
        for st in self.derivation.structures() {
            write!(f, "\n  {st}")?;
        }
        for w in &self.warnings {
            write!(f, "\n  warning: {w}")?;
        }
        Ok(())
    }
}

impl<Sys: System> Controller<Sys> {
    /// A builder for a controller of `sys`.
    pub fn builder(sys: Sys) -> ControllerBuilder<Sys> {
        ControllerBuilder::new(sys)
    }

    /// The controlled system (its parameters).
    pub fn system(&self) -> &Sys {
        &self.sys
    }

    /// The system's parameters, to change between steps (a moving goal, a perceived
    /// obstacle). The next step uses the new values, with nothing rebuilt or allocated.
    /// The structure (relative degrees, which disturbance derivatives each barrier
    /// needs) was fixed at construction from the declaration.
    pub fn system_mut(&mut self) -> &mut Sys {
        &mut self.sys
    }

    /// The derivation engine (structure of every barrier).
    pub fn derivation(&self) -> &Derivation<Sys> {
        &self.derivation
    }

    /// The cascades, in barrier order.
    pub fn cascades(&self) -> &[Cascade] {
        &self.cascades
    }

    /// The estimation stage.
    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    /// The estimation stage, for an integrator of its continuous states
    /// ([`crate::estimate::ContinuousState`]).
    pub fn estimator_mut(&mut self) -> &mut Estimator {
        &mut self.estimator
    }

    /// The control sample time `T`.
    pub fn sample_time(&self) -> f64 {
        self.sample_time
    }

    /// The fallback rule.
    pub fn fallback(&self) -> Fallback {
        self.fallback
    }

    /// The rule applied while an observer alarm fires.
    pub fn on_alarm(&self) -> OnAlarm {
        self.on_alarm
    }

    /// The measurement checks ([`checks`]).
    pub fn measurement_checks(&self) -> &MeasurementChecks {
        &self.checks.settings
    }

    /// Replaces the measurement checks ([`checks`]; as
    /// [`ControllerBuilder::measurement_checks`]) and forgets the reference
    /// measurement: the next step is not checked against an earlier one.
    ///
    /// # Errors
    /// As the builder: [`BuildError::MaxJumpCount`], [`BuildError::NotPositive`]; the
    /// checks are then unchanged.
    pub fn set_measurement_checks(&mut self, checks: MeasurementChecks) -> Result<(), BuildError> {
        checks.validate(self.sys.model().states)?;
        let disturbance =
            builder::disturbance_per_state(&self.estimator, self.sys.model().state_dim());
        self.checks = checks::CheckState::new(checks, disturbance);
        Ok(())
    }

    /// The result of the last step.
    pub fn last(&self) -> &StepResult {
        &self.result
    }

    /// The rows at fault in the last step's failed QP, by name (empty if the last step
    /// was solved, or the solver named no rows): what made the sample infeasible, such as
    /// an obstacle barrier together with the bound barriers of an extended input. Allocates:
    /// the error path only.
    pub fn failed_rows(&self) -> Rows {
        match &self.result.status {
            StepStatus::Fallback { error, .. } => self.problem.rows_of(error),
            StepStatus::Solved => Rows::default(),
        }
    }

    /// Steps and fallbacks since the start.
    pub fn counts(&self) -> StepCounts {
        self.counts
    }

    /// What is suspect but not wrong ([`warning`]): the build's warnings (every input a
    /// barrier's row ignores, by name, in barrier order), then those of the last call of
    /// [`Self::start`] (every barrier whose input gain nearly vanishes at its state),
    /// whether that start succeeded or not.
    pub fn warnings(&self) -> &[Warning] {
        &self.warnings
    }

    /// The declared noise bound of each measured state (all 0 without state noise:
    /// [`ControllerBuilder::state_noise`]).
    pub fn state_noise(&self) -> &[f64] {
        &self.state_noise
    }

    /// Per input, in declaration order: its bounds `(lower, upper)` given with
    /// [`ControllerBuilder::input_bounds`], `(-inf, +inf)` where none was given.
    pub fn input_bounds(&self) -> &[(f64, f64)] {
        &self.input_bounds
    }

    /// Whether the rows are measurement-robust (some state noise is declared).
    pub fn is_robust(&self) -> bool {
        self.state_noise.iter().any(|&nu| nu > 0.0)
    }

    /// Whether [`Self::start`] succeeded (and no start failed since).
    pub fn is_started(&self) -> bool {
        self.started
    }

    /// Starts the controller at time `t0` in state `x0`: resets the observers to
    /// `w_hat(0) = 0`, checks Theorem 2's start condition for every barrier, and checks
    /// that the QP can be solved at `x0` under the input bounds. A barrier whose input
    /// authority at `x0` is below the builder's
    /// [`start_authority`](ControllerBuilder::start_authority) is not an error but a
    /// [`Warning::WeakGainAtStart`] in [`Self::warnings`] (why: [`warning`]).
    ///
    /// # Errors
    /// A bad state, [`ControlError::Cascade`] naming the barrier and the level of the
    /// cascade that fails Theorem 2, or [`ControlError::InfeasibleAtStart`] with the rows
    /// at fault. On error the controller is left unstarted.
    pub fn start(&mut self, t0: f64, x0: &[f64]) -> Result<(), ControlError> {
        self.started = false;
        if !t0.is_finite() {
            return Err(ControlError::NonFiniteTime { t: t0 });
        }
        self.warnings.truncate(self.build_warnings);
        check_state(self.sys.model(), x0)?;
        self.estimator.start(t0, x0)?;
        self.last_u.iter_mut().for_each(|v| *v = 0.0);
        self.counts = StepCounts::default();
        self.estimator.fill(t0, x0)?;
        self.assemble(x0, None)?;
        for (st, report) in self
            .derivation
            .structures()
            .iter()
            .zip(&self.result.barriers)
        {
            if report.input_authority < self.start_authority {
                self.warnings.push(Warning::WeakGainAtStart {
                    barrier: st.name,
                    t: t0,
                    authority: report.input_authority,
                    threshold: self.start_authority,
                    relative_degree: st.relative_degree,
                });
                continue;
            }
            // Each input of the row: its share of the authority.
            let gains = &report.row.phi1;
            let largest = gains.iter().fold(0.0_f64, |m, g| m.max(g.abs()));
            for &j in &st.inputs {
                let share =
                    report.input_authority * gains.get(j).map_or(0.0, |g| g.abs()) / largest;
                if share < self.start_authority {
                    self.warnings.push(Warning::InputGainLostAtStart {
                        barrier: st.name,
                        input: self.sys.model().inputs[j],
                        t: t0,
                        authority: share,
                        threshold: self.start_authority,
                    });
                }
            }
        }
        for (k, cascade) in self.cascades.iter().enumerate() {
            match (self.is_robust(), self.derivation.enclosure(k)) {
                (true, Some(enclosure)) => cascade.check_start_enclosed(enclosure)?,
                _ => {
                    if let Some(split) = self.derivation.split(k) {
                        cascade.check_start(split)?;
                    }
                }
            }
        }
        if let Err(source) = self.problem.solve() {
            return Err(ControlError::InfeasibleAtStart {
                t: t0,
                rows: self.problem.rows_of(&source),
                source,
            });
        }
        self.started = true;
        self.last_t = t0;
        self.stepped = false;
        self.checks.reset();
        self.accept_measurement(x0);
        Ok(())
    }

    /// One step at sample time `t` in state `x` with `u_ref = 0` (the DRCBF QP (21)).
    pub fn step(&mut self, t: f64, x: &[f64]) -> Result<&StepResult, ControlError> {
        self.step_inner(t, x, None)
    }

    /// One step with reference input `u_ref`: a safety filter of `u_ref` (the input
    /// closest to it that satisfies every barrier row); with the DRCBF objective the cost
    /// is `1/2 |u - u_ref|^2 + m/2 delta^2`.
    pub fn step_with_reference(
        &mut self,
        t: f64,
        x: &[f64],
        u_ref: &[f64],
    ) -> Result<&StepResult, ControlError> {
        let model = *self.sys.model();
        if u_ref.len() != model.input_dim() {
            return Err(ControlError::ReferenceDimension {
                got: u_ref.len(),
                want: model.input_dim(),
            });
        }
        if let Some((j, &value)) = u_ref.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ControlError::NonFiniteReference {
                input: model.inputs[j],
                value,
            });
        }
        self.step_inner(t, x, Some(u_ref))
    }

    /// Splits every barrier, fills the rows and loads the QP at `x` with the current
    /// estimates.
    fn assemble(&mut self, x: &[f64], u_ref: Option<&[f64]>) -> Result<(), ControlError> {
        let robust = self.is_robust();
        let est = self.estimator.estimates();
        let (splits, enclosures) = if robust {
            self.derivation
                .enclose_all(&self.sys, x, &self.state_noise, est)?
        } else {
            (self.derivation.evaluate_all(&self.sys, x, est)?, &[][..])
        };
        for (k, ((cascade, split), report)) in self
            .cascades
            .iter()
            .zip(splits)
            .zip(self.result.barriers.iter_mut())
            .enumerate()
        {
            report.b = split.b;
            report.input_authority = split.input_authority;
            report.authority_lost = !split.has_input_authority();
            cascade.row(split, &mut report.row)?;
            report.required_input = match (&mut report.robust, enclosures.get(k)) {
                (Some(robust), Some(enclosure)) => {
                    cascade.robust_row(enclosure, robust)?;
                    report.authority_lost |= robust.authority_lost();
                    robust_required_input(robust)
                }
                _ => required_input(&report.row),
            };
            report.weak_authority = report.required_input > self.input_range;
        }
        if let (Some(clf), Some(row)) = (self.clf.as_mut(), self.result.clf.as_mut()) {
            // Under state noise the raw estimates carry the noise amplified by the
            // observer's gains: the CLF reads the certified ones.
            let clf_est = if robust {
                self.estimator.estimates()
            } else {
                self.estimator.clf_estimates()
            };
            clf.row(&self.sys, x, self.estimator.kind(), clf_est, row)?;
        }
        self.problem
            .load(&self.result.barriers, self.result.clf.as_ref(), u_ref)?;
        Ok(())
    }

    fn step_inner(
        &mut self,
        t: f64,
        x: &[f64],
        u_ref: Option<&[f64]>,
    ) -> Result<&StepResult, ControlError> {
        if !self.started {
            return Err(ControlError::NotStarted);
        }
        let missed = self.check_time(t)?;
        check_state(self.sys.model(), x)?;
        if self.checks.active {
            self.check_measurement(t, x)?;
        }
        if self.estimator.is_sampled() {
            // The input held over the sample that just ended is `last_u`.
            self.sys
                .nominal_rate(x, &self.last_u, &mut self.rate, &mut self.scratch);
            self.estimator.catch_up(x, &self.rate);
        }
        self.estimator.fill(t, x)?;
        let alarm = match self.estimator.first_alarm() {
            None => None,
            Some(a) if self.on_alarm == OnAlarm::Stop => {
                return Err(ControlError::AssumptionViolated {
                    channel: a.channel,
                    order: a.order,
                    t,
                    estimate: a.estimate,
                    limit: a.limit,
                });
            }
            Some(_) => Some(self.on_alarm),
        };
        self.assemble(x, u_ref)?;
        self.result.t = t;
        self.result.alarm = alarm;
        if alarm.is_some() {
            self.counts.alarms += 1;
        }
        self.counts.steps += 1;
        match self.problem.solve() {
            Ok(report) => {
                self.result.u.copy_from_slice(self.problem.input());
                self.result.slack = self.problem.slack();
                self.result.status = StepStatus::Solved;
                self.result.active = report.active;
                self.result.qp = Some(report);
            }
            Err(error) => {
                self.result.qp = None;
                self.result.active = RowSet::default();
                self.result.slack = 0.0;
                let applied = match self.fallback {
                    Fallback::Error => None,
                    Fallback::HoldLast => {
                        self.result.u.copy_from_slice(&self.last_u);
                        Some(())
                    }
                    Fallback::Safest => match self.problem.solve_safest(&self.result.barriers) {
                        Ok(u) => {
                            self.result.u.copy_from_slice(u);
                            Some(())
                        }
                        Err(_) => None,
                    },
                };
                if applied.is_none() {
                    // The original failure is the one the caller can act on.
                    return Err(ControlError::Qp {
                        t,
                        rows: self.problem.rows_of(&error),
                        source: error,
                    });
                }
                self.counts.fallbacks += 1;
                self.result.status = StepStatus::Fallback {
                    error,
                    rule: self.fallback,
                };
            }
        }
        for (k, report) in self.result.barriers.iter_mut().enumerate() {
            report.residual = match &report.robust {
                Some(robust) => robust.residual(&self.result.u),
                None => report.row.residual(&self.result.u),
            };
            report.active = self.result.active.contains(k);
        }
        let norm = self.result.u.iter().map(|v| v * v).sum::<f64>().sqrt();
        self.result.input_beyond_range = norm > self.input_range;
        self.last_u.copy_from_slice(&self.result.u);
        if self.estimator.is_sampled() {
            self.sys
                .nominal_rate(x, &self.result.u, &mut self.rate, &mut self.scratch);
            self.estimator.advance(x, &self.rate);
        }
        self.result.missed_samples = missed;
        self.last_t = t;
        self.stepped = true;
        self.accept_measurement(x);
        Ok(&self.result)
    }

    /// Stores `x` and its nominal rate under the input now held as the reference of the
    /// measurement checks.
    fn accept_measurement(&mut self, x: &[f64]) {
        let c = &mut self.checks;
        if !c.active {
            return;
        }
        c.reference.copy_from_slice(x);
        self.sys
            .nominal_rate(x, &self.last_u, &mut c.reference_rate, &mut self.scratch);
        c.has_reference = true;
        c.stale = false;
        c.jump_refusals = 0;
    }

    /// The stuck and jump checks of [`checks`] against the last accepted measurement.
    fn check_measurement(&mut self, t: f64, x: &[f64]) -> Result<(), ControlError> {
        if !self.checks.has_reference {
            return Ok(());
        }
        let states = self.sys.model().states;
        let dt = t - self.last_t;
        let c = &mut self.checks;
        if c.settings.stuck_samples > 0 {
            self.sys
                .nominal_rate(x, &self.last_u, &mut self.rate, &mut self.scratch);
            let mut stuck = None;
            for (i, &xi) in x.iter().enumerate() {
                let moved = (self.rate[i].abs() - c.disturbance[i]) * dt
                    > checks::STUCK_RESOLUTION * (1.0 + xi.abs());
                let same = xi.to_bits() == c.reference[i].to_bits();
                // A stale reference keeps refusing the value it froze at.
                if same && (moved || (c.stale && c.stuck[i] > 0)) {
                    c.stuck[i] = c.stuck[i].saturating_add(1);
                } else {
                    c.stuck[i] = 0;
                }
                if stuck.is_none() && c.stuck[i] as usize >= c.settings.stuck_samples {
                    stuck = Some(i);
                }
            }
            if let Some(i) = stuck {
                c.stale = true;
                return Err(ControlError::StuckMeasurement {
                    state: states[i],
                    value: x[i],
                    samples: c.stuck[i] as usize,
                    t,
                });
            }
            if c.stale {
                // The sensor moves again: re-acquired, without a jump check.
                return Ok(());
            }
        }
        for (i, &limit) in c.settings.max_jump.iter().enumerate() {
            let predicted = c.reference[i] + dt * c.reference_rate[i];
            if (x[i] - predicted).abs() > limit {
                c.jump_refusals += 1;
                if c.jump_refusals >= checks::MAX_JUMP_REFUSALS {
                    c.has_reference = false;
                    c.jump_refusals = 0;
                }
                return Err(ControlError::MeasurementJump {
                    state: states[i],
                    t,
                    value: x[i],
                    predicted,
                    limit,
                });
            }
        }
        Ok(())
    }

    /// The time rules of a step (module docs, "Time"): the missed samples of a
    /// continuous-time step, or the error.
    fn check_time(&self, t: f64) -> Result<u64, ControlError> {
        if !t.is_finite() {
            return Err(ControlError::NonFiniteTime { t });
        }
        if t < self.last_t {
            return Err(ControlError::TimeWentBack {
                from: self.last_t,
                to: t,
            });
        }
        let period = self.sample_time;
        if self.estimator.is_sampled() {
            let expected = if self.stepped {
                self.last_t + period
            } else {
                self.last_t
            };
            // A relative tolerance on T, and a few rounding units of t for times that are
            // sums of T.
            let tolerance = SAMPLE_TOLERANCE * period + 4.0 * f64::EPSILON * t.abs();
            if (t - expected).abs() <= tolerance {
                Ok(0)
            } else if t > expected {
                Err(ControlError::SampleSkipped { expected, got: t })
            } else {
                Err(ControlError::OffSample { expected, got: t })
            }
        } else {
            let periods = ((t - self.last_t) / period).round();
            Ok(if periods >= 2.0 {
                periods as u64 - 1
            } else {
                0
            })
        }
    }
}

/// [`required_input`] of a robust row: the input that helps most moves each `u_j` by the
/// sign of `c_j`, with the gain `(|c_j| - r_j)^+` it is sure of.
fn robust_required_input(row: &crate::decide::cascade::RobustRow) -> f64 {
    let deficit = row.mu - row.phi0;
    if deficit.is_nan() || deficit <= 0.0 {
        return 0.0;
    }
    let gain = row
        .center
        .iter()
        .zip(&row.radius)
        .map(|(c, r)| (c.abs() - r).max(0.0).powi(2))
        .sum::<f64>()
        .sqrt();
    if gain > 0.0 {
        deficit / gain
    } else {
        f64::INFINITY
    }
}

/// `(mu - phi_0)^+ / |phi_1|`: the smallest input norm at which `row` alone holds (`+inf`
/// where `phi_1 = 0` and `u = 0` does not satisfy it).
fn required_input(row: &crate::decide::cascade::DrcbfRow) -> f64 {
    let deficit = row.mu - row.phi0;
    if deficit <= 0.0 {
        return 0.0;
    }
    let gain = row.phi1.iter().map(|v| v * v).sum::<f64>().sqrt();
    if gain == 0.0 {
        f64::INFINITY
    } else {
        deficit / gain
    }
}

/// The state has the model's dimension and is finite (else the error names the state).
fn check_state(model: &Model, x: &[f64]) -> Result<(), ControlError> {
    if x.len() != model.state_dim() {
        return Err(ControlError::StateDimension {
            model: model.name,
            got: x.len(),
            want: model.state_dim(),
        });
    }
    if let Some((s, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(ControlError::NonFiniteState {
            state: model.states[s],
            value,
        });
    }
    Ok(())
}
