//! Code generation: the parameter struct and `impl ::drcbf::System`.
//!
//! Every generated function is generic over `S: ::drcbf::Scalar` and all arithmetic is
//! `S op S`. A maximal sub-expression without states (parameters, literals, `PI`, `E`)
//! is evaluated once as an `f64` and lifted with `x[0].constant(..)`, so a Taylor-series
//! scalar pays for series arithmetic only where a state is involved. States are read as
//! `x[i]` (no bindings, hence no unused variables); the locals `x`, `f`, `g`, `index`
//! have mixed-site hygiene and cannot collide with declared names. Parentheses are
//! emitted exactly where precedence needs them, preserving the tree of the declaration
//! (and so its floating-point evaluation order).

use proc_macro2::{Literal, Span, TokenStream};
use quote::{format_ident, quote};
use syn::ext::IdentExt;
use syn::{Ident, LitStr};

use drcbf_grammar::{Analysis, Const, Kind, Node, Op, Var};

const ADD: u8 = 1;
const MUL: u8 = 2;
const NEG: u8 = 3;
const ATOM: u8 = 4;

/// Where the `f64` form of a constant reads parameters from.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Params {
    /// `self.<name>` (inside a method).
    OfSelf,
    /// No parameters allowed (defaults).
    None,
}

struct Gen<'a> {
    a: &'a Analysis,
    x: Ident,
}

