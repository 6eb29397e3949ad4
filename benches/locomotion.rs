//! The locomotion layer's control tick, controller included.
//!
//! 1. Per phase: the crate's robot walks a seeded wedge field in the simulator (default
//!    0.6 m; `HF_BENCH_WALK_M` sets it; `HF_BENCH_ROBOT=PATH` walks another robot file)
//!    and every `HapticCrawl::step` is timed; the
//!    measurements are recorded and replayed into a fresh layer with nothing between the
//!    ticks (the layer is deterministic: the same phases, the same work; a phase mismatch
//!    is an error). Two tables give p50 / p99 / max per phase (stance, COM shift, swing,
//!    touch, slide, judge, recall, landing): the replay first, then the ticks as timed
//!    inside the walk. Percentiles of single ticks are what a real-time budget needs, so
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

fn phase_name(p: PhaseKind) -> &'static str {
    match p {
        PhaseKind::Settling => "stance",
        PhaseKind::ComShift => "com_shift",
        PhaseKind::Swinging => "swing",
        PhaseKind::Touching => "touch",
        PhaseKind::Sliding => "slide",
        PhaseKind::Judging => "judge",
        PhaseKind::Recalling => "recall",
        PhaseKind::Landing => "landing",
        PhaseKind::PuttingDown => "put_down",
        PhaseKind::Steadying => "steady",
        PhaseKind::Stopped => "stopped",
    }
}

fn print_table(title: &str, times: &mut BTreeMap<String, Vec<f64>>, all: &mut Vec<f64>) {
    println!("{title}");
    println!(
        "{:<10} {:>7} {:>8} {:>8} {:>8}",
        "phase", "ticks", "p50", "p99", "max"
    );
    let all_name = "all".to_string();
    for (name, v) in times.iter_mut().chain(std::iter::once((&all_name, all))) {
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
}

fn phase_table() -> Result<(), Box<dyn std::error::Error>> {
    let length: f64 = std::env::var("HF_BENCH_WALK_M")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.6);
    // `HF_BENCH_ROBOT=assets/compact.toml` times another robot's walk.
    let robot_path = std::env::var("HF_BENCH_ROBOT")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| RobotFile::quadruped_default_path());
    let robot = RobotFile::load(&robot_path)?;
    let model = robot.model()?;
    let settings = WalkSettings {
        length_m: length,
        ..Default::default()
    };
    let resolved = settings.resolve(&model, &robot.gait)?;
    let mut world = walk_world(&model, &settings, &resolved)?;
    let cone = FrictionCone::new(Vector3::z(), settings.terrain.start_mu, 0.0)?;
    let goal = Vector3::new(settings.terrain.start_center_m[0] + length, 0.0, 0.0);
    let mut crawl = HapticCrawl::new(&model, resolved.clone(), cone, goal)?;
    // Pass 1: the walk in the simulator, every tick timed there (the simulator's step
    // runs on the same core between ticks), and the measurements recorded.
    let mut in_sim: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut states = Vec::new();
    let mut phases = Vec::new();
    while !crawl.is_stopped() && world.time() < 300.0 && !world.record().fell {
        let state = world.sense();
        let before = crawl.phase();
        let t0 = Instant::now();
        let out = crawl.step(&state)?;
        let us = t0.elapsed().as_secs_f64() * 1e6;
        in_sim
            .entry(phase_name(before).to_string())
            .or_default()
            .push(us);
        states.push(state);
        phases.push(before);
        world.apply(&out.tau)?;
        world.step_control_period()?;
    }
    // Pass 2: the same measurements replayed into a fresh layer, nothing else running
    // between ticks (a robot's loop without a simulator). The layer is deterministic, so
    // it goes through the same phases and does the same work.
    let mut replay = HapticCrawl::new(&model, resolved, cone, goal)?;
    let mut times: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut all = Vec::new();
    let mut mismatched = 0usize;
    for (state, phase) in states.iter().zip(&phases) {
        let before = replay.phase();
        if before != *phase {
            mismatched += 1;
        }
        let t0 = Instant::now();
        black_box(replay.step(black_box(state))?);
        let us = t0.elapsed().as_secs_f64() * 1e6;
        times
            .entry(phase_name(before).to_string())
            .or_default()
            .push(us);
        all.push(us);
    }
    if mismatched > 0 {
        return Err(format!("the replay left the walk's phases on {mismatched} ticks").into());
    }
    let mut all_in_sim: Vec<f64> = in_sim.values().flatten().copied().collect();
    print_table(
        &format!(
            "locomotion tick by phase ({}, {length} m walk, {:.1} s simulated, controller \
             included), replayed without the simulator, µs:",
            robot_path.display(),
            world.time()
        ),
        &mut times,
        &mut all,
    );
    print_table(
        "the same ticks timed inside the simulated walk (rapier's step between ticks), µs:",
        &mut in_sim,
        &mut all_in_sim,
    );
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
