//! Meaning of a declaration: names, the affine split of the dynamics and the structure.
//!
//! For every state `x_i` with equation `dot(x_i) = e_i`, the checker splits `e_i` into
//!
//! ```text
//! e_i = f_i(x) + sum_j g_ij(x) u_j + d_k     (the term d_k only if `d_k -> x_i`)
//! ```
//!
//! by a symbolic pass over the tree (sums, differences and negation combine; a product
//! needs one input-free factor; a quotient an input-free denominator; elementary
//! functions need input-free arguments). The disturbance must be one additive term with
//! coefficient +1 in its own channel and nowhere else; it is removed from the drift,
//! the library adds it back as `d` in (4).
//!
//! Every rule below is checked and all violations are reported together, each with a
//! span on the offending token:
//!
//! - sections: `states`, `inputs` and `dynamics` required, each section at most once;
//! - names: no duplicates across parameters, states, inputs, disturbances and barriers;
//!   `PI` and `E` reserved; only doc comments as attributes inside the declaration; no
//!   two states, inputs, disturbances or barriers whose names differ only in case (the
//!   macro gives each the upper-case associated constant `Name::PX`);
//! - parameters: type `f64` and a constant default (literals, `PI`, `E`);
//! - dynamics: one equation per state, none for an undeclared state; every name known;
//!   only supported operations; inputs enter affinely; every input enters somewhere;
//! - disturbances: declared on a known state, at most one per state, present in that
//!   state's equation exactly once as `+ d`, absent from every other equation;
//! - barriers and the Lyapunov function: read no input and no disturbance;
//! - reachability: some input can influence each barrier. With `R_0` the states the
//!   barrier reads and `R_{k+1} = R_k ∪ reads(f_s) ∪ reads(g_s·)` for `s ∈ R_k`, the
//!   closure must contain a state with a non-zero entry of `g`; otherwise the barrier
//!   has no finite input relative degree;
//! - `powi` takes an integer literal, `powf` a constant exponent.
//!
//! Each rule is one function over a shared context ([`Checker`]: the names declared, what
//! earlier rules found, the errors), as serde_derive's `internals::check` does it;
//! [`analyze`] runs them in turn, and the errors come in the order the rules find them.

use std::collections::{BTreeSet, HashMap, HashSet};

use quote::ToTokens;
use syn::ext::IdentExt;
use syn::{Attribute, Expr, Ident, Visibility};

use crate::expr::{Entity, Kind, Loc, Lowerer, Node, Op, Scope, Var};
use crate::parse::{
    BarrierDef, Declaration, DisturbanceDecl, Equation, Named, Param, Section, SectionBody,
};

/// Collects errors and reports them together (as serde_derive's `Ctxt`).
#[derive(Default)]
pub(crate) struct Ctxt {
    errors: Vec<syn::Error>,
}

impl Ctxt {
    /// Records an error spanning `tokens`.
    pub(crate) fn error_spanned(
        &mut self,
        tokens: &impl ToTokens,
        message: impl std::fmt::Display,
    ) {
        self.errors.push(syn::Error::new_spanned(tokens, message));
    }

    /// Records an error at `loc`.
    pub(crate) fn error_at(&mut self, loc: Loc, message: impl std::fmt::Display) {
        self.errors.push(loc.error(message));
    }

    /// Number of errors so far.
    pub(crate) fn len(&self) -> usize {
        self.errors.len()
    }

    /// All errors combined into one, or `Ok` if there are none.
    pub(crate) fn check(self) -> syn::Result<()> {
        let mut iter = self.errors.into_iter();
        match iter.next() {
            None => Ok(()),
            Some(mut first) => {
                for e in iter {
                    first.combine(e);
                }
                Err(first)
            }
        }
    }
}

/// A parameter: a `pub f64` field with a default.
#[derive(Clone, Debug)]
pub struct ParamInfo {
    /// Doc comments of the field.
    pub docs: Vec<Attribute>,
    /// Field name.
    pub name: Ident,
    /// Default value (a constant tree).
    pub default: Node,
    /// The default as written, for the field's documentation.
    pub default_src: String,
}

/// A structurally non-zero coefficient `g[state][input]`.
#[derive(Clone, Debug)]
pub struct Entry {
    /// Row.
    pub state: usize,
    /// Column.
    pub input: usize,
    /// The coefficient, free of inputs and disturbances.
    pub coef: Node,
    /// States it reads, ascending.
    pub reads: Vec<usize>,
}

/// A barrier or the Lyapunov function.
#[derive(Clone, Debug)]
pub struct Function {
    /// Name (the barrier's, or `lyapunov`).
    pub name: Ident,
    /// The expression, reading only states and parameters.
    pub expr: Node,
    /// States it reads, ascending.
    pub reads: Vec<usize>,
}

/// A fully checked declaration, ready for code generation.
///
/// It holds syn's identifiers, attributes and spans, which belong to the thread that
/// parsed them: an `Analysis` is not `Send`. A [`ParseError`](crate::ParseError) is.
#[derive(Clone, Debug)]
pub struct Analysis {
    /// Attributes on the struct.
    pub attrs: Vec<Attribute>,
    /// Visibility of the struct.
    pub vis: Visibility,
    /// Name of the struct.
    pub name: Ident,
    /// Parameters in declaration order.
    pub params: Vec<ParamInfo>,
    /// States in declaration order.
    pub states: Vec<Ident>,
    /// Inputs in declaration order.
    pub inputs: Vec<Ident>,
    /// Disturbances with the index of the state they enter.
    pub disturbances: Vec<(Ident, usize)>,
    /// Drift `f_i` per state (`None`: structurally zero).
    pub drift: Vec<Option<Node>>,
    /// States read by each `f_i`, ascending.
    pub drift_reads: Vec<Vec<usize>>,
    /// Non-zero entries of `g`, row-major (by state, then by input).
    pub entries: Vec<Entry>,
    /// Barriers in declaration order.
    pub barriers: Vec<Function>,
    /// The Lyapunov function, if declared.
    pub lyapunov: Option<Function>,
}

