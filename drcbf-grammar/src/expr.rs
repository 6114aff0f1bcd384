//! The expression language and its intermediate representation.
//!
//! A right-hand side is parsed by syn as a Rust expression and lowered to [`Node`], a
//! small tree over the operations `drcbf::Scalar` provides:
//!
//! ```text
//! e := literal | name | PI | E | (e) | -e | e + e | e - e | e * e | e / e
//!    | e.powi(INT) | e.powf(c) | e.sqrt() | e.exp() | e.ln() | e.sin() | e.cos()
//!    | e.tan() | e.atan() | e.sinh() | e.cosh() | e.tanh() | e.atan2(e) | e.hypot(e)
//! ```
//!
//! where `INT` is an integer literal (possibly negative) and `c` an expression without
//! states, inputs or disturbances (checked in [`crate::check`]). Lowering reports every
//! construct outside this language with a span on it, and keeps going so that all
//! mistakes of a declaration surface in one compile.

use std::collections::{BTreeSet, HashMap};

use proc_macro2::{Span, TokenStream};
use quote::{ToTokens, quote};
use syn::{BinOp, Expr, Lit, UnOp};

/// A source range (first and last token), so that an error underlines a whole
/// sub-expression on stable Rust.
#[derive(Clone, Copy, Debug)]
pub struct Loc {
    start: Span,
    end: Span,
}

impl Loc {
    /// The range covered by `tokens`.
    pub fn of(tokens: &impl ToTokens) -> Loc {
        let stream = tokens.to_token_stream();
        let mut iter = stream.into_iter();
        let first = iter.next().map(|t| t.span());
        let last = iter.last().map(|t| t.span()).or(first);
        match (first, last) {
            (Some(start), Some(end)) => Loc { start, end },
            _ => Loc::at(Span::call_site()),
        }
    }

    /// A single-token range.
    pub fn at(span: Span) -> Loc {
        Loc {
            start: span,
            end: span,
        }
    }

    /// The span of the first token.
    pub fn start(self) -> Span {
        self.start
    }

    /// The span of the last token.
    pub fn end(self) -> Span {
        self.end
    }

    /// The whole range as one span where the spans can be joined (always at run time,
    /// on nightly compilers in a macro), else the first token's.
    pub fn span(self) -> Span {
        self.start.join(self.end).unwrap_or(self.start)
    }

    /// An error spanning this range.
    pub fn error(self, message: impl std::fmt::Display) -> syn::Error {
        let start = proc_macro2::Ident::new("start", self.start);
        let end = proc_macro2::Ident::new("end", self.end);
        let tokens: TokenStream = quote!(#start #end);
        syn::Error::new_spanned(tokens, message)
    }
}

/// What a name in an expression refers to (index in its declaration list).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Var {
    /// A parameter (a field of the struct).
    Param(usize),
    /// A state `x_i`.
    State(usize),
    /// An input `u_j`.
    Input(usize),
    /// A disturbance `d_k`.
    Dist(usize),
}

/// The built-in constants.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Const {
    /// `PI`
    Pi,
    /// `E`
    E,
}

/// The elementary functions of one argument.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Func1 {
    /// `a.sqrt()`
    Sqrt,
    /// `a.exp()`
    Exp,
    /// `a.ln()`
    Ln,
    /// `a.sin()`
    Sin,
    /// `a.cos()`
    Cos,
    /// `a.tan()`
    Tan,
    /// `a.atan()`
    Atan,
    /// `a.sinh()`
    Sinh,
    /// `a.cosh()`
    Cosh,
    /// `a.tanh()`
    Tanh,
}

/// The elementary functions of two arguments (`a.f(b)`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Func2 {
    /// `a.atan2(b)`: the angle of the point `(b, a)`.
    Atan2,
    /// `a.hypot(b)`: `sqrt(a^2 + b^2)`.
    Hypot,
}

