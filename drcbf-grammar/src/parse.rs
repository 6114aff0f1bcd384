//! Syntax of a declaration: the token-level grammar, without any meaning attached.
//!
//! ```text
//! declaration  := outer-attr* visibility "struct" IDENT "{" section* "}"
//! section      := "params"       "{" (param ("," param)* ","?)? "}"
//!               | "states"       "{" ident-list "}"
//!               | "inputs"       "{" ident-list "}"
//!               | "disturbances" "{" (disturbance ("," disturbance)* ","?)? "}"
//!               | "dynamics"     "{" (equation (";" equation)* ";"?)? "}"
//!               | "barriers"     "{" (barrier (";" barrier)* ";"?)? "}"
//!               | "lyapunov" "=" EXPR ";"?
//! param        := outer-attr* IDENT ":" TYPE ("=" EXPR)?
//! ident-list   := (outer-attr* IDENT ("," outer-attr* IDENT)* ","?)?
//! disturbance  := outer-attr* IDENT "->" IDENT
//! equation     := outer-attr* "dot" "(" IDENT ")" "=" EXPR
//! barrier      := outer-attr* IDENT "=" EXPR
//! ```
//!
//! Sections may come in any order. Which sections are required, duplicated names, the
//! types and defaults of parameters and everything about the expressions are checked in
//! [`crate::check`], so that all such mistakes are reported together; this module only
//! rejects token sequences that do not fit the grammar at all.

use syn::parse::{Parse, ParseStream};
use syn::punctuated::Punctuated;
use syn::{Attribute, Expr, Ident, Token, Type, Visibility, braced, parenthesized};

/// The section keywords, in the order the documentation lists them.
pub const SECTIONS: [&str; 7] = [
    "params",
    "states",
    "inputs",
    "disturbances",
    "dynamics",
    "barriers",
    "lyapunov",
];

/// A whole `system!` invocation.
#[derive(Clone, Debug)]
pub struct Declaration {
    /// Attributes and doc comments on the struct, carried over verbatim.
    pub attrs: Vec<Attribute>,
    /// Visibility of the struct.
    pub vis: Visibility,
    /// Name of the struct.
    pub name: Ident,
    /// The sections, in source order (duplicates are kept and reported by the checker).
    pub sections: Vec<Section>,
}

/// One section of a declaration, with the keyword that opened it.
#[derive(Clone, Debug)]
pub struct Section {
    /// The section keyword (`params`, `states`, ...), for spans.
    pub keyword: Ident,
    /// The contents.
    pub body: SectionBody,
}

/// The contents of a section.
#[derive(Clone, Debug)]
pub enum SectionBody {
    /// `params { va: f64 = 15.0, ... }`
    Params(Vec<Param>),
    /// `states { px, py, ... }`
    States(Vec<Named>),
    /// `inputs { u, ... }`
    Inputs(Vec<Named>),
    /// `disturbances { wx -> px, ... }`
    Disturbances(Vec<DisturbanceDecl>),
    /// `dynamics { dot(px) = ...; ... }`
    Dynamics(Vec<Equation>),
    /// `barriers { x_low = ...; ... }`
    Barriers(Vec<BarrierDef>),
    /// `lyapunov = ...;`
    Lyapunov(Box<Expr>),
}

/// A declared name with its attributes (doc comments).
#[derive(Clone, Debug)]
pub struct Named {
    /// Attributes written before the name.
    pub attrs: Vec<Attribute>,
    /// The name.
    pub name: Ident,
}

/// `va: f64 = 15.0`, with its doc comments.
#[derive(Clone, Debug)]
pub struct Param {
    /// Attributes written before the parameter (doc comments).
    pub attrs: Vec<Attribute>,
    /// Parameter name (becomes a `pub` field).
    pub name: Ident,
    /// Declared type (must be `f64`).
    pub ty: Type,
    /// Default value, if written.
    pub default: Option<Expr>,
}

