//! Errors of the derivative split on declared systems: each names the barrier, the order
//! and the term (or the state, the input, the channel) at fault, construction-time errors
//! are told from evaluation-time ones, and nothing panics.

use drcbf::derive::{Derivation, DeriveError, EvaluationError};
use drcbf::estimate::Estimates;

drcbf::system! {
    /// The input rotates (x1, x2); the level x3 integrates their squared radius. The input
    /// cancels at the structural order 2 and reappears at order 3 multiplied by d.
    pub struct Rotor {
        states { x1, x2, x3 }
        inputs { u }
        disturbances { d1 -> x1, d2 -> x2 }
        dynamics {
            dot(x1) = -x2 * u + d1;
            dot(x2) = x1 * u + d2;
            dot(x3) = x1 * x1 + x2 * x2;
        }
        barriers { level = 4.0 - x3; }
    }
}

drcbf::system! {
    /// A barrier whose second derivative needs sqrt of a state and ln of another.
    pub struct Domain {
        states { p, v }
        inputs { u }
        disturbances { w -> p }
        dynamics {
            dot(p) = v.sqrt() + w;
            dot(v) = u;
        }
        barriers { room = (2.0 - p).ln(); }
    }
}

fn estimates(channels: usize, orders: usize) -> Estimates {
    let mut est = Estimates::new(channels, orders);
    for c in 0..channels {
        est.set(c, 0, 0.3 - 0.1 * c as f64, 0.05).unwrap();
    }
    est
}

#[test]
fn a_disturbance_that_changes_the_relative_degree_is_refused() {
    let err = Derivation::new(&Rotor).unwrap_err();
    assert!(err.at_construction());
    assert_eq!(
        err.to_string(),
        "barrier `level`: input `u` first appears at order 3 (structural relative degree 2) \
         multiplied by derivative 0 of disturbance `d1`; the split (7) needs a \
         disturbance-free beta_u"
    );
}

#[test]
fn terms_outside_the_domain_name_barrier_and_order() {
    let sys = Domain;
    let mut d = Derivation::new(&sys).unwrap();
    let est = estimates(1, 2);
    // v < 0: sqrt(v) is NaN in b' already.
    let err = d.evaluate(&sys, 0, &[0.5, -1.0], &est).unwrap_err();
    assert!(
        matches!(
            err,
            DeriveError::Evaluation(EvaluationError::NonFiniteTerm {
                barrier: "room",
                ..
            })
        ),
        "{err}"
    );
    assert!(!err.at_construction());
    // p > 2: ln of a negative number, b itself.
    let err = d.evaluate(&sys, 0, &[3.0, 1.0], &est).unwrap_err();
    assert!(
        matches!(
            err,
            DeriveError::Evaluation(EvaluationError::NonFiniteTerm {
                barrier: "room",
                order: 0,
                ..
            })
        ),
        "{err}"
    );
    // Inside the domain everything is finite; beta_u = -(1/(2 - p)) / (2 sqrt v).
    let split = d.evaluate(&sys, 0, &[0.5, 1.0], &est).unwrap();
    assert!((split.beta_u[0] + 1.0 / 1.5 / 2.0).abs() < 1e-12);
    // Non-finite states and estimates name the state or the channel.
    let err = d
        .evaluate(&sys, 0, &[0.5, f64::INFINITY], &est)
        .unwrap_err();
    assert_eq!(err.to_string(), "state `v` is not finite (inf)");
    let mut bad = estimates(1, 2);
    bad.set(0, 1, f64::NAN, 0.1).unwrap();
    let err = d.evaluate(&sys, 0, &[0.5, 1.0], &bad).unwrap_err();
    assert_eq!(
        err.to_string(),
        "disturbance `w`, derivative order 1: estimate is NaN"
    );
}
