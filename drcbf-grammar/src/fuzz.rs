//! The declaration front ends never panic. Random and mutated token streams go through
//! the macro's pipeline (`syn::parse2` into [`Declaration`], then [`analyze`]), random
//! and mutated text through the run-time one ([`parse`](crate::parse)); each ends in
//! success or in errors, never in a panic.
//!
//! The token mutations start from valid declarations and act on the token tree at any
//! depth: delete, duplicate, swap with the next sibling, replace by a random identifier,
//! literal or punctuation, wrap in a random group, or splice a group's contents into its
//! parent. Fully random token trees (random nesting) are fed as well. The text mutations
//! act on characters: delete or duplicate a range, insert characters that matter to the
//! lexer (delimiters, quotes, comment openers, `#`, `'`, non-ASCII, control characters,
//! line breaks) or a word of the grammar, swap two ranges; random text of any characters, and the mutated token
//! streams printed as text, are fed too. Every diagnostic must be placed in the text (its
//! line, column and excerpt) and printed rustc's way. Nothing is caught: a panic anywhere
//! fails the test.

use std::str::FromStr;

use proc_macro2::{Delimiter, Group, Ident, Literal, Punct, Spacing, Span, TokenStream, TokenTree};
use proptest::prelude::*;

use crate::check::analyze;
use crate::check::tests::UAV;
use crate::parse::Declaration;

const UNICYCLE: &str = "/// A unicycle.
pub struct Unicycle {
    params { /// Speed.
        v: f64 = 1.0, xo: f64 = 2.0 * PI, yo: f64 = 0.0, r: f64 = 0.5 }
    states { px, py, th }
    inputs { omega }
    disturbances { wx -> px, wy -> py }
    dynamics {
        dot(px) = v * th.cos() + wx;
        dot(py) = v * th.sin() + wy;
        dot(th) = omega;
    }
    barriers { obstacle = (px - xo).powi(2) + (py - yo).powi(2) - r * r; }
}";

const FUNCTIONS: &str = "struct F {
    params { k: f64 = 2.0, m: f64 = 1.0e-3 }
    states { x, y }
    inputs { u }
    dynamics {
        dot(x) = -k * x.sinh() / (1.0 + y.powi(2)) + x.atan2(y) + u * y.exp();
        dot(y) = x.hypot(y).sqrt() + (x.tanh() - E).powf(k / m) - y.ln().cosh() + u;
    }
    barriers { b = 1.0 - x * x - y.tan().atan(); }
    lyapunov = x * x + y * y;
}";

/// Words the grammar gives a meaning to, names the seeds declare, and odd ones.
const WORDS: &[&str] = &[
    "params",
    "states",
    "inputs",
    "disturbances",
    "dynamics",
    "barriers",
    "lyapunov",
    "dot",
    "struct",
    "pub",
    "f64",
    "f32",
    "PI",
    "E",
    "powi",
    "powf",
    "sqrt",
    "exp",
    "ln",
    "sin",
    "cos",
    "tan",
    "atan",
    "atan2",
    "hypot",
    "sinh",
    "cosh",
    "tanh",
    "abs",
    "px",
    "py",
    "psi",
    "theta",
    "theta_dot",
    "u_psi",
    "wx",
    "wy",
    "va",
    "xb",
    "x",
    "y",
    "u",
    "k",
    "b",
    "self",
    "Self",
    "crate",
    "r#type",
    "_",
    "mod",
    "fn",
    "loop",
    "r",
    "th",
];

const LITERALS: &[&str] = &[
    "0",
    "1",
    "2",
    "-1",
    "1.0",
    "0.0",
    "1e308",
    "1e999",
    "-1e999",
    "1e-320",
    "2.5e3",
    "18446744073709551616",
    "4294967296",
    "2147483648",
    "255u8",
    "3i32",
    "1.5f32",
    "0x1f",
    "0b101",
    "'c'",
    "\"text\"",
    "b\"bytes\"",
    "1usize",
    "1f64",
];

const PUNCTS: &[char] = &[
    '+', '-', '*', '/', '=', '>', '<', ',', ';', ':', '.', '#', '!', '&', '|', '^', '%', '?', '@',
    '~', '$',
];

fn pick<T: Copy>(items: &[T], seed: u64) -> T {
    items[(seed % items.len() as u64) as usize]
}

