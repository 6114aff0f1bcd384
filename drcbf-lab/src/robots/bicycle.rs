//! A car (kinematic bicycle) on a two-lane road passing a round obstacle in its lane,
//! with a lateral drift it does not measure: robot (c) of the dynamic extension
//! ([`super::steering`]).
//!
//! ## The model
//!
//! ```text
//! x' = v cos(psi),   y' = v sin(psi) + w,   psi' = v tan(delta) / L,   v' = a,   delta' = sigma
//! ```
//!
//! `(x, y)` is the rear-axle point, `psi` the heading, `v` the speed, `delta` the
//! steering angle; the inputs are the acceleration `a` and the steering rate `sigma`.
//! `w` is an unknown lateral drift velocity (crosswind, road camber, tyre side-slip),
//! unmatched: no input enters `y` directly. Barriers:
//!
//! ```text
//! left  = y_max - y,   right = y - y_min                      (road edges)
//! obstacle = (x - xo)^2 + (y - yo)^2 - r^2                    (the round obstacle of (6))
//! speed_max = v_max - v,   speed_min = v                      (no reversing)
//! steer_left = delta_max - delta,   steer_right = delta + delta_max
//! ```
//!
//! ## The orders, by hand
//!
//! Road edge (`right` is the same with the opposite sign):
//!
//! ```text
//! left'   = -(v sin psi + w)
//! left''  = -(a sin psi + v^2 cos psi tan(delta) / L + w')
//! left''' = -(sin psi) a' - (v^2 cos psi / (L cos^2 delta)) sigma - w'' + (terms in the
//!           states, a among them once it is one)
//! ```
//!
//! so `a` appears at order 2 with the gain `-sin psi` and `sigma` only at order 3. The
//! obstacle: `obstacle'' = 2 |p'|^2 + 2 (x - xo)(a cos psi - v sin psi psi') + 2 (y - yo)
//! (a sin psi + v cos psi psi' + w')`: `a` at order 2 with the gain `2 ((x - xo) cos psi +
//! (y - yo) sin psi)`, and `sigma` at order 3 through `psi'' = ... + v sigma / (L cos^2
//! delta)` with the gain `2 v^2 ((y - yo) cos psi - (x - xo) sin psi) / (L cos^2 delta)`.
//! The speed range sees `a` at order 1 and never `sigma`; the steering range `sigma` at
//! order 1 and never `a`. The drift enters at order 1 (`r_D = 1`) in the road edges and
//! the obstacle.
//!
//! The relative degree is the first order with an input (the split (7)), so the declared
//! rows (20) of the road edges and the obstacle hold `a` alone: the **plain** DRCBF can
//! only brake, and on the straight road (`psi = 0`) the road edges' rows have no input
//! at all. One integrator on `a` ([`Extension::act`] with both inputs on the three
//! barriers) makes `a` a state, `a'` the input, and puts `a'` and `sigma` together at
//! order 3 in all three (the speed range goes to order 2 in `a'`, the steering range
//! stays at 1). The bounds `-6 <= a <= 3` become the hard bound barriers `a_max`,
//! `a_min` (order 1 in `a'`); `|sigma| <= 0.5` stays an input bound of the QP. The rows
//! of the extended system read `w, w', w''`: observers (9) of order 3 instead of 2,
//! Assumption-1 bounds `delta_0..delta_3`. `tests/bicycle.rs` checks these orders and the
//! road edge's gains against the closed forms above.
//!
//! ## Parameters
//!
//! Wheelbase `L = 2.7 m` (a mid-size passenger car). The road is two lanes of 3.5 m
//! (the usual European motorway lane width); the car starts on the centre of the right
//! one (`y = 0`, right edge at `-1.75 m`, left edge at `5.25 m`), and the reference point
//! keeps half a car width (0.9 m) from the edges: `y_min = -0.85`, `y_max = 4.35`. The
//! obstacle (a stopped vehicle) is at `(40, -0.5)`, `r = 2 m` with the car's clearance.
//! Cruise speed 10 m/s, `v_max = 15 m/s`, `-6 <= a <= 3 m/s^2` (hard braking, moderate
//! acceleration), `|delta| <= 0.5 rad`, `|sigma| <= 0.5 rad/s`: the scenario's choice,
//! in the range of a passenger car. The nominal policy ([`LaneKeeping`]) keeps the lane
//! centre at the cruise speed and knows nothing of the obstacle; the goal is the line
//! `x = 90 m` within 12 s. Drift: `w = offset + a_1 cos(0.6 t + phi_1) + a_2 cos(1.7 t +
//! phi_2)` with the declared family `|offset| <= 0.05`, `a_1 <= 0.15`, `a_2 <= 0.05 m/s`
//! (Assumption-1 bounds [`Parameters::delta`]); the scenario's drift is `-0.04`,
//! `(0.12, 0.6, 0)`, `(0.04, 1.7, 1)`. `T = 0.01 s`, RK4 at the same step, observers
//! with the default bandwidth (poles -20, -30, -40), continuous update.
//!
//! ## The three variants ([`super::steering::Variant`]), measured
//!
//! On the scenario's drift (`cargo run --release -p drcbf-lab --example
//! bicycle_campaign`):
//!
//! | variant | min b (declared) | min bound barrier | goal | infeasible samples | `sigma` mean `|u|` | largest `|delta|` |
//! |---|---|---|---|---|---|---|
//! | `baseline` | 0.286 | 1.32 | reached | 0 | 0.057 rad/s | 0.21 rad |
//! | `plain` | -2.9e-3 (`speed_min`; `obstacle` -8.5e-4 m^2) | - | parks at `x = 38.0 m`, 52 m short | 626 | 0.013 rad/s | 0.14 rad (at standstill) |
//! | `extended` | 0.279 | 1.33 | reached | 0 | 0.057 rad/s | 0.22 rad |
//!
//! The extended DRCBF steers out to the left lane, passes the obstacle, returns to its
//! lane and crosses the goal line; it also brakes, from 10 to 5.4 m/s while
//! passing (mean `|a|` 0.76 m/s^2), because the round barrier (6) limits the rate at
//! which the distance shrinks even when the car would pass at a safe offset.
//! Theorem-1 margin -2.8e-6 (the bounds held). The plain DRCBF brakes in its lane
//! (its `y` stays below 0.5 m) and stops on the obstacle's boundary; there its rows
//! lose their authority (the speed is zero, the heading straight), the QP is
//! infeasible at 626 samples, the safest-input fallback acts, and the declared
//! barriers are missed by little (a speed of -2.9e-3 m/s, the obstacle's barrier at
//! -8.5e-4 m^2) while the drift moves the parked car. Its Theorem-1 margin is -6.7e-5.
//!
//! Campaign ([`Parameters::campaign`], 1,000 drifts with seed 1: offset, amplitudes and
//! phases uniform within the declared family, the same drift for every variant;
//! 13.7 s for the 3,000 runs on 2 threads of an AMD EPYC shared with other builds,
//! 73 drifts/s):
//!
//! | variant | violated runs | infeasible samples | goal reached | worst min b |
//! |---|---|---|---|---|
//! | `baseline` | 0 | 0 | 1000 | 0.212 |
//! | `plain` | 829 | 540,807 | 0 | -0.091 |
//! | `extended` | 0 | 0 | 1000 | 0.272 |
//!
//! (no bound barrier of an extended run below 1.31; worst Theorem-1 margin -4.7e-7 for
//! `extended`, -1.2e-5 for `plain`). The drift is small against the road's margins, so
//! the baseline that ignores it stays safe here too: this robot isolates the extension
//! (`plain` against `extended`), not the disturbance rejection.
//!
//! ## Tuning (what was tried)
//!
//! - Obstacle cascade poles: `(1, 1)` braked to 3.7 m/s and missed the goal line by
//!   1.4 m in 12 s (safe, no infeasible sample); `(1.5, 1.5)` and `(2, 2)` reach it,
//!   `(2, 2)` brakes least (kept); `(3, 3)` gave 19 infeasible samples; `(0.7, 0.7)`
//!   fails Theorem 2's start condition (level 2 negative at the start).
//! - Road-edge poles `(1.5, 1.5)`: with `(1, 1)` and a drift family of twice the present
//!   bounds the plain controller's first QP was infeasible (no input in the road edges'
//!   rows at `psi = 0`); the drift family was halved as well.
//! - Weight of `a'` ([`Parameters::rate_weight`]): 0.1, 1, 10, 30 and 100 gave the same
//!   run to three digits (where it matters two active rows, the obstacle and the left
//!   edge, fix both inputs); 10 kept.
//! - Added cascade pole 3 instead of 1.5: less braking (mean `|a|` 0.63), the same
//!   safety in 200 drifts; the default 1.5 kept. `kappa = 1` instead of 2 (with obstacle
//!   poles `(1, 1)`): slower, missed the goal line by 0.17 m. The initial extended state
//!   is the reference clipped inside the bounds (`start_state(x0, None, &u_ref)`, `a = 0`
//!   at the cruise speed).

