//! An exact dense dual active-set back-end of [`QpSolver`] (Goldfarb–Idnani), for small
//! strictly convex problems.
//!
//! # Problem
//!
//! ```text
//! min over z in R^n   1/2 z^T H z + c^T z      s.t.   A z <= b,      A in R^{m x n},
//! ```
//!
//! with `H` symmetric positive definite (anything else is refused with
//! [`QpError::HessianNotPositiveDefinite`]), rows with `b_i = +inf` switched off, and a few
//! variables and up to [`MAX_ROWS`] rows (the DRCBF QP has `n = inputs + 1` and one row per
//! barrier, CLF and input bound).
//!
//! # Method
//!
//! With the Cholesky factor `H = L L^T`, the change of variables `x = L^T z` turns the
//! problem into the projection of `x_0 = -L^{-1} c` onto the polyhedron `M x <= b`, where
//! row `i` of `M` is `m_i = L^{-1} a_i`:
//!
//! ```text
//! min 1/2 |x - x_0|^2   s.t.   m_i^T x <= b_i,     and    H z + c + A^T lambda = L (x - x_0 + M^T lambda).
//! ```
//!
//! The dual active-set method of Goldfarb and Idnani (Math. Programming 27, 1983) keeps a
//! working set `W` of rows with linearly independent normals, the point `x` that minimises
//! the cost on `{m_i^T x = b_i, i in W}` and multipliers `lambda_W >= 0` with
//! `x - x_0 + M_W^T lambda_W = 0`: a dual feasible pair. Each iteration takes the most
//! violated row `p` (largest distance `(m_p^T x - b_p) / |m_p|`, the lowest index among
//! equals) and raises its multiplier `t`, moving
//!
//! ```text
//! x <- x - t s,    lambda_W <- lambda_W - t r,    s = (I - P_W) m_p,    r = (M_W M_W^T)^{-1} M_W m_p,
//! ```
//!
//! (`P_W` the orthogonal projector onto the span of the working normals) until either row
//! `p` holds (a *full step*, `t = (m_p^T x - b_p) / |s|^2`; `p` joins `W`) or a working
//! multiplier reaches zero first (a *partial step*, `t = min lambda_j / r_j` over `r_j > 0`,
//! the lowest index among equals; that row leaves `W` and the step is resumed). The
//! orthonormal basis `Q` and triangle `R` of `M_W^T = Q R` are recomputed by Gram–Schmidt
//! with reorthogonalisation whenever `W` changes (at most `n` columns of length `n`).
//!
//! # Termination
//!
//! Every full step raises the dual objective strictly (the row it adds was violated), and
//! the dual objective is a function of `W`, so no working set is visited twice after a full
//! step; between two full steps there are at most `n` partial steps, each removing a row.
//! Hence the method ends after finitely many iterations in exact arithmetic. In floating
//! point a row counts as violated only beyond `1e-3` of the acceptance tolerance (relative,
//! as in [`super::KktResiduals::primal`]), a normal counts as dependent on the working ones when
//! the part of it outside their span is below `1e-10` of its length, a violated row that
//! is dependent on the working rows, cannot displace one of them and admits no verified
//! certificate (its violation is rounding, as when more than `n` rows pass through one
//! vertex) is set aside for the rest of the solve and left to the final check, and the
//! number of iterations (rows added plus rows dropped) is bounded by
//! [`QpSettings::max_iterations`]; past the bound the solve ends with
//! [`QpError::NumericalFailure`], never with an unchecked point.
//!
//! # Warm start
//!
//! Each successful solve remembers its working set. The next solve starts from it: the
//! point and multipliers of that set are one equality-constrained solve; rows whose
//! multiplier comes out negative are dropped (the most negative first) and the solve is
//! repeated, which leaves a dual feasible pair the method continues from. When the old set
//! is still optimal the solve costs one such KKT solve, one pass over the rows, and the
//! final check.
//!
//! # Exactness
//!
//! On exit the point and multipliers are recomputed from the final working set, mapped back
//! (`z = L^{-T} x`), and checked with [`QpData::kkt_residuals`] against the caller's data;
//! only a pair that [`QpSettings::accepts`] is returned. If the first pair fails, one step
//! of iterative refinement on the working set's KKT system (residuals in the caller's
//! units) and a least-norm correction of `z` onto the working rows are tried; the result is
//! returned only if it passes (reported with `polished = true`), else
//! [`QpError::NumericalFailure`].
//!
//! # Infeasibility
//!
//! When the violated row `p` lies in the span of the working normals (`s = 0`) and no
//! working multiplier can decrease (`r <= 0`), then `m_p = M_W^T r`, and `y_p = 1`,
//! `y_W = -r` satisfy `y >= 0`, `A^T y = L (m_p - M_W^T r) = 0` and
//! `b^T y = b_p - r^T b_W = b_p - m_p^T x < 0`: a Farkas certificate, so `A z <= b` has no
//! solution. It is recomputed in the caller's units on `p` and the rows with `r_j < 0` (the
//! weights of the normalised rows that cancel row `p`, by least squares); entries below
//! `1e-6`, `1e-9`, `1e-12` of the largest are dropped in turn (the smallest support first)
//! and the certificate recomputed on the support `S` that remains, until one is
//! verified: `y > 0`, `|A_S^T y|_inf <= 1e-10 sum_i y_i` and
//! `-b_S^T y > 1e-10 sum_i |b_i y_i|` (rows normalised). Because the rows of `S \ {p}` are
//! linearly independent, the null space of `A_S^T` is one-dimensional and `y` is positive on
//! all of `S`; every proper subset of `S` has linearly independent rows and is therefore
//! feasible. `S` is thus an irreducible infeasible subsystem, reported as
//! [`QpError::PrimalInfeasible`]. When rounding hides the dependence, the method instead
//! runs off along the dual ray, its multipliers growing without bound, and the final pair
//! fails the check; the multipliers, scaled, then approximate a certificate, which is
//! recomputed and verified the same way on their support (the row with the largest
//! normalised multiplier in the place of `p`). An enabled all-zero row with `b_i < 0` is
//! reported on its own. Without a verified certificate the solve ends in the final check:
//! with the solution if it passes, else with [`QpError::NumericalFailure`]. (Rarely, a
//! conflict between a row with a tiny normal and two nearly opposite large ones is not
//! certified and ends in that failure: 1 in 10^5 of the planted conflicts of
//! `tests/qp_dense.rs`, whose entries span six orders of magnitude.)
//!
//! # Allocation
//!
//! All workspace is allocated in [`DenseQp::new`]; [`QpSolver::solve`] allocates nothing.
//!
//! ```
//! use drcbf_core::decide::qp::{QpData, QpError, QpSettings, QpSolver, RowSet, dense::DenseQp};
//! // min 1/2 (u^2 + 0.01 delta^2)  s.t.  -u <= -1 (a barrier),  u - delta <= -3 (a CLF row)
//! let mut data = QpData::new(2, 3)?;
//! data.set_hessian_diagonal(&[1.0, 0.01])?;
//! data.set_row(0, &[-1.0, 0.0], -1.0)?;
//! data.set_row(1, &[1.0, -1.0], -3.0)?;
//! let mut solver = DenseQp::new(2, 3, QpSettings::default())?;
//! let mut z = [0.0; 2];
//! let report = solver.solve(&data, &mut z)?;
//! // both rows bind: u = 1, delta = 4, multipliers (1.04, 0.04)
//! assert!((z[0] - 1.0).abs() < 1e-12 && (z[1] - 4.0).abs() < 1e-12);
//! assert_eq!(report.active, RowSet::from_rows(&[0, 1]));
//! assert!((solver.multipliers()[0] - 1.04).abs() < 1e-12);
//! // the next solve starts from rows {0, 1}: still optimal, no active-set change
//! data.bounds_mut()[0] = -1.1;
//! assert_eq!(solver.solve(&data, &mut z)?.iterations, 0);
//! // an input bound u <= 0.5 contradicts the barrier u >= 1.1
//! data.set_row(2, &[1.0, 0.0], 0.5)?;
//! assert_eq!(
//!     solver.solve(&data, &mut z),
//!     Err(QpError::PrimalInfeasible { rows: RowSet::from_rows(&[0, 2]) })
//! );
//! # Ok::<(), QpError>(())
//! ```

