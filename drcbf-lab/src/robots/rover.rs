//! A unicycle whose speed and turn rate are both inputs, passing the round obstacle of
//! (6) in wind: the robot of the dynamic extension ([`drcbf::derive::Extension`]).
//!
//! ```text
//! px' = v cos(th) + wx,   py' = v sin(th) + wy,   th' = omega,     0 <= v <= v_max
//! b = (px - xo)^2 + (py - yo)^2 - r^2 >= 0                                      (6)
//! ```
//!
//! ## Why the filter can only brake
//!
//! With `e = p - o`, `b' = 2 e . (v cos th + wx, v sin th + wy)`: the speed appears at
//! order 1, the turn rate not at all. It first appears at order 2,
//! `b'' = ... + 2 v omega (ey cos th - ex sin th) + 2 v' (ex cos th + ey sin th) + ...`,
//! multiplied by `v`. So the declared system has `r = 1` with the row
//! `2 e . (cos th, sin th) v >= -p b - beta_1 + mu`: a row in `v` alone. Heading at the
//! obstacle, `e . (cos th, sin th) < 0` and the row caps the speed; the filter brakes, and
//! with `v >= 0` it parks in front of the obstacle (in calm air) or, pushed towards it by
//! the wind, meets samples where even `v = 0` violates the row (the drift alone closes
//! in), falls back and crosses.
//!
//! ## The extension
//!
//! One integrator on the speed (`k = (1, 0)`): the extended state is `(px, py, th, v)`,
//! the inputs `(v', omega)`, and the obstacle has `r_ext = 2` with both inputs in its
//! row: `beta_u = (2 (ex cos th + ey sin th), 2 v (ey cos th - ex sin th))`. The bound
//! `0 <= v <= v_max` becomes the barriers `v_max - v`, `v` of relative degree 1 in `v'`,
//! which the fallback keeps hard. The turn gain is proportional to `v`: at `v = 0` the
//! extended row has no turn authority either, so the start is made with the speed
//! strictly inside its bounds ([`drcbf::model::Extended::start_state`]). The rows now read
//! `d` and `d'`: observers of order 2 and Assumption-1 bounds on `d, d', d''`.
//!
//! ## The scenario
//!
//! The robot starts at `(-4, 0.3)` heading east to the goal `(4, 0)` behind an obstacle
//! of radius 1 at the origin; the policy is a go-to-goal law (speed `min(1, |g - p|)`,
//! turn rate `2 sin` of the heading error). The wind blows towards the line through the
//! obstacle's centre: `wy = -0.15 + 0.1 cos(0.4 t + phase)` (the robot starts above the
//! line, so the mean pushes it onto the line, and the robot meets the obstacle head on),
//! `wx = 0.1 cos(0.5 t + phase)`, and its bounds are those of the signal
//! ([`drcbf::simulate::WaveSum::bound`]). Speed `0 <= v <= 1.5` m/s, `|omega| <= 2`
//! rad/s, `T = 10` ms; cascade poles `p = 1` for the declared level and
//! [`drcbf::derive::DEFAULT_ADDED_POLE`] for the added one; weight 10 on `v'` (steer
//! rather than brake, see [`drcbf::derive::extension`]); `kappa = 2`.
//!
//! Three controllers compare ([`crate::robots::steering`]): `baseline` (extended, the
//! wind ignored), `plain` (observers, no extension), `extended` (observers and the
//! extension). The measured figures are in `examples/rover.rs` and asserted in
//! `tests/rover.rs`.

use drcbf::decide::controller::{Controller, Fallback};
use drcbf::derive::{DEFAULT_ADDED_POLE, Extension, ExtensionReport};
use drcbf::estimate::{ChannelSpec, ObserverUpdate};
use drcbf::model::{Barrier, Channel, Extended, Input};
use drcbf::simulate::{
    DisturbanceSignal, ExtendedPolicy, NoDisturbance, Record, SimSettings, Sinusoids, WaveSum,
    simulate,
};
use drcbf::{StaticModel, System};
use rayon::prelude::*;

