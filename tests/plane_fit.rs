//! Plane fit: exact recovery, equivariance, and the errors of bad contact sets.

use haptic_foothold::estimation::{
    Classification, EstimationError, PlaneFitSettings, fit_plane, synthetic::slope_normal,
};
use nalgebra::{Rotation3, Unit, Vector3};
use proptest::prelude::*;

/// `k` points on the plane through `origin` with normal `n`, spread over a disc of
/// radius `r` at irregular angles.
fn plane_points(
    n: &Unit<Vector3<f64>>,
    origin: &Vector3<f64>,
    r: f64,
    k: usize,
) -> Vec<Vector3<f64>> {
    let frame = haptic_foothold::estimation::surface_frame(n);
    (0..k)
        .map(|i| {
            let a = 2.0 * std::f64::consts::PI * (i as f64 + 0.3 * (i as f64).sin()) / k as f64;
            let rr = r * (0.6 + 0.4 * ((i * 7 % 5) as f64) / 4.0);
            origin + frame * Vector3::new(rr * a.cos(), rr * a.sin(), 0.0)
        })
        .collect()
}

fn unit_vector() -> impl Strategy<Value = Unit<Vector3<f64>>> {
    (-1.0f64..1.0, 0.0f64..std::f64::consts::TAU).prop_map(|(z, phi)| {
        let s = (1.0 - z * z).sqrt();
        Unit::new_normalize(Vector3::new(s * phi.cos(), s * phi.sin(), z))
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn noise_free_plane_of_any_orientation_is_recovered(
        n in unit_vector(),
        origin in prop::array::uniform3(-10.0f64..10.0),
        r in 0.01f64..0.5,
        k in 3usize..17,
    ) {
        let origin = Vector3::from(origin);
        let pts = plane_points(&n, &origin, r, k);
        let fit = fit_plane(&pts, &n, &PlaneFitSettings::default()).unwrap();
        prop_assert!((fit.normal_W.into_inner() - n.into_inner()).norm() < 1e-9,
            "normal {:?} vs {:?}", fit.normal_W, n);
        prop_assert!(fit.classification.is_planar());
        prop_assert!(fit.rms_residual() < 1e-9);
    }

    #[test]
    fn estimate_is_equivariant_under_rigid_motions(
        axis in unit_vector(),
        angle in -3.1f64..3.1,
        shift in prop::array::uniform3(-5.0f64..5.0),
        noise in prop::collection::vec(prop::array::uniform3(-1e-3f64..1e-3), 6),
        slope in 0.0f64..0.5,
        azimuth in 0.0f64..std::f64::consts::TAU,
    ) {
        let n = slope_normal(slope, azimuth);
        let pts: Vec<_> = plane_points(&n, &Vector3::zeros(), 0.04, 6)
            .into_iter()
            .zip(noise.iter())
            .map(|(p, e)| p + Vector3::from(*e))
            .collect();
        let settings = PlaneFitSettings { nonplanar_false_alarm: 1e-300, ..Default::default() };
        let fit = fit_plane(&pts, &Vector3::z(), &settings).unwrap();
        let rot = Rotation3::from_axis_angle(&axis, angle);
        let t = Vector3::from(shift);
        let moved: Vec<_> = pts.iter().map(|p| rot * p + t).collect();
        let fit2 = fit_plane(&moved, &(rot * Vector3::z()), &settings).unwrap();
        let expected = rot * fit.normal_W.into_inner();
        prop_assert!((fit2.normal_W.into_inner() - expected).norm() < 1e-9);
        prop_assert!((fit2.centroid_W - (rot * fit.centroid_W + t)).norm() < 1e-9);
        prop_assert!((fit2.rms_residual() - fit.rms_residual()).abs() < 1e-12);
    }
}

#[test]
fn normal_points_toward_the_robot() {
    let n = slope_normal(0.3, 1.0);
    let pts = plane_points(&n, &Vector3::zeros(), 0.05, 5);
    let up = fit_plane(&pts, &Vector3::z(), &PlaneFitSettings::default()).unwrap();
    assert!(up.normal_W.z > 0.0);
    let down = fit_plane(&pts, &-Vector3::z(), &PlaneFitSettings::default()).unwrap();
    assert!(down.normal_W.z < 0.0);
}

#[test]
fn collinear_contacts_are_an_error() {
    let pts: Vec<_> = (0..5)
        .map(|i| Vector3::new(0.01 * i as f64, 0.02 * i as f64, 0.1))
        .collect();
    match fit_plane(&pts, &Vector3::z(), &PlaneFitSettings::default()) {
        Err(EstimationError::Collinear {
            spread_ratio,
            min_ratio,
        }) => {
            assert!(spread_ratio < min_ratio);
        }
        other => panic!("expected Collinear, got {other:?}"),
    }
    // Nearly collinear (a 0.1 mm bulge over 8 cm) is still collinear.
    let mut near = pts.clone();
    near[2].x += 1e-4;
    assert!(matches!(
        fit_plane(&near, &Vector3::z(), &PlaneFitSettings::default()),
        Err(EstimationError::Collinear { .. })
    ));
}

#[test]
fn duplicate_contacts_are_an_error() {
    let mut pts = plane_points(&Vector3::z_axis(), &Vector3::zeros(), 0.04, 4);
    pts.push(pts[1] + Vector3::new(1e-6, 0.0, 0.0));
    match fit_plane(&pts, &Vector3::z(), &PlaneFitSettings::default()) {
        Err(EstimationError::DuplicateContacts {
            first,
            second,
            distance_m,
            ..
        }) => {
            assert_eq!((first, second), (1, 4));
            assert!(distance_m < 1e-5);
        }
        other => panic!("expected DuplicateContacts, got {other:?}"),
    }
}

#[test]
fn non_finite_contacts_are_an_error() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut pts = plane_points(&Vector3::z_axis(), &Vector3::zeros(), 0.04, 4);
        pts[2].y = bad;
        assert!(matches!(
            fit_plane(&pts, &Vector3::z(), &PlaneFitSettings::default()),
            Err(EstimationError::NonFinite { .. })
        ));
    }
}