/// The affine form `drift + sum_j gains[j] u_j` of a sub-expression.
struct Affine {
    drift: Option<Node>,
    gains: Vec<Option<Node>>,
}

impl Affine {
    fn zero(m: usize) -> Affine {
        Affine {
            drift: None,
            gains: vec![None; m],
        }
    }

    fn constant(node: &Node, m: usize) -> Affine {
        Affine {
            drift: Some(node.clone()),
            gains: vec![None; m],
        }
    }

    fn input_free(&self) -> bool {
        self.gains.iter().all(Option::is_none)
    }

    fn first_input(&self) -> Option<usize> {
        self.gains.iter().position(Option::is_some)
    }

    fn map(self, f: impl Fn(Node) -> Node) -> Affine {
        Affine {
            drift: self.drift.map(&f),
            gains: self.gains.into_iter().map(|g| g.map(&f)).collect(),
        }
    }

    fn combine(
        self,
        other: Affine,
        f: impl Fn(Option<Node>, Option<Node>) -> Option<Node>,
    ) -> Affine {
        Affine {
            drift: f(self.drift, other.drift),
            gains: self
                .gains
                .into_iter()
                .zip(other.gains)
                .map(|(a, b)| f(a, b))
                .collect(),
        }
    }
}

fn add(a: Option<Node>, b: Option<Node>, loc: Loc) -> Option<Node> {
    match (a, b) {
        (Some(a), Some(b)) => Some(Node::new(Kind::Bin(Op::Add, Box::new(a), Box::new(b)), loc)),
        (a, None) => a,
        (None, b) => b,
    }
}

fn sub(a: Option<Node>, b: Option<Node>, loc: Loc) -> Option<Node> {
    match (a, b) {
        (Some(a), Some(b)) => Some(Node::new(Kind::Bin(Op::Sub, Box::new(a), Box::new(b)), loc)),
        (a, None) => a,
        (None, Some(b)) => Some(b.negated(loc)),
    }
}

fn is_doc(attr: &Attribute) -> bool {
    attr.path().is_ident("doc")
}

fn name_of(ident: &Ident) -> String {
    ident.unraw().to_string()
}

/// The sections of a declaration, each taken at its first occurrence.
#[derive(Default)]
struct Sections {
    /// The keywords of the sections present.
    seen: HashSet<String>,
    params: Vec<Param>,
    /// The `states` keyword, for spans, and the declared states.
    states: Option<(Ident, Vec<Named>)>,
    /// The `inputs` keyword, for spans, and the declared inputs.
    inputs: Option<(Ident, Vec<Named>)>,
    disturbances: Vec<DisturbanceDecl>,
    dynamics: Vec<Equation>,
    barriers: Vec<BarrierDef>,
    /// The `lyapunov` keyword, for spans, and the function.
    lyapunov: Option<(Ident, Box<Expr>)>,
}

impl Sections {
    fn states(&self) -> &[Named] {
        self.states.as_ref().map_or(&[], |(_, s)| s)
    }

    fn inputs(&self) -> &[Named] {
        self.inputs.as_ref().map_or(&[], |(_, i)| i)
    }
}

/// What the rules share (as serde_derive's `internals::check` passes its container): the
/// names the declaration declares, what earlier rules found, and the errors.
struct Checker<'a> {
    cx: Ctxt,
    /// Every declared name and what it is (the first declaration wins).
    scope: Scope,
    /// Parameters, states, inputs, disturbances and barriers without the duplicates, in
    /// declaration order; a variable's index is its position here.
    params: Vec<&'a Param>,
    states: Vec<Ident>,
    inputs: Vec<Ident>,
    dists: Vec<&'a DisturbanceDecl>,
    barriers: Vec<&'a BarrierDef>,
    /// The state each disturbance enters (`None`: an unknown state, already reported).
    channels: Vec<Option<usize>>,
    /// Whether each state has an equation.
    defined: Vec<bool>,
    /// Whether each disturbance occurs in its own channel.
    dist_seen: Vec<bool>,
    /// No error in the dynamics: `f` and `g` are right, so reachability can be checked.
    dynamics_ok: bool,
}

impl Checker<'_> {
    /// The index of the state named `ident`.
    fn state_index(&self, ident: &Ident) -> Option<usize> {
        match self.scope.names.get(&name_of(ident)) {
            Some(Entity::Var(Var::State(i))) => Some(*i),
            _ => None,
        }
    }

    /// `"; did you mean `px`?"` for a misspelt state, or nothing.
    fn state_hint(&self, ident: &Ident) -> String {
        let names: Vec<String> = self.states.iter().map(name_of).collect();
        crate::expr::closest(&name_of(ident), names.iter())
            .map(|c| format!("; did you mean `{c}`?"))
            .unwrap_or_default()
    }

    /// The declared name of `v`.
    fn var_name(&self, v: Var) -> String {
        let ident = match v {
            Var::Param(i) => self.params.get(i).map(|p| &p.name),
            Var::State(i) => self.states.get(i),
            Var::Input(i) => self.inputs.get(i),
            Var::Dist(i) => self.dists.get(i).map(|d| &d.name),
        };
        ident.map(name_of).unwrap_or_default()
    }

    /// Declares `ident` as `entity`, unless the name is reserved or already declared.
    fn declare(&mut self, ident: &Ident, entity: Entity) -> bool {
        let n = name_of(ident);
        if n == "PI" || n == "E" {
            self.cx.error_spanned(
                ident,
                format!("`{n}` is reserved for the built-in constant; choose another name"),
            );
            return false;
        }
        if let Some(previous) = self.scope.names.get(&n) {
            self.cx.error_spanned(
                ident,
                format!(
                    "duplicate name `{n}`: already declared as {}",
                    previous.describe()
                ),
            );
            return false;
        }
        self.scope.names.insert(n, entity);
        true
    }
}

