//! The unicycle with speed and turn-rate inputs passing the round obstacle in wind
//! ([`drcbf_lab::robots::rover`]): the three controllers in calm air and in the wind
//! that pushes it onto the line through the obstacle, and the campaign over wind phases.
//!
//! ```text
//! cargo run --release -p drcbf-lab --example rover -- [--phases N]   (default 16)
//! ```
//!
//! and draws the paths of the plain and the extended DRCBF into `target/rover/paths.svg`
//! and `.png`.

use std::path::Path;

use drcbf_lab::robots::rover::Parameters;
use drcbf_lab::robots::steering::{VARIANTS, Variant};
use plotters::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let phases = args
        .iter()
        .position(|a| a == "--phases")
        .and_then(|i| args.get(i + 1))
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(16);
    let p = Parameters::default();
    let mut figure = Vec::new();
    for (title, scenario) in [("calm air", p.calm()), ("pushing wind", p.clone())] {
        println!("{title}:");
        for (variant, run) in VARIANTS.iter().zip(scenario.compare()?) {
            let mut times: Vec<f64> = run.record.samples.iter().map(|s| s.step_time).collect();
            times.sort_by(f64::total_cmp);
            let median = times.get(times.len() / 2).copied().unwrap_or(f64::NAN);
            println!("  {}  step median {:.2} us", run.summary, median * 1e6);
            if *variant != Variant::Baseline {
                let (px, py) = (run.record.state("px"), run.record.state("py"));
                let path: Vec<(f64, f64)> = px
                    .unwrap_or_default()
                    .into_iter()
                    .zip(py.unwrap_or_default())
                    .collect();
                figure.push((format!("{variant}, {title}"), path));
            }
        }
    }
    let named: Vec<(&str, Vec<(f64, f64)>)> = figure
        .iter()
        .map(|(n, p)| (n.as_str(), p.clone()))
        .collect();
    paths(Path::new("target/rover"), &named)?;
    let start = std::time::Instant::now();
    let campaign = p.campaign(phases)?;
    let secs = start.elapsed().as_secs_f64();
    println!("campaign over {phases} wind phases ({secs:.2} s):");
    for (k, v) in VARIANTS.iter().enumerate() {
        let runs: Vec<_> = campaign.iter().map(|row| &row[k]).collect();
        let violations = runs.iter().filter(|s| s.min_barrier < 0.0).count();
        let reached = runs.iter().filter(|s| s.reached_goal).count();
        let infeasible: usize = runs.iter().map(|s| s.qp_failures).sum();
        let worst = runs
            .iter()
            .map(|s| s.min_barrier)
            .fold(f64::INFINITY, f64::min);
        println!(
            "  {v:<9} violations {violations:>3}/{phases}  goal reached {reached:>3}  infeasible samples {infeasible:>6}  worst min b {worst:.3e}"
        );
    }
    Ok(())
}

/// The paths of the plain and the extended DRCBF in calm air and in the pushing wind,
/// with the obstacle, into `dir/paths.svg` and `dir/paths.png`.
fn paths(dir: &Path, runs: &[(&str, Vec<(f64, f64)>)]) -> Result<(), Box<dyn std::error::Error>> {
    drcbf_lab::figures::find_font()?;
    std::fs::create_dir_all(dir)?;
    let svg = dir.join("paths.svg");
    let png = dir.join("paths.png");
    draw(&SVGBackend::new(&svg, (900, 420)).into_drawing_area(), runs)?;
    draw(
        &BitMapBackend::new(&png, (900, 420)).into_drawing_area(),
        runs,
    )?;
    println!("wrote {} and {}", svg.display(), png.display());
    Ok(())
}

fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    runs: &[(&str, Vec<(f64, f64)>)],
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    area.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(area)
        .caption(
            "rover: plain DRCBF (only brakes) and extended DRCBF (steers)",
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(-4.5..5.5, -2.5..2.0)?;
    chart
        .configure_mesh()
        .x_desc("px (m)")
        .y_desc("py (m)")
        .draw()?;
    let circle: Vec<(f64, f64)> = (0..=100)
        .map(|k| {
            let a = core::f64::consts::TAU * k as f64 / 100.0;
            (a.cos(), a.sin())
        })
        .collect();
    chart
        .draw_series(LineSeries::new(circle, BLACK.stroke_width(2)))?
        .label("obstacle (b = 0)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
    let colours = [RED, BLUE, MAGENTA, CYAN];
    for ((name, path), colour) in runs.iter().zip(colours) {
        chart
            .draw_series(LineSeries::new(
                path.iter().copied(),
                colour.stroke_width(2),
            ))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    area.present()?;
    Ok(())
}
