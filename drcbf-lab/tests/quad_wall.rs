//! The planar quadrotor against the plain wall `y_max - y`
//! ([`drcbf_lab::robots::quad_wall`]): the orders worked by hand, the order-4 gains of
//! the extended rows, and the three variants on one wind.

use drcbf::System;
use drcbf::derive::Derivation;
use drcbf::estimate::Estimates;
use drcbf::model::Barrier;
use drcbf_lab::robots::quad_wall::{Parameters, QuadWall};
use drcbf_lab::robots::steering::Variant;

/// Before: thrust at order 2, torque at 4, in both barriers; `r = 2`, `r_D = 1`, the rows
/// read `d^(0..1)`. After two integrators on the thrust: both barriers of order 4 with
/// thrust'' and torque acting, the thrust bounds barriers of order 2, the rows read
/// `d^(0..3)`.
#[test]
fn orders_before_and_after_the_extension() {
    let p = Parameters::default();
    let plain = Derivation::new(&p.quad).unwrap();
    for (k, name) in ["floor", "wall"].into_iter().enumerate() {
        let st = plain.structure(k);
        assert_eq!(st.name, name);
        assert_eq!(st.relative_degree, 2, "{name}");
        assert_eq!(st.disturbance_relative_degree, Some(1), "{name}");
        assert_eq!(st.input_orders, [Some(2), Some(4)], "{name}");
        assert_eq!(st.inputs, [0], "{name}: only the thrust at order 2");
    }
    assert_eq!(plain.required_orders(), [2, 2]);

    let (ext, report) = p.extension().unwrap();
    assert_eq!(report.integrators, [2, 0]);
    for b in &report.barriers {
        assert_eq!((b.relative_degree, b.extended_degree), (2, 4), "{}", b.name);
        assert_eq!(b.input_orders, [Some(2), Some(4)], "{}", b.name);
        assert_eq!(b.acting, [0, 1], "{}", b.name);
    }
    let names: Vec<_> = report
        .extended
        .iter()
        .map(|s| (s.name, s.relative_degree, s.disturbance_relative_degree))
        .collect();
    assert_eq!(
        names,
        [
            ("floor", 4, Some(1)),
            ("wall", 4, Some(1)),
            ("thrust_max", 2, None),
            ("thrust_min", 2, None)
        ]
    );
    assert_eq!(
        ext.model().states,
        ["y", "z", "th", "vy", "vz", "om", "thrust", "thrust'"]
    );
    assert_eq!(ext.model().inputs, ["thrust''", "torque"]);
    assert_eq!(ext.hard_barriers(), &[2, 3]);
    let [_, torque] = p.input_bounds();
    assert_eq!(ext.input_bounds(), &[None, Some(torque)]);
    let wall = Barrier::of(&ext, "wall").unwrap();
    assert_eq!(
        report.poles(wall.index(), &p.cascade_poles, p.added_pole),
        [2.0, 2.0, 10.0, 10.0]
    );
    let extended = Derivation::new(&ext).unwrap();
    assert_eq!(extended.required_orders(), [4, 4]);
    let text = report.to_string();
    assert!(
        text.contains(
            "barrier `wall`: order 2 -> 4 (thrust at 2, torque at 4); acting: thrust, torque"
        ),
        "{text}"
    );
}

/// The order-4 gains of the extended rows against the hand derivation of the module docs:
/// wall `[sin(th) / m, F cos(th) / (m I)]`, floor `[cos(th) / m, -F sin(th) / (m I)]`,
/// their determinant `-F / (m^2 I)`; level, the wall's torque gain is `F / (m I)`.
#[test]
fn order_four_gains_match_the_hand_derivation() {
    let p = Parameters::default();
    let (ext, _) = p.extension().unwrap();
    let mut derivation = Derivation::new(&ext).unwrap();
    let est = Estimates::new(2, 4);
    let (m, i) = (p.quad.m, p.quad.inertia);
    let close = |a: f64, b: f64, what: &str| {
        assert!(
            (a - b).abs() <= 1e-10 * (1.0 + b.abs()),
            "{what}: {a} vs {b}"
        );
    };
    for (th, f) in [(0.0, p.quad.m * p.quad.g), (0.3, 3.0), (-0.4, 8.0)] {
        let z = [0.7, 0.4, th, 0.2, -0.1, 0.9, f, 0.5];
        let (sn, cs) = f64::sin_cos(th);
        let floor = derivation
            .evaluate(&ext, 0, &z, &est)
            .unwrap()
            .beta_u
            .to_vec();
        close(floor[0], cs / m, "floor thrust''");
        close(floor[1], -f * sn / (m * i), "floor torque");
        let wall = derivation.evaluate(&ext, 1, &z, &est).unwrap();
        close(wall.beta_u[0], sn / m, "wall thrust''");
        close(wall.beta_u[1], f * cs / (m * i), "wall torque");
        let det = wall.beta_u[0] * floor[1] - wall.beta_u[1] * floor[0];
        close(det, -f / (m * m * i), "determinant");
        assert!(wall.has_input_authority(), "th = {th}");
    }
    // Level at hover: no thrust'' in the wall row, the torque with gain g / I.
    let hover = [0.5, 1.0, 0.0, 0.0, 0.0, 0.0, p.quad.m * p.quad.g, 0.0];
    let wall = derivation.evaluate(&ext, 1, &hover, &est).unwrap();
    assert_eq!(wall.beta_u[0], 0.0);
    close(wall.beta_u[1], p.quad.g / i, "level torque gain");
    // The bound barriers: thrust_max'' = -thrust'', exact.
    let top = derivation.evaluate(&ext, 2, &hover, &est).unwrap();
    assert_eq!(top.beta_u, [-1.0, 0.0]);
    assert_eq!(ext.barrier(2, &hover), p.input_bounds()[0].1 - hover[6]);
    assert_eq!(QuadWall::default().model().barriers.len(), 2);
}

