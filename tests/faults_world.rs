//! The world's side of the faults of the wedge walk ([`haptic_foothold::sim::faults`]): a
//! tile moved down takes its collider with it, a weak leg's actuators clip at the scaled
//! limits and report what they gave, a force on the trunk moves it; bad arguments are
//! refused and leave the world as it was.
#![cfg(feature = "sim")]

use haptic_foothold::FrictionCone;
use haptic_foothold::sim::{
    SimError, SimSettings, SimWorld, StandingSettings, TerrainSettings, TileId, TileSpec,
};
use haptic_foothold::wbc::{
    Controller, ControllerInput, ControllerSettings, Leg, LegCommand, RobotModel, TrunkTarget,
};
use nalgebra::{SVector, Vector3};

/// The crate's robot standing with its right front foot alone on tile 2.
fn world() -> SimWorld {
    let model = RobotModel::quadruped().unwrap();
    let settings = SimSettings {
        terrain: TerrainSettings::FixedTiles(vec![
            TileSpec::flat([0.0, 2.0], [8.0, 4.0], 0.8),
            TileSpec::flat([-2.0, -2.0], [4.0, 4.0], 0.8),
            TileSpec::flat([2.0, -2.0], [4.0, 4.0], 0.8),
        ]),
        ..Default::default()
    };
    let mut world = SimWorld::new(&model, settings).unwrap();
    world.stand(&StandingSettings::default()).unwrap();
    world
}

#[test]
fn a_shifted_tile_takes_its_collider_down() {
    let mut world = world();
    let model = world.model().clone();
    let rf = Leg::RightFront.index();
    let tile = TileId(2);
    let p = world.ground_truth().feet[rf].p_W;
    assert_eq!(world.terrain().tile_at(p.x, p.y), Some(tile));
    let z0 = world.ground_truth().feet[rf].p_WF.z;
    // Refused: the world is unchanged.
    assert!(matches!(
        world.shift_tile(tile, f64::NAN),
        Err(SimError::NonFinite { .. })
    ));
    assert!(matches!(
        world.shift_tile(TileId(9), -0.03),
        Err(SimError::OutOfRange { .. })
    ));
    assert_eq!(world.terrain().surface_at(p.x, p.y).unwrap().height_m, 0.0);
    world.shift_tile(tile, -0.03).unwrap();
    assert!((world.terrain().surface_at(p.x, p.y).unwrap().height_m + 0.03).abs() < 1e-12);
    // The standing controller presses the foot down: it follows the ground 3 cm lower.
    let mut controller = Controller::new(model, ControllerSettings::default()).unwrap();
    let s = world.sense();
    let trunk = TrunkTarget::hold(s.p_WB, s.R_WB);
    let legs = [LegCommand::Stance(FrictionCone::exact(Vector3::z(), 0.7).unwrap()); 4];
    let t0 = world.time();
    while world.time() - t0 < 1.0 {
        let state = world.sense();
        let out = controller
            .step(&ControllerInput { state, trunk, legs })
            .unwrap();
        world.apply(&out.tau).unwrap();
        world.step_control_period().unwrap();
    }
    let foot = &world.ground_truth().feet[rf];
    let dz = foot.p_WF.z - z0;
    println!(
        "RF foot moved {:.4} m, normal force {:.1} N",
        dz,
        foot.normal_force()
    );
    assert!((dz + 0.03).abs() < 0.005, "the foot moved {dz} m");
    assert!(
        foot.normal_force() > 1.0,
        "the foot stands on the lowered tile"
    );
}

#[test]
fn a_weak_leg_clips_its_torques_and_reports_them() {
    let mut world = world();
    let lim = *world.torque_limits();
    assert!(matches!(
        world.scale_leg_torque_limits(Leg::RightFront, 0.0),
        Err(SimError::OutOfRange { .. })
    ));
    assert!(
        world
            .scale_leg_torque_limits(Leg::RightFront, f64::NAN)
            .is_err()
    );
    assert_eq!(*world.torque_limits(), lim);
    world.scale_leg_torque_limits(Leg::RightFront, 0.5).unwrap();
    let tau = SVector::<f64, 12>::from_fn(|i, _| 0.8 * lim[i]);
    world.apply(&tau).unwrap();
    let sensed = world.sense().tau_applied;
    for i in 0..12 {
        let expected = if i / 3 == Leg::RightFront.index() {
            0.5 * lim[i]
        } else {
            0.8 * lim[i]
        };
        assert!((world.applied_torques()[i] - expected).abs() < 1e-12);
        assert!(
            (sensed[i] - expected).abs() < 1e-12,
            "joint {i}: {} against {expected}",
            sensed[i]
        );
    }
}

#[test]
fn a_force_on_the_trunk_moves_it() {
    let hold = |world: &mut SimWorld| {
        let q = world.sense().q;
        world.step_bare_joint_pd(&q, 400.0, 8.0, 0.2).unwrap();
        world.sense().p_WB
    };
    let mut free = world();
    let mut pushed = world();
    assert!(matches!(
        pushed.set_trunk_force(&Vector3::new(f64::INFINITY, 0.0, 0.0)),
        Err(SimError::NonFinite { .. })
    ));
    assert_eq!(*pushed.trunk_force(), Vector3::zeros());
    let f = Vector3::new(0.0, 150.0, 0.0);
    pushed.set_trunk_force(&f).unwrap();
    let a = hold(&mut free);
    let b = hold(&mut pushed);
    println!("pushed {:.4} m along y beyond the free robot", b.y - a.y);
    assert!(b.y - a.y > 1e-3, "the push moved the trunk {} m", b.y - a.y);
    assert!((b.x - a.x).abs() < 0.2 * (b.y - a.y));
}
