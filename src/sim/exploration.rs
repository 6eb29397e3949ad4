//! Haptic exploration in the simulator: the robot stands on three legs under the SOCP
//! controller while the fourth runs the [`Explorer`] around a planned foothold.
//!
//! The explorer sees only what a robot without foot sensors has: the foot position and
//! velocity from the noisy joint encoders and trunk state through the model's
//! kinematics, and the foot force from the joint-torque residual
//! `f = -J⁻ᵀ (tau_commanded - tau_gravity)`. The probing foot's force enters the stance
//! SOCP as a known external force, and before every slide the scheduled normal force is
//! capped so that the three stance forces stay inside their cones under gravity (an
//! exact-wrench SOCP must be feasible at the cap, with a safety factor).
//!
//! [`ProbeDriver`] is the per-tick logic (used by the paper evaluation and the wedge
//! walk); [`run_exploration_trial`] builds a world with one probe tile, stands the robot,
//! shifts its centre of mass, swings the probing foot above the foothold, explores it and
//! reports an [`ExplorationResult`].

use nalgebra::{Matrix3, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use super::error::{Result, SimError, in_range};
use super::sensors::{SensorNoiseSettings, Sensors};
use super::stand::StandingSettings;
use super::terrain::{TerrainSettings, TileSpec};
use super::world::{PhysicsSettings, SimSettings, SimWorld};
use crate::estimation::{
    Explorer, ExplorerSettings, FootCommand, FootMeasurement, FootholdEstimate, FrictionCone,
    SlideOutcome, Tracking,
};
use crate::planning::{SwingTrajectory, support_point};
use crate::wbc::model::STANDARD_GRAVITY;
use crate::wbc::{
    Controller, ControllerOutput, ExternalForce, Leg, LegCommand, RobotData, RobotModel,
    StanceContact, StanceForceSolver, StanceProblem, SwingCommand, TrunkTarget,
};

/// Settings of a probing leg's driver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProbeSettings {
    /// Swing-foot stiffness while approaching and moving between touches, N/m.
    /// Default 1500.
    pub stiffness_npm: f64,
    /// Swing-foot damping, N·s/m. Default 60.
    pub damping_nspm: f64,
    /// The cap on the slides' normal force is this fraction of the largest normal force
    /// the stance can bear, in (0, 1]. Default 0.6.
    pub normal_force_safety: f64,
    /// Resolution of the search for that largest force, N. Default 5.
    pub normal_force_step_n: f64,
}

impl Default for ProbeSettings {
    fn default() -> Self {
        Self {
            stiffness_npm: 1500.0,
            damping_nspm: 60.0,
            normal_force_safety: 0.6,
            normal_force_step_n: 5.0,
        }
    }
}

