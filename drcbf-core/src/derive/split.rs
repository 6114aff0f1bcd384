//! The high-order derivative split (7), relative degrees and the Gamma bounds of (19).
//!
//! For a barrier `b` of input relative degree `r` along (4),
//!
//! ```text
//! b^(i) = alpha_i(x) + beta_i(x, y)                    i < r
//! b^(r) = alpha_r(x) + beta_u(x) u + beta_r(x, y)                          (7)
//! ```
//!
//! with `y = {d_c^(j)}` the disturbance derivatives and `alpha_i = b^(i)|_{y=0,u=0}`. Each
//! `beta_i` is a polynomial in `y`, so at the estimate `y_hat` and for errors `|e| <= eps`
//!
//! ```text
//! beta_i(y_hat + e) - beta_i(y_hat) = sum_{a != 0} c_a e^a,
//! Gamma_i = sum_{a != 0} |c_a| eps^a  >=  sup |beta_i(y) - beta_i(y_hat)|      (19)
//! ```
//!
//! is a rigorous bound (Assumption 2 with the tightest functions the polynomial admits),
//! attained when `beta_i` is linear in `y`. Everything comes from one forward pass of the
//! Taylor-series autodiff of [`crate::derive::taylor`] (DESIGN §2.2, §2.6): the constant term of
//! `b^(i)` is `alpha_i + beta_i(y_hat)`, its `u`-linear terms give `beta_u`, its pure `e`
//! terms give the `c_a`; `alpha_i` itself is the polynomial evaluated at `e = -y_hat`.
//!
//! ## Structure
//!
//! Relative degrees are structural, from the dependency graph of the declaration
//! ([`Model`]): with `dist(s)` the number of differentiations after which state `s` enters
//! `b^(i)`, an input whose gain sits on state `s` first appears at order `dist(s) + 1`, and
//! the derivative `d_c^(j)` of a disturbance on state `s` first appears at order
//! `dist(s) + 1 + j`. So `r = 1 + min dist` over input-driven states, the disturbance
//! relative degree `r_D = 1 + min dist` over disturbed states, and the barrier needs
//! `d_c^(j)` exactly for `j <= r - 1 - dist(s_c)`: the other estimation-error variables are
//! pruned from the ring. A numerically vanishing `beta_u` at a state is reported, not
//! hidden ([`Derivation::require_input_authority`]).

use crate::derive::taylor::{Basis, Jet, MAX_ORDER, Tape, TapeError, Variable};
use crate::estimate::Estimates;
use crate::{Model, System};
use core::fmt;
use core::marker::PhantomData;

/// Errors of the derivative split.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DeriveError {
    /// The declaration's structural data is inconsistent.
    #[error("model `{model}`: {what}")]
    InvalidModel {
        /// Name of the model.
        model: &'static str,
        /// What is inconsistent.
        what: String,
    },
    /// No input reaches the barrier at any order.
    #[error(
        "barrier `{barrier}`: no input reaches it at any order (it reads only states the inputs never drive)"
    )]
    Unreachable {
        /// The barrier.
        barrier: &'static str,
    },
    /// The relative degree exceeds what the jet ring supports.
    #[error("barrier `{barrier}`: relative degree {order} exceeds the supported maximum {max}")]
    OrderTooHigh {
        /// The barrier.
        barrier: &'static str,
        /// Its relative degree.
        order: usize,
        /// The supported maximum.
        max: usize,
    },
    /// A state is not finite.
    #[error("state `{state}` is not finite ({value})")]
    NonFiniteState {
        /// The state.
        state: &'static str,
        /// Its value.
        value: f64,
    },
    /// The state vector has the wrong length.
    #[error("state vector has {got} entries, model `{model}` has {want} states")]
    StateDimension {
        /// Name of the model.
        model: &'static str,
        /// Entries given.
        got: usize,
        /// States declared.
        want: usize,
    },
    /// The estimates do not hold a derivative order a barrier needs.
    #[error(
        "barrier `{barrier}` needs derivative order {order} of disturbance `{channel}`, the estimates hold orders below {available}"
    )]
    MissingOrder {
        /// The barrier.
        barrier: &'static str,
        /// The disturbance channel.
        channel: &'static str,
        /// The order needed.
        order: usize,
        /// Orders available.
        available: usize,
    },
    /// An estimate or bound is not finite (or a bound is negative).
    #[error("disturbance `{channel}`, derivative order {order}: {what} is {value}")]
    BadEstimate {
        /// The disturbance channel.
        channel: &'static str,
        /// The derivative order.
        order: usize,
        /// `"estimate"` or `"bound"`.
        what: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A derived term is not finite (the state is outside the domain of a function).
    #[error("barrier `{barrier}`, order {order}: {term} is not finite")]
    NonFiniteTerm {
        /// The barrier.
        barrier: &'static str,
        /// The derivative order.
        order: usize,
        /// `"b"`, `"alpha"`, `"beta"`, `"beta_u"` or `"Gamma"`.
        term: &'static str,
    },
    /// The input appears below the relative degree (inconsistent structural data).
    #[error(
        "barrier `{barrier}`, order {order}: input `{input}` appears below the relative degree {relative_degree} (the declared reads are incomplete)"
    )]
    InputBelowRelativeDegree {
        /// The barrier.
        barrier: &'static str,
        /// The order at which it appears.
        order: usize,
        /// The input.
        input: &'static str,
        /// The structural relative degree.
        relative_degree: usize,
    },
    /// The input's coefficient depends on a disturbance: the split (7) is ill-posed.
    #[error(
        "barrier `{barrier}`, order {order}: input `{input}` is multiplied by derivative {derivative} of disturbance `{channel}`; the split (7) needs a disturbance-free beta_u"
    )]
    InputGainDependsOnDisturbance {
        /// The barrier.
        barrier: &'static str,
        /// The order.
        order: usize,
        /// The input.
        input: &'static str,
        /// The disturbance.
        channel: &'static str,
        /// The derivative order of the disturbance.
        derivative: usize,
    },
    /// `beta_u` vanishes at this state: no input can act on the barrier here.
    #[error(
        "barrier `{barrier}`, order {order}: beta_u vanishes at this state (|beta_u| = {norm:e}); no input acts on the barrier here"
    )]
    VanishingInputGain {
        /// The barrier.
        barrier: &'static str,
        /// The relative degree.
        order: usize,
        /// Euclidean norm of `beta_u`.
        norm: f64,
    },
    /// `beta_u` vanishes and the input first appears one order higher multiplied by a
    /// disturbance: the disturbance changes the relative degree.
    #[error(
        "barrier `{barrier}`: beta_u vanishes at order {order}; input `{input}` first appears at order {next} multiplied by derivative {derivative} of disturbance `{channel}`: the disturbance changes the relative degree"
    )]
    DisturbanceChangesRelativeDegree {
        /// The barrier.
        barrier: &'static str,
        /// The structural relative degree.
        order: usize,
        /// The order at which the input appears.
        next: usize,
        /// The input.
        input: &'static str,
        /// The disturbance.
        channel: &'static str,
        /// The derivative order of the disturbance.
        derivative: usize,
    },
    /// The barrier index is out of range.
    #[error("model `{model}` has {count} barriers, index {index} is out of range")]
    NoSuchBarrier {
        /// Name of the model.
        model: &'static str,
        /// The index asked for.
        index: usize,
        /// Number of barriers.
        count: usize,
    },
    /// Evaluation was nested inside another on the same thread.
    #[error(transparent)]
    Tape(#[from] TapeError),
}

