//! The controller interface by name: typed names from `system!`, every misconfiguration
//! a typed error naming what is at fault, an atomic start, parameters that change
//! between steps.

use drcbf::decide::controller::{BuildError, ControlError, Field, Row};
use drcbf::estimate::{EstimatorError, ObserverDesign};
use drcbf::model::NameError;
use drcbf::prelude::*;

drcbf::system! {
    /// A unicycle at constant speed in the wind with the round obstacle of (6).
    #[derive(Copy)]
    pub struct Unicycle {
        params { v: f64 = 1.0, xo: f64 = 2.0, yo: f64 = 0.0, r: f64 = 0.5 }
        states { px, py, th }
        inputs { omega }
        disturbances { wx -> px, wy -> py }
        dynamics {
            dot(px) = v * th.cos() + wx;
            dot(py) = v * th.sin() + wy;
            dot(th) = omega;
        }
        barriers { obstacle = (px - xo).powi(2) + (py - yo).powi(2) - r * r; }
        lyapunov = (px - 4.0).powi(2) + py * py;
    }
}

fn wind() -> ChannelSpec {
    ChannelSpec::bounds(&[0.2, 0.2, 0.2]).poles(&[-20.0, -30.0])
}

fn filter() -> ControllerBuilder<Unicycle> {
    filter_with_wx(wind())
}

/// [`filter`] with other settings of `wx` (a channel is given once).
fn filter_with_wx(wx: ChannelSpec) -> ControllerBuilder<Unicycle> {
    Controller::builder(Unicycle::default())
        .barrier(Unicycle::OBSTACLE, &[2.0, 2.0])
        .observers(ObserverUpdate::Continuous)
        .disturbance(Unicycle::WX, wx)
        .disturbance(Unicycle::WY, wind())
        .input_bounds(Unicycle::OMEGA, -3.0, 3.0)
        .sample_time(0.01)
}

const X0: [f64; 3] = [-1.0, 0.4, 0.0];

#[test]
fn names_are_typed_constants_and_lookups_name_the_name() {
    assert_eq!((Unicycle::PX.index(), Unicycle::PX.name()), (0, "px"));
    assert_eq!(Unicycle::TH.index(), 2);
    assert_eq!(Unicycle::OMEGA.name(), "omega");
    assert_eq!((Unicycle::WY.index(), Unicycle::WY.name()), (1, "wy"));
    assert_eq!(Unicycle::OBSTACLE.index(), 0);
    assert_eq!(
        Barrier::<Unicycle>::named("obstacle"),
        Ok(Unicycle::OBSTACLE)
    );
    assert_eq!(
        Channel::<Unicycle>::named("wz"),
        Err(NameError {
            model: "Unicycle",
            what: "disturbance",
            name: "wz".into(),
            declared: "wx, wy".into(),
        })
    );
    assert_eq!(
        State::<Unicycle>::named("x").unwrap_err().to_string(),
        "model `Unicycle` declares no state `x` (declared: px, py, th)"
    );
    let inputs: Vec<_> = Input::<Unicycle>::all().map(|i| i.name()).collect();
    assert_eq!(inputs, ["omega"]);
}

