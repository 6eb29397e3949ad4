//! Simulated seconds per wall second of the standing robot (rapier multibody, SOCP
//! controller at 400 Hz, default sensor noise) at physics steps of 1 ms and 2.5 ms.
//! One iteration simulates 1 s, so the median time per iteration is the inverse of the
//! real-time factor; the factor itself is printed at the end of each group.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use haptic_foothold::FrictionCone;
use haptic_foothold::sim::{
    MonitorSettings, PhysicsSettings, SimSettings, SimWorld, StandingSettings, TerrainSettings,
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

criterion_group!(benches, standing);
criterion_main!(benches);
