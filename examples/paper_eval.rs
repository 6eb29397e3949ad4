//! The paper's two simulated experiments, in the rapier simulator, with more trials:
//! the surface normal on slopes 0.1–0.5 rad and the friction coefficient for
//! mu* in {0.4, …, 0.8}, for both normal criteria and both friction strategies, with the
//! simulator's default sensor noise on and off. Prints the paper's figures beside ours,
//! writes the tables as JSON and SVG figures like the paper's.
//!
//! `cargo run --release --example paper_eval -- --json out.json`; `--robot PATH` runs another
//! robot (a robot file), carried over to its scale; the default is the crate's own robot.
//! `--list-trials` lists the trials; `--rrd trial.rrd --rrd-trial N` (feature `rerun`) runs
//! trial `N` alone and writes its 3-D recording for the rerun viewer.
//! `--friction-by-slope` runs the friction table by slope instead (slopes 0, 0.3, 0.5 rad ×
//! 8 directions × mu* 0.2–1.0, Bisection); `--noise-scale K` multiplies the sensor noise.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use haptic_foothold::estimation::{
    FootholdEstimate, FrictionEstimator, FrictionStrategy, NormalCriterion, PlaneFitSettings,
    fit_plane,
};
use haptic_foothold::locomotion::RobotFile;
use haptic_foothold::sim::{
    ExplorationResult, ProbeSite, TrialSettings, TrialSpec, run_trials, sim_explorer_settings,
};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use nalgebra::Vector3;
use plotters::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Command-line flags.
#[derive(Parser, Debug)]
#[command(about = "The paper's slope and friction experiments in the simulator")]
struct Args {
    /// Trials per table row (each with its own seed and slope direction).
    #[arg(long, default_value_t = 10)]
    trials: usize,
    /// Seed of the slope directions and the sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write the tables as JSON to this path.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Folder for the SVG figures.
    #[arg(long, default_value = "paper_eval_figures")]
    figures: PathBuf,
    /// Only the runs with sensor noise on (halves the time).
    #[arg(long)]
    noise_only: bool,
    /// The robot file (TOML: URDF path, base link, legs, optional gait overrides).
    /// Default: the crate's own robot as tuned (assets/quadruped.toml's URDF, standing as
    /// the trials were tuned).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Print the trials (index, experiment, site, method, noise, seed) and exit.
    #[arg(long)]
    list_trials: bool,
    /// Run only the trial `--rrd-trial` and write its 3-D recording for the rerun viewer
    /// (rerun-sdk 0.36.3) to this path. Needs the `rerun` feature.
    #[arg(long, conflicts_with_all = ["json", "list_trials"])]
    rrd: Option<PathBuf>,
    /// The trial to record with `--rrd`: its index in `--list-trials` (default 0).
    #[arg(long, requires = "rrd")]
    rrd_trial: Option<usize>,
    /// Run only the friction-by-slope table instead of the paper's experiments: Bisection
    /// on slopes 0, 0.3 and 0.5 rad in 8 directions (0, 45, ..., 315 degrees) for mu* 0.2,
    /// 0.4, 0.6, 0.8 and 1.0, noise on; `--trials` per direction.
    #[arg(long, conflicts_with_all = ["rrd", "list_trials"])]
    friction_by_slope: bool,
    /// Sensor noise as a multiple of the simulator's default (with noise on), in [0, 20].
    #[arg(long, default_value_t = 1.0)]
    noise_scale: f64,
}

#[derive(Serialize, Clone)]
struct SlopeRow {
    slope: f64,
    mu_true: f64,
    trials: usize,
    failed: usize,
    conservative_fraction: f64,
    abs_err_mean: f64,
    slides_mean: f64,
    time_s_mean: f64,
    stance_slip_max_m: f64,
}

/// The friction-by-slope table as a whole: every good trial alike, and its worst row.
#[derive(Serialize, Clone)]
struct SlopeTable {
    trials: usize,
    failed: usize,
    conservative_fraction: f64,
    worst_row_conservative_fraction: f64,
    abs_err_mean: f64,
    worst_row_abs_err_mean: f64,
    slides_mean: f64,
    worst_row_slides_mean: f64,
}