use super::{MAX_ROWS, QpData, QpError, QpReport, QpSettings, QpSolver, RowSet, SolutionCheck};

/// A normal is dependent on the working normals when the part of it outside their span is
/// below this fraction of its length.
const DEPENDENCE_TOL: f64 = 1e-10;
/// A row counts as violated when its relative violation exceeds this fraction of the
/// settings' `feasibility_tolerance`.
const ADD_FRACTION: f64 = 1e-3;
/// A verified certificate has `-b^T y > CERTIFICATE_TOL sum |b_i y_i|` and
/// `|A^T y|_inf <= CERTIFICATE_TOL sum y_i` (rows normalised).
const CERTIFICATE_TOL: f64 = 1e-10;
/// Entries of a certificate below these fractions of its largest are dropped, tried in
/// turn (the smallest support first).
const SUPPORT_TOLS: [f64; 4] = [1e-6, 1e-9, 1e-12, 0.0];
/// A Cholesky pivot at or below this fraction of the largest diagonal entry of `H` means
/// `H` is not (numerically) positive definite.
const PIVOT_TOL: f64 = 1e-14;

/// A dense strictly convex QP solved by the Goldfarb–Idnani dual active-set method, built
/// once for `n_vars` variables and `n_rows` rows (see the [module documentation](self)).
#[derive(Clone, Debug)]
pub struct DenseQp {
    n: usize,
    m: usize,
    settings: QpSettings,
    enabled: RowSet,
    /// Working set of the last successful solve (the next solve's start).
    warm: RowSet,
    /// Cholesky factor `L` of `H`.
    chol: Cholesky,
    /// Transformed rows `m_i = L^{-1} a_i`, row-major `m x n`.
    rows: Vec<f64>,
    /// `|m_i|_2`.
    row_norm: Vec<f64>,
    /// Unconstrained minimiser `x_0 = -L^{-1} c`.
    x0: Vec<f64>,
    /// Current point in transformed and in original coordinates.
    x: Vec<f64>,
    z: Vec<f64>,
    /// Multipliers by row (zero off the working set).
    lambda: Vec<f64>,
    /// Working rows in order, `work[..k]`, and `M_W^T = Q R`: `q[t*n..]` is column `t` of
    /// `Q`, `r_tri[s*n + t]` is `R[s][t]` (`s <= t`).
    work: Vec<usize>,
    k: usize,
    q: Vec<f64>,
    r_tri: Vec<f64>,
    /// Scratch vectors of length `n`.
    step: Vec<f64>,
    coef: Vec<f64>,
    dual_step: Vec<f64>,
    scratch: Vec<f64>,
    /// Scratch vectors of length `n`, for the refinement.
    rhs: Vec<f64>,
    dz: Vec<f64>,
    /// Multipliers of the method before the refinement (for the certificate they suggest).
    lambda_unrefined: Vec<f64>,
    /// Multipliers of the last successful solve.
    multipliers: Vec<f64>,
    /// Certificate weights by row, for the choice of its support.
    weights: Vec<f64>,
}

