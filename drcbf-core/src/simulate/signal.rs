//! Disturbance signals `d(t)` and reference policies `u_ref(t, x)` for closed-loop runs.

/// A disturbance signal `d_c(t)` with its time derivatives, one per declared channel.
pub trait DisturbanceSignal {
    /// Number of derivative orders `d_c^(0..orders)` provided per channel.
    /// [`crate::simulate::simulate`] refuses a signal that provides fewer than the
    /// controller's barrier rows use ([`crate::simulate::SimField::Signal`]).
    fn orders(&self) -> usize;
    /// Number of channels `c` the signal provides, if it has a fixed number (the
    /// default, `None`, is not checked: a signal that writes every channel, or one that
    /// does not say). [`crate::simulate::simulate`] refuses a signal whose count differs
    /// from the model's disturbances ([`crate::simulate::SimField::Signal`]).
    fn channels(&self) -> Option<usize> {
        None
    }
    /// Writes `d_c^(j)(t)` into `out[c * orders + j]`.
    fn evaluate(&self, t: f64, out: &mut [f64]);
    /// Called after every integrator step with the new time and state (for signals that
    /// switch on events, such as the UAV wind that stops once `p_x >= 0`).
    fn update(&mut self, t: f64, x: &[f64]) {
        let _ = (t, x);
    }
}

/// No disturbance at all: zeros on every channel ([`DisturbanceSignal::channels`] is
/// `None`) and every order up to [`NoDisturbance::orders`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NoDisturbance {
    /// Derivative orders reported (all zero).
    pub orders: usize,
}

impl DisturbanceSignal for NoDisturbance {
    fn orders(&self) -> usize {
        self.orders
    }
    fn evaluate(&self, _t: f64, out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
    }
}

/// A nominal policy: the reference input `u_ref(t, x)` that a safety filter keeps as close
/// as the barrier rows allow. Closures `FnMut(f64, &[f64], &mut [f64])` are policies.
pub trait Policy {
    /// Writes the reference input at time `t` and state `x` into `u_ref` (one entry per
    /// input).
    fn reference(&mut self, t: f64, x: &[f64], u_ref: &mut [f64]);
}

impl<F: FnMut(f64, &[f64], &mut [f64])> Policy for F {
    fn reference(&mut self, t: f64, x: &[f64], u_ref: &mut [f64]) {
        self(t, x, u_ref)
    }
}

/// A sinusoidal disturbance per channel, `d_c(t) = a_c cos(omega_c t + phase_c)`, with its
/// derivatives `d_c^(j) = a_c omega_c^j cos(omega_c t + phase_c + j pi/2)` in closed
/// form: it obeys Assumption 1 with `delta_{c,j} = |a_c| omega_c^j`. It provides exactly
/// one channel per wave ([`DisturbanceSignal::channels`]), so a simulation of a model
/// with another number of disturbances is refused rather than run with the missing
/// channels at zero.
///
/// ```
/// use drcbf_core::simulate::{DisturbanceSignal, Sinusoids};
/// let wind = Sinusoids::new(&[(3.5, 0.5, 0.0)], 2);
/// let mut d = [0.0; 2];
/// wind.evaluate(0.0, &mut d);
/// assert_eq!(d, [3.5, 0.0]);
/// assert_eq!(wind.channels(), Some(1));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Sinusoids {
    waves: Vec<(f64, f64, f64)>,
    orders: usize,
}

impl Sinusoids {
    /// One `(amplitude, angular frequency, phase)` per channel, derivatives `0..orders`.
    pub fn new(waves: &[(f64, f64, f64)], orders: usize) -> Self {
        Sinusoids {
            waves: waves.to_vec(),
            orders: orders.max(1),
        }
    }
}

impl DisturbanceSignal for Sinusoids {
    fn orders(&self) -> usize {
        self.orders
    }
    fn channels(&self) -> Option<usize> {
        Some(self.waves.len())
    }
    fn evaluate(&self, t: f64, out: &mut [f64]) {
        for (c, &(a, w, phase)) in self.waves.iter().enumerate() {
            let (sin, cos) = (w * t + phase).sin_cos();
            let mut scale = a;
            for j in 0..self.orders {
                // cos(phi + j pi/2) = cos, -sin, -cos, sin.
                let value = match j % 4 {
                    0 => cos,
                    1 => -sin,
                    2 => -cos,
                    _ => sin,
                };
                if let Some(o) = out.get_mut(c * self.orders + j) {
                    *o = scale * value;
                }
                scale *= w;
            }
        }
    }
}