/// Checks `decl` and computes its structure, reporting every error together.
///
/// Each rule of the [crate documentation](crate#checks) is one function below, run in
/// this order over a shared context; the errors come in the order the rules find them,
/// combined into one [`syn::Error`] (iterate it for each).
pub fn analyze(decl: Declaration) -> syn::Result<Analysis> {
    let Declaration {
        attrs,
        vis,
        name,
        sections,
    } = decl;
    let mut cx = Ctxt::default();
    let sections = check_sections(&mut cx, &name, sections);
    check_item_attributes(&mut cx, &sections);
    let mut ck = declare_names(cx, &sections);
    check_nonempty(&mut ck, &sections);
    let params = check_parameters(&mut ck);
    check_disturbance_channels(&mut ck);
    let equations = check_equations(&mut ck, &sections.dynamics);
    check_every_state_has_dynamics(&mut ck);

    let (n, m) = (ck.states.len(), ck.inputs.len());
    let mut drift = vec![None; n];
    let mut gains: Vec<Vec<Option<Node>>> = vec![vec![None; m]; n];
    for (i, equation) in equations.iter().enumerate() {
        if let Some(node) = equation {
            let split = check_equation(&mut ck, i, node);
            drift[i] = split.drift;
            gains[i] = split.gains;
        }
    }
    check_disturbances_present(&mut ck, &equations);
    check_inputs_used(&mut ck, &equations);
    let (drift_reads, entries) = structure(&drift, gains);

    let barriers: Vec<Function> = ck
        .barriers
        .clone()
        .into_iter()
        .filter_map(|b| {
            let what = format!("barrier `{}`", name_of(&b.name));
            check_function(&mut ck, &b.name, &what, &b.expr)
        })
        .collect();
    let lyapunov = sections
        .lyapunov
        .as_ref()
        .and_then(|(kw, e)| check_function(&mut ck, kw, "the Lyapunov function", e));
    check_reachability(&mut ck, &barriers, &drift_reads, &entries);
    check_constant_names(&mut ck, &name);

    let Checker {
        cx,
        states,
        inputs,
        dists,
        channels,
        ..
    } = ck;
    cx.check()?;
    let disturbances = dists
        .iter()
        .zip(channels)
        .map(|(d, s)| (d.name.clone(), s.unwrap_or_default()))
        .collect();
    Ok(Analysis {
        attrs,
        vis,
        name,
        params,
        states,
        inputs,
        disturbances,
        drift,
        drift_reads,
        entries,
        barriers,
        lyapunov,
    })
}

/// Sections: at most once each; `states`, `inputs` and `dynamics` required.
fn check_sections(cx: &mut Ctxt, name: &Ident, sections: Vec<Section>) -> Sections {
    let mut out = Sections::default();
    for section in sections {
        let key = section.keyword.to_string();
        if out.seen.contains(&key) {
            cx.error_spanned(
                &section.keyword,
                format!("section `{key}` appears more than once"),
            );
            continue;
        }
        out.seen.insert(key);
        match section.body {
            SectionBody::Params(p) => out.params = p,
            SectionBody::States(s) => out.states = Some((section.keyword, s)),
            SectionBody::Inputs(i) => out.inputs = Some((section.keyword, i)),
            SectionBody::Disturbances(d) => out.disturbances = d,
            SectionBody::Dynamics(d) => out.dynamics = d,
            SectionBody::Barriers(b) => out.barriers = b,
            SectionBody::Lyapunov(l) => out.lyapunov = Some((section.keyword, l)),
        }
    }
    for (required, example) in [
        ("states", "states { x, v }"),
        ("inputs", "inputs { u }"),
        ("dynamics", "dynamics { dot(x) = v; dot(v) = u; }"),
    ] {
        if !out.seen.contains(required) {
            cx.error_spanned(
                name,
                format!("`{name}` has no `{required}` section; add one, e.g. `{example}`"),
            );
        }
    }
    out
}

/// Attributes inside the declaration: doc comments only.
fn check_item_attributes(cx: &mut Ctxt, sections: &Sections) {
    let attrs = (sections.params.iter().flat_map(|p| &p.attrs))
        .chain(sections.states().iter().flat_map(|s| &s.attrs))
        .chain(sections.inputs().iter().flat_map(|s| &s.attrs))
        .chain(sections.disturbances.iter().flat_map(|d| &d.attrs))
        .chain(sections.dynamics.iter().flat_map(|e| &e.attrs))
        .chain(sections.barriers.iter().flat_map(|b| &b.attrs));
    for attr in attrs {
        if !is_doc(attr) {
            cx.error_spanned(
                attr,
                "only doc comments are allowed on items inside a declaration",
            );
        }
    }
}

/// Names: unique across parameters, states, inputs, disturbances and barriers, `PI` and
/// `E` reserved. The first declaration wins; later duplicates are reported and dropped.
fn declare_names(cx: Ctxt, sections: &Sections) -> Checker<'_> {
    let mut ck = Checker {
        cx,
        scope: Scope {
            names: HashMap::new(),
        },
        params: Vec::new(),
        states: Vec::new(),
        inputs: Vec::new(),
        dists: Vec::new(),
        barriers: Vec::new(),
        channels: Vec::new(),
        defined: Vec::new(),
        dist_seen: Vec::new(),
        dynamics_ok: true,
    };
    for p in &sections.params {
        if ck.declare(&p.name, Entity::Var(Var::Param(ck.params.len()))) {
            ck.params.push(p);
        }
    }
    for s in sections.states() {
        if ck.declare(&s.name, Entity::Var(Var::State(ck.states.len()))) {
            ck.states.push(s.name.clone());
        }
    }
    for s in sections.inputs() {
        if ck.declare(&s.name, Entity::Var(Var::Input(ck.inputs.len()))) {
            ck.inputs.push(s.name.clone());
        }
    }
    for d in &sections.disturbances {
        if ck.declare(&d.name, Entity::Var(Var::Dist(ck.dists.len()))) {
            ck.dists.push(d);
        }
    }
    for b in &sections.barriers {
        if ck.declare(&b.name, Entity::Barrier) {
            ck.barriers.push(b);
        }
    }
    ck
}

