//! The QP (21) of one controller: its row layout, its data and its two solvers (the QP
//! itself and the always-feasible safest-input relaxation of [`super::Fallback::Safest`]).
//!
//! Variables, in order: the inputs `u`, the CLF slack `delta` (DRCBF objective only), then
//! with state noise one auxiliary `t_j` per input. Rows, in order: one DRCBF row (20) per
//! barrier `-phi_1 u <= phi_0 - mu` (with state noise the measurement-robust row
//! `-c u + r t <= phi_lo - mu_hi` of [`crate::decide::cascade::RobustRow`]), the CLF row
//! `gain . u - delta <= bound` (DRCBF objective only), then `u_j <= u_max_j` and
//! `-u_j <= -u_min_j` for every bounded input, then with state noise `u_j - t_j <= 0` and
//! `-u_j - t_j <= 0` for every input. The input-bound and auxiliary rows are constant and
//! set once at construction.
//!
//! The auxiliary variables carry the weight [`AUXILIARY_WEIGHT`] in the cost (at least
//! [`AUXILIARY_RATIO`] times the problem's largest weight: `1e-6` in the safest-input QP,
//! whose slack weighs [`SAFEST_WEIGHT`]), which keeps the Hessian positive definite. At a
//! solution `t_j = |u_j|` (a larger `t_j` only costs and tightens the rows), so the QP
//! solved is the robust one with the cost raised by `w/2 |u|^2`: the input moves by about
//! `w` relative, and every row holds exactly as written.

use super::error::{BuildError, Row, Rows};
use super::report::BarrierReport;
use crate::Model;
use crate::decide::clf::ClfRow;
use crate::decide::qp::{QpData, QpError, QpReport, QpSolver};

/// A factory of QP back-ends: `make(n_vars, n_rows)`.
pub type SolverFactory = Box<dyn FnMut(usize, usize) -> Result<Box<dyn QpSolver>, QpError>>;

/// The weight of the common slack of the safest-input QP.
pub const SAFEST_WEIGHT: f64 = 1e6;

/// The cost weight of each auxiliary variable `t_j >= |u_j|` of the measurement-robust
/// rows, relative to the inputs' weight 1 (see the module docs); raised to
/// [`AUXILIARY_RATIO`] times the problem's largest weight where that is larger, so that
/// the Hessian stays well inside what the dense back-end factors.
pub const AUXILIARY_WEIGHT: f64 = 1e-9;

/// The smallest ratio of an auxiliary weight to the largest weight of its problem.
pub const AUXILIARY_RATIO: f64 = 1e-12;

/// The auxiliary weight of a problem whose other weights are `diag`.
fn auxiliary_weight(diag: &[f64]) -> f64 {
    let largest = diag.iter().copied().fold(1.0, f64::max);
    AUXILIARY_WEIGHT.max(AUXILIARY_RATIO * largest)
}

pub(super) struct Problem {
    model: Model,
    clf: bool,
    /// Whether the rows are measurement-robust (one auxiliary variable per input).
    robust: bool,
    /// Inputs with bounds, in input order, with their bounds.
    bounded: Vec<(usize, f64, f64)>,
    /// The cost weight of each input.
    weights: Vec<f64>,
    /// Per barrier: never relaxed by the safest-input QP ([`crate::System::hard_barriers`]).
    hard: Vec<bool>,
    solver: Box<dyn QpSolver>,
    data: QpData,
    z: Vec<f64>,
    safest: Box<dyn QpSolver>,
    safest_data: QpData,
    safest_z: Vec<f64>,
    coeffs: Vec<f64>,
}

fn checked(
    solver: Box<dyn QpSolver>,
    problem: &'static str,
    needed: (usize, usize),
) -> Result<Box<dyn QpSolver>, BuildError> {
    let built = solver.dimensions();
    if built != needed {
        return Err(BuildError::SolverSize {
            problem,
            built,
            needed,
        });
    }
    Ok(solver)
}

