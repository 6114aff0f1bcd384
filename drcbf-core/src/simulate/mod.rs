//! Closed-loop simulation and records.
//!
//! The plant (4) `x' = f(x) + g(x) u + d(t)` is integrated with fixed-step RK4 between
//! control samples, the input held constant over each sample (zero-order hold). With the
//! observer source in [`ObserverUpdate::Continuous`](crate::decide::controller::ObserverUpdate)
//! mode the observer states of (9) are integrated with the plant, so the error dynamics
//! (10) and Theorem 1 hold up to the integration error. Every sample is recorded: state,
//! input, slack, barrier values, the true disturbance and its derivatives, the
//! estimates and bounds the barrier rows used, and the outcome of the step.

use crate::System;
use crate::decide::controller::{ControlError, Controller, StepStatus};
use std::io::Write;
use std::time::Instant;

/// A disturbance signal `d_c(t)` with its time derivatives, one per declared channel.
pub trait DisturbanceSignal {
    /// Number of derivative orders `d_c^(0..orders)` provided per channel.
    fn orders(&self) -> usize;
    /// Writes `d_c^(j)(t)` into `out[c * orders + j]`.
    fn evaluate(&self, t: f64, out: &mut [f64]);
    /// Called after every integrator step with the new time and state (for signals that
    /// switch on events, such as the UAV wind that stops once `p_x >= 0`).
    fn update(&mut self, t: f64, x: &[f64]) {
        let _ = (t, x);
    }
}

/// No disturbance at all.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NoDisturbance {
    /// Derivative orders reported (all zero).
    pub orders: usize,
}

impl DisturbanceSignal for NoDisturbance {
    fn orders(&self) -> usize {
        self.orders
    }
    fn evaluate(&self, _t: f64, out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
    }
}

/// Settings of a simulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimSettings {
    /// Start time.
    pub t0: f64,
    /// Length of the run in seconds.
    pub horizon: f64,
    /// RK4 step; the controller's sample time must be an integer multiple of it.
    pub integrator_step: f64,
}

/// Errors of a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A setting is out of range.
    #[error("simulation setting `{field}`: {reason}")]
    Setting {
        /// The setting.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The controller failed at a sample.
    #[error("controller at t = {t}: {source}")]
    Control {
        /// Time of the failure.
        t: f64,
        /// The error.
        source: ControlError,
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

/// One recorded sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Time.
    pub t: f64,
    /// State.
    pub x: Vec<f64>,
    /// Applied input.
    pub u: Vec<f64>,
    /// CLF slack.
    pub slack: f64,
    /// Barrier values.
    pub barriers: Vec<f64>,
    /// True `d_c^(j)`, `c * orders + j`.
    pub disturbance: Vec<f64>,
    /// Estimates used by the barrier rows, `c * orders + j`.
    pub estimate: Vec<f64>,
    /// Bounds used by the barrier rows, `c * orders + j`.
    pub bound: Vec<f64>,
    /// The CLF value `V`, if the QP has a CLF row.
    pub clf_value: Option<f64>,
    /// Whether the QP was solved (otherwise the fallback input was applied).
    pub solved: bool,
    /// Wall time of the control step in seconds.
    pub step_time: f64,
}

/// The record of a simulation: names and samples.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// State names.
    pub states: Vec<&'static str>,
    /// Input names.
    pub inputs: Vec<&'static str>,
    /// Barrier names.
    pub barriers: Vec<&'static str>,
    /// Disturbance names.
    pub channels: Vec<&'static str>,
    /// Derivative orders recorded per channel.
    pub orders: usize,
    /// The samples.
    pub samples: Vec<Sample>,
}

impl Record {
    /// The CSV column names: `t`, states, inputs, `slack`, barriers, then per channel and
    /// order `d_<c>[_<j>]`, `est_<c>[_<j>]`, `eps_<c>[_<j>]`, then `clf`, `solved`.
    pub fn columns(&self) -> Vec<String> {
        let mut cols = vec!["t".to_string()];
        cols.extend(self.states.iter().map(|s| s.to_string()));
        cols.extend(self.inputs.iter().map(|s| s.to_string()));
        cols.push("slack".into());
        cols.extend(self.barriers.iter().map(|s| s.to_string()));
        for prefix in ["d", "est", "eps"] {
            for c in &self.channels {
                for j in 0..self.orders {
                    cols.push(match j {
                        0 => format!("{prefix}_{c}"),
                        _ => format!("{prefix}_{c}_{j}"),
                    });
                }
            }
        }
        cols.push("clf".into());
        cols.push("solved".into());
        cols
    }

    /// Writes the record as CSV (one row per sample, header from [`Record::columns`]).
    pub fn write_csv<W: Write>(&self, writer: W) -> Result<(), SimError> {
        let mut w = csv::Writer::from_writer(writer);
        w.write_record(self.columns())?;
        let mut row: Vec<String> = Vec::new();
        for s in &self.samples {
            row.clear();
            row.push(s.t.to_string());
            row.extend(s.x.iter().map(f64::to_string));
            row.extend(s.u.iter().map(f64::to_string));
            row.push(s.slack.to_string());
            row.extend(s.barriers.iter().map(f64::to_string));
            for v in [&s.disturbance, &s.estimate, &s.bound] {
                row.extend(v.iter().map(f64::to_string));
            }
            row.push(s.clf_value.map_or(String::new(), |v| v.to_string()));
            row.push(u8::from(s.solved).to_string());
            w.write_record(&row)?;
        }
        w.flush()?;
        Ok(())
    }

