//! Robot model from URDF: foot Jacobians against central finite differences of the
//! forward kinematics, total mass and centre of mass against a link-by-link
//! computation, gravity torques against the gradient of the potential energy — for
//! the crate's quadruped and for a second, differently built one written here.
#![allow(non_snake_case, clippy::needless_range_loop)]

mod common;

use std::collections::HashMap;

use haptic_foothold::wbc::model::{NV, QUADRUPED_URDF, STANDARD_GRAVITY};
use haptic_foothold::wbc::{Leg, QuadrupedDescription, RobotModel};
use nalgebra::{Isometry3, SVector, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct Case {
    urdf: String,
    description: QuadrupedDescription,
}

fn cases() -> Vec<Case> {
    vec![
        Case {
            urdf: QUADRUPED_URDF.to_string(),
            description: QuadrupedDescription::default(),
        },
        Case {
            urdf: common::second_urdf(),
            description: common::second_description(),
        },
    ]
}

fn random_state(
    rng: &mut ChaCha8Rng,
    model: &RobotModel,
) -> (Vector3<f64>, UnitQuaternion<f64>, SVector<f64, 12>) {
    let p = Vector3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(0.2..0.8),
    );
    let R = UnitQuaternion::from_euler_angles(
        rng.random_range(-0.6..0.6),
        rng.random_range(-0.6..0.6),
        rng.random_range(-3.0..3.0),
    );
    let q = SVector::<f64, 12>::from_fn(|i, _| {
        let j = &model.leg(Leg::ALL[i / 3]).joints[i % 3];
        let lo = j.lower_rad.max(-2.0);
        let hi = j.upper_rad.min(2.0);
        rng.random_range(lo..hi)
    });
    (p, R, q)
}

fn angles_by_name(model: &RobotModel, q: &SVector<f64, 12>) -> HashMap<String, f64> {
    let mut m = HashMap::new();
    for leg in Leg::ALL {
        for k in 0..3 {
            m.insert(
                model.leg(leg).joints[k].name.clone(),
                q[3 * leg.index() + k],
            );
        }
    }
    m
}

#[test]
fn foot_jacobians_match_central_differences() {
    let h = 1e-6;
    for case in cases() {
        let model = RobotModel::from_urdf_str(&case.urdf, &case.description).unwrap();
        let mut data = model.make_data();
        let mut d2 = model.make_data();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..50 {
            let (p, R, q) = random_state(&mut rng, &model);
            model.update(&mut data, &p, &R, &q).unwrap();
            for leg in Leg::ALL {
                let Jf = model.foot_jacobian_floating(&data, leg);
                let mut Jfd = nalgebra::SMatrix::<f64, 3, NV>::zeros();
                for c in 0..NV {
                    let mut pos = [Vector3::zeros(); 2];
                    for (s, sign) in [1.0, -1.0].iter().enumerate() {
                        let (mut pp, mut RR, mut qq) = (p, R, q);
                        let d = sign * h;
                        if c < 3 {
                            pp[c] += d;
                        } else if c < 6 {
                            let mut w = Vector3::zeros();
                            w[c - 3] = d;
                            RR = UnitQuaternion::from_scaled_axis(w) * R;
                        } else {
                            qq[c - 6] += d;
                        }
                        model.update(&mut d2, &pp, &RR, &qq).unwrap();
                        pos[s] = *d2.foot_position(leg);
                    }
                    Jfd.set_column(c, &((pos[0] - pos[1]) / (2.0 * h)));
                }
                let err = (Jf - Jfd).amax();
                assert!(err < 1e-6, "{:?} floating Jacobian error {err:e}", leg);
                let leg_block = Jfd.fixed_view::<3, 3>(0, 6 + 3 * leg.index());
                let err_leg = (data.foot_jacobian(leg) - leg_block).amax();
                assert!(err_leg < 1e-6, "{:?} leg Jacobian error {err_leg:e}", leg);
                // Columns of other legs are zero.
                for other in Leg::ALL.iter().filter(|&&o| o != leg) {
                    assert!(Jfd.fixed_view::<3, 3>(0, 6 + 3 * other.index()).amax() < 1e-9);
                }
            }
        }
    }
}

