//! Haptic exploration in the simulator, a reduced version of `examples/paper_eval.rs`:
//! the robot stands on three legs under the SOCP controller while the right front leg
//! explores, from proprioception only, with the default sensor noise on. Asserts the
//! issue's bars on these trials: mean `||n - n*||²` <= 1e-4 with the `Calibrated`
//! criterion, `|mu - mu*|` mean <= 0.03 and conservative for `Bisection`, fewer slides
//! than `Paper`, at most 3 s per foothold, no stance foot slipping more than 1 mm (also
//! in one noise-off trial on a steep tile); and
//! that the parallel runner's results do not depend on the thread count.
#![cfg(feature = "sim")]

use haptic_foothold::estimation::{FrictionStrategy, NormalCriterion};
use haptic_foothold::sim::{
    ExplorationResult, ProbeSite, TrialSettings, TrialSpec, run_trials, sim_explorer_settings,
};
use haptic_foothold::wbc::RobotModel;

fn spec(
    inclination: f64,
    direction: f64,
    mu: f64,
    strategy: FrictionStrategy,
    seed: u64,
) -> TrialSpec {
    TrialSpec {
        site: ProbeSite {
            inclination_rad: inclination,
            direction_rad: direction,
            mu,
        },
        criterion: sim_explorer_settings().normal_criterion,
        strategy,
        noise: true,
        seed,
    }
}

fn run(specs: &[TrialSpec]) -> Vec<ExplorationResult> {
    let model = RobotModel::quadruped().unwrap();
    run_trials(&model, specs, &TrialSettings::default(), &|| {})
        .into_iter()
        .map(|r| r.unwrap())
        .collect()
}

#[test]
fn exploration_meets_the_bars_on_a_reduced_evaluation() {
    let bisection = sim_explorer_settings().friction;
    let normal_specs = [
        spec(0.1, 0.7, 0.8, bisection, 11),
        spec(0.3, 2.9, 0.8, bisection, 12),
        spec(0.5, 4.4, 0.8, bisection, 13),
    ];
    let friction_specs = [
        spec(0.0, 0.0, 0.4, bisection, 21),
        spec(0.0, 0.0, 0.6, bisection, 22),
        spec(0.0, 0.0, 0.8, bisection, 23),
    ];
    let paper_spec = [spec(0.0, 0.0, 0.6, FrictionStrategy::paper(), 22)];
    // Noise off, a 0.5 rad tile rising toward the body: before the explorer cleared
    // unseen slopes between its first touches, the foot scraped up this one and the
    // diagonal stance foot, unloaded, slid 1.03 mm.
    let noise_off = [TrialSpec {
        noise: false,
        ..spec(0.5, 2.127, 0.8, bisection, 1)
    }];
    let all: Vec<TrialSpec> = normal_specs
        .iter()
        .chain(&friction_specs)
        .chain(&paper_spec)
        .chain(&noise_off)
        .copied()
        .collect();
    let results = run(&all);
    for (s, r) in all.iter().zip(&results) {
        println!(
            "{:?} {}: touches {} err_sq {:.2e} mu {:.3} slides {} time {:.2} s slip {:.3} mm",
            s.site,
            s.strategy.name(),
            r.estimate.touches,
            r.normal_err_sq,
            r.estimate.mu,
            r.estimate.slides,
            r.time_s,
            r.stance_slip_max_m * 1e3
        );
        assert!(!r.fell && !r.timed_out && r.estimate.failure.is_none());
        assert!(
            r.normal_err_sq <= 1e-3,
            "normal error {:e}",
            r.normal_err_sq
        );
        assert!(
            r.stance_slip_max_m <= 1e-3,
            "stance slip {} m",
            r.stance_slip_max_m
        );
    }
    let ours = &results[..6];
    let err_sq = ours[..3].iter().map(|r| r.normal_err_sq).sum::<f64>() / 3.0;
    assert!(err_sq <= 1e-4, "mean ||n - n*||^2 = {err_sq:e}");
    let fric = &ours[3..6];
    let abs_err = fric
        .iter()
        .map(|r| (r.estimate.mu - r.mu_true).abs())
        .sum::<f64>()
        / 3.0;
    assert!(abs_err <= 0.03, "mean |mu - mu*| = {abs_err}");
    assert!(
        fric.iter().all(|r| r.estimate.mu <= r.mu_true),
        "a Bisection estimate above mu*"
    );
    let time = ours.iter().map(|r| r.time_s).sum::<f64>() / ours.len() as f64;
    assert!(time <= 3.0, "mean exploration time {time} s");
    let paper = &results[6];
    assert!(fric[1].estimate.slides < paper.estimate.slides);
    assert!(paper.estimate.mu <= paper.mu_true + 0.02);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let specs = [
        spec(0.2, 1.0, 0.7, sim_explorer_settings().friction, 5),
        spec(0.4, 3.0, 0.5, sim_explorer_settings().friction, 6),
    ];
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| run(&specs));
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(|| run(&specs));
    assert_eq!(one, two);
    // And the criterion is part of the spec, not of shared state.
    assert_ne!(
        sim_explorer_settings().normal_criterion,
        NormalCriterion::paper()
    );
}

/// `run_trials` simulates noise-off specs that differ only in their seed once: that is
/// right only if such a trial does not depend on its seed. Two noise-off trials with
/// different seeds, each run on its own, agree to the bit; with the noise on they do not;
/// and the runner's shared results equal the trials run alone.
#[test]
fn a_noise_off_trial_does_not_depend_on_its_seed() {
    use haptic_foothold::sim::run_exploration_trial;
    let model = RobotModel::quadruped().unwrap();
    let settings = TrialSettings::default();
    let site = ProbeSite {
        inclination_rad: 0.2,
        direction_rad: 2.0,
        mu: 0.5,
    };
    let alone = |noise: bool, seed: u64| {
        run_exploration_trial(&model, &site, &settings, noise, seed).unwrap()
    };
    let (off_a, off_b) = (alone(false, 3), alone(false, 4));
    assert_eq!(off_a, off_b);
    assert_ne!(alone(true, 3), alone(true, 4));
    let mut quiet = spec(0.2, 2.0, 0.5, sim_explorer_settings().friction, 3);
    quiet.noise = false;
    let other_seed = TrialSpec { seed: 9, ..quiet };
    let shared = run(&[quiet, other_seed]);
    assert_eq!(shared, vec![off_a.clone(), off_a]);
}