impl DenseQp {
    /// Builds the solver (and all workspace) for `n_vars` variables and `n_rows` rows.
    ///
    /// # Errors
    /// [`QpError::UnsupportedSize`] if `n_vars == 0` or `n_rows > MAX_ROWS`;
    /// [`QpError::InvalidParameter`] for bad settings.
    pub fn new(n_vars: usize, n_rows: usize, settings: QpSettings) -> Result<Self, QpError> {
        if n_vars == 0 || n_rows > MAX_ROWS {
            return Err(QpError::UnsupportedSize { n_vars, n_rows });
        }
        settings.validate()?;
        let (n, m) = (n_vars, n_rows);
        Ok(Self {
            n,
            m,
            settings,
            enabled: RowSet::empty(),
            warm: RowSet::empty(),
            chol: Cholesky {
                l: vec![0.0; n * n],
                n,
                diagonal: false,
            },
            rows: vec![0.0; m * n],
            row_norm: vec![0.0; m],
            x0: vec![0.0; n],
            x: vec![0.0; n],
            z: vec![0.0; n],
            lambda: vec![0.0; m],
            work: vec![0; n],
            k: 0,
            q: vec![0.0; n * n],
            r_tri: vec![0.0; n * n],
            step: vec![0.0; n],
            coef: vec![0.0; n],
            dual_step: vec![0.0; n],
            scratch: vec![0.0; n],
            rhs: vec![0.0; n],
            dz: vec![0.0; n],
            lambda_unrefined: vec![0.0; m],
            multipliers: vec![0.0; m],
            weights: vec![0.0; m],
        })
    }

    /// The settings this solver was built with.
    pub fn settings(&self) -> &QpSettings {
        &self.settings
    }

    /// The working set the next solve starts from (the final working set of the last
    /// successful solve, or the one given to [`DenseQp::set_warm_start`]).
    pub fn warm_start(&self) -> RowSet {
        self.warm
    }

    /// Sets the working set the next solve starts from. Any set is valid: rows that are
    /// switched off, dependent on earlier rows of the set, or beyond the problem are skipped
    /// and rows with negative multipliers are dropped, so a guess costs at most a few extra
    /// iterations.
    pub fn set_warm_start(&mut self, rows: RowSet) {
        self.warm = rows.intersection(RowSet::first(self.m));
    }

    /// Forgets the warm start: the next solve starts from the unconstrained minimiser.
    pub fn reset_warm_start(&mut self) {
        self.warm = RowSet::empty();
    }

    /// Marks the enabled rows; an all-zero row with a negative bound is infeasible alone.
    fn classify_rows(&mut self, data: &QpData) -> Result<(), QpError> {
        let n = self.n;
        self.enabled = RowSet::empty();
        for i in 0..self.m {
            let bi = data.bounds()[i];
            if !bi.is_finite() {
                continue;
            }
            if data.constraints()[i * n..(i + 1) * n]
                .iter()
                .all(|v| *v == 0.0)
            {
                if bi < 0.0 {
                    return Err(QpError::PrimalInfeasible {
                        rows: RowSet::single(i),
                    });
                }
                continue;
            }
            self.enabled.insert(i);
        }
        Ok(())
    }

    /// `H = L L^T`, `x_0 = -L^{-1} c`, `m_i = L^{-1} a_i` for the enabled rows.
    fn factor(&mut self, data: &QpData) -> Result<(), QpError> {
        let n = self.n;
        let h = data.hessian();
        let scale = (0..n).fold(0.0f64, |acc, j| acc.max(h[j * n + j].abs()));
        let l = &mut self.chol.l;
        l.fill(0.0);
        for j in 0..n {
            let mut d = h[j * n + j];
            for p in 0..j {
                d -= l[j * n + p] * l[j * n + p];
            }
            if d.is_nan() || d <= PIVOT_TOL * scale {
                return Err(QpError::HessianNotPositiveDefinite { column: j });
            }
            let d = d.sqrt();
            l[j * n + j] = d;
            for i in (j + 1)..n {
                let mut v = h[i * n + j];
                for p in 0..j {
                    v -= l[i * n + p] * l[j * n + p];
                }
                l[i * n + j] = v / d;
            }
        }
        self.chol.diagonal = (0..n).all(|i| (0..i).all(|p| l[i * n + p] == 0.0));
        self.x0.copy_from_slice(data.linear());
        self.chol.forward(&mut self.x0);
        self.x0.iter_mut().for_each(|v| *v = -*v);
        for i in self.enabled {
            self.transform_row(data, i);
        }
        Ok(())
    }

    /// `m_i = L^{-1} a_i` and its length.
    fn transform_row(&mut self, data: &QpData, i: usize) {
        let n = self.n;
        let row = &mut self.rows[i * n..(i + 1) * n];
        self.chol
            .forward_from(&data.constraints()[i * n..(i + 1) * n], row);
        self.row_norm[i] = norm2(row);
    }

    /// Orthogonalises the transformed row `i` against `Q[..k]` (twice): the coefficients go
    /// to `coef[..k]`, the remainder to `step`. Returns whether row `i` is independent of
    /// the working rows (never when there are already `n` of them).
    fn split_row(&mut self, i: usize) -> bool {
        let (n, k) = (self.n, self.k);
        let v = &self.rows[i * n..(i + 1) * n];
        self.step.copy_from_slice(v);
        let coef = &mut self.coef[..k];
        coef.fill(0.0);
        for _ in 0..2 {
            for (q, c) in self.q[..k * n].chunks_exact(n).zip(coef.iter_mut()) {
                let dot = dot(q, &self.step);
                *c += dot;
                self.step
                    .iter_mut()
                    .zip(q)
                    .for_each(|(s, qj)| *s -= dot * qj);
            }
        }
        // n working rows span everything: a further row is dependent whatever rounding says
        k < self.n && norm2(&self.step) > DEPENDENCE_TOL * self.row_norm[i]
    }

    /// Appends row `i` to the working set from the split just computed by
    /// [`DenseQp::split_row`] (which must have returned true).
    fn push_row(&mut self, i: usize) {
        let (n, k) = (self.n, self.k);
        let norm = norm2(&self.step);
        for s in 0..k {
            self.r_tri[s * n + k] = self.coef[s];
        }
        self.r_tri[k * n + k] = norm;
        let q = &mut self.q[k * n..(k + 1) * n];
        q.iter_mut()
            .zip(&self.step)
            .for_each(|(qj, s)| *qj = s / norm);
        self.work[k] = i;
        self.k += 1;
    }

