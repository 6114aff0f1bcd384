//! The validating builder of a [`Controller`]: names, not indices; defaults for what has
//! a sensible one; every error typed and naming its barrier, channel, input or field.

use super::checks::{CheckState, MeasurementChecks};
use super::error::{BuildError, Field};
use super::problem::{Problem, SolverFactory};
use super::report::{BarrierReport, StepCounts, StepResult, StepStatus};
use super::warning::{self, DEFAULT_START_AUTHORITY};
use super::{Controller, Fallback, OnAlarm};
use crate::System;
use crate::decide::cascade::{Cascade, DrcbfRow, RobustRow};
use crate::decide::clf::{Clf, ClfRow};
use crate::decide::qp::{QpBackend, QpSettings, QpSolver, RowSet, make_solver};
use crate::derive::Derivation;
use crate::estimate::{ChannelInput, ChannelSpec, Estimator, ObserverUpdate, SourceKind};
use crate::model::{Barrier, Channel, Input, State};

/// The default cascade pole: every level of a barrier without poles of its own gets
/// `p = 1` (so `eta_i = (d/dt + 1) eta_(i-1)`); change it with
/// [`ControllerBuilder::default_pole`].
pub const DEFAULT_CASCADE_POLE: f64 = 1.0;

/// The default control sample time `T` (s).
pub const DEFAULT_SAMPLE_TIME: f64 = 1e-3;

/// What the QP (21) minimises, as [`ControllerBuilder::drcbf`] and
/// [`ControllerBuilder::safety_filter`] set it. Each variant carries what it needs, so a
/// DRCBF objective without a CLF cannot be written.
enum Objective<Sys: System> {
    /// A safety filter: `1/2 |u - u_ref|^2` subject to the barrier rows (and the input
    /// bounds); `u_ref` comes from [`Controller::step_with_reference`] (0 otherwise).
    SafetyFilter,
    /// The DRCBF QP (21): `1/2 |u - u_ref|^2 + m/2 delta^2` with the CLF row.
    Drcbf {
        /// The CLF.
        clf: Box<dyn Clf<Sys>>,
        /// The slack weight `m`.
        slack_weight: f64,
    },
}

/// The input range without input bounds on every input
/// ([`ControllerBuilder::input_range`]): `1e4` in the inputs' units, a guard against the
/// inputs of a nearly vanishing gain (`1e5` to `1e6` at `1e-6` from a singular set), not a
/// statement about any actuator; set the range of yours.
pub const DEFAULT_INPUT_RANGE: f64 = 1e4;

/// Builds a [`Controller`]; start with [`Controller::builder`].
///
/// | setting | default |
/// |---|---|
/// | cascade poles of a barrier | [`DEFAULT_CASCADE_POLE`] at every level (relative degree inferred) |
/// | source of disturbance information | the disturbance ignored ([`ControllerBuilder::ignore_disturbance`]); must be chosen when disturbance settings are given ([`BuildError::NoSourceChosen`]) |
/// | observer of a channel | order the barriers need, [`crate::estimate::ObserverDesign::Bandwidth`] |
/// | objective | a safety filter ([`ControllerBuilder::safety_filter`]; the DRCBF QP with [`ControllerBuilder::drcbf`]) |
/// | input bounds | none |
/// | sample time | [`DEFAULT_SAMPLE_TIME`] |
/// | fallback | [`Fallback::Safest`] |
/// | rule while an observer alarm fires | [`OnAlarm::Continue`] |
/// | measurement checks (stuck sensor, jump) | none ([`MeasurementChecks::none`]) |
/// | noise on the measured states | none (rows at the measured state) |
/// | start check of the input gain | [`DEFAULT_START_AUTHORITY`] |
/// | input range (what the rows may ask of the input) | the corner of the input bounds, else [`DEFAULT_INPUT_RANGE`] |
/// | QP back-end | [`QpBackend::Auto`] (exact dense active set for small problems, Clarabel above) with [`QpSettings::default`] |
pub struct ControllerBuilder<Sys: System> {
    sys: Sys,
    poles: Vec<Option<Vec<f64>>>,
    default_pole: f64,
    kind: SourceKind,
    /// Whether `ignore_disturbance`, `worst_case` or `observers` chose the source.
    source_chosen: bool,
    update: ObserverUpdate,
    channels: Vec<Option<ChannelSpec>>,
    /// The first channel whose settings were given twice.
    repeated_channel: Option<usize>,
    objective: Objective<Sys>,
    input_bounds: Vec<Option<(f64, f64)>>,
    /// Per input: its cost weight, if set.
    input_weights: Vec<Option<f64>>,
    sample_time: f64,
    fallback: Fallback,
    on_alarm: OnAlarm,
    alarm_bounds: Vec<Option<Vec<f64>>>,
    /// The first channel whose alarm bounds were given twice.
    repeated_alarm_bounds: Option<usize>,
    checks: MeasurementChecks,
    /// Per state: the declared noise bound.
    state_noise: Vec<Option<f64>>,
    /// The first state whose noise bound was given twice.
    repeated_noise: Option<usize>,
    start_authority: f64,
    input_range: Option<f64>,
    qp: QpSettings,
    backend: QpBackend,
    /// Whether `qp_settings` or `qp_backend` was called (a custom solver reads neither).
    qp_configured: Option<&'static str>,
    solver: Option<SolverFactory>,
}

