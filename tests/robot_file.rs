//! Robot files: both assets load (our robot and the Unitree-class compact one); the
//! compact URDF's facts (mass, limits, foot radius, knees, massless root); every error
//! names the robot file and the key or URDF element. Runs without the `sim` feature.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use haptic_foothold::locomotion::{GaitOverrides, RobotFile, RobotFileError};
use haptic_foothold::wbc::{Leg, RobotModel, WbcError};
use nalgebra::{SVector, UnitQuaternion, Vector3};

fn asset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets")
        .join(name)
}

fn compact_text() -> String {
    std::fs::read_to_string(asset("compact.toml")).unwrap()
}

/// A fresh, unique folder under the system temp dir, removed with everything in it when
/// dropped (the tests leave nothing behind).
struct TempDir(PathBuf);

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn temp_dir(tag: &str) -> TempDir {
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "haptic-foothold-robot-file-{}-{tag}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).unwrap();
    TempDir(dir)
}

/// Writes the compact robot (its URDF and `toml`) into a fresh folder; returns the folder
/// (keep it alive while the file is used) and the robot file.
fn write_compact(tag: &str, toml: &str) -> (TempDir, PathBuf) {
    let dir = temp_dir(tag);
    std::fs::copy(asset("compact.urdf"), dir.join("compact.urdf")).unwrap();
    let file = dir.join("robot.toml");
    std::fs::write(&file, toml).unwrap();
    (dir, file)
}

#[test]
fn our_robot_loads_with_its_tuned_gait() {
    let path = RobotFile::quadruped_default_path();
    assert_eq!(path, asset("quadruped.toml"));
    let rf = RobotFile::load(&path).unwrap();
    assert_eq!(rf.urdf_path, asset("quadruped.urdf"));
    assert_eq!(rf.description, Default::default());
    let model = rf.model().unwrap();
    assert!((model.total_mass() - 35.0).abs() < 1e-9);
    assert_eq!(model, RobotModel::quadruped().unwrap());
    let g = &rf.gait;
    assert_eq!(g.body_height_m, Some(0.44));
    assert_eq!(g.stride_m, Some(0.191));
    assert_eq!(g.standing_base_height_m, Some(0.51));
    assert_eq!(g.nominal_feet_B.unwrap()[3], [-0.382, -0.216]);
    assert_eq!(g.standing_q.unwrap()[7], -0.6);
    assert_eq!(g.touch_radius_m, None);
    let b = model.base_box().unwrap();
    assert_eq!(b.link, "base");
    assert_eq!(model.base_box_half_extents(), Some([0.265, 0.135, 0.10]));
}

#[test]
fn compact_robot_loads_with_its_own_facts() {
    let rf = RobotFile::load(asset("compact.toml")).unwrap();
    assert_eq!(rf.gait, GaitOverrides::default());
    assert_eq!(rf.description.base_link, "base");
    assert_eq!(rf.description.legs[2].foot_link, "RL_foot");
    let m = rf.model().unwrap();
    assert!(
        (12.0..=15.0).contains(&m.total_mass()),
        "{}",
        m.total_mass()
    );
    // The massless root `base` and the fixed `trunk` fold into one base body.
    assert_eq!(m.base_link(), "base");
    assert!((m.base_inertia().mass - 6.0).abs() < 1e-12);
    assert!(m.base_inertia().p_BCom.norm() < 1e-12);
    assert_eq!(m.effort_limits(), SVector::<f64, 12>::repeat(33.5));
    for leg in Leg::ALL {
        let lm = m.leg(leg);
        assert_eq!(lm.foot_radius, Some(0.02));
        assert!(lm.joints.iter().all(|j| j.velocity_limit == 21.0));
        assert_eq!(
            [lm.joints[0].lower_rad, lm.joints[0].upper_rad],
            [-0.80, 0.80]
        );
        assert_eq!(
            [lm.joints[1].lower_rad, lm.joints[1].upper_rad],
            [-1.05, 4.19]
        );
        // All knees bend the same way: the same (negative) knee range on every leg.
        assert_eq!(
            [lm.joints[2].lower_rad, lm.joints[2].upper_rad],
            [-2.70, -0.92]
        );
        assert_eq!(lm.p_2F, Vector3::new(0.0, 0.0, -0.213));
        assert_eq!(lm.joints[2].X_PJ.translation.vector.z, -0.213);
    }
    // The trunk's collision box, held by the link fixed to the root.
    let b = m.base_box().unwrap();
    assert_eq!(b.link, "trunk");
    let h = m.base_box_half_extents().unwrap();
    for (a, e) in h.iter().zip([0.1335, 0.097, 0.057]) {
        assert!((a - e).abs() < 1e-12, "{h:?}");
    }
    assert!(b.X_BC.translation.vector.norm() < 1e-12);

    // Straight legs: each foot 0.426 m below its hip, 0.08 m outboard of the hip axis.
    let mut data = m.make_data();
    let q = SVector::<f64, 12>::zeros();
    m.update(
        &mut data,
        &Vector3::zeros(),
        &UnitQuaternion::identity(),
        &q,
    )
    .unwrap();
    for (leg, (sx, sy)) in
        Leg::ALL
            .into_iter()
            .zip([(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)])
    {
        let p = data.foot_position(leg);
        let e = Vector3::new(sx * 0.183, sy * (0.047 + 0.08), -0.426);
        assert!((p - e).norm() < 1e-12, "{leg:?}: {p}");
    }
}

