//! The crate's main job: a quadruped walks over unknown random-wedge terrain, feeling
//! each foothold before it trusts it.
//!
//! `cargo run --release --example wedge_walk` walks a seeded field about 3 m long and
//! prints one line per foothold and a summary. `--fixed-cone 0.7` runs the open-source
//! controllers' configuration (flat-ground normal, one fixed mu, no exploration) on the
//! same terrain. `--robot assets/compact.toml` walks another robot (a robot file: URDF,
//! base link, legs, optional gait overrides); the default is the crate's own robot,
//! `assets/quadruped.toml`. `--rrd walk.rrd` (feature `rerun`) writes a 3-D recording for
//! the rerun viewer. The exit code is non-zero if the robot falls.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use haptic_foothold::locomotion::{FootholdDecision, RobotFile, stance_size};
#[cfg(feature = "rerun")]
use haptic_foothold::sim::recording::{RERUN_VERSION, ROBOT_RATE_HZ, RerunRecorder};
use haptic_foothold::sim::terrain::{Terrain, TerrainSettings};
use haptic_foothold::sim::{
    SimObserver, WalkEvent, WalkEventKind, WalkFoothold, WalkReport, WalkSettings, walk_observed,
};
use plotters::prelude::*;
use serde::Serialize;

/// Command-line flags.
#[derive(Parser, Debug)]
#[command(about = "Walk a quadruped over unknown random wedges, exploring each foothold")]
struct Args {
    /// The robot file (TOML: URDF path, base link, legs, optional gait overrides).
    /// Default: the crate's own robot, assets/quadruped.toml.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Seed of the terrain (and of the sensor noise, unless the config sets it).
    #[arg(long)]
    seed: Option<u64>,
    /// Distance to walk along x, m.
    #[arg(long)]
    length: Option<f64>,
    /// Write the report as JSON to this path.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write a top view (tiles shaded by mu, footholds by decision) as SVG to this path.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// A TOML file with any of the settings (see --print-config).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print the default settings as TOML and exit.
    #[arg(long)]
    print_config: bool,
    /// The open-source controllers' configuration: flat-ground normal and this fixed mu
    /// at every foothold, no exploration.
    #[arg(long)]
    fixed_cone: Option<f64>,
    /// Write a 3-D recording for the rerun viewer (rerun-sdk 0.36.3) to this path: terrain,
    /// robot, touches, fitted planes, slides, cones, forces and time series on the
    /// simulated-time timeline. Needs the `rerun` feature.
    #[arg(long)]
    rrd: Option<PathBuf>,
}

#[derive(Serialize)]
struct JsonFoothold<'a> {
    leg: &'a str,
    decision: FootholdDecision,
    reason: Option<String>,
    normal_err_sq: f64,
    mu_true: f64,
    mu_est: f64,
    touches: usize,
    slides: u32,
    stance_slip_mm: f64,
    friction_use_true: f64,
    friction_use_commanded: f64,
    mu_true_landed: f64,
    normal_err_sq_landed: f64,
    x: f64,
    y: f64,
}

#[derive(Serialize)]
struct JsonReport<'a> {
    robot: String,
    seed: u64,
    fell: bool,
    reached_goal: bool,
    stop_reason: &'a str,
    fixed_cone: Option<f64>,
    distance_m: f64,
    sim_time_s: f64,
    wall_time_s: f64,
    max_stance_slip_m: f64,
    /// Leaving out the slip during a push and the 0.5 s after it.
    max_stance_slip_outside_push_m: f64,
    detours: u32,
    recording: Option<String>,
    footholds: Vec<JsonFoothold<'a>>,
    /// The faults applied and the layer's reactions ([`WalkReport::events`]).
    events: &'a [WalkEvent],
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(fell) => {
            if fell {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn settings(args: &Args) -> Result<WalkSettings, Box<dyn std::error::Error>> {
    let mut s = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
            toml::from_str::<WalkSettings>(&text).map_err(|e| format!("{}: {e}", path.display()))?
        }
        None => WalkSettings::default(),
    };
    if let Some(seed) = args.seed {
        s.terrain.seed = seed;
        s.sensors.seed = seed;
    }
    if let Some(length) = args.length {
        s.length_m = length;
        s.terrain.x_range_m[1] = s.terrain.x_range_m[1].max(length + 1.0);
    }
    if let Some(mu) = args.fixed_cone {
        s.fixed_cone_mu = Some(mu);
    }
    s.validate().map_err(|e| format!("invalid settings: {e}"))?;
    Ok(s)
}