impl Problem {
    /// `slack_weight`: `Some(m)` with a CLF row, `None` for the safety filter; `robust`:
    /// measurement-robust rows (auxiliary variables); `weights`: the cost weight of each
    /// input; `hard`: per barrier, whether the safest-input QP keeps its row unrelaxed.
    pub(super) fn new(
        model: Model,
        slack_weight: Option<f64>,
        bounded: Vec<(usize, f64, f64)>,
        robust: bool,
        weights: Vec<f64>,
        hard: Vec<bool>,
        make: &mut SolverFactory,
    ) -> Result<Self, BuildError> {
        let (m, p) = (model.input_dim(), model.barriers.len());
        let clf = slack_weight.is_some();
        let aux = if robust { m } else { 0 };
        let n_vars = m + usize::from(clf) + aux;
        let bound_rows = 2 * bounded.len();
        let n_rows = (p + usize::from(clf) + bound_rows + 2 * aux).max(1);
        let solver = checked(make(n_vars, n_rows)?, "QP", (n_vars, n_rows))?;
        let mut data = QpData::new(n_vars, n_rows)?;
        let mut diag = vec![1.0; n_vars];
        diag[..m].copy_from_slice(&weights);
        if let Some(w) = slack_weight {
            diag[m] = w;
        }
        let w = auxiliary_weight(&diag[..n_vars - aux]);
        diag[n_vars - aux..].fill(w);
        data.set_hessian_diagonal(&diag)?;
        let safest_vars = m + 1 + aux;
        let safest_rows = (p + bound_rows + 2 * aux).max(1);
        let safest = checked(
            make(safest_vars, safest_rows)?,
            "safest-input QP",
            (safest_vars, safest_rows),
        )?;
        let mut safest_data = QpData::new(safest_vars, safest_rows)?;
        let mut diag = vec![1.0; safest_vars];
        diag[m] = SAFEST_WEIGHT;
        let w = auxiliary_weight(&diag[..m + 1]);
        diag[m + 1..].fill(w);
        safest_data.set_hessian_diagonal(&diag)?;
        let mut problem = Problem {
            model,
            clf,
            robust,
            bounded,
            weights,
            hard,
            solver,
            data,
            z: vec![0.0; n_vars],
            safest,
            safest_data,
            safest_z: vec![0.0; safest_vars],
            coeffs: vec![0.0; n_vars.max(safest_vars)],
        };
        problem.set_input_bounds()?;
        problem.set_auxiliary_rows()?;
        Ok(problem)
    }

    /// `u_j - t_j <= 0` and `-u_j - t_j <= 0` for every input, after the bound rows, in
    /// both problems (robust rows only).
    fn set_auxiliary_rows(&mut self) -> Result<(), QpError> {
        if !self.robust {
            return Ok(());
        }
        let (m, p) = (self.model.input_dim(), self.model.barriers.len());
        let bounds = 2 * self.bounded.len();
        let first = p + usize::from(self.clf) + bounds;
        let t0 = m + usize::from(self.clf);
        for (data, first, t0) in [
            (&mut self.data, first, t0),
            (&mut self.safest_data, p + bounds, m + 1),
        ] {
            let n = data.n_vars();
            let c = &mut self.coeffs[..n];
            for j in 0..m {
                c.fill(0.0);
                c[t0 + j] = -1.0;
                c[j] = 1.0;
                data.set_row(first + 2 * j, c, 0.0)?;
                c[j] = -1.0;
                data.set_row(first + 2 * j + 1, c, 0.0)?;
            }
        }
        Ok(())
    }

    fn set_input_bounds(&mut self) -> Result<(), QpError> {
        let p = self.model.barriers.len();
        let first = p + usize::from(self.clf);
        for (k, &(j, lo, hi)) in self.bounded.iter().enumerate() {
            for (data, first) in [(&mut self.data, first), (&mut self.safest_data, p)] {
                let n = data.n_vars();
                let c = &mut self.coeffs[..n];
                c.iter_mut().for_each(|v| *v = 0.0);
                c[j] = 1.0;
                data.set_row(first + 2 * k, c, hi)?;
                c[j] = -1.0;
                data.set_row(first + 2 * k + 1, c, -lo)?;
            }
        }
        Ok(())
    }

    /// Loads the barrier rows, the CLF row and the reference `u_ref` (`None`: 0).
    pub(super) fn load(
        &mut self,
        barriers: &[BarrierReport],
        clf: Option<&ClfRow>,
        u_ref: Option<&[f64]>,
    ) -> Result<(), QpError> {
        let m = self.model.input_dim();
        let n = self.data.n_vars();
        // The barrier rows come first (`Problem::new` sized the data for them): the
        // coefficients `-phi_1` then 0 for the slack, bound `phi_0 - mu`.
        let t0 = m + usize::from(self.clf);
        let a = self.data.constraints_mut();
        for (row, report) in a.chunks_exact_mut(n).zip(barriers) {
            barrier_row(report, row, t0);
        }
        let b = self.data.bounds_mut();
        for (bound, report) in b.iter_mut().zip(barriers) {
            *bound = barrier_bound(report);
        }
        if let (true, Some(row)) = (self.clf, clf) {
            let c = &mut self.coeffs[..n];
            c.fill(0.0);
            c[..m].copy_from_slice(&row.gain);
            c[m] = -1.0;
            self.data.set_row(barriers.len(), c, row.bound)?;
        }
        let linear = self.data.linear_mut();
        linear.iter_mut().for_each(|v| *v = 0.0);
        if let Some(u_ref) = u_ref {
            for ((dst, src), w) in linear.iter_mut().zip(u_ref).zip(&self.weights) {
                *dst = -w * src;
            }
        }
        Ok(())
    }

