//! [`SimWorld`]: the quadruped on its terrain in rapier, stepped at the physics rate with
//! a control tick at 400 Hz; noisy sensors out, joint torques in; ground truth and the
//! evaluation record (foot slip, falls, trunk height) beside, for evaluation only.
//!
//! # A driver loop
//!
//! A robot driver reads the sensors, runs its own per-tick logic (the controller on
//! every leg, an explorer on one), sends torques, and waits one control period:
//!
//! ```no_run
//! use haptic_foothold::sim::{SimSettings, SimWorld, StandingSettings};
//! use haptic_foothold::wbc::{
//!     Controller, ControllerInput, ControllerSettings, LegCommand, RobotModel, TrunkTarget,
//! };
//! use haptic_foothold::FrictionCone;
//! # fn main() -> Result<(), haptic_foothold::sim::SimError> {
//! let model = RobotModel::quadruped()?;
//! let settings = SimSettings::default();
//! let mut world = SimWorld::new(&model, settings)?;
//! let start = world.stand(&StandingSettings::default())?;
//! let mut controller = Controller::new(model, ControllerSettings::default())?;
//! let trunk = TrunkTarget::hold(start.p_WB, start.R_WB);
//! let cone = FrictionCone::exact(nalgebra::Vector3::z(), 0.7)?;
//! let legs = [LegCommand::Stance(cone); 4];
//! while world.time() < 1.0 {
//!     let state = world.sense();                        // noisy, as a robot driver gets them
//!     let out = controller.step(&ControllerInput { state, trunk, legs })?;
//!     world.apply(&out.tau)?;                           // held until the next tick
//!     world.step_control_period()?;                     // physics steps of one 2.5 ms tick
//! }
//! assert!(!world.record().fell);
//! # Ok(())
//! # }
//! ```

use nalgebra::{SVector, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::{
    ColliderHandle, CollisionPipeline, Group, InteractionGroups, InteractionTestMode,
    PhysicsPipeline, PhysicsWorld, SpringCoefficients,
};
use rapier3d_f64::utils::OrthonormalBasis;
use serde::{Deserialize, Serialize};

use super::error::{Result, SimError, finite_all, in_range};
use super::math::{from_glam, to_glam};
use super::robot::{RobotConfiguration, RobotSimSettings, SimRobot};
use super::sensors::{SensorNoise, SensorNoiseSettings};
use super::stand::{StandingSettings, standing_configuration};
use super::terrain::{Terrain, TerrainSettings, TileId};
use crate::locomotion::JointHold;
use crate::wbc::model::STANDARD_GRAVITY;
use crate::wbc::{Leg, RobotData, RobotModel, RobotState};

/// Physics settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhysicsSettings {
    /// Physics time step, s. Default 0.001.
    pub dt_s: f64,
    /// Control period, s: the driver's tick (the paper's 2.5 ms, 400 Hz). Ticks fall at
    /// `k · control_period_s`; a tick runs the physics steps that start before the next
    /// tick, so with `dt_s = 1 ms` ticks alternate 3 and 2 steps. Default 0.0025.
    pub control_period_s: f64,
    /// Natural frequency of the contact constraints' softness, Hz (rapier's default is
    /// 30 Hz, under which a 170 N foot sinks 2.4 mm). Default 1000.
    pub contact_natural_frequency_hz: f64,
    /// Damping ratio of the contact softness (rapier's default 10). Default 10.
    pub contact_damping_ratio: f64,
    /// Solver iterations (rapier's substeps) per step. Default 4.
    pub solver_iterations: usize,
    /// Whether rapier solves friction in the biased (position-correcting) pass of each
    /// substep as well as in the relax pass (rapier's `friction_in_bias_pass`, whose own
    /// default is `false`). Default `true`.
    ///
    /// Without it a stance foot of the multibody robot creeps well inside its cone while its
    /// load changes: the biased pass's normal impulses move the foot along the surface too
    /// (a leg's inverse mass couples the directions), friction does not resist them there,
    /// and the positions are integrated before the relax pass. Measured in the wedge walk's
    /// steep field (inclination 0–0.5 rad, seed 1001, crate's robot): a stance foot on a
    /// 0.5 rad tile of mu 0.654 slid at 12 mm/s with a contact force of 0.42–0.45 of
    /// normal to tangential; the compact robot's (seed 1006) at 24 mm/s with 0.69–0.73 on a
    /// tile of mu 0.932, for 77.9 mm. With friction in both passes the same walks' feet
    /// slid only once the contact force reached the tile's mu (5.4 and 0.45 mm in all), and
    /// the swaying stance of `tests/sim_standing.rs` slips 0.04 mm instead of 0.2–0.3 mm.
    /// It costs about 4 % of the simulation's time (paper_eval, `--trials 1`).
    pub friction_in_bias_pass: bool,
}

impl Default for PhysicsSettings {
    fn default() -> Self {
        Self {
            dt_s: 0.001,
            control_period_s: 0.0025,
            contact_natural_frequency_hz: 1000.0,
            contact_damping_ratio: 10.0,
            solver_iterations: 4,
            friction_in_bias_pass: true,
        }
    }
}

