//! The exact worst-case estimation-error bound of the observer (9), tabulated so that
//! every value it returns is an upper bound.
//!
//! # The worst case
//!
//! The error obeys (10), `e' = A_bar e + sigma`, `sigma = d^(q) e_q`, so
//!
//! ```text
//! e(t) = e^(A_bar t) e(0) + int_0^t e^(A_bar (t - s)) e_q d^(q)(s) ds.
//! ```
//!
//! Over the box `|e(0)| <= delta_bar(0) = [delta_0, ..., delta_(q-1)]` the supremum of
//! `|e_i(t)|` of the free response is `sum_j |(e^(A_bar t))_ij| delta_j`, attained at the
//! corner `e_j(0) = delta_j sign((e^(A_bar t))_ij)`; over all `|d^(q)| <= delta_q` that of
//! the forced response is `delta_q int_0^t |(e^(A_bar s) e_q)_i| ds` (substitute `s -> t -
//! s`), attained by the bang-bang input `d^(q)(s) = delta_q sign((e^(A_bar (t - s)) e_q)_i)`.
//! Both are attained together, so for every `i` the exact worst case is
//!
//! ```text
//! eps(t) = |e^(A_bar t)| delta_bar(0) + delta_q int_0^t |e^(A_bar s) e_q| ds
//! ```
//!
//! with `|.|` element-wise: the free part is `|M(t)| delta_bar(0)` and the forced part is
//! `delta_q` times the integral of the modulus of the last column of `M(s) = e^(A_bar s)`.
//!
//! # Tabulation as an upper bound
//!
//! `M` is marched over cells `[t_k, t_k + h_k]` with `M_(k+1) = e^(A_bar h_k) M_k`
//! (nalgebra's Pade exponential, computed once per cell length; cell lengths are `h_0 2^m`,
//! `h_0 = 10^-3 / max |lambda|`). On a cell every entry `y` of `M` satisfies, with
//! `tau = t - t_k`, `theta = tau / h`:
//!
//! ```text
//! |y(t)| <= |(1 - theta) y(t_k) + theta y(t_(k+1))| + theta (1 - theta) h^2 / 2 * B
//! int_cell |y| <= h * int_0^1 |(1 - s) y(t_k) + s y(t_(k+1))| ds + h^3 / 12 * B
//! B = (E_h |A_bar^2 M_k|)_entry  >=  sup_cell |y''|
//! ```
//!
//! The first line is the linear interpolation error `tau (h - tau) / 2 sup |y''|`; its
//! integral over the cell is `h^3 / 12 sup |y''|`. `y'' = (e^(A_bar tau) A_bar^2
//! M_k)_entry`, so `sup |y''| <= B` as soon as `E_h >= sup_(0 <= tau <= h) |e^(A_bar tau)|`
//! element-wise; `E_(h_0) = e^(|A_bar| h_0)` (the series of `e^(|A| tau)` dominates that of
//! `e^(A tau)` term by term) and `E_(2h) = max(E_h, E_h |e^(A_bar h)|)` (for `tau` in
//! `[h, 2h]`, `e^(A_bar tau) = e^(A_bar (tau - h)) e^(A_bar h)`). The integral of the
//! modulus of the linear interpolant is computed exactly, also across a sign change.
//!
//! The table stores `M_k` at the nodes, the curvature terms of each cell and the running
//! upper integral of the last column. An evaluation inside a cell applies the first line
//! to every entry of `M` (so a zero crossing of an entry costs nothing) and the second line
//! up to `t` (monotone in `t`, capped by the next node's value). Every tabulated and
//! interpolated value is therefore an upper bound of the exact quantity; the cell lengths
//! only decide how tight it is. They follow the curvature indicator
//!
//! ```text
//! max_i max( h^2 (B delta_bar)_i / (8 (|M_k| delta_bar)_i),
//!            h^2 delta_q B_(i,q) / (12 sigma ((|M_k| delta_bar)_i + forced_i(t_k))) )
//! ```
//!
//! (the free curvature relative to the free part; the forced curvature relative to the
//! bound accumulated over the slowest time constant `1 / sigma`, `sigma = min_j
//! -Re(lambda_j)`): a cell is halved while the indicator exceeds `tolerance` and the next
//! one doubled when it stays below `tolerance / 8`.
//!
//! # Tail
//!
//! The table ends at the first node `t_H` with `r = max_i (R delta_bar)_i / delta_bar_i
//! <= tail_ratio`, `R = |e^(A_bar t_H)|`. For `t` in `[m t_H, (m + 1) t_H)`, `m >= 1`,
//! `|e^(A_bar t)| <= S_0 R^m` with `S_0 >= sup_[0, t_H] |e^(A_bar s)|` (from the cells:
//! `max(|y(t_k)|, |y(t_(k+1))|) + h^2 / 8 B` per cell), and `R^m delta_bar <= r^m
//! delta_bar`. Hence for `t >= t_H`
//!
//! ```text
//! free(t)   <= r^m S_0 delta_bar           for t in [m t_H, (m + 1) t_H)
//! forced(t) <= forced(t_H) + delta_q c / (1 - r) J_0 delta_bar,
//! c = max_i (R e_q)_i / delta_bar_i,  J_0 >= int_0^t_H |e^(A_bar s)| ds (from the cells)
//! ```
//!
//! (`e_q <= c delta_bar`, and the integral over `[m t_H, (m + 1) t_H]` is at most
//! `J_0 R^m`), and the steady state reported is `forced(t_H) + delta_q c / (1 - r) J_0
//! delta_bar`. A relative margin of `1e-9` on every returned value covers floating-point
//! rounding in the exponentials and products (about `1e-13` relative); there is no
//! interval arithmetic.

