//! Controllers: sources of disturbance information (§2.9) and the DRCBF QP step (21).

/// The three sources of disturbance information of DESIGN §2.9: the paper's three
/// compared controllers are one controller with a different source.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SourceKind {
    /// Baseline of [5]: `y_hat = 0`, `eps = 0` (the disturbance is ignored).
    Nominal,
    /// Robust of [14], (31): `y_hat = 0`, `eps = delta` (Assumption-1 worst case).
    WorstCase,
    /// The DRCBF: `y_hat = w_hat_sat`, `eps = eps_sat` from the observers (12)-(13).
    Observer,
}
