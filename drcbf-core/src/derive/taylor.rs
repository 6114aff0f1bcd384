//! Forward-mode automatic differentiation by truncated Taylor series in time.
//!
//! The derivative split (7) needs, for a barrier of relative degree `r`, the total time
//! derivatives `b^(1..r)` along (4) as functions of the state, the input `u` and the
//! disturbance derivatives `y = {d_c^(j)}`. We propagate the state as a Taylor series in
//! time,
//!
//! ```text
//! x(t) = sum_k x_k t^k,   x_{k+1} = [f(x(t)) + g(x(t)) u + d(t)]_k / (k + 1),
//! d_c(t) = sum_j (y_hat_{c,j} + e_{c,j}) t^j / j!,     u held constant,
//! ```
//!
//! where every coefficient `x_k` is itself a polynomial in the estimation errors `e` and
//! the inputs `u`. Then `b^(i) = i! [b(x(t))]_i` is a polynomial in `(e, u)` whose constant
//! term is `alpha_i + beta_i(y_hat)`, whose `u`-linear terms give `beta_u` and whose pure
//! `e` terms are the coefficients `c_a` of the Gamma bound (19).
//!
//! ## The ring
//!
//! A [`Jet`] lives in the ring of polynomials in `t` and in variables `v` (the `e` and `u`)
//! truncated as follows. Each variable has a *weight*: `e_{c,j}` first enters the series of
//! `x` at `t^(j+1)` and gets weight `j + 1`; an input enters at `t^1` and gets weight 1.
//! The coefficient of `t^k` holds only monomials of weighted degree `<= k`, the degree in
//! the inputs is truncated at 1 (working modulo `u^2` is a ring homomorphism, so the
//! `u`-free and `u`-linear parts are exact), and `t^k` stops at the order `N`. Every
//! monomial that truly occurs in `x_k` has weighted degree `<= k`, so the truncation by
//! weight drops nothing: all results up to order `N` are exact.
//!
//! Since the `t^0` coefficient is a plain number `a_0`, an elementary function `y = phi(a)`
//! follows block by block from the differential equation it satisfies along `a(t)` (for
//! `exp`, `y' = a' y`): the block `t^c` of `y` is a sum of products of blocks `a_j`,
//! `y_(c-j)` (each a polynomial in `(e, u)`) divided only by numbers, so it is exact in
//! the ring. (Equivalently `phi(a) = sum_{k<=N} phi^(k)(a_0)/k! (a - a_0)^k`, as the
//! rest `a - a_0` is nilpotent; the recurrences cost a product of blocks per pair
//! instead of `N` full products.)
//!
//! ## Recording
//!
//! Jets are handles into a [`Tape`]: an arena of coefficient blocks that is made current
//! for the duration of [`Tape::record`] and reused between evaluations, so evaluating
//! allocates nothing once the arena has grown to its working size. Each jet records how
//! many of its blocks `t^0, t^1, ..` are written (the rest read as zero), so a new jet
//! is never zero-filled and an operation touches only the blocks up to the active order.
//! A constant lifted with [`Scalar::constant`] takes no block at all: it is held in the
//! [`Jet`] itself, and meeting a recorded jet it becomes a scaling or a shift.
//!
//! ## Products
//!
//! The jets of an expansion are mostly zeros (a state's block `t^k` holds few of the
//! monomials of weighted degree `<= k`), so a product multiplies only the nonzero
//! coefficients of its factors, found by scanning each block, through a table of the
//! products of monomials (small jets skip the scan: it costs more than it saves). The
//! sums are the same either way: only terms with a zero factor are left out.

// Series recurrences read neighbouring coefficients: index loops are clearer.
#![allow(clippy::needless_range_loop)]

use crate::Scalar;
use crate::derive::plan::Trace;
use core::cell::{Cell, RefCell};
use core::fmt;
use core::ops::{Add, Div, Mul, Neg, Sub};
use std::collections::HashMap;

/// One variable of the jet ring.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Variable {
    /// Weight: the lowest power of `t` the variable can multiply.
    pub weight: usize,
    /// Whether the variable is an input (its total degree is truncated at 1).
    pub linear: bool,
}

/// The monomial basis of the jet ring for a given order and set of variables.
#[derive(Clone, Debug, Default)]
pub struct Basis {
    order: usize,
    variables: Vec<Variable>,
    /// Exponents, `variables.len()` entries per monomial.
    exponents: Vec<u8>,
    weighted_degree: Vec<usize>,
    /// `prefix[k]`: number of monomials of weighted degree `<= k`.
    prefix: Vec<usize>,
    /// `offsets[k]`: position of the `t^k` block in a jet; `offsets[order + 1]` = stride.
    offsets: Vec<usize>,
    /// Products of monomials: `products[rows[a] + b]` is the index of `a * b` (or
    /// [`NO_MONOMIAL`] if the ring drops it), for every `b` of weighted degree at most
    /// `order - weighted_degree(a)` (the row of `a` has `prefix[order - deg a]` entries).
    rows: Vec<u32>,
    products: Vec<u32>,
    /// `times_input[v * monomials + a]`: index of `a * v` or `u32::MAX`.
    times_variable: Vec<u32>,
}

impl Basis {
    /// The basis for series up to `t^order` in the given variables.
    ///
    /// ```
    /// use drcbf_core::derive::taylor::{Basis, Variable};
    /// // e_0 (weight 1), e_1 (weight 2), one input (weight 1, linear), order 2:
    /// let basis = Basis::new(2, &[
    ///     Variable { weight: 1, linear: false },
    ///     Variable { weight: 2, linear: false },
    ///     Variable { weight: 1, linear: true },
    /// ])?;
    /// // t^0: 1; t^1: 1, e0, u; t^2: 1, e0, u, e1, e0^2, e0 u
    /// assert_eq!(basis.block_len(2), 6);
    /// assert!(Basis::new(13, &[]).is_err()); // above MAX_ORDER
    /// # Ok::<(), drcbf_core::derive::taylor::TapeError>(())
    /// ```
    ///
    /// # Errors
    /// [`TapeError::OrderTooHigh`] above [`MAX_ORDER`].
    pub fn new(order: usize, variables: &[Variable]) -> Result<Self, TapeError> {
        if order > MAX_ORDER {
            return Err(TapeError::OrderTooHigh {
                order,
                max: MAX_ORDER,
            });
        }
        let nv = variables.len();
        let mut monomials: Vec<(usize, Vec<u8>)> = Vec::new();
        let mut current = vec![0u8; nv];
        enumerate(variables, order, 0, 0, false, &mut current, &mut monomials);
        monomials.sort_by(|a, b| a.0.cmp(&b.0).then_with(|| b.1.cmp(&a.1)));
        let index: HashMap<Vec<u8>, usize> = monomials
            .iter()
            .enumerate()
            .map(|(i, (_, e))| (e.clone(), i))
            .collect();
        let count = monomials.len();
        let weighted_degree: Vec<usize> = monomials.iter().map(|m| m.0).collect();
        let prefix: Vec<usize> = (0..=order)
            .map(|k| weighted_degree.iter().filter(|&&w| w <= k).count())
            .collect();
        let mut offsets = Vec::with_capacity(order + 2);
        let mut acc = 0;
        for &p in &prefix {
            offsets.push(acc);
            acc += p;
        }
        offsets.push(acc);
        let exponents: Vec<u8> = monomials.iter().flat_map(|m| m.1.iter().copied()).collect();
        let product = |a: usize, b: usize| -> Option<usize> {
            let ea = &exponents[a * nv..(a + 1) * nv];
            let eb = &exponents[b * nv..(b + 1) * nv];
            let e: Vec<u8> = ea.iter().zip(eb).map(|(x, y)| x + y).collect();
            index.get(&e).copied()
        };
        let mut rows = Vec::with_capacity(count + 1);
        let mut products = Vec::new();
        for a in 0..count {
            rows.push(products.len() as u32);
            for b in 0..prefix[order - weighted_degree[a]] {
                products.push(product(a, b).map_or(NO_MONOMIAL, |c| c as u32));
            }
        }
        rows.push(products.len() as u32);
        let mut times_variable = vec![u32::MAX; nv * count];
        for v in 0..nv {
            let mut e = vec![0u8; nv];
            e[v] = 1;
            if let Some(&vm) = index.get(&e) {
                for a in 0..count {
                    if let Some(c) = product(a, vm) {
                        times_variable[v * count + a] = c as u32;
                    }
                }
            }
        }
        Ok(Basis {
            order,
            variables: variables.to_vec(),
            exponents,
            weighted_degree,
            prefix,
            offsets,
            rows,
            products,
            times_variable,
        })
    }

    /// The highest power of `t` kept.
    pub fn order(&self) -> usize {
        self.order
    }
    /// The variables of the ring.
    pub fn variables(&self) -> &[Variable] {
        &self.variables
    }
    /// Number of monomials in `(e, u)`.
    pub fn monomial_count(&self) -> usize {
        self.weighted_degree.len()
    }
    /// Number of coefficients of the `t^k` block.
    pub fn block_len(&self, k: usize) -> usize {
        self.prefix.get(k).copied().unwrap_or(0)
    }
    /// Number of coefficients of one jet.
    pub fn stride(&self) -> usize {
        self.offsets.last().copied().unwrap_or(0)
    }
    /// Exponents of monomial `a` (one entry per variable).
    pub fn exponents(&self, a: usize) -> &[u8] {
        let nv = self.variables.len();
        &self.exponents[a * nv..(a + 1) * nv]
    }
    /// Weighted degree of monomial `a`.
    pub fn weighted_degree(&self, a: usize) -> usize {
        self.weighted_degree[a]
    }
    /// Index of the monomial that is the single variable `v`, if kept.
    pub fn variable_monomial(&self, v: usize) -> Option<usize> {
        let count = self.monomial_count();
        let idx = *self.times_variable.get(v * count)?;
        (idx != u32::MAX).then_some(idx as usize)
    }
    fn offset(&self, k: usize) -> usize {
        self.offsets[k]
    }
    /// The block `t^k` of the dense `jet`.
    fn block<'a, C>(&self, jet: &'a [C], k: usize) -> &'a [C] {
        &jet[self.offsets[k]..self.offsets[k] + self.prefix[k]]
    }
    /// The products of monomial `a` with the monomials of weighted degree up to
    /// `order - weighted_degree(a)`.
    fn row(&self, a: u32) -> &[u32] {
        let a = a as usize;
        &self.products[self.rows[a] as usize..self.rows[a + 1] as usize]
    }
}

/// A product of monomials the ring drops (an input squared).
const NO_MONOMIAL: u32 = u32::MAX;

fn enumerate(
    vars: &[Variable],
    order: usize,
    v: usize,
    weight: usize,
    has_linear: bool,
    current: &mut Vec<u8>,
    out: &mut Vec<(usize, Vec<u8>)>,
) {
    if v == vars.len() {
        out.push((weight, current.clone()));
        return;
    }
    let var = vars[v];
    let max_power = if var.linear {
        usize::from(!has_linear)
    } else {
        usize::MAX
    };
    let mut p = 0;
    loop {
        let w = weight + p * var.weight.max(1);
        if w > order || p > max_power || p > u8::MAX as usize {
            break;
        }
        current[v] = p as u8;
        enumerate(
            vars,
            order,
            v + 1,
            w,
            has_linear || (var.linear && p > 0),
            current,
            out,
        );
        p += 1;
    }
    current[v] = 0;
}

/// The arena behind a set of jets: coefficients of every recorded value.
///
/// Jet `id` owns `slots[id * stride..(id + 1) * stride]`, of which only the first
/// `live[id]` blocks are written: the blocks above read as zero. Storage is kept between
/// recordings and never zero-filled on allocation, so an operation writes exactly the
/// blocks it computes and reads an operand's blocks only below its `live` count.
#[derive(Debug)]
pub(crate) struct Arena<C> {
    basis: Basis,
    /// Coefficient storage: its length is the high-water mark (a multiple of the stride).
    slots: Vec<C>,
    /// Per jet: the number of written blocks `t^0..`; the number of jets is its length.
    live: Vec<u8>,
    scratch: [Vec<C>; 3],
    /// The nonzero coefficients of the operands and results of products.
    sparse: [Sparse<C>; 3],
    /// `basis.stride()`.
    stride: usize,
    /// Highest block computed by operations (`<= basis.order`).
    active: usize,
    /// Set when an operation met an invalid handle; results are then NaN.
    poisoned: bool,
}

