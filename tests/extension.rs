//! Dynamic extension (`drcbf::model::Extended`, `drcbf::derive::Extension`): integrator
//! counts worked by hand, the typed errors, the exact chains, and closed loops in which
//! the filter without the extension only brakes where the extended one steers.

use drcbf::System;
use drcbf::decide::controller::{Controller, ControllerBuilder};
use drcbf::derive::{DEFAULT_ADDED_POLE, Extension, ExtensionError};
use drcbf::model::{Barrier, Extended, ExtendedError, Input};
use drcbf::simulate::{ExtendedPolicy, NoDisturbance, Policy, SimSettings, simulate};

drcbf::system! {
    /// A unicycle whose speed and turn rate are both inputs, a round obstacle (6) and a
    /// wind drift on the position.
    struct Rover {
        params { ox: f64 = 0.0, oy: f64 = 0.0, rad: f64 = 1.0 }
        states { px, py, th }
        inputs { v, omega }
        disturbances { wx -> px, wy -> py }
        dynamics {
            dot(px) = v * th.cos() + wx;
            dot(py) = v * th.sin() + wy;
            dot(th) = omega;
        }
        barriers { obstacle = (px - ox).powi(2) + (py - oy).powi(2) - rad * rad; }
    }
}

/// Go to the goal `(4, 0)`: speed proportional to the distance (at most 1 m/s), turn
/// rate proportional to the heading error.
fn go_to_goal(_t: f64, x: &[f64], u: &mut [f64]) {
    let (dx, dy) = (4.0 - x[0], -x[1]);
    u[0] = dx.hypot(dy).min(1.0);
    let err = dy.atan2(dx) - x[2];
    u[1] = 2.0 * err.sin().atan2(err.cos());
}

/// The rover extended so that both inputs act in the obstacle's row (`v` within `speed`,
/// `|omega| <= omega_max`), and the builder of its filter: cascade poles
/// `(1, DEFAULT_ADDED_POLE)`, the bound of `omega` as an input bound, `T = 10 ms`.
fn extended_filter(
    speed: (f64, f64),
    omega_max: f64,
) -> (Extended<Rover>, ControllerBuilder<Extended<Rover>>) {
    let (ext, report) = Extension::new(Rover::default())
        .act(Rover::OBSTACLE, &[Rover::V, Rover::OMEGA])
        .bounds(Rover::V, speed.0, speed.1)
        .bounds(Rover::OMEGA, -omega_max, omega_max)
        .build()
        .unwrap();
    let obstacle = Barrier::of(&ext, "obstacle").unwrap();
    let mut builder = Controller::builder(ext.clone())
        .barrier(obstacle, &report.poles(0, &[1.0], DEFAULT_ADDED_POLE))
        .sample_time(0.01);
    for (input, bounds) in Input::all_of(&ext).zip(ext.input_bounds()) {
        if let Some((lo, hi)) = *bounds {
            builder = builder.input_bounds(input, lo, hi);
        }
    }
    (ext, builder)
}

/// The filter of [`extended_filter`] with `0 <= v <= 1.5`, `|omega| <= 2` and weight 10 on
/// `v'` (steer rather than brake).
fn steering_filter() -> (Extended<Rover>, Controller<Extended<Rover>>) {
    let (ext, builder) = extended_filter((0.0, 1.5), 2.0);
    let rate = Input::of(&ext, "v'").unwrap();
    let ctl = builder.input_weight(rate, 10.0).build().unwrap();
    (ext, ctl)
}

