//! The campaign's random numbers: SplitMix64 for seeding, xoshiro256** for the stream.
//!
//! Both are the public-domain generators of Vigna and Blackman, written out here in a
//! few lines so that a campaign's draws depend on nothing but this file:
//!
//! ```text
//! splitmix64:   z = (s += 0x9e3779b97f4a7c15);  z = (z ^ z>>30) * 0xbf58476d1ce4e5b9;
//!               z = (z ^ z>>27) * 0x94d049bb133111eb;  return z ^ z>>31
//! xoshiro256**: out = rotl(s1 * 5, 7) * 9;  t = s1 << 17;  s2 ^= s0;  s3 ^= s1;
//!               s1 ^= s2;  s0 ^= s3;  s2 ^= t;  s3 = rotl(s3, 45)
//! ```
//!
//! Run `i` of a campaign with base seed `S` draws from [`Rng::for_run`]`(S, i)`, whose
//! state is a function of `(S, i)` alone: the runs can be executed in any order, on any
//! number of threads or machines, and draw the same numbers.

/// One step of SplitMix64 on `state`: the next output (the campaign's seeding, and a
/// small seeded stream of its own for callers that need one, such as
/// `examples/peer_states.rs`).
pub fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    mix64(*state)
}

/// The SplitMix64 output function, a bijection of `u64`.
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A xoshiro256** generator (period `2^256 - 1`), seeded through SplitMix64.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// The generator whose state is the first four SplitMix64 outputs from `seed` (the
    /// seeding its authors recommend; the state is never all zero).
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let s = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Rng { s }
    }

    /// The generator of run `index` of the campaign with base seed `seed`: seeded with
    /// `mix64(mix64(seed) ^ mix64(index))`. `mix64` is a bijection, so for one base seed
    /// distinct runs get distinct seeds.
    pub fn for_run(seed: u64, index: u64) -> Self {
        Rng::new(mix64(mix64(seed) ^ mix64(index)))
    }

    /// The generator with state `s` as given (for reference vectors); `None` if all zero.
    pub fn from_state(s: [u64; 4]) -> Option<Self> {
        (s != [0; 4]).then_some(Rng { s })
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let out = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        out
    }

    /// Uniform on `[0, 1)`: the top 53 bits scaled by `2^-53`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform on `[lo, hi)` (`lo` if the interval is empty).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        if hi > lo {
            lo + (hi - lo) * self.unit()
        } else {
            lo
        }
    }

    /// Uniform on `[centre - half_width, centre + half_width)`.
    pub fn around(&mut self, centre: f64, half_width: f64) -> f64 {
        self.uniform(centre - half_width, centre + half_width)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SplitMix64 from seed 0 (the reference implementation's first outputs).
    #[test]
    fn splitmix64_reference() {
        let mut s = 0;
        assert_eq!(splitmix64(&mut s), 0xe220_a839_7b1d_cdaf);
        assert_eq!(splitmix64(&mut s), 0x6e78_9e6a_a1b9_65f4);
    }

    /// xoshiro256** from state `[1, 2, 3, 4]`; the first two outputs by hand:
    /// `rotl(2 * 5, 7) * 9 = 11520`, then `s1 = 0` gives 0.
    #[test]
    fn xoshiro256starstar_reference() {
        let mut rng = Rng::from_state([1, 2, 3, 4]).unwrap();
        let got: Vec<u64> = (0..4).map(|_| rng.next_u64()).collect();
        assert_eq!(got, [11520, 0, 1509978240, 1215971899390074240]);
        assert!(Rng::from_state([0; 4]).is_none());
    }

    #[test]
    fn runs_are_distinct_and_reproducible() {
        let a: Vec<u64> = (0..3).map(|i| Rng::for_run(7, i).next_u64()).collect();
        let b: Vec<u64> = (0..3).map(|i| Rng::for_run(7, i).next_u64()).collect();
        assert_eq!(a, b);
        assert!(a[0] != a[1] && a[1] != a[2] && a[0] != a[2]);
        assert_ne!(Rng::for_run(8, 0), Rng::for_run(7, 0));
    }

    #[test]
    fn unit_is_in_range_with_the_right_mean() {
        let mut rng = Rng::new(42);
        let n = 100_000;
        let mut sum = 0.0;
        for _ in 0..n {
            let u = rng.unit();
            assert!((0.0..1.0).contains(&u));
            sum += u;
        }
        // Standard error of the mean is 1/sqrt(12 n) ~ 0.0009.
        assert!((sum / n as f64 - 0.5).abs() < 0.005);
        assert_eq!(rng.uniform(2.0, 2.0), 2.0);
        let v = rng.uniform(-3.0, -1.0);
        assert!((-3.0..-1.0).contains(&v));
    }
}