#[test]
fn mass_com_and_feet_match_link_by_link_kinematics() {
    for case in cases() {
        let robot = urdf_rs::read_from_string(&case.urdf).unwrap();
        let model = RobotModel::from_urdf_str(&case.urdf, &case.description).unwrap();
        let mut data = model.make_data();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let m_links: f64 = robot.links.iter().map(|l| l.inertial.mass.value).sum();
        assert!(
            (model.total_mass() - m_links).abs() < 1e-12,
            "{} vs {m_links}",
            model.total_mass()
        );
        for _ in 0..50 {
            let (p, R, q) = random_state(&mut rng, &model);
            model.update(&mut data, &p, &R, &q).unwrap();
            let X_WB = Isometry3::from_parts(Translation3::from(p), R);
            let poses = common::link_poses(
                &robot,
                &case.description.base_link,
                &X_WB,
                &angles_by_name(&model, &q),
            );
            let (m, com) = common::mass_and_com(&robot, &poses);
            assert!((m - model.total_mass()).abs() < 1e-12);
            assert!(
                (data.com() - com).amax() < 1e-12,
                "COM {} vs {}",
                data.com(),
                com
            );
            for (leg, d) in Leg::ALL.iter().zip(case.description.legs.iter()) {
                let p_foot = poses[&d.foot_link].translation.vector;
                assert!((data.foot_position(*leg) - p_foot).amax() < 1e-12);
            }
        }
    }
}

#[test]
fn gravity_torques_are_the_gradient_of_the_potential_energy() {
    let h = 1e-6;
    for case in cases() {
        let robot = urdf_rs::read_from_string(&case.urdf).unwrap();
        let model = RobotModel::from_urdf_str(&case.urdf, &case.description).unwrap();
        let mut data = model.make_data();
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for _ in 0..30 {
            let (p, R, q) = random_state(&mut rng, &model);
            model.update(&mut data, &p, &R, &q).unwrap();
            let X_WB = Isometry3::from_parts(Translation3::from(p), R);
            let potential = |q: &SVector<f64, 12>| {
                let poses = common::link_poses(
                    &robot,
                    &case.description.base_link,
                    &X_WB,
                    &angles_by_name(&model, q),
                );
                let (m, com) = common::mass_and_com(&robot, &poses);
                m * STANDARD_GRAVITY * com.z
            };
            for leg in Leg::ALL {
                for k in 0..3 {
                    let j = 3 * leg.index() + k;
                    let (mut qp, mut qm) = (q, q);
                    qp[j] += h;
                    qm[j] -= h;
                    let dV = (potential(&qp) - potential(&qm)) / (2.0 * h);
                    let tau = data.gravity_torques(leg)[k];
                    assert!((tau - dV).abs() < 1e-6, "{leg:?} joint {k}: {tau} vs {dV}");
                }
            }
        }
    }
}

#[test]
fn own_quadruped_is_anymal_like_and_physically_consistent() {
    let robot = urdf_rs::read_from_string(QUADRUPED_URDF).unwrap();
    let model = RobotModel::quadruped().unwrap();
    assert!((model.total_mass() - 35.0).abs() < 1e-9);
    for l in &robot.links {
        let i = &l.inertial.inertia;
        let I = nalgebra::Matrix3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        );
        let e = I.symmetric_eigenvalues();
        assert!(e.min() > 0.0, "{}: not positive definite", l.name);
        let (a, b, c) = (e[0], e[1], e[2]);
        assert!(
            a + b >= c && a + c >= b && b + c >= a,
            "{}: triangle inequality",
            l.name
        );
    }
    for leg in Leg::ALL {
        let lm = model.leg(leg);
        assert_eq!(lm.foot_radius, Some(0.03));
        for j in &lm.joints {
            assert_eq!(j.effort_limit, 80.0);
            assert!(j.velocity_limit > 0.0 && j.lower_rad < j.upper_rad);
        }
    }
    // Nominal stance: the trunk about 0.48 m above the feet, feet below the hips.
    let mut data = model.make_data();
    let q = SVector::<f64, 12>::from_column_slice(&[
        0.0, 0.6, -1.2, 0.0, 0.6, -1.2, 0.0, -0.6, 1.2, 0.0, -0.6, 1.2,
    ]);
    model
        .update(
            &mut data,
            &Vector3::new(0.0, 0.0, 0.5),
            &UnitQuaternion::identity(),
            &q,
        )
        .unwrap();
    for leg in Leg::ALL {
        let p = data.foot_position(leg);
        assert!(
            (p.z - (0.5 - 0.58 * 0.6f64.cos())).abs() < 1e-9,
            "{leg:?} foot height {}",
            p.z
        );
        assert!(p.x.abs() > 0.25 && p.x.abs() < 0.45 && p.y.abs() > 0.15 && p.y.abs() < 0.3);
    }
    // Gravity torques at the nominal stance are moderate (well within 80 N m).
    for leg in Leg::ALL {
        assert!(data.gravity_torques(leg).amax() < 10.0);
    }
}

#[test]
fn descriptions_round_trip_through_serde() {
    let d = common::second_description();
    let json = serde_json::to_string(&d).unwrap();
    let back: QuadrupedDescription = serde_json::from_str(&json).unwrap();
    assert_eq!(d, back);
}
