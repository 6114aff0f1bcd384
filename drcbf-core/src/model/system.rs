//! The traits a declaration implements: the system (4) with its safety functions.
//!
//! ```text
//! x' = f(x) + g(x) u + d,   x in R^n, u in R^m                          (4)
//! b_k(x) >= 0,   k = 1..p                                               (2)
//! V(x)  (optional Lyapunov function for the ISS-CLF row of (21))
//! ```
//!
//! `drcbf::system!` writes the implementation; a hand-written one must keep the same
//! conventions. The [`Model`] carries the structural facts of the declaration (names,
//! which states each expression reads, where inputs and disturbances enter);
//! [`crate::derive`] computes relative degrees and prunes the disturbance
//! derivatives from them.
//!
//! The model is a value: every stage reads it through [`System::model`], so a system
//! whose structure is known only at run time (declared from text, built from another
//! system) is served exactly as one from `system!`. A declaration made at compile time
//! also implements [`StaticModel`], whose constant gives its typed names
//! ([`crate::model::names`]). A model built at run time is made with [`Model::intern`].

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use crate::model::scalar::Scalar;

/// A named disturbance entering one state channel additively.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Disturbance {
    /// Name of the disturbance, e.g. `"wx"`.
    pub name: &'static str,
    /// Index of the state it enters.
    pub state: usize,
}

/// One structurally non-zero entry `g[state][input]` of the input matrix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InputEntry {
    /// Row: the state whose rate the input drives.
    pub state: usize,
    /// Column: the input.
    pub input: usize,
    /// States the coefficient reads (empty for a constant gain).
    pub reads: &'static [usize],
}

/// A declared safety function `b(x)` and the states it reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BarrierDecl {
    /// Name of the barrier, e.g. `"x_low"`.
    pub name: &'static str,
    /// States the barrier reads.
    pub reads: &'static [usize],
}

/// Structural description of a declared system.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Model {
    /// Name of the declared type.
    pub name: &'static str,
    /// State names, in declaration order (index = position in `x`).
    pub states: &'static [&'static str],
    /// Input names, in declaration order (index = position in `u`).
    pub inputs: &'static [&'static str],
    /// Parameter names, in declaration order.
    pub parameters: &'static [&'static str],
    /// Disturbances, in declaration order (index = disturbance channel).
    pub disturbances: &'static [Disturbance],
    /// For each state, the states its drift `f_i` reads.
    pub drift_reads: &'static [&'static [usize]],
    /// The structurally non-zero entries of `g`, in the order [`System::input_gain`] fills them.
    pub input_entries: &'static [InputEntry],
    /// The safety functions.
    pub barriers: &'static [BarrierDecl],
    /// States the Lyapunov function reads, if one is declared.
    pub lyapunov_reads: Option<&'static [usize]>,
}

impl Model {
    /// Number of states `n`.
    pub fn state_dim(&self) -> usize {
        self.states.len()
    }
    /// Number of inputs `m`.
    pub fn input_dim(&self) -> usize {
        self.inputs.len()
    }
    /// Index of the state called `name`.
    pub fn state_index(&self, name: &str) -> Option<usize> {
        self.states.iter().position(|s| *s == name)
    }
    /// Index of the barrier called `name`.
    pub fn barrier_index(&self, name: &str) -> Option<usize> {
        self.barriers.iter().position(|b| b.name == name)
    }
    /// Index of the disturbance called `name`.
    pub fn disturbance_index(&self, name: &str) -> Option<usize> {
        self.disturbances.iter().position(|d| d.name == name)
    }
}

/// The owned parts of a model made at run time; [`Model::intern`] makes them a [`Model`].
///
/// The fields mean what the fields of [`Model`] of the same name mean.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct ModelParts {
    /// Name of the system.
    pub name: String,
    /// State names.
    pub states: Vec<String>,
    /// Input names.
    pub inputs: Vec<String>,
    /// Parameter names.
    pub parameters: Vec<String>,
    /// Disturbances: `(name, state)`.
    pub disturbances: Vec<(String, usize)>,
    /// For each state, the states its drift reads.
    pub drift_reads: Vec<Vec<usize>>,
    /// The structurally non-zero entries of `g`: `(state, input, reads)`.
    pub input_entries: Vec<(usize, usize, Vec<usize>)>,
    /// The safety functions: `(name, reads)`.
    pub barriers: Vec<(String, Vec<usize>)>,
    /// States the Lyapunov function reads, if one is declared.
    pub lyapunov_reads: Option<Vec<usize>>,
}

