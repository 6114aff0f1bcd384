//! The controller of a dynamic extension ([`Extended`]): it owns the integrator states
//! of the extended inputs, so that its user gives the plant's state and the policy's
//! reference and receives the plant's input.
//!
//! At sample `t_k` with measured `x`, [`ExtendedController::step`] forms
//! `z = (x, u_bar)` from its own `u_bar`, asks the controller of the extended system for
//! the extended input `w` (the rates `v_j`, the other inputs themselves) given the
//! tracking reference [`Extended::rate_reference`] of `u_ref`, and returns the applied
//! input `u(t_k)` (the chains' first entries, and `w_i` for an input that is not
//! extended). It then advances the chains exactly over the sample with `w` held
//! ([`Extended::advance_chains`]). Over the sample the plant must receive the chain's
//! output, for one integrator the ramp `u_j(t) = u_j(t_k) + (t - t_k) v_j`
//! ([`ExtendedController::input_at`]): that is the system the guarantees of
//! [`crate::model::extended`] are about. A plant that holds `u(t_k)` instead (a
//! zero-order-hold actuator) differs from it by at most `T |v_j|` in `u_j` over a
//! sample.

use crate::System;
use crate::decide::controller::{ControlError, Controller, StepResult};
use crate::model::extended::chain_polynomial;
use crate::model::{Extended, ExtendedError};

/// A step of an [`ExtendedController`] that failed.
#[derive(Debug, thiserror::Error)]
pub enum ExtendedControlError {
    /// The controller of the extended system failed.
    #[error(transparent)]
    Control(#[from] ControlError),
    /// A state, reference or actuator value of the wrong length.
    #[error(transparent)]
    Extended(#[from] ExtendedError),
    /// [`ExtendedController::step`] before [`ExtendedController::start`].
    #[error("the extended controller is not started")]
    NotStarted,
}

/// The controller of an extended system with the extended inputs' states it owns (see
/// the [module docs](self)).
pub struct ExtendedController<Sys: System> {
    ctl: Controller<Extended<Sys>>,
    kappa: f64,
    z: Vec<f64>,
    /// `z` at the last sample, before the chains were advanced.
    z_start: Vec<f64>,
    w_ref: Vec<f64>,
    u: Vec<f64>,
    w: Vec<f64>,
    started: bool,
}

impl<Sys: System> core::fmt::Debug for ExtendedController<Sys> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ExtendedController")
            .field("z", &self.z)
            .field("u", &self.u)
            .field("started", &self.started)
            .finish()
    }
}

impl<Sys: System> ExtendedController<Sys> {
    /// `ctl`, a controller of the extended system, with the reference tracked at rate
    /// `kappa` ([`crate::derive::DEFAULT_KAPPA`]).
    pub fn new(ctl: Controller<Extended<Sys>>, kappa: f64) -> Self {
        let ext = ctl.system();
        let m = ext.integrators().len();
        let q = ext.model().state_dim();
        ExtendedController {
            ctl,
            kappa,
            z: vec![0.0; q],
            z_start: vec![0.0; q],
            w_ref: vec![0.0; m],
            u: vec![0.0; m],
            w: vec![0.0; m],
            started: false,
        }
    }

    /// Starts at `t0` in plant state `x0`: the chains start at the measured actuator
    /// values `actuator` where given, else at `u_ref` clipped strictly inside the bounds
    /// ([`Extended::start_state`]); the extended controller is started at that `z`
    /// (Theorem 2's start condition checked on `z`, naming the level that fails).
    ///
    /// # Errors
    /// Slices of the wrong length, or the start errors of [`Controller::start`].
    pub fn start(
        &mut self,
        t0: f64,
        x0: &[f64],
        actuator: Option<&[f64]>,
        u_ref: &[f64],
    ) -> Result<(), ExtendedControlError> {
        self.started = false;
        let z = self.ctl.system().start_state(x0, actuator, u_ref)?;
        self.ctl.start(t0, &z)?;
        self.z = z;
        self.started = true;
        Ok(())
    }

    /// One sample at `t` with measured plant state `x` and the policy's reference
    /// `u_ref`: returns the applied input `u(t)`, and advances the chains to the next
    /// sample.
    ///
    /// # Errors
    /// Not started, slices of the wrong length, or the errors of
    /// [`Controller::step_with_reference`] (the chains are then left as they were).
    pub fn step(
        &mut self,
        t: f64,
        x: &[f64],
        u_ref: &[f64],
    ) -> Result<&[f64], ExtendedControlError> {
        if !self.started {
            return Err(ExtendedControlError::NotStarted);
        }
        let ext = self.ctl.system();
        let n = ext.plant_dim();
        if x.len() != n {
            return Err(ExtendedError::Length {
                what: "x",
                expected: n,
                found: x.len(),
            }
            .into());
        }
        self.z[..n].copy_from_slice(x);
        ext.rate_reference(&self.z, u_ref, self.kappa, &mut self.w_ref)?;
        let sample_time = self.ctl.sample_time();
        let w = &self.ctl.step_with_reference(t, &self.z, &self.w_ref)?.u;
        self.w.copy_from_slice(w);
        let ext = self.ctl.system();
        ext.applied_input(&self.z, &self.w, &mut self.u)?;
        self.z_start.copy_from_slice(&self.z);
        ext.advance_chains(&mut self.z, &self.w, sample_time)?;
        Ok(&self.u)
    }

    /// The input the plant receives at `tau` seconds into the last sample
    /// (`0 <= tau <= T`): the chains' output with the extended inputs held,
    /// `u_j(t_k + tau) = sum_{l < k} u_j^(l)(t_k) tau^l / l! + v_j tau^k / k!` (for one
    /// integrator `u_j + tau v_j`), and `w_i` for an input that is not extended.
    ///
    /// # Errors
    /// [`ExtendedError::Length`] if `u` is not one entry per input.
    pub fn input_at(&self, tau: f64, u: &mut [f64]) -> Result<(), ExtendedError> {
        let ext = self.ctl.system();
        if u.len() != self.u.len() {
            return Err(ExtendedError::Length {
                what: "u",
                expected: self.u.len(),
                found: u.len(),
            });
        }
        for (j, uj) in u.iter_mut().enumerate() {
            let Some(s) = ext.chain_state(j) else {
                *uj = self.w[j];
                continue;
            };
            let k = ext.integrators()[j];
            *uj = chain_polynomial(&self.z_start[s..s + k], self.w[j], tau);
        }
        Ok(())
    }

    /// The extended state `z = (x, u_bar)` at the next sample (after [`Self::step`]).
    pub fn extended_state(&self) -> &[f64] {
        &self.z
    }

    /// The extended input `w` of the last step (the rates `v_j`, the other inputs).
    pub fn extended_input(&self) -> &[f64] {
        &self.w
    }

    /// The last step's report of the extended controller.
    pub fn last(&self) -> &StepResult {
        self.ctl.last()
    }

    /// The controller of the extended system.
    pub fn controller(&self) -> &Controller<Extended<Sys>> {
        &self.ctl
    }
}