impl PhysicsSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] or [`SimError::OutOfRange`] naming the field.
    pub fn validate(&self) -> Result<()> {
        in_range("dt_s", self.dt_s, 1e-5, 0.01, "[1e-5, 0.01] s")?;
        in_range(
            "control_period_s",
            self.control_period_s,
            self.dt_s,
            0.1,
            "[dt_s, 0.1] s",
        )?;
        in_range(
            "contact_natural_frequency_hz",
            self.contact_natural_frequency_hz,
            1.0,
            1e6,
            "[1, 1e6] Hz",
        )?;
        in_range(
            "contact_damping_ratio",
            self.contact_damping_ratio,
            0.0,
            1e3,
            "[0, 1e3]",
        )?;
        in_range(
            "solver_iterations",
            self.solver_iterations as f64,
            1.0,
            100.0,
            "[1, 100]",
        )
    }
}

/// What the world monitors for evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MonitorSettings {
    /// A foot is in contact while its ground-truth normal force exceeds this, N. Default 1.
    pub contact_force_threshold_n: f64,
    /// A fall: the base origin closer than this above the terrain under it, m. Default 0.25
    /// (the crate's robot; [`super::walk_world`] sets half the robot's standing height).
    pub fall_min_trunk_height_m: f64,
    /// A fall: the base z axis tilted more than this from world z, rad. Default 1.0.
    pub fall_max_tilt_rad: f64,
    /// Record a [`TraceSample`] at every physics step. Default true.
    pub record_trace: bool,
}

impl Default for MonitorSettings {
    fn default() -> Self {
        Self {
            contact_force_threshold_n: 1.0,
            fall_min_trunk_height_m: 0.25,
            fall_max_tilt_rad: 1.0,
            record_trace: true,
        }
    }
}

impl MonitorSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] or [`SimError::OutOfRange`] naming the field.
    pub fn validate(&self) -> Result<()> {
        in_range(
            "contact_force_threshold_n",
            self.contact_force_threshold_n,
            0.0,
            1e4,
            "[0, 1e4] N",
        )?;
        in_range(
            "fall_min_trunk_height_m",
            self.fall_min_trunk_height_m,
            -10.0,
            10.0,
            "[-10, 10] m",
        )?;
        in_range(
            "fall_max_tilt_rad",
            self.fall_max_tilt_rad,
            0.0,
            std::f64::consts::PI,
            "[0, pi] rad",
        )
    }
}

/// Every setting of the simulator; serde, so it can live in a TOML file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct SimSettings {
    /// The terrain. Default: a random-wedge field of seed 0.
    pub terrain: TerrainSettings,
    /// Physics. Default [`PhysicsSettings::default`].
    pub physics: PhysicsSettings,
    /// The robot in rapier. Default [`RobotSimSettings::default`].
    pub robot: RobotSimSettings,
    /// Sensor noise. Default [`SensorNoiseSettings::default`] (on).
    pub sensors: SensorNoiseSettings,
    /// Evaluation monitoring. Default [`MonitorSettings::default`].
    pub monitor: MonitorSettings,
}

impl SimSettings {
    /// Checks every part.
    ///
    /// # Errors
    /// The first invalid field's error.
    pub fn validate(&self) -> Result<()> {
        self.terrain.validate()?;
        self.physics.validate()?;
        self.robot.validate()?;
        self.sensors.validate()?;
        self.monitor.validate()
    }
}

/// Ground truth of one foot's contact, averaged over the last physics step. For
/// evaluation and tests only: estimators and controllers must not read it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FootContactTruth {
    /// Ground reaction force on the robot at this foot, world, N (zero without contact).
    pub f_W: Vector3<f64>,
    /// Contact point (force-weighted over the contact points), world, m; the foot centre
    /// minus its radius along the normal when there is no contact.
    pub p_W: Vector3<f64>,
    /// Contact normal pointing from the ground toward the foot (force-weighted), world;
    /// zero without contact.
    pub normal_W: Vector3<f64>,
    /// Foot centre (the model's foot point), world, m.
    pub p_WF: Vector3<f64>,
    /// Foot centre velocity, world, m/s: the model's floating-base foot Jacobian at the
    /// true state times the true generalised velocity (rapier's link velocities lag one
    /// step; its kinematics agree with the model's, see the tests).
    pub v_WF: Vector3<f64>,
    /// Angular velocity of the foot's body (the shank), world, rad/s.
    pub w_foot_W: Vector3<f64>,
    /// Orientation of the foot's body (the shank), world.
    pub R_WF: UnitQuaternion<f64>,
    /// Number of solver contact points.
    pub points: usize,
}

impl FootContactTruth {
    /// Normal force `n·f`, N (zero without contact).
    pub fn normal_force(&self) -> f64 {
        self.normal_W.dot(&self.f_W)
    }
}

/// Ground truth after the last physics step. For evaluation and tests only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundTruth {
    /// Simulated time, s.
    pub time_s: f64,
    /// The exact robot state.
    pub state: RobotState,
    /// Per foot ([`Leg::index`]).
    pub feet: [FootContactTruth; 4],
}

impl GroundTruth {
    /// Sum of the feet's ground reaction forces, world, N.
    pub fn total_foot_force(&self) -> Vector3<f64> {
        self.feet.iter().map(|f| f.f_W).sum()
    }
}

