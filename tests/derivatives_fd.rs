//! The derivative split (7) of declared systems of relative degree 1 to 4 against finite
//! differences of simulated trajectories (the method: `tests/common/mod.rs`), after the
//! numerical route itself is checked on closed forms.

mod common;

use common::{
    CONTROL, Case, Expected, Field, GRID, MAIN, Wave, central_derivatives, check, fornberg,
    integrate,
};

// ---------------------------------------------------------------------------------------
// Checks of the numerical route itself.
// ---------------------------------------------------------------------------------------

/// The stencils reproduce the derivatives of sin(2t + 0.3) + exp(0.7 t) at 0 up to
/// rounding: a few ulps of |f| <= 2.2 per sample (sin, exp, their sum, the weighted sum;
/// 4 ulps allowed) amplified by sum |w| / h^m; the truncation error is far smaller at
/// these spacings.
#[test]
fn stencils_recover_known_derivatives() {
    let f = |t: f64| (2.0 * t + 0.3).sin() + (0.7 * t).exp();
    let exact = |m: usize| {
        2.0_f64.powi(m as i32) * (0.3 + m as f64 * core::f64::consts::FRAC_PI_2).sin()
            + 0.7_f64.powi(m as i32)
    };
    let samples: Vec<f64> = (-(GRID.half as isize)..=GRID.half as isize)
        .map(|k| f(k as f64 * GRID.h0))
        .collect();
    let magnitude = samples.iter().fold(0.0_f64, |acc, v| acc.max(v.abs()));
    for stencil in [MAIN, CONTROL] {
        let p = stencil.points as isize;
        let nodes: Vec<f64> = (-p..=p).map(|k| k as f64).collect();
        let weights = fornberg(0.0, &nodes, 4);
        let h = GRID.h0 * stencil.spacing as f64;
        let d = central_derivatives(&samples, &GRID, &stencil, 4);
        for (m, dm) in d.iter().enumerate() {
            let amplification: f64 = weights[m].iter().map(|w| w.abs()).sum::<f64>();
            let rounding = 4.0 * amplification * f64::EPSILON * magnitude / h.powi(m as i32);
            let err = (dm - exact(m)).abs();
            assert!(
                err <= rounding + 1e-13 * exact(m).abs(),
                "stencil {stencil:?}, order {m}: {dm} vs {} (error {err:e}, rounding bound {rounding:e})",
                exact(m)
            );
        }
    }
}

