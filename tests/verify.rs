//! Verification campaigns: reproducibility across threads and shards, admissible
//! disturbances, and a small UAV campaign without violations.

use drcbf::estimate::SourceKind;
use drcbf::simulate::DisturbanceSignal;
use drcbf::verify::slider::SliderScenario;
use drcbf::verify::uav::UavScenario;
use drcbf::verify::{
    Campaign, CampaignSummary, CaseTiming, Rng, Scenario, Shard, SinusoidSum, VerifyError, sweep,
};

fn quiet(_: drcbf::verify::Progress) {}

/// The UAV scenario over a shortened horizon that still reaches the first `p_y` peak
/// of the path (near t = 5 s), where the DRCBF holds the aircraft at `p_y = -40`.
fn short_uav() -> UavScenario {
    let mut s = UavScenario::default();
    s.timing.horizon = 7.0;
    s
}

#[test]
fn same_seed_same_json_on_one_and_two_threads() {
    let scenario = SliderScenario::default();
    let one = Campaign::new(10, 42)
        .threads(1)
        .run(&scenario, &quiet)
        .unwrap();
    let two = Campaign::new(10, 42)
        .threads(2)
        .run(&scenario, &quiet)
        .unwrap();
    assert_eq!(one.performance.threads, 1);
    assert_eq!(two.performance.threads, 2);
    assert_eq!(
        one.reproducible_json().unwrap(),
        two.reproducible_json().unwrap()
    );
    // Another seed draws other cases.
    let other = Campaign::new(10, 43)
        .threads(2)
        .run(&scenario, &quiet)
        .unwrap();
    assert_ne!(other.outcomes, one.outcomes);
}

#[test]
fn four_shards_merged_equal_the_unsharded_run() {
    let scenario = SliderScenario::default();
    let whole = Campaign::new(13, 9)
        .threads(2)
        .run(&scenario, &quiet)
        .unwrap();
    assert_eq!((whole.executed, whole.outcomes.len()), (13, 13));
    // Through JSON, as the example's `merge` reads them, and in a shuffled order.
    let parts: Vec<CampaignSummary> = [2, 0, 3, 1]
        .into_iter()
        .map(|k| {
            let s = Campaign::new(13, 9)
                .shard(Shard::new(k, 4).unwrap())
                .threads(1)
                .run(&scenario, &quiet)
                .unwrap();
            assert!(s.outcomes.iter().all(|o| o.index % 4 == k));
            CampaignSummary::from_json(&s.to_json().unwrap()).unwrap()
        })
        .collect();
    let merged = CampaignSummary::merge(&parts).unwrap();
    assert_eq!(
        merged.reproducible_json().unwrap(),
        whole.reproducible_json().unwrap()
    );
    assert_eq!(merged.performance.shards, 4);
    let summed: f64 = parts.iter().map(|p| p.performance.wall_time_s).sum();
    assert_eq!(merged.performance.wall_time_s, summed);
    // Three of four shards do not make the campaign.
    let err = CampaignSummary::merge(&parts[..3]).unwrap_err();
    assert!(err.to_string().contains("shard 1/4 is missing"), "{err}");
}

/// Checks `|d^(j)| <= delta_j` for `j = 0, 1, 2` on a grid, with `d'` and `d''` also
/// taken by central differences of the reported `d` and `d'`.
fn assert_admissible(signal: &SinusoidSum, deltas: &[Vec<f64>], horizon: f64, what: &str) {
    let orders = signal.orders();
    assert_eq!(orders, 2, "{what}: the signal reports d and d'");
    let n = deltas.len() * orders;
    let (mut d, mut lo, mut hi) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let h = 1e-4;
    let steps = 2000;
    for k in 0..=steps {
        let t = horizon * f64::from(k) / f64::from(steps);
        signal.evaluate(t, &mut d);
        signal.evaluate(t - h, &mut lo);
        signal.evaluate(t + h, &mut hi);
        for (c, delta) in deltas.iter().enumerate() {
            let (d0, d1) = (d[c * orders], d[c * orders + 1]);
            let fd1 = (hi[c * orders] - lo[c * orders]) / (2.0 * h);
            let fd2 = (hi[c * orders + 1] - lo[c * orders + 1]) / (2.0 * h);
            assert!((fd1 - d1).abs() < 1e-6, "{what}: d' is the derivative of d");
            assert!(d0.abs() <= delta[0], "{what}: |d| = {d0} at t = {t}");
            assert!(d1.abs() <= delta[1], "{what}: |d'| = {d1} at t = {t}");
            assert!(
                fd2.abs() <= delta[2] + 1e-6,
                "{what}: |d''| = {fd2} at t = {t}"
            );
            assert!(
                (fd2 - signal.derivative(c, 2, t)).abs() < 1e-6,
                "{what}: d''"
            );
        }
    }
}

#[test]
fn every_drawn_disturbance_obeys_its_bounds() {
    let uav = UavScenario::default();
    let slider = SliderScenario::default();
    let mut tightest = 0.0_f64;
    for i in 0..40 {
        let mut rng = Rng::for_run(3, i);
        let wind = uav.draw_disturbance(&mut rng);
        assert_admissible(
            &wind,
            &uav.bounds(),
            uav.timing.horizon,
            &format!("uav run {i}"),
        );
        let mut rng = Rng::for_run(3, i);
        let drift = slider.draw_disturbance(&mut rng);
        let delta = vec![slider.delta.to_vec()];
        assert_admissible(
            &drift,
            &delta,
            slider.timing.horizon,
            &format!("slider run {i}"),
        );
        // The proven bound S_j never exceeds delta_j, and the draws use most of it.
        for (c, dc) in uav.bounds().iter().enumerate() {
            let ratio = (0..3).map(|j| wind.bound(c, j) / dc[j]).fold(0.0, f64::max);
            assert!(
                (0.5 - 1e-12..=1.0 + 1e-12).contains(&ratio),
                "uav run {i}: {ratio}"
            );
            tightest = tightest.max(ratio);
        }
    }
    assert!(
        tightest > 0.95,
        "fills up to 100 % of the bounds: {tightest}"
    );
}