/// The structural facts of one barrier.
#[derive(Clone, Debug, PartialEq)]
pub struct BarrierStructure {
    /// Name of the barrier.
    pub name: &'static str,
    /// Index among the declared barriers.
    pub index: usize,
    /// Input relative degree `r`.
    pub relative_degree: usize,
    /// Disturbance relative degree `r_D`, if a disturbance reaches the barrier.
    pub disturbance_relative_degree: Option<usize>,
    /// For each disturbance channel, the number of derivative orders the barrier needs
    /// (`d_c^(0..n)`, `0` if the channel does not reach the barrier by order `r`).
    pub disturbance_orders: Vec<usize>,
    /// The inputs that appear at order `r`.
    pub inputs: Vec<usize>,
    /// Degree of `beta_i` as a polynomial in `y`, for `i = 1..=r` (index `i - 1`), at a
    /// generic point; `None` where the generic point was outside the domain.
    pub beta_degrees: Vec<Option<usize>>,
    channel_names: Vec<&'static str>,
    input_names: Vec<&'static str>,
}

impl fmt::Display for BarrierStructure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "barrier `{}`: r = {}", self.name, self.relative_degree)?;
        match self.disturbance_relative_degree {
            Some(rd) => write!(f, ", r_D = {rd}")?,
            None => write!(f, ", r_D = none")?,
        }
        let inputs: Vec<_> = self.inputs.iter().map(|&j| self.input_names[j]).collect();
        write!(f, "; inputs at order r: {}", inputs.join(", "))?;
        let mut used = Vec::new();
        for (c, &n) in self.disturbance_orders.iter().enumerate() {
            for j in 0..n {
                used.push(format!("{}{}", self.channel_names[c], "'".repeat(j)));
            }
        }
        if used.is_empty() {
            write!(f, "; no disturbance derivative needed")?;
        } else {
            write!(f, "; needs {}", used.join(", "))?;
        }
        write!(f, "; deg beta_i in y:")?;
        for (i, d) in self.beta_degrees.iter().enumerate() {
            match d {
                Some(d) => write!(f, " beta_{}:{}", i + 1, d)?,
                None => write!(f, " beta_{}:?", i + 1)?,
            }
        }
        Ok(())
    }
}

/// The split of one barrier at one state: `b`, `alpha_i`, `beta_i(y_hat)`, `beta_u`,
/// `Gamma_i`. Vectors are indexed by the derivative order `i = 0..=r` (`alpha[0] = b`,
/// `beta[0] = gamma[0] = 0`).
#[derive(Clone, Debug, PartialEq)]
pub struct Split {
    /// The barrier value `b(x)`.
    pub b: f64,
    /// `alpha_i(x)`, `i = 0..=r`.
    pub alpha: Vec<f64>,
    /// `beta_i(x, y_hat)`, `i = 0..=r`.
    pub beta: Vec<f64>,
    /// `beta_u(x)`: the coefficient row of `u` in `b^(r)` (`m` entries).
    pub beta_u: Vec<f64>,
    /// `Gamma_i(x, y_hat, eps)`, `i = 0..=r`.
    pub gamma: Vec<f64>,
}

impl Split {
    fn new(r: usize, m: usize) -> Self {
        Split {
            b: 0.0,
            alpha: vec![0.0; r + 1],
            beta: vec![0.0; r + 1],
            beta_u: vec![0.0; m],
            gamma: vec![0.0; r + 1],
        }
    }
    /// The relative degree `r`.
    pub fn relative_degree(&self) -> usize {
        self.alpha.len() - 1
    }
    /// `alpha_i + beta_i(y_hat)`: the estimated `b^(i)` without the input term.
    pub fn derivative(&self, i: usize) -> f64 {
        self.alpha.get(i).copied().unwrap_or(0.0) + self.beta.get(i).copied().unwrap_or(0.0)
    }
    /// Euclidean norm of `beta_u`.
    pub fn input_gain_norm(&self) -> f64 {
        self.beta_u.iter().map(|v| v * v).sum::<f64>().sqrt()
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Var {
    Error { channel: usize, order: usize },
    Input(usize),
}

/// What a monomial of the ring is made of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Constant,
    /// Pure estimation-error monomial: `(start, end)` into the factor list.
    Error(usize, usize),
    /// A single input (its index in `u`).
    Input(usize),
    /// An input times estimation errors: the input and one error factor.
    Mixed {
        input: usize,
        channel: usize,
        order: usize,
    },
}

/// One Taylor expansion of `x(t)` shared by a set of barriers: the jet ring over the
/// union of their variables, up to the highest order any of them needs.
#[derive(Debug)]
struct Engine {
    model: Model,
    order: usize,
    /// The barriers expanded and the order each needs.
    barriers: Vec<(usize, usize)>,
    /// `error_monomial[c * order + j]`: the monomial of `e_{c,j}`, if in the ring.
    error_monomial: Vec<Option<usize>>,
    input_var: Vec<Option<usize>>,
    vars: Vec<Var>,
    kinds: Vec<Kind>,
    /// `(variable, exponent)` factors of the pure error monomials.
    factors: Vec<(usize, i32)>,
    tape: Tape,
    x: Vec<Jet>,
    f: Vec<Jet>,
    g: Vec<Jet>,
    /// `block_len(order)`: width of one row of a derivative table.
    width: usize,
    /// Per barrier, `(order + 1) x width`: row `i` holds the coefficients of `b^(i)`.
    tables: Vec<f64>,
    /// Per variable: `eps`, then `-y_hat`.
    var_values: Vec<f64>,
    /// Per barrier, per channel: the number of derivative orders it needs.
    needs: Vec<Vec<usize>>,
    /// The monomial of each input in the ring, if the input is a variable.
    input_monomial: Vec<Option<usize>>,
    /// `f(x)` and the entries of `g(x)` on plain numbers (the order-0 step).
    f0: Vec<f64>,
    g0: Vec<f64>,
}

impl Engine {
    /// `barriers`: `(index, order)` pairs; the ring keeps the inputs and error variables
    /// that reach one of them by its order.
    fn new(model: Model, barriers: Vec<(usize, usize)>) -> Result<Self, DeriveError> {
        let order = barriers.iter().map(|b| b.1).max().unwrap_or(0);
        if order > MAX_ORDER {
            let name = barriers
                .iter()
                .find(|b| b.1 == order)
                .map_or("?", |b| model.barriers[b.0].name);
            return Err(DeriveError::OrderTooHigh {
                barrier: name,
                order,
                max: MAX_ORDER,
            });
        }
        let dists: Vec<Vec<Option<usize>>> = barriers
            .iter()
            .map(|&(k, _)| distances(&model, k))
            .collect();
        let reaches = |state: usize, extra: usize| {
            barriers
                .iter()
                .zip(&dists)
                .any(|(&(_, r), d)| d[state].is_some_and(|ds| ds + extra < r))
        };
        let needs: Vec<Vec<usize>> = barriers
            .iter()
            .zip(&dists)
            .map(|(&(_, r), d)| {
                model
                    .disturbances
                    .iter()
                    .map(|dc| d[dc.state].map_or(0, |ds| r.saturating_sub(ds)))
                    .collect()
            })
            .collect();
        let mut vars = Vec::new();
        let mut input_var = vec![None; model.input_dim()];
        for (j, slot) in input_var.iter_mut().enumerate() {
            if model
                .input_entries
                .iter()
                .any(|e| e.input == j && reaches(e.state, 0))
            {
                *slot = Some(vars.len());
                vars.push(Var::Input(j));
            }
        }
        for (c, d) in model.disturbances.iter().enumerate() {
            for j in 0..order {
                if reaches(d.state, j) {
                    vars.push(Var::Error {
                        channel: c,
                        order: j,
                    });
                }
            }
        }
        let variables: Vec<Variable> = vars
            .iter()
            .map(|v| match *v {
                Var::Input(_) => Variable {
                    weight: 1,
                    linear: true,
                },
                Var::Error { order, .. } => Variable {
                    weight: order + 1,
                    linear: false,
                },
            })
            .collect();
        let basis = Basis::new(order, &variables);
        let mut error_monomial = vec![None; model.disturbances.len() * order];
        for (v, var) in vars.iter().enumerate() {
            if let Var::Error { channel, order: j } = *var {
                error_monomial[channel * order + j] = basis.variable_monomial(v);
            }
        }
        let mut kinds = Vec::with_capacity(basis.monomial_count());
        let mut factors = Vec::new();
        for a in 0..basis.monomial_count() {
            let exps = basis.exponents(a);
            let mut input = None;
            let mut error = None;
            for (v, &p) in exps.iter().enumerate() {
                if p == 0 {
                    continue;
                }
                match vars[v] {
                    Var::Input(j) => input = Some(j),
                    Var::Error { channel, order } => {
                        error.get_or_insert((channel, order));
                    }
                }
            }
            kinds.push(match (input, error) {
                (None, None) => Kind::Constant,
                (Some(j), None) => Kind::Input(j),
                (Some(j), Some((channel, order))) => Kind::Mixed {
                    input: j,
                    channel,
                    order,
                },
                (None, Some(_)) => {
                    let start = factors.len();
                    for (v, &p) in exps.iter().enumerate() {
                        if p > 0 {
                            factors.push((v, i32::from(p)));
                        }
                    }
                    Kind::Error(start, factors.len())
                }
            });
        }
        let input_monomial = input_var
            .iter()
            .map(|v| v.and_then(|v| basis.variable_monomial(v)))
            .collect();
        let n = model.state_dim();
        let width = basis.block_len(order);
        let nvars = vars.len();
        let tables = vec![0.0; barriers.len() * (order + 1) * width];
        Ok(Engine {
            model,
            order,
            barriers,
            error_monomial,
            input_var,
            vars,
            kinds,
            factors,
            tape: Tape::new(basis),
            x: vec![Jet::default(); n],
            f: vec![Jet::default(); n],
            g: vec![Jet::default(); model.input_entries.len()],
            width,
            tables,
            var_values: vec![0.0; 2 * nvars],
            needs,
            input_monomial,
            f0: vec![0.0; n],
            g0: vec![0.0; model.input_entries.len()],
        })
    }

