//! # The kinematic bicycle of the dynamic extension: three variants and a campaign
//!
//! ```text
//! cargo run --release -p drcbf-lab --example bicycle_campaign -- [--runs N] [--seed S] [--threads T]
//! ```
//!
//! runs `baseline`, `plain` and `extended` ([`drcbf_lab::robots::steering::Variant`]) once
//! on the scenario's drift and prints their summaries, then runs the campaign of
//! [`drcbf_lab::robots::bicycle::Parameters::campaign`] (default 1,000 random drifts within
//! the declared Assumption-1 bounds, every variant on each) and prints, per variant,
//! the runs with a violated barrier, the infeasible samples, the runs that reached the
//! goal line, the worst minimum of the barriers, and the campaign's throughput. The
//! model and the measured numbers are in the module docs of
//! [`drcbf_lab::robots::bicycle`].

use std::error::Error;
use std::time::Instant;

use clap::Parser;
use drcbf_lab::robots::bicycle::Parameters;
use drcbf_lab::robots::steering::VARIANTS;

/// Command line.
#[derive(Parser, Debug)]
#[command(about = "Kinematic bicycle: baseline, plain and extended DRCBF, and a campaign")]
struct Args {
    /// Number of random drifts.
    #[arg(long, default_value_t = 1000)]
    runs: usize,
    /// Base seed of the drifts.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (0: rayon's default, one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    if args.threads > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(args.threads)
            .build_global()?;
    }
    let p = Parameters::default();
    let (_, report) = p.extension()?;
    println!("{report}");
    for variant in VARIANTS {
        let run = p.simulate(variant)?;
        println!("{}", run.summary);
    }
    let start = Instant::now();
    let campaign = p.campaign(args.runs, args.seed)?;
    let seconds = start.elapsed().as_secs_f64();
    println!(
        "\ncampaign: {} drifts x {} variants, seed {}, {:.1} s, {:.1} runs/s ({} threads)",
        campaign.runs,
        VARIANTS.len(),
        campaign.seed,
        seconds,
        campaign.runs as f64 / seconds,
        rayon::current_num_threads()
    );
    print!("{campaign}");
    Ok(())
}
