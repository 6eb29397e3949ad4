//! Checks of numeric input shared by every module: one implementation, each module's
//! error type converts [`Invalid`] into its own `NonFinite` / `OutOfRange` variants.

/// A number that failed a check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Invalid {
    /// NaN or infinite.
    NonFinite { what: &'static str },
    /// Finite but outside the allowed range.
    OutOfRange {
        what: &'static str,
        value: f64,
        allowed: &'static str,
    },
}

/// Checks that `value` is finite.
pub(crate) fn finite<E: From<Invalid>>(what: &'static str, value: f64) -> Result<f64, E> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Invalid::NonFinite { what }.into())
    }
}

/// Checks that every value is finite.
pub(crate) fn finite_all<'a, E: From<Invalid>>(
    what: &'static str,
    values: impl IntoIterator<Item = &'a f64>,
) -> Result<(), E> {
    if values.into_iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Invalid::NonFinite { what }.into())
    }
}

/// Checks that `value` is finite and inside `[lo, hi]`.
pub(crate) fn in_range<E: From<Invalid>>(
    what: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<f64, E> {
    finite::<E>(what, value)?;
    if value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(Invalid::OutOfRange {
            what,
            value,
            allowed,
        }
        .into())
    }
}

/// Implements `From<Invalid>` for an error enum with `NonFinite { what }` and
/// `OutOfRange { what, value, allowed }` variants.
macro_rules! from_invalid {
    ($error:ty) => {
        impl From<crate::validate::Invalid> for $error {
            fn from(e: crate::validate::Invalid) -> Self {
                match e {
                    crate::validate::Invalid::NonFinite { what } => Self::NonFinite { what },
                    crate::validate::Invalid::OutOfRange {
                        what,
                        value,
                        allowed,
                    } => Self::OutOfRange {
                        what,
                        value,
                        allowed,
                    },
                }
            }
        }
    };
}
pub(crate) use from_invalid;