#[test]
fn the_unicycle_needs_one_integrator_on_its_speed() {
    let (ext, report) = Extension::new(Rover::default())
        .act(Rover::OBSTACLE, &[Rover::V, Rover::OMEGA])
        .bounds(Rover::V, 0.0, 1.5)
        .bounds(Rover::OMEGA, -2.0, 2.0)
        .build()
        .unwrap();
    // obstacle' = 2 (p - o) . (v cos th, v sin th) + ...: v at 1; omega at 2 (times v).
    assert_eq!(report.integrators, [1, 0]);
    let b = &report.barriers[0];
    assert_eq!(b.input_orders, [Some(1), Some(2)]);
    assert_eq!((b.relative_degree, b.extended_degree), (1, 2));
    assert_eq!(b.acting, [0, 1]);
    // The bound barriers of v: order 1 in v'.
    let names: Vec<_> = report
        .extended
        .iter()
        .map(|s| (s.name, s.relative_degree))
        .collect();
    assert_eq!(names, [("obstacle", 2), ("v_max", 1), ("v_min", 1)]);
    assert_eq!(ext.hard_barriers(), &[1, 2]);
    // omega is not extended: its bound stays an input bound.
    assert_eq!(ext.input_bounds(), &[None, Some((-2.0, 2.0))]);
    assert_eq!(
        report.poles(0, &[0.8], DEFAULT_ADDED_POLE),
        [0.8, DEFAULT_ADDED_POLE]
    );
    let text = report.to_string();
    assert!(
        text.contains("barrier `obstacle`: order 1 -> 2 (v at 1, omega at 2); acting: v, omega"),
        "{text}"
    );
    assert!(text.contains("bound barrier `v_max`: order 1"), "{text}");
    // The observers of the extended controller need one more derivative of the wind.
    let plain = drcbf::derive::Derivation::new(&Rover::default()).unwrap();
    let extended = drcbf::derive::Derivation::new(&ext).unwrap();
    assert_eq!(plain.required_orders(), [1, 1]);
    assert_eq!(extended.required_orders(), [2, 2]);
}

#[test]
fn everywhere_extends_what_can_act_and_everything_else_stays() {
    let (_, report) = Extension::new(Rover::default())
        .everywhere()
        .build()
        .unwrap();
    assert_eq!(report.integrators, [1, 0]);
    // Nothing asked: nothing extended.
    let (ext, report) = Extension::new(Rover::default()).build().unwrap();
    assert_eq!(report.integrators, [0, 0]);
    assert_eq!(ext.model().states, Rover::default().model().states);
    assert_eq!(report.barriers[0].acting, [0]);
}