/// The four arithmetic operations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Op {
    /// `a + b`
    Add,
    /// `a - b`
    Sub,
    /// `a * b`
    Mul,
    /// `a / b`
    Div,
}

impl Func1 {
    const ALL: [Func1; 10] = [
        Func1::Sqrt,
        Func1::Exp,
        Func1::Ln,
        Func1::Sin,
        Func1::Cos,
        Func1::Tan,
        Func1::Atan,
        Func1::Sinh,
        Func1::Cosh,
        Func1::Tanh,
    ];

    /// The method name, identical in `f64` and `Scalar`.
    pub fn name(self) -> &'static str {
        match self {
            Func1::Sqrt => "sqrt",
            Func1::Exp => "exp",
            Func1::Ln => "ln",
            Func1::Sin => "sin",
            Func1::Cos => "cos",
            Func1::Tan => "tan",
            Func1::Atan => "atan",
            Func1::Sinh => "sinh",
            Func1::Cosh => "cosh",
            Func1::Tanh => "tanh",
        }
    }

    fn from_name(name: &str) -> Option<Func1> {
        Func1::ALL.into_iter().find(|f| f.name() == name)
    }
}

impl Func2 {
    /// The method name, identical in `f64` and `Scalar`.
    pub fn name(self) -> &'static str {
        match self {
            Func2::Atan2 => "atan2",
            Func2::Hypot => "hypot",
        }
    }

    fn from_name(name: &str) -> Option<Func2> {
        [Func2::Atan2, Func2::Hypot]
            .into_iter()
            .find(|f| f.name() == name)
    }
}

/// The list of supported methods, for error messages.
pub const SUPPORTED: &str = "powi, powf, sqrt, exp, ln, sin, cos, tan, atan, sinh, cosh, tanh, \
                             atan2, hypot";

/// One node of an expression tree.
#[derive(Clone, Debug)]
pub struct Node {
    /// What the node computes.
    pub kind: Kind,
    /// Where it was written.
    pub loc: Loc,
}

/// The operations of the expression language.
#[derive(Clone, Debug)]
pub enum Kind {
    /// A numeric literal.
    Lit(f64),
    /// `PI` or `E`.
    Const(Const),
    /// A declared name.
    Var(Var),
    /// `-a`
    Neg(Box<Node>),
    /// `a op b`
    Bin(Op, Box<Node>, Box<Node>),
    /// `a.f()`
    Call1(Func1, Box<Node>),
    /// `a.f(b)`
    Call2(Func2, Box<Node>, Box<Node>),
    /// `a.powi(n)`
    Powi(Box<Node>, i32),
    /// `a.powf(p)` with a constant `p`
    Powf(Box<Node>, Box<Node>),
}

impl Node {
    /// A node of `kind` at `loc`.
    pub fn new(kind: Kind, loc: Loc) -> Node {
        Node { kind, loc }
    }

    /// The literal `value` at `loc`.
    pub fn lit(value: f64, loc: Loc) -> Node {
        Node::new(Kind::Lit(value), loc)
    }

    /// The literal value of this node, if it is one.
    pub fn as_lit(&self) -> Option<f64> {
        match self.kind {
            Kind::Lit(v) => Some(v),
            _ => None,
        }
    }

    /// The direct children of this node.
    pub fn children(&self) -> Vec<&Node> {
        match &self.kind {
            Kind::Lit(_) | Kind::Const(_) | Kind::Var(_) => Vec::new(),
            Kind::Neg(a) | Kind::Call1(_, a) | Kind::Powi(a, _) => vec![a],
            Kind::Bin(_, a, b) | Kind::Call2(_, a, b) | Kind::Powf(a, b) => vec![a, b],
        }
    }

    /// Every variable occurrence, with its location, in source order.
    pub fn vars(&self, out: &mut Vec<(Var, Loc)>) {
        if let Kind::Var(v) = self.kind {
            out.push((v, self.loc));
        }
        for child in self.children() {
            child.vars(out);
        }
    }

