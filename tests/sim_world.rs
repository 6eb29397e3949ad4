//! World behaviour: settings round-trip through serde and bad values are typed errors;
//! bad torques leave the command unchanged; a robot without torques falls and the record
//! says so; the robot stands in the flat start area of a random-wedge field; the control
//! tick keeps 400 Hz on average at dt = 1 ms.
#![cfg(feature = "sim")]

use haptic_foothold::FrictionCone;
use haptic_foothold::sim::{
    PhysicsSettings, RandomWedgeSettings, SimError, SimSettings, SimWorld, StandingSettings,
    TerrainSettings,
};
use haptic_foothold::wbc::{
    Controller, ControllerInput, ControllerSettings, LegCommand, RobotModel, TrunkTarget,
};
use nalgebra::{SVector, Vector3};

#[test]
fn settings_round_trip_and_reject_bad_values() {
    let s = SimSettings::default();
    let json = serde_json::to_string(&s).unwrap();
    let back: SimSettings = serde_json::from_str(&json).unwrap();
    assert_eq!(s, back);
    let unknown = json.replacen("\"dt_s\"", "\"dt\"", 1);
    assert!(serde_json::from_str::<SimSettings>(&unknown).is_err());
    let model = RobotModel::quadruped().unwrap();
    let bad = SimSettings {
        physics: PhysicsSettings {
            dt_s: f64::NAN,
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(matches!(
        SimWorld::new(&model, bad),
        Err(SimError::NonFinite { what: "dt_s" })
    ));
    let bad = SimSettings {
        physics: PhysicsSettings {
            control_period_s: 1e-4,
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(matches!(
        SimWorld::new(&model, bad),
        Err(SimError::OutOfRange {
            what: "control_period_s",
            ..
        })
    ));
}

#[test]
fn non_finite_torques_are_rejected_and_the_command_kept() {
    let model = RobotModel::quadruped().unwrap();
    let mut world = SimWorld::new(&model, SimSettings::default()).unwrap();
    let tau = SVector::<f64, 12>::repeat(1.0);
    world.apply(&tau).unwrap();
    let mut bad = tau;
    bad[4] = f64::NAN;
    assert!(world.apply(&bad).is_err());
    assert_eq!(world.applied_torques(), &tau);
    // Beyond the actuators' limits: clipped.
    world.apply(&SVector::repeat(1e4)).unwrap();
    assert_eq!(world.applied_torques(), world.torque_limits());
}

#[test]
fn without_torques_the_robot_falls_and_the_record_says_so() {
    let model = RobotModel::quadruped().unwrap();
    let mut world = SimWorld::new(&model, SimSettings::default()).unwrap();
    world.stand(&StandingSettings::default()).unwrap();
    while world.time() < 1.5 {
        world.step_control_period().unwrap();
    }
    let r = world.record();
    assert!(r.fell, "trunk height range {:?}", r.trunk_height_range_m);
    assert!(r.fall_time_s.unwrap() < 1.5);
    // The trunk box lands on the ground instead of passing through it.
    assert!(world.ground_truth().state.p_WB.z > 0.05);
}

#[test]
fn stands_in_the_start_area_of_a_random_wedge_field_at_400_hz() {
    let model = RobotModel::quadruped().unwrap();
    let settings = SimSettings {
        terrain: TerrainSettings::RandomWedges(RandomWedgeSettings {
            seed: 3,
            ..Default::default()
        }),
        ..Default::default()
    };
    let mut world = SimWorld::new(&model, settings).unwrap();
    let start = world.stand(&StandingSettings::default()).unwrap();
    let mut controller = Controller::new(model, ControllerSettings::default()).unwrap();
    let cone = FrictionCone::exact(Vector3::z(), 0.7).unwrap();
    let legs = [LegCommand::Stance(cone); 4];
    let trunk = TrunkTarget::hold(start.p_WB, start.R_WB);
    let mut steps = 0;
    for _ in 0..800 {
        let s = world.sense();
        let out = controller
            .step(&ControllerInput {
                state: s,
                trunk,
                legs,
            })
            .unwrap();
        world.apply(&out.tau).unwrap();
        steps += world.step_control_period().unwrap();
    }
    // 800 ticks of 2.5 ms at dt = 1 ms: 2000 steps, 2 s.
    assert_eq!(steps, 2000);
    assert!((world.time() - 2.0).abs() < 1e-9);
    let r = world.record();
    assert!(!r.fell);
    assert!(r.max_slip_of(&haptic_foothold::wbc::Leg::ALL) < 0.2e-3);
    assert!((world.ground_truth().state.p_WB - start.p_WB).norm() < 2e-3);
    // Outside the start area the tiles are wedges with friction in the configured range.
    let far = world.terrain().surface_at(2.6, 1.1).unwrap();
    assert!(far.normal_W.z < 1.0 && (0.3..=0.9).contains(&far.mu));
}

/// The record's slip is the sliding of the foot's material point at the contact: rolling
/// of the sphere foot (the trunk swaying over planted feet) is not slip, dragging a foot
/// over a slippery tile is, by the length it was dragged.
#[test]
fn slip_is_sliding_of_the_contact_not_rolling() {
    use haptic_foothold::sim::TileSpec;
    use haptic_foothold::wbc::{Leg, SwingCommand};
    let model = RobotModel::quadruped().unwrap();
    // The right front foot stands on a slippery quarter, the others on grippy ground.
    let settings = SimSettings {
        terrain: TerrainSettings::FixedTiles(vec![
            TileSpec::flat([0.0, 2.0], [8.0, 4.0], 0.8),
            TileSpec::flat([-2.0, -2.0], [4.0, 4.0], 0.8),
            TileSpec::flat([2.0, -2.0], [4.0, 4.0], 0.15),
        ]),
        ..Default::default()
    };
    let mut world = SimWorld::new(&model, settings).unwrap();
    let start = world.stand(&StandingSettings::default()).unwrap();
    let mut controller = Controller::new(model, ControllerSettings::default()).unwrap();
    let cone = FrictionCone::exact(Vector3::z(), 0.7).unwrap();
    let slippery = FrictionCone::exact(Vector3::z(), 0.1).unwrap();
    let mut legs = [LegCommand::Stance(cone); 4];
    legs[Leg::RightFront.index()] = LegCommand::Stance(slippery);
    let mut trunk = TrunkTarget::hold(start.p_WB, start.R_WB);
    let mut tick = |world: &mut SimWorld, trunk: &TrunkTarget, legs: &[LegCommand; 4]| {
        let s = world.sense();
        let out = controller
            .step(&ControllerInput {
                state: s,
                trunk: *trunk,
                legs: *legs,
            })
            .unwrap();
        world.apply(&out.tau).unwrap();
        world.step_control_period().unwrap();
    };
    world.reset_record();
    // Sway the trunk 4 cm forward and back over the planted feet (2 s): the shanks turn,
    // the spheres roll.
    let t0 = world.time();
    while world.time() - t0 < 2.0 {
        let s = (std::f64::consts::PI * (world.time() - t0)).sin();
        trunk.p_WB = start.p_WB + Vector3::new(0.04 * s * s, 0.0, 0.0);
        tick(&mut world, &trunk, &legs);
    }
    trunk.p_WB = start.p_WB;
    let r = world.record();
    assert!(!r.fell);
    let rolled = r.max_foot_travel_m.iter().copied().fold(0.0, f64::max);
    assert!(rolled > 1e-3, "the feet rolled {rolled} m");
    assert!(
        r.max_slip_of(&Leg::ALL) < 0.1e-3,
        "rolling counted as slip: {:?} (foot centres moved {:?})",
        r.max_slip_m,
        r.max_foot_travel_m
    );
    // Drag the right front foot 40 mm along x over its slippery tile, pressed down.
    let rf = Leg::RightFront;
    legs[rf.index()] = LegCommand::Stance(cone);
    let p0 = world.ground_truth().feet[rf.index()].p_WF;
    let t1 = world.time();
    while world.time() - t1 < 0.6 {
        let a = ((world.time() - t1) / 0.4).min(1.0);
        let target = p0 + Vector3::new(0.04 * a, 0.0, -0.01);
        legs[rf.index()] = LegCommand::Swing(SwingCommand::impedance(
            target,
            Vector3::new(if a < 1.0 { 0.1 } else { 0.0 }, 0.0, 0.0),
            1500.0,
            60.0,
        ));
        tick(&mut world, &trunk, &legs);
    }
    let r = world.record();
    let moved = (world.ground_truth().feet[rf.index()].p_WF - p0)
        .xy()
        .norm();
    let slip = r.max_slip_m[rf.index()];
    assert!(moved > 0.02, "the foot moved {moved} m");
    assert!(
        (slip - moved).abs() < 0.15 * moved,
        "slip {slip} m for a foot dragged {moved} m"
    );
    // The stance feet held.
    let stance = [Leg::LeftFront, Leg::LeftHind, Leg::RightHind];
    assert!(r.max_slip_of(&stance) < 0.2e-3, "{:?}", r.max_slip_m);
}
