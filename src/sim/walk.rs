//! The wedge walk: the [`HapticCrawl`] driven in the simulator over unknown random-wedge
//! terrain.
//!
//! [`walk`] is the template of a robot's loop — sense, step the layer, apply the torques,
//! step the world — plus the evaluation a simulator allows: ground truth for each foothold
//! record, stance slip and falls. Everything that decides what the legs do is in
//! [`crate::locomotion`].

use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::error::{Result, SimError, in_range};
use super::exploration::sim_explorer_settings;
use super::faults::{
    FaultSettings, ICE_MU, choose_tiles, fault_rng, ice_tile_candidates, lost_robot_state,
};
use super::observe::{SimObserver, TickView};
use super::sensors::SensorNoiseSettings;
use super::stand::StandingSettings;
use super::terrain::{RandomWedgeSettings, TerrainSettings, TileId};
use super::world::{MonitorSettings, PhysicsSettings, SimSettings, SimWorld};
use crate::estimation::{ExplorerSettings, FrictionCone};
use crate::locomotion::{
    Event, FootholdDecision, FootholdRecord, GaitOverrides, GaitSettings, HapticCrawl,
    LocomotionError, LocomotionSettings, PhaseKind, ProbeSettings, ResolvedSettings, StopReason,
};
use crate::planning::{CrawlSettings, HapticPluginSettings, RejectReason};
use crate::wbc::{ControllerSettings, Leg, LegCommand, RobotModel};

/// Every setting of a wedge walk (a TOML file of the example maps onto this). The
/// locomotion sections (`gait`, `controller`, `explorer`, `probe`, `planner`, `plugin`)
/// are those of [`LocomotionSettings`]: left out, they are derived for the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WalkSettings {
    /// Distance to walk along world x, m: the walk ends when the trunk has covered it.
    /// Default 3.
    pub length_m: f64,
    /// Give up after this much simulated time, s. Default 900.
    pub max_time_s: f64,
    /// The terrain (seeded random wedges).
    pub terrain: RandomWedgeSettings,
    /// Sensor noise.
    pub sensors: SensorNoiseSettings,
    /// Physics.
    pub physics: PhysicsSettings,
    /// Land every foot with a flat-ground cone of this coefficient and explore nothing.
    pub fixed_cone_mu: Option<f64>,
    /// The gait.
    pub gait: GaitSettings,
    /// The whole-body controller (derived when left out).
    pub controller: Option<ControllerSettings>,
    /// The haptic explorer (derived when left out, with the simulated sensors' contact
    /// noise: see [`sim_explorer_settings`]).
    pub explorer: Option<ExplorerSettings>,
    /// The probing leg's driver (derived when left out).
    pub probe: Option<ProbeSettings>,
    /// The crawl planner (derived when left out).
    pub planner: Option<CrawlSettings>,
    /// The haptic plugin (derived when left out).
    pub plugin: Option<HapticPluginSettings>,
    /// Judge SOCPs per control tick. Default 1.
    pub judge_solves_per_tick: u32,
    /// Faults of the world ([`FaultSettings`]), all off by default.
    pub faults: FaultSettings,
}

impl Default for WalkSettings {
    fn default() -> Self {
        let l = LocomotionSettings::default();
        Self {
            length_m: 3.0,
            max_time_s: 900.0,
            terrain: RandomWedgeSettings::default(),
            sensors: SensorNoiseSettings::default(),
            physics: PhysicsSettings::default(),
            fixed_cone_mu: l.fixed_cone_mu,
            gait: l.gait,
            controller: l.controller,
            explorer: l.explorer,
            probe: l.probe,
            planner: l.planner,
            plugin: l.plugin,
            judge_solves_per_tick: l.judge_solves_per_tick,
            faults: FaultSettings::default(),
        }
    }
}

impl WalkSettings {
    /// The locomotion layer's part.
    pub fn locomotion(&self) -> LocomotionSettings {
        LocomotionSettings {
            fixed_cone_mu: self.fixed_cone_mu,
            gait: self.gait.clone(),
            controller: self.controller.clone(),
            explorer: self.explorer,
            probe: self.probe.clone(),
            planner: self.planner,
            plugin: self.plugin,
            judge_solves_per_tick: self.judge_solves_per_tick,
        }
    }

