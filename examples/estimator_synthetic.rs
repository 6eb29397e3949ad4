//! Reproduces, on synthetic data (no physics), the paper's two simulated tables:
//! the surface normal on slopes 0.1–0.5 rad and the friction coefficient for
//! mu* in {0.4, …, 0.8}, for every normal criterion and friction strategy.
//!
//! `cargo run --release --example estimator_synthetic -- --json out.json`

use std::process::ExitCode;

use clap::Parser;
use haptic_foothold::estimation::synthetic::{
    SlipOracle, friction_trial, normal_trial, slope_normal,
};
use haptic_foothold::estimation::{
    FrictionStrategy, NormalCriterion, PlaneFitSettings, TouchPattern,
};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Serialize;

/// Command-line flags.
#[derive(Parser, Debug)]
#[command(about = "Synthetic reproduction of the paper's normal and friction tables")]
struct Args {
    /// Contact noise (standard deviation per axis), mm.
    #[arg(long, default_value_t = 1.0)]
    noise_mm: f64,
    /// Trials per table row.
    #[arg(long, default_value_t = 500)]
    trials: usize,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Relative error of the applied force ratio in the slip oracle.
    #[arg(long, default_value_t = 0.01)]
    ratio_sigma: f64,
    /// Slip misdetection probability of the oracle.
    #[arg(long, default_value_t = 0.02)]
    misdetection: f64,
    /// Write the tables as JSON to this path.
    #[arg(long)]
    json: Option<std::path::PathBuf>,
}

#[derive(Serialize)]
struct NormalRow {
    slope: f64,
    criterion: &'static str,
    err_sq_mean: f64,
    err_sq_std: f64,
    touches_mean: f64,
}

#[derive(Serialize)]
struct FrictionRow {
    mu_true: f64,
    strategy: &'static str,
    abs_err_mean: f64,
    abs_err_std: f64,
    conservative_frac: f64,
    slides_mean: f64,
}

#[derive(Serialize)]
struct Tables {
    noise_mm: f64,
    trials: usize,
    seed: u64,
    normal: Vec<NormalRow>,
    friction: Vec<FrictionRow>,
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, v.sqrt())
}

fn run(args: &Args) -> Result<Tables, Box<dyn std::error::Error>> {
    if !(args.noise_mm.is_finite() && args.noise_mm >= 0.0) || args.trials == 0 {
        return Err("--noise-mm must be >= 0 and --trials >= 1".into());
    }
    let pattern = TouchPattern::default();
    let plane = PlaneFitSettings::default();
    let mut normal = Vec::new();
    for criterion in [NormalCriterion::paper(), NormalCriterion::calibrated()] {
        for i in 1..=5 {
            let slope = 0.1 * i as f64;
            let mut rng = ChaCha8Rng::seed_from_u64(args.seed ^ (i as u64) << 8);
            let mut errs = Vec::with_capacity(args.trials);
            let mut touches = 0.0;
            for _ in 0..args.trials {
                let azimuth = rng.random_range(0.0..std::f64::consts::TAU);
                let n_true = slope_normal(slope, azimuth);
                let mut gauss = || rng.sample::<f64, _>(StandardNormal);
                let t = normal_trial(
                    &pattern,
                    &plane,
                    &criterion,
                    &n_true,
                    &Vector3::zeros(),
                    args.noise_mm * 1e-3,
                    &mut gauss,
                )?;
                errs.push(t.err_sq);
                touches += t.touches as f64;
            }
            let (m, s) = mean_std(&errs);
            normal.push(NormalRow {
                slope,
                criterion: criterion.name(),
                err_sq_mean: m,
                err_sq_std: s,
                touches_mean: touches / args.trials as f64,
            });
        }
    }
    let mut friction = Vec::new();
    for strategy in [FrictionStrategy::paper(), FrictionStrategy::bisection()] {
        for i in 4..=8 {
            let mu_true = 0.1 * i as f64;
            let mut rng = ChaCha8Rng::seed_from_u64(args.seed ^ (i as u64) << 16);
            let oracle = SlipOracle {
                mu_true,
                ratio_sigma: args.ratio_sigma,
                misdetection: args.misdetection,
            };
            let mut errs = Vec::with_capacity(args.trials);
            let mut conservative = 0usize;
            let mut slides = 0.0;
            for _ in 0..args.trials {
                let mut g = ChaCha8Rng::seed_from_u64(rng.random());
                let mut u = ChaCha8Rng::seed_from_u64(rng.random());
                let t = friction_trial(
                    &strategy,
                    &oracle,
                    &mut || g.sample::<f64, _>(StandardNormal),
                    &mut || u.random::<f64>(),
                )?;
                errs.push((t.mu - mu_true).abs());
                if t.mu <= mu_true {
                    conservative += 1;
                }
                slides += t.slides as f64;
            }
            let (m, s) = mean_std(&errs);
            friction.push(FrictionRow {
                mu_true,
                strategy: strategy.name(),
                abs_err_mean: m,
                abs_err_std: s,
                conservative_frac: conservative as f64 / args.trials as f64,
                slides_mean: slides / args.trials as f64,
            });
        }
    }
    Ok(Tables {
        noise_mm: args.noise_mm,
        trials: args.trials,
        seed: args.seed,
        normal,
        friction,
    })
}

fn print(t: &Tables) {
    println!(
        "Synthetic trials (no physics): {} per row, contact noise {} mm, seed {}",
        t.trials, t.noise_mm, t.seed
    );
    println!(
        "\nSurface normal  ||n - n*||^2   (paper, simulation, slopes 0.1-0.5: 5.61e-4 +- 6.63e-4)"
    );
    println!(
        "{:>6} {:>11} {:>12} {:>12} {:>8}",
        "slope", "criterion", "err_sq_mean", "err_sq_std", "touches"
    );
    for r in &t.normal {
        println!(
            "{:>6.1} {:>11} {:>12.3e} {:>12.3e} {:>8.2}",
            r.slope, r.criterion, r.err_sq_mean, r.err_sq_std, r.touches_mean
        );
    }
    for c in ["paper", "calibrated"] {
        let rows: Vec<_> = t.normal.iter().filter(|r| r.criterion == c).collect();
        let m = rows.iter().map(|r| r.err_sq_mean).sum::<f64>() / rows.len() as f64;
        println!("  {c:>10}: mean over slopes {m:.3e}   (paper 5.61e-4)");
    }
    println!(
        "\nFriction  |mu - mu*|   (paper, simulation, mu* in [0.4, 0.8]: (3.08 +- 1.81)e-3 over 5 runs)"
    );
    println!(
        "{:>6} {:>10} {:>12} {:>12} {:>13} {:>8}",
        "mu*", "strategy", "abs_err_mean", "abs_err_std", "conservative", "slides"
    );
    for r in &t.friction {
        println!(
            "{:>6.1} {:>10} {:>12.3e} {:>12.3e} {:>13.3} {:>8.2}",
            r.mu_true,
            r.strategy,
            r.abs_err_mean,
            r.abs_err_std,
            r.conservative_frac,
            r.slides_mean
        );
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(tables) => {
            print(&tables);
            if let Some(path) = &args.json {
                let written = serde_json::to_string_pretty(&tables)
                    .map_err(|e| e.to_string())
                    .and_then(|s| std::fs::write(path, s).map_err(|e| e.to_string()));
                match written {
                    Ok(()) => println!("\nwrote {}", path.display()),
                    Err(e) => {
                        eprintln!("error: cannot write {}: {e}", path.display());
                        return ExitCode::FAILURE;
                    }
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