impl<C> Default for Arena<C> {
    fn default() -> Self {
        Arena::empty()
    }
}

impl<C> Arena<C> {
    const fn empty() -> Self {
        Arena {
            basis: Basis {
                order: 0,
                variables: Vec::new(),
                exponents: Vec::new(),
                weighted_degree: Vec::new(),
                prefix: Vec::new(),
                offsets: Vec::new(),
                rows: Vec::new(),
                products: Vec::new(),
                times_variable: Vec::new(),
            },
            slots: Vec::new(),
            live: Vec::new(),
            scratch: [Vec::new(), Vec::new(), Vec::new()],
            sparse: [Sparse::empty(), Sparse::empty(), Sparse::empty()],
            stride: 0,
            active: 0,
            poisoned: false,
        }
    }

    fn stride(&self) -> usize {
        self.stride
    }
}

impl<C: Coef> Arena<C> {
    pub(crate) fn len(&self) -> u32 {
        self.live.len() as u32
    }

    /// A new jet with no written block, or `None` without a basis (outside a recording,
    /// where the arena must stay empty).
    fn alloc(&mut self) -> Option<u32> {
        let s = self.stride();
        if s == 0 {
            self.poisoned = true;
            return None;
        }
        let id = self.live.len();
        let need = (id + 1) * s;
        if self.slots.len() < need {
            self.slots.resize(need, C::ZERO);
        }
        self.live.push(0);
        Some(id as u32)
    }

    fn valid(&mut self, id: u32) -> bool {
        let ok = id < self.len();
        if !ok {
            self.poisoned = true;
        }
        ok
    }

    fn start(&self, id: u32) -> usize {
        id as usize * self.stride()
    }

    /// Number of coefficients in the blocks `0..blocks`.
    fn width(&self, blocks: usize) -> usize {
        self.basis.offsets[blocks]
    }

    /// Makes blocks `0..=k` of jet `id` (valid) written, zero-filling the new ones.
    #[inline]
    fn grow(&mut self, id: u32, k: usize) {
        let live = self.live[id as usize] as usize;
        if live <= k {
            let start = self.start(id);
            let (lo, hi) = (self.width(live), self.width(k + 1));
            for v in &mut self.slots[start + lo..start + hi] {
                *v = C::ZERO;
            }
            self.live[id as usize] = (k + 1) as u8;
        }
    }

    /// A jet holding `value` in its constant term (no block above is written).
    fn constant(&mut self, value: C) -> u32 {
        match self.alloc() {
            Some(id) => {
                let start = self.start(id);
                self.slots[start] = value;
                self.live[id as usize] = 1;
                id
            }
            None => u32::MAX,
        }
    }

    /// Adds `value` to coefficient `a` of block `k` of `dst` (nothing outside the basis;
    /// an invalid handle poisons the arena).
    fn add_coefficient(&mut self, dst: Jet, k: usize, a: usize, value: C) {
        if k > self.basis.order || a >= self.basis.block_len(k) {
            return;
        }
        if let Some(dst) = self.target(dst) {
            self.grow(dst, k);
            let off = self.start(dst) + self.basis.offset(k) + a;
            self.slots[off] = self.slots[off] + value;
        }
    }

    /// The slot of a jet to write into; `None` (and the arena poisoned) for an invalid
    /// handle or an inline constant, which has no slot.
    fn target(&mut self, jet: Jet) -> Option<u32> {
        match jet.0 {
            Repr::Slot(id) if self.valid(id) => Some(id),
            _ => {
                self.poisoned = true;
                None
            }
        }
    }

    /// Number of written blocks of jet `id` (valid) at the active order.
    fn live_blocks(&self, id: u32) -> usize {
        (self.live[id as usize] as usize).min(self.active + 1)
    }

    /// `sa a + sb b` over blocks `0..=active`.
    fn linear(&mut self, a: u32, b: u32, sa: f64, sb: f64) -> Jet {
        if !(self.valid(a) && self.valid(b)) {
            return self.nan();
        }
        let Some(id) = self.alloc() else {
            return self.nan();
        };
        let (la, lb) = (self.live_blocks(a), self.live_blocks(b));
        let (na, nb) = (self.width(la), self.width(lb));
        let (sa0, sb0, so) = (self.start(a), self.start(b), self.start(id));
        let (old, new) = self.slots.split_at_mut(so);
        let (x, y, out) = (
            &old[sa0..sa0 + na],
            &old[sb0..sb0 + nb],
            &mut new[..na.max(nb)],
        );
        let both = na.min(nb);
        for ((o, &x), &y) in out[..both].iter_mut().zip(&x[..both]).zip(&y[..both]) {
            *o = x.scale(sa) + y.scale(sb);
        }
        let (pad_a, pad_b) = (C::from_f64(sa * 0.0), C::from_f64(sb * 0.0));
        for (o, &x) in out[both..].iter_mut().zip(&x[both..]) {
            *o = x.scale(sa) + pad_b;
        }
        for (o, &y) in out[both..].iter_mut().zip(&y[both..]) {
            *o = pad_a + y.scale(sb);
        }
        self.live[id as usize] = la.max(lb) as u8;
        Jet::slot(id)
    }

    /// `s a + c` over blocks `0..=active` (`c` added to the constant term).
    fn affine(&mut self, a: u32, s: f64, c: f64) -> Jet {
        if !self.valid(a) {
            return self.nan();
        }
        let Some(id) = self.alloc() else {
            return self.nan();
        };
        let la = self.live_blocks(a);
        let na = self.width(la);
        let (sa0, so) = (self.start(a), self.start(id));
        let (old, new) = self.slots.split_at_mut(so);
        let out = &mut new[..na];
        for (o, &x) in out.iter_mut().zip(&old[sa0..sa0 + na]) {
            *o = x.scale(s);
        }
        out[0] = out[0] + C::from_f64(c);
        self.live[id as usize] = la as u8;
        Jet::slot(id)
    }

    /// Poisons the arena and returns NaN.
    fn nan(&mut self) -> Jet {
        self.poisoned = true;
        Jet::constant_value(f64::NAN)
    }

    fn mul(&mut self, a: u32, b: u32) -> Jet {
        if !(self.valid(a) && self.valid(b)) {
            return self.nan();
        }
        let Some(id) = self.alloc() else {
            return self.nan();
        };
        let (la, lb) = (self.live_blocks(a), self.live_blocks(b));
        // Block c of the product needs a block i < la and a block c - i < lb.
        let blocks = (la + lb - 1).min(self.active + 1);
        let n = self.width(blocks);
        let (sa0, sb0, so, s) = (self.start(a), self.start(b), self.start(id), self.stride());
        let Arena {
            basis,
            slots,
            sparse: [sa, sb, _],
            ..
        } = self;
        let (old, new) = slots.split_at_mut(so);
        let out = &mut new[..n];
        out.fill(C::ZERO);
        if n <= DENSE_WIDTH {
            let (x, y) = (&old[sa0..sa0 + s], &old[sb0..sb0 + s]);
            if a == b {
                // By symmetry: out_c = sum_(i < c - i) 2 a_i a_(c-i) + a_(c/2)^2.
                for c in 0..blocks {
                    let oc = basis.offsets[c];
                    let out_c = &mut out[oc..oc + basis.prefix[c]];
                    for i in (c + 1).saturating_sub(la)..=c / 2 {
                        let w = if 2 * i == c { 1.0 } else { 2.0 };
                        let (xi, xj) = (basis.block(x, i), basis.block(x, c - i));
                        dense_product(basis, xi, xj, out_c, w);
                    }
                }
            } else {
                for i in 0..la.min(blocks) {
                    for j in 0..lb.min(blocks - i) {
                        let oc = basis.offsets[i + j];
                        let out_c = &mut out[oc..oc + basis.prefix[i + j]];
                        let (xi, yj) = (basis.block(x, i), basis.block(y, j));
                        dense_product(basis, xi, yj, out_c, 1.0);
                    }
                }
            }
            self.live[id as usize] = blocks as u8;
            return Jet::slot(id);
        }
        sa.scan(basis, &old[sa0..sa0 + s], la);
        if a == b {
            for c in 0..blocks {
                let oc = basis.offsets[c];
                square_block(basis, c, sa, &mut out[oc..oc + basis.prefix[c]], 1.0);
            }
        } else {
            sb.scan(basis, &old[sb0..sb0 + s], lb);
            for i in 0..la.min(blocks) {
                for j in 0..lb.min(blocks - i) {
                    let oc = basis.offsets[i + j];
                    let out_c = &mut out[oc..oc + basis.prefix[i + j]];
                    sparse_product(basis, sa.block(i), sb.block(j), out_c, 1.0);
                }
            }
        }
        self.live[id as usize] = blocks as u8;
        Jet::slot(id)
    }

    /// `phi(a)` for an elementary `phi`, block by block from its recurrence (`p`: the
    /// exponent of [`Elementary::Pow`]). An operand with no block above `t^0` gives a
    /// result with none either.
    fn elementary(&mut self, a: u32, phi: Elementary, p: f64) -> Jet {
        if !self.valid(a) {
            return self.nan();
        }
        let Some(id) = self.alloc() else {
            return self.nan();
        };
        let la = self.live_blocks(a);
        let blocks = if la > 1 { self.active + 1 } else { 1 };
        let n = self.width(blocks);
        let (sa0, so, s) = (self.start(a), self.start(id), self.stride());
        let Arena {
            basis,
            slots,
            scratch: [z, ..],
            sparse: [sa, sy, sz],
            ..
        } = self;
        let (old, new) = slots.split_at_mut(so);
        let a = &old[sa0..sa0 + s];
        if blocks <= 2 {
            // t^0 and t^1 only (an operand without higher blocks, or the first pass of
            // an expansion): y_1 = phi'(a_0) a_1, by the arithmetic of the recurrence.
            let (y0, z0) = C::elementary_at(phi, a[0], p);
            let y = &mut new[..n];
            y[0] = y0;
            for (v, &a1) in y[1..].iter_mut().zip(&a[1..n]) {
                *v = phi.first_order(p, a[0], y0, z0, a1);
            }
            self.live[id as usize] = blocks as u8;
            return Jet::slot(id);
        }
        if z.len() < n {
            z.resize(n, C::ZERO);
        }
        sa.scan(basis, a, la);
        let series = Series {
            y: &mut new[..n],
            sy,
            z: &mut z[..n],
            sz,
        };
        evaluate_elementary(basis, phi, p, a, sa, la, series, blocks - 1);
        self.live[id as usize] = blocks as u8;
        Jet::slot(id)
    }
}

#[cfg(test)]
impl Arena<f64> {
    /// `phi(a)` from the Taylor coefficients `coef[k] = phi^(k)(a_0) / k!` by Horner's
    /// rule in the ring: the reference the recurrences are tested against.
    fn series(&mut self, a: u32, coef: &[f64]) -> Jet {
        if !self.valid(a) {
            return self.nan();
        }
        let Some(id) = self.alloc() else {
            return self.nan();
        };
        let blocks = self.active + 1;
        let n = self.width(blocks);
        let k_max = self.active.min(coef.len().saturating_sub(1));
        let la = (self.live[a as usize] as usize).min(blocks);
        let sa0 = self.start(a);
        let [nil, r, t] = &mut self.scratch;
        nil.clear();
        nil.extend_from_slice(&self.slots[sa0..sa0 + self.basis.offsets[la]]);
        nil.resize(n, 0.0);
        nil[0] = 0.0;
        r.clear();
        r.resize(n, 0.0);
        t.clear();
        t.resize(n, 0.0);
        r[0] = coef[k_max];
        for k in (0..k_max).rev() {
            t.fill(0.0);
            naive_mul_into(&self.basis, self.active, nil, r, t);
            t[0] += coef[k];
            core::mem::swap(r, t);
        }
        let so = self.start(id);
        self.slots[so..so + n].copy_from_slice(&self.scratch[1]);
        self.live[id as usize] = blocks as u8;
        Jet::slot(id)
    }
}