    /// Checks every part that does not depend on the robot.
    ///
    /// # Errors
    /// The first validation error; [`SimError::OutOfRange`] when the field does not reach
    /// the goal.
    pub fn validate(&self) -> Result<()> {
        in_range("length_m", self.length_m, 0.05, 100.0, "[0.05, 100] m")?;
        in_range("max_time_s", self.max_time_s, 1.0, 1e5, "[1, 1e5] s")?;
        TerrainSettings::RandomWedges(self.terrain.clone()).validate()?;
        if self.terrain.x_range_m[1] < self.length_m + 0.8 {
            return Err(SimError::OutOfRange {
                what: "terrain.x_range_m (must reach length_m + 0.8 m)",
                value: self.terrain.x_range_m[1],
                allowed: ">= length_m + 0.8",
            });
        }
        self.sensors.validate()?;
        self.physics.validate()?;
        self.faults.validate()?;
        self.locomotion().validate()?;
        Ok(())
    }

    /// The settings resolved for `model` with the robot file's `[gait]` overrides `file`;
    /// a derived explorer gets the simulated sensors' contact noise prior and normal
    /// criterion ([`sim_explorer_settings`]).
    ///
    /// # Errors
    /// [`SimError::Locomotion`] with the layer's error (a setting the robot cannot
    /// honour names its key and the limit).
    pub fn resolve(&self, model: &RobotModel, file: &GaitOverrides) -> Result<ResolvedSettings> {
        let mut resolved = self.locomotion().resolve(model, file)?;
        if self.explorer.is_none() {
            let sim = sim_explorer_settings();
            resolved.explorer.plane.contact_noise_sigma_m = sim.plane.contact_noise_sigma_m;
            resolved.explorer.normal_criterion = sim.normal_criterion;
        }
        Ok(resolved)
    }
}

/// One foothold decision of a walk, with the simulator's ground truth beside it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WalkFoothold {
    /// The leg.
    pub leg: Leg,
    /// The decision.
    pub decision: FootholdDecision,
    /// Why it was rejected, if it was.
    pub reason: Option<RejectReason>,
    /// The foothold (a stance: the landed foot centre), world, m.
    pub position_W: Vector3<f64>,
    /// True outward normal of the tile under it.
    pub normal_true_W: Vector3<f64>,
    /// Estimated (or assumed) normal.
    pub normal_est_W: Vector3<f64>,
    /// `||n - n*||²`.
    pub normal_err_sq: f64,
    /// True friction coefficient of the tile (NaN off the field).
    pub mu_true: f64,
    /// Estimated (or assumed) coefficient; 0 when none.
    pub mu_est: f64,
    /// Touches made (0 when reused or fixed).
    pub touches: usize,
    /// Slides made.
    pub slides: u32,
    /// Simulated time of the decision, s.
    pub time_s: f64,
    /// Largest slip of the foot while it stood on this foothold, m (0 for a foothold it
    /// did not stand on; evaluation only).
    pub stance_slip_m: f64,
    /// Largest friction use of the simulator's true contact force while the foot stood
    /// here: `|f_t| / (mu* f_n)` against the true cone of the tile under the contact point
    /// (1 = at the edge of the true cone; infinite for a force that does not press on that
    /// tile, as against a step's face, `null` in JSON; evaluation only, 0 for no stance).
    pub friction_use_true: f64,
    /// The same for the controller's commanded (SOCP) force of that foot, against the same
    /// true cone. Above 1 the command itself left the true cone (the estimate was wrong);
    /// a true use well above the commanded one is force tracking, not the estimate.
    pub friction_use_commanded: f64,
    /// True friction coefficient of the tile under the foot's last contact point while it
    /// stood on this foothold: the tile it stood on, which near a tile boundary need not be
    /// the tile under [`Self::position_W`] (NaN for a foothold it did not stand on, or off
    /// the field; evaluation only).
    pub mu_true_landed: f64,
    /// `||n - n*||²` against the normal of that tile (NaN as [`Self::mu_true_landed`]).
    pub normal_err_sq_landed: f64,
}

impl WalkFoothold {
    fn from_record(r: &FootholdRecord, world: &SimWorld) -> Self {
        let p = r.position_W;
        let truth = world.terrain().surface_at(p.x, p.y);
        let (n_true, mu_true) = truth.map_or((Vector3::z(), f64::NAN), |t| {
            (t.normal_W.into_inner(), t.mu)
        });
        let (n_est, mu_est, touches, slides) = match (&r.estimate, &r.cone) {
            (Some(e), _) => (e.normal_W.into_inner(), e.mu, e.touches, e.slides),
            (None, Some(c)) => (c.normal().into_inner(), c.mu(), 0, 0),
            (None, None) => (Vector3::z(), 0.0, 0, 0),
        };
        Self {
            leg: r.leg,
            decision: r.decision,
            reason: r.reason,
            position_W: p,
            normal_true_W: n_true,
            normal_est_W: n_est,
            normal_err_sq: (n_est - n_true).norm_squared(),
            mu_true,
            mu_est,
            touches,
            slides,
            time_s: r.time_s,
            stance_slip_m: 0.0,
            friction_use_true: 0.0,
            friction_use_commanded: 0.0,
            mu_true_landed: f64::NAN,
            normal_err_sq_landed: f64::NAN,
        }
    }

