//! The run-time front end: a declaration read from text, with rustc-like diagnostics.
//!
//! [`parse`] takes the text that goes inside `system! { ... }`, lexes it with
//! proc-macro2's lexer (its `span-locations` feature gives every token a line and a
//! column), parses it into a [`Declaration`] as `syn::parse_str` would, and checks it
//! with [`analyze`]. The macro runs the same parser and checker on the tokens rustc gives
//! it, so both reject the same declarations with the same messages, at the same places.
//!
//! Three things only the run-time front end can meet, each reported as a [`Diagnostic`]
//! like any other error:
//!
//! - text that does not lex (an unclosed delimiter, an unterminated string or comment,
//!   a character that starts no Rust token), which rustc would reject before the macro
//!   runs;
//! - text longer than [`MAX_TEXT_LEN`] bytes;
//! - nesting deeper than [`MAX_NESTING`]: the parser and the checker recurse over the
//!   expression trees, so the depth of every item is bounded before they run. The bound
//!   counts, along the deepest path, every token of an item (the tokens between two `,`
//!   or `;` of one group) and `NESTING_PER_GROUP` more for each group entered; the
//!   declarations of this repository stay below a quarter of it. Within it, parsing and
//!   checking need about 1 MiB of stack in an unoptimised build, so they fit in a
//!   spawned thread's default 2 MiB.
//!
//! proc-macro2 keeps every text it lexes in a per-thread source map, so that spans can
//! give their line and column, and its 32-bit positions overflow past 4 GiB of text on
//! one thread: a thread that parses that much should call
//! `proc_macro2::extra::invalidate_current_thread_spans` between declarations, once it
//! holds no span (no [`Analysis`]) of the earlier ones.

use std::fmt;
use std::str::FromStr;

use proc_macro2::{Delimiter, LineColumn, Span, TokenStream, TokenTree};

use crate::check::{Analysis, analyze};
use crate::parse::Declaration;

/// The longest text [`parse`] accepts, in bytes.
pub const MAX_TEXT_LEN: usize = 16 << 20;

/// The deepest nesting [`parse`] accepts (see the [module documentation](self)).
pub const MAX_NESTING: usize = 256;

/// What entering a group adds to the nesting, beyond the group token itself: a
/// parenthesised sub-expression costs the parser and the checker about as much stack as
/// four prefix operators.
const NESTING_PER_GROUP: usize = 3;

/// Parses and checks the text of a declaration, as `system!` does with its tokens.
///
/// `text` is what goes inside `system! { ... }`: outer attributes and doc comments, the
/// visibility, `struct Name` and the sections. On success the [`Analysis`] is the one the
/// macro generates code from; otherwise every error is reported, in the order the macro
/// reports them, each with its line, column and source line.
///
/// ```
/// let error = drcbf_grammar::parse(
///     "struct Plant {
///          states { x, v }
///          inputs { u }
///          dynamics { dot(x) = v; dot(v) = u; }
///          barriers { V = 1.0 - x; }
///      }",
/// )
/// .unwrap_err();
/// let d = &error.diagnostics()[0];
/// assert_eq!((d.line, d.column, d.end_column), (5, 21, Some(22)));
/// assert_eq!(
///     d.to_string(),
///     "error: `V` and `v` both give the constant `Plant::V`; names must differ in more than case
///  --> 5:21
///   |
/// 5 |          barriers { V = 1.0 - x; }
///   |                     ^"
/// );
/// ```
pub fn parse(text: &str) -> Result<Analysis, ParseError> {
    let source = Source { text };
    if text.len() > MAX_TEXT_LEN {
        let message = format!(
            "the declaration is {} bytes long; at most {MAX_TEXT_LEN} are accepted",
            text.len()
        );
        return Err(ParseError::one(
            source.at(LineColumn { line: 1, column: 0 }, message),
        ));
    }
    let tokens = match TokenStream::from_str(text) {
        Ok(tokens) => tokens,
        Err(e) => {
            let start = e.span().start();
            return Err(ParseError::one(source.at(start, source.lex_message(start))));
        }
    };
    if let Err(span) = nesting(&tokens, 0) {
        let message = format!(
            "nested too deeply to be checked: an item may nest at most {MAX_NESTING} deep \
             (each of its tokens counts one, each parenthesis, bracket or brace entered {} \
             more); split the expression",
            NESTING_PER_GROUP
        );
        return Err(ParseError::one(source.spanned(span, None, message)));
    }
    // A span of the text itself: spans not joinable with it (the call site, given to
    // errors at the very end of the input) are placed after the last token.
    let anchor = tokens.clone().into_iter().next().map(|t| t.span());
    syn::parse2::<Declaration>(tokens)
        .and_then(analyze)
        .map_err(|errors| ParseError {
            diagnostics: errors
                .into_iter()
                .map(|e| source.spanned(e.span(), anchor, e.to_string()))
                .collect(),
        })
}

