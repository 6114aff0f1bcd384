//! A system whose chosen inputs are integrated: the dynamic extension that makes inputs
//! of different orders act in one barrier row.
//!
//! ## The extended system
//!
//! Give input `u_j` of the system (4) `k_j >= 0` integrators. Its value and its first
//! `k_j - 1` derivatives become states, and its `k_j`-th derivative `v_j = u_j^(k_j)` the
//! new input:
//!
//! ```text
//! z = (x, u_bar),   u_bar = (u_j, u_j', ..., u_j^(k_j - 1) for every j with k_j > 0)
//! x'           = f(x) + sum_{k_j > 0} g_j(x) u_j + sum_{k_i = 0} g_i(x) u_i + d
//! (u_j^(l))'   = u_j^(l + 1),   l < k_j - 1
//! (u_j^(k_j - 1))' = v_j
//! ```
//!
//! (`g_j` the column `j` of `g`). It is control-affine in the new inputs (`v_j` for an
//! extended input, `u_i` itself for one with `k_i = 0`), its drift
//! `f_ext(z) = f(x) + sum_{k_j > 0} g_j(x) u_j` reads the integrator states, and the
//! disturbance enters the `x` channels exactly as in (4): the chains are the
//! controller's own states, known exactly, so nothing of the extension needs estimating.
//! [`Extended`] is this system: a [`System`] like any other, evaluated over any
//! [`Scalar`], with its model made by [`Model::intern`], so every stage of the library
//! (the split (7), the bounds `Gamma_i` of (19), the observers, the cascade, the QP,
//! Theorems 1 and 2) applies to it unchanged.
//!
//! ## Its relative degrees
//!
//! If `u_j` has its own relative degree `rho_j` in barrier `b` (the first order at which
//! `d b^(k) / d u_j` is not identically zero, [`crate::derive::BarrierStructure::input_orders`]),
//! then `v_j` has `rho_j + k_j`: each integrator delays the input by one order, and until
//! `u_j`'s order the expansion of `b` only reads `u_j` through its gains, which are states
//! of `z`. So in the extended system
//!
//! ```text
//! r_ext(b) = min_j (rho_j(b) + k_j)
//! ```
//!
//! and the inputs acting in `b`'s row are those reaching that minimum. One vector `k`
//! serves the whole controller (an input's integrators are shared by all barriers), so
//! extending an input raises the order of every barrier it reaches: a speed limit of
//! order 1 in a thrust becomes order 2 in the thrust's rate. The choice of `k` from what
//! the user wants acting is [`crate::derive::Extension`]'s.
//!
//! What the raised order costs: the rows of order `r_ext` read the disturbance derivatives
//! up to `d^(r_ext - 1 - dist)` (Section 2 of the paper, (7)), so the observers (9) of the
//! extended controller are of higher order and Assumption 1 needs bounds `delta` on more
//! derivatives; the builder infers both from the extended system as it does for any
//! system, and [`crate::estimate::EstimatorError::BoundCount`] says how many bounds each
//! channel needs. The cascade (15) has `r_ext` levels: the user's `r` poles and
//! `r_ext - r` added ones ([`crate::derive::ExtensionReport::poles`]).
//!
//! ## Theorems 1 and 2 on it
//!
//! Theorem 1 (the observer's error bound) concerns the `x` channels, whose dynamics in
//! `z` are those of (4) with the input `u(t)` the chain delivers: the proof does not ask
//! what the input is, so it holds as stated. Theorem 2 (forward invariance of the DRCBF
//! cascade) is a statement about any control-affine system with the split (7): applied to
//! `z`, it keeps every `eta_i` of the extended cascade non-negative from an admissible
//! start, hence `b(x(t)) >= 0`. Its start condition is checked on `z`: the initial `u_bar`
//! is part of the start, and the set of admissible starts is smaller than without the
//! extension (the added levels must start non-negative too). Both hold for the plant that
//! receives the chain's output, for `k_j = 1` the ramp `u_j(t) = u_j(t_k) + (t - t_k) v_j`
//! over the sample, not a held `u_j`: that is the system the proof is about, and what
//! [`crate::simulate::simulate`] integrates when the plant is the extended system.
//! [`crate::decide::extended::ExtendedController`] owns the chains for a real plant: it
//! takes `x` and `u_ref`, returns `u`, integrates the chains exactly over each sample and
//! gives the ramp within it; `tests/extension.rs` checks that it reproduces the simulated
//! extended loop sample for sample.
//!
//! ## Bounds on an extended input
//!
//! A bound `lo <= u_j <= hi` of an input with `k_j > 0` can no longer be a bound of the
//! QP (`u_j` is a state). It becomes two barriers of `z`, `hi - u_j >= 0` and
//! `u_j - lo >= 0`, named `{u}_max` and `{u}_min`, of relative degree `k_j` in `v_j` and
//! with no disturbance: their rows are exact. For `k_j = 1` and cascade pole `p` the row
//! is `v_j <= p (hi - u_j)`, so one sample later `u_j + T v_j <= hi - (1 - p T)(hi - u_j)`:
//! **with `p T <= 1` the bound holds at every sample at which the row holds**, with no
//! clipping, up to the rounding of the update `u_j + T v_j` (with the row active at
//! `p T = 1` exactly, the sum lands on `hi` to within an ulp; a pole with `p T < 1`
//! leaves the margin `(1 - p T)(hi - u_j)`). The fallback of an infeasible sample must not relax them
//! ([`System::hard_barriers`]). A bound of an input with `k_j = 0`, or of a rate `v_j`, is
//! an ordinary input bound of the QP ([`Extended::input_bounds`]).
//!
//! ## What the extension does not cure
//!
//! A gain proportional to an extended state stays so: the unicycle's turn rate enters
//! its distance barrier multiplied by the speed, which is now a state; started at zero
//! speed the extended row still has no turn authority. The start check reports each
//! input's gain in the extended row.
//!
//! ```
//! use drcbf_core::model::{DynamicSystem, Extended};
//! use drcbf_core::System;
//!
//! let sys = DynamicSystem::parse(
//!     "struct Unicycle {
//!          states { px, py, th }
//!          inputs { v, omega }
//!          dynamics { dot(px) = v * th.cos(); dot(py) = v * th.sin(); dot(th) = omega; }
//!          barriers { wall = 1.0 - px; }
//!      }",
//! )?;
//! // One integrator on the speed: v becomes a state, its rate v' the input.
//! let ext = Extended::new(sys, &[1, 0], &[(0, 0.0, 2.0)])?;
//! let model = ext.model();
//! assert_eq!(model.states, ["px", "py", "th", "v"]);
//! assert_eq!(model.inputs, ["v'", "omega"]);
//! let names: Vec<_> = model.barriers.iter().map(|b| b.name).collect();
//! assert_eq!(names, ["wall", "v_max", "v_min"]);
//! let mut f = [0.0; 4];
//! ext.drift(&[0.0, 0.0, 0.0, 1.5], &mut f);
//! assert_eq!(f, [1.5, 0.0, 0.0, 0.0]);
//! assert_eq!(ext.barrier(1, &[0.0, 0.0, 0.0, 1.5]), 0.5);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::model::scalar::Scalar;
use crate::model::system::{Model, ModelParts, RateDimensionError, System, check_rate_slices};

