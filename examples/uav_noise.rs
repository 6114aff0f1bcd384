//! Measurement noise on the UAV of the reference scenario ([`drcbf::robots::uav`]): the
//! DRCBF run with uniform noise of amplitude `nu` on the measured `p_x`, `p_y` (plant
//! unaffected), without and with the noise term of [`drcbf::estimate::noise`] in the
//! observers' bounds. Prints min barrier (true state), violation, Theorem-1 margin (the
//! estimates against the true wind, before the switch-off) and QP failures.
//!
//! `cargo run --release --example uav_noise -- [sample_time]` (default 2e-3).

use drcbf::robots::uav::{Parameters, Run, Timing, Wind, controller_with_noise_bound, summarize};
use drcbf::simulate::{SimSettings, UniformNoise, simulate_measured};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sample_time: f64 = match std::env::args().nth(1) {
        Some(s) => s.parse()?,
        None => 2e-3,
    };
    let timing = Timing {
        sample_time,
        integrator_step: sample_time,
        ..Timing::fast()
    };
    let params = Parameters::default();
    println!("T = {sample_time}");
    println!(
        "| nu (m) | noise term | min b | violated | Theorem-1 margin | QP failures | alarm samples |"
    );
    println!("|---|---|---|---|---|---|---|");
    for nu in [0.0, 0.01, 0.03, 0.1, 0.3, 1.0] {
        for bounded in [false, true] {
            if nu == 0.0 && bounded {
                continue;
            }
            let mut ctl =
                controller_with_noise_bound(Run::Drcbf, &params, &timing, bounded.then_some(nu))?;
            let mut wind = Wind::new(&params, true);
            let mut noise = UniformNoise::new(&[0, 1], nu, 7);
            let record = simulate_measured(
                &mut ctl,
                None,
                &mut noise,
                &params.x0,
                &mut wind,
                SimSettings::new(timing.horizon).integrator_step(timing.integrator_step),
            );
            match record {
                Ok(record) => {
                    let s = summarize(Run::Drcbf, &record, &params.path, wind.switched_off());
                    println!(
                        "| {nu} | {} | {:.3} | {} | {:.3} | {} | {} |",
                        if bounded { "yes" } else { "no" },
                        s.min_barrier,
                        s.violated,
                        s.theorem1_margin.unwrap_or(f64::NAN),
                        s.qp_failures,
                        s.alarm_samples,
                    );
                }
                Err(e) => println!("| {nu} | {bounded} | run failed: {e} |||||"),
            }
        }
    }
    Ok(())
}
