//! One full control step of the UAV DRCBF (4 barriers, the path-following CLF, 2
//! observers), with the dense QP back-end and with Clarabel, and its parts: observers and bounds (one channel's estimator, and the
//! controller's whole estimation stage), the derivative split of all four barriers, the
//! CLF row, and the dense and Clarabel solves of the QP (21).
//!
//! And one control step against the number of barriers: a point robot
//! (`p' = v + w`, `v' = a`, unmatched wind on both positions, two observers) kept inside a
//! regular polygon by 1, 4, 16 or 64 half-plane barriers of relative degree 2, as a
//! safety filter of an outward reference. `step_vs_barriers/bounded_<backend>/N` has the
//! input bounds `|a_x|, |a_y| <= 8` (N + 4 rows), `step_vs_barriers/unbounded_<backend>/N`
//! has none (N rows), and `step_vs_barriers/bounded_clarabel_forced/N` forces Clarabel for
//! comparison. The back-end `Auto` picks is in the name (the dense one at every size here,
//! up to the 68 rows of 64 bounded barriers). The robot is in `tests/polygon` of the `drcbf`
//! package, shared with its `tests/many_barriers.rs`.
//!
//! And one step against the number of obstacles: the same robot among 1, 4, 16, 64 or
//! 256 circular obstacles (`tests/obstacles` of the `drcbf` package, declared at run time
//! from generated text),
//! inputs bounded, `step_vs_obstacles/auto/N` with the back-end `Auto` picks (printed
//! with the rule that picked it) and `step_vs_obstacles/clarabel/N` with Clarabel.
//!
//! And one step of the rover of `drcbf_lab::robots::rover` (speed and turn rate, one
//! obstacle, two observers) without and with the dynamic extension:
//! `extension/plain` (1 barrier, observers of order 1) and `extension/extended` (the
//! obstacle of order 2 and the two bound barriers of the speed, observers of order 2),
//! at one state above the obstacle, moving past it.
//!
//! Timed by the benchmarking thread's CPU clock (`benches/common` of the `drcbf` package),
//! not the wall clock.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use drcbf::System;
use drcbf::decide::clf::{Clf, ClfRow};
use drcbf::decide::qp::clarabel::ClarabelQp;
use drcbf::decide::qp::dense::DenseQp;
use drcbf::decide::qp::{QpBackend, QpData, QpSettings, QpSolver};
use drcbf::derive::Derivation;
use drcbf::estimate::Estimates;
use drcbf::estimate::SourceKind;
use drcbf::estimate::bound::BoundMethod;
use drcbf::estimate::bounded::BoundedObserver;
use drcbf::estimate::observer::{DisturbanceObserver, ObserverGains};
use drcbf::model::DynamicSystem;
use drcbf_lab::robots::uav::{Parameters, Run, Timing, Uav};
use std::hint::black_box;

// Shared with the benchmarks of the `drcbf` package (the workspace root).
#[path = "../../benches/common/mod.rs"]
mod common;
use common::ThreadCpuTime;

/// The UAV of `drcbf_lab::robots::uav`, as a program would read it from a file.
const UAV_TEXT: &str = "pub struct Uav {
    params { va: f64 = 15.0, xb: f64 = 230.0, yb: f64 = 40.0 }
    states { px, py, psi, theta, theta_dot }
    inputs { u_psi, u_theta }
    disturbances { wx -> px, wy -> py }
    dynamics {
        dot(px) = va * psi.cos() + wx;
        dot(py) = va * psi.sin() + wy;
        dot(psi) = u_psi;
        dot(theta) = theta_dot;
        dot(theta_dot) = u_theta;
    }
    barriers { x_low = xb + px; x_high = xb - px; y_low = yb + py; y_high = yb - py; }
}";

#[path = "../../tests/polygon/mod.rs"]
mod polygon;
use polygon::{Polygon1, Polygon4, Polygon16, Polygon64, ROBOT_REF, ROBOT_X, robot_filter};

#[path = "../../tests/obstacles/mod.rs"]
mod obstacles;

