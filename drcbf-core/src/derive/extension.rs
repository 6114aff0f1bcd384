//! Choosing the dynamic extension: the integrator counts `k` that make the chosen inputs
//! act together in each barrier's row.
//!
//! For barrier `b` and input `u_j` with own relative degree `rho_j(b)`
//! ([`BarrierStructure::input_orders`]), `k_j` integrators on `u_j` give the extended
//! system ([`Extended`], whose module docs prove it) the relative degree
//! `r_ext(b) = min_j (rho_j(b) + k_j)`, and the inputs acting in `b`'s row are those that
//! reach the minimum. One vector `k` serves every barrier.
//!
//! [`Extension`] takes what should act and finds `k`:
//! - [`Extension::act`]: these inputs must act in this barrier (a requirement);
//! - [`Extension::everywhere`]: every input acts in every barrier it reaches, as far as
//!   one `k` allows: the `k` with the most acting `(barrier, input)` pairs, then the
//!   fewest integrators, then the first in lexicographic order (the requirements of
//!   `act` still hold).
//!
//! The search is exhaustive over `k_j <= max_b (max_i rho_i(b) - min_i rho_i(b))` (a larger
//! count delays an input past every other one, which no requirement can want), so it
//! finds the least `k` when one exists and proves there is none otherwise: then
//! [`ExtensionError::NoCommonOrder`] names the barriers whose requirements conflict and
//! their inputs. After the choice the extended system is derived again, as any system is,
//! and its relative degrees are compared with the prediction: an extended barrier whose
//! input terms cancel at the predicted order is refused by name
//! ([`ExtensionError::NotRealised`]), never silently served at another order.
//!
//! ## Settings that change safety, not only comfort
//!
//! An independent study of a unicycle (speed and turn rate, wind towards an obstacle)
//! found each of these changing the number of infeasible samples and the minimum of the
//! barrier; the defaults below are where it was safe, and what to do otherwise is said.
//! - **The weight of each decision variable**
//!   ([`crate::decide::controller::ControllerBuilder::input_weight`], default 1). Braking
//!   removes the turn rate's authority (its gain is proportional to the speed), so a
//!   heavier weight on the speed's rate `v'` makes the filter steer rather than brake:
//!   weights 0.1 / 1 / 3 / 10 / 30 on `v'` gave 36 / 57 / 105 / 0 / 0 infeasible samples.
//!   Raise the weight of the rate of an input that carries another input's gain.
//! - **The added cascade poles** ([`DEFAULT_ADDED_POLE`], [`ExtensionReport::poles`]): the
//!   user's `r` poles stay; the `r_ext - r` levels the extension adds get their own.
//!   Faster added poles ask more of the rate inputs and were less feasible on the
//!   unicycle; but added poles much slower than the system's own time scale make the
//!   cascade ask too little of the fast loop: a planar quadrotor with two integrators on
//!   its thrust (`drcbf-lab/src/robots/quad_wall.rs`) was safe but flew off its task at
//!   1.5 and worked at 5 to 20. Choose them near the poles of the barrier's own levels.
//! - **kappa**, the rate at which an extended input tracks the policy's reference
//!   ([`crate::simulate::ExtendedPolicy`], [`DEFAULT_KAPPA`]).
//! - **The initial extended state** ([`crate::model::Extended::start_state`]): the
//!   measured actuator value, else the reference clipped strictly inside the bounds.

use core::fmt;

use crate::System;
use crate::derive::Derivation;
use crate::derive::error::DeriveError;
use crate::derive::structure::BarrierStructure;
use crate::derive::taylor::MAX_ORDER;
use crate::model::{Barrier, Extended, ExtendedError, Input, NameError};

/// The default pole of each cascade level an extension adds (`1.5`): slower than the
/// default cascade pole would not track, faster asks more of the rate input (added poles
/// `1.5 / 3 / 6` gave `0 / 57 / 102` infeasible samples in the unicycle study of the
/// [module docs](self)).
pub const DEFAULT_ADDED_POLE: f64 = 1.5;

