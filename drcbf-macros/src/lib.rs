//! The `system!` declaration macro of drcbf (in progress).
use proc_macro::TokenStream;

/// Declares a control-affine system with disturbances and safety functions.
#[proc_macro]
pub fn system(input: TokenStream) -> TokenStream {
    let _ = input;
    TokenStream::new()
}