/// A random token from the seed: identifier (known or made up), literal or punctuation.
fn random_token(seed: u64) -> TokenTree {
    let s = seed / 4;
    match seed % 4 {
        0 => lex_one(pick(WORDS, s)),
        1 => {
            // A made-up identifier: a letter and a few more characters.
            let letters = b"abcdefghijklmnopqrstuvwxyz_0123456789";
            let mut name = String::new();
            name.push(char::from(letters[(s % 26) as usize]));
            let mut r = s / 26;
            for _ in 0..(s % 5) {
                name.push(char::from(letters[(r % letters.len() as u64) as usize]));
                r /= letters.len() as u64;
            }
            TokenTree::Ident(Ident::new(&name, Span::call_site()))
        }
        2 => lex_one(pick(LITERALS, s)),
        _ => {
            let spacing = if s % 3 == 0 {
                Spacing::Joint
            } else {
                Spacing::Alone
            };
            TokenTree::Punct(Punct::new(pick(PUNCTS, s / 3), spacing))
        }
    }
}

/// The first token of `src` as the lexer makes it (raw identifiers, negative literals as
/// `-` and a literal are the lexer's business).
fn lex_one(src: &str) -> TokenTree {
    TokenStream::from_str(src)
        .ok()
        .and_then(|ts| ts.into_iter().next())
        .unwrap_or_else(|| TokenTree::Literal(Literal::f64_unsuffixed(1.0)))
}

fn random_delimiter(seed: u64) -> Delimiter {
    pick(
        &[
            Delimiter::Brace,
            Delimiter::Parenthesis,
            Delimiter::Bracket,
            Delimiter::None,
        ],
        seed,
    )
}

/// A random tree of at most `depth` levels of groups.
fn random_tree(seeds: &[u64], depth: usize) -> TokenStream {
    let mut out = Vec::new();
    let mut i = 0;
    while i < seeds.len() {
        let s = seeds[i];
        if depth > 0 && s % 7 == 0 {
            let len = (s / 7 % 6) as usize;
            let end = (i + 1 + len).min(seeds.len());
            let inner = random_tree(&seeds[i + 1..end], depth - 1);
            out.push(TokenTree::Group(Group::new(
                random_delimiter(s / 11),
                inner,
            )));
            i = end;
        } else {
            out.push(random_token(s));
            i += 1;
        }
    }
    out.into_iter().collect()
}

/// The number of token trees at every depth.
fn count(stream: &TokenStream) -> usize {
    stream
        .clone()
        .into_iter()
        .map(|t| match &t {
            TokenTree::Group(g) => 1 + count(&g.stream()),
            _ => 1,
        })
        .sum()
}

#[derive(Clone, Copy, Debug)]
enum Mutation {
    Delete,
    Duplicate,
    SwapNext,
    Replace(u64),
    Wrap(u64),
    Splice,
}

fn mutation() -> impl Strategy<Value = (Mutation, u64)> {
    let kind = prop_oneof![
        Just(Mutation::Delete),
        Just(Mutation::Duplicate),
        Just(Mutation::SwapNext),
        any::<u64>().prop_map(Mutation::Replace),
        any::<u64>().prop_map(Mutation::Wrap),
        Just(Mutation::Splice),
    ];
    (kind, any::<u64>())
}

/// Applies `m` to the token at pre-order position `*at` (counting down); returns the
/// mutated stream.
fn mutate_at(stream: TokenStream, at: &mut usize, m: Mutation) -> TokenStream {
    let mut trees: Vec<TokenTree> = stream.into_iter().collect();
    let mut i = 0;
    while i < trees.len() {
        if *at == 0 {
            *at = usize::MAX;
            match m {
                Mutation::Delete => {
                    trees.remove(i);
                }
                Mutation::Duplicate => {
                    let t = trees[i].clone();
                    trees.insert(i, t);
                }
                Mutation::SwapNext => {
                    if i + 1 < trees.len() {
                        trees.swap(i, i + 1);
                    }
                }
                Mutation::Replace(s) => trees[i] = random_token(s),
                Mutation::Wrap(s) => {
                    let t = trees[i].clone();
                    trees[i] = TokenTree::Group(Group::new(random_delimiter(s), t.into()));
                }
                Mutation::Splice => {
                    if let TokenTree::Group(g) = &trees[i] {
                        let inner: Vec<TokenTree> = g.stream().into_iter().collect();
                        trees.splice(i..=i, inner);
                    }
                }
            }
            return trees.into_iter().collect();
        }
        *at -= 1;
        if let TokenTree::Group(g) = &trees[i] {
            let inner = mutate_at(g.stream(), at, m);
            if *at == usize::MAX {
                let mut group = Group::new(g.delimiter(), inner);
                group.set_span(g.span());
                trees[i] = TokenTree::Group(group);
                return trees.into_iter().collect();
            }
        }
        i += 1;
    }
    trees.into_iter().collect()
}