#[test]
fn small_uav_campaign_has_no_violation_for_the_drcbf() {
    let scenario = short_uav();
    let summary = Campaign::new(8, 2026).run(&scenario, &quiet).unwrap();
    assert_eq!((summary.completed, summary.failed), (8, 0), "{summary}");
    assert_eq!(summary.violations, 0, "{summary}");
    let q = summary.min_barrier.unwrap();
    assert!(q.min > 0.0, "{summary}");
    // The runs reach the boundary: the barrier is used, not trivially far.
    assert!(q.p50 < 2.0, "{summary}");
    let margin = summary.worst_theorem1_margin.unwrap();
    assert!(
        margin <= 0.0,
        "Theorem 1's bounds hold under admissible winds: {margin}"
    );
    assert_eq!(summary.outcomes.iter().map(|o| o.steps).max(), Some(3501));
}

#[test]
fn the_campaign_sees_violations_of_the_nominal_controller() {
    let drcbf = Campaign::new(12, 5)
        .run(&SliderScenario::default(), &quiet)
        .unwrap();
    let nominal = Campaign::new(12, 5)
        .run(&SliderScenario::with_source(SourceKind::Nominal), &quiet)
        .unwrap();
    assert_eq!(drcbf.violations, 0, "{drcbf}");
    assert!(nominal.violations > 0, "{nominal}");
    // The same cases: the worst DRCBF run stays inside where the nominal filter leaves.
    assert!(drcbf.min_barrier.unwrap().min > 0.0);
    assert!(nominal.min_barrier.unwrap().min < 0.0);
}

#[test]
fn refused_initial_states_are_redrawn_deterministically() {
    let scenario = SliderScenario::default();
    let mut ctl = scenario.controller(scenario.timing.sample_time).unwrap();
    let mut redrawn = 0;
    for i in 0..20 {
        let a = scenario.draw(&mut Rng::for_run(11, i), &mut ctl).unwrap();
        let b = scenario.draw(&mut Rng::for_run(11, i), &mut ctl).unwrap();
        assert_eq!((&a.x0, a.redraws), (&b.x0, b.redraws));
        assert!(ctl.start(0.0, &a.x0).is_ok());
        if a.redraws > 0 {
            redrawn += 1;
            // The first draw of this run was refused by the start check.
            let mut rng = Rng::for_run(11, i);
            let _ = scenario.draw_disturbance(&mut rng);
            let first = scenario.draw_initial_state(&mut rng);
            assert_ne!(first, a.x0);
            assert!(ctl.start(0.0, &first).is_err());
        }
    }
    assert!(
        redrawn > 0,
        "the slider's box holds states that fail Theorem 2"
    );
    let summary = Campaign::new(20, 11).run(&scenario, &quiet).unwrap();
    assert!(summary.redraws > 0);
}

#[test]
fn sweep_reuses_the_cases_at_each_period() {
    let scenario = SliderScenario::default();
    let campaign = Campaign::new(4, 8).threads(2);
    let table = sweep(&scenario, &campaign, &[0.02, 0.005], &|_, _| {}).unwrap();
    assert_eq!(table.rows.len(), 2);
    // Sorted by period; the 20 ms row is integrated at the scenario's 5 ms step.
    assert_eq!(table.rows[0].sample_time, 0.005);
    assert!((table.rows[1].integrator_step - 0.005).abs() < 1e-15);
    // The 5 ms row is the plain campaign.
    let plain = campaign.run(&scenario, &quiet).unwrap();
    assert_eq!(table.rows[0].violations, plain.violations);
    assert_eq!(table.rows[0].min_barrier, plain.min_barrier);
    let text = table.to_string();
    assert!(
        text.contains("T (ms)") && text.lines().count() == 4,
        "{text}"
    );
}

#[test]
fn settings_out_of_range_are_named() {
    let scenario = SliderScenario::default();
    let err = Campaign::new(0, 1).run(&scenario, &quiet).unwrap_err();
    assert!(
        matches!(err, VerifyError::Setting { field: "runs", .. }),
        "{err}"
    );
    let err = Campaign::new(2, 1)
        .threads(0)
        .run(&scenario, &quiet)
        .unwrap_err();
    assert!(
        matches!(
            err,
            VerifyError::Setting {
                field: "threads",
                ..
            }
        ),
        "{err}"
    );
    let bad = CaseTiming {
        sample_time: -1.0,
        ..scenario.timing
    };
    let err = Campaign::new(2, 1)
        .timing(bad)
        .run(&scenario, &quiet)
        .unwrap_err();
    assert!(err.to_string().contains("`sample_time`"), "{err}");
    let err = sweep(&scenario, &Campaign::new(1, 1), &[0.0], &|_, _| {}).unwrap_err();
    assert!(err.to_string().contains("`periods`"), "{err}");
    let mut broken = SliderScenario::default();
    broken.drift.frequency = (2.0, 1.0);
    let err = Campaign::new(2, 1).run(&broken, &quiet).unwrap_err();
    assert!(err.to_string().contains("`frequency`"), "{err}");
}
