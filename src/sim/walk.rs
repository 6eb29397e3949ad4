//! The wedge walk: a quadruped crawls over unknown random-wedge terrain, feeling each
//! foothold before it trusts it.
//!
//! Each step of the [`CrawlPlanner`] (wrapped by the [`HapticPlugin`]): the centre of
//! mass moves over the other three feet; the leg swings above the planned foothold with
//! clearance; unless an earlier exploration within the reuse radius is known, the
//! [`ProbeDriver`] explores the foothold and the plugin accepts it with its cone or
//! rejects it (an edge, too steep for its friction, too uncertain), and the foot tries a
//! shifted foothold; an accepted or reused foothold becomes the foot's stance with its
//! cone. With `fixed_cone_mu` the robot instead lands every foot with a flat-ground cone
//! of that coefficient, as the open-source controllers do, without exploring.

use nalgebra::{UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::error::{Result, SimError, in_range};
use super::exploration::{
    ProbeDriver, ProbeSettings, proprioceptive_foot_state, sim_explorer_settings,
};
use super::sensors::{SensorNoiseSettings, Sensors};
use super::stand::StandingSettings;
use super::terrain::{RandomWedgeSettings, TerrainSettings};
use super::world::{MonitorSettings, PhysicsSettings, SimSettings, SimWorld};
use crate::estimation::{ContactDetector, ContactDetectorSettings, ExplorerSettings, FrictionCone};
use crate::planning::{
    CrawlPlanner, CrawlSettings, Decision, HapticPlugin, HapticPluginSettings, NextStance,
    PlannedStep, PlannerState, RejectReason, SwingTrajectory, support_point,
};
use crate::wbc::{
    Controller, ControllerSettings, Leg, LegCommand, RobotData, RobotModel, StanceContact,
    SwingCommand, TrunkTarget,
};

/// Timing and geometry of the crawl.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaitSettings {
    /// Smallest distance of the centre of mass from the support triangle's edges, m.
    /// Default 0.06.
    pub com_margin_m: f64,
    /// Time to move the centre of mass before a lift, s. Default 0.6.
    pub com_shift_s: f64,
    /// Height of the base above the mean height of the feet's centres, m. Default 0.44 (legs
    /// bent enough to reach 0.3 m ahead and 0.1 m down).
    pub body_height_m: f64,
    /// The swing rises this far above the higher of its ends, m. Default 0.1.
    pub swing_clearance_m: f64,
    /// Mean speed of a swing, m/s. Default 0.6.
    pub swing_speed_mps: f64,
    /// A foothold's search starts this far above the highest foot, m (the ground under
    /// it is unknown). Default 0.1.
    pub search_height_m: f64,
    /// Descent speed of a landing on a known foothold, m/s. Default 0.2.
    pub landing_speed_mps: f64,
    /// A landing gives up this far below its start, m. Default 0.35.
    pub max_landing_depth_m: f64,
    /// After an accepted exploration the foot steps back onto the centre of its touches,
    /// starting this far above it, m. Default 0.02.
    pub recentre_height_m: f64,
    /// Swing stiffness, N/m. Default 1500.
    pub swing_stiffness_npm: f64,
    /// Swing damping, N·s/m. Default 60.
    pub swing_damping_nspm: f64,
}

impl Default for GaitSettings {
    fn default() -> Self {
        Self {
            com_margin_m: 0.06,
            com_shift_s: 0.6,
            body_height_m: 0.44,
            swing_clearance_m: 0.1,
            swing_speed_mps: 0.6,
            search_height_m: 0.1,
            landing_speed_mps: 0.2,
            max_landing_depth_m: 0.35,
            recentre_height_m: 0.02,
            swing_stiffness_npm: 1500.0,
            swing_damping_nspm: 60.0,
        }
    }
}