    /// Whether any variable satisfies `pred`.
    pub fn any_var(&self, pred: &impl Fn(Var) -> bool) -> bool {
        match self.kind {
            Kind::Var(v) => pred(v),
            _ => self.children().into_iter().any(|c| c.any_var(pred)),
        }
    }

    /// Whether the node reads no state, input or disturbance (parameters and literals
    /// only), so it can be evaluated once as an `f64`.
    pub fn is_constant(&self) -> bool {
        !self.any_var(&|v| !matches!(v, Var::Param(_)))
    }

    /// Whether the node depends on an input.
    pub fn has_input(&self) -> bool {
        self.any_var(&|v| matches!(v, Var::Input(_)))
    }

    /// Whether the node depends on a disturbance.
    pub fn has_dist(&self) -> bool {
        self.any_var(&|v| matches!(v, Var::Dist(_)))
    }

    /// The first input the node depends on, in source order.
    pub fn first_input(&self) -> Option<usize> {
        let mut vars = Vec::new();
        self.vars(&mut vars);
        vars.into_iter().find_map(|(v, _)| match v {
            Var::Input(j) => Some(j),
            _ => None,
        })
    }

    /// Adds the indices of the states the node reads to `out`.
    pub fn state_reads(&self, out: &mut BTreeSet<usize>) {
        let mut vars = Vec::new();
        self.vars(&mut vars);
        out.extend(vars.into_iter().filter_map(|(v, _)| match v {
            Var::State(i) => Some(i),
            _ => None,
        }));
    }

    /// `-a`, folding literals and double negation.
    pub fn negated(self, loc: Loc) -> Node {
        match self.kind {
            Kind::Lit(v) => Node::lit(-v, loc),
            Kind::Neg(inner) => *inner,
            kind => Node::new(Kind::Neg(Box::new(Node::new(kind, self.loc))), loc),
        }
    }

    /// `a * b`, dropping factors that are the literal one.
    pub fn times(self, other: Node, loc: Loc) -> Node {
        match (self.as_lit(), other.as_lit()) {
            (Some(1.0), _) => other,
            (_, Some(1.0)) => self,
            (Some(-1.0), _) => other.negated(loc),
            (_, Some(-1.0)) => self.negated(loc),
            _ => Node::new(Kind::Bin(Op::Mul, Box::new(self), Box::new(other)), loc),
        }
    }

    /// `a / b`, dropping a denominator that is the literal one.
    pub fn divided_by(self, other: Node, loc: Loc) -> Node {
        match other.as_lit() {
            Some(1.0) => self,
            _ => Node::new(Kind::Bin(Op::Div, Box::new(self), Box::new(other)), loc),
        }
    }
}

/// What a declared name is, for lookups and messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Entity {
    /// A name expressions may read.
    Var(Var),
    /// A barrier name (not readable in expressions).
    Barrier,
}

impl Entity {
    /// `"parameter"`, `"state"`, ...
    pub(crate) fn noun(self) -> &'static str {
        match self {
            Entity::Var(Var::Param(_)) => "parameter",
            Entity::Var(Var::State(_)) => "state",
            Entity::Var(Var::Input(_)) => "input",
            Entity::Var(Var::Dist(_)) => "disturbance",
            Entity::Barrier => "barrier",
        }
    }

    /// `"a parameter"`, `"a state"`, ...
    pub(crate) fn describe(self) -> &'static str {
        match self {
            Entity::Var(Var::Param(_)) => "a parameter",
            Entity::Var(Var::State(_)) => "a state",
            Entity::Var(Var::Input(_)) => "an input",
            Entity::Var(Var::Dist(_)) => "a disturbance",
            Entity::Barrier => "a barrier",
        }
    }
}

/// The names in scope of every expression of a declaration.
pub(crate) struct Scope {
    /// Declared names and what they are (the first declaration wins on duplicates).
    pub(crate) names: HashMap<String, Entity>,
}

