//! Haptic exploration trials in the simulator: the robot stands on three legs under the
//! SOCP controller while the fourth runs the locomotion layer's [`ProbeDriver`] around a
//! planned foothold on a probe tile.
//!
//! [`run_exploration_trial`] is a scripted driver loop (sense, step, apply, step the
//! world): it stands the robot, shifts its centre of mass, swings the probing foot above
//! the foothold, explores it with the driver (whose explorer sees only proprioception and
//! whose slides are capped by the stance) and reports an [`ExplorationResult`] with the
//! ground truth beside the estimate.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::error::{Result, SimError, in_range};
use super::observe::{SimObserver, TickView};
use super::sensors::SensorNoiseSettings;
use super::stand::StandingSettings;
use super::terrain::{TerrainSettings, TileSpec};
use super::world::{PhysicsSettings, SimSettings, SimWorld};
use crate::estimation::{
    ExplorerSettings, FootholdEstimate, FrictionCone, FrictionStrategy, SlideOutcome,
};
use crate::locomotion::settings::{scale_controller, scale_explorer, scale_probe};
use crate::locomotion::{
    GaitOverrides, LocomotionSettings, ProbeDriver, ProbeSettings, RobotScale,
};
use crate::planning::{SwingTrajectory, support_point};
use crate::wbc::{
    Controller, ControllerInput, ControllerOutput, Leg, LegCommand, RobotModel, RobotState,
    SwingCommand, TrunkTarget,
};

/// The surface under the probed foothold in a trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProbeSite {
    /// Inclination of the probe tile, rad.
    pub inclination_rad: f64,
    /// Direction in which it rises, rad (azimuth from world x).
    pub direction_rad: f64,
    /// Its friction coefficient.
    pub mu: f64,
}

/// Settings of an exploration trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrialSettings {
    /// The probing leg. Default right front (the paper's).
    pub leg: Leg,
    /// The planned foothold is this far ahead of the leg's standing foot, m. Default 0.15.
    pub step_ahead_m: f64,
    /// Side of the square probe tile centred on the foothold, m. Default 0.24.
    pub probe_tile_m: f64,
    /// Friction coefficient of the flat ground the robot stands on. Default 0.8.
    pub ground_mu: f64,
    /// Angle-error bound of the stance feet's cones (their footholds are taken as
    /// explored before), rad. Default 0.02.
    pub stance_angle_bound_rad: f64,
    /// The centre of mass moves (as little as it must) to at least this far inside the
    /// stance triangle, m. Default 0.05.
    pub com_margin_m: f64,
    /// Time to move the centre of mass into the stance triangle, s. Default 0.8.
    pub com_shift_s: f64,
    /// Time to settle before lifting the probing foot, s. Default 0.3.
    pub settle_s: f64,
    /// The swing to the foothold rises this far above the ground, m. Default 0.08.
    pub swing_clearance_m: f64,
    /// Mean speed of that swing, m/s. Default 0.5.
    pub swing_speed_mps: f64,
    /// The explorer starts from this height above the foothold, m. Default 0.06.
    pub start_height_m: f64,
    /// Give up an exploration after this long, s. Default 60.
    pub max_exploration_s: f64,
    /// The physics (time step, contact softness, solver iterations).
    pub physics: PhysicsSettings,
    /// The explorer.
    pub explorer: ExplorerSettings,
    /// The probing leg's driver.
    pub probe: ProbeSettings,
    /// The controller.
    pub controller: crate::wbc::ControllerSettings,
    /// The robot file's `[gait]` overrides. `None`: the crate's own robot, standing as
    /// [`StandingSettings::default`] with the settings above as they are. `Some`: the
    /// robot stands in its resolved pose ([`LocomotionSettings::resolve`]), and the
    /// trial's lengths, the explorer, the probe and the controller are carried over to the
    /// robot's scale (identity for the crate's robot).
    pub robot_gait: Option<GaitOverrides>,
    /// With noise on, every sensor noise deviation is the simulator's default times this
    /// ([`SensorNoiseSettings::scaled`]). Default 1.
    pub noise_scale: f64,
}