impl<Sys: System> ControllerBuilder<Sys> {
    pub(super) fn new(sys: Sys) -> Self {
        let model = *sys.model();
        ControllerBuilder {
            sys,
            poles: vec![None; model.barriers.len()],
            default_pole: DEFAULT_CASCADE_POLE,
            kind: SourceKind::Ignored,
            source_chosen: false,
            update: ObserverUpdate::default(),
            channels: vec![None; model.disturbances.len()],
            repeated_channel: None,
            objective: Objective::SafetyFilter,
            input_bounds: vec![None; model.input_dim()],
            input_weights: vec![None; model.input_dim()],
            sample_time: DEFAULT_SAMPLE_TIME,
            fallback: Fallback::Safest,
            on_alarm: OnAlarm::Continue,
            alarm_bounds: vec![None; model.disturbances.len()],
            repeated_alarm_bounds: None,
            checks: MeasurementChecks::none(),
            state_noise: vec![None; model.state_dim()],
            repeated_noise: None,
            start_authority: DEFAULT_START_AUTHORITY,
            input_range: None,
            qp: QpSettings::default(),
            backend: QpBackend::default(),
            qp_configured: None,
            solver: None,
        }
    }

    /// The cascade poles `p_1..p_r` of `barrier` (one per level: as many as its relative
    /// degree).
    pub fn barrier(mut self, barrier: Barrier<Sys>, poles: &[f64]) -> Self {
        if let Some(slot) = self.poles.get_mut(barrier.index()) {
            *slot = Some(poles.to_vec());
        }
        self
    }

    /// The pole used at every level of the barriers given no poles of their own.
    pub fn default_pole(mut self, pole: f64) -> Self {
        self.default_pole = pole;
        self
    }

    /// Ignore the disturbance (the baseline of \[5\]).
    pub fn ignore_disturbance(mut self) -> Self {
        self.kind = SourceKind::Ignored;
        self.source_chosen = true;
        self
    }

    /// The Assumption-1 worst case of every channel (the robust controller of \[14\]).
    pub fn worst_case(mut self) -> Self {
        self.kind = SourceKind::WorstCase;
        self.source_chosen = true;
        self
    }

    /// Disturbance observers on every channel the barriers need (the DRCBF), advanced as
    /// `update` says.
    pub fn observers(mut self, update: ObserverUpdate) -> Self {
        self.kind = SourceKind::Observer;
        self.source_chosen = true;
        self.update = update;
        self
    }

