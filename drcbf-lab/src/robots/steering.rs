//! What the robots of the dynamic extension share: three compared controllers on one
//! disturbance, and the figures of a run (safety, the goal, how much of each input was
//! used).
//!
//! A barrier's row holds only the inputs of its relative degree
//! ([`drcbf::derive::BarrierStructure::input_orders`]); an input that appears later
//! never acts in it. [`drcbf::derive::Extension`] integrates inputs until the chosen
//! ones appear together ([`drcbf::model::Extended`] has the proof). Every robot of this
//! family compares, on the same disturbance signal:
//!
//! | variant | system | source | |
//! |---|---|---|---|
//! | `baseline` | extended | disturbance ignored | the filter of \[5\] with every input acting |
//! | `plain` | declared | observers | the DRCBF without the extension: only the low-order inputs act |
//! | `extended` | extended | observers | the DRCBF with the extension |
//!
//! so that `plain` against `extended` isolates the extension and `baseline` against
//! `extended` the disturbance rejection.

use core::fmt;

use drcbf::derive::ExtensionError;
use drcbf::simulate::Record;
use serde::Serialize;

use crate::robots::ScenarioError;

/// The compared controllers of a robot of the dynamic extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// The extended system, the disturbance ignored.
    Baseline,
    /// The declared system with observers: no extension.
    Plain,
    /// The extended system with observers.
    Extended,
}

/// Every variant, in report order.
pub const VARIANTS: [Variant; 3] = [Variant::Baseline, Variant::Plain, Variant::Extended];

impl Variant {
    /// The variant's name in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Baseline => "baseline",
            Variant::Plain => "plain",
            Variant::Extended => "extended",
        }
    }

    /// Whether the variant runs on the extended system.
    pub fn is_extended(self) -> bool {
        self != Variant::Plain
    }
}

impl fmt::Display for Variant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

/// Why a robot of the dynamic extension could not be set up or run.
#[derive(Debug, thiserror::Error)]
pub enum SteeringError {
    /// The extension could not be made.
    #[error("extension: {0}")]
    Extension(#[from] ExtensionError),
    /// The extended system refused a state or input.
    #[error("extended system: {0}")]
    Extended(#[from] drcbf::model::ExtendedError),
    /// A name of the extended system is missing.
    #[error("name: {0}")]
    Name(#[from] drcbf::model::NameError),
    /// Building or running the controller failed.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
}

impl From<drcbf::decide::controller::BuildError> for SteeringError {
    fn from(e: drcbf::decide::controller::BuildError) -> Self {
        SteeringError::Scenario(e.into())
    }
}

impl From<drcbf::simulate::SimError> for SteeringError {
    fn from(e: drcbf::simulate::SimError) -> Self {
        SteeringError::Scenario(e.into())
    }
}

/// How much of one input a run used: the applied input (for an extended input, the state
/// of its chain that the plant receives).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InputUse {
    /// The input of the declared system.
    pub name: &'static str,
    /// Mean of `|u|` over the samples.
    pub mean_abs: f64,
    /// Largest `|u|`.
    pub max_abs: f64,
    /// Mean of `|u - u_first|` over the samples (how far the filter moved it from where
    /// it started: 0 for an input the filter never touched and the policy held).
    pub mean_change: f64,
}

/// The figures of one run of a robot of the dynamic extension.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SteeringSummary {
    /// Which controller.
    pub variant: Variant,
    /// Smallest value of the declared barriers (the bound barriers of an extended run
    /// are in [`Self::min_bound_barrier`]).
    pub min_barrier: f64,
    /// Smallest value of the bound barriers (`None` without them).
    pub min_bound_barrier: Option<f64>,
    /// Distance to the goal at the end.
    pub goal_distance: f64,
    /// Whether the goal was reached (`goal_distance` below the scenario's tolerance).
    pub reached_goal: bool,
    /// Samples whose QP was infeasible or failed.
    pub qp_failures: usize,
    /// Samples whose input came from the fallback.
    pub fallbacks: usize,
    /// The Theorem-1 margin of an observer run (`<= 0`: the bounds held).
    pub theorem1_margin: Option<f64>,
    /// Input use, per input of the declared system.
    pub input_use: Vec<InputUse>,
    /// Number of samples.
    pub steps: usize,
}

/// The applied input `name` over `record`: the state of that name (an extended input)
/// or the input of that name.
pub fn applied_input(record: &Record, name: &'static str) -> Result<Vec<f64>, ScenarioError> {
    if let Some(column) = record.state(name) {
        return Ok(column);
    }
    let j = record
        .inputs
        .iter()
        .position(|u| *u == name)
        .ok_or(ScenarioError::MissingState(name))?;
    Ok(record.samples.iter().map(|s| s.u[j]).collect())
}

/// The figures of `record`: `declared` barriers come first in the record (the bound
/// barriers after them), `inputs` are the declared system's inputs, `needed` the
/// derivative orders the rows use per channel (observer runs), `goal_distance` and
/// `tolerance` the task.
pub fn summarize(
    variant: Variant,
    record: &Record,
    declared: usize,
    inputs: &[&'static str],
    needed: Option<&[usize]>,
    goal_distance: f64,
    tolerance: f64,
) -> Result<SteeringSummary, ScenarioError> {
    let mut min = f64::INFINITY;
    let mut bound: Option<f64> = None;
    for s in &record.samples {
        for (k, &b) in s.barriers.iter().enumerate() {
            if k < declared {
                min = min.min(b);
            } else {
                bound = Some(bound.map_or(b, |m| m.min(b)));
            }
        }
    }
    let input_use = inputs
        .iter()
        .map(|&name| {
            let u = applied_input(record, name)?;
            let n = u.len().max(1) as f64;
            let first = u.first().copied().unwrap_or(0.0);
            Ok(InputUse {
                name,
                mean_abs: u.iter().map(|v| v.abs()).sum::<f64>() / n,
                max_abs: u.iter().fold(0.0_f64, |m, v| m.max(v.abs())),
                mean_change: u.iter().map(|v| (v - first).abs()).sum::<f64>() / n,
            })
        })
        .collect::<Result<Vec<_>, ScenarioError>>()?;
    Ok(SteeringSummary {
        variant,
        min_barrier: min,
        min_bound_barrier: bound,
        goal_distance,
        reached_goal: goal_distance <= tolerance,
        qp_failures: record.qp_failures(),
        fallbacks: record.fallbacks(),
        theorem1_margin: needed
            .map(|orders| record.theorem1_margin(orders).unwrap_or(f64::NEG_INFINITY)),
        input_use,
        steps: record.samples.len(),
    })
}

impl fmt::Display for SteeringSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:<9} min b {:>10.3e}  goal {:>7.3} ({})  infeasible {:>4}  fallbacks {:>4}",
            self.variant,
            self.min_barrier,
            self.goal_distance,
            if self.reached_goal {
                "reached"
            } else {
                "not reached"
            },
            self.qp_failures,
            self.fallbacks
        )?;
        if let Some(b) = self.min_bound_barrier {
            write!(f, "  min bound {b:.3e}")?;
        }
        if let Some(m) = self.theorem1_margin {
            write!(f, "  margin {m:.1e}")?;
        }
        for u in &self.input_use {
            write!(
                f,
                "  {}: mean |u| {:.3}, max {:.3}, moved {:.3}",
                u.name, u.mean_abs, u.max_abs, u.mean_change
            )?;
        }
        Ok(())
    }
}