impl ModelParts {
    /// The owned parts of `model`, to make a model built from it (a system with inputs
    /// held or integrated) by changing what differs.
    pub fn of(model: &Model) -> ModelParts {
        let names = |list: &[&str]| list.iter().map(|s| s.to_string()).collect();
        ModelParts {
            name: model.name.to_string(),
            states: names(model.states),
            inputs: names(model.inputs),
            parameters: names(model.parameters),
            disturbances: model
                .disturbances
                .iter()
                .map(|d| (d.name.to_string(), d.state))
                .collect(),
            drift_reads: model.drift_reads.iter().map(|r| r.to_vec()).collect(),
            input_entries: model
                .input_entries
                .iter()
                .map(|e| (e.state, e.input, e.reads.to_vec()))
                .collect(),
            barriers: model
                .barriers
                .iter()
                .map(|b| (b.name.to_string(), b.reads.to_vec()))
                .collect(),
            lyapunov_reads: model.lyapunov_reads.map(|r| r.to_vec()),
        }
    }
}

impl ModelParts {
    /// Moves the entries of `g` whose input is held in a state (`holder[input] =
    /// Some(state)`: a held or integrated input) into the drift: the drift of the entry's
    /// state then reads the entry's reads and the holder. Keeps the other entries, their
    /// inputs renumbered by `renumber`, and returns their positions in
    /// `model.input_entries`. The drift reads are sized to the states and sorted.
    pub(crate) fn hold_inputs(
        &mut self,
        model: &Model,
        holder: &[Option<usize>],
        renumber: impl Fn(usize) -> usize,
    ) -> Vec<usize> {
        self.drift_reads.resize(self.states.len(), Vec::new());
        self.input_entries.clear();
        let mut kept = Vec::new();
        for (k, e) in model.input_entries.iter().enumerate() {
            match holder.get(e.input).copied().flatten() {
                Some(h) => {
                    let reads = &mut self.drift_reads[e.state];
                    reads.extend_from_slice(e.reads);
                    reads.push(h);
                }
                None => {
                    self.input_entries
                        .push((e.state, renumber(e.input), e.reads.to_vec()));
                    kept.push(k);
                }
            }
        }
        for reads in &mut self.drift_reads {
            reads.sort_unstable();
            reads.dedup();
        }
        kept
    }
}

impl Model {
    /// Per state, its distance in the dependency graph from the states barrier `index`
    /// reads (breadth first through the drift's and the input gains' reads; `None`: not
    /// reached): the order at which the state can first enter the barrier's derivatives.
    pub(crate) fn read_distances(&self, index: usize) -> Vec<Option<usize>> {
        let n = self.state_dim();
        let mut dist = vec![None; n];
        let mut frontier: Vec<usize> = Vec::new();
        for &s in self.barriers[index].reads {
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
                let drift = self.drift_reads.get(s).copied().unwrap_or(&[]);
                let gains = self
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

    /// The model of `parts`, stored for the rest of the process.
    ///
    /// Models are interned by content: the same parts give the same `&'static Model`, so
    /// making a system from the same text again stores nothing new. Each distinct
    /// structure is stored once, a few hundred bytes; parameter values are not part of
    /// it.
    ///
    /// ```
    /// use drcbf_core::model::{Model, ModelParts};
    ///
    /// let parts = ModelParts {
    ///     name: "Line".into(),
    ///     states: vec!["x".into()],
    ///     inputs: vec!["u".into()],
    ///     drift_reads: vec![vec![]],
    ///     input_entries: vec![(0, 0, vec![])],
    ///     barriers: vec![("wall".into(), vec![0])],
    ///     ..ModelParts::default()
    /// };
    /// let model = Model::intern(&parts);
    /// assert_eq!(model.states, ["x"]);
    /// assert_eq!(model.barrier_index("wall"), Some(0));
    /// assert!(std::ptr::eq(model, Model::intern(&parts)));
    /// ```
    pub fn intern(parts: &ModelParts) -> &'static Model {
        static TABLE: OnceLock<Mutex<HashMap<ModelParts, &'static Model>>> = OnceLock::new();
        let table = TABLE.get_or_init(Default::default);
        // A poisoned lock only means another thread panicked while holding it; the table
        // itself is only ever extended by complete entries.
        let mut table = table.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(model) = table.get(parts) {
            return model;
        }
        let model: &'static Model = Box::leak(Box::new(leak(parts)));
        table.insert(parts.clone(), model);
        model
    }
}

fn leak_str(s: &str) -> &'static str {
    Box::leak(s.to_owned().into_boxed_str())
}