/// Checks the nesting of `stream`, entered at depth `base`: `Err` with the span of the
/// first token past [`MAX_NESTING`]. Recursion stops there, so it is at most
/// `MAX_NESTING / (NESTING_PER_GROUP + 1)` deep whatever the input.
fn nesting(stream: &TokenStream, base: usize) -> Result<(), Span> {
    let trees: Vec<TokenTree> = stream.clone().into_iter().collect();
    // Items: the tokens between two `,` or `;` of this group.
    for item in
        trees.split(|t| matches!(t, TokenTree::Punct(p) if matches!(p.as_char(), ',' | ';')))
    {
        // Attributes (`#[..]`, doc comments) are parsed in a loop, not nested: they count
        // only for what is inside them.
        let mut depth = base;
        let mut attribute = false;
        for tree in item {
            let is_hash = matches!(tree, TokenTree::Punct(p) if p.as_char() == '#');
            let in_attribute = attribute
                && matches!(tree, TokenTree::Group(g) if g.delimiter() == Delimiter::Bracket);
            attribute = is_hash;
            if !is_hash && !in_attribute {
                depth += 1;
            }
            if depth > MAX_NESTING {
                return Err(tree.span());
            }
        }
        for tree in item {
            if let TokenTree::Group(g) = tree {
                nesting(&g.stream(), depth + NESTING_PER_GROUP)?;
            }
        }
    }
    Ok(())
}

/// The text being parsed, for line excerpts and positions.
struct Source<'a> {
    text: &'a str,
}

impl Source<'_> {
    /// Line `line` (1-based) without its line break.
    fn line(&self, line: usize) -> &str {
        let text = self
            .text
            .split('\n')
            .nth(line.saturating_sub(1))
            .unwrap_or("");
        text.strip_suffix('\r').unwrap_or(text)
    }

    /// A diagnostic at `start` (proc-macro2's 1-based line, 0-based column), one
    /// character wide.
    fn at(&self, start: LineColumn, message: String) -> Diagnostic {
        let line = start.line.max(1);
        Diagnostic {
            message,
            line,
            column: start.column + 1,
            end_column: Some(start.column + 1),
            excerpt: self.line(line).to_string(),
        }
    }

    /// A diagnostic spanning `span`; a span outside the text (not joinable with
    /// `anchor`, or any span when the text has no token) is placed after its last token.
    fn spanned(&self, span: Span, anchor: Option<Span>, message: String) -> Diagnostic {
        if anchor.is_none_or(|anchor| span.join(anchor).is_none()) {
            return self.at_end(message);
        }
        let (start, end) = (span.start(), span.end());
        let mut diagnostic = self.at(start, message);
        diagnostic.end_column =
            (end.line == start.line).then_some(end.column.max(start.column) + 1);
        diagnostic
    }

    /// A diagnostic just after the last non-blank character of the text.
    fn at_end(&self, message: String) -> Diagnostic {
        let content = self.text.trim_end();
        let line = content.matches('\n').count() + 1;
        let last = content.rsplit('\n').next().unwrap_or("");
        let column = last.chars().count();
        self.at(LineColumn { line, column }, message)
    }

    /// The byte offset of `at` (proc-macro2's line and character column).
    fn offset(&self, at: LineColumn) -> Option<usize> {
        let line_start: usize = (self.text.split_inclusive('\n'))
            .take(at.line.checked_sub(1)?)
            .map(str::len)
            .sum();
        let line = self.text.get(line_start..)?;
        let column = line
            .char_indices()
            .nth(at.column)
            .map_or(line.len(), |(i, _)| i);
        Some(line_start + column)
    }

    /// The innermost delimiter still open at `at`, and where it is: the text before `at`
    /// lexes, as the lexer stopped at `at`, but for its unclosed delimiters.
    fn unclosed_before(&self, at: LineColumn) -> Option<(char, LineColumn)> {
        let prefix = self.text.get(..self.offset(at)?)?;
        let open = TokenStream::from_str(prefix).err()?.span().start();
        let c = self.line(open.line).chars().nth(open.column)?;
        matches!(c, '(' | '[' | '{').then_some((c, open))
    }

    /// What went wrong where the lexer stopped, from the character there.
    fn lex_message(&self, at: LineColumn) -> String {
        let mut rest = self.line(at.line).chars().skip(at.column);
        let (first, second) = (rest.next(), rest.next());
        match (first, second) {
            (Some(c @ ('(' | '[' | '{')), _) => format!("unclosed delimiter `{c}`"),
            (Some(c @ (')' | ']' | '}')), _) => match self.unclosed_before(at) {
                Some((open, o)) => format!(
                    "mismatched closing delimiter `{c}`: the `{open}` at {}:{} is not closed",
                    o.line,
                    o.column + 1
                ),
                None => format!("unexpected closing delimiter `{c}`"),
            },
            (Some('"'), _) => "unterminated or invalid string literal".to_string(),
            (Some('\''), _) => "invalid character literal".to_string(),
            (Some('/'), Some('*')) => "unterminated block comment".to_string(),
            (Some('b' | 'c' | 'r'), Some('"' | '\'' | '#')) => {
                "unterminated or invalid literal".to_string()
            }
            (Some(c), _) if c.is_ascii_digit() => "invalid number literal".to_string(),
            (Some(c), _) => format!("unknown start of token `{}`", c.escape_debug()),
            (None, _) => "the text cannot be split into Rust tokens here".to_string(),
        }
    }
}

