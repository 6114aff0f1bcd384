//! One solve of the UAV-shaped QP (21): `z = (u_psi, u_theta, delta)`,
//! `H = diag(1, 1, 0.01)`, four barrier rows `-(phi_1 u) <= phi_0 - mu` with
//! `phi_1 = (+-15 sin psi, 0)`, `(+-15 cos psi, 0)` at heading `psi = 0.3`, and the CLF row
//! `[phi_1^V, -1] z <= -phi_0^V - c V - |dV/dx|^2 / eps`. At this state the CLF row and the
//! first barrier bind (`u_psi = 2`, `delta ~ 1.2e3`).
//!
//! Timed: the dense active-set back-end warm-started from the previous solve (the control
//! loop's case: the working set is still optimal), the same cold (no warm start), and the
//! Clarabel back-end; and, for reference, the part every back-end pays per solve (data
//! validation, the KKT check and the report).
//!
//! And both back-ends against the number of rows (`qp_vs_rows/{dense,clarabel}/N`): the
//! safety-filter QP `min 1/2 |u - u_ref|^2` over `u` in the plane, with `N = 4, 16, 64, 256`
//! rows `(cos a_k, sin a_k) u <= 1` (`a_k = 2 pi k / N`, a regular polygon of inradius 1)
//! and `u_ref = (3, 1)` outside it (one or two rows bind); the dense one warm-started; timed
//! by the thread's CPU clock. 256 rows is the most a problem may have (`MAX_ROWS`).
//!
//! Each of the UAV QPs is timed twice: by the wall clock (`qp/...`), and by the thread's CPU clock
//! (`qp_cpu/...`, `CLOCK_THREAD_CPUTIME_ID`), which leaves out the time the thread waits
//! for a core on a loaded machine.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use drcbf::decide::qp::clarabel::ClarabelQp;
use drcbf::decide::qp::dense::DenseQp;
use drcbf::decide::qp::{QpData, QpSettings, QpSolver, RowSet};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// The CPU time this thread has used.
fn thread_cpu_time() -> Option<Duration> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the call only writes it.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (rc == 0).then(|| Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32))
}

/// Times `iters` runs of `f` by the thread's CPU clock (the wall clock if unavailable).
fn cpu_timed(iters: u64, mut f: impl FnMut()) -> Duration {
    let (cpu, wall) = (thread_cpu_time(), Instant::now());
    for _ in 0..iters {
        f();
    }
    match (cpu, thread_cpu_time()) {
        (Some(a), Some(b)) => b.saturating_sub(a),
        _ => wall.elapsed(),
    }
}

fn uav_qp() -> QpData {
    let psi: f64 = 0.3;
    let (s, c) = (15.0 * psi.sin(), 15.0 * psi.cos());
    let mu = 5.0;
    let mut data = QpData::new(3, 5).expect("3 variables, 5 rows");
    data.set_hessian_diagonal(&[1.0, 1.0, 0.01])
        .expect("diagonal of length 3");
    // phi_1 of the four barriers and their phi_0
    let rows = [(-s, 13.86), (s, 305.0), (c, 905.0), (-c, 125.0)];
    for (i, (g, phi0)) in rows.into_iter().enumerate() {
        data.set_row(i, &[-g, 0.0, 0.0], phi0 - mu)
            .expect("barrier row");
    }
    data.set_row(4, &[-250.0, 40.0, -1.0], -1500.0)
        .expect("CLF row");
    data
}

/// The polygon QP of `n` rows.
fn polygon_qp(n: usize) -> QpData {
    let mut data = QpData::new(2, n).expect("2 variables");
    data.set_hessian_diagonal(&[1.0, 1.0])
        .expect("diagonal of length 2");
    data.linear_mut().copy_from_slice(&[-3.0, -1.0]);
    for k in 0..n {
        let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
        data.set_row(k, &[a.cos(), a.sin()], 1.0).expect("row");
    }
    data
}

