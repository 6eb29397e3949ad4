//! Typed errors of the estimators.

use thiserror::Error;

/// Errors of the haptic estimators and the friction cone.
///
/// Every fallible operation of [`crate::estimation`] returns this type. An operation
/// that fails leaves the state of the object it was called on unchanged.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum EstimationError {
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
    /// Fewer contact points than a plane needs.
    #[error("{count} contact points given, at least {required} are needed")]
    TooFewContacts {
        /// How many points were given.
        count: usize,
        /// How many are needed.
        required: usize,
    },
    /// Two contact points are closer than the configured minimum separation.
    #[error(
        "contacts {first} and {second} are {distance_m} m apart (minimum {min_separation_m} m)"
    )]
    DuplicateContacts {
        /// Index of the first point.
        first: usize,
        /// Index of the second point.
        second: usize,
        /// Their distance, m.
        distance_m: f64,
        /// The configured minimum separation, m.
        min_separation_m: f64,
    },
    /// The contact points do not span a plane (they lie close to a line).
    #[error(
        "contacts are collinear: in-plane spread ratio l2/l1 = {spread_ratio:.3e} (minimum {min_ratio:.3e})"
    )]
    Collinear {
        /// The ratio `l2 / l1` of the two largest eigenvalues of `D Dᵀ`.
        spread_ratio: f64,
        /// The configured minimum ratio.
        min_ratio: f64,
    },
    /// The shrunk friction coefficient `tan(atan(mu) - delta)` does not exist because the
    /// angle-error bound is at least the cone's half-angle.
    #[error("angle-error bound {delta_rad} rad is not below the cone half-angle atan({mu})")]
    ConeTooUncertain {
        /// Friction coefficient of the cone.
        mu: f64,
        /// Angle-error bound of the normal, rad.
        delta_rad: f64,
    },
    /// An operation was asked of the explorer in a phase where it is not allowed.
    #[error("explorer is {phase}: {action} is not allowed")]
    WrongPhase {
        /// The explorer's current phase.
        phase: &'static str,
        /// What was asked.
        action: &'static str,
    },
    /// A measurement's time stamp did not increase.
    #[error("measurement time {time_s} s is not after the previous {previous_s} s")]
    TimeNotIncreasing {
        /// The time given, s.
        time_s: f64,
        /// The previous time, s.
        previous_s: f64,
    },
}

/// Shorthand for results of this module.
pub type Result<T> = std::result::Result<T, EstimationError>;

crate::validate::from_invalid!(EstimationError);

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

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(what: &'static str, value: f64) -> Result<f64> {
    finite(what, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(EstimationError::OutOfRange {
            what,
            value,
            allowed: "> 0",
        })
    }
}