/// The whole front end on `tokens`: success, or compile errors that render as
/// `compile_error!` invocations. A panic anywhere fails the calling test.
fn front_end(tokens: TokenStream) -> Result<(), usize> {
    let declaration: Declaration = match syn::parse2(tokens) {
        Ok(d) => d,
        Err(e) => return Err(check_error(e)),
    };
    match analyze(declaration) {
        Ok(_analysis) => Ok(()),
        Err(e) => Err(check_error(e)),
    }
}

/// Every error carries a message and a span, and renders as compile errors.
fn check_error(errors: syn::Error) -> usize {
    let mut n = 0;
    for e in errors.clone() {
        let _span = e.span();
        assert!(!e.to_string().is_empty(), "an error without a message");
        n += 1;
    }
    assert!(n > 0);
    let rendered = errors.to_compile_error().to_string();
    assert!(rendered.contains("compile_error"), "{rendered}");
    n
}

fn seed_stream(index: usize) -> TokenStream {
    TokenStream::from_str(seed_text(index)).unwrap_or_default()
}

fn seed_text(index: usize) -> &'static str {
    [UAV, UNICYCLE, FUNCTIONS][index % 3]
}

/// The run-time front end on `text`: success, or diagnostics placed in the text. A panic
/// anywhere fails the calling test.
fn text_front_end(text: &str) -> Result<(), usize> {
    let errors = match crate::parse(text) {
        Ok(_) => return Ok(()),
        Err(e) => e,
    };
    let lines: Vec<&str> = text.split('\n').collect();
    let diagnostics = errors.diagnostics();
    assert!(!diagnostics.is_empty(), "an error without diagnostics");
    for d in diagnostics {
        assert!(!d.message.is_empty(), "a diagnostic without a message");
        assert!(
            (1..=lines.len()).contains(&d.line),
            "{d:?} in {} lines",
            lines.len()
        );
        let line = lines[d.line - 1];
        assert_eq!(d.excerpt, line.strip_suffix('\r').unwrap_or(line), "{d:?}");
        let width = d.excerpt.chars().count();
        assert!((1..=width + 1).contains(&d.column), "{d:?}");
        if let Some(end) = d.end_column {
            assert!((d.column..=width + 1).contains(&end), "{d:?}");
        }
        let shown = d.to_string();
        assert!(
            shown.starts_with(&format!("error: {}\n", d.message)),
            "{shown}"
        );
        assert!(
            shown.contains(&format!("--> {}:{}\n", d.line, d.column)),
            "{shown}"
        );
        assert!(shown.ends_with('^'), "{shown}");
    }
    Err(diagnostics.len())
}

/// Characters that matter to the lexer, for text mutations.
const LEXER_CHARS: &[char] = &[
    '(', ')', '[', ']', '{', '}', '"', '\'', '#', '/', '*', '\\', '!', ';', ',', '.', '-', '>',
    '<', '=', '|', 'r', 'b', 'c', '0', '9', '_', 'x', ' ', '\t', '\n', '\r', '\0', 'é', 'λ', '€',
    '\u{200b}', '\u{feff}', '😀',
];

#[derive(Clone, Copy, Debug)]
enum Edit {
    Delete,
    Duplicate,
    Insert(u64),
    InsertWord(u64),
    Swap(u64),
}

fn edit() -> impl Strategy<Value = (Edit, u64, u8)> {
    let kind = prop_oneof![
        Just(Edit::Delete),
        Just(Edit::Duplicate),
        any::<u64>().prop_map(Edit::Insert),
        any::<u64>().prop_map(Edit::InsertWord),
        any::<u64>().prop_map(Edit::Swap),
    ];
    (kind, any::<u64>(), 1u8..12)
}

/// Applies `e` to the characters of `text` at `position` (modulo its length), over
/// `len` characters.
fn edit_text(text: &str, e: Edit, position: u64, len: u8) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    let at = (position % (chars.len() as u64 + 1)) as usize;
    let end = (at + usize::from(len)).min(chars.len());
    match e {
        Edit::Delete => {
            chars.drain(at..end);
        }
        Edit::Duplicate => {
            let copy: Vec<char> = chars[at..end].to_vec();
            chars.splice(at..at, copy);
        }
        Edit::Insert(seed) => {
            let inserted: Vec<char> = (0..u64::from(len))
                .map(|k| {
                    pick(
                        LEXER_CHARS,
                        seed.wrapping_mul(31).wrapping_add(k * 7919) / 3,
                    )
                })
                .collect();
            chars.splice(at..at, inserted);
        }
        Edit::InsertWord(seed) => {
            let word = format!(" {} ", pick(WORDS, seed));
            chars.splice(at..at, word.chars());
        }
        Edit::Swap(other) => {
            let other = (other % (chars.len() as u64 + 1)) as usize;
            let other_end = (other + usize::from(len)).min(chars.len());
            if end <= other {
                let second: Vec<char> = chars[other..other_end].to_vec();
                let first: Vec<char> = chars[at..end].to_vec();
                chars.splice(other..other_end, first);
                chars.splice(at..end, second);
            }
        }
    }
    chars.into_iter().collect()
}

