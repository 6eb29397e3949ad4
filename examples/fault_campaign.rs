//! The fault campaign (issue 14): the wedge walk with each fault of `[faults]` alone, over
//! seeds, on one robot, and a table of what happened.
//!
//! `cargo run --release --example fault_campaign -- --robot assets/compact.toml --seeds 0-4`
//! walks the five faults of the README's campaign (pushes of 0.15 of the weight, 2 ice
//! tiles, sinking with chance 0.2, sensor dropouts with chance 0.002 per tick, a weak left
//! front leg at 0.7 of its torque limits) on seeds 0–4: seed `s` seeds the terrain, the
//! sensor noise and the faults. `--fault NAME=TOML` replaces the list with your own
//! (repeatable; the TOML is the `[faults]` table's body, e.g.
//! `--fault "mix=push_weight_fraction = 0.1\nice_tiles = 1"`). Each walk prints one line;
//! the table follows as Markdown (`--markdown PATH` writes it, `--json PATH` writes every
//! walk's row and its events). Walks run two at a time (`--jobs`). The exit code is
//! non-zero if the robot fell in any walk.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;

use clap::Parser;
use haptic_foothold::locomotion::RobotFile;
use haptic_foothold::planning::RejectReason;
use haptic_foothold::sim::{FaultSettings, WalkEventKind, WalkReport, WalkSettings, walk};
use serde::Serialize;

/// Command-line flags.
#[derive(Parser, Debug)]
#[command(about = "Walk the wedge field with each fault alone, over seeds, and tabulate")]
struct Args {
    /// The robot file. Default: the crate's own robot, assets/quadruped.toml.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Seeds: a list and ranges, e.g. "0-4" or "0,3,7-9".
    #[arg(long, default_value = "0-4")]
    seeds: String,
    /// Distance to walk along x, m (default: the settings' length_m).
    #[arg(long)]
    length: Option<f64>,
    /// A TOML file with the walk's settings other than the faults (see wedge_walk
    /// --print-config); its `[faults]` section is replaced by each fault's.
    #[arg(long)]
    config: Option<PathBuf>,
    /// A fault of the campaign, `NAME=TOML` (the `[faults]` body; `seed` is set per walk).
    /// Repeatable; replaces the default five.
    #[arg(long = "fault")]
    faults: Vec<String>,
    /// Walks run at once.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Write the table as Markdown to this path.
    #[arg(long)]
    markdown: Option<PathBuf>,
    /// Write every walk's row and events as JSON to this path.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// The README's campaign.
const DEFAULT_FAULTS: [(&str, &str); 5] = [
    ("push 0.15", "push_weight_fraction = 0.15"),
    ("ice 2", "ice_tiles = 2"),
    ("sink 0.2", "sink_probability = 0.2"),
    ("dropout 0.002", "sensor_dropout_probability = 0.002"),
    ("weak LF 0.7", "weak_leg = \"LF\"\nweak_leg_factor = 0.7"),
];

/// One walk of the campaign.
#[derive(Debug, Clone, Serialize)]
struct Row {
    fault: String,
    seed: u64,
    fell: bool,
    reached_goal: bool,
    stop_reason: String,
    distance_m: f64,
    sim_time_s: f64,
    /// Largest stance slip, m.
    max_stance_slip_m: f64,
    /// The same outside pushes and the 0.5 s after each, m.
    max_stance_slip_outside_push_m: f64,
    /// Faults applied (events of the world).
    faults_applied: usize,
    /// The layer's reactions, in words.
    reactions: String,
    /// Stance footholds on an iced tile with mu_est above 0.11 (the bar is 0).
    stance_on_ice_above_0_11: usize,
    events: Vec<haptic_foothold::sim::WalkEvent>,
}

fn parse_seeds(text: &str) -> Result<Vec<u64>, String> {
    let mut seeds = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let bad = || format!("bad seed list {text:?}: {part:?}");
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (u64, u64) =
                    (a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?);
                if b < a || b - a > 10_000 {
                    return Err(bad());
                }
                seeds.extend(a..=b);
            }
            None => seeds.push(part.parse().map_err(|_| bad())?),
        }
    }
    if seeds.is_empty() {
        return Err(format!("no seeds in {text:?}"));
    }
    Ok(seeds)
}

fn parse_fault(text: &str) -> Result<(String, FaultSettings), String> {
    let (name, body) = text
        .split_once('=')
        .ok_or_else(|| format!("a fault is NAME=TOML, got {text:?}"))?;
    let body = body.replace("\\n", "\n");
    let f: FaultSettings = toml::from_str(&body).map_err(|e| format!("fault {name:?}: {e}"))?;
    f.validate().map_err(|e| format!("fault {name:?}: {e}"))?;
    Ok((name.trim().to_string(), f))
}

