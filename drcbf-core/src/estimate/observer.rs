//! High-order disturbance observer (9) for one disturbed state channel.
//!
//! For a state channel `x_i` with nominal rate `nu = f_i(x) + (g(x) u)_i` and an additive
//! disturbance `d_i`, i.e. `x_i' = nu + d_i`, the observer of order `q >= 1` estimates
//! `w = [d_i, d_i', ..., d_i^(q-1)]` by
//!
//! ```text
//! xi'   = A (xi + L x_i) - L [ nu + C (xi + L x_i) ]                       (9)
//! w_hat = xi + L x_i
//! ```
//!
//! with `A` the `q x q` up-shift matrix (ones on the superdiagonal), `C = [1, 0, ..., 0]`
//! and `L = [l_1, ..., l_q]^T`. The paper writes `xi in R^n`; the dimension is the
//! observer order `q`. The estimation error `e = w - w_hat` obeys
//!
//! ```text
//! e' = (A - L C) e + [0, ..., 0, d_i^(q)]^T                                (10)
//! ```
//!
//! and `A_bar = A - L C` is a companion matrix whose characteristic polynomial is
//! `s^q + l_1 s^(q-1) + ... + l_q`, so the gains follow from the desired poles
//! ([`ObserverGains::from_poles`]). Starting from `xi(0) = -L x_i(0)`
//! ([`DisturbanceObserver::reset`]) gives `w_hat(0) = 0`, hence `|e(0)| <= [delta_0, ...,
//! delta_(q-1)]` under Assumption 1: the starting point of the bounds (11) in
//! [`crate::estimate::bound`].
//!
//! Two time bases are provided:
//!
//! - [`DisturbanceObserver`]: the continuous form, with [`DisturbanceObserver::rate`] for
//!   integrating `xi` alongside the plant;
//! - [`DiscreteObserver`]: the exact sampled form for a sample time `T`. Writing (9) as
//!   `xi' = A_bar xi + A_bar L x_i - L nu`, the zero-order hold of `x_i` and `nu` over a
//!   sample gives `xi_(k+1) = Phi xi_k + Gamma_x x_i(k) + Gamma_nu nu_k` with
//!   `Phi = e^(A_bar T)`; a first-order hold (inputs linear between samples) is offered as
//!   well, because `x_i` is never constant over a sample when `d_i != 0`: see
//!   [`DiscreteObserver::step_first_order_hold`].

use nalgebra::{Complex, DMatrix, Schur};
use thiserror::Error;

/// Relative tolerance for matching a complex pole with its conjugate partner.
const CONJUGATE_TOLERANCE: f64 = 1e-9;

/// Iteration budget (per unit of order) of the Schur iteration that finds the poles.
const SCHUR_ITERATIONS_PER_ORDER: usize = 1_000;

/// Newton steps used to polish each computed pole on the characteristic polynomial.
const NEWTON_POLISH_STEPS: usize = 8;

/// Errors of observer construction and evaluation.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum ObserverError {
    /// No gains or poles were given.
    #[error("an observer needs order q >= 1: got an empty list of gains or poles")]
    EmptyGains,
    /// A gain is NaN or infinite.
    #[error("observer gain l_{index} = {value} is not finite")]
    NonFiniteGain {
        /// 1-based index of the gain (`l_1 .. l_q`).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A - L C has an eigenvalue with non-negative real part.
    #[error(
        "A - L C is not Hurwitz for gains {gains:?}: its rightmost eigenvalue is \
         {}{:+}i (every eigenvalue needs a negative real part)",
        rightmost.re, rightmost.im
    )]
    NotHurwitz {
        /// The gains `l_1 .. l_q`.
        gains: Vec<f64>,
        /// The eigenvalue of `A - L C` with the largest real part.
        rightmost: Complex<f64>,
    },
    /// A requested pole is NaN or infinite.
    #[error("observer pole {index} is not finite: {}{:+}i", pole.re, pole.im)]
    NonFinitePole {
        /// 0-based position in the pole list.
        index: usize,
        /// The offending pole.
        pole: Complex<f64>,
    },
    /// A requested pole does not lie in the open left half plane.
    #[error(
        "observer pole {index} = {}{:+}i is not stable: the error dynamics (10) need \
         Re(pole) < 0",
        pole.re, pole.im
    )]
    UnstablePole {
        /// 0-based position in the pole list.
        index: usize,
        /// The offending pole.
        pole: Complex<f64>,
    },
    /// A complex pole has no conjugate partner, so the gains would not be real.
    #[error(
        "observer pole {index} = {}{:+}i has no conjugate partner in the list: complex \
         poles must come in conjugate pairs for real gains",
        pole.re, pole.im
    )]
    UnpairedComplexPole {
        /// 0-based position in the pole list.
        index: usize,
        /// The offending pole.
        pole: Complex<f64>,
    },
    /// Expanding the poles overflowed.
    #[error("expanding the poles into gains gave a non-finite gain l_{index}")]
    GainOverflow {
        /// 1-based index of the gain that overflowed.
        index: usize,
    },
    /// The eigenvalue iteration on A - L C did not converge.
    #[error("the eigenvalues of A - L C did not converge for gains {gains:?}")]
    EigenvalueFailure {
        /// The gains `l_1 .. l_q`.
        gains: Vec<f64>,
    },
    /// The sample time is not a finite positive number.
    #[error("the sample time must be finite and positive, got {value}")]
    InvalidSampleTime {
        /// The offending sample time.
        value: f64,
    },
    /// The matrix exponential of the discretisation is not finite.
    #[error("the discretisation e^((A - L C) T) is not finite for T = {sample_time}")]
    NonFiniteDiscretization {
        /// The sample time.
        sample_time: f64,
    },
    /// A slice passed to the observer has the wrong length.
    #[error("`{what}` has length {found}, the observer order is {expected}")]
    DimensionMismatch {
        /// Name of the argument.
        what: &'static str,
        /// The observer order `q`.
        expected: usize,
        /// The length that was passed.
        found: usize,
    },
}