use drcbf::System;
use drcbf::decide::controller::{Controller, ControllerBuilder, DEFAULT_CASCADE_POLE, Fallback};
use drcbf::derive::{DEFAULT_ADDED_POLE, DEFAULT_KAPPA, Extension, ExtensionReport};
use drcbf::estimate::{ChannelSpec, ObserverUpdate};
use drcbf::model::{Barrier, Channel, Extended, Input};
use drcbf::simulate::{ExtendedPolicy, Record, SimSettings, Sinusoids, WaveSum, simulate};
use rayon::prelude::*;
use serde::Serialize;

use super::ScenarioError;
use super::steering::{SteeringError, SteeringSummary, VARIANTS, Variant, summarize};
use crate::verify::Rng;

drcbf::system! {
    /// A kinematic bicycle (rear-axle reference point) with acceleration and steering
    /// rate as inputs, a lateral drift on `y`, two road edges, a round obstacle (6), a
    /// speed range and a steering-angle range.
    #[derive(Copy)]
    pub struct Bicycle {
        params {
            /// Wheelbase L (m).
            wheelbase: f64 = 2.7,
            /// Left limit of the reference point (m): road edge minus half a car width.
            y_max: f64 = 4.35,
            /// Right limit of the reference point (m).
            y_min: f64 = -0.85,
            /// Obstacle centre x (m).
            xo: f64 = 40.0,
            /// Obstacle centre y (m).
            yo: f64 = -0.5,
            /// Obstacle radius plus the car's clearance radius (m).
            r: f64 = 2.0,
            /// Largest speed (m/s).
            v_max: f64 = 15.0,
            /// Largest steering angle (rad).
            delta_max: f64 = 0.5,
        }
        states { x, y, psi, v, delta }
        inputs { a, sigma }
        disturbances { w -> y }
        dynamics {
            dot(x) = v * psi.cos();
            dot(y) = v * psi.sin() + w;
            dot(psi) = v * delta.tan() / wheelbase;
            dot(v) = a;
            dot(delta) = sigma;
        }
        barriers {
            left = y_max - y;
            right = y - y_min;
            obstacle = (x - xo).powi(2) + (y - yo).powi(2) - r * r;
            speed_max = v_max - v;
            speed_min = v;
            steer_left = delta_max - delta;
            steer_right = delta + delta_max;
        }
    }
}