/// `out += a * b` over the blocks `0..=active` of dense jets, from the exponents of the
/// monomials alone: the reference of the products of the ring in tests.
#[cfg(test)]
fn naive_mul_into(basis: &Basis, active: usize, a: &[f64], b: &[f64], out: &mut [f64]) {
    let nv = basis.variables.len();
    for i in 0..=active {
        for j in 0..=(active - i) {
            for ma in 0..basis.prefix[i] {
                for mb in 0..basis.prefix[j] {
                    let (ea, eb) = (basis.exponents(ma), basis.exponents(mb));
                    let mc = (0..basis.prefix[i + j]).find(|&mc| {
                        let ec = basis.exponents(mc);
                        (0..nv).all(|v| ec[v] == ea[v] + eb[v])
                    });
                    if let Some(mc) = mc {
                        out[basis.offsets[i + j] + mc] +=
                            a[basis.offsets[i] + ma] * b[basis.offsets[j] + mb];
                    }
                }
            }
        }
    }
}

/// The nonzero coefficients of the first blocks of a jet, block by block: the operand
/// of the sparse products. Block `k` is `entries[starts[k]..starts[k + 1]]`, as
/// `(monomial, coefficient)` pairs.
#[derive(Debug)]
struct Sparse<C> {
    entries: Vec<(u32, C)>,
    starts: [u32; MAX_ORDER + 2],
    /// Number of blocks held.
    blocks: usize,
}

impl<C> Default for Sparse<C> {
    fn default() -> Self {
        Sparse::empty()
    }
}

impl<C> Sparse<C> {
    const fn empty() -> Self {
        Sparse {
            entries: Vec::new(),
            starts: [0; MAX_ORDER + 2],
            blocks: 0,
        }
    }

    fn clear(&mut self) {
        self.entries.clear();
        self.blocks = 0;
    }
}

impl<C: Coef> Sparse<C> {
    /// Appends the next block (its coefficients, indexed by monomial).
    fn push_block(&mut self, block: &[C]) {
        // Jets are sparse: skip runs of four zeros.
        let mut chunks = block.chunks_exact(4);
        let mut m = 0u32;
        for chunk in &mut chunks {
            if C::any_nonzero(chunk) {
                for (i, &v) in chunk.iter().enumerate() {
                    if !v.is_zero() {
                        self.entries.push((m + i as u32, v));
                    }
                }
            }
            m += 4;
        }
        for (i, &v) in chunks.remainder().iter().enumerate() {
            if !v.is_zero() {
                self.entries.push((m + i as u32, v));
            }
        }
        self.blocks += 1;
        self.starts[self.blocks] = self.entries.len() as u32;
    }

    /// Holds the blocks `0..blocks` of the dense `jet`.
    fn scan(&mut self, basis: &Basis, jet: &[C], blocks: usize) {
        self.clear();
        for k in 0..blocks {
            let o = basis.offsets[k];
            self.push_block(&jet[o..o + basis.prefix[k]]);
        }
    }

    /// The nonzero coefficients of block `k` (none above the blocks held).
    fn block(&self, k: usize) -> &[(u32, C)] {
        if k < self.blocks {
            &self.entries[self.starts[k] as usize..self.starts[k + 1] as usize]
        } else {
            &[]
        }
    }
}

/// `out += s a b` for a block `a` of degree `i` and a block `b` of degree `j`, both given
/// by their nonzero coefficients, into the block `out` of degree `i + j <= order`.
#[inline]
fn sparse_product<C: Coef>(basis: &Basis, a: &[(u32, C)], b: &[(u32, C)], out: &mut [C], s: f64) {
    for &(ma, av) in a {
        // `b`'s monomials have weighted degree <= j <= order - deg(ma): all in the row.
        let row = basis.row(ma);
        let av = av.scale(s);
        for &(mb, bv) in b {
            let mc = row[mb as usize];
            if mc != NO_MONOMIAL {
                let o = &mut out[mc as usize];
                *o = o.add_product(av, bv);
            }
        }
    }
}

/// [`sparse_product`] on dense blocks (zero coefficients of `a` skipped), for products of
/// small jets, where scanning for the nonzero coefficients costs more than it saves. It
/// adds the same nonzero terms in the same order (and products by zero), so both give the
/// same sums.
#[inline]
fn dense_product<C: Coef>(basis: &Basis, a: &[C], b: &[C], out: &mut [C], s: f64) {
    for (ma, &av) in a.iter().enumerate() {
        if av.is_zero() {
            continue;
        }
        let av = av.scale(s);
        let row = &basis.row(ma as u32)[..b.len()];
        for (&mc, &bv) in row.iter().zip(b) {
            if mc != NO_MONOMIAL {
                let o = &mut out[mc as usize];
                *o = o.add_product(av, bv);
            }
        }
    }
}

/// Products with at most this many coefficients in their active blocks use
/// [`dense_product`].
const DENSE_WIDTH: usize = 48;

/// `out = s sum_(i+j=c) a_i a_j`, the block `c` of `s a^2`, by symmetry.
fn square_block<C: Coef>(basis: &Basis, c: usize, a: &Sparse<C>, out: &mut [C], s: f64) {
    out.fill(C::ZERO);
    let lo = (c + 1).saturating_sub(a.blocks);
    for i in lo..=c / 2 {
        let w = if 2 * i == c { s } else { 2.0 * s };
        sparse_product(basis, a.block(i), a.block(c - i), out, w);
    }
}

/// `dst += s src`, entry by entry over the shorter of the two.
fn add_scaled<C: Coef>(dst: &mut [C], src: &[C], s: f64) {
    for (d, &v) in dst.iter_mut().zip(src) {
        *d = *d + v.scale(s);
    }
}

/// The elementary functions evaluated by their series recurrences.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Elementary {
    Recip,
    Exp,
    Ln,
    /// `a^p`.
    Pow,
    /// `a^(1/2)`.
    Sqrt,
    /// Result `sin a`, companion `cos a`.
    Sin,
    /// Result `cos a`, companion `sin a`.
    Cos,
    /// Result `sinh a`, companion `cosh a`.
    Sinh,
    /// Result `cosh a`, companion `sinh a`.
    Cosh,
    /// Result `atan a`, companion `1 + a^2`.
    Atan,
    /// Result `tan a`, companion `1 + (tan a)^2`.
    Tan,
    /// Result `tanh a`, companion `1 - (tanh a)^2`.
    Tanh,
}

impl Elementary {
    /// The coefficient of block `t^1` of the result for the coefficient `a1` of the
    /// operand (`y0`, `z0` from [`Elementary::at`]), as [`evaluate_elementary`] computes
    /// it for `c = 1`.
    #[inline]
    fn first_order<C: Coef>(self, p: f64, a0: C, y0: C, z0: C, a1: C) -> C {
        let one = C::from_f64(1.0);
        match self {
            Elementary::Recip => (a1 * y0) * -y0,
            Elementary::Exp => a1 * y0,
            Elementary::Pow => (a1.scale(p) * y0) * (one / a0),
            Elementary::Sqrt => a1 * (one / y0.scale(2.0)),
            Elementary::Ln => a1 * (one / a0),
            Elementary::Sin | Elementary::Sinh | Elementary::Cosh => a1 * z0,
            Elementary::Cos => -a1 * z0,
            Elementary::Atan => a1 * (one / z0),
            Elementary::Tan | Elementary::Tanh => a1 * z0,
        }
    }

    /// Whether the recurrence carries a companion series.
    pub(crate) fn has_companion(self) -> bool {
        !matches!(
            self,
            Elementary::Recip
                | Elementary::Exp
                | Elementary::Ln
                | Elementary::Pow
                | Elementary::Sqrt
        )
    }

    /// The constant terms of the result and of its companion series at `a_0 = c`.
    ///
    /// Kept out of line so that a constant exponent never lets the optimiser rewrite
    /// `c.powf(p)` differently for inline constants and for jets of the tape.
    #[inline(never)]
    pub(crate) fn at(self, c: f64, p: f64) -> (f64, f64) {
        match self {
            Elementary::Recip => (1.0 / c, 0.0),
            Elementary::Exp => (c.exp(), 0.0),
            Elementary::Ln => (c.ln(), 0.0),
            Elementary::Pow => (c.powf(p), 0.0),
            Elementary::Sqrt => (c.sqrt(), 0.0),
            Elementary::Sin => c.sin_cos(),
            Elementary::Cos => {
                let (s, co) = c.sin_cos();
                (co, s)
            }
            Elementary::Sinh => (c.sinh(), c.cosh()),
            Elementary::Cosh => (c.cosh(), c.sinh()),
            Elementary::Atan => (c.atan(), 1.0 + c * c),
            Elementary::Tan => {
                let t = c.tan();
                (t, 1.0 + t * t)
            }
            Elementary::Tanh => {
                let t = c.tanh();
                (t, 1.0 - t * t)
            }
        }
    }
}

/// The result `y` of an elementary function and its companion series `z` (see
/// [`Elementary`]), each dense and as nonzero coefficients of the blocks done.
struct Series<'a, C> {
    y: &'a mut [C],
    sy: &'a mut Sparse<C>,
    z: &'a mut [C],
    sz: &'a mut Sparse<C>,
}