use super::steering::{SteeringError, SteeringSummary, VARIANTS, Variant, summarize};
use super::unicycle;

drcbf::system! {
    /// A unicycle whose speed and turn rate are inputs, in wind, and a round obstacle.
    #[derive(Copy)]
    pub struct Rover {
        params {
            /// Obstacle centre x (m).
            xo: f64 = 0.0,
            /// Obstacle centre y (m).
            yo: f64 = 0.0,
            /// Obstacle radius plus robot radius (m).
            r: f64 = 1.0,
        }
        states { px, py, th }
        inputs { v, omega }
        disturbances { wx -> px, wy -> py }
        dynamics {
            dot(px) = v * th.cos() + wx;
            dot(py) = v * th.sin() + wy;
            dot(th) = omega;
        }
        barriers { obstacle = (px - xo).powi(2) + (py - yo).powi(2) - r * r; }
    }
}

/// The go-to-goal law: speed `min(v_cruise, |g - p|)`, and the turn rate of the
/// constant-speed robot's heading law ([`crate::robots::unicycle::GoToGoal`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GoToGoal {
    /// The goal and the heading law `omega = k sin(heading error)`.
    pub heading: unicycle::GoToGoal,
    /// Cruise speed (m/s).
    pub cruise: f64,
}

impl GoToGoal {
    /// The reference `(v, omega)` at `x = (px, py, th, ..)`.
    pub fn reference(&self, x: &[f64], u: &mut [f64]) {
        if let ([px, py, th, ..], [v, omega, ..]) = (x, u) {
            let goal = self.heading.goal;
            *v = (goal[0] - px).hypot(goal[1] - py).min(self.cruise);
            *omega = self.heading.omega(*px, *py, *th);
        }
    }

    /// The distance of `record`'s last position from the goal.
    pub fn distance(&self, record: &Record) -> f64 {
        let last = |name| {
            record
                .state(name)
                .and_then(|c| c.last().copied())
                .unwrap_or(f64::NAN)
        };
        let goal = self.heading.goal;
        (last("px") - goal[0]).hypot(last("py") - goal[1])
    }
}

/// The scenario's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameters {
    /// The robot and the obstacle.
    pub robot: Rover,
    /// Initial state `(px, py, th)`.
    pub x0: [f64; 3],
    /// The policy.
    pub policy: GoToGoal,
    /// The wind on `wx`, `wy`: a mean and one wave each (m/s, rad/s, rad).
    pub wind: [WaveSum; 2],
    /// Speed bounds (m/s).
    pub speed: (f64, f64),
    /// Turn-rate limit (rad/s).
    pub omega_max: f64,
    /// Cascade pole of the declared level.
    pub pole: f64,
    /// Pole of the level the extension adds.
    pub added_pole: f64,
    /// Pole of the bound barriers of the speed (with `T` it keeps `p T <= 1`).
    pub bound_pole: f64,
    /// Weight of the speed's rate `v'` in the objective.
    pub rate_weight: f64,
    /// Tracking rate of the speed reference (1/s).
    pub kappa: f64,
    /// Observer poles of the extended controllers (order 2: `d`, `d'`); the plain one
    /// (order 1: `d`) uses the first.
    pub observer_poles: [f64; 2],
    /// Control sample time (s).
    pub sample_time: f64,
    /// Length of the run (s).
    pub horizon: f64,
    /// Distance to the goal counted as reached (m): the go-to-goal law's speed is the
    /// distance, so a wind of speed `w` holds the robot about `w` from the goal (up to
    /// 0.25 m in the default wind); 0.35 m.
    pub tolerance: f64,
}

