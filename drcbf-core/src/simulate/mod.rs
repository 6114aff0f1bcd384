//! Simulate: closed-loop runs and their records.
//!
//! The plant (4) `x' = f(x) + g(x) u + d(t)` is integrated with fixed-step RK4 between
//! control samples, the input held constant over each sample (zero-order hold). The
//! continuous states of the estimation stage (the observers (9) of
//! [`ObserverUpdate::Continuous`](crate::estimate::ObserverUpdate)) are integrated with the
//! plant through [`ContinuousState`], so the error dynamics (10) and Theorem 1 hold up to
//! the integration error. Sample `k` is at `t0 + k T` (computed from the index, so long
//! runs do not drift). Every sample is recorded: state, input, slack, barrier values, the
//! true disturbance and its derivatives, the estimates and bounds the barrier rows used,
//! and how the input was obtained.
//!
//! One entry point, [`simulate`], runs every closed loop; its [`SimSettings`] choose the
//! controller's own objective (`u_ref = 0`) or a safety filter of any [`Policy`]
//! ([`SimSettings::policy`]), and the true state or a [`Measurement`] of it
//! ([`SimSettings::measurement`], e.g. [`UniformNoise`]).

mod extended;
mod measure;
mod record;
mod signal;

pub use extended::ExtendedPolicy;
pub use measure::{Exact, InwardNoise, Measurement, UniformNoise};
pub use record::{Flags, Record, Sample, Values};
pub use signal::{DisturbanceSignal, NoDisturbance, Policy, Sinusoids, WaveSum};

use crate::System;
use crate::decide::controller::{ControlError, Controller, StepStatus};
use crate::estimate::{ContinuousState, EstimatorError};
use core::fmt;
use std::time::Instant;

/// Settings of a simulation: its timing, and what the controller filters and reads.
///
/// One entry point, [`simulate`], runs every closed loop; the settings choose which:
///
/// | settings | the controller's reference | the controller reads |
/// |---|---|---|
/// | [`SimSettings::new`] | `u_ref = 0` (its own objective) | the true state |
/// | `.policy(p)` | `p`'s reference: a safety filter of `p` | the true state |
/// | `.measurement(m)` | as above | `m`'s measurement of the true state |
pub struct SimSettings<'a> {
    t0: f64,
    horizon: f64,
    integrator_step: Option<f64>,
    policy: Option<&'a mut dyn Policy>,
    measurement: Option<&'a mut dyn Measurement>,
}

impl<'a> SimSettings<'a> {
    /// A run of `horizon` seconds from `t = 0`, one RK4 step per control sample, the
    /// controller's own objective (`u_ref = 0`) on the true state.
    pub fn new(horizon: f64) -> Self {
        SimSettings {
            t0: 0.0,
            horizon,
            integrator_step: None,
            policy: None,
            measurement: None,
        }
    }

    /// Starting at time `t0` (the run then ends at `t0 + horizon`).
    pub fn start_time(self, t0: f64) -> Self {
        SimSettings { t0, ..self }
    }

    /// With an RK4 step of `h` seconds (by default the controller's sample time, one step
    /// per sample); the sample time must be an integer multiple of it.
    pub fn integrator_step(self, h: f64) -> Self {
        SimSettings {
            integrator_step: Some(h),
            ..self
        }
    }

    /// The controller as a safety filter of `policy`: at every sample the input is the
    /// one closest to `policy`'s reference that satisfies every barrier row (with the
    /// DRCBF objective, the reference enters the cost of (21)).
    pub fn policy(self, policy: &'a mut dyn Policy) -> Self {
        SimSettings {
            policy: Some(policy),
            ..self
        }
    }

    /// The controller reads `measurement` of the state at every sample instead of the
    /// state: the controller's step, the policy and the observers' channel states see the
    /// measured state (continuous observers hold the measurement error of the sample over
    /// it), the plant moves with the true one. The record keeps the true state, and the
    /// barrier values of the true state (the controller's own barrier values are those of
    /// the measurement). The controller is started at the measured initial state.
    pub fn measurement(self, measurement: &'a mut dyn Measurement) -> Self {
        SimSettings {
            measurement: Some(measurement),
            ..self
        }
    }
}

