// A system has at least one state and one input.
drcbf::system! {
    pub struct Empty {
        states {}
        inputs {}
        dynamics {}
    }
}

fn main() {}