/// The blocks `0..=top` of `y = phi(a)`, where `a` (dense, and `sa` its nonzero
/// coefficients) has `la >= 1` written blocks (the rest zero); the companion's block `top`
/// is not needed and not computed.
///
/// Each recurrence is the coefficient of `t^(c-1)` in the differential equation of `phi`
/// along `a(t)`; the only division is by a number (`a_0` or `z_0`), so every block is
/// exact in the ring:
///
/// ```text
/// 1/a:    a y = 1            y_c = -(1/a_0) sum_{j=1..c} a_j y_{c-j}
/// exp:    y' = a' y          y_c = (1/c) sum_{j=1..c} j a_j y_{c-j}
/// a^p:    a y' = p a' y      y_c = (1/(c a_0)) sum_{j=1..c} (p j - (c - j)) a_j y_{c-j}
/// sqrt:   y^2 = a            y_c = (a_c - sum_{j=1..c-1} y_j y_{c-j}) / (2 y_0)
/// ln:     a y' = a'          y_c = (c a_c - sum_{j=1..c-1} (c - j) a_j y_{c-j}) / (c a_0)
/// sin:    y' = a' z, z' = -a' y        (cos: the roles swapped; sinh, cosh: no sign)
/// atan:   z y' = a', z = 1 + a^2
/// tan:    y' = a' z, z = 1 + y^2           (tanh: z = 1 - y^2)
/// ```
#[allow(clippy::too_many_arguments)]
fn evaluate_elementary<C: Coef>(
    basis: &Basis,
    phi: Elementary,
    p: f64,
    a: &[C],
    sa: &Sparse<C>,
    la: usize,
    out: Series<'_, C>,
    top: usize,
) {
    let Series { y, sy, z, sz } = out;
    let a0 = a[0];
    let (y0, z0) = C::elementary_at(phi, a0, p);
    let one = C::from_f64(1.0);
    y[0] = y0;
    z[0] = z0;
    sy.clear();
    sz.clear();
    sy.push_block(&y[..1]);
    sz.push_block(&z[..1]);
    for c in 1..=top {
        let cf = c as f64;
        // a_j vanishes for j >= la.
        let jmax = c.min(la - 1);
        let off = basis.offsets[c];
        let len = basis.prefix[c];
        // block c of the operand (zero beyond its written blocks)
        let a_c: &[C] = if c < la { &a[off..off + len] } else { &[] };
        let y_c = &mut y[off..off + len];
        y_c.fill(C::ZERO);
        let z_c = &mut z[off..off + len];
        let companion = c < top;
        match phi {
            Elementary::Recip => {
                for j in 1..=jmax {
                    sparse_product(basis, sa.block(j), sy.block(c - j), y_c, 1.0);
                }
                let s = -y0;
                y_c.iter_mut().for_each(|v| *v = *v * s);
            }
            Elementary::Exp => {
                for j in 1..=jmax {
                    let w = j as f64 / cf;
                    sparse_product(basis, sa.block(j), sy.block(c - j), y_c, w);
                }
            }
            Elementary::Pow => {
                for j in 1..=jmax {
                    let w = p * j as f64 - (c - j) as f64;
                    sparse_product(basis, sa.block(j), sy.block(c - j), y_c, w);
                }
                let s = one / a0.scale(cf);
                y_c.iter_mut().for_each(|v| *v = *v * s);
            }
            Elementary::Sqrt => {
                for j in 1..=(c - 1) / 2 {
                    sparse_product(basis, sy.block(j), sy.block(c - j), y_c, -2.0);
                }
                if c % 2 == 0 {
                    sparse_product(basis, sy.block(c / 2), sy.block(c / 2), y_c, -1.0);
                }
                add_scaled(y_c, a_c, 1.0);
                let s = one / y0.scale(2.0);
                y_c.iter_mut().for_each(|v| *v = *v * s);
            }
            Elementary::Ln => {
                for j in 1..=jmax.min(c - 1) {
                    let w = -((c - j) as f64);
                    sparse_product(basis, sa.block(j), sy.block(c - j), y_c, w);
                }
                add_scaled(y_c, a_c, cf);
                let s = one / a0.scale(cf);
                y_c.iter_mut().for_each(|v| *v = *v * s);
            }
            Elementary::Sin | Elementary::Cos | Elementary::Sinh | Elementary::Cosh => {
                // y' = ky a' z, z' = kz a' y
                let (ky, kz) = match phi {
                    Elementary::Sin => (1.0, -1.0),
                    Elementary::Cos => (-1.0, 1.0),
                    _ => (1.0, 1.0),
                };
                if companion {
                    z_c.fill(C::ZERO);
                }
                for j in 1..=jmax {
                    let w = j as f64 / cf;
                    sparse_product(basis, sa.block(j), sz.block(c - j), y_c, ky * w);
                    if companion {
                        sparse_product(basis, sa.block(j), sy.block(c - j), z_c, kz * w);
                    }
                }
            }
            Elementary::Atan => {
                for j in 1..c {
                    let w = -((c - j) as f64);
                    sparse_product(basis, sz.block(j), sy.block(c - j), y_c, w);
                }
                add_scaled(y_c, a_c, cf);
                let s = one / z0.scale(cf);
                y_c.iter_mut().for_each(|v| *v = *v * s);
                if companion {
                    square_block(basis, c, sa, z_c, 1.0);
                }
            }
            Elementary::Tan | Elementary::Tanh => {
                // y' = a' z, z = 1 + k y^2 (k = 1 for tan, -1 for tanh)
                for j in 1..=jmax {
                    let w = j as f64 / cf;
                    sparse_product(basis, sa.block(j), sz.block(c - j), y_c, w);
                }
                if companion {
                    sy.push_block(y_c);
                    let k = if phi == Elementary::Tan { 1.0 } else { -1.0 };
                    square_block(basis, c, sy, z_c, k);
                    sz.push_block(z_c);
                    continue;
                }
            }
        }
        if companion {
            sy.push_block(&y[off..off + len]);
            if phi.has_companion() {
                sz.push_block(&z[off..off + len]);
            }
        }
    }
}

thread_local! {
    static ARENA: RefCell<Arena<f64>> = const { RefCell::new(Arena::empty()) };
    static TRACE_ARENA: RefCell<Arena<Trace>> = const { RefCell::new(Arena::empty()) };
}

thread_local! {
    /// Whether a recording is running on this thread, and on which arena.
    static RECORDING: Cell<Mode> = const { Cell::new(Mode::Idle) };
}

/// What the thread is recording.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Mode {
    Idle,
    /// Jets on the plain arena of [`ARENA`].
    Values,
    /// Jets on the tracing arena of [`TRACE_ARENA`] (a straight-line plan being built).
    Trace,
}

/// Runs `$body` with `$ar` bound to the arena jets currently live on (the plain one
/// outside a recording).
macro_rules! on_arena {
    (|$ar:ident| $body:expr) => {
        if RECORDING.with(Cell::get) == Mode::Trace {
            <Trace as Coef>::with_arena(|$ar| $body)
        } else {
            <f64 as Coef>::with_arena(|$ar| $body)
        }
    };
}

/// The coefficient types of the ring: `f64`, and [`Trace`], which records the operations
/// done on it as straight-line code (see the crate's `derive::plan`).
///
/// Every operation of the ring is written once over `Coef`; on `f64` each is the plain
/// arithmetic it was written as.
pub(crate) trait Coef:
    Copy
    + fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The coefficient of a block never written.
    const ZERO: Self;
    /// The [`Mode`] of a recording on this type.
    const MODE: Mode;
    /// The plain number `v`.
    fn from_f64(v: f64) -> Self;
    /// Whether `self` is zero: its value for `f64`, its structure for [`Trace`].
    fn is_zero(self) -> bool;
    /// Whether any entry of `chunk` is nonzero (in the sense of [`Coef::is_zero`]).
    fn any_nonzero(chunk: &[Self]) -> bool;
    /// `s self`.
    fn scale(self, s: f64) -> Self;
    /// `self + a b`, rounded after the product and after the sum.
    fn add_product(self, a: Self, b: Self) -> Self;
    /// [`Elementary::at`] on this type.
    fn elementary_at(phi: Elementary, c: Self, p: f64) -> (Self, Self);
    /// The number held (for [`Trace`], the value it had when traced).
    fn to_value(self) -> f64;
    /// `atan2(self, x)`.
    fn atan2(self, x: Self) -> Self;
    /// Runs `f` on this type's arena of the current thread.
    fn with_arena<R>(f: impl FnOnce(&mut Arena<Self>) -> R) -> R;
    /// [`Coef::with_arena`], or `None` if the arena is in use.
    fn with_current<R>(f: impl FnOnce(&mut Arena<Self>) -> R) -> Option<R>;
}

impl Coef for f64 {
    const ZERO: f64 = 0.0;
    const MODE: Mode = Mode::Values;
    #[inline]
    fn from_f64(v: f64) -> f64 {
        v
    }
    #[inline]
    fn is_zero(self) -> bool {
        self == 0.0
    }
    #[inline]
    fn any_nonzero(chunk: &[f64]) -> bool {
        // By the bits: a -0.0 counts as nonzero, which only costs a product by zero.
        chunk.iter().fold(0u64, |acc, v| acc | v.to_bits()) != 0
    }
    #[inline]
    fn scale(self, s: f64) -> f64 {
        s * self
    }
    #[inline]
    fn add_product(self, a: f64, b: f64) -> f64 {
        self + a * b
    }
    #[inline]
    fn elementary_at(phi: Elementary, c: f64, p: f64) -> (f64, f64) {
        phi.at(c, p)
    }
    #[inline]
    fn to_value(self) -> f64 {
        self
    }
    #[inline]
    fn atan2(self, x: f64) -> f64 {
        f64::atan2(self, x)
    }
    #[inline]
    fn with_arena<R>(f: impl FnOnce(&mut Arena<f64>) -> R) -> R {
        ARENA.with(|cell| f(&mut cell.borrow_mut()))
    }
    fn with_current<R>(f: impl FnOnce(&mut Arena<f64>) -> R) -> Option<R> {
        ARENA.with(|cell| cell.try_borrow_mut().ok().map(|mut a| f(&mut a)))
    }
}

impl Coef for Trace {
    const ZERO: Trace = Trace::ZERO;
    const MODE: Mode = Mode::Trace;
    fn from_f64(v: f64) -> Trace {
        Trace::constant(v)
    }
    fn is_zero(self) -> bool {
        self.is_structural_zero()
    }
    fn any_nonzero(chunk: &[Trace]) -> bool {
        chunk.iter().any(|v| !v.is_structural_zero())
    }
    fn scale(self, s: f64) -> Trace {
        Trace::constant(s) * self
    }
    fn add_product(self, a: Trace, b: Trace) -> Trace {
        Trace::add_product(self, a, b)
    }
    fn elementary_at(phi: Elementary, c: Trace, p: f64) -> (Trace, Trace) {
        Trace::elementary(phi, c, p)
    }
    fn to_value(self) -> f64 {
        self.observe()
    }
    fn atan2(self, x: Trace) -> Trace {
        Trace::atan2(self, x)
    }
    fn with_arena<R>(f: impl FnOnce(&mut Arena<Trace>) -> R) -> R {
        TRACE_ARENA.with(|cell| f(&mut cell.borrow_mut()))
    }
    fn with_current<R>(f: impl FnOnce(&mut Arena<Trace>) -> R) -> Option<R> {
        TRACE_ARENA.with(|cell| cell.try_borrow_mut().ok().map(|mut a| f(&mut a)))
    }
}

/// A value of the jet ring: a handle into the [`Tape`] being recorded, or a constant held
/// inline.
///
/// Jets exist only inside [`Tape::record`]; they implement [`Scalar`], so every function
/// of a declared system evaluates on them. A constant lifted with [`Scalar::constant`]
/// takes no block of the tape: it is a plain number until it meets a recorded jet, and
/// `c * a`, `c + a`, `a - c`, `a / c` are a scaling or a copy of `a` (constants combine
/// among themselves as plain numbers, by the same formulas as in the ring). Outside a
/// recording [`Scalar::constant`] yields NaN.
#[derive(Clone, Copy)]
pub struct Jet(Repr);

#[derive(Clone, Copy, Debug)]
enum Repr {
    /// A jet of the arena (`u32::MAX`: an invalid handle).
    Slot(u32),
    /// A constant: only its `t^0` coefficient is nonzero.
    Constant(f64),
}

impl Default for Jet {
    /// An invalid handle: operations on it yield NaN.
    fn default() -> Self {
        Jet::slot(u32::MAX)
    }
}

impl fmt::Debug for Jet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Repr::Slot(id) => write!(f, "Jet({id}: {})", self.value()),
            Repr::Constant(c) => write!(f, "Jet(constant: {c})"),
        }
    }
}

impl Jet {
    const fn slot(id: u32) -> Jet {
        Jet(Repr::Slot(id))
    }

    const fn constant_value(c: f64) -> Jet {
        Jet(Repr::Constant(c))
    }

    /// Coefficient of monomial `a` in the `t^k` block.
    pub fn coefficient(self, k: usize, a: usize) -> f64 {
        let id = match self.0 {
            Repr::Constant(c) => return if k == 0 && a == 0 { c } else { 0.0 },
            Repr::Slot(id) => id,
        };
        on_arena!(|ar| {
            if id >= ar.len() || k > ar.basis.order || a >= ar.basis.block_len(k) {
                return 0.0;
            }
            if k >= ar.live[id as usize] as usize {
                return 0.0;
            }
            ar.slots[ar.start(id) + ar.basis.offset(k) + a].to_value()
        })
    }

    /// `phi(self)`; a constant maps to the constant `phi(c)`.
    fn elementary(self, phi: Elementary, p: f64) -> Jet {
        match self.0 {
            Repr::Constant(c) => Jet::constant_value(phi.at(c, p).0),
            Repr::Slot(id) => on_arena!(|ar| ar.elementary(id, phi, p)),
        }
    }
}

/// The highest order of the jet ring (relative degrees up to this are supported).
pub const MAX_ORDER: usize = 12;

/// `sa a + sb b`, as the ring computes it coefficient by coefficient.
fn linear(a: Jet, b: Jet, sa: f64, sb: f64) -> Jet {
    match (a.0, b.0) {
        (Repr::Constant(x), Repr::Constant(y)) => Jet::constant_value(sa * x + sb * y),
        (Repr::Slot(a), Repr::Constant(y)) => on_arena!(|ar| ar.affine(a, sa, sb * y)),
        (Repr::Constant(x), Repr::Slot(b)) => on_arena!(|ar| ar.affine(b, sb, sa * x)),
        (Repr::Slot(a), Repr::Slot(b)) => on_arena!(|ar| ar.linear(a, b, sa, sb)),
    }
}

