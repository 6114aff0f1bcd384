//! Controllers: sources of disturbance information (§2.9) and the DRCBF QP step (21).
//!
//! At every sample the [`Controller`]
//!
//! 1. takes the disturbance information from its source: nothing (nominal), the
//!    Assumption-1 worst case, or the observers' saturated estimates and bounds (12)-(13);
//! 2. splits every barrier (7) and bounds the estimation error (19) in one expansion;
//! 3. builds each barrier's DRCBF row (20) with its eta cascade;
//! 4. adds the CLF row with slack, optional input bounds, and solves
//!
//! ```text
//! min_(u, delta)  1/2 |u - u_ref|^2 + m/2 delta^2                               (21)
//! s.t.  phi_0,k + phi_1,k u - mu_k >= 0     for every barrier k
//!       gain . u - delta <= bound            (the CLF row)
//!       u_min <= u <= u_max                  (if given)
//! ```
//!
//! with `u_ref = 0` for the DRCBF QP and the user's nominal input in the safety-filter
//! mode (no CLF row); 5. advances the observers (sampled mode). A failed solve is a
//! typed outcome; the [`Fallback`] setting says what input is applied then, and the
//! input is never NaN. After construction a step allocates nothing.

use crate::System;
use crate::decide::cascade::{BarrierError, Cascade, DrcbfRow};
use crate::decide::clf::{Clf, ClfError, ClfRow};
use crate::decide::qp::clarabel::ClarabelQp;
use crate::decide::qp::{QpData, QpError, QpReport, QpSettings, QpSolver, RowSet};
use crate::derive::{Derivation, DeriveError, EvaluationError};
use crate::estimate::bound::{BoundError, BoundMethod, ChannelEstimator};
use crate::estimate::observer::{
    DiscreteObserver, DisturbanceObserver, Observer, ObserverError, ObserverGains,
};
use crate::estimate::{Estimates, SourceKind};

/// Settings of the observer of one disturbance channel.
#[derive(Clone, Debug, PartialEq)]
pub struct ObserverChannel {
    /// Observer gains (order `q` = number of gains).
    pub gains: ObserverGains,
    /// Assumption-1 bounds `delta_0..delta_K` (`K >= q`).
    pub delta: Vec<f64>,
    /// Which estimation-error bound to use.
    pub method: BoundMethod,
}

/// How the observers advance between samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObserverUpdate {
    /// Exact zero-order-hold discretisation at the sample time, advanced at the end of
    /// [`Controller::step`] with the channel state and nominal rate of that sample held
    /// over the sample. Simple, but the held channel state biases the estimate by about
    /// `L d T / 2` (for the UAV observer at `T = 1 ms`: 0.1 on `d`, 2.4 on `d'`).
    ZeroOrderHold,
    /// Exact discretisation with the channel state and nominal rate linear between two
    /// samples (first-order hold), advanced at the start of the next
    /// [`Controller::step`] once the new state is measured. Exact when they are linear
    /// over the sample; the recommended sampled mode.
    FirstOrderHold,
    /// Continuous time (9): the caller integrates the observer states with the plant
    /// ([`Controller::observer_rate`]), as the simulator does.
    Continuous,
}

/// Where the controller's disturbance information comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// Ignore the disturbance.
    Nominal,
    /// Assumption-1 worst case: `delta[c]` lists `delta_{c,0..K}` of channel `c`.
    WorstCase {
        /// Bounds per channel.
        delta: Vec<Vec<f64>>,
    },
    /// Disturbance observers, one per channel.
    Observer {
        /// Settings per channel.
        channels: Vec<ObserverChannel>,
        /// How the observers advance.
        update: ObserverUpdate,
    },
}

impl Source {
    /// The kind of the source.
    pub fn kind(&self) -> SourceKind {
        match self {
            Source::Nominal => SourceKind::Nominal,
            Source::WorstCase { .. } => SourceKind::WorstCase,
            Source::Observer { .. } => SourceKind::Observer,
        }
    }
}

/// What the controller applies when the QP fails.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fallback {
    /// Return the error; the caller decides.
    Error,
    /// Apply the previous input (zero before the first solved step).
    HoldLast,
    /// The safest input: minimise `1/2 |u|^2 + 10^6/2 s^2` subject to every barrier row
    /// relaxed by one common slack `s` (and the input bounds): the input that violates the
    /// barrier rows least, always feasible.
    Safest,
}