use nalgebra::{DMatrix, DVector};

use crate::estimate::bound::{BoundError, check_len, check_time, validate_deltas};
use crate::estimate::observer::ObserverGains;

/// Relative margin added to every tabulated worst-case value to cover floating-point
/// rounding in the matrix exponentials and products (about `1e-13` relative).
pub(crate) const WORST_CASE_ROUNDING_MARGIN: f64 = 1e-9;

/// First cell of the worst-case table, as a fraction of `1 / max |lambda|`.
const WORST_CASE_FIRST_STEP: f64 = 1e-3;

/// Number of step doublings available to the worst-case table.
const WORST_CASE_LEVELS: usize = 60;

/// Accuracy and size settings of [`WorstCaseBound`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorstCaseSettings {
    /// Target relative size of the curvature term of a cell (how much the table may
    /// exceed the exact worst case); in `(0, 0.1]`.
    pub tolerance: f64,
    /// The table ends at the first node `t_H` where `|e^(A_bar t_H)| delta_bar <=
    /// tail_ratio delta_bar` element-wise; in `(0, 0.5]`.
    pub tail_ratio: f64,
    /// Maximum number of cells before construction fails.
    pub max_cells: usize,
}

impl Default for WorstCaseSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-5,
            tail_ratio: 1e-12,
            max_cells: 1_000_000,
        }
    }
}

