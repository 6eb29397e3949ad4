//! Friction strategies against a synthetic slip oracle.

use haptic_foothold::estimation::synthetic::{SlipOracle, friction_trial};
use haptic_foothold::estimation::{
    BisectionFriction, EstimationError, FrictionEstimator, FrictionStrategy, PaperFriction,
    SlideLikelihood,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

struct Summary {
    conservative_frac: f64,
    slides_mean: f64,
    abs_err_mean: f64,
}

fn run(strategy: &FrictionStrategy, trials: usize, seed: u64) -> Summary {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut conservative, mut slides, mut err) = (0usize, 0.0, 0.0);
    for _ in 0..trials {
        let oracle = SlipOracle {
            mu_true: rng.random_range(0.2..=1.0),
            ratio_sigma: 0.01,
            misdetection: 0.02,
        };
        let mut g = ChaCha8Rng::seed_from_u64(rng.random());
        let mut u = ChaCha8Rng::seed_from_u64(rng.random());
        let t = friction_trial(
            strategy,
            &oracle,
            &mut || g.sample::<f64, _>(StandardNormal),
            &mut || u.random::<f64>(),
        )
        .unwrap();
        if t.mu <= oracle.mu_true {
            conservative += 1;
        }
        slides += t.slides as f64;
        err += (t.mu - oracle.mu_true).abs();
    }
    Summary {
        conservative_frac: conservative as f64 / trials as f64,
        slides_mean: slides / trials as f64,
        abs_err_mean: err / trials as f64,
    }
}

#[test]
fn both_strategies_are_conservative_and_bisection_needs_fewer_slides() {
    let trials = 2000;
    let paper = run(&FrictionStrategy::paper(), trials, 21);
    let bisection = run(&FrictionStrategy::bisection(), trials, 21);
    assert!(
        paper.conservative_frac >= 0.95,
        "paper {}",
        paper.conservative_frac
    );
    assert!(
        bisection.conservative_frac >= 0.95,
        "bisection {}",
        bisection.conservative_frac
    );
    assert!(
        bisection.slides_mean < paper.slides_mean,
        "bisection {} slides, paper {}",
        bisection.slides_mean,
        paper.slides_mean
    );
    // Conservative but not useless: on average within the stop's width (`tolerance`) and
    // the likelihood's creep band (`creep_fraction` of mu*, here at the mean mu* 0.6) of
    // the truth.
    let b = BisectionFriction::default();
    let bound = b.tolerance + b.creep_fraction * 0.6;
    assert!(
        bisection.abs_err_mean < bound,
        "bisection error {} against {bound}",
        bisection.abs_err_mean
    );
    assert!(
        paper.abs_err_mean < 0.06,
        "paper error {}",
        paper.abs_err_mean
    );
}

#[test]
fn paper_schedule_steps_down_after_slips_and_updates_beta() {
    let mut est = FrictionEstimator::new(&FrictionStrategy::paper()).unwrap();
    assert_eq!(est.next_ratio(), 1.0);
    est.observe(false).unwrap();
    assert!((est.next_ratio() - 0.99).abs() < 1e-12);
    // a = 1, b = 2 now: P(mu* > 0.99) = 1 - I_0.99(1, 2) = 0.01^2.
    assert!((est.probability_above(0.99) - 1e-4).abs() < 1e-12);
    est.observe(true).unwrap();
    // A stick keeps the ratio.
    assert!((est.next_ratio() - 0.99).abs() < 1e-12);
}

#[test]
fn paper_never_probes_below_its_floor() {
    let s = FrictionStrategy::Paper(PaperFriction {
        step: 0.3,
        ..Default::default()
    });
    let mut est = FrictionEstimator::new(&s).unwrap();
    while !est.is_done() {
        assert!(est.next_ratio() >= 0.2 - 1e-12);
        est.observe(false).unwrap();
    }
    let e = est.estimate();
    assert!(!e.converged);
    assert_eq!(e.mu, 0.2);
}