fn leak_slice<T>(v: Vec<T>) -> &'static [T] {
    Box::leak(v.into_boxed_slice())
}

fn leak_names(names: &[String]) -> &'static [&'static str] {
    leak_slice(names.iter().map(|n| leak_str(n)).collect())
}

fn leak_reads(reads: &[usize]) -> &'static [usize] {
    leak_slice(reads.to_vec())
}

fn leak(p: &ModelParts) -> Model {
    Model {
        name: leak_str(&p.name),
        states: leak_names(&p.states),
        inputs: leak_names(&p.inputs),
        parameters: leak_names(&p.parameters),
        disturbances: leak_slice(
            p.disturbances
                .iter()
                .map(|(name, state)| Disturbance {
                    name: leak_str(name),
                    state: *state,
                })
                .collect(),
        ),
        drift_reads: leak_slice(p.drift_reads.iter().map(|r| leak_reads(r)).collect()),
        input_entries: leak_slice(
            p.input_entries
                .iter()
                .map(|(state, input, reads)| InputEntry {
                    state: *state,
                    input: *input,
                    reads: leak_reads(reads),
                })
                .collect(),
        ),
        barriers: leak_slice(
            p.barriers
                .iter()
                .map(|(name, reads)| BarrierDecl {
                    name: leak_str(name),
                    reads: leak_reads(reads),
                })
                .collect(),
        ),
        lyapunov_reads: p.lyapunov_reads.as_deref().map(leak_reads),
    }
}

/// A control-affine system with additive disturbances and safety functions.
///
/// All evaluation functions are generic over [`Scalar`] and write into caller-provided
/// slices, so they allocate nothing.
pub trait System {
    /// The structural facts of the declaration. The same model on every call: a system's
    /// structure does not change once it is made (its parameters may).
    fn model(&self) -> &Model;

    /// The drift `f(x)`: writes `f.len() == n` entries.
    fn drift<S: Scalar>(&self, x: &[S], f: &mut [S]);

    /// The structurally non-zero entries of `g(x)`, in the order of
    /// [`Model::input_entries`].
    fn input_gain<S: Scalar>(&self, x: &[S], g: &mut [S]);

    /// The safety function `b_index(x)`.
    fn barrier<S: Scalar>(&self, index: usize, x: &[S]) -> S;

    /// The Lyapunov function `V(x)`, if one is declared.
    fn lyapunov<S: Scalar>(&self, x: &[S]) -> Option<S> {
        let _ = x;
        None
    }

    /// The barriers whose rows a fallback never relaxes: barriers of states the controller
    /// owns exactly, such as the bounds of an extended input
    /// ([`crate::model::Extended`]), whose rows hold whenever the QP's input bounds allow
    /// them. A declaration has none (the default).
    fn hard_barriers(&self) -> &[usize] {
        &[]
    }

    /// Writes the values of the parameters into `values` (in the order of
    /// [`Model::parameters`]) and returns `true` if the functions of the system are fixed
    /// expressions of the state and these values: the same calls of [`Scalar`], with the
    /// same constants, whenever the values are the same. What `system!` generates does so.
    ///
    /// The straight-line plan of the expansion (the crate's `derive::plan`) is then checked
    /// by comparing the values with the ones it was traced with; otherwise (the default,
    /// `false`) it is checked by probing the functions call by call at every evaluation.
    fn parameter_values(&self, values: &mut [f64]) -> bool {
        let _ = values;
        false
    }