/// The layer's reactions of a walk, counted, in words.
fn reactions(r: &WalkReport) -> String {
    let mut counts: Vec<(String, usize)> = Vec::new();
    let mut add = |k: String| match counts.iter_mut().find(|(n, _)| *n == k) {
        Some((_, c)) => *c += 1,
        None => counts.push((k, 1)),
    };
    for e in &r.events {
        match &e.kind {
            WalkEventKind::FootholdOnFaultedTile {
                decision, reason, ..
            } => add(match reason {
                Some(reason) => format!("{} {}", decision.name(), reject_label(reason)),
                None => decision.name().to_string(),
            }),
            WalkEventKind::LayerFault { fault } => add(reason_name(fault)),
            WalkEventKind::StepAborted { .. } => add("aborted".into()),
            WalkEventKind::PutDown { .. } => add("put down".into()),
            WalkEventKind::PutDownSlid { .. } => add("put-down slid".into()),
            WalkEventKind::StepResumed => add("resumed".into()),
            WalkEventKind::Detour { .. } => add("detour".into()),
            _ => {}
        }
    }
    if counts.is_empty() {
        return "none".into();
    }
    counts
        .iter()
        .map(|(k, c)| format!("{k} ×{c}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A rejection's name; a foot that slid under a landing press also says which press
/// (`ahead`: at the stance roll's far end; `reversed`: the second of its pair).
fn reject_label(reason: &RejectReason) -> String {
    match *reason {
        RejectReason::SlidUnderLoad {
            ahead, reversed, ..
        } => format!(
            "SlidUnderLoad{}{}",
            if ahead { " ahead" } else { "" },
            if reversed { " reversed" } else { "" }
        ),
        other => reason_name(&format!("{other:?}")),
    }
}

/// The variant's name of a Debug string (`Name { .. }` or `Name(..)`).
fn reason_name(debug: &str) -> String {
    debug
        .split([' ', '(', '{'])
        .next()
        .unwrap_or(debug)
        .to_string()
}

fn one_walk(
    robot: &RobotFile,
    base: &WalkSettings,
    name: &str,
    fault: &FaultSettings,
    seed: u64,
) -> Result<Row, String> {
    let model = robot.model().map_err(|e| e.to_string())?;
    let mut s = base.clone();
    s.terrain.seed = seed;
    s.sensors.seed = seed;
    s.faults = FaultSettings {
        seed,
        ..fault.clone()
    };
    let r = walk(&model, &robot.gait, &s, &mut |_| {})
        .map_err(|e| format!("{name} seed {seed}: {e}"))?;
    let iced: Vec<_> = r
        .events
        .iter()
        .filter_map(|e| match e.kind {
            WalkEventKind::IceTile { tile, .. } => Some(tile),
            _ => None,
        })
        .collect();
    let faulted_above = r
        .events
        .iter()
        .filter(|e| {
            matches!(&e.kind, WalkEventKind::FootholdOnFaultedTile { tile, decision, mu_est, .. }
                if iced.contains(tile) && decision.is_stance() && *mu_est > 0.11)
        })
        .count();
    let applied = r
        .events
        .iter()
        .filter(|e| {
            matches!(
                e.kind,
                WalkEventKind::Push { .. }
                    | WalkEventKind::IceTile { .. }
                    | WalkEventKind::TileSank { .. }
                    | WalkEventKind::SensorDropout { .. }
                    | WalkEventKind::WeakLeg { .. }
            )
        })
        .count();
    Ok(Row {
        fault: name.to_string(),
        seed,
        fell: r.fell,
        reached_goal: r.reached_goal,
        stop_reason: r.stop_reason.clone(),
        distance_m: r.distance_m,
        sim_time_s: r.sim_time_s,
        max_stance_slip_m: r.max_stance_slip_m,
        max_stance_slip_outside_push_m: r.max_stance_slip_outside_push_m,
        faults_applied: applied,
        reactions: reactions(&r),
        stance_on_ice_above_0_11: faulted_above,
        events: r.events,
    })
}

fn markdown(robot: &str, length_m: f64, rows: &[Row]) -> String {
    let mut t = format!(
        "Robot `{robot}`, {length_m} m walks; seed s seeds the terrain, the sensor noise and the faults.\n\n\
         | fault | seed | fell | distance (m) | stop | stance slip (mm) | slip outside pushes (mm) | faults applied | reactions |\n\
         |---|---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        t += &format!(
            "| {} | {} | {} | {:.2} | {} | {:.3} | {:.3} | {} | {} |\n",
            r.fault,
            r.seed,
            if r.fell { "**yes**" } else { "no" },
            r.distance_m,
            r.stop_reason,
            1e3 * r.max_stance_slip_m,
            1e3 * r.max_stance_slip_outside_push_m,
            r.faults_applied,
            r.reactions
        );
    }
    t += "\nWorst per fault:\n\n| fault | falls | worst stance slip (mm) | worst outside pushes (mm) | stance footholds on ice with mu > 0.11 |\n|---|---|---|---|---|\n";
    let mut names: Vec<&str> = Vec::new();
    for r in rows {
        if !names.contains(&r.fault.as_str()) {
            names.push(&r.fault);
        }
    }
    for n in names {
        let of: Vec<&Row> = rows.iter().filter(|r| r.fault == n).collect();
        let worst = |f: fn(&Row) -> f64| {
            of.iter()
                .map(|r| (f(r), r.seed))
                .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a })
        };
        let (s, ss) = worst(|r| r.max_stance_slip_m);
        let (o, os) = worst(|r| r.max_stance_slip_outside_push_m);
        t += &format!(
            "| {n} | {} of {} | {:.3} (seed {ss}) | {:.3} (seed {os}) | {} |\n",
            of.iter().filter(|r| r.fell).count(),
            of.len(),
            1e3 * s,
            1e3 * o,
            of.iter().map(|r| r.stance_on_ice_above_0_11).sum::<usize>()
        );
    }
    t
}

