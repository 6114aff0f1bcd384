//! The Clarabel back-end against an independent exact reference.
//!
//! The reference enumerates active sets: for every subset `S` of rows with linearly
//! independent normals (at most `n` of them) it solves the equality-constrained KKT system
//! `[H A_S^T; A_S 0] [z; lambda_S] = [-c; b_S]` with nalgebra and keeps the point that is
//! primal feasible with non-negative multipliers. For a strictly convex QP that point is the
//! unique minimiser; if no subset qualifies the QP is infeasible.
//!
//! Feasibility is never guessed: problems are either built around a strictly feasible point,
//! built around a Farkas certificate (infeasible by construction), or classified by running
//! the reference on tightened and on loosened bounds (ambiguous ones are skipped).
//!
//! The measurements (false-failure rates of plain Clarabel, solve time) are `#[ignore]`d
//! tests meant for `cargo test --release -- --ignored --nocapture`.

// Dense linear algebra on row-major buffers reads best with explicit indices.
#![allow(clippy::needless_range_loop)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT::NonnegativeConeT,
};
use drcbf_core::decide::qp::clarabel::ClarabelQp;
use drcbf_core::decide::qp::{DataField, QpData, QpError, QpSettings, QpSolver, RowSet};
use nalgebra::{DMatrix, DVector};

// ---------------------------------------------------------------------------------------
// allocation counting (per thread, so parallel tests do not interfere)

struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

// ---------------------------------------------------------------------------------------
// random numbers

/// SplitMix64: small and seeded, so every run sees the same problems.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    fn sign(&mut self) -> f64 {
        if self.next_u64() & 1 == 0 { 1.0 } else { -1.0 }
    }
    /// `10^U(lo, hi)`.
    fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        10f64.powf(self.uniform(lo, hi))
    }
    /// Uniform in `lo..=hi`.
    fn range(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as usize
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

// ---------------------------------------------------------------------------------------
// problems

/// `min 1/2 z'Hz + c'z  s.t.  A z <= b`, row-major.
#[derive(Clone, Debug)]
struct Dense {
    n: usize,
    m: usize,
    h: Vec<f64>,
    c: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
}

impl Dense {
    fn to_data(&self) -> QpData {
        let mut d = QpData::new(self.n, self.m).unwrap();
        d.hessian_mut().copy_from_slice(&self.h);
        d.linear_mut().copy_from_slice(&self.c);
        d.constraints_mut().copy_from_slice(&self.a);
        d.bounds_mut().copy_from_slice(&self.b);
        d
    }
    fn row(&self, i: usize) -> &[f64] {
        &self.a[i * self.n..(i + 1) * self.n]
    }
    fn objective(&self, z: &[f64]) -> f64 {
        let n = self.n;
        (0..n)
            .map(|i| {
                z[i] * (0.5 * (0..n).map(|j| self.h[i * n + j] * z[j]).sum::<f64>() + self.c[i])
            })
            .sum()
    }
    /// The same problem restricted to `rows`.
    fn restricted(&self, rows: RowSet) -> Dense {
        let mut a = Vec::new();
        let mut b = Vec::new();
        for i in rows {
            a.extend_from_slice(self.row(i));
            b.push(self.b[i]);
        }
        Dense {
            m: b.len(),
            a,
            b,
            ..self.clone()
        }
    }
    /// The same problem with every bound moved by `shift_i = t max(1, |b_i|, |A_i|_1)`.
    fn shifted(&self, t: f64) -> Dense {
        let mut p = self.clone();
        for i in 0..self.m {
            let size = self
                .row(i)
                .iter()
                .map(|v| v.abs())
                .sum::<f64>()
                .max(self.b[i].abs())
                .max(1.0);
            p.b[i] += t * size;
        }
        p
    }
}

/// The UAV reference QP of DESIGN.md §3 at a random state: `z = (u_psi, u_theta, delta)`,
/// `H = diag(1, 1, 0.01)`, four barrier rows `-(phi_1 u) <= phi_0 - mu` with
/// `phi_1 = (+-15 sin psi, 0)` or `(+-15 cos psi, 0)`, and the CLF row
/// `[phi_1^V, -1] z <= rhs` with gains up to 1e4 and right-hand sides from -1e7 to 1e5.
fn reference_problem(rng: &mut Rng) -> Dense {
    reference_problem_with(rng, 0.5)
}

/// As [`reference_problem`], drawing each `phi_0` from `[-50, 100]` (near the boundary) with
/// probability `near`, else from `[-50, 3000]`.
fn reference_problem_with(rng: &mut Rng, near: f64) -> Dense {
    let psi = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
    let (s, c) = (15.0 * psi.sin(), 15.0 * psi.cos());
    let mut a = vec![0.0; 15];
    let mut b = vec![0.0; 5];
    for (i, g) in [-s, s, c, -c].into_iter().enumerate() {
        a[3 * i] = g;
        let phi0 = if rng.chance(1.0 - near) {
            rng.uniform(-50.0, 3000.0)
        } else {
            rng.uniform(-50.0, 100.0)
        };
        b[i] = phi0 - rng.uniform(0.0, 30.0);
    }
    a[12] = rng.sign() * rng.log_uniform(-2.0, 4.0);
    a[13] = rng.sign() * rng.log_uniform(-2.0, 4.0);
    a[14] = -1.0;
    b[4] = if rng.chance(0.8) {
        -rng.log_uniform(0.0, 7.0)
    } else {
        rng.log_uniform(0.0, 5.0)
    };
    Dense {
        n: 3,
        m: 5,
        h: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.01],
        c: vec![0.0; 3],
        a,
        b,
    }
}

