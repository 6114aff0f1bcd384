//! One full control step of the UAV DRCBF (4 barriers, the path-following CLF, 2
//! observers) and its parts: observers and bounds (one channel's estimator, and the
//! controller's whole estimation stage), the derivative split of all four barriers, the
//! CLF row, and the dense and Clarabel solves of the QP (21).
//!
//! And one control step against the number of barriers: a point robot
//! (`p' = v + w`, `v' = a`, unmatched wind on both positions, two observers) kept inside a
//! regular polygon by 1, 4, 16 or 64 half-plane barriers of relative degree 2, as a
//! safety filter of an outward reference. `step_vs_barriers/bounded_<backend>/N` has the
//! input bounds `|a_x|, |a_y| <= 8` (N + 4 rows), `step_vs_barriers/unbounded_<backend>/N`
//! has none (N rows), and `step_vs_barriers/bounded_clarabel_forced/N` forces Clarabel for
//! comparison. The back-end `Auto` picks is in the name. Every back-end holds at most 64
//! rows (`QpData`, `RowSet`), so the 68-row controllers of 64 bounded barriers are not
//! built: the bench prints the build error and skips them.
//!
//! Timed by the benchmarking thread's CPU clock (`benches/common`), not the wall clock.

// The polygons' coefficients are cosines and sines written out to 12 digits; some are
// 1/sqrt(2).
#![allow(clippy::approx_constant)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use drcbf::System;
use drcbf::decide::clf::{Clf, ClfRow};
use drcbf::decide::controller::{BuildError, Controller};
use drcbf::decide::qp::clarabel::ClarabelQp;
use drcbf::decide::qp::dense::DenseQp;
use drcbf::decide::qp::{QpBackend, QpData, QpSettings, QpSolver};
use drcbf::derive::Derivation;
use drcbf::estimate::Estimates;
use drcbf::estimate::SourceKind;
use drcbf::estimate::bound::{BoundMethod, ChannelEstimator};
use drcbf::estimate::observer::{DisturbanceObserver, ObserverGains};
use drcbf::estimate::{ChannelSpec, ObserverUpdate};
use drcbf::model::{Barrier, Input};
use drcbf::robots::uav::{Parameters, Run, Timing};
use std::hint::black_box;

mod common;
use common::ThreadCpuTime;

