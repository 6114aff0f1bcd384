//! # The UAV states and QPs for the side-by-side with other CBF tools (`bench/peers/`)
//!
//! ```text
//! cargo run --release -p drcbf-lab --example peer_states -- --out FILE [--trajectory 3500] [--uniform 4000] [--passes 5] [--seed 7]
//! ```
//!
//! writes `FILE` (JSON) with the states of the comparison and, for each, the QP (21) of
//! the `baseline` controller of [`drcbf_lab::robots::uav`] (four box barriers of relative
//! degree 2 with the cascade `k_0 = 16`, `k_1 = 8`, the path-following CLF, no
//! disturbance information) and drcbf's solution, and prints drcbf's own step times.
//!
//! The states: `--trajectory` samples evenly spaced along the closed-loop `baseline`
//! run (36 s at `T = h = 2 ms`), then `--uniform` states drawn uniformly (a seeded
//! SplitMix64) from `|p_x| <= 225`, `|p_y| <= 38`, `psi` in `[-pi, pi)`, and `theta`,
//! `theta'` in the ranges the trajectory visits; a drawn state whose baseline QP has no
//! solution (a box row that no `u_psi` can satisfy) is drawn again, and the count of such
//! draws is written.
//!
//! Per state the file holds `x`, the barrier rows `phi_0, phi_1` (closed form, checked
//! against the controller's derived rows), the CLF row (`gain`, `bound`: what the
//! controller computes; the peers take it as given), the QP in the form
//! `min 1/2 z^T H z + c^T z  s.t.  A z <= b` with `z = (u_psi, u_theta, delta)`, and
//! drcbf's `z`.
//!
//! Timed here, each call below in passes of its own (as each peer is timed in a loop of its
//! own): a warm-up pass, then `--passes` passes over all states in state order (so the
//! dense back-end's warm start carries over from the previous state, as in a control
//! loop), every call on its own with [`Instant`]:
//!
//! - `drcbf baseline step`: [`Controller::step`] of the baseline controller: the
//!   derivative split of the four barriers, the cascade rows, the CLF row, the dense QP
//!   solve with its KKT check, and the step report;
//! - `drcbf DRCBF step`: the same for the `drcbf` controller (observer source: the
//!   estimation stage, the Gamma bounds, the ISS CLF row);
//! - `drcbf rows + dense QP`: what the peers time: the four barrier rows assembled in
//!   closed form from `x`, the given CLF row copied in, and the dense back-end's solve
//!   (warm-started); `drcbf rows + Clarabel QP` the same with Clarabel.
//!
//! Medians and 90th percentiles over all timed calls are printed and written to the file.

use std::time::Instant;

use clap::Parser;
use drcbf::decide::controller::Controller;
use drcbf::decide::qp::clarabel::ClarabelQp;
use drcbf::decide::qp::dense::DenseQp;
use drcbf::decide::qp::{QpData, QpSettings, QpSolver};
use drcbf_lab::robots::uav::{Parameters, Run, Timing, Uav, controller, simulate_run};
use serde_json::json;

/// Command line.
#[derive(Parser, Debug)]
struct Args {
    /// Output file (JSON).
    #[arg(long)]
    out: std::path::PathBuf,
    /// States along the closed-loop baseline trajectory.
    #[arg(long, default_value_t = 3500)]
    trajectory: usize,
    /// Uniformly drawn states.
    #[arg(long, default_value_t = 4000)]
    uniform: usize,
    /// Timing passes over all states.
    #[arg(long, default_value_t = 5)]
    passes: usize,
    /// Seed of the uniform draw.
    #[arg(long, default_value_t = 7)]
    seed: u64,
}

/// SplitMix64 ([`drcbf_lab::verify::rng::splitmix64`]): a small seeded generator, so the
/// draw is the same on every machine.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        drcbf_lab::verify::rng::splitmix64(&mut self.0)
    }

    /// Uniform in `[lo, hi)`.
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let unit = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * unit
    }
}

/// The four box rows `phi_0 + phi_1 u >= 0` of the baseline (no disturbance), in
/// declaration order `x_low, x_high, y_low, y_high`: `b'' + k_1 b' + k_0 b >= 0` with
/// `b'' = phi_1 u` (the drift part of `b''` is zero).
fn box_rows(uav: &Uav, k: [f64; 2], x: &[f64]) -> [(f64, [f64; 2]); 4] {
    let (k0, k1) = (k[0], k[1]);
    let (s, c) = x[2].sin_cos();
    let (vx, vy) = (uav.va * c, uav.va * s);
    let (gx, gy) = (-uav.va * s, uav.va * c);
    [
        (k0 * (uav.xb + x[0]) + k1 * vx, [gx, 0.0]),
        (k0 * (uav.xb - x[0]) - k1 * vx, [-gx, 0.0]),
        (k0 * (uav.yb + x[1]) + k1 * vy, [gy, 0.0]),
        (k0 * (uav.yb - x[1]) - k1 * vy, [-gy, 0.0]),
    ]
}