    /// Checks the state and the estimates the ring needs.
    fn check_inputs(&self, x: &[f64], est: &Estimates) -> Result<(), DeriveError> {
        let model = self.model;
        if x.len() != model.state_dim() {
            return Err(DeriveError::StateDimension {
                model: model.name,
                got: x.len(),
                want: model.state_dim(),
            });
        }
        if let Some((s, &v)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(DeriveError::NonFiniteState {
                state: model.states[s],
                value: v,
            });
        }
        for (c, d) in model.disturbances.iter().enumerate() {
            let needed = (0..self.order)
                .filter(|&j| self.error_monomial[c * self.order + j].is_some())
                .count();
            if needed == 0 {
                continue;
            }
            if c >= est.channels() || needed > est.orders() {
                let available = if c < est.channels() { est.orders() } else { 0 };
                let slot = (0..self.barriers.len())
                    .find(|&b| self.needs[b][c] > available)
                    .unwrap_or(0);
                return Err(DeriveError::MissingOrder {
                    barrier: model.barriers[self.barriers[slot].0].name,
                    channel: d.name,
                    order: self.needs[slot][c].max(1) - 1,
                    available,
                });
            }
            for j in 0..needed {
                let (y, e) = (est.estimate(c, j), est.bound(c, j));
                if !y.is_finite() {
                    return Err(DeriveError::BadEstimate {
                        channel: d.name,
                        order: j,
                        what: "estimate",
                        value: y,
                    });
                }
                if !e.is_finite() || e < 0.0 {
                    return Err(DeriveError::BadEstimate {
                        channel: d.name,
                        order: j,
                        what: "bound",
                        value: e,
                    });
                }
            }
        }
        Ok(())
    }

    /// Expands `x(t)` once and fills the derivative table of every barrier.
    fn expand<Sys: System>(
        &mut self,
        sys: &Sys,
        x: &[f64],
        est: &Estimates,
    ) -> Result<(), DeriveError> {
        self.check_inputs(x, est)?;
        let model = self.model;
        let order = self.order;
        let (xs, fs, gs) = (&mut self.x, &mut self.f, &mut self.g);
        let (error_monomial, input_var) = (&self.error_monomial, &self.input_var);
        let (barriers, tables) = (&self.barriers, &mut self.tables);
        let table_len = (order + 1) * self.width;
        // Order 0 on plain numbers: x_1 = f(x) + g(x) u + d(0).
        sys.drift(x, &mut self.f0);
        sys.input_gain(x, &mut self.g0);
        let (f0, g0, input_monomial) = (&self.f0, &self.g0, &self.input_monomial);
        let poisoned = self.tape.record(|rec| {
            for (s, &v) in x.iter().enumerate() {
                xs[s] = rec.constant(v);
                if order >= 1 {
                    rec.add_coefficient(xs[s], 1, 0, f0[s]);
                }
            }
            if order >= 1 {
                for (e, &gv) in model.input_entries.iter().zip(g0.iter()) {
                    if let Some(mono) = input_monomial[e.input] {
                        rec.add_coefficient(xs[e.state], 1, mono, gv);
                    }
                }
                for (c, d) in model.disturbances.iter().enumerate() {
                    if let Some(m) = error_monomial[c * order] {
                        rec.add_coefficient(xs[d.state], 1, 0, est.estimate(c, 0));
                        rec.add_coefficient(xs[d.state], 1, m, 1.0);
                    }
                }
            }
            let mut factorial = 1.0;
            for k in 1..order {
                factorial *= k as f64;
                rec.set_active_order(k);
                let mark = rec.len();
                sys.drift(xs, fs);
                sys.input_gain(xs, gs);
                let inv = 1.0 / (k as f64 + 1.0);
                for s in 0..xs.len() {
                    rec.accumulate_shifted(xs[s], fs[s], k, 1, None, inv);
                }
                for (e, &gj) in model.input_entries.iter().zip(gs.iter()) {
                    if let Some(v) = input_var[e.input] {
                        rec.accumulate_shifted(xs[e.state], gj, k, 1, Some(v), inv);
                    }
                }
                for (c, d) in model.disturbances.iter().enumerate() {
                    if let Some(m) = error_monomial[c * order + k] {
                        let scale = inv / factorial;
                        rec.add_coefficient(xs[d.state], k + 1, 0, est.estimate(c, k) * scale);
                        rec.add_coefficient(xs[d.state], k + 1, m, scale);
                    }
                }
                rec.truncate(mark);
            }
            rec.set_active_order(order);
            for (slot, &(k, _)) in barriers.iter().enumerate() {
                let b = sys.barrier(k, xs);
                rec.derivative_table(b, &mut tables[slot * table_len..(slot + 1) * table_len]);
            }
            rec.poisoned()
        })?;
        if poisoned {
            return Err(DeriveError::NonFiniteTerm {
                barrier: model.barriers[self.barriers[0].0].name,
                order: 0,
                term: "b",
            });
        }
        let nv = self.vars.len();
        for (v, var) in self.vars.iter().enumerate() {
            if let Var::Error { channel, order } = *var {
                self.var_values[v] = est.bound(channel, order);
                self.var_values[nv + v] = -est.estimate(channel, order);
            }
        }
        Ok(())
    }

    /// Row `i` of the derivative table of the barrier in `slot`.
    fn row(&self, slot: usize, i: usize) -> &[f64] {
        let table_len = (self.order + 1) * self.width;
        let start = slot * table_len + i * self.width;
        &self.tables[start..start + self.width]
    }