/// Entries of `g` held on the stack when [`Extended`] evaluates the original gains;
/// a system with more allocates a list per evaluation.
const STACK_ENTRIES: usize = 32;

/// How far inside its bounds [`Extended::start_state`] starts an extended input without a
/// measured value: this fraction of the bound interval's width (of `max(1, |bound|)` for
/// a one-sided bound).
pub const START_MARGIN: f64 = 0.01;

/// A setting of [`Extended::new`] that cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ExtendedError {
    /// The integrator counts are not one per input.
    #[error("model `{model}` has {inputs} inputs, {given} integrator counts given")]
    IntegratorCount {
        /// The model.
        model: &'static str,
        /// Counts given.
        given: usize,
        /// Inputs declared.
        inputs: usize,
    },
    /// A bound names an input the model does not have.
    #[error("model `{model}` has {inputs} inputs, a bound is given for input number {input}")]
    BoundInput {
        /// The model.
        model: &'static str,
        /// The index given.
        input: usize,
        /// Inputs declared.
        inputs: usize,
    },
    /// A bound is NaN, or its lower end is not below its upper end.
    #[error("the bounds [{lower}, {upper}] of input `{input}` are not an interval lower < upper")]
    Bounds {
        /// The input.
        input: &'static str,
        /// The lower bound.
        lower: f64,
        /// The upper bound.
        upper: f64,
    },
    /// Two bounds for one input.
    #[error("input `{input}` is bounded twice")]
    DuplicateBounds {
        /// The input.
        input: &'static str,
    },
    /// A name of the extended system is already a name of the declaration.
    #[error("the extended system's {what} `{name}` is already declared in model `{model}`")]
    NameClash {
        /// The model.
        model: &'static str,
        /// `"state"`, `"input"` or `"barrier"`.
        what: &'static str,
        /// The name.
        name: String,
    },
    /// A state of the extended system of the wrong length, or an integrator state list
    /// of the wrong length.
    #[error("{what} has {found} entries, {expected} needed")]
    Length {
        /// What was given: `"x"`, `"the extended input states"`, `"z"`, ...
        what: &'static str,
        /// The length needed.
        expected: usize,
        /// The length given.
        found: usize,
    },
}