fn paren(tokens: TokenStream) -> TokenStream {
    quote!((#tokens))
}

fn float_literal(v: f64) -> (TokenStream, u8) {
    let lit = Literal::f64_unsuffixed(v.abs());
    if v.is_sign_negative() {
        (quote!(-#lit), NEG)
    } else {
        (quote!(#lit), ATOM)
    }
}

fn binary(op: Op, (a, pa): (TokenStream, u8), (b, pb): (TokenStream, u8)) -> (TokenStream, u8) {
    let p = match op {
        Op::Add | Op::Sub => ADD,
        Op::Mul | Op::Div => MUL,
    };
    let a = if pa < p { paren(a) } else { a };
    let b = if pb <= p { paren(b) } else { b };
    let tokens = match op {
        Op::Add => quote!(#a + #b),
        Op::Sub => quote!(#a - #b),
        Op::Mul => quote!(#a * #b),
        Op::Div => quote!(#a / #b),
    };
    (tokens, p)
}

fn negation((a, pa): (TokenStream, u8)) -> (TokenStream, u8) {
    let a = if pa <= NEG { paren(a) } else { a };
    (quote!(-#a), NEG)
}

impl Gen<'_> {
    /// `node` as an `S` expression.
    fn scalar(&self, node: &Node) -> (TokenStream, u8) {
        let x = &self.x;
        if node.is_constant() {
            let (c, _) = self.float(node, Params::OfSelf);
            return (quote!(#x[0].constant(#c)), ATOM);
        }
        match &node.kind {
            Kind::Var(Var::State(i)) => {
                let i = Literal::usize_unsuffixed(*i);
                (quote!(#x[#i]), ATOM)
            }
            Kind::Neg(a) => negation(self.scalar(a)),
            Kind::Bin(op, a, b) => binary(*op, self.scalar(a), self.scalar(b)),
            Kind::Call1(f, a) => {
                let f = format_ident!("{}", f.name());
                let (a, _) = self.scalar(a);
                (quote!(::drcbf::Scalar::#f(#a)), ATOM)
            }
            Kind::Call2(f, a, b) => {
                let f = format_ident!("{}", f.name());
                let (a, _) = self.scalar(a);
                let (b, _) = self.scalar(b);
                (quote!(::drcbf::Scalar::#f(#a, #b)), ATOM)
            }
            Kind::Powi(a, n) => {
                let (a, _) = self.scalar(a);
                let (n, _) = int_literal(*n);
                (quote!(::drcbf::Scalar::powi(#a, #n)), ATOM)
            }
            Kind::Powf(a, p) => {
                let (a, _) = self.scalar(a);
                let (p, _) = self.float(p, Params::OfSelf);
                (quote!(::drcbf::Scalar::powf(#a, #p)), ATOM)
            }
            // Inputs and disturbances never reach code generation (the checker removes or
            // rejects them); literals, constants and parameters are constant (above).
            Kind::Var(_) | Kind::Lit(_) | Kind::Const(_) => (
                quote!(::core::compile_error!(
                    "drcbf::system!: internal error: unexpected name in generated code"
                )),
                ATOM,
            ),
        }
    }

    /// A constant `node` as an `f64` expression.
    fn float(&self, node: &Node, params: Params) -> (TokenStream, u8) {
        match &node.kind {
            Kind::Lit(v) => float_literal(*v),
            Kind::Const(Const::Pi) => (quote!(::core::f64::consts::PI), ATOM),
            Kind::Const(Const::E) => (quote!(::core::f64::consts::E), ATOM),
            Kind::Var(Var::Param(i)) if params == Params::OfSelf => match self.a.params.get(*i) {
                Some(p) => {
                    let field = &p.name;
                    (quote!(self.#field), ATOM)
                }
                None => internal(),
            },
            Kind::Var(_) => internal(),
            Kind::Neg(a) => negation(self.float(a, params)),
            Kind::Bin(op, a, b) => binary(*op, self.float(a, params), self.float(b, params)),
            Kind::Call1(f, a) => {
                let f = format_ident!("{}", f.name());
                let (a, _) = self.float(a, params);
                (quote!(f64::#f(#a)), ATOM)
            }
            Kind::Call2(f, a, b) => {
                let f = format_ident!("{}", f.name());
                let (a, _) = self.float(a, params);
                let (b, _) = self.float(b, params);
                (quote!(f64::#f(#a, #b)), ATOM)
            }
            Kind::Powi(a, n) => {
                let (a, _) = self.float(a, params);
                let (n, _) = int_literal(*n);
                (quote!(f64::powi(#a, #n)), ATOM)
            }
            Kind::Powf(a, p) => {
                let (a, _) = self.float(a, params);
                let (p, _) = self.float(p, params);
                (quote!(f64::powf(#a, #p)), ATOM)
            }
        }
    }
}

fn internal() -> (TokenStream, u8) {
    (
        quote!(::core::compile_error!(
            "drcbf::system!: internal error: non-constant name in a constant"
        )),
        ATOM,
    )
}

fn int_literal(n: i32) -> (TokenStream, u8) {
    let lit = Literal::i64_unsuffixed(i64::from(n).abs());
    if n < 0 {
        (quote!(-#lit), NEG)
    } else {
        (quote!(#lit), ATOM)
    }
}

fn name_lit(ident: &Ident) -> LitStr {
    LitStr::new(&ident.unraw().to_string(), ident.span())
}

fn usizes(values: &[usize]) -> TokenStream {
    let values = values.iter().map(|&v| Literal::usize_unsuffixed(v));
    quote!(&[#(#values),*])
}

/// The struct, its `Default` and its `System` implementation.
pub fn expand(a: &Analysis) -> TokenStream {
    let mixed = Span::mixed_site();
    let g = Gen {
        a,
        x: Ident::new("x", mixed),
    };
    let x = &g.x;
    let f = Ident::new("f", mixed);
    let gain = Ident::new("g", mixed);
    let index = Ident::new("index", mixed);

    let attrs = &a.attrs;
    let vis = &a.vis;
    let name = &a.name;

    // The struct and its defaults.
    let type_def = if a.params.is_empty() {
        quote! {
            #(#attrs)*
            #[derive(
                ::core::clone::Clone,
                ::core::fmt::Debug,
                ::core::cmp::PartialEq,
                ::core::cmp::Eq,
                ::core::default::Default,
            )]
            #vis struct #name;
        }
    } else {
        let fields = a.params.iter().map(|p| {
            let docs = &p.docs;
            let field = &p.name;
            let default_doc = format!("Default: `{}`.", p.default_src);
            let separator = if docs.is_empty() {
                quote!()
            } else {
                quote!(#[doc = ""])
            };
            quote! {
                #(#docs)*
                #separator
                #[doc = #default_doc]
                pub #field: f64
            }
        });
        let defaults = a.params.iter().map(|p| {
            let field = &p.name;
            let (value, _) = g.float(&p.default, Params::None);
            quote!(#field: #value)
        });
        quote! {
            #(#attrs)*
            #[derive(::core::clone::Clone, ::core::fmt::Debug, ::core::cmp::PartialEq)]
            #vis struct #name {
                #(#fields,)*
            }

            impl ::core::default::Default for #name {
                fn default() -> Self {
                    Self {
                        #(#defaults,)*
                    }
                }
            }
        }
    };

    // MODEL.
    let name_str = name_lit(name);
    let states = a.states.iter().map(name_lit);
    let inputs = a.inputs.iter().map(name_lit);
    let params = a.params.iter().map(|p| name_lit(&p.name));
    let param_count = Literal::usize_unsuffixed(a.params.len());
    let param_values = a.params.iter().enumerate().map(|(i, p)| {
        let field = &p.name;
        let i = Literal::usize_unsuffixed(i);
        quote!(values[#i] = self.#field;)
    });
    let disturbances = a.disturbances.iter().map(|(d, s)| {
        let d = name_lit(d);
        let s = Literal::usize_unsuffixed(*s);
        quote!(::drcbf::Disturbance { name: #d, state: #s })
    });
    let drift_reads = a.drift_reads.iter().map(|r| usizes(r));
    let entries = a.entries.iter().map(|e| {
        let s = Literal::usize_unsuffixed(e.state);
        let j = Literal::usize_unsuffixed(e.input);
        let r = usizes(&e.reads);
        quote!(::drcbf::InputEntry { state: #s, input: #j, reads: #r })
    });
    let barriers = a.barriers.iter().map(|b| {
        let n = name_lit(&b.name);
        let r = usizes(&b.reads);
        quote!(::drcbf::BarrierDecl { name: #n, reads: #r })
    });
    let lyapunov_reads = match &a.lyapunov {
        Some(l) => {
            let r = usizes(&l.reads);
            quote!(::core::option::Option::Some(#r))
        }
        None => quote!(::core::option::Option::None),
    };

    // drift and input_gain.
    let drift_rows = a.drift.iter().enumerate().map(|(i, fi)| {
        let i = Literal::usize_unsuffixed(i);
        let value = match fi {
            Some(node) => g.scalar(node).0,
            None => quote!(#x[0].constant(0.0)),
        };
        quote!(#f[#i] = #value;)
    });
    let gain_rows = a.entries.iter().enumerate().map(|(k, e)| {
        let k = Literal::usize_unsuffixed(k);
        let value = g.scalar(&e.coef).0;
        quote!(#gain[#k] = #value;)
    });
    let (gain_x, gain_g) = if a.entries.is_empty() {
        (Ident::new("_x", mixed), Ident::new("_g", mixed))
    } else {
        (x.clone(), gain.clone())
    };

    // barrier and lyapunov.
    let barrier_fn = if a.barriers.is_empty() {
        let unused = Ident::new("_index", mixed);
        quote! {
            fn barrier<S: ::drcbf::Scalar>(&self, #unused: usize, #x: &[S]) -> S {
                #x[0].constant(f64::NAN)
            }
        }
    } else {
        let arms = a.barriers.iter().enumerate().map(|(k, b)| {
            let k = Literal::usize_unsuffixed(k);
            let value = g.scalar(&b.expr).0;
            quote!(#k => #value,)
        });
        quote! {
            fn barrier<S: ::drcbf::Scalar>(&self, #index: usize, #x: &[S]) -> S {
                match #index {
                    #(#arms)*
                    _ => #x[0].constant(f64::NAN),
                }
            }
        }
    };
    let lyapunov_fn = a.lyapunov.as_ref().map(|l| {
        let value = g.scalar(&l.expr).0;
        quote! {
            fn lyapunov<S: ::drcbf::Scalar>(&self, #x: &[S]) -> ::core::option::Option<S> {
                ::core::option::Option::Some(#value)
            }
        }
    });

    let names = typed_names(a);

    quote! {
        #type_def

        #names

        impl ::drcbf::StaticModel for #name {
            const MODEL: ::drcbf::Model = ::drcbf::Model {
                name: #name_str,
                states: &[#(#states),*],
                inputs: &[#(#inputs),*],
                parameters: &[#(#params),*],
                disturbances: &[#(#disturbances),*],
                drift_reads: &[#(#drift_reads),*],
                input_entries: &[#(#entries),*],
                barriers: &[#(#barriers),*],
                lyapunov_reads: #lyapunov_reads,
            };
        }

        impl ::drcbf::System for #name {
            fn model(&self) -> &::drcbf::Model {
                // One address for the model of this type (a `static`, not a promoted
                // constant), so that a derivation recognises it in one comparison.
                static MODEL: ::drcbf::Model = <#name as ::drcbf::StaticModel>::MODEL;
                &MODEL
            }

            fn parameter_values(&self, values: &mut [f64]) -> bool {
                if values.len() != #param_count {
                    return false;
                }
                #(#param_values)*
                true
            }

            fn drift<S: ::drcbf::Scalar>(&self, #x: &[S], #f: &mut [S]) {
                #(#drift_rows)*
            }

            fn input_gain<S: ::drcbf::Scalar>(&self, #gain_x: &[S], #gain_g: &mut [S]) {
                #(#gain_rows)*
            }

            #barrier_fn

            #lyapunov_fn
        }
    }
}

/// `theta_dot` -> `THETA_DOT`.
fn upper_snake(ident: &Ident) -> String {
    ident.unraw().to_string().to_uppercase()
}

/// One associated constant per declared state, input, disturbance and barrier, of the
/// typed names of `::drcbf::model::names`. The checker has rejected two names that differ
/// only in case, so the constants are distinct.
fn typed_names(a: &Analysis) -> TokenStream {
    let name = &a.name;
    let groups: [(&str, &str, Vec<&Ident>); 4] = [
        ("State", "state", a.states.iter().collect()),
        ("Input", "input", a.inputs.iter().collect()),
        (
            "Channel",
            "disturbance",
            a.disturbances.iter().map(|(d, _)| d).collect(),
        ),
        (
            "Barrier",
            "barrier",
            a.barriers.iter().map(|b| &b.name).collect(),
        ),
    ];
    let mut items = Vec::new();
    for (ty, what, idents) in &groups {
        let ty = format_ident!("{}", ty);
        for (i, ident) in idents.iter().enumerate() {
            let konst = Ident::new(&upper_snake(ident), ident.span());
            let lit = name_lit(ident);
            let index = Literal::usize_unsuffixed(i);
            let doc = format!("The {what} `{}`.", ident.unraw());
            items.push(quote! {
                #[doc = #doc]
                pub const #konst: ::drcbf::model::names::#ty<#name> =
                    ::drcbf::model::names::Name::declared(#index, #lit);
            });
        }
    }
    quote! {
        impl #name {
            #(#items)*
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::analyze;

    fn expand_str(src: &str) -> String {
        let decl = syn::parse_str(src).expect("parses");
        let analysis = analyze(decl).expect("valid");
        expand(&analysis).to_string()
    }

    #[test]
    fn constants_are_lifted_once_and_states_indexed() {
        let code = expand_str(
            "struct P { params { g: f64 = 9.81, l: f64 = 1.0 } states { th, w } inputs { u }
             dynamics { dot(th) = w; dot(w) = -(g / l) * th.sin() + u / l; }
             barriers { b = PI / 2.0 - th; } }",
        );
        assert!(code.contains("f [0] = x [1] ;"), "{code}");
        assert!(
            code.contains(
                "f [1] = x [0] . constant (- (self . g / self . l)) * :: drcbf :: Scalar :: sin (x [0]) ;"
            ),
            "{code}"
        );
        assert!(
            code.contains("g [0] = x [0] . constant (1.0 / self . l) ;"),
            "{code}"
        );
        assert!(
            code.contains("0 => x [0] . constant (:: core :: f64 :: consts :: PI / 2.0) - x [0] ,"),
            "{code}"
        );
        assert!(code.contains("g : 9.81 , l : 1.0 ,"), "{code}");
    }

    #[test]
    fn parentheses_follow_the_tree() {
        let code = expand_str(
            "struct P { states { a, b, c } inputs { u }
             dynamics { dot(a) = a - (b - c) + u; dot(b) = a / (b * c) - -c; dot(c) = -(a + b) * c.powi(-2); }
             barriers { b0 = a; } lyapunov = a * (b + c) }",
        );
        assert!(code.contains("f [0] = x [0] - (x [1] - x [2]) ;"), "{code}");
        assert!(
            code.contains("f [1] = x [0] / (x [1] * x [2]) - - x [2] ;"),
            "{code}"
        );
        assert!(
            code.contains("f [2] = - (x [0] + x [1]) * :: drcbf :: Scalar :: powi (x [2] , - 2) ;"),
            "{code}"
        );
        assert!(code.contains("Some (x [0] * (x [1] + x [2]))"), "{code}");
    }

    #[test]
    fn uav_expansion() {
        let src = crate::check::tests::UAV;
        let code = expand_str(src);
        if std::env::var_os("DRCBF_PRINT_EXPANSION").is_some() {
            println!("{code}");
        }
        for row in [
            "f [0] = x [0] . constant (self . va) * :: drcbf :: Scalar :: cos (x [2]) ;",
            "f [1] = x [0] . constant (self . va) * :: drcbf :: Scalar :: sin (x [2]) ;",
            "f [2] = x [0] . constant (0.0) ;",
            "f [3] = x [4] ;",
            "f [4] = x [0] . constant (0.0) ;",
            "g [0] = x [0] . constant (1.0) ; g [1] = x [0] . constant (1.0) ;",
            "0 => x [0] . constant (self . xb) + x [0] , 1 => x [0] . constant (self . xb) - x [0] ,",
            "_ => x [0] . constant (f64 :: NAN) ,",
            ":: core :: option :: Option :: Some (x [0] * x [0] + x [1] * x [1])",
        ] {
            assert!(code.contains(row), "{row} not in {code}");
        }
    }

    #[test]
    fn unit_struct_without_barriers() {
        let code = expand_str(
            "pub(crate) struct I { states { v } inputs { u } dynamics { dot(v) = u; } }",
        );
        assert!(
            code.contains(
                ":: core :: cmp :: Eq , :: core :: default :: Default ,)] pub (crate) struct I ;"
            ),
            "{code}"
        );
        assert!(code.contains("fn barrier < S : :: drcbf :: Scalar > (& self , _index : usize"));
        assert!(code.contains("barriers : & [] ,"));
        assert!(code.contains("lyapunov_reads : :: core :: option :: Option :: None"));
        assert!(!code.contains("fn lyapunov"));
    }
}
