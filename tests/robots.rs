//! The robot scenarios of `drcbf::robots`, declared with `system!` and run with no
//! change to the library: for each, the DRCBF (observer source) keeps every barrier
//! non-negative with every QP solved and the Theorem-1 bounds holding, and the baseline
//! (nominal source), on the same disturbance, crosses the boundary.
//!
//! Measured figures (the scenarios' default settings; the example `robots` prints the
//! same table) and what is asserted:
//!
//! | robot | baseline min b | drcbf min b | drcbf Thm-1 margin | asserted |
//! |---|---|---|---|---|
//! | unicycle | -4.67e-2 | 1.05e-2 | -3.0e-7 | baseline `< -0.02`, drcbf `>= 0` |
//! | moving_obstacle | -6.73e-3 | 5.89e-3 | -7.5e-6 | baseline `< -3e-3`, drcbf `>= 0` |
//! | acc | -7.10 | 3.96e-2 | -1.0e-2 | baseline `< -3`, drcbf `>= 0` |
//! | quadrotor (floor) | -1.41e-1 | 1.72e-3 | -6.3e-6 | baseline `< -0.05`, drcbf `>= 0` |
//! | flexible_joint | -1.65e-1 | 4.05e-2 | -2.1e-6 | baseline `< -0.05`, drcbf `>= 0` |
//!
//! "`>= 0`" allows `1e-9` for the integration error. No run needs the fallback rule.
//! The minima change by at most 3 % when the sample time is halved or quartered (the
//! study is in the docs of `examples/robots.rs`).

use std::collections::HashMap;
use std::sync::OnceLock;

use drcbf::robots::{Outcome, RUNS, Robot, Run};

/// Every scenario's two runs, simulated once (two threads) and shared by the tests.
fn outcomes() -> &'static HashMap<(Robot, Run), Outcome> {
    static OUTCOMES: OnceLock<HashMap<(Robot, Run), Outcome>> = OnceLock::new();
    OUTCOMES.get_or_init(|| {
        let jobs: Vec<(Robot, Run)> = Robot::ALL
            .iter()
            .flat_map(|&r| RUNS.map(|run| (r, run)))
            .collect();
        let (first, second) = jobs.split_at(jobs.len() / 2);
        let simulate = |part: &[(Robot, Run)]| -> Vec<((Robot, Run), Outcome)> {
            part.iter()
                .map(|&(robot, run)| {
                    let o = robot
                        .simulate(run)
                        .unwrap_or_else(|e| panic!("{robot} {run}: {e}"));
                    ((robot, run), o)
                })
                .collect()
        };
        std::thread::scope(|s| {
            let a = s.spawn(|| simulate(first));
            let mut all = simulate(second);
            all.extend(a.join().expect("simulation thread panicked"));
            all.into_iter().collect()
        })
    })
}

fn outcome(robot: Robot, run: Run) -> &'static Outcome {
    &outcomes()[&(robot, run)]
}

fn min_of(o: &Outcome, barrier: &str) -> f64 {
    o.summary
        .min_barrier_each
        .iter()
        .find(|m| m.name == barrier)
        .unwrap_or_else(|| panic!("{}: no barrier `{barrier}`", o.robot))
        .min
}

#[test]
fn drcbf_is_safe_with_every_qp_solved_and_theorem_1_holding() {
    for robot in Robot::ALL {
        let o = outcome(robot, Run::Drcbf);
        let s = &o.summary;
        assert!(
            s.min_barrier >= -1e-9,
            "{robot}: min barrier {}",
            s.min_barrier
        );
        assert!(!s.violated || s.min_barrier >= -1e-9, "{robot}");
        assert_eq!(s.qp_failures, 0, "{robot}: QP failures");
        assert_eq!(s.fallbacks, 0, "{robot}: fallbacks");
        let margin = s.theorem1_margin.expect("observer run");
        assert!(margin <= 0.0, "{robot}: Theorem-1 margin {margin}");
        assert!(margin.is_finite(), "{robot}: no estimate compared");
    }
}