/// Times one step of the point robot among `n` circular obstacles (declared at run time,
/// inputs bounded), with the back-end `Auto` picks and with Clarabel forced.
fn bench_obstacles(c: &mut Criterion<ThreadCpuTime>, n: usize) {
    let mut group = c.benchmark_group("step_vs_obstacles");
    for (name, backend) in [("auto", QpBackend::Auto), ("clarabel", QpBackend::Clarabel)] {
        let mut ctl = obstacles::filter(obstacles::field(n), backend)
            .build()
            .unwrap_or_else(|e| panic!("step_vs_obstacles/{name}/{n}: {e}"));
        let x = obstacles::NEAR;
        ctl.start(0.0, &x).expect("feasible at the start");
        let mut t = 0.0;
        let first = ctl
            .step_with_reference(t, &x, &obstacles::REFERENCE)
            .expect("solved");
        assert!(first.status.is_solved(), "{name}/{n}: {:?}", first.status);
        let chosen = backend.resolve(3, n + 4);
        let active = first.active.len();
        eprintln!(
            "step_vs_obstacles/{name}/{n}: {} rows, {chosen:?} (Auto: dense up to {} variables and {} rows), {active} active",
            n + 4,
            QpBackend::DENSE_MAX_VARS,
            QpBackend::DENSE_MAX_ROWS
        );
        group.bench_function(BenchmarkId::new(name, n), |b| {
            b.iter(|| {
                t += 1e-3;
                black_box(
                    ctl.step_with_reference(t, black_box(&x), &obstacles::REFERENCE)
                        .expect("solved")
                        .u[0],
                )
            })
        });
    }
    group.finish();
}

/// Times one step of the point robot with `sys`'s barriers, bounded and unbounded.
fn bench_robot<Sys: System + Copy + 'static>(c: &mut Criterion<ThreadCpuTime>, sys: Sys) {
    let n = sys.model().barriers.len();
    let mut group = c.benchmark_group("step_vs_barriers");
    let cases = [
        ("bounded", true, QpBackend::Auto),
        ("unbounded", false, QpBackend::Auto),
        ("bounded_clarabel_forced", true, QpBackend::Clarabel),
    ];
    for (label, bounded, backend) in cases {
        let rows = n + if bounded { 4 } else { 0 };
        let chosen = match backend.resolve(2, rows) {
            QpBackend::Clarabel => "clarabel",
            _ => "dense",
        };
        let name = if backend == QpBackend::Auto {
            format!("{label}_{chosen}")
        } else {
            label.to_string()
        };
        let mut ctl = robot_filter(sys, bounded, backend)
            .build()
            .unwrap_or_else(|e| panic!("step_vs_barriers/{name}/{n}: {rows} rows: {e}"));
        ctl.start(0.0, &ROBOT_X).expect("feasible at the start");
        let mut t = 0.0;
        let first = ctl
            .step_with_reference(t, &ROBOT_X, &ROBOT_REF)
            .expect("solved");
        assert!(first.status.is_solved(), "{name}/{n}: {:?}", first.status);
        let active = first.active.len();
        eprintln!("step_vs_barriers/{name}/{n}: {rows} rows, {chosen}, {active} active");
        group.bench_function(BenchmarkId::new(name, n), |b| {
            b.iter(|| {
                t += 1e-3;
                black_box(
                    ctl.step_with_reference(t, black_box(&ROBOT_X), &ROBOT_REF)
                        .expect("solved")
                        .u[0],
                )
            })
        });
    }
    group.finish();
}