/// Exact feasibility margin of the reference problem (the barrier rows involve u_psi only;
/// the CLF row always holds through delta): length of the admissible u_psi interval.
fn reference_margin(p: &Dense) -> f64 {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for i in 0..4 {
        let (g, bi) = (p.a[3 * i], p.b[i]);
        if g > 0.0 {
            hi = hi.min(bi / g);
        } else if g < 0.0 {
            lo = lo.max(bi / g);
        } else if bi < 0.0 {
            return f64::NEG_INFINITY;
        }
    }
    hi - lo
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    /// Built around a strictly feasible point.
    Feasible,
    /// Built around a Farkas certificate.
    Infeasible,
    /// Random bounds (classify with the reference).
    Random,
}

/// A generic random QP with 1-6 inputs (plus a CLF-like slack column half the time) and
/// 1-8 rows, entries spread over several orders of magnitude.
fn generic_problem(rng: &mut Rng, kind: Kind) -> Dense {
    let inputs = rng.range(1, 6);
    let slack = rng.chance(0.5);
    let n = inputs + usize::from(slack);
    let m = rng.range(if kind == Kind::Infeasible { 2 } else { 1 }, 8);
    // H: diagonal or L L^T + eps I, positive definite
    let mut h = vec![0.0; n * n];
    if rng.chance(0.5) {
        for j in 0..n {
            h[j * n + j] = rng.log_uniform(-2.0, 2.0);
        }
    } else {
        let scale = rng.log_uniform(-1.0, 1.0);
        let l: Vec<f64> = (0..n * n).map(|_| rng.uniform(-1.0, 1.0) * scale).collect();
        for i in 0..n {
            for j in 0..n {
                h[i * n + j] = (0..n).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>();
            }
            h[i * n + i] += 1e-2 * scale * scale;
        }
    }
    if slack {
        let w = rng.log_uniform(-3.0, 0.0);
        for j in 0..n {
            h[j * n + inputs] = 0.0;
            h[inputs * n + j] = 0.0;
        }
        h[inputs * n + inputs] = w;
    }
    let c: Vec<f64> = if rng.chance(0.5) {
        vec![0.0; n]
    } else {
        let scale = rng.log_uniform(-2.0, 3.0);
        (0..n).map(|_| rng.uniform(-1.0, 1.0) * scale).collect()
    };
    let mut a = vec![0.0; m * n];
    for i in 0..m {
        let scale = rng.log_uniform(-2.0, 4.0);
        for j in 0..inputs {
            if !rng.chance(0.2) {
                a[i * n + j] = rng.uniform(-1.0, 1.0) * scale;
            }
        }
        if inputs == 1 && a[i * n] == 0.0 {
            a[i * n] = scale;
        }
    }
    if slack {
        a[inputs] = -1.0; // row 0 is the CLF-like row
    }
    let z_scale = rng.log_uniform(-2.0, 3.0);
    let z0: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0) * z_scale).collect();
    let mut b = vec![0.0; m];
    let row_dot = |a: &[f64], i: usize, z: &[f64]| (0..n).map(|j| a[i * n + j] * z[j]).sum::<f64>();
    match kind {
        Kind::Feasible => {
            for i in 0..m {
                let size: f64 = (0..n)
                    .map(|j| (a[i * n + j] * z0[j]).abs())
                    .sum::<f64>()
                    .max(1e-3);
                b[i] = row_dot(&a, i, &z0) + size * rng.log_uniform(-4.0, 1.0);
            }
        }
        Kind::Infeasible => {
            // rows 0..k carry a certificate: y > 0, sum y_i A_i = 0, sum y_i b_i < 0
            let k = rng.range(2, m.min(n + 1));
            let y: Vec<f64> = (0..k).map(|_| rng.log_uniform(-1.0, 1.0)).collect();
            for j in 0..n {
                let s: f64 = (0..k - 1).map(|i| y[i] * a[i * n + j]).sum();
                a[(k - 1) * n + j] = -s / y[k - 1];
            }
            let mut yb = 0.0;
            for i in 0..k - 1 {
                b[i] = row_dot(&a, i, &z0) + rng.sign() * rng.log_uniform(-2.0, 2.0);
                yb += y[i] * b[i];
            }
            let deficit = rng.log_uniform(-3.0, 2.0) * (1.0 + yb.abs());
            b[k - 1] = -(yb + deficit) / y[k - 1];
            for i in k..m {
                b[i] = row_dot(&a, i, &z0) + rng.log_uniform(-2.0, 2.0);
            }
        }
        Kind::Random => {
            for bi in b.iter_mut() {
                *bi = rng.sign() * rng.log_uniform(-2.0, 3.0);
            }
        }
    }
    Dense { n, m, h, c, a, b }
}

// ---------------------------------------------------------------------------------------
// the exact reference

