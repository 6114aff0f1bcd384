//! Each input's own relative degree `rho_j` (`BarrierStructure::input_orders`), the build
//! warnings that name the inputs a barrier's row ignores, and the start check of the
//! input gain.
//!
//! `rho_j` is found by the library on the system with the other inputs held as states
//! (`drcbf::model::Frozen`). Here each one is worked by hand in the comments and checked
//! independently by finite differences of simulated trajectories (the route of
//! `tests/common/mod.rs` of the `drcbf` package): along trajectories from the same state whose constant inputs
//! differ in `u_j` only, `b^(k)(0)` is the same for `k < rho_j`, and at `k = rho_j` the
//! difference quotient is the gain of `u_j` in `b^(rho_j)`, which is affine in `u_j`,
//! worked by hand and read off the frozen system's split.

// Shared with the tests of the `drcbf` package (the workspace root).
#[path = "../../tests/common/mod.rs"]
mod common;

use common::{Case, Driven, Expected, GRID, REL_TOL, Wave, barrier_samples, check, fd_derivatives};
use drcbf::decide::controller::{DEFAULT_START_AUTHORITY, Field, Warning};
use drcbf::derive::taylor::MAX_ORDER;
use drcbf::model::{Frozen, Input};
use drcbf::prelude::*;
use drcbf::simulate::NoDisturbance;
use drcbf_lab::robots::uav::Uav;

drcbf::system! {
    /// A unicycle whose speed is an input too, on a floor moving at c along x, with
    /// ground drift and a round obstacle.
    ///
    /// b = |p - p_o|^2 - r^2, dx = px - xo, dy = py - yo:
    ///   b'  = 2 dx (v cos th + c + wx) + 2 dy (v sin th + wy)         v at order 1
    ///   b'' = 2 |p'|^2 + 2 v omega (dy cos th - dx sin th) + 2 dx wx' + 2 dy wy'
    /// so omega first appears at order 2, with gain 2 v (dy cos th - dx sin th): zero when
    /// v is, which is why the other inputs are held at generic values, not at zero.
    #[derive(Copy)]
    pub struct UnicycleVw {
        params { c: f64 = 0.1, xo: f64 = 2.0, yo: f64 = 0.3, r: f64 = 0.5 }
        states { px, py, th }
        inputs { v, omega }
        disturbances { wx -> px, wy -> py }
        dynamics {
            dot(px) = v * th.cos() + c + wx;
            dot(py) = v * th.sin() + wy;
            dot(th) = omega;
        }
        barriers { obstacle = (px - xo).powi(2) + (py - yo).powi(2) - r * r; }
    }
}

drcbf::system! {
    /// A planar quadrotor with the plain barriers `z - z_min` and `y_max - y` and an
    /// attitude limit.
    ///
    /// floor: z'' = T cos th / m - g + wz',  z''' = -T sin th om / m + wz'',
    ///        z'''' = -T cos th om^2 / m - T sin th tau / (I m) + wz''':
    ///        thrust at 2, torque at 4 with gain -T sin th / (I m);
    /// wall:  b = y_max - y, b'' = T sin th / m - wy', b''' = T cos th om / m - wy'',
    ///        b'''' = -T sin th om^2 / m + T cos th tau / (I m) - wy''':
    ///        thrust at 2, torque at 4 with gain T cos th / (I m);
    /// tilt:  b = th_max - th, b'' = -tau / I: torque at 2; the thrust drives the
    ///        velocities, which the attitude does not read: it never reaches it.
    #[derive(Copy)]
    pub struct Quadrotor {
        params { m: f64 = 0.486, inertia: f64 = 0.00383, g: f64 = 9.81, z_min: f64 = 0.0, y_max: f64 = 1.0, th_max: f64 = 0.5 }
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
        barriers { floor = z - z_min; wall = y_max - y; tilt = th_max - th; }
    }
}

