//! A planar quadrotor in the wind between the floor and a wall: altitude, lateral and
//! attitude barriers whose input gain `beta_u` depends on the attitude.
//!
//! ```text
//! y' = vy + wy,   z' = vz + wz,   th' = om
//! vy' = -T sin(th) / m,   vz' = T cos(th) / m - g,   om' = tau / I
//! ```
//!
//! The wind `wy`, `wz` is a drift velocity on the position channels (as the paper's UAV
//! (5)): unmatched, `r_D = 1`. A positive tilt `th` points the thrust away from the wall
//! `y = y_max` (`vy' < 0`).
//!
//! ## The barriers
//!
//! The plain lateral barrier `y_max - y` sees the thrust at order 2 with the gain
//! `sin(th) / m`, zero at level attitude, and the torque only at order 4; the split (7)
//! fixes `r = 2` at the thrust, so at level attitude its row (20) does not contain the
//! input at all (see the module docs of [`crate::robots`]). The wall barrier here is
//! shaped with the attitude, so that the torque enters at order 2 too, and two attitude
//! barriers keep the shaping term bounded (lever `c`, limit `th_max < pi / 2`):
//!
//! ```text
//! floor    = z - z_min
//! wall     = y_max - y - c (sin(th_max) - sin(th))
//! tilt_pos = th_max - th,      tilt_neg = th_max + th
//! ```
//!
//! Their derivatives along the model, in the form (7):
//!
//! ```text
//! floor''    = T cos(th) / m - g + wz'                        beta_u = [cos(th) / m, 0]
//! wall'      = -vy + c cos(th) om - wy
//! wall''     = T sin(th) / m + c cos(th) tau / I
//!              - c sin(th) om^2 - wy'                         beta_u = [sin(th) / m, c cos(th) / I]
//! tilt_pos'' = -tau / I                                       beta_u = [0, -1 / I]
//! tilt_neg'' = tau / I                                        beta_u = [0, 1 / I]
//! ```
//!
//! Every barrier has relative degree 2. The wall and the floor have `r_D = 1`
//! (`beta_1 = -wy`, `beta_2 = -wy'` and `wz`, `wz'`); no disturbance reaches the
//! attitude barriers. The torque gains of the wall and of the attitude barriers are
//! nonzero at level attitude, and on the attitude set `|th| <= th_max` every barrier
//! keeps one gain bounded away from zero: the floor's thrust gain
//! `cos(th) / m >= cos(th_max) / m`, the wall's torque gain
//! `c cos(th) / I >= c cos(th_max) / I`, the attitude barriers' `1 / I`.
//!
//! **The implication.** `sin` is increasing on `[-pi/2, pi/2]`, so `tilt_pos >= 0` and
//! `tilt_neg >= 0` give `sin(th) <= sin(th_max)`, and then `wall >= 0` gives
//! `y_max - y >= c (sin(th_max) - sin(th)) >= 0`:
//!
//! ```text
//! {wall >= 0} ∩ {tilt_pos >= 0} ∩ {tilt_neg >= 0}  implies  y <= y_max.
//! ```
//!
//! The back-off `c (sin(th_max) - sin(th))` is `0` at full tilt away from the wall,
//! `c sin(th_max)` level and `2 c sin(th_max)` at full tilt towards it (0, 2.4 cm and
//! 4.8 cm with the defaults). Without the attitude barriers the implication fails: tilted
//! beyond `th_max` away from the wall, the vehicle can have `wall >= 0` at `y > y_max`.
//!
//! The sign of the lever is not free. While the wall row holds the vehicle on the
//! boundary, `wall''` is fixed and the attitude moves on the remaining (zero) dynamics;
//! with `T` near hover they are `th'' = -(g / c) th + wy' / c` to first order, an
//! oscillation at `sqrt(g / c)` (14 rad/s) that the QP does not damp (the reference's
//! attitude damping returns when the row releases). The opposite lever,
//! `y_max - y - c (sin(th_max) + sin(th))`, gives `th'' = +(g / c) th`: the attitude
//! would diverge while the row holds. Measured in the mission below, while the vehicle
//! is held on the wall (`2 s <= t <= 8 s`): `|th| <= 0.10 rad` at 13.6 rad/s, the
//! torque within `±0.08 N m`.
//!
//! ## The mission
//!
//! From hover at `(0.5, 1.0)`, a cascaded PD (position to attitude to torque) drives
//! the vehicle to `(y_ref, z_ref) = (1.2, 0.1)`: 0.2 m beyond the wall at `y_max = 1`
//! and 0.1 m above the floor. A side gust `wy = 0.2 cos(0.4 t - 1.6)` m/s towards the
//! wall and a downdraft `wz = -0.25 cos(0.4 t - 1.6)` m/s blow meanwhile, both
//! strongest at `t = 4 s`. The controller is a safety filter of the PD under the input
//! bounds `0 <= T <= 2 m g`, `|tau| <= tau_max`, with cascade poles `(2, 2)` for the
//! floor and the wall and `(30, 30)` for the attitude. The PD has no integral action and
//! its reference lies beyond the wall, so the final position error measures the wall's
//! hold, not the tracking.
//!
//! The attitude poles are bounded on both sides. From above by the torque: on the
//! boundary `eta_1 = 0` of `tilt_pos` (15), `om = p_1 (th_max - th)`, and its row (20)
//! asks for `-tau / I >= p_1^2 (th_max - th) = p_1 om`, within `|tau| <= tau_max` while
//! `om <= tau_max / (I p_1)` (10 rad/s at `p_1 = 30`; `tilt_neg` alike). From below by
//! the wall: slow attitude poles brake a fast rotation long before the limit, while the
//! wall's row, which counts the rotation in `wall' = ... + c cos(th) om`, needs the
//! torque to keep tilting away from the wall. In the random campaign of
//! [`crate::verify::quadrotor`] (500 runs, seed 2026) the poles `(15, 15)`, `(20, 20)`,
//! `(25, 25)` leave QP failures (the safest-input fallback, no violation) in 7, 3 and 1
//! runs, `(30, 30)` in none.
//!
//! ## Parameters
//!
//! Mass `m = 0.486 kg`, arm `L = 0.25 m`, inertia `I = 0.00383 kg m^2`: the planar
//! quadrotor of R. Tedrake, *Underactuated Robotics* (course notes, MIT), chapter
//! "Acrobots, cart-poles and quadrotors", after the model of Mellinger and Kumar. The
//! thrust-to-weight ratio 2 and `tau_max = L m g` (one rotor at full thrust, the other
//! off) are the scenario's choice, as are the lever `c = 0.05 m`, the attitude limit
//! `th_max = 0.5 rad`, the wind and the gains.

