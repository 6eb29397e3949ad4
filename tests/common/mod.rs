//! Shared fixtures of the wbc tests: an independent link-level forward kinematics of a
//! URDF (no body folding), a second quadruped URDF, and stance-problem generators.
#![allow(dead_code, non_snake_case, clippy::needless_range_loop)]

use std::collections::HashMap;

use haptic_foothold::FrictionCone;
use haptic_foothold::wbc::{Leg, StanceContact};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3, Vector6};

/// World poses of every link of `robot`, computed link by link from the URDF, with the
/// base link at `X_WB` and joint angles by joint name (missing ones are zero).
pub fn link_poses(
    robot: &urdf_rs::Robot,
    base_link: &str,
    X_WB: &Isometry3<f64>,
    angles: &HashMap<String, f64>,
) -> HashMap<String, Isometry3<f64>> {
    let child_of: HashMap<&str, &urdf_rs::Joint> = robot
        .joints
        .iter()
        .map(|j| (j.child.link.as_str(), j))
        .collect();
    let root = robot
        .links
        .iter()
        .find(|l| !child_of.contains_key(l.name.as_str()))
        .unwrap()
        .name
        .clone();
    let mut X_R: HashMap<String, Isometry3<f64>> = HashMap::new();
    X_R.insert(root.clone(), Isometry3::identity());
    let mut changed = true;
    while changed {
        changed = false;
        for j in &robot.joints {
            if X_R.contains_key(&j.child.link) {
                continue;
            }
            if let Some(Xp) = X_R.get(&j.parent.link).copied() {
                let [x, y, z] = j.origin.xyz.0;
                let [r, p, w] = j.origin.rpy.0;
                let origin = Isometry3::from_parts(
                    Translation3::new(x, y, z),
                    UnitQuaternion::from_euler_angles(r, p, w),
                );
                let q = angles.get(&j.name).copied().unwrap_or(0.0);
                let motion = match j.joint_type {
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                        let axis = Unit::new_normalize(Vector3::from(j.axis.xyz.0));
                        Isometry3::from_parts(
                            Translation3::identity(),
                            UnitQuaternion::from_axis_angle(&axis, q),
                        )
                    }
                    _ => Isometry3::identity(),
                };
                X_R.insert(j.child.link.clone(), Xp * origin * motion);
                changed = true;
            }
        }
    }
    let X_WR = X_WB * X_R[base_link].inverse();
    X_R.into_iter().map(|(k, v)| (k, X_WR * v)).collect()
}

/// Total mass and world COM of `robot`, link by link.
pub fn mass_and_com(
    robot: &urdf_rs::Robot,
    poses: &HashMap<String, Isometry3<f64>>,
) -> (f64, Vector3<f64>) {
    let mut m = 0.0;
    let mut mc = Vector3::zeros();
    for l in &robot.links {
        let mi = l.inertial.mass.value;
        let [x, y, z] = l.inertial.origin.xyz.0;
        let c = poses[&l.name] * nalgebra::Point3::new(x, y, z);
        m += mi;
        mc += c.coords * mi;
    }
    (m, mc / m)
}

/// A differently sized quadruped written the way published descriptions are: a
/// massless root link `trunk_root` with a fixed inertia link, fixed foot adapters, a
/// continuous knee on one leg, negative and tilted joint axes, joint origins with rpy,
/// meshes that do not exist, and names of its own.
pub const SECOND_URDF: &str = r#"<?xml version="1.0"?>
<robot name="second">
  <link name="trunk_root"/>
  <link name="trunk_inertia">
    <inertial><origin xyz="0.02 -0.01 0.03" rpy="0.1 0.2 0.3"/><mass value="9.5"/>
      <inertia ixx="0.05" ixy="0.002" ixz="-0.001" iyy="0.12" iyz="0.0005" izz="0.14"/></inertial>
    <visual><geometry><mesh filename="package://nowhere/trunk.dae"/></geometry></visual>
  </link>
  <joint name="root_to_inertia" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/><parent link="trunk_root"/><child link="trunk_inertia"/>
  </joint>
  LEGS
</robot>"#;

