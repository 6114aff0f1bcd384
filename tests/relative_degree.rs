//! The input relative degree found from the expansion itself, not only from the dependency
//! graph: input terms that cancel identically raise r above the structural order (checked
//! against finite differences of simulated trajectories, `tests/common/mod.rs`), an input
//! that first appears multiplied by a disturbance or never appears is refused at
//! construction, and a gain that vanishes only at some states is reported per evaluation.

mod common;

use common::{Case, Expected, Wave, check};
use drcbf::derive::taylor::MAX_ORDER;
use drcbf::derive::{AUTHORITY_THRESHOLD, Derivation, DeriveError, StructureError};
use drcbf::estimate::Estimates;

drcbf::system! {
    /// The input terms of b' cancel: b' = x2^2 - x1^2, b'' = -2 (x1^2 + x2^2) u - 4 x1 x2.
    pub struct Cancel {
        states { x1, x2 }
        inputs { u }
        dynamics {
            dot(x1) = u * x1 + x2;
            dot(x2) = -u * x2 - x1;
        }
        barriers { product = x1 * x2; }
    }
}

drcbf::system! {
    /// The cancelling pair with a disturbed third state: b' = x2^2 - x1^2 + x1 x3
    /// + (-x3 + sin(x1) / 2 + w) / 2, beta_1 = w / 2, beta_2 = (x1 - 1/2) w + w' / 2.
    pub struct CancelDisturbed {
        states { x1, x2, x3 }
        inputs { u }
        disturbances { w -> x3 }
        dynamics {
            dot(x1) = u * x1 + x2;
            dot(x2) = -u * x2 - x1 + x3;
            dot(x3) = -x3 + 0.5 * x1.sin() + w;
        }
        barriers { product = x1 * x2 + 0.5 * x3; }
    }
}

drcbf::system! {
    /// The cancelling pair with a disturbance on x1: b' = x2^2 - x1^2 + x2 d, and b''
    /// holds -x2 d u next to -2 (x1^2 + x2^2) u.
    pub struct CancelTimesDisturbance {
        states { x1, x2 }
        inputs { u }
        disturbances { d -> x1 }
        dynamics {
            dot(x1) = u * x1 + x2 + d;
            dot(x2) = -u * x2 - x1;
        }
        barriers { product = x1 * x2; }
    }
}

drcbf::system! {
    /// A gain that vanishes at x1 = 0: b = 1 - x1, b'' = -x1 u.
    pub struct Singular {
        states { x1, x2 }
        inputs { u }
        dynamics {
            dot(x1) = x2;
            dot(x2) = x1 * u;
        }
        barriers { wall = 1.0 - x1; }
    }
}

drcbf::system! {
    /// x1 x2 is conserved whatever u does: b^(i) = (-1)^i x3 at every order.
    pub struct Conserved {
        states { x1, x2, x3 }
        inputs { u }
        dynamics {
            dot(x1) = u * x1;
            dot(x2) = -u * x2;
            dot(x3) = -x3;
        }
        barriers { level = x1 * x2 + x3; }
    }
}

#[test]
fn cancelling_input_terms_raise_the_relative_degree() {
    let d = Derivation::new(&Cancel).unwrap();
    let st = d.structure(0);
    assert_eq!((st.structural_relative_degree, st.relative_degree), (1, 2));
    assert_eq!(
        st.to_string(),
        "barrier `product`: r = 2 (structural 1; the input terms cancel identically below \
         order 2), r_D = none; inputs at order r: u; no disturbance derivative needed; deg \
         beta_i in y: beta_1:0 beta_2:0"
    );
    check(&Case {
        sys: Cancel,
        x0: &[0.7, -0.4],
        u: &[0.9],
        waves: &[],
        expected: &[Expected {
            name: "product",
            relative_degree: 2,
            disturbance_relative_degree: None,
            disturbance_orders: &[],
            inputs: &[0],
            beta_degrees: &[0, 0],
        }],
    });
    // The closed forms: alpha_1 = x2^2 - x1^2, alpha_2 = -4 x1 x2, beta_u = -2 (x1^2 + x2^2).
    let mut d = d;
    let (x1, x2) = (0.7, -0.4);
    let split = d
        .evaluate(&Cancel, 0, &[x1, x2], &Estimates::new(0, 2))
        .unwrap();
    assert!((split.alpha[1] - (x2 * x2 - x1 * x1)).abs() < 1e-15);
    assert!((split.alpha[2] + 4.0 * x1 * x2).abs() < 1e-15);
    assert!((split.beta_u[0] + 2.0 * (x1 * x1 + x2 * x2)).abs() < 1e-15);
    assert!(split.has_input_authority());
}

