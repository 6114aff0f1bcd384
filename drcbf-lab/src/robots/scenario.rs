//! What the robot scenarios of [`crate::robots`] share: the two compared runs, the
//! figures of a run, the errors of setting one up.
//!
//! Every scenario compares one controller with two sources of disturbance information
//! ([`drcbf::estimate::SourceKind`]) on the same disturbance signal:
//!
//! | run        | source     | barrier rows (20)                                        |
//! |------------|------------|----------------------------------------------------------|
//! | `baseline` | ignored    | `y_hat = 0`, `eps = 0`: the disturbance is ignored       |
//! | `drcbf`    | observers  | `y_hat = w_hat_sat`, `mu_r = sum k_j Gamma_j(eps_sat)` (12), (13), (19) |
//!
//! The Theorem-1 margin of an observer run is
//! `max_t max_{c, j} |d_c^(j)(t) - w_hat_sat_{c,j}(t)| - eps_sat_{c,j}(t)` over the
//! channels `c` and the derivative orders `j` the barrier rows use: `<= 0` means the
//! saturated bounds enclosed the true errors at every sample.

use core::fmt;

use drcbf::System;
use drcbf::decide::controller::{BuildError, ControllerBuilder};
use drcbf::estimate::{ObserverUpdate, SourceKind};
use drcbf::simulate::{Record, SimError};

/// The compared runs of a robot scenario.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Run {
    /// The disturbance is ignored (the baseline of \[5\]).
    Baseline,
    /// The observer source: the DRCBF.
    Drcbf,
}

/// Both runs, in report order.
pub const RUNS: [Run; 2] = [Run::Baseline, Run::Drcbf];

impl Run {
    /// The run's name in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Run::Baseline => "baseline",
            Run::Drcbf => "drcbf",
        }
    }

    /// The source of disturbance information.
    pub fn source_kind(self) -> SourceKind {
        match self {
            Run::Baseline => SourceKind::Ignored,
            Run::Drcbf => SourceKind::Observer,
        }
    }

    /// `builder` with this run's source: the disturbance ignored, or continuous-time observers (9).
    pub fn source<Sys: System>(self, builder: ControllerBuilder<Sys>) -> ControllerBuilder<Sys> {
        match self {
            Run::Baseline => builder.ignore_disturbance(),
            Run::Drcbf => builder.observers(ObserverUpdate::Continuous),
        }
    }
}

impl fmt::Display for Run {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

/// The smallest value of one barrier over a run.
#[derive(Clone, Debug, PartialEq)]
pub struct BarrierMin {
    /// The barrier.
    pub name: &'static str,
    /// Its smallest value over the samples.
    pub min: f64,
}

/// A named figure of how well a run did its task (distance to a goal, speed error, ...).
#[derive(Clone, Debug, PartialEq)]
pub struct Tracking {
    /// What is measured, with its unit.
    pub name: &'static str,
    /// The value.
    pub value: f64,
}

/// The figures of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    /// Which run.
    pub run: Run,
    /// Smallest barrier value over time and barriers.
    pub min_barrier: f64,
    /// Smallest value of each barrier, in declaration order.
    pub min_barrier_each: Vec<BarrierMin>,
    /// Whether a boundary was crossed (`min_barrier < 0`).
    pub violated: bool,
    /// Samples whose QP was not solved.
    pub qp_failures: usize,
    /// Samples whose input came from the controller's fallback rule.
    pub fallbacks: usize,
    /// Theorem-1 margin (observer run only; `<= 0`: the bounds held).
    pub theorem1_margin: Option<f64>,
    /// Number of control samples.
    pub steps: usize,
    /// The scenario's task figures.
    pub tracking: Vec<Tracking>,
}

/// A completed run.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The robot scenario's name.
    pub robot: &'static str,
    /// Which run.
    pub run: Run,
    /// Every sample.
    pub record: Record,
    /// Its figures.
    pub summary: RunSummary,
}

