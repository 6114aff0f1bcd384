//! The planar quadrotor of [`crate::robots::quadrotor`] against the plain wall barrier
//! `y_max - y`, made safe by two integrators on the thrust (a dynamic extension,
//! [`drcbf::derive::Extension`]).
//!
//! ```text
//! y' = vy + wy,   z' = vz + wz,   th' = om
//! vy' = -T sin(th) / m,   vz' = T cos(th) / m - g,   om' = tau / I
//! floor = z - z_min,   wall = y_max - y
//! ```
//!
//! The model, the wind (drift velocities `wy`, `wz` on the position channels, `r_D = 1`)
//! and the parameters are those of [`crate::robots::quadrotor`]; only the barriers differ:
//! the plain wall, with no attitude shaping and no attitude barriers. The module docs of
//! [`crate::robots`] ("A barrier whose input gain vanishes at its relative degree") say
//! why that barrier defeats the plain DRCBF; this module fixes it with the extension.
//!
//! ## The orders, by hand
//!
//! Along the declared model (the inputs held, as the expansion (7) treats them):
//!
//! ```text
//! wall'     = -vy - wy
//! wall''    = T sin(th) / m - wy'                                  thrust: order 2, gain sin(th) / m
//! wall'''   = T cos(th) om / m - wy''
//! wall''''  = (T cos(th) tau / I - T sin(th) om^2) / m - wy'''      torque: order 4, gain T cos(th) / (m I)
//! floor'    = vz + wz
//! floor''   = T cos(th) / m - g + wz'                              thrust: order 2, gain cos(th) / m
//! floor'''  = -T sin(th) om / m + wz''
//! floor'''' = -(T sin(th) tau / I + T cos(th) om^2) / m + wz'''     torque: order 4, gain -T sin(th) / (m I)
//! ```
//!
//! Both barriers have relative degree `r = 2`, reached by the thrust alone, and
//! `r_D = 1`: their rows (20) read `wy, wy'` (resp. `wz, wz'`). The wall's thrust gain
//! `sin(th) / m` is zero in level flight: there its row (20) holds no input at all, and
//! the torque, which could turn the vehicle, appears only at order 4.
//!
//! **The extension.** `k` integrators on the thrust delay it to order `2 + k`; the torque
//! stays at 4. The least `k` that makes both act together is `k = (2, 0)`
//! (`min(2 + k_T, 4 + k_tau)` reached by both): the thrust `F` and its rate `F'` become
//! states, `F''` and the torque the inputs. Then
//!
//! ```text
//! wall'''   = (F' sin(th) + F cos(th) om) / m - wy''
//! wall''''  = (F'' sin(th) + 2 F' cos(th) om - F sin(th) om^2 + F cos(th) tau / I) / m - wy'''
//! floor'''  = (F' cos(th) - F sin(th) om) / m + wz''
//! floor'''' = (F'' cos(th) - 2 F' sin(th) om - F cos(th) om^2 - F sin(th) tau / I) / m + wz'''
//! ```
//!
//! and the order-4 gains of `(F'', tau)` are
//!
//! ```text
//! wall:  [sin(th) / m,  F cos(th) / (m I)]      floor:  [cos(th) / m,  -F sin(th) / (m I)]
//! ```
//!
//! with determinant `-F / (m^2 I)`. The claim checks out with one condition: the
//! torque's gain in the wall row does not vanish in level flight (it is `F / (m I)`,
//! `g / I = 2561` at hover), but it **is proportional to the thrust**, so the thrust is
//! kept bounded away from 0: `0 < F_min = 0.3 m g <= F <= F_max = 2 m g`. Then for
//! `|th| < pi / 2` the two rows have independent gains (the determinant is nonzero) and
//! the wall's torque gain is at least `F_min cos(th) / (m I)`. The thrust bounds become
//! the hard barriers `thrust_max = F_max - F`, `thrust_min = F - F_min` of the extended
//! state, of relative degree 2 in `F''` (`thrust_max'' = -F''`), with no disturbance;
//! the torque bound `|tau| <= L m g` stays a bound of the QP. Extended rows of order 4
//! read `d^(0..3)` of each channel (`r_D = 1`): the observers (9) have four poles and
//! Assumption 1 five bounds `delta_0..delta_4`. The cascade (15) has four levels: the
//! user's `(2, 2)` for the barrier's own levels and two added ones (`added_pole`).
//! `drcbf-lab/tests/quad_wall.rs` checks these orders and gains against the library's
//! derivation.
//!
//! ## The variants
//!
//! The mission of [`crate::robots::quadrotor`]: from hover at `(0.5, 1.0)` its cascaded
//! PD drives the vehicle to `(1.2, 0.1)`, 0.2 m beyond the wall at `y_max = 1` and
//! 0.1 m above the floor, in the same side gust and downdraft (strongest at `t = 4 s`);
//! `T = 0.005 s`, 12 s. The goal is the closest admissible point `(y_max, z_ref)`; the PD
//! has no integral action and the drift `wz` offsets its height by up to
//! `k_d |wz| / k_p = 0.25 m`, hence the tolerance 0.3 m. The three variants of
//! [`crate::robots::steering`]:
//!
//! - `plain`: the declared system, rows (20) of order 2 under
//!   `F_min <= T <= F_max`, `|tau| <= L m g`, observers (9) of two poles. At level
//!   attitude the wall row has no input, and the rows can be met at only 26 of 2401
//!   samples: 2375 infeasible, the safest-input fallback at each of them, and the vehicle
//!   lost (floor -424 m, wall -33.6 m), as the note of [`crate::robots`] reported for the
//!   same filter with `T >= 0`.
//! - `baseline`: the extended system, the disturbance ignored: every row feasible, and
//!   the wind carries the vehicle 0.23 m through the wall and 0.14 m through the floor.
//! - `extended`: the extended system with observers: no infeasible sample, no fallback,
//!   every barrier and bound barrier non-negative, the vehicle held on the wall.
//!
//! Measured with [`Parameters::default`] (`drcbf-lab/tests/quad_wall.rs`; "torque
//! correction" is the mean of `|tau - tau_PD(x)|`, how far the filter moved the torque
//! from the PD's; in `plain` it mostly measures the PD's torque growing with the
//! tumbling attitude):
//!
//! | variant | min b (wall, floor) | min bound barrier | goal (m) | infeasible / fallbacks | Theorem-1 margin | thrust mean / max (N) | torque mean abs / max (N m) | torque correction (N m) |
//! |---|---|---|---|---|---|---|---|---|
//! | `baseline` | -0.230, -0.137 | 2.49 | 0.323 | 0 / 0 | - | 4.76 / 5.17 | 0.001 / 0.084 | 0.051 |
//! | `plain` | -33.6, -424 | - | 425 | 2375 / 2375 | -5.3e-6 | 5.04 / 9.54 | 0.001 / 0.243 | 4.57 |
//! | `extended` | 1.1e-5, 4.1e-5 | 2.64 | 0.233 (end `(1.000, 0.333)`) | 0 / 0 | -6.2e-9 | 4.76 / 5.04 | 0.001 / 0.077 | 0.063 |
//!
//! The extended DRCBF holds the vehicle on the wall to within 1.1e-5 m: once the
//! observers have converged their bounds are tiny, and so is the robust term of the rows.
//! The applied torque stays small (the wall's torque gain is about 2561 per N m of
//! torque in `wall''''`) while the filter removes on average 0.063 N m of the PD's
//! torque; the thrust moves by 0.078 N on average from hover.
//!
//! ## Tuning (what was tried)
//!
//! - **Added cascade poles** (the levels 3 and 4 of (15)). With the default
//!   [`drcbf::derive::DEFAULT_ADDED_POLE`] = 1.5 the order-4 cascade from hover allows
//!   only `wall'''' >= -4.5 m/s^4` at the start, that is `tau >= -0.002 N m` with the
//!   torque gain 2561: the filter cut the PD's attitude loop, and the vehicle (safe,
//!   min b 0.22) flew 32 m away from the wall. Added poles 5, 10, 20 track the attitude
//!   loop; 10 is the default.
//! - **Objective weights** ([`drcbf::decide::controller::ControllerBuilder::input_weight`]).
//!   With unit weights the floor row moved the torque rather than `F''` (at `th = 0.03` its
//!   torque gain `F sin(th) / (m I)` is about 77 against `cos(th) / m` = 2 for `F''`),
//!   tilting the vehicle: it wandered to `y = -3.9 m` and back (added poles 10, kappa 10:
//!   min b 7.7e-3, torque at its bound at 221 samples). Torque weight 100 mostly cured
//!   it, 1e3 to 1e5 held the vehicle on the wall with the torque never at its bound;
//!   the default is `(1, 1e4)` on `(F'', tau)`.
//! - **kappa** ([`drcbf::simulate::ExtendedPolicy`], the thrust chain's poles at
//!   `-kappa`): 2 (the default [`drcbf::derive::DEFAULT_KAPPA`]), 5, 10 and 20 were all
//!   safe with the weights above; 10 (a thrust lag of 0.1 s, within the PD's loop) is the
//!   default.
//! - **Observer poles** of the extended runs: at `(-20, -25, -30, -35)` the Theorem-1
//!   margin was +1.0e-9 (at `t = 11.985 s` the converged bound of `wz` is 1.3e-8, below the
//!   numerical error of the estimate), at `(-20, -30, -40, -50)` +2.7e-6; at
//!   `(-10, -15, -20, -25)` (the default) -6.2e-9 and at `(-5, -10, -15, -20)` -3.5e-8.
//! - **The initial extended state** ([`drcbf::model::Extended::start_state`]): the
//!   measured actuator, hover `F = m g`, `F' = 0`, is the default. Started instead at the
//!   PD's reference clipped inside the bounds (3.0 N, the PD asks to descend), the
//!   floor's Theorem-2 start condition fails at level 2 and the controller refuses to
//!   start.
//! - **`F_min`**: 0.1, 0.3 and 0.5 `m g` gave the same run (the thrust stays within
//!   4.07-5.04 N in the extended run); only the bound barriers' minimum changes.