    /// Solves the loaded QP; on success [`Self::input`] and [`Self::slack`] hold the
    /// solution.
    pub(super) fn solve(&mut self) -> Result<QpReport, QpError> {
        self.solver.solve(&self.data, &mut self.z)
    }

    /// The input of the last successful solve.
    pub(super) fn input(&self) -> &[f64] {
        &self.z[..self.model.input_dim()]
    }

    /// The CLF slack of the last successful solve (0 without a CLF row).
    pub(super) fn slack(&self) -> f64 {
        if self.clf {
            self.z[self.model.input_dim()]
        } else {
            0.0
        }
    }

    /// The safest input: `min 1/2 |u|^2 + SAFEST_WEIGHT/2 s^2` subject to every barrier
    /// row relaxed by one common slack `s >= ...` and the input bounds. Feasible whenever
    /// the input bounds are, except that the rows of hard barriers
    /// ([`crate::System::hard_barriers`]) are not relaxed: with them it is feasible
    /// whenever they and the input bounds are.
    pub(super) fn solve_safest(&mut self, barriers: &[BarrierReport]) -> Result<&[f64], QpError> {
        let m = self.model.input_dim();
        let n = self.safest_data.n_vars();
        for (k, report) in barriers.iter().enumerate() {
            let c = &mut self.coeffs[..n];
            barrier_row(report, c, m + 1);
            c[m] = if self.hard.get(k) == Some(&true) {
                0.0
            } else {
                -1.0
            };
            self.safest_data.set_row(k, c, barrier_bound(report))?;
        }
        self.safest.solve(&self.safest_data, &mut self.safest_z)?;
        Ok(&self.safest_z[..m])
    }

    /// The QP row `r` by name.
    pub(super) fn row(&self, r: usize) -> Row {
        let p = self.model.barriers.len();
        if r < p {
            return Row::Barrier(self.model.barriers[r].name);
        }
        let r = r - p;
        if self.clf && r == 0 {
            return Row::Clf;
        }
        let r = r - usize::from(self.clf);
        if r >= 2 * self.bounded.len() {
            let j = (r - 2 * self.bounded.len()) / 2;
            return Row::InputMagnitude(self.model.inputs.get(j).copied().unwrap_or("?"));
        }
        let (j, _, _) = self.bounded.get(r / 2).copied().unwrap_or((0, 0.0, 0.0));
        let input = self.model.inputs.get(j).copied().unwrap_or("?");
        if r % 2 == 0 {
            Row::InputMax(input)
        } else {
            Row::InputMin(input)
        }
    }

    /// The rows of a solver error, by name (allocates: error path only).
    pub(super) fn rows_of(&self, error: &QpError) -> Rows {
        match error {
            QpError::PrimalInfeasible { rows } => Rows(rows.iter().map(|r| self.row(r)).collect()),
            _ => Rows::default(),
        }
    }
}

/// The coefficients of a barrier's row `-phi_1 u <= ..` into `row` (zero elsewhere): with
/// a measurement-robust row, `-c u + r t` with the auxiliary variables from `t0`.
fn barrier_row(report: &BarrierReport, row: &mut [f64], t0: usize) {
    row.fill(0.0);
    match &report.robust {
        Some(robust) => {
            for (j, (c, r)) in robust.center.iter().zip(&robust.radius).enumerate() {
                row[j] = -c;
                if let Some(t) = row.get_mut(t0 + j) {
                    *t = *r;
                }
            }
        }
        None => {
            for (dst, src) in row.iter_mut().zip(&report.row.phi1) {
                *dst = -src;
            }
        }
    }
}

/// The bound of a barrier's row: `phi_0 - mu`, or `phi_lo - mu_hi` for a robust row.
fn barrier_bound(report: &BarrierReport) -> f64 {
    match &report.robust {
        Some(robust) => robust.phi0 - robust.mu,
        None => report.row.phi0 - report.row.mu,
    }
}