/// One sample of the evaluation trace (every physics step when enabled).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSample {
    /// Simulated time, s.
    pub time_s: f64,
    /// True base position, world, m.
    pub p_WB: Vector3<f64>,
    /// Base origin height above the terrain under it, m (NaN off the terrain).
    pub trunk_height_m: f64,
    /// True ground reaction forces on the feet, world, N.
    pub f_W: [Vector3<f64>; 4],
}

/// What the world records for evaluation since it was built or last reset.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EvaluationRecord {
    /// Largest slip of each foot over all its contact episodes, m: the length of the
    /// tangential sliding displacement of the foot's material point at the contact,
    /// `|Σ (I - n nᵀ) (Δp_F - r θ × n)|` over the episode's physics steps, where `Δp_F`
    /// is the step's displacement of the foot centre, `θ` the rotation vector of the
    /// foot body's rotation over the step, `r` the foot radius and `n` the contact
    /// normal (rolling of the sphere is not slip). It is the step-wise form of
    /// `∫ (I - n nᵀ) (v_F + ω × (c - p_F)) dt`, taken from poses rather than velocities:
    /// rapier's end-of-step velocities do not integrate to its poses (its soft-contact
    /// stabilisation moves bodies with bias velocities it then removes), and summed over
    /// an 18 s probing run a velocity integral drifted to 1.9 mm for a stance foot whose
    /// contact point stayed within 0.2 mm.
    pub max_slip_m: [f64; 4],
    /// Slip of the current contact episode of each foot, m (0 without contact).
    pub slip_m: [f64; 4],
    /// Largest tangential displacement of each foot centre within a contact episode, m
    /// (slip plus rolling: what a point-foot model would call slip).
    pub max_foot_travel_m: [f64; 4],
    /// Whether each foot is in contact (normal force above the threshold).
    pub in_contact: [bool; 4],
    /// Whether the robot has fallen (trunk too low or too tilted).
    pub fell: bool,
    /// When it first fell, s.
    pub fall_time_s: Option<f64>,
    /// Lowest and highest trunk height above the terrain, m.
    pub trunk_height_range_m: [f64; 2],
    /// The trace (empty unless [`MonitorSettings::record_trace`]).
    pub trace: Vec<TraceSample>,
    anchor_W: [Vector3<f64>; 4],
    anchor_normal_W: [Vector3<f64>; 4],
    sliding_W: [Vector3<f64>; 4],
    /// Foot poses at the previous monitored step (None before the first).
    prev_pose_W: Option<[(Vector3<f64>, UnitQuaternion<f64>); 4]>,
}

impl EvaluationRecord {
    /// The current contact episode's tangential sliding displacement of each foot, world,
    /// m: the vector whose length is [`EvaluationRecord::slip_m`] (zero without contact).
    pub fn sliding_W(&self) -> &[Vector3<f64>; 4] {
        &self.sliding_W
    }

    fn new() -> Self {
        Self {
            trunk_height_range_m: [f64::INFINITY, f64::NEG_INFINITY],
            ..Self::default()
        }
    }

    /// The largest slip over the given legs, m.
    pub fn max_slip_of(&self, legs: &[Leg]) -> f64 {
        legs.iter()
            .map(|l| self.max_slip_m[l.index()])
            .fold(0.0, f64::max)
    }
}

const ROBOT_GROUP: Group = Group::GROUP_1;
const TERRAIN_GROUP: Group = Group::GROUP_2;

/// Collision groups of the robot's colliders: they touch the terrain only (no self-collision).
pub(crate) fn robot_groups() -> InteractionGroups {
    InteractionGroups::new(ROBOT_GROUP, TERRAIN_GROUP, InteractionTestMode::And)
}

/// Collision groups of the terrain's colliders.
pub(crate) fn terrain_groups() -> InteractionGroups {
    InteractionGroups::new(TERRAIN_GROUP, ROBOT_GROUP, InteractionTestMode::And)
}

/// A rapier world with the simulator's physics settings: gravity `(0, 0, -9.81)`, the
/// time step, contact recycling off (stale contact points otherwise), stiff contact
/// softness for both dynamic and fixed contacts (feet do not sink), the solver iterations,
/// friction in both solver passes ([`PhysicsSettings::friction_in_bias_pass`]).
pub(crate) fn new_physics(p: &PhysicsSettings) -> PhysicsWorld {
    let mut physics = PhysicsWorld::new();
    physics.gravity = to_glam(&Vector3::new(0.0, 0.0, -STANDARD_GRAVITY));
    let ip = &mut physics.integration_parameters;
    ip.dt = p.dt_s;
    ip.num_solver_iterations = p.solver_iterations;
    ip.contact_recycling = false;
    ip.friction_in_bias_pass = p.friction_in_bias_pass;
    let softness = SpringCoefficients::new(p.contact_natural_frequency_hz, p.contact_damping_ratio);
    ip.contact_softness = softness;
    ip.static_contact_softness = softness;
    physics
}

/// The simulated world: terrain, robot, sensors, and the evaluation record.
pub struct SimWorld {
    physics: PhysicsWorld,
    settings: SimSettings,
    model: RobotModel,
    data: RobotData,
    terrain: Terrain,
    terrain_colliders: Vec<ColliderHandle>,
    robot: SimRobot,
    noise: SensorNoise,
    /// Torques in effect (zero-order hold), N·m.
    tau: SVector<f64, 12>,
    /// A joint-level hold in effect ([`SimWorld::apply_held`]), until the next
    /// [`SimWorld::apply`].
    hold: Option<DriveHold>,
    /// A force on the trunk at its centre of mass, world, N ([`SimWorld::set_trunk_force`]).
    trunk_force_W: Vector3<f64>,
    steps: u64,
    ticks: u64,
    truth: GroundTruth,
    record: EvaluationRecord,
}

