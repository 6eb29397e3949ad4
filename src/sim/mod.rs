//! The quadruped in rapier3d-f64 on random-wedge terrain (feature `sim`).
//!
//! - [`terrain`]: [`Terrain`] from [`TerrainSettings`]: a seeded random-wedge field of
//!   0.5 m tiles, a single slope, or fixed tiles; ground truth per tile at `(x, y)`.
//! - [`robot`]: the crate's own [`RobotModel`](crate::wbc::RobotModel) (the folded URDF)
//!   as a rapier multibody: free trunk, 12 revolute joints, sphere feet, joint torques as
//!   equal and opposite link torques — the simulated robot and the controller's model
//!   agree by construction.
//! - [`sensors`]: the seeded noise model of what a robot driver gets (joint encoders, trunk
//!   pose and twist, the torques applied): [`SimWorld::sense`] returns a
//!   [`RobotState`](crate::wbc::RobotState).
//! - [`world`]: [`SimWorld`], physics at `dt` (default 1 ms) with a 400 Hz control tick
//!   ([`SimWorld::sense`], [`SimWorld::apply`], [`SimWorld::step_control_period`]), the
//!   ground truth ([`SimWorld::ground_truth`], evaluation only) and the
//!   [`EvaluationRecord`] (foot slip, falls, trunk height).
//! - [`stand`]: a standing configuration on the terrain from the model's kinematics.
//! - [`probe`]: [`FootProbe`], one pushed sphere foot, the friction test rig.
//! - [`exploration`]: scripted exploration trials around the layer's probe driver.
//! - [`walk`](mod@walk): the wedge walk, a short driver loop around the
//!   [`HapticCrawl`](crate::locomotion::HapticCrawl).
//! - [`faults`]: [`FaultSettings`], faults of the walk's world (ice tiles so far).
//! - [`observe`]: [`SimObserver`], the hook that sees every tick of a walk or a trial.
//! - `recording` (feature `rerun`): a 3-D recording of a walk or a trial for the rerun
//!   viewer, and its read-back.
//!
//! rapier speaks glam; the conversions live in one private module (`math`), so
//! every public type here is nalgebra `f64`. World frame: z up, gravity `(0, 0, -9.81)`,
//! SI units. Contact forces `f` are ground reaction forces on the robot.

pub mod error;
pub mod exploration;
pub mod faults;
mod math;
pub mod observe;
pub mod probe;
#[cfg(feature = "rerun")]
pub mod recording;
pub mod robot;
pub mod sensors;
pub mod stand;
pub mod terrain;
pub mod walk;
pub mod world;

pub use error::SimError;
pub use exploration::{
    ExplorationResult, ProbeSite, TrialApproach, TrialSettings, TrialSpec, run_exploration_trial,
    run_exploration_trial_observed, run_explorations_from_one_approach, run_trials,
    sim_explorer_settings,
};
pub use faults::FaultSettings;
pub use observe::{SimObserver, TickView};
pub use probe::FootProbe;
pub use robot::{RobotConfiguration, RobotSimSettings};
pub use sensors::SensorNoiseSettings;
pub use stand::{StandingSettings, standing_configuration};
pub use terrain::{
    RandomWedgeSettings, SlopeSettings, SurfaceSample, Terrain, TerrainSettings, TileId, TileSpec,
};
pub use walk::{
    WalkDriver, WalkEvent, WalkEventKind, WalkFoothold, WalkReport, WalkSettings, walk,
    walk_observed, walk_world,
};
pub use world::{
    EvaluationRecord, FootContactTruth, GroundTruth, MonitorSettings, PhysicsSettings, SimSettings,
    SimWorld, TraceSample, yaw_rotation,
};