impl WorstCaseSettings {
    fn validate(&self) -> Result<(), BoundError> {
        if !(self.tolerance > 0.0 && self.tolerance <= 0.1) {
            return Err(BoundError::InvalidSettings {
                field: "tolerance",
                value: self.tolerance,
                reason: "must lie in (0, 0.1]",
            });
        }
        if !(self.tail_ratio > 0.0 && self.tail_ratio <= 0.5) {
            return Err(BoundError::InvalidSettings {
                field: "tail_ratio",
                value: self.tail_ratio,
                reason: "must lie in (0, 0.5]",
            });
        }
        if self.max_cells == 0 {
            return Err(BoundError::InvalidSettings {
                field: "max_cells",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        Ok(())
    }
}

/// The exact worst-case bound `|e^(A_bar t)| delta_bar(0) + delta_q int_0^t |e^(A_bar s)
/// e_q| ds`, tabulated at construction so that every evaluation is an upper bound.
///
/// The mathematics, the quadrature that makes the table an upper bound and the tail
/// beyond the table are in the [module documentation](self).
///
/// ```
/// use drcbf_core::estimate::bound::DiagonalizationBound;
/// use drcbf_core::estimate::worst_case::WorstCaseBound;
/// use drcbf_core::estimate::observer::ObserverGains;
/// let gains = ObserverGains::from_real_poles(&[-40.0, -60.0])?;
/// let delta = [4.0, 3.0, 2.0];
/// let exact = WorstCaseBound::new(&gains, &delta)?;
/// let diag = DiagonalizationBound::new(&gains, &delta)?;
/// let (mut e, mut d) = ([0.0; 2], [0.0; 2]);
/// exact.steady_state(&mut e)?;
/// diag.steady_state(&mut d)?;
/// assert!((d[0] / e[0] - 5.0).abs() < 1e-3);
/// assert!((d[1] / e[1] - 2.6).abs() < 1e-3);
/// # Ok::<(), drcbf_core::estimate::bound::BoundError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct WorstCaseBound {
    q: usize,
    settings: WorstCaseSettings,
    /// Node times `t_0 = 0 < t_1 < ... < t_N = t_H`.
    times: Vec<f64>,
    /// `delta_bar(0)`.
    delta_bar: Vec<f64>,
    /// `delta_q`.
    delta_q: f64,
    /// `M_k = e^(A_bar t_k)`, node-major, each row-major `q x q`.
    nodes: Vec<f64>,
    /// `h_k^2 / 2 * B_k delta_bar`, cell-major.
    free_curvature: Vec<f64>,
    /// `delta_q h_k^3 / 2 * B_k e_q`, cell-major.
    column_curvature: Vec<f64>,
    /// Upper bound of `delta_q int_0^t_k |M e_q|`, node-major.
    forced: Vec<f64>,
    /// `r = max_i (|e^(A_bar t_H)| delta_bar)_i / delta_bar_i`.
    tail_decay: f64,
    /// `S_0 delta_bar`: the free part for `t` in `[m t_H, (m + 1) t_H)` is at most
    /// `r^m S_0 delta_bar`.
    tail_free: Vec<f64>,
    /// The steady state.
    steady: Vec<f64>,
}

/// One cell length of the worst-case table.
struct Level {
    h: f64,
    /// `e^(A_bar h)`.
    phi: DMatrix<f64>,
    /// `E_h >= sup_(0 <= tau <= h) |e^(A_bar tau)|` element-wise.
    sup: DMatrix<f64>,
}

/// The doubling table of cell lengths `h_0 2^m` with `e^(A_bar h)` and `E_h`.
struct Levels {
    /// `A_bar`.
    a: DMatrix<f64>,
    levels: Vec<Level>,
}

impl Levels {
    /// The first level: `h_0`, `e^(A_bar h_0)` and `E_(h_0) = e^(|A_bar| h_0)`.
    fn new(a: DMatrix<f64>, h0: f64) -> Result<Self, BoundError> {
        let a_abs = a.abs();
        let phi0 = (&a * h0).exp();
        let sup0 = (&a_abs * h0).exp();
        finite_matrix(&phi0, h0)?;
        finite_matrix(&sup0, h0)?;
        Ok(Self {
            a,
            levels: vec![Level {
                h: h0,
                phi: phi0,
                sup: sup0,
            }],
        })
    }

    /// Number of levels computed so far.
    fn len(&self) -> usize {
        self.levels.len()
    }

    /// Level `level` (`level < self.len()`).
    fn get(&self, level: usize) -> &Level {
        &self.levels[level]
    }

    /// Appends the next level: `2h`, `e^(A_bar 2h)` and `E_(2h) = max(E_h, E_h |e^(A_bar
    /// h)|)`.
    fn grow(&mut self) -> Result<(), BoundError> {
        let Some(prev) = self.levels.last() else {
            return Ok(());
        };
        let h_next = 2.0 * prev.h;
        let phi = (&self.a * h_next).exp();
        let sup = prev.sup.sup(&(&prev.sup * prev.phi.abs()));
        finite_matrix(&phi, h_next)?;
        finite_matrix(&sup, h_next)?;
        self.levels.push(Level {
            h: h_next,
            phi,
            sup,
        });
        Ok(())
    }
}

/// The error dynamics (10) as the table uses them.
struct Dynamics {
    q: usize,
    /// `delta_bar(0)`.
    db: DVector<f64>,
    /// `delta_q`.
    delta_q: f64,
    /// `A_bar^2`.
    a2: DMatrix<f64>,
    /// The slowest decay rate `min_j -Re(lambda_j)`.
    sigma: f64,
}

impl Dynamics {
    /// `r = max_i (|M| delta_bar)_i / delta_bar_i` for `m_abs = |M|`.
    fn decay_ratio(&self, m_abs: &DMatrix<f64>) -> f64 {
        (m_abs * &self.db)
            .iter()
            .zip(self.db.iter())
            .map(|(x, d)| x / d)
            .fold(0.0, f64::max)
    }

    /// The curvature indicator of a cell of length `h` starting at `M_k` (see the module
    /// documentation), with `b = E_h |A_bar^2 M_k|`, `bd = b delta_bar`, `fm = |M_k|
    /// delta_bar` and `g_now` the forced bound at `t_k`.
    fn indicator(
        &self,
        h: f64,
        b: &DMatrix<f64>,
        bd: &DVector<f64>,
        fm: &DVector<f64>,
        g_now: &[f64],
    ) -> f64 {
        let q = self.q;
        let h2 = h * h;
        (0..q)
            .map(|i| {
                let free_term = h2 * bd[i] / (8.0 * fm[i]);
                let forced_term =
                    h2 * self.delta_q * b[(i, q - 1)] / (12.0 * self.sigma * (fm[i] + g_now[i]));
                free_term.max(forced_term)
            })
            .fold(0.0, f64::max)
    }
}

/// The cell chosen at a node.
struct Cell {
    /// Its level in [`Levels`].
    level: usize,
    /// `B = E_h |A_bar^2 M_k|`.
    b: DMatrix<f64>,
    /// The curvature indicator.
    indicator: f64,
}

/// The table under construction: the nodes reached so far and the running `S_0`, `J_0`.
struct Table {
    times: Vec<f64>,
    nodes: Vec<f64>,
    free_curvature: Vec<f64>,
    column_curvature: Vec<f64>,
    forced: Vec<f64>,
    /// `S_0 >= sup_[0, t_k] |e^(A_bar s)|`.
    s0: DMatrix<f64>,
    /// `J_0 >= int_0^t_k |e^(A_bar s)| ds`.
    j0: DMatrix<f64>,
    /// `M_k`, the last node.
    m: DMatrix<f64>,
    /// `t_k`.
    t: f64,
}

impl Table {
    /// The table with the single node `t_0 = 0`, `M_0 = I`.
    fn start(q: usize) -> Self {
        let mut nodes = Vec::new();
        push_row_major(&mut nodes, &DMatrix::identity(q, q));
        Self {
            times: vec![0.0],
            nodes,
            free_curvature: Vec::new(),
            column_curvature: Vec::new(),
            forced: vec![0.0; q],
            s0: DMatrix::identity(q, q),
            j0: DMatrix::zeros(q, q),
            m: DMatrix::identity(q, q),
            t: 0.0,
        }
    }

    /// The upper bound of `delta_q int_0^t_k |M e_q|` at the last node.
    fn last_forced(&self, q: usize) -> &[f64] {
        &self.forced[self.forced.len() - q..]
    }

    /// The cell at the last node: starting from `level`, the level is lowered while the
    /// curvature indicator exceeds `tol` (down to level 0).
    fn choose_cell(
        &self,
        dynamics: &Dynamics,
        levels: &Levels,
        mut level: usize,
        tol: f64,
    ) -> Cell {
        let fm = self.m.abs() * &dynamics.db;
        let a2m = (&dynamics.a2 * &self.m).abs();
        let g_now = self.last_forced(dynamics.q);
        loop {
            let lev = levels.get(level);
            let b = &lev.sup * &a2m;
            let bd = &b * &dynamics.db;
            let indicator = dynamics.indicator(lev.h, &b, &bd, &fm, g_now);
            if indicator > tol && level > 0 {
                level -= 1;
                continue;
            }
            return Cell {
                level,
                b,
                indicator,
            };
        }
    }

    /// Appends the cell of length `lev.h` with curvature bound `b`: its curvature terms,
    /// the next node, the forced integral up to it, and the updates of `J_0` and `S_0`.
    fn push_cell(&mut self, dynamics: &Dynamics, lev: &Level, b: &DMatrix<f64>) {
        let (q, delta_q) = (dynamics.q, dynamics.delta_q);
        let h = lev.h;
        let m = &self.m;
        let m1 = &lev.phi * m;
        let bd = b * &dynamics.db;

        self.free_curvature
            .extend(bd.iter().map(|v| 0.5 * h * h * v));
        self.column_curvature
            .extend((0..q).map(|i| delta_q * 0.5 * h * h * h * b[(i, q - 1)]));
        push_row_major(&mut self.nodes, &m1);
        let base = self.forced.len() - q;
        for i in 0..q {
            let cell = h * abs_linear_integral(m[(i, q - 1)], m1[(i, q - 1)])
                + h * h * h / 12.0 * b[(i, q - 1)];
            let next = self.forced[base + i] + delta_q * cell;
            self.forced.push(next);
        }
        for i in 0..q {
            for j in 0..q {
                let (y0, y1, bij) = (m[(i, j)], m1[(i, j)], b[(i, j)]);
                self.j0[(i, j)] += h * abs_linear_integral(y0, y1) + h * h * h / 12.0 * bij;
                let sup = y0.abs().max(y1.abs()) + h * h / 8.0 * bij;
                self.s0[(i, j)] = self.s0[(i, j)].max(sup);
            }
        }
        self.t += h;
        self.times.push(self.t);
        self.m = m1;
    }

    /// Closes the table at `t_H = t_k` with the tail bound: `r`, `S_0 delta_bar` and the
    /// steady state `forced(t_H) + delta_q c / (1 - r) J_0 delta_bar`.
    fn finish(self, dynamics: &Dynamics, settings: WorstCaseSettings) -> WorstCaseBound {
        let (q, db, delta_q) = (dynamics.q, &dynamics.db, dynamics.delta_q);
        let r_mat = self.m.abs();
        let r = dynamics.decay_ratio(&r_mat);
        let c = (0..q)
            .map(|i| r_mat[(i, q - 1)] / db[i])
            .fold(0.0, f64::max);
        let tail_free: Vec<f64> = (&self.s0 * db).iter().copied().collect();
        let tail_forced = (&self.j0 * db) * (delta_q * c / (1.0 - r));
        let steady: Vec<f64> = self
            .last_forced(q)
            .iter()
            .zip(tail_forced.iter())
            .map(|(f, t)| f + t)
            .collect();
        WorstCaseBound {
            q,
            settings,
            times: self.times,
            delta_bar: db.iter().copied().collect(),
            delta_q,
            nodes: self.nodes,
            free_curvature: self.free_curvature,
            column_curvature: self.column_curvature,
            forced: self.forced,
            tail_decay: r,
            tail_free,
            steady,
        }
    }
}

fn push_row_major(out: &mut Vec<f64>, m: &DMatrix<f64>) {
    for i in 0..m.nrows() {
        out.extend(m.row(i).iter());
    }
}

fn finite_matrix(m: &DMatrix<f64>, step: f64) -> Result<(), BoundError> {
    if m.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(BoundError::NonFiniteExponential { step })
    }
}

/// `int_0^1 |(1 - s) a + s b| ds`.
pub(crate) fn abs_linear_integral(a: f64, b: f64) -> f64 {
    abs_linear_partial(a, b, 1.0)
}

/// `int_0^theta |(1 - s) a + s b| ds` for `theta` in `[0, 1]`, exact across a sign change.
fn abs_linear_partial(a: f64, b: f64, theta: f64) -> f64 {
    let g = a + (b - a) * theta;
    if a * g >= 0.0 {
        0.5 * theta * (a.abs() + g.abs())
    } else {
        let s0 = a / (a - b);
        0.5 * (s0 * a.abs() + (theta - s0) * g.abs())
    }
}

impl WorstCaseBound {
    /// The worst-case bound with [`WorstCaseSettings::default`].
    pub fn new(gains: &ObserverGains, delta: &[f64]) -> Result<Self, BoundError> {
        Self::with_settings(gains, delta, WorstCaseSettings::default())
    }