/// Gains `L = [l_1, ..., l_q]` of the observer (9), with the poles of `A - L C`.
///
/// Both constructors guarantee that `A - L C` is Hurwitz.
///
/// ```
/// use drcbf_core::estimate::observer::ObserverGains;
/// // The UAV observer of Section IV: poles -40 and -60.
/// let gains = ObserverGains::from_real_poles(&[-40.0, -60.0])?;
/// assert_eq!(gains.gains(), &[100.0, 2400.0]);
/// // And back: the poles of A - L C for l = (100, 2400).
/// let back = ObserverGains::new(&[100.0, 2400.0])?;
/// let mut re: Vec<f64> = back.poles().iter().map(|p| p.re).collect();
/// re.sort_by(f64::total_cmp);
/// assert!((re[0] + 60.0).abs() < 1e-9 && (re[1] + 40.0).abs() < 1e-9);
/// # Ok::<(), drcbf_core::estimate::observer::ObserverError>(())
/// ```
///
/// Two gain sets are equal when their gains are equal (the order in which the poles are
/// listed does not matter).
#[derive(Clone, Debug)]
pub struct ObserverGains {
    l: Vec<f64>,
    poles: Vec<Complex<f64>>,
}

impl PartialEq for ObserverGains {
    fn eq(&self, other: &Self) -> bool {
        self.l == other.l
    }
}

impl ObserverGains {
    /// Gains given directly; the poles are computed as the eigenvalues of the companion
    /// matrix `A - L C` (Schur iteration on the balanced matrix, polished by Newton steps
    /// on `s^q + l_1 s^(q-1) + ... + l_q`).
    ///
    /// Fails if the list is empty, a gain is not finite, or `A - L C` is not Hurwitz
    /// (checked both by the Routh criterion on the characteristic polynomial and by the
    /// computed eigenvalues).
    pub fn new(l: &[f64]) -> Result<Self, ObserverError> {
        if l.is_empty() {
            return Err(ObserverError::EmptyGains);
        }
        if let Some((k, &value)) = l.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ObserverError::NonFiniteGain {
                index: k + 1,
                value,
            });
        }
        let mut poles = companion_roots(l)?;
        poles.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        let rightmost = poles
            .iter()
            .copied()
            .max_by(|a, b| a.re.total_cmp(&b.re))
            .unwrap_or_default();
        if !routh_hurwitz(l) || rightmost.re >= 0.0 {
            return Err(ObserverError::NotHurwitz {
                gains: l.to_vec(),
                rightmost,
            });
        }
        Ok(Self {
            l: l.to_vec(),
            poles,
        })
    }

    /// Gains that place the eigenvalues of `A - L C` at `poles`: the coefficients of
    /// `prod_j (s - p_j) = s^q + l_1 s^(q-1) + ... + l_q`.
    ///
    /// Every pole needs `Re < 0`; a pole with non-zero imaginary part needs its conjugate
    /// in the list (matched to a relative tolerance of 1e-9 and then made exact).
    pub fn from_poles(poles: &[Complex<f64>]) -> Result<Self, ObserverError> {
        if poles.is_empty() {
            return Err(ObserverError::EmptyGains);
        }
        for (index, &pole) in poles.iter().enumerate() {
            if !(pole.re.is_finite() && pole.im.is_finite()) {
                return Err(ObserverError::NonFinitePole { index, pole });
            }
            if pole.re >= 0.0 {
                return Err(ObserverError::UnstablePole { index, pole });
            }
        }
        let paired = pair_conjugates(poles)?;
        // Expand prod (s - p_j): coefficient k multiplies s^(q-k).
        let mut coeffs = vec![Complex::new(1.0, 0.0)];
        for &p in &paired {
            let mut next = vec![Complex::new(0.0, 0.0); coeffs.len() + 1];
            for (k, &c) in coeffs.iter().enumerate() {
                next[k] += c;
                next[k + 1] -= c * p;
            }
            coeffs = next;
        }
        let l: Vec<f64> = coeffs.iter().skip(1).map(|c| c.re).collect();
        if let Some(k) = l.iter().position(|v| !v.is_finite()) {
            return Err(ObserverError::GainOverflow { index: k + 1 });
        }
        Ok(Self { l, poles: paired })
    }

    /// Convenience for real poles: `from_poles` with zero imaginary parts.
    pub fn from_real_poles(poles: &[f64]) -> Result<Self, ObserverError> {
        let complex: Vec<Complex<f64>> = poles.iter().map(|&p| Complex::new(p, 0.0)).collect();
        Self::from_poles(&complex)
    }

    /// The observer order `q`.
    pub fn order(&self) -> usize {
        self.l.len()
    }

    /// The gains `[l_1, ..., l_q]`.
    pub fn gains(&self) -> &[f64] {
        &self.l
    }

    /// The eigenvalues of `A - L C` (the observer poles): the requested ones when built
    /// with [`Self::from_poles`], the computed ones when built with [`Self::new`].
    pub fn poles(&self) -> &[Complex<f64>] {
        &self.poles
    }

    /// The error matrix `A_bar = A - L C` of (10): `-l_(k+1)` in the first column, ones
    /// on the superdiagonal.
    pub fn error_matrix(&self) -> DMatrix<f64> {
        companion(&self.l)
    }

    /// The characteristic polynomial `s^q + l_1 s^(q-1) + ... + l_q` of `A - L C` at `s`.
    pub fn characteristic_polynomial(&self, s: Complex<f64>) -> Complex<f64> {
        horner(&self.l, s).0
    }
}

/// `A - L C` for gains `l`.
fn companion(l: &[f64]) -> DMatrix<f64> {
    let q = l.len();
    let mut a = DMatrix::zeros(q, q);
    for (k, &lk) in l.iter().enumerate() {
        a[(k, 0)] = -lk;
        if k + 1 < q {
            a[(k, k + 1)] += 1.0;
        }
    }
    a
}