impl fmt::Debug for SimSettings<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SimSettings")
            .field("t0", &self.t0)
            .field("horizon", &self.horizon)
            .field("integrator_step", &self.integrator_step)
            .field("policy", &self.policy.is_some())
            .field("measurement", &self.measurement.is_some())
            .finish()
    }
}

/// A setting of a simulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimField {
    /// [`SimSettings::start_time`].
    StartTime,
    /// The horizon of [`SimSettings::new`].
    Horizon,
    /// [`SimSettings::integrator_step`].
    IntegratorStep,
    /// The initial state.
    InitialState,
    /// The disturbance signal: its channel count
    /// ([`DisturbanceSignal::channels`]) against the model's disturbances, or its
    /// derivative orders ([`DisturbanceSignal::orders`]) against those the controller's
    /// barrier rows use.
    Signal,
}

impl core::fmt::Display for SimField {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            SimField::StartTime => "t0",
            SimField::Horizon => "horizon",
            SimField::IntegratorStep => "integrator_step",
            SimField::InitialState => "x0",
            SimField::Signal => "signal",
        })
    }
}

/// Errors of a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A setting is out of range.
    #[error("simulation setting `{field}`: {reason}")]
    Setting {
        /// The setting.
        field: SimField,
        /// What is wrong.
        reason: String,
    },
    /// The controller failed at a sample (or at the start).
    #[error("controller at t = {t}: {source}")]
    Control {
        /// Time of the failure.
        t: f64,
        /// The error.
        source: ControlError,
    },
    /// The estimator's continuous states could not be integrated.
    #[error("estimator at t = {t}: {source}")]
    Estimate {
        /// Time of the failure.
        t: f64,
        /// The error.
        source: EstimatorError,
    },
    /// The plant state became non-finite.
    #[error("plant state `{state}` became non-finite at t = {t}")]
    Diverged {
        /// The state.
        state: &'static str,
        /// Time.
        t: f64,
    },
    /// Writing a record failed.
    #[error("writing the record: {0}")]
    Io(#[from] std::io::Error),
    /// Writing CSV failed.
    #[error("writing CSV: {0}")]
    Csv(#[from] csv::Error),
}

fn setting(field: SimField, reason: String) -> SimError {
    SimError::Setting { field, reason }
}

/// Runs the closed loop from `x0` over the horizon and records every sample: the
/// controller's own objective, a safety filter of a policy, on the true or a measured
/// state, as `settings` say ([`SimSettings`]). The controller is started at the start time
/// (observers reset, Theorem 2 and the QP checked).
///
/// Before the start the signal is checked against the model ([`SimField::Signal`]): a
/// signal with a fixed channel count ([`DisturbanceSignal::channels`]) must provide one
/// channel per declared disturbance, and every signal at least the derivative orders the
/// controller's barrier rows use, so that no channel runs silently at zero and the record
/// holds the true value of every estimate it holds.
///
/// ```
/// use drcbf_core::decide::controller::Controller;
/// use drcbf_core::simulate::{NoDisturbance, SimSettings, simulate};
/// use drcbf_core::{BarrierDecl, InputEntry, Model, Scalar, StaticModel, System};
///
/// /// `p' = v`, `v' = a`, a wall at 1 (what `drcbf::system!` writes, by hand).
/// struct Cart;
/// impl StaticModel for Cart {
///     const MODEL: Model = Model {
///         name: "Cart", states: &["p", "v"], inputs: &["a"], parameters: &[], disturbances: &[],
///         drift_reads: &[&[1], &[]],
///         input_entries: &[InputEntry { state: 1, input: 0, reads: &[] }],
///         barriers: &[BarrierDecl { name: "wall", reads: &[0] }], lyapunov_reads: None,
///     };
/// }
///
/// impl System for Cart {
///     fn model(&self) -> &Model {
///         &Self::MODEL
///     }
///     fn drift<S: Scalar>(&self, x: &[S], f: &mut [S]) { f[0] = x[1]; f[1] = x[0].constant(0.0); }
///     fn input_gain<S: Scalar>(&self, x: &[S], g: &mut [S]) { g[0] = x[0].constant(1.0); }
///     fn barrier<S: Scalar>(&self, _: usize, x: &[S]) -> S { x[0].constant(1.0) - x[0] }
/// }
/// let mut ctl = Controller::builder(Cart).sample_time(0.01).build()?;
/// // Drive towards the wall at 1 with u_ref = 2; the filter stops the cart before it.
/// let mut drive = |_t: f64, _x: &[f64], u: &mut [f64]| u[0] = 2.0;
/// let record = simulate(
///     &mut ctl,
///     &[0.0, 0.0],
///     &mut NoDisturbance::default(),
///     SimSettings::new(5.0).policy(&mut drive),
/// )?;
/// assert!(record.min_barrier() > -1e-6 && record.qp_failures() == 0);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn simulate<Sys: System>(
    controller: &mut Controller<Sys>,
    x0: &[f64],
    signal: &mut dyn DisturbanceSignal,
    settings: SimSettings<'_>,
) -> Result<Record, SimError> {
    let SimSettings {
        t0,
        horizon,
        integrator_step,
        mut policy,
        mut measurement,
    } = settings;
    let model = *controller.system().model();
    let n = model.state_dim();
    let m = model.input_dim();
    let channels = model.disturbances.len();
    let sample_time = controller.sample_time();
    let h = integrator_step.unwrap_or(sample_time);
    if !(h.is_finite() && h > 0.0) {
        return Err(setting(
            SimField::IntegratorStep,
            format!("{h} must be finite and > 0"),
        ));
    }
    let substeps = (sample_time / h).round();
    if substeps < 1.0 || ((substeps * h) - sample_time).abs() > 1e-9 * sample_time {
        return Err(setting(
            SimField::IntegratorStep,
            format!("the sample time {sample_time} is not a multiple of {h}"),
        ));
    }
    let substeps = substeps as usize;
    if !(horizon.is_finite() && horizon >= 0.0) {
        return Err(setting(
            SimField::Horizon,
            format!("{horizon} must be finite and >= 0"),
        ));
    }
    if !t0.is_finite() {
        return Err(setting(SimField::StartTime, format!("{t0} must be finite")));
    }
    if x0.len() != n {
        return Err(setting(
            SimField::InitialState,
            format!("{} entries for {n} states", x0.len()),
        ));
    }
    if channels > 0 {
        if let Some(given) = signal.channels().filter(|&c| c != channels) {
            let names: Vec<&str> = model.disturbances.iter().map(|d| d.name).collect();
            return Err(setting(
                SimField::Signal,
                format!(
                    "the signal provides {given} channel(s), model `{}` declares {channels} \
                     disturbances ({})",
                    model.name,
                    names.join(", ")
                ),
            ));
        }
        // The record holds `signal.orders().max(1)` orders per channel.
        let needed = controller.estimator().estimates().orders();
        if signal.orders().max(1) < needed {
            return Err(setting(
                SimField::Signal,
                format!(
                    "the signal provides {} derivative order(s) per channel, the \
                     controller's barrier rows use {needed} (d^(0..={}))",
                    signal.orders().max(1),
                    needed - 1
                ),
            ));
        }
    }
    let samples = (horizon / sample_time).round() as usize;
    let orders = signal.orders().max(1);
    // The measured state and its error `measured - true` at the current sample.
    let mut xm = x0.to_vec();
    if let Some(m) = measurement.as_mut() {
        m.measure(t0, x0, &mut xm);
    }
    controller
        .start(t0, &xm)
        .map_err(|source| SimError::Control { t: t0, source })?;
    let q = controller.estimator().continuous_dim();
    // Augmented state [x; xi].
    let mut y = vec![0.0; n + q];
    y[..n].copy_from_slice(x0);
    controller
        .estimator()
        .continuous_state(&mut y[n..])
        .map_err(|source| SimError::Estimate { t: t0, source })?;
    let mut plant = Plant::new(n, q, channels, orders, model.input_entries.len());
    let measured = measurement.is_some();
    let mut record = Record {
        states: model.states.to_vec(),
        inputs: model.inputs.to_vec(),
        barriers: model.barriers.iter().map(|b| b.name).collect(),
        channels: model.disturbances.iter().map(|d| d.name).collect(),
        orders,
        samples: Vec::with_capacity(samples + 1),
    };
    let mut dist = vec![0.0; channels * orders];
    let mut u = vec![0.0; m];
    let mut u_ref = vec![0.0; m];
    for k in 0..=samples {
        let t = t0 + k as f64 * sample_time;
        if q > 0 {
            controller
                .estimator_mut()
                .set_continuous_state(&y[n..])
                .map_err(|source| SimError::Estimate { t, source })?;
        }
        match measurement.as_mut() {
            Some(m) if k > 0 => m.measure(t, &y[..n], &mut xm),
            Some(_) => {}
            None => xm.copy_from_slice(&y[..n]),
        }
        for ((o, m), x) in plant.offset.iter_mut().zip(&xm).zip(&y[..n]) {
            *o = m - x;
        }
        // With a measurement, the barriers of the true state (the controller's are of the
        // measured one).
        let true_barriers: Option<Values> = measured.then(|| {
            (0..model.barriers.len())
                .map(|i| controller.system().barrier(i, &y[..n]))
                .collect()
        });
        let clock = Instant::now();
        let result = match policy.as_mut() {
            Some(policy) => {
                policy.reference(t, &xm, &mut u_ref);
                controller.step_with_reference(t, &xm, &u_ref)
            }
            None => controller.step(t, &xm),
        }
        .map_err(|source| SimError::Control { t, source })?;
        let step_time = clock.elapsed().as_secs_f64();
        u.copy_from_slice(&result.u);
        let (solved, fallback) = match &result.status {
            StepStatus::Solved => (true, None),
            StepStatus::Fallback { rule, .. } => (false, Some(*rule)),
        };
        let slack = result.slack;
        let barriers = match true_barriers {
            Some(b) => b,
            None => result.barriers.iter().map(|b| b.b).collect(),
        };
        let clf_value = result.clf.as_ref().map(|c| c.value);
        let alarm = result.alarm;
        let authority_lost: Flags = result.barriers.iter().map(|b| b.authority_lost).collect();
        signal.evaluate(t, &mut dist);
        let assumption_violated = controller.estimator().assumption_violated();
        let est = controller.estimator().estimates();
        let mut estimate = Values::from_elem(0.0, channels * orders);
        let mut bound = estimate.clone();
        for c in 0..channels {
            for j in 0..orders {
                estimate[c * orders + j] = est.estimate(c, j);
                bound[c * orders + j] = est.bound(c, j);
            }
        }
        record.samples.push(Sample {
            t,
            x: Values::from_slice(&y[..n]),
            u: Values::from_slice(&u),
            slack,
            barriers,
            disturbance: Values::from_slice(&dist),
            estimate,
            bound,
            clf_value,
            solved,
            fallback,
            assumption_violated,
            alarm,
            authority_lost,
            step_time,
        });
        if k == samples {
            break;
        }
        for i in 0..substeps {
            let ti = t + i as f64 * h;
            plant.rk4(controller, signal, ti, h, &u, &mut y)?;
            signal.update(ti + h, &y[..n]);
            if let Some(s) = y[..n].iter().position(|v| !v.is_finite()) {
                return Err(SimError::Diverged {
                    state: model.states[s],
                    t: ti + h,
                });
            }
        }
    }
    Ok(record)
}
/// The RK4 integrator of the augmented plant `[x; xi]`: the plant `x' = f + g u + d(t)`
/// and the continuous observers, which read `x` plus a measurement error
/// ([`Plant::measurement_error`]). [`simulate`] runs on it; a runner that steps the plant
/// itself (the lab's fault campaign) uses the same one. Allocates nothing per step.
pub struct Plant {
    n: usize,
    k: [Vec<f64>; 4],
    stage: Vec<f64>,
    rate: Vec<f64>,
    gain: Vec<f64>,
    dist: Vec<f64>,
    orders: usize,
    /// Measurement error of the current sample, `measured - true`: the observers read
    /// `x + offset`.
    offset: Vec<f64>,
    /// `x + offset`.
    seen: Vec<f64>,
}

