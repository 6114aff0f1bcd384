//! Time faults at the step: time that goes back, a repeated time, a non-finite time, and
//! a dropped sample. Sampled observers refuse a step off their sample grid with a typed
//! error and carry on at the expected sample (or after a restart); continuous observers
//! take any forward time and report the samples a gap skipped.

use drcbf::decide::controller::ControlError;
use drcbf::estimate::sampled::Intersample;
use drcbf::prelude::*;

mod cart;
use cart::Cart;

const T: f64 = 1e-3;

fn controller(update: ObserverUpdate) -> Controller<Cart> {
    let wind = ChannelSpec::bounds(&[0.1, 0.2, 0.4])
        .poles(&[-20.0, -30.0])
        .intersample(Intersample::new(2.0, 4.0, 8.0).expect("valid"));
    Controller::builder(Cart)
        .barrier(Cart::WALL, &[3.0, 3.0])
        .observers(update)
        .disturbance(Cart::W, wind)
        .input_bounds(Cart::A, -4.0, 4.0)
        .sample_time(T)
        .build()
        .expect("builds")
}

#[test]
fn time_that_goes_back_is_a_typed_error_naming_both_times() {
    for update in [ObserverUpdate::Continuous, ObserverUpdate::ZeroOrderHold] {
        let mut ctl = controller(update);
        let x = [0.0, 0.0];
        ctl.start(1.0, &x).expect("starts");
        // Before the start.
        assert_eq!(
            ctl.step(0.5, &x).unwrap_err(),
            ControlError::TimeWentBack { from: 1.0, to: 0.5 }
        );
        ctl.step(1.0, &x)
            .expect("the first step is at the start time");
        ctl.step(1.0 + T, &x).expect("the next sample");
        let err = ctl.step(1.0, &x).unwrap_err();
        assert_eq!(
            err,
            ControlError::TimeWentBack {
                from: 1.0 + T,
                to: 1.0
            }
        );
        let msg = err.to_string();
        assert!(msg.contains("went back") && msg.contains("1.001"), "{msg}");
        // Nothing changed: the next sample still steps.
        ctl.step(1.0 + 2.0 * T, &x).expect("carries on");
        for t in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(matches!(
                ctl.step(t, &x).unwrap_err(),
                ControlError::NonFiniteTime { .. }
            ));
        }
        assert!(matches!(
            ctl.start(f64::NAN, &x).unwrap_err(),
            ControlError::NonFiniteTime { .. }
        ));
    }
}

#[test]
fn a_repeated_time_re_evaluates_continuous_observers_and_is_off_sample_for_sampled_ones() {
    let x = [0.2, 0.1];
    let mut ctl = controller(ObserverUpdate::Continuous);
    ctl.start(0.0, &x).expect("starts");
    let first = ctl.step(0.0, &x).expect("steps").u.clone();
    let again = ctl.step(0.0, &x).expect("the same instant again").u.clone();
    assert_eq!(first, again);
    let filtered = ctl
        .step_with_reference(0.0, &x, &[-1.0])
        .expect("a new reference at the same instant");
    assert_eq!(filtered.u[0], -1.0);

    for update in [
        ObserverUpdate::ZeroOrderHold,
        ObserverUpdate::FirstOrderHold,
    ] {
        let mut ctl = controller(update);
        ctl.start(0.0, &x).expect("starts");
        ctl.step(0.0, &x).expect("steps");
        assert_eq!(
            ctl.step(0.0, &x).unwrap_err(),
            ControlError::OffSample {
                expected: T,
                got: 0.0
            },
            "{update:?}"
        );
        assert!(matches!(
            ctl.step(0.5 * T, &x).unwrap_err(),
            ControlError::OffSample { .. }
        ));
        ctl.step(T, &x).expect("the next sample");
        // A time within the relative tolerance of the sample is the sample.
        ctl.step(2.0 * T * (1.0 + 1e-12), &x)
            .expect("within tolerance");
    }
}

