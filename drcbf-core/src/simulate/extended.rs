//! The nominal policy of an extended system: the reference of the original inputs,
//! tracked through the integrators.

use crate::System;
use crate::model::Extended;
use crate::simulate::Policy;

/// A policy of the original system, as the reference of its dynamic extension
/// ([`Extended`]): at the extended state `z = (x, u_bar)` it asks `inner` for `u_ref` at
/// `x` and gives each extended input the rate [`Extended::rate_reference`] that tracks
/// it through its chain of `k` integrators with all poles at `-kappa` (for `k = 1`,
/// `v_ref = -kappa (u - u_ref)`: a first-order filter of bandwidth `kappa`), and each
/// input that is not extended `u_ref` itself. The safety filter then keeps the extended
/// inputs closest to these references (weighted by
/// [`crate::decide::controller::ControllerBuilder::input_weight`]).
/// [`crate::derive::DEFAULT_KAPPA`] says how to choose `kappa`.
#[derive(Debug)]
pub struct ExtendedPolicy<'a, Sys, P> {
    ext: &'a Extended<Sys>,
    inner: P,
    kappa: f64,
    u_ref: Vec<f64>,
}

impl<'a, Sys: System, P: Policy> ExtendedPolicy<'a, Sys, P> {
    /// `inner`'s reference tracked at rate `kappa` (1/s) through `ext`'s integrators.
    pub fn new(ext: &'a Extended<Sys>, inner: P, kappa: f64) -> Self {
        ExtendedPolicy {
            ext,
            inner,
            kappa,
            u_ref: vec![0.0; ext.integrators().len()],
        }
    }

    /// The reference of the original inputs at the last call.
    pub fn input_reference(&self) -> &[f64] {
        &self.u_ref
    }
}

impl<Sys: System, P: Policy> Policy for ExtendedPolicy<'_, Sys, P> {
    /// The extended reference; NaN on every entry if `z` or `v_ref` is not of the
    /// extended model's size (the controller then refuses the reference by name).
    fn reference(&mut self, t: f64, z: &[f64], v_ref: &mut [f64]) {
        let n = self.ext.plant_dim().min(z.len());
        self.inner.reference(t, &z[..n], &mut self.u_ref);
        if self
            .ext
            .rate_reference(z, &self.u_ref, self.kappa, v_ref)
            .is_err()
        {
            v_ref.fill(f64::NAN);
        }
    }
}