const SECOND_LEG: &str = r#"
  <link name="P_hip"><inertial><origin xyz="0.01 0.02 0"/><mass value="0.7"/>
    <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.0009" iyz="0" izz="0.0007"/></inertial></link>
  <link name="P_upper"><inertial><origin xyz="0.005 0 -0.07" rpy="0 0.2 0"/><mass value="0.9"/>
    <inertia ixx="0.003" ixy="0.0001" ixz="0" iyy="0.0031" iyz="0" izz="0.0004"/></inertial></link>
  <link name="P_lower"><inertial><origin xyz="0 0.003 -0.09"/><mass value="0.25"/>
    <inertia ixx="0.0012" ixy="0" ixz="0" iyy="0.0012" iyz="0" izz="0.00003"/></inertial></link>
  <link name="P_adapter"><inertial><origin xyz="0 0 -0.01"/><mass value="0.05"/>
    <inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.00001" iyz="0" izz="0.00001"/></inertial></link>
  <link name="P_toe"><collision><geometry><sphere radius="0.02"/></geometry></collision></link>
  <joint name="P_abad" type="revolute">
    <origin xyz="SX SY 0.01" rpy="0 0 0.05"/><parent link="trunk_root"/><child link="P_hip"/>
    <axis xyz="1 0 0"/><limit lower="-0.8" upper="0.8" effort="30" velocity="20"/>
  </joint>
  <joint name="P_hip_pitch" type="revolute">
    <origin xyz="0 HY 0" rpy="0.05 0 0"/><parent link="P_hip"/><child link="P_upper"/>
    <axis xyz="0 -1 0"/><limit lower="-2" upper="2" effort="30" velocity="20"/>
  </joint>
  <joint name="P_knee" type="KNEETYPE">
    <origin xyz="0.01 0 -0.18"/><parent link="P_upper"/><child link="P_lower"/>
    <axis xyz="0 0.995 0.0998"/><limit lower="-2.5" upper="2.5" effort="35" velocity="20"/>
  </joint>
  <joint name="P_adapter_joint" type="fixed">
    <origin xyz="0 0 -0.2" rpy="0 0.3 0"/><parent link="P_lower"/><child link="P_adapter"/>
  </joint>
  <joint name="P_toe_joint" type="fixed">
    <origin xyz="0.005 0 -0.02"/><parent link="P_adapter"/><child link="P_toe"/>
  </joint>
"#;

/// The second URDF text.
pub fn second_urdf() -> String {
    let mut legs = String::new();
    for (p, sx, sy, knee) in [
        ("fl", 0.19, 0.07, "revolute"),
        ("fr", 0.19, -0.07, "continuous"),
        ("hl", -0.19, 0.07, "revolute"),
        ("hr", -0.19, -0.07, "revolute"),
    ] {
        let hy = if sy > 0.0 { 0.06 } else { -0.06 };
        legs.push_str(
            &SECOND_LEG
                .replace("P_", &format!("{p}_"))
                .replace("SX", &sx.to_string())
                .replace("SY", &sy.to_string())
                .replace("HY", &hy.to_string())
                .replace("KNEETYPE", knee),
        );
    }
    SECOND_URDF.replace("LEGS", &legs)
}

/// The description of the second URDF.
pub fn second_description() -> haptic_foothold::wbc::QuadrupedDescription {
    let leg = |p: &str| haptic_foothold::wbc::LegDescription {
        foot_link: format!("{p}_toe"),
        joints: [
            format!("{p}_abad"),
            format!("{p}_hip_pitch"),
            format!("{p}_knee"),
        ],
    };
    haptic_foothold::wbc::QuadrupedDescription {
        base_link: "trunk_inertia".to_string(),
        legs: [leg("fl"), leg("fr"), leg("hl"), leg("hr")],
    }
}

/// A unit normal tilted by `tilt` rad from vertical toward azimuth `azimuth` rad.
pub fn tilted_normal(tilt: f64, azimuth: f64) -> Vector3<f64> {
    Vector3::new(
        tilt.sin() * azimuth.cos(),
        tilt.sin() * azimuth.sin(),
        tilt.cos(),
    )
}