#[test]
fn bisection_posterior_brackets_the_truth_without_noise() {
    let s = FrictionStrategy::Bisection(BisectionFriction {
        misdetection: 0.0,
        false_stick: 0.0,
        ..Default::default()
    });
    let b = BisectionFriction::default();
    for mu_true in [0.15, 0.33, 0.61, 0.97, 1.05] {
        let mut est = FrictionEstimator::new(&s).unwrap();
        while !est.is_done() {
            let r = est.next_ratio();
            est.observe(r <= mu_true).unwrap();
        }
        let e = est.estimate();
        assert!(e.converged);
        // How far below: the stop leaves the reported quantile up to `tolerance` under the
        // median, and the likelihood keeps the median from resolving mu* closer than its
        // creep band (a slide up to `creep_fraction` over mu* may read stuck) widened by
        // two standard deviations of the ratio (`ratio_sigma`).
        let gap = b.tolerance + (b.creep_fraction + 2.0 * b.ratio_sigma) * mu_true;
        assert!(
            e.mu <= mu_true && mu_true - e.mu < gap,
            "mu* {mu_true}: {e:?}, allowed gap {gap}"
        );
        assert!(e.confidence >= b.confidence - 1e-9);
        assert!(e.slides <= 12, "{} slides", e.slides);
    }
    // A coefficient above the prior's range is reported conservatively, at most mu_hi.
    for mu_true in [1.3, 3.0] {
        let mut est = FrictionEstimator::new(&s).unwrap();
        while !est.is_done() {
            let r = est.next_ratio();
            est.observe(r <= mu_true).unwrap();
        }
        let e = est.estimate();
        assert!(
            e.mu <= BisectionFriction::default().mu_hi && e.mu <= mu_true,
            "{e:?}"
        );
    }
}

#[test]
fn observing_after_the_end_is_an_error_and_changes_nothing() {
    let mut est = FrictionEstimator::new(&FrictionStrategy::bisection()).unwrap();
    while !est.is_done() {
        let r = est.next_ratio();
        est.observe(r <= 0.5).unwrap();
    }
    let before = est.clone();
    assert!(matches!(
        est.observe(true),
        Err(EstimationError::WrongPhase { .. })
    ));
    assert_eq!(est, before);
}

#[test]
fn reset_starts_over() {
    let mut est = FrictionEstimator::new(&FrictionStrategy::bisection()).unwrap();
    let fresh = est.clone();
    est.observe(true).unwrap();
    est.observe(false).unwrap();
    est.reset();
    assert_eq!(est, fresh);
}

#[test]
fn out_of_range_strategies_are_rejected() {
    let bad = [
        FrictionStrategy::Paper(PaperFriction {
            step: 0.0,
            ..Default::default()
        }),
        FrictionStrategy::Paper(PaperFriction {
            confidence: 1.0,
            ..Default::default()
        }),
        FrictionStrategy::Paper(PaperFriction {
            mu_start: 0.1,
            ..Default::default()
        }),
        FrictionStrategy::Paper(PaperFriction {
            max_slides: 0,
            ..Default::default()
        }),
        FrictionStrategy::Bisection(BisectionFriction {
            mu_hi: 0.01,
            ..Default::default()
        }),
        FrictionStrategy::Bisection(BisectionFriction {
            misdetection: 0.5,
            ..Default::default()
        }),
        FrictionStrategy::Bisection(BisectionFriction {
            false_stick: 0.5,
            ..Default::default()
        }),
        FrictionStrategy::Bisection(BisectionFriction {
            confidence: 1.2,
            ..Default::default()
        }),
        FrictionStrategy::Bisection(BisectionFriction {
            grid_cells: 2,
            ..Default::default()
        }),
        FrictionStrategy::Bisection(BisectionFriction {
            ratio_sigma: f64::NAN,
            ..Default::default()
        }),
        FrictionStrategy::Bisection(BisectionFriction {
            probe_quantile: 0.0,
            ..Default::default()
        }),
    ];
    for s in bad {
        assert!(FrictionEstimator::new(&s).is_err(), "{s:?} accepted");
    }
}