impl Add for Jet {
    type Output = Jet;
    fn add(self, rhs: Jet) -> Jet {
        linear(self, rhs, 1.0, 1.0)
    }
}

impl Sub for Jet {
    type Output = Jet;
    fn sub(self, rhs: Jet) -> Jet {
        linear(self, rhs, 1.0, -1.0)
    }
}

impl Neg for Jet {
    type Output = Jet;
    fn neg(self) -> Jet {
        match self.0 {
            Repr::Constant(c) => Jet::constant_value(-c),
            Repr::Slot(a) => on_arena!(|ar| ar.affine(a, -1.0, 0.0)),
        }
    }
}

impl Mul for Jet {
    type Output = Jet;
    fn mul(self, rhs: Jet) -> Jet {
        match (self.0, rhs.0) {
            (Repr::Constant(x), Repr::Constant(y)) => Jet::constant_value(x * y),
            (Repr::Slot(a), Repr::Constant(c)) | (Repr::Constant(c), Repr::Slot(a)) => {
                on_arena!(|ar| ar.affine(a, c, 0.0))
            }
            (Repr::Slot(a), Repr::Slot(b)) => on_arena!(|ar| ar.mul(a, b)),
        }
    }
}

impl Div for Jet {
    type Output = Jet;
    #[allow(clippy::suspicious_arithmetic_impl)]
    fn div(self, rhs: Jet) -> Jet {
        self * rhs.recip()
    }
}

impl Jet {
    /// `1 / self`.
    pub fn recip(self) -> Jet {
        self.elementary(Elementary::Recip, 0.0)
    }
}

impl Scalar for Jet {
    fn constant(self, value: f64) -> Self {
        if RECORDING.with(Cell::get) != Mode::Idle {
            Jet::constant_value(value)
        } else {
            Jet::constant_value(f64::NAN)
        }
    }

    fn value(self) -> f64 {
        self.coefficient(0, 0)
    }

    fn powi(self, n: i32) -> Self {
        if n == 0 {
            return self.constant(1.0);
        }
        let mut base = self;
        let mut e = n.unsigned_abs();
        let mut acc: Option<Jet> = None;
        while e > 0 {
            if e & 1 == 1 {
                acc = Some(match acc {
                    Some(a) => a * base,
                    None => base,
                });
            }
            e >>= 1;
            if e > 0 {
                base = base * base;
            }
        }
        let p = acc.unwrap_or_else(|| self.constant(1.0));
        if n < 0 { p.recip() } else { p }
    }

    fn powf(self, p: f64) -> Self {
        self.elementary(Elementary::Pow, p)
    }

    fn sqrt(self) -> Self {
        self.elementary(Elementary::Sqrt, 0.0)
    }

    fn exp(self) -> Self {
        self.elementary(Elementary::Exp, 0.0)
    }

    fn ln(self) -> Self {
        self.elementary(Elementary::Ln, 0.0)
    }

    fn sin(self) -> Self {
        self.elementary(Elementary::Sin, 0.0)
    }

    fn cos(self) -> Self {
        self.elementary(Elementary::Cos, 0.0)
    }

    fn tan(self) -> Self {
        self.elementary(Elementary::Tan, 0.0)
    }

    fn atan(self) -> Self {
        self.elementary(Elementary::Atan, 0.0)
    }

    fn atan2(self, x: Self) -> Self {
        // The constant terms y0, x0 and theta0 = atan2(y0, x0) as jets of their own (not
        // read out as numbers, so that a traced plan follows them).
        let (y0, x0, theta0) = match (self.0, x.0) {
            (Repr::Constant(y), Repr::Constant(c)) => return Jet::constant_value(y.atan2(c)),
            _ => on_arena!(|ar| ar.constant_terms(self, x)),
        };
        // tan(theta - theta0) = (x0 y - y0 x) / (x0 x + y0 y): zero constant term.
        let num = self * x0 - x * y0;
        let den = x * x0 + self * y0;
        (num / den).atan() + theta0
    }

    fn sinh(self) -> Self {
        self.elementary(Elementary::Sinh, 0.0)
    }

    fn cosh(self) -> Self {
        self.elementary(Elementary::Cosh, 0.0)
    }

    fn tanh(self) -> Self {
        self.elementary(Elementary::Tanh, 0.0)
    }

    fn hypot(self, other: Self) -> Self {
        (self * self + other * other).sqrt()
    }
}

/// Error of [`Tape::record`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum TapeError {
    /// A tape is already being recorded on this thread.
    #[error("a jet tape is already being recorded on this thread (nested evaluation)")]
    Busy,
    /// The series order exceeds what the ring supports.
    #[error("series order {order} exceeds the supported maximum {max}")]
    OrderTooHigh {
        /// The order asked for.
        order: usize,
        /// [`MAX_ORDER`].
        max: usize,
    },
}

/// An arena of jets over one [`Basis`], reused between evaluations.
#[derive(Debug, Default)]
pub struct Tape {
    arena: Arena<f64>,
}

impl Tape {
    /// A tape for jets over `basis`.
    pub fn new(basis: Basis) -> Self {
        Tape {
            arena: Arena::with_basis(basis),
        }
    }

    /// The basis of this tape.
    pub fn basis(&self) -> &Basis {
        &self.arena.basis
    }

    /// Records the jets created by `f` on this tape (cleared first).
    ///
    /// ```
    /// use drcbf_core::derive::taylor::{Basis, Tape};
    /// use drcbf_core::Scalar;
    /// // d^k/dt^k sin(t) at t = 0.3 from the series of sin(0.3 + t):
    /// let mut tape = Tape::new(Basis::new(3, &[])?);
    /// let c = tape.record(|rec| {
    ///     let t = rec.time(0.3, 1.0);
    ///     let s = t.sin();
    ///     [s.coefficient(0, 0), s.coefficient(1, 0), s.coefficient(3, 0)]
    /// }).unwrap();
    /// assert!((c[1] - 0.3_f64.cos()).abs() < 1e-15);
    /// assert!((c[2] + 0.3_f64.cos() / 6.0).abs() < 1e-15);
    /// # Ok::<(), drcbf_core::derive::taylor::TapeError>(())
    /// ```
    pub fn record<R>(&mut self, f: impl FnOnce(&mut Recorder) -> R) -> Result<R, TapeError> {
        record_on(&mut self.arena, || f(&mut Recorder { _private: () }))
    }
}

/// Runs `f` with `arena` as the current arena of its coefficient type (cleared first) and
/// hands it back afterwards, even if `f` unwinds.
pub(crate) fn record_on<C: Coef, R>(
    arena: &mut Arena<C>,
    f: impl FnOnce() -> R,
) -> Result<R, TapeError> {
    if RECORDING.with(Cell::get) != Mode::Idle {
        return Err(TapeError::Busy);
    }
    arena.live.clear();
    arena.active = arena.basis.order;
    arena.poisoned = false;
    let swapped = C::with_current(|current| {
        if current.basis.offsets.is_empty() {
            core::mem::swap(current, arena);
            true
        } else {
            false
        }
    });
    if swapped != Some(true) {
        return Err(TapeError::Busy);
    }
    /// Hands the arena back even if `f` unwinds.
    struct Restore<'a, C: Coef>(&'a mut Arena<C>);
    impl<C: Coef> Drop for Restore<'_, C> {
        fn drop(&mut self) {
            RECORDING.with(|r| r.set(Mode::Idle));
            C::with_current(|current| core::mem::swap(current, self.0));
        }
    }
    let _restore = Restore(arena);
    RECORDING.with(|r| r.set(C::MODE));
    Ok(f())
}

/// Access to the tape being recorded (handed out by [`Tape::record`]).
#[derive(Debug)]
pub struct Recorder {
    _private: (),
}

/// Runs `f` on the plain arena (the one a [`Recorder`] writes to).
fn values<R>(f: impl FnOnce(&mut Arena<f64>) -> R) -> R {
    <f64 as Coef>::with_arena(f)
}

impl Recorder {
    /// A constant jet.
    ///
    /// Unlike [`Scalar::constant`], the jet takes a block of the tape, so its
    /// coefficients can be set with [`Recorder::add_coefficient`] and
    /// [`Recorder::accumulate_shifted`].
    pub fn constant(&mut self, value: f64) -> Jet {
        Jet::slot(values(|ar| ar.constant(value)))
    }

    /// The jet `value + rate t` (a time-like variable).
    pub fn time(&mut self, value: f64, rate: f64) -> Jet {
        values(|ar| ar.time(value, rate))
    }

    /// Limits operations to the blocks `t^0..t^k` (the rest is left zero).
    pub fn set_active_order(&mut self, k: usize) {
        values(|ar| ar.set_active_order(k));
    }

    /// Number of jets recorded so far.
    pub fn len(&self) -> u32 {
        values(|ar| ar.len())
    }

    /// Whether no jet has been recorded yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Drops every jet recorded after the first `len` (their handles become invalid).
    pub fn truncate(&mut self, len: u32) {
        values(|ar| ar.truncate(len));
    }

    /// Whether an operation met an invalid handle (its results are NaN).
    pub fn poisoned(&self) -> bool {
        values(|ar| ar.poisoned)
    }

    /// Adds `scale * coefficients of block k of `src` times the variable `v`` into the
    /// `t^(k + shift)` block of `dst`, where `v = None` means no variable.
    ///
    /// This is the step `x_{k+1} += [g(x) u]_k / (k + 1)` of the series recursion.
    pub fn accumulate_shifted(
        &mut self,
        dst: Jet,
        src: Jet,
        k: usize,
        shift: usize,
        variable: Option<usize>,
        scale: f64,
    ) {
        values(|ar| ar.accumulate_shifted(dst, src, k, shift, variable, scale));
    }

    /// Copies every block of `jet` into `out`, block `k` scaled by `k!` (so `out` holds
    /// the coefficients of the time derivatives), laid out `block_len(order)` apart.
    pub fn derivative_table(&mut self, jet: Jet, out: &mut [f64]) {
        values(|ar| ar.derivative_table(jet, out));
    }

    /// Adds `value` to coefficient `a` of block `k` of `dst`.
    pub fn add_coefficient(&mut self, dst: Jet, k: usize, a: usize, value: f64) {
        values(|ar| ar.add_coefficient(dst, k, a, value));
    }

    /// [`Recorder::add_coefficient`] for each `(dst, k, a, value)` of `entries`, in order,
    /// through one access to the tape (the seeding of a series in one call).
    pub fn add_coefficients(&mut self, entries: &[(Jet, usize, usize, f64)]) {
        values(|ar| ar.add_coefficients(entries));
    }

    /// One [`Recorder::constant`] per entry of `values`, written into `out` (the shorter
    /// of the two sets the count), through one access to the tape.
    pub fn constants(&mut self, values_in: &[f64], out: &mut [Jet]) {
        values(|ar| ar.constants(values_in, out));
    }
}

/// The recording steps of [`Recorder`], on either coefficient type.
impl<C: Coef> Arena<C> {
    pub(crate) fn with_basis(basis: Basis) -> Self {
        Arena {
            stride: basis.stride(),
            basis,
            ..Arena::empty()
        }
    }

    /// See [`Recorder::time`].
    fn time(&mut self, value: f64, rate: f64) -> Jet {
        let id = self.constant(C::from_f64(value));
        if id < self.len() && self.basis.order >= 1 {
            self.grow(id, 1);
            let start = self.start(id) + self.basis.offset(1);
            self.slots[start] = C::from_f64(rate);
        }
        Jet::slot(id)
    }

    /// See [`Recorder::set_active_order`].
    pub(crate) fn set_active_order(&mut self, k: usize) {
        self.active = k.min(self.basis.order);
    }

    /// See [`Recorder::truncate`].
    pub(crate) fn truncate(&mut self, len: u32) {
        self.live.truncate(len as usize);
    }

    pub(crate) fn is_poisoned(&self) -> bool {
        self.poisoned
    }

