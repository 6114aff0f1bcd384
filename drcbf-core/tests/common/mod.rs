//! A small unmatched-disturbance system shared by the controller tests.
#![allow(dead_code)]

use drcbf_core::decide::clf::IssClf;
use drcbf_core::decide::controller::{
    Controller, ControllerSettings, ObserverChannel, ObserverUpdate, Source,
};
use drcbf_core::estimate::bound::BoundMethod;
use drcbf_core::estimate::observer::ObserverGains;
use drcbf_core::simulate::DisturbanceSignal;
use drcbf_core::{BarrierDecl, Disturbance, InputEntry, Model, Scalar, System};

/// `p' = v + w` (unmatched), `v' = u`; wall `b = 1 - p` (r = 2, r_D = 1);
/// `V = (p - 2)^2 + (v + p - 2)^2` pulls the cart through the wall.
#[derive(Clone, Debug, Default)]
pub struct Cart;

impl System for Cart {
    const MODEL: Model = Model {
        name: "Cart",
        states: &["p", "v"],
        inputs: &["u"],
        parameters: &[],
        disturbances: &[Disturbance {
            name: "w",
            state: 0,
        }],
        drift_reads: &[&[1], &[]],
        input_entries: &[InputEntry {
            state: 1,
            input: 0,
            reads: &[],
        }],
        barriers: &[BarrierDecl {
            name: "wall",
            reads: &[0],
        }],
        lyapunov_reads: Some(&[0, 1]),
    };
    fn drift<S: Scalar>(&self, x: &[S], f: &mut [S]) {
        f[0] = x[1];
        f[1] = x[0].constant(0.0);
    }
    fn input_gain<S: Scalar>(&self, x: &[S], g: &mut [S]) {
        g[0] = x[0].constant(1.0);
    }
    fn barrier<S: Scalar>(&self, _: usize, x: &[S]) -> S {
        x[0].constant(1.0) - x[0]
    }
    fn lyapunov<S: Scalar>(&self, x: &[S]) -> Option<S> {
        let e = x[0] - x[0].constant(2.0);
        let s = x[1] + e;
        Some(e * e + s * s)
    }
}

/// `w(t) = 0.3 + 0.2 sin(1.5 t)`: bounds (0.5, 0.3, 0.45).
pub struct Push;

impl DisturbanceSignal for Push {
    fn orders(&self) -> usize {
        3
    }
    fn evaluate(&self, t: f64, out: &mut [f64]) {
        let (s, c) = (1.5 * t).sin_cos();
        out[0] = 0.3 + 0.2 * s;
        out[1] = 0.3 * c;
        out[2] = -0.45 * s;
    }
}

pub const DELTA: [f64; 3] = [0.5, 0.3, 0.45];

pub fn source(kind: &str) -> Source {
    match kind {
        "nominal" => Source::Nominal,
        "worst" => Source::WorstCase {
            delta: vec![DELTA.to_vec()],
        },
        _ => Source::Observer {
            channels: vec![ObserverChannel {
                gains: ObserverGains::from_real_poles(&[-20.0, -30.0]).unwrap(),
                delta: DELTA.to_vec(),
                method: BoundMethod::WorstCase,
            }],
            update: match kind {
                "zoh" => ObserverUpdate::ZeroOrderHold,
                "foh" => ObserverUpdate::FirstOrderHold,
                _ => ObserverUpdate::Continuous,
            },
        },
    }
}

pub fn controller(kind: &str) -> Controller<Cart> {
    let clf = IssClf::new(&Cart, 1.0, 1.0).unwrap();
    let settings = ControllerSettings::uniform(2.0, &[2], 0.1, 0.01);
    Controller::new(Cart, source(kind), Some(Box::new(clf)), settings).unwrap()
}