/// The friction-by-slope table (`--friction-by-slope`).
fn friction_by_slope(
    args: &Args,
    model: &haptic_foothold::wbc::RobotModel,
    base: &TrialSettings,
) -> Result<(), Box<dyn std::error::Error>> {
    let calibrated = sim_explorer_settings().normal_criterion;
    let bisection = sim_explorer_settings().friction;
    let slopes = [0.0, 0.3, 0.5];
    let mus = [0.2, 0.4, 0.6, 0.8, 1.0];
    let mut specs = Vec::new();
    let mut keys = Vec::new();
    for (si, &slope) in slopes.iter().enumerate() {
        for (mi, &mu) in mus.iter().enumerate() {
            for d in 0..8 {
                for t in 0..args.trials {
                    let seed = args
                        .seed
                        .wrapping_mul(100_000)
                        .wrapping_add((((si * 10 + mi) * 8 + d) * 1000 + t) as u64);
                    specs.push(TrialSpec {
                        site: ProbeSite {
                            inclination_rad: slope,
                            direction_rad: std::f64::consts::FRAC_PI_4 * d as f64,
                            mu,
                        },
                        criterion: calibrated,
                        strategy: bisection,
                        noise: true,
                        seed,
                    });
                    keys.push((si, mi));
                }
            }
        }
    }
    println!(
        "friction by slope: {} explorations (8 directions x {} per row), noise x{}, on {} threads ...",
        specs.len(),
        args.trials,
        args.noise_scale,
        rayon::current_num_threads()
    );
    let wall = std::time::Instant::now();
    let results = run_trials(model, &specs, base, &|| {});
    println!("done in {:.0} s wall time", wall.elapsed().as_secs_f64());
    for (spec, r) in specs.iter().zip(&results) {
        let site = &spec.site;
        match r {
            Ok(r) if !r.timed_out && r.estimate.failure.is_none() && r.estimate.slides > 0 => {}
            Ok(r) => eprintln!(
                "trial failed: inclination {:.2} rad, direction {:.2} rad, mu* {:.2}, seed {}: \
                 timed out {}, failure {:?}, classification {:?}, {} slides",
                site.inclination_rad,
                site.direction_rad,
                site.mu,
                spec.seed,
                r.timed_out,
                r.estimate.failure,
                r.estimate.classification,
                r.estimate.slides
            ),
            Err(e) => eprintln!(
                "trial error: inclination {:.2} rad, direction {:.2} rad, mu* {:.2}, seed {}: {e}",
                site.inclination_rad, site.direction_rad, site.mu, spec.seed
            ),
        }
    }
    let mut rows = Vec::new();
    println!(
        "\n{:>5} {:>4} {:>6} {:>6} {:>12} {:>9} {:>7} {:>7} {:>10}",
        "slope",
        "mu*",
        "trials",
        "failed",
        "conservative",
        "|mu-mu*|",
        "slides",
        "time s",
        "slip mm"
    );
    for (si, &slope) in slopes.iter().enumerate() {
        for (mi, &mu_true) in mus.iter().enumerate() {
            let group: Vec<&Result<ExplorationResult, haptic_foothold::sim::SimError>> = keys
                .iter()
                .zip(&results)
                .filter(|(k, _)| **k == (si, mi))
                .map(|(_, r)| r)
                .collect();
            let good: Vec<&ExplorationResult> = group
                .iter()
                .filter_map(|r| r.as_ref().ok())
                .filter(|r| !r.timed_out && r.estimate.failure.is_none() && r.estimate.slides > 0)
                .collect();
            let n = good.len().max(1) as f64;
            let row = SlopeRow {
                slope,
                mu_true,
                trials: group.len(),
                failed: group.len() - good.len(),
                conservative_fraction: good.iter().filter(|r| r.estimate.mu <= r.mu_true).count()
                    as f64
                    / n,
                abs_err_mean: good
                    .iter()
                    .map(|r| (r.estimate.mu - r.mu_true).abs())
                    .sum::<f64>()
                    / n,
                slides_mean: good.iter().map(|r| r.estimate.slides as f64).sum::<f64>() / n,
                time_s_mean: good.iter().map(|r| r.time_s).sum::<f64>() / n,
                stance_slip_max_m: good.iter().map(|r| r.stance_slip_max_m).fold(0.0, f64::max),
            };
            println!(
                "{:>5.1} {:>4.1} {:>6} {:>6} {:>11.0}% {:>9.4} {:>7.1} {:>7.2} {:>10.3}",
                row.slope,
                row.mu_true,
                row.trials,
                row.failed,
                100.0 * row.conservative_fraction,
                row.abs_err_mean,
                row.slides_mean,
                row.time_s_mean,
                row.stance_slip_max_m * 1e3
            );
            rows.push(row);
        }
    }
    // The whole table: every good trial alike, and the worst row.
    let all: Vec<(&TrialSpec, &ExplorationResult)> = specs
        .iter()
        .zip(&results)
        .filter_map(|(s, r)| r.as_ref().ok().map(|r| (s, r)))
        .filter(|(_, r)| !r.timed_out && r.estimate.failure.is_none() && r.estimate.slides > 0)
        .collect();
    let n_all = all.len().max(1) as f64;
    let table = SlopeTable {
        trials: specs.len(),
        failed: specs.len() - all.len(),
        conservative_fraction: all
            .iter()
            .filter(|(_, r)| r.estimate.mu <= r.mu_true)
            .count() as f64
            / n_all,
        worst_row_conservative_fraction: rows
            .iter()
            .map(|r| r.conservative_fraction)
            .fold(1.0, f64::min),
        abs_err_mean: all
            .iter()
            .map(|(_, r)| (r.estimate.mu - r.mu_true).abs())
            .sum::<f64>()
            / n_all,
        worst_row_abs_err_mean: rows.iter().map(|r| r.abs_err_mean).fold(0.0, f64::max),
        slides_mean: all
            .iter()
            .map(|(_, r)| r.estimate.slides as f64)
            .sum::<f64>()
            / n_all,
        worst_row_slides_mean: rows.iter().map(|r| r.slides_mean).fold(0.0, f64::max),
    };
    println!(
        "table: {} trials ({} failed), conservative {:.1} % (worst row {:.0} %), |mu-mu*| mean {:.4} (worst row {:.4}), slides mean {:.2} (worst row {:.1})",
        table.trials,
        table.failed,
        100.0 * table.conservative_fraction,
        100.0 * table.worst_row_conservative_fraction,
        table.abs_err_mean,
        table.worst_row_abs_err_mean,
        table.slides_mean,
        table.worst_row_slides_mean
    );
    if let Some(path) = &args.json {
        #[derive(Serialize)]
        struct SlopeTrial {
            inclination_rad: f64,
            direction_rad: f64,
            mu_true: f64,
            seed: u64,
            mu_est: f64,
            slides: u32,
            time_s: f64,
        }
        #[derive(Serialize)]
        struct SlopeReport<'a> {
            robot: Option<&'a Path>,
            noise_scale: f64,
            seed: u64,
            trials_per_direction: usize,
            table: &'a SlopeTable,
            rows: &'a [SlopeRow],
            explorations: Vec<SlopeTrial>,
        }
        let report = SlopeReport {
            robot: args.robot.as_deref(),
            noise_scale: args.noise_scale,
            seed: args.seed,
            trials_per_direction: args.trials,
            table: &table,
            rows: &rows,
            explorations: all
                .iter()
                .map(|(s, r)| SlopeTrial {
                    inclination_rad: s.site.inclination_rad,
                    direction_rad: s.site.direction_rad,
                    mu_true: r.mu_true,
                    seed: s.seed,
                    mu_est: r.estimate.mu,
                    slides: r.estimate.slides,
                    time_s: r.time_s,
                })
                .collect(),
        };
        std::fs::write(path, serde_json::to_string_pretty(&report)?)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

#[derive(Serialize, Clone)]
struct NormalRow {
    slope: f64,
    criterion: &'static str,
    noise: bool,
    err_sq_mean: f64,
    err_sq_std: f64,
    touches_mean: f64,
    time_s_mean: f64,
    stance_slip_max_m: f64,
}

#[derive(Serialize, Clone)]
struct FrictionRow {
    mu_true: f64,
    strategy: &'static str,
    noise: bool,
    abs_err_mean: f64,
    abs_err_std: f64,
    conservative_frac: f64,
    slides_mean: f64,
    time_s_mean: f64,
    stance_slip_max_m: f64,
}

#[derive(Serialize)]
struct Bars {
    normal_err_sq_mean_calibrated: f64,
    bisection_abs_err_mean: f64,
    bisection_conservative_frac: f64,
    bisection_slides_mean: f64,
    paper_slides_mean: f64,
    foothold_time_s_mean: f64,
    stance_slip_max_m: f64,
    falls: usize,
    failed_trials: usize,
}

#[derive(Serialize)]
struct Report {
    trials_per_row: usize,
    seed: u64,
    normal: Vec<NormalRow>,
    friction: Vec<FrictionRow>,
    bars: Bars,
}

/// What a trial was for.
#[derive(Clone, Copy)]
enum Experiment {
    Normal { slope: f64 },
    Friction { mu_true: f64 },
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, v.sqrt())
}

