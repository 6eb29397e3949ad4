//! The wedge walk on a short seeded field with haptic cones, the default sensor noise on:
//! the robot gets across without falling and no stance foot slips more than 1 mm.
#![cfg(feature = "sim")]

use haptic_foothold::locomotion::{FootholdDecision, LocomotionError, RobotFile};
use haptic_foothold::sim::{SimError, WalkSettings, walk};

fn quadruped() -> RobotFile {
    RobotFile::load(RobotFile::quadruped_default_path()).unwrap()
}

#[test]
fn a_short_wedge_field_is_crossed_without_falls_or_stance_slip() {
    let robot = quadruped();
    let model = robot.model().unwrap();
    let settings = WalkSettings {
        length_m: 1.2,
        ..Default::default()
    };
    let mut decisions = Vec::new();
    let report = walk(&model, &robot.gait, &settings, &mut |r| {
        decisions.push(r.decision)
    })
    .unwrap();
    println!(
        "{}: distance {:.2} m, {:.1} s simulated, {} footholds, max stance slip {:.3} mm",
        report.stop_reason,
        report.distance_m,
        report.sim_time_s,
        report.footholds.len(),
        report.max_stance_slip_m * 1e3
    );
    assert!(!report.fell, "the robot fell: {}", report.stop_reason);
    assert!(report.reached_goal, "stopped: {}", report.stop_reason);
    assert!(report.distance_m > 0.9, "walked {} m", report.distance_m);
    assert!(
        report.max_stance_slip_m <= 1e-3,
        "stance slip {} m",
        report.max_stance_slip_m
    );
    // Every foothold it stood on knows the tile under its last contact point, and no cone
    // promised more grip than that tile has (issue 11's bar: mu_est <= mu_true_landed + 0.01).
    for f in report
        .footholds
        .iter()
        .filter(|f| f.is_stance() && f.stance_slip_m > 0.0)
    {
        assert!(f.mu_true_landed.is_finite(), "{f:?}");
        assert!(f.normal_err_sq_landed.is_finite(), "{f:?}");
        assert!(f.mu_est <= f.mu_true_landed + 0.01, "{f:?}");
    }
    // It explored: every foothold was explored and judged, or reused.
    assert!(decisions.contains(&FootholdDecision::Accepted));
    assert!(!decisions.contains(&FootholdDecision::Fixed));
}

#[test]
fn bad_walk_settings_are_rejected() {
    let robot = quadruped();
    let model = robot.model().unwrap();
    let too_long = WalkSettings {
        length_m: 10.0,
        ..Default::default()
    };
    assert!(walk(&model, &robot.gait, &too_long, &mut |_| {}).is_err());
    let mut bad = WalkSettings::default();
    bad.gait.com_margin_m = Some(f64::NAN);
    assert!(walk(&model, &robot.gait, &bad, &mut |_| {}).is_err());
    let fixed = WalkSettings {
        fixed_cone_mu: Some(-1.0),
        ..Default::default()
    };
    assert!(walk(&model, &robot.gait, &fixed, &mut |_| {}).is_err());
}

/// Settings the robot cannot honour are refused before anything moves, naming the key
/// and the limit (they used to make the robot fall after 1.3 s and 0.3 s).
#[test]
fn unhonourable_walk_settings_name_the_key_and_the_limit() {
    let robot = quadruped();
    let model = robot.model().unwrap();
    let mut high = WalkSettings::default();
    high.gait.body_height_m = Some(1.0);
    match walk(&model, &robot.gait, &high, &mut |_| {}) {
        Err(SimError::Locomotion(LocomotionError::Unhonourable { key, limit, .. })) => {
            assert_eq!(key, "gait.body_height_m");
            assert!(limit.contains("at most"), "{limit}");
        }
        other => panic!("expected an unhonourable body height, got {other:?}"),
    }
    let mut weak = WalkSettings::default();
    let mut controller = haptic_foothold::wbc::ControllerSettings::default();
    controller.stance.max_normal_force_n = 50.0;
    weak.controller = Some(controller);
    match walk(&model, &robot.gait, &weak, &mut |_| {}) {
        Err(SimError::Locomotion(LocomotionError::Unhonourable { key, limit, .. })) => {
            assert_eq!(key, "controller.stance.max_normal_force_n");
            assert!(limit.contains("114"), "{limit}");
        }
        other => panic!("expected an unhonourable force bound, got {other:?}"),
    }
}