    /// Whether the foot stands on this foothold (accepted, reused, fallback, fixed, or
    /// returned to before a detour).
    pub fn is_stance(&self) -> bool {
        self.decision.is_stance()
    }
}

/// The outcome of a walk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WalkReport {
    /// The terrain's seed.
    pub seed: u64,
    /// Whether the robot fell.
    pub fell: bool,
    /// Whether it reached the goal.
    pub reached_goal: bool,
    /// Why it stopped, in words.
    pub stop_reason: String,
    /// Distance the trunk travelled along x from the start, m.
    pub distance_m: f64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Largest slip of a foot while it was a stance foot, m.
    pub max_stance_slip_m: f64,
    /// The same, leaving out the slip that happened during a push
    /// ([`FaultSettings::push_weight_fraction`]) and the 0.5 s after it: a foot's slip
    /// counts from where it was when that window closed. Equal to
    /// [`WalkReport::max_stance_slip_m`] without pushes.
    pub max_stance_slip_outside_push_m: f64,
    /// Control ticks in which the controller held its last command.
    pub held_ticks: u64,
    /// Detours the walk made ([`crate::locomotion::Event::Detour`]).
    pub detours: u32,
    /// Every foothold decision, in order.
    pub footholds: Vec<WalkFoothold>,
    /// Every fault applied to the world ([`FaultSettings`]) and every reaction of the
    /// layer (its fault events, detours, its stop, and each decision of a foothold on a
    /// faulted tile), in order.
    pub events: Vec<WalkEvent>,
}

/// One entry of [`WalkReport::events`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WalkEvent {
    /// Simulated time, s.
    pub time_s: f64,
    /// The leg it concerns, if one.
    pub leg: Option<Leg>,
    /// What happened.
    pub kind: WalkEventKind,
}

/// What a [`WalkEvent`] records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum WalkEventKind {
    /// Fault: the tile's friction coefficient was set to [`ICE_MU`] before the walk.
    IceTile {
        /// The tile.
        tile: TileId,
        /// Its centre, world `(x, y)`, m.
        center_xy_m: [f64; 2],
        /// Its coefficient before.
        mu_before: f64,
        /// Its coefficient now.
        mu: f64,
    },
    /// Fault: a sensor dropout began: the layer gets a robot state with NaN in every
    /// field for `ticks` control ticks, and the driver applies its last command.
    SensorDropout {
        /// Its length, ticks.
        ticks: u32,
    },
    /// Fault: a push on the trunk began (at its centre of mass, horizontal).
    Push {
        /// The force, world, N.
        force_W: [f64; 3],
        /// How long it lasts, s.
        duration_s: f64,
        /// The layer's phase when it began.
        phase: PhaseKind,
    },
    /// Fault: an explored tile sank after its exploration, before the foot landed on it.
    TileSank {
        /// The tile.
        tile: TileId,
        /// How far it dropped, m.
        depth_m: f64,
    },
    /// Fault not applied: the explored tile was to sink, but another foot stood on it
    /// (ground giving way under a stance foot is not this fault).
    TileSinkSkipped {
        /// The tile.
        tile: TileId,
        /// The foot standing on it.
        standing: Leg,
    },
    /// Fault: the leg's actuators give only `factor` of their torque limits, from the
    /// start (the model is not told).
    WeakLeg {
        /// The share of the torque limits.
        factor: f64,
    },
    /// Reaction: a foothold on a faulted tile was decided.
    FootholdOnFaultedTile {
        /// The tile.
        tile: TileId,
        /// The decision (`Accepted`, `Rejected`, ...).
        decision: FootholdDecision,
        /// Why it was rejected, if it was.
        reason: Option<RejectReason>,
        /// The estimated friction coefficient (0 when nothing was estimated).
        mu_est: f64,
        /// The tile's true coefficient.
        mu_true: f64,
    },
    /// Reaction: the layer reported a fault (controller held, saturation began,
    /// internal error), in words.
    LayerFault {
        /// The layer's fault.
        fault: String,
    },
    /// Reaction: the layer aborted a step (the stance's force margin ran out while the
    /// leg was lifted) and puts the leg down.
    StepAborted {
        /// The phase the step was in.
        phase: PhaseKind,
    },
    /// Reaction: a put-down foot stands (after an abort, or before a stop).
    PutDown {
        /// Its contact point, world, m (ground truth).
        position_W: [f64; 3],
    },
    /// Reaction: a put-down foot slid ([`crate::locomotion::Event::PutDownSlid`]): held
    /// in place (the stance did not need it), or standing on with its cone's normal
    /// turned at right angles to the slide's chord.
    PutDownSlid {
        /// Its displacement along the surface from where it stood or last slid (the
        /// layer's estimate), m.
        displacement_m: f64,
        /// The turned cone's normal, world (`None`: held in place).
        normal_W: Option<[f64; 3]>,
    },
    /// Reaction: an aborted step started again.
    StepResumed,
    /// Reaction: the layer began a detour.
    Detour {
        /// Its waypoint, world, m.
        waypoint_W: [f64; 3],
    },
    /// Reaction: the layer stopped, with its reason in words.
    Stopped {
        /// The reason.
        reason: String,
    },
}