use core::f64::consts::PI;

use drcbf::decide::controller::{Controller, ControllerBuilder, Fallback};
use drcbf::estimate::ChannelSpec;
use drcbf::simulate::{SimSettings, Sinusoids, simulate};

use super::scenario::{
    Outcome, Run, ScenarioError, Tracking, final_state, sinusoid_bounds, state_column, summarize,
};

drcbf::system! {
    /// A planar quadrotor with wind drift on both position channels, kept above the floor
    /// and off the wall by a lateral barrier shaped with the attitude.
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
            /// Lever c of the attitude in the wall barrier (m), > 0.
            lever: f64 = 0.05,
            /// Attitude limit th_max (rad), in (0, pi/2).
            th_max: f64 = 0.5,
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
            wall = y_max - y - lever * (th_max.sin() - th.sin());
            tilt_pos = th_max - th;
            tilt_neg = th_max + th;
        }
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

    /// The PD as a policy ([`drcbf::simulate::SimSettings::policy`]): it writes nothing for a state of another
    /// dimension than 6 (the simulator's reference then stays as it was).
    pub fn policy(self, quad: PlanarQuadrotor) -> impl FnMut(f64, &[f64], &mut [f64]) + Send {
        move |_t: f64, x: &[f64], u: &mut [f64]| {
            if let Ok(x) = <&[f64; 6]>::try_from(x) {
                for (o, v) in u.iter_mut().zip(self.input(&quad, x)) {
                    *o = v;
                }
            }
        }
    }
}

