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

pub(crate) fn finite(what: &'static str, x: f64) -> Result<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(PlanningError::NonFinite { what })
    }
}

pub(crate) fn finite_vec(what: &'static str, v: &nalgebra::Vector3<f64>) -> Result<()> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(PlanningError::NonFinite { what })
    }
}

pub(crate) fn in_range(
    what: &'static str,
    x: f64,
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<f64> {
    finite(what, x)?;
    if x >= lo && x <= hi {
        Ok(x)
    } else {
        Err(PlanningError::OutOfRange {
            what,
            value: x,
            allowed,
        })
    }
}