fn line(r: &WalkFoothold) -> String {
    let reason = r.reason.map(|x| format!(" {x:?}")).unwrap_or_default();
    format!(
        "{:>7.2} s  {}  {:<8} at ({:5.2}, {:5.2})  n* ({:+.3}, {:+.3}, {:.3}) n ({:+.3}, {:+.3}, {:.3})  mu* {:.2} mu {:.3}  touches {:2} slides {:2}{}",
        r.time_s,
        r.leg.short_name(),
        r.decision.name(),
        r.position_W.x,
        r.position_W.y,
        r.normal_true_W.x,
        r.normal_true_W.y,
        r.normal_true_W.z,
        r.normal_est_W.x,
        r.normal_est_W.y,
        r.normal_est_W.z,
        r.mu_true,
        r.mu_est,
        r.touches,
        r.slides,
        reason
    )
}

fn run(args: &Args) -> Result<bool, Box<dyn std::error::Error>> {
    if args.print_config {
        print!("{}", toml::to_string_pretty(&WalkSettings::default())?);
        return Ok(false);
    }
    let s = settings(args)?;
    let robot_path = args
        .robot
        .clone()
        .unwrap_or_else(RobotFile::quadruped_default_path);
    let robot = RobotFile::load(&robot_path)?;
    let model = robot.model()?;
    let resolved = s
        .resolve(&model, &robot.gait)
        .map_err(|e| format!("invalid settings for {}: {e}", robot_path.display()))?;
    let (length, width) = stance_size(&resolved.gait.nominal_feet_B);
    let roll_mm: Vec<String> = resolved
        .gait
        .stance_roll_B
        .iter()
        .map(|r| format!("{:.1}", 1e3 * r[0].hypot(r[1])))
        .collect();
    println!(
        "Robot {}: {:.2} kg, body height {:.3} m, stride {:.3} m, stance {:.3} x {:.3} m, stance roll {} mm (LF RF LH RH)",
        robot_path.display(),
        model.total_mass(),
        resolved.gait.body_height_m,
        resolved.gait.stride_m,
        length,
        width,
        roll_mm.join(" "),
    );
    println!(
        "Wedge walk: seed {}, {:.1} m, {} (inclination {:?} rad, mu {:?}, tiles {} m)",
        s.terrain.seed,
        s.length_m,
        match s.fixed_cone_mu {
            Some(mu) => format!("fixed cone mu = {mu}, no exploration"),
            None => "haptic cones".to_string(),
        },
        s.terrain.inclination_rad,
        s.terrain.mu,
        s.terrain.tile_size_m
    );
    if s.faults.any() {
        let f = &s.faults;
        println!(
            "Faults (seed {}): pushes of {} x weight for {} s every {} s on average; {} ice tiles (mu {}); explored tiles sink {} m with chance {}; sensor dropouts of {} ticks with chance {} per tick; weak leg {} at {} of its torque limits",
            f.seed,
            f.push_weight_fraction,
            f.push_duration_s,
            f.push_interval_s,
            f.ice_tiles,
            haptic_foothold::sim::faults::ICE_MU,
            f.sink_depth_m,
            f.sink_probability,
            f.sensor_dropout_ticks,
            f.sensor_dropout_probability,
            f.weak_leg.as_deref().unwrap_or("none"),
            f.weak_leg_factor
        );
    }
    // The recording's file is created before the walk: a bad path fails here.
    #[cfg(feature = "rerun")]
    let mut recorder = match &args.rrd {
        Some(path) => Some(RerunRecorder::create(path, &model)?),
        None => None,
    };
    #[cfg(not(feature = "rerun"))]
    if args.rrd.is_some() {
        return Err("--rrd needs the rerun feature: cargo run --release --features rerun --example wedge_walk -- --rrd PATH".into());
    }
    #[cfg(feature = "rerun")]
    let observer = recorder.as_mut().map(|r| r as &mut dyn SimObserver);
    #[cfg(not(feature = "rerun"))]
    let observer: Option<&mut dyn SimObserver> = None;
    let wall = std::time::Instant::now();
    let report = walk_observed(
        &model,
        &robot.gait,
        &s,
        &mut |r| println!("{}", line(r)),
        observer,
    )?;
    let wall_s = wall.elapsed().as_secs_f64();
    summary(&report, wall_s);
    #[cfg(feature = "rerun")]
    if let Some(recorder) = recorder {
        let path = recorder.path().display().to_string();
        let c = recorder.finish()?;
        println!(
            "wrote {path}: {} foothold decisions, {} touches, {} slides, {} robot frames at {} Hz (open it with `rerun {path}`, rerun-sdk {})",
            c.decisions, c.touches, c.slides, c.robot_frames, ROBOT_RATE_HZ, RERUN_VERSION
        );
    }
    if let Some(path) = &args.json {
        let footholds = report
            .footholds
            .iter()
            .map(|r| JsonFoothold {
                leg: r.leg.short_name(),
                decision: r.decision,
                reason: r.reason.map(|x| format!("{x:?}")),
                normal_err_sq: r.normal_err_sq,
                mu_true: r.mu_true,
                mu_est: r.mu_est,
                touches: r.touches,
                slides: r.slides,
                stance_slip_mm: r.stance_slip_m * 1e3,
                friction_use_true: r.friction_use_true,
                friction_use_commanded: r.friction_use_commanded,
                mu_true_landed: r.mu_true_landed,
                normal_err_sq_landed: r.normal_err_sq_landed,
                x: r.position_W.x,
                y: r.position_W.y,
            })
            .collect();
        let json = JsonReport {
            robot: robot_path.display().to_string(),
            seed: report.seed,
            fell: report.fell,
            reached_goal: report.reached_goal,
            stop_reason: &report.stop_reason,
            fixed_cone: s.fixed_cone_mu,
            distance_m: report.distance_m,
            sim_time_s: report.sim_time_s,
            wall_time_s: wall_s,
            max_stance_slip_m: report.max_stance_slip_m,
            max_stance_slip_outside_push_m: report.max_stance_slip_outside_push_m,
            detours: report.detours,
            recording: args.rrd.as_ref().map(|p| p.display().to_string()),
            footholds,
            events: &report.events,
        };
        std::fs::write(path, serde_json::to_string_pretty(&json)?)?;
        println!("wrote {}", path.display());
    }
    if let Some(path) = &args.svg {
        top_view(path, &s, &report)?;
        println!("wrote {}", path.display());
    }
    Ok(report.fell)
}