/// A `states` or `inputs` section, when written, declares at least one name.
fn check_nonempty(ck: &mut Checker, sections: &Sections) {
    if let Some((keyword, states)) = &sections.states
        && states.is_empty()
    {
        ck.cx.error_spanned(keyword, "declare at least one state");
    }
    if let Some((keyword, inputs)) = &sections.inputs
        && inputs.is_empty()
    {
        ck.cx.error_spanned(keyword, "declare at least one input");
    }
}

/// Parameters: type `f64` and a constant default (literals, `PI`, `E`).
fn check_parameters(ck: &mut Checker) -> Vec<ParamInfo> {
    let mut infos = Vec::new();
    for p in ck.params.clone() {
        let pname = name_of(&p.name);
        let is_f64 =
            matches!(&p.ty, syn::Type::Path(t) if t.qself.is_none() && t.path.is_ident("f64"));
        if !is_f64 {
            ck.cx.error_spanned(
                &p.ty,
                format!(
                    "parameter `{pname}` has type `{}`; parameters must be `f64`",
                    p.ty.to_token_stream()
                ),
            );
        }
        let Some(default) = &p.default else {
            ck.cx.error_spanned(
                &p.name,
                format!("parameter `{pname}` has no default; write `{pname}: f64 = <value>`"),
            );
            continue;
        };
        let Some(node) = Lowerer::new(&ck.scope, &mut ck.cx.errors).lower(default) else {
            continue;
        };
        let mut vars = Vec::new();
        node.vars(&mut vars);
        let constant = vars.is_empty();
        for (v, loc) in vars {
            let message = format!(
                "the default of `{pname}` must be a constant made of literals, `PI` and `E`; \
                 `{}` is {}",
                ck.var_name(v),
                Entity::Var(v).describe()
            );
            ck.cx.error_at(loc, message);
        }
        if constant {
            infos.push(ParamInfo {
                docs: p.attrs.iter().filter(|a| is_doc(a)).cloned().collect(),
                name: p.name.clone(),
                default: node,
                default_src: compact(&default.to_token_stream().to_string()),
            });
        }
    }
    infos
}

/// Disturbances: declared on a known state, at most one per state.
fn check_disturbance_channels(ck: &mut Checker) {
    let mut channel_of_state: HashMap<usize, String> = HashMap::new();
    for d in ck.dists.clone() {
        let dname = name_of(&d.name);
        let state = ck.state_index(&d.state);
        match state {
            None => {
                let message = format!(
                    "disturbance `{dname}` enters unknown state `{}`{}",
                    name_of(&d.state),
                    ck.state_hint(&d.state)
                );
                ck.cx.error_spanned(&d.state, message);
            }
            Some(i) => {
                if let Some(other) = channel_of_state.get(&i) {
                    let message = format!(
                        "state `{}` already carries disturbance `{other}`; a state carries at \
                         most one disturbance (sum them into one)",
                        name_of(&ck.states[i])
                    );
                    ck.cx.error_spanned(&d.name, message);
                } else {
                    channel_of_state.insert(i, dname);
                }
            }
        }
        ck.channels.push(state);
    }
    ck.dist_seen = vec![false; ck.dists.len()];
}

/// Dynamics: every name known and only supported operations (the lowering), at most one
/// equation per state, none for an undeclared state. Returns the lowered right-hand side
/// of each state's equation (`None`: no equation, or one with errors).
fn check_equations(ck: &mut Checker, dynamics: &[Equation]) -> Vec<Option<Node>> {
    let n = ck.states.len();
    let mut defined = vec![false; n];
    let mut lowered_eqs: Vec<Option<Node>> = vec![None; n];
    for eq in dynamics {
        let before = ck.cx.len();
        let lowered = Lowerer::new(&ck.scope, &mut ck.cx.errors).lower(&eq.rhs);
        if ck.cx.len() > before || lowered.is_none() {
            ck.dynamics_ok = false;
        }
        match ck.state_index(&eq.state) {
            None => {
                ck.dynamics_ok = false;
                let message = format!(
                    "dynamics for unknown state `{}`{}",
                    name_of(&eq.state),
                    ck.state_hint(&eq.state)
                );
                ck.cx.error_spanned(&eq.state, message);
            }
            Some(i) if defined[i] => {
                ck.dynamics_ok = false;
                ck.cx.error_spanned(
                    &eq.state,
                    format!(
                        "duplicate dynamics: `dot({})` is already defined",
                        name_of(&eq.state)
                    ),
                );
            }
            Some(i) => {
                defined[i] = true;
                lowered_eqs[i] = lowered;
            }
        }
    }
    ck.defined = defined;
    lowered_eqs
}

/// Dynamics: every state has an equation.
fn check_every_state_has_dynamics(ck: &mut Checker) {
    for (i, s) in ck.states.iter().enumerate() {
        if !ck.defined[i] {
            ck.dynamics_ok = false;
            let sname = name_of(s);
            ck.cx.error_spanned(
                s,
                format!("state `{sname}` has no dynamics; add `dot({sname}) = ...;`"),
            );
        }
    }
}

/// The rules on one equation `dot(x_i) = node`, in this order: the placement of the
/// disturbances, the `powf` exponents, and the affine split in the inputs, which is
/// returned.
fn check_equation(ck: &mut Checker, i: usize, node: &Node) -> Affine {
    let before = ck.cx.len();
    check_disturbance_terms(ck, i, node);
    check_powf_exponents(ck, node);
    let sname = name_of(&ck.states[i]);
    let split = affine(node, ck.inputs.len(), &sname, &ck.inputs, &mut ck.cx);
    if ck.cx.len() > before {
        ck.dynamics_ok = false;
    }
    split
}