/// The default tracking rate `kappa` (1/s) of an extended input following the policy's
/// reference, `v_ref = -kappa (u - u_ref)` for one integrator (2/s): the applied input
/// lags the reference by `1/kappa` seconds, so `kappa` should be at least the nominal
/// loop's bandwidth (here a loop of about 0.5 rad/s, the unicycle's). A much faster
/// `kappa` asks for large rates that the rows then cut, and changed safety in the study
/// of the [module docs](self) (min b 0.010 at 2/s, -0.0008 at 20/s).
pub const DEFAULT_KAPPA: f64 = 2.0;

/// An extension that cannot be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ExtensionError {
    /// The original system cannot be derived.
    #[error("the system to extend: {0}")]
    Derive(#[from] DeriveError),
    /// The extended system is not well formed.
    #[error(transparent)]
    Extended(#[from] ExtendedError),
    /// An input asked to act in a barrier it never reaches (up to the ring's limit).
    #[error(
        "input `{input}` cannot act in barrier `{barrier}`: it does not reach the barrier at any order up to {max}"
    )]
    NeverReaches {
        /// The barrier.
        barrier: &'static str,
        /// The input.
        input: &'static str,
        /// The ring's limit ([`MAX_ORDER`]).
        max: usize,
    },
    /// No integrator counts make the requested inputs act together in every barrier.
    #[error(
        "no integrator counts make the requested inputs act together: {}",
        conflicts.iter().map(|(b, us)| format!("barrier `{b}` with {}", us.join(", "))).collect::<Vec<_>>().join("; ")
    )]
    NoCommonOrder {
        /// The barriers whose requirements conflict, each with its inputs and their own
        /// relative degrees (`"omega (order 2)"`).
        conflicts: Vec<(&'static str, Vec<String>)>,
    },
    /// The extension would raise a barrier beyond the ring's limit.
    #[error(
        "barrier `{barrier}` would reach order {order} with the extension, beyond the supported maximum {max}"
    )]
    BeyondRing {
        /// The barrier.
        barrier: &'static str,
        /// The order it would reach.
        order: usize,
        /// The ring's limit ([`MAX_ORDER`]).
        max: usize,
    },
    /// The extended system's expansion does not carry an input at the predicted order
    /// (its terms cancel there).
    #[error(
        "barrier `{barrier}`: input `{input}` was to act at order {order} of the extended system, but the extended expansion has relative degree {found} with inputs {inputs}"
    )]
    NotRealised {
        /// The barrier.
        barrier: &'static str,
        /// The input.
        input: &'static str,
        /// The predicted order.
        order: usize,
        /// The extended barrier's relative degree.
        found: usize,
        /// The extended inputs present at it.
        inputs: String,
    },
    /// A barrier or input name that is not the extended system's (a name looked up in
    /// another system of the same type).
    #[error(transparent)]
    Name(#[from] NameError),
    /// Bounds given twice for one input.
    #[error("input `{input}` is bounded twice")]
    DuplicateBounds {
        /// The input.
        input: &'static str,
    },
}

/// What an extension does to one barrier.
#[derive(Clone, Debug, PartialEq)]
pub struct BarrierExtension {
    /// The barrier.
    pub name: &'static str,
    /// Its relative degree without the extension.
    pub relative_degree: usize,
    /// Its relative degree in the extended system.
    pub extended_degree: usize,
    /// Each input's own relative degree without the extension (`None`: never).
    pub input_orders: Vec<Option<usize>>,
    /// The inputs acting in the extended row (index = input).
    pub acting: Vec<usize>,
}

/// The chosen extension, barrier by barrier.
#[derive(Clone, Debug, PartialEq)]
pub struct ExtensionReport {
    /// The integrator count of each input.
    pub integrators: Vec<usize>,
    /// The declared barriers, in order.
    pub barriers: Vec<BarrierExtension>,
    /// The structure of every barrier of the extended system (the declared ones, then
    /// the bound barriers).
    pub extended: Vec<BarrierStructure>,
    input_names: Vec<&'static str>,
}