impl ProbeSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`SimError::OutOfRange`] or [`SimError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        in_range(
            "stiffness_npm",
            self.stiffness_npm,
            1.0,
            1e6,
            "[1, 1e6] N/m",
        )?;
        in_range(
            "damping_nspm",
            self.damping_nspm,
            0.0,
            1e5,
            "[0, 1e5] N s/m",
        )?;
        in_range(
            "normal_force_safety",
            self.normal_force_safety,
            1e-3,
            1.0,
            "(0, 1]",
        )?;
        in_range(
            "normal_force_step_n",
            self.normal_force_step_n,
            0.1,
            100.0,
            "[0.1, 100] N",
        )
    }
}

/// What the probing leg's driver measured and did in one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeTick {
    /// The measurement handed to the explorer (world frame).
    pub measurement: FootMeasurement,
    /// The explorer's command.
    pub command: FootCommand,
    /// The probing leg's command for the controller.
    pub leg_command: LegCommand,
}

/// Runs an [`Explorer`] on one leg from proprioceptive signals and turns its commands into
/// the controller's [`LegCommand`]; caps the slides' normal force from the stance.
#[derive(Debug)]
pub struct ProbeDriver {
    leg: Leg,
    settings: ProbeSettings,
    model: RobotModel,
    data: RobotData,
    explorer: Explorer,
    cap_solver: StanceForceSolver,
    was_settling: bool,
    slides: u32,
    min_cap_n: f64,
}

impl ProbeDriver {
    /// A driver for `leg` with the explorer's and its own settings; `cap_solver` settings
    /// are the controller's SOCP settings (so the cap matches what the controller can do).
    ///
    /// # Errors
    /// Validation errors of the settings.
    pub fn new(
        leg: Leg,
        model: &RobotModel,
        explorer: ExplorerSettings,
        settings: ProbeSettings,
        stance: crate::wbc::StanceForceSettings,
    ) -> Result<Self> {
        settings.validate()?;
        Ok(Self {
            leg,
            settings,
            model: model.clone(),
            data: model.make_data(),
            explorer: Explorer::new(explorer)?,
            cap_solver: StanceForceSolver::new(stance)?,
            was_settling: false,
            slides: 0,
            min_cap_n: f64::INFINITY,
        })
    }

    /// The explorer.
    pub fn explorer(&self) -> &Explorer {
        &self.explorer
    }

    /// The smallest normal-force cap set so far in this exploration, N (infinite before
    /// the first slide).
    pub fn min_normal_force_cap(&self) -> f64 {
        self.min_cap_n
    }

    /// Starts exploring around `p_star_W` from the sensed foot position.
    ///
    /// # Errors
    /// Kinematics errors for bad sensor values; the explorer's errors.
    pub fn start(&mut self, p_star_W: Vector3<f64>, sensors: &Sensors) -> Result<()> {
        let (p, _, _) = self.foot_state(sensors)?;
        self.explorer
            .start(p_star_W, p, Vector3::z(), sensors.time_s)?;
        self.was_settling = false;
        self.slides = 0;
        self.min_cap_n = f64::INFINITY;
        Ok(())
    }

    /// Foot position (m), velocity (m/s) and estimated ground reaction force (N) of the
    /// probing leg, from the sensors alone (see [`proprioceptive_foot_state`]).
    fn foot_state(&mut self, s: &Sensors) -> Result<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
        proprioceptive_foot_state(&self.model, &mut self.data, self.leg, s)
    }

    /// One tick: measures, steps the explorer, caps the normal force before a slide, and
    /// returns the probing leg's command. `stance` are the other legs' commands (their
    /// cones), `p_WCom_W` the centre of mass.
    ///
    /// # Errors
    /// Kinematics, explorer and SOCP-setup errors.
    pub fn tick(&mut self, sensors: &Sensors, stance: &[LegCommand; 4]) -> Result<ProbeTick> {
        let (p, v, f) = self.foot_state(sensors)?;
        let measurement = FootMeasurement {
            time_s: sensors.time_s,
            position_W: p,
            velocity_W: v,
            force_W: f,
        };
        let settling = self.explorer.phase() == "settling";
        if settling && !self.was_settling {
            let cap = self.normal_force_capacity(stance, &p)?;
            let cap = (cap * self.settings.normal_force_safety).max(1.0);
            self.explorer.set_normal_force_cap(cap)?;
            self.min_cap_n = self.min_cap_n.min(self.explorer.normal_force_cap());
        }
        self.was_settling = settling;
        let command = self.explorer.step(&measurement)?;
        let k = self.settings.stiffness_npm;
        let d = self.settings.damping_nspm;
        let swing = match command.tracking {
            Tracking::Impedance => SwingCommand {
                f_ff_W: command.force_W,
                ..SwingCommand::impedance(command.position_W, command.velocity_W, k, d)
            },
            Tracking::ForceOnly => SwingCommand::force_only(command.force_W, true)
                .touching(self.explorer.estimate().normal_W.into_inner()),
        };
        self.slides = self.explorer.estimate().slides;
        Ok(ProbeTick {
            measurement,
            command,
            leg_command: LegCommand::Swing(swing),
        })
    }

    /// The largest normal force (N) the probing foot at `p_W` may press with while the
    /// stance feet hold the robot against gravity inside their cones, the tangential part
    /// at the next slide's ratio in either direction of the slide axis.
    fn normal_force_capacity(
        &mut self,
        stance: &[LegCommand; 4],
        p_W: &Vector3<f64>,
    ) -> Result<f64> {
        let mut contacts = [None; 4];
        for leg in Leg::ALL {
            if leg == self.leg {
                continue;
            }
            if let LegCommand::Stance(cone) = &stance[leg.index()] {
                let r = self.model.leg(leg).foot_radius.unwrap_or(0.0);
                contacts[leg.index()] = Some(StanceContact {
                    p_WF: self.data.foot_position(leg) - cone.normal().into_inner() * r,
                    cone: *cone,
                });
            }
        }
        let n = self.explorer.estimate().normal_W.into_inner();
        let ratio = self.explorer.friction().next_ratio();
        let frame = crate::estimation::surface_frame(&self.explorer.estimate().normal_W);
        let t1 = frame.matrix().column(0).into_owned();
        let t2 = frame.matrix().column(1).into_owned();
        let weight = Vector6::new(
            0.0,
            0.0,
            self.model.total_mass() * STANDARD_GRAVITY,
            0.0,
            0.0,
            0.0,
        );
        let com = *self.data.com();
        let step = self.settings.normal_force_step_n;
        let max = self.explorer.settings().slide.max_normal_force_n;
        let mut best = 0.0;
        let mut f_n = step;
        while f_n <= max + 1e-9 {
            let mut ok = true;
            // The reaction on the robot: +n f_n and the tangential reaction of the slide.
            for t in [t1, -t1, t2, -t2] {
                let external = [ExternalForce {
                    p_W: *p_W,
                    f_W: n * f_n - t * (ratio * f_n),
                }];
                let problem = StanceProblem {
                    contacts,
                    p_WCom: com,
                    wrench_des: weight,
                    external: &external,
                    tracking: crate::wbc::Tracking::Exact,
                };
                if self.cap_solver.solve(&problem).is_err() {
                    ok = false;
                    break;
                }
            }
            if !ok {
                break;
            }
            best = f_n;
            f_n += step;
        }
        Ok(best)
    }
}

/// A foot's position (m), velocity (m/s) and estimated ground reaction force on it (N),
/// world frame, from what a robot without foot sensors has: the model's kinematics on
/// the sensed trunk pose and joint angles, the joint rates, and the joint-torque residual
/// `f = -J⁻ᵀ (tau_commanded - tau_gravity)` (zero where the leg Jacobian is singular).
/// Updates `data` to the sensed configuration.
///
/// # Errors
/// Kinematics errors for non-finite sensor values.
pub fn proprioceptive_foot_state(
    model: &RobotModel,
    data: &mut RobotData,
    leg: Leg,
    s: &Sensors,
) -> Result<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
    model.update(data, &s.p_WB, &s.R_WB, &s.q)?;
    let li = leg.index();
    let p = *data.foot_position(leg);
    let J: Matrix3<f64> = *data.foot_jacobian(leg);
    let qd = s.qd.fixed_rows::<3>(3 * li).into_owned();
    let v = s.v_WB + s.w_WB.cross(&(p - s.p_WB)) + J * qd;
    let residual = s.tau_commanded.fixed_rows::<3>(3 * li).into_owned() - data.gravity_torques(leg);
    // tau - g = Jᵀ F (F: force the foot applies); the ground's reaction is -F.
    let f = J
        .transpose()
        .lu()
        .solve(&residual)
        .map(|applied| -applied)
        .unwrap_or_else(Vector3::zeros);
    Ok((p, v, f))
}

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
    let leg = settings.leg;
    let standing = StandingSettings::default();
    // Where the probing foot stands: the model's nominal stance at the origin.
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
    let terrain = probe_terrain(&p_ground, site, settings)?;
    let p_star = p_ground + site_normal(site) * radius;
    let mut sensors = if noise {
        SensorNoiseSettings::default()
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
    let mut controller = Controller::new(model.clone(), settings.controller.clone())?;
    let stance_cone = FrictionCone::new(
        Vector3::z(),
        settings.ground_mu,
        settings.stance_angle_bound_rad,
    )?;
    let mut legs = [LegCommand::Stance(stance_cone); 4];
    let mut trunk = TrunkTarget::hold(start.p_WB, start.R_WB);

    // Centre of mass over the incentre of the other three feet.
    let s0 = world.sense();
    model.update(&mut data, &s0.p_WB, &s0.R_WB, &s0.q)?;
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
    let t_shift0 = world.time();
    let mut held_ticks = 0u32;
    let mut saturated_ticks = 0u32;
    let mut run = |world: &mut SimWorld,
                   controller: &mut Controller,
                   trunk: &TrunkTarget,
                   legs: &[LegCommand; 4]|
     -> Result<ControllerOutput> {
        let sensors = world.sense();
        let out = controller
            .step(&sensors.controller_input(*trunk, *legs))?
            .clone();
        if out.held_last_command {
            held_ticks += 1;
        }
        if out.any_saturated() {
            saturated_ticks += 1;
        }
        world.apply(&out.tau)?;
        world.step_control_period()?;
        Ok(out)
    };
    while world.time() - t_shift0 < settings.com_shift_s + settings.settle_s {
        let s = ((world.time() - t_shift0) / settings.com_shift_s).clamp(0.0, 1.0);
        let h = s * s * (3.0 - 2.0 * s);
        trunk.p_WB = start.p_WB + shift * h;
        run(&mut world, &mut controller, &trunk, &legs)?;
    }

    // Swing the probing foot above the foothold.
    world.reset_record();
    let s1 = world.sense();
    model.update(&mut data, &s1.p_WB, &s1.R_WB, &s1.q)?;
    let foot_now = *data.foot_position(leg);
    let hover = p_star + Vector3::new(0.0, 0.0, settings.start_height_m);
    let swing = SwingTrajectory::new(
        foot_now,
        hover,
        settings.swing_clearance_m,
        settings.swing_speed_mps,
        world.time(),
    )
    .map_err(|_| SimError::OutOfRange {
        what: "swing",
        value: settings.swing_speed_mps,
        allowed: "a valid swing",
    })?;
    loop {
        let (p, v, done) = swing.sample(world.time());
        legs[leg.index()] = LegCommand::Swing(SwingCommand::impedance(
            p,
            v,
            settings.probe.stiffness_npm,
            settings.probe.damping_nspm,
        ));
        run(&mut world, &mut controller, &trunk, &legs)?;
        if done {
            break;
        }
    }
    // A short hold above the foothold.
    let t_hold = world.time();
    while world.time() - t_hold < 0.1 {
        run(&mut world, &mut controller, &trunk, &legs)?;
    }

    // Explore.
    let mut driver = ProbeDriver::new(
        leg,
        model,
        settings.explorer,
        settings.probe.clone(),
        settings.controller.stance.clone(),
    )?;
    driver.start(p_star, &world.sense())?;
    let t0 = world.time();
    let mut slides = Vec::new();
    let mut timed_out = false;
    while !driver.explorer().is_done() {
        if world.time() - t0 > settings.max_exploration_s {
            timed_out = true;
            break;
        }
        if world.record().fell {
            break;
        }
        let sensors = world.sense();
        let before = driver.explorer().estimate().slides;
        let tick = driver.tick(&sensors, &legs)?;
        if driver.explorer().estimate().slides > before
            && let Some(outcome) = driver.explorer().last_slide()
        {
            slides.push(*outcome);
        }
        legs[leg.index()] = tick.leg_command;
        run(&mut world, &mut controller, &trunk, &legs)?;
    }
    let estimate = *driver.explorer().estimate();
    let normal_true = site_normal(site);
    let stance: Vec<Leg> = Leg::ALL.iter().copied().filter(|&l| l != leg).collect();
    Ok(ExplorationResult {
        estimate,
        normal_true_W: normal_true,
        mu_true: site.mu,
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
        saturated_ticks,
        held_ticks,
    })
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

/// Runs independent trials in parallel (rayon); each is seeded by its own spec, so the
/// results, returned in the order of `specs`, do not depend on the number of threads.
/// `done` is called once per finished trial (e.g. to advance a progress bar).
pub fn run_trials(
    model: &RobotModel,
    specs: &[TrialSpec],
    base: &TrialSettings,
    done: &(dyn Fn() + Sync),
) -> Vec<Result<ExplorationResult>> {
    use rayon::prelude::*;
    specs
        .par_iter()
        .map(|spec| {
            let mut settings = base.clone();
            settings.explorer.normal_criterion = spec.criterion;
            settings.explorer.friction = spec.strategy;
            let r = run_exploration_trial(model, &spec.site, &settings, spec.noise, spec.seed);
            done();
            r
        })
        .collect()
}