use drcbf::decide::controller::{Controller, ControllerBuilder, Fallback};
use drcbf::derive::{Extension, ExtensionReport};
use drcbf::estimate::{ChannelSpec, ObserverUpdate};
use drcbf::model::{Barrier, Channel, Extended, Input};
use drcbf::simulate::{ExtendedPolicy, Record, SimSettings, Sinusoids, simulate};

use super::quadrotor::{CascadedPd, PlanarQuadrotor};
use super::scenario::{sinusoid_bounds, state_column};
use super::steering::{SteeringError, SteeringSummary, Variant, summarize};

drcbf::system! {
    /// The planar quadrotor of [`crate::robots::quadrotor`] (same states, inputs, wind
    /// channels and parameters) with the plain barriers: the floor `z - z_min` and the
    /// wall `y_max - y`.
    #[derive(Copy)]
    pub struct QuadWall {
        params {
            /// Mass m (kg).
            m: f64 = 0.486,
            /// Moment of inertia I (kg m^2).
            inertia: f64 = 0.00383,
            /// Gravity g (m/s^2).
            g: f64 = 9.81,
            /// Floor height z_min (m).
            z_min: f64 = 0.0,
            /// Wall position y_max (m).
            y_max: f64 = 1.0,
        }
        states { y, z, th, vy, vz, om }
        inputs { thrust, torque }
        disturbances { wy -> y, wz -> z }
        dynamics {
            dot(y) = vy + wy;
            dot(z) = vz + wz;
            dot(th) = om;
            dot(vy) = -thrust * th.sin() / m;
            dot(vz) = thrust * th.cos() / m - g;
            dot(om) = torque / inertia;
        }
        barriers {
            floor = z - z_min;
            wall = y_max - y;
        }
    }
}

