// A misspelled section keyword.
drcbf::system! {
    pub struct Typo {
        states { x }
        input { u }
        dynamics { dot(x) = u; }
    }
}

fn main() {}