fn run(args: &Args) -> Result<bool, Box<dyn std::error::Error>> {
    let seeds = parse_seeds(&args.seeds)?;
    let faults: Vec<(String, FaultSettings)> = if args.faults.is_empty() {
        DEFAULT_FAULTS
            .iter()
            .map(|(n, b)| parse_fault(&format!("{n}={b}")))
            .collect::<Result<_, _>>()?
    } else {
        args.faults
            .iter()
            .map(|f| parse_fault(f))
            .collect::<Result<_, _>>()?
    };
    if args.jobs == 0 || args.jobs > 64 {
        return Err(format!("--jobs must be in 1..=64, got {}", args.jobs).into());
    }
    let mut base = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
            toml::from_str::<WalkSettings>(&text).map_err(|e| format!("{}: {e}", path.display()))?
        }
        None => WalkSettings::default(),
    };
    if let Some(length) = args.length {
        base.length_m = length;
        base.terrain.x_range_m[1] = base.terrain.x_range_m[1].max(length + 1.0);
    }
    base.validate()
        .map_err(|e| format!("invalid settings: {e}"))?;
    let robot_path = args
        .robot
        .clone()
        .unwrap_or_else(RobotFile::quadruped_default_path);
    let robot = RobotFile::load(&robot_path)?;
    // Every setting is checked before the first walk: a fault the robot cannot honour
    // (more ice tiles than the line has, ...) fails a walk, not the validation.
    let model = robot.model()?;
    base.resolve(&model, &robot.gait)
        .map_err(|e| format!("invalid settings for {}: {e}", robot_path.display()))?;
    println!(
        "Fault campaign: {} ({:.2} kg), {} m walks, seeds {:?}, faults: {}",
        robot_path.display(),
        model.total_mass(),
        base.length_m,
        seeds,
        faults
            .iter()
            .map(|f| f.0.as_str())
            .collect::<Vec<_>>()
            .join("; ")
    );
    let jobs: Vec<(usize, usize)> = (0..faults.len())
        .flat_map(|f| (0..seeds.len()).map(move |s| (f, s)))
        .collect();
    let next = Mutex::new(0usize);
    let results: Mutex<Vec<Option<Result<Row, String>>>> = Mutex::new(vec![None; jobs.len()]);
    std::thread::scope(|scope| {
        for _ in 0..args.jobs.min(jobs.len()) {
            scope.spawn(|| {
                loop {
                    let k = {
                        let Ok(mut n) = next.lock() else { return };
                        let k = *n;
                        *n += 1;
                        k
                    };
                    let Some(&(f, s)) = jobs.get(k) else { return };
                    let (name, fault) = &faults[f];
                    let row = one_walk(&robot, &base, name, fault, seeds[s]);
                    if let Ok(r) = &row {
                        println!(
                            "{:<14} seed {:>3}: {} — distance {:.2} m, slip {:.3} mm (outside pushes {:.3} mm), {} faults, reactions: {}",
                            r.fault,
                            r.seed,
                            if r.fell { "FELL".to_string() } else { r.stop_reason.clone() },
                            r.distance_m,
                            1e3 * r.max_stance_slip_m,
                            1e3 * r.max_stance_slip_outside_push_m,
                            r.faults_applied,
                            r.reactions
                        );
                    }
                    if let Ok(mut all) = results.lock() {
                        all[k] = Some(row);
                    }
                }
            });
        }
    });
    let mut rows = Vec::new();
    for r in results.into_inner().map_err(|_| "a walk thread panicked")? {
        match r {
            Some(Ok(row)) => rows.push(row),
            Some(Err(e)) => return Err(e.into()),
            None => return Err("a walk did not run".into()),
        }
    }
    let table = markdown(&robot_path.display().to_string(), base.length_m, &rows);
    println!("\n{table}");
    if let Some(path) = &args.markdown {
        std::fs::write(path, &table)?;
        println!("wrote {}", path.display());
    }
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&rows)?)?;
        println!("wrote {}", path.display());
    }
    Ok(rows.iter().any(|r| r.fell))
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(fell) => {
            if fell {
                ExitCode::FAILURE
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