/// `tau` (N·m) clipped to the actuators' limits `lim`.
fn clip(tau: &SVector<f64, 12>, lim: &SVector<f64, 12>) -> SVector<f64, 12> {
    SVector::from_fn(|i, _| tau[i].clamp(-lim[i], lim[i]))
}

/// The drives' hold of [`SimWorld::apply_held`].
#[derive(Debug, Clone, Copy)]
struct DriveHold {
    /// The last command, clipped, N·m.
    tau: SVector<f64, 12>,
    /// The gains and engage time.
    hold: JointHold,
    /// Simulated time of the call that began the hold, s.
    since_s: f64,
    /// The joint angles the drives latched when the hold engaged, rad.
    latched: Option<SVector<f64, 12>>,
}

impl std::fmt::Debug for SimWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimWorld")
            .field("time_s", &self.time())
            .field("tiles", &self.terrain.tiles().len())
            .field("settings", &self.settings)
            .finish()
    }
}

/// A copy of the world that continues exactly as the original would: stepped with the same
/// torques, it gives the same states, contacts, sensor samples (the noise generator is
/// copied) and record, to the bit. rapier's state is copied (bodies, colliders, joints,
/// islands, broad and narrow phase with the contacts' warm-start impulses, CCD); its
/// pipelines are workspace between steps and start afresh (`tests/shared_approach.rs`
/// checks that a trial continued from a copy equals the trial run alone).
impl Clone for SimWorld {
    fn clone(&self) -> Self {
        let p = &self.physics;
        let physics = PhysicsWorld {
            gravity: p.gravity,
            integration_parameters: p.integration_parameters,
            physics_pipeline: PhysicsPipeline::new(),
            collision_pipeline: CollisionPipeline::new(),
            islands: p.islands.clone(),
            broad_phase: p.broad_phase.clone(),
            narrow_phase: p.narrow_phase.clone(),
            bodies: p.bodies.clone(),
            colliders: p.colliders.clone(),
            impulse_joints: p.impulse_joints.clone(),
            multibody_joints: p.multibody_joints.clone(),
            soft_bodies: p.soft_bodies.clone(),
            ccd_solver: p.ccd_solver.clone(),
        };
        Self {
            physics,
            settings: self.settings.clone(),
            model: self.model.clone(),
            data: self.data.clone(),
            terrain: self.terrain.clone(),
            terrain_colliders: self.terrain_colliders.clone(),
            robot: self.robot.clone(),
            noise: self.noise.clone(),
            tau: self.tau,
            hold: self.hold,
            trunk_force_W: self.trunk_force_W,
            steps: self.steps,
            ticks: self.ticks,
            truth: self.truth,
            record: self.record.clone(),
        }
    }
}

impl SimWorld {
    /// Builds the world: the terrain from `settings.terrain`, the robot from `model` at
    /// its zero configuration with the base at the origin (place it with
    /// [`SimWorld::set_configuration`] or [`SimWorld::stand`]).
    ///
    /// # Errors
    /// The settings' validation errors; [`SimError::DegenerateTile`] or
    /// [`SimError::RobotBuild`] if rapier refuses a shape or joint.
    pub fn new(model: &RobotModel, settings: SimSettings) -> Result<Self> {
        settings.validate()?;
        let terrain = Terrain::new(&settings.terrain)?;
        let mut physics = new_physics(&settings.physics);
        let terrain_colliders =
            terrain.insert_colliders(&mut physics.colliders, terrain_groups())?;
        let robot = SimRobot::build(
            model,
            &settings.robot,
            robot_groups(),
            &mut physics.bodies,
            &mut physics.colliders,
            &mut physics.multibody_joints,
        )?;
        let noise = SensorNoise::new(settings.sensors.clone())?;
        let state = robot.state(
            &physics.bodies,
            &physics.multibody_joints,
            0.0,
            &SVector::zeros(),
        )?;
        let mut world = Self {
            physics,
            settings,
            model: model.clone(),
            data: model.make_data(),
            terrain,
            terrain_colliders,
            robot,
            noise,
            tau: SVector::zeros(),
            hold: None,
            trunk_force_W: Vector3::zeros(),
            steps: 0,
            ticks: 0,
            truth: GroundTruth {
                time_s: 0.0,
                state,
                feet: [FootContactTruth::default(); 4],
            },
            record: EvaluationRecord::new(),
        };
        world.refresh_truth()?;
        Ok(world)
    }