#[test]
fn the_seed_declarations_are_valid() {
    for i in 0..3 {
        assert_eq!(front_end(seed_stream(i)), Ok(()), "seed {i}");
    }
}

#[test]
fn the_seed_texts_are_valid_and_a_broken_one_is_placed() {
    for i in 0..3 {
        assert_eq!(text_front_end(seed_text(i)), Ok(()), "seed {i}");
    }
    // An unclosed brace, a stray quote, a lone `'`: lexer errors, placed.
    for broken in [
        UAV.replacen('}', "", 1),
        UAV.replacen("wx", "\"wx", 1),
        UAV.replacen("px", "'", 1),
    ] {
        assert_eq!(text_front_end(&broken), Err(1));
    }
}

#[test]
fn a_single_deletion_is_an_error_or_still_valid() {
    // Deleting the `struct` keyword of the first seed must be reported, not accepted.
    let src = UAV.replacen("struct", "", 1);
    let tokens = TokenStream::from_str(&src).unwrap_or_default();
    assert!(front_end(tokens).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2048, ..ProptestConfig::default() })]

    #[test]
    fn mutated_declarations_never_panic(
        seed in 0usize..3,
        mutations in prop::collection::vec(mutation(), 1..8),
    ) {
        let mut stream = seed_stream(seed);
        for (m, position) in mutations {
            let n = count(&stream);
            if n == 0 {
                break;
            }
            let mut at = (position % n as u64) as usize;
            stream = mutate_at(stream, &mut at, m);
        }
        let _ = front_end(stream);
    }

    #[test]
    fn random_token_trees_never_panic(
        seeds in prop::collection::vec(any::<u64>(), 0..60),
        framed in any::<bool>(),
    ) {
        let body = random_tree(&seeds, 4);
        // Inside `struct Name { .. }` the random part reaches the section parser.
        let tokens = if framed {
            let mut t = TokenStream::from_str("pub struct Fuzz").unwrap_or_default();
            t.extend([TokenTree::Group(Group::new(Delimiter::Brace, body))]);
            t
        } else {
            body
        };
        let _ = front_end(tokens);
    }

    #[test]
    fn random_sections_never_panic(
        seeds in prop::collection::vec(any::<u64>(), 0..40),
        keyword in 0usize..7,
        seed in 0usize..3,
    ) {
        // A valid declaration with one random section body appended.
        let mut trees: Vec<TokenTree> = seed_stream(seed).into_iter().collect();
        if let Some(TokenTree::Group(g)) = trees.pop() {
            let mut inner = g.stream();
            let word = crate::parse::SECTIONS[keyword];
            inner.extend([TokenTree::Ident(Ident::new(word, Span::call_site()))]);
            inner.extend([TokenTree::Group(Group::new(Delimiter::Brace, random_tree(&seeds, 3)))]);
            trees.push(TokenTree::Group(Group::new(Delimiter::Brace, inner)));
        }
        let _ = front_end(trees.into_iter().collect());
    }

    #[test]
    fn mutated_texts_never_panic(
        seed in 0usize..3,
        edits in prop::collection::vec(edit(), 1..8),
    ) {
        let mut text = seed_text(seed).to_string();
        for (e, position, len) in edits {
            text = edit_text(&text, e, position, len);
        }
        let _ = text_front_end(&text);
    }

    #[test]
    fn random_texts_never_panic(text in any::<String>()) {
        let _ = text_front_end(&text);
    }

    #[test]
    fn random_token_texts_never_panic(
        words in prop::collection::vec(prop_oneof![
            prop::sample::select(WORDS).prop_map(str::to_string),
            prop::sample::select(LITERALS).prop_map(str::to_string),
            prop::sample::select(LEXER_CHARS).prop_map(String::from),
            prop::sample::select(crate::SECTIONS.to_vec()).prop_map(str::to_string),
        ], 0..80),
        framed in any::<bool>(),
    ) {
        let body = words.join(" ");
        let text = if framed { format!("pub struct Fuzz {{ {body} }}") } else { body };
        let _ = text_front_end(&text);
    }

    #[test]
    fn mutated_declarations_as_text_never_panic(
        seed in 0usize..3,
        mutations in prop::collection::vec(mutation(), 1..8),
    ) {
        let mut stream = seed_stream(seed);
        for (m, position) in mutations {
            let n = count(&stream);
            if n == 0 {
                break;
            }
            let mut at = (position % n as u64) as usize;
            stream = mutate_at(stream, &mut at, m);
        }
        let _ = text_front_end(&stream.to_string());
    }
}
