//! Failed and infeasible QPs are typed outcomes; the fallback rule decides the input,
//! which is never NaN.

mod common;

use common::{Cart, source};
use drcbf_core::decide::clf::IssClf;
use drcbf_core::decide::controller::{
    ControlError, Controller, ControllerSettings, Fallback, StepStatus,
};
use drcbf_core::decide::qp::clarabel::ClarabelQp;
use drcbf_core::decide::qp::{QpData, QpError, QpReport, QpSettings, QpSolver};

/// A back-end that fails on the main QP (two rows: the wall and the CLF); the
/// safest-input QP (one row) is solved by Clarabel.
struct Failing {
    dims: (usize, usize),
    inner: ClarabelQp,
}

impl QpSolver for Failing {
    fn dimensions(&self) -> (usize, usize) {
        self.dims
    }
    fn solve(&mut self, data: &QpData, z: &mut [f64]) -> Result<QpReport, QpError> {
        if self.dims.1 == 2 {
            return Err(QpError::NumericalFailure {
                status: "test failure",
                attempts: 1,
            });
        }
        self.inner.solve(data, z)
    }
    fn multipliers(&self) -> &[f64] {
        self.inner.multipliers()
    }
}

fn failing(fallback: Fallback) -> Controller<Cart> {
    let clf = IssClf::new(&Cart, 1.0, 1.0).unwrap();
    let mut settings = ControllerSettings::uniform(2.0, &[2], 0.1, 0.01);
    settings.fallback = fallback;
    Controller::with_solvers(
        Cart,
        source("nominal"),
        Some(Box::new(clf)),
        settings,
        |n, m| {
            Ok(Box::new(Failing {
                dims: (n, m),
                inner: ClarabelQp::new(n, m, QpSettings::default())?,
            }) as Box<dyn QpSolver>)
        },
    )
    .unwrap()
}

#[test]
fn fallbacks_apply_their_rules() {
    // Near the wall and rushing at it: the barrier row demands braking.
    let x = [0.9, 1.0];
    let mut c = failing(Fallback::Error);
    c.start(0.0, &[0.0, 0.0]).unwrap();
    let err = c.step(0.0, &x).unwrap_err();
    assert!(matches!(err, ControlError::Qp { .. }), "{err}");

    let mut c = failing(Fallback::HoldLast);
    c.start(0.0, &[0.0, 0.0]).unwrap();
    let r = c.step(0.0, &x).unwrap();
    assert_eq!(r.u, vec![0.0]);
    assert!(matches!(
        r.status,
        StepStatus::Fallback {
            rule: Fallback::HoldLast,
            ..
        }
    ));

    let mut c = failing(Fallback::Safest);
    c.start(0.0, &[0.0, 0.0]).unwrap();
    let r = c.step(0.0, &x).unwrap();
    assert!(matches!(
        r.status,
        StepStatus::Fallback {
            rule: Fallback::Safest,
            ..
        }
    ));
    // The safest input satisfies the barrier row up to its soft slack: the row needs
    // u <= -3.6 and the slack weight 1e6 leaves a violation of 3.6 / 1e6.
    assert!(
        r.u[0].is_finite() && r.barriers[0].residual >= -1e-5,
        "{:?}",
        r.u
    );
    assert!(r.u[0] < 0.0);
}

#[test]
fn infeasible_rows_are_named() {
    // The wall needs u <= -(phi0 - mu)/1 = ...; an input floor of 0 forbids braking.
    let clf = IssClf::new(&Cart, 1.0, 1.0).unwrap();
    let mut settings = ControllerSettings::uniform(2.0, &[2], 0.1, 0.01);
    settings.input_bounds = Some((vec![0.0], vec![5.0]));
    settings.fallback = Fallback::Error;
    let mut c = Controller::new(
        Cart,
        source("nominal"),
        Some(Box::new(clf)),
        settings.clone(),
    )
    .unwrap();
    c.start(0.0, &[0.0, 0.0]).unwrap();
    let err = c.step(0.0, &[0.9, 1.0]).unwrap_err();
    let ControlError::Qp {
        source: cause,
        rows,
        ..
    } = &err
    else {
        panic!("expected a QP error, got {err}");
    };
    assert!(matches!(cause, QpError::PrimalInfeasible { .. }), "{cause}");
    // The rows of the certificate: the wall and the input floor (the certificate need not
    // be minimal, so the ceiling may be listed too).
    assert!(
        rows.contains("barrier `wall`") && rows.contains("u_min[u]"),
        "{rows}"
    );
    // With the safest-input rule the input respects the bounds and is as safe as they allow.
    settings.fallback = Fallback::Safest;
    let clf = IssClf::new(&Cart, 1.0, 1.0).unwrap();
    let mut c = Controller::new(Cart, source("nominal"), Some(Box::new(clf)), settings).unwrap();
    c.start(0.0, &[0.0, 0.0]).unwrap();
    let r = c.step(0.0, &[0.9, 1.0]).unwrap();
    assert!(r.u[0].abs() < 1e-6, "{:?}", r.u);
}

#[test]
fn a_solver_of_the_wrong_size_is_refused() {
    let clf = IssClf::new(&Cart, 1.0, 1.0).unwrap();
    let settings = ControllerSettings::uniform(2.0, &[2], 0.1, 0.01);
    let err = Controller::with_solvers(
        Cart,
        source("nominal"),
        Some(Box::new(clf)),
        settings,
        |n, m| Ok(Box::new(ClarabelQp::new(n + 1, m, QpSettings::default())?) as Box<dyn QpSolver>),
    )
    .unwrap_err();
    assert!(
        err.to_string()
            .starts_with("controller setting `qp solver`"),
        "{err}"
    );
}