/// The scenario: the mission of [`crate::robots::quadrotor`] against the plain wall.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameters {
    /// The vehicle, the floor and the wall.
    pub quad: QuadWall,
    /// Initial state: hovering at `(0.5, 1.0)`.
    pub x0: [f64; 6],
    /// The nominal controller (its reference lies beyond the wall).
    pub policy: CascadedPd,
    /// Wind `(amplitude, angular frequency, phase)` of `wy`, `wz`.
    pub wind: [(f64, f64, f64); 2],
    /// Assumption-1 bounds `delta_{c,0..4}` (the extended rows read `d^(0..3)`, their
    /// observers one order more).
    pub delta: [[f64; 5]; 2],
    /// Observer poles of the plain controller (rows of order 2 read `d^(0..1)`).
    pub plain_observer_poles: Vec<f64>,
    /// Observer poles of the extended controllers (rows of order 4 read `d^(0..3)`).
    pub extended_observer_poles: Vec<f64>,
    /// Cascade poles `(p_1, p_2)` of the floor and the wall's own two levels.
    pub cascade_poles: [f64; 2],
    /// The pole of each cascade level the extension adds ([`ExtensionReport::poles`]).
    pub added_pole: f64,
    /// Cascade poles of the thrust bound barriers `{thrust}_max`, `{thrust}_min`.
    pub bound_poles: [f64; 2],
    /// Thrust bounds `(F_min, F_max)` as multiples of the weight `m g`; `F_min > 0`
    /// keeps the torque's gain in the extended rows away from zero.
    pub thrust_ratio: (f64, f64),
    /// Arm length `L` (m): `|tau| <= L m g`.
    pub arm: f64,
    /// Tracking rate `kappa` of the thrust chain ([`ExtendedPolicy`]).
    pub kappa: f64,
    /// Objective weights of the extended inputs `(thrust'', torque)`.
    pub weights: (f64, f64),
    /// Whether the extended runs start the thrust at the hover thrust `m g` (the measured
    /// actuator), else at the reference clipped inside the bounds.
    pub start_at_hover: bool,
    /// Control sample time `T` (s); RK4 at the same step.
    pub sample_time: f64,
    /// Length of the run (s).
    pub horizon: f64,
    /// The goal is reached within this distance (m).
    pub goal_tolerance: f64,
}

