//! The kinematic bicycle of the dynamic extension (`drcbf_lab::robots::bicycle`): the
//! orders worked by hand, the three variants on the scenario's drift, and a seeded
//! campaign.

use drcbf::System;
use drcbf::derive::{DEFAULT_ADDED_POLE, Derivation};
use drcbf::estimate::Estimates;
use drcbf_lab::robots::bicycle::Parameters;
use drcbf_lab::robots::steering::{Variant, applied_input};

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + b.abs())
}

/// Declared: `a` at order 2 and `sigma` at 3 in the road edges and the obstacle, `a` at
/// 1 in the speed range, `sigma` at 1 in the steering range. One integrator on `a` puts
/// `a'` and `sigma` together at order 3.
#[test]
fn one_integrator_on_the_acceleration_makes_the_steering_act() {
    let p = Parameters::default();
    let plain = Derivation::new(&p.car).unwrap();
    let orders: Vec<_> = plain
        .structures()
        .iter()
        .map(|s| (s.relative_degree, s.input_orders.clone()))
        .collect();
    assert_eq!(
        orders,
        [
            (2, vec![Some(2), Some(3)]),
            (2, vec![Some(2), Some(3)]),
            (2, vec![Some(2), Some(3)]),
            (1, vec![Some(1), None]),
            (1, vec![Some(1), None]),
            (1, vec![None, Some(1)]),
            (1, vec![None, Some(1)]),
        ]
    );
    assert_eq!(plain.required_orders(), [2]);

    let (ext, report) = p.extension().unwrap();
    assert_eq!(report.integrators, [1, 0]);
    assert_eq!(ext.model().states, ["x", "y", "psi", "v", "delta", "a"]);
    assert_eq!(ext.model().inputs, ["a'", "sigma"]);
    let degrees: Vec<_> = report
        .barriers
        .iter()
        .map(|b| {
            (
                b.name,
                b.relative_degree,
                b.extended_degree,
                b.acting.clone(),
            )
        })
        .collect();
    assert_eq!(
        degrees,
        [
            ("left", 2, 3, vec![0, 1]),
            ("right", 2, 3, vec![0, 1]),
            ("obstacle", 2, 3, vec![0, 1]),
            ("speed_max", 1, 2, vec![0]),
            ("speed_min", 1, 2, vec![0]),
            ("steer_left", 1, 1, vec![1]),
            ("steer_right", 1, 1, vec![1]),
        ]
    );
    let bound: Vec<_> = report
        .extended
        .iter()
        .skip(7)
        .map(|s| (s.name, s.relative_degree))
        .collect();
    assert_eq!(bound, [("a_max", 1), ("a_min", 1)]);
    assert_eq!(ext.hard_barriers(), &[7, 8]);
    assert_eq!(ext.input_bounds(), &[None, Some((-0.5, 0.5))]);
    assert_eq!(
        report.poles(2, &p.obstacle_poles, DEFAULT_ADDED_POLE),
        [2.0, 2.0, DEFAULT_ADDED_POLE]
    );
    let extended = Derivation::new(&ext).unwrap();
    assert_eq!(extended.required_orders(), [3]);

    // The gains, by hand: left'' = -(a sin psi + v^2 cos psi tan delta / L + w') in the
    // declared system; left''' carries a' with -sin psi and sigma with
    // -v^2 cos psi / (L cos^2 delta) in the extended one.
    let (y, psi, v, delta, a) = (1.0, 0.2, 9.0, 0.05, -1.0);
    let l = p.car.wheelbase;
    let mut est = Estimates::new(1, 2);
    est.set(0, 0, 0.02, 0.01).unwrap();
    est.set(0, 1, 0.01, 0.01).unwrap();
    let mut d = plain;
    let split = d
        .evaluate(&p.car, 0, &[3.0, y, psi, v, delta], &est)
        .unwrap();
    assert!(close(split.beta_u[0], -psi.sin()), "{split:?}");
    assert!(close(split.beta_u[1], 0.0), "{split:?}");
    let mut est = Estimates::new(1, 3);
    for j in 0..3 {
        est.set(0, j, 0.01, 0.01).unwrap();
    }
    let mut d = extended;
    let split = d
        .evaluate(&ext, 0, &[3.0, y, psi, v, delta, a], &est)
        .unwrap();
    assert!(close(split.beta_u[0], -psi.sin()), "{split:?}");
    assert!(
        close(
            split.beta_u[1],
            -v * v * psi.cos() / (l * delta.cos().powi(2))
        ),
        "{split:?}"
    );
}

fn barrier_minima(record: &drcbf::simulate::Record) -> Vec<(&'static str, f64)> {
    record
        .barriers
        .iter()
        .enumerate()
        .map(|(k, &name)| {
            let min = record
                .samples
                .iter()
                .map(|s| s.barriers[k])
                .fold(f64::INFINITY, f64::min);
            (name, min)
        })
        .collect()
}

