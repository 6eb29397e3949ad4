//! The friction cone: validation, membership, margin, and the shrunk cone's safety.

use haptic_foothold::estimation::{EstimationError, FrictionCone, surface_frame};
use nalgebra::{Rotation3, Unit, Vector3};
use proptest::prelude::*;

fn unit_vector() -> impl Strategy<Value = Unit<Vector3<f64>>> {
    (-1.0f64..1.0, 0.0f64..std::f64::consts::TAU).prop_map(|(z, phi)| {
        let s = (1.0 - z * z).sqrt();
        Unit::new_normalize(Vector3::new(s * phi.cos(), s * phi.sin(), z))
    })
}

/// A force at angle `theta` from `n`, azimuth `phi` about it, magnitude `mag`.
fn force_at(n: &Unit<Vector3<f64>>, theta: f64, phi: f64, mag: f64) -> Vector3<f64> {
    surface_frame(n)
        * Vector3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        )
        * mag
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20000))]

    #[test]
    fn membership_matches_the_half_angle(
        n in unit_vector(), mu in 0.05f64..2.0, frac in 0.0f64..2.0, phi in 0.0f64..std::f64::consts::TAU, mag in 0.1f64..1000.0,
    ) {
        let cone = FrictionCone::exact(n.into_inner(), mu).unwrap();
        let theta = frac * mu.atan();
        let f = force_at(&n, theta, phi, mag);
        let margin = cone.margin(&f);
        if frac < 0.999 {
            prop_assert!(cone.is_inside(&f, 0.0) && margin > 0.0);
        } else if frac > 1.001 {
            prop_assert!(!cone.is_inside(&f, 0.0) && margin < 0.0);
        }
        // The margin is mu f_n - |f_t| exactly.
        let expected = mu * mag * theta.cos() - mag * theta.sin();
        prop_assert!((margin - expected).abs() < 1e-9 * mag);
    }

    #[test]
    fn shrunk_cone_is_inside_every_cone_it_may_be(
        n in unit_vector(), mu in 0.2f64..1.0, delta_frac in 0.0f64..0.95,
        theta_frac in 0.0f64..=1.0, phi in 0.0f64..std::f64::consts::TAU, mag in 0.1f64..1000.0,
        tilt_frac in 0.0f64..=1.0, tilt_dir in 0.0f64..std::f64::consts::TAU, mu_extra in 0.0f64..0.5,
    ) {
        let delta = delta_frac * mu.atan();
        let cone = FrictionCone::new(n.into_inner(), mu, delta).unwrap();
        let shrunk = cone.shrunk_mu().unwrap();
        prop_assert!(shrunk <= mu && shrunk >= 0.0);
        // A force on or inside the shrunk cone...
        let f = force_at(&n, theta_frac * shrunk.atan(), phi, mag);
        // ...and a true normal within delta of the estimate (boundary included).
        let frame = surface_frame(&n);
        let axis = frame * Vector3::new(tilt_dir.cos(), tilt_dir.sin(), 0.0);
        let n_true = Rotation3::from_axis_angle(&Unit::new_normalize(axis), tilt_frac * delta) * n.into_inner();
        if tilt_frac < 0.999 {
            prop_assert!(cone.covers_normal(&n_true).unwrap());
        }
        let truth = FrictionCone::exact(n_true, mu + mu_extra).unwrap();
        prop_assert!(truth.margin(&f) >= -1e-9 * mag, "margin {}", truth.margin(&f));
    }
}

#[test]
fn constructor_rejects_bad_numbers() {
    let n = Vector3::z();
    assert!(matches!(
        FrictionCone::new(n, -0.1, 0.0),
        Err(EstimationError::OutOfRange { what: "mu", .. })
    ));
    assert!(matches!(
        FrictionCone::new(n, f64::NAN, 0.0),
        Err(EstimationError::NonFinite { .. })
    ));
    assert!(matches!(
        FrictionCone::new(n, 0.5, -0.01),
        Err(EstimationError::OutOfRange { .. })
    ));
    assert!(matches!(
        FrictionCone::new(n, 0.5, 2.0),
        Err(EstimationError::OutOfRange { .. })
    ));
    assert!(matches!(
        FrictionCone::new(Vector3::zeros(), 0.5, 0.0),
        Err(EstimationError::OutOfRange { .. })
    ));
    assert!(matches!(
        FrictionCone::new(Vector3::new(f64::INFINITY, 0.0, 1.0), 0.5, 0.0),
        Err(EstimationError::NonFinite { .. })
    ));
    // A normal of any length is normalised.
    let c = FrictionCone::new(Vector3::new(0.0, 0.0, 7.0), 0.5, 0.0).unwrap();
    assert!((c.normal().into_inner() - Vector3::z()).norm() < 1e-15);
}

#[test]
fn too_uncertain_a_normal_has_no_shrunk_cone() {
    let c = FrictionCone::new(Vector3::z(), 0.2, 0.25).unwrap();
    assert!(matches!(
        c.shrunk_mu(),
        Err(EstimationError::ConeTooUncertain { .. })
    ));
    let c = FrictionCone::new(Vector3::z(), 0.5, 0.1).unwrap();
    assert!((c.shrunk_mu().unwrap() - (0.5f64.atan() - 0.1).tan()).abs() < 1e-15);
}

#[test]
fn forces_into_the_surface_and_nan_are_outside() {
    let c = FrictionCone::exact(Vector3::z(), 0.8).unwrap();
    assert!(!c.is_inside(&Vector3::new(0.0, 0.0, -1.0), 1e-9));
    assert!(!c.is_inside(&Vector3::new(f64::NAN, 0.0, 1.0), 1.0));
    assert!(c.is_inside(&Vector3::zeros(), 0.0));
}

#[test]
fn surface_frame_is_a_rotation_with_the_normal_as_z() {
    for n in [
        Vector3::x(),
        Vector3::y(),
        Vector3::z(),
        -Vector3::z(),
        Vector3::new(0.3, -0.2, 0.9),
    ] {
        let n = Unit::new_normalize(n);
        let r = surface_frame(&n);
        let m = r.matrix();
        assert!((m.transpose() * m - nalgebra::Matrix3::identity()).norm() < 1e-12);
        assert!((m.determinant() - 1.0).abs() < 1e-12);
        assert!((m.column(2) - n.into_inner()).norm() < 1e-12);
    }
}