fn bench_rows(c: &mut Criterion) {
    let settings = QpSettings::default();
    let mut group = c.benchmark_group("qp_vs_rows");
    for n in [4, 16, 64, 256] {
        let data = polygon_qp(n);
        let (mut z, mut zc) = ([0.0; 2], [0.0; 2]);
        let mut dense = DenseQp::new(2, n, settings).expect("dense back-end");
        dense.solve(&data, &mut z).expect("feasible");
        let mut clarabel = ClarabelQp::new(2, n, settings).expect("Clarabel back-end");
        clarabel.solve(&data, &mut zc).expect("feasible");
        assert!(
            (z[0] - zc[0]).abs() + (z[1] - zc[1]).abs() <= 1e-8,
            "{n} rows: dense {z:?} vs Clarabel {zc:?}"
        );
        group.bench_function(BenchmarkId::new("dense", n), |b| {
            b.iter_custom(|iters| {
                cpu_timed(iters, || {
                    black_box(dense.solve(black_box(&data), &mut z).map(|r| r.iterations)).ok();
                })
            })
        });
        group.bench_function(BenchmarkId::new("clarabel", n), |b| {
            b.iter_custom(|iters| {
                cpu_timed(iters, || {
                    black_box(
                        clarabel
                            .solve(black_box(&data), &mut zc)
                            .map(|r| r.iterations),
                    )
                    .ok();
                })
            })
        });
    }
    group.finish();
}

fn bench(c: &mut Criterion) {
    let data = uav_qp();
    let settings = QpSettings::default();
    let mut z = [0.0; 3];

    let mut dense = DenseQp::new(3, 5, settings).expect("dense back-end");
    let report = dense.solve(&data, &mut z).expect("the QP is feasible");
    assert_eq!(report.active, RowSet::from_rows(&[0, 4]), "{report:?}");
    c.bench_function("qp/uav_dense_warm", |b| {
        b.iter(|| black_box(dense.solve(black_box(&data), &mut z).map(|r| r.iterations)))
    });
    c.bench_function("qp/uav_dense_cold", |b| {
        b.iter(|| {
            dense.reset_warm_start();
            black_box(dense.solve(black_box(&data), &mut z).map(|r| r.iterations))
        })
    });

    // the contract's share: validation, the KKT check and the report of every solve
    let lambda = dense.multipliers().to_vec();
    c.bench_function("qp_part/uav_validate_and_check", |b| {
        b.iter(|| {
            let d = black_box(&data);
            d.validate().expect("valid data");
            let r = d.kkt_residuals(&z, &lambda).expect("sizes match");
            let active = d.active_rows(&z, 1e-8).expect("sizes match");
            black_box((r, active, d.objective(&z).expect("sizes match")))
        })
    });

    c.bench_function("qp_cpu/uav_dense_warm", |b| {
        b.iter_custom(|iters| {
            cpu_timed(iters, || {
                black_box(dense.solve(black_box(&data), &mut z).map(|r| r.iterations)).ok();
            })
        })
    });
    c.bench_function("qp_cpu/uav_dense_cold", |b| {
        b.iter_custom(|iters| {
            cpu_timed(iters, || {
                dense.reset_warm_start();
                black_box(dense.solve(black_box(&data), &mut z).map(|r| r.iterations)).ok();
            })
        })
    });
    c.bench_function("qp_cpu_part/uav_validate_and_check", |b| {
        b.iter_custom(|iters| {
            cpu_timed(iters, || {
                let d = black_box(&data);
                d.validate().expect("valid data");
                let r = d.kkt_residuals(&z, &lambda).expect("sizes match");
                let active = d.active_rows(&z, 1e-8).expect("sizes match");
                black_box((r, active, d.objective(&z).expect("sizes match")));
            })
        })
    });

    let mut clarabel = ClarabelQp::new(3, 5, settings).expect("Clarabel back-end");
    let mut zc = [0.0; 3];
    clarabel.solve(&data, &mut zc).expect("the QP is feasible");
    assert!(
        z.iter()
            .zip(&zc)
            .all(|(a, b)| (a - b).abs() <= 1e-9 * a.abs().max(1.0)),
        "dense {z:?} vs Clarabel {zc:?}"
    );
    c.bench_function("qp/uav_clarabel", |b| {
        b.iter(|| {
            black_box(
                clarabel
                    .solve(black_box(&data), &mut zc)
                    .map(|r| r.iterations),
            )
        })
    });
    c.bench_function("qp_cpu/uav_clarabel", |b| {
        b.iter_custom(|iters| {
            cpu_timed(iters, || {
                black_box(
                    clarabel
                        .solve(black_box(&data), &mut zc)
                        .map(|r| r.iterations),
                )
                .ok();
            })
        })
    });
}

criterion_group!(benches, bench, bench_rows);
criterion_main!(benches);