    /// The settings of one disturbance channel: its Assumption-1 bounds, its observer, its
    /// bound method. Once per channel: a second call for the same channel makes
    /// [`Self::build`] fail with [`BuildError::DuplicateDisturbance`]. Settings are read
    /// by the source chosen with [`Self::observers`] or [`Self::worst_case`]; given with
    /// no source chosen, [`Self::build`] fails with [`BuildError::NoSourceChosen`] rather
    /// than build the baseline that ignores them ([`Self::ignore_disturbance`] chooses it).
    pub fn disturbance(mut self, channel: Channel<Sys>, spec: ChannelSpec) -> Self {
        if let Some(slot) = self.channels.get_mut(channel.index()) {
            if slot.is_some() && self.repeated_channel.is_none() {
                self.repeated_channel = Some(channel.index());
            }
            *slot = Some(spec);
        }
        self
    }

    /// The DRCBF QP (21) with `clf` and slack weight `m`.
    pub fn drcbf(mut self, clf: impl Clf<Sys> + 'static, slack_weight: f64) -> Self {
        self.objective = Objective::Drcbf {
            clf: Box::new(clf),
            slack_weight,
        };
        self
    }

    /// A safety filter of a reference input (no CLF).
    pub fn safety_filter(mut self) -> Self {
        self.objective = Objective::SafetyFilter;
        self
    }

    /// The cost weight `w` of `input` in the objective: the QP minimises
    /// `1/2 sum_j w_j (u_j - u_ref_j)^2` (+ the slack's term). Default 1 for every input.
    /// A larger weight makes the filter change that input less and the others more: with
    /// a dynamic extension ([`crate::model::Extended`]) it decides braking against
    /// steering (see [`crate::derive::Extension`]). The weight is in the inverse square
    /// of the input's unit (`v_j` of an extended input is `u_j` per second^`k_j`). A weight
    /// that is not finite and positive makes [`Self::build`] fail with
    /// [`BuildError::InputWeight`].
    pub fn input_weight(mut self, input: Input<Sys>, weight: f64) -> Self {
        if let Some(slot) = self.input_weights.get_mut(input.index()) {
            *slot = Some(weight);
        }
        self
    }

    /// Bounds `lower <= u <= upper` on one input (`-inf`/`+inf` for a one-sided bound).
    /// Bounds no finite input satisfies (NaN, `lower > upper`, `lower = +inf`, `upper =
    /// -inf`) make [`Self::build`] fail with [`BuildError::InputInterval`].
    pub fn input_bounds(mut self, input: Input<Sys>, lower: f64, upper: f64) -> Self {
        if let Some(slot) = self.input_bounds.get_mut(input.index()) {
            *slot = Some((lower, upper));
        }
        self
    }

    /// The control sample time `T` (s).
    pub fn sample_time(mut self, sample_time: f64) -> Self {
        self.sample_time = sample_time;
        self
    }

    /// What to apply when the QP fails.
    pub fn fallback(mut self, fallback: Fallback) -> Self {
        self.fallback = fallback;
        self
    }

    /// What a step does while an observer proves a disturbance outside its declared
    /// bounds: keep going ([`OnAlarm::Continue`], the default), switch the alarmed
    /// channels' rows to the worst case of their [`Self::alarm_bounds`]
    /// ([`OnAlarm::WorstCase`]), or return a typed error ([`OnAlarm::Stop`]). Why each
    /// exists: [`OnAlarm`].
    pub fn on_alarm(mut self, rule: OnAlarm) -> Self {
        self.on_alarm = rule;
        self
    }

    /// The bounds `delta_fallback_0..` on `|d^(j)|` of one channel that
    /// [`OnAlarm::WorstCase`] assumes while the channel's alarm fires: one per declared
    /// Assumption-1 bound, each finite and at least the declared `delta_j` (else
    /// [`Self::build`] fails with [`BuildError::AlarmBound`] or
    /// [`BuildError::AlarmBoundCount`] naming the channel). Needed for every observed
    /// channel with [`OnAlarm::WorstCase`] ([`BuildError::AlarmBoundsMissing`]), checked
    /// and unused with the other rules. Once per channel
    /// ([`BuildError::DuplicateAlarmBounds`]).
    pub fn alarm_bounds(mut self, channel: Channel<Sys>, bounds: &[f64]) -> Self {
        if let Some(slot) = self.alarm_bounds.get_mut(channel.index()) {
            if slot.is_some() && self.repeated_alarm_bounds.is_none() {
                self.repeated_alarm_bounds = Some(channel.index());
            }
            *slot = Some(bounds.to_vec());
        }
        self
    }

