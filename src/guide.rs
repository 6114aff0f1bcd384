//! # Declare your robot
//!
//! A unicycle drives at constant speed `v` towards a goal past a round obstacle, pushed
//! by an unknown wind on both position channels. The safe set is the outside of the
//! obstacle, the barrier of the paper's (6):
//!
//! ```text
//! px' = v cos(th) + wx,   py' = v sin(th) + wy,   th' = omega
//! b = (px - xo)^2 + (py - yo)^2 - r^2 >= 0
//! ```
//!
//! `b` has relative degree 2 through `omega`, and the wind enters at order 1 (`r_D = 1`),
//! so the barrier needs `wx, wx', wy, wy'` and its `beta_2` is quadratic in the wind
//! (`2 wx^2 + 2 wy^2`): the library derives all of this, the Gamma bound of the
//! quadratic terms included. The controller below is a DRCBF safety filter of a
//! go-to-goal heading controller, with one disturbance observer per wind channel (order
//! 2, what the barrier needs: the default) and the turn rate bounded by 3 rad/s.
//!
//! ```
//! use drcbf::prelude::*;
//!
//! drcbf::system! {
//!     /// A unicycle at constant speed in the wind, a round obstacle ahead.
//!     pub struct Unicycle {
//!         params { v: f64 = 1.0, xo: f64 = 2.0, yo: f64 = 0.0, r: f64 = 0.5 }
//!         states { px, py, th }
//!         inputs { omega }
//!         disturbances { wx -> px, wy -> py }
//!         dynamics {
//!             dot(px) = v * th.cos() + wx;
//!             dot(py) = v * th.sin() + wy;
//!             dot(th) = omega;
//!         }
//!         barriers { obstacle = (px - xo).powi(2) + (py - yo).powi(2) - r * r; }
//!     }
//! }
//!
//! // The user code: fifteen lines.
//! let wind = ChannelSpec::bounds(&[0.2, 0.2, 0.2]).poles(&[-20.0, -30.0]);
//! let mut ctl = Controller::builder(Unicycle::default())
//!     .barrier(Unicycle::OBSTACLE, &[2.0, 2.0])
//!     .observers(ObserverUpdate::Continuous)
//!     .disturbance(Unicycle::WX, wind.clone())
//!     .disturbance(Unicycle::WY, wind)
//!     .input_bounds(Unicycle::OMEGA, -3.0, 3.0)
//!     .sample_time(0.01)
//!     .build()?;
//! let mut go_to_goal = |_t: f64, x: &[f64], u: &mut [f64]| {
//!     u[0] = 2.0 * ((0.0 - x[1]).atan2(4.0 - x[0]) - x[2]).sin();
//! };
//! let mut gust = Sinusoids::new(&[(0.2, 0.5, 0.0), (-0.15, 0.7, 1.0)], 2);
//! let settings = SimSettings::new(7.0).policy(&mut go_to_goal); // a safety filter of it
//! let run = simulate(&mut ctl, &[-1.0, 0.4, 0.0], &mut gust, settings)?;
//!
//! assert!(run.min_barrier() > 0.0, "the obstacle is never touched");
//! assert_eq!(run.qp_failures(), 0);
//! assert!(run.state("px").unwrap().last().unwrap() > &3.0, "and the robot gets past it");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! What the pieces are:
//!
//! - [`crate::system!`] declares the robot and emits its typed names (`Unicycle::OBSTACLE`,
//!   `Unicycle::WX`, `Unicycle::OMEGA`, ...): a misspelt name does not compile;
//! - [`crate::decide::controller::Controller::builder`] infers each barrier's relative
//!   degree, checks the pole count against it, sizes the observers, and returns a typed
//!   error naming the barrier, channel, input or setting at fault;
//! - [`crate::simulate::simulate`] closes the loop, here around a policy (a closure from
//!   time and state to a reference input, given with `SimSettings::policy`), and records
//!   every sample;
//! - parameters can change while it runs: `ctl.system_mut().xo = 2.5` moves the obstacle
//!   for the next step, with nothing rebuilt.
//!
//! # When the speed is an input too
//!
//! Give the same robot its speed as a second input, `0 <= v <= 1.5`. Now the obstacle
//! sees `v` at order 1 and `omega` only at order 2 (times `v`): the barrier's row is of
//! order 1 and holds `v` alone, so the filter can only brake, and the build says so
//! (`Warning::InputAboveRow`). [`crate::derive::Extension`] integrates the speed once, so
//! that its rate `v'` and the turn rate act together in a row of order 2 (the bound of
//! `v` becomes two barriers of the extended state, which the fallback keeps hard);
//! [`crate::simulate::ExtendedPolicy`] tracks the policy's speed through the integrator.
//! In calm air the plain filter parks in front of the obstacle; the extended one passes:
//!
//! ```
//! use drcbf::prelude::*;
//! use drcbf::derive::DEFAULT_ADDED_POLE;
//!
//! drcbf::system! {
//!     pub struct Rover {
//!         params { xo: f64 = 0.0, yo: f64 = 0.0, r: f64 = 1.0 }
//!         states { px, py, th }
//!         inputs { v, omega }
//!         dynamics { dot(px) = v * th.cos(); dot(py) = v * th.sin(); dot(th) = omega; }
//!         barriers { obstacle = (px - xo).powi(2) + (py - yo).powi(2) - r * r; }
//!     }
//! }
//!
//! let go_to_goal = |_t: f64, x: &[f64], u: &mut [f64]| {
//!     let (dx, dy) = (4.0 - x[0], -x[1]);
//!     let heading_error = dy.atan2(dx) - x[2];
//!     u[0] = dx.hypot(dy).min(1.0);
//!     u[1] = 2.0 * heading_error.sin().atan2(heading_error.cos()); // wrapped to [-pi, pi]
//! };
//! let x0 = [-3.0, 0.3, 0.0];
//! let (ext, report) = Extension::new(Rover::default())
//!     .act(Rover::OBSTACLE, &[Rover::V, Rover::OMEGA])
//!     .bounds(Rover::V, 0.0, 1.5)
//!     .build()?;
//! assert_eq!(report.integrators, [1, 0]); // the inputs are now (v', omega)
//! let mut ctl = Controller::builder(ext.clone())
//!     .barrier(Barrier::of(&ext, "obstacle")?, &report.poles(0, &[1.0], DEFAULT_ADDED_POLE))
//!     .input_bounds(Input::of(&ext, "omega")?, -2.0, 2.0)
//!     .input_weight(Input::of(&ext, "v'")?, 10.0) // steer rather than brake
//!     .sample_time(0.01)
//!     .build()?;
//! let z0 = ext.start_state(&x0, None, &[1.0, 0.0])?; // the speed starts inside its bounds
//! let mut policy = ExtendedPolicy::new(&ext, go_to_goal, 2.0);
//! let run = simulate(
//!     &mut ctl,
//!     &z0,
//!     &mut NoDisturbance::default(),
//!     SimSettings::new(20.0).policy(&mut policy),
//! )?;
//! assert!(run.min_barrier() >= 0.0);
//! assert!(run.state("px").unwrap().last().unwrap() > &3.9, "past the obstacle, at the goal");
//! assert!(run.state("v").unwrap().iter().all(|&v| v >= 0.0), "the bound held at every sample");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! For a real plant, [`crate::decide::extended::ExtendedController`] keeps the
//! integrator's state: it takes the measured `x` and the policy's `u_ref` and returns the
//! input to apply.