    /// Removes working row number `t` and refactors the rest.
    fn drop_row(&mut self, t: usize) {
        let k = self.k;
        self.work.copy_within(t + 1..k, t);
        self.k = 0;
        for s in 0..k - 1 {
            let i = self.work[s];
            // The remaining rows stay independent; a row that no longer passes the test
            // (rounding at the threshold) is dropped from the working set as well.
            if self.split_row(i) {
                self.push_row(i);
            } else {
                self.lambda[i] = 0.0;
            }
        }
    }

    /// The point and multipliers of the working set: `x = argmin |x - x_0|` on
    /// `{M_W x = b_W}` and `lambda_W` with `x - x_0 + M_W^T lambda_W = 0`, through
    /// `x = x_0 + Q (R^{-T} b_W - Q^T x_0)`, `lambda_W = R^{-1} (Q^T x_0 - R^{-T} b_W)`.
    fn solve_working_set(&mut self, data: &QpData) {
        let b = data.bounds();
        for t in 0..self.k {
            self.scratch[t] = b[self.work[t]];
        }
        let (x0, x) = (&self.x0, &mut self.x);
        x.copy_from_slice(x0);
        project(
            &self.q,
            &self.r_tri,
            self.n,
            self.k,
            x,
            &mut self.scratch,
            &mut self.coef,
        );
        self.lambda.fill(0.0);
        for t in 0..self.k {
            self.lambda[self.work[t]] = self.coef[t];
        }
    }

    /// `z = L^{-T} x`.
    fn update_original(&mut self) {
        self.z.copy_from_slice(&self.x);
        self.chol.backward_transposed(&mut self.z);
    }

    /// The most violated enabled row outside the working set (largest distance in the
    /// `H` metric among rows whose relative violation exceeds the addition threshold).
    fn most_violated(&self, data: &QpData, skip: RowSet) -> Option<usize> {
        let n = self.n;
        let (a, b) = (data.constraints(), data.bounds());
        let threshold = ADD_FRACTION * self.settings.feasibility_tolerance;
        let in_work: RowSet = self.work[..self.k]
            .iter()
            .copied()
            .collect::<RowSet>()
            .union(skip);
        let mut best: Option<(usize, f64)> = None;
        for i in self.enabled.difference(in_work) {
            let row = &a[i * n..(i + 1) * n];
            let (mut az, mut size) = (0.0, 0.0);
            for (aj, zj) in row.iter().zip(&self.z) {
                az += aj * zj;
                size += (aj * zj).abs();
            }
            let violation = az - b[i];
            let scale = 1.0f64.max(b[i].abs()).max(size);
            if violation > threshold * scale {
                let distance = violation / self.row_norm[i];
                if best.is_none_or(|(_, d)| distance > d) {
                    best = Some((i, distance));
                }
            }
        }
        best.map(|(i, _)| i)
    }

    /// Starts from the working set `rows`: adds its independent enabled rows, then drops
    /// the most negative multiplier until all are non-negative. Returns the rows dropped.
    fn start_from(&mut self, data: &QpData, rows: RowSet) -> u32 {
        self.k = 0;
        for i in rows.intersection(self.enabled) {
            if self.k < self.n && self.split_row(i) {
                self.push_row(i);
            }
        }
        let mut dropped = 0;
        loop {
            self.solve_working_set(data);
            let mut worst: Option<usize> = None;
            for t in 0..self.k {
                let l = self.lambda[self.work[t]];
                if l < 0.0 && worst.is_none_or(|w| l < self.lambda[self.work[w]]) {
                    worst = Some(t);
                }
            }
            match worst {
                Some(t) => {
                    self.drop_row(t);
                    dropped += 1;
                }
                None => return dropped,
            }
        }
    }

    /// The Goldfarb–Idnani iterations from the current dual feasible pair. Returns the
    /// iterations made (rows added plus rows dropped), counting on from `iterations`, and
    /// whether the working set changed.
    fn iterate(&mut self, data: &QpData, mut iterations: u32) -> Result<(u32, bool), QpError> {
        let n = self.n;
        let b = data.bounds();
        let limit = self.settings.max_iterations;
        let mut changed = false;
        // rows whose violation turned out to be rounding (see below)
        let mut ignored = RowSet::empty();
        loop {
            self.update_original();
            let Some(p) = self.most_violated(data, ignored) else {
                return Ok((iterations, changed));
            };
            changed = true;
            // raise the multiplier of row p until it holds
            loop {
                if iterations >= limit {
                    return Err(QpError::NumericalFailure {
                        status: "active-set iteration limit reached",
                        attempts: 1,
                    });
                }
                let independent = self.split_row(p);
                let k = self.k;
                // r = R^{-1} (Q^T m_p)
                self.dual_step[..k].copy_from_slice(&self.coef[..k]);
                backward(&self.r_tri, n, k, &mut self.dual_step);
                let mp = &self.rows[p * n..(p + 1) * n];
                let violation = dot(mp, &self.x) - b[p];
                let full = if independent {
                    let s2 = dot(&self.step, &self.step);
                    Some(violation.max(0.0) / s2)
                } else {
                    None
                };
                let floor = DEPENDENCE_TOL * self.row_norm[p];
                let mut partial: Option<(usize, f64)> = None;
                for t in 0..k {
                    let rt = self.dual_step[t];
                    let j = self.work[t];
                    if rt * self.row_norm[j] > floor {
                        let ratio = self.lambda[j].max(0.0) / rt;
                        if partial.is_none_or(|(_, best)| ratio < best) {
                            partial = Some((t, ratio));
                        }
                    }
                }
                let (t_step, blocking) = match (full, partial) {
                    (None, None) => {
                        let working: RowSet = self.work[..k].iter().copied().collect();
                        if violation > 0.0 {
                            match self.certify_dependent(data, p) {
                                e @ QpError::PrimalInfeasible { .. } => return Err(e),
                                _ => {
                                    for i in working.union(RowSet::single(p)) {
                                        self.transform_row(data, i);
                                    }
                                }
                            }
                        }
                        // No certificate: the violation is within the rounding of the
                        // dependence (typically several rows through one vertex). Row p
                        // holds as far as the data can tell; the final check judges it.
                        ignored.insert(p);
                        iterations += self.start_from(data, working);
                        break;
                    }
                    (Some(f), Some((t, ratio))) if ratio < f => (ratio, Some(t)),
                    (Some(f), _) => (f, None),
                    (None, Some((t, ratio))) => (ratio, Some(t)),
                };
                if !t_step.is_finite() {
                    return Err(QpError::NumericalFailure {
                        status: "non-finite active-set step",
                        attempts: 1,
                    });
                }
                if independent {
                    for (xj, sj) in self.x.iter_mut().zip(&self.step) {
                        *xj -= t_step * sj;
                    }
                }
                for t in 0..k {
                    let j = self.work[t];
                    self.lambda[j] = (self.lambda[j] - t_step * self.dual_step[t]).max(0.0);
                }
                self.lambda[p] += t_step;
                iterations += 1;
                match blocking {
                    None => {
                        self.push_row(p);
                        break;
                    }
                    Some(t) => {
                        self.lambda[self.work[t]] = 0.0;
                        self.drop_row(t);
                    }
                }
            }
        }
    }