    /// The nominal rate `f(x) + g(x) u` (without disturbance) on `f64` into `rate`, with
    /// `scratch` for the entries of `g`.
    ///
    /// The slices must have the model's sizes: `x.len() == rate.len() == n`, `u.len() ==
    /// m`, `scratch.len() >= Model::input_entries.len()`. If one does not, nothing is
    /// evaluated and every entry of `rate` is set to NaN (a rate that cannot be mistaken
    /// for one, and that a simulation reports as divergence): it never panics and never
    /// reads a missing input as zero. [`Self::try_nominal_rate`] names the slice instead.
    fn nominal_rate(&self, x: &[f64], u: &[f64], rate: &mut [f64], scratch: &mut [f64]) {
        if self.try_nominal_rate(x, u, rate, scratch).is_err() {
            rate.fill(f64::NAN);
        }
    }

    /// [`Self::nominal_rate`], checked: the rate `f(x) + g(x) u` into `rate`, or the
    /// slice of the wrong length, named, with nothing evaluated and `rate` untouched.
    ///
    /// # Errors
    /// [`RateDimensionError`] for the first of `x`, `u`, `rate`, `scratch` (in that
    /// order) whose length does not fit the model.
    fn try_nominal_rate(
        &self,
        x: &[f64],
        u: &[f64],
        rate: &mut [f64],
        scratch: &mut [f64],
    ) -> Result<(), RateDimensionError> {
        let model = self.model();
        let entries = model.input_entries;
        check_rate_slices(model, x, u, rate, scratch)?;
        self.drift(x, rate);
        let g = &mut scratch[..entries.len()];
        self.input_gain(x, g);
        for (e, gv) in entries.iter().zip(g.iter()) {
            // The model's entries index states and inputs below `n` and `m`.
            if let (Some(r), Some(&uj)) = (rate.get_mut(e.state), u.get(e.input)) {
                *r += gv * uj;
            }
        }
        Ok(())
    }
}

/// The length checks of [`System::try_nominal_rate`]: the first of `x`, `u`, `rate`,
/// `scratch` whose length does not fit `model`.
pub(crate) fn check_rate_slices(
    model: &Model,
    x: &[f64],
    u: &[f64],
    rate: &[f64],
    scratch: &[f64],
) -> Result<(), RateDimensionError> {
    let (n, m) = (model.state_dim(), model.input_dim());
    let checks = [
        ("x", n, x.len(), true),
        ("u", m, u.len(), true),
        ("rate", n, rate.len(), true),
        ("scratch", model.input_entries.len(), scratch.len(), false),
    ];
    for (slice, expected, found, exact) in checks {
        if found < expected || (exact && found != expected) {
            return Err(RateDimensionError {
                model: model.name,
                slice,
                expected,
                found,
                exact,
            });
        }
    }
    Ok(())
}

/// A slice of the wrong length for [`System::try_nominal_rate`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "nominal rate of `{model}`: `{slice}` has {found} entries, {}{expected} needed",
    if *exact { "" } else { "at least " }
)]
pub struct RateDimensionError {
    /// The model.
    pub model: &'static str,
    /// The slice: `"x"`, `"u"`, `"rate"` or `"scratch"`.
    pub slice: &'static str,
    /// The length the model needs.
    pub expected: usize,
    /// The length given.
    pub found: usize,
    /// Whether exactly `expected` entries are needed (`false` for `scratch`: at least).
    pub exact: bool,
}

/// A system whose structure is fixed by its type: what `drcbf::system!` declares.
///
/// Its constant gives the typed names of [`crate::model::names`] (`Uav::PX`,
/// `Barrier::<Uav>::named("y_high")`) without a value at hand; [`System::model`] returns
/// the same constant.
pub trait StaticModel: System {
    /// The structural facts of the declaration.
    const MODEL: Model;
}