/// Disturbances in `dot(x_i)`: only the one declared on `x_i`, exactly once, as an
/// additive term with coefficient +1.
fn check_disturbance_terms(ck: &mut Checker, i: usize, node: &Node) {
    let sname = name_of(&ck.states[i]);
    let mut occurrences = Vec::new();
    disturbance_terms(node, true, None, &mut occurrences);
    let mut additive_seen: HashSet<usize> = HashSet::new();
    for occ in occurrences {
        let dname = name_of(&ck.dists[occ.dist].name);
        let Some(channel) = ck.channels[occ.dist] else {
            continue;
        };
        if channel != i {
            let channel_name = name_of(&ck.states[channel]);
            ck.cx.error_at(
                occ.loc,
                format!(
                    "disturbance `{dname}` enters `{channel_name}` (declared `{dname} -> \
                     {channel_name}`); it cannot appear in `dot({sname})`"
                ),
            );
            continue;
        }
        ck.dist_seen[occ.dist] = true;
        if let Some(term) = occ.term {
            ck.cx.error_at(
                term,
                format!(
                    "disturbance `{dname}` must enter `dot({sname})` additively with \
                     coefficient +1, as `... + {dname}`; here it is part of a larger term"
                ),
            );
        } else if !occ.positive {
            ck.cx.error_at(
                occ.loc,
                format!(
                    "disturbance `{dname}` enters `dot({sname})` with coefficient -1; it must \
                     enter additively with coefficient +1, as `... + {dname}` (flip the sign \
                     of the disturbance instead)"
                ),
            );
        } else if !additive_seen.insert(occ.dist) {
            ck.cx.error_at(
                occ.loc,
                format!(
                    "disturbance `{dname}` appears more than once in `dot({sname})`; it must \
                     enter exactly once, as `... + {dname}`"
                ),
            );
        }
    }
}

/// `powf` takes a constant exponent: every non-constant name in one is reported.
fn check_powf_exponents(ck: &mut Checker, node: &Node) {
    if let Kind::Powf(_, exponent) = &node.kind {
        let mut vars = Vec::new();
        exponent.vars(&mut vars);
        for (v, loc) in vars {
            if !matches!(v, Var::Param(_)) {
                let message = format!(
                    "the exponent of `powf` must be constant (parameters and literals); `{}` is \
                     {}",
                    ck.var_name(v),
                    Entity::Var(v).describe()
                );
                ck.cx.error_at(loc, message);
            }
        }
    }
    for child in node.children() {
        check_powf_exponents(ck, child);
    }
}

/// Disturbances: each occurs in the equation of its state (when that equation lowered).
fn check_disturbances_present(ck: &mut Checker, equations: &[Option<Node>]) {
    for (k, d) in ck.dists.iter().enumerate() {
        if let Some(i) = ck.channels[k]
            && equations[i].is_some()
            && !ck.dist_seen[k]
        {
            let dname = name_of(&d.name);
            let sname = name_of(&ck.states[i]);
            ck.cx.error_spanned(
                &d.name,
                format!(
                    "disturbance `{dname}` is declared to enter `{sname}`, but `dot({sname})` does \
                     not contain it; add `+ {dname}` to `dot({sname})`"
                ),
            );
        }
    }
}

/// Inputs: every input enters some equation (checked once every equation lowered).
fn check_inputs_used(ck: &mut Checker, equations: &[Option<Node>]) {
    if !equations.iter().all(Option::is_some) {
        return;
    }
    for (j, input) in ck.inputs.iter().enumerate() {
        let used = equations
            .iter()
            .flatten()
            .any(|e| e.any_var(&|v| v == Var::Input(j)));
        if !used {
            ck.dynamics_ok = false;
            ck.cx.error_spanned(
                input,
                format!(
                    "input `{}` does not enter any dynamics equation",
                    name_of(input)
                ),
            );
        }
    }
}

/// The states each `f_i` reads, and the non-zero entries of `g` (row-major) with theirs.
fn structure(
    drift: &[Option<Node>],
    gains: Vec<Vec<Option<Node>>>,
) -> (Vec<Vec<usize>>, Vec<Entry>) {
    let drift_reads = drift
        .iter()
        .map(|f| {
            let mut reads = BTreeSet::new();
            if let Some(f) = f {
                f.state_reads(&mut reads);
            }
            reads.into_iter().collect()
        })
        .collect();
    let mut entries = Vec::new();
    for (i, row) in gains.into_iter().enumerate() {
        for (j, g) in row.into_iter().enumerate() {
            if let Some(coef) = g {
                let mut reads = BTreeSet::new();
                coef.state_reads(&mut reads);
                entries.push(Entry {
                    state: i,
                    input: j,
                    coef,
                    reads: reads.into_iter().collect(),
                });
            }
        }
    }
    (drift_reads, entries)
}

/// Barriers and the Lyapunov function: read no input and no disturbance, and take
/// constant `powf` exponents. `what` names the function in messages.
fn check_function(ck: &mut Checker, fname: &Ident, what: &str, expr: &Expr) -> Option<Function> {
    let lowered = Lowerer::new(&ck.scope, &mut ck.cx.errors).lower(expr)?;
    let mut vars = Vec::new();
    lowered.vars(&mut vars);
    let mut ok = true;
    for (v, loc) in vars {
        if matches!(v, Var::Input(_) | Var::Dist(_)) {
            ok = false;
            let message = format!(
                "{what} reads {} `{}`; barriers and the Lyapunov function may read only \
                 states and parameters",
                Entity::Var(v).noun(),
                ck.var_name(v),
            );
            ck.cx.error_at(loc, message);
        }
    }
    let before = ck.cx.len();
    check_powf_exponents(ck, &lowered);
    if !ok || ck.cx.len() > before {
        return None;
    }
    let mut reads = BTreeSet::new();
    lowered.state_reads(&mut reads);
    Some(Function {
        name: fname.clone(),
        expr: lowered,
        reads: reads.into_iter().collect(),
    })
}