/// Declares a point robot with the listed half-plane barriers.
macro_rules! point_robot {
    ($(#[$doc:meta])* $name:ident { $($barriers:tt)* }) => {
        drcbf::system! {
            $(#[$doc])*
            #[derive(Copy)]
            pub struct $name {
                states { px, py, vx, vy }
                inputs { ax, ay }
                disturbances { wx -> px, wy -> py }
                dynamics {
                    dot(px) = vx + wx;
                    dot(py) = vy + wy;
                    dot(vx) = ax;
                    dot(vy) = ay;
                }
                barriers { $($barriers)* }
            }
        }
    };
}

point_robot! {
    /// A point robot kept in one half-plane barrier `10 - p_x >= 0`.
    Polygon1 {
        h00 = 10.0 - (1.0 * px + 0.0 * py);
    }
}
point_robot! {
    /// A point robot kept in the regular 4-gon of inradius 10 (one half-plane barrier per side).
    Polygon4 {
        h00 = 10.0 - (1.0 * px + 0.0 * py);
        h01 = 10.0 - (0.0 * px + 1.0 * py);
        h02 = 10.0 - (-1.0 * px + 0.0 * py);
        h03 = 10.0 - (0.0 * px + -1.0 * py);
    }
}
point_robot! {
    /// A point robot kept in the regular 16-gon of inradius 10 (one half-plane barrier per side).
    Polygon16 {
        h00 = 10.0 - (1.0 * px + 0.0 * py);
        h01 = 10.0 - (0.923879532511 * px + 0.382683432365 * py);
        h02 = 10.0 - (0.707106781187 * px + 0.707106781187 * py);
        h03 = 10.0 - (0.382683432365 * px + 0.923879532511 * py);
        h04 = 10.0 - (0.0 * px + 1.0 * py);
        h05 = 10.0 - (-0.382683432365 * px + 0.923879532511 * py);
        h06 = 10.0 - (-0.707106781187 * px + 0.707106781187 * py);
        h07 = 10.0 - (-0.923879532511 * px + 0.382683432365 * py);
        h08 = 10.0 - (-1.0 * px + 0.0 * py);
        h09 = 10.0 - (-0.923879532511 * px + -0.382683432365 * py);
        h10 = 10.0 - (-0.707106781187 * px + -0.707106781187 * py);
        h11 = 10.0 - (-0.382683432365 * px + -0.923879532511 * py);
        h12 = 10.0 - (0.0 * px + -1.0 * py);
        h13 = 10.0 - (0.382683432365 * px + -0.923879532511 * py);
        h14 = 10.0 - (0.707106781187 * px + -0.707106781187 * py);
        h15 = 10.0 - (0.923879532511 * px + -0.382683432365 * py);
    }
}
point_robot! {
    /// A point robot kept in the regular 64-gon of inradius 10 (one half-plane barrier per side).
    Polygon64 {
        h00 = 10.0 - (1.0 * px + 0.0 * py);
        h01 = 10.0 - (0.995184726672 * px + 0.09801714033 * py);
        h02 = 10.0 - (0.980785280403 * px + 0.195090322016 * py);
        h03 = 10.0 - (0.956940335732 * px + 0.290284677254 * py);
        h04 = 10.0 - (0.923879532511 * px + 0.382683432365 * py);
        h05 = 10.0 - (0.881921264348 * px + 0.471396736826 * py);
        h06 = 10.0 - (0.831469612303 * px + 0.55557023302 * py);
        h07 = 10.0 - (0.773010453363 * px + 0.634393284164 * py);
        h08 = 10.0 - (0.707106781187 * px + 0.707106781187 * py);
        h09 = 10.0 - (0.634393284164 * px + 0.773010453363 * py);
        h10 = 10.0 - (0.55557023302 * px + 0.831469612303 * py);
        h11 = 10.0 - (0.471396736826 * px + 0.881921264348 * py);
        h12 = 10.0 - (0.382683432365 * px + 0.923879532511 * py);
        h13 = 10.0 - (0.290284677254 * px + 0.956940335732 * py);
        h14 = 10.0 - (0.195090322016 * px + 0.980785280403 * py);
        h15 = 10.0 - (0.09801714033 * px + 0.995184726672 * py);
        h16 = 10.0 - (0.0 * px + 1.0 * py);
        h17 = 10.0 - (-0.09801714033 * px + 0.995184726672 * py);
        h18 = 10.0 - (-0.195090322016 * px + 0.980785280403 * py);
        h19 = 10.0 - (-0.290284677254 * px + 0.956940335732 * py);
        h20 = 10.0 - (-0.382683432365 * px + 0.923879532511 * py);
        h21 = 10.0 - (-0.471396736826 * px + 0.881921264348 * py);
        h22 = 10.0 - (-0.55557023302 * px + 0.831469612303 * py);
        h23 = 10.0 - (-0.634393284164 * px + 0.773010453363 * py);
        h24 = 10.0 - (-0.707106781187 * px + 0.707106781187 * py);
        h25 = 10.0 - (-0.773010453363 * px + 0.634393284164 * py);
        h26 = 10.0 - (-0.831469612303 * px + 0.55557023302 * py);
        h27 = 10.0 - (-0.881921264348 * px + 0.471396736826 * py);
        h28 = 10.0 - (-0.923879532511 * px + 0.382683432365 * py);
        h29 = 10.0 - (-0.956940335732 * px + 0.290284677254 * py);
        h30 = 10.0 - (-0.980785280403 * px + 0.195090322016 * py);
        h31 = 10.0 - (-0.995184726672 * px + 0.09801714033 * py);
        h32 = 10.0 - (-1.0 * px + 0.0 * py);
        h33 = 10.0 - (-0.995184726672 * px + -0.09801714033 * py);
        h34 = 10.0 - (-0.980785280403 * px + -0.195090322016 * py);
        h35 = 10.0 - (-0.956940335732 * px + -0.290284677254 * py);
        h36 = 10.0 - (-0.923879532511 * px + -0.382683432365 * py);
        h37 = 10.0 - (-0.881921264348 * px + -0.471396736826 * py);
        h38 = 10.0 - (-0.831469612303 * px + -0.55557023302 * py);
        h39 = 10.0 - (-0.773010453363 * px + -0.634393284164 * py);
        h40 = 10.0 - (-0.707106781187 * px + -0.707106781187 * py);
        h41 = 10.0 - (-0.634393284164 * px + -0.773010453363 * py);
        h42 = 10.0 - (-0.55557023302 * px + -0.831469612303 * py);
        h43 = 10.0 - (-0.471396736826 * px + -0.881921264348 * py);
        h44 = 10.0 - (-0.382683432365 * px + -0.923879532511 * py);
        h45 = 10.0 - (-0.290284677254 * px + -0.956940335732 * py);
        h46 = 10.0 - (-0.195090322016 * px + -0.980785280403 * py);
        h47 = 10.0 - (-0.09801714033 * px + -0.995184726672 * py);
        h48 = 10.0 - (0.0 * px + -1.0 * py);
        h49 = 10.0 - (0.09801714033 * px + -0.995184726672 * py);
        h50 = 10.0 - (0.195090322016 * px + -0.980785280403 * py);
        h51 = 10.0 - (0.290284677254 * px + -0.956940335732 * py);
        h52 = 10.0 - (0.382683432365 * px + -0.923879532511 * py);
        h53 = 10.0 - (0.471396736826 * px + -0.881921264348 * py);
        h54 = 10.0 - (0.55557023302 * px + -0.831469612303 * py);
        h55 = 10.0 - (0.634393284164 * px + -0.773010453363 * py);
        h56 = 10.0 - (0.707106781187 * px + -0.707106781187 * py);
        h57 = 10.0 - (0.773010453363 * px + -0.634393284164 * py);
        h58 = 10.0 - (0.831469612303 * px + -0.55557023302 * py);
        h59 = 10.0 - (0.881921264348 * px + -0.471396736826 * py);
        h60 = 10.0 - (0.923879532511 * px + -0.382683432365 * py);
        h61 = 10.0 - (0.956940335732 * px + -0.290284677254 * py);
        h62 = 10.0 - (0.980785280403 * px + -0.195090322016 * py);
        h63 = 10.0 - (0.995184726672 * px + -0.09801714033 * py);
    }
}

/// The point robot's state: 1 from the side `p_x <= 10`, moving outwards, so the
/// reference below violates the nearest barrier rows.
const ROBOT_X: [f64; 4] = [9.0, 2.0, 0.5, 0.25];
/// The outward reference input.
const ROBOT_REF: [f64; 2] = [5.0, 2.0];

/// A safety filter of `sys` with every barrier (cascade poles 2, 2), two observers and,
/// if `bounded`, the input bounds `|a| <= 8`, on `backend`; the build's error if it has
/// none (every back-end holds at most 64 rows).
fn robot_controller<Sys: System + Copy + 'static>(
    sys: Sys,
    bounded: bool,
    backend: QpBackend,
) -> Result<Controller<Sys>, BuildError> {
    let mut builder = Controller::builder(sys)
        .safety_filter()
        .observers(ObserverUpdate::Continuous)
        .qp_backend(backend)
        .sample_time(1e-3);
    for barrier in Barrier::<Sys>::all() {
        builder = builder.barrier(barrier, &[2.0, 2.0]);
    }
    for name in ["wx", "wy"] {
        let channel = drcbf::model::Channel::<Sys>::named(name).expect("declared");
        let spec = ChannelSpec::bounds(&[0.5, 0.5, 0.5]).poles(&[-20.0, -30.0]);
        builder = builder.disturbance(channel, spec);
    }
    if bounded {
        for name in ["ax", "ay"] {
            let input = Input::<Sys>::named(name).expect("declared");
            builder = builder.input_bounds(input, -8.0, 8.0);
        }
    }
    let mut ctl = builder.build()?;
    ctl.start(0.0, &ROBOT_X).expect("feasible at the start");
    Ok(ctl)
}

/// Times one step of the point robot with `sys`'s barriers, bounded and unbounded.
fn bench_robot<Sys: System + Copy + 'static>(c: &mut Criterion<ThreadCpuTime>, sys: Sys) {
    let n = Sys::MODEL.barriers.len();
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
        let mut ctl = match robot_controller(sys, bounded, backend) {
            Ok(ctl) => ctl,
            Err(error) => {
                eprintln!("step_vs_barriers/{name}/{n}: {rows} rows, not built: {error}");
                continue;
            }
        };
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

fn bench(c: &mut Criterion<ThreadCpuTime>) {
    let params = Parameters::default();
    let timing = Timing::fast();
    // A state on the way along the path, after the observers have converged.
    let x = [-120.0, 12.0, 0.3, 10.0, 1.2];
    let mut ctl = drcbf::robots::uav::controller(Run::Drcbf, &params, &timing).unwrap();
    ctl.start(0.0, &params.x0).unwrap();
    let mut t = 1.0;
    c.bench_function("step/uav_drcbf_full", |b| {
        b.iter(|| {
            t += 1e-3;
            black_box(ctl.step(t, black_box(&x)).unwrap().u[0])
        })
    });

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
            let mut ch = ChannelEstimator::new(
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

    let mut clf = drcbf::robots::uav::clf::PathFollowingClf::new(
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
}

criterion_group! {
    name = benches;
    config = common::cpu_criterion();
    targets = bench
}
criterion_main!(benches);
