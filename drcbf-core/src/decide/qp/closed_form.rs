//! The Appendix's explicit solution (34)-(37): one barrier row plus one CLF row with slack.
//!
//! With the Appendix's notation (33), `a_1 = -phi_1`, `b_1 = -phi_0 + mu_r` (safety) and
//! `a_2 = phi_1^V`, `b_2 = phi_0^V + (1/eps)|dV/dx|^2 + c V` (stability), the DRCBF QP (21)
//! with one barrier is
//!
//! ```text
//! min over (u in R^p, delta)   1/2 u^T u + m/2 delta^2
//! s.t.   a_1 u + b_1 <= 0                       (safety)
//!        a_2 u - delta + b_2 <= 0               (stability)
//! ```
//!
//! Stationarity of the Lagrangian (33) gives `u = -lambda_1 a_1^T - lambda_2 a_2^T` and
//! `delta = lambda_2 / m`. Substituting, the multipliers solve the 2 x 2 problem
//!
//! ```text
//! min over lambda >= 0   1/2 lambda^T G lambda - b^T lambda,
//! G = [ |a_1|^2   a_1 a_2^T ;  a_1 a_2^T   |a_2|^2 + 1/m ],   b = (b_1, b_2),
//! ```
//!
//! whose four cases are the Appendix's:
//!
//! | case | active rows | multipliers | solution |
//! |---|---|---|---|
//! | 1 (34) | none | `lambda = 0` | `u = 0, delta = 0` |
//! | 2 (35) | safety | `lambda_1 = b_1/|a_1|^2` | `u = -b_1 a_1^T/|a_1|^2, delta = 0` |
//! | 3 (36) | stability | `lambda_2 = m b_2/(1 + m|a_2|^2)` | `u = -m b_2 a_2^T/(1 + m|a_2|^2), delta = b_2/(1 + m|a_2|^2)` |
//! | 4 (37) | both | `lambda = G^-1 b` | `u = -lambda_1 a_1^T - lambda_2 a_2^T, delta = lambda_2/m` |
//!
//! Case 4's multipliers written out are (37)'s numerators over
//! `det G = |a_1|^2 (|a_2|^2 + 1/m) - (a_1 a_2^T)^2`.
//!
//! # Case selection
//!
//! The case is chosen from the KKT conditions, not from the printed regions
//! `Omega_1..Omega_4`: a case applies when its multipliers are non-negative and the rows it
//! leaves inactive hold, i.e. `lambda >= 0` and `G lambda - b >= 0` on the inactive rows.
//! (The printed `Omega_4` adds `b_1 > 0, b_2 > 0`, which is too strict: both rows can be
//! active with `b_1 < 0` when the stability row pulls `u` across the safety boundary.)
//! Because `G` is positive definite whenever `a_1 != 0`, exactly one case holds up to ties on
//! the boundaries, where the neighbouring cases give the same point; in floating point the
//! case with the smallest violation of those conditions is taken.
//!
//! If `a_1 = 0` (the input cannot act on the barrier) the safety row reads `b_1 <= 0`: the
//! problem is infeasible when `b_1 > 0` ([`QpError::PrimalInfeasible`] naming row 0),
//! and otherwise only cases 1 and 3 can occur.

use super::{QpData, QpError, RowSet};

/// Which of the Appendix's cases gave the solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ClosedFormCase {
    /// Case 1, (34): neither row active; `u = 0`, `delta = 0`.
    Unconstrained,
    /// Case 2, (35): only the safety row active.
    SafetyActive,
    /// Case 3, (36): only the stability row active.
    StabilityActive,
    /// Case 4, (37): both rows active.
    BothActive,
}

impl ClosedFormCase {
    /// The Appendix's case number (1 to 4).
    pub fn number(self) -> u8 {
        match self {
            Self::Unconstrained => 1,
            Self::SafetyActive => 2,
            Self::StabilityActive => 3,
            Self::BothActive => 4,
        }
    }
}