impl GaitSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`SimError::OutOfRange`] or [`SimError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        in_range("com_margin_m", self.com_margin_m, 0.0, 0.5, "[0, 0.5] m")?;
        in_range("com_shift_s", self.com_shift_s, 0.01, 10.0, "[0.01, 10] s")?;
        in_range("body_height_m", self.body_height_m, 0.1, 2.0, "[0.1, 2] m")?;
        in_range(
            "swing_clearance_m",
            self.swing_clearance_m,
            0.0,
            1.0,
            "[0, 1] m",
        )?;
        in_range(
            "swing_speed_mps",
            self.swing_speed_mps,
            0.01,
            10.0,
            "[0.01, 10] m/s",
        )?;
        in_range(
            "search_height_m",
            self.search_height_m,
            0.0,
            1.0,
            "[0, 1] m",
        )?;
        in_range(
            "landing_speed_mps",
            self.landing_speed_mps,
            0.01,
            2.0,
            "[0.01, 2] m/s",
        )?;
        in_range(
            "max_landing_depth_m",
            self.max_landing_depth_m,
            0.01,
            2.0,
            "[0.01, 2] m",
        )?;
        in_range(
            "recentre_height_m",
            self.recentre_height_m,
            0.0,
            0.5,
            "[0, 0.5] m",
        )?;
        in_range(
            "swing_stiffness_npm",
            self.swing_stiffness_npm,
            1.0,
            1e6,
            "[1, 1e6] N/m",
        )?;
        in_range(
            "swing_damping_nspm",
            self.swing_damping_nspm,
            0.0,
            1e5,
            "[0, 1e5] N s/m",
        )
    }
}

/// The simulator's explorer settings with a deeper search: the ground under a planned
/// foothold on wedges may lie 15 cm below the highest foot.
pub fn walk_explorer_settings() -> ExplorerSettings {
    let mut s = sim_explorer_settings();
    s.motion.max_depth_m = 0.3;
    s
}

/// Every setting of a wedge walk (a TOML file of the example maps onto this).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WalkSettings {
    /// Distance to walk along world x, m: the walk ends when the trunk has covered it (or
    /// the planner's feet centre reaches the goal). Default 3.
    pub length_m: f64,
    /// Give up after this much simulated time, s. Default 900.
    pub max_time_s: f64,
    /// Land every foot with a flat-ground cone of this coefficient and explore nothing
    /// (the open-source controllers' configuration). Default none.
    pub fixed_cone_mu: Option<f64>,
    /// The terrain (seeded random wedges).
    pub terrain: RandomWedgeSettings,
    /// Sensor noise.
    pub sensors: SensorNoiseSettings,
    /// Physics.
    pub physics: PhysicsSettings,
    /// The whole-body controller.
    pub controller: ControllerSettings,
    /// The haptic explorer.
    pub explorer: ExplorerSettings,
    /// The probing leg's driver.
    pub probe: ProbeSettings,
    /// The crawl planner.
    pub planner: CrawlSettings,
    /// The haptic plugin.
    pub plugin: HapticPluginSettings,
    /// The gait.
    pub gait: GaitSettings,
}

impl Default for WalkSettings {
    fn default() -> Self {
        Self {
            length_m: 3.0,
            max_time_s: 900.0,
            fixed_cone_mu: None,
            terrain: RandomWedgeSettings::default(),
            sensors: SensorNoiseSettings::default(),
            physics: PhysicsSettings::default(),
            controller: ControllerSettings::default(),
            explorer: walk_explorer_settings(),
            probe: ProbeSettings::default(),
            planner: CrawlSettings::default(),
            plugin: HapticPluginSettings::default(),
            gait: GaitSettings::default(),
        }
    }
}

impl WalkSettings {
    /// Checks every part.
    ///
    /// # Errors
    /// The first validation error; [`SimError::OutOfRange`] when the field does not reach
    /// the goal.
    pub fn validate(&self) -> Result<()> {
        in_range("length_m", self.length_m, 0.05, 100.0, "[0.05, 100] m")?;
        in_range("max_time_s", self.max_time_s, 1.0, 1e5, "[1, 1e5] s")?;
        if let Some(mu) = self.fixed_cone_mu {
            in_range("fixed_cone_mu", mu, 0.01, 5.0, "[0.01, 5]")?;
        }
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
        self.controller.validate()?;
        self.explorer.validate()?;
        self.probe.validate()?;
        self.planner.validate()?;
        self.plugin.validate()?;
        self.gait.validate()
    }
}

/// One foothold decision of a walk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FootholdRecord {
    /// The leg.
    pub leg: Leg,
    /// `accepted`, `reused`, `rejected`, `accepted_low_margin` (out of shifts: the least
    /// inclined foothold that was too steep only for the lateral allowance, at the lowest
    /// mu measured, its shrunk cone holding a vertical force with the plugin's friction
    /// margin and half its lateral allowance to spare), `fixed` (fixed-cone mode) or
    /// `given_up`.
    pub decision: String,
    /// Why it was rejected, if it was.
    pub reason: Option<RejectReason>,
    /// The foothold tried, world (z: where the foot ended), m.
    pub position_W: Vector3<f64>,
    /// True outward normal of the tile under it.
    pub normal_true_W: Vector3<f64>,
    /// Estimated (or assumed) normal.
    pub normal_est_W: Vector3<f64>,
    /// `||n - n*||²`.
    pub normal_err_sq: f64,
    /// True friction coefficient of the tile.
    pub mu_true: f64,
    /// Estimated (or assumed) coefficient; 0 when none.
    pub mu_est: f64,
    /// Touches made (0 when reused or fixed).
    pub touches: usize,
    /// Slides made.
    pub slides: u32,
    /// Simulated time of the decision, s.
    pub time_s: f64,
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
    /// Every foothold decision, in order.
    pub footholds: Vec<FootholdRecord>,
}

/// How one foothold attempt ended.
enum Attempt {
    Stance(FrictionCone),
    /// Rejected; with the explored surface when it was only too steep for the margins
    /// (centre of the touches and the cone).
    Rejected(Option<(Vector3<f64>, FrictionCone)>),
    Stopped(String),
}

struct Walker<'a> {
    settings: &'a WalkSettings,
    model: RobotModel,
    data: RobotData,
    world: SimWorld,
    controller: Controller,
    legs: [LegCommand; 4],
    trunk: TrunkTarget,
    stance_slip_max: f64,
    report: WalkReport,
}

impl Walker<'_> {
    fn sense(&mut self) -> Result<Sensors> {
        let s = self.world.sense();
        self.model.update(&mut self.data, &s.p_WB, &s.R_WB, &s.q)?;
        Ok(s)
    }

    /// One control tick with the current commands; tracks stance slip and falls.
    fn tick(&mut self) -> Result<bool> {
        let s = self.world.sense();
        let out = self
            .controller
            .step(&s.controller_input(self.trunk, self.legs))?;
        let tau = out.tau;
        self.world.apply(&tau)?;
        self.world.step_control_period()?;
        let r = self.world.record();
        for leg in Leg::ALL {
            if matches!(self.legs[leg.index()], LegCommand::Stance(_)) {
                self.stance_slip_max = self.stance_slip_max.max(r.slip_m[leg.index()]);
            }
        }
        Ok(!r.fell && self.world.time() < self.settings.max_time_s)
    }

    fn feet(&self) -> [Vector3<f64>; 4] {
        let mut f = [Vector3::zeros(); 4];
        for leg in Leg::ALL {
            f[leg.index()] = *self.data.foot_position(leg);
        }
        f
    }

    /// Moves the centre of mass over the three feet other than `leg` (as little as the
    /// margin requires, from the feet's centre) and the trunk to its height over the feet.
    fn shift_com(&mut self, leg: Leg, yaw: f64) -> Result<bool> {
        let s = self.sense()?;
        let feet = self.feet();
        let mut tri = [Vector2::zeros(); 3];
        for (slot, l) in tri.iter_mut().zip(Leg::ALL.iter().filter(|&&l| l != leg)) {
            *slot = feet[l.index()].xy();
        }
        let centre = feet.iter().fold(Vector3::zeros(), |a, f| a + f) / 4.0;
        let com = *self.data.com();
        let target =
            support_point(&tri, &centre.xy(), self.settings.gait.com_margin_m).map_err(|_| {
                SimError::OutOfRange {
                    what: "gait.com_margin_m",
                    value: self.settings.gait.com_margin_m,
                    allowed: "below the support triangle's inradius",
                }
            })?;
        // Base offset from the COM is kept: move the base by the COM's displacement.
        let start = self.trunk.p_WB;
        let goal = Vector3::new(
            s.p_WB.x + target.x - com.x,
            s.p_WB.y + target.y - com.y,
            centre.z + self.settings.gait.body_height_m,
        );
        let r0 = self.trunk.R_WB;
        let r1 = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        let t0 = self.world.time();
        let duration = self.settings.gait.com_shift_s;
        loop {
            let u = ((self.world.time() - t0) / duration).clamp(0.0, 1.0);
            let h = u * u * (3.0 - 2.0 * u);
            self.trunk.p_WB = start + (goal - start) * h;
            self.trunk.R_WB = r0.slerp(&r1, h);
            if !self.tick()? {
                return Ok(false);
            }
            if u >= 1.0 {
                return Ok(true);
            }
        }
    }

    /// Swings `leg` to `to_W` with the gait's clearance.
    fn swing(&mut self, leg: Leg, to_W: Vector3<f64>) -> Result<bool> {
        let clearance = self.settings.gait.swing_clearance_m;
        self.swing_with(leg, to_W, clearance)
    }

    /// Swings `leg` to `to_W`, rising `clearance_m` above the higher end.
    fn swing_with(&mut self, leg: Leg, to_W: Vector3<f64>, clearance_m: f64) -> Result<bool> {
        self.sense()?;
        let from = *self.data.foot_position(leg);
        let g = &self.settings.gait;
        let traj = SwingTrajectory::new(
            from,
            to_W,
            clearance_m,
            g.swing_speed_mps,
            self.world.time(),
        )
        .map_err(|_| SimError::NonFinite {
            what: "swing target",
        })?;
        let (k, d) = (g.swing_stiffness_npm, g.swing_damping_nspm);
        loop {
            let (p, v, done) = traj.sample(self.world.time());
            self.legs[leg.index()] = LegCommand::Swing(SwingCommand::impedance(p, v, k, d));
            if !self.tick()? {
                return Ok(false);
            }
            if done {
                return Ok(true);
            }
        }
    }

    /// Descends `leg` from where it is until contact (detected from proprioception).
    fn land(&mut self, leg: Leg) -> Result<Option<bool>> {
        let mut detector = ContactDetector::new(ContactDetectorSettings::default())?;
        self.sense()?;
        let start = *self.data.foot_position(leg);
        let g = self.settings.gait.clone();
        let t0 = self.world.time();
        let li = leg.index();
        loop {
            let depth = g.landing_speed_mps * (self.world.time() - t0);
            if depth > g.max_landing_depth_m {
                return Ok(Some(false));
            }
            let p_des = start - Vector3::z() * depth;
            self.legs[li] = LegCommand::Swing(SwingCommand::impedance(
                p_des,
                -Vector3::z() * g.landing_speed_mps,
                g.swing_stiffness_npm,
                g.swing_damping_nspm,
            ));
            if !self.tick()? {
                return Ok(None);
            }
            let s = self.world.sense();
            let (p, v, f) = proprioceptive_foot_state(&self.model, &mut self.data, leg, &s)?;
            if detector.update(&p, &v, &f, &Vector3::z())?.is_some() {
                return Ok(Some(true));
            }
        }
    }

    /// The stance `leg`'s foothold joins: the other feet's contact points (sphere centre
    /// minus the radius along the cone's normal) with their cones, the centre of mass,
    /// the mass, the gait's margin. From the last [`Walker::sense`].
    fn next_stance(&self, leg: Leg) -> NextStance {
        let mut feet = [None; 4];
        for l in Leg::ALL {
            if l == leg {
                continue;
            }
            if let LegCommand::Stance(cone) = &self.legs[l.index()] {
                let r = self.model.leg(l).foot_radius.unwrap_or(0.0);
                feet[l.index()] = Some(StanceContact {
                    p_WF: self.data.foot_position(l) - cone.normal().into_inner() * r,
                    cone: *cone,
                });
            }
        }
        NextStance {
            feet,
            p_WCom: *self.data.com(),
            mass_kg: self.model.total_mass(),
            com_margin_m: self.settings.gait.com_margin_m,
            foot_radius_m: self.model.leg(leg).foot_radius.unwrap_or(0.0),
        }
    }

    fn stand_on(&mut self, leg: Leg, cone: FrictionCone) {
        self.legs[leg.index()] = LegCommand::Stance(cone);
        self.world.restart_contact_episode(leg);
    }

    fn record(
        &mut self,
        leg: Leg,
        decision: &str,
        reason: Option<RejectReason>,
        est: Option<(&crate::estimation::FootholdEstimate, FrictionCone)>,
        cone: Option<&FrictionCone>,
    ) {
        let p = *self.data.foot_position(leg);
        let truth = self.world.terrain().surface_at(p.x, p.y);
        let (n_true, mu_true) = truth.map_or((Vector3::z(), f64::NAN), |t| {
            (t.normal_W.into_inner(), t.mu)
        });
        let (n_est, mu_est, touches, slides) = match (est, cone) {
            (Some((e, _)), _) => (e.normal_W.into_inner(), e.mu, e.touches, e.slides),
            (None, Some(c)) => (c.normal().into_inner(), c.mu(), 0, 0),
            (None, None) => (Vector3::z(), 0.0, 0, 0),
        };
        self.report.footholds.push(FootholdRecord {
            leg,
            decision: decision.to_string(),
            reason,
            position_W: p,
            normal_true_W: n_true,
            normal_est_W: n_est,
            normal_err_sq: (n_est - n_true).norm_squared(),
            mu_true,
            mu_est,
            touches,
            slides,
            time_s: self.world.time(),
        });
    }

    /// Tries one foothold of `step`: swings above it, explores (or recalls, or, with a
    /// fixed cone, lands) and returns the outcome.
    fn attempt(
        &mut self,
        plugin: &mut HapticPlugin<CrawlPlanner>,
        step: &PlannedStep,
        on_foothold: &mut dyn FnMut(&FootholdRecord),
    ) -> Result<Attempt> {
        let leg = step.leg;
        let feet = self.feet();
        let top = feet.iter().map(|f| f.z).fold(f64::NEG_INFINITY, f64::max);
        let search_z = top.max(step.foothold_W.z) + self.settings.gait.search_height_m;
        let hover = Vector3::new(step.foothold_W.x, step.foothold_W.y, search_z);
        if let Some(mu) = self.settings.fixed_cone_mu {
            if !self.swing(leg, hover)? {
                return Ok(Attempt::Stopped("fell or timed out".into()));
            }
            return match self.land(leg)? {
                None => Ok(Attempt::Stopped("fell or timed out".into())),
                Some(false) => Ok(Attempt::Stopped("no ground under a foothold".into())),
                Some(true) => {
                    let cone = FrictionCone::new(Vector3::z(), mu, 0.0)?;
                    self.sense()?;
                    self.record(leg, "fixed", None, None, Some(&cone));
                    if let Some(r) = self.report.footholds.last() {
                        on_foothold(r);
                    }
                    Ok(Attempt::Stance(cone))
                }
            };
        }
        let stance = self.next_stance(leg);
        if let Some(decision) = plugin.recall(step, &stance)? {
            if let Decision::Reused(cone) = decision {
                if !self.swing(leg, hover)? {
                    return Ok(Attempt::Stopped("fell or timed out".into()));
                }
                return match self.land(leg)? {
                    None => Ok(Attempt::Stopped("fell or timed out".into())),
                    Some(false) => Ok(Attempt::Stopped("no ground under a known foothold".into())),
                    Some(true) => {
                        self.sense()?;
                        self.record(leg, "reused", None, None, Some(&cone));
                        if let Some(r) = self.report.footholds.last() {
                            on_foothold(r);
                        }
                        Ok(Attempt::Stance(cone))
                    }
                };
            }
            if let Decision::Rejected(reason) = decision {
                self.record(leg, "rejected", Some(reason), None, None);
                if let Some(r) = self.report.footholds.last() {
                    on_foothold(r);
                }
                return Ok(Attempt::Rejected(fallback_of(&reason)));
            }
        }
        if !self.swing(leg, hover)? {
            return Ok(Attempt::Stopped("fell or timed out".into()));
        }
        let mut driver = ProbeDriver::new(
            leg,
            &self.model,
            self.settings.explorer,
            self.settings.probe.clone(),
            self.settings.controller.stance.clone(),
        )?;
        let p_star = Vector3::new(step.foothold_W.x, step.foothold_W.y, search_z - 0.02);
        let s = self.world.sense();
        driver.start(p_star, &s)?;
        while !driver.explorer().is_done() {
            let s = self.world.sense();
            let tick = driver.tick(&s, &self.legs)?;
            self.legs[leg.index()] = tick.leg_command;
            if !self.tick()? {
                return Ok(Attempt::Stopped("fell or timed out".into()));
            }
        }
        self.sense()?;
        let estimate = *driver.explorer().estimate();
        let stance = self.next_stance(leg);
        let decision = plugin.judge(step, &estimate, &stance)?;
        match decision {
            Decision::Accepted(cone) | Decision::Reused(cone) => {
                // The touches and slides leave the foot off the foothold's centre: step
                // back onto the centre of the touches, or the stance drifts with the pattern.
                let centre = estimate
                    .contacts()
                    .iter()
                    .fold(Vector3::zeros(), |a, c| a + c)
                    / estimate.touches.max(1) as f64;
                let above = centre + Vector3::z() * self.settings.gait.recentre_height_m;
                if !self.swing_with(leg, above, 0.0)? {
                    return Ok(Attempt::Stopped("fell or timed out".into()));
                }
                match self.land(leg)? {
                    None => return Ok(Attempt::Stopped("fell or timed out".into())),
                    Some(false) => {
                        return Ok(Attempt::Stopped("lost the explored foothold".into()));
                    }
                    Some(true) => {}
                }
                self.sense()?;
                self.record(leg, "accepted", None, Some((&estimate, cone)), Some(&cone));
                if let Some(r) = self.report.footholds.last() {
                    on_foothold(r);
                }
                Ok(Attempt::Stance(cone))
            }
            Decision::Rejected(reason) => {
                let placeholder = FrictionCone::new(Vector3::z(), 0.0, 0.0)?;
                self.record(
                    leg,
                    "rejected",
                    Some(reason),
                    Some((&estimate, placeholder)),
                    None,
                );
                if let Some(r) = self.report.footholds.last() {
                    on_foothold(r);
                }
                let fallback = fallback_of(&reason);
                Ok(Attempt::Rejected(fallback))
            }
        }
    }
}

/// The foothold to fall back on after a rejection that was only for the margins: its
/// touches' centre and its cone.
fn fallback_of(reason: &RejectReason) -> Option<(Vector3<f64>, FrictionCone)> {
    match *reason {
        RejectReason::TooSteep { cone, centre_W, .. } => Some((centre_W, cone)),
        _ => None,
    }
}

/// Of the too-steep candidates of one step, the least inclined, with its cone at the
/// lowest coefficient any of them measured, when that cone's shrunk coefficient holds a
/// vertical force with at least `min_slack_rad` to spare.
fn best_fallback(
    candidates: &[(Vector3<f64>, FrictionCone)],
    min_slack_rad: f64,
) -> Option<(Vector3<f64>, FrictionCone)> {
    let mu_floor = candidates
        .iter()
        .map(|c| c.1.mu())
        .fold(f64::INFINITY, f64::min);
    let (centre, cone) = *candidates
        .iter()
        .max_by(|a, b| a.1.normal().z.total_cmp(&b.1.normal().z))?;
    let cone = FrictionCone::new(
        cone.normal().into_inner(),
        mu_floor,
        cone.angle_error_bound(),
    )
    .ok()?;
    let inclination = cone.normal().z.clamp(-1.0, 1.0).acos();
    let shrunk = cone.shrunk_mu().ok()?;
    (shrunk.atan() - inclination >= min_slack_rad).then_some((centre, cone))
}

/// Walks `settings.length_m` along world x over the seeded wedge field, calling
/// `on_foothold` after every foothold decision.
///
/// # Errors
/// Settings validation, world construction, and controller failures before any good
/// command.
pub fn walk(
    model: &RobotModel,
    settings: &WalkSettings,
    on_foothold: &mut dyn FnMut(&FootholdRecord),
) -> Result<WalkReport> {
    settings.validate()?;
    let sim = SimSettings {
        terrain: TerrainSettings::RandomWedges(settings.terrain.clone()),
        physics: settings.physics.clone(),
        sensors: settings.sensors.clone(),
        monitor: MonitorSettings {
            record_trace: false,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut world = SimWorld::new(model, sim)?;
    let start = world.stand(&StandingSettings {
        base_xy_m: settings.terrain.start_center_m,
        ..Default::default()
    })?;
    let controller = Controller::new(model.clone(), settings.controller.clone())?;
    let start_cone = FrictionCone::new(Vector3::z(), settings.terrain.start_mu, 0.0)?;
    let mut walker = Walker {
        settings,
        model: model.clone(),
        data: model.make_data(),
        world,
        controller,
        legs: [LegCommand::Stance(start_cone); 4],
        trunk: TrunkTarget::hold(start.p_WB, start.R_WB),
        stance_slip_max: 0.0,
        report: WalkReport {
            seed: settings.terrain.seed,
            fell: false,
            reached_goal: false,
            stop_reason: String::new(),
            distance_m: 0.0,
            sim_time_s: 0.0,
            max_stance_slip_m: 0.0,
            footholds: Vec::new(),
        },
    };
    let mut plugin = HapticPlugin::new(CrawlPlanner::new(settings.planner)?, settings.plugin)?;
    let goal = Vector3::new(
        settings.terrain.start_center_m[0] + settings.length_m,
        settings.terrain.start_center_m[1],
        0.0,
    );
    // Settle on the start area.
    for _ in 0..120 {
        if !walker.tick()? {
            break;
        }
    }
    let x0 = walker.world.sense().p_WB.x;
    let stop_reason = 'walk: loop {
        let s = walker.sense()?;
        if s.p_WB.x - x0 >= settings.length_m {
            walker.report.reached_goal = true;
            break 'walk "reached the goal".to_string();
        }
        let yaw = {
            let f = s.R_WB * Vector3::x();
            f.y.atan2(f.x)
        };
        let state = PlannerState {
            p_WB: s.p_WB,
            yaw_rad: yaw,
            feet_W: walker.feet(),
        };
        let step = match plugin.next_step(&state, &goal) {
            Ok(Some(step)) => step,
            Ok(None) => {
                walker.report.reached_goal = true;
                break 'walk "reached the goal".to_string();
            }
            Err(e) => break 'walk format!("planner: {e}"),
        };
        if !walker.shift_com(step.leg, step.yaw_rad)? {
            break 'walk "fell or timed out".to_string();
        }
        let mut current = step;
        let mut attempt = 0;
        let mut candidates: Vec<(Vector3<f64>, FrictionCone)> = Vec::new();
        // The fallback keeps the plugin's margin and half its lateral allowance.
        let fallback_slack = settings.plugin.friction_margin_rad
            + 0.5 * settings.plugin.lateral_force_fraction.atan();
        loop {
            match walker.attempt(&mut plugin, &current, on_foothold)? {
                Attempt::Stance(cone) => {
                    walker.stand_on(step.leg, cone);
                    break;
                }
                Attempt::Stopped(why) => break 'walk why,
                Attempt::Rejected(candidate) => {
                    candidates.extend(candidate);
                    attempt += 1;
                    match plugin.alternative(&step, attempt) {
                        Some(next) => current = next,
                        // Out of shifts: the explored foothold that was too steep only for
                        // the margins, if its cone still holds a vertical force with the
                        // lowest coefficient any of the candidates measured (picking the
                        // largest of noisy estimates would pick an overestimate).
                        None if best_fallback(&candidates, fallback_slack).is_some() => {
                            let Some((centre, cone)) = best_fallback(&candidates, fallback_slack)
                            else {
                                break 'walk "no fallback".to_string();
                            };
                            let above =
                                centre + Vector3::z() * walker.settings.gait.search_height_m;
                            if !walker.swing(step.leg, above)? {
                                break 'walk "fell or timed out".to_string();
                            }
                            match walker.land(step.leg)? {
                                Some(true) => {}
                                Some(false) => {
                                    break 'walk "lost the fallback foothold".to_string();
                                }
                                None => break 'walk "fell or timed out".to_string(),
                            }
                            walker.sense()?;
                            walker.record(step.leg, "accepted_low_margin", None, None, Some(&cone));
                            if let Some(r) = walker.report.footholds.last() {
                                on_foothold(r);
                            }
                            walker.stand_on(step.leg, cone);
                            break;
                        }
                        None => {
                            walker.record(step.leg, "given_up", None, None, None);
                            if let Some(r) = walker.report.footholds.last() {
                                on_foothold(r);
                            }
                            break 'walk format!(
                                "no acceptable foothold for {} after {} shifts",
                                step.leg.short_name(),
                                attempt - 1
                            );
                        }
                    }
                }
            }
        }
    };
    let fell = walker.world.record().fell;
    let s = walker.world.sense();
    walker.report.fell = fell;
    walker.report.stop_reason = if fell {
        "fell".to_string()
    } else {
        stop_reason
    };
    walker.report.distance_m = s.p_WB.x - x0;
    walker.report.sim_time_s = walker.world.time();
    walker.report.max_stance_slip_m = walker.stance_slip_max;
    Ok(walker.report)
}