/// Loads the QP `A z <= b` of `rows` and the CLF row into `data`.
fn load(data: &mut QpData, rows: &[(f64, [f64; 2]); 4], gain: [f64; 2], bound: f64) {
    for (k, (phi0, phi1)) in rows.iter().enumerate() {
        let _ = data.set_row(k, &[-phi1[0], -phi1[1], 0.0], *phi0);
    }
    let _ = data.set_row(4, &[gain[0], gain[1], -1.0], bound);
}

/// Median and 90th percentile (microseconds) of `times` (seconds).
fn quantiles(times: &mut [f64]) -> (f64, f64) {
    times.sort_by(f64::total_cmp);
    let at = |q: f64| times[((times.len() - 1) as f64 * q).round() as usize] * 1e6;
    (at(0.5), at(0.9))
}

/// Times `call` on every case, each call on its own with [`Instant`]: a warm-up pass,
/// then `passes` timed passes in state order (seconds per call). `call` is told whether
/// its pass is timed.
fn timed(
    cases: &[Case],
    passes: usize,
    mut call: impl FnMut(&Case, bool) -> Result<(), Box<dyn std::error::Error>>,
) -> Result<Vec<f64>, Box<dyn std::error::Error>> {
    let mut times = Vec::with_capacity(passes * cases.len());
    for pass in 0..=passes {
        for case in cases {
            let clock = Instant::now();
            call(case, pass > 0)?;
            let elapsed = clock.elapsed().as_secs_f64();
            if pass > 0 {
                times.push(elapsed);
            }
        }
    }
    Ok(times)
}

/// One state of the comparison.
struct Case {
    x: [f64; 5],
    origin: &'static str,
    rows: [(f64, [f64; 2]); 4],
    gain: [f64; 2],
    bound: f64,
    z: [f64; 3],
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let params = Parameters::default();
    let timing = Timing::fast();
    let uav = params.uav;
    let k = [
        params.cascade_poles[0] * params.cascade_poles[1],
        params.cascade_poles[0] + params.cascade_poles[1],
    ];