/// The closed-form minimiser (the input `u` is written to the caller's slice).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosedFormSolution {
    /// The case that applied.
    pub case: ClosedFormCase,
    /// The CLF slack `delta`.
    pub delta: f64,
    /// `(lambda_1, lambda_2)`: multipliers of the safety and stability rows.
    pub multipliers: [f64; 2],
    /// Whether the safety gain `a_1` was zero (then the safety row did not involve `u`).
    pub safety_gain_zero: bool,
}

/// Solves the one-barrier, one-CLF QP in closed form, writing `u` (length `a_1.len()`).
///
/// `slack_weight` is `m > 0`.
///
/// ```
/// use drcbf_core::decide::qp::closed_form::{solve_barrier_clf, ClosedFormCase};
/// // safety -u + 1 <= 0 (u >= 1), stability u - delta + 3 <= 0, m = 0.01:
/// // both rows bind, u = 1, delta = 4, lambda_2 = m delta, lambda_1 = u + lambda_2
/// let mut u = [0.0];
/// let sol = solve_barrier_clf(&[-1.0], 1.0, &[1.0], 3.0, 0.01, &mut u)?;
/// assert_eq!(sol.case, ClosedFormCase::BothActive);
/// assert!((u[0] - 1.0).abs() < 1e-12 && (sol.delta - 4.0).abs() < 1e-12);
/// assert!((sol.multipliers[0] - 1.04).abs() < 1e-12 && (sol.multipliers[1] - 0.04).abs() < 1e-12);
/// # Ok::<(), drcbf_core::decide::qp::QpError>(())
/// ```
///
/// # Errors
/// [`QpError::DimensionMismatch`] if the gains and `u` differ in length,
/// [`QpError::NonFinite`] for a non-finite input, [`QpError::InvalidParameter`] unless
/// `slack_weight > 0`, [`QpError::PrimalInfeasible`] (row 0) if `a_1 = 0` and `b_1 > 0`.
pub fn solve_barrier_clf(
    a1: &[f64],
    b1: f64,
    a2: &[f64],
    b2: f64,
    slack_weight: f64,
    u: &mut [f64],
) -> Result<ClosedFormSolution, QpError> {
    check_inputs(a1, b1, a2, b2, slack_weight)?;
    if u.len() != a1.len() {
        return Err(QpError::DimensionMismatch {
            what: "u",
            expected: a1.len(),
            found: u.len(),
        });
    }
    let m = slack_weight;
    let g11: f64 = a1.iter().map(|v| v * v).sum();
    let g12: f64 = a1.iter().zip(a2).map(|(x, y)| x * y).sum();
    let g22: f64 = a2.iter().map(|v| v * v).sum::<f64>() + 1.0 / m;
    let safety_gain_zero = g11 == 0.0;
    if safety_gain_zero && b1 > 0.0 {
        return Err(QpError::PrimalInfeasible {
            rows: RowSet::single(0),
        });
    }
    let scale = b1.abs().max(b2.abs());
    // candidates in the Appendix's order; each is (case, lambda)
    let mut candidates: [Option<(ClosedFormCase, [f64; 2])>; 4] = [None; 4];
    candidates[0] = Some((ClosedFormCase::Unconstrained, [0.0, 0.0]));
    candidates[2] = Some((ClosedFormCase::StabilityActive, [0.0, b2 / g22]));
    if !safety_gain_zero {
        candidates[1] = Some((ClosedFormCase::SafetyActive, [b1 / g11, 0.0]));
        let det = g11 * g22 - g12 * g12;
        if det > 0.0 {
            let l1 = (g22 * b1 - g12 * b2) / det;
            let l2 = (g11 * b2 - g12 * b1) / det;
            candidates[3] = Some((ClosedFormCase::BothActive, [l1, l2]));
        }
    }
    let mut best: Option<(f64, ClosedFormCase, [f64; 2])> = None;
    for (case, lambda) in candidates.into_iter().flatten() {
        if !lambda.iter().all(|v| v.is_finite()) {
            continue;
        }
        // dual gradient G lambda - b = -(constraint values); >= 0 means the row holds
        let r1 = if safety_gain_zero {
            -b1
        } else {
            g11 * lambda[0] + g12 * lambda[1] - b1
        };
        let r2 = g12 * lambda[0] + g22 * lambda[1] - b2;
        let mut violation = 0.0f64;
        violation = violation.max(-lambda[0] * g11).max(-lambda[1] * g22);
        violation = violation.max(-r1).max(-r2);
        let violation = if scale > 0.0 {
            violation / scale
        } else {
            violation
        };
        if best.is_none_or(|(v, _, _)| violation < v) {
            best = Some((violation, case, lambda));
        }
    }
    let Some((_, case, _)) = best else {
        return Err(QpError::NumericalFailure {
            status: "closed form overflowed",
            attempts: 1,
        });
    };
    // the minimiser of the chosen case, in forms free of cancellation
    let (delta, lambda) = match case {
        ClosedFormCase::Unconstrained => {
            u.fill(0.0);
            (0.0, [0.0, 0.0])
        }
        ClosedFormCase::SafetyActive => {
            // (35)
            for (uj, a1j) in u.iter_mut().zip(a1) {
                *uj = -b1 / g11 * a1j;
            }
            (0.0, [b1 / g11, 0.0])
        }
        ClosedFormCase::StabilityActive => {
            // (36)
            let s = 1.0 + m * (g22 - 1.0 / m);
            for (uj, a2j) in u.iter_mut().zip(a2) {
                *uj = -m * b2 / s * a2j;
            }
            (b2 / s, [0.0, m * b2 / s])
        }
        ClosedFormCase::BothActive => {
            // (37) as u = u_1 + v: u_1 = -b_1 a_1^T/|a_1|^2 meets the safety row, and v, in the
            // null space of a_1, minimises 1/2 |v|^2 + m/2 (beta + a_2 v)^2 with
            // beta = a_2 u_1 + b_2, i.e. v = -m beta P a_2^T / (1 + m |P a_2^T|^2) with
            // P = I - a_1^T a_1/|a_1|^2. (Computing u from the multipliers instead cancels
            // catastrophically when they are large.)
            // P a_2^T through the unit normal n_1 = a_1^T/|a_1| (exactly zero when p = 1)
            let norm1 = g11.sqrt();
            let along: f64 = a1.iter().zip(a2).map(|(x, y)| x / norm1 * y).sum();
            let mut p_norm = 0.0;
            for (a1j, a2j) in a1.iter().zip(a2) {
                let pj = a2j - along * (a1j / norm1);
                p_norm += pj * pj;
            }
            let beta = -b1 / g11 * g12 + b2;
            let scale = m * beta / (1.0 + m * p_norm);
            for ((uj, a1j), a2j) in u.iter_mut().zip(a1).zip(a2) {
                *uj = -b1 / g11 * a1j - scale * (a2j - along * (a1j / norm1));
            }
            // delta = a_2 u + b_2 = beta / (1 + m |P a_2^T|^2)
            let mut delta = beta / (1.0 + m * p_norm);
            // Both rows are active: two least-norm corrections of (u, delta) onto them remove
            // the rounding of the sums above, which can be large next to a small entry of
            // u (an entry near zero while another is large).
            let rho1 = norm1;
            let rho2 = (g22 - 1.0 / m + 1.0).sqrt();
            let c = g12 / (rho1 * rho2);
            let det = 1.0 - c * c;
            for _ in 0..2 {
                let e1 = (a1.iter().zip(u.iter()).map(|(x, y)| x * y).sum::<f64>() + b1) / rho1;
                let e2 =
                    (a2.iter().zip(u.iter()).map(|(x, y)| x * y).sum::<f64>() - delta + b2) / rho2;
                let mu1 = (e1 - c * e2) / det;
                let mu2 = (e2 - c * e1) / det;
                for ((uj, a1j), a2j) in u.iter_mut().zip(a1).zip(a2) {
                    *uj -= mu1 * a1j / rho1 + mu2 * a2j / rho2;
                }
                delta += mu2 / rho2;
            }
            let l2 = m * delta;
            (delta, [(b1 - l2 * g12) / g11, l2])
        }
    };
    if !delta.is_finite()
        || !u.iter().all(|v| v.is_finite())
        || !lambda.iter().all(|v| v.is_finite())
    {
        return Err(QpError::NumericalFailure {
            status: "closed form overflowed",
            attempts: 1,
        });
    }
    Ok(ClosedFormSolution {
        case,
        delta,
        multipliers: lambda,
        safety_gain_zero,
    })
}