drcbf::system! {
    /// A surface vessel with surge force and yaw moment as inputs, in a current, kept off
    /// a shore line `y = y_max`.
    ///
    /// b = y_max - y:
    ///   b'   = -s sin psi - cy
    ///   b''  = -(tau_u - du s) sin psi / m - s r cos psi - cy'        surge at 2
    ///   b''' = ... - s cos psi (tau_r - dr r) / iz + ...               yaw moment at 3,
    /// with gain -s cos psi / iz (the surge speed s is a state).
    #[derive(Copy)]
    pub struct Boat {
        params { m: f64 = 25.0, iz: f64 = 2.5, du: f64 = 4.0, dr: f64 = 1.5, y_max: f64 = 10.0 }
        states { x, y, psi, s, r }
        inputs { tau_u, tau_r }
        disturbances { cx -> x, cy -> y }
        dynamics {
            dot(x) = s * psi.cos() + cx;
            dot(y) = s * psi.sin() + cy;
            dot(psi) = r;
            dot(s) = (tau_u - du * s) / m;
            dot(r) = (tau_r - dr * r) / iz;
        }
        barriers { shore = y_max - y; }
    }
}

drcbf::system! {
    /// Two carts; the barrier reads the first only.
    ///
    /// b = 1 - p1, b'' = -a1: a1 at 2; a2 drives the second cart, which the first does
    /// not read: it never reaches the barrier.
    pub struct TwoCarts {
        states { p1, v1, p2, v2 }
        inputs { a1, a2 }
        dynamics { dot(p1) = v1; dot(v1) = a1; dot(p2) = v2; dot(v2) = a2 - p1; }
        barriers { wall = 1.0 - p1; }
    }
}

drcbf::system! {
    /// An input that reaches the barrier by the dependency graph but cancels at every
    /// order: (x1 x2)' = u1 x1 x2 - u1 x1 x2 = 0 whatever u1 does, so
    /// b = x1 x2 + x3 has b' = u2 - x3 (u2 at 1) and b^(k) = (-1)^(k-1) (u2 - x3) for
    /// k >= 2: u1 never appears.
    pub struct Conserving {
        states { x1, x2, x3 }
        inputs { u1, u2 }
        dynamics { dot(x1) = u1 * x1; dot(x2) = -u1 * x2; dot(x3) = u2 - x3; }
        barriers { level = x1 * x2 + x3; }
    }
}

drcbf::system! {
    /// u1 at order 2, u2 at order 3, found by the expansion: by the graph u2 could
    /// appear at order 2 (it drives x3, which x1' reads), but its terms cancel there.
    ///
    /// b = x1:  b' = x2 + x3 x4,  (x3 x4)' = u2 x3 x4 - u2 x3 x4 = 0,
    ///          b'' = u1 + x3 (u1 at 2),  b''' = u2 x3 (u2 at 3, gain x3).
    pub struct Staggered {
        states { x1, x2, x3, x4 }
        inputs { u1, u2 }
        dynamics { dot(x1) = x2 + x3 * x4; dot(x2) = u1 + x3; dot(x3) = u2 * x3; dot(x4) = -u2 * x4; }
        barriers { reach = x1; }
    }
}

drcbf::system! {
    /// A gantry crane: the trolley's acceleration is the input, the load swings on a
    /// rope of length l, and the load must stay before x_max.
    ///
    /// b = x_max - xc - l sin(phi), phi'' = -(g sin phi + a cos phi) / l:
    ///   b'  = -vc - l cos(phi) om
    ///   b'' = -a sin(phi)^2 + l sin(phi) om^2 + g sin(phi) cos(phi)
    /// r = 2, with a gain -sin(phi)^2 that vanishes with the load hanging straight down.
    #[derive(Copy)]
    pub struct Crane {
        params { l: f64 = 2.0, g: f64 = 9.81, x_max: f64 = 3.0 }
        states { xc, vc, phi, om }
        inputs { a }
        dynamics {
            dot(xc) = vc;
            dot(vc) = a;
            dot(phi) = om;
            dot(om) = -(g * phi.sin() + a * phi.cos()) / l;
        }
        barriers { load = x_max - xc - l * phi.sin(); }
    }
}