    /// The verdict when row `p` is violated, dependent on the working rows, and no working
    /// multiplier can decrease: a verified certificate, or a numerical failure.
    ///
    /// The candidates are `p` and the working rows with `r_j < 0`; see [`DenseQp::certify`].
    fn certify_dependent(&mut self, data: &QpData, p: usize) -> QpError {
        let mut candidates = RowSet::empty();
        for t in 0..self.k {
            if self.dual_step[t] < 0.0 {
                candidates.insert(self.work[t]);
            }
        }
        self.certify(data, p, candidates)
    }

    /// The verdict when the final pair fails the check: on an infeasible problem whose
    /// dependence is hidden by rounding the method runs off along the dual ray, and the
    /// multipliers, scaled down, approach a Farkas certificate. The row with the largest
    /// normalised multiplier takes the place of `p`, the others with positive multiplier
    /// are the candidates.
    fn certify_multipliers(&mut self, data: &QpData) -> Option<QpError> {
        let n = self.n;
        let a = data.constraints();
        let mut candidates = RowSet::empty();
        let mut top: Option<(usize, f64)> = None;
        for i in self.enabled {
            let weight = self.lambda[i] * norm2(&a[i * n..(i + 1) * n]);
            if weight > 0.0 {
                candidates.insert(i);
                if top.is_none_or(|(_, w)| weight > w) {
                    top = Some((i, weight));
                }
            }
        }
        let (p, _) = top?;
        candidates.remove(p);
        match self.certify(data, p, candidates) {
            e @ QpError::PrimalInfeasible { .. } => Some(e),
            _ => None,
        }
    }

    /// A verified certificate on `p` and (a subset of) `candidates`, or a numerical failure.
    ///
    /// The certificate is recomputed in the caller's units (if a candidate depends on the
    /// candidates before it, it takes the place of `p` and those become the candidates);
    /// then its entries below a fraction `t` of the largest are dropped, for `t` in
    /// [`SUPPORT_TOLS`], and the first support whose recomputed certificate verifies is
    /// returned (the smallest first).
    fn certify(&mut self, data: &QpData, p: usize, mut candidates: RowSet) -> QpError {
        let n = self.n;
        // normalised rows in the caller's units (the transformed rows are not needed again)
        let a = data.constraints();
        for j in candidates.union(RowSet::single(p)) {
            let row = &mut self.rows[j * n..(j + 1) * n];
            row.copy_from_slice(&a[j * n..(j + 1) * n]);
            let norm = norm2(row);
            row.iter_mut().for_each(|v| *v /= norm);
            self.row_norm[j] = 1.0;
        }
        // a candidate that is dependent on the ones before it (in the caller's metric)
        // forms a smaller certificate with them: restart from it
        let mut p = p;
        for _ in 0..=n {
            match self.certificate_on(data, p, candidates) {
                Err((row, before)) => {
                    p = row;
                    candidates = before;
                }
                Ok(_) => return self.smallest_support(data, p, candidates),
            }
        }
        unverified()
    }

    /// The first support that verifies, dropping the entries of the certificate on
    /// `p` and `candidates` (just computed) below the fractions [`SUPPORT_TOLS`] of the
    /// largest.
    fn smallest_support(&mut self, data: &QpData, p: usize, candidates: RowSet) -> QpError {
        self.weights.fill(0.0);
        let mut largest = 1.0f64;
        for t in 0..self.k {
            self.weights[self.work[t]] = -self.dual_step[t];
            largest = largest.max(-self.dual_step[t]);
        }
        let mut tried: Option<RowSet> = None;
        for threshold in SUPPORT_TOLS {
            let support: RowSet = candidates
                .iter()
                .filter(|&j| self.weights[j] > threshold * largest)
                .collect();
            if tried == Some(support) {
                continue;
            }
            tried = Some(support);
            if self.certificate_on(data, p, support) == Ok(true) {
                return QpError::PrimalInfeasible {
                    rows: support.union(RowSet::single(p)),
                };
            }
        }
        unverified()
    }