#[test]
fn extension_errors_name_what_is_at_fault() {
    drcbf::system! {
        struct Twin {
            states { x, y }
            inputs { a, b }
            dynamics { dot(x) = a; dot(y) = b; }
            barriers { left = 1.0 - x; right = 1.0 - y; }
        }
    }
    let err = Extension::new(Twin)
        .act(Twin::LEFT, &[Twin::A, Twin::B])
        .build()
        .unwrap_err();
    assert!(
        matches!(
            err,
            ExtensionError::NeverReaches {
                barrier: "left",
                input: "b",
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(
        err.to_string(),
        "input `b` cannot act in barrier `left`: it does not reach the barrier at any order up to 12"
    );
    let err = Extension::new(Rover::default())
        .bounds(Rover::V, 0.0, 1.0)
        .bounds(Rover::V, 0.0, 2.0)
        .build()
        .unwrap_err();
    assert!(
        matches!(err, ExtensionError::DuplicateBounds { input: "v" }),
        "{err}"
    );
    let err = Extension::new(Rover::default())
        .act(Rover::OBSTACLE, &[Rover::OMEGA])
        .bounds(Rover::V, 1.0, 0.0)
        .build()
        .unwrap_err();
    assert!(
        matches!(
            err,
            ExtensionError::Extended(ExtendedError::Bounds { input: "v", .. })
        ),
        "{err}"
    );
    // Extended input states of the wrong length.
    let ext = Extended::new(Rover::default(), &[1, 0], &[]).unwrap();
    let err = ext.state_of(&[0.0; 3], &[0.0, 1.0]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "the extended input states has 2 entries, 1 needed"
    );
    assert!(
        ext.start_state(&[0.0; 3], Some(&[1.0]), &[0.0, 0.0])
            .is_err()
    );
    assert!(matches!(
        Extended::new(Rover::default(), &[1], &[]),
        Err(ExtendedError::IntegratorCount {
            given: 1,
            inputs: 2,
            ..
        })
    ));
}

#[test]
fn conflicting_requirements_name_the_barriers() {
    // a reaches `near` at 1 and `far` at 2; b the other way round.
    drcbf::system! {
        struct Cross {
            states { x, y, z }
            inputs { a, b }
            dynamics { dot(x) = a + z; dot(y) = b + x; dot(z) = b; }
            barriers { near = 1.0 - x; far = 1.0 - y; }
        }
    }
    let (_, report) = Extension::new(Cross).everywhere().build().unwrap();
    println!("{report}");
    let near = &report.barriers[0];
    let far = &report.barriers[1];
    assert_eq!(near.input_orders, [Some(1), Some(2)]);
    assert_eq!(far.input_orders, [Some(2), Some(1)]);
    let err = Extension::new(Cross)
        .act(
            Barrier::<Cross>::named("near").unwrap(),
            &[Cross::A, Cross::B],
        )
        .act(
            Barrier::<Cross>::named("far").unwrap(),
            &[Cross::A, Cross::B],
        )
        .build()
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "no integrator counts make the requested inputs act together: barrier `near` with a (order 1), b (order 2); barrier `far` with a (order 2), b (order 1)"
    );
}

#[test]
fn the_chains_are_integrated_exactly() {
    drcbf::system! {
        struct Lift {
            states { h, w }
            inputs { f }
            dynamics { dot(h) = w; dot(w) = f - 9.81; }
            barriers { ceiling = 10.0 - h; }
        }
    }
    let ext = Extended::new(Lift, &[2], &[]).unwrap();
    assert_eq!(ext.model().states, ["h", "w", "f", "f'"]);
    assert_eq!(ext.model().inputs, ["f''"]);
    // f(t) = f0 + f1 t + v t^2 / 2, f'(t) = f1 + v t.
    let mut z = vec![0.0, 0.0, 9.0, 0.5];
    ext.advance_chains(&mut z, &[2.0], 0.1).unwrap();
    assert!((z[2] - (9.0 + 0.05 + 0.01)).abs() < 1e-15, "{}", z[2]);
    assert!((z[3] - 0.7).abs() < 1e-15, "{}", z[3]);
    assert_eq!(&z[..2], &[0.0, 0.0]);
    let mut u = [0.0];
    ext.applied_input(&z, &[2.0], &mut u).unwrap();
    assert_eq!(u[0], z[2]);
    // The tracking reference of a chain of two: poles at -kappa twice.
    let mut policy =
        ExtendedPolicy::new(&ext, |_t: f64, _x: &[f64], u: &mut [f64]| u[0] = 10.0, 3.0);
    let mut v = [0.0];
    policy.reference(0.0, &[0.0, 0.0, 9.0, 0.5], &mut v);
    // -(kappa^2 (f - 10) + 2 kappa f') = -(9 (-1) + 6 0.5) = 6.
    assert!((v[0] - 6.0).abs() < 1e-14, "{}", v[0]);
    assert_eq!(policy.input_reference(), &[10.0]);
}

/// In calm air, started off the centre line: without the extension the filter can only
/// brake (omega is absent from the row) and parks before the obstacle; with it, the
/// filter turns and reaches the goal. The bound v >= 0 holds at every sample.
#[test]
fn without_the_extension_the_filter_parks_with_it_it_steers_around() {
    let x0 = [-3.0, 0.3, 0.0];
    let horizon = 20.0;
    // Without the extension.
    let mut plain = Controller::builder(Rover::default())
        .input_bounds(Rover::V, 0.0, 1.5)
        .input_bounds(Rover::OMEGA, -2.0, 2.0)
        .sample_time(0.01)
        .build()
        .unwrap();
    let mut policy = go_to_goal;
    let record = simulate(
        &mut plain,
        &x0,
        &mut NoDisturbance { orders: 2 },
        SimSettings::new(horizon).policy(&mut policy),
    )
    .unwrap();
    let px = record.state("px").unwrap();
    let end = *px.last().unwrap();
    println!("plain: px end {end:.3}, min b {:.4}", record.min_barrier());
    assert!(
        end < -0.9,
        "the plain filter passed the obstacle: px = {end}"
    );
    assert!(record.min_barrier() >= -1e-9);

    // With it.
    let (ext, mut ctl) = steering_filter();
    let z0 = ext.start_state(&x0, None, &[1.0, 0.0]).unwrap();
    let mut policy = ExtendedPolicy::new(&ext, go_to_goal, 2.0);
    let record = simulate(
        &mut ctl,
        &z0,
        &mut NoDisturbance { orders: 2 },
        SimSettings::new(horizon).policy(&mut policy),
    )
    .unwrap();
    let px = record.state("px").unwrap();
    let py = record.state("py").unwrap();
    let v = record.state("v").unwrap();
    let (ex, ey) = (*px.last().unwrap(), *py.last().unwrap());
    let vmin = v.iter().copied().fold(f64::INFINITY, f64::min);
    println!(
        "extended: end ({ex:.3}, {ey:.3}), min b {:.4}, v min {vmin:e}, qp failures {}",
        record.min_barrier(),
        record.qp_failures()
    );
    assert!(
        (ex - 4.0).hypot(ey) < 0.1,
        "the extended filter did not reach the goal"
    );
    assert!(record.min_barrier() >= -1e-9);
    assert!(vmin >= 0.0, "v went below its bound: {vmin}");
    assert_eq!(record.qp_failures(), 0);
}

/// The controller that owns the chains, driving the declared plant with the ramp
/// `u(t_k + tau) = u(t_k) + tau v` (RK4 on the plant's own state), against the
/// simulation of the extended system: the same samples up to rounding.
#[test]
fn the_controller_owning_the_chains_is_the_simulated_extended_loop() {
    use drcbf::decide::extended::ExtendedController;
    let build = || steering_filter().1;
    let x0 = [-3.0, 0.3, 0.0];
    let mut u_ref0 = [0.0; 2];
    go_to_goal(0.0, &x0, &mut u_ref0);
    let horizon = 8.0;

    let mut ctl = build();
    let ext = ctl.system().clone();
    let z0 = ext.start_state(&x0, None, &u_ref0).unwrap();
    let mut policy = ExtendedPolicy::new(&ext, go_to_goal, 2.0);
    let record = simulate(
        &mut ctl,
        &z0,
        &mut NoDisturbance { orders: 2 },
        SimSettings::new(horizon).policy(&mut policy),
    )
    .unwrap();

    let mut owner = ExtendedController::new(build(), 2.0);
    owner.start(0.0, &x0, None, &u_ref0).unwrap();
    let plant = Rover::default();
    let (h, steps) = (0.01, record.samples.len());
    let mut x = x0;
    let mut worst = 0.0_f64;
    let mut scratch = [0.0; 8];
    for (k, sample) in record.samples.iter().enumerate().take(steps) {
        let t = k as f64 * h;
        for (xi, si) in x.iter().zip(sample.x.iter()) {
            worst = worst.max((xi - si).abs());
        }
        let mut u_ref = [0.0; 2];
        go_to_goal(t, &x, &mut u_ref);
        let u = owner.step(t, &x, &u_ref).unwrap().to_vec();
        // The applied speed is the simulated chain state; the turn rate the input.
        assert!(
            (u[0] - sample.x[3]).abs() <= 1e-9,
            "t = {t}: {} vs {}",
            u[0],
            sample.x[3]
        );
        assert!((u[1] - sample.u[1]).abs() <= 1e-9);
        // RK4 of the plant over the sample with the ramp.
        let rate = |x: &[f64], tau: f64, out: &mut [f64], scratch: &mut [f64]| {
            let mut u = [0.0; 2];
            owner.input_at(tau, &mut u).unwrap();
            plant.nominal_rate(x, &u, out, scratch);
        };
        let (mut k1, mut k2, mut k3, mut k4) = ([0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3]);
        rate(&x, 0.0, &mut k1, &mut scratch);
        let x2: Vec<f64> = (0..3).map(|i| x[i] + 0.5 * h * k1[i]).collect();
        rate(&x2, 0.5 * h, &mut k2, &mut scratch);
        let x3: Vec<f64> = (0..3).map(|i| x[i] + 0.5 * h * k2[i]).collect();
        rate(&x3, 0.5 * h, &mut k3, &mut scratch);
        let x4: Vec<f64> = (0..3).map(|i| x[i] + h * k3[i]).collect();
        rate(&x4, h, &mut k4, &mut scratch);
        for (i, xi) in x.iter_mut().enumerate() {
            *xi += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    println!("largest state difference over {steps} samples: {worst:e}");
    assert!(worst <= 1e-9, "{worst}");
    // Misuse is an error, not a panic.
    let mut fresh = ExtendedController::new(build(), 2.0);
    assert!(fresh.step(0.0, &x0, &u_ref0).is_err());
    assert!(fresh.start(0.0, &x0[..2], None, &u_ref0).is_err());
}

/// A minimum speed and a small turn-rate limit, heading at the obstacle: the obstacle's
/// row and the speed's bound barrier cannot both hold. The failed rows name both; the
/// safest-input fallback relaxes the obstacle's row and keeps the bound barrier hard, so
/// the speed never leaves its bounds at a sample.
#[test]
fn jointly_infeasible_bound_and_obstacle_rows_are_named_and_the_bound_stays_hard() {
    let build = || {
        let (ext, mut builder) = extended_filter((0.5, 1.5), 0.2);
        for b in ext.bound_barriers() {
            let name = ext.model().barriers[b].name;
            builder = builder.barrier(Barrier::of(&ext, name).unwrap(), &[1.0]);
        }
        (ext, builder.build().unwrap())
    };
    // One step heading at the obstacle at full speed, 0.3 m from it.
    let (ext, mut ctl) = build();
    ctl.start(0.0, &[-5.0, 0.0, 0.0, 1.0]).unwrap();
    let status = &ctl.step(0.01, &[-1.3, 0.0, 0.0, 1.5]).unwrap().status;
    assert!(!status.is_solved());
    let rows = ctl.failed_rows().to_string();
    println!("failed rows: {rows}");
    assert!(
        rows.contains("obstacle") && rows.contains("v_min"),
        "{rows}"
    );
    // A run into it: fallbacks, and v within [0.5, 1.5] at every sample.
    let (_, mut ctl) = build();
    let z0 = ext
        .start_state(&[-3.0, 0.0, 0.0], None, &[1.0, 0.0])
        .unwrap();
    let mut policy = ExtendedPolicy::new(&ext, go_to_goal, 2.0);
    let record = simulate(
        &mut ctl,
        &z0,
        &mut NoDisturbance { orders: 2 },
        SimSettings::new(6.0).policy(&mut policy),
    )
    .unwrap();
    let v = record.state("v").unwrap();
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
            (l.min(x), h.max(x))
        });
    let fallbacks = record.fallbacks();
    println!(
        "fallbacks {fallbacks}, v in [{lo}, {hi}], min b {}",
        record.min_barrier()
    );
    assert!(fallbacks > 0);
    assert!(lo >= 0.5 && hi <= 1.5, "v left its bounds: [{lo}, {hi}]");
}

/// The turn rate's gain in the extended row is proportional to the speed, now a state:
/// started at zero speed, the start check says that `omega` has no gain in the row (the
/// extension does not cure it); at speed it says nothing.
#[test]
fn the_start_check_reports_each_inputs_gain_in_the_extended_row() {
    use drcbf::decide::controller::Warning;
    let (ext, report) = Extension::new(Rover::default())
        .act(Rover::OBSTACLE, &[Rover::V, Rover::OMEGA])
        .build()
        .unwrap();
    let obstacle = Barrier::of(&ext, "obstacle").unwrap();
    let poles = report.poles(0, &[1.0], DEFAULT_ADDED_POLE);
    let mut ctl = Controller::builder(ext.clone())
        .barrier(obstacle, &poles)
        .sample_time(0.01)
        .build()
        .unwrap();
    let lost = |ctl: &Controller<Extended<Rover>>| {
        ctl.warnings()
            .iter()
            .filter(|w| matches!(w, Warning::InputGainLostAtStart { .. }))
            .map(|w| (w.barrier(), w.input(), w.to_string()))
            .collect::<Vec<_>>()
    };
    let z = ext
        .start_state(&[-3.0, 0.1, 0.0], Some(&[0.0, 0.0]), &[0.0, 0.0])
        .unwrap();
    ctl.start(0.0, &z).unwrap();
    let found = lost(&ctl);
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!((found[0].0, found[0].1), ("obstacle", Some("omega")));
    assert!(
        found[0]
            .2
            .contains("input `omega` has no gain in the row at the start"),
        "{}",
        found[0].2
    );
    let z = ext
        .start_state(&[-3.0, 0.1, 0.0], Some(&[1.0, 0.0]), &[0.0, 0.0])
        .unwrap();
    ctl.start(0.0, &z).unwrap();
    assert!(lost(&ctl).is_empty(), "{:?}", lost(&ctl));
}

/// Delaying an input far enough to meet another in one barrier can push a second barrier
/// past the ring's limit: `a` reaches `far` at order 12 (a chain of twelve integrators),
/// `b` at order 1; making both act there needs eleven integrators on `b`, which raise
/// `near` (where `b` acts at order 2) to order 13.
#[test]
fn an_extension_past_the_ring_names_the_barrier_and_the_order() {
    drcbf::system! {
        struct Long {
            states { x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, y, z }
            inputs { a, b }
            dynamics {
                dot(x1) = x2 + b; dot(x2) = x3; dot(x3) = x4; dot(x4) = x5; dot(x5) = x6;
                dot(x6) = x7; dot(x7) = x8; dot(x8) = x9; dot(x9) = x10; dot(x10) = x11;
                dot(x11) = x12; dot(x12) = a;
                dot(y) = z; dot(z) = b;
            }
            barriers { far = 1.0 - x1; near = 1.0 - y; }
        }
    }
    let far = Barrier::<Long>::named("far").unwrap();
    let err = Extension::new(Long)
        .act(
            far,
            &[
                Input::<Long>::named("a").unwrap(),
                Input::<Long>::named("b").unwrap(),
            ],
        )
        .build()
        .unwrap_err();
    assert!(
        matches!(
            err,
            ExtensionError::BeyondRing {
                barrier: "near",
                order: 13,
                max: 12
            }
        ),
        "{err}"
    );
    assert_eq!(
        err.to_string(),
        "barrier `near` would reach order 13 with the extension, beyond the supported maximum 12"
    );
}

/// A name looked up in another run-time system is refused by name, never an index out
/// of range.
#[test]
fn a_name_of_another_system_is_refused() {
    use drcbf::model::DynamicSystem;
    let small = DynamicSystem::parse(
        "struct A { states { x } inputs { u } dynamics { dot(x) = u; } barriers { wall = 1.0 - x; } }",
    )
    .unwrap();
    let large = DynamicSystem::parse(
        "struct A { states { x, y } inputs { u, w } dynamics { dot(x) = u; dot(y) = w; } \
         barriers { wall = 1.0 - x; roof = 1.0 - y; } }",
    )
    .unwrap();
    let roof = Barrier::of(&large, "roof").unwrap();
    let w = Input::of(&large, "w").unwrap();
    let err = Extension::new(small).act(roof, &[w]).build().unwrap_err();
    assert_eq!(
        err.to_string(),
        "model `A` declares no barrier `roof` (declared: wall)"
    );
}

proptest::proptest! {
    /// The chain of `k` integrators advanced in one exact step equals RK4 on the chain
    /// (exact for its polynomial solution) over many small steps, for any `k <= 3`,
    /// initial chain, held rate and step; and forward then back returns to the start.
    #[test]
    fn chains_advance_exactly(
        k in 1usize..=3,
        chain in proptest::collection::vec(-2.0f64..2.0, 3),
        v in -3.0f64..3.0,
        dt in 0.001f64..0.5,
    ) {
        drcbf::system! {
            struct Point { states { p } inputs { u } dynamics { dot(p) = u; } barriers { wall = 1.0 - p; } }
        }
        let ext = Extended::new(Point, &[k], &[]).unwrap();
        let mut z = vec![0.0];
        z.extend_from_slice(&chain[..k]);
        let mut exact = z.clone();
        ext.advance_chains(&mut exact, &[v], dt).unwrap();
        // RK4 on the extended drift with the input v, 50 steps.
        let mut y = z.clone();
        let h = dt / 50.0;
        let mut scratch = [0.0; 4];
        let rate = |y: &[f64], out: &mut [f64], scratch: &mut [f64]| ext.nominal_rate(y, &[v], out, scratch);
        for _ in 0..50 {
            let n = y.len();
            let (mut k1, mut k2, mut k3, mut k4) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            rate(&y, &mut k1, &mut scratch);
            let y2: Vec<f64> = (0..n).map(|i| y[i] + 0.5 * h * k1[i]).collect();
            rate(&y2, &mut k2, &mut scratch);
            let y3: Vec<f64> = (0..n).map(|i| y[i] + 0.5 * h * k2[i]).collect();
            rate(&y3, &mut k3, &mut scratch);
            let y4: Vec<f64> = (0..n).map(|i| y[i] + h * k3[i]).collect();
            rate(&y4, &mut k4, &mut scratch);
            for i in 0..n {
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        for i in 1..=k {
            proptest::prop_assert!((y[i] - exact[i]).abs() <= 1e-12 * (1.0 + exact[i].abs()), "k = {k}, entry {i}: {} vs {}", y[i], exact[i]);
        }
        let mut back = exact.clone();
        ext.advance_chains(&mut back, &[v], -dt).unwrap();
        for i in 1..=k {
            proptest::prop_assert!((back[i] - z[i]).abs() <= 1e-12 * (1.0 + z[i].abs()));
        }
    }
}
