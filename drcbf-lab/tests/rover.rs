//! The unicycle with speed and turn-rate inputs ([`drcbf_lab::robots::rover`]): without
//! the extension the filter only brakes (it parks in calm air, and crosses through
//! infeasible samples in the pushing wind); with it the filter steers around and reaches
//! the goal, with no violation over the campaign of wind phases.

use drcbf_lab::robots::rover::Parameters;
use drcbf_lab::robots::steering::{VARIANTS, Variant};

#[test]
fn in_calm_air_the_plain_filter_parks_and_the_extended_one_steers_around() {
    let p = Parameters::default().calm();
    let runs = p.compare().unwrap();
    let [baseline, plain, extended] = &runs[..] else {
        panic!("three variants")
    };
    for run in &runs {
        println!("{}", run.summary);
    }
    // Parked in front of the obstacle: still left of it at the end, the turn rate left
    // alone (omega never enters the row).
    let px = plain.record.state("px").unwrap();
    assert!(
        *px.last().unwrap() < -0.9,
        "plain passed: {}",
        px.last().unwrap()
    );
    assert!(!plain.summary.reached_goal);
    assert!(plain.summary.min_barrier >= 0.0);
    assert!(
        plain.summary.input_use[1].max_abs < 0.1,
        "{:?}",
        plain.summary.input_use
    );
    // Around it: the goal reached, the turn rate used, the speed bound kept.
    for run in [baseline, extended] {
        let s = &run.summary;
        assert!(s.reached_goal && s.goal_distance < 0.01, "{s}");
        assert!(s.min_barrier > 0.3, "{s}");
        assert!(s.min_bound_barrier.unwrap() >= 0.0, "{s}");
        assert!(s.input_use[1].max_abs > 1.0, "{s}");
        assert_eq!((s.qp_failures, s.fallbacks), (0, 0), "{s}");
    }
    assert!(extended.summary.theorem1_margin.unwrap() <= 0.0);
    // The record holds the applied speed as a state of the extended run.
    assert!(extended.record.states.contains(&"v"));
    assert_eq!(extended.record.inputs, ["v'", "omega"]);
}

#[test]
fn over_the_wind_phases_only_the_extended_drcbf_never_crosses() {
    let p = Parameters::default();
    let campaign = p.campaign(16).unwrap();
    let count = |k: usize, f: &dyn Fn(&drcbf_lab::robots::steering::SteeringSummary) -> bool| {
        campaign.iter().filter(|row| f(&row[k])).count()
    };
    let index = |v: Variant| VARIANTS.iter().position(|&w| w == v).unwrap();
    let (baseline, plain, extended) = (
        index(Variant::Baseline),
        index(Variant::Plain),
        index(Variant::Extended),
    );
    // The extended DRCBF: no violation, no infeasible sample, the goal reached, the
    // bounds of Theorem 1 held, the speed within its bounds.
    assert_eq!(count(extended, &|s| s.min_barrier < 0.0), 0);
    assert_eq!(count(extended, &|s| s.qp_failures > 0), 0);
    assert_eq!(count(extended, &|s| s.reached_goal), 16);
    assert_eq!(count(extended, &|s| s.theorem1_margin.unwrap() > 0.0), 0);
    assert_eq!(count(extended, &|s| s.min_bound_barrier.unwrap() < 0.0), 0);
    // Without the extension the pushing wind makes some samples infeasible and the robot
    // crosses there.
    let crossed = count(plain, &|s| s.min_barrier < 0.0);
    assert!(crossed >= 1, "the plain filter never crossed");
    assert_eq!(
        count(plain, &|s| s.min_barrier < 0.0 && s.qp_failures == 0),
        0,
        "a plain crossing without an infeasible sample"
    );
    // Ignoring the wind crosses too (the extension alone does not reject it).
    assert!(count(baseline, &|s| s.min_barrier < 0.0) >= 1);
}