    /// The split (7) and the bounds (19) of the barrier in `slot` from its table.
    fn split(&self, slot: usize, split: &mut Split) -> Result<(), DeriveError> {
        let (k, r) = self.barriers[slot];
        let name = self.model.barriers[k].name;
        let nv = self.vars.len();
        let scale_r = self
            .row(slot, r)
            .iter()
            .fold(0.0_f64, |m, v| m.max(v.abs()));
        split.b = self.row(slot, 0)[0];
        if !split.b.is_finite() {
            return Err(DeriveError::NonFiniteTerm {
                barrier: name,
                order: 0,
                term: "b",
            });
        }
        split.alpha[0] = split.b;
        split.beta_u.iter_mut().for_each(|v| *v = 0.0);
        for i in 1..=r {
            let (mut constant, mut alpha, mut gamma) = (0.0, 0.0, 0.0);
            let len = self.tape.basis().block_len(i);
            for (a, &c) in self.row(slot, i).iter().enumerate().take(len) {
                match self.kinds[a] {
                    Kind::Constant => {
                        constant += c;
                        alpha += c;
                    }
                    Kind::Error(s, e) => {
                        let (mut eps_pow, mut y_pow) = (1.0, 1.0);
                        for &(v, p) in &self.factors[s..e] {
                            eps_pow *= self.var_values[v].powi(p);
                            y_pow *= self.var_values[nv + v].powi(p);
                        }
                        gamma += c.abs() * eps_pow;
                        alpha += c * y_pow;
                    }
                    Kind::Input(j) | Kind::Mixed { input: j, .. } if i < r && c != 0.0 => {
                        return Err(DeriveError::InputBelowRelativeDegree {
                            barrier: name,
                            order: i,
                            input: self.model.inputs[j],
                            relative_degree: r,
                        });
                    }
                    Kind::Input(j) if i == r => split.beta_u[j] = c,
                    Kind::Mixed {
                        input,
                        channel,
                        order,
                    } if i == r && c.abs() > 1e-10 * scale_r.max(1e-300) => {
                        return Err(DeriveError::InputGainDependsOnDisturbance {
                            barrier: name,
                            order: i,
                            input: self.model.inputs[input],
                            channel: self.model.disturbances[channel].name,
                            derivative: order,
                        });
                    }
                    Kind::Input(_) | Kind::Mixed { .. } => {}
                }
            }
            split.alpha[i] = alpha;
            split.beta[i] = constant - alpha;
            split.gamma[i] = gamma;
            for (term, v) in [
                ("alpha", alpha),
                ("beta", constant - alpha),
                ("Gamma", gamma),
            ] {
                if !v.is_finite() {
                    return Err(DeriveError::NonFiniteTerm {
                        barrier: name,
                        order: i,
                        term,
                    });
                }
            }
        }
        if split.beta_u.iter().any(|v| !v.is_finite()) {
            return Err(DeriveError::NonFiniteTerm {
                barrier: name,
                order: r,
                term: "beta_u",
            });
        }
        Ok(())
    }

    /// Degree in `y` of `beta_i`, `i = 1..=r`, for the barrier in `slot` (coefficients
    /// below `1e-12` of the row's largest are taken as zero); `None` if not finite.
    fn beta_degrees(&self, slot: usize) -> Option<Vec<usize>> {
        let r = self.barriers[slot].1;
        let mut degrees = Vec::with_capacity(r);
        for i in 1..=r {
            let row = self.row(slot, i);
            if row.iter().any(|v| !v.is_finite()) {
                return None;
            }
            let scale = row.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            let mut deg = 0;
            for (a, &c) in row.iter().enumerate() {
                if let Kind::Error(s, e) = self.kinds[a] {
                    if c.abs() > 1e-12 * scale {
                        let d: i32 = self.factors[s..e].iter().map(|&(_, p)| p).sum();
                        deg = deg.max(d as usize);
                    }
                }
            }
            degrees.push(deg);
        }
        Some(degrees)
    }
}

/// BFS distances from the barrier's reads through the dependency graph.
fn distances(model: &Model, index: usize) -> Vec<Option<usize>> {
    let n = model.state_dim();
    let mut dist = vec![None; n];
    let mut frontier: Vec<usize> = Vec::new();
    for &s in model.barriers[index].reads {
        if s < n && dist[s].is_none() {
            dist[s] = Some(0);
            frontier.push(s);
        }
    }
    let mut level = 0;
    while !frontier.is_empty() {
        level += 1;
        let mut next = Vec::new();
        for &s in &frontier {
            let drift = model.drift_reads.get(s).copied().unwrap_or(&[]);
            let gains = model
                .input_entries
                .iter()
                .filter(|e| e.state == s)
                .flat_map(|e| e.reads.iter());
            for &t in drift.iter().chain(gains) {
                if t < n && dist[t].is_none() {
                    dist[t] = Some(level);
                    next.push(t);
                }
            }
        }
        frontier = next;
    }
    dist
}

fn validate(model: &Model) -> Result<(), DeriveError> {
    let n = model.state_dim();
    let bad = |what: String| DeriveError::InvalidModel {
        model: model.name,
        what,
    };
    if n == 0 {
        return Err(bad("no states".into()));
    }
    if model.drift_reads.len() != n {
        return Err(bad(format!(
            "drift_reads has {} entries for {n} states",
            model.drift_reads.len()
        )));
    }
    let in_range = |list: &[usize]| list.iter().all(|&s| s < n);
    if !model.drift_reads.iter().all(|r| in_range(r)) {
        return Err(bad("a drift reads a state index out of range".into()));
    }
    for e in model.input_entries {
        if e.state >= n || e.input >= model.input_dim() || !in_range(e.reads) {
            return Err(bad(format!(
                "input entry ({}, {}) is out of range",
                e.state, e.input
            )));
        }
    }
    for d in model.disturbances {
        if d.state >= n {
            return Err(bad(format!(
                "disturbance `{}` enters state {} out of range",
                d.name, d.state
            )));
        }
    }
    for b in model.barriers {
        if !in_range(b.reads) {
            return Err(bad(format!(
                "barrier `{}` reads a state out of range",
                b.name
            )));
        }
    }
    Ok(())
}

fn analyse(model: &Model, index: usize) -> Result<BarrierStructure, DeriveError> {
    validate(model)?;
    let decl = model
        .barriers
        .get(index)
        .ok_or(DeriveError::NoSuchBarrier {
            model: model.name,
            index,
            count: model.barriers.len(),
        })?;
    let dist = distances(model, index);
    let r = model
        .input_entries
        .iter()
        .filter_map(|e| dist[e.state])
        .min()
        .map(|d| d + 1)
        .ok_or(DeriveError::Unreachable { barrier: decl.name })?;
    if r > MAX_ORDER {
        return Err(DeriveError::OrderTooHigh {
            barrier: decl.name,
            order: r,
            max: MAX_ORDER,
        });
    }
    let mut inputs: Vec<usize> = model
        .input_entries
        .iter()
        .filter(|e| dist[e.state] == Some(r - 1))
        .map(|e| e.input)
        .collect();
    inputs.sort_unstable();
    inputs.dedup();
    let rd = model
        .disturbances
        .iter()
        .filter_map(|d| dist[d.state])
        .min()
        .map(|d| d + 1);
    Ok(BarrierStructure {
        name: decl.name,
        index,
        relative_degree: r,
        disturbance_relative_degree: rd,
        disturbance_orders: vec![0; model.disturbances.len()],
        inputs,
        beta_degrees: vec![None; r],
        channel_names: model.disturbances.iter().map(|d| d.name).collect(),
        input_names: model.inputs.to_vec(),
    })
}

/// The derivation engines of every barrier of a system.
///
/// ```
/// use drcbf_core::derive::Derivation;
/// use drcbf_core::estimate::Estimates;
/// use drcbf_core::{BarrierDecl, Disturbance, InputEntry, Model, Scalar, System};
///
/// /// A double integrator `p'' = u` with a disturbance on `p'`, and the barrier `1 - p`.
/// struct Cart;
/// impl System for Cart {
///     const MODEL: Model = Model {
///         name: "Cart",
///         states: &["p", "v"],
///         inputs: &["u"],
///         parameters: &[],
///         disturbances: &[Disturbance { name: "w", state: 1 }],
///         drift_reads: &[&[1], &[]],
///         input_entries: &[InputEntry { state: 1, input: 0, reads: &[] }],
///         barriers: &[BarrierDecl { name: "wall", reads: &[0] }],
///         lyapunov_reads: None,
///     };
///     fn drift<S: Scalar>(&self, x: &[S], f: &mut [S]) {
///         f[0] = x[1];
///         f[1] = x[0].constant(0.0);
///     }
///     fn input_gain<S: Scalar>(&self, x: &[S], g: &mut [S]) {
///         g[0] = x[0].constant(1.0);
///     }
///     fn barrier<S: Scalar>(&self, _: usize, x: &[S]) -> S {
///         x[0].constant(1.0) - x[0]
///     }
/// }
///
/// let mut derivation = Derivation::new(&Cart).unwrap();
/// assert_eq!(derivation.structure(0).relative_degree, 2);
/// let mut est = Estimates::new(1, 1);
/// est.set(0, 0, 0.3, 0.1); // w_hat = 0.3, |w - w_hat| <= 0.1
/// let split = derivation.evaluate(&Cart, 0, &[0.2, 0.5], &est).unwrap();
/// // b'' = -(u + w): alpha_2 = 0, beta_2 = -0.3, beta_u = [-1], Gamma_2 = 0.1
/// assert_eq!(split.beta_u, vec![-1.0]);
/// assert!((split.beta[2] + 0.3).abs() < 1e-15 && (split.gamma[2] - 0.1).abs() < 1e-15);
/// assert_eq!(split.alpha[1], -0.5);
/// ```
pub struct Derivation<Sys> {
    structures: Vec<BarrierStructure>,
    engine: Option<Engine>,
    splits: Vec<Split>,
    _system: PhantomData<fn(&Sys)>,
}

impl<Sys> fmt::Debug for Derivation<Sys> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Derivation")
            .field("structures", &self.structures)
            .field("splits", &self.splits)
            .finish()
    }
}