    /// The worst-case bound for an observer with `gains` and Assumption-1 bounds
    /// `delta = [delta_0, ..., delta_q, ...]` (entries beyond `delta_q` are not used).
    ///
    /// From `t = 0` cells are added one at a time: the cell length is chosen by the
    /// curvature indicator, the cell's data appended, and the table closed with its tail
    /// at the first node where `r <= tail_ratio`; after a cell with indicator below
    /// `tolerance / 8` the next one starts at twice the length.
    pub fn with_settings(
        gains: &ObserverGains,
        delta: &[f64],
        settings: WorstCaseSettings,
    ) -> Result<Self, BoundError> {
        let q = gains.order();
        validate_deltas(q, delta)?;
        settings.validate()?;
        let a = gains.error_matrix();
        let dynamics = Dynamics {
            q,
            db: DVector::from_column_slice(&delta[..q]),
            delta_q: delta[q],
            a2: &a * &a,
            sigma: gains
                .poles()
                .iter()
                .map(|p| -p.re)
                .fold(f64::INFINITY, f64::min),
        };
        let rho = gains.poles().iter().map(|p| p.norm()).fold(0.0, f64::max);
        let mut levels = Levels::new(a, WORST_CASE_FIRST_STEP / rho)?;
        let mut table = Table::start(q);
        let tol = settings.tolerance;
        let mut level = 0;
        loop {
            if table.times.len() > settings.max_cells {
                return Err(BoundError::TooManyCells {
                    max_cells: settings.max_cells,
                    reached: table.t,
                });
            }
            let cell = table.choose_cell(&dynamics, &levels, level, tol);
            level = cell.level;
            table.push_cell(&dynamics, levels.get(level), &cell.b);
            if dynamics.decay_ratio(&table.m.abs()) <= settings.tail_ratio {
                return Ok(table.finish(&dynamics, settings));
            }
            if cell.indicator < tol / 8.0 && level + 1 < WORST_CASE_LEVELS {
                level += 1;
                if levels.len() <= level {
                    levels.grow()?;
                }
            }
        }
    }