/// The true disturbance derivatives `d_c^(j)(0)`, `j < orders`, with `eps = 0`.
fn truth(waves: &[Wave], orders: usize) -> Estimates {
    let mut est = Estimates::new(waves.len(), orders.max(1));
    for (c, wave) in waves.iter().enumerate() {
        for j in 0..orders.max(1) {
            est.set(c, j, wave.derivative_at_zero(j), 0.0).unwrap();
        }
    }
    est
}

/// `rho_j = rho` for barrier `k` of `sys` at `(x0, u)`, by finite differences of
/// trajectories whose inputs differ by `step` in `u_j`: `b^(i)(0)` does not move for
/// `i < rho`; at `i = rho` the difference quotient is `gain` (worked by hand).
fn check_order_by_differences<Sys: System>(
    sys: &Sys,
    input: Input<Sys>,
    (x0, u, waves): (&[f64], &[f64], &[Wave]),
    k: usize,
    rho: usize,
    (step, gain): (f64, f64),
) {
    let j = input.index();
    let name = sys.model().barriers[k].name;
    let base = barrier_samples(
        &Driven {
            sys,
            u,
            waves: Some(waves),
        },
        x0,
        &GRID,
    );
    let mut stepped_u = u.to_vec();
    stepped_u[j] += step;
    let stepped = barrier_samples(
        &Driven {
            sys,
            u: &stepped_u,
            waves: Some(waves),
        },
        x0,
        &GRID,
    );
    let fd_base = fd_derivatives(&base[k], &GRID, rho);
    let fd_step = fd_derivatives(&stepped[k], &GRID, rho);
    for i in 1..=rho {
        let scale = fd_base.value[i]
            .abs()
            .max(fd_step.value[i].abs())
            .max((gain * step).abs());
        let moved = fd_step.value[i] - fd_base.value[i];
        let want = if i == rho { gain * step } else { 0.0 };
        assert!(
            (moved - want).abs() <= REL_TOL * scale,
            "{name}, input `{input}`, order {i}: b^(i) moved by {moved:e}, expected {want:e} \
             (scale {scale:e})"
        );
    }
    assert!(gain.abs() > 1e-3, "{name}: the gain {gain} must show");
}

/// The system with every input but `input` held has relative degree `rho` for barrier
/// `k`, and its `beta_u` at `(x0, u)` is `gain` (worked by hand).
fn check_frozen<Sys: System>(
    sys: &Sys,
    input: Input<Sys>,
    (x0, u, waves): (&[f64], &[f64], &[Wave]),
    k: usize,
    rho: usize,
    gain: f64,
) {
    let name = sys.model().barriers[k].name;
    let frozen = Frozen::new(sys, input).unwrap();
    let mut derivation = Derivation::new(&frozen).unwrap();
    assert_eq!(
        derivation.structure(k).relative_degree,
        rho,
        "{name}: frozen r"
    );
    let z0 = frozen.state_of(x0, u);
    let est = truth(waves, derivation.max_relative_degree());
    let split = derivation.evaluate(&frozen, k, &z0, &est).unwrap();
    assert!(
        (split.beta_u[0] - gain).abs() <= 1e-12 * gain.abs(),
        "{name}: frozen beta_u {} vs the closed form {gain}",
        split.beta_u[0]
    );
}