#[test]
fn fewer_than_three_contacts_are_an_error() {
    let pts = plane_points(&Vector3::z_axis(), &Vector3::zeros(), 0.04, 2);
    assert_eq!(
        fit_plane(&pts, &Vector3::z(), &PlaneFitSettings::default()),
        Err(EstimationError::TooFewContacts {
            count: 2,
            required: 3
        })
    );
}

#[test]
fn an_edge_between_two_slopes_is_non_planar() {
    // Half the touches on a 0.3 rad slope, half on flat ground: a ridge through p*.
    let n = slope_normal(0.3, 0.0);
    let pts: Vec<_> = (0..8)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 8.0 + 0.2;
            let (x, y) = (0.04 * a.cos(), 0.04 * a.sin());
            let z = if x > 0.0 {
                -(n.x * x + n.y * y) / n.z
            } else {
                0.0
            };
            Vector3::new(x, y, z)
        })
        .collect();
    let fit = fit_plane(&pts, &Vector3::z(), &PlaneFitSettings::default()).unwrap();
    match fit.classification {
        Classification::NonPlanar {
            rms_residual_m,
            p_value,
        } => {
            assert!(rms_residual_m > 1e-3 && p_value < 1e-3);
        }
        other => panic!("expected NonPlanar, got {other:?}"),
    }
}

#[test]
fn bad_settings_are_rejected() {
    let pts = plane_points(&Vector3::z_axis(), &Vector3::zeros(), 0.04, 4);
    for s in [
        PlaneFitSettings {
            min_separation_m: -1.0,
            ..Default::default()
        },
        PlaneFitSettings {
            min_spread_ratio: 2.0,
            ..Default::default()
        },
        PlaneFitSettings {
            contact_noise_sigma_m: f64::NAN,
            ..Default::default()
        },
        PlaneFitSettings {
            nonplanar_false_alarm: 0.0,
            ..Default::default()
        },
    ] {
        assert!(matches!(
            fit_plane(&pts, &Vector3::z(), &s),
            Err(EstimationError::OutOfRange { .. } | EstimationError::NonFinite { .. })
        ));
    }
}