/// Lowers syn expressions to [`Node`]s, collecting errors.
pub(crate) struct Lowerer<'a> {
    scope: &'a Scope,
    errors: &'a mut Vec<syn::Error>,
}

impl<'a> Lowerer<'a> {
    /// A lowerer reading names from `scope` and pushing errors to `errors`.
    pub(crate) fn new(scope: &'a Scope, errors: &'a mut Vec<syn::Error>) -> Self {
        Lowerer { scope, errors }
    }

    fn fail(&mut self, loc: Loc, message: impl std::fmt::Display) -> Option<Node> {
        self.errors.push(loc.error(message));
        None
    }

    /// The tree of `expr`, or `None` if it contains an error (all of which are reported).
    pub(crate) fn lower(&mut self, expr: &Expr) -> Option<Node> {
        let loc = Loc::of(expr);
        match expr {
            Expr::Paren(p) => self.lower(&p.expr),
            Expr::Group(g) => self.lower(&g.expr),
            Expr::Lit(l) => self.literal(&l.lit),
            Expr::Path(p) => {
                if p.qself.is_some() || p.path.segments.len() != 1 || p.path.leading_colon.is_some()
                {
                    return self.fail(
                        loc,
                        "paths are not supported in expressions; write a declared name, `PI` or `E`",
                    );
                }
                let segment = &p.path.segments[0];
                if !segment.arguments.is_none() {
                    return self.fail(loc, "generic arguments are not supported in expressions");
                }
                self.name(&segment.ident, loc)
            }
            Expr::Unary(u) => match u.op {
                UnOp::Neg(_) => {
                    let inner = self.lower(&u.expr)?;
                    Some(inner.negated(loc))
                }
                _ => self.fail(
                    Loc::of(&u.op),
                    format!(
                        "unsupported operator `{}`; supported: + - * / and unary -",
                        u.op.to_token_stream()
                    ),
                ),
            },
            Expr::Binary(b) => {
                let op = match b.op {
                    BinOp::Add(_) => Some(Op::Add),
                    BinOp::Sub(_) => Some(Op::Sub),
                    BinOp::Mul(_) => Some(Op::Mul),
                    BinOp::Div(_) => Some(Op::Div),
                    _ => None,
                };
                let left = self.lower(&b.left);
                let right = self.lower(&b.right);
                let Some(op) = op else {
                    return self.fail(
                        Loc::of(&b.op),
                        format!(
                            "unsupported operator `{}`; supported: + - * / and unary -",
                            b.op.to_token_stream()
                        ),
                    );
                };
                Some(Node::new(
                    Kind::Bin(op, Box::new(left?), Box::new(right?)),
                    loc,
                ))
            }
            Expr::MethodCall(m) => self.method(m, loc),
            Expr::Field(f) if matches!(&*f.base, Expr::Path(p) if p.path.is_ident("self")) => {
                let member = f.member.to_token_stream();
                self.fail(
                    loc,
                    format!("write `{member}`: parameters are read by their name, without `self.`"),
                )
            }
            Expr::Call(c) => {
                for arg in &c.args {
                    self.lower(arg);
                }
                let name = match &*c.func {
                    Expr::Path(p) if p.path.get_ident().is_some() => p.path.get_ident().cloned(),
                    _ => None,
                };
                let Some(name) = name else {
                    return self.fail(loc, "unsupported call; use method syntax such as `x.sin()`");
                };
                let fname = name.to_string();
                let floc = Loc::at(name.span());
                if fname == "dot" {
                    return self.fail(
                        loc,
                        "`dot(..)` may appear only on the left-hand side of a dynamics equation",
                    );
                }
                let args: Vec<String> = c
                    .args
                    .iter()
                    .map(|a| match a {
                        Expr::Path(_) | Expr::Lit(_) | Expr::MethodCall(_) | Expr::Paren(_) => {
                            a.to_token_stream().to_string()
                        }
                        _ => format!("({})", a.to_token_stream()),
                    })
                    .collect();
                let arg = |i: usize, default: &str| {
                    args.get(i).cloned().unwrap_or_else(|| default.to_string())
                };
                let hint = if Func1::from_name(&fname).is_some() {
                    Some(format!("{}.{fname}()", arg(0, "x")))
                } else if Func2::from_name(&fname).is_some() || fname == "powi" || fname == "powf" {
                    Some(format!("{}.{fname}({})", arg(0, "x"), arg(1, "y")))
                } else {
                    None
                };
                if let Some(hint) = hint {
                    return self.fail(
                        floc,
                        format!(
                            "free-function syntax `{fname}(..)` is not supported; write `{hint}`"
                        ),
                    );
                }
                self.fail(
                    floc,
                    format!("unsupported function `{fname}`; supported: {SUPPORTED}"),
                )
            }
            _ => self.fail(
                loc,
                "unsupported expression; expressions may use literals, declared names, `PI`, `E`, \
                 + - * /, unary -, parentheses and the methods powi, powf, sqrt, exp, ln, sin, \
                 cos, tan, atan, sinh, cosh, tanh, atan2, hypot",
            ),
        }
    }

