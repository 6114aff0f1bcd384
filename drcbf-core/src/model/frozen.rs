//! A system with every input but one held as a state: what each input's own relative
//! degree is measured on.
//!
//! ## The relative degree of one input
//!
//! For the system (4), `x' = f(x) + g(x) u + d`, and a barrier `b`, the split (7) is taken
//! at the input relative degree `r`: the first order at which some input appears in
//! `b^(r)`. An input `u_j` has its own relative degree `rho_j`: the first order `k` at
//! which `d b^(k) / d u_j` is not identically zero, so `r = min_j rho_j`, and an input
//! with `rho_j > r` never enters the barrier's row `beta_u u` of (7) (a unicycle with
//! speed `v` and turn rate `omega`: `b' = 2 (p - p_o) . (v cos th, v sin th) + ...` holds
//! `v` alone, `omega` first appears in `b''`, multiplied by `v`).
//!
//! `rho_j` is the relative degree of the single input `u_j` of the *frozen* system, in
//! which the other inputs are states with zero dynamics:
//!
//! ```text
//! z = (x, u_{-j}),   z' = ( f(x) + sum_{i != j} g_i(x) u_i + d ,  0 )  +  ( g_j(x), 0 ) u_j
//! ```
//!
//! (`g_i` the column `i` of `g`). Along it the other inputs are constant, as they are
//! along the expansion behind (7), and read at whatever value the state `z` gives them,
//! so their products with `u_j` survive: `d b^(k) / d u_j` of the frozen system is that
//! of (4) at the same `(x, u)`. Setting the other inputs to zero instead would lose
//! exactly these products (the unicycle's `omega` term is proportional to `v`).
//!
//! [`Frozen`] is that system: a [`System`] like any other, evaluated over any
//! [`Scalar`], with its model made by [`Model::intern`]. Its states are the original
//! states followed by the held inputs, under their own names; its one input is `u_j`;
//! its disturbances, barriers and Lyapunov function are the original's, on the `x` part
//! of `z`. [`crate::derive::Derivation`] finds `rho_j` by expanding it at generic points
//! ([`crate::derive::BarrierStructure::input_orders`]).
//!
//! ```
//! use drcbf_core::model::{DynamicSystem, Frozen, Input};
//! use drcbf_core::System;
//!
//! let sys = DynamicSystem::parse(
//!     "struct Unicycle {
//!          states { px, py, th }
//!          inputs { v, omega }
//!          dynamics { dot(px) = v * th.cos(); dot(py) = v * th.sin(); dot(th) = omega; }
//!          barriers { wall = 1.0 - px; }
//!      }",
//! )?;
//! let omega = Input::of(&sys, "omega")?;
//! let frozen = Frozen::new(&sys, omega)?;
//! assert_eq!(frozen.model().states, ["px", "py", "th", "v"]);
//! assert_eq!(frozen.model().inputs, ["omega"]);
//! // px' = v cos(th) with v = 2 held as the fourth state.
//! let mut f = [0.0; 4];
//! frozen.drift(&[0.0, 0.0, 0.0, 2.0], &mut f);
//! assert_eq!(f, [2.0, 0.0, 0.0, 0.0]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::model::names::{Input, NameError};
use crate::model::scalar::Scalar;
use crate::model::system::ModelParts;
use crate::model::system::{Model, System};

/// `Sys` with every input but one held as a state (see the [module docs](self)).
///
/// Its evaluations allocate a scratch list of the entries of `g` per call: the wrapper
/// serves analyses at construction, not the control step.
pub struct Frozen<'a, Sys> {
    sys: &'a Sys,
    input: usize,
    model: &'static Model,
    /// Per input of `Sys`: the state of the frozen system that holds it (`None` for the
    /// free input).
    held: Vec<Option<usize>>,
    /// The positions in `Sys`'s input entries of the entries of the free input's column,
    /// in order.
    column: Vec<usize>,
}

impl<Sys> core::fmt::Debug for Frozen<'_, Sys> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Frozen")
            .field("model", &self.model.name)
            .field("input", &self.input)
            .finish()
    }
}

impl<'a, Sys: System> Frozen<'a, Sys> {
    /// `sys` with every input but `input` held as a state.
    ///
    /// # Errors
    /// A [`NameError`] if `input` is not an input of `sys`'s model (a name looked up in
    /// another system of the same type).
    pub fn new(sys: &'a Sys, input: Input<Sys>) -> Result<Self, NameError> {
        let model = sys.model();
        if model.inputs.get(input.index()) != Some(&input.name()) {
            return Err(NameError {
                model: model.name,
                what: "input",
                name: input.name().to_string(),
                declared: model.inputs.join(", "),
            });
        }
        Ok(Self::at(sys, input.index()))
    }