/// What the QP minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Objective {
    /// The DRCBF QP (21): `1/2 |u|^2 + m/2 delta^2` with the CLF row.
    Drcbf,
    /// A safety filter: `1/2 |u - u_ref|^2` subject to the barrier rows only (no CLF).
    SafetyFilter,
}

/// Settings of a [`Controller`].
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerSettings {
    /// Cascade poles `p_1..p_r` for each barrier (in declaration order).
    pub cascade_poles: Vec<Vec<f64>>,
    /// Slack weight `m` of the CLF row.
    pub slack_weight: f64,
    /// Input bounds `(u_min, u_max)`, if any.
    pub input_bounds: Option<(Vec<f64>, Vec<f64>)>,
    /// Sample time `T` in seconds.
    pub sample_time: f64,
    /// What to apply when the QP fails.
    pub fallback: Fallback,
    /// What the QP minimises.
    pub objective: Objective,
    /// QP solver settings.
    pub qp: QpSettings,
}

impl ControllerSettings {
    /// Settings with the same cascade pole `p` at every level of every barrier, the given
    /// relative degrees, slack weight `m`, sample time `T`, no input bounds, the DRCBF
    /// objective and the safest-input fallback.
    ///
    /// ```
    /// use drcbf_core::decide::controller::ControllerSettings;
    /// let s = ControllerSettings::uniform(4.0, &[2, 2], 0.01, 1e-3);
    /// assert_eq!(s.cascade_poles, vec![vec![4.0, 4.0], vec![4.0, 4.0]]);
    /// ```
    pub fn uniform(
        pole: f64,
        relative_degrees: &[usize],
        slack_weight: f64,
        sample_time: f64,
    ) -> Self {
        ControllerSettings {
            cascade_poles: relative_degrees.iter().map(|&r| vec![pole; r]).collect(),
            slack_weight,
            input_bounds: None,
            sample_time,
            fallback: Fallback::Safest,
            objective: Objective::Drcbf,
            qp: QpSettings::default(),
        }
    }
}