    fn literal(&mut self, lit: &Lit) -> Option<Node> {
        let loc = Loc::of(lit);
        let (digits, suffix) = match lit {
            Lit::Float(f) => (f.base10_digits().to_string(), f.suffix().to_string()),
            Lit::Int(i) => (i.base10_digits().to_string(), i.suffix().to_string()),
            _ => return self.fail(loc, "only numeric literals are supported in expressions"),
        };
        if !suffix.is_empty() && suffix != "f64" {
            return self.fail(
                loc,
                format!("literal suffix `{suffix}` is not supported; numbers are f64"),
            );
        }
        match digits.parse::<f64>() {
            Ok(v) if v.is_finite() => Some(Node::lit(v, loc)),
            _ => self.fail(loc, "literal does not fit in an f64"),
        }
    }

    fn name(&mut self, ident: &syn::Ident, loc: Loc) -> Option<Node> {
        let name = syn::ext::IdentExt::unraw(ident).to_string();
        match name.as_str() {
            "PI" => return Some(Node::new(Kind::Const(Const::Pi), loc)),
            "E" => return Some(Node::new(Kind::Const(Const::E), loc)),
            _ => {}
        }
        match self.scope.names.get(&name) {
            Some(Entity::Var(v)) => Some(Node::new(Kind::Var(*v), loc)),
            Some(Entity::Barrier) => self.fail(
                loc,
                format!(
                    "`{name}` is a barrier; expressions may read parameters, states, inputs and \
                     disturbances"
                ),
            ),
            None => {
                let hint = closest(&name, self.scope.names.keys())
                    .map(|c| format!("; did you mean `{c}`?"))
                    .unwrap_or_default();
                self.fail(
                    loc,
                    format!(
                        "unknown name `{name}`: not a declared parameter, state, input or \
                         disturbance{hint}"
                    ),
                )
            }
        }
    }