/// One bound barrier of an extended input: `hi - u_j` or `u_j - lo`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct BoundBarrier {
    /// The state of `z` that holds `u_j`.
    state: usize,
    /// The bound.
    value: f64,
    /// `hi - u_j` (`true`) or `u_j - lo`.
    upper: bool,
}

/// `Sys` with `k_j` integrators on each input `u_j` (see the [module docs](self)).
#[derive(Clone, Debug)]
pub struct Extended<Sys> {
    sys: Sys,
    model: &'static Model,
    integrators: Vec<usize>,
    /// Per input: the state of `z` holding `u_j` (`None` for `k_j = 0`).
    chain: Vec<Option<usize>>,
    bound_barriers: Vec<BoundBarrier>,
    /// The bounds of the inputs of the QP (`k_j = 0`), by input.
    input_bounds: Vec<Option<(f64, f64)>>,
    /// The barriers never relaxed by a fallback: the bound barriers.
    hard: Vec<usize>,
}

/// The name of `u^(order)` of input `u`: `u`, `u'`, `u''`, ...
fn derivative_name(input: &str, order: usize) -> String {
    format!("{input}{}", "'".repeat(order))
}

impl<Sys: System> Extended<Sys> {
    /// `sys` with `integrators[j]` integrators on input `j`, and the bounds
    /// `(input, lower, upper)` of its inputs (an infinite end is no bound). A bound of an
    /// extended input becomes the barriers `{u}_max` and `{u}_min` of the extended state
    /// (one per finite end); a bound of another input stays an input bound of the QP,
    /// reported by [`Self::input_bounds`].
    ///
    /// # Errors
    /// [`ExtendedError`] for a count list of the wrong length, a bound of an unknown
    /// input, bounds that are not an interval or given twice, and a name of the extended
    /// system (`u'`, `u_max`, ...) that the declaration already uses.
    pub fn new(
        sys: Sys,
        integrators: &[usize],
        bounds: &[(usize, f64, f64)],
    ) -> Result<Self, ExtendedError> {
        let model = *sys.model();
        let (n, m) = (model.state_dim(), model.input_dim());
        if integrators.len() != m {
            return Err(ExtendedError::IntegratorCount {
                model: model.name,
                given: integrators.len(),
                inputs: m,
            });
        }
        let mut input_bounds: Vec<Option<(f64, f64)>> = vec![None; m];
        for &(j, lower, upper) in bounds {
            let input = *model.inputs.get(j).ok_or(ExtendedError::BoundInput {
                model: model.name,
                input: j,
                inputs: m,
            })?;
            if lower.is_nan() || upper.is_nan() || lower >= upper {
                return Err(ExtendedError::Bounds {
                    input,
                    lower,
                    upper,
                });
            }
            if input_bounds[j].replace((lower, upper)).is_some() {
                return Err(ExtendedError::DuplicateBounds { input });
            }
        }
        // States: x, then each extended input's chain u, u', ..., u^(k - 1), whose
        // rates read the next state of the chain (the last one's rate is the input).
        let mut parts = ModelParts::of(&model);
        let mut chain = vec![None; m];
        for (j, &k) in integrators.iter().enumerate().filter(|&(_, &k)| k > 0) {
            chain[j] = Some(parts.states.len());
            for l in 0..k {
                parts.states.push(derivative_name(model.inputs[j], l));
                let next = parts.states.len();
                parts
                    .drift_reads
                    .push(if l + 1 < k { vec![next] } else { Vec::new() });
            }
        }
        parts.hold_inputs(&model, &chain, |j| j);
        for (j, &k) in integrators.iter().enumerate() {
            if let Some(s) = chain[j] {
                parts.input_entries.push((s + k - 1, j, Vec::new()));
            }
        }
        parts.inputs = model
            .inputs
            .iter()
            .zip(integrators)
            .map(|(u, &k)| derivative_name(u, k))
            .collect();
        let mut bound_barriers = Vec::new();
        let mut hard = sys.hard_barriers().to_vec();
        let mut qp_bounds = vec![None; m];
        for (j, b) in input_bounds.iter().enumerate() {
            let Some((lower, upper)) = *b else { continue };
            let Some(state) = chain[j] else {
                qp_bounds[j] = Some((lower, upper));
                continue;
            };
            for (value, upper, suffix) in [(upper, true, "max"), (lower, false, "min")] {
                if value.is_finite() {
                    hard.push(parts.barriers.len());
                    let name = format!("{}_{suffix}", model.inputs[j]);
                    parts.barriers.push((name, vec![state]));
                    bound_barriers.push(BoundBarrier {
                        state,
                        value,
                        upper,
                    });
                }
            }
        }
        clash(model.name, "state", &parts.states[n..], model.states)?;
        clash(model.name, "input", &parts.inputs, &[])?;
        let declared: Vec<&str> = model.barriers.iter().map(|b| b.name).collect();
        let added: Vec<String> = parts.barriers[declared.len()..]
            .iter()
            .map(|(name, _)| name.clone())
            .collect();
        clash(model.name, "barrier", &added, &declared)?;
        if integrators.iter().any(|&k| k > 0) {
            let list: Vec<String> = integrators
                .iter()
                .enumerate()
                .filter(|&(_, &k)| k > 0)
                .map(|(j, &k)| format!("{} x{k}", model.inputs[j]))
                .collect();
            parts.name = format!("{} (extended: {})", model.name, list.join(", "));
        }
        Ok(Extended {
            sys,
            model: Model::intern(&parts),
            integrators: integrators.to_vec(),
            chain,
            bound_barriers,
            input_bounds: qp_bounds,
            hard,
        })
    }