/// Reachability: some input can influence each barrier, checked once the structure of
/// `f` and `g` is known to be right. The closure of the barrier's states under the states
/// their `f` and `g` read must contain a state driven by an input (a non-zero row of `g`).
fn check_reachability(
    ck: &mut Checker,
    barriers: &[Function],
    drift_reads: &[Vec<usize>],
    entries: &[Entry],
) {
    if !ck.dynamics_ok {
        return;
    }
    let driven: BTreeSet<usize> = entries.iter().map(|e| e.state).collect();
    for b in barriers {
        let closure = influence_closure(&b.reads, drift_reads, entries);
        if !closure.is_disjoint(&driven) {
            continue;
        }
        let read_names: Vec<String> = b
            .reads
            .iter()
            .map(|&i| format!("`{}`", name_of(&ck.states[i])))
            .collect();
        let reason = if read_names.is_empty() {
            "it reads no state".to_string()
        } else {
            format!(
                "it reads {}, and no input drives these states or any state their dynamics \
                 depend on",
                read_names.join(", ")
            )
        };
        ck.cx.error_spanned(
            &b.name,
            format!(
                "barrier `{}` can never be influenced by an input: {reason}",
                name_of(&b.name)
            ),
        );
    }
}

/// Names: no two states, inputs, disturbances or barriers give the same upper-case
/// associated constant (`V` and `v` both give `Plant::V`); the later one is reported.
fn check_constant_names(ck: &mut Checker, name: &Ident) {
    let idents = (ck.states.iter())
        .chain(&ck.inputs)
        .chain(ck.dists.iter().map(|d| &d.name))
        .chain(ck.barriers.iter().map(|b| &b.name));
    let mut seen: HashMap<String, &Ident> = HashMap::new();
    for ident in idents {
        let upper = name_of(ident).to_uppercase();
        if let Some(first) = seen.get(&upper) {
            ck.cx.error_spanned(
                ident,
                format!(
                    "`{ident}` and `{first}` both give the constant `{name}::{upper}`; names \
                     must differ in more than case"
                ),
            );
            continue;
        }
        seen.insert(upper, ident);
    }
}

/// `tokens` as written by hand: no spaces around `.` nor before a call's `(`.
fn compact(tokens: &str) -> String {
    let mut out = String::with_capacity(tokens.len());
    let mut chars = tokens.chars().peekable();
    while let Some(c) = chars.next() {
        let next = chars.peek().copied();
        let prev = out.chars().last();
        let drop_space = c == ' '
            && (next == Some('.')
                || prev == Some('.')
                || (next == Some('(') && prev.is_some_and(|p| p.is_alphanumeric() || p == '_')));
        if !drop_space {
            out.push(c);
        }
    }
    out
}

/// The states that can influence the states in `start` along `f` and `g`
/// (the closure `R` of the module docs).
fn influence_closure(
    start: &[usize],
    drift_reads: &[Vec<usize>],
    entries: &[Entry],
) -> BTreeSet<usize> {
    let mut closure: BTreeSet<usize> = start.iter().copied().collect();
    let mut frontier: Vec<usize> = start.to_vec();
    while let Some(s) = frontier.pop() {
        let from_g = entries
            .iter()
            .filter(|e| e.state == s)
            .flat_map(|e| e.reads.iter());
        let from_f = drift_reads.get(s).into_iter().flatten();
        for &r in from_f.chain(from_g) {
            if closure.insert(r) {
                frontier.push(r);
            }
        }
    }
    closure
}

/// One occurrence of a disturbance in an equation.
struct Occurrence {
    dist: usize,
    loc: Loc,
    /// Sign of the occurrence when it is an additive term.
    positive: bool,
    /// The enclosing non-additive term, if the occurrence is inside one.
    term: Option<Loc>,
}

/// Walks the additive skeleton (`+`, `-`, unary `-`) of `node`, recording each disturbance
/// with its sign, or with the outermost non-additive term that contains it.
fn disturbance_terms(node: &Node, positive: bool, term: Option<Loc>, out: &mut Vec<Occurrence>) {
    match (&node.kind, term) {
        (Kind::Var(Var::Dist(k)), _) => out.push(Occurrence {
            dist: *k,
            loc: node.loc,
            positive,
            term,
        }),
        (Kind::Bin(Op::Add, a, b), None) => {
            disturbance_terms(a, positive, None, out);
            disturbance_terms(b, positive, None, out);
        }
        (Kind::Bin(Op::Sub, a, b), None) => {
            disturbance_terms(a, positive, None, out);
            disturbance_terms(b, !positive, None, out);
        }
        (Kind::Neg(a), None) => disturbance_terms(a, !positive, None, out),
        _ => {
            let term = term.or(Some(node.loc));
            for child in node.children() {
                disturbance_terms(child, positive, term, out);
            }
        }
    }
}

