//! The pure-Rust Goldfarb–Idnani crate `quadprog` (0.1) beside the dense back-end, the
//! comparison that decides which one serves small problems: exactness, verdicts,
//! allocations and speed.
//!
//! Before timing, it prints on stderr, over seeded problem families shared with the QP
//! tests (`drcbf-core/tests/qp_problems`: generic problems built feasible, built
//! infeasible by a planted Farkas certificate, and with random bounds classified by the
//! exact enumeration of active sets; the UAV-shaped reference problems away from the
//! feasibility boundary):
//!
//! - for every feasible problem, each solver's largest distance to the enumeration's
//!   minimiser (relative to `max(1, |z*|)`) and the number of problems beyond `1e-6`;
//! - for every infeasible problem, how many each solver reports solved;
//! - the solves that panicked (each solve runs under `catch_unwind`);
//! - the heap allocations per solve (a counting global allocator).
//!
//! Then criterion times, by the thread's CPU clock, the UAV-shaped QP of `benches/qp.rs`
//! and the polygon QPs of 4 to 256 rows on both (`quadprog` is given a fresh copy of `H`
//! per solve, as its interface overwrites it).

use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicUsize, Ordering};

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use drcbf::decide::qp::dense::DenseQp;
use drcbf::decide::qp::{QpData, QpSettings, QpSolver};

mod common;

#[path = "../drcbf-core/tests/qp_problems/mod.rs"]
mod qp_problems;
use qp_problems::{
    Dense, Kind, Rng, enumerate, generic_problem, reference_margin, reference_problem, verdict,
};

/// Counts heap allocations, forwarding to the system allocator.
struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is forwarded unchanged to `System`, which upholds the contract.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's `layout` is passed on as received.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by `System` with this `layout` (see `alloc`).
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// What a solver said about one problem.
enum Answer {
    Solved(Vec<f64>),
    Refused,
    Panicked,
}

fn dense_answer(p: &Dense) -> Answer {
    let data = p.to_data();
    let Ok(mut solver) = DenseQp::new(p.n, p.m, QpSettings::default()) else {
        return Answer::Refused;
    };
    let mut z = vec![0.0; p.n];
    match catch_unwind(AssertUnwindSafe(|| solver.solve(&data, &mut z).is_ok())) {
        Ok(true) => Answer::Solved(z),
        Ok(false) => Answer::Refused,
        Err(_) => Answer::Panicked,
    }
}

fn quadprog_answer(p: &Dense) -> Answer {
    let mut q = p.h.clone();
    match catch_unwind(AssertUnwindSafe(|| {
        quadprog::solve_qp(&mut q, &p.c, &p.a, &p.b, 0, false)
    })) {
        Ok(Ok(solution)) => Answer::Solved(solution.sol),
        Ok(Err(_)) => Answer::Refused,
        Err(_) => Answer::Panicked,
    }
}

/// Agreement with the exact reference, per solver.
#[derive(Default)]
struct Tally {
    feasible: usize,
    worst: f64,
    off: usize,
    refused_feasible: usize,
    infeasible: usize,
    solved_infeasible: usize,
    panics: usize,
}

impl Tally {
    fn record(&mut self, answer: Answer, reference: Option<&[f64]>) {
        match (answer, reference) {
            (Answer::Panicked, _) => self.panics += 1,
            (Answer::Solved(z), Some(r)) => {
                let scale = r.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                let err = z
                    .iter()
                    .zip(r)
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
                    / scale;
                // a NaN distance counts as off
                if err.is_nan() || err > 1e-6 {
                    self.off += 1;
                }
                self.worst = if err.is_nan() {
                    f64::NAN
                } else {
                    self.worst.max(err)
                };
            }
            (Answer::Refused, Some(_)) => self.refused_feasible += 1,
            (Answer::Solved(_), None) => self.solved_infeasible += 1,
            (Answer::Refused, None) => {}
        }
        match reference {
            Some(_) => self.feasible += 1,
            None => self.infeasible += 1,
        }
    }

    fn print(&self, name: &str) {
        eprintln!(
            "{name:>9}: feasible {}: worst distance {:.1e}, beyond 1e-6 {}, refused {}; \
             infeasible {}: reported solved {}; panics {}",
            self.feasible,
            self.worst,
            self.off,
            self.refused_feasible,
            self.infeasible,
            self.solved_infeasible,
            self.panics
        );
    }
}