/// Trajectories in which `u_j` differs do not tell `b^(1..=max)` apart.
fn check_never_by_differences<Sys: System>(
    sys: &Sys,
    input: Input<Sys>,
    (x0, u): (&[f64], &[f64]),
    k: usize,
    max: usize,
) {
    let waves: Vec<Wave> = vec![Wave::new(0.0, 0.0, 1.0, 0.0); sys.model().disturbances.len()];
    let base = barrier_samples(
        &Driven {
            sys,
            u,
            waves: Some(&waves),
        },
        x0,
        &GRID,
    );
    let mut stepped_u = u.to_vec();
    stepped_u[input.index()] += 0.7;
    let stepped = barrier_samples(
        &Driven {
            sys,
            u: &stepped_u,
            waves: Some(&waves),
        },
        x0,
        &GRID,
    );
    let (a, b) = (
        fd_derivatives(&base[k], &GRID, max),
        fd_derivatives(&stepped[k], &GRID, max),
    );
    for i in 1..=max {
        let scale = a.value[i].abs().max(b.value[i].abs()).max(1e-12);
        assert!(
            (a.value[i] - b.value[i]).abs() <= REL_TOL * scale,
            "input `{input}`, order {i}: {} vs {}",
            a.value[i],
            b.value[i]
        );
    }
}

fn orders<Sys: System>(sys: &Sys) -> Vec<Vec<Option<usize>>> {
    Derivation::new(sys)
        .unwrap()
        .structures()
        .iter()
        .map(|st| st.input_orders.clone())
        .collect()
}

fn warning_texts<Sys: System>(ctl: &Controller<Sys>) -> Vec<String> {
    ctl.warnings().iter().map(ToString::to_string).collect()
}

#[test]
fn the_unicycle_turn_rate_acts_one_order_above_the_speed() {
    let sys = UnicycleVw::default();
    let d = Derivation::new(&sys).unwrap();
    let st = d.structure(0);
    assert_eq!((st.relative_degree, st.inputs.clone()), (1, vec![0]));
    assert_eq!(st.input_orders, vec![Some(1), Some(2)]);
    assert_eq!(st.ignored_inputs().collect::<Vec<_>>(), vec![(1, Some(2))]);
    assert_eq!(
        st.to_string(),
        "barrier `obstacle`: r = 1, r_D = 1; inputs at order r: v; ignored: omega (order 2); \
         needs wx, wy; deg beta_i in y: beta_1:1"
    );

    // The split at r = 1 against finite differences: b' moves with v by beta_u[0] and
    // not at all with omega (beta_u[1] = 0).
    let waves = [
        Wave::new(0.1, 0.05, 1.3, 0.4),
        Wave::new(-0.08, 0.06, 0.9, 1.1),
    ];
    let (x0, u) = ([0.4, -0.5, 0.6], [0.8, 1.1]);
    check(&Case {
        sys,
        x0: &x0,
        u: &u,
        waves: &waves,
        expected: &[Expected {
            name: "obstacle",
            relative_degree: 1,
            disturbance_relative_degree: Some(1),
            disturbance_orders: &[1, 1],
            inputs: &[0],
            beta_degrees: &[1],
        }],
    });
    // omega at order 2, gain 2 v (dy cos th - dx sin th).
    let (dx, dy) = (x0[0] - sys.xo, x0[1] - sys.yo);
    let gain = 2.0 * u[0] * (dy * x0[2].cos() - dx * x0[2].sin());
    check_order_by_differences(
        &sys,
        UnicycleVw::OMEGA,
        (&x0, &u, &waves),
        0,
        2,
        (0.3, gain),
    );
    check_frozen(&sys, UnicycleVw::OMEGA, (&x0, &u, &waves), 0, 2, gain);

    // Held at v = 0 instead of a generic value, omega would never show.
    let frozen = Frozen::new(&sys, UnicycleVw::OMEGA).unwrap();
    let mut dz = Derivation::new(&frozen).unwrap();
    let split = dz
        .evaluate(
            &frozen,
            0,
            &frozen.state_of(&x0, &[0.0, 1.1]),
            &truth(&waves, 2),
        )
        .unwrap();
    assert_eq!(split.beta_u[0], 0.0);

    let ctl = Controller::builder(sys)
        .barrier(UnicycleVw::OBSTACLE, &[1.0])
        .build()
        .unwrap();
    assert_eq!(
        ctl.warnings(),
        [Warning::InputAboveRow {
            barrier: "obstacle",
            input: "omega",
            order: 2,
            relative_degree: 1,
        }]
    );
    assert_eq!(
        warning_texts(&ctl),
        [
            "barrier `obstacle` ignores input `omega`: it appears at order 2, the row is of order \
          1 (dynamic extension makes it act)"
        ]
    );
}