/// One line about a trial: experiment, site, method, noise, seed.
fn describe(spec: &TrialSpec, exp: &Experiment) -> String {
    let what = match exp {
        Experiment::Normal { slope } => format!("normal, slope {slope:.1} rad"),
        Experiment::Friction { mu_true } => format!("friction, mu* {mu_true:.1}"),
    };
    format!(
        "{what}: inclination {:.2} rad, direction {:.2} rad, mu {:.2}; criterion {}, strategy {}, noise {}, seed {}",
        spec.site.inclination_rad,
        spec.site.direction_rad,
        spec.site.mu,
        spec.criterion.name(),
        spec.strategy.name(),
        if spec.noise { "on" } else { "off" },
        spec.seed
    )
}

/// Runs trial `index` alone and records it to `path` (feature `rerun`).
#[cfg(feature = "rerun")]
fn record_trial(
    model: &haptic_foothold::wbc::RobotModel,
    specs: &[TrialSpec],
    meta: &[Experiment],
    base: &TrialSettings,
    index: usize,
    path: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    use haptic_foothold::sim::recording::{RERUN_VERSION, RerunRecorder};
    let (Some(spec), Some(exp)) = (specs.get(index), meta.get(index)) else {
        return Err(format!(
            "--rrd-trial {index} is out of range: there are {} trials (0..{}; see --list-trials)",
            specs.len(),
            specs.len()
        )
        .into());
    };
    // The file is created before the trial runs: a bad path fails here.
    let mut recorder = RerunRecorder::create(path, model)?;
    println!("Recording trial {index}: {}", describe(spec, exp));
    let settings = spec.trial_settings(base);
    let r = haptic_foothold::sim::run_exploration_trial_observed(
        model,
        &spec.site,
        &settings,
        spec.noise,
        spec.seed,
        Some(&mut recorder),
    )?;
    println!(
        "estimate: mu {:.3} (mu* {:.2}), normal error² {:.2e}, touches {}, slides {}, {:?}, time {:.1} s, stance slip {:.3} mm{}",
        r.estimate.mu,
        r.mu_true,
        r.normal_err_sq,
        r.estimate.touches,
        r.estimate.slides,
        r.estimate.classification,
        r.time_s,
        r.stance_slip_max_m * 1e3,
        if r.fell { ", FELL" } else { "" }
    );
    let c = recorder.finish()?;
    println!(
        "wrote {}: {} touches, {} slides, {} robot frames (open it with `rerun {}`, rerun-sdk {RERUN_VERSION})",
        path.display(),
        c.touches,
        c.slides,
        c.robot_frames,
        path.display()
    );
    Ok(())
}