    /// The constant terms of `y` and `x` and `atan2(y_0, x_0)`, each as a jet with only
    /// its `t^0` block (an inline constant stays one).
    fn constant_terms(&mut self, y: Jet, x: Jet) -> (Jet, Jet, Jet) {
        let y0 = self.constant_term(y);
        let x0 = self.constant_term(x);
        let theta = match (y0, x0) {
            (Ok(a), Ok(b)) => C::from_f64(a).atan2(C::from_f64(b)),
            (Ok(a), Err(b)) => C::from_f64(a).atan2(b),
            (Err(a), Ok(b)) => a.atan2(C::from_f64(b)),
            (Err(a), Err(b)) => a.atan2(b),
        };
        let lift = |ar: &mut Self, v: Result<f64, C>| match v {
            Ok(c) => Jet::constant_value(c),
            Err(c) => Jet::slot(ar.constant(c)),
        };
        let theta = Jet::slot(self.constant(theta));
        (lift(self, y0), lift(self, x0), theta)
    }

    /// The constant term of `jet`: `Ok` for an inline constant, `Err` (a coefficient) for a
    /// jet of the arena (NaN for an invalid handle).
    fn constant_term(&mut self, jet: Jet) -> Result<f64, C> {
        match jet.0 {
            Repr::Constant(c) => Ok(c),
            Repr::Slot(id) if self.valid(id) => Err(self.slots[self.start(id)]),
            Repr::Slot(_) => Ok(f64::NAN),
        }
    }

    /// See [`Recorder::accumulate_shifted`].
    pub(crate) fn accumulate_shifted(
        &mut self,
        dst: Jet,
        src: Jet,
        k: usize,
        shift: usize,
        variable: Option<usize>,
        scale: f64,
    ) {
        let order = self.basis.order;
        if k + shift > order {
            return;
        }
        let Some(dst) = self.target(dst) else {
            return;
        };
        let src = match src.0 {
            // A constant has only the coefficient 1 of block 0.
            Repr::Constant(c) => {
                if k == 0 {
                    let target = match variable {
                        None => 0,
                        Some(v) => self.basis.variable_monomial(v).unwrap_or(usize::MAX),
                    };
                    if target < self.basis.block_len(shift) {
                        self.grow(dst, shift);
                        let off = self.start(dst) + self.basis.offset(shift) + target;
                        self.slots[off] = self.slots[off] + C::from_f64(scale * c);
                    }
                }
                return;
            }
            Repr::Slot(id) if self.valid(id) => id,
            Repr::Slot(_) => return,
        };
        if k >= self.live[src as usize] as usize {
            return;
        }
        self.grow(dst, k + shift);
        let basis = &self.basis;
        let count = basis.monomial_count();
        let (len, limit) = (basis.prefix[k], basis.prefix[k + shift]);
        let src_off = src as usize * self.stride + basis.offsets[k];
        let dst_off = dst as usize * self.stride + basis.offsets[k + shift];
        let times = match variable {
            None => None,
            Some(v) if v < basis.variables.len() => {
                Some(&basis.times_variable[v * count..v * count + len])
            }
            Some(_) => return,
        };
        // Two disjoint blocks: the source lies below the destination (a lower jet, or
        // a lower block of the same jet) or above it.
        let (from, to) = if src < dst || (src == dst && shift > 0) {
            let (lo, hi) = self.slots.split_at_mut(dst_off);
            (&lo[src_off..src_off + len], &mut hi[..limit])
        } else if src > dst {
            let (lo, hi) = self.slots.split_at_mut(src_off);
            (&hi[..len], &mut lo[dst_off..dst_off + limit])
        } else {
            // In place (the same block of the same jet), coefficient by coefficient.
            for a in 0..len {
                let t = times.map_or(a, |times| times[a] as usize);
                if t < limit {
                    let v = self.slots[src_off + a];
                    self.slots[dst_off + t] = self.slots[dst_off + t] + v.scale(scale);
                }
            }
            return;
        };
        match times {
            None => {
                for (d, &v) in to.iter_mut().zip(from) {
                    *d = *d + v.scale(scale);
                }
            }
            Some(times) => {
                for (&t, &v) in times.iter().zip(from) {
                    if let Some(d) = to.get_mut(t as usize) {
                        *d = *d + v.scale(scale);
                    }
                }
            }
        }
    }

    /// See [`Recorder::derivative_table`].
    pub(crate) fn derivative_table(&mut self, jet: Jet, out: &mut [C]) {
        let order = self.basis.order;
        let width = self.basis.block_len(order);
        // (Without a basis, width 0: there is nothing to write.)
        if width == 0 || out.len() < (order + 1) * width {
            return;
        }
        let out = &mut out[..(order + 1) * width];
        let id = match jet.0 {
            Repr::Constant(c) => {
                out.fill(C::ZERO);
                out[0] = C::from_f64(c);
                return;
            }
            Repr::Slot(id) if self.valid(id) => id,
            Repr::Slot(_) => return,
        };
        let basis = &self.basis;
        let live = self.live[id as usize] as usize;
        let base = id as usize * self.stride;
        let jet = &self.slots[base..base + basis.offsets[live]];
        // A small table is cleared at once, a large one only where no block lands.
        let whole = out.len() <= 256;
        if whole {
            out.fill(C::ZERO);
        }
        let rows = if whole { live } else { order + 1 };
        let mut fact = 1.0;
        for (k, row) in out.chunks_exact_mut(width).take(rows).enumerate() {
            if k > 0 {
                fact *= k as f64;
            }
            let block: &[C] = if k < live { basis.block(jet, k) } else { &[] };
            let (head, tail) = row.split_at_mut(block.len());
            for (d, &v) in head.iter_mut().zip(block) {
                *d = v.scale(fact);
            }
            if !whole {
                tail.fill(C::ZERO);
            }
        }
    }

    /// See [`Recorder::add_coefficients`].
    pub(crate) fn add_coefficients(&mut self, entries: &[(Jet, usize, usize, C)]) {
        for &(dst, k, a, value) in entries {
            self.add_coefficient(dst, k, a, value);
        }
    }