/// How long after a push its slip is left out of
/// [`WalkReport::max_stance_slip_outside_push_m`], s (the campaign bar).
pub const PUSH_SLIP_WINDOW_S: f64 = 0.5;

/// The wedge walk's world: the seeded field, the sensors and physics of `settings`, no
/// trace, and the robot standing on the start area in its resolved pose.
///
/// # Errors
/// World construction and standing errors.
pub fn walk_world(
    model: &RobotModel,
    settings: &WalkSettings,
    resolved: &ResolvedSettings,
) -> Result<SimWorld> {
    let sim = SimSettings {
        terrain: TerrainSettings::RandomWedges(settings.terrain.clone()),
        physics: settings.physics.clone(),
        sensors: settings.sensors.clone(),
        monitor: MonitorSettings {
            record_trace: false,
            // A fall: the base below half its standing height above the terrain (0.255 m
            // on the crate's robot, where the monitor's default of 0.25 m was set; 0.155 m
            // on the compact robot, for which 0.25 m would be 19 % of its height).
            fall_min_trunk_height_m: 0.5 * resolved.gait.standing_base_height_m,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut world = SimWorld::new(model, sim)?;
    world.stand(&StandingSettings {
        base_xy_m: settings.terrain.start_center_m,
        base_height_m: resolved.gait.standing_base_height_m,
        q_nominal: resolved.gait.standing_q,
        ..Default::default()
    })?;
    Ok(world)
}

/// `|f_t| / (mu f_n)` of force `f` (on the robot, N) against the cone of unit normal `n`
/// and coefficient `mu` (infinite for a force that pulls).
fn friction_use(f: &Vector3<f64>, n: &Vector3<f64>, mu: f64) -> f64 {
    let fn_ = n.dot(f);
    if fn_ <= 0.0 {
        return f64::INFINITY;
    }
    (f - n * fn_).norm() / (mu * fn_)
}

/// Walks `settings.length_m` along world x over the seeded wedge field with the robot
/// `model` (its robot file's `[gait]` overrides `robot_gait`), calling `on_foothold` after
/// every foothold decision.
///
/// The loop is the template of a robot's own: sense one state, step the layer, apply its
/// torques, read its events, step the world.
///
/// # Errors
/// Settings validation (a setting the robot cannot honour names its key and limit), world
/// construction, and a controller that fails before its first good command.
pub fn walk(
    model: &RobotModel,
    robot_gait: &GaitOverrides,
    settings: &WalkSettings,
    on_foothold: &mut dyn FnMut(&WalkFoothold),
) -> Result<WalkReport> {
    walk_observed(model, robot_gait, settings, on_foothold, None)
}

/// [`walk`] with an `observer` that sees the world after every control tick (for example a
/// recording: `sim::recording::RerunRecorder`, feature `rerun`). With `None` it is
/// [`walk`]: the same ticks, the same report.
///
/// # Errors
/// As [`walk`].
pub fn walk_observed(
    model: &RobotModel,
    robot_gait: &GaitOverrides,
    settings: &WalkSettings,
    on_foothold: &mut dyn FnMut(&WalkFoothold),
    mut observer: Option<&mut dyn SimObserver>,
) -> Result<WalkReport> {
    let mut driver = WalkDriver::new(model, robot_gait, settings)?;
    if let Some(o) = observer.as_deref_mut() {
        o.on_start(driver.world());
    }
    while driver.tick(on_foothold, observer.as_deref_mut())? {}
    Ok(driver.finish())
}

/// The wedge walk's driver loop, one control tick at a time: what [`walk_observed`] runs,
/// for a caller that wants to stop, time or inspect the walk between ticks (the simulator's
/// overhead benchmark, `cargo bench --bench sim`, times its ticks).
#[derive(Debug)]
pub struct WalkDriver {
    world: SimWorld,
    crawl: HapticCrawl,
    report: WalkReport,
    stop: Option<StopReason>,
    x0: f64,
    max_time_s: f64,
    /// The foothold record each leg stands on (index into the report), for its slip.
    standing_on: [Option<usize>; 4],
    /// The tiles a fault changed.
    faulted: Vec<TileId>,
    /// The faults' generator of the dropouts (its own stream of the faults' seed).
    fault_rng: ChaCha8Rng,
    /// Per tick, the chance a dropout begins, and its length in ticks.
    dropout: (f64, u32),
    /// Ticks left of the dropout in progress.
    dropout_left: u32,
    /// The pushes' generator, and per tick the chance a push begins, its force (N) and
    /// length (s).
    push_rng: ChaCha8Rng,
    push: (f64, f64, f64),
    /// When the push in progress (or the last) ends, s.
    push_end_s: f64,
    /// Per stance leg, its sliding displacement when the last push window closed.
    slip_base_W: [Option<Vector3<f64>>; 4],
    /// The sinking tiles' generator, the chance and the depth (m).
    sink_rng: ChaCha8Rng,
    sink: (f64, f64),
    /// The tiles that sank.
    sunk: Vec<TileId>,
    /// The layer's phase after the last tick.
    prev_phase: PhaseKind,
    done: bool,
}

impl WalkDriver {
    /// The world of [`walk_world`] and a fresh layer, before the first tick.
    ///
    /// # Errors
    /// As [`walk`].
    pub fn new(
        model: &RobotModel,
        robot_gait: &GaitOverrides,
        settings: &WalkSettings,
    ) -> Result<Self> {
        settings.validate()?;
        let resolved = settings.resolve(model, robot_gait)?;
        let mut world = walk_world(model, settings, &resolved)?;
        let start_cone = FrictionCone::new(Vector3::z(), settings.terrain.start_mu, 0.0)?;
        let goal = Vector3::new(
            settings.terrain.start_center_m[0] + settings.length_m,
            settings.terrain.start_center_m[1],
            0.0,
        );
        let mut events = Vec::new();
        let mut faulted = Vec::new();
        if settings.faults.ice_tiles > 0 {
            let feet = std::array::from_fn(|i| world.ground_truth().feet[i].p_W);
            let candidates = ice_tile_candidates(
                world.terrain(),
                &settings.terrain,
                settings.length_m,
                &feet,
                resolved.planner.shift_m,
            );
            for tile in choose_tiles(&candidates, settings.faults.ice_tiles, settings.faults.seed)?
            {
                let (center_xy_m, mu_before) = world
                    .terrain()
                    .tile(tile)
                    .map_or(([f64::NAN; 2], f64::NAN), |t| (t.center_xy_m, t.mu));
                world.set_tile_mu(tile, ICE_MU)?;
                faulted.push(tile);
                events.push(WalkEvent {
                    time_s: world.time(),
                    leg: None,
                    kind: WalkEventKind::IceTile {
                        tile,
                        center_xy_m,
                        mu_before,
                        mu: ICE_MU,
                    },
                });
            }
        }
        if let Some(leg) = settings.faults.weak_leg()? {
            let factor = settings.faults.weak_leg_factor;
            world.scale_leg_torque_limits(leg, factor)?;
            events.push(WalkEvent {
                time_s: world.time(),
                leg: Some(leg),
                kind: WalkEventKind::WeakLeg { factor },
            });
        }
        let f = &settings.faults;
        let control_period_s = settings.physics.control_period_s;
        let push = (
            if f.push_weight_fraction > 0.0 {
                -(-control_period_s / f.push_interval_s).exp_m1()
            } else {
                0.0
            },
            f.push_weight_fraction * model.total_mass() * crate::wbc::model::STANDARD_GRAVITY,
            f.push_duration_s,
        );
        let crawl = HapticCrawl::new(model, resolved, start_cone, goal)?;
        let x0 = world.sense().p_WB.x;
        Ok(Self {
            world,
            crawl,
            report: WalkReport {
                seed: settings.terrain.seed,
                fell: false,
                reached_goal: false,
                stop_reason: String::new(),
                distance_m: 0.0,
                sim_time_s: 0.0,
                max_stance_slip_m: 0.0,
                max_stance_slip_outside_push_m: 0.0,
                held_ticks: 0,
                detours: 0,
                footholds: Vec::new(),
                events,
            },
            faulted,
            fault_rng: fault_rng(settings.faults.seed, 1),
            push_rng: fault_rng(settings.faults.seed, 2),
            push,
            push_end_s: f64::NEG_INFINITY,
            slip_base_W: [None; 4],
            sink_rng: fault_rng(settings.faults.seed, 3),
            sink: (
                settings.faults.sink_probability,
                settings.faults.sink_depth_m,
            ),
            sunk: Vec::new(),
            prev_phase: PhaseKind::Settling,
            dropout: (
                settings.faults.sensor_dropout_probability,
                settings.faults.sensor_dropout_ticks,
            ),
            dropout_left: 0,
            stop: None,
            x0,
            max_time_s: settings.max_time_s,
            standing_on: [None; 4],
            done: false,
        })
    }

    /// The simulated world.
    pub fn world(&self) -> &SimWorld {
        &self.world
    }

    /// The simulated world, mutable: for a caller that acts on the world between ticks
    /// (a push, a physics-only baseline). The driver's evaluation then covers what it did.
    pub fn world_mut(&mut self) -> &mut SimWorld {
        &mut self.world
    }

    /// The locomotion layer.
    pub fn crawl(&self) -> &HapticCrawl {
        &self.crawl
    }

    /// The report so far (its footholds and events; the totals are filled in by
    /// [`WalkDriver::finish`]).
    pub fn report(&self) -> &WalkReport {
        &self.report
    }

    /// Pushes the trunk (at its centre of mass) with `force_W` (world, N) for
    /// `duration_s` from now, as a push of the faults does: logged in the report's events,
    /// its slip and the 0.5 s after it left out of
    /// [`WalkReport::max_stance_slip_outside_push_m`]. A push in progress is replaced.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] or [`SimError::OutOfRange`] for a non-finite force or a
    /// duration outside `(0, 1e4]` s (nothing is pushed).
    pub fn push_trunk(&mut self, force_W: &Vector3<f64>, duration_s: f64) -> Result<()> {
        in_range("push duration", duration_s, 1e-9, 1e4, "(0, 1e4] s")?;
        self.world.set_trunk_force(force_W)?;
        let now = self.world.time();
        self.push_end_s = now + duration_s;
        self.report.events.push(WalkEvent {
            time_s: now,
            leg: None,
            kind: WalkEventKind::Push {
                force_W: [force_W.x, force_W.y, force_W.z],
                duration_s,
                phase: self.crawl.phase(),
            },
        });
        Ok(())
    }

    /// Whether the walk has ended (stopped, fell or timed out): [`WalkDriver::tick`] then
    /// does nothing.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// One control tick: sense, step the layer, apply its torques, read its events, step
    /// the world's control period, then the evaluation (foothold records, stance slip).
    /// Calls `on_foothold` after each foothold decision and `observer` after the tick.
    /// Returns whether the walk goes on.
    ///
    /// # Errors
    /// As [`walk`].
    pub fn tick(
        &mut self,
        on_foothold: &mut dyn FnMut(&WalkFoothold),
        observer: Option<&mut (dyn SimObserver + '_)>,
    ) -> Result<bool> {
        if self.done {
            return Ok(false);
        }
        let world = &mut self.world;
        let now = world.time();
        // A push (a fault): a Poisson process of starts, none while one lasts.
        if now >= self.push_end_s && *world.trunk_force() != Vector3::zeros() {
            world.set_trunk_force(&Vector3::zeros())?;
        }
        let (p_push, force_n, duration_s) = self.push;
        if p_push > 0.0 && now >= self.push_end_s && self.push_rng.random::<f64>() < p_push {
            let angle = self
                .push_rng
                .random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let f = Vector3::new(angle.cos(), angle.sin(), 0.0) * force_n;
            self.push_trunk(&f, duration_s)?;
        }
        let world = &mut self.world;
        let report = &mut self.report;
        let mut state = world.sense();
        // A sensor dropout (a fault): the state is lost for its ticks.
        let (p, ticks) = self.dropout;
        if self.dropout_left == 0 && p > 0.0 && self.fault_rng.random::<f64>() < p {
            self.dropout_left = ticks;
            report.events.push(WalkEvent {
                time_s: now,
                leg: None,
                kind: WalkEventKind::SensorDropout { ticks },
            });
        }
        let dropping = self.dropout_left > 0;
        if dropping {
            self.dropout_left -= 1;
            state = lost_robot_state();
        }
        // A robot's loop: a refused state is answered by holding the last command.
        let stepped = match self.crawl.step(&state) {
            Ok(_) => true,
            Err(LocomotionError::InvalidMeasurement { .. }) if dropping => false,
            Err(e) => return Err(e.into()),
        };
        let out = self.crawl.last_output();
        if stepped {
            world.apply(&out.tau)?;
        } else {
            // The drives keep the held torques, and past the gap limit hold their pose.
            world.apply_held(&out.tau, &out.hold)?;
        }
        if stepped && out.held_last_command {
            report.held_ticks += 1;
        }
        let no_events: &[Event] = &[];
        let events = if stepped { &out.events[..] } else { no_events };
        for event in events {
            match event {
                Event::FootholdDecided(r) => {
                    let f = WalkFoothold::from_record(r, world);
                    let p = r.position_W;
                    if let Some(tile) = world
                        .terrain()
                        .tile_at(p.x, p.y)
                        .filter(|t| self.faulted.contains(t))
                    {
                        report.events.push(WalkEvent {
                            time_s: now,
                            leg: Some(r.leg),
                            kind: WalkEventKind::FootholdOnFaultedTile {
                                tile,
                                decision: r.decision,
                                reason: r.reason,
                                mu_est: f.mu_est,
                                mu_true: f.mu_true,
                            },
                        });
                    }
                    on_foothold(&f);
                    report.footholds.push(f);
                }
                Event::Fault(fault) => report.events.push(WalkEvent {
                    time_s: now,
                    leg: None,
                    kind: WalkEventKind::LayerFault {
                        fault: format!("{fault:?}"),
                    },
                }),
                Event::StepAborted { leg, phase } => report.events.push(WalkEvent {
                    time_s: now,
                    leg: Some(*leg),
                    kind: WalkEventKind::StepAborted { phase: *phase },
                }),
                Event::StepResumed { leg } => report.events.push(WalkEvent {
                    time_s: now,
                    leg: Some(*leg),
                    kind: WalkEventKind::StepResumed,
                }),
                Event::PutDown { leg, .. } => {
                    // A stance foot from now on: its slip counts from here (the probe's
                    // slides before do not), on no foothold record.
                    world.restart_contact_episode(*leg);
                    self.slip_base_W[leg.index()] = None;
                    self.standing_on[leg.index()] = None;
                    let p = world.ground_truth().feet[leg.index()].p_W;
                    report.events.push(WalkEvent {
                        time_s: now,
                        leg: Some(*leg),
                        kind: WalkEventKind::PutDown {
                            position_W: [p.x, p.y, p.z],
                        },
                    });
                }
                Event::PutDownSlid {
                    leg,
                    displacement_m,
                    cone,
                    ..
                } => report.events.push(WalkEvent {
                    time_s: now,
                    leg: Some(*leg),
                    kind: WalkEventKind::PutDownSlid {
                        displacement_m: *displacement_m,
                        normal_W: cone.map(|c| {
                            let n = c.normal();
                            [n.x, n.y, n.z]
                        }),
                    },
                }),
                Event::StepDone { leg, .. } => {
                    world.restart_contact_episode(*leg);
                    self.slip_base_W[leg.index()] = None;
                    self.standing_on[leg.index()] = report
                        .footholds
                        .iter()
                        .rposition(|f| f.leg == *leg && f.is_stance());
                }
                Event::Detour { leg, waypoint_W } => {
                    report.detours += 1;
                    report.events.push(WalkEvent {
                        time_s: now,
                        leg: Some(*leg),
                        kind: WalkEventKind::Detour {
                            waypoint_W: [waypoint_W.x, waypoint_W.y, waypoint_W.z],
                        },
                    });
                }
                Event::Stopped(reason) => {
                    self.stop = Some(reason.clone());
                    report.events.push(WalkEvent {
                        time_s: now,
                        leg: None,
                        kind: WalkEventKind::Stopped {
                            reason: reason.to_string(),
                        },
                    });
                }
                _ => {}
            }
        }
        let legs = out.legs;
        let commanded = out.forces.as_ref().map(|f| f.f_W);
        // A tile that sinks (a fault): once the layer has judged an exploration good and
        // the foot swings to land on it (judging -> swinging), before it lands. A tile
        // sinks once at most.
        let phase = self.crawl.phase();
        let (p_sink, depth_m) = self.sink;
        if p_sink > 0.0
            && self.prev_phase == PhaseKind::Judging
            && phase == PhaseKind::Swinging
            && let Some(leg) = Leg::ALL
                .into_iter()
                .find(|l| matches!(legs[l.index()], LegCommand::Swing(_)))
            && self.sink_rng.random::<f64>() < p_sink
        {
            let foot = world.ground_truth().feet[leg.index()].p_W;
            if let Some(tile) = world
                .terrain()
                .tile_at(foot.x, foot.y)
                .filter(|t| !self.sunk.contains(t))
            {
                let standing = Leg::ALL.into_iter().find(|&l| {
                    let f = &world.ground_truth().feet[l.index()];
                    l != leg
                        && f.normal_force() > 1.0
                        && world.terrain().tile_at(f.p_W.x, f.p_W.y) == Some(tile)
                });
                let kind = if let Some(standing) = standing {
                    WalkEventKind::TileSinkSkipped { tile, standing }
                } else {
                    world.shift_tile(tile, -depth_m)?;
                    self.sunk.push(tile);
                    if !self.faulted.contains(&tile) {
                        self.faulted.push(tile);
                    }
                    WalkEventKind::TileSank { tile, depth_m }
                };
                report.events.push(WalkEvent {
                    time_s: now,
                    leg: Some(leg),
                    kind,
                });
            }
        }
        self.prev_phase = phase;
        world.step_control_period()?;
        if let Some(o) = observer {
            let crawl = &self.crawl;
            let out = crawl.last_output();
            // A held tick (dropout) has no events of its own.
            let events = if stepped { &out.events[..] } else { no_events };
            // The probe while a leg explores or its exploration is judged, and in the tick
            // its last slide or its decision ended the exploration.
            let exploring = matches!(
                crawl.phase(),
                PhaseKind::Touching | PhaseKind::Sliding | PhaseKind::Judging
            ) || events.iter().any(|e| match e {
                Event::SlideDone { .. } => true,
                Event::FootholdDecided(r) => r.estimate.is_some(),
                _ => false,
            });
            o.on_tick(&TickView {
                world,
                legs: &out.legs,
                forces: out.forces.as_ref(),
                probe: exploring.then(|| crawl.probe()),
                events,
            });
        }
        let record = world.record();
        let in_push_window = world.time() < self.push_end_s + PUSH_SLIP_WINDOW_S;
        for leg in Leg::ALL {
            let i = leg.index();
            if matches!(legs[i], LegCommand::Stance(_)) {
                report.max_stance_slip_m = report.max_stance_slip_m.max(record.slip_m[i]);
                let sliding = record.sliding_W()[i];
                if in_push_window {
                    self.slip_base_W[i] = Some(sliding);
                } else {
                    let slip =
                        self.slip_base_W[i].map_or(record.slip_m[i], |b| (sliding - b).norm());
                    report.max_stance_slip_outside_push_m =
                        report.max_stance_slip_outside_push_m.max(slip);
                }
                if let Some(f) = self.standing_on[i].and_then(|k| report.footholds.get_mut(k)) {
                    f.stance_slip_m = f.stance_slip_m.max(record.slip_m[i]);
                    let foot = &world.ground_truth().feet[i];
                    if foot.normal_force() > 1.0
                        && let Some(t) = world.terrain().surface_at(foot.p_W.x, foot.p_W.y)
                    {
                        let n = t.normal_W.into_inner();
                        f.mu_true_landed = t.mu;
                        f.normal_err_sq_landed = (f.normal_est_W - n).norm_squared();
                        f.friction_use_true =
                            f.friction_use_true.max(friction_use(&foot.f_W, &n, t.mu));
                        if let Some(c) = commanded {
                            f.friction_use_commanded =
                                f.friction_use_commanded.max(friction_use(&c[i], &n, t.mu));
                        }
                    }
                }
            } else {
                self.standing_on[i] = None;
                self.slip_base_W[i] = None;
            }
        }
        if record.fell {
            self.done = true;
            return Ok(false);
        }
        if world.time() >= self.max_time_s {
            self.stop.get_or_insert(StopReason::Requested);
            report.stop_reason = "timed out".to_string();
        }
        if self.stop.is_some() {
            self.done = true;
        }
        Ok(!self.done)
    }

    /// The walk's report (call after the last tick; before it, the report so far).
    pub fn finish(mut self) -> WalkReport {
        let report = &mut self.report;
        report.fell = self.world.record().fell;
        report.reached_goal = matches!(self.stop, Some(StopReason::ReachedGoal));
        if report.fell {
            report.stop_reason = "fell".to_string();
        } else if report.stop_reason.is_empty() {
            report.stop_reason = self
                .stop
                .take()
                .map_or_else(|| "stopped".to_string(), |r| r.to_string());
        }
        report.distance_m = self.world.sense().p_WB.x - self.x0;
        report.sim_time_s = self.world.time();
        self.report
    }
}
