//! A malformed URDF, a missing foot link or joint, a leg that is not a chain of 3
//! revolute joints, a joint without limits: a typed error that names the element.

mod common;

use haptic_foothold::wbc::model::QUADRUPED_URDF;
use haptic_foothold::wbc::{Leg, QuadrupedDescription, RobotModel, WbcError};

fn load(urdf: &str) -> Result<RobotModel, WbcError> {
    RobotModel::from_urdf_str(urdf, &QuadrupedDescription::default())
}

#[test]
fn both_quadrupeds_load() {
    assert!(load(QUADRUPED_URDF).is_ok());
    let m =
        RobotModel::from_urdf_str(&common::second_urdf(), &common::second_description()).unwrap();
    // Massless root, inertia link folded into the base body.
    assert_eq!(m.base_inertia().mass, 9.5);
    assert_eq!(m.base_link(), "trunk_inertia");
}

#[test]
fn malformed_xml_is_reported() {
    let e = load("<robot name=\"x\"><link name=\"a\"></robot>").unwrap_err();
    assert!(matches!(e, WbcError::MalformedUrdf { .. }), "{e:?}");
    let e = load("not xml at all").unwrap_err();
    assert!(matches!(e, WbcError::MalformedUrdf { .. }), "{e:?}");
}

#[test]
fn missing_foot_link_names_it() {
    let mut d = QuadrupedDescription::default();
    d.legs[2].foot_link = "LH_TOE".to_string();
    let e = RobotModel::from_urdf_str(QUADRUPED_URDF, &d).unwrap_err();
    assert_eq!(
        e,
        WbcError::MissingFootLink {
            leg: Leg::LeftHind,
            link: "LH_TOE".to_string()
        }
    );
}

#[test]
fn missing_joint_names_it() {
    let mut d = QuadrupedDescription::default();
    d.legs[1].joints[1] = "RF_HIP_PITCH".to_string();
    let e = RobotModel::from_urdf_str(QUADRUPED_URDF, &d).unwrap_err();
    assert_eq!(
        e,
        WbcError::MissingJoint {
            leg: Leg::RightFront,
            joint: "RF_HIP_PITCH".to_string()
        }
    );
}

#[test]
fn missing_base_link_names_it() {
    let d = QuadrupedDescription {
        base_link: "trunk".to_string(),
        ..Default::default()
    };
    let e = RobotModel::from_urdf_str(QUADRUPED_URDF, &d).unwrap_err();
    assert_eq!(
        e,
        WbcError::MissingLink {
            link: "trunk".to_string()
        }
    );
}

#[test]
fn prismatic_joint_in_a_leg_is_rejected() {
    let urdf = QUADRUPED_URDF.replacen(
        "<joint name=\"RH_KFE\" type=\"revolute\">",
        "<joint name=\"RH_KFE\" type=\"prismatic\">",
        1,
    );
    let e = load(&urdf).unwrap_err();
    assert_eq!(
        e,
        WbcError::NotRevolute {
            leg: Leg::RightHind,
            joint: "RH_KFE".to_string(),
            joint_type: "prismatic".to_string()
        }
    );
}