#[test]
fn a_box_origin_in_the_urdf_moves_the_base_box() {
    let urdf = std::fs::read_to_string(asset("compact.urdf")).unwrap();
    let moved = urdf.replacen(
        "<collision><geometry><box size=\"0.267 0.194 0.114\"/></geometry></collision>",
        "<collision><origin xyz=\"0.01 0 0.02\"/><geometry><box size=\"0.267 0.194 0.114\"/></geometry></collision>",
        1,
    );
    assert_ne!(moved, urdf);
    let dir = temp_dir("box");
    std::fs::write(dir.join("compact.urdf"), moved).unwrap();
    let file = dir.join("robot.toml");
    std::fs::write(&file, compact_text()).unwrap();
    let m = RobotFile::load(&file).unwrap().model().unwrap();
    let c = m.base_box().unwrap().X_BC.translation.vector;
    assert!((c - Vector3::new(0.01, 0.0, 0.02)).norm() < 1e-12, "{c}");
}

/// The error's message names the robot file and `element`.
fn assert_names(e: &RobotFileError, file: &Path, element: &str) {
    let msg = e.to_string();
    assert!(msg.contains(&file.display().to_string()), "{msg}");
    assert!(msg.contains(element), "{msg}");
}

#[test]
fn urdf_mismatches_name_the_file_and_the_element() {
    let cases = [
        (
            "joint",
            "\"FR_thigh_joint\"",
            "\"FR_thigh_pitch\"",
            "FR_thigh_pitch",
        ),
        ("foot", "\"RL_foot\"", "\"RL_toe\"", "RL_toe"),
        (
            "base",
            "base_link = \"base\"",
            "base_link = \"torso\"",
            "torso",
        ),
    ];
    for (tag, from, to, element) in cases {
        let (_dir, file) = write_compact(tag, &compact_text().replacen(from, to, 1));
        let rf = RobotFile::load(&file).unwrap();
        let e = rf.model().unwrap_err();
        let RobotFileError::Urdf { urdf, source, .. } = &e else {
            panic!("{tag}: {e:?}");
        };
        assert_eq!(urdf, &file.parent().unwrap().join("compact.urdf"));
        match tag {
            "joint" => assert!(matches!(**source, WbcError::MissingJoint { .. })),
            "foot" => assert!(matches!(**source, WbcError::MissingFootLink { .. })),
            _ => assert!(matches!(**source, WbcError::MissingLink { .. })),
        }
        assert_names(&e, &file, element);
        assert!(e.to_string().contains("compact.urdf"), "{e}");
    }
}

#[test]
fn a_missing_urdf_file_is_a_urdf_error() {
    let dir = temp_dir("nourdf");
    let file = dir.join("robot.toml");
    std::fs::write(&file, compact_text()).unwrap();
    let e = RobotFile::load(&file).unwrap().model().unwrap_err();
    assert!(matches!(e, RobotFileError::Urdf { .. }), "{e:?}");
    assert_names(&e, &file, "compact.urdf");
}