    /// `sys` with every input but input number `input` (in range) held.
    pub(crate) fn at(sys: &'a Sys, input: usize) -> Self {
        let model = sys.model();
        let n = model.state_dim();
        let mut held = vec![None; model.input_dim()];
        let mut next = n;
        for (i, slot) in held.iter_mut().enumerate() {
            if i != input {
                *slot = Some(next);
                next += 1;
            }
        }
        let mut parts = ModelParts::of(model);
        parts.name = format!("{} (inputs but `{}` held)", model.name, model.inputs[input]);
        parts.states.extend(
            (0..model.input_dim())
                .filter(|&i| i != input)
                .map(|i| model.inputs[i].to_string()),
        );
        parts.inputs = vec![model.inputs[input].to_string()];
        let column = parts.hold_inputs(model, &held, |_| 0);
        Frozen {
            sys,
            input,
            model: Model::intern(&parts),
            held,
            column,
        }
    }

    /// The wrapped system.
    pub fn system(&self) -> &'a Sys {
        self.sys
    }

    /// The free input's index in `Sys`.
    pub fn input(&self) -> usize {
        self.input
    }

    /// The frozen state `z = (x, u_{-j})` of state `x` and input `u` of `Sys`.
    ///
    /// # Panics
    /// If `x` or `u` is shorter than the model's states or inputs.
    pub fn state_of(&self, x: &[f64], u: &[f64]) -> Vec<f64> {
        let n = self.sys.model().state_dim();
        let mut z = x[..n].to_vec();
        z.extend(
            self.held
                .iter()
                .enumerate()
                .filter(|(_, h)| h.is_some())
                .map(|(i, _)| u[i]),
        );
        z
    }

    /// The entries of `g` of `Sys` at the `x` part of `z`.
    fn gains<S: Scalar>(&self, z: &[S]) -> Vec<S> {
        let model = self.sys.model();
        let mut g = vec![z[0].constant(0.0); model.input_entries.len()];
        self.sys.input_gain(&z[..model.state_dim()], &mut g);
        g
    }
}