#[test]
fn every_misconfiguration_is_a_typed_error() {
    // Wrong pole count, naming the barrier and what it needs.
    let err = filter()
        .barrier(Unicycle::OBSTACLE, &[1.0])
        .build()
        .unwrap_err();
    assert_eq!(
        err,
        BuildError::PoleCount {
            barrier: "obstacle",
            relative_degree: 2,
            given: 1
        }
    );
    // A bad pole.
    let err = filter()
        .barrier(Unicycle::OBSTACLE, &[1.0, -1.0])
        .build()
        .unwrap_err();
    assert!(
        err.to_string()
            .starts_with("barrier `obstacle`: cascade pole p_2 = -1"),
        "{err}"
    );
    // Settings out of range, naming the field.
    for (builder, field, value) in [
        (filter().sample_time(0.0), Field::SampleTime, 0.0),
        (filter().sample_time(f64::NAN), Field::SampleTime, f64::NAN),
        (filter().default_pole(-2.0), Field::DefaultPole, -2.0),
    ] {
        match builder.build().unwrap_err() {
            BuildError::NotPositive { field: f, value: v } => {
                assert_eq!(f, field);
                assert!(v == value || (v.is_nan() && value.is_nan()));
            }
            other => panic!("{other}"),
        }
    }
    let clf = IssClf::new(&Unicycle::default(), 1.0, 1.0).unwrap();
    let err = filter().drcbf(clf, -0.1).build().unwrap_err();
    assert_eq!(
        err,
        BuildError::NotPositive {
            field: Field::SlackWeight,
            value: -0.1
        }
    );
    // Input bounds that are not an interval.
    let err = filter()
        .input_bounds(Unicycle::OMEGA, 3.0, -3.0)
        .build()
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "input_bounds[omega]: [3, -3] is not an interval of inputs: lower > upper"
    );
    // A disturbance the barrier needs but no bounds for it.
    let err = Controller::builder(Unicycle::default())
        .observers(ObserverUpdate::Continuous)
        .disturbance(Unicycle::WX, wind())
        .build()
        .unwrap_err();
    assert_eq!(
        err,
        BuildError::Estimate(EstimatorError::MissingChannel {
            channel: "wy",
            needed: 2
        })
    );
    assert_eq!(
        err.to_string(),
        "disturbance `wy`: the barriers need its derivatives up to order 1, give its bounds"
    );
    // A bound list of the wrong length says how many are needed (q + 1 = 3).
    let err = filter_with_wx(ChannelSpec::bounds(&[0.2, 0.2]))
        .build()
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "disturbance `wx`: 3 Assumption-1 bounds delta_0..delta_2 are needed, 2 given"
    );
    // A bad bound, an observer of too low an order, a bad bandwidth.
    let err = filter_with_wx(ChannelSpec::bounds(&[0.2, 0.0, 0.2]))
        .build()
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "disturbance `wx`: delta_1 = 0 must be finite and > 0"
    );
    let err = filter_with_wx(wind().poles(&[-20.0])).build().unwrap_err();
    assert_eq!(
        err,
        BuildError::Estimate(EstimatorError::ObserverOrder {
            channel: "wx",
            order: 1,
            needed: 2
        })
    );
    let err = filter_with_wx(wind().observer(ObserverDesign::Bandwidth(0.0)))
        .build()
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "disturbance `wx`: observer bandwidth 0 must be finite and > 0"
    );
    let err = filter_with_wx(wind().gains(&[1.0, f64::INFINITY]))
        .build()
        .unwrap_err();
    assert!(err.to_string().starts_with("disturbance `wx`: "), "{err}");
}

#[test]
fn defaults_fill_what_is_not_given() {
    // Relative degree inferred, default poles, default observer order and bandwidth.
    let ctl = Controller::builder(Unicycle::default())
        .observers(ObserverUpdate::Continuous)
        .disturbance(Unicycle::WX, ChannelSpec::bounds(&[0.2, 0.2, 0.2]))
        .disturbance(Unicycle::WY, ChannelSpec::bounds(&[0.2, 0.2, 0.2]))
        .build()
        .unwrap();
    assert_eq!(ctl.cascades()[0].poles(), &[1.0, 1.0]);
    let orders: Vec<_> = ctl.estimator().observer_orders().collect();
    assert_eq!(orders, [("wx", 2), ("wy", 2)]);
    assert_eq!(
        ctl.sample_time(),
        drcbf::decide::controller::DEFAULT_SAMPLE_TIME
    );
    assert_eq!(ctl.fallback(), Fallback::Safest);
    assert_eq!(ctl.estimator().kind(), SourceKind::Observer);
}