/// The affine split of `node` in the inputs; disturbances count as zero (their placement
/// is checked by [`disturbance_terms`]). Non-affine uses of an input are reported.
fn affine(node: &Node, m: usize, eq: &str, inputs: &[Ident], cx: &mut Ctxt) -> Affine {
    if !node.has_input() && !node.has_dist() {
        return Affine::constant(node, m);
    }
    let loc = node.loc;
    let input_name = |j: Option<usize>| {
        j.and_then(|j| inputs.get(j))
            .map(name_of)
            .unwrap_or_default()
    };
    match &node.kind {
        Kind::Var(Var::Input(j)) => {
            let mut a = Affine::zero(m);
            a.gains[*j] = Some(Node::lit(1.0, loc));
            a
        }
        Kind::Var(_) => Affine::zero(m),
        Kind::Neg(a) => affine(a, m, eq, inputs, cx).map(|x| x.negated(loc)),
        Kind::Bin(Op::Add, a, b) => {
            let a = affine(a, m, eq, inputs, cx);
            let b = affine(b, m, eq, inputs, cx);
            a.combine(b, |x, y| add(x, y, loc))
        }
        Kind::Bin(Op::Sub, a, b) => {
            let a = affine(a, m, eq, inputs, cx);
            let b = affine(b, m, eq, inputs, cx);
            a.combine(b, |x, y| sub(x, y, loc))
        }
        Kind::Bin(Op::Mul, l, r) => {
            let a = affine(l, m, eq, inputs, cx);
            let b = affine(r, m, eq, inputs, cx);
            if a.input_free() {
                scale(a.drift, b, m, |k, x| k.times(x, loc))
            } else if b.input_free() {
                scale(b.drift, a, m, |k, x| x.times(k, loc))
            } else {
                cx.error_at(
                    loc,
                    format!(
                        "input `{}` enters `dot({eq})` non-affinely: both factors of this product \
                         depend on inputs (`{}` and `{}`)",
                        input_name(a.first_input()),
                        input_name(a.first_input()),
                        input_name(b.first_input()),
                    ),
                );
                Affine::constant(node, m)
            }
        }
        Kind::Bin(Op::Div, l, r) => {
            let a = affine(l, m, eq, inputs, cx);
            let b = affine(r, m, eq, inputs, cx);
            if b.input_free() {
                scale(b.drift, a, m, |k, x| x.divided_by(k, loc))
            } else {
                cx.error_at(
                    r.loc,
                    format!(
                        "input `{}` enters `dot({eq})` non-affinely: it appears in a denominator",
                        input_name(b.first_input())
                    ),
                );
                Affine::constant(node, m)
            }
        }
        Kind::Lit(_)
        | Kind::Const(_)
        | Kind::Call1(..)
        | Kind::Call2(..)
        | Kind::Powi(..)
        | Kind::Powf(..) => {
            if node.has_input() {
                let function = match &node.kind {
                    Kind::Call1(f, _) => f.name(),
                    Kind::Call2(f, _, _) => f.name(),
                    Kind::Powi(..) => "powi",
                    _ => "powf",
                };
                cx.error_at(
                    loc,
                    format!(
                        "input `{}` enters `dot({eq})` non-affinely through `{function}`; inputs \
                         may only be added or multiplied by input-free factors",
                        input_name(node.first_input())
                    ),
                );
            }
            Affine::constant(node, m)
        }
    }
}