impl Default for TrialSettings {
    fn default() -> Self {
        Self {
            leg: Leg::RightFront,
            step_ahead_m: 0.15,
            probe_tile_m: 0.24,
            ground_mu: 0.8,
            stance_angle_bound_rad: 0.02,
            com_margin_m: 0.05,
            com_shift_s: 0.8,
            settle_s: 0.3,
            swing_clearance_m: 0.08,
            swing_speed_mps: 0.5,
            start_height_m: 0.06,
            max_exploration_s: 60.0,
            physics: PhysicsSettings::default(),
            explorer: sim_explorer_settings(),
            probe: ProbeSettings::default(),
            controller: crate::wbc::ControllerSettings::default(),
            robot_gait: None,
            noise_scale: 1.0,
        }
    }
}

/// The explorer's defaults with the contact noise the simulator's default sensors give:
/// a contact point (the mean foot position over the detector's debounce window) is known
/// to about 0.3 mm, so the noise prior of the plane fit and the `Calibrated` criterion is
/// 0.5 mm instead of the generic 1 mm; the `Calibrated` criterion asks for 0.02 rad.
pub fn sim_explorer_settings() -> ExplorerSettings {
    let mut s = ExplorerSettings::default();
    s.plane.contact_noise_sigma_m = 0.5e-3;
    s.normal_criterion = crate::estimation::NormalCriterion::Calibrated(
        crate::estimation::CalibratedNormalCriterion {
            eps_rad: 0.02,
            ..Default::default()
        },
    );
    s
}

/// The outcome of one exploration trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExplorationResult {
    /// The explorer's report.
    pub estimate: FootholdEstimate,
    /// The true outward normal of the probe tile, world.
    pub normal_true_W: Vector3<f64>,
    /// A point of the probed tile's surface (its centre), world, m.
    pub surface_point_W: Vector3<f64>,
    /// The true friction coefficient of the probe tile.
    pub mu_true: f64,
    /// `||n - n*||²` of the estimate.
    pub normal_err_sq: f64,
    /// Exploration time (touches and slides), simulated s.
    pub time_s: f64,
    /// Largest slip of a stance foot from the lift of the probing foot to the end, m.
    pub stance_slip_max_m: f64,
    /// Whether the robot fell.
    pub fell: bool,
    /// Whether the exploration ran out of time.
    pub timed_out: bool,
    /// Every slide's outcome, in order.
    pub slides: Vec<SlideOutcome>,
    /// The smallest normal-force cap the stance allowed, N.
    pub min_normal_force_cap_n: f64,
    /// Control ticks in which a joint torque was clipped.
    pub saturated_ticks: u32,
    /// Control ticks in which the controller held its last command (solver failure).
    pub held_ticks: u32,
}

/// One trial: a world with flat ground of `settings.ground_mu` and a probe tile (`site`)
/// centred on the planned foothold `step_ahead_m` ahead of the probing leg's standing
/// foot; the robot stands, moves its centre of mass over the other three feet, swings
/// the probing foot above the foothold and explores it. `noise` switches the default
/// sensor noise (seeded by `seed`) on or off.
///
/// # Errors
/// Settings validation, world construction, controller start-up failures.
pub fn run_exploration_trial(
    model: &RobotModel,
    site: &ProbeSite,
    settings: &TrialSettings,
    noise: bool,
    seed: u64,
) -> Result<ExplorationResult> {
    run_exploration_trial_observed(model, site, settings, noise, seed, None)
}

/// [`run_exploration_trial`] with an `observer` that sees the world after every control
/// tick, from the centre-of-mass shift to the end of the exploration, and the final
/// estimate (for example a recording: `sim::recording::RerunRecorder`, feature
/// `rerun`). With `None` it is [`run_exploration_trial`].
///
/// # Errors
/// As [`run_exploration_trial`].
pub fn run_exploration_trial_observed(
    model: &RobotModel,
    site: &ProbeSite,
    settings: &TrialSettings,
    noise: bool,
    seed: u64,
    mut observer: Option<&mut dyn SimObserver>,
) -> Result<ExplorationResult> {
    let approach =
        TrialApproach::run_observed(model, site, settings, noise, seed, observer.as_deref_mut())?;
    approach.explore_observed(&settings.explorer, observer)
}

