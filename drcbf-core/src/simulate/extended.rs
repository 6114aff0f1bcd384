//! The nominal policy of an extended system: the reference of the original inputs,
//! tracked through the integrators.

use crate::System;
use crate::model::Extended;
use crate::simulate::Policy;

/// A policy of the original system, as the reference of its dynamic extension
/// ([`Extended`]): at the extended state `z = (x, u_bar)` it asks `inner` for `u_ref` at
/// `x` and gives each extended input the rate that tracks it through its chain of `k`
/// integrators with all poles at `-kappa`,
///
/// ```text
/// v_ref = -sum_{l < k} C(k, l) kappa^(k - l) (u^(l) - [l = 0] u_ref)
/// ```
///
/// (for `k = 1`, `v_ref = -kappa (u - u_ref)`: a first-order filter of bandwidth
/// `kappa`), and each input that is not extended `u_ref` itself. The safety filter then
/// keeps the extended rates closest to these references (weighted by
/// [`crate::decide::controller::ControllerBuilder::input_weight`]).
/// [`crate::derive::DEFAULT_KAPPA`] says how to choose `kappa`.
#[derive(Debug)]
pub struct ExtendedPolicy<P> {
    inner: P,
    kappa: f64,
    n: usize,
    /// Per input: `(first chain state, k)`, `k = 0` for an input that is not extended.
    chains: Vec<(usize, usize)>,
    u_ref: Vec<f64>,
}

impl<P: Policy> ExtendedPolicy<P> {
    /// `inner`'s reference tracked at rate `kappa` (1/s) through `ext`'s integrators.
    pub fn new<Sys: System>(ext: &Extended<Sys>, inner: P, kappa: f64) -> Self {
        let chains = ext
            .integrators()
            .iter()
            .enumerate()
            .map(|(j, &k)| (ext.chain_state(j).unwrap_or(0), k))
            .collect();
        ExtendedPolicy {
            inner,
            kappa,
            n: ext.plant_dim(),
            chains,
            u_ref: vec![0.0; ext.integrators().len()],
        }
    }

    /// The reference of the original inputs at the last call.
    pub fn input_reference(&self) -> &[f64] {
        &self.u_ref
    }
}

impl<P: Policy> Policy for ExtendedPolicy<P> {
    fn reference(&mut self, t: f64, z: &[f64], v_ref: &mut [f64]) {
        self.inner.reference(t, &z[..self.n], &mut self.u_ref);
        for ((v, &(s, k)), &u_ref) in v_ref.iter_mut().zip(&self.chains).zip(&self.u_ref) {
            if k == 0 {
                *v = u_ref;
                continue;
            }
            // C(k, l) kappa^(k - l), from l = k - 1 (C = k, kappa) down to l = 0.
            let mut sum = 0.0;
            let mut binom = 1.0;
            let mut power = 1.0;
            for l in (0..k).rev() {
                binom *= (l + 1) as f64;
                binom /= (k - l) as f64;
                power *= self.kappa;
                let error = z[s + l] - if l == 0 { u_ref } else { 0.0 };
                sum += binom * power * error;
            }
            *v = -sum;
        }
    }
}