fn summary(r: &WalkReport, wall_s: f64) {
    let dropouts = r
        .events
        .iter()
        .filter(|e| matches!(e.kind, WalkEventKind::SensorDropout { .. }))
        .count();
    if dropouts > 0 {
        let reported = r
            .events
            .iter()
            .filter(|e| matches!(&e.kind, WalkEventKind::LayerFault { fault } if fault.starts_with("SensorDropout")))
            .count();
        println!(
            "sensor dropouts: {dropouts} applied, {reported} reported by the layer on resuming"
        );
    }
    for e in &r.events {
        let leg = e.leg.map_or("--", |l| l.short_name());
        match &e.kind {
            WalkEventKind::IceTile {
                tile,
                center_xy_m,
                mu_before,
                mu,
            } => println!(
                "fault {:7.2} s: tile {} at ({:.2}, {:.2}) iced, mu {:.2} -> {:.2}",
                e.time_s, tile.0, center_xy_m[0], center_xy_m[1], mu_before, mu
            ),
            WalkEventKind::FootholdOnFaultedTile {
                tile,
                decision,
                reason,
                mu_est,
                mu_true,
            } => println!(
                "reaction {:7.2} s: {leg} foothold on faulted tile {} {}{} (mu {:.3}, mu* {:.2})",
                e.time_s,
                tile.0,
                decision.name(),
                reason.map_or(String::new(), |r| format!(" ({r:?})")),
                mu_est,
                mu_true
            ),
            WalkEventKind::Push {
                force_W,
                duration_s,
                phase,
            } => println!(
                "fault {:7.2} s: push ({:.1}, {:.1}) N for {duration_s} s during {phase:?}",
                e.time_s, force_W[0], force_W[1]
            ),
            WalkEventKind::TileSank { tile, depth_m } => println!(
                "fault {:7.2} s: tile {} sank {depth_m} m after {leg} explored it",
                e.time_s, tile.0
            ),
            WalkEventKind::TileSinkSkipped { tile, standing } => println!(
                "fault {:7.2} s: tile {} not sunk ({} stands on it)",
                e.time_s,
                tile.0,
                standing.short_name()
            ),
            WalkEventKind::WeakLeg { factor } => {
                println!(
                    "fault {:7.2} s: {leg} weak, {factor} of its torque limits",
                    e.time_s
                )
            }
            WalkEventKind::LayerFault { fault } if !fault.starts_with("SensorDropout") => {
                println!("reaction {:7.2} s: {leg} {fault}", e.time_s)
            }
            WalkEventKind::StepAborted { phase } => {
                println!(
                    "reaction {:7.2} s: {leg} step aborted while {phase:?}",
                    e.time_s
                )
            }
            WalkEventKind::PutDown { position_W } => println!(
                "reaction {:7.2} s: {leg} put down at ({:.2}, {:.2}, {:.2})",
                e.time_s, position_W[0], position_W[1], position_W[2]
            ),
            WalkEventKind::PutDownSlid {
                displacement_m,
                normal_W,
            } => match normal_W {
                None => println!(
                    "reaction {:7.2} s: {leg} put-down foot slid {:.1} mm, held in place",
                    e.time_s,
                    1e3 * displacement_m
                ),
                Some(n) => println!(
                    "reaction {:7.2} s: {leg} put-down foot slid {:.1} mm, stands on with normal ({:.3}, {:.3}, {:.3})",
                    e.time_s,
                    1e3 * displacement_m,
                    n[0],
                    n[1],
                    n[2]
                ),
            },
            WalkEventKind::StepResumed => {
                println!("reaction {:7.2} s: {leg} step resumed", e.time_s)
            }
            WalkEventKind::Stopped { reason } => {
                println!("reaction {:7.2} s: stopped: {reason}", e.time_s)
            }
            WalkEventKind::Detour { waypoint_W } => println!(
                "reaction {:7.2} s: {leg} detour to ({:.2}, {:.2})",
                e.time_s, waypoint_W[0], waypoint_W[1]
            ),
            _ => {}
        }
    }
    if let Some(worst) = r
        .footholds
        .iter()
        .filter(|f| f.stance_slip_m > 0.0)
        .max_by(|a, b| a.stance_slip_m.total_cmp(&b.stance_slip_m))
    {
        println!(
            "largest stance slip: {:.3} mm, {} on its {} foothold of {:.2} s at ({:.2}, {:.2}) (mu* {:.2}, mu {:.3}; friction use of the true cone: contact force {:.2}, command {:.2})",
            worst.stance_slip_m * 1e3,
            worst.leg.short_name(),
            worst.decision.name(),
            worst.time_s,
            worst.position_W.x,
            worst.position_W.y,
            worst.mu_true,
            worst.mu_est,
            worst.friction_use_true,
            worst.friction_use_commanded
        );
    }
    let count = |d: FootholdDecision| r.footholds.iter().filter(|f| f.decision == d).count();
    let over = r
        .footholds
        .iter()
        .filter(|f| f.is_stance() && f.decision != FootholdDecision::Fixed && f.mu_est > f.mu_true)
        .count();
    println!(
        "\nsummary: {} — distance {:.2} m, simulated {:.1} s, wall {:.1} s, footholds {} (accepted {}, low margin {}, reused {}, rejected {}, fixed {}, returned {}), detours {}, stance footholds with mu above mu* {}, max stance-foot slip {:.3} mm, falls {}",
        r.stop_reason,
        r.distance_m,
        r.sim_time_s,
        wall_s,
        r.footholds.len(),
        count(FootholdDecision::Accepted),
        count(FootholdDecision::AcceptedLowMargin),
        count(FootholdDecision::Reused),
        count(FootholdDecision::Rejected),
        count(FootholdDecision::Fixed),
        count(FootholdDecision::Returned),
        r.detours,
        over,
        r.max_stance_slip_m * 1e3,
        u8::from(r.fell)
    );
    // Against the tile the foot stood on (its last contact point), not the one under the
    // foothold's centre: they differ near a tile boundary.
    let landed: Vec<&WalkFoothold> = r
        .footholds
        .iter()
        .filter(|f| {
            f.is_stance() && f.decision != FootholdDecision::Fixed && f.mu_true_landed.is_finite()
        })
        .collect();
    let above = |margin: f64| {
        landed
            .iter()
            .filter(|f| f.mu_est > f.mu_true_landed + margin)
            .count()
    };
    println!(
        "stance footholds against the tile the foot stood on: {}, with mu above its mu* {}, above mu* + 0.01 {}",
        landed.len(),
        above(0.0),
        above(0.01)
    );
}