#[derive(Clone, Debug)]
struct Reference {
    z: Vec<f64>,
    lambda: Vec<f64>,
    objective: f64,
    active: RowSet,
}

/// Active-set enumeration (see the file header). `tol` is the relative tolerance of the
/// sign and feasibility tests.
fn enumerate(p: &Dense, tol: f64) -> Option<Reference> {
    let (n, m) = (p.n, p.m);
    let h = DMatrix::from_row_slice(n, n, &p.h);
    let a = DMatrix::from_row_slice(m, n, &p.a);
    let mut best: Option<Reference> = None;
    for mask in 0u64..(1u64 << m) {
        let k = mask.count_ones() as usize;
        if k > n {
            continue;
        }
        let rows: Vec<usize> = (0..m).filter(|i| mask >> i & 1 == 1).collect();
        if k > 0 {
            let mut normalised = DMatrix::zeros(k, n);
            for (r, &i) in rows.iter().enumerate() {
                let norm = a.row(i).norm();
                if norm == 0.0 {
                    break;
                }
                normalised.set_row(r, &(a.row(i) / norm));
            }
            if normalised.svd(false, false).singular_values.min() < 1e-13 {
                continue;
            }
        }
        let mut kkt = DMatrix::zeros(n + k, n + k);
        let mut rhs = DVector::zeros(n + k);
        kkt.view_mut((0, 0), (n, n)).copy_from(&h);
        for (r, &i) in rows.iter().enumerate() {
            for j in 0..n {
                kkt[(n + r, j)] = a[(i, j)];
                kkt[(j, n + r)] = a[(i, j)];
            }
            rhs[n + r] = p.b[i];
        }
        for j in 0..n {
            rhs[j] = -p.c[j];
        }
        // LU with full pivoting and two steps of iterative refinement
        let lu = kkt.clone().full_piv_lu();
        let Some(mut sol) = lu.solve(&rhs) else {
            continue;
        };
        for _ in 0..2 {
            let residual = &rhs - &kkt * &sol;
            let Some(step) = lu.solve(&residual) else {
                break;
            };
            sol += step;
        }
        let z: Vec<f64> = (0..n).map(|j| sol[j]).collect();
        let force = (&h * DVector::from_column_slice(&z))
            .amax()
            .max(p.c.iter().fold(1.0, |x, v| v.abs().max(x)));
        let mut lambda = vec![0.0; m];
        for (r, &i) in rows.iter().enumerate() {
            lambda[i] = sol[n + r];
        }
        if rows
            .iter()
            .any(|&i| lambda[i] * a.row(i).amax() < -tol * force)
        {
            continue;
        }
        let feasible = (0..m).all(|i| {
            let az: f64 = (0..n).map(|j| a[(i, j)] * z[j]).sum();
            let size = (0..n)
                .map(|j| (a[(i, j)] * z[j]).abs())
                .sum::<f64>()
                .max(p.b[i].abs())
                .max(1.0);
            az - p.b[i] <= tol * size
        });
        if !feasible {
            continue;
        }
        let objective = p.objective(&z);
        if best.as_ref().is_none_or(|b| objective < b.objective) {
            best = Some(Reference {
                z,
                lambda,
                objective,
                active: RowSet::from_bits(mask),
            });
        }
    }
    best
}

/// `Some(true)` feasible with margin, `Some(false)` infeasible with margin, `None` ambiguous.
fn classify(p: &Dense) -> Option<bool> {
    let tight = enumerate(&p.shifted(-1e-6), 1e-9).is_some();
    let loose = enumerate(&p.shifted(1e-6), 1e-9).is_some();
    match (tight, loose) {
        (true, _) => Some(true),
        (false, false) => Some(false),
        (false, true) => None,
    }
}

// ---------------------------------------------------------------------------------------
// checks

#[derive(Default, Debug)]
struct Tally {
    feasible: usize,
    infeasible: usize,
    skipped: usize,
}

/// Solves `p` and checks the outcome against the reference; panics with the problem on a
/// mismatch.
fn check(solver: &mut ClarabelQp, p: &Dense, feasible: bool, tally: &mut Tally) {
    let data = p.to_data();
    let mut z = vec![0.0; p.n];
    let outcome = solver.solve(&data, &mut z);
    if feasible {
        tally.feasible += 1;
        let reference = enumerate(p, 1e-9)
            .unwrap_or_else(|| panic!("reference failed on a feasible problem {p:?}"));
        let report =
            outcome.unwrap_or_else(|e| panic!("{e} on feasible {p:?}, reference {reference:?}"));
        let obj_err =
            (report.objective - reference.objective).abs() / reference.objective.abs().max(1.0);
        assert!(
            obj_err < 1e-8,
            "objective {} vs {} on {p:?}",
            report.objective,
            reference.objective
        );
        // H-norm distance to the (unique) minimiser, relative to the minimiser's size
        let dz: Vec<f64> = z.iter().zip(&reference.z).map(|(x, y)| x - y).collect();
        let zn = reference.z.iter().fold(1.0f64, |acc, v| acc.max(v.abs()));
        let dn = dz.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
        assert!(dn <= 1e-6 * zn, "z {z:?} vs {:?} on {p:?}", reference.z);
        let (violation, row) = data.max_violation(&z).unwrap();
        assert!(
            violation <= 1e-9,
            "row {row} violated by {violation:e} on {p:?}"
        );
        assert!(z.iter().all(|v| v.is_finite()));
        assert!(report.residuals.within(1e-7));
        // the reference's binding rows (positive multiplier) are reported active
        for i in reference.active {
            if reference.lambda[i] * p.row(i).iter().fold(0.0f64, |x, v| x.max(v.abs()))
                > 1e-6 * (1.0 + reference.objective.abs())
            {
                assert!(
                    report.active.contains(i),
                    "row {i} binds in the reference but is not active {report:?} {p:?}"
                );
            }
        }
    } else {
        tally.infeasible += 1;
        match outcome {
            Err(QpError::PrimalInfeasible { rows }) => {
                assert!(!rows.is_empty());
                assert!(rows.bits() >> p.m == 0, "rows {rows} beyond {}", p.m);
                // plausible: the reported rows alone are infeasible (with margin)
                let sub = p.restricted(rows);
                assert!(
                    enumerate(&sub.shifted(1e-9), 1e-9).is_none(),
                    "reported rows {rows} are feasible on their own: {p:?}"
                );
                assert!(z.iter().all(|v| *v == 0.0), "z written on error");
            }
            other => panic!("infeasible problem gave {other:?}: {p:?}"),
        }
    }
}

