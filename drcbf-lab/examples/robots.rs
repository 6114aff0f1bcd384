//! # Other robots, declared with `system!` and run through the same library
//!
//! ```text
//! cargo run --release -p drcbf-lab --example robots -- --robot NAME|all [--out DIR]   (default target/robots)
//! ```
//!
//! runs the `baseline` (the disturbance ignored) and `drcbf` (observer source) runs of a robot
//! scenario of [`drcbf_lab::robots`] on the same disturbance and writes, into `DIR/NAME/`,
//!
//! - `<run>.csv`: every sample ([`drcbf::simulate::Record::write_csv`]);
//! - `<run>_barriers.svg`: the barrier values over time, with the safe-set boundary
//!   `b = 0`;
//! - `summary.json`: the figures of both runs (minimum of every barrier, violation, QP
//!   failures and fallbacks, the Theorem-1 margin of the observer run, task figures);
//!
//! and prints a summary table. The figures are SVG drawn without font metrics: the tick
//! values are placed as SVG text at fixed anchors, so no font file is needed.
//!
//! Scenarios: `unicycle`, `moving_obstacle`, `acc`, `quadrotor`, `flexible_joint` (their
//! models, parameters and sources are in the module docs of [`drcbf_lab::robots`]).
//!
//! The robots of the dynamic extension, `rover`, `quad_wall` and `bicycle`
//! ([`drcbf_lab::robots::steering`]), run their three variants (`baseline`: extended, the
//! disturbance ignored; `plain`: the DRCBF without the extension; `extended`) and write
//! `DIR/NAME/<variant>.csv` and `summary.json` (min b, goal, infeasible samples,
//! fallbacks, Theorem-1 margin and the use of every input); their figures are in the
//! README and in the module docs of each robot.
//! Measured with the default settings (`min b`: smallest barrier value; margin: the
//! Theorem-1 margin of the observer run, `<= 0` when the bounds held; no run needed a
//! fallback or had a failed QP):
//!
//! | robot | baseline min b | drcbf min b | drcbf margin | task (baseline / drcbf) |
//! |---|---|---|---|---|
//! | unicycle | -4.67e-2 m^2 | 1.05e-2 m^2 | -3.0e-7 | final distance to goal 0.28 / 0.25 m |
//! | moving_obstacle | -6.73e-3 m^2 | 5.89e-3 m^2 | -7.5e-6 | final distance to goal 0.008 / 0.048 m |
//! | acc | -7.10 m | 3.96e-2 m | -1.0e-2 | min gap 12.5 / 19.0 m |
//! | quadrotor (floor, wall) | floor -0.141 m, wall -0.190 m | 1.72e-3 m | -5.3e-6 | closest approach to the wall `min (y_max - y)` -0.168 / 0.024 m |
//! | flexible_joint | -0.165 rad | 4.05e-2 rad | -2.1e-6 | final `|q1 - q_ref|` 1.17 / 0.002 rad |
//!
//! The whole set runs in about two seconds (`--release`). The figures are converged in
//! the steps: halving and quartering every scenario's sample time (RK4 at the same
//! step) changes no baseline minimum by more than 2.2 % and no DRCBF minimum by more
//! than 3 % (ACC 3.96e-2 / 4.04e-2 / 4.08e-2 m, moving obstacle 5.89e-3 / 5.79e-3 /
//! 5.74e-3 m^2, quadrotor floor 1.72e-3 / 1.71e-3 / 1.71e-3 m) except the quadrotor's
//! wall, 2.25e-3 / 1.89e-3 / 1.64e-3 m (the vehicle is held on the wall while its
//! attitude oscillates, see [`drcbf_lab::robots::quadrotor`], and the smallest value of that
//! motion moves by 0.6 mm with the sample time); every DRCBF run stays safe and none
//! needs a fallback.

use std::error::Error;
use std::fs::{self, File};
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use drcbf::simulate::Record;
use drcbf_lab::robots::steering::{SteeringSummary, VARIANTS};
use drcbf_lab::robots::{Outcome, RUNS, Robot, bicycle, quad_wall, rover};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde_json::{Value, json};