    /// The plausibility checks of each step's measured state: a stuck sensor and a jump
    /// ([`super::checks`] has the rules). Invalid settings make [`Self::build`] fail
    /// ([`BuildError::MaxJumpCount`], [`BuildError::NotPositive`] naming the state).
    pub fn measurement_checks(mut self, checks: MeasurementChecks) -> Self {
        self.checks = checks;
        self
    }

    /// A bound `|n| <= nu` on the noise of the measured `state` (`x_m = x + n`): every
    /// barrier row becomes measurement-robust, holding at every state of the box
    /// `[x_m - nu, x_m + nu]` ([`crate::decide::cascade::RobustRow`], from the enclosures
    /// of [`crate::derive::enclose`]). With any state noise declared:
    ///
    /// - an observed channel on a noisy state takes the state's bound as its
    ///   [`ChannelSpec::measurement_noise`] when it declares none (a smaller one is
    ///   [`BuildError::MeasurementNoiseBelowStateNoise`]);
    /// - an observed channel whose nominal rate `f_i(x) + (g(x) u)_i` reads a noisy state
    ///   must bound the rate's error with [`ChannelSpec::rate_noise`]
    ///   ([`BuildError::RateNoiseMissing`] names the channel and the state);
    /// - the CLF reads the certified (saturated or enclosed) estimates instead of the raw
    ///   ones: a raw estimate carries the noise amplified by the observer's gains;
    /// - Theorem 2's start check runs on the lower enclosures over the box;
    /// - [`super::BarrierReport::authority_lost`] also reports a gain interval containing 0.
    ///
    /// The guarantee is at the samples: each row holds at the true state at each sample
    /// where the QP is feasible. Needs the straight-line plan of the expansion (a system
    /// whose functions do not read values of their arguments); the first evaluation says
    /// otherwise ([`crate::derive::EvaluationError::NotEnclosable`]). `nu` must be finite
    /// and `>= 0` ([`BuildError::StateNoise`]), given once per state
    /// ([`BuildError::DuplicateStateNoise`]).
    pub fn state_noise(mut self, state: State<Sys>, nu: f64) -> Self {
        if let Some(slot) = self.state_noise.get_mut(state.index()) {
            if slot.is_some() && self.repeated_noise.is_none() {
                self.repeated_noise = Some(state.index());
            }
            *slot = Some(nu);
        }
        self
    }

    /// The threshold of the start check: [`Controller::start`] adds a
    /// [`super::Warning::WeakGainAtStart`] for every barrier whose input authority
    /// ([`crate::derive::Split::input_authority`], the gain relative to the row) at the
    /// start state is below it (the [warning module](super::warning)). `0` turns the
    /// check off; a value outside `[0, 1]` makes [`Self::build`] fail with
    /// [`BuildError::NotAFraction`].
    pub fn start_authority(mut self, threshold: f64) -> Self {
        self.start_authority = threshold;
        self
    }

    /// The input range: the largest input norm `|u|` (Euclidean, in the inputs' units)
    /// a row may ask for before the step reports the barrier's authority as weak
    /// ([`super::BarrierReport::required_input`], [`super::BarrierReport::weak_authority`]),
    /// and the applied input as beyond range ([`super::StepResult::input_beyond_range`]).
    ///
    /// The measure is dimensional on purpose: a gain is small or not only against what
    /// the row needs and what the actuators can give. [`super::BarrierReport::input_authority`]
    /// compares the gain with the row's own coefficients and misses a gain of `1e-6` whose
    /// row needs `u = 1e5`. Default: the norm of the farthest corner of the input bounds
    /// when every input is bounded (the largest input the QP may apply), else
    /// [`DEFAULT_INPUT_RANGE`]; set it to the inputs' plausible range, `+inf` turns the
    /// report off. Not positive or NaN: [`BuildError::NotPositive`] at build.
    pub fn input_range(mut self, limit: f64) -> Self {
        self.input_range = Some(limit);
        self
    }

