//! The run-time parser reports what the macro reports: every compile-fail case of
//! `tests/ui/` (the trybuild cases of `drcbf::system!`) goes through
//! `drcbf_grammar::parse`, and its diagnostics must be the `.stderr` snapshot's errors,
//! message for message, in order, at the snapshot's line and column.

use std::fs;
use std::path::{Path, PathBuf};

/// The UI cases of the workspace's `drcbf` crate.
fn ui_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/ui")
}

/// The text between the outermost braces of `drcbf::system! { ... }`, with the line and
/// the column (both from 1) of its first character in the file.
fn declaration(source: &str) -> Option<(&str, usize, usize)> {
    let start = source.find("drcbf::system!")?;
    let open = start + source[start..].find('{')?;
    let mut depth = 0usize;
    for (i, c) in source[open..].char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    let before = &source[..=open];
                    let line = before.matches('\n').count() + 1;
                    let column = before.rsplit('\n').next()?.chars().count() + 1;
                    return Some((&source[open + 1..open + i], line, column));
                }
            }
            _ => {}
        }
    }
    None
}

/// One error of a snapshot: its message and ` --> file:line:col`.
#[derive(Debug, PartialEq, Eq)]
struct Expected {
    message: String,
    line: usize,
    column: usize,
}

/// The errors of a `.stderr` snapshot, in order.
fn expected(stderr: &str) -> Vec<Expected> {
    let mut out = Vec::new();
    let mut lines = stderr.lines();
    while let Some(line) = lines.next() {
        let Some(message) = line.strip_prefix("error: ") else {
            continue;
        };
        let location = lines
            .next()
            .and_then(|l| l.trim_start().strip_prefix("--> "))
            .unwrap_or_else(|| panic!("no ` --> ` line after `{line}`"));
        let mut parts = location.rsplitn(3, ':');
        let column = parts.next().and_then(|c| c.parse().ok());
        let row = parts.next().and_then(|l| l.parse().ok());
        let (Some(line), Some(column)) = (row, column) else {
            panic!("cannot read the position in `{location}`");
        };
        out.push(Expected {
            message: message.to_string(),
            line,
            column,
        });
    }
    out
}

#[test]
fn every_ui_case_gives_the_snapshot_messages_at_the_snapshot_positions() {
    let mut cases: Vec<PathBuf> = fs::read_dir(ui_dir())
        .expect("tests/ui exists")
        .map(|entry| entry.expect("readable").path())
        .filter(|p| p.extension().is_some_and(|e| e == "rs"))
        .collect();
    cases.sort();
    let snapshots = fs::read_dir(ui_dir())
        .expect("tests/ui exists")
        .filter(|entry| {
            let path = entry.as_ref().expect("readable").path();
            path.extension().is_some_and(|e| e == "stderr")
        })
        .count();
    assert_eq!(cases.len(), snapshots, "every case has its snapshot");
    // The 26 cases of today; more may come, none may be skipped.
    assert!(cases.len() >= 26, "{} UI cases", cases.len());

    let mut checked = 0;
    let mut errors = 0;
    for case in &cases {
        let name = case.file_name().and_then(|n| n.to_str()).unwrap_or("?");
        let source = fs::read_to_string(case).expect("readable case");
        let stderr = fs::read_to_string(case.with_extension("stderr")).expect("its snapshot");
        let (text, first_line, first_column) =
            declaration(&source).unwrap_or_else(|| panic!("{name}: no `drcbf::system! {{ }}`"));
        let want = expected(&stderr);
        assert!(!want.is_empty(), "{name}: the snapshot has no error");
        let got: Vec<Expected> = match drcbf_grammar::parse(text) {
            Ok(_) => Vec::new(),
            Err(e) => e
                .into_diagnostics()
                .into_iter()
                .map(|d| Expected {
                    message: d.message,
                    line: first_line + d.line - 1,
                    // On the first line the text starts just after the `{`.
                    column: if d.line == 1 {
                        first_column + d.column - 1
                    } else {
                        d.column
                    },
                })
                .collect(),
        };
        assert_eq!(got, want, "{name}");
        checked += 1;
        errors += want.len();
    }
    assert_eq!(checked, cases.len());
    assert!(errors >= 62, "{errors} errors checked");
}

#[test]
fn the_snapshot_reader_reads_messages_and_positions() {
    let stderr = "error: first
 --> tests/ui/a.rs:4:21
  |
4 |         x
  |         ^

error: second: with a colon
  --> tests/ui/a.rs:10:3
   |
10 | y
   |   ^
";
    assert_eq!(
        expected(stderr),
        [
            Expected {
                message: "first".into(),
                line: 4,
                column: 21
            },
            Expected {
                message: "second: with a colon".into(),
                line: 10,
                column: 3
            }
        ]
    );
    let (text, line, column) = declaration("// c\ndrcbf::system! { a { b } }\n").expect("found");
    assert_eq!((text, line, column), (" a { b } ", 2, 17));
}