impl Default for Parameters {
    fn default() -> Self {
        let q = super::quadrotor::Parameters::default();
        Parameters {
            quad: QuadWall::default(),
            x0: q.x0,
            policy: q.policy,
            wind: q.wind,
            delta: q.wind.map(sinusoid_bounds::<5>),
            plain_observer_poles: q.observer_poles.to_vec(),
            extended_observer_poles: vec![-10.0, -15.0, -20.0, -25.0],
            cascade_poles: q.cascade_poles,
            added_pole: 10.0,
            bound_poles: [10.0, 10.0],
            thrust_ratio: (0.3, q.thrust_to_weight),
            arm: q.arm,
            kappa: 10.0,
            weights: (1.0, 1.0e4),
            start_at_hover: true,
            sample_time: q.sample_time,
            horizon: q.horizon,
            goal_tolerance: 0.3,
        }
    }
}

/// A completed run.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Every sample.
    pub record: Record,
    /// Its figures.
    pub summary: SteeringSummary,
    /// Closest approach to the wall, `min_t (y_max - y)` (m).
    pub closest_to_wall: f64,
    /// Lowest height above the floor, `min_t (z - z_min)` (m).
    pub lowest: f64,
    /// Mean over the samples of `|tau - tau_ref(x)|` (N m): how far the filter moved the
    /// torque from the PD's (the torque is not extended, its reference is the PD's).
    pub torque_correction: f64,
}

impl Parameters {
    /// The wind with the derivative orders the bounds cover.
    pub fn signal(&self) -> Sinusoids {
        Sinusoids::new(&self.wind, 5)
    }