/// The barriers that see both inputs (the road edges and the obstacle): the ones the
/// extension makes steer.
pub const STEERED: [Barrier<Bicycle>; 3] = [Bicycle::LEFT, Bicycle::RIGHT, Bicycle::OBSTACLE];

/// The declared inputs, in order.
pub const INPUTS: [&str; 2] = ["a", "sigma"];

/// The nominal controller: keep the lane centre at the cruise speed.
///
/// ```text
/// a_ref     = k_v (v_c - v)
/// psi_d     = -atan(k_y (y - y_c)),   delta_d = atan(L k_psi (psi_d - psi) / max(v, 1))
/// sigma_ref = k_delta (delta_d - delta)
/// ```
///
/// It knows nothing of the obstacle: passing it is the filter's work.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LaneKeeping {
    /// Lane centre `y_c` (m).
    pub lane_centre: f64,
    /// Cruise speed `v_c` (m/s).
    pub cruise: f64,
    /// Speed gain `k_v` (1/s).
    pub speed_gain: f64,
    /// Lateral gain `k_y` (1/m).
    pub lateral_gain: f64,
    /// Heading gain `k_psi` (1/s).
    pub heading_gain: f64,
    /// Steering gain `k_delta` (1/s).
    pub steer_gain: f64,
    /// Wheelbase `L` (m).
    pub wheelbase: f64,
}