/// RK4 on the grid's step, forward and backward, against two closed forms: x' = -x^2
/// (x(t) = x0 / (1 + x0 t)) and the oscillator x' = [[0, 1], [-4, 0]] x (cos 2t, -2 sin 2t).
#[test]
fn integrator_matches_closed_forms() {
    struct Riccati;
    impl Field for Riccati {
        fn dim(&self) -> usize {
            1
        }
        fn rate(&self, _: f64, x: &[f64], out: &mut [f64]) {
            out[0] = -x[0] * x[0];
        }
    }
    struct Oscillator;
    impl Field for Oscillator {
        fn dim(&self) -> usize {
            2
        }
        fn rate(&self, _: f64, x: &[f64], out: &mut [f64]) {
            out[0] = x[1];
            out[1] = -4.0 * x[0];
        }
    }
    let dt = GRID.h0 / GRID.substeps as f64;
    let steps = GRID.half * GRID.substeps;
    for direction in [1.0, -1.0] {
        let mut worst = 0.0_f64;
        integrate(&Riccati, 0.0, &[1.3], direction * dt, steps, |step, x| {
            let t = direction * dt * step as f64;
            worst = worst.max((x[0] - 1.3 / (1.0 + 1.3 * t)).abs());
        });
        assert!(worst < 1e-13, "Riccati, direction {direction}: {worst:e}");
        let mut worst = 0.0_f64;
        integrate(
            &Oscillator,
            0.0,
            &[1.0, 0.0],
            direction * dt,
            steps,
            |step, x| {
                let t = direction * dt * step as f64;
                worst = worst
                    .max((x[0] - (2.0 * t).cos()).abs())
                    .max((x[1] + 2.0 * (2.0 * t).sin()).abs());
            },
        );
        assert!(
            worst < 1e-13,
            "oscillator, direction {direction}: {worst:e}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// The systems.
// ---------------------------------------------------------------------------------------

drcbf::system! {
    /// Relative degree one: the input drives x1 with a state-dependent gain; x3 is a
    /// separate, undisturbed input channel.
    struct FirstOrder {
        params { k3: f64 = 0.8 }
        states { x1, x2, x3 }
        inputs { u }
        disturbances { w -> x1 }
        dynamics {
            dot(x1) = -k3 * x1.powi(3) + x2.sin() + u * (1.0 + 0.5 * x1 * x1) + w;
            dot(x2) = -x2 + x1.tanh();
            dot(x3) = -x3.powi(3) + 0.5 * x3.atan() + u * (2.0 + x3.cos());
        }
        barriers {
            level = 1.0 - x1.powi(2) - 0.5 * x2.powi(2);
            slow = 2.0 - x2.exp();
            aux = 1.0 - x3.powi(2);
        }
    }
}

drcbf::system! {
    /// Damped pendulum with an angle-dependent torque gain and disturbances on both
    /// channels.
    struct Pendulum {
        params {
            g: f64 = 9.81,
            l: f64 = 0.5,
            m: f64 = 2.0,
            c: f64 = 0.4,
            th_max: f64 = 1.2,
            e_max: f64 = 30.0,
        }
        states { th, w }
        inputs { u }
        disturbances { dth -> th, dw -> w }
        dynamics {
            dot(th) = w + dth;
            dot(w) = -(g / l) * th.sin() - c * w + u * th.cos() / (m * l * l) + dw;
        }
        barriers {
            upper = th_max - th;
            energy = e_max - 0.5 * w * w - g / l * (1.0 - th.cos());
        }
    }
}

drcbf::system! {
    /// A nonlinear chain of relative degree three with disturbances at both ends.
    struct Chain {
        states { x1, x2, x3 }
        inputs { u }
        disturbances { d1 -> x1, d3 -> x3 }
        dynamics {
            dot(x1) = 2.0 * x2.tanh() + 0.3 * x1.cos() + d1;
            dot(x2) = x3 * (1.0 + 0.2 * x1 * x1) - 0.1 * x2.powi(3);
            dot(x3) = -0.1 * x1.exp() + x2.atan2(1.0 + x3 * x3) + u * (2.0 + x1.cos()) + d3;
        }
        barriers { chain = 1.0 - 0.5 * x1.powi(2) - (0.3 * x1).exp(); }
    }
}

drcbf::system! {
    /// Single-link flexible-joint arm with a hardening spring and viscous-like friction:
    /// the link angle has relative degree four, the motor angle two.
    struct FlexibleJoint {
        params {
            mgl: f64 = 2.0,
            inertia: f64 = 0.5,
            ks: f64 = 4.0,
            k3: f64 = 1.0,
            jm: f64 = 0.8,
            fv: f64 = 0.3,
            q_max: f64 = 1.5,
        }
        states { q1, w1, q2, w2 }
        inputs { tau }
        disturbances { d -> w1 }
        dynamics {
            dot(q1) = w1;
            dot(w1) = (-mgl * q1.sin() - ks * (q1 - q2) - k3 * (q1 - q2).powi(3)
                - fv * w1.tanh()) / inertia + d;
            dot(q2) = w2;
            dot(w2) = (ks * (q1 - q2) + k3 * (q1 - q2).powi(3)
                + tau * (1.0 + 0.2 * q2.cos())) / jm;
        }
        barriers {
            link = q_max * q_max - q1.powi(2);
            motor = 2.0 - q2.powi(2);
        }
    }
}

drcbf::system! {
    /// Unicycle with turn-rate and acceleration inputs, quadratic drag and a drift
    /// disturbance in both position channels.
    struct Unicycle {
        params {
            cd: f64 = 0.1,
            ox: f64 = 2.0,
            oy: f64 = 1.0,
            rad: f64 = 0.5,
            ox2: f64 = -1.0,
            oy2: f64 = 2.5,
            rad2: f64 = 0.8,
            v_max: f64 = 3.0,
        }
        states { px, py, th, v }
        inputs { omega, a }
        disturbances { dx -> px, dy -> py }
        dynamics {
            dot(px) = v * th.cos() + dx;
            dot(py) = v * th.sin() + dy;
            dot(th) = omega;
            dot(v) = a - cd * v * v;
        }
        barriers {
            obstacle = (px - ox).powi(2) + (py - oy).powi(2) - rad * rad;
            clear = (px - ox2).hypot(py - oy2) - rad2;
            speed = v_max - v;
        }
    }
}

/// Relative degree 1 (level, aux) and 2 (slow); aux is out of reach of the disturbance.
#[test]
fn first_order_system() {
    check(&Case {
        sys: FirstOrder::default(),
        x0: &[0.4, -0.3, 0.5],
        u: &[0.6],
        waves: &[Wave::new(0.2, 0.3, 2.0, 0.4)],
        expected: &[
            // level' = -2 x1 (f1 + g1 u + w) - x2 x2': w at order 1, linearly.
            Expected {
                name: "level",
                relative_degree: 1,
                disturbance_relative_degree: Some(1),
                disturbance_orders: &[1],
                inputs: &[0],
                beta_degrees: &[1],
            },
            // slow reads x2 only; x2' = -x2 + tanh x1 brings x1 (and w, linearly) in
            // at order 2.
            Expected {
                name: "slow",
                relative_degree: 2,
                disturbance_relative_degree: Some(2),
                disturbance_orders: &[1],
                inputs: &[0],
                beta_degrees: &[0, 1],
            },
            // x3 evolves on its own: no disturbance reaches aux.
            Expected {
                name: "aux",
                relative_degree: 1,
                disturbance_relative_degree: None,
                disturbance_orders: &[0],
                inputs: &[0],
                beta_degrees: &[0],
            },
        ],
    });
}

/// Relative degree 2 with a state-dependent input gain u cos(th) / (m l^2).
#[test]
fn pendulum() {
    check(&Case {
        sys: Pendulum::default(),
        x0: &[0.5, -0.8],
        u: &[1.5],
        waves: &[
            Wave::new(0.1, 0.2, 1.5, 0.7),
            Wave::new(-0.3, 0.5, 2.5, -0.2),
        ],
        expected: &[
            // upper' = -(w + dth), upper'' = -(f_w + g_w u + dw + dth').
            Expected {
                name: "upper",
                relative_degree: 2,
                disturbance_relative_degree: Some(1),
                disturbance_orders: &[2, 1],
                inputs: &[0],
                beta_degrees: &[1, 1],
            },
            // energy' = -w (f_w + g_w u + dw) - (g/l) sin(th) (w + dth).
            Expected {
                name: "energy",
                relative_degree: 1,
                disturbance_relative_degree: Some(1),
                disturbance_orders: &[1, 1],
                inputs: &[0],
                beta_degrees: &[1],
            },
        ],
    });
}

/// Relative degree 3: b(x1) with b''' != 0 makes beta_i of degree i in y.
#[test]
fn chain_of_three() {
    check(&Case {
        sys: Chain,
        x0: &[0.3, -0.4, 0.6],
        u: &[0.8],
        waves: &[
            Wave::new(0.15, 0.25, 1.7, 0.3),
            Wave::new(-0.2, 0.4, 2.2, 1.1),
        ],
        expected: &[
            // dist(x1, x2, x3) = 0, 1, 2: d1 needed to order 2, d3 to order 0;
            // b^(i) contains b^(i)(x1) (x1')^i with x1' = f1 + d1.
            Expected {
                name: "chain",
                relative_degree: 3,
                disturbance_relative_degree: Some(1),
                disturbance_orders: &[3, 1],
                inputs: &[0],
                beta_degrees: &[1, 2, 3],
            },
        ],
    });
}

/// Relative degree 4 (link angle) and 2 (motor angle, disturbance only at order 4).
#[test]
fn flexible_joint() {
    check(&Case {
        sys: FlexibleJoint::default(),
        x0: &[0.4, 0.3, 0.2, -0.5],
        u: &[1.2],
        waves: &[Wave::new(0.2, 0.6, 2.0, 0.5)],
        expected: &[
            // link' = -2 q1 w1; link'' = -2 w1^2 - 2 q1 (F + d);
            // link''' = -6 w1 w1' - 2 q1 w1'' (linear in d, d');
            // link'''' contains -6 (w1')^2: degree 2; d needed to order 2.
            Expected {
                name: "link",
                relative_degree: 4,
                disturbance_relative_degree: Some(2),
                disturbance_orders: &[3],
                inputs: &[0],
                beta_degrees: &[0, 1, 1, 2],
            },
            // dist(q2, w2, q1, w1) = 0, 1, 2, 3: d first appears at order 4 > r.
            Expected {
                name: "motor",
                relative_degree: 2,
                disturbance_relative_degree: Some(4),
                disturbance_orders: &[0],
                inputs: &[0],
                beta_degrees: &[0, 0],
            },
        ],
    });
}

/// Two inputs: both act on the obstacle barriers at order 2, only `a` on the speed.
#[test]
fn unicycle() {
    check(&Case {
        sys: Unicycle::default(),
        x0: &[0.3, -0.2, 0.6, 1.5],
        u: &[0.4, -0.5],
        waves: &[
            Wave::new(0.3, 0.2, 1.3, 0.1),
            Wave::new(-0.2, 0.3, 1.8, 0.9),
        ],
        expected: &[
            // obstacle' = 2 dx_ (v cos th + dx) + 2 dy_ (v sin th + dy); obstacle''
            // contains 2 dx^2 + 2 dy^2 (by (7)).
            Expected {
                name: "obstacle",
                relative_degree: 2,
                disturbance_relative_degree: Some(1),
                disturbance_orders: &[2, 2],
                inputs: &[0, 1],
                beta_degrees: &[1, 2],
            },
            // The Euclidean distance: (rho' = (dx_ px' + dy_ py') / rho), degree 2 at
            // order 2 through |p'|^2 / rho - (rho')^2 / rho.
            Expected {
                name: "clear",
                relative_degree: 2,
                disturbance_relative_degree: Some(1),
                disturbance_orders: &[2, 2],
                inputs: &[0, 1],
                beta_degrees: &[1, 2],
            },
            Expected {
                name: "speed",
                relative_degree: 1,
                disturbance_relative_degree: None,
                disturbance_orders: &[0, 0],
                inputs: &[1],
                beta_degrees: &[0],
            },
        ],
    });
}

drcbf::system! {
    /// A unicycle whose speed and turn rate are both inputs, with a wind drift: the
    /// obstacle sees `v` at order 1 and `omega` only at order 2.
    struct Rover {
        params { ox: f64 = 2.0, oy: f64 = 1.0, rad: f64 = 0.5 }
        states { px, py, th }
        inputs { v, omega }
        disturbances { dx -> px, dy -> py }
        dynamics {
            dot(px) = v * th.cos() + dx;
            dot(py) = v * th.sin() + dy;
            dot(th) = omega;
        }
        barriers { obstacle = (px - ox).powi(2) + (py - oy).powi(2) - rad * rad; }
    }
}

/// The dynamic extension `drcbf::model::Extended` with one integrator on the speed:
/// `z = (px, py, th, v)`, inputs `(v', omega)`. The extended split against finite
/// differences of simulated extended trajectories: both inputs at order 2, and the bound
/// barriers `v_max - v`, `v - v_min` of relative degree 1 in `v'`.
#[test]
fn extended_unicycle() {
    let ext = drcbf::model::Extended::new(Rover::default(), &[1, 0], &[(0, 0.0, 2.5)]).unwrap();
    check(&Case {
        sys: ext,
        x0: &[0.3, -0.2, 0.6, 1.5],
        u: &[0.4, -0.5],
        waves: &[
            Wave::new(0.3, 0.2, 1.3, 0.1),
            Wave::new(-0.2, 0.3, 1.8, 0.9),
        ],
        expected: &[
            // obstacle' = 2 dx_ (v cos th + dx) + 2 dy_ (v sin th + dy); obstacle'' holds
            // v' (2 dx_ cos th + 2 dy_ sin th) and omega 2 v (dy_ cos th - dx_ sin th),
            // and 2 dx^2 + 2 dy^2 (by (7)).
            Expected {
                name: "obstacle",
                relative_degree: 2,
                disturbance_relative_degree: Some(1),
                disturbance_orders: &[2, 2],
                inputs: &[0, 1],
                beta_degrees: &[1, 2],
            },
            Expected {
                name: "v_max",
                relative_degree: 1,
                disturbance_relative_degree: None,
                disturbance_orders: &[0, 0],
                inputs: &[0],
                beta_degrees: &[0],
            },
            Expected {
                name: "v_min",
                relative_degree: 1,
                disturbance_relative_degree: None,
                disturbance_orders: &[0, 0],
                inputs: &[0],
                beta_degrees: &[0],
            },
        ],
    });
}