/// `(p(s), p'(s))` for `p(s) = s^q + l_1 s^(q-1) + ... + l_q`.
fn horner(l: &[f64], s: Complex<f64>) -> (Complex<f64>, Complex<f64>) {
    let mut p = Complex::new(1.0, 0.0);
    let mut dp = Complex::new(0.0, 0.0);
    for &lk in l {
        dp = dp * s + p;
        p = p * s + lk;
    }
    (p, dp)
}

/// Routh criterion: `s^q + l_1 s^(q-1) + ... + l_q` has all roots in the open left half
/// plane iff every entry of the first column of the Routh array is positive.
fn routh_hurwitz(l: &[f64]) -> bool {
    let coeffs: Vec<f64> = core::iter::once(1.0).chain(l.iter().copied()).collect();
    let mut prev: Vec<f64> = coeffs.iter().step_by(2).copied().collect();
    let mut curr: Vec<f64> = coeffs.iter().skip(1).step_by(2).copied().collect();
    for _ in 0..l.len() {
        let pivot = curr.first().copied().unwrap_or(0.0);
        if pivot <= 0.0 {
            return false;
        }
        let p0 = prev.first().copied().unwrap_or(0.0);
        let next: Vec<f64> = (0..prev.len().saturating_sub(1))
            .map(|j| {
                let a = prev.get(j + 1).copied().unwrap_or(0.0);
                let b = curr.get(j + 1).copied().unwrap_or(0.0);
                (pivot * a - p0 * b) / pivot
            })
            .collect();
        prev = curr;
        curr = next;
    }
    true
}

/// Roots of the characteristic polynomial of `A - L C`.
fn companion_roots(l: &[f64]) -> Result<Vec<Complex<f64>>, ObserverError> {
    let q = l.len();
    if q == 1 {
        return Ok(vec![Complex::new(-l[0], 0.0)]);
    }
    // Diagonal balancing D^-1 A_bar D with D = diag(rho^k): for l_k ~ rho^k all entries
    // become O(rho). The eigenvalues are unchanged.
    let lq = l[q - 1].abs();
    let rho = if lq > 0.0 {
        lq.powf(1.0 / q as f64)
    } else {
        1.0
    };
    let mut balanced = companion(l);
    if rho.is_finite() && rho > 0.0 {
        for i in 0..q {
            for j in 0..q {
                balanced[(i, j)] *= rho.powi(j as i32 - i as i32);
            }
        }
    }
    let failure = || ObserverError::EigenvalueFailure { gains: l.to_vec() };
    let schur = Schur::try_new(balanced, f64::EPSILON, SCHUR_ITERATIONS_PER_ORDER * q)
        .ok_or_else(failure)?;
    let mut roots: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
    if roots
        .iter()
        .any(|r| !(r.re.is_finite() && r.im.is_finite()))
    {
        return Err(failure());
    }
    for r in &mut roots {
        *r = polish_root(l, *r);
    }
    Ok(roots)
}

/// A few Newton steps on the characteristic polynomial, each kept only if it lowers the
/// residual. Conjugate inputs give conjugate outputs and real inputs stay real.
fn polish_root(l: &[f64], mut z: Complex<f64>) -> Complex<f64> {
    let mut residual = horner(l, z).0.norm();
    for _ in 0..NEWTON_POLISH_STEPS {
        let (p, dp) = horner(l, z);
        if dp.norm() == 0.0 {
            break;
        }
        let candidate = z - p / dp;
        let r = horner(l, candidate).0.norm();
        if r.is_finite() && r < residual {
            z = candidate;
            residual = r;
        } else {
            break;
        }
    }
    z
}

/// Checks that complex poles come in conjugate pairs and returns the list with each
/// partner replaced by the exact conjugate of the first member of its pair.
fn pair_conjugates(poles: &[Complex<f64>]) -> Result<Vec<Complex<f64>>, ObserverError> {
    let mut out = poles.to_vec();
    let mut used = vec![false; poles.len()];
    for i in 0..poles.len() {
        if used[i] || poles[i].im == 0.0 {
            continue;
        }
        let target = poles[i].conj();
        let scale = poles[i].norm();
        let partner = (0..poles.len()).find(|&j| {
            j != i
                && !used[j]
                && poles[j].im != 0.0
                && poles[j].im.signum() != poles[i].im.signum()
                && (poles[j] - target).norm() <= CONJUGATE_TOLERANCE * scale
        });
        match partner {
            Some(j) => {
                used[i] = true;
                used[j] = true;
                out[j] = target;
            }
            None => {
                return Err(ObserverError::UnpairedComplexPole {
                    index: i,
                    pole: poles[i],
                });
            }
        }
    }
    Ok(out)
}

/// `w_hat = xi + L x_i` into `w_hat`.
fn estimate_into(l: &[f64], xi: &[f64], x_i: f64, w_hat: &mut [f64]) -> Result<(), ObserverError> {
    check_len("w_hat", l.len(), w_hat.len())?;
    for ((w, &s), &lk) in w_hat.iter_mut().zip(xi).zip(l) {
        *w = s + lk * x_i;
    }
    Ok(())
}

fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), ObserverError> {
    if expected == found {
        Ok(())
    } else {
        Err(ObserverError::DimensionMismatch {
            what,
            expected,
            found,
        })
    }
}

/// What the saturation and bound stages need from an observer of either time base.
pub trait Observer {
    /// The gains (and poles) of the observer.
    fn gains(&self) -> &ObserverGains;

    /// The observer order `q`.
    fn order(&self) -> usize {
        self.gains().order()
    }

    /// The auxiliary state `xi`.
    fn xi(&self) -> &[f64];

    /// Restart with `w_hat = 0`: `xi = -L x_i`.
    fn reset(&mut self, x_i: f64);

    /// The estimate `w_hat = xi + L x_i` of `[d_i, d_i', ..., d_i^(q-1)]`;
    /// `w_hat.len()` must be `q`.
    fn estimate(&self, x_i: f64, w_hat: &mut [f64]) -> Result<(), ObserverError>;
}

