//! The planar quadrotor of [`crate::robots::quadrotor`] with the plain wall barrier
//! `y_max - y`, made safe by a dynamic extension of the thrust.
//!
//! DOCS-TODO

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
    /// Assumption-1 bounds `delta_{c,0..4}` (the extended rows read `d^(0..3)`, their observers one order more).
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
