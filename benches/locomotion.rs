//! The locomotion layer's control tick, controller included.
//!
//! 1. Per phase: the crate's robot walks a seeded wedge field in the simulator (default
//!    0.6 m; `HF_BENCH_WALK_M` sets it) and every `HapticCrawl::step` is timed; the
//!    table gives p50 / p99 / max per phase (stance, COM shift, swing, touch, slide, judge,
//!    recall, landing). Percentiles of single ticks are what a real-time budget needs, so
//!    this part times with `Instant` rather than criterion.
//! 2. criterion, side by side in one run: one standing tick of the layer
//!    (`locomotion/standing_tick`) against the controller alone on the same state
//!    (`locomotion/controller_alone`), so their ratio is the layer's overhead.
//!
//! `cargo bench --bench locomotion`

use std::collections::BTreeMap;
use std::hint::black_box;
use std::time::Instant;

use criterion::Criterion;
use haptic_foothold::FrictionCone;
use haptic_foothold::locomotion::{HapticCrawl, PhaseKind, RobotFile};
use haptic_foothold::sim::{WalkSettings, walk_world};
use haptic_foothold::wbc::{Controller, ControllerInput, LegCommand, RobotState, TrunkTarget};
use nalgebra::Vector3;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

fn phase_table() -> Result<(), Box<dyn std::error::Error>> {
    let length: f64 = std::env::var("HF_BENCH_WALK_M")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.6);
    let robot = RobotFile::load(RobotFile::quadruped_default_path())?;
    let model = robot.model()?;
    let settings = WalkSettings {
        length_m: length,
        ..Default::default()
    };
    let resolved = settings.resolve(&model, &robot.gait)?;
    let mut world = walk_world(&model, &settings, &resolved)?;
    let cone = FrictionCone::new(Vector3::z(), settings.terrain.start_mu, 0.0)?;
    let goal = Vector3::new(settings.terrain.start_center_m[0] + length, 0.0, 0.0);
    let mut crawl = HapticCrawl::new(&model, resolved, cone, goal)?;
    let mut times: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut all = Vec::new();
    while !crawl.is_stopped() && world.time() < 300.0 && !world.record().fell {
        let state = world.sense();
        let before = crawl.phase();
        let t0 = Instant::now();
        let out = crawl.step(&state)?;
        let us = t0.elapsed().as_secs_f64() * 1e6;
        let name = match before {
            PhaseKind::Settling => "stance",
            PhaseKind::ComShift => "com_shift",
            PhaseKind::Swinging => "swing",
            PhaseKind::Touching => "touch",
            PhaseKind::Sliding => "slide",
            PhaseKind::Judging => "judge",
            PhaseKind::Recalling => "recall",
            PhaseKind::Landing => "landing",
            PhaseKind::Stopped => "stopped",
        };
        times.entry(name.to_string()).or_default().push(us);
        all.push(us);
        world.apply(&out.tau)?;
        world.step_control_period()?;
    }
    println!(
        "locomotion tick by phase ({length} m walk, {:.1} s simulated, controller included), µs:",
        world.time()
    );
    println!(
        "{:<10} {:>7} {:>8} {:>8} {:>8}",
        "phase", "ticks", "p50", "p99", "max"
    );
    for (name, v) in times
        .iter_mut()
        .chain(std::iter::once((&"all".to_string(), &mut all)))
    {
        v.sort_by(f64::total_cmp);
        println!(
            "{:<10} {:>7} {:>8.1} {:>8.1} {:>8.1}",
            name,
            v.len(),
            percentile(v, 0.5),
            percentile(v, 0.99),
            v.last().copied().unwrap_or(f64::NAN)
        );
    }
    Ok(())
}

fn criterion_part(c: &mut Criterion) -> Result<(), Box<dyn std::error::Error>> {
    let robot = RobotFile::load(RobotFile::quadruped_default_path())?;
    let model = robot.model()?;
    let resolved = WalkSettings::default().resolve(&model, &robot.gait)?;
    let q = nalgebra::SVector::<f64, 12>::from_column_slice(&resolved.gait.standing_q);
    let p = Vector3::new(0.0, 0.0, resolved.gait.standing_base_height_m - 0.0);
    let cone = FrictionCone::new(Vector3::z(), 0.8, 0.0)?;
    let mut controller = Controller::new(model.clone(), resolved.controller.clone())?;
    let mut crawl = HapticCrawl::new(&model, resolved, cone, Vector3::new(100.0, 0.0, 0.0))?;
    let mut t = 0.0;
    let mut g = c.benchmark_group("locomotion");
    g.bench_function("standing_tick", |b| {
        b.iter(|| {
            t += 1e-6;
            let state = RobotState::at_rest(t, p, nalgebra::UnitQuaternion::identity(), q);
            black_box(crawl.step(black_box(&state)).map(|o| o.tau).ok());
        })
    });
    let trunk = TrunkTarget::hold(p, nalgebra::UnitQuaternion::identity());
    g.bench_function("controller_alone", |b| {
        b.iter(|| {
            let state = RobotState::at_rest(0.0, p, nalgebra::UnitQuaternion::identity(), q);
            black_box(
                controller
                    .step(black_box(&ControllerInput {
                        state,
                        trunk,
                        legs: [LegCommand::Stance(cone); 4],
                    }))
                    .map(|o| o.tau)
                    .ok(),
            );
        })
    });
    g.finish();
    Ok(())
}

fn main() {
    if let Err(e) = phase_table() {
        eprintln!("phase table: {e}");
    }
    let mut c = Criterion::default().configure_from_args();
    if let Err(e) = criterion_part(&mut c) {
        eprintln!("criterion: {e}");
    }
    c.final_summary();
}