/// A unit vector at angle `angle` from `n`, toward azimuth `phi` in `n`'s surface frame.
pub fn rotate_away(cone: &FrictionCone, angle: f64, phi: f64) -> Vector3<f64> {
    let R = cone.frame();
    let t1 = R.matrix().column(0).into_owned();
    let t2 = R.matrix().column(1).into_owned();
    let n = cone.normal().into_inner();
    n * angle.cos() + (t1 * phi.cos() + t2 * phi.sin()) * angle.sin()
}

/// Nominal foot positions relative to the COM (m) of a standing quadruped.
pub fn nominal_foot(leg: Leg) -> Vector3<f64> {
    match leg {
        Leg::LeftFront => Vector3::new(0.33, 0.2, -0.47),
        Leg::RightFront => Vector3::new(0.33, -0.2, -0.47),
        Leg::LeftHind => Vector3::new(-0.33, 0.2, -0.47),
        Leg::RightHind => Vector3::new(-0.33, -0.2, -0.47),
    }
}

/// Wrench `[sum f; sum r x f]` of forces at points relative to `p_WCom`.
pub fn wrench_of(
    contacts: &[Option<StanceContact>; 4],
    f: &[Vector3<f64>; 4],
    p_WCom: &Vector3<f64>,
) -> Vector6<f64> {
    let mut w = Vector6::zeros();
    for i in 0..4 {
        if let Some(c) = &contacts[i] {
            let r = c.p_WF - p_WCom;
            let t = r.cross(&f[i]);
            for k in 0..3 {
                w[k] += f[i][k];
                w[3 + k] += t[k];
            }
        }
    }
    w
}

/// One random stance instance: feet on wedges, cones, and the COM at the origin.
#[derive(Debug, Clone)]
pub struct Instance {
    /// Stance contacts (one `None` for a 3-foot instance).
    pub contacts: [Option<StanceContact>; 4],
    /// Centre of mass, m.
    pub p_WCom: Vector3<f64>,
}

/// Per-foot random parameters: (tilt rad, azimuth rad, mu, dx, dy, dz m).
pub type FootParams = (f64, f64, f64, f64, f64, f64);

/// Builds an instance from per-foot parameters, an optional swing leg, and a cone
/// angle-error bound fraction (delta = frac * atan(mu)).
pub fn instance(feet: &[FootParams; 4], swing: Option<usize>, delta_frac: f64) -> Instance {
    let mut contacts = [None; 4];
    for (i, leg) in Leg::ALL.iter().enumerate() {
        if swing == Some(i) {
            continue;
        }
        let (tilt, az, mu, dx, dy, dz) = feet[i];
        let n = tilted_normal(tilt, az);
        let delta = delta_frac * mu.atan();
        let cone = FrictionCone::new(n, mu, delta).unwrap();
        contacts[i] = Some(StanceContact {
            p_WF: nominal_foot(*leg) + Vector3::new(dx, dy, dz),
            cone,
        });
    }
    Instance {
        contacts,
        p_WCom: Vector3::zeros(),
    }
}

/// A force inside `cone` (with coefficient `mu`): normal part `f_n`, tangential part
/// `rho * mu * f_n` toward azimuth `phi`.
pub fn force_in_cone(cone: &FrictionCone, mu: f64, f_n: f64, rho: f64, phi: f64) -> Vector3<f64> {
    let R = cone.frame();
    let t1 = R.matrix().column(0).into_owned();
    let t2 = R.matrix().column(1).into_owned();
    (cone.normal().into_inner() + (t1 * phi.cos() + t2 * phi.sin()) * (rho * mu)) * f_n
}

/// The proptest strategy of one foot's parameters: wedge tilt up to 0.5 rad in any
/// direction, mu in [0.2, 1.0], position offsets up to 5 cm.
pub fn foot_strategy() -> impl proptest::strategy::Strategy<Value = FootParams> {
    use std::f64::consts::TAU;
    (
        0.0..=0.5f64,
        0.0..TAU,
        0.2..=1.0f64,
        -0.05..0.05f64,
        -0.05..0.05f64,
        -0.05..0.05f64,
    )
}