/// The continuous-time observer (9) of one channel.
///
/// ```
/// use drcbf_core::estimate::observer::{DisturbanceObserver, Observer, ObserverGains};
/// let gains = ObserverGains::from_real_poles(&[-40.0, -60.0])?;
/// let mut obs = DisturbanceObserver::new(gains);
/// // Channel x' = nu + d with d = 2 (constant), nu = 0, x(0) = 1; explicit Euler.
/// let (mut x, h, d) = (1.0, 1e-4, 2.0);
/// obs.reset(x);
/// let mut xi_dot = [0.0; 2];
/// for _ in 0..10_000 {
///     obs.rate(x, 0.0, &mut xi_dot)?;
///     for (s, r) in obs.xi_mut().iter_mut().zip(&xi_dot) {
///         *s += h * r;
///     }
///     x += h * d;
/// }
/// let mut w_hat = [0.0; 2];
/// obs.estimate(x, &mut w_hat)?;
/// assert!((w_hat[0] - d).abs() < 1e-6 && w_hat[1].abs() < 1e-4);
/// # Ok::<(), drcbf_core::estimate::observer::ObserverError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct DisturbanceObserver {
    gains: ObserverGains,
    xi: Vec<f64>,
}

impl DisturbanceObserver {
    /// An observer with `xi = 0`; call [`Observer::reset`] with the first measurement.
    pub fn new(gains: ObserverGains) -> Self {
        let xi = vec![0.0; gains.order()];
        Self { gains, xi }
    }

    /// Mutable access to `xi`, e.g. for an integrator that owns the time stepping.
    pub fn xi_mut(&mut self) -> &mut [f64] {
        &mut self.xi
    }

    /// `xi'` of (9) at the observer's own state; `nu = f_i(x) + (g(x) u)_i` is the nominal
    /// rate of the channel. `xi_dot.len()` must be `q`.
    pub fn rate(&self, x_i: f64, nu: f64, xi_dot: &mut [f64]) -> Result<(), ObserverError> {
        self.rate_with(&self.xi, x_i, nu, xi_dot)
    }

    /// `xi'` of (9) at an arbitrary auxiliary state `xi` (for the stages of a
    /// Runge-Kutta step): `xi'_k = w_(k+1) - l_(k+1) (nu + w_0)` with `w = xi + L x_i` and
    /// `w_q = 0`.
    pub fn rate_with(
        &self,
        xi: &[f64],
        x_i: f64,
        nu: f64,
        xi_dot: &mut [f64],
    ) -> Result<(), ObserverError> {
        let l = &self.gains.l;
        let q = l.len();
        check_len("xi", q, xi.len())?;
        check_len("xi_dot", q, xi_dot.len())?;
        let w = |k: usize| xi[k] + l[k] * x_i;
        let innovation = nu + w(0);
        for (k, out) in xi_dot.iter_mut().enumerate() {
            let shifted = if k + 1 < q { w(k + 1) } else { 0.0 };
            *out = shifted - l[k] * innovation;
        }
        Ok(())
    }

    /// The sampled form for sample time `sample_time`, starting from this observer's `xi`.
    pub fn discretize(&self, sample_time: f64) -> Result<DiscreteObserver, ObserverError> {
        let mut d = DiscreteObserver::new(self.gains.clone(), sample_time)?;
        d.xi.copy_from_slice(&self.xi);
        Ok(d)
    }
}

impl Observer for DisturbanceObserver {
    fn gains(&self) -> &ObserverGains {
        &self.gains
    }
    fn xi(&self) -> &[f64] {
        &self.xi
    }
    fn reset(&mut self, x_i: f64) {
        for (s, &lk) in self.xi.iter_mut().zip(&self.gains.l) {
            *s = -lk * x_i;
        }
    }
    fn estimate(&self, x_i: f64, w_hat: &mut [f64]) -> Result<(), ObserverError> {
        estimate_into(&self.gains.l, &self.xi, x_i, w_hat)
    }
}

/// The observer (9) sampled exactly with sample time `T`.
///
/// From `xi' = A_bar xi + B [x_i, nu]^T` with `A_bar = A - L C` and `B = [A_bar L, -L]`:
///
/// ```text
/// zero-order hold:   xi_(k+1) = Phi xi_k + Gamma_x x_i(k) + Gamma_nu nu_k
/// first-order hold:  xi_(k+1) = Phi xi_k + Gamma0 [x_i(k), nu_k] + Gamma1 [x_i(k+1), nu_(k+1)]
/// Phi = e^(A_bar T),  Gamma = int_0^T e^(A_bar s) ds B,
/// Gamma0 = Gamma - Gamma2 / T,  Gamma1 = Gamma2 / T,  Gamma2 = int_0^T e^(A_bar (T-s)) B s ds
/// ```
///
/// All matrices come from one exponential of the block matrix
/// `[[A_bar, B, 0], [0, 0, I], [0, 0, 0]] T` (Van Loan), computed at construction; the
/// steps allocate nothing.
///
/// The zero-order hold is exact when `x_i` and `nu` are constant over the sample. They
/// rarely are: with `x_i' = nu + d` the measurement ramps, and holding it makes the
/// observer see a staircase whose jumps kick `w_hat` by `L (x_i(k+1) - x_i(k))`. The
/// first-order hold is exact for inputs linear over the sample, which removes that
/// sampling error to first order (see the tests for the size of both).
///
/// The continuous bounds of [`crate::estimate::bound`] do not cover this sampling error;
/// [`crate::estimate::sampled::SampledBound`] adds the term that does, given declared
/// intersample bounds of the channel.
///
/// ```
/// use drcbf_core::estimate::observer::{DiscreteObserver, Observer, ObserverGains};
/// let gains = ObserverGains::from_real_poles(&[-40.0, -60.0])?;
/// let mut obs = DiscreteObserver::new(gains, 1e-3)?;
/// let (mut x, d) = (0.0, 2.0);
/// obs.reset(x);
/// for _ in 0..1_000 {
///     let x_next = x + 1e-3 * d; // x' = nu + d with nu = 0
///     obs.step_first_order_hold(x, x_next, 0.0, 0.0);
///     x = x_next;
/// }
/// let mut w_hat = [0.0; 2];
/// obs.estimate(x, &mut w_hat)?;
/// assert!((w_hat[0] - d).abs() < 1e-9 && w_hat[1].abs() < 1e-7);
/// # Ok::<(), drcbf_core::estimate::observer::ObserverError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct DiscreteObserver {
    gains: ObserverGains,
    sample_time: f64,
    /// `Phi`, row-major `q x q`.
    phi: Vec<f64>,
    /// Zero-order hold input columns.
    gamma_x: Vec<f64>,
    gamma_nu: Vec<f64>,
    /// First-order hold input columns: weights of the samples at k and at k + 1.
    foh_x0: Vec<f64>,
    foh_nu0: Vec<f64>,
    foh_x1: Vec<f64>,
    foh_nu1: Vec<f64>,
    xi: Vec<f64>,
    next: Vec<f64>,
}

