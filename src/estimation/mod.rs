//! Sans-IO haptic estimators of a foothold's surface normal and friction coefficient.
//!
//! Nothing here owns a clock, does I/O or allocates per control tick: the same code
//! runs in the simulator, in tests and on a robot.

pub mod cone;
pub mod error;

pub use cone::{FrictionCone, surface_frame};
pub use error::EstimationError;
