//! A planar quadrotor in the wind near the floor and a wall: altitude and lateral
//! barriers whose input gain `beta_u` depends on the attitude.
//!
//! ```text
//! y' = vy + wy,   z' = vz + wz,   th' = om
//! vy' = -T sin(th) / m,   vz' = T cos(th) / m - g,   om' = tau / I
//! floor = z - z_min >= 0,   wall = y_max - y >= 0
//! ```
//!
//! The wind `wy`, `wz` is a drift velocity on the position channels (as the paper's UAV
//! (5)): unmatched, `r_D = 1`, while the thrust `T` reaches both barriers at order 2,
//! `r = 2`:
//!
//! ```text
//! floor'' = T cos(th) / m - g + wz'        beta_u = [cos(th) / m, 0]
//! wall''  = T sin(th) / m - wy'            beta_u = [sin(th) / m, 0]
//! ```
//!
//! The torque never appears at order 2. The floor's gain is bounded away from zero for
//! `|th| < pi/2`; the wall's gain vanishes at level attitude, so the wall can only be
//! enforced while the vehicle is tilted (at `th = 0` its row holds only if
//! `phi_0 >= mu`). The library fixes `r` structurally at the first order an input
//! appears; a lateral barrier that falls back on the torque at order 4 where the
//! thrust's gain vanishes is outside the split (7) (see the module docs of
//! [`crate::robots`]). The scenario therefore has the floor as its active constraint and
//! keeps the wall in view (its row, with its state-dependent gain, is in every QP).
//!
//! The mission: hold `y_ref = 0.5 m` and descend from 1 m to `z_ref = 0.1 m` above the
//! floor with a cascaded PD (position to attitude to torque); a downdraft
//! `wz = -0.25 cos(0.4 t - 1.6)` m/s (strongest at `t = 4 s`) and a side gust
//! `wy = 0.15 cos(0.5 t)` m/s blow meanwhile. The PD has no integral action, so the
//! wind leaves a position offset (the final error of about 0.26 m in both runs). The
//! controller is a safety filter of the PD under the input bounds
//! `0 <= T <= 2 m g`, `|tau| <= tau_max`.
//!
//! ## Parameters
//!
//! Mass `m = 0.486 kg`, arm `L = 0.25 m`, inertia `I = 0.00383 kg m^2`: the planar
//! quadrotor of R. Tedrake, *Underactuated Robotics* (course notes, MIT), chapter
//! "Acrobots, cart-poles and quadrotors", after the model of Mellinger and Kumar. The
//! thrust-to-weight ratio 2 and `tau_max = L m g` (one rotor at full thrust, the other
//! off) are the scenario's choice, as are the wind and the PD gains.

use core::f64::consts::PI;

use crate::decide::controller::{Controller, Fallback};
use crate::estimate::ChannelSpec;
use crate::simulate::{SimSettings, Sinusoids, simulate_filter};

use super::scenario::{
    Outcome, Run, ScenarioError, Tracking, final_state, sinusoid_bounds, summarize,
};

drcbf::system! {
    /// A planar quadrotor with wind drift on both position channels.
    #[derive(Copy)]
    pub struct PlanarQuadrotor {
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
        barriers { floor = z - z_min; wall = y_max - y; }
    }
}

/// The cascaded PD: desired accelerations from the position errors, the attitude that
/// realises them, a PD on the attitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CascadedPd {
    /// Reference position `(y, z)` (m).
    pub reference: [f64; 2],
    /// Position gains `(k_p, k_d)`.
    pub position: (f64, f64),
    /// Attitude gains `(k_th, k_om)`.
    pub attitude: (f64, f64),
}

impl CascadedPd {
    /// The reference `(T, tau)` at state `x` for `quad`.
    pub fn input(&self, quad: &PlanarQuadrotor, x: &[f64; 6]) -> [f64; 2] {
        let (kp, kd) = self.position;
        let ay = -kp * (x[0] - self.reference[0]) - kd * x[3];
        let az = -kp * (x[1] - self.reference[1]) - kd * x[4];
        let th_ref = (-ay).atan2(quad.g + az);
        let thrust = quad.m * (quad.g + az) / x[2].cos().max(0.2);
        let torque = quad.inertia * (-self.attitude.0 * (x[2] - th_ref) - self.attitude.1 * x[5]);
        [thrust, torque]
    }
}

/// The scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameters {
    /// The vehicle.
    pub quad: PlanarQuadrotor,
    /// Initial state: hovering at `(0.5, 1.0)`.
    pub x0: [f64; 6],
    /// The nominal controller.
    pub policy: CascadedPd,
    /// Wind `(amplitude, angular frequency, phase)` of `wy`, `wz`.
    pub wind: [(f64, f64, f64); 2],
    /// Assumption-1 bounds `delta_{c,0..2}` (observer order 2).
    pub delta: [[f64; 3]; 2],
    /// Observer poles.
    pub observer_poles: [f64; 2],
    /// Cascade poles `(p_1, p_2)` of both barriers.
    pub cascade_poles: [f64; 2],
    /// Thrust-to-weight ratio.
    pub thrust_to_weight: f64,
    /// Arm length `L` (m): `tau_max = L m g`.
    pub arm: f64,
    /// Control sample time `T` (s); RK4 at the same step.
    pub sample_time: f64,
    /// Length of the run (s).
    pub horizon: f64,
}