    /// The observer order `q`.
    pub fn order(&self) -> usize {
        self.q
    }

    /// The settings used.
    pub fn settings(&self) -> WorstCaseSettings {
        self.settings
    }

    /// `t_H`: the end of the table, beyond which the constant tail value is returned.
    pub fn horizon(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }

    /// Number of cells of the table.
    pub fn cells(&self) -> usize {
        self.times.len().saturating_sub(1)
    }

    /// An upper bound of the worst-case error at `t` (time since the observer started)
    /// into `eps` (`eps.len() == q`). Allocates nothing (a binary search and `O(q^2)`
    /// work).
    pub fn bound_at(&self, t: f64, eps: &mut [f64]) -> Result<(), BoundError> {
        check_time(t)?;
        check_len("eps", self.q, eps.len())?;
        let q = self.q;
        let n = self.cells();
        let scale = 1.0 + WORST_CASE_ROUNDING_MARGIN;
        let t_h = self.horizon();
        if t >= t_h || n == 0 {
            // t in [m t_H, (m + 1) t_H): free part <= r^m S_0 delta_bar.
            let m = if t_h > 0.0 { (t / t_h).floor() } else { 1.0 };
            let decay = self.tail_decay.powf(m.max(1.0));
            for ((o, s), f) in eps.iter_mut().zip(&self.steady).zip(&self.tail_free) {
                *o = (s + decay * f) * scale;
            }
            return Ok(());
        }
        let k = self.times.partition_point(|&tk| tk <= t).saturating_sub(1);
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let h = t1 - t0;
        let theta = ((t - t0) / h).clamp(0.0, 1.0);
        let (a, b) = (k * q, (k + 1) * q);
        let qq = q * q;
        let (m0, m1) = (&self.nodes[k * qq..b * q], &self.nodes[b * q..(k + 2) * qq]);
        for (i, o) in eps.iter_mut().enumerate() {
            let (r0, r1) = (&m0[i * q..(i + 1) * q], &m1[i * q..(i + 1) * q]);
            let interpolated: f64 = r0
                .iter()
                .zip(r1)
                .zip(&self.delta_bar)
                .map(|((y0, y1), d)| ((1.0 - theta) * y0 + theta * y1).abs() * d)
                .sum();
            let free = interpolated + theta * (1.0 - theta) * self.free_curvature[a + i];
            let partial = self.forced[a + i]
                + self.delta_q * h * abs_linear_partial(r0[q - 1], r1[q - 1], theta)
                + self.column_curvature[a + i] * theta * theta * (0.5 - theta / 3.0);
            let forced = partial.min(self.forced[b + i]);
            *o = (free + forced) * scale;
        }
        Ok(())
    }

