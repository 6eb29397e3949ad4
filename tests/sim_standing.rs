//! Standing for 10 s simulated under the SOCP controller, with the default sensor noise:
//! on flat ground and on a 0.3 rad tile with mu 0.6. The sum of the vertical
//! ground-truth contact forces stays within 1 % of m g, the trunk drifts less than 2 mm,
//! and no foot slips more than 0.2 mm. A stance swaying its trunk on a tilted tile, the
//! feet loaded to 3/4 of the tile's mu, does not creep
//! ([`PhysicsSettings::friction_in_bias_pass`]).
//!
//! The controller puts each stance force at the sphere foot's contact point (`p_F - r n`),
//! as the ground does; a point-foot model would park the trunk about 5 mm off its target
//! on the slope.
#![cfg(feature = "sim")]
#![allow(non_snake_case)]

use haptic_foothold::FrictionCone;
use haptic_foothold::sim::{
    PhysicsSettings, SimSettings, SimWorld, StandingSettings, TerrainSettings, TileSpec,
};
use haptic_foothold::wbc::{
    Controller, ControllerInput, ControllerSettings, Leg, LegCommand, RobotModel, TrunkTarget,
};

struct Standing {
    /// Largest |mean vertical force - m g| / m g over 100 ms windows after 0.5 s.
    force_err_window: f64,
    /// |mean vertical force over 0.5 .. 10 s - m g| / m g.
    force_err_mean: f64,
    /// Largest distance of the trunk from where it started, m.
    drift_m: f64,
    /// Largest slip of any foot, m.
    slip_m: f64,
    /// Largest tangential travel of any foot centre (slip plus rolling), m.
    travel_m: f64,
    fell: bool,
}

/// A trunk target that moves the trunk by `(a sin(2π 1.5 t), a (cos(2π 1.1 t) - 1), 0)`, m:
/// a sway that shifts the load among the feet all the time.
#[derive(Clone, Copy)]
struct Sway {
    amplitude_m: f64,
    duration_s: f64,
}

const STILL: Sway = Sway {
    amplitude_m: 0.0,
    duration_s: 10.0,
};

fn stand(terrain: TerrainSettings, standing: StandingSettings) -> Standing {
    stand_with(terrain, standing, STILL, PhysicsSettings::default())
}

fn stand_with(
    terrain: TerrainSettings,
    standing: StandingSettings,
    sway: Sway,
    physics: PhysicsSettings,
) -> Standing {
    let model = RobotModel::quadruped().unwrap();
    let m_g = model.total_mass() * 9.81;
    let settings = SimSettings {
        terrain,
        physics,
        ..Default::default()
    };
    let mut world = SimWorld::new(&model, settings).unwrap();
    let start = world.stand(&standing).unwrap();
    let truth0 = *world.ground_truth();
    let mut legs =
        [LegCommand::Stance(FrictionCone::exact(nalgebra::Vector3::z(), 0.5).unwrap()); 4];
    for leg in Leg::ALL {
        let p = truth0.feet[leg.index()].p_WF;
        let s = world.terrain().surface_at(p.x, p.y).unwrap();
        legs[leg.index()] =
            LegCommand::Stance(FrictionCone::exact(s.normal_W.into_inner(), s.mu).unwrap());
    }
    let mut controller = Controller::new(model, ControllerSettings::default()).unwrap();
    let mut trunk = TrunkTarget::hold(start.p_WB, start.R_WB);
    let tau = 2.0 * std::f64::consts::PI;
    while world.time() < sway.duration_s - 1e-9 {
        let t = world.time();
        let a = sway.amplitude_m;
        trunk.p_WB = start.p_WB
            + nalgebra::Vector3::new(
                a * (tau * 1.5 * t).sin(),
                a * ((tau * 1.1 * t).cos() - 1.0),
                0.0,
            );
        let sensors = world.sense();
        let out = controller
            .step(&ControllerInput {
                state: sensors,
                trunk,
                legs,
            })
            .unwrap();
        world.apply(&out.tau).unwrap();
        world.step_control_period().unwrap();
    }
    let r = world.record();
    let mut drift_m = 0.0f64;
    let mut sum = 0.0;
    let mut n = 0usize;
    let mut window = (0.0, 0usize);
    let mut force_err_window = 0.0f64;
    for s in &r.trace {
        drift_m = drift_m.max((s.p_WB - start.p_WB).norm());
        if s.time_s <= 0.5 {
            continue;
        }
        let fz: f64 = s.f_W.iter().map(|f| f.z).sum();
        sum += fz;
        n += 1;
        window.0 += fz;
        window.1 += 1;
        if window.1 == 100 {
            force_err_window = force_err_window.max((window.0 / 100.0 - m_g).abs() / m_g);
            window = (0.0, 0);
        }
    }
    Standing {
        force_err_window,
        force_err_mean: (sum / n as f64 - m_g).abs() / m_g,
        drift_m,
        slip_m: r.max_slip_of(&Leg::ALL),
        travel_m: r.max_foot_travel_m.iter().copied().fold(0.0, f64::max),
        fell: r.fell,
    }
}