#[test]
fn baseline_crosses_the_boundary_on_the_same_disturbance() {
    let cases = [
        (Robot::Unicycle, "obstacle", -0.02),
        (Robot::Acc, "headway", -3.0),
        (Robot::Quadrotor, "floor", -0.05),
        (Robot::MovingObstacle, "obstacle", -3e-3),
        (Robot::FlexibleJoint, "limit", -0.05),
    ];
    for (robot, barrier, below) in cases {
        let o = outcome(robot, Run::Baseline);
        let b = min_of(o, barrier);
        assert!(b < below, "{robot}: baseline min {barrier} = {b}");
        assert!(o.summary.violated);
        assert_eq!(o.summary.qp_failures, 0, "{robot}");
        assert_eq!(o.summary.theorem1_margin, None);
    }
}

#[test]
fn both_runs_see_the_same_disturbance_and_the_same_horizon() {
    for robot in Robot::ALL {
        let (a, b) = (outcome(robot, Run::Baseline), outcome(robot, Run::Drcbf));
        assert_eq!(a.summary.steps, b.summary.steps, "{robot}");
        for (sa, sb) in a.record.samples.iter().zip(&b.record.samples) {
            assert_eq!(sa.disturbance, sb.disturbance, "{robot} at t = {}", sa.t);
        }
        // The nominal source uses no estimate at all.
        assert!(
            a.record
                .samples
                .iter()
                .all(|s| s.estimate.iter().chain(&s.bound).all(|v| *v == 0.0)),
            "{robot}"
        );
    }
}

#[test]
fn inputs_stay_within_their_bounds() {
    let acc = drcbf::robots::acc::Parameters::default();
    let weight = acc.vehicle.m * acc.gravity;
    let quad = drcbf::robots::quadrotor::Parameters::default();
    let q_weight = quad.quad.m * quad.quad.g;
    let arm = drcbf::robots::flexible_joint::Parameters::default();
    let unicycle = drcbf::robots::unicycle::Parameters::default();
    let cases: [(Robot, Vec<(f64, f64)>); 4] = [
        (
            Robot::Acc,
            vec![(-acc.force_bounds.1 * weight, acc.force_bounds.0 * weight)],
        ),
        (
            Robot::Quadrotor,
            vec![
                (0.0, quad.thrust_to_weight * q_weight),
                (-quad.arm * q_weight, quad.arm * q_weight),
            ],
        ),
        (
            Robot::FlexibleJoint,
            vec![(-arm.torque_max, arm.torque_max)],
        ),
        (
            Robot::Unicycle,
            vec![(-unicycle.omega_max, unicycle.omega_max)],
        ),
    ];
    for (robot, bounds) in cases {
        for run in RUNS {
            let o = outcome(robot, run);
            for s in &o.record.samples {
                for (u, (lo, hi)) in s.u.iter().zip(&bounds) {
                    let tol = 1e-7 * (1.0 + hi.abs());
                    assert!(
                        *lo - tol <= *u && *u <= *hi + tol,
                        "{robot} {run}: u = {u} at t = {}",
                        s.t
                    );
                }
            }
        }
    }
    // The braking force is used: the ACC filter is not a free speed-tracking loop.
    let min_force = outcome(Robot::Acc, Run::Drcbf)
        .record
        .samples
        .iter()
        .map(|s| s.u[0])
        .fold(f64::INFINITY, f64::min);
    assert!(min_force < 0.0, "{min_force}");
}

#[test]
fn the_tasks_are_done() {
    // The unicycle gets past the obstacle towards its goal at (3, 0).
    let u = &outcome(Robot::Unicycle, Run::Drcbf).summary.tracking[0];
    assert!(u.value < 0.5, "{}: {}", u.name, u.value);
    // The cruise controller ends close to the lead vehicle's speed (13.89 + w).
    let v = &outcome(Robot::Acc, Run::Drcbf).summary.tracking[0];
    assert!((8.0..18.0).contains(&v.value), "{}: {}", v.name, v.value);
    // The wall is never approached in the quadrotor scenario: its row stays slack.
    let q = outcome(Robot::Quadrotor, Run::Drcbf);
    assert!(min_of(q, "wall") > 0.2);
}