#[test]
fn a_failed_start_leaves_the_controller_unstarted() {
    let mut ctl = filter().build().unwrap();
    ctl.start(0.0, &X0).unwrap();
    assert!(ctl.is_started());
    // Inside the obstacle: Theorem 2 fails at level 0.
    let err = ctl.start(0.0, &[2.0, 0.1, 0.0]).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("barrier `obstacle`: Theorem 2 start condition fails at level 0"),
        "{err}"
    );
    assert!(!ctl.is_started());
    assert_eq!(ctl.step(0.0, &X0).unwrap_err(), ControlError::NotStarted);
    // Heading at the obstacle with too little turn rate: the QP cannot be solved.
    let err = ctl.start(0.0, &[0.0, 0.05, 0.0]).unwrap_err();
    let ControlError::InfeasibleAtStart { rows, .. } = &err else {
        panic!("{err}");
    };
    assert!(rows.0.contains(&Row::Barrier("obstacle")), "{rows}");
    assert!(rows.0.contains(&Row::InputMax("omega")) || rows.0.contains(&Row::InputMin("omega")));
    assert!(!ctl.is_started());
    // A bad state is refused before anything changes.
    let err = ctl.start(0.0, &[0.0, f64::NAN, 0.0]).unwrap_err();
    assert_eq!(err.to_string(), "state `py` is not finite (NaN)");
    assert!(!ctl.is_started());
    // A good start after failures works.
    ctl.start(0.0, &X0).unwrap();
    assert!(ctl.step(0.0, &X0).unwrap().status.is_solved());
}

#[test]
fn parameters_change_between_steps_as_if_rebuilt() {
    let moved = Unicycle {
        xo: 2.6,
        yo: 0.3,
        ..Unicycle::default()
    };
    let mut changed = filter().build().unwrap();
    let mut rebuilt = Controller::builder(moved)
        .barrier(Unicycle::OBSTACLE, &[2.0, 2.0])
        .observers(ObserverUpdate::Continuous)
        .disturbance(Unicycle::WX, wind())
        .disturbance(Unicycle::WY, wind())
        .input_bounds(Unicycle::OMEGA, -3.0, 3.0)
        .sample_time(0.01)
        .build()
        .unwrap();
    changed.start(0.0, &X0).unwrap();
    rebuilt.start(0.0, &X0).unwrap();
    let x = [0.5, 0.2, 0.1];
    changed.step_with_reference(0.01, &x, &[0.5]).unwrap();
    rebuilt.step_with_reference(0.01, &x, &[0.5]).unwrap();
    changed.system_mut().xo = 2.6;
    changed.system_mut().yo = 0.3;
    let a = changed
        .step_with_reference(0.02, &x, &[0.5])
        .unwrap()
        .clone();
    let b = rebuilt
        .step_with_reference(0.02, &x, &[0.5])
        .unwrap()
        .clone();
    assert_eq!(a.u, b.u);
    assert_eq!(a.barriers, b.barriers);
    assert_eq!(changed.system(), &moved);
}

#[test]
fn reference_inputs_are_checked() {
    let mut ctl = filter().build().unwrap();
    ctl.start(0.0, &X0).unwrap();
    assert_eq!(
        ctl.step_with_reference(0.0, &X0, &[0.0, 1.0]).unwrap_err(),
        ControlError::ReferenceDimension { got: 2, want: 1 }
    );
    assert_eq!(
        ctl.step_with_reference(0.0, &X0, &[f64::INFINITY])
            .unwrap_err()
            .to_string(),
        "reference input `omega` is not finite (inf)"
    );
}

