//! The derivative split (7) with the Gamma bounds (19): the four UAV barriers (r = 2)
//! from one shared expansion, and an r = 4 barrier of a nonlinear chain.

use criterion::{Criterion, criterion_group, criterion_main};
use drcbf::derive::Derivation;
use drcbf::estimate::Estimates;
use std::hint::black_box;

use drcbf::robots::uav::Uav;

drcbf::system! {
    /// A nonlinear chain of relative degree 4 with an unmatched disturbance on x1.
    pub struct Chain4 {
        states { x1, x2, x3, x4 }
        inputs { u }
        disturbances { w -> x1 }
        dynamics {
            dot(x1) = x2 + 0.5 * x1.sin() + w;
            dot(x2) = x3 + 0.2 * x2 * x2;
            dot(x3) = x4.tanh();
            dot(x4) = u;
        }
        barriers { cap = 1.0 - x1 * x1; }
    }
}

fn uav_estimates() -> Estimates {
    let mut est = Estimates::new(2, 2);
    est.set(0, 0, 1.3, 0.2).unwrap();
    est.set(0, 1, -0.4, 0.6).unwrap();
    est.set(1, 0, 2.2, 0.3).unwrap();
    est.set(1, 1, 0.7, 0.9).unwrap();
    est
}

fn bench(c: &mut Criterion) {
    let x = [-120.0, 12.0, 0.4, 3.0, 0.2];
    let est = uav_estimates();
    let sys = Uav::default();
    let mut all = Derivation::new(&sys).unwrap();
    c.bench_function("split/uav_four_barriers_r2", |b| {
        b.iter(|| black_box(all.evaluate_all(&sys, black_box(&x), &est).unwrap()[3].gamma[2]))
    });
    let sys = Chain4;
    let mut chain = Derivation::new(&sys).unwrap();
    let mut est = Estimates::new(1, 4);
    for j in 0..4 {
        est.set(0, j, 0.1 * (j as f64 + 1.0), 0.05).unwrap();
    }
    let x = [0.3, -0.2, 0.5, 0.1];
    c.bench_function("split/chain_r4", |b| {
        b.iter(|| black_box(chain.evaluate(&sys, 0, black_box(&x), &est).unwrap().gamma[4]))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