impl Default for Parameters {
    fn default() -> Self {
        Parameters {
            robot: Rover::default(),
            x0: [-4.0, 0.3, 0.0],
            policy: GoToGoal {
                heading: unicycle::GoToGoal {
                    goal: [4.0, 0.0],
                    gain: 2.0,
                },
                cruise: 1.0,
            },
            wind: [
                WaveSum {
                    offset: 0.0,
                    waves: vec![(0.1, 0.5, 0.0)],
                },
                WaveSum {
                    offset: -0.15,
                    waves: vec![(0.1, 0.4, 0.0)],
                },
            ],
            speed: (0.0, 1.5),
            omega_max: 2.0,
            pole: 1.0,
            added_pole: DEFAULT_ADDED_POLE,
            bound_pole: 5.0,
            rate_weight: 10.0,
            kappa: 2.0,
            observer_poles: [-20.0, -30.0],
            sample_time: 0.01,
            horizon: 25.0,
            tolerance: 0.35,
        }
    }
}

/// One run: its record and its figures.
#[derive(Clone, Debug)]
pub struct RoverRun {
    /// Every sample (for an extended run the states include the speed `v`).
    pub record: Record,
    /// The figures.
    pub summary: SteeringSummary,
}

impl Parameters {
    /// The same scenario with both waves of the wind shifted by `phase` (rad).
    pub fn with_phase(&self, phase: f64) -> Parameters {
        let mut p = self.clone();
        for sum in &mut p.wind {
            for wave in &mut sum.waves {
                wave.2 += phase;
            }
        }
        p
    }

    /// The same scenario in calm air.
    pub fn calm(&self) -> Parameters {
        let mut p = self.clone();
        p.wind = [WaveSum::default(), WaveSum::default()];
        p
    }

    fn is_calm(&self) -> bool {
        self.wind
            .iter()
            .all(|w| w.offset == 0.0 && w.waves.iter().all(|&(a, _, _)| a == 0.0))
    }

    /// The wind with three derivative orders (what the extended rows' bounds need).
    pub fn signal(&self) -> Sinusoids {
        Sinusoids::sums(self.wind.to_vec(), 3)
    }

    /// The extension: both inputs act in the obstacle's row; the speed bounds become
    /// barriers of the extended state.
    pub fn extension(&self) -> Result<(Extended<Rover>, ExtensionReport), SteeringError> {
        Ok(Extension::new(self.robot)
            .act(Rover::OBSTACLE, &[Rover::V, Rover::OMEGA])
            .bounds(Rover::V, self.speed.0, self.speed.1)
            .bounds(Rover::OMEGA, -self.omega_max, self.omega_max)
            .build()?)
    }

    /// Assumption-1 bounds of the wind on `d, d', d''`, or small positive ones in calm
    /// air (an observer needs positive bounds; they then only widen the rows a little).
    fn deltas(&self) -> [[f64; 3]; 2] {
        let mut delta = [[0.0; 3]; 2];
        for (row, sum) in delta.iter_mut().zip(&self.wind) {
            for (j, d) in row.iter_mut().enumerate() {
                *d = sum.bound(j).max(1e-3);
            }
        }
        delta
    }

    /// The DRCBF without the extension (observers of order 1).
    pub fn plain_controller(&self) -> Result<Controller<Rover>, SteeringError> {
        let mut builder = Controller::builder(self.robot)
            .barrier(Rover::OBSTACLE, &[self.pole])
            .input_bounds(Rover::V, self.speed.0, self.speed.1)
            .input_bounds(Rover::OMEGA, -self.omega_max, self.omega_max)
            .sample_time(self.sample_time)
            .fallback(Fallback::Safest)
            .observers(ObserverUpdate::Continuous);
        for (channel, d) in [Rover::WX, Rover::WY].into_iter().zip(&self.deltas()) {
            builder = builder.disturbance(
                channel,
                ChannelSpec::bounds(d).poles(&self.observer_poles[..1]),
            );
        }
        Ok(builder.build()?)
    }