impl DiscreteObserver {
    /// The sampled observer with `xi = 0`; fails if `sample_time` is not finite and
    /// positive or the exponential is not finite.
    pub fn new(gains: ObserverGains, sample_time: f64) -> Result<Self, ObserverError> {
        if !(sample_time.is_finite() && sample_time > 0.0) {
            return Err(ObserverError::InvalidSampleTime { value: sample_time });
        }
        let q = gains.order();
        let a_bar = gains.error_matrix();
        let l = DMatrix::from_column_slice(q, 1, &gains.l);
        let b_x = &a_bar * &l;
        // Block matrix [[A_bar, B, 0], [0, 0, I2], [0, 0, 0]] * T, size q + 4.
        let n = q + 4;
        let mut m = DMatrix::zeros(n, n);
        m.view_mut((0, 0), (q, q)).copy_from(&a_bar);
        m.view_mut((0, q), (q, 1)).copy_from(&b_x);
        m.view_mut((0, q + 1), (q, 1)).copy_from(&(-&l));
        m[(q, q + 2)] = 1.0;
        m[(q + 1, q + 3)] = 1.0;
        let e = (m * sample_time).exp();
        if e.iter().any(|v| !v.is_finite()) {
            return Err(ObserverError::NonFiniteDiscretization { sample_time });
        }
        let mut phi = Vec::with_capacity(q * q);
        for i in 0..q {
            for j in 0..q {
                phi.push(e[(i, j)]);
            }
        }
        let col = |c: usize| -> Vec<f64> { (0..q).map(|i| e[(i, c)]).collect() };
        let gamma_x = col(q);
        let gamma_nu = col(q + 1);
        let gamma2_x = col(q + 2);
        let gamma2_nu = col(q + 3);
        let foh_x1: Vec<f64> = gamma2_x.iter().map(|g| g / sample_time).collect();
        let foh_nu1: Vec<f64> = gamma2_nu.iter().map(|g| g / sample_time).collect();
        let foh_x0 = gamma_x.iter().zip(&foh_x1).map(|(g, f)| g - f).collect();
        let foh_nu0 = gamma_nu.iter().zip(&foh_nu1).map(|(g, f)| g - f).collect();
        Ok(Self {
            gains,
            sample_time,
            phi,
            gamma_x,
            gamma_nu,
            foh_x0,
            foh_nu0,
            foh_x1,
            foh_nu1,
            xi: vec![0.0; q],
            next: vec![0.0; q],
        })
    }

    /// The sample time `T`.
    pub fn sample_time(&self) -> f64 {
        self.sample_time
    }

    /// `Phi = e^((A - L C) T)`, row-major `q x q`.
    pub fn phi(&self) -> &[f64] {
        &self.phi
    }

    /// The zero-order-hold input columns `(Gamma_x, Gamma_nu)`.
    pub fn gamma(&self) -> (&[f64], &[f64]) {
        (&self.gamma_x, &self.gamma_nu)
    }

    /// Mutable access to `xi`.
    pub fn xi_mut(&mut self) -> &mut [f64] {
        &mut self.xi
    }

    /// One sample with `x_i` and `nu` held at their values at sample `k`:
    /// `xi <- Phi xi + Gamma_x x_i + Gamma_nu nu`. Allocates nothing.
    pub fn step(&mut self, x_i: f64, nu: f64) {
        let q = self.xi.len();
        for (i, out) in self.next.iter_mut().enumerate() {
            let row = &self.phi[i * q..(i + 1) * q];
            let free: f64 = row.iter().zip(&self.xi).map(|(p, s)| p * s).sum();
            *out = free + self.gamma_x[i] * x_i + self.gamma_nu[i] * nu;
        }
        core::mem::swap(&mut self.xi, &mut self.next);
    }

    /// One sample with `x_i` and `nu` linear between their values at samples `k` and
    /// `k + 1` (call after measuring `x_i(k+1)`; `nu_next` is the nominal rate at the end
    /// of the sample with the input that was applied over it). Allocates nothing.
    pub fn step_first_order_hold(&mut self, x_i: f64, x_i_next: f64, nu: f64, nu_next: f64) {
        let q = self.xi.len();
        for (i, out) in self.next.iter_mut().enumerate() {
            let row = &self.phi[i * q..(i + 1) * q];
            let free: f64 = row.iter().zip(&self.xi).map(|(p, s)| p * s).sum();
            *out = free
                + self.foh_x0[i] * x_i
                + self.foh_nu0[i] * nu
                + self.foh_x1[i] * x_i_next
                + self.foh_nu1[i] * nu_next;
        }
        core::mem::swap(&mut self.xi, &mut self.next);
    }
}