#[test]
fn cancelling_input_terms_with_a_disturbance() {
    let mut d = Derivation::new(&CancelDisturbed).unwrap();
    assert_eq!(d.structure(0).structural_relative_degree, 1);
    // The disturbance orders follow the final r = 2: w and w' (r = 1 would need w only).
    assert_eq!(d.required_orders(), vec![2]);
    check(&Case {
        sys: CancelDisturbed,
        x0: &[0.6, -0.5, 0.3],
        u: &[0.8],
        waves: &[Wave::new(0.2, 0.4, 1.7, 0.6)],
        expected: &[Expected {
            name: "product",
            relative_degree: 2,
            disturbance_relative_degree: Some(1),
            disturbance_orders: &[2],
            inputs: &[0],
            beta_degrees: &[1, 1],
        }],
    });
    // beta and Gamma in closed form at an estimate (w, w') = (0.4, -0.3) with bounds
    // (0.05, 0.2).
    let x = [0.6, -0.5, 0.3];
    let mut est = Estimates::new(1, 2);
    est.set(0, 0, 0.4, 0.05).unwrap();
    est.set(0, 1, -0.3, 0.2).unwrap();
    let split = d.evaluate(&CancelDisturbed, 0, &x, &est).unwrap();
    let close = |a: f64, b: f64| (a - b).abs() < 1e-14;
    assert!(close(split.beta[1], 0.5 * 0.4), "{}", split.beta[1]);
    // Gamma is rounded outward by the relative margin 1e-12 (`ROUNDING_MARGIN`).
    let outward = |a: f64, b: f64| a >= b && a - b <= 2e-12 * b;
    assert!(outward(split.gamma[1], 0.5 * 0.05), "{}", split.gamma[1]);
    assert!(close(split.beta[2], (x[0] - 0.5) * 0.4 + 0.5 * -0.3));
    assert!(outward(
        split.gamma[2],
        (x[0] - 0.5).abs() * 0.05 + 0.5 * 0.2
    ));
    // beta_u = -2 (x1^2 + x2^2) + cos(x1) x1 / 4 + x1 x3.
    let beta_u = -2.0 * (x[0] * x[0] + x[1] * x[1]) + 0.25 * x[0].cos() * x[0] + x[0] * x[2];
    assert!(close(split.beta_u[0], beta_u), "{}", split.beta_u[0]);
}

#[test]
fn an_input_that_first_appears_times_a_disturbance_is_refused() {
    let err = Derivation::new(&CancelTimesDisturbance).unwrap_err();
    assert!(err.at_construction());
    assert_eq!(
        err,
        DeriveError::Structure(StructureError::InputTimesDisturbance {
            barrier: "product",
            order: 2,
            structural: 1,
            input: "u",
            channel: "d",
            derivative: 0,
        })
    );
}

#[test]
fn a_gain_that_vanishes_at_some_states_is_reported_per_evaluation() {
    let mut d = Derivation::new(&Singular).unwrap();
    let st = d.structure(0).clone();
    assert_eq!((st.structural_relative_degree, st.relative_degree), (2, 2));
    assert!(st.generic_input_gain > 0.0);
    check(&Case {
        sys: Singular,
        x0: &[0.4, -0.3],
        u: &[0.5],
        waves: &[],
        expected: &[Expected {
            name: "wall",
            relative_degree: 2,
            disturbance_relative_degree: None,
            disturbance_orders: &[],
            inputs: &[0],
            beta_degrees: &[0, 0],
        }],
    });
    let est = Estimates::new(0, 2);
    // At x1 = 0 no input acts on the barrier: the indicator is exactly 0.
    let split = d.evaluate(&Singular, 0, &[0.0, 0.3], &est).unwrap();
    assert_eq!(split.beta_u[0], 0.0);
    assert_eq!(split.input_authority, 0.0);
    assert!(!split.has_input_authority());
    // Away from it, |beta_u| = |x1| relative to the gain at the generic points.
    for x1 in [0.5, 1e-3, -1e-6] {
        let split = d.evaluate(&Singular, 0, &[x1, 0.3], &est).unwrap();
        let want = x1.abs() / x1.abs().max(st.generic_input_gain);
        assert!(
            (split.input_authority - want).abs() <= 1e-15 * want,
            "x1 = {x1}: {} vs {want}",
            split.input_authority
        );
        assert_eq!(split.has_input_authority(), want > AUTHORITY_THRESHOLD);
    }
}

#[test]
fn an_input_that_never_appears_is_refused() {
    let err = Derivation::new(&Conserved).unwrap_err();
    assert!(err.at_construction());
    assert_eq!(
        err,
        DeriveError::Structure(StructureError::InputCancels {
            barrier: "level",
            structural: 1,
            max: MAX_ORDER,
        })
    );
    assert_eq!(
        err.to_string(),
        format!(
            "barrier `level`: the input terms cancel identically at every order from 1 to the \
             supported maximum {MAX_ORDER}; no input acts on the barrier"
        )
    );
}

drcbf::system! {
    /// Defined only for x1 < 0, where no generic point lies: b = ln(-x1),
    /// b' = x2 / x1, b'' = u / x1 - x2^2 / x1^2.
    pub struct NegativeDomain {
        states { x1, x2 }
        inputs { u }
        dynamics {
            dot(x1) = x2;
            dot(x2) = u;
        }
        barriers { room = (-x1).ln(); }
    }
}

#[test]
fn without_a_generic_point_in_the_domain_the_structural_order_stands() {
    let mut d = Derivation::new(&NegativeDomain).unwrap();
    let st = d.structure(0).clone();
    assert_eq!((st.structural_relative_degree, st.relative_degree), (2, 2));
    assert_eq!(st.beta_degrees, vec![None, None]);
    assert_eq!(st.generic_input_gain, 0.0);
    let (x1, x2) = (-0.5, 0.25);
    let split = d
        .evaluate(&NegativeDomain, 0, &[x1, x2], &Estimates::new(0, 2))
        .unwrap();
    assert!((split.beta_u[0] - 1.0 / x1).abs() < 1e-15);
    assert!((split.alpha[2] + x2 * x2 / (x1 * x1)).abs() < 1e-15);
    // The reference scale is the row of b'' alone: |1/x1| is its largest coefficient.
    assert_eq!(split.input_authority, 1.0);
}