fn check(name: &str, s: &Standing) {
    println!(
        "{name}: force-sum error {:.3} % (mean), {:.3} % (worst 100 ms window); trunk drift {:.3} mm; max foot slip {:.4} mm (foot-centre travel {:.4} mm)",
        100.0 * s.force_err_mean,
        100.0 * s.force_err_window,
        1e3 * s.drift_m,
        1e3 * s.slip_m,
        1e3 * s.travel_m
    );
    assert!(!s.fell);
    assert!(s.force_err_window < 0.01);
    assert!(s.drift_m < 2e-3);
    assert!(s.slip_m < 0.2e-3);
}

#[test]
fn stands_on_flat_ground() {
    let s = stand(TerrainSettings::flat(0.7), StandingSettings::default());
    check("flat ground", &s);
}

#[test]
fn stands_on_a_steep_tile() {
    let tile = TileSpec {
        center_xy_m: [0.0, 0.0],
        size_xy_m: [2.0, 2.0],
        center_height_m: 0.0,
        inclination_rad: 0.3,
        direction_rad: 0.5,
        mu: 0.6,
    };
    // Lower on the slope, so that the downhill legs reach the ground with a level trunk.
    let standing = StandingSettings {
        base_height_m: 0.45,
        ..Default::default()
    };
    let s = stand(TerrainSettings::FixedTiles(vec![tile]), standing);
    check("0.3 rad tile, mu 0.6", &s);
}

/// A stance that sways its trunk by 3 cm at 1.1–1.5 Hz on a 0.3 rad tile whose mu is
/// 4/3 of the slope's tangent (standing still the feet use 3/4 of their cones, swaying
/// more at times): the feet hold. With rapier's default of friction only in the relax pass
/// the same feet creep (0.19 mm here, and 12–24 mm/s on the wedge walk's steep tiles; see
/// [`PhysicsSettings::friction_in_bias_pass`]).
#[test]
fn a_swaying_stance_on_a_slope_does_not_creep() {
    let inclination: f64 = 0.3;
    let tile = TileSpec {
        center_xy_m: [0.0, 0.0],
        size_xy_m: [2.0, 2.0],
        center_height_m: 0.0,
        inclination_rad: inclination,
        direction_rad: 0.5,
        mu: inclination.tan() / 0.75,
    };
    let standing = StandingSettings {
        base_height_m: 0.45,
        ..Default::default()
    };
    let sway = Sway {
        amplitude_m: 0.03,
        duration_s: 3.0,
    };
    let terrain = TerrainSettings::FixedTiles(vec![tile]);
    let s = stand_with(
        terrain.clone(),
        standing.clone(),
        sway,
        PhysicsSettings::default(),
    );
    let relax_only = stand_with(
        terrain,
        standing,
        sway,
        PhysicsSettings {
            friction_in_bias_pass: false,
            ..Default::default()
        },
    );
    println!(
        "swaying on a 0.3 rad tile of mu {:.3}: max foot slip {:.4} mm with friction in both passes, {:.4} mm with friction in the relax pass only",
        tile.mu,
        1e3 * s.slip_m,
        1e3 * relax_only.slip_m
    );
    assert!(!s.fell);
    assert!(s.slip_m < 0.1e-3, "slip {} m", s.slip_m);
}