#[cfg(not(feature = "rerun"))]
fn record_trial(
    _model: &haptic_foothold::wbc::RobotModel,
    _specs: &[TrialSpec],
    _meta: &[Experiment],
    _base: &TrialSettings,
    _index: usize,
    _path: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    Err("--rrd needs the rerun feature: cargo run --release --features rerun --example paper_eval -- --rrd PATH --rrd-trial N".into())
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    if args.trials == 0 {
        return Err("--trials must be at least 1".into());
    }
    let mut base = TrialSettings::default();
    let model = match &args.robot {
        Some(path) => {
            let robot = RobotFile::load(path)?;
            base.robot_gait = Some(robot.gait.clone());
            println!(
                "robot {}: {:.2} kg",
                path.display(),
                robot.model()?.total_mass()
            );
            robot.model()?
        }
        None => RobotFile::load(RobotFile::quadruped_default_path())?.model()?,
    };
    if !(0.0..=20.0).contains(&args.noise_scale) {
        return Err(format!("--noise-scale {} is outside [0, 20]", args.noise_scale).into());
    }
    base.noise_scale = args.noise_scale;
    if args.friction_by_slope {
        return friction_by_slope(args, &model, &base);
    }
    let calibrated = sim_explorer_settings().normal_criterion;
    let paper = NormalCriterion::paper();
    let bisection = sim_explorer_settings().friction;
    let paper_friction = FrictionStrategy::paper();
    let noises: &[bool] = if args.noise_only {
        &[true]
    } else {
        &[true, false]
    };

    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let mut specs = Vec::new();
    let mut meta = Vec::new();
    for i in 1..=5 {
        let slope = 0.1 * i as f64;
        for t in 0..args.trials {
            let direction = rng.random_range(0.0..std::f64::consts::TAU);
            let seed = args
                .seed
                .wrapping_mul(1000)
                .wrapping_add((i * 100 + t) as u64);
            for criterion in [paper, calibrated] {
                for &noise in noises {
                    specs.push(TrialSpec {
                        site: ProbeSite {
                            inclination_rad: slope,
                            direction_rad: direction,
                            mu: 0.8,
                        },
                        criterion,
                        strategy: bisection,
                        noise,
                        seed,
                    });
                    meta.push(Experiment::Normal { slope });
                }
            }
        }
    }
    for i in 4..=8 {
        let mu_true = 0.1 * i as f64;
        for t in 0..args.trials {
            let seed = args
                .seed
                .wrapping_mul(1000)
                .wrapping_add((600 + i * 100 + t) as u64);
            for strategy in [paper_friction, bisection] {
                for &noise in noises {
                    specs.push(TrialSpec {
                        site: ProbeSite {
                            inclination_rad: 0.0,
                            direction_rad: 0.0,
                            mu: mu_true,
                        },
                        criterion: calibrated,
                        strategy,
                        noise,
                        seed,
                    });
                    meta.push(Experiment::Friction { mu_true });
                }
            }
        }
    }
    if args.list_trials {
        for (i, (spec, exp)) in specs.iter().zip(&meta).enumerate() {
            println!("{i:5}  {}", describe(spec, exp));
        }
        return Ok(());
    }
    if let Some(path) = &args.rrd {
        return record_trial(
            &model,
            &specs,
            &meta,
            &base,
            args.rrd_trial.unwrap_or(0),
            path,
        );
    }
    println!(
        "Running {} simulated explorations ({} per row, noise {}) on {} threads ...",
        specs.len(),
        args.trials,
        if args.noise_only { "on" } else { "on and off" },
        rayon::current_num_threads()
    );
    let bar = ProgressBar::new(specs.len() as u64);
    bar.set_draw_target(ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template("{bar:40} {pos}/{len} trials, {elapsed} (eta {eta})")
    {
        bar.set_style(style);
    }
    let wall = std::time::Instant::now();
    let results = run_trials(&model, &specs, &base, &|| bar.inc(1));
    bar.finish_and_clear();
    println!("done in {:.0} s wall time", wall.elapsed().as_secs_f64());

    let mut failed = 0usize;
    let mut ok: Vec<(TrialSpec, Experiment, ExplorationResult)> = Vec::new();
    for ((spec, exp), r) in specs.iter().zip(&meta).zip(results) {
        match r {
            Ok(r) if !r.timed_out && r.estimate.failure.is_none() => ok.push((*spec, *exp, r)),
            Ok(r) => {
                failed += 1;
                eprintln!(
                    "trial failed: {:?} noise {} seed {}: timed out {}, failure {:?}",
                    spec.site, spec.noise, spec.seed, r.timed_out, r.estimate.failure
                );
            }
            Err(e) => {
                failed += 1;
                eprintln!("trial error: {:?} seed {}: {e}", spec.site, spec.seed);
            }
        }
    }

    let mut normal = Vec::new();
    for i in 1..=5 {
        let slope = 0.1 * i as f64;
        for criterion in [paper, calibrated] {
            for &noise in noises {
                let rows: Vec<&ExplorationResult> = ok
                    .iter()
                    .filter(|(s, e, _)| {
                        matches!(e, Experiment::Normal { slope: x } if (x - slope).abs() < 1e-9)
                            && s.criterion == criterion
                            && s.noise == noise
                    })
                    .map(|(_, _, r)| r)
                    .collect();
                let errs: Vec<f64> = rows.iter().map(|r| r.normal_err_sq).collect();
                let (m, s) = mean_std(&errs);
                normal.push(NormalRow {
                    slope,
                    criterion: criterion.name(),
                    noise,
                    err_sq_mean: m,
                    err_sq_std: s,
                    touches_mean: mean_std(
                        &rows
                            .iter()
                            .map(|r| r.estimate.touches as f64)
                            .collect::<Vec<_>>(),
                    )
                    .0,
                    time_s_mean: mean_std(&rows.iter().map(|r| r.time_s).collect::<Vec<_>>()).0,
                    stance_slip_max_m: rows.iter().map(|r| r.stance_slip_max_m).fold(0.0, f64::max),
                });
            }
        }
    }
    let mut friction = Vec::new();
    for i in 4..=8 {
        let mu_true = 0.1 * i as f64;
        for strategy in [paper_friction, bisection] {
            for &noise in noises {
                let rows: Vec<&ExplorationResult> = ok
                    .iter()
                    .filter(|(s, e, _)| {
                        matches!(e, Experiment::Friction { mu_true: x } if (x - mu_true).abs() < 1e-9)
                            && s.strategy == strategy
                            && s.noise == noise
                    })
                    .map(|(_, _, r)| r)
                    .collect();
                let errs: Vec<f64> = rows
                    .iter()
                    .map(|r| (r.estimate.mu - r.mu_true).abs())
                    .collect();
                let (m, s) = mean_std(&errs);
                let conservative = rows.iter().filter(|r| r.estimate.mu <= r.mu_true).count();
                friction.push(FrictionRow {
                    mu_true,
                    strategy: strategy.name(),
                    noise,
                    abs_err_mean: m,
                    abs_err_std: s,
                    conservative_frac: conservative as f64 / rows.len().max(1) as f64,
                    slides_mean: mean_std(
                        &rows
                            .iter()
                            .map(|r| r.estimate.slides as f64)
                            .collect::<Vec<_>>(),
                    )
                    .0,
                    time_s_mean: mean_std(&rows.iter().map(|r| r.time_s).collect::<Vec<_>>()).0,
                    stance_slip_max_m: rows.iter().map(|r| r.stance_slip_max_m).fold(0.0, f64::max),
                });
            }
        }
    }

    // The bars, over the noisy runs with our methods (Calibrated + Bisection).
    let ours: Vec<&ExplorationResult> = ok
        .iter()
        .filter(|(s, _, _)| s.noise && s.criterion == calibrated && s.strategy == bisection)
        .map(|(_, _, r)| r)
        .collect();
    let normal_ours: Vec<f64> = ok
        .iter()
        .filter(|(s, e, _)| {
            s.noise && s.criterion == calibrated && matches!(e, Experiment::Normal { .. })
        })
        .map(|(_, _, r)| r.normal_err_sq)
        .collect();
    let fric = |strategy: FrictionStrategy| -> Vec<&ExplorationResult> {
        ok.iter()
            .filter(|(s, e, _)| {
                s.noise && s.strategy == strategy && matches!(e, Experiment::Friction { .. })
            })
            .map(|(_, _, r)| r)
            .collect()
    };
    let bis = fric(bisection);
    let pap = fric(paper_friction);
    let bars = Bars {
        normal_err_sq_mean_calibrated: mean_std(&normal_ours).0,
        bisection_abs_err_mean: mean_std(
            &bis.iter()
                .map(|r| (r.estimate.mu - r.mu_true).abs())
                .collect::<Vec<_>>(),
        )
        .0,
        bisection_conservative_frac: bis.iter().filter(|r| r.estimate.mu <= r.mu_true).count()
            as f64
            / bis.len().max(1) as f64,
        bisection_slides_mean: mean_std(
            &bis.iter()
                .map(|r| r.estimate.slides as f64)
                .collect::<Vec<_>>(),
        )
        .0,
        paper_slides_mean: mean_std(
            &pap.iter()
                .map(|r| r.estimate.slides as f64)
                .collect::<Vec<_>>(),
        )
        .0,
        foothold_time_s_mean: mean_std(&ours.iter().map(|r| r.time_s).collect::<Vec<_>>()).0,
        stance_slip_max_m: ok
            .iter()
            .map(|(_, _, r)| r.stance_slip_max_m)
            .fold(0.0, f64::max),
        falls: ok.iter().filter(|(_, _, r)| r.fell).count(),
        failed_trials: failed,
    };
    print_report(&normal, &friction, &bars);

    // The tables first: a figure that cannot be drawn loses no result.
    if let Some(path) = &args.json {
        let report = Report {
            trials_per_row: args.trials,
            seed: args.seed,
            normal,
            friction,
            bars,
        };
        std::fs::write(path, serde_json::to_string_pretty(&report)?)?;
        println!("wrote {}", path.display());
    }
    std::fs::create_dir_all(&args.figures)?;
    figures(&args.figures, &ok, &calibrated, &paper)?;
    println!("\nfigures in {}", args.figures.display());
    Ok(())
}

fn print_report(normal: &[NormalRow], friction: &[FrictionRow], bars: &Bars) {
    println!(
        "\nSurface normal  ||n - n*||^2   (paper, simulation, slopes 0.1-0.5: 5.61e-4 +- 6.63e-4)"
    );
    println!(
        "{:>6} {:>11} {:>6} {:>12} {:>12} {:>8} {:>8} {:>10}",
        "slope", "criterion", "noise", "err_sq_mean", "err_sq_std", "touches", "time_s", "slip_mm"
    );
    for r in normal {
        println!(
            "{:>6.1} {:>11} {:>6} {:>12.3e} {:>12.3e} {:>8.2} {:>8.2} {:>10.4}",
            r.slope,
            r.criterion,
            r.noise,
            r.err_sq_mean,
            r.err_sq_std,
            r.touches_mean,
            r.time_s_mean,
            r.stance_slip_max_m * 1e3
        );
    }
    println!(
        "\nFriction  |mu - mu*|   (paper, simulation, mu* in [0.4, 0.8]: (3.08 +- 1.81)e-3 over 5 runs)"
    );
    println!(
        "{:>6} {:>10} {:>6} {:>12} {:>12} {:>13} {:>8} {:>8} {:>10}",
        "mu*",
        "strategy",
        "noise",
        "abs_err_mean",
        "abs_err_std",
        "conservative",
        "slides",
        "time_s",
        "slip_mm"
    );
    for r in friction {
        println!(
            "{:>6.1} {:>10} {:>6} {:>12.3e} {:>12.3e} {:>13.3} {:>8.2} {:>8.2} {:>10.4}",
            r.mu_true,
            r.strategy,
            r.noise,
            r.abs_err_mean,
            r.abs_err_std,
            r.conservative_frac,
            r.slides_mean,
            r.time_s_mean,
            r.stance_slip_max_m * 1e3
        );
    }
    println!("\nThe bars (noise on; Calibrated criterion, Bisection strategy):");
    let check = |ok: bool| if ok { "ok" } else { "MISSED" };
    println!(
        "  mean ||n - n*||^2 over the slope table   {:.3e}  (<= 1e-4; paper 5.61e-4)  {}",
        bars.normal_err_sq_mean_calibrated,
        check(bars.normal_err_sq_mean_calibrated <= 1e-4)
    );
    println!(
        "  Bisection |mu - mu*| mean                {:.4}  (<= 0.03)  {}",
        bars.bisection_abs_err_mean,
        check(bars.bisection_abs_err_mean <= 0.03)
    );
    println!(
        "  Bisection conservative (mu <= mu*)       {:.3}  (>= 0.95)  {}",
        bars.bisection_conservative_frac,
        check(bars.bisection_conservative_frac >= 0.95)
    );
    println!(
        "  slides: Bisection {:.1} vs Paper {:.1}     {}",
        bars.bisection_slides_mean,
        bars.paper_slides_mean,
        check(bars.bisection_slides_mean < bars.paper_slides_mean)
    );
    println!(
        "  time per foothold                        {:.2} s  (<= 3 s)  {}",
        bars.foothold_time_s_mean,
        check(bars.foothold_time_s_mean <= 3.0)
    );
    println!(
        "  max stance-foot slip, all trials         {:.4} mm  (<= 1 mm)  {}",
        bars.stance_slip_max_m * 1e3,
        check(bars.stance_slip_max_m <= 1e-3)
    );
    println!(
        "  falls {}, failed trials {}",
        bars.falls, bars.failed_trials
    );
}

type Series = (String, Vec<(f64, f64)>, RGBColor);

/// Axes and titles of a chart.
struct Chart<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    x_range: (f64, f64),
    y_range: (f64, f64),
    log_y: bool,
}