    /// Settings of the QP back-end.
    pub fn qp_settings(mut self, settings: QpSettings) -> Self {
        self.qp = settings;
        self.qp_configured = Some("qp_settings");
        self
    }

    /// Which QP back-end solves the QP (21) and the safest-input QP:
    /// [`QpBackend::Auto`] (the default) takes the exact dense active-set solver for small
    /// problems and Clarabel above [`QpBackend::DENSE_MAX_VARS`] variables or
    /// [`QpBackend::DENSE_MAX_ROWS`] rows.
    pub fn qp_backend(mut self, backend: QpBackend) -> Self {
        self.backend = backend;
        self.qp_configured = Some("qp_backend");
        self
    }

    /// The QP back-end: `make(n_vars, n_rows)` builds a solver for problems of that size.
    /// It is called twice: for the QP (21) and for the safest-input QP of
    /// [`Fallback::Safest`]. The solver it makes carries its own settings: with
    /// [`Self::qp_settings`] or [`Self::qp_backend`] also given, [`Self::build`] fails with
    /// [`BuildError::QpSolverConflict`] (they would be ignored).
    pub fn qp_solver(
        mut self,
        make: impl FnMut(usize, usize) -> Result<Box<dyn QpSolver>, crate::decide::qp::QpError>
        + 'static,
    ) -> Self {
        self.solver = Some(Box::new(make));
        self
    }