impl ExtensionReport {
    /// The cascade poles of extended barrier `barrier` (an index of the extended system):
    /// the user's `poles` for its original levels, then `added` (e.g.
    /// [`DEFAULT_ADDED_POLE`]) for each level the extension added; as many as the
    /// extended relative degree (extra poles are cut, missing ones are `added`).
    pub fn poles(&self, barrier: usize, poles: &[f64], added: f64) -> Vec<f64> {
        let order = self
            .extended
            .get(barrier)
            .map_or(poles.len(), |st| st.relative_degree);
        let mut all: Vec<f64> = poles.iter().copied().take(order).collect();
        all.resize(order, added);
        all
    }
}

impl fmt::Display for ExtensionReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let k: Vec<String> = self
            .input_names
            .iter()
            .zip(&self.integrators)
            .map(|(u, k)| format!("{u}: {k}"))
            .collect();
        writeln!(f, "integrators per input: {}", k.join(", "))?;
        for b in &self.barriers {
            let orders: Vec<String> = b
                .input_orders
                .iter()
                .zip(&self.input_names)
                .map(|(rho, u)| match rho {
                    Some(rho) => format!("{u} at {rho}"),
                    None => format!("{u} never"),
                })
                .collect();
            let acting: Vec<&str> = b.acting.iter().map(|&j| self.input_names[j]).collect();
            writeln!(
                f,
                "barrier `{}`: order {} -> {} ({}); acting: {}",
                b.name,
                b.relative_degree,
                b.extended_degree,
                orders.join(", "),
                acting.join(", ")
            )?;
        }
        for st in &self.extended[self.barriers.len()..] {
            writeln!(
                f,
                "bound barrier `{}`: order {}",
                st.name, st.relative_degree
            )?;
        }
        Ok(())
    }
}

/// The request of a dynamic extension of `Sys` (see the [module docs](self)).
///
/// ```
/// use drcbf_core::derive::Extension;
/// use drcbf_core::model::{Barrier, DynamicSystem, Input};
/// use drcbf_core::System;
///
/// let sys = DynamicSystem::parse(
///     "struct Unicycle {
///          states { px, py, th }
///          inputs { v, omega }
///          dynamics { dot(px) = v * th.cos(); dot(py) = v * th.sin(); dot(th) = omega; }
///          barriers { disc = (px - 2.0).powi(2) + py.powi(2) - 1.0; }
///      }",
/// )?;
/// let disc = Barrier::of(&sys, "disc")?;
/// let (v, omega) = (Input::of(&sys, "v")?, Input::of(&sys, "omega")?);
/// let (ext, report) = Extension::new(sys)
///     .act(disc, &[v, omega])
///     .bounds(v, 0.0, 2.0)
///     .build()?;
/// // v at order 1, omega at order 2: one integrator on v makes both act at order 2.
/// assert_eq!(report.integrators, [1, 0]);
/// assert_eq!(report.barriers[0].extended_degree, 2);
/// assert_eq!(report.barriers[0].acting, [0, 1]);
/// assert_eq!(ext.model().inputs, ["v'", "omega"]);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct Extension<Sys> {
    sys: Sys,
    acting: Vec<(usize, usize)>,
    everywhere: bool,
    bounds: Vec<(usize, f64, f64)>,
    /// The first name given that is not `sys`'s: `(kind, name)`.
    alien: Option<(&'static str, &'static str)>,
}

impl<Sys: System> Extension<Sys> {
    /// No input extended yet.
    pub fn new(sys: Sys) -> Self {
        Extension {
            sys,
            acting: Vec::new(),
            everywhere: false,
            bounds: Vec::new(),
            alien: None,
        }
    }

    /// Remembers the first name that is not the model's.
    fn check_name(&mut self, what: &'static str, index: usize, name: &'static str) {
        let model = self.sys.model();
        let known = match what {
            "barrier" => model.barriers.get(index).map(|b| b.name),
            _ => model.inputs.get(index).copied(),
        };
        if known != Some(name) && self.alien.is_none() {
            self.alien = Some((what, name));
        }
    }