#[test]
fn chain_of_wrong_length_is_rejected() {
    // The foot fixed joint becomes a fourth revolute joint.
    let urdf = QUADRUPED_URDF.replacen(
        "<joint name=\"LF_FOOT_FIXED\" type=\"fixed\">",
        "<joint name=\"LF_FOOT_FIXED\" type=\"revolute\"><axis xyz=\"0 1 0\"/><limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"1\"/>",
        1,
    );
    let e = load(&urdf).unwrap_err();
    match e {
        WbcError::NotThreeJointChain { leg, found, .. } => {
            assert_eq!(leg, Leg::LeftFront);
            assert_eq!(found, vec!["LF_HAA", "LF_HFE", "LF_KFE", "LF_FOOT_FIXED"]);
        }
        other => panic!("{other:?}"),
    }
    // A leg whose foot hangs off the thigh: only 2 joints between base and foot.
    let urdf = QUADRUPED_URDF.replacen(
        "<parent link=\"LH_SHANK\"/>\n    <child link=\"LH_FOOT\"/>",
        "<parent link=\"LH_THIGH\"/>\n    <child link=\"LH_FOOT\"/>",
        1,
    );
    assert_ne!(urdf, QUADRUPED_URDF);
    let e = load(&urdf).unwrap_err();
    match e {
        WbcError::NotThreeJointChain { leg, found, .. } => {
            assert_eq!(leg, Leg::LeftHind);
            assert_eq!(found, vec!["LH_HAA", "LH_HFE"]);
        }
        other => panic!("{other:?}"),
    }
    // Joints listed in the wrong order.
    let mut d = QuadrupedDescription::default();
    d.legs[0].joints.swap(0, 1);
    let e = RobotModel::from_urdf_str(QUADRUPED_URDF, &d).unwrap_err();
    assert!(
        matches!(
            e,
            WbcError::NotThreeJointChain {
                leg: Leg::LeftFront,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn joint_without_limits_is_rejected() {
    let urdf = QUADRUPED_URDF.replacen(
        "<limit lower=\"-1.6\" upper=\"1.6\" effort=\"80\" velocity=\"12\"/>",
        "",
        1,
    );
    let e = load(&urdf).unwrap_err();
    assert!(
        matches!(&e, WbcError::MissingLimits { joint, .. } if joint == "LF_HFE"),
        "{e:?}"
    );
    let urdf = QUADRUPED_URDF.replacen("effort=\"80\"", "effort=\"0\"", 1);
    let e = load(&urdf).unwrap_err();
    assert!(
        matches!(&e, WbcError::MissingLimits { joint, .. } if joint == "LF_HAA"),
        "{e:?}"
    );
}

#[test]
fn unassigned_movable_joint_is_rejected() {
    let urdf = QUADRUPED_URDF.replacen(
        "</robot>",
        "<link name=\"head\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link>\
         <joint name=\"neck\" type=\"revolute\"><parent link=\"base\"/><child link=\"head\"/><axis xyz=\"0 0 1\"/>\
         <limit lower=\"-1\" upper=\"1\" effort=\"5\" velocity=\"1\"/></joint></robot>",
        1,
    );
    let e = load(&urdf).unwrap_err();
    assert_eq!(
        e,
        WbcError::UnassignedJoint {
            joint: "neck".to_string()
        }
    );
}

#[test]
fn bad_inertial_is_rejected() {
    let urdf = QUADRUPED_URDF.replacen("<mass value=\"1.6\"/>", "<mass value=\"-1.6\"/>", 1);
    let e = load(&urdf).unwrap_err();
    assert!(
        matches!(&e, WbcError::InvalidInertial { link, .. } if link == "LF_HIP"),
        "{e:?}"
    );
    let urdf = QUADRUPED_URDF.replacen("ixx=\"0.002187\"", "ixx=\"-0.002187\"", 1);
    let e = load(&urdf).unwrap_err();
    assert!(
        matches!(&e, WbcError::InvalidInertial { link, .. } if link == "LF_HIP"),
        "{e:?}"
    );
    let urdf = QUADRUPED_URDF.replacen("<mass value=\"1.6\"/>", "<mass value=\"NaN\"/>", 1);
    let e = load(&urdf).unwrap_err();
    assert!(
        matches!(&e, WbcError::NonFiniteUrdf { element } if element == "LF_HIP")
            || matches!(e, WbcError::MalformedUrdf { .. }),
        "{e:?}"
    );
}

#[test]
fn joint_to_unknown_link_and_two_roots_are_rejected() {
    let urdf =
        QUADRUPED_URDF.replacen("<parent link=\"LF_HIP\"/>", "<parent link=\"LF_HIPP\"/>", 1);
    let e = load(&urdf).unwrap_err();
    assert_eq!(
        e,
        WbcError::MissingLink {
            link: "LF_HIPP".to_string()
        }
    );
    let urdf = QUADRUPED_URDF.replacen("</robot>", "<link name=\"floating_junk\"/></robot>", 1);
    let e = load(&urdf).unwrap_err();
    assert!(matches!(e, WbcError::NotATree { .. }), "{e:?}");
}

#[test]
fn non_finite_state_is_rejected_and_data_unchanged() {
    let model = load(QUADRUPED_URDF).unwrap();
    let mut data = model.make_data();
    let q = nalgebra::SVector::<f64, 12>::repeat(0.3);
    model
        .update(
            &mut data,
            &nalgebra::Vector3::new(0.0, 0.0, 0.5),
            &nalgebra::UnitQuaternion::identity(),
            &q,
        )
        .unwrap();
    let before = data.clone();
    let mut bad = q;
    bad[4] = f64::NAN;
    let e = model
        .update(
            &mut data,
            &nalgebra::Vector3::new(0.0, 0.0, 0.5),
            &nalgebra::UnitQuaternion::identity(),
            &bad,
        )
        .unwrap_err();
    assert!(matches!(e, WbcError::NonFinite { .. }));
    assert_eq!(data, before);
}
