//! The QP (21) of one controller: its row layout, its data and its two solvers (the QP
//! itself and the always-feasible safest-input relaxation of [`super::Fallback::Safest`]).
//!
//! Rows, in order: one DRCBF row (20) per barrier `-phi_1 u <= phi_0 - mu`, the CLF row
//! `gain . u - delta <= bound` (DRCBF objective only), then `u_j <= u_max_j` and
//! `-u_j <= -u_min_j` for every bounded input. The input-bound rows are constant and set
//! once at construction.

use super::error::{BuildError, Row, Rows};
use super::report::BarrierReport;
use crate::Model;
use crate::decide::clf::ClfRow;
use crate::decide::qp::{QpData, QpError, QpReport, QpSolver};

/// A factory of QP back-ends: `make(n_vars, n_rows)`.
pub type SolverFactory = Box<dyn FnMut(usize, usize) -> Result<Box<dyn QpSolver>, QpError>>;

/// The weight of the common slack of the safest-input QP.
pub const SAFEST_WEIGHT: f64 = 1e6;

pub(super) struct Problem {
    model: Model,
    clf: bool,
    /// Inputs with bounds, in input order, with their bounds.
    bounded: Vec<(usize, f64, f64)>,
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
    /// `slack_weight`: `Some(m)` with a CLF row, `None` for the safety filter.
    pub(super) fn new(
        model: Model,
        slack_weight: Option<f64>,
        bounded: Vec<(usize, f64, f64)>,
        make: &mut SolverFactory,
    ) -> Result<Self, BuildError> {
        let (m, p) = (model.input_dim(), model.barriers.len());
        let clf = slack_weight.is_some();
        let n_vars = m + usize::from(clf);
        let bound_rows = 2 * bounded.len();
        let n_rows = (p + usize::from(clf) + bound_rows).max(1);
        let solver = checked(make(n_vars, n_rows)?, "QP", (n_vars, n_rows))?;
        let mut data = QpData::new(n_vars, n_rows)?;
        let mut diag = vec![1.0; n_vars];
        if let Some(w) = slack_weight {
            diag[m] = w;
        }
        data.set_hessian_diagonal(&diag)?;
        let safest_rows = (p + bound_rows).max(1);
        let safest = checked(
            make(m + 1, safest_rows)?,
            "safest-input QP",
            (m + 1, safest_rows),
        )?;
        let mut safest_data = QpData::new(m + 1, safest_rows)?;
        let mut diag = vec![1.0; m + 1];
        diag[m] = SAFEST_WEIGHT;
        safest_data.set_hessian_diagonal(&diag)?;
        let mut problem = Problem {
            model,
            clf,
            bounded,
            solver,
            data,
            z: vec![0.0; n_vars],
            safest,
            safest_data,
            safest_z: vec![0.0; m + 1],
            coeffs: vec![0.0; n_vars.max(m + 1)],
        };
        problem.set_input_bounds()?;
        Ok(problem)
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
        let a = self.data.constraints_mut();
        for (row, report) in a.chunks_exact_mut(n).zip(barriers) {
            for (j, dst) in row.iter_mut().enumerate() {
                *dst = report.row.phi1.get(j).map_or(0.0, |v| -v);
            }
        }
        let b = self.data.bounds_mut();
        for (bound, report) in b.iter_mut().zip(barriers) {
            *bound = report.row.phi0 - report.row.mu;
        }
        if let (true, Some(row)) = (self.clf, clf) {
            let c = &mut self.coeffs[..n];
            c[..m].copy_from_slice(&row.gain);
            c[m] = -1.0;
            self.data.set_row(barriers.len(), c, row.bound)?;
        }
        let linear = self.data.linear_mut();
        linear.iter_mut().for_each(|v| *v = 0.0);
        if let Some(u_ref) = u_ref {
            for (dst, src) in linear.iter_mut().zip(u_ref) {
                *dst = -src;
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
    /// the input bounds are.
    pub(super) fn solve_safest(&mut self, barriers: &[BarrierReport]) -> Result<&[f64], QpError> {
        let m = self.model.input_dim();
        for (k, report) in barriers.iter().enumerate() {
            let c = &mut self.coeffs[..m + 1];
            for (dst, src) in c.iter_mut().zip(&report.row.phi1) {
                *dst = -src;
            }
            c[m] = -1.0;
            self.safest_data
                .set_row(k, c, report.row.phi0 - report.row.mu)?;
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