/// Errors of the controller.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A setting is out of range; `field` names it.
    #[error("controller setting `{field}`: {reason}")]
    Setting {
        /// The setting.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// `step` was called before `start`.
    #[error("the controller was not started: call `start(t0, x0)` first")]
    NotStarted,
    /// The derivative split failed.
    #[error(transparent)]
    Derive(#[from] DeriveError),
    /// A barrier's cascade failed (including Theorem 2's start condition).
    #[error(transparent)]
    Barrier(#[from] BarrierError),
    /// The CLF row failed.
    #[error(transparent)]
    Clf(#[from] ClfError),
    /// An estimation-error bound failed.
    #[error(transparent)]
    Bound(#[from] BoundError),
    /// An observer failed.
    #[error(transparent)]
    Observer(#[from] ObserverError),
    /// The QP could not be set up (dimensions, non-finite data).
    #[error("QP set-up: {0}")]
    QpSetup(#[from] QpError),
    /// The QP failed and the fallback is [`Fallback::Error`] (or the fallback failed).
    #[error("QP at t = {t}: {source} (rows: {rows})")]
    Qp {
        /// The sample time of the failure.
        t: f64,
        /// The solver's error.
        source: QpError,
        /// The rows involved, named (barriers, `clf`, `u_min[j]`, `u_max[j]`).
        rows: String,
    },
}

/// How a step's input was obtained.
#[derive(Clone, Debug, PartialEq)]
pub enum StepStatus {
    /// The QP was solved.
    Solved,
    /// The QP failed; the fallback input was applied.
    Fallback {
        /// The solver's error.
        error: QpError,
        /// The rule that produced the input.
        rule: Fallback,
    },
}

/// Diagnostics of one barrier at a step.
#[derive(Clone, Debug, PartialEq)]
pub struct BarrierReport {
    /// Barrier value `b(x)`.
    pub b: f64,
    /// The DRCBF row (20).
    pub row: DrcbfRow,
    /// `phi_0 + phi_1 u - mu` at the applied input (`>= 0` when the row holds).
    pub residual: f64,
    /// Whether the row is active at the solution.
    pub active: bool,
    /// How strongly the input acts on the barrier at this state
    /// ([`crate::derive::Split::input_authority`]): near 0 at a singular configuration,
    /// where the row no longer constrains `u`.
    pub input_authority: f64,
}

/// The outcome of one control step.
#[derive(Clone, Debug, PartialEq)]
pub struct StepResult {
    /// Sample time.
    pub t: f64,
    /// The input to apply (finite).
    pub u: Vec<f64>,
    /// The CLF slack `delta` (0 without a CLF).
    pub slack: f64,
    /// How the input was obtained.
    pub status: StepStatus,
    /// Per barrier: value, row, residual, activity.
    pub barriers: Vec<BarrierReport>,
    /// The CLF row, if the QP has one.
    pub clf: Option<ClfRow>,
    /// The disturbance information used in the barrier rows (saturated estimates and
    /// bounds for the observer source).
    pub estimates: Estimates,
    /// The information handed to the CLF (raw estimates for the observer source).
    pub clf_estimates: Estimates,
    /// Active QP rows.
    pub active: RowSet,
    /// The solver's report, when solved.
    pub qp: Option<QpReport>,
}

enum SourceState {
    Nominal,
    WorstCase {
        delta: Vec<Vec<f64>>,
    },
    Observer {
        channels: Vec<ChannelEstimator<DisturbanceObserver>>,
        discrete: Option<Vec<DiscreteObserver>>,
        /// First-order hold: per channel, the channel state and the nominal rate at the
        /// previous sample (with the input applied since), once a step has been taken.
        held: Option<Vec<(f64, f64)>>,
        w_sat: Vec<f64>,
        eps_sat: Vec<f64>,
    },
}

/// A DRCBF controller for a declared system.
pub struct Controller<Sys: System> {
    sys: Sys,
    derivation: Derivation<Sys>,
    cascades: Vec<Cascade>,
    source: SourceState,
    kind: SourceKind,
    clf: Option<Box<dyn Clf<Sys>>>,
    settings: ControllerSettings,
    solver: Box<dyn QpSolver>,
    data: QpData,
    z: Vec<f64>,
    safest: Box<dyn QpSolver>,
    safest_data: QpData,
    safest_z: Vec<f64>,
    t0: Option<f64>,
    last_u: Vec<f64>,
    rate: Vec<f64>,
    scratch: Vec<f64>,
    result: StepResult,
}

impl<Sys: System> core::fmt::Debug for Controller<Sys> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Controller")
            .field("model", &Sys::MODEL.name)
            .field("source", &self.kind)
            .field("settings", &self.settings)
            .field("last", &self.result)
            .finish()
    }
}

fn setting(field: impl Into<String>, reason: impl Into<String>) -> ControlError {
    ControlError::Setting {
        field: field.into(),
        reason: reason.into(),
    }
}

const SAFEST_WEIGHT: f64 = 1e6;

impl<Sys: System> Controller<Sys> {
    /// Builds the controller: derivation, cascades, observers and bounds, QP solvers.
    ///
    /// `clf` is required for [`Objective::Drcbf`] and ignored by the safety filter.
    pub fn new(
        sys: Sys,
        source: Source,
        clf: Option<Box<dyn Clf<Sys>>>,
        settings: ControllerSettings,
    ) -> Result<Self, ControlError> {
        let qp = settings.qp;
        Self::with_solvers(sys, source, clf, settings, move |n_vars, n_rows| {
            Ok(Box::new(ClarabelQp::new(n_vars, n_rows, qp)?) as Box<dyn QpSolver>)
        })
    }

    /// Like [`Controller::new`] with the QP back-end chosen by the caller: `make(n_vars,
    /// n_rows)` builds a solver for problems of that size. It is called twice: for the
    /// QP (21) and for the safest-input QP of [`Fallback::Safest`].
    pub fn with_solvers(
        sys: Sys,
        source: Source,
        clf: Option<Box<dyn Clf<Sys>>>,
        settings: ControllerSettings,
        mut make: impl FnMut(usize, usize) -> Result<Box<dyn QpSolver>, QpError>,
    ) -> Result<Self, ControlError> {
        let model = Sys::MODEL;
        let m = model.input_dim();
        let p = model.barriers.len();
        if !(settings.sample_time.is_finite() && settings.sample_time > 0.0) {
            return Err(setting(
                "sample_time",
                format!("{} must be finite and > 0", settings.sample_time),
            ));
        }
        if !(settings.slack_weight.is_finite() && settings.slack_weight > 0.0) {
            return Err(setting(
                "slack_weight",
                format!("{} must be finite and > 0", settings.slack_weight),
            ));
        }
        if settings.objective == Objective::Drcbf && clf.is_none() {
            return Err(setting(
                "clf",
                "the DRCBF objective needs a CLF (or use Objective::SafetyFilter)",
            ));
        }
        let derivation = Derivation::new(&sys)?;
        if settings.cascade_poles.len() != p {
            return Err(setting(
                "cascade_poles",
                format!(
                    "{} pole lists for {p} barriers",
                    settings.cascade_poles.len()
                ),
            ));
        }
        let mut cascades = Vec::with_capacity(p);
        for (k, poles) in settings.cascade_poles.iter().enumerate() {
            let st = derivation.structure(k);
            if poles.len() != st.relative_degree {
                return Err(BarrierError::PoleCount {
                    barrier: st.name,
                    relative_degree: st.relative_degree,
                    poles: poles.len(),
                }
                .into());
            }
            cascades.push(Cascade::from_poles(st.name, poles)?);
        }
        if let Some((lo, hi)) = &settings.input_bounds {
            if lo.len() != m || hi.len() != m {
                return Err(setting(
                    "input_bounds",
                    format!("need {m} lower and {m} upper bounds"),
                ));
            }
            for j in 0..m {
                if lo[j].is_nan() || hi[j].is_nan() || lo[j] > hi[j] {
                    return Err(setting(
                        format!("input_bounds[{}]", model.inputs[j]),
                        format!("[{}, {}] is not an interval", lo[j], hi[j]),
                    ));
                }
            }
        }
        let channels = model.disturbances.len();
        let required = derivation.required_orders();
        let orders = required.iter().copied().max().unwrap_or(0).max(1);
        let (state, clf_orders) = match source.clone() {
            Source::Nominal => (SourceState::Nominal, 1),
            Source::WorstCase { delta } => {
                check_channel_count(delta.len(), channels)?;
                for (c, d) in delta.iter().enumerate() {
                    check_deltas(model.disturbances[c].name, d, required[c].max(1))?;
                }
                let longest = delta.iter().map(Vec::len).max().unwrap_or(1);
                (SourceState::WorstCase { delta }, longest.max(1))
            }
            Source::Observer {
                channels: settings_c,
                update,
            } => {
                check_channel_count(settings_c.len(), channels)?;
                let mut estimators = Vec::with_capacity(channels);
                let mut discrete = Vec::with_capacity(channels);
                let mut q_max = 1;
                for (c, ch) in settings_c.into_iter().enumerate() {
                    let name = model.disturbances[c].name;
                    check_deltas(name, &ch.delta, required[c].max(ch.gains.order() + 1))?;
                    q_max = q_max.max(ch.gains.order());
                    if update != ObserverUpdate::Continuous {
                        discrete.push(DiscreteObserver::new(
                            ch.gains.clone(),
                            settings.sample_time,
                        )?);
                    }
                    estimators.push(ChannelEstimator::new(
                        name,
                        DisturbanceObserver::new(ch.gains),
                        &ch.delta,
                        ch.method,
                    )?);
                }
                (
                    SourceState::Observer {
                        channels: estimators,
                        discrete: (update != ObserverUpdate::Continuous).then_some(discrete),
                        held: (update == ObserverUpdate::FirstOrderHold)
                            .then(|| vec![(f64::NAN, f64::NAN); channels]),
                        w_sat: vec![0.0; orders],
                        eps_sat: vec![0.0; orders],
                    },
                    q_max,
                )
            }
        };
        let use_clf = settings.objective == Objective::Drcbf;
        let n_vars = m + usize::from(use_clf);
        let bound_rows = if settings.input_bounds.is_some() {
            2 * m
        } else {
            0
        };
        let n_rows = p + usize::from(use_clf) + bound_rows;
        let solver = make(n_vars, n_rows.max(1))?;
        if solver.dimensions() != (n_vars, n_rows.max(1)) {
            return Err(setting(
                "qp solver",
                format!(
                    "built for {:?}, the QP is {:?}",
                    solver.dimensions(),
                    (n_vars, n_rows.max(1))
                ),
            ));
        }
        let mut data = QpData::new(n_vars, n_rows.max(1))?;
        let mut diag = vec![1.0; n_vars];
        if use_clf {
            diag[m] = settings.slack_weight;
        }
        data.set_hessian_diagonal(&diag)?;
        let safest = make(m + 1, (p + bound_rows).max(1))?;
        if safest.dimensions() != (m + 1, (p + bound_rows).max(1)) {
            return Err(setting(
                "qp solver",
                format!(
                    "built for {:?}, the safest-input QP is {:?}",
                    safest.dimensions(),
                    (m + 1, (p + bound_rows).max(1))
                ),
            ));
        }
        let mut safest_data = QpData::new(m + 1, (p + bound_rows).max(1))?;
        let mut diag = vec![1.0; m + 1];
        diag[m] = SAFEST_WEIGHT;
        safest_data.set_hessian_diagonal(&diag)?;
        let result = StepResult {
            t: 0.0,
            u: vec![0.0; m],
            slack: 0.0,
            status: StepStatus::Solved,
            barriers: (0..p)
                .map(|_| BarrierReport {
                    b: 0.0,
                    row: DrcbfRow::new(m),
                    residual: 0.0,
                    active: false,
                    input_authority: 0.0,
                })
                .collect(),
            clf: use_clf.then(|| ClfRow::new(m)),
            estimates: Estimates::new(channels, orders),
            clf_estimates: Estimates::new(channels, clf_orders),
            active: RowSet::default(),
            qp: None,
        };
        Ok(Controller {
            derivation,
            cascades,
            source: state,
            kind: source.kind(),
            clf: if use_clf { clf } else { None },
            solver,
            data,
            z: vec![0.0; n_vars],
            safest,
            safest_data,
            safest_z: vec![0.0; m + 1],
            t0: None,
            last_u: vec![0.0; m],
            rate: vec![0.0; model.state_dim()],
            scratch: vec![0.0; model.input_entries.len()],
            result,
            settings,
            sys,
        })
    }

    /// The controlled system (its parameters).
    pub fn system(&self) -> &Sys {
        &self.sys
    }

    /// The derivation engine (structure of every barrier).
    pub fn derivation(&self) -> &Derivation<Sys> {
        &self.derivation
    }

    /// The kind of disturbance information used.
    pub fn source(&self) -> SourceKind {
        self.kind
    }

    /// The settings.
    pub fn settings(&self) -> &ControllerSettings {
        &self.settings
    }

    /// The result of the last step.
    pub fn last(&self) -> &StepResult {
        &self.result
    }

    /// Starts the controller at time `t0` in state `x0`: resets the observers to
    /// `w_hat(0) = 0` and checks Theorem 2's start condition for every barrier.
    ///
    /// The controller is started even if the check fails; the error names the barrier
    /// and the level of the cascade that fails.
    pub fn start(&mut self, t0: f64, x0: &[f64]) -> Result<(), ControlError> {
        let model = Sys::MODEL;
        check_state::<Sys>(x0)?;
        if let SourceState::Observer { channels, held, .. } = &mut self.source {
            for (c, ch) in channels.iter_mut().enumerate() {
                ch.reset(x0[model.disturbances[c].state]);
            }
            if let Some(held) = held {
                held.iter_mut().for_each(|h| *h = (f64::NAN, f64::NAN));
            }
        }
        self.t0 = Some(t0);
        self.last_u.iter_mut().for_each(|v| *v = 0.0);
        self.fill_information(t0, x0)?;
        let splits = self
            .derivation
            .evaluate_all(&self.sys, x0, &self.result.estimates)?;
        for (cascade, split) in self.cascades.iter().zip(splits) {
            cascade.check_start(split)?;
        }
        Ok(())
    }

    /// Fills the barrier-side and CLF-side disturbance information at time `t`.
    fn fill_information(&mut self, t: f64, x: &[f64]) -> Result<(), ControlError> {
        let model = Sys::MODEL;
        let t0 = self.t0.ok_or(ControlError::NotStarted)?;
        let est = &mut self.result.estimates;
        let clf_est = &mut self.result.clf_estimates;
        match &mut self.source {
            SourceState::Nominal => {
                est.clear();
                clf_est.clear();
            }
            SourceState::WorstCase { delta } => {
                for (c, d) in delta.iter().enumerate() {
                    for j in 0..est.orders() {
                        est.set(c, j, 0.0, d.get(j).copied().unwrap_or(0.0));
                    }
                    for j in 0..clf_est.orders() {
                        clf_est.set(c, j, 0.0, d.get(j).copied().unwrap_or(0.0));
                    }
                }
            }
            SourceState::Observer {
                channels,
                w_sat,
                eps_sat,
                ..
            } => {
                for (c, ch) in channels.iter_mut().enumerate() {
                    let xi = x[model.disturbances[c].state];
                    let needed = est.orders().min(ch.deltas().len());
                    ch.fill(xi, t - t0, &mut w_sat[..needed], &mut eps_sat[..needed])?;
                    for j in 0..est.orders() {
                        let (w, e) = if j < needed {
                            (w_sat[j], eps_sat[j])
                        } else {
                            (0.0, 0.0)
                        };
                        est.set(c, j, w, e);
                    }
                    let (raw, raw_eps) = (ch.raw_estimate(), ch.raw_bound());
                    for j in 0..clf_est.orders() {
                        clf_est.set(
                            c,
                            j,
                            raw.get(j).copied().unwrap_or(0.0),
                            raw_eps.get(j).copied().unwrap_or(0.0),
                        );
                    }
                }
            }
        }
        Ok(())
    }

    /// One DRCBF step at sample time `t` in state `x` (the QP (21) with `u_ref = 0`).
    pub fn step(&mut self, t: f64, x: &[f64]) -> Result<&StepResult, ControlError> {
        self.step_inner(t, x, None)
    }

    /// One safety-filter step: the input closest to `u_ref` that satisfies every barrier
    /// row (with [`Objective::SafetyFilter`]); with [`Objective::Drcbf`] the cost is
    /// `1/2 |u - u_ref|^2 + m/2 delta^2`.
    pub fn step_with_reference(
        &mut self,
        t: f64,
        x: &[f64],
        u_ref: &[f64],
    ) -> Result<&StepResult, ControlError> {
        let m = Sys::MODEL.input_dim();
        if u_ref.len() != m {
            return Err(setting(
                "u_ref",
                format!("{} entries for {m} inputs", u_ref.len()),
            ));
        }
        if let Some(j) = u_ref.iter().position(|v| !v.is_finite()) {
            return Err(setting(
                format!("u_ref[{}]", Sys::MODEL.inputs[j]),
                "is not finite",
            ));
        }
        self.step_inner(t, x, Some(u_ref))
    }

    fn step_inner(
        &mut self,
        t: f64,
        x: &[f64],
        u_ref: Option<&[f64]>,
    ) -> Result<&StepResult, ControlError> {
        let model = Sys::MODEL;
        let m = model.input_dim();
        if self.t0.is_none() {
            return Err(ControlError::NotStarted);
        }
        check_state::<Sys>(x)?;
        self.catch_up_sampled(x);
        self.fill_information(t, x)?;
        let splits = self
            .derivation
            .evaluate_all(&self.sys, x, &self.result.estimates)?;
        let p = splits.len();
        for (k, (cascade, split)) in self.cascades.iter().zip(splits).enumerate() {
            let report = &mut self.result.barriers[k];
            report.b = split.b;
            report.input_authority = split.input_authority;
            cascade.row(split, &mut report.row)?;
        }
        // QP data: barrier rows -phi_1 u <= phi_0 - mu.
        let mut coeffs = [0.0; crate::decide::qp::MAX_ROWS];
        let n_vars = self.data.n_vars();
        for k in 0..p {
            let row = &self.result.barriers[k].row;
            for (dst, src) in coeffs[..m].iter_mut().zip(&row.phi1) {
                *dst = -src;
            }
            coeffs[m..n_vars].iter_mut().for_each(|v| *v = 0.0);
            self.data.set_row(k, &coeffs[..n_vars], row.phi0 - row.mu)?;
        }
        let mut next = p;
        if let (Some(clf), Some(clf_row)) = (self.clf.as_mut(), self.result.clf.as_mut()) {
            clf.row(&self.sys, x, self.kind, &self.result.clf_estimates, clf_row)?;
            coeffs[..m].copy_from_slice(&clf_row.gain);
            coeffs[m] = -1.0;
            self.data.set_row(next, &coeffs[..n_vars], clf_row.bound)?;
            next += 1;
        }
        if let Some((lo, hi)) = &self.settings.input_bounds {
            for j in 0..m {
                coeffs[..n_vars].iter_mut().for_each(|v| *v = 0.0);
                coeffs[j] = 1.0;
                self.data.set_row(next + 2 * j, &coeffs[..n_vars], hi[j])?;
                coeffs[j] = -1.0;
                self.data
                    .set_row(next + 2 * j + 1, &coeffs[..n_vars], -lo[j])?;
            }
        }
        let linear = self.data.linear_mut();
        linear.iter_mut().for_each(|v| *v = 0.0);
        if let Some(u_ref) = u_ref {
            for (dst, src) in linear.iter_mut().zip(u_ref) {
                *dst = -src;
            }
        }
        self.result.t = t;
        match self.solver.solve(&self.data, &mut self.z) {
            Ok(report) => {
                self.result.u.copy_from_slice(&self.z[..m]);
                self.result.slack = if n_vars > m { self.z[m] } else { 0.0 };
                self.result.status = StepStatus::Solved;
                self.result.active = report.active;
                self.result.qp = Some(report);
            }
            Err(error) => {
                self.result.qp = None;
                self.result.active = RowSet::default();
                self.result.slack = 0.0;
                match self.settings.fallback {
                    Fallback::Error => {
                        let rows = self.describe_rows(&error);
                        return Err(ControlError::Qp {
                            t,
                            source: error,
                            rows,
                        });
                    }
                    Fallback::HoldLast => self.result.u.copy_from_slice(&self.last_u),
                    Fallback::Safest => {
                        // If even the always-feasible relaxation fails, report the
                        // original failure: it is the one the caller can act on.
                        if self.solve_safest().is_err() {
                            let rows = self.describe_rows(&error);
                            return Err(ControlError::Qp {
                                t,
                                source: error,
                                rows,
                            });
                        }
                        self.result.u.copy_from_slice(&self.safest_z[..m]);
                    }
                }
                self.result.status = StepStatus::Fallback {
                    error,
                    rule: self.settings.fallback,
                };
            }
        }
        for (k, report) in self.result.barriers.iter_mut().enumerate() {
            report.residual = report.row.residual(&self.result.u);
            report.active = self.result.active.contains(k);
        }
        self.last_u.copy_from_slice(&self.result.u);
        self.advance_sampled(x)?;
        Ok(&self.result)
    }

    /// The safest-input QP of [`Fallback::Safest`].
    fn solve_safest(&mut self) -> Result<(), QpError> {
        let m = Sys::MODEL.input_dim();
        let mut coeffs = [0.0; crate::decide::qp::MAX_ROWS];
        let p = self.result.barriers.len();
        for k in 0..p {
            let row = &self.result.barriers[k].row;
            for (dst, src) in coeffs[..m].iter_mut().zip(&row.phi1) {
                *dst = -src;
            }
            coeffs[m] = -1.0;
            self.safest_data
                .set_row(k, &coeffs[..m + 1], row.phi0 - row.mu)?;
        }
        if let Some((lo, hi)) = &self.settings.input_bounds {
            for j in 0..m {
                coeffs[..m + 1].iter_mut().for_each(|v| *v = 0.0);
                coeffs[j] = 1.0;
                self.safest_data
                    .set_row(p + 2 * j, &coeffs[..m + 1], hi[j])?;
                coeffs[j] = -1.0;
                self.safest_data
                    .set_row(p + 2 * j + 1, &coeffs[..m + 1], -lo[j])?;
            }
        }
        self.safest
            .solve(&self.safest_data, &mut self.safest_z)
            .map(|_| ())
    }

    /// Names the rows of an infeasibility certificate (allocates: error path only).
    fn describe_rows(&self, error: &QpError) -> String {
        let model = Sys::MODEL;
        let QpError::PrimalInfeasible { rows } = error else {
            return "-".into();
        };
        let p = model.barriers.len();
        let clf = usize::from(self.result.clf.is_some());
        rows.iter()
            .map(|r| {
                if r < p {
                    format!("barrier `{}`", model.barriers[r].name)
                } else if r < p + clf {
                    "clf".into()
                } else {
                    let j = (r - p - clf) / 2;
                    let side = if (r - p - clf) % 2 == 0 {
                        "u_max"
                    } else {
                        "u_min"
                    };
                    format!("{side}[{}]", model.inputs.get(j).copied().unwrap_or("?"))
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Zero-order hold: advances the sampled observers over the coming sample with the
    /// input just computed. First-order hold: stores the end point of the sample.
    fn advance_sampled(&mut self, x: &[f64]) -> Result<(), ControlError> {
        let model = Sys::MODEL;
        let SourceState::Observer {
            channels,
            discrete: Some(discrete),
            held,
            ..
        } = &mut self.source
        else {
            return Ok(());
        };
        self.sys
            .nominal_rate(x, &self.result.u, &mut self.rate, &mut self.scratch);
        for (c, (ch, d)) in channels.iter_mut().zip(discrete.iter_mut()).enumerate() {
            let s = model.disturbances[c].state;
            match held {
                Some(held) => held[c] = (x[s], self.rate[s]),
                None => {
                    d.xi_mut().copy_from_slice(ch.observer().xi());
                    d.step(x[s], self.rate[s]);
                    ch.observer_mut().xi_mut().copy_from_slice(d.xi());
                }
            }
        }
        Ok(())
    }

    /// First-order hold: advances the sampled observers over the sample that just ended,
    /// from the stored start point to the state `x` measured now.
    fn catch_up_sampled(&mut self, x: &[f64]) {
        let model = Sys::MODEL;
        let SourceState::Observer {
            channels,
            discrete: Some(discrete),
            held: Some(held),
            ..
        } = &mut self.source
        else {
            return;
        };
        // The input held over the sample that just ended is `last_u`.
        self.sys
            .nominal_rate(x, &self.last_u, &mut self.rate, &mut self.scratch);
        for (c, (ch, d)) in channels.iter_mut().zip(discrete.iter_mut()).enumerate() {
            let s = model.disturbances[c].state;
            let (x0, nu0) = held[c];
            if x0.is_nan() {
                continue;
            }
            d.xi_mut().copy_from_slice(ch.observer().xi());
            d.step_first_order_hold(x0, x[s], nu0, self.rate[s]);
            ch.observer_mut().xi_mut().copy_from_slice(d.xi());
        }
    }

    /// Whether the caller integrates the observer states ([`ObserverUpdate::Continuous`]).
    pub fn integrates_observer(&self) -> bool {
        matches!(self.source, SourceState::Observer { discrete: None, .. })
    }

    /// Number of observer states (0 unless the source is the observer).
    pub fn observer_dim(&self) -> usize {
        match &self.source {
            SourceState::Observer { channels, .. } => {
                channels.iter().map(|c| c.observer().order()).sum()
            }
            _ => 0,
        }
    }

    /// Copies the observer states `xi` of every channel into `out`.
    pub fn observer_state(&self, out: &mut [f64]) {
        if let SourceState::Observer { channels, .. } = &self.source {
            let mut at = 0;
            for ch in channels {
                let xi = ch.observer().xi();
                if let Some(dst) = out.get_mut(at..at + xi.len()) {
                    dst.copy_from_slice(xi);
                }
                at += xi.len();
            }
        }
    }

    /// Sets the observer states from `xi` (as laid out by [`Self::observer_state`]).
    pub fn set_observer_state(&mut self, xi: &[f64]) {
        if let SourceState::Observer { channels, .. } = &mut self.source {
            let mut at = 0;
            for ch in channels.iter_mut() {
                let dst = ch.observer_mut().xi_mut();
                let q = dst.len();
                if let Some(src) = xi.get(at..at + q) {
                    dst.copy_from_slice(src);
                }
                at += q;
            }
        }
    }

    /// The continuous-time observer rates (9) `xi' ` at plant state `x`, input `u` and
    /// observer state `xi`, for integration alongside the plant.
    pub fn observer_rate(
        &mut self,
        x: &[f64],
        u: &[f64],
        xi: &[f64],
        xi_dot: &mut [f64],
    ) -> Result<(), ControlError> {
        let model = Sys::MODEL;
        let SourceState::Observer { channels, .. } = &self.source else {
            return Ok(());
        };
        self.sys
            .nominal_rate(x, u, &mut self.rate, &mut self.scratch);
        let mut at = 0;
        for (c, ch) in channels.iter().enumerate() {
            let q = ch.observer().order();
            let s = model.disturbances[c].state;
            let (Some(src), Some(dst)) = (xi.get(at..at + q), xi_dot.get_mut(at..at + q)) else {
                return Err(setting("xi", "observer state slice too short"));
            };
            ch.observer().rate_with(src, x[s], self.rate[s], dst)?;
            at += q;
        }
        Ok(())
    }
}

/// The state has the model's dimension and is finite (else the error names the state).
fn check_state<Sys: System>(x: &[f64]) -> Result<(), ControlError> {
    let model = Sys::MODEL;
    if x.len() != model.state_dim() {
        return Err(DeriveError::from(EvaluationError::StateDimension {
            model: model.name,
            got: x.len(),
            want: model.state_dim(),
        })
        .into());
    }
    if let Some((s, &v)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(DeriveError::from(EvaluationError::NonFiniteState {
            state: model.states[s],
            value: v,
        })
        .into());
    }
    Ok(())
}

fn check_channel_count(given: usize, channels: usize) -> Result<(), ControlError> {
    if given != channels {
        return Err(setting(
            "source",
            format!("{given} channel settings for {channels} disturbances"),
        ));
    }
    Ok(())
}

fn check_deltas(channel: &str, delta: &[f64], needed: usize) -> Result<(), ControlError> {
    if delta.len() < needed {
        return Err(setting(
            format!("delta[{channel}]"),
            format!(
                "a bound on derivative order {} is needed, {} given",
                needed - 1,
                delta.len()
            ),
        ));
    }
    for (j, &d) in delta.iter().enumerate() {
        if !(d.is_finite() && d > 0.0) {
            return Err(setting(
                format!("delta[{channel}][{j}]"),
                format!("{d} must be finite and > 0"),
            ));
        }
    }
    Ok(())
}
