//! The normal's stopping criteria: calibration of `Calibrated`, behaviour of `Paper`,
//! and rejection of bad settings.

use haptic_foothold::estimation::synthetic::{normal_trial, slope_normal};
use haptic_foothold::estimation::{
    CalibratedNormalCriterion, EstimationError, NormalCriterion, PaperNormalCriterion,
    PlaneFitSettings, TouchPattern, fit_plane,
};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Runs seeded trials with contact noise drawn per trial from 0.5 to 2 mm, slopes up to
/// 0.5 rad in random directions. Returns, over the trials the criterion stopped: their
/// count, the fraction whose true angle error is within `eps`, and the mean probability
/// the criterion reported at the stop.
fn calibration(eps_rad: f64, probability: f64, trials: usize, seed: u64) -> (usize, f64, f64) {
    let criterion = NormalCriterion::Calibrated(CalibratedNormalCriterion {
        eps_rad,
        probability,
        ..Default::default()
    });
    let pattern = TouchPattern::default();
    let plane = PlaneFitSettings::default();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut stops, mut within, mut reported) = (0usize, 0usize, 0.0);
    for _ in 0..trials {
        let sigma = rng.random_range(0.5e-3..2e-3);
        let n = slope_normal(
            rng.random_range(0.0..0.5),
            rng.random_range(0.0..std::f64::consts::TAU),
        );
        let p_star = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            0.3,
        );
        let mut g = || rng.sample::<f64, _>(StandardNormal);
        let t = normal_trial(&pattern, &plane, &criterion, &n, &p_star, sigma, &mut g).unwrap();
        if t.stopped {
            stops += 1;
            reported += t.probability;
            if t.angle_err_rad <= eps_rad {
                within += 1;
            }
        }
    }
    (stops, within as f64 / stops as f64, reported / stops as f64)
}

/// The promise holds (at least the threshold of the stops are within eps) and is not
/// hollow: the fraction is within 5 points of the threshold where the criterion stops
/// as soon as it reaches it, and within 5 points of the probability it reported at the
/// stop in every case (where the first check already overshoots the threshold).
#[test]
fn calibrated_criterion_is_calibrated() {
    for (eps, p, trials, seed, sequential) in [
        (0.03, 0.9, 4000, 11, true),
        (0.02, 0.95, 10000, 13, true),
        (0.025, 0.85, 5000, 14, true),
        (0.05, 0.8, 4000, 12, false),
    ] {
        let (stops, frac, reported) = calibration(eps, p, trials, seed);
        println!("eps {eps} p {p}: {stops} stops, {frac:.4} within eps, reported {reported:.4}");
        assert!(stops >= 2000, "eps {eps} p {p}: only {stops} stops");
        assert!(
            frac >= p,
            "eps {eps}: {frac:.4} of {stops} stops within eps, promised {p}"
        );
        assert!(
            (frac - reported).abs() <= 0.05,
            "eps {eps}: {frac:.4} within eps, reported {reported:.4}"
        );
        if sequential {
            assert!(
                frac <= p + 0.05,
                "eps {eps}: {frac:.4} within eps, threshold {p}"
            );
        }
    }
}

#[test]
fn calibrated_probability_grows_with_touches_and_falls_with_noise() {
    let n = slope_normal(0.2, 0.5);
    let frame = haptic_foothold::estimation::surface_frame(&n);
    let pts = |k: usize, bump: f64| -> Vec<Vector3<f64>> {
        (0..k)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / k as f64;
                let z = if i % 2 == 0 { bump } else { -bump };
                frame * Vector3::new(0.04 * a.cos(), 0.04 * a.sin(), z)
            })
            .collect()
    };
    let plane = PlaneFitSettings::default();
    let c = NormalCriterion::calibrated();
    let prob = |p: &[Vector3<f64>]| {
        let fit = fit_plane(p, &Vector3::z(), &plane).unwrap();
        c.evaluate(&fit, p, plane.contact_noise_sigma_m)
            .unwrap()
            .probability
    };
    let p4 = prob(&pts(4, 1e-3));
    let p8 = prob(&pts(8, 1e-3));
    let p8_noisy = prob(&pts(8, 3e-3));
    assert!(p8 > p4, "{p8} <= {p4}");
    assert!(p8_noisy < p8, "{p8_noisy} >= {p8}");
    assert!((0.0..=1.0).contains(&p4) && (0.0..=1.0).contains(&p8_noisy));
}