/// Several explorations of one foothold from one approach: the trial of
/// [`run_exploration_trial`] up to the exploration (world, stance, centre-of-mass shift,
/// swing above the foothold, hold), which does not depend on `settings.explorer`, run
/// once, then one exploration per entry of `explorers` from a copy of it
/// ([`TrialApproach::try_clone`]). Entry `k` of the result is what
/// [`run_exploration_trial`] returns with `settings.explorer = explorers[k]` (to the bit;
/// an error of the approach is every entry's).
pub fn run_explorations_from_one_approach(
    model: &RobotModel,
    site: &ProbeSite,
    settings: &TrialSettings,
    explorers: &[ExplorerSettings],
    noise: bool,
    seed: u64,
) -> Vec<Result<ExplorationResult>> {
    match TrialApproach::run(model, site, settings, noise, seed) {
        Ok(approach) => explore_each(approach, explorers, |_| {}),
        Err(e) => explorers.iter().map(|_| Err(e.clone())).collect(),
    }
}

/// One exploration per explorer from copies of `approach` (the last from `approach`
/// itself), in order, each a rayon task; `done(k)` is called as exploration `k` ends.
fn explore_each(
    approach: TrialApproach,
    explorers: &[ExplorerSettings],
    done: impl Fn(usize) + Sync,
) -> Vec<Result<ExplorationResult>> {
    use rayon::prelude::*;
    if explorers.is_empty() {
        return Vec::new();
    }
    let mut copies: Vec<Result<TrialApproach>> =
        (1..explorers.len()).map(|_| approach.try_clone()).collect();
    copies.push(Ok(approach));
    copies
        .into_par_iter()
        .zip(explorers.par_iter())
        .enumerate()
        .with_max_len(1)
        .map(|(k, (a, e))| {
            let r = a.and_then(|a| a.explore(e));
            done(k);
            r
        })
        .collect()
}

/// A trial at the end of its approach, ready to explore: the robot stands on three legs
/// with its centre of mass shifted over them and the probing foot held
/// `start_height_m` above the planned foothold ([`run_exploration_trial`] up to the
/// exploration). Nothing of it depends on the explorer's settings, so one approach can
/// serve several explorers ([`TrialApproach::try_clone`], [`TrialApproach::explore`]).
#[derive(Debug)]
pub struct TrialApproach {
    /// The trial's settings, carried over to the robot's scale (the explorer's excepted).
    settings: TrialSettings,
    /// The robot's scale when it has a robot file's gait (`TrialSettings::robot_gait`).
    scale: Option<RobotScale>,
    model: RobotModel,
    site: ProbeSite,
    /// The probe tile's centre, world, m.
    p_ground: Vector3<f64>,
    /// The foothold as the explorer sees it (the foot centre touching the tile's
    /// centre), world, m.
    p_star: Vector3<f64>,
    world: SimWorld,
    controller: Controller,
    legs: [LegCommand; 4],
    trunk: TrunkTarget,
    held_ticks: u32,
    saturated_ticks: u32,
}

impl TrialApproach {
    /// The approach of [`run_exploration_trial`] with the same arguments
    /// (`settings.explorer` is not used).
    ///
    /// # Errors
    /// Settings validation, world construction, controller start-up failures.
    pub fn run(
        model: &RobotModel,
        site: &ProbeSite,
        settings: &TrialSettings,
        noise: bool,
        seed: u64,
    ) -> Result<Self> {
        Self::run_observed(model, site, settings, noise, seed, None)
    }