/// The three variants on one wind. Extended: safe, every bound barrier kept, no
/// infeasible sample, Theorem 1's bounds held, the torque moved by the filter. Plain: the
/// wall row has no input at level attitude, the rows fail at most samples and the
/// fallback loses the vehicle. Baseline: the rows ignore the wind and the vehicle crosses
/// the wall and the floor.
#[test]
fn the_extension_keeps_the_vehicle_off_the_wall_in_wind() {
    let p = Parameters::default();
    let ext = p.simulate(Variant::Extended).unwrap();
    let s = &ext.summary;
    println!(
        "{s}\n  wall {:.2e}, floor {:.2e}, torque correction {:.4}",
        ext.closest_to_wall, ext.lowest, ext.torque_correction
    );
    assert!(s.min_barrier >= 0.0, "{s}");
    assert!(s.min_bound_barrier.unwrap() >= 0.0, "{s}");
    assert_eq!((s.qp_failures, s.fallbacks), (0, 0), "{s}");
    assert!(ext.record.samples.iter().all(|s| !s.authority_lost[1]));
    let margin = s.theorem1_margin.unwrap();
    assert!(margin <= 0.0, "Theorem 1: {margin}");
    assert!(s.reached_goal, "{s}");
    assert!(
        ext.closest_to_wall < 1e-3,
        "the wall was not approached: {}",
        ext.closest_to_wall
    );
    let thrust = ext.record.state("thrust").unwrap();
    let (lo, hi) = p.input_bounds()[0];
    assert!(thrust.iter().all(|f| (lo..=hi).contains(f)));
    let fmin = thrust.iter().copied().fold(f64::INFINITY, f64::min);
    println!("  thrust min {fmin:.3} N");
    // Both inputs act: the filter moved the torque from the PD's and the thrust moved.
    assert!(ext.torque_correction > 0.03, "{}", ext.torque_correction);
    assert!(s.input_use[0].mean_change > 0.05, "{s}");
    assert!(s.input_use[1].max_abs > 0.05, "{s}");

    let plain = p.simulate(Variant::Plain).unwrap();
    let s = &plain.summary;
    println!(
        "{s}\n  wall {:.2e}, floor {:.2e}, torque correction {:.4}",
        plain.closest_to_wall, plain.lowest, plain.torque_correction
    );
    // Level at the start: the wall row holds no input.
    assert!(
        plain.record.samples[0].authority_lost[1],
        "wall authority at t = 0"
    );
    assert!(s.qp_failures * 10 > s.steps * 9, "{s}");
    assert_eq!(s.fallbacks, s.qp_failures);
    assert!(plain.lowest < -10.0 && plain.closest_to_wall < -1.0, "{s}");
    assert!(!s.reached_goal);
    assert!(s.theorem1_margin.unwrap() <= 0.0, "{s}");

    let base = p.simulate(Variant::Baseline).unwrap();
    let s = &base.summary;
    println!(
        "{s}\n  wall {:.2e}, floor {:.2e}, torque correction {:.4}",
        base.closest_to_wall, base.lowest, base.torque_correction
    );
    assert_eq!(s.qp_failures, 0, "{s}");
    assert!(base.closest_to_wall < -0.05 && base.lowest < -0.05, "{s}");
    assert!(s.min_bound_barrier.unwrap() >= 0.0, "{s}");
    assert_eq!(s.theorem1_margin, None);
}