/// `wx -> px`: disturbance `wx` enters the rate of state `px`.
#[derive(Clone, Debug)]
pub struct DisturbanceDecl {
    /// Attributes written before the disturbance (doc comments).
    pub attrs: Vec<Attribute>,
    /// Disturbance name.
    pub name: Ident,
    /// The state whose rate it enters.
    pub state: Ident,
}

/// `dot(px) = expr`.
#[derive(Clone, Debug)]
pub struct Equation {
    /// Attributes written before the equation (doc comments).
    pub attrs: Vec<Attribute>,
    /// The state on the left-hand side.
    pub state: Ident,
    /// The right-hand side.
    pub rhs: Expr,
}

/// `x_low = expr`.
#[derive(Clone, Debug)]
pub struct BarrierDef {
    /// Attributes written before the barrier (doc comments).
    pub attrs: Vec<Attribute>,
    /// Barrier name.
    pub name: Ident,
    /// The safety function `b(x)`.
    pub expr: Expr,
}

impl Parse for Declaration {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let vis: Visibility = input.parse()?;
        input.parse::<Token![struct]>()?;
        let name: Ident = input.parse()?;
        let content;
        braced!(content in input);
        let mut sections = Vec::new();
        while !content.is_empty() {
            sections.push(content.parse()?);
        }
        if !input.is_empty() {
            return Err(input.error("unexpected tokens after the declaration's closing brace"));
        }
        Ok(Declaration {
            attrs,
            vis,
            name,
            sections,
        })
    }
}

impl Parse for Section {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let keyword: Ident = input.parse().map_err(|e| {
            syn::Error::new(
                e.span(),
                format!("expected a section: one of {}", SECTIONS.join(", ")),
            )
        })?;
        let body = match keyword.to_string().as_str() {
            "params" => SectionBody::Params(comma_list(input, Param::parse)?),
            "states" => SectionBody::States(comma_list(input, Named::parse)?),
            "inputs" => SectionBody::Inputs(comma_list(input, Named::parse)?),
            "disturbances" => SectionBody::Disturbances(comma_list(input, DisturbanceDecl::parse)?),
            "dynamics" => SectionBody::Dynamics(semicolon_list(input, Equation::parse)?),
            "barriers" => SectionBody::Barriers(semicolon_list(input, BarrierDef::parse)?),
            "lyapunov" => {
                input.parse::<Token![=]>()?;
                let expr: Expr = input.parse()?;
                if input.peek(Token![;]) {
                    input.parse::<Token![;]>()?;
                }
                SectionBody::Lyapunov(Box::new(expr))
            }
            other => {
                return Err(syn::Error::new(
                    keyword.span(),
                    format!(
                        "unknown section `{other}`; expected one of {}",
                        SECTIONS.join(", ")
                    ),
                ));
            }
        };
        Ok(Section { keyword, body })
    }
}

/// `{ item, item, ... }` with an optional trailing comma.
fn comma_list<T>(
    input: ParseStream,
    item: fn(ParseStream) -> syn::Result<T>,
) -> syn::Result<Vec<T>> {
    let content;
    braced!(content in input);
    let list = Punctuated::<T, Token![,]>::parse_terminated_with(&content, item)?;
    Ok(list.into_iter().collect())
}

/// `{ item; item; ... }` with an optional trailing semicolon.
fn semicolon_list<T>(
    input: ParseStream,
    item: fn(ParseStream) -> syn::Result<T>,
) -> syn::Result<Vec<T>> {
    let content;
    braced!(content in input);
    let list = Punctuated::<T, Token![;]>::parse_terminated_with(&content, item)?;
    Ok(list.into_iter().collect())
}

impl Parse for Named {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        Ok(Named {
            attrs: input.call(Attribute::parse_outer)?,
            name: input.parse()?,
        })
    }
}