/// The posterior quantile inverts `probability_above` for both strategies, the median lies
/// above the reported (conservative) Bisection estimate, and a bad `q` is refused.
#[test]
fn posterior_quantiles_invert_the_tail_probability() {
    for strategy in [FrictionStrategy::paper(), FrictionStrategy::bisection()] {
        let mut e = FrictionEstimator::new(&strategy).unwrap();
        for stuck in [true, false, true, true, false] {
            if !e.is_done() {
                e.observe(stuck).unwrap();
            }
        }
        for q in [0.05, 0.25, 0.5, 0.75, 0.95] {
            let mu = e.quantile(q).unwrap();
            let tail = e.probability_above(mu);
            assert!(
                (tail - (1.0 - q)).abs() < 1e-6,
                "{}: q {q}, mu {mu}, P(mu* > mu) {tail}",
                strategy.name()
            );
        }
        let median = e.quantile(0.5).unwrap();
        if strategy.name() == FrictionStrategy::bisection().name() {
            assert!(e.estimate().mu <= median);
        }
        let before = e.clone();
        for q in [-0.1, 1.5, f64::NAN] {
            assert!(e.quantile(q).is_err());
        }
        assert_eq!(e, before);
    }
}

/// One foothold whose estimated normal is off by a fixed tilt `delta` (rad) along the
/// slide axis: the slides alternate direction and each pushes at `tan(atan m ± delta)`
/// about the true normal, with a relative ratio error of `ratio_sigma` and a misread of
/// `misdetection`. Returns the estimate and the slides.
fn tilted_trial(
    strategy: &FrictionStrategy,
    mu_true: f64,
    delta: f64,
    tilt_sigma: f64,
    rng: &mut ChaCha8Rng,
) -> (f64, u32) {
    let (ratio_sigma, misdetection) = (0.01, 0.02);
    let mut est = FrictionEstimator::new(strategy).unwrap();
    est.set_tilt_sigma(tilt_sigma).unwrap();
    let mut sign = 1.0;
    while !est.is_done() {
        let m = est.next_ratio();
        let applied = (m.atan() + sign * delta).tan();
        let eps: f64 = rng.sample(StandardNormal);
        let mut stuck = applied * (1.0 + ratio_sigma * eps) <= mu_true;
        if rng.random::<f64>() < misdetection {
            stuck = !stuck;
        }
        let l = SlideLikelihood {
            creep_fraction: 0.0,
            extra_sigma: 0.0,
            direction: sign,
        };
        est.observe_slide(stuck, Some(l)).unwrap();
        sign = -sign;
    }
    let e = est.estimate();
    (e.mu, e.slides)
}

/// A normal tilted along the slide axis by a draw from the tilt prior (σ_θ = 0.007 rad,
/// the largest scale of the simulator's fits, `proprio_eval` on both robots at one and
/// three times the sensor noise: 0.003–0.007): the joint
/// (mu*, tilt) posterior stays conservative at its stated 0.99 (binomial: 2000 trials,
/// standard error 0.0022, so ≥ 0.98 is four of them below the target), while the
/// posterior over mu* alone, told nothing of the tilt, overestimates more often, and the
/// joint model does not pay for it with many more slides.
#[test]
fn bisection_with_the_tilt_model_is_conservative_under_a_tilted_normal() {
    let tilt_sigma = 0.007;
    let joint = FrictionStrategy::bisection();
    let alone = FrictionStrategy::Bisection(BisectionFriction {
        tilt_nodes: 1,
        ..Default::default()
    });
    let trials = 2000;
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let (mut ok_joint, mut ok_alone) = (0usize, 0usize);
    let (mut slides_joint, mut slides_alone, mut err_joint) = (0.0, 0.0, 0.0);
    for _ in 0..trials {
        let mu_true: f64 = rng.random_range(0.2..=1.0);
        let delta = tilt_sigma * rng.sample::<f64, _>(StandardNormal);
        let seed: u64 = rng.random();
        // Both strategies see the same slides' noise.
        let trial = |strategy: &FrictionStrategy| {
            let mut noise = ChaCha8Rng::seed_from_u64(seed);
            tilted_trial(strategy, mu_true, delta, tilt_sigma, &mut noise)
        };
        let ((mu_j, n_j), (mu_a, n_a)) = (trial(&joint), trial(&alone));
        ok_joint += usize::from(mu_j <= mu_true);
        ok_alone += usize::from(mu_a <= mu_true);
        slides_joint += n_j as f64;
        slides_alone += n_a as f64;
        err_joint += (mu_j - mu_true).abs();
    }
    let n = trials as f64;
    let (frac_j, frac_a) = (ok_joint as f64 / n, ok_alone as f64 / n);
    let (slides_j, slides_a) = (slides_joint / n, slides_alone / n);
    assert!(frac_j >= 0.98, "joint conservative {frac_j}");
    eprintln!(
        "conservative joint {frac_j} alone {frac_a}, slides {slides_j} {slides_a}, |err| {}",
        err_joint / n
    );
    assert!(frac_j > frac_a, "joint {frac_j} against mu* alone {frac_a}");
    assert!(err_joint / n <= 0.06, "joint |mu - mu*| {}", err_joint / n);
    assert!(
        slides_j <= slides_a + 2.0,
        "slides joint {slides_j} alone {slides_a}"
    );
}

