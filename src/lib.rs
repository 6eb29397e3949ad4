#![doc = include_str!("../README.md")]
// Names carry their frames in monogram notation (`p_WF`, `R_WS`, `f_W`), as in Drake.
#![allow(non_snake_case)]
#![warn(missing_docs)]

pub mod estimation;
pub mod locomotion;
pub mod planning;
#[cfg(feature = "sim")]
pub mod sim;
mod validate;
pub mod wbc;

pub use estimation::{
    EstimationError, Explorer, ExplorerSettings, FootCommand, FootMeasurement, FootholdEstimate,
    FrictionCone,
};
pub use planning::{CrawlPlanner, FootstepPlanner, HapticPlugin, PlanningError};
pub use wbc::{Controller, ControllerSettings, Leg, RobotModel, WbcError};