/// `k * a` (or `a / k`) componentwise; a structurally zero or literal-zero `k` gives zero.
fn scale(k: Option<Node>, a: Affine, m: usize, f: impl Fn(Node, Node) -> Node) -> Affine {
    match k {
        Some(k) if k.as_lit() != Some(0.0) => a.map(|x| f(k.clone(), x)),
        _ => Affine::zero(m),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proc_macro2::Span;

    fn analyze_str(src: &str) -> syn::Result<Analysis> {
        analyze(syn::parse_str(src)?)
    }

    fn messages(src: &str) -> Vec<String> {
        match analyze_str(src) {
            Ok(_) => Vec::new(),
            Err(e) => e.into_iter().map(|e| e.to_string()).collect(),
        }
    }

    pub(crate) const UAV: &str = "pub struct Uav {
        params { va: f64 = 15.0, xb: f64 = 230.0, yb: f64 = 40.0 }
        states { px, py, psi, theta, theta_dot }
        inputs { u_psi, u_theta }
        disturbances { wx -> px, wy -> py }
        dynamics {
            dot(px) = va * psi.cos() + wx;
            dot(py) = va * psi.sin() + wy;
            dot(psi) = u_psi;
            dot(theta) = theta_dot;
            dot(theta_dot) = u_theta;
        }
        barriers { x_low = xb + px; x_high = xb - px; y_low = yb + py; y_high = yb - py; }
        lyapunov = px * px + py * py;
    }";

    #[test]
    fn uav_structure() {
        let a = analyze_str(UAV).expect("valid");
        assert_eq!(
            a.drift_reads,
            vec![vec![2], vec![2], vec![], vec![4], vec![]]
        );
        let entries: Vec<(usize, usize, Vec<usize>)> = a
            .entries
            .iter()
            .map(|e| (e.state, e.input, e.reads.clone()))
            .collect();
        assert_eq!(entries, vec![(2, 0, vec![]), (4, 1, vec![])]);
        let reads: Vec<Vec<usize>> = a.barriers.iter().map(|b| b.reads.clone()).collect();
        assert_eq!(reads, vec![vec![0], vec![0], vec![1], vec![1]]);
        assert_eq!(
            a.lyapunov.as_ref().map(|l| l.reads.clone()),
            Some(vec![0, 1])
        );
        assert!(a.drift[2].is_none() && a.drift[4].is_none());
        assert_eq!(
            a.disturbances.iter().map(|d| d.1).collect::<Vec<_>>(),
            [0, 1]
        );
    }

    #[test]
    fn affine_split_of_sums_products_and_quotients() {
        let a = analyze_str(
            "struct S {
                params { k: f64 = 2.0 }
                states { x, y }
                inputs { u, v }
                dynamics {
                    dot(x) = -(x * (u - y) + k) / x.cos() + v * 0.0;
                    dot(y) = (2.0 * x) * (v + u * y) - u / k;
                }
                barriers { b = x }
            }",
        )
        .expect("valid");
        let entries: Vec<(usize, usize, Vec<usize>)> = a
            .entries
            .iter()
            .map(|e| (e.state, e.input, e.reads.clone()))
            .collect();
        // g[x][u] = -x / cos x; v * 0.0 is structurally zero; g[y][u] = 2x y - 1/k;
        // g[y][v] = 2x.
        assert_eq!(
            entries,
            vec![(0, 0, vec![0]), (1, 0, vec![0, 1]), (1, 1, vec![0])]
        );
        assert_eq!(a.drift_reads, vec![vec![0, 1], vec![]]);
    }

    #[test]
    fn compact_token_text() {
        assert_eq!(compact("(0.25) . sqrt ()"), "(0.25).sqrt()");
        assert_eq!(compact("PI / (3.0)"), "PI / (3.0)");
        assert_eq!(compact("2.0 . powi (- 2)"), "2.0.powi(- 2)");
    }

    #[test]
    fn influence_closure_follows_drift_and_gain() {
        // x0' = x1, x1' = x2 * u0, x2' = 0: from {0}: 0 -> 1 -> 2 (through g's reads).
        let drift_reads = vec![vec![1], vec![], vec![]];
        let loc = Loc::at(Span::call_site());
        let entries = vec![Entry {
            state: 1,
            input: 0,
            coef: Node::lit(1.0, loc),
            reads: vec![2],
        }];
        let c = influence_closure(&[0], &drift_reads, &entries);
        assert_eq!(c.into_iter().collect::<Vec<_>>(), [0, 1, 2]);
        let c = influence_closure(&[2], &drift_reads, &entries);
        assert_eq!(c.into_iter().collect::<Vec<_>>(), [2]);
    }

    #[test]
    fn all_errors_are_reported_together() {
        let msgs = messages(
            "struct S {
                params { k: f32 = 1.0, q: f64, k: f64 = 2.0 }
                states { x, y, z }
                inputs { u, v }
                disturbances { w -> x, wq -> nope }
                dynamics {
                    dot(x) = 2.0 * w + u * u;
                    dot(y) = x.floor() + v / u;
                    dot(y) = 1.0;
                    dot(q2) = 0.0;
                }
                barriers { b = x + u; }
            }",
        );
        let expected = [
            "duplicate name `k`",
            "parameter `k` has type `f32`",
            "parameter `q` has no default",
            "disturbance `wq` enters unknown state `nope`",
            "unsupported function `floor`",
            "duplicate dynamics: `dot(y)`",
            "dynamics for unknown state `q2`",
            "state `z` has no dynamics",
            "disturbance `w` must enter `dot(x)` additively",
            "input `u` enters `dot(x)` non-affinely: both factors",
            "barrier `b` reads input `u`",
        ];
        assert_eq!(msgs.len(), expected.len(), "{msgs:#?}");
        for (m, e) in msgs.iter().zip(expected) {
            assert!(m.starts_with(e), "{m:?} should start with {e:?}");
        }
    }

    #[test]
    fn disturbance_rules() {
        let base = |eqs: &str| {
            messages(&format!(
                "struct S {{ states {{ x, y }} inputs {{ u }} disturbances {{ w -> x }}
                 dynamics {{ {eqs} }} barriers {{ b = x + y }} }}"
            ))
        };
        assert!(base("dot(x) = y - (u - w); dot(y) = u;").is_empty());
        assert!(base("dot(x) = -(-w) + u; dot(y) = u;").is_empty());
        let m = base("dot(x) = u - w; dot(y) = u;");
        assert!(m[0].contains("coefficient -1"), "{m:?}");
        let m = base("dot(x) = u + w * x; dot(y) = u;");
        assert!(m[0].contains("part of a larger term"), "{m:?}");
        let m = base("dot(x) = u + w + w; dot(y) = u;");
        assert!(m[0].contains("more than once"), "{m:?}");
        let m = base("dot(x) = u; dot(y) = u + w;");
        assert_eq!(m.len(), 2, "{m:?}");
        assert!(m[0].contains("cannot appear in `dot(y)`"), "{m:?}");
        assert!(m[1].contains("does not contain it"), "{m:?}");
    }

    #[test]
    fn names_that_differ_only_in_case() {
        let m = messages(
            "struct Plant { states { x, v } inputs { u } dynamics { dot(x) = v; dot(v) = u; }
               barriers { V = 1.0 - x; } }",
        );
        assert_eq!(
            m,
            ["`V` and `v` both give the constant `Plant::V`; names must differ in more than case"]
        );
        // Across every group, raw names unescaped; parameters are fields, not constants.
        let m = messages(
            "struct P { params { X: f64 = 1.0 } states { x, r#type } inputs { U, u }
               disturbances { TYPE -> x } dynamics { dot(x) = U + u + TYPE; dot(r#type) = x; }
               barriers { b = x; } }",
        );
        assert_eq!(m.len(), 2, "{m:?}");
        assert!(
            m[0].starts_with("`u` and `U` both give the constant `P::U`"),
            "{m:?}"
        );
        assert!(
            m[1].starts_with("`TYPE` and `r#type` both give the constant `P::TYPE`"),
            "{m:?}"
        );
    }

    #[test]
    fn reachability_and_unused_inputs() {
        let m = messages(
            "struct S { states { x, y, z } inputs { u, v }
               dynamics { dot(x) = y; dot(y) = u; dot(z) = z; }
               barriers { ok = x; far = z; constant = 1.0; } }",
        );
        assert_eq!(m.len(), 1, "{m:?}");
        assert!(m[0].starts_with("input `v` does not enter"));
        // `v` is unused, so the structure is not checked further.
        let m = messages(
            "struct S { states { x, y, z } inputs { u }
               dynamics { dot(x) = y; dot(y) = u; dot(z) = z; }
               barriers { ok = x; far = z; constant = 1.0; } }",
        );
        assert_eq!(m.len(), 2, "{m:?}");
        assert!(
            m[0].starts_with("barrier `far` can never be influenced by an input: it reads `z`")
        );
        assert!(m[1].starts_with(
            "barrier `constant` can never be influenced by an input: it reads no state"
        ));
        // y reads x, whose rate the input drives (with a gain reading z).
        assert!(
            messages(
                "struct S { states { x, y, z } inputs { u }
               dynamics { dot(x) = z * u; dot(y) = x; dot(z) = 0.0; }
               barriers { b = y; } }"
            )
            .is_empty()
        );
    }
}