/// The proptest strategy of a wrench: horizontal forces up to 150 N, vertical 0 to
/// 700 N, torques up to 60 N m.
pub fn wrench_strategy() -> impl proptest::strategy::Strategy<Value = Vector6<f64>> {
    use proptest::prelude::*;
    (
        -150.0..150.0f64,
        -150.0..150.0f64,
        0.0..700.0f64,
        -60.0..60.0f64,
        -60.0..60.0f64,
        -60.0..60.0f64,
    )
        .prop_map(|(a, b, c, d, e, f)| Vector6::new(a, b, c, d, e, f))
}

/// One seeded instance of the cone/pyramid comparison: 3 or 4 stance feet on wedges
/// (tilt up to 0.5 rad, mu in [0.2, 1.0]) and a wrench made of forces inside the exact
/// cones, with tangential ratios uniform in [0, 1) of the cone's.
pub fn comparison_instance(rng: &mut impl rand::Rng) -> (Instance, Vector6<f64>) {
    let feet: [FootParams; 4] = std::array::from_fn(|_| {
        (
            rng.random_range(0.0..0.5),
            rng.random_range(0.0..std::f64::consts::TAU),
            rng.random_range(0.2..1.0),
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
        )
    });
    let swing = rng.random_bool(0.5).then(|| rng.random_range(0..4));
    let inst = instance(&feet, swing, 0.0);
    let f = forces_in_cones(rng, &inst, 20.0..200.0, 1.0);
    let w = wrench_of(&inst.contacts, &f, &inst.p_WCom);
    (inst, w)
}

/// Forces inside each stance foot's cone (normal force drawn in `f_n` N, tangential at up
/// to `rho_max` of the cone's edge, in a random direction); zero for a swing foot.
pub fn forces_in_cones(
    rng: &mut impl rand::Rng,
    inst: &Instance,
    f_n: std::ops::Range<f64>,
    rho_max: f64,
) -> [Vector3<f64>; 4] {
    let mut f = [Vector3::zeros(); 4];
    for i in 0..4 {
        if let Some(c) = &inst.contacts[i] {
            f[i] = force_in_cone(
                &c.cone,
                c.cone.mu(),
                rng.random_range(f_n.clone()),
                rng.random_range(0.0..rho_max),
                rng.random_range(0.0..std::f64::consts::TAU),
            );
        }
    }
    f
}

/// The robot standing level on flat ground at z = 0 in the resolved pose `s`, at rest.
pub fn standing_state(
    model: &haptic_foothold::wbc::RobotModel,
    s: &haptic_foothold::locomotion::ResolvedSettings,
    time_s: f64,
) -> haptic_foothold::wbc::RobotState {
    let q = nalgebra::SVector::<f64, 12>::from_column_slice(&s.gait.standing_q);
    let r = model.leg(Leg::LeftFront).foot_radius.unwrap_or(0.0);
    let mut data = model.make_data();
    model
        .update(
            &mut data,
            &Vector3::zeros(),
            &UnitQuaternion::identity(),
            &q,
        )
        .unwrap();
    let foot_z = data.foot_position(Leg::LeftFront).z;
    let p = Vector3::new(0.0, 0.0, r - foot_z);
    haptic_foothold::wbc::RobotState::at_rest(time_s, p, UnitQuaternion::identity(), q)
}

/// The robot file `assets/<name>` and its model.
pub fn robot(
    name: &str,
) -> (
    haptic_foothold::locomotion::RobotFile,
    haptic_foothold::wbc::RobotModel,
) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets")
        .join(name);
    let file = haptic_foothold::locomotion::RobotFile::load(&path).unwrap();
    let model = file.model().unwrap();
    (file, model)
}

/// Asserts that a walk with each of `bad` as its `[faults]` is refused by validation with a
/// range or finiteness error.
#[cfg(feature = "sim")]
pub fn assert_faults_refused(bad: Vec<haptic_foothold::sim::FaultSettings>) {
    use haptic_foothold::sim::{SimError, WalkSettings};
    for faults in bad {
        let s = WalkSettings {
            faults,
            ..Default::default()
        };
        assert!(
            matches!(
                s.validate(),
                Err(SimError::OutOfRange { .. } | SimError::NonFinite { .. })
            ),
            "{:?}",
            s.faults
        );
    }
}