/// With no tilt prior (σ_θ = 0) the joint posterior is the posterior over mu* alone: the
/// same probes and estimates to rounding.
#[test]
fn the_tilt_model_without_a_tilt_is_the_one_dimensional_posterior() {
    let joint = FrictionStrategy::bisection();
    let alone = FrictionStrategy::Bisection(BisectionFriction {
        tilt_nodes: 1,
        ..Default::default()
    });
    for (sigma, direction) in [(0.0, 1.0), (0.0, -1.0), (0.0, 0.0)] {
        let mut a = FrictionEstimator::new(&joint).unwrap();
        let mut b = FrictionEstimator::new(&alone).unwrap();
        a.set_tilt_sigma(sigma).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        while !a.is_done() {
            assert!((a.next_ratio() - b.next_ratio()).abs() < 1e-9);
            let stuck = a.next_ratio() * (1.0 + 0.01 * rng.sample::<f64, _>(StandardNormal)) <= 0.6;
            let l = SlideLikelihood {
                creep_fraction: 0.0,
                extra_sigma: 0.0,
                direction,
            };
            a.observe_slide(stuck, Some(l)).unwrap();
            b.observe_slide(stuck, Some(l)).unwrap();
        }
        assert!(b.is_done());
        assert!((a.estimate().mu - b.estimate().mu).abs() < 1e-9);
    }
}

/// A bad tilt prior, a prior set after a slide, a bad direction and a bad node count are
/// refused, and a refusal leaves the estimator as it was.
#[test]
fn bad_tilt_inputs_are_refused_and_change_nothing() {
    let mut est = FrictionEstimator::new(&FrictionStrategy::bisection()).unwrap();
    for bad in [f64::NAN, f64::INFINITY, -0.01, 0.6] {
        assert!(est.set_tilt_sigma(bad).is_err(), "{bad} accepted");
        assert_eq!(est.tilt_sigma(), 0.0);
    }
    est.set_tilt_sigma(0.01).unwrap();
    let before = est.clone();
    let l = SlideLikelihood {
        creep_fraction: 0.0,
        extra_sigma: 0.0,
        direction: 2.0,
    };
    assert!(matches!(
        est.observe_slide(true, Some(l)),
        Err(EstimationError::OutOfRange { .. })
    ));
    assert_eq!(est, before);
    est.observe(true).unwrap();
    let before = est.clone();
    assert!(matches!(
        est.set_tilt_sigma(0.02),
        Err(EstimationError::WrongPhase { .. })
    ));
    assert_eq!(est, before);
    est.reset();
    assert_eq!(est.tilt_sigma(), 0.0);
    for nodes in [0usize, 42] {
        let s = FrictionStrategy::Bisection(BisectionFriction {
            tilt_nodes: nodes,
            ..Default::default()
        });
        assert!(
            FrictionEstimator::new(&s).is_err(),
            "{nodes} nodes accepted"
        );
    }
}
