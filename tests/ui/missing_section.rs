// `states`, `inputs` and `dynamics` are required; a section appears at most once.
drcbf::system! {
    pub struct Incomplete {
        states { x }
        states { y }
    }
}

fn main() {}