#[test]
fn the_plain_quadrotor_barriers_see_the_torque_at_order_four() {
    let sys = Quadrotor::default();
    assert_eq!(
        orders(&sys),
        [
            vec![Some(2), Some(4)],
            vec![Some(2), Some(4)],
            vec![None, Some(2)]
        ]
    );
    let waves = [
        Wave::new(0.2, 0.1, 1.1, 0.3),
        Wave::new(-0.1, 0.15, 0.8, 0.9),
    ];
    let x0 = [0.2, 0.8, 0.3, 0.4, -0.2, 0.5];
    let u = [5.0, 0.002];
    let (t, th) = (u[0], x0[2]);
    let im = sys.inertia * sys.m;
    let torque_step = 2e-3;
    for (k, gain) in [(0, -t * th.sin() / im), (1, t * th.cos() / im)] {
        check_order_by_differences(
            &sys,
            Quadrotor::TORQUE,
            (&x0, &u, &waves),
            k,
            4,
            (torque_step, gain),
        );
        check_frozen(&sys, Quadrotor::TORQUE, (&x0, &u, &waves), k, 4, gain);
    }
    // The thrust: at order 2 with gains cos th / m (floor) and sin th / m (wall).
    check_order_by_differences(
        &sys,
        Quadrotor::THRUST,
        (&x0, &u, &waves),
        1,
        2,
        (0.5, th.sin() / sys.m),
    );
    check_never_by_differences(&sys, Quadrotor::THRUST, (&x0, &u), 2, 4);

    let ctl = Controller::builder(sys).build().unwrap();
    assert_eq!(
        warning_texts(&ctl),
        [
            "barrier `floor` ignores input `torque`: it appears at order 4, the row is of \
             order 2 (dynamic extension makes it act)"
                .to_string(),
            "barrier `wall` ignores input `torque`: it appears at order 4, the row is of order \
             2 (dynamic extension makes it act)"
                .to_string(),
            format!(
                "barrier `tilt` ignores input `thrust`: it does not reach the barrier up to \
                 order {MAX_ORDER}"
            ),
        ]
    );
}

#[test]
fn the_boat_yaw_moment_acts_one_order_above_the_surge_force() {
    let sys = Boat::default();
    assert_eq!(orders(&sys), [vec![Some(2), Some(3)]]);
    let waves = [
        Wave::new(0.2, 0.1, 0.7, 0.2),
        Wave::new(-0.15, 0.1, 0.5, 1.0),
    ];
    let x0 = [1.0, 4.0, 0.7, 1.5, 0.2];
    let u = [12.0, -0.8];
    check(&Case {
        sys,
        x0: &x0,
        u: &u,
        waves: &waves,
        expected: &[Expected {
            name: "shore",
            relative_degree: 2,
            disturbance_relative_degree: Some(1),
            disturbance_orders: &[0, 2],
            inputs: &[0],
            beta_degrees: &[1, 1],
        }],
    });
    let gain = -x0[3] * x0[2].cos() / sys.iz;
    check_order_by_differences(&sys, Boat::TAU_R, (&x0, &u, &waves), 0, 3, (0.4, gain));
    check_frozen(&sys, Boat::TAU_R, (&x0, &u, &waves), 0, 3, gain);
}

#[test]
fn the_uav_path_input_reaches_no_box_barrier() {
    // The heading rate at order 2 (b'' = -/+ va sin psi u_psi, cos psi for y); u_theta
    // drives the path parameter, which no barrier reads.
    let sys = Uav::default();
    assert_eq!(orders(&sys), vec![vec![Some(2), None]; 4]);
    let ctl = Controller::builder(sys).build().unwrap();
    let texts = warning_texts(&ctl);
    assert_eq!(texts.len(), 4);
    for (text, barrier) in texts.iter().zip(["x_low", "x_high", "y_low", "y_high"]) {
        assert_eq!(
            *text,
            format!(
                "barrier `{barrier}` ignores input `u_theta`: it does not reach the barrier up \
                 to order {MAX_ORDER}"
            )
        );
    }
    assert!(
        ctl.warnings()
            .iter()
            .all(|w| w.input() == Some("u_theta") && !w.at_start())
    );
}