/// Why a text is not a valid declaration: every error found, in order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseError {
    diagnostics: Vec<Diagnostic>,
}

impl ParseError {
    fn one(diagnostic: Diagnostic) -> ParseError {
        ParseError {
            diagnostics: vec![diagnostic],
        }
    }

    /// The errors, in the order the macro reports them (never empty).
    pub fn diagnostics(&self) -> &[Diagnostic] {
        &self.diagnostics
    }

    /// The errors, owned.
    pub fn into_diagnostics(self) -> Vec<Diagnostic> {
        self.diagnostics
    }
}

/// Every diagnostic as rustc prints it, separated by blank lines.
impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.diagnostics.iter().enumerate() {
            if i > 0 {
                f.write_str("\n\n")?;
            }
            write!(f, "{d}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ParseError {}

/// One error, where it is in the text.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    /// The message, as the macro's compile error has it.
    pub message: String,
    /// Line of the first character, from 1.
    pub line: usize,
    /// Column of the first character, from 1, in characters.
    pub column: usize,
    /// Column just past the last character, from 1, when the span ends on its first line
    /// (equal to `column` for an empty span); `None` for a span over several lines.
    pub end_column: Option<usize>,
    /// The source line `line`, without its line break.
    pub excerpt: String,
}

/// rustc's layout: the message, the position, the line and a caret under the span (as
/// wide as the span when it is on one line, else one character).
impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let number = self.line.to_string();
        let gutter = " ".repeat(number.len());
        let width = match self.end_column {
            Some(end) => end.saturating_sub(self.column).max(1),
            None => 1,
        };
        // Tabs are kept so that the caret lines up with the excerpt in a terminal.
        let indent: String = (self.excerpt.chars().chain(std::iter::repeat(' ')))
            .take(self.column.saturating_sub(1))
            .map(|c| if c == '\t' { '\t' } else { ' ' })
            .collect();
        writeln!(f, "error: {}", self.message)?;
        writeln!(f, "{gutter}--> {}:{}", self.line, self.column)?;
        writeln!(f, "{gutter} |")?;
        writeln!(f, "{number} | {}", self.excerpt)?;
        write!(f, "{gutter} | {indent}{}", "^".repeat(width))
    }
}