    /// The settings.
    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }

    /// The terrain (its ground truth is for evaluation; a planner must not read it).
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// Changes tile `tile`'s friction coefficient, in the ground truth and in its rapier
    /// collider (a fault of the world: [`crate::sim::faults`]). The contacts' friction
    /// is the smaller of the tile's and the foot's ([`CoefficientCombineRule::Min`]).
    ///
    /// # Errors
    /// [`SimError::OutOfRange`] or [`SimError::NonFinite`] for a `mu` outside `[0, 5]`
    /// or an unknown tile; the world is then unchanged.
    ///
    /// [`CoefficientCombineRule::Min`]: rapier3d_f64::prelude::CoefficientCombineRule::Min
    pub fn set_tile_mu(&mut self, tile: TileId, mu: f64) -> Result<()> {
        let handle = self.tile_handle(tile)?;
        self.terrain.set_tile_mu(tile, mu)?;
        if let Some(c) = self.physics.colliders.get_mut(handle) {
            c.set_friction(mu);
        }
        Ok(())
    }

    /// Moves tile `tile` by `dz_m` along world z, in the ground truth and its rapier
    /// collider (a fault of the world: a tile that sinks, [`crate::sim::faults`]). A
    /// slope (one tile of infinite size) cannot move.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] or [`SimError::OutOfRange`] for a non-finite shift, an
    /// unknown tile, a slope or a height outside `[-1e3, 1e3]` m; the world is then
    /// unchanged.
    pub fn shift_tile(&mut self, tile: TileId, dz_m: f64) -> Result<()> {
        finite_all("tile shift", std::iter::once(&dz_m))?;
        let handle = self.tile_handle(tile)?;
        if matches!(self.terrain.settings(), TerrainSettings::Slope(_)) {
            return Err(SimError::OutOfRange {
                what: "tile id (a slope cannot move)",
                value: tile.0 as f64,
                allowed: "a tile of a field of tiles",
            });
        }
        self.terrain.shift_tile(tile, dz_m)?;
        if let Some(c) = self.physics.colliders.get_mut(handle) {
            let p = c.translation() + to_glam(&Vector3::new(0.0, 0.0, dz_m));
            c.set_translation(p);
        }
        // The contacts with the moved collider are found again before the next step.
        self.physics.detect_collisions(&(), &());
        Ok(())
    }

    /// Scales `leg`'s actuator torque limits (the URDF's `effort`) by `factor`: the
    /// torques [`SimWorld::apply`] gives that leg are clipped to the smaller limits, and
    /// the sensed `tau_applied` reports the clipped torques (a fault of the world: a weak
    /// leg, [`crate::sim::faults`]; the model is not told).
    ///
    /// # Errors
    /// [`SimError::NonFinite`] or [`SimError::OutOfRange`] for a factor outside `(0, 1]`;
    /// the world is then unchanged.
    pub fn scale_leg_torque_limits(&mut self, leg: Leg, factor: f64) -> Result<()> {
        in_range("leg torque limit factor", factor, 1e-6, 1.0, "(0, 1]")?;
        self.robot.scale_leg_effort(leg, factor);
        Ok(())
    }

    /// Sets a force on the trunk at its centre of mass (world, N), applied in every
    /// physics step until it is set again (zero: none). A push of a fault
    /// ([`crate::sim::faults`]) or a test's.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] for a NaN or infinite force (the force in effect is then
    /// kept).
    pub fn set_trunk_force(&mut self, f_W: &Vector3<f64>) -> Result<()> {
        finite_all("trunk force", f_W.iter())?;
        self.trunk_force_W = *f_W;
        Ok(())
    }

    /// The force on the trunk in effect ([`SimWorld::set_trunk_force`]), world, N.
    pub fn trunk_force(&self) -> &Vector3<f64> {
        &self.trunk_force_W
    }

    /// The collider of `tile`, or [`SimError::OutOfRange`] for an unknown tile.
    fn tile_handle(&self, tile: TileId) -> Result<ColliderHandle> {
        self.terrain_colliders
            .get(tile.0 as usize)
            .copied()
            .ok_or(SimError::OutOfRange {
                what: "tile id",
                value: tile.0 as f64,
                allowed: "an index of Terrain::tiles",
            })
    }

    /// The rapier collider of a terrain tile (for tests).
    pub fn tile_collider(&self, tile: TileId) -> Option<ColliderHandle> {
        self.terrain_colliders.get(tile.0 as usize).copied()
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.settings.physics.dt_s
    }

    /// Physics steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Control ticks completed (calls of [`SimWorld::step_control_period`]).
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The robot model the multibody was built from.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Radius of each foot sphere, m.
    pub fn foot_radii(&self) -> [f64; 4] {
        self.robot.foot_radius_m
    }

    /// Torque limits of the actuators (the URDF's `effort`), N·m.
    pub fn torque_limits(&self) -> &SVector<f64, 12> {
        self.robot.effort_limits()
    }

    /// Puts the robot at rest in `config` (teleport; velocities and torques zeroed) and
    /// restarts the evaluation record.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] for NaN or infinite input (the world is then unchanged).
    pub fn set_configuration(&mut self, config: &RobotConfiguration) -> Result<()> {
        finite_all("base position", config.p_WB.iter())?;
        finite_all("base orientation", config.R_WB.coords.iter())?;
        finite_all("joint angles", config.q.iter())?;
        self.robot.set_configuration(
            config,
            &mut self.physics.bodies,
            &mut self.physics.multibody_joints,
        )?;
        self.tau = SVector::zeros();
        self.hold = None;
        // Refresh contacts for the new poses without advancing time.
        self.physics.detect_collisions(&(), &());
        self.refresh_truth()?;
        self.reset_record();
        Ok(())
    }

    /// Places the robot standing on the terrain (see [`StandingSettings`]) and returns the
    /// configuration used.
    ///
    /// # Errors
    /// [`SimError::NoTerrain`] or [`SimError::Unreachable`] when the stance cannot be
    /// placed there; the errors of [`SimWorld::set_configuration`].
    pub fn stand(&mut self, standing: &StandingSettings) -> Result<RobotConfiguration> {
        let config = standing_configuration(
            &self.model,
            &self.terrain,
            standing,
            &self.robot.foot_radius_m,
        )?;
        self.set_configuration(&config)?;
        Ok(config)
    }

    /// A noisy sensor sample of the current state (advances the noise generator).
    pub fn sense(&mut self) -> RobotState {
        let t = self.time();
        self.noise.sample(t, &self.truth.state, &self.tau)
    }

    /// Commands joint torques (N·m, ordered as the joint angles), held until the next
    /// call; each is clipped to its actuator's limit.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] for NaN or infinite torques (the command in effect is then
    /// kept).
    pub fn apply(&mut self, tau: &SVector<f64, 12>) -> Result<()> {
        finite_all("joint torques", tau.iter())?;
        self.tau = clip(tau, self.robot.effort_limits());
        self.hold = None;
        Ok(())
    }

    /// Keeps the last command `tau` (N·m) when no new one comes (the layer refused the
    /// state: a sensor dropout), as a robot's motor drives do under `hold`: the torques
    /// alone until [`JointHold::engage_after_s`] after the call that began the hold, then
    /// at every physics step [`JointHold::torques`] toward the angles each joint had when
    /// it engaged, on its own exact angle and velocity (the drive's encoder), clipped to
    /// its actuator's limit. Repeated calls continue the hold; [`SimWorld::apply`] ends it.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] for NaN or infinite torques, gains or time (the command in
    /// effect is then kept).
    pub fn apply_held(&mut self, tau: &SVector<f64, 12>, hold: &JointHold) -> Result<()> {
        finite_all("joint torques", tau.iter())?;
        finite_all("hold stiffness", hold.kp_nm_per_rad.iter())?;
        finite_all("hold damping", hold.kd_nms_per_rad.iter())?;
        finite_all("hold engage time", std::iter::once(&hold.engage_after_s))?;
        if self.hold.is_none() {
            self.hold = Some(DriveHold {
                tau: clip(tau, self.robot.effort_limits()),
                hold: *hold,
                since_s: self.time(),
                latched: None,
            });
        }
        self.drive_hold();
        Ok(())
    }

    /// Under a hold ([`SimWorld::apply_held`]), the drives' torques for the present state.
    fn drive_hold(&mut self) {
        let t = self.time();
        if let Some(h) = &mut self.hold {
            let held_s = t - h.since_s;
            let st = &self.truth.state;
            // The drives latch their angles when the hold engages, not before.
            let q_latched = if h.hold.engaged(held_s) {
                *h.latched.get_or_insert(st.q)
            } else {
                st.q
            };
            let tau = h.hold.torques(&h.tau, held_s, &q_latched, &st.q, &st.qd);
            self.tau = clip(&tau, self.robot.effort_limits());
        }
    }

    /// The torques in effect, N·m.
    pub fn applied_torques(&self) -> &SVector<f64, 12> {
        &self.tau
    }

    /// Runs the physics steps of one control period (until the next tick's time);
    /// returns how many.
    ///
    /// # Errors
    /// [`SimError::Diverged`] if the physics state became non-finite.
    pub fn step_control_period(&mut self) -> Result<u32> {
        self.ticks += 1;
        let next_tick = self.ticks as f64 * self.settings.physics.control_period_s;
        let dt = self.settings.physics.dt_s;
        let mut n = 0;
        while self.time() < next_tick - 1e-6 * dt {
            self.step_physics()?;
            n += 1;
        }
        Ok(n)
    }

    /// One physics step with the torques in effect.
    ///
    /// # Errors
    /// [`SimError::Diverged`] if the physics state became non-finite.
    pub fn step_physics(&mut self) -> Result<()> {
        self.drive_hold();
        self.step_rapier()?;
        self.refresh_truth()?;
        self.monitor();
        Ok(())
    }

    /// Physics alone, the baseline of the simulator's overhead (`cargo bench --bench sim`,
    /// group `sim_overhead`, `bare_physics`): `seconds` of physics steps in which each step
    /// reads the joint angles and rates from rapier, applies the joint-PD hold
    /// `τ = kp (q_hold − q) − kd q̇` (N·m, clipped to the actuator limits) and steps the
    /// physics. Nothing else runs: no sensing, no ground truth, no evaluation record,
    /// no monitor. Afterwards the ground truth is refreshed once, so the world stays
    /// usable; the record has missed the steps.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] for non-finite inputs and [`SimError::OutOfRange`] for a
    /// negative gain or duration (nothing stepped), [`SimError::Diverged`] if the physics
    /// state became non-finite.
    pub fn step_bare_joint_pd(
        &mut self,
        q_hold: &SVector<f64, 12>,
        kp: f64,
        kd: f64,
        seconds: f64,
    ) -> Result<()> {
        finite_all("bare joint-PD hold angles", q_hold.iter())?;
        in_range("bare joint-PD kp", kp, 0.0, f64::MAX, ">= 0")?;
        in_range("bare joint-PD kd", kd, 0.0, f64::MAX, ">= 0")?;
        in_range("bare joint-PD seconds", seconds, 0.0, f64::MAX, ">= 0")?;
        let end = self.time() + seconds;
        let dt = self.settings.physics.dt_s;
        let lim = *self.robot.effort_limits();
        while self.time() < end - 1e-6 * dt {
            let st = self.robot.state(
                &self.physics.bodies,
                &self.physics.multibody_joints,
                self.time(),
                &self.tau,
            )?;
            self.tau = SVector::from_fn(|i, _| {
                (kp * (q_hold[i] - st.q[i]) - kd * st.qd[i]).clamp(-lim[i], lim[i])
            });
            self.step_rapier()?;
        }
        self.ticks = (self.time() / self.settings.physics.control_period_s).round() as u64;
        self.refresh_truth()
    }

    /// One rapier step with the torques in effect, and nothing else.
    fn step_rapier(&mut self) -> Result<()> {
        self.robot
            .apply_joint_torques(&self.tau, &mut self.physics.bodies);
        if self.trunk_force_W != Vector3::zeros()
            && let Some(rb) = self.physics.bodies.get_mut(self.robot.root)
        {
            // The root body's frame is at the base's centre of mass.
            rb.add_force(to_glam(&self.trunk_force_W), true);
        }
        self.physics.step();
        self.steps += 1;
        if !self.physics.quarantine().is_empty() {
            return Err(SimError::Diverged {
                time_s: self.time(),
            });
        }
        Ok(())
    }

    /// Ground truth after the last step: the exact state and the feet's contact forces.
    /// **For evaluation and tests only**: a controller or estimator reading it would be
    /// using information no robot has.
    pub fn ground_truth(&self) -> &GroundTruth {
        &self.truth
    }

    /// The evaluation record (slip, falls, trunk height, trace).
    pub fn record(&self) -> &EvaluationRecord {
        &self.record
    }

    /// Restarts the evaluation record: slip maxima, falls and trace are cleared, and the
    /// feet now in contact start a new episode where they stand.
    pub fn reset_record(&mut self) {
        let mut r = EvaluationRecord::new();
        let threshold = self.settings.monitor.contact_force_threshold_n;
        for (i, foot) in self.truth.feet.iter().enumerate() {
            if foot.normal_force() > threshold {
                r.in_contact[i] = true;
                r.anchor_W[i] = foot.p_WF;
                r.anchor_normal_W[i] = foot.normal_W;
            }
        }
        self.record = r;
    }

    /// Starts a new contact episode for one foot where it stands now (its current slip
    /// becomes 0; the maxima are kept): a driver calls it when the foot becomes a stance
    /// foot, so probing slides before do not count as stance slip.
    pub fn restart_contact_episode(&mut self, leg: Leg) {
        let i = leg.index();
        let foot = &self.truth.feet[i];
        let r = &mut self.record;
        r.slip_m[i] = 0.0;
        r.sliding_W[i] = Vector3::zeros();
        r.anchor_W[i] = foot.p_WF;
        r.anchor_normal_W[i] = foot.normal_W;
    }

    /// Direct access to rapier's world (for tests and advanced drivers; changing it may
    /// break the world's invariants).
    pub fn physics_mut(&mut self) -> &mut PhysicsWorld {
        &mut self.physics
    }

    /// Read access to rapier's world.
    pub fn physics(&self) -> &PhysicsWorld {
        &self.physics
    }

    fn refresh_truth(&mut self) -> Result<()> {
        let state = self.robot.state(
            &self.physics.bodies,
            &self.physics.multibody_joints,
            self.time(),
            &self.tau,
        )?;
        let p_WF = self.robot.foot_positions(&self.physics.bodies);
        self.model
            .update(&mut self.data, &state.p_WB, &state.R_WB, &state.q)?;
        let mut nu = SVector::<f64, 18>::zeros();
        nu.fixed_rows_mut::<3>(0).copy_from(&state.v_WB);
        nu.fixed_rows_mut::<3>(3).copy_from(&state.w_WB);
        nu.fixed_rows_mut::<12>(6).copy_from(&state.qd);
        let dt = self.settings.physics.dt_s;
        let mut feet = [FootContactTruth::default(); 4];
        for leg in Leg::ALL {
            let li = leg.index();
            feet[li] = foot_contact(
                &self.physics,
                self.robot.feet[li],
                dt,
                p_WF[li],
                self.robot.foot_radius_m[li],
            );
            feet[li].v_WF = self.model.foot_jacobian_floating(&self.data, leg) * nu;
            let mut w = state.w_WB;
            if let Some(X) = self.data.joint_pose(leg, 2) {
                feet[li].R_WF = X.rotation;
            }
            for k in 0..3 {
                if let Some(X) = self.data.joint_pose(leg, k) {
                    w += X.rotation
                        * self.model.leg(leg).joints[k].axis_J.into_inner()
                        * state.qd[3 * li + k];
                }
            }
            feet[li].w_foot_W = w;
        }
        self.truth = GroundTruth {
            time_s: self.time(),
            state,
            feet,
        };
        Ok(())
    }

    fn monitor(&mut self) {
        let m = &self.settings.monitor;
        let r = &mut self.record;
        let poses = self.truth.feet.map(|f| (f.p_WF, f.R_WF));
        let prev = r.prev_pose_W.replace(poses);
        for (i, foot) in self.truth.feet.iter().enumerate() {
            if foot.normal_force() > m.contact_force_threshold_n {
                let new_episode = !r.in_contact[i];
                if new_episode {
                    r.in_contact[i] = true;
                    r.anchor_W[i] = foot.p_WF;
                    r.anchor_normal_W[i] = foot.normal_W;
                }
                let n = r.anchor_normal_W[i];
                let d = foot.p_WF - r.anchor_W[i];
                let travel = (d - n * n.dot(&d)).norm();
                r.max_foot_travel_m[i] = r.max_foot_travel_m[i].max(travel);
                if let (false, Some(prev)) = (new_episode, prev) {
                    let (p0, R0) = prev[i];
                    let n_now = foot.normal_W;
                    let theta = (foot.R_WF * R0.inverse()).scaled_axis();
                    let step = (foot.p_WF - p0) - theta.cross(&n_now) * self.robot.foot_radius_m[i];
                    r.sliding_W[i] += step - n_now * n_now.dot(&step);
                }
                let slip = r.sliding_W[i].norm();
                r.slip_m[i] = slip;
                r.max_slip_m[i] = r.max_slip_m[i].max(slip);
            } else {
                r.in_contact[i] = false;
                r.slip_m[i] = 0.0;
                r.sliding_W[i] = Vector3::zeros();
            }
        }
        let s = &self.truth.state;
        let height = self
            .terrain
            .surface_at(s.p_WB.x, s.p_WB.y)
            .map_or(f64::NAN, |g| s.p_WB.z - g.height_m);
        if height.is_finite() {
            r.trunk_height_range_m[0] = r.trunk_height_range_m[0].min(height);
            r.trunk_height_range_m[1] = r.trunk_height_range_m[1].max(height);
        }
        let tilt = (s.R_WB * Vector3::z()).z.clamp(-1.0, 1.0).acos();
        let low = height.is_finite() && height < m.fall_min_trunk_height_m;
        if !r.fell && (low || tilt > m.fall_max_tilt_rad) {
            r.fell = true;
            r.fall_time_s = Some(self.truth.time_s);
        }
        if m.record_trace {
            r.trace.push(TraceSample {
                time_s: self.truth.time_s,
                p_WB: s.p_WB,
                trunk_height_m: height,
                f_W: [
                    self.truth.feet[0].f_W,
                    self.truth.feet[1].f_W,
                    self.truth.feet[2].f_W,
                    self.truth.feet[3].f_W,
                ],
            });
        }
    }
}