    // The states: along the closed loop, then uniform.
    let outcome = simulate_run(Run::Baseline, &params, &timing)?;
    let samples = &outcome.record.samples;
    let mut states: Vec<([f64; 5], &'static str)> = Vec::new();
    let step = (samples.len() / args.trajectory.max(1)).max(1);
    for s in samples.iter().step_by(step).take(args.trajectory) {
        let mut x = [0.0; 5];
        x.copy_from_slice(&s.x);
        states.push((x, "trajectory"));
    }
    let range = |i: usize| {
        samples
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
                (lo.min(s.x[i]), hi.max(s.x[i]))
            })
    };
    let (theta, theta_dot) = (range(3), range(4));

    let mut base = controller(Run::Baseline, &params, &timing)?;
    base.start(0.0, &params.x0)?;
    let mut rng = SplitMix64(args.seed);
    let mut redrawn = 0usize;
    let mut cases: Vec<Case> = Vec::new();
    let mut t = 0.0;
    let mut take = |x: [f64; 5], origin, base: &mut Controller<Uav>| -> Option<Case> {
        t += timing.sample_time;
        let step = base.step(t, &x).ok()?;
        if !step.status.is_solved() {
            return None;
        }
        let rows = box_rows(&uav, k, &x);
        for ((phi0, phi1), rep) in rows.iter().zip(&step.barriers) {
            let scale = phi0.abs().max(1.0);
            assert!(
                (phi0 - rep.row.phi0).abs() <= 1e-9 * scale
                    && (phi1[0] - rep.row.phi1[0]).abs() <= 1e-9 * scale
                    && rep.row.phi1[1].abs() <= 1e-12
                    && rep.row.mu == 0.0,
                "closed-form row differs from the derived one at {x:?}"
            );
        }
        let clf = step.clf.as_ref()?;
        Some(Case {
            x,
            origin,
            rows,
            gain: [clf.gain[0], clf.gain[1]],
            bound: clf.bound,
            z: [step.u[0], step.u[1], step.slack],
        })
    };
    for (x, origin) in states {
        if let Some(case) = take(x, origin, &mut base) {
            cases.push(case);
        }
    }
    let along = cases.len();
    while cases.len() < along + args.uniform {
        let x = [
            rng.uniform(-225.0, 225.0),
            rng.uniform(-38.0, 38.0),
            rng.uniform(-core::f64::consts::PI, core::f64::consts::PI),
            rng.uniform(theta.0, theta.1),
            rng.uniform(theta_dot.0, theta_dot.1),
        ];
        match take(x, "uniform", &mut base) {
            Some(case) => cases.push(case),
            None => redrawn += 1,
        }
    }

    // drcbf's step times on the same states.
    let mut drcbf = controller(Run::Drcbf, &params, &timing)?;
    drcbf.start(0.0, &params.x0)?;
    let settings = QpSettings::default();
    let mut dense = DenseQp::new(3, 5, settings)?;
    let mut clarabel = ClarabelQp::new(3, 5, settings)?;
    let mut data = QpData::new(3, 5)?;
    data.set_hessian_diagonal(&[1.0, 1.0, params.slack_weight])?;
    let mut z = [0.0; 3];
    // Each call in passes of its own over all states, as each peer is timed in a loop of
    // its own (interleaved, every step would follow a Clarabel solve and find the caches
    // and branch predictors filled by it).
    let (mut fallbacks, mut max_dev) = (0usize, 0.0_f64);
    let baseline = timed(&cases, args.passes, |case, _| {
        t += timing.sample_time;
        let u0 = base.step(t, &case.x)?.u[0];
        max_dev = max_dev.max((u0 - case.z[0]).abs());
        Ok(())
    })?;
    let drcbf_step = timed(&cases, args.passes, |case, counted| {
        t += timing.sample_time;
        let solved = drcbf.step(t, &case.x)?.status.is_solved();
        fallbacks += usize::from(counted && !solved);
        Ok(())
    })?;
    let mut times = vec![baseline, drcbf_step];
    for solver in [&mut dense as &mut dyn QpSolver, &mut clarabel] {
        times.push(timed(&cases, args.passes, |case, _| {
            load(
                &mut data,
                &box_rows(&uav, k, &case.x),
                case.gain,
                case.bound,
            );
            solver.solve(&data, &mut z)?;
            max_dev = max_dev.max((z[0] - case.z[0]).abs());
            Ok(())
        })?);
    }
    let names = [
        "drcbf baseline step",
        "drcbf DRCBF step",
        "drcbf rows + dense QP",
        "drcbf rows + Clarabel QP",
    ];
    let mut timing_json = serde_json::Map::new();
    println!(
        "{} states ({along} along the trajectory, {} uniform; {redrawn} uniform draws redrawn), {} passes",
        cases.len(),
        cases.len() - along,
        args.passes
    );
    println!("largest |u_psi| difference between drcbf's own solves: {max_dev:.2e}");
    if fallbacks > 0 {
        println!(
            "DRCBF steps with a fallback input: {fallbacks} of {}",
            times[1].len()
        );
    }
    for (name, v) in names.iter().zip(times.iter_mut()) {
        let (median, p90) = quantiles(v);
        println!("{name:>26}: median {median:8.3} us, p90 {p90:8.3} us");
        timing_json.insert(
            (*name).to_string(),
            json!({ "median_us": median, "p90_us": p90, "calls": v.len() }),
        );
    }

    let out: Vec<_> = cases
        .iter()
        .map(|c| {
            let mut a: Vec<[f64; 3]> = c.rows.iter().map(|(_, p)| [-p[0], -p[1], 0.0]).collect();
            a.push([c.gain[0], c.gain[1], -1.0]);
            let mut b: Vec<f64> = c.rows.iter().map(|(p0, _)| *p0).collect();
            b.push(c.bound);
            json!({
                "origin": c.origin,
                "x": c.x,
                "phi0": c.rows.iter().map(|r| r.0).collect::<Vec<_>>(),
                "phi1": c.rows.iter().map(|r| r.1).collect::<Vec<_>>(),
                "clf_gain": c.gain,
                "clf_bound": c.bound,
                "A": a,
                "b": b,
                "z": c.z,
            })
        })
        .collect();
    let file = json!({
        "parameters": {
            "va": uav.va, "xb": uav.xb, "yb": uav.yb, "k0": k[0], "k1": k[1],
            "slack_weight": params.slack_weight,
        },
        "H": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, params.slack_weight]],
        "c": [0.0, 0.0, 0.0],
        "redrawn": redrawn,
        "passes": args.passes,
        "timing": timing_json,
        "states": out,
    });
    std::fs::write(&args.out, serde_json::to_string(&file)?)?;
    println!("wrote {}", args.out.display());
    Ok(())
}
