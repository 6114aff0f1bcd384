//! What the controller measures: a map from the true state to the measured one at each
//! sample ([`Measurement`]), and seeded bounded noise on chosen states
//! ([`UniformNoise`]).

/// Maps the true plant state to the state the controller reads at a sample.
///
/// The plant is not affected; the controller, its observers (continuous ones see the
/// measured channel state held over the sample) and the policy read the measurement.
pub trait Measurement {
    /// Writes the measured state at time `t` of the true state `x` into `out`
    /// (`out.len() == x.len()`).
    fn measure(&mut self, t: f64, x: &[f64], out: &mut [f64]);
}

/// The true state, unchanged.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Exact;

impl Measurement for Exact {
    fn measure(&mut self, _t: f64, x: &[f64], out: &mut [f64]) {
        out.copy_from_slice(x);
    }
}

/// Independent uniform noise in `[-amplitude, amplitude]` added to each listed state at
/// every sample, from a seeded xorshift generator (the same seed gives the same noise).
#[derive(Clone, Debug, PartialEq)]
pub struct UniformNoise {
    states: Vec<usize>,
    amplitude: f64,
    rng: u64,
}

impl UniformNoise {
    /// Noise of `amplitude` on the states at indices `states`, seeded by `seed`. A
    /// non-finite or negative amplitude is taken as 0 and an index beyond the state as
    /// not there, so measuring never fails.
    pub fn new(states: &[usize], amplitude: f64, seed: u64) -> Self {
        let amplitude = if amplitude.is_finite() && amplitude > 0.0 {
            amplitude
        } else {
            0.0
        };
        UniformNoise {
            states: states.to_vec(),
            amplitude,
            // A zero state would stay zero.
            rng: seed ^ 0x9E37_79B9_7F4A_7C15,
        }
    }

    /// The amplitude.
    pub fn amplitude(&self) -> f64 {
        self.amplitude
    }

    fn draw(&mut self) -> f64 {
        let mut x = self.rng;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.rng = x;
        // 53 random bits to [0, 1), then to [-1, 1).
        let unit = (x >> 11) as f64 / (1u64 << 53) as f64;
        self.amplitude * (2.0 * unit - 1.0)
    }
}

impl Measurement for UniformNoise {
    fn measure(&mut self, _t: f64, x: &[f64], out: &mut [f64]) {
        out.copy_from_slice(x);
        for i in 0..self.states.len() {
            let n = self.draw();
            if let Some(v) = out.get_mut(self.states[i]) {
                *v += n;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_bounded_seeded_and_only_on_the_listed_states() {
        let mut a = UniformNoise::new(&[0, 2, 7], 0.3, 5);
        let mut b = UniformNoise::new(&[0, 2, 7], 0.3, 5);
        let x = [1.0, 2.0, 3.0];
        let (mut ya, mut yb) = ([0.0; 3], [0.0; 3]);
        let mut max = 0.0_f64;
        for k in 0..10_000 {
            a.measure(k as f64, &x, &mut ya);
            b.measure(k as f64, &x, &mut yb);
            assert_eq!(ya, yb);
            assert_eq!(ya[1], 2.0);
            for i in [0, 2] {
                assert!((ya[i] - x[i]).abs() <= 0.3);
                max = max.max((ya[i] - x[i]).abs());
            }
        }
        assert!(max > 0.29, "the noise fills its range: {max}");
        let mut none = UniformNoise::new(&[0], f64::NAN, 1);
        none.measure(0.0, &x, &mut ya);
        assert_eq!(ya, x);
    }
}
