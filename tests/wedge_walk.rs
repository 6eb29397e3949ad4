//! The wedge walk on a short seeded field with haptic cones, the default sensor noise on:
//! the robot gets across without falling and no stance foot slips more than 1 mm.
#![cfg(feature = "sim")]

use haptic_foothold::sim::{WalkSettings, walk};
use haptic_foothold::wbc::RobotModel;

#[test]
fn a_short_wedge_field_is_crossed_without_falls_or_stance_slip() {
    let model = RobotModel::quadruped().unwrap();
    let settings = WalkSettings {
        length_m: 1.2,
        ..Default::default()
    };
    let mut decisions = Vec::new();
    let report = walk(&model, &settings, &mut |r| {
        decisions.push(r.decision.clone())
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
    // It explored: every foothold was explored and judged, or reused.
    assert!(decisions.iter().any(|d| d == "accepted"));
    assert!(decisions.iter().all(|d| d != "fixed"));
}

#[test]
fn bad_walk_settings_are_rejected() {
    let model = RobotModel::quadruped().unwrap();
    let too_long = WalkSettings {
        length_m: 10.0,
        ..Default::default()
    };
    assert!(walk(&model, &too_long, &mut |_| {}).is_err());
    let mut bad = WalkSettings::default();
    bad.gait.com_margin_m = f64::NAN;
    assert!(walk(&model, &bad, &mut |_| {}).is_err());
    let fixed = WalkSettings {
        fixed_cone_mu: Some(-1.0),
        ..Default::default()
    };
    assert!(walk(&model, &fixed, &mut |_| {}).is_err());
}
