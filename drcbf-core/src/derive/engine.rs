//! The shared Taylor expansion of `x(t)` behind the split (7) and the bounds (19).
//!
//! One [`Engine`] holds the jet ring of [`crate::derive::taylor`] over the union of the
//! variables a set of barriers needs (the inputs that reach them and the estimation errors
//! `e_{c,j}` of the disturbance derivatives they read by their order), expands
//!
//! ```text
//! x_{k+1} = [f(x(t)) + g(x(t)) u + d(t)]_k / (k + 1),   d_c(t) = sum_j (y_hat_{c,j} + e_{c,j}) t^j / j!
//! ```
//!
//! once per state and keeps, per barrier, the table of the coefficients of `b^(i)` as a
//! polynomial in `(e, u)`, `i = 0..=order` (DESIGN §2.2). Reading the split off a table is
//! [`crate::derive::Split`]'s business, finding the orders [`crate::derive::structure`]'s.

use crate::derive::error::{DeriveError, EvaluationError, StructureError};
use crate::derive::structure::distances;
use crate::derive::taylor::{Basis, Jet, MAX_ORDER, Tape, Variable};
use crate::estimate::Estimates;
use crate::model::scalar::all_finite;
use crate::{Model, System};

/// A variable of the ring.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Var {
    Error { channel: usize, order: usize },
    Input(usize),
}

/// What a monomial of the ring is made of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Kind {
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
pub(super) struct Engine {
    pub(super) model: Model,
    pub(super) order: usize,
    /// The barriers expanded and the order each needs.
    pub(super) barriers: Vec<(usize, usize)>,
    /// `error_monomial[c * order + j]`: the monomial of `e_{c,j}`, if in the ring.
    error_monomial: Vec<Option<usize>>,
    /// Per channel: how many derivative orders of its estimate the ring reads.
    orders_read: Vec<usize>,
    input_var: Vec<Option<usize>>,
    vars: Vec<Var>,
    pub(super) kinds: Vec<Kind>,
    /// `(variable, exponent)` factors of the pure error monomials.
    pub(super) factors: Vec<(usize, i32)>,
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
    /// Per pure error monomial `e^a`: `(e^a / v, v)`, a monomial of lower degree (the
    /// constant or another error monomial) and the variable that completes it.
    parents: Vec<(usize, usize, usize)>,
    /// Per monomial at the last expansion: `eps^a` (1 for the constant, 0 for monomials with
    /// an input), the weights of the Gamma sum (19).
    pub(super) eps_weight: Vec<f64>,
    /// Per monomial at the last expansion: `(-y_hat)^a` (1 for the constant, 0 with an
    /// input): the polynomial at `e = -y_hat` is `alpha_i`.
    pub(super) y_weight: Vec<f64>,
    /// The monomials that carry an input, ascending.
    pub(super) input_terms: Vec<usize>,
    /// Per barrier, per channel: the number of derivative orders it needs.
    pub(super) needs: Vec<Vec<usize>>,
    /// The monomial of each input in the ring, if the input is a variable.
    input_monomial: Vec<Option<usize>>,
    /// `f(x)` and the entries of `g(x)` on plain numbers (the order-0 step).
    f0: Vec<f64>,
    g0: Vec<f64>,
    /// The coefficients seeded into the state jets at each stage, `(jet, block, monomial,
    /// value)`, handed to the tape in one call (capacity kept between expansions).
    seeds: Vec<(Jet, usize, usize, f64)>,
}