impl Plant {
    /// The integrator for `controller`'s system and continuous observers, with a signal of
    /// `orders` derivative orders per channel.
    pub fn for_controller<Sys: System>(controller: &Controller<Sys>, orders: usize) -> Self {
        let model = *controller.system().model();
        Plant::new(
            model.state_dim(),
            controller.estimator().continuous_dim(),
            model.disturbances.len(),
            orders.max(1),
            model.input_entries.len(),
        )
    }

    fn new(n: usize, q: usize, channels: usize, orders: usize, entries: usize) -> Self {
        let z = vec![0.0; n + q];
        Plant {
            n,
            k: [z.clone(), z.clone(), z.clone(), z.clone()],
            stage: z,
            rate: vec![0.0; n],
            gain: vec![0.0; entries],
            dist: vec![0.0; channels * orders],
            orders,
            offset: vec![0.0; n],
            seen: vec![0.0; n],
        }
    }

    /// The measurement error `measured - true` the observers read the state with (one
    /// entry per state; zero at construction).
    pub fn measurement_error(&mut self) -> &mut [f64] {
        &mut self.offset
    }

    /// `[x; xi]' = [f + g u + d(t); observer rate]` into `out`.
    fn rate<Sys: System>(
        &mut self,
        controller: &Controller<Sys>,
        signal: &dyn DisturbanceSignal,
        t: f64,
        u: &[f64],
        y: &[f64],
        out: &mut [f64],
    ) -> Result<(), SimError> {
        let n = self.n;
        let model = *controller.system().model();
        controller
            .system()
            .nominal_rate(&y[..n], u, &mut self.rate, &mut self.gain);
        if y.len() > n {
            // The observers see the nominal rate, without the disturbance.
            let (x, xi) = y.split_at(n);
            for ((s, x), o) in self.seen.iter_mut().zip(x).zip(&self.offset) {
                *s = x + o;
            }
            controller
                .estimator()
                .continuous_rate(&self.seen, &self.rate, xi, &mut out[n..])
                .map_err(|source| SimError::Estimate { t, source })?;
        }
        signal.evaluate(t, &mut self.dist);
        for (c, d) in model.disturbances.iter().enumerate() {
            self.rate[d.state] += self.dist[c * self.orders];
        }
        out[..n].copy_from_slice(&self.rate);
        Ok(())
    }

