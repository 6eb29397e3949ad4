//! A shared approach explores as the trial run alone: one approach (world, stance,
//! centre-of-mass shift, swing above the foothold, hold) continued from copies by two
//! explorers gives, to the bit, the results of the two trials run from scratch, through
//! [`run_explorations_from_one_approach`] and through [`run_trials`] (which groups the
//! trials by their approach). The copy is of the rapier world (its pipelines start afresh),
//! the sensor noise generator and the controller (its clarabel solvers rebuilt).
#![cfg(feature = "sim")]

use haptic_foothold::estimation::NormalCriterion;
use haptic_foothold::sim::{
    ExplorationResult, ProbeSite, TrialSettings, TrialSpec, run_exploration_trial,
    run_explorations_from_one_approach, run_trials, sim_explorer_settings,
};
use haptic_foothold::wbc::RobotModel;

/// Every field to the bit: `{:?}` prints each `f64` in its shortest round-trip form (and
/// a NaN, which `==` would not match, as itself).
fn bits(r: &ExplorationResult) -> String {
    format!("{r:?}")
}

#[test]
fn explorations_from_one_approach_equal_the_trials_run_alone() {
    let model = RobotModel::quadruped().unwrap();
    let site = ProbeSite {
        inclination_rad: 0.2,
        direction_rad: 1.3,
        mu: 0.8,
    };
    let (noise, seed) = (true, 7);
    let base = TrialSettings::default();
    let calibrated = sim_explorer_settings();
    let mut paper = calibrated;
    paper.normal_criterion = NormalCriterion::paper();
    let explorers = [paper, calibrated];

    let alone: Vec<ExplorationResult> = explorers
        .iter()
        .map(|e| {
            let settings = TrialSettings {
                explorer: *e,
                ..base.clone()
            };
            run_exploration_trial(&model, &site, &settings, noise, seed).unwrap()
        })
        .collect();
    // The two criteria explore differently, so the check covers two continuations.
    assert_ne!(bits(&alone[0]), bits(&alone[1]));

    let shared: Vec<ExplorationResult> =
        run_explorations_from_one_approach(&model, &site, &base, &explorers, noise, seed)
            .into_iter()
            .map(|r| r.unwrap())
            .collect();
    for (s, a) in shared.iter().zip(&alone) {
        assert_eq!(s, a);
        assert_eq!(bits(s), bits(a));
    }

    let specs: Vec<TrialSpec> = explorers
        .iter()
        .map(|e| TrialSpec {
            site,
            criterion: e.normal_criterion,
            strategy: e.friction,
            noise,
            seed,
        })
        .collect();
    let grouped: Vec<ExplorationResult> = run_trials(&model, &specs, &base, &|| {})
        .into_iter()
        .map(|r| r.unwrap())
        .collect();
    for (g, a) in grouped.iter().zip(&alone) {
        assert_eq!(bits(g), bits(a));
    }
}
