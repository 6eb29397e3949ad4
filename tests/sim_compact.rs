//! The Unitree-class compact robot in rapier: its world builds from its robot file, and
//! the trunk's box collider is the URDF's collision box unless a setting overrides it.
#![cfg(feature = "sim")]

use haptic_foothold::locomotion::RobotFile;
use haptic_foothold::sim::{RobotSimSettings, SimSettings, SimWorld};
use nalgebra::Vector3;

fn compact() -> haptic_foothold::wbc::RobotModel {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/compact.toml");
    RobotFile::load(path).unwrap().model().unwrap()
}

/// Half extents and world centre of every box collider in the world.
fn boxes(world: &SimWorld) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    world
        .physics()
        .colliders
        .iter()
        .filter(|(_, c)| c.parent().is_some())
        .filter_map(|(_, c)| {
            let h = c.shape().as_cuboid()?.half_extents;
            let t = c.position().translation;
            Some((Vector3::new(h.x, h.y, h.z), Vector3::new(t.x, t.y, t.z)))
        })
        .collect()
}

#[test]
fn the_compact_world_builds_with_the_urdf_trunk_box() {
    let model = compact();
    let world = SimWorld::new(&model, SimSettings::default()).unwrap();
    assert_eq!(world.foot_radii(), [0.02; 4]);
    assert!(world.torque_limits().iter().all(|&t| t == 33.5));
    let found = boxes(&world);
    assert_eq!(found.len(), 1, "{found:?}");
    let (h, centre) = found[0];
    assert!(
        (h - Vector3::new(0.1335, 0.097, 0.057)).norm() < 1e-9,
        "{h}"
    );
    let p_wb = world.ground_truth().state.p_WB;
    assert!((centre - p_wb).norm() < 1e-9, "{centre} vs {p_wb}");
}

#[test]
fn an_explicit_trunk_box_overrides_the_urdf() {
    let model = compact();
    let settings = SimSettings {
        robot: RobotSimSettings {
            trunk_box_half_extents_m: Some([0.2, 0.1, 0.05]),
            ..Default::default()
        },
        ..Default::default()
    };
    let world = SimWorld::new(&model, settings).unwrap();
    let found = boxes(&world);
    assert_eq!(found.len(), 1, "{found:?}");
    assert!((found[0].0 - Vector3::new(0.2, 0.1, 0.05)).norm() < 1e-12);
}