/// Top view: tiles shaded by mu (darker = more grip), footholds marked by decision.
fn top_view(
    path: &PathBuf,
    s: &WalkSettings,
    r: &WalkReport,
) -> Result<(), Box<dyn std::error::Error>> {
    let terrain = Terrain::new(&TerrainSettings::RandomWedges(s.terrain.clone()))?;
    let [x0, x1] = s.terrain.x_range_m;
    let [y0, y1] = s.terrain.y_range_m;
    let scale = 160.0;
    let w = ((x1 - x0) * scale) as u32 + 120;
    let h = ((y1 - y0) * scale) as u32 + 80;
    let root = SVGBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("seed {} — tiles shaded by mu (0.3 light … 0.9 dark); footholds: green accepted, orange low margin, blue reused, red rejected, grey fixed", s.terrain.seed),
            ("sans-serif", 14),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x, m")
        .y_desc("y, m")
        .draw()?;
    for tile in terrain.tiles() {
        let t = ((tile.mu - 0.2) / 0.8).clamp(0.0, 1.0);
        let g = (235.0 - 170.0 * t) as u8;
        let hx = 0.5 * tile.size_xy_m[0];
        let hy = 0.5 * tile.size_xy_m[1];
        let c = tile.center_xy_m;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(c[0] - hx, c[1] - hy), (c[0] + hx, c[1] + hy)],
            RGBColor(g, g, g.saturating_add(20)).filled(),
        )))?;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(c[0] - hx, c[1] - hy), (c[0] + hx, c[1] + hy)],
            RGBColor(180, 180, 180).stroke_width(1),
        )))?;
    }
    for f in &r.footholds {
        let color = match f.decision {
            FootholdDecision::Accepted => RGBColor(0, 160, 0),
            FootholdDecision::AcceptedLowMargin => RGBColor(240, 150, 0),
            FootholdDecision::Reused | FootholdDecision::Returned => RGBColor(0, 80, 220),
            FootholdDecision::Rejected | FootholdDecision::GivenUp => RGBColor(220, 0, 0),
            FootholdDecision::Fixed => RGBColor(90, 90, 90),
        };
        chart.draw_series(std::iter::once(Circle::new(
            (f.position_W.x, f.position_W.y),
            4,
            color.filled(),
        )))?;
    }
    root.present()?;
    Ok(())
}