    /// [`TrialApproach::run`] with an observer (see [`run_exploration_trial_observed`]).
    fn run_observed(
        model: &RobotModel,
        site: &ProbeSite,
        settings: &TrialSettings,
        noise: bool,
        seed: u64,
        mut observer: Option<&mut (dyn SimObserver + '_)>,
    ) -> Result<Self> {
        let leg = settings.leg;
        // The robot's standing pose and scale.
        let mut s = settings.clone();
        let (standing, scale) = match &settings.robot_gait {
            None => (StandingSettings::default(), None),
            Some(gait) => {
                let resolved = LocomotionSettings::default().resolve(model, gait)?;
                let scale = resolved.scale;
                let l = scale.length_ratio;
                s.step_ahead_m *= l;
                s.probe_tile_m *= l;
                s.com_margin_m *= scale.inradius_ratio;
                s.swing_clearance_m *= l;
                s.start_height_m *= l;
                s.probe = scale_probe(&settings.probe, &scale);
                s.controller = scale_controller(&settings.controller, &scale);
                let standing = StandingSettings {
                    base_height_m: resolved.gait.standing_base_height_m,
                    q_nominal: resolved.gait.standing_q,
                    ..Default::default()
                };
                (standing, Some(scale))
            }
        };
        let settings = s;
        // Where the probing foot stands: the standing pose at the origin.
        let mut data = model.make_data();
        let q0 = nalgebra::SVector::<f64, 12>::from_column_slice(&standing.q_nominal);
        model.update(
            &mut data,
            &Vector3::zeros(),
            &nalgebra::UnitQuaternion::identity(),
            &q0,
        )?;
        let foot0 = *data.foot_position(leg);
        // The foothold as the explorer sees it: where the foot centre is when the sphere
        // touches the probe tile's centre (the contacts it records are foot centres).
        let radius = model.leg(leg).foot_radius.unwrap_or(0.0);
        let p_ground = Vector3::new(foot0.x + settings.step_ahead_m, foot0.y, 0.0);
        let terrain = probe_terrain(&p_ground, site, &settings)?;
        let p_star = p_ground + site_normal(site) * radius;
        let mut sensors = if noise {
            SensorNoiseSettings::default().scaled(settings.noise_scale)
        } else {
            SensorNoiseSettings::off()
        };
        sensors.seed = seed;
        let sim = SimSettings {
            terrain,
            sensors,
            physics: settings.physics.clone(),
            ..Default::default()
        };
        let mut world = SimWorld::new(model, sim)?;
        let start = world.stand(&standing)?;
        let controller = Controller::new(model.clone(), settings.controller.clone())?;
        let stance_cone = FrictionCone::new(
            Vector3::z(),
            settings.ground_mu,
            settings.stance_angle_bound_rad,
        )?;
        let legs = [LegCommand::Stance(stance_cone); 4];
        let trunk = TrunkTarget::hold(start.p_WB, start.R_WB);

        // Centre of mass over the incentre of the other three feet (from the exact standing
        // configuration).
        model.update(&mut data, &start.p_WB, &start.R_WB, &start.q)?;
        let mut tri = [nalgebra::Vector2::zeros(); 3];
        for (slot, l) in tri.iter_mut().zip(Leg::ALL.iter().filter(|&&l| l != leg)) {
            *slot = data.foot_position(*l).xy();
        }
        let com0 = *data.com();
        let centre = support_point(&tri, &com0.xy(), settings.com_margin_m).map_err(|_| {
            SimError::OutOfRange {
                what: "com_margin_m",
                value: settings.com_margin_m,
                allowed: "below the stance triangle's inradius",
            }
        })?;
        let shift = Vector3::new(centre.x - com0.x, centre.y - com0.y, 0.0);
        let mut a = Self {
            settings,
            scale,
            model: model.clone(),
            site: *site,
            p_ground,
            p_star,
            world,
            controller,
            legs,
            trunk,
            held_ticks: 0,
            saturated_ticks: 0,
        };
        let settings = &a.settings.clone();
        let t_shift0 = a.world.time();
        if let Some(o) = observer.as_deref_mut() {
            o.on_start(&a.world);
        }
        while a.world.time() - t_shift0 < settings.com_shift_s + settings.settle_s {
            let u = ((a.world.time() - t_shift0) / settings.com_shift_s).clamp(0.0, 1.0);
            let h = u * u * (3.0 - 2.0 * u);
            a.trunk.p_WB = start.p_WB + shift * h;
            a.step_controller(None, observer.as_deref_mut())?;
        }

        // Swing the probing foot above the foothold.
        a.world.reset_record();
        let state = a.world.sense();
        a.controller.prepare(&state)?;
        let foot_now = *a.controller.data().foot_position(leg);
        let hover = p_star + Vector3::new(0.0, 0.0, settings.start_height_m);
        let swing = SwingTrajectory::new(
            foot_now,
            hover,
            settings.swing_clearance_m,
            settings.swing_speed_mps,
            a.world.time(),
        )?;
        let mut next_state = Some(state);
        loop {
            let state = next_state.take().unwrap_or_else(|| a.world.sense());
            let (p, v, done) = swing.sample(state.time_s);
            a.legs[leg.index()] = LegCommand::Swing(SwingCommand::impedance(
                p,
                v,
                settings.probe.stiffness_npm,
                settings.probe.damping_nspm,
            ));
            a.step_controller(Some(state), observer.as_deref_mut())?;
            if done {
                break;
            }
        }
        // A short hold above the foothold.
        let t_hold = a.world.time();
        while a.world.time() - t_hold < 0.1 {
            a.step_controller(None, observer.as_deref_mut())?;
        }
        Ok(a)
    }

    /// A copy that explores exactly as this approach would ([`SimWorld`]'s `Clone`,
    /// [`Controller::try_clone`]).
    ///
    /// # Errors
    /// The errors of [`Controller::try_clone`] (none for a controller that started).
    pub fn try_clone(&self) -> Result<Self> {
        Ok(Self {
            settings: self.settings.clone(),
            scale: self.scale,
            model: self.model.clone(),
            site: self.site,
            p_ground: self.p_ground,
            p_star: self.p_star,
            world: self.world.clone(),
            controller: self.controller.try_clone()?,
            legs: self.legs,
            trunk: self.trunk,
            held_ticks: self.held_ticks,
            saturated_ticks: self.saturated_ticks,
        })
    }

    /// The world at the end of the approach.
    pub fn world(&self) -> &SimWorld {
        &self.world
    }

    /// Explores the foothold with `explorer` (as `TrialSettings::explorer`, before the
    /// robot's scaling) and reports the trial: the rest of [`run_exploration_trial`].
    ///
    /// # Errors
    /// Explorer settings validation, controller and driver failures.
    pub fn explore(self, explorer: &ExplorerSettings) -> Result<ExplorationResult> {
        self.explore_observed(explorer, None)
    }

    /// [`TrialApproach::explore`] with an observer (see [`run_exploration_trial_observed`]).
    fn explore_observed(
        mut self,
        explorer: &ExplorerSettings,
        mut observer: Option<&mut (dyn SimObserver + '_)>,
    ) -> Result<ExplorationResult> {
        let explorer = match &self.scale {
            None => *explorer,
            Some(scale) => scale_explorer(explorer, scale),
        };
        let settings = &self.settings.clone();
        let model = &self.model.clone();
        let leg = settings.leg;
        let mut driver = ProbeDriver::new(
            leg,
            model.total_mass(),
            explorer,
            settings.probe.clone(),
            settings.controller.stance.clone(),
        )?;
        let state = self.world.sense();
        self.controller.prepare(&state)?;
        driver.start(self.p_star, self.controller.data(), state.time_s)?;
        let t0 = self.world.time();
        let mut slides = Vec::new();
        let mut timed_out = false;
        let mut next_state = Some(state);
        while !driver.explorer().is_done() {
            if self.world.time() - t0 > settings.max_exploration_s {
                timed_out = true;
                break;
            }
            if self.world.record().fell {
                break;
            }
            let state = next_state.take().unwrap_or_else(|| self.world.sense());
            self.controller.prepare(&state)?;
            let before = driver.explorer().estimate().slides;
            let tick = driver.tick(model, self.controller.data(), &state, &self.legs)?;
            if driver.explorer().estimate().slides > before
                && let Some(outcome) = driver.explorer().last_slide()
            {
                slides.push(*outcome);
            }
            self.legs[leg.index()] = tick.leg_command;
            let out = self.controller.command(&self.trunk, &self.legs)?.clone();
            self.apply(&out, Some(&driver), observer.as_deref_mut())?;
        }
        let estimate: FootholdEstimate = *driver.explorer().estimate();
        let world = &self.world;
        if let Some(o) = observer {
            o.on_exploration_end(world, leg, &estimate);
        }
        let normal_true = site_normal(&self.site);
        let stance: Vec<Leg> = Leg::ALL.iter().copied().filter(|&l| l != leg).collect();
        Ok(ExplorationResult {
            estimate,
            normal_true_W: normal_true,
            surface_point_W: self.p_ground,
            mu_true: self.site.mu,
            normal_err_sq: (estimate.normal_W.into_inner() - normal_true).norm_squared(),
            time_s: if timed_out {
                world.time() - t0
            } else {
                estimate.time_used_s
            },
            stance_slip_max_m: world.record().max_slip_of(&stance),
            fell: world.record().fell,
            timed_out,
            slides,
            min_normal_force_cap_n: driver.min_normal_force_cap(),
            saturated_ticks: self.saturated_ticks,
            held_ticks: self.held_ticks,
        })
    }

    /// One controller tick of the approach (the state sensed now unless given), then
    /// [`TrialApproach::apply`].
    fn step_controller(
        &mut self,
        state: Option<RobotState>,
        observer: Option<&mut (dyn SimObserver + '_)>,
    ) -> Result<()> {
        let state = state.unwrap_or_else(|| self.world.sense());
        let out = self
            .controller
            .step(&ControllerInput {
                state,
                trunk: self.trunk,
                legs: self.legs,
            })?
            .clone();
        self.apply(&out, None, observer)
    }

    /// The end of a tick of the driver loop: counts held and saturated commands, applies
    /// the torques, steps the world one control period and shows the observer.
    fn apply(
        &mut self,
        out: &ControllerOutput,
        probe: Option<&ProbeDriver>,
        observer: Option<&mut (dyn SimObserver + '_)>,
    ) -> Result<()> {
        if out.held_last_command {
            self.held_ticks += 1;
        }
        if out.any_saturated() {
            self.saturated_ticks += 1;
        }
        self.world.apply(&out.tau)?;
        self.world.step_control_period()?;
        if let Some(o) = observer {
            o.on_tick(&TickView {
                world: &self.world,
                legs: &self.legs,
                forces: out.forces.as_ref(),
                probe,
                events: &[],
            });
        }
        Ok(())
    }
}

fn site_normal(site: &ProbeSite) -> Vector3<f64> {
    TileSpec {
        center_xy_m: [0.0, 0.0],
        size_xy_m: [1.0, 1.0],
        center_height_m: 0.0,
        inclination_rad: site.inclination_rad,
        direction_rad: site.direction_rad,
        mu: site.mu,
    }
    .normal()
    .into_inner()
}

/// Flat ground of `ground_mu` with a square hole around `p_star` filled by the probe tile.
fn probe_terrain(
    p_star: &Vector3<f64>,
    site: &ProbeSite,
    settings: &TrialSettings,
) -> Result<TerrainSettings> {
    in_range(
        "probe_tile_m",
        settings.probe_tile_m,
        0.05,
        2.0,
        "[0.05, 2] m",
    )?;
    let h = 0.5 * settings.probe_tile_m;
    let (px, py) = (p_star.x, p_star.y);
    let extent = 4.0;
    let mu = settings.ground_mu;
    let probe = TileSpec {
        center_xy_m: [px, py],
        size_xy_m: [settings.probe_tile_m, settings.probe_tile_m],
        center_height_m: 0.0,
        inclination_rad: site.inclination_rad,
        direction_rad: site.direction_rad,
        mu: site.mu,
    };
    let rect = |x0: f64, x1: f64, y0: f64, y1: f64| {
        TileSpec::flat([0.5 * (x0 + x1), 0.5 * (y0 + y1)], [x1 - x0, y1 - y0], mu)
    };
    Ok(TerrainSettings::FixedTiles(vec![
        probe,
        rect(-extent, px - h, -extent, extent),
        rect(px + h, extent, -extent, extent),
        rect(px - h, px + h, -extent, py - h),
        rect(px - h, px + h, py + h, extent),
    ]))
}

/// One trial of an evaluation: the probed surface, the explorer's criterion and strategy,
/// and the sensor noise with its seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrialSpec {
    /// The probed surface.
    pub site: ProbeSite,
    /// The normal criterion.
    pub criterion: crate::estimation::NormalCriterion,
    /// The friction strategy.
    pub strategy: crate::estimation::FrictionStrategy,
    /// Sensor noise on (the simulator's defaults) or off.
    pub noise: bool,
    /// Seed of the sensor noise.
    pub seed: u64,
}

impl TrialSpec {
    /// `base` with this spec's normal criterion and friction strategy.
    pub fn trial_settings(&self, base: &TrialSettings) -> TrialSettings {
        let mut settings = base.clone();
        settings.explorer.normal_criterion = self.criterion;
        settings.explorer.friction = self.strategy;
        settings
    }
}

/// Runs independent trials in parallel (rayon); each is seeded by its own spec, so the
/// results, returned in the order of `specs`, do not depend on the number of threads.
/// `done` is called once per spec as its trial finishes (e.g. to advance a progress bar).
///
/// A trial with the noise off does not depend on its seed (the seed only drives the
/// sensor noise; `tests/haptic_exploration.rs` checks that two such trials agree to the
/// bit), so specs that differ only in the seed of a noise-off trial are simulated once
/// and share the result. paper_eval's friction rows are of that kind: flat tiles, one per
/// `mu*`, ten trials each, so its noise-off friction rows cost a tenth.
///
/// Trials that differ only in the explorer's criterion or strategy share their approach
/// (everything before the exploration depends on the site, the noise and its seed alone):
/// it is simulated once and each of them explores from a copy of it
/// ([`run_explorations_from_one_approach`]; the results are those of the trials run
/// alone, to the bit, `tests/shared_approach.rs`). paper_eval's trials come in such
/// pairs (paper and calibrated criterion, paper and bisection friction strategy).
pub fn run_trials(
    model: &RobotModel,
    specs: &[TrialSpec],
    base: &TrialSettings,
    done: &(dyn Fn() + Sync),
) -> Vec<Result<ExplorationResult>> {
    use rayon::prelude::*;
    // What a trial's result depends on: the seed only with the noise on.
    let canonical = |s: &TrialSpec| TrialSpec {
        seed: if s.noise { s.seed } else { 0 },
        ..*s
    };
    let mut unique: Vec<TrialSpec> = Vec::new();
    let mut copies: Vec<usize> = Vec::new();
    let index: Vec<usize> = specs
        .iter()
        .map(|s| {
            let c = canonical(s);
            match unique.iter().position(|u| *u == c) {
                Some(k) => {
                    copies[k] += 1;
                    k
                }
                None => {
                    unique.push(c);
                    copies.push(1);
                    unique.len() - 1
                }
            }
        })
        .collect();
    // The trials that share an approach: same site, noise and (canonical) seed.
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (k, u) in unique.iter().enumerate() {
        let same = |g: &Vec<usize>| {
            let v = &unique[g[0]];
            v.site == u.site && v.noise == u.noise && v.seed == u.seed
        };
        match groups.iter_mut().find(|g| same(g)) {
            Some(g) => g.push(k),
            None => groups.push(vec![k]),
        }
    }
    // The long groups first, taken in this order by whichever thread is free
    // (`par_bridge`), so that no thread is left with a long one at the end: the paper's
    // friction schedule slides ~120 times (~25 s simulated), every other trial takes 3-6 s.
    // The explorations of a group are tasks of their own, so a free thread takes one over.
    groups.sort_by_key(|g| {
        !g.iter()
            .any(|&k| matches!(unique[k].strategy, FrictionStrategy::Paper(_)))
    });
    let mut results: Vec<(usize, Result<ExplorationResult>)> = groups
        .iter()
        .par_bridge()
        .flat_map_iter(|g| {
            let first = &unique[g[0]];
            let settings = first.trial_settings(base);
            let explorers: Vec<ExplorerSettings> = g
                .iter()
                .map(|&k| unique[k].trial_settings(base).explorer)
                .collect();
            let approach =
                TrialApproach::run(model, &first.site, &settings, first.noise, first.seed);
            let rs: Vec<Result<ExplorationResult>> = match approach {
                Ok(a) => explore_each(a, &explorers, |i| {
                    for _ in 0..copies[g[i]] {
                        done();
                    }
                }),
                Err(e) => g
                    .iter()
                    .map(|&k| {
                        for _ in 0..copies[k] {
                            done();
                        }
                        Err(e.clone())
                    })
                    .collect(),
            };
            g.iter().copied().zip(rs).collect::<Vec<_>>()
        })
        .collect();
    results.sort_by_key(|(k, _)| *k);
    index.iter().map(|&k| results[k].1.clone()).collect()
}
