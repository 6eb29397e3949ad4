//! The crate's own kinematics (the folded URDF in `RobotModel`) agree with rapier's
//! multibody built from it: foot positions to 1e-6 m in random configurations, after
//! free motion, and the state rates read back against finite differences.
#![cfg(feature = "sim")]
#![allow(non_snake_case)]

use haptic_foothold::sim::{
    PhysicsSettings, RobotConfiguration, RobotSimSettings, SensorNoiseSettings, SimSettings,
    SimWorld, TerrainSettings,
};
use haptic_foothold::wbc::{Leg, RobotModel};
use nalgebra::{SVector, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn world() -> (RobotModel, SimWorld) {
    // Noise off, flat ground far below the robot.
    let model = RobotModel::quadruped().unwrap();
    let settings = SimSettings {
        terrain: TerrainSettings::flat(0.7),
        sensors: SensorNoiseSettings::off(),
        ..Default::default()
    };
    let world = SimWorld::new(&model, settings).unwrap();
    (model, world)
}

fn random_configuration(model: &RobotModel, rng: &mut ChaCha8Rng) -> RobotConfiguration {
    let q = SVector::<f64, 12>::from_fn(|i, _| {
        let j = &model.leg(Leg::ALL[i / 3]).joints[i % 3];
        rng.random_range(j.lower_rad..j.upper_rad)
    });
    RobotConfiguration {
        // High above the ground: nothing touches.
        p_WB: Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(3.0..4.0),
        ),
        R_WB: UnitQuaternion::from_euler_angles(
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.5..0.5),
            rng.random_range(-3.0..3.0),
        ),
        q,
    }
}

#[test]
fn foot_positions_agree_in_random_configurations() {
    let (model, mut world) = world();
    let mut data = model.make_data();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut worst = 0.0f64;
    for _ in 0..50 {
        let c = random_configuration(&model, &mut rng);
        world.set_configuration(&c).unwrap();
        let truth = world.ground_truth();
        assert!((truth.state.q - c.q).amax() < 1e-12);
        assert!((truth.state.p_WB - c.p_WB).norm() < 1e-12);
        assert!(truth.state.R_WB.angle_to(&c.R_WB) < 1e-12);
        model.update(&mut data, &c.p_WB, &c.R_WB, &c.q).unwrap();
        for leg in Leg::ALL {
            let e = (truth.feet[leg.index()].p_WF - data.foot_position(leg)).norm();
            worst = worst.max(e);
        }
    }
    println!("worst foot position disagreement after set_configuration: {worst:.3e} m");
    assert!(worst < 1e-6);
}

#[test]
fn foot_positions_and_state_rates_agree_during_free_motion() {
    // One solver iteration per step and no joint limits (whose position correction moves
    // the joints beyond their rates): rapier's update is then plain semi-implicit Euler,
    // so the rates read back must be the finite differences of the poses, exactly.
    let model = RobotModel::quadruped().unwrap();
    let settings = SimSettings {
        terrain: TerrainSettings::flat(0.7),
        sensors: SensorNoiseSettings::off(),
        physics: PhysicsSettings {
            solver_iterations: 1,
            ..Default::default()
        },
        robot: RobotSimSettings {
            joint_limits: false,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut world = SimWorld::new(&model, settings).unwrap();
    let dt = world.settings().physics.dt_s;
    let mut data = model.make_data();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let c = random_configuration(&model, &mut rng);
    world.set_configuration(&c).unwrap();
    let mut worst_p = 0.0f64;
    let mut worst_rate = 0.0f64;
    let mut prev = *world.ground_truth();
    for tick in 0..300 {
        // Random torques, held for one tick: the legs swing while the robot falls.
        if tick % 3 == 0 {
            let tau = SVector::<f64, 12>::from_fn(|_, _| rng.random_range(-5.0..5.0));
            world.apply(&tau).unwrap();
        }
        world.step_physics().unwrap();
        let t = *world.ground_truth();
        let s = &t.state;
        model.update(&mut data, &s.p_WB, &s.R_WB, &s.q).unwrap();
        for leg in Leg::ALL {
            let foot = &t.feet[leg.index()];
            worst_p = worst_p.max((foot.p_WF - data.foot_position(leg)).norm());
            assert_eq!(foot.points, 0, "tick {tick}: nothing should touch");
        }
        let p = &prev.state;
        let fd_q = (s.q - p.q) / dt;
        let fd_v = (s.p_WB - p.p_WB) / dt;
        let fd_w = (s.R_WB * p.R_WB.inverse()).scaled_axis() / dt;
        worst_rate = worst_rate
            .max((fd_q - s.qd).amax())
            .max((fd_v - s.v_WB).amax())
            .max((fd_w - s.w_WB).amax());
        prev = t;
    }
    println!(
        "free motion: worst foot position {worst_p:.3e} m, worst rate vs finite difference {worst_rate:.3e}"
    );
    assert!(worst_p < 1e-6);
    assert!(worst_rate < 1e-8);
}
