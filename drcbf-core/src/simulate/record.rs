//! Records of closed-loop runs: one [`Sample`] per control step, CSV output.

use std::io::Write;

use smallvec::SmallVec;

use super::SimError;
use crate::decide::controller::{Fallback, OnAlarm};

/// The numbers of one field of a [`Sample`]: a slice (it dereferences to `[f64]`) stored
/// inline up to six entries, so recording a sample of a small system allocates nothing
/// (56 bytes a field: smallvec's `union` layout, which keeps no separate tag).
pub type Values = SmallVec<[f64; 6]>;

/// One flag per barrier of a [`Sample`], stored inline up to 16 barriers.
pub type Flags = SmallVec<[bool; 16]>;

/// One recorded sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Time.
    pub t: f64,
    /// State.
    pub x: Values,
    /// Applied input.
    pub u: Values,
    /// CLF slack.
    pub slack: f64,
    /// Barrier values.
    pub barriers: Values,
    /// True `d_c^(j)`, `c * orders + j`.
    pub disturbance: Values,
    /// Estimates used by the barrier rows, `c * orders + j`.
    pub estimate: Values,
    /// Bounds used by the barrier rows, `c * orders + j`.
    pub bound: Values,
    /// The CLF value `V`, if the QP has a CLF row.
    pub clf_value: Option<f64>,
    /// Whether the QP was solved.
    pub solved: bool,
    /// The fallback rule whose input was applied when the QP was not solved.
    pub fallback: Option<Fallback>,
    /// Whether an observer proved the disturbance outside its declared bounds
    /// ([`crate::estimate::Estimator::alarms`]).
    pub assumption_violated: bool,
    /// The rule that acted on the alarm ([`crate::decide::controller::StepResult::alarm`]):
    /// with [`OnAlarm::WorstCase`] the estimates and bounds of the alarmed channels are
    /// the worst case of their alarm bounds.
    pub alarm: Option<OnAlarm>,
    /// Per barrier: whether the inputs had lost their authority over it at this sample
    /// ([`crate::decide::controller::BarrierReport::authority_lost`]). Kept in memory, not
    /// written to CSV.
    pub authority_lost: Flags,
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
    /// order `d_<c>[_<j>]`, `est_<c>[_<j>]`, `eps_<c>[_<j>]`, then `clf`, `solved`, `fallback` (the
    /// rule applied when the QP was not solved: `error`, `hold_last`, `safest`),
    /// `assumption_violated`, `on_alarm` (the rule that acted: `continue`, `worst_case`).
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
        cols.push("fallback".into());
        cols.push("assumption_violated".into());
        cols.push("on_alarm".into());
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
            row.push(
                match s.fallback {
                    None => "",
                    Some(Fallback::Error) => "error",
                    Some(Fallback::HoldLast) => "hold_last",
                    Some(Fallback::Safest) => "safest",
                }
                .to_string(),
            );
            row.push(u8::from(s.assumption_violated).to_string());
            row.push(
                match s.alarm {
                    None => "",
                    Some(OnAlarm::Continue) => "continue",
                    Some(OnAlarm::WorstCase) => "worst_case",
                    Some(OnAlarm::Stop) => "stop",
                }
                .to_string(),
            );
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

    /// Number of samples whose QP was not solved and whose input came from the fallback
    /// rule.
    pub fn qp_failures(&self) -> usize {
        self.samples.iter().filter(|s| !s.solved).count()
    }

    /// Number of samples whose input came from the controller's fallback rule.
    pub fn fallbacks(&self) -> usize {
        self.samples.iter().filter(|s| s.fallback.is_some()).count()
    }

    /// The Theorem-1 margin `max |d_c^(j) - y_hat_{c,j}| - eps_{c,j}` over the samples,
    /// the channels `c` and the orders `j < orders[c]` (and `j <` the orders the record
    /// holds; channels beyond `orders` are not compared): `<= 0` means the bounds enclosed
    /// the estimation errors at every sample. `None` if no entry was compared.
    ///
    /// ```
    /// use drcbf_core::simulate::{Record, Sample, Values};
    /// let sample = |d: f64, est: f64, eps: f64| Sample {
    ///     t: 0.0, x: Values::new(), u: Values::new(), slack: 0.0, barriers: Values::new(),
    ///     disturbance: Values::from_slice(&[d]), estimate: Values::from_slice(&[est]),
    ///     bound: Values::from_slice(&[eps]), clf_value: None, solved: true, fallback: None,
    ///     assumption_violated: false, alarm: None, authority_lost: Default::default(),
    ///     step_time: 0.0,
    /// };
    /// let record = Record {
    ///     states: vec![], inputs: vec![], barriers: vec![], channels: vec!["w"], orders: 1,
    ///     samples: vec![sample(1.0, 0.8, 0.3), sample(1.0, 0.5, 0.4)],
    /// };
    /// // max(0.2 - 0.3, 0.5 - 0.4) = 0.1: the second sample's bound failed.
    /// assert!((record.theorem1_margin(&[1]).unwrap() - 0.1).abs() < 1e-15);
    /// assert_eq!(record.theorem1_margin(&[0]), None);
    /// ```
    pub fn theorem1_margin(&self, orders: &[usize]) -> Option<f64> {
        self.theorem1_margin_where(orders, |_| true)
    }

    /// [`Self::theorem1_margin`] over the samples that pass `keep` (the samples at which
    /// the disturbance obeys its declared bounds, say).
    pub fn theorem1_margin_where(
        &self,
        orders: &[usize],
        keep: impl Fn(&Sample) -> bool,
    ) -> Option<f64> {
        let per = self.orders;
        let mut margin: Option<f64> = None;
        for s in self.samples.iter().filter(|s| keep(s)) {
            for (c, &q) in orders.iter().enumerate().take(self.channels.len()) {
                for j in 0..q.min(per) {
                    let i = c * per + j;
                    let (Some(d), Some(e), Some(b)) =
                        (s.disturbance.get(i), s.estimate.get(i), s.bound.get(i))
                    else {
                        continue;
                    };
                    let m = (d - e).abs() - b;
                    margin = Some(margin.map_or(m, |old| old.max(m)));
                }
            }
        }
        margin
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Six numbers inline in 56 bytes (the `union` layout), and a seventh spills.
    #[cfg(target_pointer_width = "64")]
    #[test]
    fn values_hold_six_numbers_in_56_bytes() {
        assert_eq!(core::mem::size_of::<Values>(), 56);
        let six = Values::from_slice(&[1.0; 6]);
        assert!(!six.spilled());
        let seven = Values::from_slice(&[1.0; 7]);
        assert!(seven.spilled());
    }
}