#[test]
fn fallbacks_are_counted_in_the_record() {
    // Heading at the obstacle with |omega| <= 1: the QP becomes infeasible on the way;
    // the safest input keeps the loop running and every such sample is recorded.
    let mut ctl = filter()
        .input_bounds(Unicycle::OMEGA, -1.0, 1.0)
        .barrier(Unicycle::OBSTACLE, &[3.0, 3.0])
        .build()
        .unwrap();
    let mut straight = |_t: f64, _x: &[f64], u: &mut [f64]| u[0] = 0.0;
    let record = simulate(
        &mut ctl,
        &[-1.0, 0.1, 0.0],
        &mut NoDisturbance { orders: 2 },
        SimSettings::new(3.0).policy(&mut straight),
    )
    .unwrap();
    let fallbacks = record.fallbacks();
    assert_eq!(record.qp_failures(), fallbacks);
    assert_eq!(ctl.counts().fallbacks as usize, fallbacks);
    assert!(fallbacks > 0, "the scenario is built to need the fallback");
    assert!(
        record
            .samples
            .iter()
            .all(|s| s.solved == s.fallback.is_none() && s.u[0].abs() <= 1.0 + 1e-9)
    );
}

drcbf::system! {
    /// The input acts through `x1`: no authority over the wall where `x1 = 0`.
    pub struct Singular {
        states { x1, x2 }
        inputs { u }
        dynamics { dot(x1) = x2; dot(x2) = x1 * u; }
        barriers { wall = 2.0 - x1; }
    }
}

#[test]
fn a_state_dependent_loss_of_authority_is_reported_by_the_step() {
    let mut ctl = Controller::builder(Singular).build().unwrap();
    ctl.start(0.0, &[0.5, 0.0]).unwrap();
    let step = ctl.step(0.0, &[0.5, 0.0]).unwrap();
    assert!(!step.barriers[0].authority_lost);
    assert!(step.barriers[0].input_authority > 0.1);
    assert_eq!(step.lost_authority().count(), 0);
    // At x1 = 0 the row reads 0 u >= phi_0 - mu: the step says so.
    let step = ctl.step(0.01, &[0.0, 0.3]).unwrap();
    assert!(step.barriers[0].authority_lost);
    assert_eq!(step.barriers[0].input_authority, 0.0);
    assert_eq!(step.lost_authority().collect::<Vec<_>>(), ["wall"]);
}

#[test]
fn infeasible_steps_name_a_minimal_set_of_rows_and_the_fallback_keeps_running() {
    use drcbf::decide::qp::QpError;
    let mut ctl = filter()
        .input_bounds(Unicycle::OMEGA, -1.0, 1.0)
        .barrier(Unicycle::OBSTACLE, &[3.0, 3.0])
        .ignore_disturbance()
        .build()
        .unwrap();
    let sys = Unicycle::default();
    let mut x = [-1.0, 0.1, 0.0];
    ctl.start(0.0, &x).unwrap();
    let (mut infeasible, mut steps) = (0, 0);
    for k in 0..300 {
        let t = k as f64 * 0.01;
        let step = ctl.step_with_reference(t, &x, &[0.0]).unwrap();
        steps += 1;
        if let StepStatus::Fallback { error, rule } = &step.status {
            assert_eq!(*rule, Fallback::Safest);
            let QpError::PrimalInfeasible { rows } = error else {
                panic!("t = {t}: {error}");
            };
            // The obstacle's row and one side of the turn-rate bound: an irreducible set.
            let rows: Vec<usize> = rows.iter().collect();
            assert_eq!(rows.len(), 2, "t = {t}: {rows:?}");
            assert_eq!(rows[0], 0);
            assert!(step.u[0].abs() <= 1.0 + 1e-12);
            infeasible += 1;
        }
        // Euler on the plant, wind-free.
        let omega = step.u[0];
        x = [
            x[0] + 0.01 * sys.v * x[2].cos(),
            x[1] + 0.01 * sys.v * x[2].sin(),
            x[2] + 0.01 * omega,
        ];
    }
    assert!(
        infeasible > 0,
        "the scenario is built to be infeasible near the obstacle"
    );
    assert_eq!(ctl.counts().fallbacks, infeasible);
    assert_eq!(ctl.counts().steps, steps);
}
