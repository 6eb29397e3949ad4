//! Typed errors of the footstep planning.

use thiserror::Error;

/// Errors of [`crate::planning`].
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum PlanningError {
    /// A number that must be finite was NaN or infinite.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Which input held the bad number.
        what: &'static str,
    },
    /// A setting or argument was outside its allowed range.
    #[error("{what} = {value} is out of range ({allowed})")]
    OutOfRange {
        /// The name of the setting or argument.
        what: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, in words.
        allowed: &'static str,
    },
    /// The stance-force solver of the plugin's stance check could not be set up.
    #[error("stance check: {0}")]
    StanceSolver(#[from] crate::wbc::WbcError),
    /// [`crate::planning::HapticPlugin::poll`] was called with no judgement pending
    /// (none begun, or the last one already finished, failed or was discarded).
    #[error("no stance judgement is pending: begin_judge or begin_recall first")]
    NoPendingJudgement,
    /// The three stance feet leave no room for the centre of mass with the margin.
    #[error("support triangle leaves {inradius_m} m for the COM, margin {margin_m} m needed")]
    SupportTooSmall {
        /// Inradius of the support triangle (horizontal), m.
        inradius_m: f64,
        /// The configured margin, m.
        margin_m: f64,
    },
}

/// Shorthand for results of this module.
pub type Result<T> = std::result::Result<T, PlanningError>;

crate::validate::from_invalid!(PlanningError);

/// Checks that `value` is finite (see [`crate::validate`]).
pub(crate) fn finite(what: &'static str, value: f64) -> Result<f64> {
    crate::validate::finite(what, value)
}

/// Checks that `value` is finite and inside `[lo, hi]` (see [`crate::validate`]).
pub(crate) fn in_range(
    what: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<f64> {
    crate::validate::in_range(what, value, lo, hi, allowed)
}

/// Checks that every component of a vector is finite.
pub(crate) fn finite_vec(what: &'static str, v: &nalgebra::Vector3<f64>) -> Result<()> {
    crate::validate::finite_all(what, v.iter())
}

/// Checks the robot state a planner is given: its own errors, with the field's name.
pub(crate) fn valid_state(state: &crate::wbc::RobotState) -> Result<()> {
    use crate::wbc::WbcError;
    state.validate().map_err(|e| match e {
        WbcError::NonFinite { what } => PlanningError::NonFinite { what },
        WbcError::OutOfRange {
            what,
            value,
            allowed,
        } => PlanningError::OutOfRange {
            what,
            value,
            allowed,
        },
        other => PlanningError::StanceSolver(other),
    })
}