    /// The certificate on `p` and `support` (normalised rows in `rows`): `y_p = 1` and the
    /// least-squares weights `y_j` of `sum_j y_j a_j / |a_j| = -a_p / |a_p|`, left as `-y`
    /// in `dual_step[..k]` over `work[..k] = support`. `Err((j, before))` if row `j` of
    /// `support` depends on the rows `before` it, else whether the certificate verifies: `y > 0`,
    /// `|A_S^T y|_inf <= CERTIFICATE_TOL sum y` and `-b_S^T y > CERTIFICATE_TOL sum |b_i y_i|`.
    fn certificate_on(
        &mut self,
        data: &QpData,
        p: usize,
        support: RowSet,
    ) -> Result<bool, (usize, RowSet)> {
        let n = self.n;
        let (a, b) = (data.constraints(), data.bounds());
        self.k = 0;
        let mut before = RowSet::empty();
        for j in support {
            if self.k == n || !self.split_row(j) {
                return Err((j, before));
            }
            self.push_row(j);
            before.insert(j);
        }
        self.split_row(p);
        let k = self.k;
        self.dual_step[..k].copy_from_slice(&self.coef[..k]);
        backward(&self.r_tri, n, k, &mut self.dual_step);
        let norm_p = norm2(&a[p * n..(p + 1) * n]);
        let (mut gap, mut size, mut total) = (b[p] / norm_p, (b[p] / norm_p).abs(), 1.0);
        let mut positive = true;
        for t in 0..k {
            let y = -self.dual_step[t];
            positive &= y > 0.0;
            let j = self.work[t];
            let term = y * b[j] / norm2(&a[j * n..(j + 1) * n]);
            gap += term;
            size += term.abs();
            total += y.abs();
        }
        let mut residual = 0.0f64;
        for c in 0..n {
            let mut r = self.rows[p * n + c];
            for t in 0..k {
                r -= self.dual_step[t] * self.rows[self.work[t] * n + c];
            }
            residual = residual.max(r.abs());
        }
        Ok(positive
            && gap < 0.0
            && -gap > CERTIFICATE_TOL * size
            && residual <= CERTIFICATE_TOL * total)
    }

    /// One step of iterative refinement of `(z, lambda_W)` on the working set's KKT system
    /// `[H A_W^T; A_W 0] [z; lambda_W] = [-c; b_W]`, residuals in the caller's units, then a
    /// least-norm correction of `z` onto the working rows.
    fn refine(&mut self, data: &QpData) {
        let (n, k) = (self.n, self.k);
        let (h, c, a, b) = (
            data.hessian(),
            data.linear(),
            data.constraints(),
            data.bounds(),
        );
        // rhs1 = -(H z + c + A_W^T lambda_W), rhs2 = b_W - A_W z
        for j in 0..n {
            let mut g = c[j];
            for p in 0..n {
                g += h[j * n + p] * self.z[p];
            }
            for t in 0..k {
                let i = self.work[t];
                g += a[i * n + j] * self.lambda[i];
            }
            self.rhs[j] = -g;
        }
        for t in 0..k {
            let i = self.work[t];
            self.scratch[t] = b[i] - dot(&a[i * n..(i + 1) * n], &self.z);
        }
        // H dz + A_W^T dl = rhs1, A_W dz = rhs2: with dx = L^T dz, e = L^{-1} rhs1 this is
        // dx + M_W^T dl = e, M_W dx = rhs2, the projection of e onto the affine set
        self.chol.forward(&mut self.rhs);
        project(
            &self.q,
            &self.r_tri,
            n,
            k,
            &mut self.rhs,
            &mut self.scratch,
            &mut self.coef,
        );
        self.chol.backward_transposed(&mut self.rhs);
        for j in 0..n {
            self.z[j] += self.rhs[j];
        }
        for t in 0..k {
            let i = self.work[t];
            self.lambda[i] = (self.lambda[i] + self.coef[t]).max(0.0);
        }
        self.project_onto_working_rows(data);
    }

    /// `z += N^T (N N^T)^{-1} (b_W / |a| - N z)` over the normalised working rows `N`, by
    /// Gram–Schmidt of `N^T = Q R`: `z += Q R^{-T} (b_W / |a| - N z)`. This moves `z` onto
    /// each working row to rounding in that row's own scale (an input of `1e-6` beside a
    /// slack of `1e7` keeps its barrier row). The working rows' entries of `rows`, `Q` and
    /// `R` are overwritten (the solve ends after the refinement).
    fn project_onto_working_rows(&mut self, data: &QpData) {
        let (n, k) = (self.n, self.k);
        let (a, b) = (data.constraints(), data.bounds());
        // normalised working rows, and the right-hand side b_W / |a| - N z
        for t in 0..k {
            let i = self.work[t];
            let row = &mut self.rows[i * n..(i + 1) * n];
            row.copy_from_slice(&a[i * n..(i + 1) * n]);
            let norm = norm2(row);
            row.iter_mut().for_each(|v| *v /= norm);
            self.row_norm[i] = 1.0;
            self.scratch[t] = b[i] / norm - dot(row, &self.z);
        }
        let work_copy = self.k;
        self.k = 0;
        for t in 0..work_copy {
            let i = self.work[t];
            if !self.split_row(i) {
                self.k = work_copy;
                return;
            }
            self.push_row(i);
        }
        // dz = Q R^{-T} (b_W / |a| - N z)
        self.dz.fill(0.0);
        let v = &mut self.scratch[..k];
        for t in 0..k {
            let mut s = v[t];
            for p in 0..t {
                s -= self.r_tri[p * n + t] * v[p];
            }
            v[t] = s / self.r_tri[t * n + t];
        }
        for t in 0..k {
            let q = &self.q[t * n..(t + 1) * n];
            for j in 0..n {
                self.dz[j] += q[j] * v[t];
            }
        }
        if self.dz.iter().all(|v| v.is_finite()) {
            for j in 0..n {
                self.z[j] += self.dz[j];
            }
        }
    }

    /// The residuals, cost and active rows of `(z, lambda)` if the residuals pass the
    /// settings' check.
    fn accepted(&self, data: &QpData) -> Option<SolutionCheck> {
        if !self.z.iter().all(|v| v.is_finite()) {
            return None;
        }
        let check = data
            .check_solution(&self.z, &self.lambda, self.settings.active_tolerance)
            .ok()?;
        self.settings.accepts(&check.residuals).then_some(check)
    }
}

