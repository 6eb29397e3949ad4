//! Proprioception measured against the simulator's ground truth: touches and slides of
//! exploration trials on every leg of a robot, at several noise levels.
//!
//! For each robot (`--robot`, repeatable; the crate's robot by default), each leg, each
//! noise factor (`--noise`, repeatable, times the simulator's default sensor noise) and
//! each site (`--mu` on flat tiles, `--slope` tilted ones with random directions) it runs
//! `--trials` seeded exploration trials and reports:
//!
//! - **touches:** how many explorations were classified planar; the largest distance of a
//!   recorded contact (foot centre minus its radius) from the true surface; false touches
//!   (detected while the simulator had no contact on the foot); missed ones (an approach
//!   that ended without a touch while the foot stood on the ground); the delay from the
//!   simulator's first contact to the detection (mean, largest);
//! - **slides:** the slip detector against the truth. A slide *slipped* when the foot's
//!   true displacement along it exceeded its threshold; a *false stick* is a slipped slide
//!   read as stuck with a ratio more than its creep fraction above `mu*` (outside the
//!   likelihood's model), a *false slip* a slide that did not move (true displacement under
//!   0.2 mm) read as slipped; *creep* counts slides within their creep fraction of `mu*`;
//! - **friction:** the estimate against `mu*`: conservative fraction, `|mu − mu*|`;
//! - **the slide likelihood fit:** the ratio error, force error, false-slip and
//!   false-stick rates that explain the slides' outcomes best (maximum likelihood over a
//!   grid, with 95 % profile intervals), per robot and noise and pooled: where the
//!   defaults of `BisectionFriction::ratio_sigma`, `misdetection`, `false_stick` and
//!   `SlideSettings::force_sigma_n` come from. `--refit out.json` fits again to the
//!   trials of an earlier `--json` without simulating.
//!
//! `cargo run --release --example proprio_eval -- --robot assets/compact.toml --noise 1
//! --noise 3 --json out.json`. Every trial is seeded (`--seed`).

use std::path::PathBuf;

use clap::Parser;
use haptic_foothold::estimation::ExplorerPhase;
use haptic_foothold::locomotion::RobotFile;
use haptic_foothold::sim::observe::{SimObserver, TickView};
use haptic_foothold::sim::{ProbeSite, TrialSettings, run_exploration_trial_observed};
use haptic_foothold::wbc::{Leg, RobotModel};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

