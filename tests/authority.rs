//! Authority with a scale: a barrier whose input gain is small for what its row asks is
//! reported ([`BarrierReport::required_input`], [`BarrierReport::weak_authority`]), and so
//! is an input the QP drives beyond the input range ([`StepResult::input_beyond_range`]),
//! on the held-out kind of system: a gain that vanishes on a curve, approached to `1e-3`
//! and `1e-6`.

use drcbf::decide::controller::{BarrierReport, BuildError, DEFAULT_INPUT_RANGE, Field};
use drcbf::prelude::*;

drcbf::system! {
    /// A level `z` that drifts up at unit rate; the input acts on it with the gain
    /// `x^2 + y^2 - 1`, which vanishes on the unit circle of the fixed coordinates `(x, y)`.
    pub struct Ring {
        states { x, y, z }
        inputs { u }
        dynamics {
            dot(x) = 0.0;
            dot(y) = 0.0;
            dot(z) = 1.0 + (x * x + y * y - 1.0) * u;
        }
        barriers { ceiling = 1.0 - z; }
    }
}

/// The state at distance `s` outside the circle, at angle 0.7, with `b = 0.1`: the row
/// `-1 + b - g u >= 0` (pole 1) asks `u <= -0.9 / g`, `g = (1 + s)^2 - 1`.
fn near_the_circle(s: f64) -> [f64; 3] {
    let rho = 1.0 + s;
    [rho * 0.7f64.cos(), rho * 0.7f64.sin(), 0.9]
}

fn step(ctl: &mut Controller<Ring>, x: &[f64; 3]) -> StepResult {
    ctl.start(0.0, x).unwrap();
    ctl.step(0.0, x).unwrap().clone()
}

#[test]
fn a_gain_vanishing_on_a_curve_is_weak_for_what_the_row_asks() {
    let mut ctl = Controller::builder(Ring)
        .barrier(Ring::CEILING, &[1.0])
        .build()
        .unwrap();
    for (s, weak) in [(1.0, false), (1e-3, false), (1e-6, true)] {
        let x = near_the_circle(s);
        let g = (x[0] * x[0] + x[1] * x[1]) - 1.0;
        let result = step(&mut ctl, &x);
        let report: &BarrierReport = &result.barriers[0];
        // The gain against the row's own coefficients does not see it: 2e-6 is far above
        // the rounding threshold of `input_authority`.
        assert!(!report.authority_lost, "s = {s}");
        assert!(report.input_authority > 1e-7, "s = {s}");
        // What the row asks: 0.9 / |g| (450 at 1e-3, 4.5e5 at 1e-6), by hand.
        let asked = 0.9 / g.abs();
        assert!(
            (report.required_input - asked).abs() <= 1e-9 * asked,
            "s = {s}: {} vs {asked}",
            report.required_input
        );
        assert_eq!(report.weak_authority, weak, "s = {s}");
        assert_eq!(result.weak_authority().count(), usize::from(weak));
        // With no input bounds the QP honours the row with that input.
        assert!((result.u[0].abs() - asked).abs() <= 1e-6 * asked, "s = {s}");
        assert_eq!(result.input_beyond_range, asked > DEFAULT_INPUT_RANGE);
    }
}

#[test]
fn the_range_is_a_setting_and_defaults_to_the_input_bounds() {
    let x = near_the_circle(1e-3);
    // The user's range: 450 is beyond 100.
    let mut ctl = Controller::builder(Ring)
        .barrier(Ring::CEILING, &[1.0])
        .input_range(100.0)
        .build()
        .unwrap();
    let result = step(&mut ctl, &x);
    assert!(result.barriers[0].weak_authority);
    assert!(result.input_beyond_range);
    assert_eq!(result.weak_authority().collect::<Vec<_>>(), ["ceiling"]);
    // Bounds of +-50 on u: the range is their corner, the row is weak, the QP cannot
    // honour it and the fallback gives an input within the bounds (not beyond range).
    let mut ctl = Controller::builder(Ring)
        .barrier(Ring::CEILING, &[1.0])
        .input_bounds(Ring::U, -50.0, 50.0)
        .build()
        .unwrap();
    ctl.start(0.0, &near_the_circle(1.0)).unwrap();
    let result = ctl.step(0.0, &x).unwrap();
    assert!(result.barriers[0].weak_authority);
    assert!(!result.status.is_solved());
    assert!(!result.input_beyond_range && result.u[0].abs() <= 50.0);
    // +inf turns the report off; zero, negative and NaN ranges are refused by name.
    let mut ctl = Controller::builder(Ring)
        .barrier(Ring::CEILING, &[1.0])
        .input_range(f64::INFINITY)
        .build()
        .unwrap();
    let result = step(&mut ctl, &near_the_circle(1e-6));
    assert!(!result.barriers[0].weak_authority && !result.input_beyond_range);
    for bad in [0.0, -1.0, f64::NAN] {
        let err = Controller::builder(Ring)
            .input_range(bad)
            .build()
            .unwrap_err();
        assert!(
            matches!(
                err,
                BuildError::NotPositive {
                    field: Field::InputRange,
                    ..
                }
            ),
            "{err:?}"
        );
        assert!(err.to_string().contains("input_range"), "{err}");
    }
}

/// A row that `u = 0` satisfies asks nothing; a row with a zero gain that `u = 0` does not
/// satisfy asks an infinite input and is weak whatever the range (and its authority lost).
#[test]
fn required_input_at_the_extremes() {
    let mut ctl = Controller::builder(Ring)
        .barrier(Ring::CEILING, &[1.0])
        .input_range(f64::MAX)
        .build()
        .unwrap();
    // Far below the ceiling the drift is harmless: 0.
    let result = step(&mut ctl, &[2.0, 0.0, -5.0]);
    assert_eq!(result.barriers[0].required_input, 0.0);
    assert!(!result.barriers[0].weak_authority);
    // On the circle the gain is 0 and the row fails at u = 0.
    ctl.start(0.0, &[2.0, 0.0, 0.9]).unwrap();
    let result = ctl.step(0.0, &[1.0, 0.0, 0.9]).unwrap();
    let report = &result.barriers[0];
    assert!(report.authority_lost);
    assert_eq!(report.required_input, f64::INFINITY);
    assert!(report.weak_authority);
    assert!(!result.status.is_solved(), "0 u >= 0.9 has no solution");
}