/// A sampled run with dropped samples: the dropped sample is refused by name, a step at
/// the expected time (a late retry) carries on, and a restart carries on too; neither
/// breaks the estimates (they match an unbroken run exactly after a retry).
#[test]
fn a_dropped_sample_is_refused_by_sampled_observers_and_the_run_carries_on() {
    for update in [
        ObserverUpdate::ZeroOrderHold,
        ObserverUpdate::FirstOrderHold,
    ] {
        let x_at = |k: usize| [0.1 + 1e-3 * k as f64, 0.5];
        let mut reference = controller(update);
        let mut faulty = controller(update);
        reference.start(0.0, &x_at(0)).expect("starts");
        faulty.start(0.0, &x_at(0)).expect("starts");
        for k in 0..20 {
            let t = k as f64 * T;
            let want = reference.step(t, &x_at(k)).expect("steps").u.clone();
            if k == 10 {
                // Sample 10 is dropped: the controller is called at sample 11.
                let err = faulty.step(t + T, &x_at(k + 1)).unwrap_err();
                let ControlError::SampleSkipped { expected, got } = err else {
                    panic!("{update:?}: {err}");
                };
                assert!((expected - t).abs() < 1e-15 && got == t + T, "{err}");
                assert!(err.to_string().contains("sample skipped"), "{err}");
            }
            let got = faulty.step(t, &x_at(k)).expect("carries on").u.clone();
            assert_eq!(got, want, "{update:?} at sample {k}");
        }
        // A gap, then a restart at the current time: the run carries on from there.
        let t = 30.0 * T;
        assert!(matches!(
            faulty.step(t, &x_at(30)).unwrap_err(),
            ControlError::SampleSkipped { .. }
        ));
        faulty.start(t, &x_at(30)).expect("restarts");
        faulty.step(t, &x_at(30)).expect("steps after the restart");
        faulty
            .step(t + T, &x_at(31))
            .expect("and at the next sample");
    }
}

#[test]
fn continuous_observers_take_a_gap_and_report_the_missed_samples() {
    let x = [0.0, 0.0];
    let mut ctl = controller(ObserverUpdate::Continuous);
    ctl.start(0.0, &x).expect("starts");
    assert_eq!(ctl.step(0.0, &x).expect("steps").missed_samples, 0);
    assert_eq!(ctl.step(T, &x).expect("steps").missed_samples, 0);
    assert_eq!(ctl.step(4.0 * T, &x).expect("a gap").missed_samples, 2);
    assert_eq!(ctl.step(4.4 * T, &x).expect("early").missed_samples, 0);
}

/// The measurement checks: settings validated by name; a stuck state and a jump are
/// typed errors naming the state; the run carries on at the next valid measurement.
#[test]
fn stuck_and_jumping_measurements_are_named_and_the_run_carries_on() {
    use drcbf::decide::controller::{BuildError, Field, MeasurementChecks};
    let checks = |max_jump: Vec<f64>| MeasurementChecks {
        stuck_samples: 3,
        max_jump,
    };
    let build = |c| {
        Controller::builder(Cart)
            .barrier(Cart::WALL, &[3.0, 3.0])
            .observers(ObserverUpdate::Continuous)
            .disturbance(
                Cart::W,
                ChannelSpec::bounds(&[0.1, 0.2, 0.4]).poles(&[-20.0, -30.0]),
            )
            .sample_time(T)
            .measurement_checks(c)
            .build()
    };
    assert_eq!(
        build(checks(vec![0.1])).unwrap_err(),
        BuildError::MaxJumpCount {
            given: 1,
            states: 2
        }
    );
    assert_eq!(
        build(checks(vec![0.1, f64::NAN])).unwrap_err().to_string(),
        BuildError::NotPositive {
            field: Field::MaxJump { state: "v" },
            value: f64::NAN
        }
        .to_string()
    );
    let mut ctl = build(checks(vec![0.01, 0.01])).expect("builds");
    // v = 1 moves p at 1 m/s, beyond the wind bound 0.1.
    let x_at = |k: usize| [1e-3 * k as f64 - 0.5, 1.0];
    ctl.start(0.0, &x_at(0)).expect("starts");
    for k in 0..5 {
        ctl.step(k as f64 * T, &x_at(k)).expect("steps");
    }
    // p stuck at its value of sample 4 for samples 5, 6, 7: refused at the third.
    let frozen = [x_at(4)[0], 1.0];
    for k in 5..7 {
        let _ = ctl.step(k as f64 * T, &frozen);
    }
    let err = ctl.step(7.0 * T, &frozen).unwrap_err();
    assert!(
        matches!(
            err,
            ControlError::StuckMeasurement {
                state: "p",
                samples: 3,
                ..
            }
        ),
        "{err}"
    );
    assert!(matches!(
        ctl.step(8.0 * T, &frozen).unwrap_err(),
        ControlError::StuckMeasurement { .. }
    ));
    ctl.step(9.0 * T, &x_at(9)).expect("the sensor moves again");
    ctl.step(10.0 * T, &x_at(10)).expect("steps");
    // A spike of 0.5 on p is refused; the next sample is checked against the one before.
    let spiked = [x_at(11)[0] + 0.5, 1.0];
    let err = ctl.step(11.0 * T, &spiked).unwrap_err();
    assert!(
        matches!(
            err,
            ControlError::MeasurementJump {
                state: "p",
                limit: 0.01,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("jumped"), "{err}");
    ctl.step(12.0 * T, &x_at(12)).expect("carries on");
}
