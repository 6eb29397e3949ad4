//! Typed errors of the locomotion layer.

use thiserror::Error;

use crate::estimation::EstimationError;
use crate::planning::PlanningError;
use crate::wbc::WbcError;

/// Errors of [`crate::locomotion`]: bad measurements, settings the robot cannot honour,
/// and the failures of the pieces the layer drives.
///
/// A measurement error ([`LocomotionError::InvalidMeasurement`],
/// [`LocomotionError::TimeNotIncreasing`]) leaves the layer exactly as it was: the caller
/// keeps applying [`super::HapticCrawl::last_output`].
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum LocomotionError {
    /// A field of the robot-state measurement is NaN, infinite or malformed.
    #[error("invalid measurement: field `{field}` ({reason})")]
    InvalidMeasurement {
        /// The field of [`crate::wbc::RobotState`] at fault (`time_s`, `p_WB`, `R_WB`,
        /// `v_WB`, `w_WB`, `q`, `qd`, `tau_applied`).
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// The measurement's time is not after the previous tick's.
    #[error("measurement time {time_s} s is not after the previous tick's {previous_s} s")]
    TimeNotIncreasing {
        /// The time given, s.
        time_s: f64,
        /// The previous tick's time, s.
        previous_s: f64,
    },
    /// A setting is NaN or infinite.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// The setting.
        what: &'static str,
    },
    /// A setting is outside its allowed range.
    #[error("{what} = {value} is out of range ({allowed})")]
    OutOfRange {
        /// The setting.
        what: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, in words.
        allowed: &'static str,
    },
    /// A setting the robot cannot honour: the key, its value and the robot's limit.
    #[error("`{key}` = {value} cannot be honoured by this robot: {limit}")]
    Unhonourable {
        /// The settings key (e.g. `gait.body_height_m`).
        key: &'static str,
        /// The value given or derived.
        value: f64,
        /// The robot's limit, in words with the number.
        limit: String,
    },
    /// The gait geometry cannot be derived from the robot model.
    #[error("cannot derive the gait geometry: {reason}")]
    Geometry {
        /// What is missing or wrong.
        reason: String,
    },
    /// The robot model, the controller or a stance-force solve failed.
    #[error(transparent)]
    Wbc(#[from] WbcError),
    /// The explorer failed.
    #[error(transparent)]
    Estimation(#[from] EstimationError),
    /// The planner or the haptic plugin failed.
    #[error(transparent)]
    Planning(#[from] PlanningError),
    /// An invariant of the state machine does not hold (a bug, reported rather than
    /// panicking).
    #[error("internal error of the locomotion layer: {what}")]
    Internal {
        /// What went wrong.
        what: &'static str,
    },
}

crate::validate::from_invalid!(LocomotionError);

/// Result alias of the locomotion layer.
pub type Result<T> = std::result::Result<T, LocomotionError>;