    /// The wrapped system.
    pub fn system(&self) -> &Sys {
        &self.sys
    }

    /// The wrapped system, mutably (its parameters; its structure is fixed).
    pub fn system_mut(&mut self) -> &mut Sys {
        &mut self.sys
    }

    /// The integrator count `k_j` of each input.
    pub fn integrators(&self) -> &[usize] {
        &self.integrators
    }

    /// Number of states of the wrapped system: the extended state is `z = (x, u_bar)`
    /// with `x = z[..n]`.
    pub fn plant_dim(&self) -> usize {
        self.sys.model().state_dim()
    }

    /// The state of `z` holding input `j`'s value, if `k_j > 0`; its derivatives follow.
    pub fn chain_state(&self, input: usize) -> Option<usize> {
        self.chain.get(input).copied().flatten()
    }

    /// The bounds of the QP's inputs (the inputs with `k_j = 0`; `None` where unbounded),
    /// to give the controller builder as its input bounds.
    pub fn input_bounds(&self) -> &[Option<(f64, f64)>] {
        &self.input_bounds
    }

    /// The indices of the bound barriers `{u}_max`, `{u}_min` among the extended
    /// system's barriers (after the declared ones).
    pub fn bound_barriers(&self) -> core::ops::Range<usize> {
        let p = self.model.barriers.len();
        p - self.bound_barriers.len()..p
    }

    /// The bounds `(lower, upper)` of an extended input `j` (infinite where none).
    pub fn extended_bounds(&self, input: usize) -> Option<(f64, f64)> {
        let state = self.chain_state(input)?;
        let mut bounds = (f64::NEG_INFINITY, f64::INFINITY);
        for b in self.bound_barriers.iter().filter(|b| b.state == state) {
            if b.upper {
                bounds.1 = b.value;
            } else {
                bounds.0 = b.value;
            }
        }
        Some(bounds)
    }