    /// `inputs` must act in `barrier`'s row.
    pub fn act(mut self, barrier: Barrier<Sys>, inputs: &[Input<Sys>]) -> Self {
        self.check_name("barrier", barrier.index(), barrier.name());
        for u in inputs {
            self.check_name("input", u.index(), u.name());
            self.acting.push((barrier.index(), u.index()));
        }
        self
    }

    /// Every input acts in every barrier it reaches, as far as one `k` allows (see the
    /// [module docs](self)).
    pub fn everywhere(mut self) -> Self {
        self.everywhere = true;
        self
    }

    /// Bounds `lower <= u <= upper` of `input` (an infinite end is no bound): barriers of
    /// the extended state if the input is extended, input bounds of the QP otherwise
    /// ([`Extended::input_bounds`]).
    pub fn bounds(mut self, input: Input<Sys>, lower: f64, upper: f64) -> Self {
        self.check_name("input", input.index(), input.name());
        self.bounds.push((input.index(), lower, upper));
        self
    }

    /// Chooses `k`, makes the extended system and derives it.
    ///
    /// # Errors
    /// [`ExtensionError`]: the original system does not derive, an input never reaches a
    /// barrier it must act in, no `k` serves every requirement, a barrier would exceed the
    /// ring's limit, the extended expansion does not carry an input where predicted, a
    /// name is not the system's, or the bounds are not usable.
    pub fn build(self) -> Result<(Extended<Sys>, ExtensionReport), ExtensionError> {
        let model = *self.sys.model();
        if let Some((what, name)) = self.alien {
            let declared: Vec<&str> = match what {
                "barrier" => model.barriers.iter().map(|b| b.name).collect(),
                _ => model.inputs.to_vec(),
            };
            return Err(NameError {
                model: model.name,
                what,
                name: name.to_string(),
                declared: declared.join(", "),
            }
            .into());
        }
        let derivation = Derivation::new(&self.sys)?;
        let rho: Vec<Vec<Option<usize>>> = derivation
            .structures()
            .iter()
            .map(|st| st.input_orders.clone())
            .collect();
        for &(b, j) in &self.acting {
            if rho[b][j].is_none() {
                return Err(ExtensionError::NeverReaches {
                    barrier: model.barriers[b].name,
                    input: model.inputs[j],
                    max: MAX_ORDER,
                });
            }
        }
        let k = match choose(&rho, &self.acting, self.everywhere) {
            Choice::Found(k) => k,
            Choice::Beyond { barrier, order } => {
                return Err(ExtensionError::BeyondRing {
                    barrier: model.barriers[barrier].name,
                    order,
                    max: MAX_ORDER,
                });
            }
            Choice::None => {
                return Err(ExtensionError::NoCommonOrder {
                    conflicts: conflicts(&rho, &self.acting)
                        .into_iter()
                        .map(|b| {
                            let mut inputs: Vec<usize> = self
                                .acting
                                .iter()
                                .filter(|&&(c, _)| c == b)
                                .map(|&(_, j)| j)
                                .collect();
                            inputs.sort_unstable();
                            inputs.dedup();
                            let names = inputs
                                .iter()
                                .map(|&j| {
                                    format!(
                                        "{} (order {})",
                                        model.inputs[j],
                                        rho[b][j].unwrap_or(0)
                                    )
                                })
                                .collect();
                            (model.barriers[b].name, names)
                        })
                        .collect(),
                });
            }
        };
        let mut seen = vec![false; model.input_dim()];
        for &(j, _, _) in &self.bounds {
            if let Some(s) = seen.get_mut(j) {
                if *s {
                    return Err(ExtensionError::DuplicateBounds {
                        input: model.inputs[j],
                    });
                }
                *s = true;
            }
        }
        let ext = Extended::new(self.sys, &k, &self.bounds)?;
        let extended = Derivation::new(&ext)?;
        let mut barriers = Vec::with_capacity(rho.len());
        for (b, st) in derivation.structures().iter().enumerate() {
            let (order, acting) = acting_at(&rho[b], &k).unwrap_or((st.relative_degree, vec![]));
            let got = extended.structure(b);
            for &j in &acting {
                if got.relative_degree != order || !got.inputs.contains(&j) {
                    let inputs: Vec<&str> = got.inputs.iter().map(|&i| model.inputs[i]).collect();
                    return Err(ExtensionError::NotRealised {
                        barrier: st.name,
                        input: model.inputs[j],
                        order,
                        found: got.relative_degree,
                        inputs: inputs.join(", "),
                    });
                }
            }
            barriers.push(BarrierExtension {
                name: st.name,
                relative_degree: st.relative_degree,
                extended_degree: got.relative_degree,
                input_orders: rho[b].clone(),
                acting,
            });
        }
        let report = ExtensionReport {
            integrators: k,
            barriers,
            extended: extended.structures().to_vec(),
            input_names: model.inputs.to_vec(),
        };
        Ok((ext, report))
    }
}

