#![doc = include_str!("../README.md")]
// Names carry their frames in monogram notation (`p_WF`, `R_WS`, `f_W`), as in Drake.
#![allow(non_snake_case)]
#![warn(missing_docs)]

pub mod estimation;
pub mod planning;
pub mod wbc;
#[cfg(feature = "sim")]
pub mod sim;

pub use estimation::{EstimationError, FrictionCone};