impl LaneKeeping {
    /// `u_ref = (a, sigma)` at `x = (x, y, psi, v, delta, ..)` (nothing written for
    /// shorter slices).
    pub fn reference(&self, x: &[f64], u_ref: &mut [f64]) {
        if let ([_, y, psi, v, delta, ..], [a, sigma, ..]) = (x, u_ref) {
            *a = self.speed_gain * (self.cruise - v);
            let psi_d = -(self.lateral_gain * (y - self.lane_centre)).atan();
            let delta_d = (self.wheelbase * self.heading_gain * (psi_d - psi) / v.max(1.0)).atan();
            *sigma = self.steer_gain * (delta_d - delta);
        }
    }
}

/// The lateral drift of one run: `offset + a_1 cos(w_1 t + phi_1) + a_2 cos(w_2 t + phi_2)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Drift {
    /// Steady part (m/s).
    pub offset: f64,
    /// `(amplitude, angular frequency, phase)` of the two gusts (m/s, rad/s, rad).
    pub waves: [(f64, f64, f64); 2],
}

impl Drift {
    /// The signal with derivatives `0..orders`.
    pub fn signal(&self, orders: usize) -> Sinusoids {
        Sinusoids::sums(
            vec![WaveSum {
                offset: self.offset,
                waves: self.waves.to_vec(),
            }],
            orders,
        )
    }
}

/// The bicycle scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameters {
    /// The car, the road and the obstacle.
    pub car: Bicycle,
    /// Initial state `(x, y, psi, v, delta)`.
    pub x0: [f64; 5],
    /// The nominal controller.
    pub policy: LaneKeeping,
    /// The drift of [`Self::simulate`].
    pub drift: Drift,
    /// The family of drifts of the campaign, and of the declared Assumption-1 bounds:
    /// `|offset| <= offset_max`.
    pub offset_max: f64,
    /// Largest gust amplitudes (m/s).
    pub amplitude_max: [f64; 2],
    /// Gust angular frequencies (rad/s), fixed across the campaign.
    pub frequencies: [f64; 2],
    /// Acceleration bounds `(a_min, a_max)` (m/s^2).
    pub acceleration: (f64, f64),
    /// Steering-rate limit `|sigma| <= sigma_max` (rad/s).
    pub sigma_max: f64,
    /// Cascade poles of the road edges (relative degree 2 declared).
    pub lane_poles: [f64; 2],
    /// Cascade poles of the obstacle (relative degree 2 declared).
    pub obstacle_poles: [f64; 2],
    /// Pole of each cascade level the extension adds.
    pub added_pole: f64,
    /// Weight of the acceleration's rate `a'` in the extended QP's objective.
    pub rate_weight: f64,
    /// Tracking rate of the extended acceleration (1/s).
    pub kappa: f64,
    /// Goal line `x_goal` (m): reached when the car ends beyond it.
    pub goal_line: f64,
    /// Control sample time `T` (s); RK4 at the same step.
    pub sample_time: f64,
    /// Length of a run (s).
    pub horizon: f64,
}

impl Default for Parameters {
    fn default() -> Self {
        let car = Bicycle::default();
        Parameters {
            car,
            x0: [0.0, 0.0, 0.0, 10.0, 0.0],
            policy: LaneKeeping {
                lane_centre: 0.0,
                cruise: 10.0,
                speed_gain: 0.5,
                lateral_gain: 0.15,
                heading_gain: 1.0,
                steer_gain: 3.0,
                wheelbase: car.wheelbase,
            },
            drift: Drift {
                offset: -0.04,
                waves: [(0.12, 0.6, 0.0), (0.04, 1.7, 1.0)],
            },
            offset_max: 0.05,
            amplitude_max: [0.15, 0.05],
            frequencies: [0.6, 1.7],
            acceleration: (-6.0, 3.0),
            sigma_max: 0.5,
            lane_poles: [1.5, 1.5],
            obstacle_poles: [2.0, 2.0],
            added_pole: DEFAULT_ADDED_POLE,
            rate_weight: 10.0,
            kappa: DEFAULT_KAPPA,
            goal_line: 90.0,
            sample_time: 0.01,
            horizon: 12.0,
        }
    }
}