    /// One RK4 step of length `h` from `t` of the augmented state `y = [x; xi]` under the
    /// held input `u`.
    ///
    /// # Errors
    /// [`SimError::Estimate`] when the observers' rate cannot be evaluated.
    pub fn rk4<Sys: System>(
        &mut self,
        controller: &Controller<Sys>,
        signal: &dyn DisturbanceSignal,
        t: f64,
        h: f64,
        u: &[f64],
        y: &mut [f64],
    ) -> Result<(), SimError> {
        let mut k = core::mem::take(&mut self.k);
        let mut stage = core::mem::take(&mut self.stage);
        let result = (|| {
            self.rate(controller, signal, t, u, y, &mut k[0])?;
            for (s, (yi, ki)) in stage.iter_mut().zip(y.iter().zip(&k[0])) {
                *s = yi + 0.5 * h * ki;
            }
            self.rate(controller, signal, t + 0.5 * h, u, &stage, &mut k[1])?;
            for (s, (yi, ki)) in stage.iter_mut().zip(y.iter().zip(&k[1])) {
                *s = yi + 0.5 * h * ki;
            }
            self.rate(controller, signal, t + 0.5 * h, u, &stage, &mut k[2])?;
            for (s, (yi, ki)) in stage.iter_mut().zip(y.iter().zip(&k[2])) {
                *s = yi + h * ki;
            }
            self.rate(controller, signal, t + h, u, &stage, &mut k[3])?;
            for (i, yi) in y.iter_mut().enumerate() {
                *yi += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
            }
            Ok(())
        })();
        self.k = k;
        self.stage = stage;
        result
    }
}