/// Mean `|delta(t) - delta(0)|` and largest `|delta|`.
fn steering_angle(record: &drcbf::simulate::Record) -> (f64, f64) {
    let d = record.state("delta").unwrap();
    let n = d.len() as f64;
    let mean = d.iter().map(|x| (x - d[0]).abs()).sum::<f64>() / n;
    let max = d.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    (mean, max)
}

fn max_of(record: &drcbf::simulate::Record, state: &str) -> f64 {
    record
        .state(state)
        .unwrap()
        .into_iter()
        .fold(f64::NEG_INFINITY, f64::max)
}

/// On the scenario's drift: the extended DRCBF steers to the left of the obstacle and
/// back, safe on every barrier, and reaches the goal line; the plain DRCBF, whose rows
/// hold the steering rate only at order 3, brakes in its lane and parks on the
/// obstacle's boundary, where its rows lose their authority.
#[test]
fn the_extended_drcbf_steers_around_the_plain_one_parks() {
    let p = Parameters::default();
    let ext = p.simulate(Variant::Extended).unwrap();
    let plain = p.simulate(Variant::Plain).unwrap();
    let base = p.simulate(Variant::Baseline).unwrap();
    for run in [&base, &plain, &ext] {
        println!("{}", run.summary);
        println!("  {:?}", barrier_minima(&run.record));
        println!(
            "  steering angle (mean change, max): {:?}",
            steering_angle(&run.record)
        );
    }

    let s = &ext.summary;
    assert!(s.min_barrier >= 0.0, "{s}");
    assert!(s.min_bound_barrier.unwrap() >= 0.0, "{s}");
    assert!(s.reached_goal, "{s}");
    assert_eq!(s.qp_failures, 0, "{s}");
    assert!(s.theorem1_margin.unwrap() <= 0.0, "{s}");
    // It steers: out past the obstacle (yo + r = 1.5 m) and with the wheel turned.
    let y_max = max_of(&ext.record, "y");
    let (_, delta_max) = steering_angle(&ext.record);
    assert!(
        y_max > 2.5 && delta_max > 0.15,
        "y {y_max}, delta {delta_max}"
    );
    let sigma = &s.input_use[1];
    assert_eq!(sigma.name, "sigma");
    assert!(sigma.mean_abs > 0.03, "{s}");
    // The applied acceleration is the chain's state, within its bounds.
    let a = applied_input(&ext.record, "a").unwrap();
    assert!(a.iter().all(|&a| (-6.0..=3.0).contains(&a)));

    let s = &plain.summary;
    assert!(!s.reached_goal, "{s}");
    assert!(s.theorem1_margin.unwrap() <= 0.0, "{s}");
    let x = plain.record.state("x").unwrap();
    let v = plain.record.state("v").unwrap();
    let x_end = *x.last().unwrap();
    let v_end = *v.last().unwrap();
    assert!(
        x_end < p.car.xo - p.car.r + 0.1 && v_end.abs() < 0.05,
        "x {x_end}, v {v_end}"
    );
    assert!(
        max_of(&plain.record, "y") < 0.5,
        "the plain filter left its lane"
    );
    // Parked on the boundary, the rows are infeasible and the fallback takes over; the
    // declared barriers are then missed by little (measured: obstacle -8.5e-4 m^2,
    // speed_min -2.9e-3 m/s).
    assert!(s.qp_failures > 100, "{s}");
    assert!(s.min_barrier > -0.05, "{s}");

    assert!(base.summary.reached_goal, "{}", base.summary);
}

/// Fifty seeded drifts within the declared bounds (the 1,000-run campaign is
/// `examples/bicycle_campaign.rs`): the extended DRCBF is never violated and always
/// reaches the goal; the plain one never does.
#[test]
fn a_campaign_leaves_the_extended_drcbf_safe() {
    let p = Parameters::default();
    let c = p.campaign(50, 7).unwrap();
    print!("{c}");
    let ext = c.row(Variant::Extended).unwrap();
    assert_eq!(
        (ext.violations, ext.bound_violations, ext.infeasible_samples),
        (0, 0, 0)
    );
    assert_eq!(ext.goal_reached, 50);
    assert!(ext.worst_min_barrier > 0.0);
    assert!(ext.worst_margin.unwrap() <= 0.0);
    let plain = c.row(Variant::Plain).unwrap();
    assert_eq!(plain.goal_reached, 0);
    assert!(plain.worst_margin.unwrap() <= 0.0);
    // Deterministic: the same seed draws the same drifts.
    assert_eq!(p.campaign_drift(7, 3), p.campaign_drift(7, 3));
    assert_ne!(p.campaign_drift(7, 3), p.campaign_drift(7, 4));
}