/// Derivative orders of the drift signals (the extended rows need `w, w', w''`).
const ORDERS: usize = 4;

/// One run of the scenario: the record and its figures.
#[derive(Debug)]
pub struct BicycleRun {
    /// The samples.
    pub record: Record,
    /// The figures.
    pub summary: SteeringSummary,
}

impl Parameters {
    /// The declared Assumption-1 bounds `delta_0..delta_4` of the drift family:
    /// `offset_max [j = 0] + sum_k a_max_k w_k^j`.
    pub fn delta(&self) -> Vec<f64> {
        let family = Drift {
            offset: self.offset_max,
            waves: [
                (self.amplitude_max[0], self.frequencies[0], 0.0),
                (self.amplitude_max[1], self.frequencies[1], 0.0),
            ],
        };
        family.signal(ORDERS).bounds(0)
    }

    /// The extension: one integrator on `a`, so that `a'` and `sigma` act together in
    /// the road edges and the obstacle; the acceleration bounds become the hard bound
    /// barriers `a_max`, `a_min`.
    pub fn extension(&self) -> Result<(Extended<Bicycle>, ExtensionReport), SteeringError> {
        let mut ext = Extension::new(self.car);
        for b in STEERED {
            ext = ext.act(b, &[Bicycle::A, Bicycle::SIGMA]);
        }
        let (lo, hi) = self.acceleration;
        Ok(ext
            .bounds(Bicycle::A, lo, hi)
            .bounds(Bicycle::SIGMA, -self.sigma_max, self.sigma_max)
            .build()?)
    }

    /// The cascade poles of declared barrier `k` (the default pole for the speed and
    /// steering ranges).
    fn declared_poles(&self, k: usize) -> &[f64] {
        if k == Bicycle::OBSTACLE.index() {
            &self.obstacle_poles
        } else if k == Bicycle::LEFT.index() || k == Bicycle::RIGHT.index() {
            &self.lane_poles
        } else {
            &[DEFAULT_CASCADE_POLE]
        }
    }

    fn spec(&self) -> ChannelSpec {
        ChannelSpec::bounds(&self.delta())
    }

    /// The declared controller with observers (the `plain` variant).
    pub fn plain_builder(&self) -> ControllerBuilder<Bicycle> {
        let (lo, hi) = self.acceleration;
        let mut b = Controller::builder(self.car)
            .safety_filter()
            .input_bounds(Bicycle::A, lo, hi)
            .input_bounds(Bicycle::SIGMA, -self.sigma_max, self.sigma_max)
            .sample_time(self.sample_time)
            .fallback(Fallback::Safest)
            .disturbance(Bicycle::W, self.spec())
            .observers(ObserverUpdate::Continuous);
        for barrier in STEERED {
            b = b.barrier(barrier, self.declared_poles(barrier.index()));
        }
        b
    }

    /// The extended controller, before its source is chosen.
    pub fn extended_builder(
        &self,
        ext: Extended<Bicycle>,
        report: &ExtensionReport,
    ) -> Result<ControllerBuilder<Extended<Bicycle>>, SteeringError> {
        let rate = Input::of(&ext, "a'")?;
        let channel = Channel::of(&ext, "w")?;
        let bounds: Vec<_> = Input::all_of(&ext)
            .zip(ext.input_bounds().iter().copied())
            .filter_map(|(input, bound)| bound.map(|(lo, hi)| (input, lo, hi)))
            .collect();
        let barriers: Vec<_> = Barrier::all_of(&ext).collect();
        let mut b = Controller::builder(ext)
            .safety_filter()
            .input_weight(rate, self.rate_weight)
            .sample_time(self.sample_time)
            .fallback(Fallback::Safest)
            .disturbance(channel, self.spec());
        for (input, lo, hi) in bounds {
            b = b.input_bounds(input, lo, hi);
        }
        for (k, (be, barrier)) in report.barriers.iter().zip(barriers).enumerate() {
            let declared = self.declared_poles(k);
            let user = &declared[..be.relative_degree.min(declared.len())];
            b = b.barrier(barrier, &report.poles(k, user, self.added_pole));
        }
        Ok(b)
    }