    /// The vehicle of [`crate::robots::quadrotor`] with this one's mass, inertia and
    /// gravity: the one the cascaded PD reads.
    pub fn pd_vehicle(&self) -> PlanarQuadrotor {
        PlanarQuadrotor {
            m: self.quad.m,
            inertia: self.quad.inertia,
            g: self.quad.g,
            ..PlanarQuadrotor::default()
        }
    }

    /// The thrust bounds `(F_min, F_max)` (N) and the torque bound `(tau_min, tau_max)`
    /// (N m).
    pub fn input_bounds(&self) -> [(f64, f64); 2] {
        let weight = self.quad.m * self.quad.g;
        [
            (self.thrust_ratio.0 * weight, self.thrust_ratio.1 * weight),
            (-self.arm * weight, self.arm * weight),
        ]
    }

    /// The extension: the floor and the wall must see thrust and torque in their rows.
    ///
    /// # Errors
    /// [`SteeringError::Extension`] if the extension cannot be made.
    pub fn extension(&self) -> Result<(Extended<QuadWall>, ExtensionReport), SteeringError> {
        let [thrust, torque] = self.input_bounds();
        let both = [QuadWall::THRUST, QuadWall::TORQUE];
        Ok(Extension::new(self.quad)
            .act(QuadWall::FLOOR, &both)
            .act(QuadWall::WALL, &both)
            .bounds(QuadWall::THRUST, thrust.0, thrust.1)
            .bounds(QuadWall::TORQUE, torque.0, torque.1)
            .build()?)
    }

    fn channels<Sys: drcbf::System>(
        &self,
        mut builder: ControllerBuilder<Sys>,
        channels: [Channel<Sys>; 2],
        poles: &[f64],
    ) -> ControllerBuilder<Sys> {
        for (channel, delta) in channels.into_iter().zip(&self.delta) {
            builder = builder.disturbance(channel, ChannelSpec::bounds(delta).poles(poles));
        }
        builder
    }

    /// The plain DRCBF: the declared system, floor and wall rows (20) of order 2 under the
    /// input bounds, observers (9).
    ///
    /// # Errors
    /// [`SteeringError`] if the controller cannot be built.
    pub fn plain_controller(&self) -> Result<Controller<QuadWall>, SteeringError> {
        let [thrust, torque] = self.input_bounds();
        let builder = Controller::builder(self.quad)
            .barrier(QuadWall::FLOOR, &self.cascade_poles)
            .barrier(QuadWall::WALL, &self.cascade_poles)
            .safety_filter()
            .input_bounds(QuadWall::THRUST, thrust.0, thrust.1)
            .input_bounds(QuadWall::TORQUE, torque.0, torque.1)
            .sample_time(self.sample_time)
            .fallback(Fallback::Safest);
        let builder = self.channels(
            builder,
            [QuadWall::WY, QuadWall::WZ],
            &self.plain_observer_poles,
        );
        Ok(source(Variant::Plain, builder).build()?)
    }

    /// The controller of an extended variant on `ext`: the floor and the wall with the
    /// cascade poles (15) of order 4 from `report`, the thrust bound barriers, the torque
    /// bound of the QP and the objective weights.
    ///
    /// # Errors
    /// [`SteeringError`] if a name is missing or the controller cannot be built.
    pub fn extended_controller(
        &self,
        variant: Variant,
        ext: &Extended<QuadWall>,
        report: &ExtensionReport,
    ) -> Result<Controller<Extended<QuadWall>>, SteeringError> {
        let mut builder = Controller::builder(ext.clone());
        for name in ["floor", "wall"] {
            let b = Barrier::of(ext, name)?;
            builder = builder.barrier(
                b,
                &report.poles(b.index(), &self.cascade_poles, self.added_pole),
            );
        }
        for k in ext.bound_barriers() {
            let b = Barrier::of(ext, report.extended[k].name)?;
            builder = builder.barrier(b, &self.bound_poles);
        }
        let tau = Input::of(ext, "torque")?;
        let rate = Input::of(ext, "thrust''")?;
        let mut builder = builder.safety_filter();
        if let Some(Some((lo, hi))) = ext.input_bounds().get(tau.index()) {
            builder = builder.input_bounds(tau, *lo, *hi);
        }
        let builder = builder
            .input_weight(rate, self.weights.0)
            .input_weight(tau, self.weights.1)
            .sample_time(self.sample_time)
            .fallback(Fallback::Safest);
        let channels = [Channel::of(ext, "wy")?, Channel::of(ext, "wz")?];
        let builder = self.channels(builder, channels, &self.extended_observer_poles);
        Ok(source(variant, builder).build()?)
    }