    fn method(&mut self, m: &syn::ExprMethodCall, loc: Loc) -> Option<Node> {
        let receiver = self.lower(&m.receiver);
        let method = m.method.to_string();
        let mloc = Loc::at(m.method.span());
        if let Some(t) = &m.turbofish {
            return self.fail(Loc::of(t), "turbofish arguments are not supported");
        }
        let nargs = m.args.len();
        let arity = |this: &mut Self, want: usize| -> bool {
            if nargs == want {
                return true;
            }
            let what = match want {
                0 => "no arguments",
                _ => "one argument",
            };
            this.errors
                .push(mloc.error(format!("`{method}` takes {what}, found {nargs}")));
            false
        };
        if method == "powi" {
            if !arity(self, 1) {
                return None;
            }
            let n = integer_literal(&m.args[0]);
            let receiver = receiver?;
            return match n {
                Some(n) => Some(Node::new(Kind::Powi(Box::new(receiver), n), loc)),
                None => self.fail(
                    Loc::of(&m.args[0]),
                    "`powi` needs an integer literal exponent such as `x.powi(2)` or \
                     `x.powi(-1)`; for a real exponent use `powf`",
                ),
            };
        }
        if method == "powf" {
            if !arity(self, 1) {
                return None;
            }
            let exponent = self.lower(&m.args[0]);
            return Some(Node::new(
                Kind::Powf(Box::new(receiver?), Box::new(exponent?)),
                loc,
            ));
        }
        if let Some(f) = Func1::from_name(&method) {
            if !arity(self, 0) {
                return None;
            }
            return Some(Node::new(Kind::Call1(f, Box::new(receiver?)), loc));
        }
        if let Some(f) = Func2::from_name(&method) {
            if !arity(self, 1) {
                return None;
            }
            let other = self.lower(&m.args[0]);
            return Some(Node::new(
                Kind::Call2(f, Box::new(receiver?), Box::new(other?)),
                loc,
            ));
        }
        for arg in &m.args {
            self.lower(arg);
        }
        self.fail(
            mloc,
            format!("unsupported function `{method}`; supported: {SUPPORTED}"),
        )
    }
}

/// The value of an integer literal, possibly negated or parenthesised, if it fits `i32`.
fn integer_literal(expr: &Expr) -> Option<i32> {
    fn value(expr: &Expr) -> Option<i64> {
        match expr {
            Expr::Paren(p) => value(&p.expr),
            Expr::Group(g) => value(&g.expr),
            Expr::Unary(syn::ExprUnary {
                op: UnOp::Neg(_),
                expr,
                ..
            }) => value(expr).map(|v| -v),
            Expr::Lit(syn::ExprLit {
                lit: Lit::Int(i), ..
            }) if i.suffix().is_empty() || i.suffix() == "i32" => i.base10_parse().ok(),
            _ => None,
        }
    }
    value(expr).and_then(|v| i32::try_from(v).ok())
}

/// The declared name closest to `name` (edit distance at most 2), for hints.
pub(crate) fn closest<'s>(
    name: &str,
    candidates: impl Iterator<Item = &'s String>,
) -> Option<&'s str> {
    let mut best: Option<(usize, &str)> = None;
    for candidate in candidates {
        let d = edit_distance(name, candidate);
        let better = match best {
            None => true,
            Some((bd, bc)) => d < bd || (d == bd && candidate.as_str() < bc),
        };
        if d <= 2 && d < name.chars().count().max(1) && better {
            best = Some((d, candidate));
        }
    }
    best.map(|(_, c)| c)
}

