//! Sans-IO haptic estimators of a foothold's surface normal and friction coefficient.
//!
//! Nothing here owns a clock, does I/O or allocates per control tick: the same code
//! runs in the simulator, in tests and on a robot.
//!
//! - [`touch`]: the touch pattern around a planned foothold and contact detection;
//! - [`plane`]: the plane fit and its classification;
//! - [`normal`]: the stopping criteria of the normal (`Paper`, `Calibrated`);
//! - [`friction`]: the friction strategies (`Paper`, `Bisection`);
//! - [`explorer`]: the state machine that runs them on one foot;
//! - [`cone`]: the [`FrictionCone`] a foothold carries.

pub mod cone;
pub mod error;
pub mod explorer;
pub mod friction;
pub mod normal;
pub mod plane;
mod stats;
pub mod synthetic;
pub mod touch;

pub use cone::{FrictionCone, surface_frame};
pub use error::EstimationError;
pub use explorer::{
    AMBIGUOUS_SLIP_Z, EARLY_SLIP_FACTOR, EARLY_SLIP_Z, ExplorationFailure, Explorer, ExplorerPhase,
    ExplorerSettings, FootCommand, FootMeasurement, FootholdEstimate, MotionSettings,
    PLANE_OFFSET_Z, STAND_POINT_OFFSET_Z, SlideOutcome, SlideSettings, Tracking,
};
pub use friction::{
    BisectionFriction, FrictionEstimate, FrictionEstimator, FrictionStrategy, PaperFriction,
    SlideLikelihood,
};
pub use normal::{
    CalibratedNormalCriterion, NormalConfidence, NormalCriterion, PaperNormalCriterion,
};
pub use plane::{Classification, PlaneFit, PlaneFitSettings, fit_plane};
pub use touch::{
    CONTACT_ERROR_Z, ContactDetector, ContactDetectorSettings, MAX_CONTACT_WINDOW, MAX_TOUCHES,
    TouchPattern, WindowScatter,
};