/// The scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameters {
    /// The vehicle, the floor, the wall and the attitude limit.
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
    /// Cascade poles `(p_1, p_2)` of the floor and the wall.
    pub cascade_poles: [f64; 2],
    /// Cascade poles `(p_1, p_2)` of both attitude barriers.
    pub tilt_poles: [f64; 2],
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
        let wind = [(0.2, 0.4, -1.6), (0.25, 0.4, PI - 1.6)];
        Parameters {
            quad: PlanarQuadrotor::default(),
            x0: [0.5, 1.0, 0.0, 0.0, 0.0, 0.0],
            policy: CascadedPd {
                reference: [1.2, 0.1],
                position: (4.0, 4.0),
                attitude: (150.0, 25.0),
            },
            wind,
            delta: wind.map(sinusoid_bounds::<3>),
            observer_poles: [-20.0, -30.0],
            cascade_poles: [2.0, 2.0],
            tilt_poles: [30.0, 30.0],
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

    /// The input bounds `(T_min, T_max)`, `(tau_min, tau_max)`: `0 <= T <= ratio m g`,
    /// `|tau| <= L m g`.
    pub fn input_bounds(&self) -> [(f64, f64); 2] {
        let weight = self.quad.m * self.quad.g;
        [
            (0.0, self.thrust_to_weight * weight),
            (-self.arm * weight, self.arm * weight),
        ]
    }

    /// The safety filter of every barrier under the input bounds, with the observer
    /// specifications of both channels and the sample time, before a source of
    /// disturbance information is chosen (the builder's default ignores the disturbance).
    pub fn filter(&self) -> ControllerBuilder<PlanarQuadrotor> {
        let [thrust, torque] = self.input_bounds();
        let mut builder = Controller::builder(self.quad)
            .barrier(PlanarQuadrotor::FLOOR, &self.cascade_poles)
            .barrier(PlanarQuadrotor::WALL, &self.cascade_poles)
            .barrier(PlanarQuadrotor::TILT_POS, &self.tilt_poles)
            .barrier(PlanarQuadrotor::TILT_NEG, &self.tilt_poles)
            .safety_filter()
            .input_bounds(PlanarQuadrotor::THRUST, thrust.0, thrust.1)
            .input_bounds(PlanarQuadrotor::TORQUE, torque.0, torque.1)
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
        builder
    }

    /// The safety filter of `run`.
    pub fn controller(&self, run: Run) -> Result<Controller<PlanarQuadrotor>, ScenarioError> {
        Ok(run.source(self.filter()).build()?)
    }

    /// Simulates `run` and summarises it. Tracking: the final position error, and the
    /// closest approach to the wall `min_t (y_max - y)` (negative: the wall was crossed).
    pub fn simulate(&self, run: Run) -> Result<Outcome, ScenarioError> {
        let mut ctl = self.controller(run)?;
        let mut pd = self.policy.policy(self.quad);
        let record = simulate(
            &mut ctl,
            &self.x0,
            &mut self.signal(),
            SimSettings::new(self.horizon).policy(&mut pd),
        )?;
        let (y, z) = (final_state(&record, "y")?, final_state(&record, "z")?);
        let closest = state_column(&record, "y")?
            .iter()
            .map(|y| self.quad.y_max - y)
            .fold(f64::INFINITY, f64::min);
        let tracking = vec![
            Tracking {
                name: "final position error (m)",
                value: (y - self.policy.reference[0]).hypot(z - self.policy.reference[1]),
            },
            Tracking {
                name: "closest approach to the wall, min (y_max - y) (m)",
                value: closest,
            },
        ];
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
    use crate::robots::scenario::assumption1_ratio;
    use crate::verify::Rng;
    use drcbf::System;
    use drcbf::derive::Derivation;
    use drcbf::estimate::Estimates;

    #[test]
    fn wind_obeys_assumption_1() {
        let p = Parameters::default();
        let delta: Vec<&[f64]> = p.delta.iter().map(|d| &d[..]).collect();
        let ratio = assumption1_ratio(&p.signal(), &delta, 0.005, 20_000);
        assert!(ratio <= 1.0 && ratio > 0.85, "{ratio}");
    }

    /// Every barrier has relative degree 2; the torque reaches the wall and both attitude
    /// barriers at order 2 with a gain that is nonzero at level attitude. The split (7)
    /// against the closed forms of the module docs, with estimates `y_hat` and bounds
    /// `eps` on both channels.
    #[test]
    fn split_matches_the_closed_forms() {
        let sys = PlanarQuadrotor::default();
        let (m, i, c, g) = (sys.m, sys.inertia, sys.lever, sys.g);
        let mut derivation = Derivation::new(&sys).unwrap();
        let expected: [(&str, Option<usize>, &[usize]); 4] = [
            ("floor", Some(1), &[0]),
            ("wall", Some(1), &[0, 1]),
            ("tilt_pos", None, &[1]),
            ("tilt_neg", None, &[1]),
        ];
        for (k, (name, r_d, inputs)) in expected.into_iter().enumerate() {
            let st = derivation.structure(k);
            assert_eq!(st.name, name);
            assert_eq!(
                (st.relative_degree, st.disturbance_relative_degree),
                (2, r_d),
                "{name}"
            );
            assert_eq!(st.inputs, inputs, "{name}: inputs at order 2");
        }
        // y_hat = (wy, wy', wz, wz') and eps of both channels.
        let (wy, wy1, wz, wz1) = (0.12, -0.05, -0.2, 0.07);
        let (ey, ey1, ez, ez1) = (0.01, 0.02, 0.03, 0.04);
        let mut est = Estimates::new(2, 2);
        est.set(0, 0, wy, ey).unwrap();
        est.set(0, 1, wy1, ey1).unwrap();
        est.set(1, 0, wz, ez).unwrap();
        est.set(1, 1, wz1, ez1).unwrap();
        let close = |a: f64, b: f64, what: &str| {
            assert!(
                (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                "{what}: {a} vs {b}"
            );
        };
        for th in [-0.45, -0.2, 0.0, 0.3, 0.5] {
            let (y, z, vy, vz, om) = (0.7, 0.4, 0.3, -0.2, 1.3);
            let x = [y, z, th, vy, vz, om];
            let s = derivation.evaluate_all(&sys, &x, &est).unwrap().to_vec();
            let (sn, cs) = th.sin_cos();
            // floor
            close(s[0].b, z, "floor");
            close(s[0].alpha[1], vz, "floor alpha_1");
            close(s[0].beta[1], wz, "floor beta_1");
            close(s[0].alpha[2], -g, "floor alpha_2");
            close(s[0].beta[2], wz1, "floor beta_2");
            close(s[0].beta_u[0], cs / m, "floor beta_u thrust");
            close(s[0].beta_u[1], 0.0, "floor beta_u torque");
            close(s[0].gamma[2], ez1, "floor Gamma_2");
            // wall
            let wall = sys.y_max - y - c * (sys.th_max.sin() - sn);
            close(s[1].b, wall, "wall");
            close(s[1].alpha[1], -vy + c * cs * om, "wall alpha_1");
            close(s[1].beta[1], -wy, "wall beta_1");
            close(s[1].alpha[2], -c * sn * om * om, "wall alpha_2");
            close(s[1].beta[2], -wy1, "wall beta_2");
            close(s[1].beta_u[0], sn / m, "wall beta_u thrust");
            close(s[1].beta_u[1], c * cs / i, "wall beta_u torque");
            close(s[1].gamma[1], ey, "wall Gamma_1");
            close(s[1].gamma[2], ey1, "wall Gamma_2");
            assert!(s[1].beta_u[1] >= c * sys.th_max.cos() / i * (1.0 - 1e-12));
            assert!(s[1].has_input_authority(), "wall at th = {th}");
            // attitude
            for (k, sign) in [(2, -1.0), (3, 1.0)] {
                close(s[k].b, sys.th_max + sign * th, "tilt");
                close(s[k].alpha[1], sign * om, "tilt alpha_1");
                close(s[k].alpha[2], 0.0, "tilt alpha_2");
                close(s[k].beta_u[0], 0.0, "tilt beta_u thrust");
                close(s[k].beta_u[1], sign / i, "tilt beta_u torque");
                close(s[k].gamma[2], 0.0, "tilt Gamma_2");
            }
        }
    }

    /// `{wall >= 0} ∩ {tilt_pos >= 0} ∩ {tilt_neg >= 0}` implies `y <= y_max` (module
    /// docs), on random states; the bound is attained at full tilt away from the wall;
    /// without the attitude barriers it fails.
    #[test]
    fn wall_and_attitude_barriers_imply_the_wall_is_not_crossed() {
        let sys = PlanarQuadrotor::default();
        let mut rng = Rng::new(8);
        let mut inside = 0;
        let mut closest = f64::INFINITY;
        for _ in 0..20_000 {
            let x = [
                rng.uniform(0.9, 1.1),
                rng.uniform(0.0, 1.0),
                rng.uniform(-0.6, 0.6),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-3.0, 3.0),
            ];
            if (0..4).all(|k| sys.barrier(k, &x) >= 0.0) {
                inside += 1;
                assert!(x[0] <= sys.y_max, "{x:?}");
                closest = closest.min(sys.y_max - x[0]);
            }
        }
        assert!(inside > 1000, "{inside}");
        assert!(closest < 2e-3, "{closest}");
        // Tight at th = th_max: on the wall's boundary y = y_max.
        let edge = [sys.y_max, 0.5, sys.th_max, 0.0, 0.0, 0.0];
        assert!(sys.barrier(1, &edge).abs() < 1e-15);
        assert_eq!(sys.barrier(2, &edge), 0.0);
        // Level, the back-off is c sin(th_max) = 2.4 cm.
        let level = [
            sys.y_max - sys.lever * sys.th_max.sin(),
            0.5,
            0.0,
            0.0,
            0.0,
            0.0,
        ];
        assert!(sys.barrier(1, &level).abs() < 1e-15);
        // Beyond th_max the wall barrier alone admits y > y_max.
        let tipped = [sys.y_max + 0.01, 0.5, 1.2, 0.0, 0.0, 0.0];
        assert!(sys.barrier(1, &tipped) > 0.0 && sys.barrier(2, &tipped) < 0.0);
    }

    drcbf::system! {
        /// The same vehicle with the plain lateral barrier `y_max - y`.
        #[derive(Copy)]
        struct Unshaped {
            params { m: f64 = 0.486, inertia: f64 = 0.00383, g: f64 = 9.81, y_max: f64 = 1.0 }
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
            barriers { floor = z; wall = y_max - y; }
        }
    }

    /// The same filter on [`Unshaped`].
    fn unshaped_controller(p: &Parameters, run: Run) -> Controller<Unshaped> {
        let [thrust, torque] = p.input_bounds();
        let mut builder = Controller::builder(Unshaped::default())
            .barrier(Unshaped::FLOOR, &p.cascade_poles)
            .barrier(Unshaped::WALL, &p.cascade_poles)
            .safety_filter()
            .input_bounds(Unshaped::THRUST, thrust.0, thrust.1)
            .input_bounds(Unshaped::TORQUE, torque.0, torque.1)
            .sample_time(p.sample_time)
            .fallback(Fallback::Safest);
        for (channel, delta) in [Unshaped::WY, Unshaped::WZ].into_iter().zip(&p.delta) {
            builder =
                builder.disturbance(channel, ChannelSpec::bounds(delta).poles(&p.observer_poles));
        }
        run.source(builder).build().unwrap()
    }

    /// The plain barrier `y_max - y`: relative degree 2 through the thrust alone, a gain
    /// `sin(th) / m` that vanishes at level attitude, where the step reports the lost
    /// authority ([`drcbf::derive::Split::input_authority`],
    /// [`drcbf::decide::controller::BarrierReport::authority_lost`]); the shaped wall
    /// keeps it.
    #[test]
    fn the_plain_wall_loses_its_input_at_level_attitude() {
        let plain = Unshaped::default();
        let mut derivation = Derivation::new(&plain).unwrap();
        assert_eq!(derivation.structure(1).relative_degree, 2);
        assert_eq!(derivation.structure(1).inputs, vec![0], "thrust only");
        let est = Estimates::new(2, 2);
        let tilted = [0.8, 0.5, 0.3, 0.0, 0.0, 0.0];
        let split = derivation.evaluate(&plain, 1, &tilted, &est).unwrap();
        assert!((split.beta_u[0] - 0.3_f64.sin() / plain.m).abs() < 1e-12);
        assert!(split.has_input_authority());
        let p = Parameters::default();
        // Hovering level 0.5 m from the wall: the row holds, whatever the input.
        let level = p.x0;
        let split = derivation.evaluate(&plain, 1, &level, &est).unwrap();
        assert_eq!(split.input_authority, 0.0);
        assert_eq!(split.beta_u, vec![0.0, 0.0]);

        let mut ctl = unshaped_controller(&p, Run::Drcbf);
        ctl.start(0.0, &level).unwrap();
        let u_ref = p.policy.input(&p.quad, &level);
        let step = ctl.step_with_reference(0.0, &level, &u_ref).unwrap();
        assert!(step.barriers[1].authority_lost);
        assert_eq!(step.lost_authority().collect::<Vec<_>>(), vec!["wall"]);

        let mut shaped = p.controller(Run::Drcbf).unwrap();
        shaped.start(0.0, &level).unwrap();
        let step = shaped.step_with_reference(0.0, &level, &u_ref).unwrap();
        assert_eq!(step.lost_authority().count(), 0);
        assert!(step.barriers[1].input_authority > 0.1);
    }

    /// The default mission with the plain wall in place of the shaped one and the
    /// attitude barriers: the DRCBF rows cannot be met at most samples and the
    /// safest-input fallback loses the vehicle (measured: 2375 of 2401 samples, floor
    /// minimum -358 m).
    #[test]
    fn the_plain_wall_in_play_loses_the_vehicle() {
        let p = Parameters::default();
        let mut ctl = unshaped_controller(&p, Run::Drcbf);
        let mut pd = p.policy.policy(p.quad);
        let record = simulate(
            &mut ctl,
            &p.x0,
            &mut p.signal(),
            SimSettings::new(p.horizon).policy(&mut pd),
        )
        .unwrap();
        let fallbacks = record.fallbacks();
        assert!(fallbacks * 10 > record.samples.len() * 9, "{fallbacks}");
        let floor = record
            .samples
            .iter()
            .map(|s| s.barriers[0])
            .fold(f64::INFINITY, f64::min);
        assert!(floor < -10.0, "{floor}");
    }
}