    /// See [`Recorder::constants`].
    pub(crate) fn constants(&mut self, values: &[C], out: &mut [Jet]) {
        for (jet, &v) in out.iter_mut().zip(values) {
            *jet = Jet::slot(self.constant(v));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn univariate(order: usize, x0: f64, f: impl FnOnce(Jet) -> Jet) -> Vec<f64> {
        let mut tape = Tape::new(Basis::new(order, &[]).unwrap());
        tape.record(|rec| {
            let t = rec.time(x0, 1.0);
            let y = f(t);
            (0..=order).map(|k| y.coefficient(k, 0)).collect()
        })
        .unwrap()
    }

    /// Taylor coefficients by central finite differences of a scalar function.
    fn fd_coefficients(f: impl Fn(f64) -> f64, x0: f64) -> [f64; 3] {
        let h = 1e-3;
        let d1 = (f(x0 + h) - f(x0 - h)) / (2.0 * h);
        let d2 = (f(x0 + h) - 2.0 * f(x0) + f(x0 - h)) / (h * h);
        [f(x0), d1, d2 / 2.0]
    }

    #[test]
    fn elementary_functions_match_finite_differences() {
        type Case = (&'static str, fn(Jet) -> Jet, fn(f64) -> f64, f64);
        let cases: [Case; 14] = [
            ("exp", |x| x.exp(), f64::exp, 0.4),
            ("ln", |x| x.ln(), f64::ln, 1.7),
            ("sin", |x| x.sin(), f64::sin, 0.9),
            ("cos", |x| x.cos(), f64::cos, 0.9),
            ("tan", |x| x.tan(), f64::tan, 0.6),
            ("atan", |x| x.atan(), f64::atan, 0.8),
            ("sinh", |x| x.sinh(), f64::sinh, 0.5),
            ("cosh", |x| x.cosh(), f64::cosh, 0.5),
            ("tanh", |x| x.tanh(), f64::tanh, 0.5),
            ("sqrt", |x| x.sqrt(), f64::sqrt, 2.5),
            ("powf", |x| x.powf(1.7), |x| x.powf(1.7), 1.3),
            ("powi", |x| x.powi(-3), |x| x.powi(-3), 1.3),
            (
                "atan2",
                |x| x.atan2(x * x - x.constant(3.0)),
                |x| x.atan2(x * x - 3.0),
                0.7,
            ),
            ("hypot", |x| x.hypot(x.sin()), |x| x.hypot(x.sin()), 0.7),
        ];
        for (name, jet_fn, f, x0) in cases {
            let got = univariate(2, x0, jet_fn);
            let want = fd_coefficients(f, x0);
            for k in 0..3 {
                assert!(
                    (got[k] - want[k]).abs() < 1e-5 * (1.0 + want[k].abs()),
                    "{name} coefficient {k}: {} vs {}",
                    got[k],
                    want[k]
                );
            }
        }
    }

    #[test]
    fn high_order_series_are_exact() {
        // exp(t) = sum t^k / k!, 1/(1 - t) = sum t^k, atan(t) = t - t^3/3 + t^5/5 ...
        let e = univariate(8, 0.0, |t| t.exp());
        let mut fact = 1.0;
        for (k, c) in e.iter().enumerate() {
            if k > 0 {
                fact *= k as f64;
            }
            assert_relative_eq!(*c, 1.0 / fact, epsilon = 1e-15);
        }
        let g = univariate(8, 0.0, |t| (t.constant(1.0) - t).recip());
        for c in g {
            assert_relative_eq!(c, 1.0, epsilon = 1e-14);
        }
        let a = univariate(7, 0.0, |t| t.atan());
        let want = [0.0, 1.0, 0.0, -1.0 / 3.0, 0.0, 0.2, 0.0, -1.0 / 7.0];
        for (c, w) in a.iter().zip(want) {
            assert_relative_eq!(*c, w, epsilon = 1e-14);
        }
        // sqrt(1 + t)^2 = 1 + t exactly
        let s = univariate(6, 0.0, |t| {
            let r = (t + t.constant(1.0)).sqrt();
            r * r
        });
        assert_relative_eq!(s[1], 1.0, epsilon = 1e-14);
        for c in &s[2..] {
            assert!(c.abs() < 1e-14);
        }
    }

    #[test]
    fn multivariate_truncation_is_a_ring_homomorphism() {
        // One input u (weight 1, linear) and one error e (weight 1): (1 + u t)^2 keeps the
        // u-linear part only, (1 + e t)^2 keeps e^2.
        let basis = Basis::new(
            2,
            &[
                Variable {
                    weight: 1,
                    linear: true,
                },
                Variable {
                    weight: 1,
                    linear: false,
                },
            ],
        )
        .unwrap();
        let u = basis.variable_monomial(0).unwrap();
        let e = basis.variable_monomial(1).unwrap();
        let mut tape = Tape::new(basis);
        tape.record(|rec| {
            let one = rec.constant(1.0);
            let tu = rec.constant(0.0);
            rec.add_coefficient(tu, 1, u, 1.0);
            let te = rec.constant(0.0);
            rec.add_coefficient(te, 1, e, 1.0);
            let a = (one + tu) * (one + tu);
            assert_eq!(a.coefficient(1, u), 2.0);
            // u^2 t^2 is dropped: block 2 has no u^2 monomial and nothing else.
            for m in 0..6 {
                assert_eq!(a.coefficient(2, m), 0.0);
            }
            let b = (one + te) * (one + te);
            let e2 = (0..6)
                .find(|&m| rec_exponents_eq(m, &[0, 2]))
                .expect("e^2 monomial");
            assert_eq!(b.coefficient(2, e2), 1.0);
        })
        .unwrap();
    }

    fn rec_exponents_eq(m: usize, want: &[u8]) -> bool {
        let basis = Basis::new(
            2,
            &[
                Variable {
                    weight: 1,
                    linear: true,
                },
                Variable {
                    weight: 1,
                    linear: false,
                },
            ],
        )
        .unwrap();
        m < basis.monomial_count() && basis.exponents(m) == want
    }

    #[test]
    fn blocks_above_the_active_order_read_zero_and_storage_never_leaks() {
        // Storage is reused without zero fill: a second recording must not see the
        // coefficients of the first, and blocks above the active order read as zero.
        let basis = Basis::new(
            3,
            &[Variable {
                weight: 1,
                linear: false,
            }],
        )
        .unwrap();
        let e = basis.variable_monomial(0).unwrap();
        let mut tape = Tape::new(basis);
        tape.record(|rec| {
            let x = rec.time(0.7, 1.3);
            rec.add_coefficient(x, 2, e, 0.9);
            let y = (x * x).exp() + x.sin() * x - x.constant(2.0);
            assert!(y.coefficient(3, 0) != 0.0);
        })
        .unwrap();
        tape.record(|rec| {
            rec.set_active_order(1);
            let x = rec.time(0.7, 1.3);
            let y = (x * x).exp() + x.sin() * x - x.constant(2.0);
            let z = x * x;
            rec.set_active_order(3);
            let w = y * x + z;
            for k in 2..=3 {
                for m in 0..3 {
                    assert_eq!(y.coefficient(k, m), 0.0, "y block {k}");
                    assert_eq!(z.coefficient(k, m), 0.0, "z block {k}");
                }
            }
            // w = y x + z with y, z truncated at t^1: y_0 x_1 + y_1 x_0 + z_1 at t^1,
            // y_1 x_1 at t^2, nothing at t^3.
            assert_eq!(w.coefficient(3, 0), 0.0);
            assert_eq!(w.coefficient(2, 0), y.coefficient(1, 0) * 1.3);
            // add_coefficient on a block above the written ones zero-fills the gap.
            rec.add_coefficient(x, 3, e, 1.0);
            assert_eq!(x.coefficient(2, 0), 0.0);
            assert_eq!(x.coefficient(2, e), 0.0);
            assert_eq!(x.coefficient(3, e), 1.0);
            assert_eq!(x.coefficient(3, 0), 0.0);
            let mut table = vec![f64::NAN; 4 * 4];
            rec.derivative_table(z, &mut table);
            assert_eq!(&table[4..8], &[2.0 * 0.7 * 1.3, 0.0, 0.0, 0.0][..]);
            assert!(table[8..].iter().all(|&v| v == 0.0));
        })
        .unwrap();
    }

    /// The ring of the comparisons below: two errors (weights 1 and 2) and an input.
    fn mixed_basis(order: usize) -> Basis {
        Basis::new(
            order,
            &[
                Variable {
                    weight: 1,
                    linear: false,
                },
                Variable {
                    weight: 2,
                    linear: false,
                },
                Variable {
                    weight: 1,
                    linear: true,
                },
            ],
        )
        .unwrap()
    }

    /// A jet with every coefficient set: `x0 + sum c_(k,m) m t^k`.
    fn dense_jet(rec: &mut Recorder, basis: &Basis, x0: f64, seed: u64) -> Jet {
        let x = rec.constant(x0);
        let mut s = seed | 1;
        for k in 1..=basis.order() {
            for m in 0..basis.block_len(k) {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                let v = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                rec.add_coefficient(x, k, m, v);
            }
        }
        x
    }

    /// One step of [`run_program`]: `(kind, function, constant)`.
    type Step = (u8, u8, f64);

    fn unary_fn(f: u8, a: Jet) -> Jet {
        match f % 14 {
            0 => a.exp(),
            1 => a.ln(),
            2 => a.sin(),
            3 => a.cos(),
            4 => a.tan(),
            5 => a.atan(),
            6 => a.sinh(),
            7 => a.cosh(),
            8 => a.tanh(),
            9 => a.sqrt(),
            10 => a.powf(1.7),
            11 => a.powi(3),
            12 => a.powi(-2),
            _ => a.recip(),
        }
    }

    fn binary_fn(f: u8, a: Jet, b: Jet) -> Jet {
        match f % 7 {
            0 => a + b,
            1 => a - b,
            2 => a * b,
            3 => a / b,
            4 => a.atan2(b),
            5 => a.hypot(b),
            _ => -a,
        }
    }

    /// Runs `steps` on the dense jet `x`, lifting each constant with `lift`; returns
    /// every coefficient of the result and whether the tape was poisoned, or `None` if an
    /// intermediate result was not finite (`0 * NaN` is NaN for a scaling but 0 in a
    /// product of the ring, which skips zero coefficients).
    fn run_program(
        order: usize,
        steps: &[Step],
        lift: impl Fn(&mut Recorder, Jet, f64) -> Jet,
    ) -> Option<(Vec<f64>, bool)> {
        let basis = mixed_basis(order);
        let mut tape = Tape::new(basis.clone());
        let coefficients = |j: Jet| {
            let mut out = Vec::new();
            for k in 0..=order {
                for m in 0..basis.block_len(k) {
                    out.push(j.coefficient(k, m));
                }
            }
            out
        };
        tape.record(|rec| {
            let x = dense_jet(rec, &basis, 0.6, 0x9e37_79b9_7f4a_7c15);
            let mut acc = x;
            for &(kind, f, c) in steps {
                let cj = lift(rec, x, c);
                acc = match kind % 5 {
                    0 => binary_fn(f, acc, cj),
                    1 => binary_fn(f, cj, acc),
                    2 => binary_fn(f, acc, x),
                    3 => unary_fn(f, acc),
                    // A subexpression of constants only, combined with the accumulator.
                    _ => binary_fn(f / 16, acc, unary_fn(f, cj * cj + cj)),
                };
                if !coefficients(acc).iter().all(|v| v.is_finite()) {
                    return None;
                }
            }
            Some((coefficients(acc), rec.poisoned()))
        })
        .unwrap()
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]
        /// Inline constants give the coefficients of the same constants held in blocks of
        /// the tape (the general path of the ring), in every operation and function.
        #[test]
        fn inline_constants_equal_constants_in_the_tape(
            steps in proptest::collection::vec((0u8..5, 0u8..112, -2.0..2.0f64), 1..7),
            order in 1usize..5,
        ) {
            let inline = run_program(order, &steps, |_, x, c| x.constant(c));
            let tape = run_program(order, &steps, |rec, _, c| rec.constant(c));
            if let (Some((inline, p1)), Some((tape, p2))) = (inline, tape) {
                proptest::prop_assert!(!p1 && !p2);
                for (i, (a, b)) in inline.iter().zip(&tape).enumerate() {
                    proptest::prop_assert!(a == b, "coefficient {}: {} vs {}", i, a, b);
                }
            }
        }
    }

    #[test]
    fn inline_constants_in_the_recorder_operations() {
        let basis = mixed_basis(3);
        let u = basis.variable_monomial(2).unwrap();
        let width = basis.block_len(3);
        let mut tape = Tape::new(basis);
        tape.record(|rec| {
            let x = rec.constant(0.5);
            let c = x.constant(2.5);
            assert_eq!((c.value(), c.coefficient(0, 0)), (2.5, 2.5));
            assert_eq!((c.coefficient(1, 0), c.coefficient(0, 1)), (0.0, 0.0));
            // block 0 of a constant, times the input, into block 1 of x
            rec.accumulate_shifted(x, c, 0, 1, Some(2), 2.0);
            assert_eq!(x.coefficient(1, u), 5.0);
            rec.accumulate_shifted(x, c, 0, 1, None, 1.0);
            assert_eq!(x.coefficient(1, 0), 2.5);
            // blocks above 0 of a constant are zero: nothing to add
            rec.accumulate_shifted(x, c, 1, 1, None, 1.0);
            assert_eq!(x.coefficient(2, 0), 0.0);
            let mut table = vec![f64::NAN; 4 * width];
            rec.derivative_table(c, &mut table);
            assert_eq!(table[0], 2.5);
            assert!(table[1..].iter().all(|&v| v == 0.0));
            assert!(!rec.poisoned());
            // a constant has no block to write into
            rec.add_coefficient(c, 1, 0, 1.0);
            assert!(rec.poisoned());
        })
        .unwrap();
        tape.record(|rec| {
            let c = Jet::default().constant(1.5);
            rec.accumulate_shifted(c, c, 0, 1, None, 1.0);
            assert!(rec.poisoned());
            assert_eq!(c.value(), 1.5);
        })
        .unwrap();
    }

    /// The batched calls equal their one-at-a-time counterparts, entry by entry, and
    /// keep their edge cases: entries outside the basis are skipped, a constant (no slot)
    /// as a target poisons the tape, and the shorter of `values`/`out` sets the count.
    #[test]
    fn batched_seeding_equals_single_calls() {
        let basis = mixed_basis(3);
        let u = basis.variable_monomial(2).unwrap();
        let width = basis.block_len(3);
        let values = [0.5, -1.25, 3.0];
        let seeds = |x: &[Jet]| {
            vec![
                (x[0], 1, 0, 2.0),
                (x[1], 1, u, -0.5),
                (x[2], 2, 0, 0.25),
                (x[0], 1, 0, 1.0),      // twice into one coefficient: the sum
                (x[1], 9, 0, 7.0),      // above the order: skipped
                (x[2], 1, 10_000, 7.0), // outside the block: skipped
            ]
        };
        let mut tables = Vec::new();
        for batched in [false, true] {
            let mut tape = Tape::new(basis.clone());
            let table = tape
                .record(|rec| {
                    let mut x = [Jet::default(); 3];
                    if batched {
                        rec.constants(&values, &mut x);
                        rec.add_coefficients(&seeds(&x));
                    } else {
                        for (xj, &v) in x.iter_mut().zip(&values) {
                            *xj = rec.constant(v);
                        }
                        for (jet, k, a, v) in seeds(&x) {
                            rec.add_coefficient(jet, k, a, v);
                        }
                    }
                    assert!(!rec.poisoned());
                    let mut all = vec![f64::NAN; 3 * 4 * width];
                    for (j, chunk) in all.chunks_exact_mut(4 * width).enumerate() {
                        rec.derivative_table(x[j], chunk);
                    }
                    // a constant has no slot: the batch poisons the tape like one call
                    rec.add_coefficients(&[(x[0].constant(1.0), 1, 0, 1.0)]);
                    assert!(rec.poisoned());
                    all
                })
                .unwrap();
            tables.push(table);
        }
        assert_eq!(tables[0], tables[1]);
        // 0.5 + (2 + 1) t, the input's coefficient -0.5 in block 1 of x1, 0.25 t^2 in x2
        // (the table holds k! times the coefficient of t^k)
        assert_eq!((tables[1][0], tables[1][width]), (0.5, 3.0));
        assert_eq!(tables[1][4 * width + width + u], -0.5);
        assert_eq!(tables[1][8 * width + 2 * width], 0.5);
        // the shorter slice sets the count
        let mut tape = Tape::new(basis);
        tape.record(|rec| {
            let mut x = [Jet::default(); 2];
            rec.constants(&values, &mut x);
            assert_eq!((x[0].value(), x[1].value()), (0.5, -1.25));
            assert_eq!(rec.len(), 2);
        })
        .unwrap();
    }

    #[test]
    fn constants_outside_a_recording_are_nan_and_never_panic() {
        let a = Jet::default();
        let c = a.constant(2.0);
        assert!(c.value().is_nan());
        for f in 0..14 {
            assert!(unary_fn(f, c).value().is_nan(), "function {f}");
            let v = unary_fn(f, a).value();
            assert!(v.is_nan() || v == 0.0, "function {f}");
            for g in 0..7 {
                for (l, r) in [(a, c), (c, a), (c, c), (a, a)] {
                    let v = binary_fn(g, l, r).value();
                    assert!(v.is_nan() || v == 0.0, "function {g}");
                }
            }
        }
        // Constants kept from a recording stay numbers; with an invalid handle, NaN.
        let mut tape = Tape::new(Basis::new(2, &[]).unwrap());
        let kept = tape.record(|rec| rec.constant(1.0).constant(3.0)).unwrap();
        assert_eq!((kept * kept).value(), 9.0);
        assert!((kept * a).value().is_nan());
        // A tape without a basis records nothing: its jets are poisoned NaN.
        let mut empty = Tape::default();
        let (v, poisoned) = empty
            .record(|rec| {
                let x = rec.time(1.0, 1.0);
                ((x + x.constant(1.0)).sin().value(), rec.poisoned())
            })
            .unwrap();
        assert!(v.is_nan() && poisoned);
    }

    /// The Taylor coefficients `phi^(k)(c) / k!`, `k = 0..=n`, of the previous
    /// implementation (composed by Horner's rule in [`Arena::series`]).
    fn old_coefficients(name: &str, c: f64, n: usize) -> Vec<f64> {
        let mut coef = vec![0.0; n + 1];
        let mut fact = 1.0;
        for j in 0..=n {
            if j > 0 {
                fact *= j as f64;
            }
            coef[j] = match name {
                "recip" => (1.0 / c).powi(j as i32 + 1) * if j % 2 == 1 { -1.0 } else { 1.0 },
                "exp" => c.exp() / fact,
                "ln" if j == 0 => c.ln(),
                "ln" => (if j % 2 == 1 { 1.0 } else { -1.0 }) / (j as f64 * c.powi(j as i32)),
                "sin" => [c.sin(), c.cos(), -c.sin(), -c.cos()][j % 4] / fact,
                "cos" => [c.cos(), -c.sin(), -c.cos(), c.sin()][j % 4] / fact,
                "sinh" => [c.sinh(), c.cosh()][j % 2] / fact,
                "cosh" => [c.cosh(), c.sinh()][j % 2] / fact,
                _ => f64::NAN,
            };
        }
        match name {
            // binom(p, j) c^(p - j)
            "pow" | "sqrt" => {
                let p = if name == "pow" { 1.7 } else { 0.5 };
                coef[0] = c.powf(p);
                for j in 1..=n {
                    coef[j] = coef[j - 1] * (p - (j as f64 - 1.0)) / (j as f64 * c);
                }
            }
            // (1 + (c+h)^2) A'(h) = 1:  q (j+1) a_{j+1} + 2 c j a_j + (j-1) a_{j-1} = 0
            "atan" => {
                coef[0] = c.atan();
                if n > 0 {
                    let q = 1.0 + c * c;
                    coef[1] = 1.0 / q;
                    for j in 1..n {
                        let jf = j as f64;
                        coef[j + 1] =
                            -(2.0 * c * jf * coef[j] + (jf - 1.0) * coef[j - 1]) / (q * (jf + 1.0));
                    }
                }
            }
            _ => {}
        }
        coef
    }

    /// `phi(a)` by Horner's rule on `old_coefficients` (the previous implementation).
    fn horner(a: Jet, name: &str) -> Jet {
        match name {
            "tan" => horner(a, "sin") * horner(horner(a, "cos"), "recip"),
            "tanh" => horner(a, "sinh") * horner(horner(a, "cosh"), "recip"),
            _ => values(|ar| {
                let Repr::Slot(id) = a.0 else {
                    return ar.nan();
                };
                let coef = old_coefficients(name, ar.slots[ar.start(id)], ar.active);
                ar.series(id, &coef)
            }),
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// The recurrences give the coefficients of the composition by Horner's rule
        /// (the previous implementation) in a multivariate ring, to rounding.
        #[test]
        fn recurrences_equal_the_horner_composition(
            a0 in 0.3..1.3f64,
            seed in 1u64..u64::MAX,
            order in 1usize..7,
            low in 0usize..3,
        ) {
            let basis = mixed_basis(order);
            let mut tape = Tape::new(basis.clone());
            let mismatch = tape.record(|rec| {
                let a = dense_jet(rec, &basis, a0, seed);
                // Also a result computed at a lower active order (fewer written blocks).
                rec.set_active_order(low.min(order));
                let b = a * a.constant(0.5) + a.constant(0.4);
                rec.set_active_order(order);
                let names = [
                    "recip", "exp", "ln", "pow", "sqrt", "sin", "cos", "sinh", "cosh", "atan",
                    "tan", "tanh",
                ];
                for x in [a, b] {
                    for name in names {
                        let got = match name {
                            "recip" => x.recip(),
                            "exp" => x.exp(),
                            "ln" => x.ln(),
                            "pow" => x.powf(1.7),
                            "sqrt" => x.sqrt(),
                            "sin" => x.sin(),
                            "cos" => x.cos(),
                            "sinh" => x.sinh(),
                            "cosh" => x.cosh(),
                            "atan" => x.atan(),
                            "tan" => x.tan(),
                            _ => x.tanh(),
                        };
                        let want = horner(x, name);
                        for k in 0..=order {
                            for m in 0..basis.block_len(k) {
                                let (g, w) = (got.coefficient(k, m), want.coefficient(k, m));
                                if (g - w).abs() > 1e-12 * (1.0 + w.abs()) {
                                    return Some(format!("{name} t^{k} m{m}: {g} vs {w}"));
                                }
                            }
                        }
                    }
                }
                None
            })
            .unwrap();
            proptest::prop_assert!(mismatch.is_none(), "{:?}", mismatch);
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// The sparse products of the ring (with the squares by symmetry) equal the
        /// products from the exponents of the monomials, on jets with zero blocks and
        /// zero coefficients.
        #[test]
        fn products_equal_the_products_of_the_exponents(
            seed in 1u64..u64::MAX,
            order in 1usize..6,
            low in 0usize..6,
            zeros in 0u64..4,
        ) {
            let basis = mixed_basis(order);
            let stride = basis.stride();
            let mut tape = Tape::new(basis.clone());
            let worst = tape.record(|rec| {
                let a = dense_jet(rec, &basis, 0.7, seed);
                let b = dense_jet(rec, &basis, -0.3, seed.rotate_left(17));
                // Clear some coefficients and, at a lower active order, whole blocks.
                for k in 0..=order {
                    for m in 0..basis.block_len(k) {
                        if (seed >> ((k * 7 + m) % 61)) & 3 < zeros {
                            rec.add_coefficient(a, k, m, -a.coefficient(k, m));
                        }
                    }
                }
                rec.set_active_order(low.min(order));
                let c = a * b.constant(1.5) + b;
                rec.set_active_order(order);
                let dense = |j: Jet| -> Vec<f64> {
                    let mut v = vec![0.0; stride];
                    for k in 0..=order {
                        for m in 0..basis.block_len(k) {
                            v[basis.offsets[k] + m] = j.coefficient(k, m);
                        }
                    }
                    v
                };
                let mut worst = 0.0f64;
                for (x, y) in [(a, b), (c, a), (a, c), (a, a), (c, c)] {
                    let got = dense(x * y);
                    let mut want = vec![0.0; stride];
                    naive_mul_into(&basis, order, &dense(x), &dense(y), &mut want);
                    for (g, w) in got.iter().zip(&want) {
                        worst = worst.max((g - w).abs() / (1.0 + w.abs()));
                    }
                }
                worst
            })
            .unwrap();
            proptest::prop_assert!(worst < 1e-14, "{}", worst);
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// At the active order 1 the functions take a first-order path: its blocks t^0,
        /// t^1 equal those of the general recurrence bit for bit.
        #[test]
        fn first_order_path_equals_the_recurrence(a0 in 0.3..1.3f64, seed in 1u64..u64::MAX) {
            let basis = mixed_basis(3);
            let mut tape = Tape::new(basis.clone());
            let mismatch = tape.record(|rec| {
                let a = dense_jet(rec, &basis, a0, seed);
                for f in 0..14 {
                    if f == 11 || f == 12 {
                        continue; // powi: products, not a function of the ring
                    }
                    rec.set_active_order(1);
                    let low = unary_fn(f, a);
                    rec.set_active_order(3);
                    let full = unary_fn(f, a);
                    for k in 0..=1 {
                        for m in 0..basis.block_len(k) {
                            let (l, h) = (low.coefficient(k, m), full.coefficient(k, m));
                            if l.to_bits() != h.to_bits() {
                                return Some(format!("function {f} t^{k} m{m}: {l} vs {h}"));
                            }
                        }
                    }
                    if low.coefficient(2, 0) != 0.0 {
                        return Some(format!("function {f}: a block above the active order"));
                    }
                }
                None
            })
            .unwrap();
            proptest::prop_assert!(mismatch.is_none(), "{:?}", mismatch);
        }
    }

    #[test]
    fn accumulate_shifted_within_one_jet_and_across_jets() {
        let basis = mixed_basis(3);
        let u = basis.variable_monomial(2).unwrap();
        let e = basis.variable_monomial(0).unwrap();
        let ue = basis.variable_monomial(2).map(|_| {
            (0..basis.monomial_count())
                .find(|&m| basis.exponents(m) == [1, 0, 1])
                .unwrap()
        });
        let mut tape = Tape::new(basis);
        tape.record(|rec| {
            let x = rec.constant(1.0);
            rec.add_coefficient(x, 1, 0, 2.0);
            rec.add_coefficient(x, 1, e, 3.0);
            let y = rec.constant(-1.0);
            // a lower jet into a higher one and back, times the input
            rec.accumulate_shifted(y, x, 1, 1, Some(2), 0.5);
            assert_eq!(y.coefficient(2, u), 1.0);
            assert_eq!(y.coefficient(2, ue.unwrap()), 1.5);
            rec.accumulate_shifted(x, y, 2, 1, None, 2.0);
            assert_eq!(x.coefficient(3, u), 2.0);
            // block 1 of x into its block 2
            rec.accumulate_shifted(x, x, 1, 1, None, 1.0);
            assert_eq!((x.coefficient(2, 0), x.coefficient(2, e)), (2.0, 3.0));
            // in place: block 1 of x scaled by 1 + 1
            rec.accumulate_shifted(x, x, 1, 0, None, 1.0);
            assert_eq!((x.coefficient(1, 0), x.coefficient(1, e)), (4.0, 6.0));
            // an unknown variable and a block above the order do nothing
            rec.accumulate_shifted(x, y, 0, 1, Some(7), 1.0);
            rec.accumulate_shifted(x, y, 3, 1, None, 1.0);
            assert_eq!(x.coefficient(1, 0), 4.0);
            assert!(!rec.poisoned());
        })
        .unwrap();
    }

    #[test]
    fn derivative_tables_small_and_large() {
        // A table of at most 256 entries is cleared at once, a larger one row by row.
        for (order, nv) in [(2, 1), (5, 3)] {
            let mut vars = vec![
                Variable {
                    weight: 1,
                    linear: false,
                };
                nv
            ];
            vars.push(Variable {
                weight: 1,
                linear: true,
            });
            let basis = Basis::new(order, &vars).unwrap();
            let width = basis.block_len(order);
            let u = basis.variable_monomial(nv).unwrap();
            let mut tape = Tape::new(basis);
            tape.record(|rec| {
                let x = rec.constant(2.0);
                rec.add_coefficient(x, 1, u, 3.0);
                rec.add_coefficient(x, 2, 0, 5.0);
                let mut table = vec![f64::NAN; (order + 1) * width + 3];
                rec.derivative_table(x, &mut table);
                for (i, &v) in table[..(order + 1) * width].iter().enumerate() {
                    let want = match i {
                        0 => 2.0,
                        i if i == width + u => 3.0,
                        i if i == 2 * width => 10.0, // 2! * 5
                        _ => 0.0,
                    };
                    assert_eq!(v, want, "order {order}, entry {i}");
                }
                assert!(table[(order + 1) * width..].iter().all(|v| v.is_nan()));
                // Too short a table is left alone.
                let mut short = vec![f64::NAN; 3];
                rec.derivative_table(x, &mut short);
                assert!(short.iter().all(|v| v.is_nan()));
            })
            .unwrap();
        }
    }

    #[test]
    fn nested_recording_is_refused() {
        let mut outer = Tape::new(Basis::new(1, &[]).unwrap());
        let mut inner = Tape::new(Basis::new(1, &[]).unwrap());
        let r = outer.record(|_| inner.record(|_| ()));
        assert_eq!(r, Ok(Err(TapeError::Busy)));
    }

    #[test]
    fn jets_outside_a_recording_do_not_panic() {
        let a = Jet::default();
        let b = a.constant(2.0);
        let c = (a + b) * a.sin() / b - a.exp().powi(3);
        assert!(c.value().is_nan() || c.value() == 0.0);
        assert_eq!(c.coefficient(5, 7), 0.0);
    }
}