#[test]
fn paper_criterion_stops_and_recovers_the_normal() {
    let pattern = TouchPattern::default();
    let plane = PlaneFitSettings::default();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut err_sq = 0.0;
    let trials = 300;
    for _ in 0..trials {
        let n = slope_normal(
            rng.random_range(0.1..0.5),
            rng.random_range(0.0..std::f64::consts::TAU),
        );
        let mut g = || rng.sample::<f64, _>(StandardNormal);
        let t = normal_trial(
            &pattern,
            &plane,
            &NormalCriterion::paper(),
            &n,
            &Vector3::zeros(),
            1e-3,
            &mut g,
        )
        .unwrap();
        assert!(t.touches >= pattern.initial_touches && t.touches <= pattern.max_touches);
        err_sq += t.err_sq;
    }
    // The paper reports 5.61e-4 in simulation; synthetic 1 mm noise must not be worse.
    assert!(
        err_sq / (trials as f64) < 5.61e-4,
        "{}",
        err_sq / trials as f64
    );
}

#[test]
fn paper_probability_is_higher_for_a_tighter_fit() {
    let c = NormalCriterion::Paper(PaperNormalCriterion::default());
    let plane = PlaneFitSettings::default();
    let ring = |k: usize, bump: f64| -> Vec<Vector3<f64>> {
        (0..k)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / k as f64;
                Vector3::new(
                    0.04 * a.cos(),
                    0.04 * a.sin(),
                    if i % 2 == 0 { bump } else { -bump },
                )
            })
            .collect()
    };
    let eval = |p: &[Vector3<f64>]| {
        let fit = fit_plane(p, &Vector3::z(), &plane).unwrap();
        c.evaluate(&fit, p, 1e-3).unwrap().probability
    };
    assert!(eval(&ring(8, 1e-4)) > eval(&ring(8, 4e-3)));
    assert!(eval(&ring(12, 1e-3)) > eval(&ring(4, 1e-3)));
}

#[test]
fn out_of_range_criteria_are_rejected() {
    let bad = [
        NormalCriterion::Calibrated(CalibratedNormalCriterion {
            probability: 1.0,
            ..Default::default()
        }),
        NormalCriterion::Calibrated(CalibratedNormalCriterion {
            probability: -0.1,
            ..Default::default()
        }),
        NormalCriterion::Calibrated(CalibratedNormalCriterion {
            eps_rad: 0.0,
            ..Default::default()
        }),
        NormalCriterion::Calibrated(CalibratedNormalCriterion {
            eps_rad: f64::NAN,
            ..Default::default()
        }),
        NormalCriterion::Calibrated(CalibratedNormalCriterion {
            noise_prior_shape: 0.0,
            ..Default::default()
        }),
        NormalCriterion::Paper(PaperNormalCriterion {
            threshold: 1.5,
            ..Default::default()
        }),
        NormalCriterion::Paper(PaperNormalCriterion {
            eps_x: -1.0,
            ..Default::default()
        }),
        NormalCriterion::Paper(PaperNormalCriterion {
            beta0: 0.0,
            ..Default::default()
        }),
        NormalCriterion::Paper(PaperNormalCriterion {
            kappa0: f64::INFINITY,
            ..Default::default()
        }),
    ];
    for c in bad {
        assert!(
            matches!(
                c.validate(),
                Err(EstimationError::OutOfRange { .. } | EstimationError::NonFinite { .. })
            ),
            "{c:?} accepted"
        );
    }
    assert!(NormalCriterion::paper().validate().is_ok());
    assert!(NormalCriterion::calibrated().validate().is_ok());
}

#[test]
fn touch_pattern_rejects_fewer_than_three_touches() {
    let p = TouchPattern {
        initial_touches: 2,
        ..Default::default()
    };
    assert!(matches!(
        p.validate(),
        Err(EstimationError::OutOfRange {
            what: "initial_touches",
            ..
        })
    ));
    let p = TouchPattern {
        max_touches: 3,
        initial_touches: 4,
        ..Default::default()
    };
    assert!(p.validate().is_err());
}

#[test]
fn missing_angle_fills_the_largest_gap() {
    let p = TouchPattern::default();
    let a = p.missing_angle(&[0.0, std::f64::consts::PI]);
    assert!((a - std::f64::consts::FRAC_PI_2).abs() < 1e-12, "{a}");
    let a = p.missing_angle(&[0.0, 0.5, 1.0]);
    // Largest gap is from 1.0 round to 2 pi.
    assert!(
        (a - (1.0 + (std::f64::consts::TAU - 1.0) / 2.0)).abs() < 1e-12,
        "{a}"
    );
}
