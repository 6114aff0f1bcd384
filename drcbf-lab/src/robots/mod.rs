//! Reference systems, declared once with [`drcbf::system!`] and shared by the examples,
//! the tests and the benchmarks.
//!
//! - [`uav`]: the fixed-wing UAV path-following problem of the paper's Section IV, with
//!   its wind, its path-following CLF (25)-(28) and the four compared controllers.
//! - [`unicycle`]: a ground robot passing a round obstacle (the barrier of (6)) as a
//!   safety filter of a go-to-goal controller, and the same robot passing a moving
//!   obstacle whose unknown acceleration is a disturbance with its own observer.
//! - [`acc`]: adaptive cruise control with a time-headway barrier (relative degree 1)
//!   and an unknown lead-vehicle speed on the gap channel, under wheel-force bounds.
//! - [`quadrotor`]: a planar quadrotor in the wind between the floor and a wall, with a
//!   lateral barrier shaped with the attitude and two attitude barriers, all with input
//!   gains that depend on the attitude.
//! - [`rover`]: a unicycle whose speed and turn rate are both inputs, passing a round
//!   obstacle in a wind that pushes it onto the line through the obstacle's centre: the
//!   filter without the dynamic extension only brakes, the extended one steers
//!   ([`steering`]: the three compared controllers of the extension's robots).
//! - [`quad_wall`]: the same quadrotor against the plain wall `y_max - y`, kept safe by two
//!   integrators on the thrust (the plain DRCBF loses the vehicle).
//! - [`bicycle`]: a kinematic bicycle (car-like; acceleration and steering-rate inputs)
//!   passing an obstacle between two road edges in a crosswind drift: the filter without
//!   the extension brakes and parks, the extended one changes lanes.
//! - [`flexible_joint`]: a single-link flexible-joint arm with a link-angle limit of
//!   relative degree 4 and the disturbance in the first channel (`r_D = 1`), observers of
//!   order 4 with complex poles.
//!
//! Every scenario besides the UAV compares the same controller ignoring the disturbance
//! (`baseline`) and the observer source (`drcbf`) on the same disturbance
//! ([`scenario`]); [`Robot`] runs any of them by name.
//!
//! | robot | barriers (`r`, `r_D`) | disturbance | observer order |
//! |---|---|---|---|
//! | `unicycle` | obstacle (2, 1), `beta_2` quadratic in `d` | drift on `px`, `py` | 2 |
//! | `moving_obstacle` | obstacle (2, 2) | obstacle acceleration on `ovx`, `ovy` | 1 |
//! | `acc` | headway (1, 1) | lead-speed variation on the gap | 1 |
//! | `quadrotor` | floor, wall (2, 1); tilt_pos, tilt_neg (2, none); `beta_u` attitude-dependent | wind drift on `y`, `z` | 2 |
//! | `flexible_joint` | link limit (4, 1) | velocity disturbance on `q1` | 4 (complex poles) |
//!
//! ## A barrier whose input gain vanishes at its relative degree
//!
//! The relative degree of a barrier is fixed at the first order at which any input
//! appears ([`drcbf::derive::BarrierStructure`]). The plain lateral barrier of the quadrotor,
//! `y_max - y`, sees the thrust at order 2 with gain `sin(th) / m`, zero at level
//! attitude, and the torque only at order 4; the library does not fall back on the
//! order-4 row where the order-2 gain vanishes. It reports the loss instead: at such a
//! state [`drcbf::derive::Split::input_authority`] is 0 and the step's
//! [`drcbf::decide::controller::BarrierReport::authority_lost`] is set (the row then
//! holds or fails whatever the input). With that barrier in place of the shaped wall
//! and the attitude barriers, the DRCBF rows of the quadrotor's mission cannot be met at
//! 2375 of 2401 samples and the safest-input fallback loses the vehicle (floor minimum
//! -358 m).
//!
//! The [`quadrotor`] scenario therefore shapes the barrier with the attitude,
//! `y_max - y - c (sin(th_max) - sin(th))`, so that the torque enters at order 2 with
//! the gain `c cos(th) / I`, and adds the attitude barriers `th_max -/+ th` (torque gain
//! `-/+ 1 / I`); together they imply `y <= y_max`, and on the attitude set every barrier
//! keeps a gain bounded away from zero (the derivation is in the module docs of
//! [`quadrotor`]). No change to the library is needed. The plain barrier itself is served
//! by the dynamic extension ([`drcbf::derive::Extension`]): [`quad_wall`] makes the thrust
//! a state driven by its second derivative, so that the thrust's second derivative and
//! the torque act together at order 4 with a torque gain `F cos(th) / (m I)` that does not
//! vanish in level flight, and keeps the vehicle off the wall in the same wind.

pub mod acc;
pub mod bicycle;
pub mod flexible_joint;
pub mod quad_wall;
pub mod quadrotor;
pub mod rover;
pub mod scenario;
pub mod steering;
pub mod uav;
pub mod unicycle;

use core::fmt;

pub use scenario::{Outcome, RUNS, Run, RunSummary, ScenarioError};

/// The robot scenarios run by name (`examples/robots.rs`, `tests/robots.rs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Robot {
    /// [`unicycle::Parameters`]: static obstacle.
    Unicycle,
    /// [`unicycle::MovingParameters`]: moving obstacle.
    MovingObstacle,
    /// [`acc::Parameters`]: adaptive cruise control.
    Acc,
    /// [`quadrotor::Parameters`]: planar quadrotor.
    Quadrotor,
    /// [`flexible_joint::Parameters`]: flexible-joint arm.
    FlexibleJoint,
}

impl Robot {
    /// Every scenario, in report order.
    pub const ALL: [Robot; 5] = [
        Robot::Unicycle,
        Robot::MovingObstacle,
        Robot::Acc,
        Robot::Quadrotor,
        Robot::FlexibleJoint,
    ];

    /// The scenario's name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Robot::Unicycle => "unicycle",
            Robot::MovingObstacle => "moving_obstacle",
            Robot::Acc => "acc",
            Robot::Quadrotor => "quadrotor",
            Robot::FlexibleJoint => "flexible_joint",
        }
    }

    /// The scenario called `name`.
    pub fn named(name: &str) -> Result<Robot, ScenarioError> {
        Robot::ALL
            .into_iter()
            .find(|r| r.name() == name)
            .ok_or_else(|| ScenarioError::UnknownRobot {
                name: name.to_string(),
                known: Robot::ALL.map(Robot::name).join(", "),
            })
    }

    /// Simulates `run` of the scenario with its default parameters.
    pub fn simulate(self, run: Run) -> Result<Outcome, ScenarioError> {
        match self {
            Robot::Unicycle => unicycle::Parameters::default().simulate(run),
            Robot::MovingObstacle => unicycle::MovingParameters::default().simulate(run),
            Robot::Acc => acc::Parameters::default().simulate(run),
            Robot::Quadrotor => quadrotor::Parameters::default().simulate(run),
            Robot::FlexibleJoint => flexible_joint::Parameters::default().simulate(run),
        }
    }
}

impl fmt::Display for Robot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenarios_are_found_by_name_and_unknown_names_are_listed() {
        for robot in Robot::ALL {
            assert_eq!(Robot::named(robot.name()).unwrap(), robot);
            assert_eq!(format!("{robot:<16}|").len(), 17, "Display pads");
        }
        let err = Robot::named("tank").unwrap_err();
        assert_eq!(
            err.to_string(),
            "no robot scenario `tank` (known: unicycle, moving_obstacle, acc, quadrotor, flexible_joint)"
        );
    }
}