impl Observer for DiscreteObserver {
    fn gains(&self) -> &ObserverGains {
        &self.gains
    }
    fn xi(&self) -> &[f64] {
        &self.xi
    }
    fn reset(&mut self, x_i: f64) {
        for (s, &lk) in self.xi.iter_mut().zip(&self.gains.l) {
            *s = -lk * x_i;
        }
    }
    fn estimate(&self, x_i: f64, w_hat: &mut [f64]) -> Result<(), ObserverError> {
        estimate_into(&self.gains.l, &self.xi, x_i, w_hat)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn c(re: f64, im: f64) -> Complex<f64> {
        Complex::new(re, im)
    }

    fn sorted(mut v: Vec<Complex<f64>>) -> Vec<Complex<f64>> {
        v.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        v
    }

    /// Classical RK4 of `xi' = rate(xi, x(t), nu(t))` over `[0, t_end]` with `n` steps.
    fn rk4_xi(
        obs: &DisturbanceObserver,
        xi0: &[f64],
        x: impl Fn(f64) -> f64,
        nu: impl Fn(f64) -> f64,
        t_end: f64,
        n: usize,
    ) -> Vec<f64> {
        let q = xi0.len();
        let h = t_end / n as f64;
        let mut xi = xi0.to_vec();
        let (mut k1, mut k2, mut k3, mut k4) =
            (vec![0.0; q], vec![0.0; q], vec![0.0; q], vec![0.0; q]);
        let mut tmp = vec![0.0; q];
        for s in 0..n {
            let t = s as f64 * h;
            obs.rate_with(&xi, x(t), nu(t), &mut k1).unwrap();
            for i in 0..q {
                tmp[i] = xi[i] + 0.5 * h * k1[i];
            }
            obs.rate_with(&tmp, x(t + 0.5 * h), nu(t + 0.5 * h), &mut k2)
                .unwrap();
            for i in 0..q {
                tmp[i] = xi[i] + 0.5 * h * k2[i];
            }
            obs.rate_with(&tmp, x(t + 0.5 * h), nu(t + 0.5 * h), &mut k3)
                .unwrap();
            for i in 0..q {
                tmp[i] = xi[i] + h * k3[i];
            }
            obs.rate_with(&tmp, x(t + h), nu(t + h), &mut k4).unwrap();
            for i in 0..q {
                xi[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        xi
    }

    #[test]
    fn uav_gains_from_poles() {
        let g = ObserverGains::from_real_poles(&[-40.0, -60.0]).unwrap();
        assert_eq!(g.gains(), &[100.0, 2400.0]);
        assert_eq!(g.order(), 2);
        assert_eq!(g.poles(), &[c(-40.0, 0.0), c(-60.0, 0.0)]);
        assert_eq!(g, ObserverGains::new(&[100.0, 2400.0]).unwrap());
    }

    #[test]
    fn complex_gains_from_poles_by_hand() {
        // (s + 3 - 4i)(s + 3 + 4i) = s^2 + 6 s + 25
        let g = ObserverGains::from_poles(&[c(-3.0, 4.0), c(-3.0, -4.0)]).unwrap();
        assert_eq!(g.gains(), &[6.0, 25.0]);
        // (s + 1)(s^2 + 4 s + 13) = s^3 + 5 s^2 + 17 s + 13
        let g = ObserverGains::from_poles(&[c(-2.0, 3.0), c(-1.0, 0.0), c(-2.0, -3.0)]).unwrap();
        assert_eq!(g.gains(), &[5.0, 17.0, 13.0]);
    }

    #[test]
    fn poles_from_gains_by_hand() {
        let p = sorted(
            ObserverGains::new(&[100.0, 2400.0])
                .unwrap()
                .poles()
                .to_vec(),
        );
        assert!((p[0] - c(-60.0, 0.0)).norm() < 1e-10 && (p[1] - c(-40.0, 0.0)).norm() < 1e-10);
        let p = sorted(ObserverGains::new(&[6.0, 25.0]).unwrap().poles().to_vec());
        assert!((p[0] - c(-3.0, -4.0)).norm() < 1e-12 && (p[1] - c(-3.0, 4.0)).norm() < 1e-12);
        let p = sorted(
            ObserverGains::new(&[5.0, 17.0, 13.0])
                .unwrap()
                .poles()
                .to_vec(),
        );
        let want = [c(-2.0, -3.0), c(-2.0, 3.0), c(-1.0, 0.0)];
        for (a, b) in p.iter().zip(&want) {
            assert!((a - b).norm() < 1e-12, "{a} vs {b}");
        }
        let p = ObserverGains::new(&[7.5]).unwrap().poles().to_vec();
        assert_eq!(p, vec![c(-7.5, 0.0)]);
    }

    #[test]
    fn error_matrix_is_the_companion_of_the_gains() {
        let g = ObserverGains::new(&[5.0, 17.0, 13.0]).unwrap();
        let a = g.error_matrix();
        let want =
            DMatrix::from_row_slice(3, 3, &[-5.0, 1.0, 0.0, -17.0, 0.0, 1.0, -13.0, 0.0, 0.0]);
        assert_eq!(a, want);
        // det(s I - A_bar) = p(s) at a few real s (independent: LU determinant).
        for s in [-3.3, 0.0, 0.7, 2.5] {
            let det = (DMatrix::identity(3, 3) * s - &a).determinant();
            let p = g.characteristic_polynomial(c(s, 0.0));
            assert!((det - p.re).abs() < 1e-10 * (1.0 + det.abs()) && p.im == 0.0);
        }
    }

    #[test]
    fn rejects_bad_gains_and_poles() {
        assert_eq!(ObserverGains::new(&[]), Err(ObserverError::EmptyGains));
        assert_eq!(
            ObserverGains::from_poles(&[]),
            Err(ObserverError::EmptyGains)
        );
        assert!(matches!(
            ObserverGains::new(&[1.0, f64::NAN]),
            Err(ObserverError::NonFiniteGain { index: 2, .. })
        ));
        for l in [
            &[-1.0, 2.0][..],
            &[0.0, 1.0],
            &[1.0, 1.0, 10.0],
            &[1.0, 0.0],
            &[-3.0],
        ] {
            let err = ObserverGains::new(l).unwrap_err();
            assert!(
                matches!(err, ObserverError::NotHurwitz { .. }),
                "{l:?}: {err}"
            );
            assert!(err.to_string().contains("not Hurwitz"));
        }
        // s^3 + s^2 + s + 10: positive coefficients, yet l1 l2 < l3: a pole with Re > 0.
        if let Err(ObserverError::NotHurwitz { rightmost, .. }) =
            ObserverGains::new(&[1.0, 1.0, 10.0])
        {
            assert!(rightmost.re > 0.0);
        }
        assert!(matches!(
            ObserverGains::from_poles(&[c(-1.0, 0.0), c(0.0, 0.0)]),
            Err(ObserverError::UnstablePole { index: 1, .. })
        ));
        assert!(matches!(
            ObserverGains::from_poles(&[c(-1.0, 2.0), c(-1.0, 2.0)]),
            Err(ObserverError::UnpairedComplexPole { index: 0, .. })
        ));
        assert!(matches!(
            ObserverGains::from_poles(&[c(-1.0, 0.0), c(-1.0, 2.0)]),
            Err(ObserverError::UnpairedComplexPole { index: 1, .. })
        ));
        assert!(matches!(
            ObserverGains::from_poles(&[c(f64::NAN, 0.0)]),
            Err(ObserverError::NonFinitePole { index: 0, .. })
        ));
        assert!(matches!(
            ObserverGains::from_real_poles(&[-1e200, -1e200]),
            Err(ObserverError::GainOverflow { index: 2 })
        ));
    }

    #[test]
    fn dimension_errors() {
        let obs = DisturbanceObserver::new(ObserverGains::new(&[6.0, 25.0]).unwrap());
        let err = obs.estimate(0.0, &mut [0.0; 3]).unwrap_err();
        assert_eq!(
            err,
            ObserverError::DimensionMismatch {
                what: "w_hat",
                expected: 2,
                found: 3
            }
        );
        assert!(obs.rate(0.0, 0.0, &mut [0.0; 1]).is_err());
        assert!(obs.rate_with(&[0.0], 0.0, 0.0, &mut [0.0; 2]).is_err());
        for t in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                obs.discretize(t),
                Err(ObserverError::InvalidSampleTime { .. })
            ));
        }
    }

    #[test]
    fn reset_zeroes_the_estimate() {
        let mut obs = DisturbanceObserver::new(ObserverGains::new(&[5.0, 17.0, 13.0]).unwrap());
        obs.reset(-220.0);
        let mut w = [1.0; 3];
        obs.estimate(-220.0, &mut w).unwrap();
        assert_eq!(w, [0.0; 3]);
        let mut d = obs.discretize(0.01).unwrap();
        d.reset(3.0);
        d.estimate(3.0, &mut w).unwrap();
        assert_eq!(w, [0.0; 3]);
    }

    /// Estimate after `t_end` of the continuous observer on `x' = nu(t) + d(t)`.
    fn simulate(gains: &ObserverGains, d: impl Fn(f64) -> f64 + Copy, t_end: f64) -> Vec<f64> {
        // nu(t) = cos(3 t); x(t) = x0 + sin(3 t)/3 + int d, the integral by fine Simpson.
        let int_d = move |t: f64| {
            let n = 200;
            let h = t / n as f64;
            let mut s = d(0.0) + d(t);
            for k in 1..n {
                s += if k % 2 == 1 { 4.0 } else { 2.0 } * d(k as f64 * h);
            }
            s * h / 3.0
        };
        let x = move |t: f64| 1.5 + (3.0 * t).sin() / 3.0 + int_d(t);
        let nu = |t: f64| (3.0 * t).cos();
        let mut obs = DisturbanceObserver::new(gains.clone());
        obs.reset(x(0.0));
        let xi = rk4_xi(&obs, obs.xi(), x, nu, t_end, 4000);
        obs.xi_mut().copy_from_slice(&xi);
        let mut w = vec![0.0; gains.order()];
        obs.estimate(x(t_end), &mut w).unwrap();
        w
    }

    #[test]
    fn estimate_converges_to_constant_and_ramp() {
        for poles in [&[-20.0][..], &[-40.0, -60.0], &[-20.0, -30.0, -40.0]] {
            let g = ObserverGains::from_real_poles(poles).unwrap();
            let w = simulate(&g, |_| 2.0, 2.0);
            assert!((w[0] - 2.0).abs() < 1e-9, "{poles:?}: {w:?}");
            assert!(w[1..].iter().all(|v| v.abs() < 1e-6), "{poles:?}: {w:?}");
        }
        // Ramp d = 1 + 0.5 t: exact for q >= 2 (d'' = 0), steady lag b / l_1 for q = 1.
        let ramp = |t: f64| 1.0 + 0.5 * t;
        let g = ObserverGains::from_real_poles(&[-40.0, -60.0]).unwrap();
        let w = simulate(&g, ramp, 2.0);
        assert!(
            (w[0] - ramp(2.0)).abs() < 1e-8 && (w[1] - 0.5).abs() < 1e-6,
            "{w:?}"
        );
        let g = ObserverGains::from_real_poles(&[-20.0]).unwrap();
        let w = simulate(&g, ramp, 2.0);
        assert!((w[0] - (ramp(2.0) - 0.5 / 20.0)).abs() < 1e-8, "{w:?}");
    }

    #[test]
    fn rate_gives_the_error_dynamics_10() {
        // With x' = nu + d: d/dt w_hat = xi' + L x' must equal A_bar w_hat + L d, which is
        // (10) rewritten for w_hat (w' = A w + sigma).
        let g = ObserverGains::new(&[5.0, 17.0, 13.0]).unwrap();
        let obs = DisturbanceObserver::new(g.clone());
        let a = g.error_matrix();
        let (xi, x, nu, d) = ([0.3, -1.2, 2.0], 0.7, -0.4, 1.9);
        let mut xi_dot = [0.0; 3];
        obs.rate_with(&xi, x, nu, &mut xi_dot).unwrap();
        let w_hat: Vec<f64> = (0..3).map(|k| xi[k] + g.gains()[k] * x).collect();
        for i in 0..3 {
            let lhs = xi_dot[i] + g.gains()[i] * (nu + d);
            let rhs: f64 = (0..3).map(|j| a[(i, j)] * w_hat[j]).sum::<f64>() + g.gains()[i] * d;
            assert!((lhs - rhs).abs() < 1e-12, "{i}: {lhs} vs {rhs}");
        }
    }

    #[test]
    fn zero_order_hold_matches_rk4_with_held_inputs() {
        for poles in [
            vec![c(-40.0, 0.0), c(-60.0, 0.0)],
            vec![c(-5.0, 30.0), c(-5.0, -30.0)],
            vec![c(-10.0, 0.0), c(-20.0, 15.0), c(-20.0, -15.0)],
            vec![c(-25.0, 0.0)],
        ] {
            let g = ObserverGains::from_poles(&poles).unwrap();
            let mut obs = DisturbanceObserver::new(g.clone());
            for (k, s) in obs.xi_mut().iter_mut().enumerate() {
                *s = 0.5 - k as f64;
            }
            let t = 2e-3;
            let mut d = obs.discretize(t).unwrap();
            let (x, nu) = (1.7, -0.9);
            d.step(x, nu);
            let want = rk4_xi(&obs, obs.xi(), |_| x, |_| nu, t, 2000);
            for (a, b) in d.xi().iter().zip(&want) {
                assert!(
                    (a - b).abs() < 1e-10 * (1.0 + b.abs()),
                    "{poles:?}: {a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn first_order_hold_matches_rk4_with_linear_inputs() {
        let g =
            ObserverGains::from_poles(&[c(-10.0, 0.0), c(-20.0, 15.0), c(-20.0, -15.0)]).unwrap();
        let mut obs = DisturbanceObserver::new(g);
        obs.xi_mut().copy_from_slice(&[0.2, -0.1, 3.0]);
        let t = 5e-3;
        let (x0, x1, n0, n1) = (1.0, 1.3, -2.0, 0.5);
        let mut d = obs.discretize(t).unwrap();
        d.step_first_order_hold(x0, x1, n0, n1);
        let x = |s: f64| x0 + (x1 - x0) * s / t;
        let nu = |s: f64| n0 + (n1 - n0) * s / t;
        let want = rk4_xi(&obs, obs.xi(), x, nu, t, 2000);
        for (a, b) in d.xi().iter().zip(&want) {
            assert!((a - b).abs() < 1e-10 * (1.0 + b.abs()), "{a} vs {b}");
        }
    }

    #[test]
    fn sampling_error_of_the_zero_order_hold_and_its_removal() {
        // Constant d on x' = d: the zero-order hold settles at w_hat = (I - Phi)^-1 L d T
        // (closed form), i.e. about L d T / 2 off (d, 0); the first-order hold is exact.
        let g = ObserverGains::from_real_poles(&[-40.0, -60.0]).unwrap();
        let (t, dist) = (1e-3, 2.0);
        let mut zoh = DiscreteObserver::new(g.clone(), t).unwrap();
        let mut foh = zoh.clone();
        let mut x = 0.0;
        zoh.reset(x);
        foh.reset(x);
        for _ in 0..2000 {
            let x1 = x + dist * t;
            zoh.step(x, 0.0);
            foh.step_first_order_hold(x, x1, 0.0, 0.0);
            x = x1;
        }
        let (mut wz, mut wf) = ([0.0; 2], [0.0; 2]);
        zoh.estimate(x, &mut wz).unwrap();
        foh.estimate(x, &mut wf).unwrap();
        assert!((wf[0] - dist).abs() < 1e-9 && wf[1].abs() < 1e-7, "{wf:?}");
        let phi = DMatrix::from_row_slice(2, 2, zoh.phi());
        let l = nalgebra::DVector::from_column_slice(g.gains());
        let closed = (DMatrix::identity(2, 2) - phi)
            .lu()
            .solve(&(l * (dist * t)))
            .unwrap();
        assert!((wz[0] - closed[0]).abs() < 1e-9 && (wz[1] - closed[1]).abs() < 1e-6);
        let bias = [wz[0] - dist, wz[1]];
        let half = [100.0 * dist * t / 2.0, 2400.0 * dist * t / 2.0];
        assert!(
            (bias[0] - half[0]).abs() < 0.02 * half[0],
            "{bias:?} vs {half:?}"
        );
        assert!(
            (bias[1] - half[1]).abs() < 0.02 * half[1],
            "{bias:?} vs {half:?}"
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        #[test]
        fn poles_round_trip(
            reals in proptest::collection::vec(-80.0..-0.5f64, 0..3),
            pairs in proptest::collection::vec((-50.0..-0.5f64, 0.1..60.0f64), 0..2),
        ) {
            let mut poles: Vec<Complex<f64>> = reals.iter().map(|&r| c(r, 0.0)).collect();
            for &(re, im) in &pairs {
                poles.push(c(re, im));
                poles.push(c(re, -im));
            }
            prop_assume!(!poles.is_empty());
            // Keep the poles apart so that root finding is well conditioned.
            let scale = poles.iter().map(|p| p.norm()).fold(0.0, f64::max);
            for i in 0..poles.len() {
                for j in i + 1..poles.len() {
                    prop_assume!((poles[i] - poles[j]).norm() > 0.05 * scale);
                }
            }
            let g = ObserverGains::from_poles(&poles).unwrap();
            let back = ObserverGains::new(g.gains()).unwrap();
            for (a, b) in sorted(back.poles().to_vec()).iter().zip(&sorted(poles.clone())) {
                prop_assert!((a - b).norm() < 1e-7 * scale, "{} vs {}", a, b);
            }
            // Each computed pole is a root of the characteristic polynomial.
            for p in back.poles() {
                let (v, dv) = horner(g.gains(), *p);
                prop_assert!(v.norm() <= 1e-8 * dv.norm() * scale);
            }
        }

        #[test]
        fn routh_agrees_with_the_eigenvalues(l in proptest::collection::vec(-5.0..20.0f64, 1..5)) {
            let roots = companion_roots(&l).unwrap();
            let max_re = roots.iter().map(|r| r.re).fold(f64::NEG_INFINITY, f64::max);
            prop_assume!(max_re.abs() > 1e-6);
            prop_assert_eq!(routh_hurwitz(&l), max_re < 0.0);
            prop_assert_eq!(ObserverGains::new(&l).is_ok(), max_re < 0.0);
        }
    }
}