/// One step of the rover without and with the extension.
fn bench_extension(c: &mut Criterion<ThreadCpuTime>) {
    use drcbf_lab::robots::rover;
    use drcbf_lab::robots::steering::Variant;
    let p = rover::Parameters::default();
    let x = [0.0, 1.4, 0.0];
    let u_ref = [1.0, 0.2];
    let mut group = c.benchmark_group("extension");
    let mut plain = p.plain_controller().expect("plain rover");
    plain.start(0.0, &x).expect("plain start");
    let mut t = 0.0;
    group.bench_function("plain", |b| {
        b.iter(|| {
            t += 1e-2;
            black_box(
                plain
                    .step_with_reference(t, black_box(&x), &u_ref)
                    .expect("solved")
                    .u[0],
            )
        })
    });
    let (mut ext_ctl, ext) = p
        .extended_controller(Variant::Extended)
        .expect("extended rover");
    let z = ext.start_state(&x, Some(&[0.8, 0.0]), &u_ref).expect("z");
    let mut w_ref = [0.0; 2];
    ext.rate_reference(&z, &u_ref, p.kappa, &mut w_ref)
        .expect("w_ref");
    ext_ctl.start(0.0, &z).expect("extended start");
    let mut t = 0.0;
    group.bench_function("extended", |b| {
        b.iter(|| {
            t += 1e-2;
            black_box(
                ext_ctl
                    .step_with_reference(t, black_box(&z), &w_ref)
                    .expect("solved")
                    .u[0],
            )
        })
    });
    group.finish();
}