/// The comparison over the problem families (see the module docs).
fn compare() {
    let (mut dense, mut quadprog) = (Tally::default(), Tally::default());
    let mut judge = |p: &Dense, feasible: bool| {
        let reference = if feasible {
            match enumerate(p, 1e-12).or_else(|| enumerate(p, 1e-9)) {
                Some(r) => Some(r.z),
                None => return,
            }
        } else {
            None
        };
        dense.record(dense_answer(p), reference.as_deref());
        quadprog.record(quadprog_answer(p), reference.as_deref());
    };
    let mut rng = Rng(0x9e37_79b9);
    for i in 0..3000 {
        let kind = [Kind::Feasible, Kind::Infeasible, Kind::Random][i % 3];
        let p = generic_problem(&mut rng, kind);
        if let Some(feasible) = verdict(kind, &p) {
            judge(&p, feasible);
        }
    }
    let mut rng = Rng(7);
    for _ in 0..1500 {
        let p = reference_problem(&mut rng);
        let margin = reference_margin(&p);
        if margin.abs() >= 1e-6 {
            judge(&p, margin > 0.0);
        }
    }
    eprintln!("agreement with the exact enumeration (generic and UAV-shaped problems):");
    dense.print("dense");
    quadprog.print("quadprog");
}

/// Heap allocations of one solve of `p`, after a first solve.
fn allocations_per_solve(p: &Dense) -> (usize, usize) {
    let data = p.to_data();
    let mut solver = DenseQp::new(p.n, p.m, QpSettings::default()).expect("sizes");
    let mut z = vec![0.0; p.n];
    let mut q = p.h.clone();
    let _ = solver.solve(&data, &mut z);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let _ = black_box(solver.solve(&data, &mut z));
    let dense = ALLOCATIONS.load(Ordering::Relaxed) - before;
    q.copy_from_slice(&p.h);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let solution = black_box(quadprog::solve_qp(&mut q, &p.c, &p.a, &p.b, 0, false));
    let quadprog = ALLOCATIONS.load(Ordering::Relaxed) - before;
    drop(solution);
    (dense, quadprog)
}

fn uav_qp() -> Dense {
    let psi: f64 = 0.3;
    let (s, c) = (15.0 * psi.sin(), 15.0 * psi.cos());
    let mu = 5.0;
    let rows = [(-s, 13.86), (s, 305.0), (c, 905.0), (-c, 125.0)];
    let mut a = Vec::new();
    let mut b = Vec::new();
    for (g, phi0) in rows {
        a.extend_from_slice(&[g, 0.0, 0.0]);
        b.push(phi0 - mu);
    }
    a.extend_from_slice(&[-250.0, 40.0, -1.0]);
    b.push(-1500.0);
    Dense {
        n: 3,
        m: 5,
        h: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.01],
        c: vec![0.0; 3],
        a,
        b,
    }
}

fn polygon_qp(n: usize) -> Dense {
    let mut a = Vec::with_capacity(2 * n);
    for k in 0..n {
        let t = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
        a.extend_from_slice(&[t.cos(), t.sin()]);
    }
    Dense {
        n: 2,
        m: n,
        h: vec![1.0, 0.0, 0.0, 1.0],
        c: vec![-3.0, -1.0],
        a,
        b: vec![1.0; n],
    }
}

/// Times both solvers on `p` under `name`, after checking they agree.
fn bench_pair(c: &mut Criterion<common::ThreadCpuTime>, group: &str, id: usize, p: &Dense) {
    let data: QpData = p.to_data();
    let mut dense = DenseQp::new(p.n, p.m, QpSettings::default()).expect("sizes");
    let mut z = vec![0.0; p.n];
    dense.solve(&data, &mut z).expect("feasible");
    let mut q = p.h.clone();
    let solution = quadprog::solve_qp(&mut q, &p.c, &p.a, &p.b, 0, false).expect("feasible");
    let gap = z
        .iter()
        .zip(&solution.sol)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    let (da, qa) = allocations_per_solve(p);
    eprintln!(
        "{group}/{id}: |z_dense - z_quadprog| = {gap:.1e}; allocations per solve: dense {da}, quadprog {qa}"
    );
    let mut g = c.benchmark_group(group);
    g.bench_function(BenchmarkId::new("dense", id), |b| {
        b.iter(|| black_box(dense.solve(black_box(&data), &mut z).map(|r| r.iterations)))
    });
    g.bench_function(BenchmarkId::new("quadprog", id), |b| {
        b.iter(|| {
            q.copy_from_slice(&p.h);
            black_box(quadprog::solve_qp(&mut q, &p.c, black_box(&p.a), &p.b, 0, false).is_ok())
        })
    });
    g.finish();
}

fn bench(c: &mut Criterion<common::ThreadCpuTime>) {
    compare();
    bench_pair(c, "quadprog_vs_dense/uav", 5, &uav_qp());
    for n in [4, 16, 64, 256] {
        bench_pair(c, "quadprog_vs_dense/polygon", n, &polygon_qp(n));
    }
}

criterion_group! {
    name = benches;
    config = common::cpu_criterion();
    targets = bench
}
criterion_main!(benches);