    /// The column of state `name` over time.
    pub fn state(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.states.iter().position(|s| *s == name)?;
        Some(self.samples.iter().map(|s| s.x[i]).collect())
    }

    /// The smallest barrier value over time and barriers.
    pub fn min_barrier(&self) -> f64 {
        self.samples
            .iter()
            .flat_map(|s| s.barriers.iter().copied())
            .fold(f64::INFINITY, f64::min)
    }

    /// Number of samples whose QP was not solved.
    pub fn qp_failures(&self) -> usize {
        self.samples.iter().filter(|s| !s.solved).count()
    }
}

/// Runs the closed loop from `x0` over the horizon and records every sample.
///
/// The controller is started at `settings.t0` (observers reset, Theorem 2 checked).
pub fn simulate<Sys: System>(
    controller: &mut Controller<Sys>,
    x0: &[f64],
    signal: &mut dyn DisturbanceSignal,
    settings: SimSettings,
) -> Result<Record, SimError> {
    let model = Sys::MODEL;
    let n = model.state_dim();
    let m = model.input_dim();
    let channels = model.disturbances.len();
    let sample_time = controller.settings().sample_time;
    let h = settings.integrator_step;
    if !(h.is_finite() && h > 0.0) {
        return Err(SimError::Setting {
            field: "integrator_step",
            reason: format!("{h} must be finite and > 0"),
        });
    }
    let substeps = (sample_time / h).round();
    if substeps < 1.0 || ((substeps * h) - sample_time).abs() > 1e-9 * sample_time {
        return Err(SimError::Setting {
            field: "integrator_step",
            reason: format!("the sample time {sample_time} is not a multiple of {h}"),
        });
    }
    let substeps = substeps as usize;
    if !(settings.horizon.is_finite() && settings.horizon >= 0.0) {
        return Err(SimError::Setting {
            field: "horizon",
            reason: format!("{} must be finite and >= 0", settings.horizon),
        });
    }
    if x0.len() != n {
        return Err(SimError::Setting {
            field: "x0",
            reason: format!("{} entries for {n} states", x0.len()),
        });
    }
    let samples = (settings.horizon / sample_time).round() as usize;
    let orders = signal.orders().max(1);
    let t0 = settings.t0;
    controller
        .start(t0, x0)
        .map_err(|source| SimError::Control { t: t0, source })?;
    let with_observer = controller.integrates_observer();
    let q = if with_observer {
        controller.observer_dim()
    } else {
        0
    };
    // Augmented state [x; xi].
    let mut y = vec![0.0; n + q];
    y[..n].copy_from_slice(x0);
    controller.observer_state(&mut y[n..]);
    let mut plant = Plant::new(n, q, channels, orders, model.input_entries.len());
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
    for k in 0..=samples {
        let t = t0 + k as f64 * sample_time;
        if with_observer {
            controller.set_observer_state(&y[n..]);
        }
        let clock = Instant::now();
        let result = controller
            .step(t, &y[..n])
            .map_err(|source| SimError::Control { t, source })?;
        let step_time = clock.elapsed().as_secs_f64();
        u.copy_from_slice(&result.u);
        signal.evaluate(t, &mut dist);
        let est = &result.estimates;
        let mut estimate = vec![0.0; channels * orders];
        let mut bound = vec![0.0; channels * orders];
        for c in 0..channels {
            for j in 0..orders {
                estimate[c * orders + j] = est.estimate(c, j);
                bound[c * orders + j] = est.bound(c, j);
            }
        }
        record.samples.push(Sample {
            t,
            x: y[..n].to_vec(),
            u: u.clone(),
            slack: result.slack,
            barriers: result.barriers.iter().map(|b| b.b).collect(),
            disturbance: dist.clone(),
            estimate,
            bound,
            clf_value: result.clf.as_ref().map(|c| c.value),
            solved: matches!(result.status, StepStatus::Solved),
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

/// Scratch of the RK4 integrator of the augmented plant.
struct Plant {
    n: usize,
    k: [Vec<f64>; 4],
    stage: Vec<f64>,
    rate: Vec<f64>,
    gain: Vec<f64>,
    dist: Vec<f64>,
    orders: usize,
}

impl Plant {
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
        }
    }

    /// `[x; xi]' = [f + g u + d(t); observer rate]` into `out`.
    fn rate<Sys: System>(
        &mut self,
        controller: &mut Controller<Sys>,
        signal: &dyn DisturbanceSignal,
        t: f64,
        u: &[f64],
        y: &[f64],
        out: &mut [f64],
    ) -> Result<(), SimError> {
        let n = self.n;
        let model = Sys::MODEL;
        controller
            .system()
            .nominal_rate(&y[..n], u, &mut self.rate, &mut self.gain);
        signal.evaluate(t, &mut self.dist);
        for (c, d) in model.disturbances.iter().enumerate() {
            self.rate[d.state] += self.dist[c * self.orders];
        }
        out[..n].copy_from_slice(&self.rate);
        if y.len() > n {
            let (x, xi) = y.split_at(n);
            controller
                .observer_rate(x, u, xi, &mut out[n..])
                .map_err(|source| SimError::Control { t, source })?;
        }
        Ok(())
    }

    fn rk4<Sys: System>(
        &mut self,
        controller: &mut Controller<Sys>,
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