impl<Sys: System> Derivation<Sys> {
    /// Analyses every barrier of the system and builds the shared expansion.
    ///
    /// Fails if a barrier is unreachable by the inputs or the model data is inconsistent.
    /// Evaluates once at a generic point to size the tape and to find the degree of each
    /// `beta_i`, so later evaluations allocate nothing.
    pub fn new(sys: &Sys) -> Result<Self, DeriveError> {
        let model = Sys::MODEL;
        validate(&model)?;
        let mut structures = Vec::with_capacity(model.barriers.len());
        for k in 0..model.barriers.len() {
            structures.push(analyse(&model, k)?);
        }
        let splits = structures
            .iter()
            .map(|st| Split::new(st.relative_degree, model.input_dim()))
            .collect();
        let engine = if structures.is_empty() {
            None
        } else {
            let list = structures
                .iter()
                .map(|st| (st.index, st.relative_degree))
                .collect();
            let mut engine = Engine::new(model, list)?;
            for (st, needs) in structures.iter_mut().zip(&engine.needs) {
                st.disturbance_orders = needs.clone();
            }
            let degrees = generic_degrees(&mut engine, sys);
            for (st, d) in structures.iter_mut().zip(degrees) {
                st.beta_degrees = d;
            }
            Some(engine)
        };
        Ok(Derivation {
            structures,
            engine,
            splits,
            _system: PhantomData,
        })
    }

    /// Number of barriers.
    pub fn len(&self) -> usize {
        self.structures.len()
    }

    /// Whether the system declares no barrier.
    pub fn is_empty(&self) -> bool {
        self.structures.is_empty()
    }

    /// The structure of barrier `k`.
    ///
    /// # Panics
    /// If `k` is out of range.
    pub fn structure(&self, k: usize) -> &BarrierStructure {
        &self.structures[k]
    }

    /// The structures of every barrier.
    pub fn structures(&self) -> &[BarrierStructure] {
        &self.structures
    }

    /// The number of derivative orders of each disturbance channel that some barrier
    /// needs (what a source of disturbance information must provide).
    pub fn required_orders(&self) -> Vec<usize> {
        (0..Sys::MODEL.disturbances.len())
            .map(|c| {
                self.structures
                    .iter()
                    .map(|st| st.disturbance_orders[c])
                    .max()
                    .unwrap_or(0)
            })
            .collect()
    }

    /// The largest relative degree of all barriers.
    pub fn max_relative_degree(&self) -> usize {
        self.structures
            .iter()
            .map(|st| st.relative_degree)
            .max()
            .unwrap_or(0)
    }

    /// The splits of every barrier at state `x` with disturbance information `est`,
    /// from one shared Taylor expansion.
    pub fn evaluate_all(
        &mut self,
        sys: &Sys,
        x: &[f64],
        est: &Estimates,
    ) -> Result<&[Split], DeriveError> {
        if let Some(engine) = self.engine.as_mut() {
            engine.expand(sys, x, est)?;
            for (slot, split) in self.splits.iter_mut().enumerate() {
                engine.split(slot, split)?;
            }
        }
        Ok(&self.splits)
    }

    /// The split of barrier `k` (computed with all others: the expansion is shared).
    pub fn evaluate(
        &mut self,
        sys: &Sys,
        k: usize,
        x: &[f64],
        est: &Estimates,
    ) -> Result<&Split, DeriveError> {
        if k >= self.structures.len() {
            return Err(DeriveError::NoSuchBarrier {
                model: Sys::MODEL.name,
                index: k,
                count: self.structures.len(),
            });
        }
        Ok(&self.evaluate_all(sys, x, est)?[k])
    }

    /// The split of barrier `k` from the last successful evaluation.
    pub fn split(&self, k: usize) -> Option<&Split> {
        self.splits.get(k)
    }

    /// Checks that some input acts on barrier `k` at state `x`: `|beta_u| > tol`.
    ///
    /// If `beta_u` vanishes, looks one order higher: if the input appears there multiplied
    /// by a disturbance, reports [`DeriveError::DisturbanceChangesRelativeDegree`],
    /// otherwise [`DeriveError::VanishingInputGain`]. This diagnosis builds a second
    /// expansion and allocates; it is meant for set-up checks, not for the control loop.
    pub fn require_input_authority(
        &mut self,
        sys: &Sys,
        k: usize,
        x: &[f64],
        est: &Estimates,
        tol: f64,
    ) -> Result<(), DeriveError> {
        let norm = self.evaluate(sys, k, x, est)?.input_gain_norm();
        if norm > tol {
            return Ok(());
        }
        let r = self.structures[k].relative_degree;
        let name = self.structures[k].name;
        let n = r + 1;
        let mut probe = Engine::new(Sys::MODEL, vec![(k, n)])?;
        let mut wide = Estimates::new(Sys::MODEL.disturbances.len(), n);
        for c in 0..wide.channels() {
            for j in 0..n {
                wide.set(c, j, est.estimate(c, j), est.bound(c, j));
            }
        }
        probe.expand(sys, x, &wide)?;
        let row = probe.row(0, n);
        let scale = row.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        for (a, &c) in row.iter().enumerate() {
            if let Kind::Mixed {
                input,
                channel,
                order,
            } = probe.kinds[a]
            {
                if c.abs() > 1e-10 * scale.max(1e-300) {
                    return Err(DeriveError::DisturbanceChangesRelativeDegree {
                        barrier: name,
                        order: r,
                        next: n,
                        input: Sys::MODEL.inputs[input],
                        channel: Sys::MODEL.disturbances[channel].name,
                        derivative: order,
                    });
                }
            }
        }
        Err(DeriveError::VanishingInputGain {
            barrier: name,
            order: r,
            norm,
        })
    }
}