    /// The initial extended state: each extended input starts at the
    /// measured actuator value `actuator[j]` where one is given, else at the reference
    /// `u_ref[j]` clipped strictly inside its bounds (by [`START_MARGIN`] of the bound
    /// interval's width, or of `max(1, |bound|)` for a one-sided bound); its derivatives
    /// start at 0. A start on a bound would put a bound barrier at 0, and with it the first
    /// level of its cascade (Theorem 2's start condition) at the mercy of rounding.
    ///
    /// # Errors
    /// [`ExtendedError::Length`] if `x`, `actuator` or `u_ref` is not of the model's length.
    pub fn start_state(
        &self,
        x: &[f64],
        actuator: Option<&[f64]>,
        u_ref: &[f64],
    ) -> Result<Vec<f64>, ExtendedError> {
        let m = self.integrators.len();
        lengths(&[
            ("x", self.plant_dim(), x.len()),
            ("u_ref", m, u_ref.len()),
            ("the actuator values", m, actuator.map_or(m, <[f64]>::len)),
        ])?;
        let mut z = x.to_vec();
        for (j, &k) in self.integrators.iter().enumerate() {
            if k == 0 {
                continue;
            }
            let value = match actuator {
                Some(a) => a[j],
                None => {
                    let (lo, hi) = self
                        .extended_bounds(j)
                        .unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
                    let margin = if lo.is_finite() && hi.is_finite() {
                        START_MARGIN * (hi - lo)
                    } else {
                        let end = if lo.is_finite() { lo } else { hi };
                        START_MARGIN * end.abs().max(1.0)
                    };
                    let (lo, hi) = (lo + margin, hi - margin);
                    u_ref[j].max(lo).min(hi)
                }
            };
            z.push(value);
            z.extend(core::iter::repeat_n(0.0, k - 1));
        }
        Ok(z)
    }

    /// The extended state `z = (x, u_bar)`; `u_bar` lists, for each extended input in
    /// input order, its value and derivatives `u_j, u_j', ..., u_j^(k_j - 1)`.
    ///
    /// # Errors
    /// [`ExtendedError::Length`] if `x` or `u_bar` is not of the model's length.
    pub fn state_of(&self, x: &[f64], u_bar: &[f64]) -> Result<Vec<f64>, ExtendedError> {
        let n = self.plant_dim();
        let q = self.model.state_dim() - n;
        lengths(&[
            ("x", n, x.len()),
            ("the extended input states", q, u_bar.len()),
        ])?;
        let mut z = x.to_vec();
        z.extend_from_slice(u_bar);
        Ok(z)
    }

    /// Writes the applied input `u` of the original system at the extended state `z` and
    /// the extended input `w` (`v_j` for extended inputs, `u_i` for the others): `u_j` is
    /// read from the chain, `u_i = w_i`.
    ///
    /// # Errors
    /// [`ExtendedError::Length`] if a slice is not of the model's length.
    pub fn applied_input(&self, z: &[f64], w: &[f64], u: &mut [f64]) -> Result<(), ExtendedError> {
        let m = self.integrators.len();
        lengths(&[
            ("z", self.model.state_dim(), z.len()),
            ("the extended input", m, w.len()),
            ("u", m, u.len()),
        ])?;
        for (j, uj) in u.iter_mut().enumerate() {
            *uj = match self.chain[j] {
                Some(s) => z[s],
                None => w[j],
            };
        }
        Ok(())
    }

    /// Advances the chains of `z` exactly over `dt` with the extended inputs `w` held
    /// (each `u_j^(l)` gains the Taylor polynomial of its chain: for `k_j = 1`,
    /// `u_j + dt v_j`). The `x` part is left alone: the plant moves it.
    ///
    /// # Errors
    /// [`ExtendedError::Length`] if a slice is not of the model's length.
    pub fn advance_chains(&self, z: &mut [f64], w: &[f64], dt: f64) -> Result<(), ExtendedError> {
        let m = self.integrators.len();
        lengths(&[
            ("z", self.model.state_dim(), z.len()),
            ("the extended input", m, w.len()),
        ])?;
        for (j, &k) in self.integrators.iter().enumerate() {
            let Some(s) = self.chain[j] else { continue };
            // u^(l)(dt) = sum_{i = l}^{k - 1} u^(i) dt^(i - l) / (i - l)! + v dt^(k - l) / (k - l)!,
            // in place from l = 0 up (each entry reads only higher ones).
            for l in 0..k {
                z[s + l] = chain_polynomial(&z[s + l..s + k], w[j], dt);
            }
        }
        Ok(())
    }

