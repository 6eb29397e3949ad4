//! Robot model from URDF, the clarabel stance-force SOCP, and the whole-body
//! controller that maps trunk targets, stance cones and swing commands to joint torques.
//!
//! - [`model`]: [`RobotModel`] (immutable, from any quadruped URDF with 3-revolute
//!   legs) and its workspace [`RobotData`] (foot positions, Jacobians, centre of mass,
//!   gravity torques).
//! - [`socp`]: [`StanceForceSolver`], one clarabel solver set up once: minimise
//!   `½ ||G f - w||²_W + ½ eps ||f||²` with every stance force in its exact friction cone
//!   and `f_min <= n·f <= f_max`.
//! - [`state`]: [`RobotState`], the one measurement per control tick every consumer reads.
//! - [`observer`]: [`LegForceObserver`], the ground force on a swinging foot from the
//!   leg's dynamics (a generalised-momentum observer).
//! - [`probe_cap`]: [`ProbeCapSolver`], the largest normal force a sliding probe foot may
//!   press with (one slide direction) while the stance feet hold the wrench exactly, as
//!   one SOCP.
//! - [`controller`]: [`Controller`], trunk PD to a wrench, SOCP forces to stance torques,
//!   swing-foot Cartesian impedance, torque limits.
//!
//! Forces `f` are ground reaction forces **on the robot** (N, world frame); the force a
//! foot applies to the ground is `-f`.

pub mod controller;
mod csc;
pub mod error;
pub mod model;
pub mod observer;
pub mod probe_cap;
pub mod socp;
pub mod state;

pub use controller::{
    Controller, ControllerInput, ControllerOutput, ControllerSettings, LegCommand, SwingCommand,
    TrunkTarget, VerticalForceLimits,
};
pub use error::WbcError;
pub use model::{
    BaseCollisionBox, LegDescription, LegKinetics, LegMomentum, QuadrupedDescription, RobotData,
    RobotModel,
};
pub use observer::{LegForceObserver, ObserverSettings};
pub use probe_cap::{ProbeCapProblem, ProbeCapSolver};
pub(crate) use socp::narrowed_mu;
pub use socp::{
    ConeMode, DEFAULT_FORCE_ERROR_N, ExternalForce, FrictionModel, SolverNumerics, StanceContact,
    StanceForceSettings, StanceForceSolver, StanceForces, StanceProblem, Tracking, apex_offset,
};
pub use state::RobotState;

use serde::{Deserialize, Serialize};

/// A leg handle, used instead of names in every hot path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Leg {
    /// Left front (LF).
    LeftFront,
    /// Right front (RF).
    RightFront,
    /// Left hind (LH).
    LeftHind,
    /// Right hind (RH).
    RightHind,
}

impl Leg {
    /// All legs in index order: LF, RF, LH, RH.
    pub const ALL: [Leg; 4] = [
        Leg::LeftFront,
        Leg::RightFront,
        Leg::LeftHind,
        Leg::RightHind,
    ];

    /// Index `0..4` of this leg (its place in [`Leg::ALL`]); its joints are
    /// `3 * index .. 3 * index + 3` of the 12 joint angles.
    pub const fn index(self) -> usize {
        match self {
            Leg::LeftFront => 0,
            Leg::RightFront => 1,
            Leg::LeftHind => 2,
            Leg::RightHind => 3,
        }
    }

    /// Short name: "LF", "RF", "LH", "RH".
    pub const fn short_name(self) -> &'static str {
        match self {
            Leg::LeftFront => "LF",
            Leg::RightFront => "RF",
            Leg::LeftHind => "LH",
            Leg::RightHind => "RH",
        }
    }
}
