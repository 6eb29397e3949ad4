//! Footstep planning: the [`FootstepPlanner`] interface a locomotion stack implements, a
//! static crawl-gait planner, swing trajectories, and the [`HapticPlugin`] that explores
//! each planned foothold before the foot commits to it.

pub mod crawl;
pub mod error;
pub mod haptic;
pub mod swing;

pub use crawl::{
    CRAWL_ORDER, CrawlPlanner, CrawlSettings, FootstepPlanner, PlannedStep, feet_centre,
    force_floor_margin, incentre, support_point,
};
pub use error::PlanningError;
pub use haptic::{
    Decision, DecisionRecord, HapticPlugin, HapticPluginSettings, KnownFoothold, MAX_JUDGE_SOLVES,
    NextStance, RejectReason,
};
pub use swing::SwingTrajectory;
