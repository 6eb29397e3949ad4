//! Errors of the simulator.

use crate::estimation::EstimationError;
use crate::planning::PlanningError;
use crate::wbc::{Leg, WbcError};

/// Result of the simulator's fallible operations.
pub type Result<T> = std::result::Result<T, SimError>;

/// What went wrong in the simulator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A setting or an argument is NaN or infinite.
    #[error("{what} is not finite")]
    NonFinite {
        /// The setting or argument.
        what: &'static str,
    },
    /// A setting or an argument lies outside its allowed range.
    #[error("{what} = {value} is out of range (allowed: {allowed})")]
    OutOfRange {
        /// The setting or argument.
        what: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, in words.
        allowed: &'static str,
    },
    /// A setting names something that does not exist (a leg, ...).
    #[error("{what} = {name:?} is not known (allowed: {allowed})")]
    UnknownName {
        /// The setting.
        what: &'static str,
        /// The name given.
        name: String,
        /// The allowed names.
        allowed: &'static str,
    },
    /// parry could not build the convex shape of a terrain tile.
    #[error("terrain tile {tile} has a degenerate shape")]
    DegenerateTile {
        /// Index of the tile.
        tile: usize,
    },
    /// The robot could not be built in rapier (a body, joint or multibody was refused).
    #[error("robot not built in rapier: {reason}")]
    RobotBuild {
        /// Why.
        reason: &'static str,
    },
    /// No terrain under a point where the ground was needed.
    #[error("no terrain under (x, y) = ({x}, {y}) m")]
    NoTerrain {
        /// World x, m.
        x: f64,
        /// World y, m.
        y: f64,
    },
    /// The leg inverse kinematics of a standing configuration did not converge.
    #[error("leg {} cannot reach its foothold: residual {residual_m} m", leg.short_name())]
    Unreachable {
        /// The leg.
        leg: Leg,
        /// Remaining foot position error, m.
        residual_m: f64,
    },
    /// The physics state became non-finite (rapier quarantined a body).
    #[error("the physics state diverged at t = {time_s} s")]
    Diverged {
        /// Simulated time, s.
        time_s: f64,
    },
    /// An error of the robot model or the controller.
    #[error(transparent)]
    Wbc(#[from] WbcError),
    /// An error of the estimators (e.g. building a cone for a driver).
    #[error(transparent)]
    Estimation(#[from] EstimationError),
    /// An error of the footstep planning.
    #[error(transparent)]
    Planning(#[from] PlanningError),
    /// From the locomotion layer.
    #[error(transparent)]
    Locomotion(#[from] crate::locomotion::LocomotionError),
}

crate::validate::from_invalid!(SimError);

/// Rejects NaN, infinite and out-of-range values (`lo <= value <= hi`).
pub(crate) fn in_range(
    what: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<()> {
    crate::validate::in_range::<SimError>(what, value, lo, hi, allowed).map(drop)
}

/// Checks that every value is finite (see [`crate::validate`]).
pub(crate) fn finite_all<'a>(
    what: &'static str,
    values: impl IntoIterator<Item = &'a f64>,
) -> Result<()> {
    crate::validate::finite_all(what, values)
}