// ---------------------------------------------------------------------------------------
// tests against the reference

#[test]
fn reference_uav_problems_match_the_enumeration() {
    let mut rng = Rng(7);
    let mut solver = ClarabelQp::new(3, 5, QpSettings::default()).unwrap();
    let mut tally = Tally::default();
    for _ in 0..3000 {
        let p = reference_problem(&mut rng);
        let margin = reference_margin(&p);
        if margin.abs() < 1e-6 {
            tally.skipped += 1;
            continue;
        }
        check(&mut solver, &p, margin > 0.0, &mut tally);
    }
    assert!(tally.feasible > 1500 && tally.infeasible > 300, "{tally:?}");
}

#[test]
fn generic_feasible_problems_match_the_enumeration() {
    let mut rng = Rng(11);
    let mut tally = Tally::default();
    for _ in 0..1500 {
        let p = generic_problem(&mut rng, Kind::Feasible);
        let mut solver = ClarabelQp::new(p.n, p.m, QpSettings::default()).unwrap();
        check(&mut solver, &p, true, &mut tally);
    }
    assert_eq!(tally.feasible, 1500);
}

#[test]
fn generic_infeasible_problems_are_certified() {
    let mut rng = Rng(13);
    let mut tally = Tally::default();
    for _ in 0..1000 {
        let p = generic_problem(&mut rng, Kind::Infeasible);
        assert!(
            enumerate(&p.shifted(1e-9), 1e-9).is_none(),
            "construction is feasible: {p:?}"
        );
        let mut solver = ClarabelQp::new(p.n, p.m, QpSettings::default()).unwrap();
        check(&mut solver, &p, false, &mut tally);
    }
    assert_eq!(tally.infeasible, 1000);
}

#[test]
fn generic_random_problems_match_the_classification() {
    let mut rng = Rng(17);
    let mut tally = Tally::default();
    for _ in 0..1500 {
        let p = generic_problem(&mut rng, Kind::Random);
        let Some(feasible) = classify(&p) else {
            tally.skipped += 1;
            continue;
        };
        let mut solver = ClarabelQp::new(p.n, p.m, QpSettings::default()).unwrap();
        check(&mut solver, &p, feasible, &mut tally);
    }
    assert!(
        tally.feasible > 200 && tally.infeasible > 200 && tally.skipped < 30,
        "{tally:?}"
    );
}

