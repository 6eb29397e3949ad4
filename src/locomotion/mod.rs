//! The haptic crawl as an embeddable, robot-generic locomotion layer (no rapier).
//!
//! A robot's loop, or the simulator's driver, is the same five lines: sense one
//! [`RobotState`](crate::wbc::RobotState), step the [`HapticCrawl`] with it, apply the
//! torques of its [`TickOutput`], read its events, wait for the next tick.
//!
//! - [`settings`]: [`LocomotionSettings`] (what a user writes) and
//!   [`LocomotionSettings::resolve`] against a robot, which refuses what the robot cannot
//!   honour with the key and the limit.
//! - [`geometry`]: the gait derived from the robot model (nominal feet, body height,
//!   stride, standing pose) and the robot's scale against the crate's own robot.
//! - [`robot_file`]: [`RobotFile`], a robot described in TOML (URDF path, base link, legs,
//!   optional gait overrides).
//! - [`probe`]: [`ProbeDriver`], the exploring leg's driver with its proprioceptive foot
//!   force and the slide force cap.
//! - [`crawl`]: [`HapticCrawl`], the state machine: COM shift, swing, explore or recall,
//!   judge, recentre, land, fallback, give up.
//! - [`hold`]: [`JointHold`], what a joint-level drive holds while the layer has no good
//!   robot state (a sensor dropout): the last good angles, with gains from the model.

pub mod crawl;
pub mod error;
pub mod geometry;
pub mod hold;
pub mod probe;
pub mod robot_file;
pub mod settings;

pub use crawl::{
    ACTUATOR_SHORTFALL_FRACTION, Event, Fault, FootholdDecision, FootholdRecord, HapticCrawl,
    MARGIN_FILTER_S, MARGIN_RESIDUAL_FRACTION, MAX_ABORTS_PER_STEP, MAX_EVENTS_PER_TICK,
    PUT_DOWN_MU, PhaseKind, REACH_FRACTION, STEADY_SPEED_MPS, StanceRoll, StopReason, TickOutput,
};
pub use error::LocomotionError;
pub use geometry::{RobotFacts, stance_size};
pub use hold::{HOLD_DEFLECTION_FRACTION, JointHold};
pub use probe::{
    ForceEstimate, JOINT_LIMIT_MARGIN_RAD, PressRequest, ProbeDriver, ProbeSettings, ProbeTick,
    foot_motion, leg_at_joint_limit, slide_effective_mass, static_foot_force, swing_foot_force,
};
pub use robot_file::{GaitOverrides, RobotFile, RobotFileError};
pub use settings::{
    GaitSettings, LandingPress, LocomotionSettings, ResolvedGait, ResolvedSettings, RobotScale,
};