/// The ground reaction force on a foot from the last step's solver impulses.
///
/// rapier stores, per solver contact point, the normal impulse and the 2 tangent
/// impulses applied to collider 1's body over the step, along `dir1 = -normal` (the
/// manifold normal points from collider 1 to collider 2) and the solver's deterministic
/// tangent basis `t1 = dir1.orthonormal_vector()`, `t2 = dir1 × t1`. Divided by `dt`,
/// signed for the foot's side. Checked by force balance in the tests.
pub(crate) fn foot_contact(
    physics: &PhysicsWorld,
    foot: ColliderHandle,
    dt: f64,
    p_WF: Vector3<f64>,
    radius: f64,
) -> FootContactTruth {
    let mut f_W = Vector3::zeros();
    let mut weighted_p = Vector3::zeros();
    let mut weighted_n = Vector3::zeros();
    let mut weight = 0.0;
    let mut points = 0;
    for pair in physics.narrow_phase.contact_pairs_with(foot) {
        let sign = if pair.collider1 == foot { 1.0 } else { -1.0 };
        for manifold in pair.solver_manifolds() {
            let dir1 = -manifold.data.normal;
            let t1 = dir1.orthonormal_vector();
            let t2 = dir1.cross(t1);
            for sc in &manifold.data.solver_contacts {
                let Some(pt) = manifold.points.get(sc.contact_indices()[0] as usize) else {
                    continue;
                };
                let imp = pt.data.impulse;
                let ti = pt.data.tangent_impulse;
                let f1 = from_glam(dir1 * imp + t1 * ti.x + t2 * ti.y) / dt;
                f_W += f1 * sign;
                let (a, b) = manifold
                    .data
                    .solver_contact_world_points(sc, &physics.bodies);
                let p = from_glam((a + b) * 0.5);
                let w = imp.max(0.0);
                weighted_p += p * w;
                // The normal toward the foot: along the force on the foot's side.
                weighted_n += from_glam(dir1) * (sign * w);
                weight += w;
                points += 1;
            }
        }
    }
    if weight > 0.0 {
        let n = weighted_n
            .try_normalize(1e-12)
            .unwrap_or_else(Vector3::zeros);
        FootContactTruth {
            f_W,
            p_W: weighted_p / weight,
            normal_W: n,
            p_WF,
            points,
            ..FootContactTruth::default()
        }
    } else {
        FootContactTruth {
            f_W,
            p_W: p_WF - Vector3::z() * radius,
            normal_W: Vector3::zeros(),
            p_WF,
            points,
            ..FootContactTruth::default()
        }
    }
}

/// Base orientation with only a yaw angle (rad) about world z.
pub fn yaw_rotation(yaw_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad)
}