#[derive(Parser, Debug)]
#[command(about = "Touch and slip detection against the simulator's ground truth")]
struct Args {
    /// Robot files (default: the crate's robot).
    #[arg(long)]
    robot: Vec<PathBuf>,
    /// Noise factors (times the default sensor noise; 0 turns noise off). Default 1 and 3.
    #[arg(long)]
    noise: Vec<f64>,
    /// Friction coefficients of the flat sites. Default 0.3, 0.6, 0.9.
    #[arg(long)]
    mu: Vec<f64>,
    /// Inclinations of tilted sites (rad; random direction, mu 0.7).
    #[arg(long)]
    slope: Vec<f64>,
    /// Sites as `inclination,direction,mu` (rad, rad, -), repeatable.
    #[arg(long)]
    site: Vec<String>,
    /// Print every touch and slide of every trial.
    #[arg(long)]
    verbose: bool,
    /// Trials per robot, leg, noise and site.
    #[arg(long, default_value_t = 2)]
    trials: usize,
    /// Legs (LF, RF, LH, RH); default all four.
    #[arg(long)]
    leg: Vec<String>,
    /// Master seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run every trial with this trial seed (as printed by `--verbose` and in the JSON)
    /// instead of seeds drawn from `--seed`: reruns one trial.
    #[arg(long)]
    trial_seed: Option<u64>,
    /// Write every touch, slide and trial as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Fit the slide likelihood again to the trials of a JSON written by `--json` (no
    /// simulation): for a change of the fit itself.
    #[arg(long, conflicts_with = "json")]
    refit: Option<PathBuf>,
    /// Explore with the normal's tilt in each slide's likelihood
    /// (`SlideSettings::tilt_in_likelihood`) and fit the likelihood with it.
    #[arg(long)]
    tilt: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct TouchRecord {
    /// Signed distance of the contact's sphere surface from the true plane, m.
    offset_m: f64,
    /// The simulator had no contact on the foot when it was detected.
    false_touch: bool,
    /// Detection time minus the simulator's first contact of this approach, s.
    delay_s: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct SlideRecord {
    ratio: f64,
    mu_true: f64,
    /// `1 - mu*/ratio`.
    excess: f64,
    stuck: bool,
    /// An ambiguous stick, repeated for twice as long (not given to the posterior).
    repeated: bool,
    displacement_m: f64,
    true_displacement_m: f64,
    threshold_m: f64,
    noise_m: f64,
    creep_fraction: f64,
    /// The planned duration, s (the creep model's).
    duration_s: f64,
    /// Whether the slide ended early on a clear slip.
    ended_early: bool,
    /// How long it lasted, s.
    elapsed_s: f64,
    effective_mass_kg: f64,
    normal_force_cap_n: f64,
    /// The slide's largest commanded tangential force, N.
    tangential_force_n: f64,
    /// The slip edge's relative blur from the displacement noise.
    edge_sigma: f64,
    /// The ratio's relative error from the normal's tilt along the slide.
    tilt_sigma: f64,
    /// The likelihood's extra relative error the explorer used (edge, tilt and force).
    extra_sigma: f64,
    /// The creep model's final displacement at the true excess, m (0 for a stick).
    model_final_m: f64,
    /// The slide's direction, world (unit).
    direction_world: Vector3<f64>,
    /// The explorer's normal during the slide, world (unit).
    normal_guess_world: Vector3<f64>,
    /// The true normal's tilt from the explorer's toward the slide direction, rad:
    /// `atan2(n*·d, n*·n̂)`; the slide's true ratio is `tan(atan(ratio) + tilt)`.
    true_tilt_rad: f64,
    /// `1 − mu* / tan(atan(ratio) + true_tilt_rad)`: the excess about the true normal.
    true_excess: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct TrialRecord {
    robot: String,
    leg: String,
    noise: f64,
    inclination_rad: f64,
    direction_rad: f64,
    mu_true: f64,
    seed: u64,
    planar: bool,
    /// Whether the normal criterion was met (false: the touch pattern's last touch ended it).
    normal_converged: bool,
    failure: Option<String>,
    mu_est: f64,
    slides: u32,
    touches: Vec<TouchRecord>,
    missed_touches: u32,
    slide_records: Vec<SlideRecord>,
    position_noise_m: f64,
    time_s: f64,
    fell: bool,
}

/// Watches the probing foot against the simulator's contact.
struct Watch {
    leg: Leg,
    radius: f64,
    /// The recorded contacts (foot centres), world, m, in the order of `touches`.
    contacts: Vec<Vector3<f64>>,
    mu_true: f64,
    last_phase: Option<ExplorerPhase>,
    /// The simulator's contact on the probing foot at the previous tick (the tick whose
    /// measurement a detection used; the command after it may already lift the foot).
    was_in_contact: bool,
    touches_seen: usize,
    slides_seen: u32,
    first_contact_s: Option<f64>,
    slide_start: Option<Vector3<f64>>,
    touches: Vec<TouchRecord>,
    missed: u32,
    slides: Vec<SlideRecord>,
}

impl SimObserver for Watch {
    fn on_tick(&mut self, tick: &TickView<'_>) {
        let Some(probe) = tick.probe else {
            return;
        };
        let explorer = probe.explorer();
        let phase = explorer.phase();
        let truth = tick.world.ground_truth();
        let foot = &truth.feet[self.leg.index()];
        let in_contact = foot.normal_force() > 0.5;
        let t = truth.time_s;
        let est = explorer.estimate();
        if std::env::var_os("HF_DEBUG_TICKS").is_some() {
            let model = tick.world.model();
            let mut data = model.make_data();
            let st = &truth.state;
            if model.update(&mut data, &st.p_WB, &st.R_WB, &st.q).is_ok() {
                let f = probe.observer().foot_force_W(&data);
                let li = self.leg.index();
                let limits = model.effort_limits();
                let use_max = (0..3)
                    .map(|j| (st.tau_applied[3 * li + j] / limits[3 * li + j]).abs())
                    .fold(0.0, f64::max);
                let fn_true = foot.normal_force();
                let ft_true = (foot.f_W - foot.normal_W * fn_true).norm();
                // The command's ratio against the true contact normal (the force on the
                // robot is minus the foot's push).
                let command = match tick.legs[li] {
                    haptic_foothold::wbc::LegCommand::Swing(sc) => {
                        let c = -sc.f_ff_W;
                        let nn = if foot.normal_W.norm() > 0.5 {
                            foot.normal_W
                        } else {
                            Vector3::z()
                        };
                        let cn = nn.dot(&c);
                        format!(
                            " cmd_n {:.1} cmd_ratio {:.3}",
                            cn,
                            (c - nn * cn).norm() / cn.max(1e-9)
                        )
                    }
                    _ => String::new(),
                };
                let others: Vec<String> = truth
                    .feet
                    .iter()
                    .map(|f| format!("{:.0}", f.normal_force()))
                    .collect();
                let command = format!("{command} feet_n {}", others.join(","));
                println!(
                    "t {:.4} {:<12} touches {} f_obs ({:+.1} {:+.1} {:+.1}) f_true_n {:.1} ratio_true {:.3} torque_use {:.2} foot z {:.4}{}",
                    t,
                    phase.name(),
                    est.touches,
                    f.x,
                    f.y,
                    f.z,
                    fn_true,
                    if fn_true > 1.0 {
                        ft_true / fn_true
                    } else {
                        0.0
                    },
                    use_max,
                    foot.p_WF.z,
                    command
                );
            }
        }
        if phase == ExplorerPhase::Approaching && in_contact && self.first_contact_s.is_none() {
            self.first_contact_s = Some(t);
        }
        if est.touches > self.touches_seen {
            for k in self.touches_seen..est.touches {
                let c = est.contacts_W[k];
                self.contacts.push(c);
                self.touches.push(TouchRecord {
                    // Set after the trial, against the tile's surface.
                    offset_m: f64::NAN,
                    false_touch: !self.was_in_contact,
                    delay_s: self.first_contact_s.map(|t0| t - t0),
                });
            }
            self.touches_seen = est.touches;
            self.first_contact_s = None;
        } else if self.last_phase == Some(ExplorerPhase::Approaching)
            && phase != ExplorerPhase::Approaching
            && self.first_contact_s.is_some()
        {
            // An approach that ends settling without a new touch is a slide's return to
            // the centre touch (`SlideSettings::return_distance_m`), not a missed touch.
            if phase != ExplorerPhase::Settling {
                self.missed += 1;
            }
            self.first_contact_s = None;
        }
        if phase == ExplorerPhase::Sliding && self.last_phase != Some(ExplorerPhase::Sliding) {
            self.slide_start = Some(foot.p_WF);
        }
        // Every slide made, an ambiguous one that is repeated included.
        if explorer.estimate().slides > self.slides_seen {
            self.slides_seen = explorer.estimate().slides;
            if let (Some(o), Some(p0)) = (explorer.last_slide(), self.slide_start.take()) {
                // The slide direction of the slide just judged: the explorer has flipped it
                // when it read the slide, and kept it for a repeat.
                let dir = if o.repeated {
                    explorer.slide_direction()
                } else {
                    -explorer.slide_direction()
                };
                self.slides.push(SlideRecord {
                    ratio: o.ratio,
                    mu_true: self.mu_true,
                    excess: 1.0 - self.mu_true / o.ratio,
                    stuck: o.stuck,
                    repeated: o.repeated,
                    displacement_m: o.displacement_m,
                    true_displacement_m: dir.dot(&(foot.p_WF - p0)),
                    threshold_m: o.threshold_m,
                    noise_m: o.noise_m,
                    creep_fraction: o.creep_fraction,
                    duration_s: o.duration_s,
                    ended_early: o.ended_early,
                    elapsed_s: o.elapsed_s,
                    effective_mass_kg: o.effective_mass_kg,
                    normal_force_cap_n: o.normal_force_cap_n,
                    tangential_force_n: o.tangential_force_n,
                    edge_sigma: o.edge_sigma,
                    tilt_sigma: o.tilt_sigma,
                    extra_sigma: o.extra_sigma,
                    model_final_m: explorer
                        .settings()
                        .slide
                        .creep_displacement(
                            o.duration_s,
                            o.ratio,
                            o.normal_force_cap_n,
                            o.effective_mass_kg,
                            1.0 - self.mu_true / o.ratio,
                        )
                        .1,
                    direction_world: dir,
                    normal_guess_world: explorer.normal_guess(),
                    // Set after the trial, against the tile's normal.
                    true_tilt_rad: f64::NAN,
                    true_excess: f64::NAN,
                });
            }
        }
        self.last_phase = Some(phase);
        self.was_in_contact = in_contact;
    }
}

fn parse_leg(s: &str) -> Result<Leg, String> {
    Leg::ALL
        .into_iter()
        .find(|l| l.short_name().eq_ignore_ascii_case(s))
        .ok_or_else(|| format!("unknown leg {s:?} (LF, RF, LH, RH)"))
}

struct Job {
    robot: usize,
    leg: Leg,
    noise: f64,
    site: ProbeSite,
    seed: u64,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    if let Some(path) = &args.refit {
        let trials: Vec<TrialRecord> = serde_json::from_str(&std::fs::read_to_string(path)?)?;
        println!("{} trials from {}", trials.len(), path.display());
        fit_likelihood(&trials, args.tilt);
        return Ok(());
    }
    if args.trials == 0 {
        return Err("--trials must be at least 1".into());
    }
    let paths = if args.robot.is_empty() {
        vec![RobotFile::quadruped_default_path()]
    } else {
        args.robot.clone()
    };
    let mut robots: Vec<(String, RobotModel, TrialSettings)> = Vec::new();
    for p in &paths {
        let file = RobotFile::load(p)?;
        let model = file.model()?;
        let mut base = TrialSettings {
            robot_gait: Some(file.gait.clone()),
            ..Default::default()
        };
        base.explorer.slide.tilt_in_likelihood = args.tilt;
        robots.push((p.display().to_string(), model, base));
    }
    let noises = if args.noise.is_empty() {
        vec![1.0, 3.0]
    } else {
        args.noise.clone()
    };
    if noises.iter().any(|&n| !(0.0..=20.0).contains(&n)) {
        return Err("--noise must be in [0, 20]".into());
    }
    let legs: Vec<Leg> = if args.leg.is_empty() {
        Leg::ALL.to_vec()
    } else {
        args.leg
            .iter()
            .map(|s| parse_leg(s))
            .collect::<Result<_, _>>()?
    };
    let mus = if args.mu.is_empty() && args.slope.is_empty() && args.site.is_empty() {
        vec![0.3, 0.6, 0.9]
    } else {
        args.mu.clone()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let mut sites = Vec::new();
    for &mu in &mus {
        sites.push(ProbeSite {
            inclination_rad: 0.0,
            direction_rad: 0.0,
            mu,
        });
    }
    for spec in &args.site {
        let v: Vec<f64> = spec
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("--site {spec:?}: {e}"))?;
        let [inclination_rad, direction_rad, mu] = v[..] else {
            return Err(format!("--site {spec:?}: want inclination,direction,mu").into());
        };
        sites.push(ProbeSite {
            inclination_rad,
            direction_rad,
            mu,
        });
    }
    for &slope in &args.slope {
        sites.push(ProbeSite {
            inclination_rad: slope,
            direction_rad: f64::NAN,
            mu: 0.7,
        });
    }
    let mut jobs = Vec::new();
    for r in 0..robots.len() {
        for &leg in &legs {
            for &noise in &noises {
                for site in &sites {
                    for _ in 0..args.trials {
                        let mut site = *site;
                        if site.direction_rad.is_nan() {
                            site.direction_rad = rng.random_range(0.0..std::f64::consts::TAU);
                        }
                        jobs.push(Job {
                            robot: r,
                            leg,
                            noise,
                            site,
                            seed: {
                                let drawn: u64 = rng.random();
                                args.trial_seed.unwrap_or(drawn)
                            },
                        });
                    }
                }
            }
        }
    }
    println!(
        "{} trials: {} robot(s) x {} leg(s) x noise {:?} x {} site(s) x {}, seed {}",
        jobs.len(),
        robots.len(),
        legs.len(),
        noises,
        sites.len(),
        args.trials,
        args.seed
    );
    let t_wall = std::time::Instant::now();
    let results: Vec<Result<TrialRecord, String>> = jobs
        .par_iter()
        .map(|job| {
            let (name, model, base) = &robots[job.robot];
            let mut settings = base.clone();
            settings.leg = job.leg;
            settings.noise_scale = job.noise.max(1e-9);
            let site = job.site;
            let mut watch = Watch {
                leg: job.leg,
                radius: model.leg(job.leg).foot_radius.unwrap_or(0.0),
                contacts: Vec::new(),
                mu_true: site.mu,
                last_phase: None,
                was_in_contact: false,
                touches_seen: 0,
                slides_seen: 0,
                first_contact_s: None,
                slide_start: None,
                touches: Vec::new(),
                missed: 0,
                slides: Vec::new(),
            };
            let r = run_exploration_trial_observed(
                model,
                &site,
                &settings,
                job.noise > 0.0,
                job.seed,
                Some(&mut watch),
            )
            .map_err(|e| e.to_string())?;
            // The contacts' offsets from the true surface: the trial's tile, through its
            // centre with its normal.
            for (t, c) in watch.touches.iter_mut().zip(&watch.contacts) {
                t.offset_m = r.normal_true_W.dot(&(c - r.surface_point_W)) - watch.radius;
            }
            for s in watch.slides.iter_mut() {
                let n = r.normal_true_W;
                s.true_tilt_rad = n
                    .dot(&s.direction_world)
                    .atan2(n.dot(&s.normal_guess_world));
                s.true_excess = 1.0 - s.mu_true / (s.ratio.atan() + s.true_tilt_rad).tan();
            }
            Ok(TrialRecord {
                robot: name.clone(),
                leg: job.leg.short_name().to_string(),
                noise: job.noise,
                inclination_rad: site.inclination_rad,
                direction_rad: site.direction_rad,
                mu_true: site.mu,
                seed: job.seed,
                planar: r.estimate.classification.is_planar(),
                normal_converged: r.estimate.normal_converged,
                failure: r.estimate.failure.map(|f| format!("{f:?}")),
                mu_est: r.estimate.mu,
                slides: r.estimate.slides,
                touches: watch.touches,
                missed_touches: watch.missed,
                slide_records: watch.slides,
                position_noise_m: r.estimate.position_noise_m,
                time_s: r.time_s,
                fell: r.fell,
            })
        })
        .collect();
    let mut trials = Vec::new();
    for r in results {
        match r {
            Ok(t) => trials.push(t),
            Err(e) => println!("trial failed: {e}"),
        }
    }
    println!("wall {:.0} s", t_wall.elapsed().as_secs_f64());
    if args.verbose {
        for t in &trials {
            println!(
                "{} {} noise {} site ({:.3}, {:.3}, {:.2}) seed {}: planar {} failure {:?} mu {:.3} slides {} sigma_p {:.2} mm",
                t.robot,
                t.leg,
                t.noise,
                t.inclination_rad,
                t.direction_rad,
                t.mu_true,
                t.seed,
                t.planar,
                t.failure,
                t.mu_est,
                t.slides,
                t.position_noise_m * 1e3
            );
            for x in &t.touches {
                println!("  touch {x:?}");
            }
            for x in &t.slide_records {
                println!("  slide {x:?}");
            }
        }
    }
    summarise(&trials);
    fit_likelihood(&trials, args.tilt);
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&trials)?)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn summarise(trials: &[TrialRecord]) {
    println!(
        "\n{:<26} {:>3} {:>5} {:>6} {:>7} {:>8} {:>5} {:>5} {:>9} {:>9} {:>6} {:>7} {:>7} {:>6} {:>6} {:>8} {:>8}",
        "robot",
        "leg",
        "noise",
        "trials",
        "planar",
        "max|off|",
        "false",
        "miss",
        "delay ms",
        "max dly",
        "slides",
        "f.stick",
        "f.slip",
        "creep",
        "cons",
        "|mu-mu*|",
        "sigma_p"
    );
    let mut keys: Vec<(String, String, u64)> = trials
        .iter()
        .map(|t| (t.robot.clone(), t.leg.clone(), (t.noise * 1000.0) as u64))
        .collect();
    keys.dedup();
    keys.sort();
    keys.dedup();
    for (robot, leg, noise_k) in keys {
        let group: Vec<&TrialRecord> = trials
            .iter()
            .filter(|t| t.robot == robot && t.leg == leg && (t.noise * 1000.0) as u64 == noise_k)
            .collect();
        let n = group.len();
        let planar = group.iter().filter(|t| t.planar).count();
        let touches: Vec<&TouchRecord> = group.iter().flat_map(|t| t.touches.iter()).collect();
        let max_off = touches.iter().map(|t| t.offset_m.abs()).fold(0.0, f64::max);
        let false_t = touches.iter().filter(|t| t.false_touch).count();
        let missed: u32 = group.iter().map(|t| t.missed_touches).sum();
        let delays: Vec<f64> = touches.iter().filter_map(|t| t.delay_s).collect();
        let mean_delay = delays.iter().sum::<f64>() / delays.len().max(1) as f64;
        let max_delay = delays.iter().copied().fold(0.0, f64::max);
        let slides: Vec<&SlideRecord> = group.iter().flat_map(|t| t.slide_records.iter()).collect();
        let false_stick = slides
            .iter()
            .filter(|s| {
                s.stuck
                    && s.excess > s.creep_fraction / (1.0 + s.creep_fraction)
                    && s.true_displacement_m > s.threshold_m
            })
            .count();
        let false_slip = slides
            .iter()
            .filter(|s| !s.stuck && s.true_displacement_m.abs() < 2e-4)
            .count();
        let creep = slides
            .iter()
            .filter(|s| s.excess > 0.0 && s.excess <= s.creep_fraction / (1.0 + s.creep_fraction))
            .count();
        let est: Vec<&&TrialRecord> = group.iter().filter(|t| t.slides > 0).collect();
        let cons = est.iter().filter(|t| t.mu_est <= t.mu_true).count();
        let err = est
            .iter()
            .map(|t| (t.mu_est - t.mu_true).abs())
            .sum::<f64>()
            / est.len().max(1) as f64;
        let sigma = group.iter().map(|t| t.position_noise_m).sum::<f64>() / n.max(1) as f64;
        let short = robot.rsplit('/').next().unwrap_or(&robot).to_string();
        println!(
            "{:<26} {:>3} {:>5.1} {:>6} {:>6.1}% {:>6.2}mm {:>5} {:>5} {:>9.1} {:>9.1} {:>6} {:>7} {:>7} {:>6} {:>5.0}% {:>8.4} {:>6.2}mm",
            short,
            leg,
            noise_k as f64 / 1000.0,
            n,
            100.0 * planar as f64 / n.max(1) as f64,
            max_off * 1e3,
            false_t,
            missed,
            mean_delay * 1e3,
            max_delay * 1e3,
            slides.len(),
            false_stick,
            false_slip,
            creep,
            100.0 * cons as f64 / est.len().max(1) as f64,
            err,
            sigma * 1e3
        );
    }
}

/// The slide likelihood's free parameters fitted to the slides by maximum likelihood.
///
/// Each slide at ratio `r` on `mu*` with its own creep fraction `c`, edge blur `e`, tilt
/// error `t` (`SlideOutcome::tilt_sigma`, with `--tilt`; else 0) and largest tangential
/// force `F` sticks with
/// probability `q + (1 − p − q) Φ(((1 + c) mu*/r − 1) / σ)`,
/// `σ² = σ_r² + e² + t² + (σ_f / F)²`: the model the explorer gives Bisection. The fit is a
/// grid search over the relative ratio error `σ_r` (`BisectionFriction::ratio_sigma`), the
/// force error `σ_f` (`SlideSettings::force_sigma_n`, N, on the crate's robot's scale: `F`
/// is divided by the robot's force scale, which the explorer applied to `force_sigma_n`),
/// the false-slip rate `p` (`BisectionFriction::misdetection`) and the false-stick rate `q`
/// (`BisectionFriction::false_stick`). Printed with the profile bounds where the
/// log-likelihood has dropped by 1.92 (a 95 % interval) for each group (robot and noise)
/// and all together.
fn fit_likelihood(trials: &[TrialRecord], tilt: bool) {
    let sigma_r: Vec<f64> = std::iter::once(0.0)
        .chain((0..=40).map(|k| 1e-4 * 10f64.powf(k as f64 / 16.0)))
        .collect();
    let sigma_f: Vec<f64> = vec![0.0, 0.1, 0.25, 0.5, 1.0, 2.0];
    let rates: Vec<f64> = std::iter::once(0.0)
        .chain((0..=29).map(|k| 1e-4 * 10f64.powf(k as f64 / 8.0)))
        .collect();
    let mut groups: Vec<(String, Option<(String, u64)>)> = trials
        .iter()
        .map(|t| {
            let key = (t.robot.clone(), (t.noise * 1000.0) as u64);
            (
                format!("{} x{:.1}", short_name(&t.robot), t.noise),
                Some(key),
            )
        })
        .collect();
    groups.sort();
    groups.dedup();
    groups.push(("all".to_string(), None));
    let default_force_sigma = haptic_foothold::estimation::SlideSettings::default()
        .force_sigma_n
        .max(1e-9);
    println!(
        "\nslide likelihood fit (MLE; [95 % profile interval]; logL at the fit and at the settings used)"
    );
    println!(
        "{:<24} {:>6} {:>22} {:>19} {:>22} {:>22} {:>8} {:>8}",
        "group",
        "slides",
        "ratio_sigma",
        "force_sigma_n",
        "misdetection (p)",
        "false_stick (q)",
        "logL",
        "used"
    );
    for (name, key) in groups {
        // (stuck, mu*/r, c, e² + t², F on the crate's robot's scale)
        let slides: Vec<(bool, f64, f64, f64, f64)> = trials
            .iter()
            .filter(|t| {
                key.as_ref()
                    .is_none_or(|(r, n)| &t.robot == r && (t.noise * 1000.0) as u64 == *n)
            })
            .flat_map(|t| {
                // A repeated (ambiguous) slide was not given to the posterior.
                t.slide_records
                    .iter()
                    .filter(|s| !s.repeated)
                    .map(move |s| {
                        // The explorer's force error was force_sigma_n × the robot's force
                        // scale: recover the scale from the likelihood it used
                        // (extra² − e² − t²) and fit on the crate's robot's scale (with a
                        // force error of zero in use, the scale is unknown and taken as 1).
                        let tilt2 = if tilt {
                            s.tilt_sigma * s.tilt_sigma
                        } else {
                            0.0
                        };
                        let fixed2 = s.edge_sigma * s.edge_sigma + tilt2;
                        let used_n = (s.extra_sigma * s.extra_sigma - fixed2).max(0.0).sqrt()
                            * s.tangential_force_n;
                        let scale = if used_n > 0.0 {
                            used_n / default_force_sigma
                        } else {
                            1.0
                        };
                        (
                            s.stuck,
                            s.mu_true / s.ratio,
                            s.creep_fraction,
                            fixed2,
                            s.tangential_force_n / scale.max(1e-9),
                        )
                    })
            })
            .filter(|s| s.4 > 0.0)
            .collect();
        if slides.is_empty() {
            continue;
        }
        let log_l = |sr: f64, sf: f64, p: f64, q: f64| -> f64 {
            slides
                .iter()
                .map(|&(stuck, m, c, e2, f)| {
                    let sigma = (sr * sr + e2 + (sf / f) * (sf / f)).sqrt().max(1e-9);
                    let phi = 0.5
                        * statrs::function::erf::erfc(
                            -((1.0 + c) * m - 1.0) / sigma / std::f64::consts::SQRT_2,
                        );
                    let p1 = q + (1.0 - p - q) * phi;
                    let like = if stuck { p1 } else { 1.0 - p1 };
                    like.max(1e-300).ln()
                })
                .sum()
        };
        let dims = [sigma_r.len(), sigma_f.len(), rates.len(), rates.len()];
        let index = |i: [usize; 4]| ((i[0] * dims[1] + i[1]) * dims[2] + i[2]) * dims[3] + i[3];
        let mut table = vec![f64::NEG_INFINITY; dims.iter().product()];
        let mut best = (f64::NEG_INFINITY, [0usize; 4]);
        for (i, &sr) in sigma_r.iter().enumerate() {
            for (j, &sf) in sigma_f.iter().enumerate() {
                for (k, &p) in rates.iter().enumerate() {
                    for (l, &q) in rates.iter().enumerate() {
                        let v = log_l(sr, sf, p, q);
                        table[index([i, j, k, l])] = v;
                        if v > best.0 {
                            best = (v, [i, j, k, l]);
                        }
                    }
                }
            }
        }
        // The symmetric model (`q = p`, one misdetection rate) too: the diagonal.
        let mut best_sym = (f64::NEG_INFINITY, [0usize; 4]);
        for i in 0..dims[0] {
            for j in 0..dims[1] {
                for k in 0..dims[2] {
                    let v = table[index([i, j, k, k])];
                    if v > best_sym.0 {
                        best_sym = (v, [i, j, k, k]);
                    }
                }
            }
        }
        for (label, symmetric, best) in [("", false, best), (" (q = p)", true, best_sym)] {
            let cut = best.0 - 1.92;
            // Per parameter: the largest log-likelihood at each grid value over the others.
            let mut profile: [Vec<f64>; 4] = dims.map(|d| vec![f64::NEG_INFINITY; d]);
            for i in 0..dims[0] {
                for j in 0..dims[1] {
                    for k in 0..dims[2] {
                        for l in 0..dims[3] {
                            if symmetric && k != l {
                                continue;
                            }
                            let v = table[index([i, j, k, l])];
                            for (a, g) in [i, j, k, l].into_iter().enumerate() {
                                profile[a][g] = profile[a][g].max(v);
                            }
                        }
                    }
                }
            }
            let grids: [&[f64]; 4] = [&sigma_r, &sigma_f, &rates, &rates];
            let interval = |a: usize| -> (f64, f64) {
                let inside: Vec<f64> = (0..dims[a])
                    .filter(|&g| profile[a][g] >= cut)
                    .map(|g| grids[a][g])
                    .collect();
                (
                    inside.first().copied().unwrap_or(f64::NAN),
                    inside.last().copied().unwrap_or(f64::NAN),
                )
            };
            let used = {
                let b = haptic_foothold::estimation::BisectionFriction::default();
                let s = haptic_foothold::estimation::SlideSettings::default();
                log_l(
                    b.ratio_sigma,
                    s.force_sigma_n,
                    b.misdetection,
                    b.false_stick,
                )
            };
            let cell = |a: usize, digits: usize| {
                let (lo, hi) = interval(a);
                format!(
                    "{:.d$} [{:.d$}, {:.d$}]",
                    grids[a][best.1[a]],
                    lo,
                    hi,
                    d = digits
                )
            };
            println!(
                "{:<24} {:>6} {:>22} {:>19} {:>22} {:>22} {:>8.1} {:>8.1}",
                format!("{name}{label}"),
                slides.len(),
                cell(0, 4),
                cell(1, 2),
                cell(2, 4),
                cell(3, 4),
                best.0,
                used
            );
        }
    }
}

fn short_name(robot: &str) -> String {
    robot.rsplit('/').next().unwrap_or(robot).to_string()
}