    /// Writes into `w_ref` the reference of the extended inputs that tracks the
    /// reference `u_ref` of the declared inputs at the extended state `z`: for an input
    /// with `k` integrators the rate that drives its chain to `u_ref` with all `k` poles at
    /// `-kappa`,
    ///
    /// ```text
    /// v_ref = -sum_{l < k} C(k, l) kappa^(k - l) (u^(l) - [l = 0] u_ref)
    /// ```
    ///
    /// (`k = 1`: `v_ref = -kappa (u - u_ref)`, a first-order filter of bandwidth
    /// `kappa`); `u_ref` itself for an input that is not extended.
    ///
    /// # Errors
    /// [`ExtendedError::Length`] if a slice is not of the model's length.
    pub fn rate_reference(
        &self,
        z: &[f64],
        u_ref: &[f64],
        kappa: f64,
        w_ref: &mut [f64],
    ) -> Result<(), ExtendedError> {
        let m = self.integrators.len();
        lengths(&[
            ("z", self.model.state_dim(), z.len()),
            ("u_ref", m, u_ref.len()),
            ("the extended reference", m, w_ref.len()),
        ])?;
        for (j, (w, &u_ref)) in w_ref.iter_mut().zip(u_ref).enumerate() {
            let (Some(s), k) = (self.chain[j], self.integrators[j]) else {
                *w = u_ref;
                continue;
            };
            // C(k, l) kappa^(k - l), from l = k - 1 (C = k, kappa) down to l = 0.
            let (mut sum, mut binom, mut power) = (0.0, 1.0, 1.0);
            for l in (0..k).rev() {
                binom = binom * (l + 1) as f64 / (k - l) as f64;
                power *= kappa;
                let error = z[s + l] - if l == 0 { u_ref } else { 0.0 };
                sum += binom * power * error;
            }
            *w = -sum;
        }
        Ok(())
    }

    /// The rates of the chains into `f`: `(u^(l))' = u^(l + 1)`, and for the last state
    /// the held input `w_j` (`None`: 0, the drift's share).
    fn chain_rates<S: Scalar>(&self, z: &[S], w: Option<&[S]>, f: &mut [S]) {
        for (j, &k) in self.integrators.iter().enumerate() {
            let Some(s) = self.chain[j] else { continue };
            for l in 0..k {
                f[s + l] = match (l + 1 < k, w) {
                    (true, _) => z[s + l + 1],
                    (false, Some(w)) => w[j],
                    (false, None) => z[0].constant(0.0),
                };
            }
        }
    }

    /// Writes the entries of `g` of `Sys` at `x` and calls `f` with them.
    fn with_gains<S: Scalar, R>(&self, x: &[S], f: impl FnOnce(&[S]) -> R) -> R {
        let len = self.sys.model().input_entries.len();
        // An entry's state is below `n`, so with entries there is a state to lift 0 from.
        let Some(zero) = x.first().map(|v| v.constant(0.0)).filter(|_| len > 0) else {
            return f(&[]);
        };
        if len <= STACK_ENTRIES {
            let mut g = [zero; STACK_ENTRIES];
            self.sys.input_gain(x, &mut g[..len]);
            f(&g[..len])
        } else {
            let mut g = vec![zero; len];
            self.sys.input_gain(x, &mut g);
            f(&g)
        }
    }
}

/// The first entry of a chain of integrators `chain = (c_0, .., c_(q-1))` (`c_i' =
/// c_(i+1)`, the last one's rate `rate` held) after `dt`:
/// `sum_i c_i dt^i / i! + rate dt^q / q!`, exact (the chain's solution is this
/// polynomial).
pub fn chain_polynomial(chain: &[f64], rate: f64, dt: f64) -> f64 {
    let (mut sum, mut term) = (0.0, 1.0);
    for (i, c) in chain.iter().enumerate() {
        sum += c * term;
        term *= dt / (i + 1) as f64;
    }
    sum + rate * term
}