    /// An upper bound of `lim_(t -> inf)` of the worst-case error, `delta_q int_0^inf
    /// |e^(A_bar s) e_q| ds`, into `eps`.
    pub fn steady_state(&self, eps: &mut [f64]) -> Result<(), BoundError> {
        check_len("eps", self.q, eps.len())?;
        let scale = 1.0 + WORST_CASE_ROUNDING_MARGIN;
        for (o, v) in eps.iter_mut().zip(&self.steady) {
            *o = v * scale;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Complex;

    fn c(re: f64, im: f64) -> Complex<f64> {
        Complex::new(re, im)
    }

    /// FNV-1a over the bits of every tabulated number.
    fn fingerprint(wc: &WorstCaseBound) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |v: f64| {
            for b in v.to_bits().to_le_bytes() {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        };
        for v in wc
            .times
            .iter()
            .chain(&wc.nodes)
            .chain(&wc.free_curvature)
            .chain(&wc.column_curvature)
            .chain(&wc.forced)
            .chain(&wc.tail_free)
            .chain(&wc.steady)
        {
            eat(*v);
        }
        eat(wc.tail_decay);
        h
    }

    /// Values of a table, recorded from the single-function construction this module
    /// replaced.
    struct Recorded {
        cells: usize,
        horizon: f64,
        fingerprint: u64,
        at: &'static [&'static [f64]],
        steady: &'static [f64],
    }

    const TIMES: [f64; 13] = [
        0.0, 1e-5, 3.7e-4, 2.1e-3, 0.0123, 0.05, 0.1337, 0.31, 0.77, 1.9, 4.2, 11.0, 30.0,
    ];

    /// The construction is arithmetic-for-arithmetic that of the recorded tables: every
    /// tabulated number, every evaluation and the steady state are bit-identical.
    #[test]
    fn tables_are_bit_identical_to_the_recorded_ones() {
        let cases: Vec<(ObserverGains, Vec<f64>)> = vec![
            (ObserverGains::new(&[25.0]).unwrap(), vec![3.0, 7.0]),
            (
                ObserverGains::from_real_poles(&[-40.0, -60.0]).unwrap(),
                vec![4.0, 3.0, 2.0],
            ),
            (
                ObserverGains::from_poles(&[c(-5.0, 20.0), c(-5.0, -20.0)]).unwrap(),
                vec![1.0, 2.0, 5.0],
            ),
            (
                ObserverGains::from_real_poles(&[-50.0, -50.0]).unwrap(),
                vec![4.0, 3.0, 2.0],
            ),
            (
                ObserverGains::from_poles(&[c(-30.0, 0.0), c(-20.0, 10.0), c(-20.0, -10.0)])
                    .unwrap(),
                vec![7.0, 4.5, 3.0, 2.0],
            ),
            (
                ObserverGains::from_poles(&[
                    c(-10.0, 0.0),
                    c(-20.0, 15.0),
                    c(-20.0, -15.0),
                    c(-35.0, 0.0),
                ])
                .unwrap(),
                vec![1.0, 2.0, 3.0, 4.0, 5.0],
            ),
        ];
        assert_eq!(cases.len(), RECORDED.len());
        for ((g, delta), want) in cases.iter().zip(RECORDED) {
            let q = g.order();
            let wc = WorstCaseBound::new(g, delta).unwrap();
            assert_eq!(wc.cells(), want.cells, "q = {q}");
            assert_eq!(wc.horizon().to_bits(), want.horizon.to_bits(), "q = {q}");
            assert_eq!(fingerprint(&wc), want.fingerprint, "q = {q}");
            let mut e = vec![0.0; q];
            for (&t, &at) in TIMES.iter().zip(want.at) {
                wc.bound_at(t, &mut e).unwrap();
                assert!(e == at, "q = {q}, t = {t}: {e:?} vs {at:?}");
            }
            wc.steady_state(&mut e).unwrap();
            assert!(e == want.steady, "q = {q}: {e:?} vs {:?}", want.steady);
        }
    }

    const RECORDED: &[Recorded] = &[
        Recorded {
            cells: 6910,
            horizon: 1.1054000000000945,
            fingerprint: 0x905f84723e656340,
            at: &[
                &[3.0000000030000002],
                &[2.999320650663766],
                &[2.974967738930791],
                &[2.860894478585125],
                &[2.279973459165341],
                &[1.0592961648927894],
                &[0.376148760663672],
                &[0.28117236952293523],
                &[0.28000075811628933],
                &[0.2800007462506235],
                &[0.2800007462476354],
                &[0.2800007462476354],
                &[0.2800007462476354],
            ],
            steady: &[0.2800007462476354],
        },
        Recorded {
            cells: 6940,
            horizon: 0.818216666666616,
            fingerprint: 0xda52757cae7e9fb1,
            at: &[
                &[4.000000004, 3.0000000030000002],
                &[3.996033537055617, 3.095971718174773],
                &[3.855154539379919, 6.487153260345465],
                &[3.2296046905373847, 21.141261682955193],
                &[0.8657154219795521, 66.6576696929872],
                &[0.4986476894318413, 42.04886896646862],
                &[0.035609803203076495, 2.2496548202331024],
                &[0.0008667901078866341, 0.08534284184972663],
                &[0.0008333352237552252, 0.08333351799038448],
                &[0.0008333352234133733, 0.08333351796987937],
                &[0.0008333352234133733, 0.08333351796987937],
                &[0.0008333352234133733, 0.08333351796987937],
                &[0.0008333352234133733, 0.08333351796987937],
            ],
            steady: &[0.0008333352234133733, 0.08333351796987937],
        },
        Recorded {
            cells: 33021,
            horizon: 5.650740513474979,
            fingerprint: 0xc0e57f36e30d037d,
            at: &[
                &[1.000000001, 2.000000002],
                &[0.9999199841066823, 2.004299747865984],
                &[0.997016786434014, 2.158749806420053],
                &[0.9824608580829983, 2.8915539831403287],
                &[0.8780541025652514, 6.865714167874996],
                &[0.32737443752968004, 15.307885496449483],
                &[0.554780233271115, 6.028988545872639],
                &[0.24261568807530726, 1.3263821715139796],
                &[0.053386656247375396, 0.8433373328902378],
                &[0.031548637861390165, 0.6844783170973398],
                &[0.03148297464673866, 0.6839020684787427],
                &[0.03148297396001848, 0.6839020564645975],
                &[0.03148297395895577, 0.683902056447907],
            ],
            steady: &[0.03148297395895577, 0.683902056447907],
        },
        Recorded {
            cells: 5311,
            horizon: 0.7084200000000449,
            fingerprint: 0x6f0a5fc989accaa8,
            at: &[
                &[4.000000004, 3.0000000030000002],
                &[3.9960344918203785, 3.099969754433309],
                &[3.855129437489559, 6.63241226472417],
                &[3.228837951702015, 21.895583463779776],
                &[0.8526381206298235, 69.14168429233203],
                &[0.505392935932418, 41.969676589603225],
                &[0.02970746496757547, 1.7789748183194678],
                &[0.0008109325861928572, 0.08058434237902101],
                &[0.0008000011513958006, 0.08000011323216456],
                &[0.0008000011474044304, 0.08000011315617324],
                &[0.0008000011474044304, 0.08000011315617324],
                &[0.0008000011474044304, 0.08000011315617324],
                &[0.0008000011474044304, 0.08000011315617324],
            ],
            steady: &[0.0008000011474044304, 0.08000011315617324],
        },
        Recorded {
            cells: 12846,
            horizon: 1.688499999999871,
            fingerprint: 0xbe35ac30c5297501,
            at: &[
                &[7.000000007000001, 4.5000000045, 3.0000000030000002],
                &[6.995151346291723, 4.61899345928218, 4.049673569727769],
                &[6.821872193278409, 8.854017467618862, 41.35504690970867],
                &[6.027901439578132, 27.921453841226203, 207.94764750413157],
                &[2.467451129135509, 103.95218077979165, 835.4713971453269],
                &[1.527181414524768, 114.36554833337347, 673.1247096638042],
                &[0.07338810259059866, 8.64988988107456, 410.4359956904614],
                &[0.05387808539425497, 2.7545159606807945, 34.80046055406983],
                &[
                    0.00013505216423209123,
                    0.009377771440698195,
                    0.22766009303087184,
                ],
                &[
                    0.00013354850864487236,
                    0.009349629566081014,
                    0.2270298662472953,
                ],
                &[
                    0.00013354850161636532,
                    0.009349629424829675,
                    0.22702986518640975,
                ],
                &[
                    0.00013354850161636532,
                    0.009349629424829675,
                    0.22702986518640975,
                ],
                &[
                    0.00013354850161636532,
                    0.009349629424829675,
                    0.22702986518640975,
                ],
            ],
            steady: &[
                0.00013354850161636532,
                0.009349629424829675,
                0.22702986518640975,
            ],
        },
        Recorded {
            cells: 10208,
            horizon: 3.435714285714665,
            fingerprint: 0x3a61a1f0ce9fd087,
            at: &[
                &[1.000000001, 2.000000002, 3.0000000030000002, 4.000000004],
                &[
                    0.9991710434695208,
                    2.027770093958964,
                    3.421142557355505,
                    6.186727405921983,
                ],
                &[
                    0.9695818631821088,
                    3.0142969931695394,
                    18.36474299300995,
                    83.70445169791094,
                ],
                &[
                    0.8348784897319631,
                    7.4085209265383165,
                    84.48867844940656,
                    424.76645601542407,
                ],
                &[
                    0.25412772619594864,
                    23.681984623538906,
                    317.84577004320425,
                    1578.18746800077,
                ],
                &[
                    0.2509431899214819,
                    18.60630309732045,
                    168.13995847590488,
                    543.1503389325086,
                ],
                &[
                    0.061194209964086976,
                    5.890728556093326,
                    167.19579414263688,
                    838.181228588031,
                ],
                &[
                    0.005756338226728406,
                    0.5312710836761446,
                    16.467080552205204,
                    173.36822664770784,
                ],
                &[
                    9.185818329448086e-5,
                    0.007123467315396308,
                    0.20332186598764615,
                    2.4712947522530166,
                ],
                &[
                    2.285800394650217e-5,
                    0.0019429217077761797,
                    0.06343031409608536,
                    0.9628760034600868,
                ],
                &[
                    2.2857154364369748e-5,
                    0.0019428579426257998,
                    0.06342859202785338,
                    0.9628573985538117,
                ],
                &[
                    2.285715335175949e-5,
                    0.0019428579131706388,
                    0.0634285916416633,
                    0.9628573966984647,
                ],
                &[
                    2.285715335175949e-5,
                    0.0019428579131706388,
                    0.0634285916416633,
                    0.9628573966984647,
                ],
            ],
            steady: &[
                2.285715335175949e-5,
                0.0019428579131706388,
                0.0634285916416633,
                0.9628573966984647,
            ],
        },
    ];
}