impl<Sys: System> System for Frozen<'_, Sys> {
    fn model(&self) -> &Model {
        self.model
    }

    /// `f(x) + sum_{i != j} g_i(x) u_i` on the states of `Sys`, 0 on the held inputs.
    fn drift<S: Scalar>(&self, z: &[S], f: &mut [S]) {
        let model = self.sys.model();
        let n = model.state_dim();
        self.sys.drift(&z[..n], &mut f[..n]);
        let g = self.gains(z);
        for (e, &gv) in model.input_entries.iter().zip(&g) {
            if let Some(h) = self.held[e.input] {
                f[e.state] = f[e.state] + gv * z[h];
            }
        }
        for v in &mut f[n..] {
            *v = z[0].constant(0.0);
        }
    }

    /// The entries of the free input's column of `g`, in the order of `Sys`'s entries.
    fn input_gain<S: Scalar>(&self, z: &[S], g: &mut [S]) {
        let all = self.gains(z);
        for (dst, &k) in g.iter_mut().zip(&self.column) {
            *dst = all[k];
        }
    }

    fn barrier<S: Scalar>(&self, index: usize, z: &[S]) -> S {
        self.sys.barrier(index, &z[..self.sys.model().state_dim()])
    }

    fn lyapunov<S: Scalar>(&self, z: &[S]) -> Option<S> {
        self.sys.lyapunov(&z[..self.sys.model().state_dim()])
    }

    fn hard_barriers(&self) -> &[usize] {
        self.sys.hard_barriers()
    }

    /// `Sys`'s: the frozen functions are fixed compositions of `Sys`'s.
    fn parameter_values(&self, values: &mut [f64]) -> bool {
        self.sys.parameter_values(values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::system::{BarrierDecl, Disturbance, InputEntry, StaticModel};

    /// `x1' = x2 u1 + u2`, `x2' = -x1 + cos(x1) u2 + w`, `x3' = x1 u1`, with barriers
    /// `1 - x1` and `x2 x3`, and `V = x1^2 + x3^2`.
    struct Mixer;

    impl StaticModel for Mixer {
        const MODEL: Model = Model {
            name: "Mixer",
            states: &["x1", "x2", "x3"],
            inputs: &["u1", "u2"],
            parameters: &[],
            disturbances: &[Disturbance {
                name: "w",
                state: 1,
            }],
            drift_reads: &[&[], &[0], &[]],
            input_entries: &[
                InputEntry {
                    state: 0,
                    input: 0,
                    reads: &[1],
                },
                InputEntry {
                    state: 0,
                    input: 1,
                    reads: &[],
                },
                InputEntry {
                    state: 1,
                    input: 1,
                    reads: &[0],
                },
                InputEntry {
                    state: 2,
                    input: 0,
                    reads: &[0],
                },
            ],
            barriers: &[
                BarrierDecl {
                    name: "wall",
                    reads: &[0],
                },
                BarrierDecl {
                    name: "product",
                    reads: &[1, 2],
                },
            ],
            lyapunov_reads: Some(&[0, 2]),
        };
    }

    impl System for Mixer {
        fn model(&self) -> &Model {
            &Self::MODEL
        }
        fn drift<S: Scalar>(&self, x: &[S], f: &mut [S]) {
            f[0] = x[0].constant(0.0);
            f[1] = -x[0];
            f[2] = x[0].constant(0.0);
        }
        fn input_gain<S: Scalar>(&self, x: &[S], g: &mut [S]) {
            g[0] = x[1];
            g[1] = x[0].constant(1.0);
            g[2] = x[0].cos();
            g[3] = x[0];
        }
        fn barrier<S: Scalar>(&self, index: usize, x: &[S]) -> S {
            match index {
                0 => x[0].constant(1.0) - x[0],
                _ => x[1] * x[2],
            }
        }
        fn lyapunov<S: Scalar>(&self, x: &[S]) -> Option<S> {
            Some(x[0] * x[0] + x[2] * x[2])
        }
    }

    #[test]
    fn the_frozen_model_holds_the_other_inputs_as_states() {
        let u1 = Input::<Mixer>::named("u1").unwrap();
        let u2 = Input::<Mixer>::named("u2").unwrap();
        let free1 = Frozen::new(&Mixer, u1).unwrap();
        let m = free1.model();
        assert_eq!(m.name, "Mixer (inputs but `u1` held)");
        assert_eq!(m.states, ["x1", "x2", "x3", "u2"]);
        assert_eq!(m.inputs, ["u1"]);
        // x1' = u2 (held) + x2 u1; x2' = -x1 + cos(x1) u2 (held) + w; x3' = x1 u1.
        assert_eq!(m.drift_reads, [&[3][..], &[0, 3], &[], &[]]);
        let entries: Vec<_> = m
            .input_entries
            .iter()
            .map(|e| (e.state, e.input, e.reads))
            .collect();
        assert_eq!(entries, [(0, 0, &[1][..]), (2, 0, &[0][..])]);
        assert_eq!(m.disturbances, Mixer::MODEL.disturbances);
        assert_eq!(m.barriers, Mixer::MODEL.barriers);
        assert_eq!(m.lyapunov_reads, Some(&[0, 2][..]));
        assert_eq!(m.parameters, Mixer::MODEL.parameters);

        let free2 = Frozen::new(&Mixer, u2).unwrap();
        let m = free2.model();
        assert_eq!(m.states, ["x1", "x2", "x3", "u1"]);
        assert_eq!(m.inputs, ["u2"]);
        assert_eq!(m.drift_reads, [&[1, 3][..], &[0], &[0, 3], &[]]);
        let entries: Vec<_> = m
            .input_entries
            .iter()
            .map(|e| (e.state, e.input, e.reads))
            .collect();
        assert_eq!(entries, [(0, 0, &[][..]), (1, 0, &[0][..])]);
        // Interned: the same structure is the same model.
        assert!(std::ptr::eq(
            Frozen::new(&Mixer, u2).unwrap().model(),
            free2.model()
        ));
    }

    #[test]
    fn frozen_evaluations_are_the_original_nominal_rate() {
        let mut scratch = [0.0; 4];
        let mut frozen_scratch = [0.0; 2];
        for (x, u) in [
            ([0.3, -1.2, 0.7], [0.9, -0.4]),
            ([-2.0, 0.5, 1.5], [-1.3, 2.2]),
            ([0.0, 0.0, 0.0], [0.0, 1.0]),
        ] {
            let mut want = [0.0; 3];
            Mixer.nominal_rate(&x, &u, &mut want, &mut scratch);
            for j in 0..2 {
                let frozen = Frozen::at(&Mixer, j);
                let z = frozen.state_of(&x, &u);
                assert_eq!(z.len(), 4);
                assert_eq!(z[..3], x);
                assert_eq!(z[3], u[1 - j]);
                let mut rate = [0.0; 4];
                frozen.nominal_rate(&z, &[u[j]], &mut rate, &mut frozen_scratch);
                for s in 0..3 {
                    assert!(
                        (rate[s] - want[s]).abs() <= 1e-15 * want[s].abs(),
                        "input {j}, state {s}: {} vs {}",
                        rate[s],
                        want[s]
                    );
                }
                assert_eq!(rate[3], 0.0);
                // The free input's column and nothing else.
                let mut g = [0.0; 2];
                frozen.input_gain(&z, &mut g);
                let column: Vec<f64> = if j == 0 {
                    vec![x[1], x[0]]
                } else {
                    vec![1.0, x[0].cos()]
                };
                assert_eq!(g[..], column[..]);
                for k in 0..2 {
                    assert_eq!(frozen.barrier(k, &z), Mixer.barrier(k, &x));
                }
                assert_eq!(frozen.lyapunov(&z), Mixer.lyapunov(&x));
            }
        }
    }

    #[test]
    fn a_name_of_another_model_is_refused() {
        let alien = Input::<Mixer>::declared(1, "omega");
        let err = Frozen::new(&Mixer, alien).unwrap_err();
        assert_eq!(
            err.to_string(),
            "model `Mixer` declares no input `omega` (declared: u1, u2)"
        );
    }
}