/// Command line.
#[derive(Parser, Debug)]
#[command(about = "Robot scenarios of drcbf: baseline against DRCBF")]
struct Args {
    /// A scenario name (unicycle, moving_obstacle, ..., rover, quad_wall, bicycle) or `all`.
    #[arg(long, default_value = "all")]
    robot: String,
    /// Output directory (one sub-directory per robot).
    #[arg(long, default_value = "target/robots")]
    out: PathBuf,
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The robots of the dynamic extension ([`drcbf_lab::robots::steering`]), by name: each
/// runs its three variants and gives their summaries and records.
const STEERED: [&str; 3] = ["rover", "quad_wall", "bicycle"];

fn steered(name: &str) -> Result<Vec<(SteeringSummary, Record)>, Box<dyn Error>> {
    Ok(match name {
        "rover" => rover::Parameters::default()
            .compare()?
            .into_iter()
            .map(|r| (r.summary, r.record))
            .collect(),
        "bicycle" => VARIANTS
            .iter()
            .map(|&v| {
                bicycle::Parameters::default()
                    .simulate(v)
                    .map(|o| (o.summary, o.record))
            })
            .collect::<Result<_, _>>()?,
        _ => VARIANTS
            .iter()
            .map(|&v| {
                quad_wall::Parameters::default()
                    .simulate(v)
                    .map(|o| (o.summary, o.record))
            })
            .collect::<Result<_, _>>()?,
    })
}

fn run(args: Args) -> Result<(), Box<dyn Error>> {
    let all = args.robot == "all";
    let robots: Vec<Robot> = if all {
        Robot::ALL.to_vec()
    } else if STEERED.contains(&args.robot.as_str()) {
        Vec::new()
    } else {
        vec![Robot::named(&args.robot)?]
    };
    println!(
        "{:<16} {:<9} {:>12} {:>9} {:>6} {:>9} {:>12}  tracking",
        "robot", "run", "min barrier", "violated", "QP f.", "fallback", "Thm-1 margin"
    );
    for robot in robots {
        let dir = args.out.join(robot.name());
        fs::create_dir_all(&dir)?;
        let mut outcomes = Vec::new();
        for run in RUNS {
            outcomes.push(robot.simulate(run)?);
        }
        for o in &outcomes {
            write_outcome(&dir, o)?;
            print_row(o);
        }
        let summary = json!({
            "robot": robot.name(),
            "runs": outcomes.iter().map(summary_json).collect::<Vec<_>>(),
        });
        let file = BufWriter::new(File::create(dir.join("summary.json"))?);
        serde_json::to_writer_pretty(file, &summary)?;
    }
    for name in STEERED {
        if !all && args.robot != name {
            continue;
        }
        println!("{name} (dynamic extension: baseline, plain, extended):");
        let dir = args.out.join(name);
        fs::create_dir_all(&dir)?;
        let mut summaries = Vec::new();
        for (summary, record) in steered(name)? {
            println!("  {summary}");
            let csv = BufWriter::new(File::create(dir.join(format!("{}.csv", summary.variant)))?);
            record.write_csv(csv)?;
            summaries.push(summary);
        }
        let file = BufWriter::new(File::create(dir.join("summary.json"))?);
        serde_json::to_writer_pretty(file, &json!({ "robot": name, "runs": summaries }))?;
    }
    println!("written to {}", args.out.display());
    Ok(())
}

fn print_row(o: &Outcome) {
    let s = &o.summary;
    let margin = s
        .theorem1_margin
        .map_or("-".to_string(), |m| format!("{m:.3e}"));
    let tracking: Vec<String> = s
        .tracking
        .iter()
        .map(|t| format!("{} = {:.4}", t.name, t.value))
        .collect();
    println!(
        "{:<16} {:<9} {:>12.4e} {:>9} {:>6} {:>9} {:>12}  {}",
        o.robot,
        o.run,
        s.min_barrier,
        s.violated,
        s.qp_failures,
        s.fallbacks,
        margin,
        tracking.join("; ")
    );
}

fn summary_json(o: &Outcome) -> Value {
    let s = &o.summary;
    json!({
        "run": o.run.name(),
        "min_barrier": s.min_barrier,
        "min_barrier_each": s.min_barrier_each.iter()
            .map(|m| json!({"barrier": m.name, "min": m.min}))
            .collect::<Vec<_>>(),
        "violated": s.violated,
        "qp_failures": s.qp_failures,
        "fallbacks": s.fallbacks,
        "theorem1_margin": s.theorem1_margin,
        "steps": s.steps,
        "tracking": s.tracking.iter()
            .map(|t| json!({"name": t.name, "value": t.value}))
            .collect::<Vec<_>>(),
    })
}

fn write_outcome(dir: &Path, o: &Outcome) -> Result<(), Box<dyn Error>> {
    let csv = BufWriter::new(File::create(dir.join(format!("{}.csv", o.run)))?);
    o.record.write_csv(csv)?;
    let title = format!("{}: {} run, barrier values", o.robot, o.run);
    barrier_figure(
        &dir.join(format!("{}_barriers.svg", o.run)),
        &o.record,
        &title,
    )
}

/// The barrier values of `record` over time, with the boundary `b = 0`, as SVG.
fn barrier_figure(path: &Path, record: &Record, title: &str) -> Result<(), Box<dyn Error>> {
    let (width, height) = (900u32, 500u32);
    let root = SVGBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let t_end = record.samples.last().map_or(1.0, |s| s.t).max(1e-9);
    let (mut lo, mut hi) = (0.0_f64, 0.0_f64);
    for s in &record.samples {
        for &b in &s.barriers {
            if b.is_finite() {
                lo = lo.min(b);
                hi = hi.max(b);
            }
        }
    }
    let pad = 0.05 * (hi - lo).max(1e-9);
    let (lo, hi) = (lo - pad, hi + pad);
    let (left, right, top, bottom) = (80i32, 20i32, 40i32, 50i32);
    let plot = root.margin(top, bottom, left, right);
    let mut chart = ChartBuilder::on(&plot).build_cartesian_2d(0.0..t_end, lo..hi)?;
    let grid = RGBColor(225, 225, 225);
    chart
        .configure_mesh()
        .x_labels(0)
        .y_labels(0)
        .light_line_style(grid)
        .bold_line_style(grid)
        .draw()?;
    chart.draw_series(LineSeries::new(
        vec![(0.0, 0.0), (t_end, 0.0)],
        BLACK.stroke_width(2),
    ))?;
    let palette = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(140, 86, 75),
    ];
    let text = |s: &str, x: i32, y: i32, h: HPos, v: VPos, color: &RGBColor| {
        let style = TextStyle::from(("sans-serif", 14).into_font())
            .color(color)
            .pos(Pos::new(h, v));
        root.draw(&Text::new(s.to_string(), (x, y), style))
    };
    for (k, name) in record.barriers.iter().enumerate() {
        let color = palette[k % palette.len()];
        let pts = record
            .samples
            .iter()
            .filter_map(|s| s.barriers.get(k).map(|&b| (s.t, b)));
        chart.draw_series(LineSeries::new(pts, color.stroke_width(2)))?;
        text(
            name,
            left + 10 + 140 * k as i32,
            top + 8,
            HPos::Left,
            VPos::Top,
            &color,
        )?;
    }
    // Tick values at fixed anchors (no font metrics needed).
    for i in 0..=5 {
        let f = f64::from(i) / 5.0;
        let (x, _) = chart.backend_coord(&(f * t_end, lo));
        text(
            &format!("{:.3}", f * t_end),
            x,
            height as i32 - bottom + 8,
            HPos::Center,
            VPos::Top,
            &BLACK,
        )?;
        let b = lo + f * (hi - lo);
        let (_, y) = chart.backend_coord(&(0.0, b));
        text(
            &format!("{b:.3}"),
            left - 6,
            y,
            HPos::Right,
            VPos::Center,
            &BLACK,
        )?;
    }
    let (_, y0) = chart.backend_coord(&(0.0, 0.0));
    text(
        "b = 0",
        width as i32 - right - 4,
        y0 - 4,
        HPos::Right,
        VPos::Bottom,
        &BLACK,
    )?;
    text(title, left, 12, HPos::Left, VPos::Top, &BLACK)?;
    text(
        "t (s)",
        width as i32 - right,
        height as i32 - 12,
        HPos::Right,
        VPos::Bottom,
        &BLACK,
    )?;
    root.present()?;
    Ok(())
}