#[test]
fn an_input_that_never_reaches_the_barrier_has_no_order() {
    // By the dependency graph.
    assert_eq!(orders(&TwoCarts), [vec![Some(2), None]]);
    check_never_by_differences(
        &TwoCarts,
        TwoCarts::A2,
        (&[0.1, 0.2, 0.3, 0.4], &[0.5, -0.6]),
        0,
        4,
    );
    // By cancellation at every order up to MAX_ORDER.
    assert_eq!(orders(&Conserving), [vec![None, Some(1)]]);
    check_never_by_differences(
        &Conserving,
        Conserving::U1,
        (&[0.7, -0.4, 0.3], &[0.9, 0.2]),
        0,
        4,
    );
    let ctl = Controller::builder(Conserving)
        .barrier(Conserving::LEVEL, &[1.0])
        .build()
        .unwrap();
    assert_eq!(
        ctl.warnings(),
        [Warning::InputUnreached {
            barrier: "level",
            input: "u1",
            max: MAX_ORDER,
        }]
    );
}

#[test]
fn an_input_whose_terms_cancel_at_its_structural_order_is_found_one_higher() {
    let d = Derivation::new(&Staggered).unwrap();
    let st = d.structure(0);
    assert_eq!((st.structural_relative_degree, st.relative_degree), (2, 2));
    assert_eq!(st.inputs, vec![0]);
    assert_eq!(st.input_orders, vec![Some(2), Some(3)]);
    let x0 = [0.3, -0.2, 0.8, 0.6];
    let u = [0.4, -0.9];
    check_order_by_differences(&Staggered, Staggered::U1, (&x0, &u, &[]), 0, 2, (0.5, 1.0));
    check_order_by_differences(
        &Staggered,
        Staggered::U2,
        (&x0, &u, &[]),
        0,
        3,
        (0.5, x0[2]),
    );
    check_frozen(&Staggered, Staggered::U2, (&x0, &u, &[]), 0, 3, x0[2]);
    let ctl = Controller::builder(Staggered).build().unwrap();
    assert_eq!(
        warning_texts(&ctl),
        [
            "barrier `reach` ignores input `u2`: it appears at order 3, the row is of order 2 \
          (dynamic extension makes it act)"
        ]
    );
    // Reported by the controller's Display and Debug and in every step's report.
    let text = ctl.to_string();
    println!("{text}");
    assert!(text.starts_with("controller of `Staggered`: "), "{text}");
    assert!(
        text.contains(
            "\n  barrier `reach`: r = 2, r_D = none; inputs at order r: u1; ignored: u2 (order 3);"
        ),
        "{text}"
    );
    assert!(
        text.contains("\n  warning: barrier `reach` ignores input `u2`"),
        "{text}"
    );
    let debug = format!("{ctl:?}");
    assert!(
        debug.contains("input_orders: [(\"reach\", [Some(2), Some(3)])]"),
        "{debug}"
    );
    let mut ctl = ctl;
    ctl.start(0.0, &x0).unwrap();
    let step = ctl.step(0.0, &x0).unwrap();
    assert_eq!(step.barriers[0].input_orders, vec![Some(2), Some(3)]);
}

fn crane(threshold: Option<f64>) -> Result<Controller<Crane>, BuildError> {
    let mut builder = Controller::builder(Crane::default())
        .barrier(Crane::LOAD, &[2.0, 2.0])
        .input_bounds(Crane::A, -2.0, 2.0)
        .sample_time(0.01);
    if let Some(t) = threshold {
        builder = builder.start_authority(t);
    }
    builder.build()
}