fn bench(c: &mut Criterion<ThreadCpuTime>) {
    bench_extension(c);
    let params = Parameters::default();
    let timing = Timing::fast();
    // A state on the way along the path, after the observers have converged.
    let x = [-120.0, 12.0, 0.3, 10.0, 1.2];
    // The step with the dense back-end (what `Auto` picks here) and with Clarabel.
    let [mut ctl, mut forced] = [QpBackend::Auto, QpBackend::Clarabel].map(|backend| {
        let mut ctl =
            drcbf_lab::robots::uav::controller_builder(Run::Drcbf, &params, &timing, None)
                .unwrap()
                .qp_backend(backend)
                .build()
                .unwrap();
        ctl.start(0.0, &params.x0).unwrap();
        ctl
    });
    // The same step for the UAV declared at run time (its declaration parsed from text).
    let uav = DynamicSystem::parse(UAV_TEXT).expect("the UAV declaration parses");
    let mut dynamic =
        drcbf_lab::robots::uav::controller_builder_for(uav, Run::Drcbf, &params, &timing, None)
            .unwrap()
            .build()
            .unwrap();
    dynamic.start(0.0, &params.x0).unwrap();
    let mut t = 1.0;
    for (name, ctl) in [
        ("step/uav_drcbf_full", &mut ctl),
        ("step/uav_drcbf_clarabel", &mut forced),
    ] {
        c.bench_function(name, |b| {
            b.iter(|| {
                t += 1e-3;
                black_box(ctl.step(t, black_box(&x)).unwrap().u[0])
            })
        });
    }

    c.bench_function("step/uav_drcbf_dynamic", |b| {
        b.iter(|| {
            t += 1e-3;
            black_box(dynamic.step(t, black_box(&x)).unwrap().u[0])
        })
    });

    // Measurement-robust rows: noise on p_x, p_y (two slope runs of the plan), then on
    // psi too (three, and the auxiliary variables carry a gain radius).
    for (name, psi) in [
        ("step/uav_drcbf_state_noise_positions", false),
        ("step/uav_drcbf_state_noise_positions_psi", true),
    ] {
        let nu = 0.01;
        let mut builder = drcbf_lab::robots::uav::controller_builder_with(
            params.uav,
            Run::Drcbf,
            &params,
            &timing,
            |spec| {
                if psi {
                    spec.rate_noise(params.uav.va * nu / 10.0)
                } else {
                    spec
                }
            },
        )
        .unwrap()
        .state_noise(Uav::PX, nu)
        .state_noise(Uav::PY, nu);
        if psi {
            builder = builder.state_noise(Uav::PSI, nu / 10.0);
        }
        let mut robust = builder.build().unwrap();
        robust.start(0.0, &params.x0).unwrap();
        c.bench_function(name, |b| {
            b.iter(|| {
                t += 1e-3;
                black_box(robust.step(t, black_box(&x)).unwrap().u[0])
            })
        });
    }

    // The whole estimation stage of the controller (both channels' observers, bounds,
    // saturation and the alarm check), at the same state.
    c.bench_function("step_part/estimator_fill", |b| {
        b.iter(|| {
            t += 1e-3;
            ctl.estimator_mut().fill(t, black_box(&x)).unwrap();
            black_box(ctl.estimator().estimates().bound(1, 1))
        })
    });

    // The parts, on the same data.
    let gains = ObserverGains::new(&params.observer_gains).unwrap();
    let mut channels: Vec<_> = params
        .delta
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let name = if i == 0 { "wx" } else { "wy" };
            let mut ch = BoundedObserver::new(
                name,
                DisturbanceObserver::new(gains.clone()),
                d,
                BoundMethod::WorstCase,
            )
            .unwrap();
            ch.reset(x[i]);
            ch
        })
        .collect();
    let (mut w, mut e) = ([0.0; 2], [0.0; 2]);
    c.bench_function("step_part/observers_and_bounds", |b| {
        b.iter(|| {
            for (i, ch) in channels.iter_mut().enumerate() {
                ch.fill(x[i], black_box(1.0), &mut w, &mut e).unwrap();
            }
            black_box(e[1])
        })
    });

    let sys = params.uav;
    let mut derivation = Derivation::new(&sys).unwrap();
    let mut est = Estimates::new(2, 2);
    est.set(0, 0, 3.0, 0.01).unwrap();
    est.set(0, 1, -0.5, 0.1).unwrap();
    est.set(1, 0, 5.0, 0.01).unwrap();
    est.set(1, 1, -0.8, 0.1).unwrap();
    c.bench_function("step_part/split_four_barriers", |b| {
        b.iter(|| {
            black_box(derivation.evaluate_all(&sys, black_box(&x), &est).unwrap()[0].gamma[2])
        })
    });

    let mut clf = drcbf_lab::robots::uav::clf::PathFollowingClf::new(
        params.path,
        params.q,
        params.clf_rate,
        params.epsilon,
    )
    .unwrap();
    let mut row = ClfRow::new(2);
    c.bench_function("step_part/clf_row", |b| {
        b.iter(|| {
            clf.row(&sys, black_box(&x), SourceKind::Observer, &est, &mut row)
                .unwrap();
            black_box(row.bound)
        })
    });

    // The QP of the last full step, rebuilt from its diagnostics.
    let last = ctl.step(t, &x).unwrap().clone();
    let mut data = QpData::new(3, 5).unwrap();
    data.set_hessian_diagonal(&[1.0, 1.0, params.slack_weight])
        .unwrap();
    for (k, rep) in last.barriers.iter().enumerate() {
        data.set_row(
            k,
            &[-rep.row.phi1[0], -rep.row.phi1[1], 0.0],
            rep.row.phi0 - rep.row.mu,
        )
        .unwrap();
    }
    let clf_row = last.clf.clone().unwrap();
    data.set_row(4, &[clf_row.gain[0], clf_row.gain[1], -1.0], clf_row.bound)
        .unwrap();
    let mut qp = ClarabelQp::new(3, 5, QpSettings::default()).unwrap();
    let mut z = [0.0; 3];
    c.bench_function("step_part/qp_clarabel", |b| {
        b.iter(|| {
            qp.solve(black_box(&data), &mut z).unwrap();
            black_box(z[0])
        })
    });
    let mut dense = DenseQp::new(3, 5, QpSettings::default()).unwrap();
    c.bench_function("step_part/qp_dense_warm", |b| {
        b.iter(|| {
            dense.solve(black_box(&data), &mut z).unwrap();
            black_box(z[0])
        })
    });

    bench_robot(c, Polygon1);
    bench_robot(c, Polygon4);
    bench_robot(c, Polygon16);
    bench_robot(c, Polygon64);
    for n in obstacles::SIZES {
        bench_obstacles(c, n);
    }
}

criterion_group! {
    name = benches;
    config = common::cpu_criterion();
    targets = bench
}
criterion_main!(benches);