impl QpSolver for DenseQp {
    fn dimensions(&self) -> (usize, usize) {
        (self.n, self.m)
    }

    fn solve(&mut self, data: &QpData, z: &mut [f64]) -> Result<QpReport, QpError> {
        data.check_for_solver((self.n, self.m), z.len())?;
        self.classify_rows(data)?;
        self.factor(data)?;
        let dropped = self.start_from(data, self.warm);
        let (iterations, changed) = self.iterate(data, dropped)?;
        if changed {
            // the final pair straight from the working set, not accumulated steps
            self.solve_working_set(data);
            self.update_original();
        }
        let (check, polished) = match self.accepted(data) {
            Some(r) => (r, false),
            None => {
                self.lambda_unrefined.copy_from_slice(&self.lambda);
                self.refine(data);
                match self.accepted(data) {
                    Some(r) => (r, true),
                    None => {
                        self.lambda.copy_from_slice(&self.lambda_unrefined);
                        return Err(self.certify_multipliers(data).unwrap_or(
                            QpError::NumericalFailure {
                                status: "solution failed the KKT check",
                                attempts: 1,
                            },
                        ));
                    }
                }
            }
        };
        z.copy_from_slice(&self.z);
        self.multipliers.copy_from_slice(&self.lambda);
        self.warm = self.work[..self.k].iter().copied().collect();
        Ok(QpReport {
            objective: check.objective,
            active: check.active,
            residuals: check.residuals,
            iterations,
            attempts: 1,
            polished,
        })
    }

    fn multipliers(&self) -> &[f64] {
        &self.multipliers
    }
}

fn unverified() -> QpError {
    QpError::NumericalFailure {
        status: "unverified infeasibility certificate",
        attempts: 1,
    }
}

/// Projection onto the affine set of the working rows: on entry `x` is the point to
/// project and `b[..k]` the right-hand sides; on exit `x = x + Q (R^{-T} b - Q^T x)` and
/// `lambda[..k] = R^{-1} (Q^T x_in - R^{-T} b)`, so that `x_in - x = M_W^T lambda` and
/// `M_W x = b`.
fn project(
    q: &[f64],
    r: &[f64],
    n: usize,
    k: usize,
    x: &mut [f64],
    b: &mut [f64],
    lambda: &mut [f64],
) {
    // v = R^{-T} b (R^T is lower triangular)
    for t in 0..k {
        let mut s = b[t];
        for p in 0..t {
            s -= r[p * n + t] * b[p];
        }
        b[t] = s / r[t * n + t];
    }
    // g = Q^T x, with a second pass for the part left by rounding
    let (basis, lambda_w, b_w) = (&q[..k * n], &mut lambda[..k], &b[..k]);
    lambda_w.fill(0.0);
    for _ in 0..2 {
        for (qt, l) in basis.chunks_exact(n).zip(lambda_w.iter_mut()) {
            let g = dot(qt, x);
            *l += g;
            x.iter_mut().zip(qt).for_each(|(xj, qj)| *xj -= g * qj);
        }
    }
    // x = (I - Q Q^T) x_in + Q v, lambda = R^{-1} (g - v)
    for ((qt, l), &bt) in basis.chunks_exact(n).zip(lambda_w.iter_mut()).zip(b_w) {
        x.iter_mut().zip(qt).for_each(|(xj, qj)| *xj += bt * qj);
        *l -= bt;
    }
    backward(r, n, k, lambda);
}

/// The Cholesky factor `L` of `H = L L^T` (row-major lower triangle, stride `n`), and
/// whether it is diagonal (a diagonal `H`, as in every controller's QP): then the
/// triangular solves skip the zeros below the diagonal.
#[derive(Clone, Debug)]
struct Cholesky {
    l: Vec<f64>,
    n: usize,
    diagonal: bool,
}

impl Cholesky {
    /// `v <- L^{-1} v`.
    fn forward(&self, v: &mut [f64]) {
        self.forward_with(v, |out, i| out[i]);
    }

    /// `out <- L^{-1} v`.
    fn forward_from(&self, v: &[f64], out: &mut [f64]) {
        self.forward_with(out, |_, i| v[i]);
    }

    /// `out <- L^{-1} v` with `v_i = entry(out, i)`, read before `out_i` is written.
    fn forward_with(&self, out: &mut [f64], entry: impl Fn(&[f64], usize) -> f64) {
        let (l, n) = (&self.l, self.n);
        if self.diagonal {
            for i in 0..n {
                out[i] = entry(out, i) / l[i * n + i];
            }
            return;
        }
        for i in 0..n {
            let mut s = entry(out, i);
            for p in 0..i {
                s -= l[i * n + p] * out[p];
            }
            out[i] = s / l[i * n + i];
        }
    }

    /// `v <- L^{-T} v`.
    fn backward_transposed(&self, v: &mut [f64]) {
        let (l, n) = (&self.l, self.n);
        if self.diagonal {
            for i in 0..n {
                v[i] /= l[i * n + i];
            }
            return;
        }
        for i in (0..n).rev() {
            let mut s = v[i];
            for p in (i + 1)..n {
                s -= l[p * n + i] * v[p];
            }
            v[i] = s / l[i * n + i];
        }
    }
}