/// Degrees of every `beta_i` at a deterministic generic point (the first of a few that
/// lies inside the domain of the declared functions).
fn generic_degrees<Sys: System>(engine: &mut Engine, sys: &Sys) -> Vec<Vec<Option<usize>>> {
    let model = Sys::MODEL;
    let n = model.state_dim();
    let mut est = Estimates::new(model.disturbances.len(), engine.order.max(1));
    for c in 0..est.channels() {
        for j in 0..est.orders() {
            est.set(c, j, 0.31 + 0.17 * (c + 2 * j) as f64, 1.0);
        }
    }
    let slots = engine.barriers.len();
    let mut found: Vec<Option<Vec<usize>>> = vec![None; slots];
    for attempt in 0..4 {
        let x: Vec<f64> = (0..n)
            .map(|s| {
                let u = ((s * 7 + attempt * 3) % 11) as f64 / 11.0;
                (0.45 + 0.8 * u) * if attempt % 2 == 1 { 0.1 } else { 1.0 }
            })
            .collect();
        if engine.expand(sys, &x, &est).is_ok() {
            for (slot, f) in found.iter_mut().enumerate() {
                if f.is_none() {
                    *f = engine.beta_degrees(slot);
                }
            }
        }
        if found.iter().all(Option::is_some) {
            break;
        }
    }
    found
        .into_iter()
        .zip(&engine.barriers)
        .map(|(f, &(_, r))| match f {
            Some(d) => d.into_iter().map(Some).collect(),
            None => vec![None; r],
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::{BarrierDecl, Disturbance, InputEntry, Scalar};
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    /// The UAV of DESIGN §3 with the four box barriers and the circular obstacle of (6).
    struct Uav {
        va: f64,
        xb: f64,
        yb: f64,
        xo: f64,
        yo: f64,
        ro: f64,
    }

    const UAV: Uav = Uav {
        va: 15.0,
        xb: 230.0,
        yb: 40.0,
        xo: 10.0,
        yo: -5.0,
        ro: 8.0,
    };

    impl System for Uav {
        const MODEL: Model = Model {
            name: "Uav",
            states: &["px", "py", "psi", "theta", "theta_dot"],
            inputs: &["u_psi", "u_theta"],
            parameters: &[],
            disturbances: &[
                Disturbance {
                    name: "wx",
                    state: 0,
                },
                Disturbance {
                    name: "wy",
                    state: 1,
                },
            ],
            drift_reads: &[&[2], &[2], &[], &[4], &[]],
            input_entries: &[
                InputEntry {
                    state: 2,
                    input: 0,
                    reads: &[],
                },
                InputEntry {
                    state: 4,
                    input: 1,
                    reads: &[],
                },
            ],
            barriers: &[
                BarrierDecl {
                    name: "x_low",
                    reads: &[0],
                },
                BarrierDecl {
                    name: "x_high",
                    reads: &[0],
                },
                BarrierDecl {
                    name: "y_low",
                    reads: &[1],
                },
                BarrierDecl {
                    name: "y_high",
                    reads: &[1],
                },
                BarrierDecl {
                    name: "obstacle",
                    reads: &[0, 1],
                },
            ],
            lyapunov_reads: None,
        };
        fn drift<S: Scalar>(&self, x: &[S], f: &mut [S]) {
            let va = x[0].constant(self.va);
            f[0] = va * x[2].cos();
            f[1] = va * x[2].sin();
            f[2] = x[0].constant(0.0);
            f[3] = x[4];
            f[4] = x[0].constant(0.0);
        }
        fn input_gain<S: Scalar>(&self, x: &[S], g: &mut [S]) {
            g[0] = x[0].constant(1.0);
            g[1] = x[0].constant(1.0);
        }
        fn barrier<S: Scalar>(&self, index: usize, x: &[S]) -> S {
            let c = |v| x[0].constant(v);
            match index {
                0 => c(self.xb) + x[0],
                1 => c(self.xb) - x[0],
                2 => c(self.yb) + x[1],
                3 => c(self.yb) - x[1],
                _ => {
                    let dx = x[0] - c(self.xo);
                    let dy = x[1] - c(self.yo);
                    dx * dx + dy * dy - c(self.ro * self.ro)
                }
            }
        }
    }

    fn uav_estimates(y: [f64; 4], eps: [f64; 4]) -> Estimates {
        let mut est = Estimates::new(2, 2);
        est.set(0, 0, y[0], eps[0]);
        est.set(0, 1, y[1], eps[1]);
        est.set(1, 0, y[2], eps[2]);
        est.set(1, 1, y[3], eps[3]);
        est
    }

    #[test]
    fn uav_box_barriers_match_hand_worked_forms() {
        let mut d = Derivation::new(&UAV).unwrap();
        let x: [f64; 5] = [-120.0, 12.0, 0.4, 3.0, 0.2];
        let (y, eps) = ([1.5, -0.7, 2.5, 0.3], [0.2, 0.9, 0.4, 1.1]);
        let est = uav_estimates(y, eps);
        let (s, c) = x[2].sin_cos();
        let va = UAV.va;
        // (sign, position, channel): b = xb + sign * p
        let cases = [
            (1.0, x[0], 0, UAV.xb, c, -s),
            (-1.0, x[0], 0, UAV.xb, c, -s),
            (1.0, x[1], 1, UAV.yb, s, c),
            (-1.0, x[1], 1, UAV.yb, s, c),
        ];
        for (k, (sign, p, ch, bound, trig, dtrig)) in cases.into_iter().enumerate() {
            let st = d.structure(k).clone();
            assert_eq!(st.relative_degree, 2);
            assert_eq!(st.disturbance_relative_degree, Some(1));
            assert_eq!(st.inputs, vec![0]);
            assert_eq!(st.beta_degrees, vec![Some(1), Some(1)]);
            let split = d.evaluate(&UAV, k, &x, &est).unwrap();
            assert_relative_eq!(split.b, bound + sign * p);
            assert_relative_eq!(split.alpha[1], sign * va * trig, epsilon = 1e-12);
            assert_relative_eq!(split.beta[1], sign * y[2 * ch], epsilon = 1e-12);
            assert_relative_eq!(split.alpha[2], 0.0, epsilon = 1e-12);
            assert_relative_eq!(split.beta[2], sign * y[2 * ch + 1], epsilon = 1e-12);
            assert_relative_eq!(split.beta_u[0], sign * va * dtrig, epsilon = 1e-12);
            assert_eq!(split.beta_u[1], 0.0);
            // (30): mu = k1 eps_0 + eps_1 comes from Gamma_1 = eps_0, Gamma_2 = eps_1.
            assert_relative_eq!(split.gamma[1], eps[2 * ch], epsilon = 1e-12);
            assert_relative_eq!(split.gamma[2], eps[2 * ch + 1], epsilon = 1e-12);
        }
        let text = d.structure(0).to_string();
        assert_eq!(
            text,
            "barrier `x_low`: r = 2, r_D = 1; inputs at order r: u_psi; needs wx, wx'; deg beta_i in y: beta_1:1 beta_2:1"
        );
    }

    /// beta_2 of the circular obstacle (6) and its Gamma bound, worked by hand.
    fn obstacle_closed_form(x: &[f64; 5], y: [f64; 4], eps: [f64; 4]) -> (f64, f64, f64, f64, f64) {
        let (s, c) = x[2].sin_cos();
        let va = UAV.va;
        let (dx, dy) = (x[0] - UAV.xo, x[1] - UAV.yo);
        let [wx, wx1, wy, wy1] = y;
        let alpha1 = 2.0 * va * (dx * c + dy * s);
        let alpha2 = 2.0 * va * va;
        let beta2 = 4.0 * va * (wx * c + wy * s)
            + 2.0 * wx * wx
            + 2.0 * wy * wy
            + 2.0 * dx * wx1
            + 2.0 * dy * wy1;
        let gamma2 = (4.0 * va * c + 4.0 * wx).abs() * eps[0]
            + 2.0 * eps[0] * eps[0]
            + (4.0 * va * s + 4.0 * wy).abs() * eps[2]
            + 2.0 * eps[2] * eps[2]
            + 2.0 * dx.abs() * eps[1]
            + 2.0 * dy.abs() * eps[3];
        let beta_u = 2.0 * va * (dy * c - dx * s);
        (alpha1, alpha2, beta2, gamma2, beta_u)
    }

    #[test]
    fn circular_obstacle_matches_equation_6() {
        let mut d = Derivation::new(&UAV).unwrap();
        let st = d.structure(4).clone();
        assert_eq!(st.relative_degree, 2);
        assert_eq!(st.beta_degrees, vec![Some(1), Some(2)]);
        assert_eq!(st.disturbance_orders, vec![2, 2]);
        let x = [3.0, 7.0, -0.8, 1.0, 0.0];
        let (y, eps) = ([1.2, -0.4, -2.0, 0.6], [0.3, 0.5, 0.2, 0.7]);
        let split = d.evaluate(&UAV, 4, &x, &uav_estimates(y, eps)).unwrap();
        let (alpha1, alpha2, beta2, gamma2, beta_u) = obstacle_closed_form(&x, y, eps);
        let (dx, dy) = (x[0] - UAV.xo, x[1] - UAV.yo);
        assert_relative_eq!(split.alpha[1], alpha1, epsilon = 1e-10);
        assert_relative_eq!(
            split.beta[1],
            2.0 * dx * y[0] + 2.0 * dy * y[2],
            epsilon = 1e-10
        );
        assert_relative_eq!(
            split.gamma[1],
            2.0 * dx.abs() * eps[0] + 2.0 * dy.abs() * eps[2],
            epsilon = 1e-10
        );
        assert_relative_eq!(split.alpha[2], alpha2, epsilon = 1e-10);
        assert_relative_eq!(split.beta[2], beta2, epsilon = 1e-10);
        assert_relative_eq!(split.gamma[2], gamma2, epsilon = 1e-10);
        assert_relative_eq!(split.beta_u[0], beta_u, epsilon = 1e-10);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Gamma_i bounds |beta_i(y) - beta_i(y_hat)| over the box, with equality at a
        /// vertex where beta_i is linear in y (the box barriers).
        #[test]
        fn gamma_bounds_the_estimation_error(
            px in -200.0..200.0f64, py in -35.0..35.0f64, psi in -3.1..3.1f64,
            y in proptest::array::uniform4(-3.0..3.0f64),
            eps in proptest::array::uniform4(0.0..2.0f64),
            t in proptest::array::uniform4(-1.0..1.0f64),
        ) {
            let mut d = Derivation::new(&UAV).unwrap();
            let x = [px, py, psi, 0.0, 0.0];
            let hat = uav_estimates(y, eps);
            let truth: [f64; 4] = core::array::from_fn(|i| y[i] + t[i] * eps[i]);
            let exact = uav_estimates(truth, [0.0; 4]);
            for k in 0..5 {
                let at_hat = d.evaluate(&UAV, k, &x, &hat).unwrap().clone();
                let at_truth = d.evaluate(&UAV, k, &x, &exact).unwrap().clone();
                for i in 1..=2 {
                    // alpha does not depend on the estimates.
                    prop_assert!((at_hat.alpha[i] - at_truth.alpha[i]).abs() <= 1e-9 * (1.0 + at_hat.alpha[i].abs()));
                    let err = (at_truth.beta[i] - at_hat.beta[i]).abs();
                    prop_assert!(err <= at_hat.gamma[i] * (1.0 + 1e-12) + 1e-9, "barrier {k} order {i}: {err} > {}", at_hat.gamma[i]);
                }
            }
            // Attained at the vertex t = sign of the coefficients for the linear barriers.
            let vertex = uav_estimates([y[0] + eps[0], y[1] + eps[1], y[2], y[3]], [0.0; 4]);
            let at_hat = d.evaluate(&UAV, 0, &x, &hat).unwrap().clone();
            let at_vertex = d.evaluate(&UAV, 0, &x, &vertex).unwrap().clone();
            for i in 1..=2 {
                prop_assert!(((at_vertex.beta[i] - at_hat.beta[i]).abs() - at_hat.gamma[i]).abs() < 1e-9);
            }
        }
    }

    /// A chain `x_k' = x_{k+1} + sin(x_k) / 2`, `x_r' = u`, disturbance on `x_1`,
    /// barrier `b = x_1` of relative degree `r`.
    struct Chain<const R: usize>;

    const fn chain_reads<const R: usize>() -> [&'static [usize]; 6] {
        [&[0, 1], &[1, 2], &[2, 3], &[3, 4], &[4, 5], &[5]]
    }

    impl<const R: usize> System for Chain<R> {
        const MODEL: Model = Model {
            name: "Chain",
            states: &["x1", "x2", "x3", "x4", "x5", "x6"],
            inputs: &["u"],
            parameters: &[],
            disturbances: &[Disturbance {
                name: "d",
                state: 0,
            }],
            drift_reads: &chain_reads::<R>(),
            input_entries: &[InputEntry {
                state: R - 1,
                input: 0,
                reads: &[],
            }],
            barriers: &[BarrierDecl {
                name: "b",
                reads: &[0],
            }],
            lyapunov_reads: None,
        };
        fn drift<S: Scalar>(&self, x: &[S], f: &mut [S]) {
            let half = x[0].constant(0.5);
            for k in 0..6 {
                let next = if k + 1 < R {
                    x[k + 1]
                } else {
                    x[0].constant(0.0)
                };
                f[k] = next + half * x[k].sin();
            }
        }
        fn input_gain<S: Scalar>(&self, x: &[S], g: &mut [S]) {
            g[0] = x[0].constant(1.0) + x[0].constant(0.0) * x[0];
        }
        fn barrier<S: Scalar>(&self, _: usize, x: &[S]) -> S {
            x[0]
        }
    }

    fn chain_case<const R: usize>() {
        let mut d = Derivation::new(&Chain::<R>).unwrap();
        let st = d.structure(0).clone();
        assert_eq!(st.relative_degree, R);
        assert_eq!(st.disturbance_relative_degree, Some(1));
        assert_eq!(st.disturbance_orders, vec![R]);
        let x = [0.3, -0.2, 0.5, 0.1, -0.4, 0.2];
        let mut est = Estimates::new(1, R);
        for j in 0..R {
            est.set(0, j, 0.1 * (j as f64 + 1.0), 0.01);
        }
        let split = d.evaluate(&Chain::<R>, 0, &x, &est).unwrap().clone();
        assert_eq!(split.relative_degree(), R);
        assert_relative_eq!(split.beta_u[0], 1.0, epsilon = 1e-12);
        // Independent route: the same Taylor recursion written out on f64 series
        // (coefficient lists) with the disturbance known exactly and u = 0.
        let mut xs = vec![vec![0.0; R + 1]; 6];
        for s in 0..6 {
            xs[s][0] = x[s];
        }
        let mut fact = 1.0;
        for k in 0..R {
            if k > 0 {
                fact *= k as f64;
            }
            for s in 0..6 {
                let sin_k = series_sin(&xs[s], k);
                let next = if s + 1 < R { xs[s + 1][k] } else { 0.0 };
                let d = if s == 0 {
                    est.estimate(0, k) / fact
                } else {
                    0.0
                };
                xs[s][k + 1] = (next + 0.5 * sin_k + d) / (k as f64 + 1.0);
            }
        }
        let mut fact = 1.0;
        for i in 1..=R {
            fact *= i as f64;
            assert_relative_eq!(
                split.derivative(i),
                fact * xs[0][i],
                epsilon = 1e-10,
                max_relative = 1e-10
            );
            assert!(split.gamma[i] > 0.0);
        }
    }

    /// Coefficient `k` of `sin(a(t))` for a series `a` (known up to `k`).
    fn series_sin(a: &[f64], k: usize) -> f64 {
        // s' = c a', c' = -s a' with s_0 = sin a_0, c_0 = cos a_0.
        let n = k + 1;
        let mut s = vec![0.0; n];
        let mut c = vec![0.0; n];
        s[0] = a[0].sin();
        c[0] = a[0].cos();
        for m in 1..n {
            let mut ss = 0.0;
            let mut cc = 0.0;
            for j in 1..=m {
                ss += j as f64 * a[j] * c[m - j];
                cc -= j as f64 * a[j] * s[m - j];
            }
            s[m] = ss / m as f64;
            c[m] = cc / m as f64;
        }
        s[k]
    }

    #[test]
    fn chains_of_relative_degree_one_to_six() {
        chain_case::<1>();
        chain_case::<2>();
        chain_case::<3>();
        chain_case::<4>();
        chain_case::<5>();
        chain_case::<6>();
    }

    /// `x1' = -x2 u + d1, x2' = x1 u + d2, x3' = x1^2 + x2^2`, barrier `x3`: the input
    /// cancels at the structural order 2 and reappears at order 3 multiplied by `d`.
    struct Rotor;

    impl System for Rotor {
        const MODEL: Model = Model {
            name: "Rotor",
            states: &["x1", "x2", "x3"],
            inputs: &["u"],
            parameters: &[],
            disturbances: &[
                Disturbance {
                    name: "d1",
                    state: 0,
                },
                Disturbance {
                    name: "d2",
                    state: 1,
                },
            ],
            drift_reads: &[&[], &[], &[0, 1]],
            input_entries: &[
                InputEntry {
                    state: 0,
                    input: 0,
                    reads: &[1],
                },
                InputEntry {
                    state: 1,
                    input: 0,
                    reads: &[0],
                },
            ],
            barriers: &[BarrierDecl {
                name: "level",
                reads: &[2],
            }],
            lyapunov_reads: None,
        };
        fn drift<S: Scalar>(&self, x: &[S], f: &mut [S]) {
            f[0] = x[0].constant(0.0);
            f[1] = x[0].constant(0.0);
            f[2] = x[0] * x[0] + x[1] * x[1];
        }
        fn input_gain<S: Scalar>(&self, x: &[S], g: &mut [S]) {
            g[0] = -x[1];
            g[1] = x[0];
        }
        fn barrier<S: Scalar>(&self, _: usize, x: &[S]) -> S {
            x[2]
        }
    }

    #[test]
    fn disturbance_that_changes_the_relative_degree_is_refused() {
        let mut d = Derivation::new(&Rotor).unwrap();
        assert_eq!(d.structure(0).relative_degree, 2);
        let mut est = Estimates::new(2, 2);
        est.set(0, 0, 0.4, 0.1);
        est.set(1, 0, -0.2, 0.1);
        let x = [0.7, -0.3, 1.0];
        let split = d.evaluate(&Rotor, 0, &x, &est).unwrap();
        assert!(split.input_gain_norm() < 1e-12);
        let err = d
            .require_input_authority(&Rotor, 0, &x, &est, 1e-9)
            .unwrap_err();
        assert!(
            matches!(
                err,
                DeriveError::DisturbanceChangesRelativeDegree {
                    barrier: "level",
                    order: 2,
                    next: 3,
                    input: "u",
                    derivative: 0,
                    ..
                }
            ),
            "{err}"
        );
        // The UAV x barrier at psi = 0 has a vanishing beta_u but no disturbance coupling.
        let mut du = Derivation::new(&UAV).unwrap();
        let err = du
            .require_input_authority(
                &UAV,
                0,
                &[0.0, 0.0, 0.0, 0.0, 0.0],
                &uav_estimates([0.0; 4], [0.0; 4]),
                1e-9,
            )
            .unwrap_err();
        assert!(
            matches!(
                err,
                DeriveError::VanishingInputGain {
                    barrier: "x_low",
                    order: 2,
                    ..
                }
            ),
            "{err}"
        );
        assert!(
            du.require_input_authority(
                &UAV,
                0,
                &[0.0, 0.0, 0.5, 0.0, 0.0],
                &uav_estimates([0.0; 4], [0.0; 4]),
                1e-9
            )
            .is_ok()
        );
    }

    #[test]
    fn bad_inputs_give_typed_errors() {
        let mut d = Derivation::new(&UAV).unwrap();
        let est = uav_estimates([0.0; 4], [0.0; 4]);
        let err = d
            .evaluate(&UAV, 0, &[0.0, f64::NAN, 0.0, 0.0, 0.0], &est)
            .unwrap_err();
        assert_eq!(err.to_string(), "state `py` is not finite (NaN)");
        let err = d.evaluate(&UAV, 0, &[0.0; 4], &est).unwrap_err();
        assert!(matches!(
            err,
            DeriveError::StateDimension {
                got: 4,
                want: 5,
                ..
            }
        ));
        let err = d.evaluate(&UAV, 9, &[0.0; 5], &est).unwrap_err();
        assert!(matches!(err, DeriveError::NoSuchBarrier { index: 9, .. }));
        let short = Estimates::new(2, 1);
        let err = d.evaluate(&UAV, 0, &[0.0; 5], &short).unwrap_err();
        assert_eq!(
            err.to_string(),
            "barrier `x_low` needs derivative order 1 of disturbance `wx`, the estimates hold orders below 1"
        );
        let mut bad = uav_estimates([0.0; 4], [0.0; 4]);
        bad.set(1, 1, 0.0, -1.0);
        let err = d.evaluate(&UAV, 2, &[0.0; 5], &bad).unwrap_err();
        assert_eq!(
            err.to_string(),
            "disturbance `wy`, derivative order 1: bound is -1"
        );
    }

    #[test]
    fn unreachable_barrier_is_refused() {
        struct Stuck;
        impl System for Stuck {
            const MODEL: Model = Model {
                name: "Stuck",
                states: &["a", "b"],
                inputs: &["u"],
                parameters: &[],
                disturbances: &[],
                drift_reads: &[&[0], &[]],
                input_entries: &[InputEntry {
                    state: 1,
                    input: 0,
                    reads: &[],
                }],
                barriers: &[BarrierDecl {
                    name: "a_pos",
                    reads: &[0],
                }],
                lyapunov_reads: None,
            };
            fn drift<S: Scalar>(&self, x: &[S], f: &mut [S]) {
                f[0] = -x[0];
                f[1] = x[0].constant(0.0);
            }
            fn input_gain<S: Scalar>(&self, x: &[S], g: &mut [S]) {
                g[0] = x[0].constant(1.0);
            }
            fn barrier<S: Scalar>(&self, _: usize, x: &[S]) -> S {
                x[0]
            }
        }
        let err = Derivation::new(&Stuck).unwrap_err();
        assert_eq!(err, DeriveError::Unreachable { barrier: "a_pos" });
    }
}