/// The same problem as a [`QpData`] over `z = (u, delta)`: `H = diag(1, ..., 1, m)`,
/// row 0 `[a_1, 0] z <= -b_1`, row 1 `[a_2, -1] z <= -b_2`.
///
/// # Errors
/// As [`solve_barrier_clf`] (except infeasibility, which is the solver's to find).
pub fn barrier_clf_qp(
    a1: &[f64],
    b1: f64,
    a2: &[f64],
    b2: f64,
    slack_weight: f64,
) -> Result<QpData, QpError> {
    check_inputs(a1, b1, a2, b2, slack_weight)?;
    let p = a1.len();
    let mut qp = QpData::new(p + 1, 2)?;
    for j in 0..p {
        qp.set_hessian(j, j, 1.0)?;
    }
    qp.set_hessian(p, p, slack_weight)?;
    let a = qp.constraints_mut();
    a[..p].copy_from_slice(a1);
    a[p] = 0.0;
    a[p + 1..2 * p + 1].copy_from_slice(a2);
    a[2 * p + 1] = -1.0;
    let b = qp.bounds_mut();
    b[0] = -b1;
    b[1] = -b2;
    Ok(qp)
}

fn check_inputs(
    a1: &[f64],
    b1: f64,
    a2: &[f64],
    b2: f64,
    slack_weight: f64,
) -> Result<(), QpError> {
    use super::DataField::{Argument, Bounds, Constraints};
    if a2.len() != a1.len() {
        return Err(QpError::DimensionMismatch {
            what: "stability gain a_2",
            expected: a1.len(),
            found: a2.len(),
        });
    }
    if a1.is_empty() {
        return Err(QpError::UnsupportedSize {
            n_vars: 1,
            n_rows: 2,
        });
    }
    for (row, gain) in [a1, a2].into_iter().enumerate() {
        if let Some(col) = gain.iter().position(|v| !v.is_finite()) {
            return Err(QpError::NonFinite {
                field: Constraints,
                row,
                col,
            });
        }
    }
    for (row, v) in [b1, b2].into_iter().enumerate() {
        if !v.is_finite() {
            return Err(QpError::NonFinite {
                field: Bounds,
                row,
                col: 0,
            });
        }
    }
    if !slack_weight.is_finite() {
        return Err(QpError::NonFinite {
            field: Argument,
            row: 0,
            col: 0,
        });
    }
    if slack_weight <= 0.0 {
        return Err(QpError::InvalidParameter {
            name: "slack_weight",
            value: slack_weight,
            requirement: "must be positive",
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::clarabel::ClarabelQp;
    use super::super::{QpSettings, QpSolver};
    use super::*;
    use proptest::prelude::*;

    const M: f64 = 0.01;

    fn solve(a1: &[f64], b1: f64, a2: &[f64], b2: f64) -> (Vec<f64>, ClosedFormSolution) {
        let mut u = vec![0.0; a1.len()];
        let sol = solve_barrier_clf(a1, b1, a2, b2, M, &mut u).unwrap();
        (u, sol)
    }

    fn dot(x: &[f64], y: &[f64]) -> f64 {
        x.iter().zip(y).map(|(a, b)| a * b).sum()
    }

    /// The KKT residuals of the closed-form answer on the QP it solves.
    fn kkt(a1: &[f64], b1: f64, a2: &[f64], b2: f64, u: &[f64], sol: &ClosedFormSolution) -> f64 {
        let qp = barrier_clf_qp(a1, b1, a2, b2, M).unwrap();
        let mut z = u.to_vec();
        z.push(sol.delta);
        qp.kkt_residuals(&z, &sol.multipliers).unwrap().max()
    }

    #[test]
    fn case_1_both_rows_slack() {
        let (a1, a2) = ([2.0, -1.0], [0.5, 3.0]);
        let (u, sol) = solve(&a1, -1.0, &a2, -2.0);
        assert_eq!(sol.case, ClosedFormCase::Unconstrained);
        assert_eq!((u.as_slice(), sol.delta), ([0.0, 0.0].as_slice(), 0.0)); // (34)
        assert_eq!(sol.case.number(), 1);
    }

    #[test]
    fn case_2_matches_35() {
        let (a1, a2, b1, b2) = ([2.0, -1.0], [0.5, 3.0], 4.0, -20.0);
        let (u, sol) = solve(&a1, b1, &a2, b2);
        assert_eq!(sol.case, ClosedFormCase::SafetyActive);
        let n1 = dot(&a1, &a1);
        for j in 0..2 {
            assert!((u[j] - (-b1 / n1 * a1[j])).abs() < 1e-15); // (35)
        }
        assert_eq!(sol.delta, 0.0);
        // the printed region Omega_2: b_1 >= 0, b_2 <= a_2 a_1^T b_1 / |a_1|^2
        assert!(b1 >= 0.0 && b2 <= dot(&a2, &a1) * b1 / n1);
        assert!(kkt(&a1, b1, &a2, b2, &u, &sol) < 1e-15);
    }

    #[test]
    fn case_3_matches_36() {
        let (a1, a2, b1, b2) = ([2.0, -1.0], [0.5, 3.0], -50.0, 7.0);
        let (u, sol) = solve(&a1, b1, &a2, b2);
        assert_eq!(sol.case, ClosedFormCase::StabilityActive);
        let n2 = dot(&a2, &a2);
        for j in 0..2 {
            assert!((u[j] - (-M * b2 / (1.0 + M * n2) * a2[j])).abs() < 1e-15); // (36)
        }
        assert!((sol.delta - b2 / (1.0 + M * n2)).abs() < 1e-15);
        assert!(kkt(&a1, b1, &a2, b2, &u, &sol) < 1e-15);
    }

    /// (37) exactly as printed.
    fn printed_37(a1: &[f64], b1: f64, a2: &[f64], b2: f64) -> (Vec<f64>, f64) {
        let (n1, n2, c) = (dot(a1, a1), dot(a2, a2), dot(a1, a2));
        let den = n1 * (n2 + 1.0 / M) - c * c;
        let k1 = (n2 + 1.0 / M) * b1 - c * b2;
        let k2 = n1 * b2 - c * b1;
        let u = (0..a1.len())
            .map(|j| (-k1 * a1[j] - k2 * a2[j]) / den)
            .collect();
        (u, k2 / (M * n1 * (n2 + 1.0 / M) - M * c * c))
    }

    #[test]
    fn case_4_matches_37() {
        let (a1, a2, b1, b2) = ([2.0, -1.0], [0.5, 3.0], 3.0, 8.0);
        let (u, sol) = solve(&a1, b1, &a2, b2);
        assert_eq!(sol.case, ClosedFormCase::BothActive);
        let (u37, delta37) = printed_37(&a1, b1, &a2, b2);
        for j in 0..2 {
            assert!((u[j] - u37[j]).abs() < 1e-14, "{u:?} vs {u37:?}");
        }
        assert!((sol.delta - delta37).abs() < 1e-12);
        assert!(kkt(&a1, b1, &a2, b2, &u, &sol) < 1e-14);
    }

    #[test]
    fn case_4_outside_the_printed_region() {
        // safety u >= 0.05 (a_1 = -1, b_1 = 0.05 > 0 would be in the region; take b_1 < 0):
        // u >= -0.05, while the stability row alone would give u = -m b_2/(1+m) ~ -0.099
        let (a1, a2, b1, b2) = ([-1.0], [1.0], -0.05, 10.0);
        let (u, sol) = solve(&a1, b1, &a2, b2);
        assert_eq!(sol.case, ClosedFormCase::BothActive);
        assert!(b1 < 0.0, "the printed Omega_4 requires b_1 > 0");
        assert!((u[0] + 0.05).abs() < 1e-15 && (sol.delta - 9.95).abs() < 1e-12);
        assert!(sol.multipliers.iter().all(|l| *l > 0.0));
        let (u37, _) = printed_37(&a1, b1, &a2, b2);
        assert!((u[0] - u37[0]).abs() < 1e-15);
        assert!(kkt(&a1, b1, &a2, b2, &u, &sol) < 1e-15);
        // and case 3's candidate is infeasible there
        let u3 = -M * b2 / (1.0 + M);
        assert!(a1[0] * u3 + b1 > 0.0);
    }

    #[test]
    fn zero_safety_gain() {
        let mut u = [7.0; 2];
        let e = solve_barrier_clf(&[0.0, 0.0], 1e-6, &[1.0, 2.0], 3.0, M, &mut u).unwrap_err();
        assert_eq!(
            e,
            QpError::PrimalInfeasible {
                rows: RowSet::single(0)
            }
        );
        assert_eq!(u, [7.0; 2], "u written on error");
        let sol = solve_barrier_clf(&[0.0, 0.0], 0.0, &[1.0, 2.0], 3.0, M, &mut u).unwrap();
        assert!(sol.safety_gain_zero);
        assert_eq!(sol.case, ClosedFormCase::StabilityActive);
        assert!((u[0] + M * 3.0 / (1.0 + 5.0 * M)).abs() < 1e-15);
        let sol = solve_barrier_clf(&[0.0, 0.0], -1.0, &[1.0, 2.0], -3.0, M, &mut u).unwrap();
        assert_eq!(sol.case, ClosedFormCase::Unconstrained);
        // the general solver agrees: the zero row with b = -b_1 < 0 is infeasible by itself
        let qp = barrier_clf_qp(&[0.0, 0.0], 1e-6, &[1.0, 2.0], 3.0, M).unwrap();
        let mut solver = ClarabelQp::new(3, 2, QpSettings::default()).unwrap();
        assert_eq!(
            solver.solve(&qp, &mut [0.0; 3]),
            Err(QpError::PrimalInfeasible {
                rows: RowSet::single(0)
            })
        );
    }

    #[test]
    fn input_errors() {
        let mut u = [0.0; 2];
        assert!(matches!(
            solve_barrier_clf(&[1.0, 2.0], 0.0, &[1.0], 0.0, M, &mut u),
            Err(QpError::DimensionMismatch {
                what: "stability gain a_2",
                expected: 2,
                found: 1
            })
        ));
        assert!(matches!(
            solve_barrier_clf(&[1.0, 2.0], 0.0, &[1.0, 1.0], 0.0, M, &mut [0.0; 3]),
            Err(QpError::DimensionMismatch { what: "u", .. })
        ));
        assert_eq!(
            solve_barrier_clf(&[1.0, f64::NAN], 0.0, &[1.0, 1.0], 0.0, M, &mut u),
            Err(QpError::NonFinite {
                field: super::super::DataField::Constraints,
                row: 0,
                col: 1
            })
        );
        assert_eq!(
            solve_barrier_clf(&[1.0, 1.0], 0.0, &[1.0, 1.0], f64::INFINITY, M, &mut u),
            Err(QpError::NonFinite {
                field: super::super::DataField::Bounds,
                row: 1,
                col: 0
            })
        );
        let e = solve_barrier_clf(&[1.0, 1.0], 0.0, &[1.0, 1.0], 0.0, 0.0, &mut u).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid value 0 for slack_weight: must be positive"
        );
        assert!(solve_barrier_clf(&[], 0.0, &[], 0.0, M, &mut []).is_err());
    }

    fn gain(len: usize) -> impl Strategy<Value = Vec<f64>> {
        prop::collection::vec(
            prop_oneof![
                1 => Just(0.0),
                6 => (-2.0f64..4.0, any::<bool>()).prop_map(|(e, s)| if s { 10f64.powf(e) } else { -10f64.powf(e) }),
            ],
            len,
        )
    }

    fn bound(max_exp: f64) -> impl Strategy<Value = f64> {
        (-3.0f64..max_exp, any::<bool>())
            .prop_map(|(e, s)| if s { 10f64.powf(e) } else { -10f64.powf(e) })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        /// The closed form equals Clarabel's solution of the same QP, and its case is the set
        /// of rows with positive multipliers.
        #[test]
        fn equals_the_clarabel_solution(
            (a1, a2) in (1usize..5).prop_flat_map(|p| (gain(p), gain(p))),
            // the DRCBF ranges: barrier right-hand sides up to ~1e4, CLF ones up to ~1e7
            b1 in bound(4.0),
            b2 in bound(7.0),
            weight_exp in -3.0f64..0.0,
        ) {
            let m = 10f64.powf(weight_exp);
            let mut u = vec![0.0; a1.len()];
            let closed = solve_barrier_clf(&a1, b1, &a2, b2, m, &mut u);
            let qp = barrier_clf_qp(&a1, b1, &a2, b2, m).unwrap();
            let mut solver = ClarabelQp::new(a1.len() + 1, 2, QpSettings::default()).unwrap();
            let mut z = vec![0.0; a1.len() + 1];
            let general = solver.solve(&qp, &mut z);
            match closed {
                Err(e) => {
                    prop_assert_eq!(&e, &QpError::PrimalInfeasible { rows: RowSet::single(0) });
                    prop_assert_eq!(general, Err(e));
                }
                Ok(sol) => {
                    let report = general.unwrap();
                    let mut zc = u.clone();
                    zc.push(sol.delta);
                    let size = zc.iter().fold(1.0f64, |acc, v| acc.max(v.abs()));
                    for (x, y) in zc.iter().zip(&z) {
                        prop_assert!((x - y).abs() <= 1e-7 * size, "closed {:?} vs Clarabel {:?} ({:?})", zc, z, sol);
                    }
                    let obj = qp.objective(&zc).unwrap();
                    prop_assert!((obj - report.objective).abs() <= 1e-9 * obj.abs().max(1.0));
                    let r = qp.kkt_residuals(&zc, &sol.multipliers).unwrap();
                    // u and delta are exact to rounding; the multipliers inherit the
                    // conditioning of stationarity (the library's check_tolerance is 1e-7)
                    prop_assert!(r.primal <= 1e-12 && r.complementarity <= 1e-9 && r.stationarity <= 1e-7, "{:?} {:?}", r, sol);
                    // the case names the rows it treats as active: those hold with equality,
                    // and every row with a clearly positive multiplier is among them
                    let in_case = match sol.case {
                        ClosedFormCase::Unconstrained => [false, false],
                        ClosedFormCase::SafetyActive => [true, false],
                        ClosedFormCase::StabilityActive => [false, true],
                        ClosedFormCase::BothActive => [true, true],
                    };
                    let active = qp.active_rows(&zc, 1e-9).unwrap();
                    let lambda_size = 1.0 + sol.multipliers[0].abs() + sol.multipliers[1].abs();
                    let binding = |i: usize| sol.multipliers[i] > 1e-9 * lambda_size;
                    for i in 0..2 {
                        prop_assert!(!in_case[i] || active.contains(i), "{:?} but row {} is slack", sol.case, i);
                        prop_assert!(in_case[i] || sol.multipliers[i] == 0.0);
                        prop_assert!(!binding(i) || in_case[i], "{:?} misses binding row {}", sol.case, i);
                    }
                    for i in 0..2 {
                        if binding(i) {
                            prop_assert!(report.active.contains(i));
                        }
                    }
                }
            }
        }
    }
}