/// The extended order of a barrier with input orders `rho` under `k`, and the inputs
/// reaching it (`None` if no input reaches the barrier).
fn acting_at(rho: &[Option<usize>], k: &[usize]) -> Option<(usize, Vec<usize>)> {
    let order = rho
        .iter()
        .zip(k)
        .filter_map(|(r, k)| r.map(|r| r + k))
        .min()?;
    let acting = rho
        .iter()
        .zip(k)
        .enumerate()
        .filter(|(_, (r, k))| r.map(|r| r + *k) == Some(order))
        .map(|(j, _)| j)
        .collect();
    Some((order, acting))
}

enum Choice {
    Found(Vec<usize>),
    /// Every `k` meeting the requirements raises `barrier` to `order > MAX_ORDER`.
    Beyond {
        barrier: usize,
        order: usize,
    },
    None,
}

/// The exhaustive search of the module docs.
fn choose(rho: &[Vec<Option<usize>>], acting: &[(usize, usize)], everywhere: bool) -> Choice {
    let m = rho.first().map_or(0, Vec::len);
    let spread = rho
        .iter()
        .filter_map(|row| {
            let orders: Vec<usize> = row.iter().flatten().copied().collect();
            Some(orders.iter().max()? - orders.iter().min()?)
        })
        .max()
        .unwrap_or(0);
    // (acting pairs, -sum k): larger is better; ties keep the first in lexicographic order.
    let mut best: Option<((usize, i64), Vec<usize>)> = None;
    let mut beyond: Option<(usize, usize)> = None;
    let mut k = vec![0usize; m];
    loop {
        let mut ok = true;
        let mut pairs = 0;
        let mut high = None;
        for (b, row) in rho.iter().enumerate() {
            let Some((order, here)) = acting_at(row, &k) else {
                continue;
            };
            if acting.iter().any(|&(c, j)| c == b && !here.contains(&j)) {
                ok = false;
                break;
            }
            if order > MAX_ORDER && high.is_none() {
                high = Some((b, order));
            }
            pairs += here.len();
        }
        if ok {
            match high {
                Some(h) => {
                    if beyond.is_none() {
                        beyond = Some(h);
                    }
                }
                None => {
                    let score = (
                        if everywhere { pairs } else { 0 },
                        -(k.iter().sum::<usize>() as i64),
                    );
                    if best.as_ref().is_none_or(|(s, _)| score > *s) {
                        best = Some((score, k.clone()));
                    }
                }
            }
        }
        // The next k in lexicographic order (the last input fastest).
        let mut i = m;
        loop {
            if i == 0 {
                return match (best, beyond) {
                    (Some((_, k)), _) => Choice::Found(k),
                    (None, Some((barrier, order))) => Choice::Beyond { barrier, order },
                    (None, None) => Choice::None,
                };
            }
            i -= 1;
            if k[i] < spread {
                k[i] += 1;
                k[i + 1..].fill(0);
                break;
            }
        }
    }
}