/// `v[..k] <- R^{-1} v[..k]` for the upper triangle `R` (row-major, stride `n`).
fn backward(r: &[f64], n: usize, k: usize, v: &mut [f64]) {
    for t in (0..k).rev() {
        let mut s = v[t];
        for p in (t + 1)..k {
            s -= r[t * n + p] * v[p];
        }
        v[t] = s / r[t * n + t];
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm2(v: &[f64]) -> f64 {
    dot(v, v).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(h: &[f64], c: &[f64], rows: &[(&[f64], f64)]) -> QpData {
        let n = c.len();
        let mut d = QpData::new(n, rows.len()).unwrap();
        d.hessian_mut().copy_from_slice(h);
        d.linear_mut().copy_from_slice(c);
        for (i, (a, b)) in rows.iter().enumerate() {
            d.set_row(i, a, *b).unwrap();
        }
        d
    }

    #[test]
    fn a_vertex_of_two_rows_with_a_dense_hessian() {
        // min 1/2 z^T [2 1; 1 2] z  s.t.  -z0 <= -1, -z1 <= -1: both bind at (1, 1),
        // lambda = H z = (3, 3)
        let d = data(
            &[2.0, 1.0, 1.0, 2.0],
            &[0.0, 0.0],
            &[(&[-1.0, 0.0], -1.0), (&[0.0, -1.0], -1.0)],
        );
        let mut s = DenseQp::new(2, 2, QpSettings::default()).unwrap();
        let mut z = [0.0; 2];
        let r = s.solve(&d, &mut z).unwrap();
        assert!(
            (z[0] - 1.0).abs() < 1e-15 && (z[1] - 1.0).abs() < 1e-15,
            "{z:?}"
        );
        assert!((s.multipliers()[0] - 3.0).abs() < 1e-14);
        assert!((s.multipliers()[1] - 3.0).abs() < 1e-14);
        assert_eq!(r.iterations, 2);
        assert_eq!(s.warm_start(), RowSet::first(2));
        assert!((r.objective - 3.0).abs() < 1e-14);
    }

    #[test]
    fn a_dominated_duplicate_swaps_in_by_a_partial_step() {
        // z0 <= 1 and the parallel, tighter 2 z0 <= 1 (rows 0 and 1); c pulls z0 to 3
        let d = data(
            &[1.0, 0.0, 0.0, 1.0],
            &[-3.0, 0.0],
            &[(&[1.0, 0.0], 1.0), (&[2.0, 0.0], 1.0), (&[1.0, 0.0], 1.0)],
        );
        let mut s = DenseQp::new(2, 3, QpSettings::default()).unwrap();
        let mut z = [0.0; 2];
        let r = s.solve(&d, &mut z).unwrap();
        assert!((z[0] - 0.5).abs() < 1e-15 && z[1].abs() < 1e-15, "{z:?}");
        // stationarity: z0 - 3 + lambda_0 + 2 lambda_1 + lambda_2 = 0 with only row 1 binding
        assert_eq!(s.multipliers()[0], 0.0);
        assert!((s.multipliers()[1] - 1.25).abs() < 1e-14);
        assert_eq!(s.multipliers()[2], 0.0);
        assert_eq!(r.active, RowSet::single(1));
        // warm-started from the duplicates, the tight row is found again
        s.set_warm_start(RowSet::from_rows(&[0, 2]));
        let r = s.solve(&d, &mut z).unwrap();
        assert!((z[0] - 0.5).abs() < 1e-15);
        assert!(r.iterations >= 1);
    }

    #[test]
    fn warm_start_sets_are_clipped_to_the_rows() {
        let mut s = DenseQp::new(2, 3, QpSettings::default()).unwrap();
        s.set_warm_start(RowSet::first(MAX_ROWS));
        assert_eq!(s.warm_start(), RowSet::first(3));
        s.reset_warm_start();
        assert!(s.warm_start().is_empty());
        assert_eq!(s.settings(), &QpSettings::default());
    }

    #[test]
    fn refinement_restores_a_perturbed_solution() {
        let d = data(
            &[4.0, 1.0, 1.0, 3.0],
            &[1.0, -2.0],
            &[(&[-1.0, -1.0], -2.0), (&[1.0, -3.0], 0.5)],
        );
        let mut s = DenseQp::new(2, 2, QpSettings::default()).unwrap();
        let mut z = [0.0; 2];
        s.solve(&d, &mut z).unwrap();
        let exact = (z, s.multipliers().to_vec());
        s.z[0] += 1e-6;
        s.lambda[0] *= 1.0 + 1e-6;
        assert!(s.accepted(&d).is_none());
        s.refine(&d);
        let r = s.accepted(&d).expect("refined pair passes");
        assert!(r.residuals.within(1e-14), "{r:?}");
        assert!((s.z[0] - exact.0[0]).abs() < 1e-14 && (s.z[1] - exact.0[1]).abs() < 1e-14);
        assert!((s.lambda[0] - exact.1[0]).abs() < 1e-13);
    }

    #[test]
    fn scaled_multipliers_along_a_dual_ray_are_certified() {
        // z0 + z1 <= -1 and -z0 - z1 <= -1 (z0 + z1 >= 1) contradict each other; the
        // multipliers of a run along the dual ray are large and nearly equal
        let d = data(
            &[1.0, 0.0, 0.0, 1.0],
            &[0.0, 0.0],
            &[
                (&[1.0, 1.0], -1.0),
                (&[0.0, 1.0], 5.0),
                (&[-1.0, -1.0], -1.0),
            ],
        );
        let mut s = DenseQp::new(2, 3, QpSettings::default()).unwrap();
        s.classify_rows(&d).unwrap();
        s.lambda.copy_from_slice(&[1e12, 0.0, 1e12 * (1.0 + 1e-13)]);
        assert_eq!(
            s.certify_multipliers(&d),
            Some(QpError::PrimalInfeasible {
                rows: RowSet::from_rows(&[0, 2])
            })
        );
        // multipliers that are no certificate are not reported as one
        s.lambda.copy_from_slice(&[1.0, 1.0, 0.0]);
        assert_eq!(s.certify_multipliers(&d), None);
        let mut z = [0.0; 2];
        assert_eq!(
            s.solve(&d, &mut z),
            Err(QpError::PrimalInfeasible {
                rows: RowSet::from_rows(&[0, 2])
            })
        );
    }
}
