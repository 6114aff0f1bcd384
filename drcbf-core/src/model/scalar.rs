//! The scalar trait that every function of a declared system is generic over.
//!
//! A declaration written once evaluates on plain `f64` (simulation, observers, the CLF)
//! and on the truncated Taylor series of [`crate::derive::taylor`] (the derivative split (7) and
//! the bounds of (19)). All arithmetic in generated code is `Self op Self`; constants
//! (parameters, literals) are lifted into the evaluation context of a state with
//! [`Scalar::constant`].

use core::fmt::Debug;
use core::ops::{Add, Div, Mul, Neg, Sub};

/// A number type the dynamics, barriers and Lyapunov functions can be evaluated on.
///
/// Implemented by `f64` and by [`crate::derive::taylor::Jet`]. The elementary functions are the
/// ones a declaration may use; their names follow `f64`'s.
///
/// ```
/// use drcbf_core::Scalar;
/// fn energy<S: Scalar>(q: S, p: S) -> S {
///     p * p * q.constant(0.5) + (q.constant(1.0) - q.cos())
/// }
/// assert!((energy(0.0_f64, 2.0) - 2.0).abs() < 1e-15);
/// ```
pub trait Scalar:
    Copy
    + Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The constant `value` in the same evaluation context as `self`.
    fn constant(self, value: f64) -> Self;
    /// The plain value (for a series: its constant term).
    fn value(self) -> f64;
    /// `self^n` for an integer `n`.
    fn powi(self, n: i32) -> Self;
    /// `self^p` for a constant real exponent `p` (requires `self > 0` unless `p` is an integer).
    fn powf(self, p: f64) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Exponential.
    fn exp(self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Tangent.
    fn tan(self) -> Self;
    /// Arc tangent.
    fn atan(self) -> Self;
    /// Four-quadrant arc tangent of `self / x`.
    fn atan2(self, x: Self) -> Self;
    /// Hyperbolic sine.
    fn sinh(self) -> Self;
    /// Hyperbolic cosine.
    fn cosh(self) -> Self;
    /// Hyperbolic tangent.
    fn tanh(self) -> Self;
    /// `sqrt(self^2 + other^2)`.
    fn hypot(self, other: Self) -> Self;
}

impl Scalar for f64 {
    #[inline]
    fn constant(self, value: f64) -> Self {
        value
    }
    #[inline]
    fn value(self) -> f64 {
        self
    }
    #[inline]
    fn powi(self, n: i32) -> Self {
        f64::powi(self, n)
    }
    #[inline]
    fn powf(self, p: f64) -> Self {
        f64::powf(self, p)
    }
    #[inline]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline]
    fn exp(self) -> Self {
        f64::exp(self)
    }
    #[inline]
    fn ln(self) -> Self {
        f64::ln(self)
    }
    #[inline]
    fn sin(self) -> Self {
        f64::sin(self)
    }
    #[inline]
    fn cos(self) -> Self {
        f64::cos(self)
    }
    #[inline]
    fn tan(self) -> Self {
        f64::tan(self)
    }
    #[inline]
    fn atan(self) -> Self {
        f64::atan(self)
    }
    #[inline]
    fn atan2(self, x: Self) -> Self {
        f64::atan2(self, x)
    }
    #[inline]
    fn sinh(self) -> Self {
        f64::sinh(self)
    }
    #[inline]
    fn cosh(self) -> Self {
        f64::cosh(self)
    }
    #[inline]
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    #[inline]
    fn hypot(self, other: Self) -> Self {
        f64::hypot(self, other)
    }
}

/// Whether every entry of `values` is finite, without a branch per entry (the fast path
/// of the finiteness checks on the per-step path; on `false` the caller looks for the
/// entry to name).
pub(crate) fn all_finite(values: &[f64]) -> bool {
    const EXPONENT: u64 = 0x7ff0_0000_0000_0000;
    !values
        .iter()
        .fold(false, |bad, v| bad | (v.to_bits() & EXPONENT == EXPONENT))
}

#[cfg(test)]
mod tests {
    use super::all_finite;
    use proptest::prelude::*;

    proptest! {
        /// The branch-free check equals `iter().all(is_finite)` on any bit pattern
        /// (subnormals, signed zeros, infinities, every NaN payload).
        #[test]
        fn all_finite_equals_the_plain_check(bits in proptest::collection::vec(any::<u64>(), 0..12),
                                             pick in any::<u64>()) {
            let mut values: Vec<f64> = bits.iter().map(|&b| f64::from_bits(b)).collect();
            // mostly finite slices, so both answers are met
            if pick % 2 == 0 {
                values.iter_mut().for_each(|v| if !v.is_finite() { *v = 1.0 });
            }
            prop_assert_eq!(all_finite(&values), values.iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn all_finite_edge_cases() {
        assert!(all_finite(&[]));
        assert!(all_finite(&[
            0.0,
            -0.0,
            f64::MIN_POSITIVE / 2.0,
            f64::MAX,
            f64::MIN
        ]));
        for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, -f64::NAN] {
            assert!(!all_finite(&[1.0, bad, 2.0]));
        }
    }
}