/// A line chart as SVG.
fn line_chart(
    path: &Path,
    chart_spec: &Chart<'_>,
    series: &[Series],
) -> Result<(), Box<dyn std::error::Error>> {
    let Chart {
        title,
        x_label,
        y_label,
        x_range,
        y_range,
        log_y,
    } = *chart_spec;
    let root = SVGBackend::new(path, (720, 480)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(90);
    if log_y {
        let mut chart =
            builder.build_cartesian_2d(x_range.0..x_range.1, (y_range.0..y_range.1).log_scale())?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_desc(x_label)
            .y_desc(y_label)
            .draw()?;
        for (name, pts, color) in series {
            let c = *color;
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE)
            .border_style(BLACK)
            .draw()?;
    } else {
        let mut chart = builder.build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_desc(x_label)
            .y_desc(y_label)
            .draw()?;
        for (name, pts, color) in series {
            let c = *color;
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE)
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// The paper's three figures: the posterior density of mu at steps k, k-10, k-20, k-30
/// (the Paper strategy, mu* = 0.5, noise on), the cumulative probability over the
/// iterations with the stopping cut-off, and the normal's error against the number of
/// touches.
fn figures(
    dir: &Path,
    ok: &[(TrialSpec, Experiment, ExplorationResult)],
    calibrated: &NormalCriterion,
    paper: &NormalCriterion,
) -> Result<(), Box<dyn std::error::Error>> {
    let paper_friction = FrictionStrategy::paper();
    let example = ok.iter().find(|(s, e, _)| {
        s.noise
            && s.strategy == paper_friction
            && matches!(e, Experiment::Friction { mu_true } if (mu_true - 0.5).abs() < 1e-9)
    });
    if let Some((_, _, r)) = example {
        // Replay the slides into a fresh estimator, keeping its state after every step.
        // An ambiguous stick (`repeated`) was not given to the posterior (the next slide
        // repeats it), so the replay skips it too.
        let mut est = FrictionEstimator::new(&paper_friction)?;
        let mut states = vec![est.clone()];
        let mut cumulative = Vec::new();
        for (i, s) in r.slides.iter().filter(|s| !s.repeated).enumerate() {
            est.observe(s.stuck)?;
            states.push(est.clone());
            cumulative.push(((i + 1) as f64, est.probability_above(est.next_ratio())));
        }
        let k = states.len() - 1;
        let colors = [BLUE, RED, RGBColor(200, 60, 60), RGBColor(240, 120, 120)];
        let mut series = Vec::new();
        let mut y_max: f64 = 1.0;
        for (j, back) in [0usize, 10, 20, 30].iter().enumerate() {
            if *back > k {
                continue;
            }
            let st = &states[k - back];
            let pts: Vec<(f64, f64)> = (1..200)
                .map(|i| {
                    let mu = i as f64 / 200.0;
                    (mu, st.density(mu))
                })
                .collect();
            y_max = pts.iter().map(|p| p.1).fold(y_max, f64::max);
            let label = if *back == 0 {
                format!("step k = {k}")
            } else {
                format!("step k-{back}")
            };
            series.push((label, pts, colors[j]));
        }
        line_chart(
            &dir.join("friction_posterior.svg"),
            &Chart {
                title: "Posterior density of mu (Paper strategy, mu* = 0.5)",
                x_label: "friction coefficient mu",
                y_label: "probability density",
                x_range: (0.0, 1.0),
                y_range: (0.0, y_max * 1.05),
                log_y: false,
            },
            &series,
        )?;
        let cut = paper_friction_confidence();
        let n = cumulative.len() as f64;
        line_chart(
            &dir.join("friction_cumulative.svg"),
            &Chart {
                title: "P(mu* > mu_k) over the slides, with the stopping cut-off",
                x_label: "iteration (slide)",
                y_label: "cumulative probability",
                x_range: (0.0, n.max(1.0)),
                y_range: (0.0, 1.0),
                log_y: false,
            },
            &[
                ("P(mu* > mu_k)".to_string(), cumulative, RED),
                ("cut-off".to_string(), vec![(0.0, cut), (n, cut)], BLUE),
            ],
        )?;
    }
    // Normal error against touches: refit the first K contacts of every noisy slope trial.
    let plane = PlaneFitSettings::default();
    let mut series = Vec::new();
    for (criterion, color) in [(paper, RED), (calibrated, BLUE)] {
        let mut sums = vec![(0.0, 0usize); 33];
        for (s, e, r) in ok {
            if !s.noise || s.criterion != *criterion || !matches!(e, Experiment::Normal { .. }) {
                continue;
            }
            for (k, sum) in sums
                .iter_mut()
                .enumerate()
                .take(r.estimate.touches + 1)
                .skip(3)
            {
                if let Some(err) = refit_error(&r.estimate, k, &r.normal_true_W, &plane) {
                    sum.0 += err;
                    sum.1 += 1;
                }
            }
        }
        let pts: Vec<(f64, f64)> = sums
            .iter()
            .enumerate()
            // A mean over at least three trials.
            .filter(|(_, (_, n))| *n >= 3)
            .map(|(k, (s, n))| (k as f64, (s / *n as f64).max(1e-9)))
            .collect();
        series.push((
            format!("{} criterion's trials", criterion.name()),
            pts,
            color,
        ));
    }
    let k_max = series
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.0))
        .fold(4.0, f64::max);
    line_chart(
        &dir.join("normal_error_vs_touches.svg"),
        &Chart {
            title: "Normal error against the number of touches (noise on)",
            x_label: "touches K",
            y_label: "mean ||n - n*||^2",
            x_range: (3.0, k_max),
            y_range: (1e-6, 1e-1),
            log_y: true,
        },
        &series,
    )?;
    Ok(())
}

fn paper_friction_confidence() -> f64 {
    match FrictionStrategy::paper() {
        FrictionStrategy::Paper(p) => p.confidence,
        FrictionStrategy::Bisection(b) => b.confidence,
    }
}

/// `||n - n*||²` of a fit to the first `k` contacts of an estimate.
fn refit_error(
    e: &FootholdEstimate,
    k: usize,
    n_true: &Vector3<f64>,
    plane: &PlaneFitSettings,
) -> Option<f64> {
    let fit = fit_plane(&e.contacts()[..k], &Vector3::z(), plane).ok()?;
    Some((fit.normal_W.into_inner() - n_true).norm_squared())
}
