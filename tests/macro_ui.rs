//! Compile-fail tests of `drcbf::system!`: every error kind has a case in `tests/ui/`
//! with its expected message and span in the `.stderr` snapshot next to it.

#[test]
fn system_macro_errors() {
    let cases = trybuild::TestCases::new();
    cases.compile_fail("tests/ui/*.rs");
}
