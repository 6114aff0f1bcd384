//! How the control step grows: with the relative degree r, the number of disturbed
//! channels, and the number of barriers (and so of QP rows).
//!
//! ```text
//! cargo run --release --example step_growth                      # the whole table (wall clock)
//! cargo run --release --example step_growth -- FAMILY SIZE STEPS # one case, STEPS steps
//! ```
//!
//! Every system is declared at run time from generated text (`DynamicSystem`), so one
//! program covers every size:
//! - `order r` (r = 1..=6): the chain `x_1' = x_2 + 0.1 sin x_1 + w`, `x_i' = x_(i+1)`,
//!   `x_r' = u`, the barrier `1 - x_1^2` of relative degree r, one observer of order r on
//!   `w`, `|u| <= 50`;
//! - `channels c` (c = 1..=4): c double integrators `p_i' = v_i + w_i`, `v_i' = a_i`, a
//!   disturbance on every position, the ball `9 - sum p_i^2` (relative degree 2), `|a_i|
//!   <= 8` (2c + 1 rows);
//! - `barriers N` (N = 1, 4, 16, 64, 256): the planar double integrator among N circular
//!   obstacles of `tests/obstacles` (N + 4 rows).
//!
//! Each case is a safety filter with observers (continuous update), the default dense
//! back-end, stepped at a fixed state where some row is active. The table gives the
//! median of 15 batches of the wall-clock time per step; for instruction counts run one
//! case under `valgrind --tool=callgrind` with two step counts and take the difference.

use std::hint::black_box;
use std::time::Instant;

use drcbf::decide::controller::Controller;
use drcbf::estimate::{ChannelSpec, ObserverUpdate};
use drcbf::model::{Barrier, Channel, DynamicSystem, Input};

#[path = "../tests/obstacles/mod.rs"]
mod obstacles;

/// One case: a started controller, its state and reference, and what it is.
struct Case {
    ctl: Controller<DynamicSystem>,
    x: Vec<f64>,
    u_ref: Vec<f64>,
    rows: usize,
    t: f64,
}

fn build(
    text: &str,
    poles: &[f64],
    delta: &[f64],
    observer: &[f64],
    bound: f64,
    x: Vec<f64>,
    u_ref: Vec<f64>,
) -> Case {
    let sys = DynamicSystem::parse(text).expect("generated declarations are valid");
    let barriers: Vec<_> = Barrier::all_of(&sys).collect();
    let channels: Vec<_> = Channel::all_of(&sys).collect();
    let inputs: Vec<_> = Input::all_of(&sys).collect();
    let rows = barriers.len() + 2 * inputs.len();
    let mut builder = Controller::builder(sys)
        .safety_filter()
        .observers(ObserverUpdate::Continuous)
        .sample_time(1e-3);
    for b in barriers {
        builder = builder.barrier(b, poles);
    }
    for c in channels {
        builder = builder.disturbance(c, ChannelSpec::bounds(delta).poles(observer));
    }
    for u in inputs {
        builder = builder.input_bounds(u, -bound, bound);
    }
    let mut ctl = builder.build().expect("builds");
    ctl.start(0.0, &x).expect("starts");
    Case {
        ctl,
        x,
        u_ref,
        rows,
        t: 0.0,
    }
}

fn order(r: usize) -> Case {
    let states: Vec<String> = (1..=r).map(|i| format!("x{i}")).collect();
    let mut dynamics = String::new();
    for i in 1..=r {
        let rhs = match (i, i == r) {
            (1, true) => "0.1 * x1.sin() + u + w".to_string(),
            (1, false) => "x2 + 0.1 * x1.sin() + w".to_string(),
            (_, true) => "u".to_string(),
            (_, false) => format!("x{}", i + 1),
        };
        dynamics += &format!("dot(x{i}) = {rhs}; ");
    }
    let text = format!(
        "struct Chain{r} {{ states {{ {} }} inputs {{ u }} disturbances {{ w -> x1 }}
         dynamics {{ {dynamics} }} barriers {{ cap = 1.0 - x1 * x1; }} }}",
        states.join(", ")
    );
    let mut x = vec![0.0; r];
    x[0] = 0.5;
    let observer: Vec<f64> = (0..r.max(1)).map(|k| -10.0 - 5.0 * k as f64).collect();
    build(
        &text,
        &vec![2.0; r],
        &vec![0.05; r + 1],
        &observer,
        50.0,
        x,
        vec![40.0],
    )
}