    /// Validates everything and builds the controller.
    ///
    /// # Errors
    /// The first setting at fault, named: [`BuildError::NotPositive`] (sample time, slack
    /// weight, default pole), [`BuildError::NotAFraction`] (start authority),
    /// [`BuildError::PoleCount`] (a barrier's poles against its
    /// relative degree), a bad pole ([`BuildError::Cascade`]), a missing channel, a bound
    /// list of the wrong length or a bad observer ([`BuildError::Estimate`]),
    /// [`BuildError::InputInterval`], [`BuildError::DuplicateDisturbance`], a derivation
    /// error ([`BuildError::Derive`]).
    pub fn build(self) -> Result<Controller<Sys>, BuildError> {
        let model = *self.sys.model();
        let m = model.input_dim();
        if let Some(c) = self.repeated_channel {
            return Err(BuildError::DuplicateDisturbance {
                channel: model.disturbances[c].name,
            });
        }
        if !self.source_chosen
            && let Some(c) = self.channels.iter().position(Option::is_some)
        {
            return Err(BuildError::NoSourceChosen {
                channel: model.disturbances[c].name,
            });
        }
        if let (Some(setting), true) = (self.qp_configured, self.solver.is_some()) {
            return Err(BuildError::QpSolverConflict { setting });
        }
        positive(Field::SampleTime, self.sample_time)?;
        positive(Field::DefaultPole, self.default_pole)?;
        if !(0.0..=1.0).contains(&self.start_authority) {
            return Err(BuildError::NotAFraction {
                field: Field::StartAuthority,
                value: self.start_authority,
            });
        }
        let (clf, slack_weight) = match self.objective {
            Objective::SafetyFilter => (None, None),
            Objective::Drcbf { clf, slack_weight } => {
                positive(Field::SlackWeight, slack_weight)?;
                (Some(clf), Some(slack_weight))
            }
        };
        let derivation = Derivation::new(&self.sys)?;
        let mut cascades = Vec::with_capacity(model.barriers.len());
        for (st, poles) in derivation.structures().iter().zip(&self.poles) {
            let r = st.relative_degree;
            let poles = match poles {
                Some(p) if p.len() != r => {
                    return Err(BuildError::PoleCount {
                        barrier: st.name,
                        relative_degree: r,
                        given: p.len(),
                    });
                }
                Some(p) => p.clone(),
                None => vec![self.default_pole; r],
            };
            cascades.push(Cascade::from_poles(st.name, &poles)?);
        }
        let mut bounded = Vec::new();
        for (j, b) in self.input_bounds.iter().enumerate() {
            if let &Some((lower, upper)) = b {
                let reason = if lower.is_nan() || upper.is_nan() {
                    Some("a bound is NaN")
                } else if lower > upper {
                    Some("lower > upper")
                } else if lower == f64::INFINITY {
                    Some("lower = +inf: no finite input is above it")
                } else if upper == f64::NEG_INFINITY {
                    Some("upper = -inf: no finite input is below it")
                } else {
                    None
                };
                if let Some(reason) = reason {
                    return Err(BuildError::InputInterval {
                        input: model.inputs[j],
                        lower,
                        upper,
                        reason,
                    });
                }
                bounded.push((j, lower, upper));
            }
        }
        let input_range = match self.input_range {
            Some(limit) if limit.is_nan() || limit <= 0.0 => {
                return Err(BuildError::NotPositive {
                    field: Field::InputRange,
                    value: limit,
                });
            }
            Some(limit) => limit,
            None if bounded.len() == m => bounded
                .iter()
                .map(|&(_, lower, upper): &(usize, f64, f64)| {
                    let a = lower.abs().max(upper.abs());
                    a * a
                })
                .sum::<f64>()
                .sqrt(),
            None => DEFAULT_INPUT_RANGE,
        };
        if let Some(i) = self.repeated_noise {
            return Err(BuildError::DuplicateStateNoise {
                state: model.states[i],
            });
        }
        let mut state_noise = vec![0.0; model.state_dim()];
        for (i, nu) in self.state_noise.iter().enumerate() {
            if let Some(nu) = *nu {
                if !(nu.is_finite() && nu >= 0.0) {
                    return Err(BuildError::StateNoise {
                        state: model.states[i],
                        value: nu,
                    });
                }
                state_noise[i] = nu;
            }
        }
        let robust = state_noise.iter().any(|&nu| nu > 0.0);
        let mut specs = self.channels;
        for (d, spec) in model.disturbances.iter().zip(specs.iter_mut()) {
            let Some(spec) = spec.as_mut() else {
                continue;
            };
            // The observer's nominal rate f_i(x) + (g(x) u)_i at the measured state.
            let reads = model.drift_reads[d.state].iter().chain(
                model
                    .input_entries
                    .iter()
                    .filter(|e| e.state == d.state)
                    .flat_map(|e| e.reads.iter()),
            );
            if let (SourceKind::Observer, None) = (self.kind, spec.rate_noise)
                && let Some(&noisy) = reads.into_iter().find(|&&j| state_noise[j] > 0.0)
            {
                return Err(BuildError::RateNoiseMissing {
                    channel: d.name,
                    state: model.states[noisy],
                });
            }
            let nu = state_noise[d.state];
            match spec.measurement_noise {
                _ if nu == 0.0 => {}
                None => spec.measurement_noise = Some(nu),
                Some(declared) if declared < nu => {
                    return Err(BuildError::MeasurementNoiseBelowStateNoise {
                        channel: d.name,
                        state: model.states[d.state],
                        declared,
                        state_noise: nu,
                    });
                }
                Some(_) => {}
            }
        }
        let required = derivation.required_orders();
        let channels = model
            .disturbances
            .iter()
            .zip(specs)
            .zip(&required)
            .map(|((d, spec), &needed)| ChannelInput {
                name: d.name,
                state: d.state,
                needed,
                spec,
            })
            .collect();
        let mut estimator = Estimator::new(self.kind, self.update, channels, self.sample_time)?;
        if let Some(c) = self.repeated_alarm_bounds {
            return Err(BuildError::DuplicateAlarmBounds {
                channel: model.disturbances[c].name,
            });
        }
        let observed: Vec<_> = estimator.observed_bounds().collect();
        for (observed, bounds) in observed.iter().zip(&self.alarm_bounds) {
            let Some((channel, delta)) = *observed else {
                continue;
            };
            let Some(bounds) = bounds else {
                if self.on_alarm == OnAlarm::WorstCase {
                    return Err(BuildError::AlarmBoundsMissing { channel });
                }
                continue;
            };
            if bounds.len() != delta.len() {
                return Err(BuildError::AlarmBoundCount {
                    channel,
                    needed: delta.len(),
                    given: bounds.len(),
                });
            }
            if let Some((order, (&value, &declared))) = bounds
                .iter()
                .zip(delta)
                .enumerate()
                .find(|(_, (b, d))| !(b.is_finite() && **b > 0.0 && **b >= **d))
            {
                return Err(BuildError::AlarmBound {
                    channel,
                    order,
                    value,
                    declared,
                });
            }
        }
        if self.on_alarm == OnAlarm::WorstCase {
            estimator.worst_case_on_alarm(self.alarm_bounds);
        }
        self.checks.validate(model.states)?;
        let checks = CheckState::new(
            self.checks,
            disturbance_per_state(&estimator, model.state_dim()),
        );
        let (qp, backend) = (self.qp, self.backend);
        let mut make = self.solver.unwrap_or_else(|| {
            Box::new(move |n_vars, n_rows| make_solver(backend, n_vars, n_rows, qp))
        });
        let mut weights = vec![1.0; m];
        for (j, w) in self.input_weights.iter().enumerate() {
            if let Some(w) = *w {
                if !(w.is_finite() && w > 0.0) {
                    return Err(BuildError::InputWeight {
                        input: model.inputs[j],
                        value: w,
                    });
                }
                weights[j] = w;
            }
        }
        let mut hard = vec![false; model.barriers.len()];
        for &k in self.sys.hard_barriers() {
            if let Some(h) = hard.get_mut(k) {
                *h = true;
            }
        }
        let problem = Problem::new(
            model,
            slack_weight,
            bounded,
            robust,
            weights,
            hard,
            &mut make,
        )?;
        let result = StepResult {
            t: 0.0,
            u: vec![0.0; m],
            slack: 0.0,
            status: StepStatus::Solved,
            barriers: derivation
                .structures()
                .iter()
                .map(|b| BarrierReport {
                    name: b.name,
                    b: 0.0,
                    row: DrcbfRow::new(m),
                    robust: robust.then(|| RobustRow::new(m)),
                    residual: 0.0,
                    active: false,
                    input_authority: 0.0,
                    authority_lost: false,
                    required_input: 0.0,
                    weak_authority: false,
                    input_orders: b.input_orders.clone(),
                })
                .collect(),
            clf: clf.as_ref().map(|_| ClfRow::new(m)),
            active: RowSet::default(),
            qp: None,
            input_beyond_range: false,
            missed_samples: 0,
            alarm: None,
        };
        let warnings = warning::of_structures(derivation.structures(), model.inputs);
        let input_bounds = self
            .input_bounds
            .iter()
            .map(|b| b.unwrap_or((f64::NEG_INFINITY, f64::INFINITY)))
            .collect();
        Ok(Controller {
            build_warnings: warnings.len(),
            warnings,
            start_authority: self.start_authority,
            input_range,
            state_noise,
            input_bounds,
            derivation,
            cascades,
            estimator,
            clf,
            problem,
            fallback: self.fallback,
            on_alarm: self.on_alarm,
            checks,
            sample_time: self.sample_time,
            started: false,
            last_t: 0.0,
            stepped: false,
            counts: StepCounts::default(),
            last_u: vec![0.0; m],
            rate: vec![0.0; model.state_dim()],
            scratch: vec![0.0; model.input_entries.len()],
            result,
            sys: self.sys,
        })
    }
}

/// Per state, the sum of the declared bounds `delta_0` of the channels entering it
/// (`+inf` if one has none).
pub(super) fn disturbance_per_state(estimator: &Estimator, states: usize) -> Vec<f64> {
    let mut bound = vec![0.0; states];
    for (state, delta) in estimator.disturbance_bounds() {
        if let Some(b) = bound.get_mut(state) {
            *b += delta.unwrap_or(f64::INFINITY);
        }
    }
    bound
}

fn positive(field: Field, value: f64) -> Result<(), BuildError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(BuildError::NotPositive { field, value })
    }
}