#[test]
fn a_missing_key_is_named() {
    let text = compact_text().replacen("base_link = \"base\"", "", 1);
    let (_dir, file) = write_compact("nobase", &text);
    let e = RobotFile::load(&file).unwrap_err();
    assert_eq!(
        e,
        RobotFileError::MissingKey {
            file: file.clone(),
            key: "base_link".to_string()
        }
    );
    assert_names(&e, &file, "base_link");
    let text = compact_text().replacen("foot_link = \"FR_foot\"", "", 1);
    let e = RobotFile::from_toml_str(&text, ".", "x.toml").unwrap_err();
    assert_names(&e, Path::new("x.toml"), "legs[1].foot_link");
}

#[test]
fn three_legs_or_two_joints_are_invalid() {
    let text = compact_text();
    let cut = text.rfind("[[legs]]").unwrap();
    let (_dir, file) = write_compact("threelegs", &text[..cut]);
    let e = RobotFile::load(&file).unwrap_err();
    assert!(
        matches!(&e, RobotFileError::Invalid { key, .. } if key == "legs"),
        "{e:?}"
    );
    assert_names(&e, &file, "legs");
    let two = text.replacen(", \"RL_calf_joint\"", "", 1);
    let e = RobotFile::from_toml_str(&two, ".", "two.toml").unwrap_err();
    assert!(
        matches!(&e, RobotFileError::Invalid { key, .. } if key == "legs[2].joints"),
        "{e:?}"
    );
}

#[test]
fn an_unknown_key_is_refused() {
    let text = compact_text().replacen("base_link", "bass_link = \"base\"\nbase_link", 1);
    let e = RobotFile::from_toml_str(&text, ".", "unknown.toml").unwrap_err();
    assert!(matches!(e, RobotFileError::Parse { .. }), "{e:?}");
    assert_names(&e, Path::new("unknown.toml"), "bass_link");
    let text = format!("{}\n[gait]\nbody_hieght_m = 0.3\n", compact_text());
    let e = RobotFile::from_toml_str(&text, ".", "unknown.toml").unwrap_err();
    assert_names(&e, Path::new("unknown.toml"), "body_hieght_m");
    assert!(RobotFile::from_toml_str("urdf = ", ".", "broken.toml").is_err());
}

#[test]
fn bad_overrides_are_refused_with_their_key() {
    for value in ["nan", "-0.3", "0.0", "inf"] {
        let text = format!("{}\n[gait]\nbody_height_m = {value}\n", compact_text());
        let e = RobotFile::from_toml_str(&text, ".", "bad.toml").unwrap_err();
        assert!(
            matches!(e, RobotFileError::Invalid { .. }),
            "{value}: {e:?}"
        );
        assert_names(&e, Path::new("bad.toml"), "gait.body_height_m");
    }
    let text = format!("{}\n[gait]\nstride_m = -0.1\n", compact_text());
    let e = RobotFile::from_toml_str(&text, ".", "bad.toml").unwrap_err();
    assert_names(&e, Path::new("bad.toml"), "gait.stride_m");
    let g = GaitOverrides {
        standing_q: Some([f64::NAN; 12]),
        ..Default::default()
    };
    assert!(g.validate().is_err());
    assert!(GaitOverrides::default().validate().is_ok());
}

#[test]
fn a_relative_urdf_is_resolved_against_the_robot_file() {
    let dir = temp_dir("relative");
    let sub = dir.join("robots");
    std::fs::create_dir_all(sub.join("urdf")).unwrap();
    std::fs::copy(asset("compact.urdf"), sub.join("urdf").join("c.urdf")).unwrap();
    let file = sub.join("c.toml");
    std::fs::write(
        &file,
        compact_text().replacen("\"compact.urdf\"", "\"urdf/c.urdf\"", 1),
    )
    .unwrap();
    let rf = RobotFile::load(&file).unwrap();
    assert_eq!(rf.path, file);
    assert_eq!(rf.urdf_path, sub.join("urdf").join("c.urdf"));
    assert!(rf.model().is_ok());
    // An absolute path is kept as it is.
    let abs = asset("compact.urdf");
    let text = compact_text().replacen(
        "\"compact.urdf\"",
        &format!("{:?}", abs.display().to_string()),
        1,
    );
    let rf = RobotFile::from_toml_str(&text, "/nowhere", "abs.toml").unwrap();
    assert_eq!(rf.urdf_path, abs);
    // A robot file that does not exist is an I/O error naming it.
    let e = RobotFile::load(dir.join("missing.toml")).unwrap_err();
    assert!(matches!(e, RobotFileError::Io { .. }), "{e:?}");
    assert_names(&e, &dir.join("missing.toml"), "missing.toml");
}