impl Engine {
    /// `barriers`: `(index, order)` pairs; the ring keeps the inputs and error variables
    /// that reach one of them by its order.
    pub(super) fn new(model: Model, barriers: Vec<(usize, usize)>) -> Result<Self, DeriveError> {
        let order = barriers.iter().map(|b| b.1).max().unwrap_or(0);
        if order > MAX_ORDER {
            let name = barriers
                .iter()
                .find(|b| b.1 == order)
                .map_or("?", |b| model.barriers[b.0].name);
            return Err(StructureError::OrderTooHigh {
                barrier: name,
                order,
                max: MAX_ORDER,
            }
            .into());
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
        let basis = Basis::new(order, &variables)?;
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
        let orders_read = (0..model.disturbances.len())
            .map(|c| {
                (0..order)
                    .filter(|&j| error_monomial[c * order + j].is_some())
                    .count()
            })
            .collect();
        let parents = error_parents(&basis, &kinds);
        let input_terms = (0..kinds.len())
            .filter(|&a| matches!(kinds[a], Kind::Input(_) | Kind::Mixed { .. }))
            .collect();
        let mut unit_weight = vec![0.0; kinds.len()];
        unit_weight[0] = 1.0;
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
            orders_read,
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
            parents,
            eps_weight: unit_weight.clone(),
            y_weight: unit_weight,
            input_terms,
            needs,
            input_monomial,
            f0: vec![0.0; n],
            g0: vec![0.0; model.input_entries.len()],
            seeds: Vec::with_capacity(n + model.input_entries.len() + 2 * model.disturbances.len()),
        })
    }

    /// Checks the state and the estimates the ring needs.
    fn check_inputs(&self, x: &[f64], est: &Estimates) -> Result<(), EvaluationError> {
        let model = self.model;
        if x.len() != model.state_dim() {
            return Err(EvaluationError::StateDimension {
                model: model.name,
                got: x.len(),
                want: model.state_dim(),
            });
        }
        if !all_finite(x) {
            if let Some((s, &v)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(EvaluationError::NonFiniteState {
                    state: model.states[s],
                    value: v,
                });
            }
        }
        for (c, d) in model.disturbances.iter().enumerate() {
            let needed = self.orders_read[c];
            if needed == 0 {
                continue;
            }
            if c >= est.channels() || needed > est.orders() {
                let available = if c < est.channels() { est.orders() } else { 0 };
                let slot = (0..self.barriers.len())
                    .find(|&b| self.needs[b][c] > available)
                    .unwrap_or(0);
                return Err(EvaluationError::MissingOrder {
                    barrier: model.barriers[self.barriers[slot].0].name,
                    channel: d.name,
                    order: self.needs[slot][c].max(1) - 1,
                    available,
                });
            }
            for j in 0..needed {
                let (y, e) = (est.estimate(c, j), est.bound(c, j));
                if !y.is_finite() {
                    return Err(EvaluationError::BadEstimate {
                        channel: d.name,
                        order: j,
                        what: "estimate",
                        value: y,
                    });
                }
                if !e.is_finite() || e < 0.0 {
                    return Err(EvaluationError::BadEstimate {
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
    pub(super) fn expand<Sys: System>(
        &mut self,
        sys: &Sys,
        x: &[f64],
        est: &Estimates,
    ) -> Result<(), EvaluationError> {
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
        let seeds = &mut self.seeds;
        // Where an invalid jet first poisoned the tape: the dynamics at order k, or a barrier.
        let fault = self.tape.record(|rec| {
            let mut fault: Option<(Option<usize>, usize)> = None;
            rec.constants(x, xs);
            if order >= 1 {
                seeds.clear();
                seeds.extend(xs.iter().zip(f0).map(|(&xj, &fv)| (xj, 1, 0, fv)));
                for (e, &gv) in model.input_entries.iter().zip(g0.iter()) {
                    if let Some(mono) = input_monomial[e.input] {
                        seeds.push((xs[e.state], 1, mono, gv));
                    }
                }
                for (c, d) in model.disturbances.iter().enumerate() {
                    if let Some(m) = error_monomial[c * order] {
                        seeds.push((xs[d.state], 1, 0, est.estimate(c, 0)));
                        seeds.push((xs[d.state], 1, m, 1.0));
                    }
                }
                rec.add_coefficients(seeds);
            }
            let mut factorial = 1.0;
            for k in 1..order {
                factorial *= k as f64;
                rec.set_active_order(k);
                let mark = rec.len();
                sys.drift(xs, fs);
                sys.input_gain(xs, gs);
                if fault.is_none() && rec.poisoned() {
                    fault = Some((None, k));
                }
                let inv = 1.0 / (k as f64 + 1.0);
                for s in 0..xs.len() {
                    rec.accumulate_shifted(xs[s], fs[s], k, 1, None, inv);
                }
                for (e, &gj) in model.input_entries.iter().zip(gs.iter()) {
                    if let Some(v) = input_var[e.input] {
                        rec.accumulate_shifted(xs[e.state], gj, k, 1, Some(v), inv);
                    }
                }
                seeds.clear();
                for (c, d) in model.disturbances.iter().enumerate() {
                    if let Some(m) = error_monomial[c * order + k] {
                        let scale = inv / factorial;
                        seeds.push((xs[d.state], k + 1, 0, est.estimate(c, k) * scale));
                        seeds.push((xs[d.state], k + 1, m, scale));
                    }
                }
                rec.add_coefficients(seeds);
                rec.truncate(mark);
            }
            rec.set_active_order(order);
            for (slot, &(k, _)) in barriers.iter().enumerate() {
                let b = sys.barrier(k, xs);
                if fault.is_none() && rec.poisoned() {
                    fault = Some((Some(k), order));
                }
                rec.derivative_table(b, &mut tables[slot * table_len..(slot + 1) * table_len]);
            }
            if fault.is_none() && rec.poisoned() {
                fault = Some((None, order));
            }
            fault
        })?;
        if let Some((barrier, order)) = fault {
            return Err(match barrier.and_then(|k| model.barriers.get(k)) {
                Some(b) => EvaluationError::NonFiniteTerm {
                    barrier: b.name,
                    order: 0,
                    term: "b (a value from outside this evaluation)",
                },
                None => EvaluationError::InvalidJet {
                    model: model.name,
                    within: "the dynamics",
                    order,
                },
            });
        }
        let nv = self.vars.len();
        for (v, var) in self.vars.iter().enumerate() {
            if let Var::Error { channel, order } = *var {
                self.var_values[v] = est.bound(channel, order);
                self.var_values[nv + v] = -est.estimate(channel, order);
            }
        }
        // One product per monomial, shared by every barrier and order: the parents come
        // first in the basis order (lower weighted degree).
        for &(a, parent, v) in &self.parents {
            self.eps_weight[a] = self.eps_weight[parent] * self.var_values[v];
            self.y_weight[a] = self.y_weight[parent] * self.var_values[nv + v];
        }
        Ok(())
    }

    /// The coefficients of `b^(i)` of the barrier in `slot` at the last expansion, one
    /// per monomial of weighted degree `<= i` (the others vanish), indexed like
    /// [`Engine::kinds`].
    pub(super) fn row(&self, slot: usize, i: usize) -> &[f64] {
        let table_len = (self.order + 1) * self.width;
        let start = slot * table_len + i * self.width;
        &self.tables[start..start + self.tape.basis().block_len(i)]
    }
}

/// `(a, e^a / v, v)` for every pure estimation-error monomial `e^a` of the basis, in basis
/// order, with `v` its first variable: the product recurrence of the Gamma weights.
fn error_parents(basis: &Basis, kinds: &[Kind]) -> Vec<(usize, usize, usize)> {
    let index: std::collections::HashMap<&[u8], usize> = (0..basis.monomial_count())
        .map(|a| (basis.exponents(a), a))
        .collect();
    let mut parents = Vec::new();
    for (a, kind) in kinds.iter().enumerate() {
        if !matches!(kind, Kind::Error(..)) {
            continue;
        }
        let mut lower = basis.exponents(a).to_vec();
        let Some(v) = lower.iter().position(|&p| p > 0) else {
            continue;
        };
        lower[v] -= 1;
        // Every divisor of a kept monomial has a lower weighted degree and is kept.
        if let Some(&parent) = index.get(lower.as_slice()) {
            parents.push((a, parent, v));
        }
    }
    parents
}