/// Levenshtein distance.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let up = row[j + 1];
            row[j + 1] = (up + 1).min(row[j] + 1).min(diag + usize::from(ca != *cb));
            diag = up;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scope() -> Scope {
        let mut names = HashMap::new();
        names.insert("k".to_string(), Entity::Var(Var::Param(0)));
        names.insert("px".to_string(), Entity::Var(Var::State(0)));
        names.insert("py".to_string(), Entity::Var(Var::State(1)));
        names.insert("u".to_string(), Entity::Var(Var::Input(0)));
        names.insert("w".to_string(), Entity::Var(Var::Dist(0)));
        names.insert("b0".to_string(), Entity::Barrier);
        Scope { names }
    }

    fn lower(src: &str) -> (Option<Node>, Vec<String>) {
        let scope = scope();
        let mut errors = Vec::new();
        let expr: Expr = syn::parse_str(src).expect("expression");
        let node = Lowerer::new(&scope, &mut errors).lower(&expr);
        (node, errors.iter().map(|e| e.to_string()).collect())
    }

    #[test]
    fn lowers_the_whole_language() {
        let (node, errors) = lower(
            "-(k * px.cos() + 2 / py.powi(-2) - px.powf(k / 2.0)) + px.atan2(py) + \
             px.hypot(PI) * E + py.sqrt().exp().ln().sin().tan().atan().sinh().cosh().tanh() + u + w",
        );
        assert!(errors.is_empty(), "{errors:?}");
        let node = node.expect("node");
        let mut vars = Vec::new();
        node.vars(&mut vars);
        let vars: Vec<Var> = vars.into_iter().map(|(v, _)| v).collect();
        assert_eq!(
            vars,
            [
                Var::Param(0),
                Var::State(0),
                Var::State(1),
                Var::State(0),
                Var::Param(0),
                Var::State(0),
                Var::State(1),
                Var::State(0),
                Var::State(1),
                Var::Input(0),
                Var::Dist(0),
            ]
        );
        assert!(node.has_input() && node.has_dist() && !node.is_constant());
    }

    #[test]
    fn reports_every_error_of_an_expression() {
        let (node, errors) = lower("px.floor() + sin(py) + pz % 2 + b0 + px.powi(2.0) + dot(px)");
        assert!(node.is_none());
        assert_eq!(errors.len(), 7, "{errors:?}");
        assert!(errors[0].starts_with("unsupported function `floor`"));
        assert_eq!(
            errors[1],
            "free-function syntax `sin(..)` is not supported; write `py.sin()`"
        );
        assert!(errors[2].starts_with("unknown name `pz`"));
        assert!(errors[2].ends_with("did you mean `px`?"));
        assert!(errors[3].starts_with("unsupported operator `%`"));
        assert!(errors[4].starts_with("`b0` is a barrier"));
        assert!(errors[5].starts_with("`powi` needs an integer literal"));
        assert!(errors[6].starts_with("`dot(..)` may appear only"));
    }

    #[test]
    fn literals_and_integer_exponents() {
        assert_eq!(integer_literal(&syn::parse_str("-(3)").unwrap()), Some(-3));
        assert_eq!(integer_literal(&syn::parse_str("2").unwrap()), Some(2));
        assert_eq!(integer_literal(&syn::parse_str("2.0").unwrap()), None);
        assert_eq!(integer_literal(&syn::parse_str("k").unwrap()), None);
        assert_eq!(
            integer_literal(&syn::parse_str("3000000000").unwrap()),
            None
        );
        let (node, errors) = lower("1e3 + 2f64");
        assert!(errors.is_empty());
        let Some(Node {
            kind: Kind::Bin(Op::Add, a, b),
            ..
        }) = node
        else {
            panic!("sum expected")
        };
        assert_eq!(a.as_lit(), Some(1000.0));
        assert_eq!(b.as_lit(), Some(2.0));
        let (_, errors) = lower("2u8 + 1e400");
        assert_eq!(errors.len(), 2);
    }

    #[test]
    fn simplifying_constructors_are_exact() {
        let loc = Loc::at(Span::call_site());
        let x = || Node::new(Kind::Var(Var::State(0)), loc);
        assert!(matches!(
            Node::lit(1.0, loc).times(x(), loc).kind,
            Kind::Var(_)
        ));
        assert!(matches!(
            x().times(Node::lit(-1.0, loc), loc).kind,
            Kind::Neg(_)
        ));
        assert!(matches!(x().negated(loc).negated(loc).kind, Kind::Var(_)));
        assert_eq!(Node::lit(2.0, loc).negated(loc).as_lit(), Some(-2.0));
        assert!(matches!(
            x().divided_by(Node::lit(1.0, loc), loc).kind,
            Kind::Var(_)
        ));
        assert!(matches!(x().times(x(), loc).kind, Kind::Bin(Op::Mul, _, _)));
    }

    #[test]
    fn edit_distance_and_hint() {
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "ab"), 2);
        let names = ["px".to_string(), "py".to_string(), "theta".to_string()];
        assert_eq!(closest("pz", names.iter()), Some("px"));
        assert_eq!(closest("teta", names.iter()), Some("theta"));
        assert_eq!(closest("q", names.iter()), None);
    }
}