impl Parse for Param {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let name: Ident = input.parse()?;
        if !input.peek(Token![:]) {
            return Err(input.error(format!(
                "expected `:` and a type after parameter `{name}`, as in `{name}: f64 = 1.0`"
            )));
        }
        input.parse::<Token![:]>()?;
        let ty: Type = input.parse()?;
        let default = if input.peek(Token![=]) {
            input.parse::<Token![=]>()?;
            Some(input.parse()?)
        } else {
            None
        };
        Ok(Param {
            attrs,
            name,
            ty,
            default,
        })
    }
}

impl Parse for DisturbanceDecl {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let name: Ident = input.parse()?;
        if !input.peek(Token![->]) {
            return Err(input.error(format!(
                "expected `->` and the state that disturbance `{name}` enters, as in `{name} -> px`"
            )));
        }
        input.parse::<Token![->]>()?;
        let state = input.parse()?;
        Ok(DisturbanceDecl { attrs, name, state })
    }
}

impl Parse for Equation {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let lhs_error = "expected a dynamics equation `dot(state) = expression`";
        let dot: Ident = input
            .parse()
            .map_err(|e| syn::Error::new(e.span(), lhs_error))?;
        if dot != "dot" || !input.peek(syn::token::Paren) {
            return Err(syn::Error::new(dot.span(), lhs_error));
        }
        let inner;
        parenthesized!(inner in input);
        let state: Ident = inner.parse()?;
        if !inner.is_empty() {
            return Err(inner.error("`dot(..)` takes exactly one state name"));
        }
        input.parse::<Token![=]>()?;
        let rhs = input.parse()?;
        Ok(Equation { attrs, state, rhs })
    }
}

impl Parse for BarrierDef {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let name: Ident = input.parse()?;
        if !input.peek(Token![=]) {
            return Err(input.error(format!(
                "expected `=` and the safety function after barrier `{name}`"
            )));
        }
        input.parse::<Token![=]>()?;
        let expr = input.parse()?;
        Ok(BarrierDef { attrs, name, expr })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(src: &str) -> syn::Result<Declaration> {
        syn::parse_str(src)
    }

    #[test]
    fn parses_every_section_in_any_order() {
        let decl = parse(
            "/// doc\n pub struct A {
                lyapunov = x * x
                dynamics { dot(x) = u + w; }
                disturbances { w -> x, }
                barriers { b = 1.0 - x; c = x }
                inputs { u }
                states { x, }
                params { /// gain\n k: f64 = 2.0, m: f64 }
            }",
        )
        .expect("parses");
        assert_eq!(decl.name, "A");
        assert_eq!(decl.attrs.len(), 1);
        let names: Vec<String> = decl
            .sections
            .iter()
            .map(|s| s.keyword.to_string())
            .collect();
        assert_eq!(
            names,
            [
                "lyapunov",
                "dynamics",
                "disturbances",
                "barriers",
                "inputs",
                "states",
                "params"
            ]
        );
        match &decl.sections[6].body {
            SectionBody::Params(p) => {
                assert_eq!(p.len(), 2);
                assert_eq!(p[0].attrs.len(), 1);
                assert!(p[0].default.is_some());
                assert!(p[1].default.is_none());
            }
            _ => panic!("params expected"),
        }
        match &decl.sections[3].body {
            SectionBody::Barriers(b) => assert_eq!(b.len(), 2),
            _ => panic!("barriers expected"),
        }
    }

    #[test]
    fn rejects_unknown_section_and_bad_equation() {
        let err = parse("struct A { foo { } }").expect_err("error");
        assert!(err.to_string().starts_with("unknown section `foo`"));
        let err = parse("struct A { dynamics { x = 1.0; } }").expect_err("error");
        assert_eq!(
            err.to_string(),
            "expected a dynamics equation `dot(state) = expression`"
        );
        let err = parse("struct A { disturbances { w: x } }").expect_err("error");
        assert!(err.to_string().starts_with("expected `->`"));
    }
}