/// Fails with [`ExtendedError::Length`] at the first `(what, expected, found)` whose
/// lengths differ.
fn lengths(checks: &[(&'static str, usize, usize)]) -> Result<(), ExtendedError> {
    match checks.iter().find(|(_, expected, found)| expected != found) {
        Some(&(what, expected, found)) => Err(ExtendedError::Length {
            what,
            expected,
            found,
        }),
        None => Ok(()),
    }
}

/// Fails if a new name is in `declared` or twice in `new`.
fn clash(
    model: &'static str,
    what: &'static str,
    new: &[String],
    declared: &[&str],
) -> Result<(), ExtendedError> {
    for (i, name) in new.iter().enumerate() {
        if declared.contains(&name.as_str()) || new[..i].contains(name) {
            return Err(ExtendedError::NameClash {
                model,
                what,
                name: name.clone(),
            });
        }
    }
    Ok(())
}

impl<Sys: System> System for Extended<Sys> {
    fn model(&self) -> &Model {
        self.model
    }

    /// `f(x) + sum_{k_j > 0} g_j(x) u_j` on `x`, the chains' shifts on `u_bar`.
    fn drift<S: Scalar>(&self, z: &[S], f: &mut [S]) {
        let n = self.plant_dim();
        self.sys.drift(&z[..n], &mut f[..n]);
        self.with_gains(&z[..n], |g| {
            for (e, &gv) in self.sys.model().input_entries.iter().zip(g) {
                if let Some(h) = self.chain[e.input] {
                    f[e.state] = f[e.state] + gv * z[h];
                }
            }
        });
        self.chain_rates(z, None, f);
    }

    /// The entries of the inputs with `k_j = 0` (in `Sys`'s order), then a gain 1 on the
    /// last state of each chain.
    fn input_gain<S: Scalar>(&self, z: &[S], g: &mut [S]) {
        let n = self.plant_dim();
        let mut next = 0;
        self.with_gains(&z[..n], |all| {
            for (e, &gv) in self.sys.model().input_entries.iter().zip(all) {
                if self.chain[e.input].is_none() {
                    g[next] = gv;
                    next += 1;
                }
            }
        });
        for v in &mut g[next..] {
            *v = z[0].constant(1.0);
        }
    }

    /// The rate `f(x) + g(x) u` of the declared system at the applied input (the chains'
    /// values, or `w_i`), its entries of `g` evaluated once and added in the declared
    /// system's order, so that the `x` part is that system's nominal rate bit for bit;
    /// the chains' rates on `u_bar`.
    fn try_nominal_rate(
        &self,
        z: &[f64],
        w: &[f64],
        rate: &mut [f64],
        scratch: &mut [f64],
    ) -> Result<(), RateDimensionError> {
        check_rate_slices(self.model, z, w, rate, scratch)?;
        let n = self.plant_dim();
        self.sys.drift(&z[..n], &mut rate[..n]);
        self.with_gains(&z[..n], |g| {
            for (e, &gv) in self.sys.model().input_entries.iter().zip(g) {
                let u = self.chain[e.input].map_or(w[e.input], |h| z[h]);
                rate[e.state] += gv * u;
            }
        });
        self.chain_rates(z, Some(w), rate);
        Ok(())
    }

    fn barrier<S: Scalar>(&self, index: usize, z: &[S]) -> S {
        let declared = self.sys.model().barriers.len();
        match index.checked_sub(declared) {
            None => self.sys.barrier(index, &z[..self.plant_dim()]),
            Some(b) => {
                let bound = self.bound_barriers[b];
                let u = z[bound.state];
                if bound.upper {
                    u.constant(bound.value) - u
                } else {
                    u - u.constant(bound.value)
                }
            }
        }
    }

    fn lyapunov<S: Scalar>(&self, z: &[S]) -> Option<S> {
        self.sys.lyapunov(&z[..self.plant_dim()])
    }

    /// `Sys`'s: the extended functions are fixed compositions of `Sys`'s and of the
    /// bounds, which do not change once the extension is made.
    fn parameter_values(&self, values: &mut [f64]) -> bool {
        self.sys.parameter_values(values)
    }

    fn hard_barriers(&self) -> &[usize] {
        &self.hard
    }
}