    /// Runs `variant` on the drift `drift`.
    pub fn run(&self, variant: Variant, drift: &Drift) -> Result<BicycleRun, SteeringError> {
        let policy = self.policy;
        let declared = self.car.model().barriers.len();
        let mut signal = drift.signal(ORDERS);
        let (record, needed) = match variant {
            Variant::Plain => {
                let mut ctl = self.plain_builder().build()?;
                let mut nominal = move |_t: f64, x: &[f64], u: &mut [f64]| policy.reference(x, u);
                let record = simulate(
                    &mut ctl,
                    &self.x0,
                    &mut signal,
                    SimSettings::new(self.horizon).policy(&mut nominal),
                )?;
                (record, Some(ctl.derivation().required_orders()))
            }
            Variant::Baseline | Variant::Extended => {
                let (ext, report) = self.extension()?;
                let mut u_ref = [0.0; 2];
                policy.reference(&self.x0, &mut u_ref);
                let z0 = ext.start_state(&self.x0, None, &u_ref)?;
                let nominal = move |_t: f64, x: &[f64], u: &mut [f64]| policy.reference(x, u);
                let mut ext_policy = ExtendedPolicy::new(&ext, nominal, self.kappa);
                let builder = self.extended_builder(ext.clone(), &report)?;
                let builder = if variant == Variant::Baseline {
                    builder.ignore_disturbance()
                } else {
                    builder.observers(ObserverUpdate::Continuous)
                };
                let mut ctl = builder.build()?;
                let record = simulate(
                    &mut ctl,
                    &z0,
                    &mut signal,
                    SimSettings::new(self.horizon).policy(&mut ext_policy),
                )?;
                let needed =
                    (variant == Variant::Extended).then(|| ctl.derivation().required_orders());
                (record, needed)
            }
        };
        let x_end = record
            .state("x")
            .and_then(|x| x.last().copied())
            .ok_or(ScenarioError::MissingState("x"))?;
        let summary = summarize(
            variant,
            &record,
            declared,
            &INPUTS,
            needed.as_deref(),
            (self.goal_line - x_end).max(0.0),
            0.0,
        )?;
        Ok(BicycleRun { record, summary })
    }

    /// Runs `variant` on the scenario's drift.
    pub fn simulate(&self, variant: Variant) -> Result<BicycleRun, SteeringError> {
        self.run(variant, &self.drift)
    }

    /// The drift of campaign run `index` with base seed `seed`: offset uniform in
    /// `[-offset_max, offset_max]`, amplitudes uniform in `[0, a_max)`, phases uniform in
    /// `[0, 2 pi)`, the frequencies fixed, so every draw obeys the declared bounds.
    pub fn campaign_drift(&self, seed: u64, index: u64) -> Drift {
        let mut rng = Rng::for_run(seed, index);
        let offset = self.offset_max * (2.0 * rng.unit() - 1.0);
        let mut waves = [(0.0, 0.0, 0.0); 2];
        for (k, wave) in waves.iter_mut().enumerate() {
            let a = self.amplitude_max[k] * rng.unit();
            let phase = core::f64::consts::TAU * rng.unit();
            *wave = (a, self.frequencies[k], phase);
        }
        Drift { offset, waves }
    }