/// Why a scenario could not be set up or completed.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The controller could not be built.
    #[error("controller: {0}")]
    Build(#[from] BuildError),
    /// The simulation failed.
    #[error("simulation: {0}")]
    Sim(#[from] SimError),
    /// The record lacks a column the summary needs.
    #[error("the record has no state `{0}`")]
    MissingState(&'static str),
    /// No robot scenario of this name.
    #[error("no robot scenario `{name}` (known: {known})")]
    UnknownRobot {
        /// The name asked for.
        name: String,
        /// The known names.
        known: String,
    },
}

/// The figures of `record`. `needed[c]` is the number of derivative orders of channel
/// `c` the barrier rows use ([`drcbf::derive::Derivation::required_orders`]).
pub fn summarize(
    run: Run,
    record: &Record,
    needed: &[usize],
    tracking: Vec<Tracking>,
) -> RunSummary {
    let mut min_each: Vec<BarrierMin> = record
        .barriers
        .iter()
        .map(|&name| BarrierMin {
            name,
            min: f64::INFINITY,
        })
        .collect();
    for s in &record.samples {
        for (m, b) in min_each.iter_mut().zip(&s.barriers) {
            m.min = m.min.min(*b);
        }
    }
    let min_barrier = min_each.iter().map(|m| m.min).fold(f64::INFINITY, f64::min);
    RunSummary {
        run,
        min_barrier,
        min_barrier_each: min_each,
        violated: min_barrier < 0.0,
        qp_failures: record.qp_failures(),
        fallbacks: record.fallbacks(),
        theorem1_margin: (run.source_kind() == SourceKind::Observer)
            .then(|| record.theorem1_margin(needed).unwrap_or(f64::NEG_INFINITY)),
        steps: record.samples.len(),
        tracking,
    }
}

/// The last value of state `name` in `record`.
pub fn final_state(record: &Record, name: &'static str) -> Result<f64, ScenarioError> {
    let i = record
        .states
        .iter()
        .position(|s| *s == name)
        .ok_or(ScenarioError::MissingState(name))?;
    Ok(record
        .samples
        .last()
        .and_then(|s| s.x.get(i))
        .copied()
        .unwrap_or(f64::NAN))
}

/// The column of state `name` in `record`.
pub fn state_column(record: &Record, name: &'static str) -> Result<Vec<f64>, ScenarioError> {
    record.state(name).ok_or(ScenarioError::MissingState(name))
}

/// Assumption-1 bounds of `a cos(w t + phase)` with 10 % margin:
/// `delta_j = 1.1 |a| w^j`, `j = 0..N`.
pub fn sinusoid_bounds<const N: usize>(wave: (f64, f64, f64)) -> [f64; N] {
    let (a, w, _) = wave;
    let mut out = [0.0; N];
    let mut scale = 1.1 * a.abs();
    for o in &mut out {
        *o = scale;
        scale *= w;
    }
    out
}

/// Checks Assumption 1 for a signal by sampling: the largest `|d_c^(j)(t)| / delta_{c,j}`
/// over `t = k * dt`, `k = 0..steps`, the channels and the orders the signal provides
/// (`delta[c][j]`; orders without a bound are skipped). `<= 1` means the bounds held.
pub fn assumption1_ratio(
    signal: &dyn drcbf::simulate::DisturbanceSignal,
    delta: &[&[f64]],
    dt: f64,
    steps: usize,
) -> f64 {
    let orders = signal.orders();
    let mut out = vec![0.0; delta.len() * orders];
    let mut worst = 0.0_f64;
    for k in 0..=steps {
        signal.evaluate(k as f64 * dt, &mut out);
        for (c, bounds) in delta.iter().enumerate() {
            for (j, bound) in bounds.iter().enumerate().take(orders) {
                worst = worst.max(out[c * orders + j].abs() / bound);
            }
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use drcbf::simulate::{Sample, Sinusoids, Values};

    fn sample(t: f64, b: [f64; 2], d: [f64; 2], est: [f64; 2], eps: [f64; 2]) -> Sample {
        Sample {
            t,
            x: Values::from_slice(&[t]),
            u: Values::from_slice(&[0.0]),
            slack: 0.0,
            barriers: Values::from_slice(&b),
            disturbance: Values::from_slice(&d),
            estimate: Values::from_slice(&est),
            bound: Values::from_slice(&eps),
            clf_value: None,
            solved: t < 0.5,
            fallback: None,
            assumption_violated: false,
            alarm: None,
            authority_lost: Default::default(),
            step_time: 0.0,
        }
    }

    #[test]
    fn summary_reads_minima_failures_and_the_margin_of_used_orders() {
        let record = Record {
            states: vec!["p"],
            inputs: vec!["u"],
            barriers: vec!["a", "b"],
            channels: vec!["w"],
            orders: 2,
            samples: vec![
                sample(0.0, [1.0, 2.0], [1.0, 5.0], [0.9, 0.0], [0.2, 0.1]),
                sample(1.0, [-0.5, 3.0], [1.0, 5.0], [0.7, 0.0], [0.2, 0.1]),
            ],
        };
        let s = summarize(Run::Drcbf, &record, &[1], vec![]);
        assert_eq!(s.min_barrier, -0.5);
        assert_eq!(s.min_barrier_each[1].min, 2.0);
        assert!(s.violated);
        assert_eq!((s.qp_failures, s.fallbacks, s.steps), (1, 0, 2));
        // Only order 0 is used: max(0.1 - 0.2, 0.3 - 0.2) = 0.1; order 1 (error 5) not.
        let margin = s.theorem1_margin.unwrap();
        assert!((margin - 0.1).abs() < 1e-12, "{margin}");
        assert_eq!(
            summarize(Run::Baseline, &record, &[1], vec![]).theorem1_margin,
            None
        );
        assert!((record.theorem1_margin(&[2]).unwrap() - 4.9).abs() < 1e-12);
        assert_eq!(final_state(&record, "p").unwrap(), 1.0);
        assert!(matches!(
            final_state(&record, "q"),
            Err(ScenarioError::MissingState("q"))
        ));
    }

    #[test]
    fn assumption1_ratio_of_a_sinusoid() {
        let s = Sinusoids::new(&[(2.0, 0.5, 0.3)], 3);
        let r = assumption1_ratio(&s, &[&[2.0, 1.0, 0.5]], 0.01, 4000);
        assert!(r <= 1.0 + 1e-12 && r > 0.999, "{r}");
        let r = assumption1_ratio(&s, &[&[2.0, 0.9, 0.5]], 0.01, 4000);
        assert!(r > 1.1, "{r}");
    }
}