/// A smallest set of barriers whose requirements alone admit no `k` (the first in
/// order of size, then of index): the barriers to name. All barriers with requirements if
/// they are too many to search (more than 12).
fn conflicts(rho: &[Vec<Option<usize>>], acting: &[(usize, usize)]) -> Vec<usize> {
    let mut with: Vec<usize> = acting.iter().map(|&(b, _)| b).collect();
    with.sort_unstable();
    with.dedup();
    if with.len() > 12 {
        return with;
    }
    let mut sets: Vec<u32> = (1..1u32 << with.len()).collect();
    sets.sort_by_key(|s| (s.count_ones(), core::cmp::Reverse(s.reverse_bits())));
    for set in sets {
        let chosen: Vec<usize> = (0..with.len())
            .filter(|i| set & (1 << i) != 0)
            .map(|i| with[i])
            .collect();
        let part: Vec<(usize, usize)> = acting
            .iter()
            .copied()
            .filter(|(b, _)| chosen.contains(b))
            .collect();
        if !matches!(choose(rho, &part, false), Choice::Found(_)) {
            return chosen;
        }
    }
    with
}

#[cfg(test)]
mod tests {
    use super::*;

    fn orders(rows: &[&[Option<usize>]]) -> Vec<Vec<Option<usize>>> {
        rows.iter().map(|r| r.to_vec()).collect()
    }

    #[test]
    fn the_least_k_aligns_the_requested_inputs() {
        // Unicycle obstacle: v at 1, omega at 2.
        let rho = orders(&[&[Some(1), Some(2)]]);
        let Choice::Found(k) = choose(&rho, &[(0, 0), (0, 1)], false) else {
            panic!("no k")
        };
        assert_eq!(k, [1, 0]);
        // Nothing requested: nothing extended.
        let Choice::Found(k) = choose(&rho, &[], false) else {
            panic!("no k")
        };
        assert_eq!(k, [0, 0]);
        // Everywhere: both act.
        let Choice::Found(k) = choose(&rho, &[], true) else {
            panic!("no k")
        };
        assert_eq!(k, [1, 0]);
    }

    #[test]
    fn everywhere_maximises_acting_pairs_across_barriers() {
        // Boat: obstacle (surge 2, yaw 3), speed limit (surge 1, yaw never).
        let rho = orders(&[&[Some(2), Some(3)], &[Some(1), None]]);
        let Choice::Found(k) = choose(&rho, &[], true) else {
            panic!("no k")
        };
        assert_eq!(k, [1, 0]);
        // Quadrotor wall: thrust at 2, torque at 4.
        let rho = orders(&[&[Some(2), Some(4)]]);
        let Choice::Found(k) = choose(&rho, &[], true) else {
            panic!("no k")
        };
        assert_eq!(k, [2, 0]);
    }

    #[test]
    fn conflicting_requirements_are_found_and_named() {
        // Barrier 0 needs k0 - k1 = 1, barrier 1 needs k1 - k0 = 1.
        let rho = orders(&[&[Some(1), Some(2)], &[Some(2), Some(1)]]);
        let req = [(0, 0), (0, 1), (1, 0), (1, 1)];
        assert!(matches!(choose(&rho, &req, false), Choice::None));
        // Either barrier alone is satisfiable: both are named.
        assert_eq!(conflicts(&rho, &req), [0, 1]);
        // A third barrier whose requirement is not in the smallest conflict is not named.
        let rho = orders(&[
            &[Some(1), Some(2)],
            &[Some(2), Some(1)],
            &[Some(1), Some(1)],
        ]);
        let req = [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0)];
        assert_eq!(conflicts(&rho, &req), [0, 1]);
    }

    #[test]
    fn an_extension_past_the_ring_is_reported_with_its_order() {
        let rho = orders(&[&[Some(MAX_ORDER), Some(MAX_ORDER + 1)]]);
        match choose(&rho, &[(0, 0), (0, 1)], false) {
            Choice::Beyond { barrier, order } => {
                assert_eq!((barrier, order), (0, MAX_ORDER + 1));
            }
            _ => panic!("expected Beyond"),
        }
    }
}