#[test]
fn a_gain_that_vanishes_at_the_start_is_a_warning_of_the_start() {
    let mut ctl = crane(None).unwrap();
    assert!(ctl.warnings().is_empty(), "{:?}", ctl.warnings());
    // At rest with the load hanging straight down: b'' = -a sin(phi)^2 + ... holds no a.
    let rest = [0.0, 0.0, 0.0, 0.0];
    ctl.start(0.0, &rest).unwrap();
    assert_eq!(
        ctl.warnings(),
        [Warning::WeakGainAtStart {
            barrier: "load",
            t: 0.0,
            authority: 0.0,
            threshold: DEFAULT_START_AUTHORITY,
            relative_degree: 2,
        }]
    );
    assert!(ctl.warnings()[0].at_start());
    assert_eq!(
        warning_texts(&ctl),
        [
            "barrier `load`: the input gain of its row (order 2) vanishes at the start (t = 0): \
          authority 0e0 < 1e-3; the row barely constrains the input there"
        ]
    );
    assert!(
        ctl.to_string()
            .contains("\n  warning: barrier `load`: the input gain")
    );

    // Swung out by 0.3 rad the gain is sin(0.3)^2 = 0.087: no warning, and a new start
    // forgets the last one's.
    let swung = [0.0, 0.0, 0.3, 0.0];
    ctl.start(0.0, &swung).unwrap();
    assert!(ctl.warnings().is_empty(), "{:?}", ctl.warnings());
    let authority = ctl.step(0.0, &swung).unwrap().barriers[0].input_authority;
    assert!(authority > DEFAULT_START_AUTHORITY, "{authority}");

    // Slightly off the vertical the measure falls like phi^2, relative to the row: below
    // the threshold at 0.01 rad.
    ctl.start(0.0, &[0.0, 0.0, 0.01, 0.0]).unwrap();
    match ctl.warnings() {
        [Warning::WeakGainAtStart { authority, .. }] => {
            assert!(*authority > 0.0 && *authority < 1e-3, "{authority}")
        }
        other => panic!("{other:?}"),
    }

    // The threshold is a setting: 0 turns the check off, outside [0, 1] is refused.
    let mut quiet = crane(Some(0.0)).unwrap();
    quiet.start(0.0, &rest).unwrap();
    assert!(quiet.warnings().is_empty());
    let mut strict = crane(Some(0.5)).unwrap();
    strict.start(0.0, &swung).unwrap();
    assert_eq!(strict.warnings().len(), 1);
    for bad in [-1e-3, 1.5, f64::NAN, f64::INFINITY] {
        let err = crane(Some(bad)).unwrap_err();
        assert!(
            matches!(err, BuildError::NotAFraction { field: Field::StartAuthority, value } if value.to_bits() == bad.to_bits()),
            "{err}"
        );
        assert_eq!(
            err.to_string(),
            format!("controller setting `start_authority` = {bad} must be in [0, 1]")
        );
    }
}

/// What the warning announces: the load barrier's gain `-sin(phi)^2` stays small as the
/// load swings (below 0.1 of the row's scale at every swing under 0.3 rad), so pushed
/// towards the limit from rest the crane meets states at which no acceleration within
/// `|a| <= 2` satisfies the row, and the fallback runs (measured: 248 of 601 samples).
#[test]
fn the_crane_started_with_a_vanishing_gain_falls_back() {
    let mut ctl = crane(None).unwrap();
    let mut push = |_t: f64, _x: &[f64], u: &mut [f64]| u[0] = 1.5;
    let record = simulate(
        &mut ctl,
        &[0.0, 0.0, 0.0, 0.0],
        &mut NoDisturbance { orders: 1 },
        SimSettings::new(6.0).policy(&mut push),
    )
    .unwrap();
    assert_eq!(ctl.warnings().len(), 1);
    let fallbacks = record.fallbacks();
    println!("{fallbacks} fallbacks in {} samples", record.samples.len());
    assert!(
        fallbacks * 10 > record.samples.len(),
        "{fallbacks} fallbacks in {}",
        record.samples.len()
    );
}