#[test]
fn multipliers_match_the_reference() {
    let mut rng = Rng(19);
    for _ in 0..300 {
        let p = generic_problem(&mut rng, Kind::Feasible);
        let reference = enumerate(&p, 1e-9).unwrap();
        let mut solver = ClarabelQp::new(p.n, p.m, QpSettings::default()).unwrap();
        let mut z = vec![0.0; p.n];
        solver.solve(&p.to_data(), &mut z).unwrap();
        // unique when the active rows are independent, which the generator makes generic
        for i in 0..p.m {
            let scale = p.row(i).iter().fold(0.0f64, |x, v| x.max(v.abs()));
            let force = 1.0
                + reference
                    .lambda
                    .iter()
                    .enumerate()
                    .map(|(k, l)| l.abs() * p.row(k).iter().fold(0.0f64, |x, v| x.max(v.abs())))
                    .sum::<f64>();
            let err = (solver.multipliers()[i] - reference.lambda[i]).abs() * scale / force;
            assert!(
                err < 1e-6,
                "lambda_{i}: {} vs {} on {p:?}",
                solver.multipliers()[i],
                reference.lambda[i]
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// interface behaviour

fn clf_problem() -> QpData {
    // min 1/2 (u^2 + 0.01 delta^2)  s.t.  -u <= -1,  u - delta <= -3
    let mut d = QpData::new(2, 3).unwrap();
    d.set_hessian_diagonal(&[1.0, 0.01]).unwrap();
    d.set_row(0, &[-1.0, 0.0], -1.0).unwrap();
    d.set_row(1, &[1.0, -1.0], -3.0).unwrap();
    d
}

#[test]
fn disabled_rows_are_ignored_and_zero_rows_checked() {
    let mut solver = ClarabelQp::new(2, 3, QpSettings::default()).unwrap();
    let mut d = clf_problem();
    let mut z = [0.0; 2];
    // row 2 starts switched off (b = +inf)
    let r = solver.solve(&d, &mut z).unwrap();
    assert!(
        (z[0] - 1.0).abs() < 1e-12 && (z[1] - 4.0).abs() < 1e-12,
        "{z:?}"
    );
    assert_eq!(r.active, RowSet::from_bits(0b011));
    assert_eq!(solver.multipliers()[2], 0.0);
    // an enabled zero row with b >= 0 holds trivially
    d.set_row(2, &[0.0, 0.0], 0.0).unwrap();
    solver.solve(&d, &mut z).unwrap();
    assert!((z[0] - 1.0).abs() < 1e-12);
    // with b < 0 it is infeasible on its own
    d.bounds_mut()[2] = -1e-3;
    let before = z;
    assert_eq!(
        solver.solve(&d, &mut z),
        Err(QpError::PrimalInfeasible {
            rows: RowSet::from_bits(0b100)
        })
    );
    assert_eq!(z, before, "z changed on error");
    // an input bound u <= 0.5 conflicts with the barrier u >= 1
    d.set_row(2, &[1.0, 0.0], 0.5).unwrap();
    assert_eq!(
        solver.solve(&d, &mut z),
        Err(QpError::PrimalInfeasible {
            rows: RowSet::from_bits(0b101)
        })
    );
    d.disable_row(2).unwrap();
    assert!(solver.solve(&d, &mut z).is_ok());
}

#[test]
fn data_errors_are_reported_with_their_location() {
    let mut solver = ClarabelQp::new(2, 3, QpSettings::default()).unwrap();
    let mut z = [0.0; 2];
    let mut d = clf_problem();
    d.constraints_mut()[3] = f64::NAN;
    assert_eq!(
        solver.solve(&d, &mut z),
        Err(QpError::NonFinite {
            field: DataField::Constraints,
            row: 1,
            col: 1
        })
    );
    let mut d = clf_problem();
    d.hessian_mut()[1] = 0.5;
    assert_eq!(
        solver.solve(&d, &mut z),
        Err(QpError::AsymmetricHessian { row: 0, col: 1 })
    );
    let d = QpData::new(3, 3).unwrap();
    assert_eq!(
        solver.solve(&d, &mut z),
        Err(QpError::DimensionMismatch {
            what: "QP variables",
            expected: 2,
            found: 3
        })
    );
    let d = clf_problem();
    let mut short = [0.0; 1];
    assert_eq!(
        solver.solve(&d, &mut short),
        Err(QpError::DimensionMismatch {
            what: "z",
            expected: 2,
            found: 1
        })
    );
    assert!(ClarabelQp::new(0, 1, QpSettings::default()).is_err());
    assert!(ClarabelQp::new(1, 65, QpSettings::default()).is_err());
    let bad = QpSettings {
        check_tolerance: 0.0,
        ..QpSettings::default()
    };
    assert!(matches!(
        ClarabelQp::new(1, 1, bad),
        Err(QpError::InvalidParameter {
            name: "check_tolerance",
            ..
        })
    ));
    assert_eq!(solver.dimensions(), (2, 3));
}

#[test]
fn unbounded_problems_are_reported() {
    // min -z0 + 1/2 z1^2  s.t.  z1 <= 1: unbounded along z0
    let mut d = QpData::new(2, 1).unwrap();
    d.set_hessian(1, 1, 1.0).unwrap();
    d.linear_mut()[0] = -1.0;
    d.set_row(0, &[0.0, 1.0], 1.0).unwrap();
    let mut solver = ClarabelQp::new(2, 1, QpSettings::default()).unwrap();
    let mut z = [0.0; 2];
    assert_eq!(solver.solve(&d, &mut z), Err(QpError::Unbounded));
    // bounded once z0 <= 2 is added: an LP direction with H singular, solved at the vertex
    let mut d2 = QpData::new(2, 2).unwrap();
    d2.set_hessian(1, 1, 1.0).unwrap();
    d2.linear_mut().copy_from_slice(&[-1.0, -3.0]);
    d2.set_row(0, &[0.0, 1.0], 1.0).unwrap();
    d2.set_row(1, &[1.0, 0.0], 2.0).unwrap();
    let mut solver = ClarabelQp::new(2, 2, QpSettings::default()).unwrap();
    let r = solver.solve(&d2, &mut z).unwrap();
    assert!(
        (z[0] - 2.0).abs() < 1e-9 && (z[1] - 1.0).abs() < 1e-9,
        "{z:?}"
    );
    assert!((r.objective - (-2.0 - 3.0 + 0.5)).abs() < 1e-9);
    assert!(
        (solver.multipliers()[0] - 2.0).abs() < 1e-9
            && (solver.multipliers()[1] - 1.0).abs() < 1e-9
    );
}

#[test]
fn one_solver_serves_many_steps() {
    // the same solver object across very different scales, compared with a fresh one
    let mut rng = Rng(23);
    let mut reused = ClarabelQp::new(3, 5, QpSettings::default()).unwrap();
    for _ in 0..200 {
        let p = reference_problem(&mut rng);
        let d = p.to_data();
        let mut fresh = ClarabelQp::new(3, 5, QpSettings::default()).unwrap();
        let (mut z1, mut z2) = ([0.0; 3], [0.0; 3]);
        let (o1, o2) = (reused.solve(&d, &mut z1), fresh.solve(&d, &mut z2));
        assert_eq!(o1, o2);
        assert_eq!(z1, z2);
    }
}

#[test]
fn solve_allocates_only_inside_clarabel() {
    // Clarabel's own solve on the same pattern, for comparison
    let p = reference_problem(&mut Rng(29));
    let data = p.to_data();
    let mut solver = ClarabelQp::new(3, 5, QpSettings::default()).unwrap();
    let mut z = [0.0; 3];
    solver.solve(&data, &mut z).unwrap();
    let before = allocations();
    let report = solver.solve(&data, &mut z).unwrap();
    let ours = allocations() - before;
    assert_eq!(report.attempts, 1);

    let pm = CscMatrix::new(
        3,
        3,
        vec![0, 1, 3, 6],
        vec![0, 0, 1, 0, 1, 2],
        vec![1.0, 0.0, 1.0, 0.0, 0.0, 0.01],
    );
    let am = CscMatrix::new(
        5,
        3,
        vec![0, 5, 10, 15],
        (0..3).flat_map(|_| 0..5).collect(),
        vec![0.0; 15],
    );
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .equilibrate_enable(false)
        .direct_solve_method("qdldl".to_string())
        .build()
        .unwrap();
    let mut raw =
        DefaultSolver::new(&pm, &[0.0; 3], &am, &p.b, &[NonnegativeConeT(5)], settings).unwrap();
    let a_cols: Vec<f64> = (0..3)
        .flat_map(|j| (0..5).map(move |i| (j, i)))
        .map(|(j, i)| p.a[i * 3 + j])
        .collect();
    raw.update_A(&a_cols).unwrap();
    raw.solve();
    let before = allocations();
    raw.solve();
    let clarabel = allocations() - before;
    println!("allocations per solve: ClarabelQp {ours}, bare Clarabel {clarabel}");
    assert!(
        ours <= clarabel,
        "ClarabelQp allocated {ours} times, bare Clarabel {clarabel}"
    );

    // the residual check itself allocates nothing
    let before = allocations();
    let r = data.kkt_residuals(&z, solver.multipliers()).unwrap();
    let _ = data.active_rows(&z, 1e-9).unwrap();
    assert_eq!(allocations() - before, 0);
    assert!(r.within(1e-7));
}

// ---------------------------------------------------------------------------------------
// measurements (run with --release -- --ignored --nocapture)

/// Plain Clarabel as it was used before: a fresh solver per problem, default settings
/// (presolve and equilibration on), data passed sparse.
fn fresh_default_clarabel(p: &Dense) -> SolverStatus {
    let hu: Vec<Vec<f64>> = (0..p.n)
        .map(|i| {
            (0..p.n)
                .map(|j| if j >= i { p.h[i * p.n + j] } else { 0.0 })
                .collect()
        })
        .collect();
    let ar: Vec<Vec<f64>> = (0..p.m).map(|i| p.row(i).to_vec()).collect();
    let pm = CscMatrix::from(hu.iter().map(|r| r.iter()));
    let am = CscMatrix::from(ar.iter().map(|r| r.iter()));
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .unwrap();
    let mut s =
        DefaultSolver::new(&pm, &p.c, &am, &p.b, &[NonnegativeConeT(p.m)], settings).unwrap();
    s.solve();
    s.solution.status
}

#[test]
#[ignore = "measurement: run with --release --ignored --nocapture"]
fn measure_false_failure_rates() {
    let count = |label: &str, problems: &mut dyn Iterator<Item = (Dense, bool)>| {
        let (mut feasible, mut infeasible) = (0usize, 0usize);
        let (mut plain_bad, mut ours_bad) = (0usize, 0usize);
        let mut plain_status = std::collections::BTreeMap::<String, usize>::new();
        for (p, is_feasible) in problems {
            let status = fresh_default_clarabel(&p);
            let mut solver = ClarabelQp::new(p.n, p.m, QpSettings::default()).unwrap();
            let mut z = vec![0.0; p.n];
            let outcome = solver.solve(&p.to_data(), &mut z);
            if is_feasible {
                feasible += 1;
                if status != SolverStatus::Solved {
                    plain_bad += 1;
                    *plain_status.entry(format!("{status:?}")).or_default() += 1;
                }
                let ok = outcome.is_ok() && {
                    let r = enumerate(&p, 1e-9).unwrap_or_else(|| {
                        panic!("reference failed on {p:?} solved {z:?} {outcome:?}")
                    });
                    let obj = p.objective(&z);
                    (obj - r.objective).abs() <= 1e-8 * r.objective.abs().max(1.0)
                };
                if !ok && ours_bad < 20 {
                    println!("  wrong on feasible: {outcome:?} {p:?}");
                }
                ours_bad += usize::from(!ok);
            } else {
                infeasible += 1;
                if status != SolverStatus::PrimalInfeasible {
                    plain_bad += 1;
                    *plain_status
                        .entry(format!("infeasible reported {status:?}"))
                        .or_default() += 1;
                }
                let ok = matches!(outcome, Err(QpError::PrimalInfeasible { .. }));
                if !ok && ours_bad < 20 {
                    println!("  wrong on infeasible: {outcome:?} {p:?}");
                }
                ours_bad += usize::from(!ok);
            }
        }
        let total = (feasible + infeasible) as f64;
        println!(
            "{label}: {feasible} feasible, {infeasible} infeasible\n  fresh default Clarabel: {plain_bad} wrong ({:.3}%) {plain_status:?}\n  ClarabelQp: {ours_bad} wrong ({:.3}%)",
            100.0 * plain_bad as f64 / total,
            100.0 * ours_bad as f64 / total
        );
        ours_bad
    };
    let mut bad = 0;
    for (label, near) in [
        ("UAV reference QP, phi_0 uniform in [-50, 3000]", 0.0),
        ("UAV reference QP, half the phi_0 in [-50, 100]", 0.5),
    ] {
        let mut rng = Rng(101);
        let mut reference = std::iter::repeat_with(|| reference_problem_with(&mut rng, near))
            .filter_map(|p| {
                let margin = reference_margin(&p);
                (margin.abs() >= 1e-6).then_some((p, margin > 0.0))
            })
            .take(100_000);
        bad += count(label, &mut reference);
    }
    let mut rng = Rng(103);
    let mut generic = (0..30_000).filter_map(|k| {
        let kind = [Kind::Feasible, Kind::Infeasible, Kind::Random][k % 3];
        let p = generic_problem(&mut rng, kind);
        match kind {
            Kind::Feasible => Some((p, true)),
            Kind::Infeasible => Some((p, false)),
            Kind::Random => classify(&p).map(|f| (p, f)),
        }
    });
    let bad_generic = count("generic 1-6 inputs, 1-8 rows", &mut generic);
    assert_eq!(bad + bad_generic, 0);
}

#[test]
#[ignore = "measurement: run with --release --ignored --nocapture"]
fn measure_solve_time() {
    let mut rng = Rng(107);
    let problems: Vec<QpData> = std::iter::repeat_with(|| reference_problem(&mut rng))
        .filter(|p| reference_margin(p) > 1e-6)
        .take(2000)
        .map(|p| p.to_data())
        .collect();
    let mut solver = ClarabelQp::new(3, 5, QpSettings::default()).unwrap();
    let mut z = [0.0; 3];
    for d in &problems {
        solver.solve(d, &mut z).unwrap();
    }
    let rounds = 5;
    let start = std::time::Instant::now();
    let mut iterations = 0u64;
    for _ in 0..rounds {
        for d in &problems {
            iterations += u64::from(solver.solve(d, &mut z).unwrap().iterations);
        }
    }
    let per_solve = start.elapsed().as_secs_f64() / (rounds * problems.len()) as f64;
    let unpolished = QpSettings::default().with_polish(false);
    let mut plain = ClarabelQp::new(3, 5, unpolished).unwrap();
    let start = std::time::Instant::now();
    let mut solved = 0;
    for d in &problems {
        solved += usize::from(plain.solve(d, &mut z).is_ok());
    }
    let per_unpolished = start.elapsed().as_secs_f64() / problems.len() as f64;
    // bare Clarabel for comparison: built fresh each time with default settings
    let mut rng = Rng(107);
    let fresh: Vec<Dense> = std::iter::repeat_with(|| reference_problem(&mut rng))
        .filter(|p| reference_margin(p) > 1e-6)
        .take(2000)
        .collect();
    let start = std::time::Instant::now();
    for p in &fresh {
        let _ = fresh_default_clarabel(p);
    }
    let per_fresh = start.elapsed().as_secs_f64() / fresh.len() as f64;
    // bare Clarabel built once and updated (the data unscaled, our settings): the IPM's share
    let pm = CscMatrix::new(
        3,
        3,
        vec![0, 1, 3, 6],
        vec![0, 0, 1, 0, 1, 2],
        vec![1.0, 0.0, 1.0, 0.0, 0.0, 0.01],
    );
    let am = CscMatrix::new(
        5,
        3,
        vec![0, 5, 10, 15],
        (0..3).flat_map(|_| 0..5).collect(),
        vec![0.0; 15],
    );
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .equilibrate_enable(false)
        .direct_solve_method("qdldl".to_string())
        .build()
        .unwrap();
    let mut raw = DefaultSolver::new(
        &pm,
        &[0.0; 3],
        &am,
        &[1.0; 5],
        &[NonnegativeConeT(5)],
        settings,
    )
    .unwrap();
    let start = std::time::Instant::now();
    for p in &fresh {
        let a_cols: Vec<f64> = (0..3)
            .flat_map(|j| (0..5).map(move |i| (j, i)))
            .map(|(j, i)| p.a[i * 3 + j])
            .collect();
        raw.update_A(&a_cols).unwrap();
        raw.update_b(&p.b).unwrap();
        raw.solve();
    }
    let per_updated = start.elapsed().as_secs_f64() / fresh.len() as f64;
    println!(
        "reference QP (3 variables, 5 rows): {:.1} us per solve, {:.1} interior-point iterations on average; without polish {:.1} us ({solved}/{} accepted); bare Clarabel built fresh per solve {:.1} us, built once and updated {:.1} us",
        per_solve * 1e6,
        iterations as f64 / (rounds * problems.len()) as f64,
        per_unpolished * 1e6,
        problems.len(),
        per_fresh * 1e6,
        per_updated * 1e6
    );
}

/// What each Clarabel setting does on its own (fresh solver per problem, as before) against
/// the parts of `ClarabelQp`, on 20 000 reference states with `phi_0` uniform.
#[test]
#[ignore = "measurement: run with --release --ignored --nocapture"]
fn measure_settings_ablation() {
    let quiet = || {
        let mut b = DefaultSettingsBuilder::default();
        b.verbose(false);
        b
    };
    let variants = [
        ("default", quiet().build().unwrap()),
        (
            "tol 1e-10",
            quiet()
                .tol_gap_abs(1e-10)
                .tol_gap_rel(1e-10)
                .tol_feas(1e-10)
                .tol_infeas_abs(1e-10)
                .tol_infeas_rel(1e-10)
                .build()
                .unwrap(),
        ),
        ("max_iter 1000", quiet().max_iter(1000).build().unwrap()),
        (
            "static reg 1e-7",
            quiet()
                .static_regularization_constant(1e-7)
                .build()
                .unwrap(),
        ),
        (
            "dynamic reg off",
            quiet()
                .dynamic_regularization_enable(false)
                .build()
                .unwrap(),
        ),
        (
            "equilibration off",
            quiet().equilibrate_enable(false).build().unwrap(),
        ),
        (
            "equil 50 iters, [1e-8,1e8]",
            quiet()
                .equilibrate_max_iter(50)
                .equilibrate_min_scaling(1e-8)
                .equilibrate_max_scaling(1e8)
                .build()
                .unwrap(),
        ),
        (
            "infeas tol 1e-12",
            quiet()
                .tol_infeas_abs(1e-12)
                .tol_infeas_rel(1e-12)
                .build()
                .unwrap(),
        ),
    ];
    let mut rng = Rng(101);
    let problems: Vec<(Dense, bool)> =
        std::iter::repeat_with(|| reference_problem_with(&mut rng, 0.0))
            .filter_map(|p| {
                let margin = reference_margin(&p);
                (margin.abs() >= 1e-6).then_some((p, margin > 0.0))
            })
            .take(20_000)
            .collect();
    for (label, settings) in &variants {
        let mut bad = 0;
        let mut almost = 0;
        for (p, feasible) in &problems {
            let hu: Vec<Vec<f64>> = (0..p.n)
                .map(|i| {
                    (0..p.n)
                        .map(|j| if j >= i { p.h[i * p.n + j] } else { 0.0 })
                        .collect()
                })
                .collect();
            let ar: Vec<Vec<f64>> = (0..p.m).map(|i| p.row(i).to_vec()).collect();
            let pm = CscMatrix::from(hu.iter().map(|r| r.iter()));
            let am = CscMatrix::from(ar.iter().map(|r| r.iter()));
            let mut s = DefaultSolver::new(
                &pm,
                &p.c,
                &am,
                &p.b,
                &[NonnegativeConeT(p.m)],
                settings.clone(),
            )
            .unwrap();
            s.solve();
            let st = s.solution.status;
            let ok = if *feasible {
                st == SolverStatus::Solved || st == SolverStatus::AlmostSolved
            } else {
                st == SolverStatus::PrimalInfeasible
            };
            almost += usize::from(st == SolverStatus::AlmostSolved);
            bad += usize::from(!ok);
        }
        println!(
            "{label}: {bad} wrong of {} ({:.3}%), AlmostSolved {almost}",
            problems.len(),
            100.0 * bad as f64 / problems.len() as f64
        );
    }
    for (label, settings) in [
        (
            "ClarabelQp scaling only (no polish, 1 attempt)",
            QpSettings::default()
                .with_polish(false)
                .with_max_attempts(1)
                .unwrap(),
        ),
        (
            "ClarabelQp scaling + polish, 1 attempt",
            QpSettings::default().with_max_attempts(1).unwrap(),
        ),
        (
            "ClarabelQp no Ruiz, polish, 4 attempts",
            QpSettings::default().with_equilibration_iterations(0),
        ),
        ("ClarabelQp default", QpSettings::default()),
    ] {
        let mut bad = 0;
        let mut retried = 0;
        for (p, feasible) in &problems {
            let mut solver = ClarabelQp::new(3, 5, settings).unwrap();
            let mut z = [0.0; 3];
            let out = solver.solve(&p.to_data(), &mut z);
            if let Ok(r) = &out {
                retried += usize::from(r.attempts > 1);
            }
            let ok = if *feasible {
                out.is_ok()
            } else {
                matches!(out, Err(QpError::PrimalInfeasible { .. }))
            };
            bad += usize::from(!ok);
        }
        println!(
            "{label}: {bad} wrong of {} ({:.3}%), retried {retried}",
            problems.len(),
            100.0 * bad as f64 / problems.len() as f64
        );
        if label == "ClarabelQp default" {
            assert_eq!(bad, 0);
        }
    }
}
