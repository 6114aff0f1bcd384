//! One full control step of the UAV DRCBF (4 barriers, the path-following CLF, 2
//! observers) and its parts: observers and bounds, the derivative split of all four
//! barriers, the CLF row, and the Clarabel solve of the QP (21).

use criterion::{Criterion, criterion_group, criterion_main};
use drcbf::decide::clf::{Clf, ClfRow};
use drcbf::decide::qp::clarabel::ClarabelQp;
use drcbf::decide::qp::{QpData, QpSettings, QpSolver};
use drcbf::derive::Derivation;
use drcbf::estimate::Estimates;
use drcbf::estimate::SourceKind;
use drcbf::estimate::bound::{BoundMethod, ChannelEstimator};
use drcbf::estimate::observer::{DisturbanceObserver, ObserverGains};
use drcbf::robots::uav::{Parameters, Run, Timing};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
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
}

criterion_group!(benches, bench);
criterion_main!(benches);
