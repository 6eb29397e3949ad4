//! Simulated seconds per wall second of the standing robot (rapier multibody, SOCP
//! controller at 400 Hz, default sensor noise) at physics steps of 1 ms and 2.5 ms.
//! One iteration simulates 1 s, so the median time per iteration is the inverse of the
//! real-time factor; the factor itself is printed at the end of each group.
//!
//! Group `sim_overhead`, side by side in one run, from the same world state: the wedge
//! walk's default field and the crate's robot (`HF_BENCH_ROBOT=PATH` for another robot
//! file) at the first tick of its first exploration, standing on three legs while the
//! fourth probes.
//! - `walk_driver`: one simulated second of the walk's driver loop
//!   ([`haptic_foothold::sim::WalkDriver::tick`]: sensing, the locomotion layer with its
//!   controller and probe, the physics, the evaluation record). Every timed tick must be
//!   an exploration tick (touch, slide or judge), or the bench fails.
//! - `bare_physics`: the same world stepped for one simulated second with a constant
//!   joint-PD hold and nothing else ([`haptic_foothold::sim::SimWorld::step_bare_joint_pd`]).
//!
//! `bare_physics / walk_driver` (printed) is the share of the walk's time that is
//! physics.

use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use haptic_foothold::FrictionCone;
use haptic_foothold::locomotion::{PhaseKind, RobotFile};
use haptic_foothold::sim::{
    MonitorSettings, PhysicsSettings, SimSettings, SimWorld, StandingSettings, TerrainSettings,
    WalkDriver, WalkSettings,
};
use haptic_foothold::wbc::{
    Controller, ControllerInput, ControllerSettings, LegCommand, RobotModel, TrunkTarget,
};
use nalgebra::Vector3;

struct Standing {
    world: SimWorld,
    controller: Controller,
    trunk: TrunkTarget,
    legs: [LegCommand; 4],
}

impl Standing {
    fn new(dt_s: f64) -> Self {
        let model = RobotModel::quadruped().unwrap();
        let settings = SimSettings {
            terrain: TerrainSettings::flat(0.7),
            physics: PhysicsSettings {
                dt_s,
                ..Default::default()
            },
            monitor: MonitorSettings {
                record_trace: false,
                ..Default::default()
            },
            ..Default::default()
        };
        let mut world = SimWorld::new(&model, settings).unwrap();
        let start = world.stand(&StandingSettings::default()).unwrap();
        let controller = Controller::new(model, ControllerSettings::default()).unwrap();
        let cone = FrictionCone::exact(Vector3::z(), 0.7).unwrap();
        Self {
            world,
            controller,
            trunk: TrunkTarget::hold(start.p_WB, start.R_WB),
            legs: [LegCommand::Stance(cone); 4],
        }
    }

    /// Simulates `seconds` of standing.
    fn run(&mut self, seconds: f64) {
        let end = self.world.time() + seconds;
        while self.world.time() < end - 1e-9 {
            let sensors = self.world.sense();
            let out = self
                .controller
                .step(&ControllerInput {
                    state: sensors,
                    trunk: self.trunk,
                    legs: self.legs,
                })
                .unwrap();
            self.world.apply(&out.tau).unwrap();
            self.world.step_control_period().unwrap();
        }
        assert!(!self.world.record().fell);
    }
}

fn standing(c: &mut Criterion) {
    let mut group = c.benchmark_group("sim_standing_1s");
    group.sample_size(10);
    for (name, dt) in [("dt_1ms", 1e-3), ("dt_2.5ms", 2.5e-3)] {
        let mut s = Standing::new(dt);
        s.run(0.5);
        group.bench_function(BenchmarkId::from_parameter(name), |b| b.iter(|| s.run(1.0)));
        let t0 = std::time::Instant::now();
        s.run(5.0);
        let wall = t0.elapsed().as_secs_f64();
        println!(
            "{name}: {:.1} simulated s per wall s (5 s simulated in {wall:.2} s)",
            5.0 / wall
        );
    }
    group.finish();
}

/// The bare hold's joint stiffness, N·m/rad, and damping, N·m·s/rad: stiff enough that
/// the trunk stays within 2 cm of where it was for the simulated second (asserted), so
/// that the physics sees the same contacts as the walk.
const HOLD_KP: f64 = 200.0;
const HOLD_KD: f64 = 2.0;

fn probing(phase: PhaseKind) -> bool {
    matches!(
        phase,
        PhaseKind::Touching | PhaseKind::Sliding | PhaseKind::Judging
    )
}

/// A walk driver at the first tick of its first exploration.
fn probing_driver(robot: &RobotFile, settings: &WalkSettings) -> WalkDriver {
    let model = robot.model().unwrap();
    let mut d = WalkDriver::new(&model, &robot.gait, settings).unwrap();
    while !probing(d.crawl().phase()) {
        assert!(
            d.tick(&mut |_| {}, None).unwrap(),
            "the walk ended before exploring"
        );
    }
    d
}

fn overhead(c: &mut Criterion) {
    let path = std::env::var("HF_BENCH_ROBOT")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| RobotFile::quadruped_default_path());
    let robot = RobotFile::load(&path).unwrap();
    let settings = WalkSettings::default();
    let period = settings.physics.control_period_s;
    let ticks = (1.0 / period).round() as usize;
    let mut group = c.benchmark_group("sim_overhead");
    group.sample_size(10);
    // About 0.5 s per iteration (plus the untimed walk to the first exploration).
    group.warm_up_time(Duration::from_secs(2));
    group.measurement_time(Duration::from_secs(12));
    group.bench_function("walk_driver", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let mut d = probing_driver(&robot, &settings);
                let t0 = Instant::now();
                for _ in 0..ticks {
                    d.tick(&mut |_| {}, None).unwrap();
                }
                total += t0.elapsed();
                assert!(
                    probing(d.crawl().phase()),
                    "the exploration ended within the timed second"
                );
            }
            total
        })
    });
    group.bench_function("bare_physics", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let mut d = probing_driver(&robot, &settings);
                let world = d.world_mut();
                let q = world.ground_truth().state.q;
                let z0 = world.ground_truth().state.p_WB.z;
                let t0 = Instant::now();
                world.step_bare_joint_pd(&q, HOLD_KP, HOLD_KD, 1.0).unwrap();
                total += t0.elapsed();
                let dz = world.ground_truth().state.p_WB.z - z0;
                assert!(dz.abs() < 0.02, "the hold let the trunk move {dz} m");
            }
            total
        })
    });
    group.finish();
    // The ratio from this run's own medians (criterion's estimates files).
    let median = |id: &str| -> Option<f64> {
        let p = format!("target/criterion/sim_overhead/{id}/new/estimates.json");
        let text = std::fs::read_to_string(p).ok()?;
        let v: serde_json::Value = serde_json::from_str(&text).ok()?;
        v["median"]["point_estimate"].as_f64()
    };
    if let (Some(w), Some(b)) = (median("walk_driver"), median("bare_physics")) {
        println!(
            "sim_overhead: walk_driver {:.1} ms, bare_physics {:.1} ms per simulated second; bare_physics / walk_driver = {:.3}",
            w * 1e-6,
            b * 1e-6,
            b / w
        );
    }
}

criterion_group!(benches, standing, overhead);
criterion_main!(benches);