fn channels(c: usize) -> Case {
    let mut states = Vec::new();
    let mut inputs = Vec::new();
    let mut dist = Vec::new();
    let mut dynamics = String::new();
    let mut ball = String::from("9.0");
    for i in 0..c {
        states.push(format!("p{i}, v{i}"));
        inputs.push(format!("a{i}"));
        dist.push(format!("w{i} -> p{i}"));
        dynamics += &format!("dot(p{i}) = v{i} + w{i}; dot(v{i}) = a{i}; ");
        ball += &format!(" - p{i} * p{i}");
    }
    let text = format!(
        "struct Ball{c} {{ states {{ {} }} inputs {{ {} }} disturbances {{ {} }}
         dynamics {{ {dynamics} }} barriers {{ ball = {ball}; }} }}",
        states.join(", "),
        inputs.join(", "),
        dist.join(", ")
    );
    let mut x = vec![0.0; 2 * c];
    x[0] = 2.0;
    x[1] = 0.5;
    build(
        &text,
        &[2.0, 2.0],
        &[0.2, 0.2, 0.2],
        &[-20.0, -30.0],
        8.0,
        x,
        vec![4.0; c],
    )
}

fn barriers(n: usize) -> Case {
    let text = obstacles::declaration(n);
    build(
        &text,
        &[2.0, 2.0],
        &[0.2, 0.2, 0.2],
        &[-20.0, -30.0],
        obstacles::A_MAX,
        obstacles::NEAR.to_vec(),
        obstacles::REFERENCE.to_vec(),
    )
}

fn case(family: &str, size: usize) -> Option<Case> {
    match family {
        "order" if (1..=6).contains(&size) => Some(order(size)),
        "channels" if (1..=4).contains(&size) => Some(channels(size)),
        "barriers" if (1..=256).contains(&size) => Some(barriers(size)),
        _ => None,
    }
}

/// Runs `steps` steps; returns the active rows of the last.
fn run(case: &mut Case, steps: usize) -> usize {
    let mut active = 0;
    for _ in 0..steps {
        case.t += 1e-3;
        let step = case
            .ctl
            .step_with_reference(case.t, black_box(&case.x), &case.u_ref)
            .expect("steps");
        active = step.active.len();
        black_box(step.u[0]);
    }
    active
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let [family, size, steps] = args.as_slice() {
        let (size, steps) = match (size.parse(), steps.parse()) {
            (Ok(size), Ok(steps)) => (size, steps),
            _ => return eprintln!("usage: step_growth [FAMILY SIZE STEPS]"),
        };
        let Some(mut c) = case(family, size) else {
            return eprintln!(
                "unknown case {family} {size} (order 1..=6, channels 1..=4, barriers 1..=256)"
            );
        };
        let active = run(&mut c, steps);
        println!(
            "{family} {size}: {steps} steps, {} rows, {active} active",
            c.rows
        );
        return;
    }
    println!("| family | size | QP rows | active | step (us, median of 15 batches) |");
    println!("|---|---|---|---|---|");
    let families: [(&str, &[usize]); 3] = [
        ("order", &[1, 2, 3, 4, 5, 6]),
        ("channels", &[1, 2, 3, 4]),
        ("barriers", &obstacles::SIZES),
    ];
    for (family, sizes) in families {
        for &size in sizes {
            let mut c = case(family, size).expect("listed case");
            let active = run(&mut c, 500);
            let batch = (20_000 / (size * size).max(1)).clamp(200, 5_000);
            let mut times: Vec<f64> = (0..15)
                .map(|_| {
                    let clock = Instant::now();
                    run(&mut c, batch);
                    clock.elapsed().as_secs_f64() * 1e6 / batch as f64
                })
                .collect();
            times.sort_by(f64::total_cmp);
            println!(
                "| {family} | {size} | {} | {active} | {:.3} |",
                c.rows, times[7]
            );
        }
    }
}
