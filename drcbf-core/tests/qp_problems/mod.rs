//! Problem families and the exact reference shared by the QP back-end tests: a seeded
//! generator, dense problems (generic, reference UAV-like), and the enumeration of active
//! sets with its feasibility classification.
#![allow(dead_code, clippy::needless_range_loop)]

use drcbf_core::decide::qp::{QpData, RowSet};
use nalgebra::{DMatrix, DVector};

// ---------------------------------------------------------------------------------------
// random numbers

/// SplitMix64: small and seeded, so every run sees the same problems.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    pub fn sign(&mut self) -> f64 {
        if self.next_u64() & 1 == 0 { 1.0 } else { -1.0 }
    }
    /// `10^U(lo, hi)`.
    pub fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        10f64.powf(self.uniform(lo, hi))
    }
    /// Uniform in `lo..=hi`.
    pub fn range(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as usize
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

// ---------------------------------------------------------------------------------------
// problems

/// `min 1/2 z'Hz + c'z  s.t.  A z <= b`, row-major.
#[derive(Clone, Debug)]
pub struct Dense {
    pub n: usize,
    pub m: usize,
    pub h: Vec<f64>,
    pub c: Vec<f64>,
    pub a: Vec<f64>,
    pub b: Vec<f64>,
}

impl Dense {
    pub fn to_data(&self) -> QpData {
        let mut d = QpData::new(self.n, self.m).unwrap();
        d.hessian_mut().copy_from_slice(&self.h);
        d.linear_mut().copy_from_slice(&self.c);
        d.constraints_mut().copy_from_slice(&self.a);
        d.bounds_mut().copy_from_slice(&self.b);
        d
    }
    pub fn row(&self, i: usize) -> &[f64] {
        &self.a[i * self.n..(i + 1) * self.n]
    }
    pub fn objective(&self, z: &[f64]) -> f64 {
        let n = self.n;
        (0..n)
            .map(|i| {
                z[i] * (0.5 * (0..n).map(|j| self.h[i * n + j] * z[j]).sum::<f64>() + self.c[i])
            })
            .sum()
    }
    /// The same problem restricted to `rows`.
    pub fn restricted(&self, rows: RowSet) -> Dense {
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
    pub fn shifted(&self, t: f64) -> Dense {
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

/// The UAV reference QP of the paper's Section IV at a random state: `z = (u_psi, u_theta, delta)`,
/// `H = diag(1, 1, 0.01)`, four barrier rows `-(phi_1 u) <= phi_0 - mu` with
/// `phi_1 = (+-15 sin psi, 0)` or `(+-15 cos psi, 0)`, and the CLF row
/// `[phi_1^V, -1] z <= rhs` with gains up to 1e4 and right-hand sides from -1e7 to 1e5.
pub fn reference_problem(rng: &mut Rng) -> Dense {
    reference_problem_with(rng, 0.5)
}

/// As [`reference_problem`], drawing each `phi_0` from `[-50, 100]` (near the boundary) with
/// probability `near`, else from `[-50, 3000]`.
pub fn reference_problem_with(rng: &mut Rng, near: f64) -> Dense {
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
pub fn reference_margin(p: &Dense) -> f64 {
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
pub enum Kind {
    /// Built around a strictly feasible point.
    Feasible,
    /// Built around a Farkas certificate.
    Infeasible,
    /// Random bounds (classify with the reference).
    Random,
}

/// The feasibility of a problem of `kind`: known by construction, or classified by the
/// enumeration (`None`: ambiguous).
pub fn verdict(kind: Kind, p: &Dense) -> Option<bool> {
    match kind {
        Kind::Feasible => Some(true),
        Kind::Infeasible => Some(false),
        Kind::Random => classify(p),
    }
}

/// A generic random QP with 1-6 inputs (plus a CLF-like slack column half the time) and
/// 1-8 rows, entries spread over several orders of magnitude.
pub fn generic_problem(rng: &mut Rng, kind: Kind) -> Dense {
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
pub struct Reference {
    pub z: Vec<f64>,
    pub lambda: Vec<f64>,
    pub objective: f64,
    pub active: RowSet,
}

/// Active-set enumeration (see the file header). `tol` is the relative tolerance of the
/// sign and feasibility tests.
pub fn enumerate(p: &Dense, tol: f64) -> Option<Reference> {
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
                active: RowSet::from_rows(&rows),
            });
        }
    }
    best
}

/// `Some(true)` feasible with margin, `Some(false)` infeasible with margin, `None` ambiguous.
pub fn classify(p: &Dense) -> Option<bool> {
    let tight = enumerate(&p.shifted(-1e-6), 1e-9).is_some();
    let loose = enumerate(&p.shifted(1e-6), 1e-9).is_some();
    match (tight, loose) {
        (true, _) => Some(true),
        (false, false) => Some(false),
        (false, true) => None,
    }
}