    /// Simulates `variant` and summarises it. The goal is the closest admissible point
    /// to the PD's reference, `(y_max, z_ref)`: the reference lies beyond the wall.
    ///
    /// # Errors
    /// [`SteeringError`] if a controller cannot be built or the run fails.
    pub fn simulate(&self, variant: Variant) -> Result<Outcome, SteeringError> {
        let pd = self.policy.policy(self.pd_vehicle());
        let (record, needed) = match variant {
            Variant::Plain => {
                let mut ctl = self.plain_controller()?;
                let mut pd = pd;
                let record = simulate(
                    &mut ctl,
                    &self.x0,
                    &mut self.signal(),
                    SimSettings::new(self.horizon).policy(&mut pd),
                )?;
                (record, ctl.derivation().required_orders())
            }
            Variant::Baseline | Variant::Extended => {
                let (ext, report) = self.extension()?;
                let mut ctl = self.extended_controller(variant, &ext, &report)?;
                let u_ref = self.policy.input(&self.pd_vehicle(), &self.x0);
                let hover = [self.quad.m * self.quad.g, 0.0];
                let actuator = self.start_at_hover.then_some(&hover[..]);
                let z0 = ext.start_state(&self.x0, actuator, &u_ref)?;
                let mut policy = ExtendedPolicy::new(&ext, pd, self.kappa);
                let record = simulate(
                    &mut ctl,
                    &z0,
                    &mut self.signal(),
                    SimSettings::new(self.horizon).policy(&mut policy),
                )?;
                (record, ctl.derivation().required_orders())
            }
        };
        let column = |name| state_column(&record, name);
        let (y, z) = (column("y")?, column("z")?);
        let last = |c: &[f64]| c.last().copied().unwrap_or(f64::NAN);
        let goal = (last(&y) - self.quad.y_max).hypot(last(&z) - self.policy.reference[1]);
        let closest_to_wall = y
            .iter()
            .map(|y| self.quad.y_max - y)
            .fold(f64::INFINITY, f64::min);
        let lowest = z
            .iter()
            .map(|z| z - self.quad.z_min)
            .fold(f64::INFINITY, f64::min);
        let vehicle = self.pd_vehicle();
        let n = record.samples.len().max(1) as f64;
        let torque_correction = record
            .samples
            .iter()
            .filter_map(|s| {
                let x = <&[f64; 6]>::try_from(s.x.get(..6)?).ok()?;
                Some((s.u.get(1)? - self.policy.input(&vehicle, x)[1]).abs())
            })
            .sum::<f64>()
            / n;
        let observers = (variant != Variant::Baseline).then_some(&needed[..]);
        let summary = summarize(
            variant,
            &record,
            2,
            &["thrust", "torque"],
            observers,
            goal,
            self.goal_tolerance,
        )?;
        Ok(Outcome {
            record,
            summary,
            closest_to_wall,
            lowest,
            torque_correction,
        })
    }
}

/// `builder` with the source of `variant`: the disturbance ignored (baseline) or
/// continuous-time observers (9).
fn source<Sys: drcbf::System>(
    variant: Variant,
    builder: ControllerBuilder<Sys>,
) -> ControllerBuilder<Sys> {
    match variant {
        Variant::Baseline => builder.ignore_disturbance(),
        Variant::Plain | Variant::Extended => builder.observers(ObserverUpdate::Continuous),
    }
}