    /// `runs` random drifts (seeded by `(seed, index)`, [`Self::campaign_drift`]), every
    /// variant on each, in parallel.
    pub fn campaign(&self, runs: usize, seed: u64) -> Result<Campaign, SteeringError> {
        let summaries = (0..runs as u64)
            .into_par_iter()
            .map(|i| {
                let drift = self.campaign_drift(seed, i);
                VARIANTS
                    .iter()
                    .map(|&v| self.run(v, &drift).map(|r| r.summary))
                    .collect::<Result<Vec<_>, _>>()
            })
            .collect::<Result<Vec<_>, _>>()?;
        let rows = VARIANTS
            .iter()
            .enumerate()
            .map(|(k, &variant)| {
                let mut row = CampaignRow::new(variant);
                for s in summaries.iter().filter_map(|run| run.get(k)) {
                    row.add(s);
                }
                row
            })
            .collect();
        Ok(Campaign { runs, seed, rows })
    }
}

/// The figures of one variant over a campaign.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CampaignRow {
    /// The variant.
    pub variant: Variant,
    /// Runs with a declared barrier below 0.
    pub violations: usize,
    /// Runs with a bound barrier below 0.
    pub bound_violations: usize,
    /// Infeasible (or failed) QP samples over all runs.
    pub infeasible_samples: usize,
    /// Runs with at least one infeasible sample.
    pub runs_with_infeasible: usize,
    /// Runs that ended beyond the goal line.
    pub goal_reached: usize,
    /// Smallest declared barrier over all runs.
    pub worst_min_barrier: f64,
    /// Smallest bound barrier over all runs (`None` without them).
    pub worst_min_bound: Option<f64>,
    /// Largest Theorem-1 margin over the observer runs (`None` for the baseline).
    pub worst_margin: Option<f64>,
}

impl CampaignRow {
    fn new(variant: Variant) -> Self {
        CampaignRow {
            variant,
            violations: 0,
            bound_violations: 0,
            infeasible_samples: 0,
            runs_with_infeasible: 0,
            goal_reached: 0,
            worst_min_barrier: f64::INFINITY,
            worst_min_bound: None,
            worst_margin: None,
        }
    }

    fn add(&mut self, s: &SteeringSummary) {
        self.violations += usize::from(s.min_barrier < 0.0);
        self.bound_violations += usize::from(s.min_bound_barrier.is_some_and(|b| b < 0.0));
        self.infeasible_samples += s.qp_failures;
        self.runs_with_infeasible += usize::from(s.qp_failures > 0);
        self.goal_reached += usize::from(s.reached_goal);
        self.worst_min_barrier = self.worst_min_barrier.min(s.min_barrier);
        if let Some(b) = s.min_bound_barrier {
            self.worst_min_bound = Some(self.worst_min_bound.map_or(b, |m| m.min(b)));
        }
        if let Some(m) = s.theorem1_margin {
            self.worst_margin = Some(self.worst_margin.map_or(m, |w| w.max(m)));
        }
    }
}

/// A campaign's figures, one row per variant.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Campaign {
    /// Number of drifts.
    pub runs: usize,
    /// Base seed.
    pub seed: u64,
    /// Per variant, in [`VARIANTS`] order.
    pub rows: Vec<CampaignRow>,
}

impl Campaign {
    /// The row of `variant`.
    pub fn row(&self, variant: Variant) -> Option<&CampaignRow> {
        self.rows.iter().find(|r| r.variant == variant)
    }
}

impl core::fmt::Display for Campaign {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        writeln!(
            f,
            "{:<9} {:>10} {:>10} {:>11} {:>10} {:>12} {:>12} {:>10}",
            "variant",
            "violations",
            "bound viol",
            "infeasible",
            "goal",
            "worst min b",
            "worst bound",
            "margin"
        )?;
        for r in &self.rows {
            writeln!(
                f,
                "{:<9} {:>10} {:>10} {:>11} {:>10} {:>12.3e} {:>12} {:>10}",
                r.variant,
                r.violations,
                r.bound_violations,
                r.infeasible_samples,
                format!("{}/{}", r.goal_reached, self.runs),
                r.worst_min_barrier,
                r.worst_min_bound
                    .map_or("-".to_string(), |b| format!("{b:.3e}")),
                r.worst_margin
                    .map_or("-".to_string(), |m| format!("{m:.1e}")),
            )?;
        }
        Ok(())
    }
}