impl Default for Parameters {
    fn default() -> Self {
        let wind = [(0.15, 0.5, 0.0), (0.25, 0.4, PI - 1.6)];
        Parameters {
            quad: PlanarQuadrotor::default(),
            x0: [0.5, 1.0, 0.0, 0.0, 0.0, 0.0],
            policy: CascadedPd {
                reference: [0.5, 0.1],
                position: (4.0, 4.0),
                attitude: (150.0, 25.0),
            },
            wind,
            delta: wind.map(sinusoid_bounds::<3>),
            observer_poles: [-20.0, -30.0],
            cascade_poles: [2.0, 2.0],
            thrust_to_weight: 2.0,
            arm: 0.25,
            sample_time: 0.005,
            horizon: 12.0,
        }
    }
}

impl Parameters {
    /// The wind with the derivative orders the bounds cover.
    pub fn signal(&self) -> Sinusoids {
        Sinusoids::new(&self.wind, 3)
    }

    /// The safety filter of `run`.
    pub fn controller(&self, run: Run) -> Result<Controller<PlanarQuadrotor>, ScenarioError> {
        let q = &self.quad;
        let weight = q.m * q.g;
        let mut builder = Controller::builder(*q)
            .barrier(PlanarQuadrotor::FLOOR, &self.cascade_poles)
            .barrier(PlanarQuadrotor::WALL, &self.cascade_poles)
            .safety_filter()
            .input_bounds(PlanarQuadrotor::THRUST, 0.0, self.thrust_to_weight * weight)
            .input_bounds(
                PlanarQuadrotor::TORQUE,
                -self.arm * weight,
                self.arm * weight,
            )
            .sample_time(self.sample_time)
            .fallback(Fallback::Safest);
        for (channel, delta) in [PlanarQuadrotor::WY, PlanarQuadrotor::WZ]
            .into_iter()
            .zip(&self.delta)
        {
            builder = builder.disturbance(
                channel,
                ChannelSpec::bounds(delta).poles(&self.observer_poles),
            );
        }
        Ok(run.source(builder).build()?)
    }

    /// Simulates `run` and summarises it (tracking: the final position error).
    pub fn simulate(&self, run: Run) -> Result<Outcome, ScenarioError> {
        let mut ctl = self.controller(run)?;
        let (quad, policy) = (self.quad, self.policy);
        let mut pd = move |_t: f64, x: &[f64], u: &mut [f64]| {
            if let Ok(x) = <&[f64; 6]>::try_from(x) {
                for (o, v) in u.iter_mut().zip(policy.input(&quad, x)) {
                    *o = v;
                }
            }
        };
        let record = simulate_filter(
            &mut ctl,
            &mut pd,
            &self.x0,
            &mut self.signal(),
            SimSettings::new(self.horizon),
        )?;
        let (y, z) = (final_state(&record, "y")?, final_state(&record, "z")?);
        let tracking = vec![Tracking {
            name: "final position error (m)",
            value: (y - self.policy.reference[0]).hypot(z - self.policy.reference[1]),
        }];
        let needed = ctl.derivation().required_orders();
        Ok(Outcome {
            robot: "quadrotor",
            run,
            summary: summarize(run, &record, &needed, tracking),
            record,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::derive::Derivation;
    use crate::estimate::Estimates;
    use crate::robots::scenario::assumption1_ratio;

    #[test]
    fn wind_obeys_assumption_1() {
        let p = Parameters::default();
        let delta: Vec<&[f64]> = p.delta.iter().map(|d| &d[..]).collect();
        let ratio = assumption1_ratio(&p.signal(), &delta, 0.005, 20_000);
        assert!(ratio <= 1.0 && ratio > 0.85, "{ratio}");
    }

    /// Both barriers have relative degree 2 through the thrust, with the attitude in
    /// `beta_u`; the wall's gain vanishes at level attitude.
    #[test]
    fn input_gains_depend_on_the_attitude() {
        let sys = PlanarQuadrotor::default();
        let mut derivation = Derivation::new(&sys).unwrap();
        for k in 0..2 {
            let st = derivation.structure(k);
            assert_eq!(
                (st.relative_degree, st.disturbance_relative_degree),
                (2, Some(1))
            );
            assert_eq!(st.inputs, vec![0], "thrust only");
        }
        let est = Estimates::new(2, 2);
        for th in [-0.4, 0.0, 0.3] {
            let x = [0.2, 0.5, th, 0.1, -0.2, 0.0];
            let floor = derivation.evaluate(&sys, 0, &x, &est).unwrap().clone();
            assert!((floor.beta_u[0] - th.cos() / sys.m).abs() < 1e-12);
            assert_eq!(floor.beta_u[1], 0.0);
            assert!((floor.alpha[2] + sys.g).abs() < 1e-12);
            let wall = derivation.evaluate(&sys, 1, &x, &est).unwrap();
            assert!((wall.beta_u[0] - th.sin() / sys.m).abs() < 1e-12);
        }
    }
}