    /// The controller of the extended system for `variant` (`Baseline`: the wind
    /// ignored; otherwise observers of order 2), with the extended system.
    pub fn extended_controller(
        &self,
        variant: Variant,
    ) -> Result<(Controller<Extended<Rover>>, Extended<Rover>), SteeringError> {
        let (ext, report) = self.extension()?;
        let obstacle = Barrier::of(&ext, "obstacle")?;
        let rate = Input::of(&ext, "v'")?;
        let omega = Input::of(&ext, "omega")?;
        let mut builder = Controller::builder(ext.clone())
            .barrier(obstacle, &report.poles(0, &[self.pole], self.added_pole))
            .input_bounds(omega, -self.omega_max, self.omega_max)
            .input_weight(rate, self.rate_weight)
            .sample_time(self.sample_time)
            .fallback(Fallback::Safest);
        for b in ext.bound_barriers() {
            let bound = Barrier::of(&ext, ext.model().barriers[b].name)?;
            builder = builder.barrier(bound, &[self.bound_pole]);
        }
        builder = if variant == Variant::Baseline {
            builder.ignore_disturbance()
        } else {
            builder.observers(ObserverUpdate::Continuous)
        };
        for (name, d) in ["wx", "wy"].into_iter().zip(&self.deltas()) {
            builder = builder.disturbance(
                Channel::of(&ext, name)?,
                ChannelSpec::bounds(d).poles(&self.observer_poles),
            );
        }
        Ok((builder.build()?, ext))
    }

    /// Simulates one variant.
    pub fn simulate(&self, variant: Variant) -> Result<RoverRun, SteeringError> {
        let mut calm = NoDisturbance { orders: 3 };
        let mut wind = self.signal();
        let signal: &mut dyn DisturbanceSignal = if self.is_calm() { &mut calm } else { &mut wind };
        let inputs = Rover::MODEL.inputs;
        let policy = self.policy;
        let (record, needed) = if variant == Variant::Plain {
            let mut ctl = self.plain_controller()?;
            let mut nominal = move |_t: f64, x: &[f64], u: &mut [f64]| policy.reference(x, u);
            let record = simulate(
                &mut ctl,
                &self.x0,
                signal,
                SimSettings::new(self.horizon).policy(&mut nominal),
            )?;
            (record, ctl.derivation().required_orders())
        } else {
            let (mut ctl, ext) = self.extended_controller(variant)?;
            let mut u_ref = [0.0; 2];
            policy.reference(&self.x0, &mut u_ref);
            let z0 = ext.start_state(&self.x0, None, &u_ref)?;
            let inner = move |_t: f64, x: &[f64], u: &mut [f64]| policy.reference(x, u);
            let mut nominal = ExtendedPolicy::new(&ext, inner, self.kappa);
            let record = simulate(
                &mut ctl,
                &z0,
                signal,
                SimSettings::new(self.horizon).policy(&mut nominal),
            )?;
            (record, ctl.derivation().required_orders())
        };
        let observed = variant != Variant::Baseline;
        let summary = summarize(
            variant,
            &record,
            Rover::MODEL.barriers.len(),
            inputs,
            observed.then_some(&needed[..]),
            policy.distance(&record),
            self.tolerance,
        )?;
        Ok(RoverRun { record, summary })
    }

    /// Every variant, in report order.
    pub fn compare(&self) -> Result<Vec<RoverRun>, SteeringError> {
        VARIANTS.iter().map(|&v| self.simulate(v)).collect()
    }

    /// The campaign over `phases` wind phases `2 pi i / phases`: every variant's summary
    /// per phase (in parallel over the phases).
    pub fn campaign(&self, phases: usize) -> Result<Vec<Vec<SteeringSummary>>, SteeringError> {
        (0..phases)
            .into_par_iter()
            .map(|i| {
                let p = self.with_phase(core::f64::consts::TAU * i as f64 / phases as f64);
                VARIANTS
                    .iter()
                    .map(|&v| p.simulate(v).map(|run| run.summary))
                    .collect()
            })
            .collect()
    }
}
