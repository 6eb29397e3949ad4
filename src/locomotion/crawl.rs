//! [`HapticCrawl`]: the haptic crawl as a sans-IO state machine, stepped once per control
//! tick with one [`RobotState`].
//!
//! Each step of the [`CrawlPlanner`] (wrapped by the [`HapticPlugin`]): the centre of mass
//! moves over the other three feet; the leg swings above the planned foothold; unless an
//! earlier exploration within the reuse radius is known (recalled and judged again in the
//! new stance), the [`ProbeDriver`] explores the foothold and the plugin's judge accepts it
//! with its cone or rejects it; a rejected foothold is shifted; out of shifts, footholds
//! already explored and accepted (by any leg) near the planned one are recalled (a hind
//! foot steps where a front foot stood); then the least inclined too-steep candidate
//! serves as a fallback, or the walk gives up. An accepted
//! foothold is stepped onto at the centre of its touches and the landing is detected from
//! proprioception. With `fixed_cone_mu` every foot lands with a flat-ground cone instead.
//!
//! **The layer runs the whole-body controller itself** and returns joint torques (with the
//! trunk target and leg commands it gave the controller): the probe driver, the landing
//! detector and the stance checks need the same tick's kinematics the controller computes,
//! the probing foot's force enters the controller's stance SOCP, and a controller that
//! holds its last command must be seen by the gait the same tick (a [`Fault`] event). One
//! kinematics update per tick serves them all.
//!
//! No clock of its own (time comes in the state), no I/O, no allocation per tick: events
//! go into a fixed-capacity queue of the tick's [`TickOutput`]; the judge's SOCPs are spread
//! over ticks (`judge_solves_per_tick`) and the slide cap's over the settling ticks.

use arrayvec::ArrayVec;
use nalgebra::{Unit, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::error::{LocomotionError, Result};
use super::geometry::stance_size;
use super::hold::JointHold;
use super::probe::{PressRequest, ProbeDriver, foot_motion, stance_contacts, swing_foot_force};
use super::settings::{LandingPress, ResolvedSettings};
use crate::estimation::{
    ContactDetector, ExplorerPhase, FootholdEstimate, FrictionCone, SlideOutcome, surface_frame,
};
use crate::planning::{
    CrawlPlanner, Decision, HapticPlugin, NextStance, PlannedStep, RejectReason, SwingTrajectory,
    feet_centre, force_floor_margin, support_point,
};
use crate::wbc::{
    Controller, Leg, LegCommand, LegForceObserver, RobotData, RobotModel, RobotState, StanceForces,
    SwingCommand, TrunkTarget, VerticalForceLimits, WbcError, narrowed_mu,
};

/// Capacity of a tick's event queue (a tick emits a handful at most: a decision, a step
/// done, a fault or two; a weak robot's first tick may add one actuator report per leg).
pub const MAX_EVENTS_PER_TICK: usize = 16;

/// The friction coefficient of the cone a put-down foot stands with
/// ([`Event::PutDown`]): it stands on ground nobody explored, so its cone is narrow (0.1,
/// wet ice: the lowest coefficient of the fault campaign's ground), and the controller
/// gives it little more than a force along the normal it assumes.
pub const PUT_DOWN_MU: f64 = 0.1;

/// The stance's force margin has run out when the stance SOCP's least-squares forces miss
/// the requested wrench ([`crate::wbc::StanceForces::wrench_residual`]), low-passed over
/// [`MARGIN_FILTER_S`], by more than this fraction of the robot's weight (force part, N)
/// or of its weight times its body height (moment part, N·m). Measured without pushes
/// (three times the default sensor noise, 3 m walks: the crate's robot seed 2, the
/// compact robot seed 0): the residual is exactly zero while four feet stand, single
/// ticks reach 0.033 of the weight while a leg swings or touches, and the filtered
/// residual stays below 0.0078 (0.0067 on the compact robot). A push of 0.15 of the
/// weight on the compact robot's three-legged stance, which tipped it over, raised the
/// filtered residual past 0.02 within 20 ms of its onset. 0.02 is 2.6 times the largest
/// value without pushes.
pub const MARGIN_RESIDUAL_FRACTION: f64 = 0.02;

/// The time constant of the low-pass filter of the stance forces' residual, s (10 ticks
/// at 400 Hz): a single noisy tick does not read as a lost margin.
pub const MARGIN_FILTER_S: f64 = 0.025;

/// The trunk is steady again after a put-down when it moves slower than this relative to
/// its target (low-passed over [`MARGIN_FILTER_S`]), m/s, for the gait's `settle_s`.
/// Measured: while a leg swings or probes the trunk moved at most 0.022 m/s (both
/// robots, default field); a push of 0.15 of the weight moved it at 0.16–0.2 m/s.
pub const STEADY_SPEED_MPS: f64 = 0.05;

/// A joint's actuator fell short of its command when the robot state's `tau_applied`
/// is below the layer's last command by more than this fraction of the model's torque
/// limit ([`Fault::ActuatorLimited`]). The simulator reports the applied torques exactly
/// (they are the command, clipped); 1 % leaves room for a robot whose drives report a
/// current-based estimate. Only an applied torque of the command's sign counts: a state
/// whose `tau_applied` is zero (a driver that reports no torques) shows no limit, so an
/// actuator that gives nothing at all is not told apart from one that is not measured.
pub const ACTUATOR_SHORTFALL_FRACTION: f64 = 0.01;

/// Aborts of one step ([`Event::StepAborted`]) after which the walk stops
/// ([`StopReason::StanceUnheld`]): the stance cannot hold the step, not a passing push.
pub const MAX_ABORTS_PER_STEP: u32 = 3;

/// Most fallback candidates kept per step (one per rejected attempt).
const MAX_CANDIDATES: usize = 32;

/// Most known footholds recalled per step once the shifts are spent (each costs a swing
/// and a stance check; the nearest to the planned foothold first).
const MAX_KNOWN_ALTERNATIVES: usize = 4;

/// How a foothold was decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FootholdDecision {
    /// Explored and accepted with its cone.
    Accepted,
    /// An earlier exploration within the reuse radius, judged again in this stance.
    Reused,
    /// Rejected (an edge, too steep, too uncertain, no ground); the foot tries a shift.
    Rejected,
    /// Out of shifts: the least inclined too-steep candidate, at the lowest coefficient any
    /// candidate measured, its shrunk cone holding a vertical force with the plugin's
    /// friction margin and half its lateral allowance to spare.
    AcceptedLowMargin,
    /// Fixed-cone mode: landed with the flat-ground cone.
    Fixed,
    /// No acceptable foothold ahead: the foot went back to the foothold it stood on (its
    /// cone as before) and the walk detours sideways
    /// ([`super::GaitSettings::max_detours`]).
    Returned,
    /// No acceptable foothold, no fallback and no detour left: the walk stops.
    GivenUp,
}

impl FootholdDecision {
    /// The decision's name as in JSON: `accepted`, `reused`, `rejected`,
    /// `accepted_low_margin`, `fixed`, `returned`, `given_up`.
    pub const fn name(self) -> &'static str {
        match self {
            FootholdDecision::Accepted => "accepted",
            FootholdDecision::Reused => "reused",
            FootholdDecision::Rejected => "rejected",
            FootholdDecision::AcceptedLowMargin => "accepted_low_margin",
            FootholdDecision::Fixed => "fixed",
            FootholdDecision::Returned => "returned",
            FootholdDecision::GivenUp => "given_up",
        }
    }

    /// Whether the foot stands on the foothold after this decision (accepted, reused,
    /// fallback, fixed, or returned to before a detour).
    pub const fn is_stance(self) -> bool {
        matches!(
            self,
            FootholdDecision::Accepted
                | FootholdDecision::Reused
                | FootholdDecision::AcceptedLowMargin
                | FootholdDecision::Fixed
                | FootholdDecision::Returned
        )
    }
}

/// One foothold decision.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FootholdRecord {
    /// The leg.
    pub leg: Leg,
    /// The decision.
    pub decision: FootholdDecision,
    /// Why it was rejected, if it was.
    pub reason: Option<RejectReason>,
    /// The foothold, world, m: for a stance the landed foot centre; for a rejected
    /// exploration the centre of its touches; for a rejection without touches (a recalled
    /// foothold, a landing that found no ground) the planned foothold or where the foot
    /// gave up.
    pub position_W: Vector3<f64>,
    /// The cone the foot stands on (accepted, reused, fallback, fixed).
    pub cone: Option<FrictionCone>,
    /// The exploration's estimate, when the foothold was explored this time (also on a
    /// landing that rejected it after the exploration: its touches and slides stay with it).
    pub estimate: Option<FootholdEstimate>,
    /// Time of the decision (the measurement's), s.
    pub time_s: f64,
}

/// Why the walk stopped.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum StopReason {
    /// The trunk covered the distance to the goal, or the planner has no more steps.
    ReachedGoal,
    /// No acceptable foothold for `leg` after `shifts` shifts, and no fallback.
    NoFoothold {
        /// The leg.
        leg: Leg,
        /// Shifts tried.
        shifts: u32,
    },
    /// The fallback's landing found no ground within the landing depth (a landing on any
    /// other foothold that finds none rejects it and tries the next shift).
    NoGround {
        /// The leg.
        leg: Leg,
    },
    /// Steps in a row without a quarter stride of progress toward the goal.
    NoProgress {
        /// Steps made without progress.
        steps: u32,
    },
    /// The planner failed (e.g. the stance left no room for the centre of mass).
    Planner(crate::planning::PlanningError),
    /// An error inside the layer; the command is held.
    Error(LocomotionError),
    /// [`HapticCrawl::stop`] was called.
    Requested,
    /// The stance could not hold `leg`'s step: its force margin ran out `aborts` times
    /// in the step ([`MAX_ABORTS_PER_STEP`]), or the trunk did not become steady within
    /// ten settling times of a put-down (`aborts` then counts the aborts so far).
    StanceUnheld {
        /// The leg.
        leg: Leg,
        /// The step's aborts.
        aborts: u32,
    },
    /// The robot state arrived `gap_s` after the last good one, longer than the gait's
    /// `max_sensor_gap_s` (`limit_s`): the layer stops (on the first good sample after the
    /// gap; meanwhile the caller holds the last command).
    SensorGap {
        /// Time between the last good sample and this one, s (the samples' clock).
        gap_s: f64,
        /// The longest gap the gait rides out, s.
        limit_s: f64,
    },
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::ReachedGoal => write!(f, "reached the goal"),
            StopReason::NoFoothold { leg, shifts } => write!(
                f,
                "no acceptable foothold for {} after {shifts} shifts",
                leg.short_name()
            ),
            StopReason::NoGround { leg } => {
                write!(f, "no ground under a foothold of {}", leg.short_name())
            }
            StopReason::NoProgress { steps } => {
                write!(f, "no progress toward the goal in {steps} steps")
            }
            StopReason::Planner(e) => write!(f, "planner: {e}"),
            StopReason::Error(e) => write!(f, "error: {e}"),
            StopReason::Requested => write!(f, "stopped on request"),
            StopReason::StanceUnheld { leg, aborts } => write!(
                f,
                "the stance could not hold the step of {} ({aborts} aborts)",
                leg.short_name()
            ),
            StopReason::SensorGap { gap_s, limit_s } => write!(
                f,
                "no good robot state for {:.1} ms (more than {:.1} ms)",
                1e3 * gap_s,
                1e3 * limit_s
            ),
        }
    }
}

/// A fault the caller should know of; the layer goes on unless it also stops.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Fault {
    /// The controller's SOCP failed: the torques are the last good command.
    ControllerHeld(WbcError),
    /// Joint torques began to be clipped at their limits this tick (joint mask, ordered
    /// as the joint angles).
    SaturationBegan([bool; 12]),
    /// An internal error; the walk stops with [`StopReason::Error`].
    Internal(LocomotionError),
    /// The `ticks` robot states before this tick's were refused as invalid
    /// ([`LocomotionError::InvalidMeasurement`]: NaN, infinite or malformed); the caller
    /// held the last command and the layer changed nothing meanwhile. Reported on the
    /// first good sample after them, with `gap_s` the time since the last good sample,
    /// s (the samples' own clock).
    SensorDropout {
        /// Samples refused in a row.
        ticks: u32,
        /// Time between the last good sample and this one, s.
        gap_s: f64,
    },
    /// The stance's force margin ran out: the stance forces miss the requested wrench by
    /// more than [`MARGIN_RESIDUAL_FRACTION`] (a push, cones too narrow for three feet).
    /// When the trunk is driven off its path meanwhile (a push), a lifted leg is put down
    /// ([`Event::StepAborted`]).
    StanceMarginLost {
        /// The force the stance could not give, N.
        residual_force_n: f64,
        /// The moment it could not give, N·m.
        residual_moment_nm: f64,
    },
    /// A joint's actuator gave less torque than commanded: the robot state's
    /// `tau_applied` fell short of the layer's last command by more than
    /// [`ACTUATOR_SHORTFALL_FRACTION`] of the model's limit. The controller now limits that
    /// joint to what it gave, and the stance forces of the leg to what those limits hold.
    ActuatorLimited {
        /// The leg.
        leg: Leg,
        /// Its joints (base to foot) whose limit showed this tick.
        joints: [bool; 3],
        /// Its joints' limits as shown so far, N·m (infinite for a joint that has not
        /// fallen short).
        limit_nm: [f64; 3],
        /// The model's limits, N·m.
        model_limit_nm: [f64; 3],
    },
}

/// What happened in a tick.
// Kept by value in the tick's fixed-capacity queue: boxing the foothold record would
// allocate per decision.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Event {
    /// A foothold was decided (accepted, reused, rejected, fallback, fixed, returned,
    /// given up).
    FootholdDecided(FootholdRecord),
    /// A detour began: the walk heads for this waypoint (world, m; x-y) before the goal.
    Detour {
        /// The leg that found no foothold ahead (or was rejected last, when the walk made
        /// no progress).
        leg: Leg,
        /// The waypoint.
        waypoint_W: Vector3<f64>,
    },
    /// A leg's step is done: it stands on its new foothold with this cone.
    StepDone {
        /// The leg.
        leg: Leg,
        /// Its cone.
        cone: FrictionCone,
    },
    /// A slide of the exploring leg ended.
    SlideDone {
        /// The leg.
        leg: Leg,
        /// The outcome.
        outcome: SlideOutcome,
    },
    /// One of a landed foot's press tests ended (twice at the far end of its roll path,
    /// then twice where it stands; before the next, before the foot stands, or before its
    /// foothold is rejected as [`RejectReason::SlidUnderLoad`]).
    Pressed {
        /// The leg.
        leg: Leg,
        /// Whether it was the second press of its pair (its tangential part the first's
        /// reversed).
        reversed: bool,
        /// Whether it was a press at the far end of the stance's roll path, before the
        /// foot steps back to where it stands ([`HapticCrawl::stance_roll`]); the first
        /// of that pair points along the roll (the ground's reaction against it).
        ahead: bool,
        /// The normal force of the press, N.
        force_n: f64,
        /// The foot's displacement along the surface under the press, m.
        displacement_m: f64,
        /// The slip threshold it was held to, m.
        threshold_m: f64,
    },
    /// A step was aborted: the stance's force margin ran out
    /// ([`Fault::StanceMarginLost`]) while the leg was lifted and the trunk was driven off
    /// its path faster than [`STEADY_SPEED_MPS`], and it is put down where it is. Once the trunk is steady the step starts again ([`Event::StepResumed`]).
    StepAborted {
        /// The leg.
        leg: Leg,
        /// The phase it was in.
        phase: PhaseKind,
    },
    /// A put-down foot touched the ground and stands, with a cone along the normal the
    /// exploration had found (world z before three touches) and [`PUT_DOWN_MU`]; or a
    /// put-down foot held after it slid ([`Event::PutDownSlid`]) stands again, the
    /// stance's force margin having run out without it.
    PutDown {
        /// The leg.
        leg: Leg,
        /// Its cone.
        cone: FrictionCone,
    },
    /// A put-down foot slid away from where it stood (its cone is a guess on ground
    /// nobody explored: on an inclined iced tile no force along world z holds). When
    /// the stance's force margin does not need it and the trunk is not driven off its
    /// path, it is held where it is, no longer a stance foot (`cone` `None`), until the
    /// margin runs out again ([`Event::PutDown`] once more) or the step resumes.
    /// Otherwise it stands on with `cone`: the put-down cone's normal turned to be at
    /// right angles to the chord from where the foot first stood to where it is (the
    /// ground's plane holds the slide), once that chord is beyond the one-sample
    /// threshold and the turned normal within 45° of world z (else the cone as it was),
    /// and its slide measured from here. A stop while it is held stands it again first
    /// ([`Event::PutDown`]).
    PutDownSlid {
        /// The leg.
        leg: Leg,
        /// The foot's displacement along the surface from where it stood or last slid
        /// (world, less its roll), m.
        displacement_m: f64,
        /// The threshold it crossed, m: twice the explorer's slip displacement, and at
        /// least 6 σ of the displacement's noise (one sample, or the position low-passed
        /// over [`MARGIN_FILTER_S`], against the mean over the first 50 ms it stood).
        threshold_m: f64,
        /// The cone it stands on with, or `None`: held in place.
        cone: Option<FrictionCone>,
    },
    /// An aborted step starts again (the trunk is steady): the leg lifts and its
    /// exploration or landing begins anew.
    StepResumed {
        /// The leg.
        leg: Leg,
    },
    /// The walk stopped; the layer holds its command from now on. A stop while a leg is
    /// lifted first puts it down ([`Event::PutDown`]): the stop is reported once it
    /// stands.
    Stopped(StopReason),
    /// A fault.
    Fault(Fault),
}

/// The layer's phase, as reported in each tick's output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PhaseKind {
    /// Standing still before the first step.
    Settling,
    /// Moving the centre of mass over the three feet that will stand.
    ComShift,
    /// A leg swings to a foothold.
    Swinging,
    /// Judging a known foothold again in the new stance (the leg still stands).
    Recalling,
    /// The exploring foot touches around the foothold.
    Touching,
    /// The exploring foot settles or slides.
    Sliding,
    /// Judging an explored foothold (the foot holds still).
    Judging,
    /// The foot descends onto its foothold until contact.
    Landing,
    /// A lifted foot is put down where it is (a step aborted, or a stop).
    PuttingDown,
    /// Standing on four feet after a put-down, until the trunk is steady.
    Steadying,
    /// Stopped: the command is held.
    Stopped,
}

/// What the layer commands in one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct TickOutput {
    /// Time of the measurement this answers, s.
    pub time_s: f64,
    /// Joint torques to apply until the next tick, N·m (within the torque limits).
    pub tau: nalgebra::SVector<f64, 12>,
    /// The trunk target given to the controller.
    pub trunk: TrunkTarget,
    /// The leg commands given to the controller.
    pub legs: [LegCommand; 4],
    /// The phase after this tick.
    pub phase: PhaseKind,
    /// The stance forces of this tick (`None` when the controller held its command).
    pub forces: Option<StanceForces>,
    /// True when the controller's SOCP failed and `tau` is the last good command.
    pub held_last_command: bool,
    /// Which joints were clipped to their limit.
    pub saturated: [bool; 12],
    /// SOCPs solved by the layer this tick besides the controller's (cap or judge).
    pub extra_solves: u32,
    /// What happened this tick.
    pub events: ArrayVec<Event, MAX_EVENTS_PER_TICK>,
    /// What the joint drives do when no new command comes for longer than the gait's
    /// `max_sensor_gap_s` (a sensor dropout, `tau` kept): hold their pose with the
    /// model's gains ([`JointHold::torques`]). The same every tick.
    pub hold: JointHold,
}

/// What a landing is for.
#[allow(clippy::large_enum_variant)] // by value: the phase lives in the crawl, no heap
#[derive(Debug, Clone, Copy, PartialEq)]
enum Landing {
    Fixed(FrictionCone),
    Reused(FrictionCone),
    Accepted(FrictionCone, FootholdEstimate),
    Fallback(FrictionCone),
    /// Back onto the foothold the leg stood on before the step (a detour follows).
    Returned(FrictionCone),
}

impl Landing {
    /// The cone the foot lands with.
    fn cone(&self) -> &FrictionCone {
        match self {
            Landing::Fixed(c)
            | Landing::Reused(c)
            | Landing::Accepted(c, _)
            | Landing::Fallback(c)
            | Landing::Returned(c) => c,
        }
    }

    /// The exploration's estimate, when the foothold was explored for this landing (a
    /// rejected landing reports it, so that the touches and slides stay with their
    /// decision).
    fn estimate(&self) -> Option<FootholdEstimate> {
        match self {
            Landing::Accepted(_, e) => Some(*e),
            _ => None,
        }
    }
}

#[allow(clippy::large_enum_variant)] // by value, as above
#[derive(Debug, Clone, Copy, PartialEq)]
enum AfterSwing {
    Probe(Vector3<f64>),
    /// Land for this purpose; the foot centre is expected to stop at this point of the
    /// foothold's plane (world, m; `None`: no check, a fixed cone). With the third field
    /// the landing is at the far end of the stance's roll path, and after its press the
    /// foot steps to land under that aim (world, m) where it stands.
    Land(Landing, Option<Vector3<f64>>, Option<Vector3<f64>>),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Settle {
        t0: Option<f64>,
    },
    Plan,
    ComShift {
        t0: f64,
        /// The shift's duration, s ([`HapticCrawl::com_shift_duration`]).
        duration: f64,
        start: Vector3<f64>,
        goal: Vector3<f64>,
        r0: UnitQuaternion<f64>,
        r1: UnitQuaternion<f64>,
    },
    Swing {
        traj: SwingTrajectory,
        next: AfterSwing,
    },
    Recall {
        hover: Vector3<f64>,
        /// The recalled foothold's centre (its touches' mean): its plane is the one the
        /// landing is checked against.
        centre: Vector3<f64>,
    },
    Probe,
    Judge {
        estimate: FootholdEstimate,
    },
    Land {
        t0: f64,
        start: Vector3<f64>,
        purpose: Landing,
        expected: Option<Vector3<f64>>,
        /// The aim (world, m) under which the foot lands to stand, when this landing is at
        /// the far end of the roll path.
        stand: Option<Vector3<f64>>,
    },
    /// The landed foot presses into its foothold before it stands: twice at the far end
    /// of its roll path, along the roll and against it, then twice where it stands, with
    /// opposite tangential parts. A foot that moves along the surface under any of these loads is not on the
    /// explored patch.
    Press(Press),
    /// A lifted foot descends where it is until contact, then stands with `cone`; then
    /// the step resumes (`resume`) or the walk stops (with the pending stop's reason).
    PutDown {
        t0: f64,
        start: Vector3<f64>,
        leg: Leg,
        cone: FrictionCone,
        resume: bool,
    },
    /// Four feet down after an aborted step: waiting for the trunk to be steady since
    /// `since` (s), with the put-down foot watched for sliding (`None` when it found no
    /// ground and holds in the air).
    Steady {
        t0: f64,
        since: Option<f64>,
        watch: Option<SlideWatch>,
    },
    Stopped,
}

/// A standing foot's contact roll over one stance, heading frame x-y (x along the
/// heading, y to its left), m, from where the stance began: a sphere foot rolls along
/// the ground as the base moves over it and the shank turns (the foot centre moves with
/// the contact). On flat ground the crate's robot's feet rolled 7.3–10.5 mm forward per
/// stance, the compact robot's 5.1–6.5 mm, after up to 2 mm backward at the stance's
/// start (seed 0, 100–200 s).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StanceRoll {
    /// From the stance's start to its end, m.
    pub travel_B: [f64; 2],
    /// The centre of the smallest axis-aligned box holding the contact's path, m.
    pub centre_B: [f64; 2],
    /// That box's half sizes, m.
    pub half_extent_B: [f64; 2],
}

impl StanceRoll {
    /// The roll of a stance that travels `travel_B` (m) in a straight line: the gait's
    /// derived [`super::settings::ResolvedGait::stance_roll_B`], before a stance was
    /// measured.
    pub fn derived(travel_B: [f64; 2]) -> Self {
        Self {
            travel_B,
            centre_B: travel_B.map(|t| 0.5 * t),
            half_extent_B: travel_B.map(|t| 0.5 * t.abs()),
        }
    }

    /// Extends the path by a point `d` (m, from the stance's start), its new end.
    fn add(&mut self, d: [f64; 2]) {
        for ((c, h), x) in self.centre_B.iter_mut().zip(&mut self.half_extent_B).zip(d) {
            let lo = (*c - *h).min(x);
            let hi = (*c + *h).max(x);
            *c = 0.5 * (lo + hi);
            *h = 0.5 * (hi - lo);
        }
        self.travel_B = d;
    }
}

/// How far a sphere foot of `radius_m` (m) rolls along a surface of normal `n` while its
/// body turns from orientation `r0` to `r` (world): `r θ × n`, `θ` the rotation vector
/// of the turn (world, m). The foot centre moves by it with the contact point.
fn rolled(
    r0: &UnitQuaternion<f64>,
    r: &UnitQuaternion<f64>,
    n: &Vector3<f64>,
    radius_m: f64,
) -> Vector3<f64> {
    (r * r0.inverse()).scaled_axis().cross(n) * radius_m
}

/// A horizontal displacement `(x, y)` of the heading frame (x along the heading `yaw_rad`,
/// y to its left; m) in world axes, m.
fn heading_to_world(yaw_rad: f64, x: f64, y: f64) -> Vector3<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad) * Vector3::new(x, y, 0.0)
}

/// The displacement along a plane of normal `n` (world, unit, not horizontal) whose
/// horizontal part is `dxy` (world, m).
fn along_plane(n: &Vector3<f64>, dxy: nalgebra::Vector2<f64>) -> Vector3<f64> {
    let dz = -(n.x * dxy.x + n.y * dxy.y) / n.z.max(1e-9);
    Vector3::new(dxy.x, dxy.y, dz)
}

/// `leg`'s foot centre (world, m) and its shank's orientation (world; `None` without
/// the joint's pose).
fn foot_and_shank(
    data: &RobotData,
    leg: Leg,
    state: &RobotState,
) -> (Vector3<f64>, Option<UnitQuaternion<f64>>) {
    let (centre, _) = foot_motion(data, leg, state);
    (centre, data.joint_pose(leg, 2).map(|x| x.rotation))
}

/// A sphere foot's centre `centre` (m) less its roll (radius `radius_m`, m, on a surface
/// of normal `n`) since its shank turned from `from` to `now` (world); `centre` when
/// either is unknown.
fn unrolled(
    centre: &Vector3<f64>,
    from: Option<UnitQuaternion<f64>>,
    now: Option<UnitQuaternion<f64>>,
    n: &Vector3<f64>,
    radius_m: f64,
) -> Vector3<f64> {
    match (from, now) {
        (Some(r0), Some(r)) => centre - rolled(&r0, &r, n, radius_m),
        _ => *centre,
    }
}

/// A stance's roll being measured: the shank's orientation (world) and the foothold's
/// normal when it began, and the path so far.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RollTrack {
    shank0: UnitQuaternion<f64>,
    normal: Unit<Vector3<f64>>,
    roll: StanceRoll,
}

/// The mean of a foot's centre over the first [`PRESS_WINDOW_S`] from `t0` (world, m,
/// less the roll since the shank's orientation `shank0`, world).
#[derive(Debug, Clone, Copy, PartialEq)]
struct WindowMean {
    t0: f64,
    shank0: Option<UnitQuaternion<f64>>,
    sum: Vector3<f64>,
    n: u32,
}

impl WindowMean {
    /// Begins at `t` (s) with the sample `p` (m).
    fn new(p: &Vector3<f64>, shank0: Option<UnitQuaternion<f64>>, t: f64) -> Self {
        Self {
            t0: t,
            shank0,
            sum: *p,
            n: 1,
        }
    }

    /// Adds the sample `p` (m) at `t` (s) while the window lasts.
    fn add(&mut self, p: &Vector3<f64>, t: f64) {
        if t - self.t0 < PRESS_WINDOW_S {
            self.sum += p;
            self.n += 1;
        }
    }

    fn mean(&self) -> Vector3<f64> {
        self.sum / f64::from(self.n.max(1))
    }

    fn complete(&self, t: f64) -> bool {
        t - self.t0 >= PRESS_WINDOW_S
    }
}

/// A put-down foot watched for sliding while the trunk steadies
/// ([`Event::PutDownSlid`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct SlideWatch {
    leg: Leg,
    /// The cone it stands with.
    cone: FrictionCone,
    /// Where it stood since it stood or last slid.
    at: WindowMean,
    /// Its centre low-passed over [`MARGIN_FILTER_S`] (world, m, less the roll since
    /// `at.shank0`), that low-pass's variance in units of one sample's, and the time of
    /// the last sample, s.
    ema: Vector3<f64>,
    ema_var: f64,
    t_last: f64,
    /// Held in place (it slid) rather than standing.
    held: bool,
    /// Where it first stood, kept through every slide, and the normal of the cone it was
    /// put down with.
    origin: WindowMean,
    first_normal: Vector3<f64>,
}

impl SlideWatch {
    /// A foot put down with `cone`, first sampled at `p` (m) with its shank at `shank0`
    /// at `t` (s).
    fn new(
        leg: Leg,
        cone: FrictionCone,
        p: &Vector3<f64>,
        shank0: Option<UnitQuaternion<f64>>,
        t: f64,
    ) -> Self {
        let at = WindowMean::new(p, shank0, t);
        Self {
            leg,
            cone,
            at,
            ema: *p,
            ema_var: 1.0,
            t_last: t,
            held: false,
            origin: at,
            first_normal: cone.normal().into_inner(),
        }
    }

    /// Measures again from `p` (m) and `shank0` at `t` (s).
    fn restart(&mut self, p: &Vector3<f64>, shank0: Option<UnitQuaternion<f64>>, t: f64) {
        self.at = WindowMean::new(p, shank0, t);
        (self.ema, self.ema_var, self.t_last) = (*p, 1.0, t);
    }
}

/// The press test of a landed foot on an explored foothold.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Press {
    t0: f64,
    purpose: Landing,
    /// The foothold's outward normal, world.
    normal: Vector3<f64>,
    /// The force the foot applies to the ground at the end of the ramp, world, N.
    force_W: Vector3<f64>,
    /// Which of the landing's presses this is.
    kind: PressKind,
    /// Its part along the normal, N.
    force_n: f64,
    /// The foot body's orientation (the knee joint's frame) at the press's first sample.
    r_ref: Option<UnitQuaternion<f64>>,
    /// Sums and counts over the start and end windows of the position (world, m) of the
    /// foot's material point at the contact: the centre minus the rolling `r θ × n`, `θ`
    /// the foot body's rotation since `r_ref` (a sphere foot that rolls under the load has
    /// not slipped; measured before this: a flat foothold's foot centre moved 0.85 mm
    /// under a 69 N press).
    start_sum: Vector3<f64>,
    start_n: u32,
    end_sum: Vector3<f64>,
    end_n: u32,
}

/// The press test's timing, s: the force ramps from a tenth to its full value over
/// `PRESS_RAMP_S`, then holds for `PRESS_HOLD_S`; the start window is the first
/// `PRESS_WINDOW_S` (the foot nearly unloaded), the end window the hold's second half.
/// About a third of a second per press, four presses per explored landing: the ramp is slow against the leg's
/// dynamics (the landing's own transient has passed in the start window's 50 ms at the
/// swing's 1500 N/m on a ~1 kg leg, time constant ~25 ms).
impl Press {
    /// The start window's mean contact point, world, m.
    fn start_mean(&self) -> Vector3<f64> {
        self.start_sum / f64::from(self.start_n)
    }

    /// How far `p` (world, m) lies from the start window's mean along the surface, m.
    fn moved(&self, p: &Vector3<f64>) -> f64 {
        let d = p - self.start_mean();
        (d - self.normal * self.normal.dot(&d)).norm()
    }
}

/// Which of a landing's presses ([`Press`]).
#[derive(Debug, Clone, Copy, PartialEq)]
enum PressKind {
    /// At the far end of the stance's roll path, its tangential part along the roll
    /// (`reversed`: against it, the second press there): the foot then steps to land
    /// under the aim `stand` (world, m) where it stands.
    Ahead {
        reversed: bool,
        stand: Vector3<f64>,
        /// The point of the foothold's plane the landing where it stands is checked
        /// against (world, m; `None`: no check, a fixed cone).
        expected: Option<Vector3<f64>>,
    },
    /// The first press where the foot stands.
    First,
    /// The second, its tangential part the first's reversed.
    Reversed,
}

impl PressKind {
    /// The second press of this one's pair, its tangential part reversed; `None` for a
    /// second press.
    fn reversed(self) -> Option<Self> {
        match self {
            PressKind::Ahead {
                reversed: false,
                stand,
                expected,
            } => Some(PressKind::Ahead {
                reversed: true,
                stand,
                expected,
            }),
            PressKind::First => Some(PressKind::Reversed),
            PressKind::Ahead { reversed: true, .. } | PressKind::Reversed => None,
        }
    }
}

const PRESS_RAMP_S: f64 = 0.15;
const PRESS_HOLD_S: f64 = 0.15;
const PRESS_WINDOW_S: f64 = 0.05;

/// The step in progress.
#[derive(Debug, Clone)]
struct StepState {
    step: PlannedStep,
    current: PlannedStep,
    attempt: u32,
    candidates: ArrayVec<(Vector3<f64>, FrictionCone), MAX_CANDIDATES>,
    /// Where the leg stood before the step (foot centre, world, m) and its cone.
    origin: Option<(Vector3<f64>, FrictionCone)>,
}

/// Where a leg out of shifts may stand instead of its planned foothold: a foothold
/// explored before (accepted or reused) within `reach_m` of the planned one (horizontal),
/// on the leg's side of the step's centre of mass (in the heading frame: a shift never
/// crosses the body), farther than `in_place_m` from where the leg stands (else the step
/// makes no progress) and farther than each other foot's clearance from it.
#[derive(Debug, Clone, Copy)]
struct KnownSearch {
    /// The planned foothold, world, m.
    foothold_W: Vector3<f64>,
    /// The step's centre-of-mass target, world, m.
    com_W: Vector3<f64>,
    /// The step's heading, rad.
    yaw_rad: f64,
    /// The leg's side: +1 left, -1 right.
    side: f64,
    /// Largest horizontal distance from the planned foothold, m.
    reach_m: f64,
    /// Where the leg stands, world, m.
    here_W: Vector3<f64>,
    /// Smallest horizontal distance from where the leg stands, m.
    in_place_m: f64,
    /// The other feet (world, m) with the horizontal clearance to keep from each, m.
    others: [(Vector3<f64>, f64); 3],
}

impl KnownSearch {
    /// The `k`-th nearest admissible known foothold to the planned one (0 first), its
    /// centre (world, m). Considers the first 16 admissible ones found (bounded work, no
    /// heap).
    fn nearest(&self, known: &[crate::planning::KnownFoothold], k: usize) -> Option<Vector3<f64>> {
        let (sin, cos) = self.yaw_rad.sin_cos();
        let mut near: ArrayVec<(f64, Vector3<f64>), 16> = ArrayVec::new();
        for f in known {
            if !matches!(f.decision, Decision::Accepted(_) | Decision::Reused(_)) {
                continue;
            }
            let c = f.centre_W;
            let d = (c.xy() - self.foothold_W.xy()).norm();
            let rel = c - self.com_W;
            let lateral = -sin * rel.x + cos * rel.y;
            let occupied = self
                .others
                .iter()
                .any(|(p, clear)| (c.xy() - p.xy()).norm() < *clear);
            if d <= self.reach_m
                && lateral * self.side > 0.0
                && (c.xy() - self.here_W.xy()).norm() > self.in_place_m
                && !occupied
                && near.try_push((d, c)).is_err()
            {
                break;
            }
        }
        near.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        near.get(k).map(|&(_, c)| c)
    }
}

/// The landing press's tangential load as a fraction of the foothold's shrunk cone
/// coefficient: the stance controller commands up to its narrowed cone there (measured
/// `friction_use_commanded` up to 0.9 in the walks), so a foot that slides under 0.8 of
/// it would slide in stance too.
pub const PRESS_CONE_FRACTION: f64 = 0.8;

/// The fraction of the legs' knee-limited extension
/// ([`super::geometry::RobotFacts::extension_m`]) that a centre-of-mass shift's trunk goal
/// leaves each stance foot at most from its hip flexion joint: the goal is lowered where a
/// foot stands lower than the body height reaches. With equal thigh and shank, 0.97 keeps
/// the knee 0.49 rad from straight, and the compact robot's knee 0.11 rad from its stop
/// (0.92 rad from straight). Without the cap, on the steep field (compact robot, seed
/// 1008) a front stance foot a tile lower than the others reached its knee stop as the
/// trunk shifted forward, lifted off under a 46 N command, and the robot fell.
pub const REACH_FRACTION: f64 = 0.97;

/// The highest height (world z, m) of a hip flexion joint at horizontal position `hip_xy_W`
/// (world, m) that keeps the foot centre `foot_W` (world, m) within `reach_m` of it:
/// `foot_z + sqrt(reach² − d²)`, `d` the horizontal distance; `None` when the foot lies
/// `reach_m` or farther away horizontally (no height reaches it).
fn highest_hip(reach_m: f64, hip_xy_W: &Vector2<f64>, foot_W: &Vector3<f64>) -> Option<f64> {
    let d2 = (hip_xy_W - foot_W.xy()).norm_squared();
    (d2 < reach_m * reach_m).then(|| foot_W.z + (reach_m * reach_m - d2).sqrt())
}

/// The haptic crawl: stepped once per control tick with one [`RobotState`], it returns
/// the joint torques and the events of the tick.
#[derive(Debug)]
pub struct HapticCrawl {
    model: RobotModel,
    settings: ResolvedSettings,
    controller: Controller,
    plugin: HapticPlugin<CrawlPlanner>,
    probe: ProbeDriver,
    detector: ContactDetector,
    /// The landing foot's force observer (started when the descent starts).
    landing_observer: LegForceObserver,
    data: RobotData,
    /// [`REACH_FRACTION`] of the legs' knee-limited extension, m.
    max_hip_to_foot_m: f64,
    /// The least depth of a swing target below its hip flexion joint, m: the legs' folded
    /// hip-to-foot distance plus the extension's share that [`REACH_FRACTION`] leaves.
    min_foot_below_hip_m: f64,
    legs: [LegCommand; 4],
    trunk: Option<TrunkTarget>,
    phase: Phase,
    step: Option<StepState>,
    goal_W: Vector3<f64>,
    start_W: Option<Vector3<f64>>,
    best_progress_m: f64,
    steps_without_progress: u32,
    /// The detour's waypoint (world, m; x-y), while one is walked.
    detour_W: Option<Vector3<f64>>,
    /// Detours since the last quarter stride of progress.
    detours_in_row: u32,
    /// The leg of the last rejected foothold.
    last_rejected_leg: Option<Leg>,
    last_time_s: Option<f64>,
    last_slides: u32,
    was_saturated: bool,
    /// Robot states refused as invalid since the last good one.
    lost_samples: u32,
    /// The reason of a stop that waits for a lifted foot to be put down.
    pending_stop: Option<StopReason>,
    /// The reason of a stop that waits for a lifted foot to be back on the foothold it
    /// stood on before its step (a step given up: [`StopReason::NoFoothold`]).
    stop_after_return: Option<StopReason>,
    /// Whether the stance's force margin was lost at the last tick (reported once).
    margin_lost: bool,
    /// The stance forces' residual, force (N) and moment (N·m), low-passed
    /// ([`MARGIN_FILTER_S`]).
    residual_ema: [f64; 2],
    /// The trunk's velocity less its target's, world, m/s, low-passed the same way.
    v_err_ema: Vector3<f64>,
    /// Per joint, the torque limit its actuator showed ([`Fault::ActuatorLimited`]), N·m
    /// (infinite until one fell short).
    actuator_limit_nm: [f64; 12],
    /// Aborts of the step in progress.
    aborts_in_step: u32,
    /// The lifted leg and the bounds of its vertical impedance force, computed when it
    /// lifted ([`ProbeDriver::swing_force_cap`]; `None` inside: no bound could be given).
    swing_cap: Option<(Leg, Option<VerticalForceLimits>)>,
    /// Per leg, while it stands on a foothold it landed on: its roll being measured.
    roll_track: [Option<RollTrack>; 4],
    /// Per leg, its contact's roll over its last whole stance (`None` before one was
    /// measured).
    measured_roll: [Option<StanceRoll>; 4],
    output: TickOutput,
}

impl HapticCrawl {
    /// A crawl of `model` with resolved `settings`, standing on four feet whose footholds
    /// carry `start_cone`, walking toward `goal_W` (world, m; only x-y matter): it stops
    /// when the trunk has covered the distance from where it stood after settling.
    ///
    /// # Errors
    /// Validation and setup errors of the controller, explorer, planner and plugin.
    pub fn new(
        model: &RobotModel,
        settings: ResolvedSettings,
        start_cone: FrictionCone,
        goal_W: Vector3<f64>,
    ) -> Result<Self> {
        crate::validate::finite_all::<LocomotionError>("goal_W", goal_W.iter())?;
        let controller = Controller::new(model.clone(), settings.controller.clone())?;
        let plugin = HapticPlugin::new(CrawlPlanner::new(settings.planner)?, settings.plugin)?;
        let probe = ProbeDriver::new(
            Leg::LeftFront,
            model.total_mass(),
            settings.explorer,
            settings.probe.clone(),
            settings.controller.stance.clone(),
        )?;
        let detector = ContactDetector::new(settings.explorer.detector)?;
        let landing_observer = LegForceObserver::new(Leg::LeftFront, settings.probe.observer)?;
        let legs = [LegCommand::Stance(start_cone); 4];
        let facts = super::geometry::RobotFacts::of(model)?;
        let hold = JointHold::of_model(
            model,
            &settings.gait.standing_q,
            settings.gait.body_height_m,
            settings.gait.max_sensor_gap_s,
        )?;
        let max_hip_to_foot_m = REACH_FRACTION * facts.extension_m;
        let min_foot_below_hip_m = facts.fold_m + (1.0 - REACH_FRACTION) * facts.extension_m;
        Ok(Self {
            model: model.clone(),
            controller,
            plugin,
            probe,
            detector,
            landing_observer,
            data: model.make_data(),
            max_hip_to_foot_m,
            min_foot_below_hip_m,
            legs,
            trunk: None,
            phase: Phase::Settle { t0: None },
            step: None,
            goal_W,
            start_W: None,
            best_progress_m: 0.0,
            steps_without_progress: 0,
            detour_W: None,
            detours_in_row: 0,
            last_rejected_leg: None,
            last_time_s: None,
            last_slides: 0,
            was_saturated: false,
            lost_samples: 0,
            pending_stop: None,
            stop_after_return: None,
            margin_lost: false,
            residual_ema: [0.0; 2],
            v_err_ema: Vector3::zeros(),
            actuator_limit_nm: [f64::INFINITY; 12],
            aborts_in_step: 0,
            swing_cap: None,
            roll_track: [None; 4],
            measured_roll: [None; 4],
            output: TickOutput {
                time_s: f64::NAN,
                tau: nalgebra::SVector::zeros(),
                trunk: TrunkTarget::hold(Vector3::zeros(), UnitQuaternion::identity()),
                legs,
                phase: PhaseKind::Settling,
                forces: None,
                held_last_command: false,
                saturated: [false; 12],
                extra_solves: 0,
                events: ArrayVec::new(),
                hold,
            },
            settings,
        })
    }

    /// The resolved settings.
    pub fn settings(&self) -> &ResolvedSettings {
        &self.settings
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The kinematics of the last tick.
    pub fn data(&self) -> &RobotData {
        &self.data
    }

    /// The haptic plugin (its decision records and known footholds).
    pub fn plugin(&self) -> &HapticPlugin<CrawlPlanner> {
        &self.plugin
    }

    /// The probe driver (its explorer's posterior, for plots).
    pub fn probe(&self) -> &ProbeDriver {
        &self.probe
    }

    /// The output of the last good tick: the command to keep applying after a
    /// measurement error.
    pub fn last_output(&self) -> &TickOutput {
        &self.output
    }

    /// The current phase.
    pub fn phase(&self) -> PhaseKind {
        self.phase_kind()
    }

    /// Whether the walk has stopped.
    pub fn is_stopped(&self) -> bool {
        matches!(self.phase, Phase::Stopped)
    }

    /// Where the trunk was when the walk began (after settling), world, m.
    pub fn start_position(&self) -> Option<Vector3<f64>> {
        self.start_W
    }

    fn phase_kind(&self) -> PhaseKind {
        match self.phase {
            Phase::Settle { .. } | Phase::Plan => PhaseKind::Settling,
            Phase::ComShift { .. } => PhaseKind::ComShift,
            Phase::Swing { .. } => PhaseKind::Swinging,
            Phase::Recall { .. } => PhaseKind::Recalling,
            Phase::Probe => match self.probe.explorer().phase() {
                ExplorerPhase::Settling | ExplorerPhase::Sliding => PhaseKind::Sliding,
                _ => PhaseKind::Touching,
            },
            Phase::Judge { .. } => PhaseKind::Judging,
            Phase::Land { .. } | Phase::Press(_) => PhaseKind::Landing,
            Phase::PutDown { .. } => PhaseKind::PuttingDown,
            Phase::Steady { .. } => PhaseKind::Steadying,
            Phase::Stopped => PhaseKind::Stopped,
        }
    }

    /// One control tick.
    ///
    /// A sensor dropout: while the robot state is refused as invalid, the caller holds
    /// [`HapticCrawl::last_output`] (its torques; past the gait's `max_sensor_gap_s` the
    /// drives hold their pose, [`TickOutput::hold`], if they can: held torques alone are
    /// open loop); the layer only counts the refused samples. The first
    /// good sample after them reports [`Fault::SensorDropout`], and when it comes more
    /// than the gait's `max_sensor_gap_s` after the last good one (whatever the reason),
    /// the layer stops with [`StopReason::SensorGap`].
    ///
    /// # Errors
    /// [`LocomotionError::InvalidMeasurement`] naming the bad field, or
    /// [`LocomotionError::TimeNotIncreasing`]: the layer is then unchanged (but for the
    /// count of refused samples) and the caller keeps applying
    /// [`HapticCrawl::last_output`]. The controller's error when its very first solve
    /// fails (there is no command to hold yet).
    pub fn step(&mut self, state: &RobotState) -> Result<&TickOutput> {
        if let Err(e) = state.validate() {
            self.lost_samples = self.lost_samples.saturating_add(1);
            let field = match e {
                WbcError::NonFinite { what } | WbcError::OutOfRange { what, .. } => what,
                _ => "state",
            };
            let reason = match e {
                WbcError::OutOfRange { .. } => "not a unit quaternion",
                _ => "NaN or infinite",
            };
            return Err(LocomotionError::InvalidMeasurement { field, reason });
        }
        if let Some(prev) = self.last_time_s
            && state.time_s <= prev
        {
            return Err(LocomotionError::TimeNotIncreasing {
                time_s: state.time_s,
                previous_s: prev,
            });
        }
        let gap_s = self.last_time_s.map_or(0.0, |prev| state.time_s - prev);
        self.controller.prepare(state)?;
        self.data.clone_from(self.controller.data());
        self.last_time_s = Some(state.time_s);
        self.output.events.clear();
        self.output.extra_solves = 0;
        // After a gap past the joint hold's engage time the torques applied last were the
        // drives' hold (`TickOutput::hold`), not this layer's command: no shortfall to
        // read from them.
        if !self.output.hold.engaged(gap_s) {
            self.check_actuators(state);
        }
        if self.lost_samples > 0 {
            self.push(Event::Fault(Fault::SensorDropout {
                ticks: self.lost_samples,
                gap_s,
            }));
            self.lost_samples = 0;
        }
        let limit_s = self.settings.gait.max_sensor_gap_s;
        if gap_s > limit_s && !self.is_stopped() {
            self.stop_with(StopReason::SensorGap { gap_s, limit_s });
        }
        if self.trunk.is_none() {
            self.trunk = Some(TrunkTarget::hold(state.p_WB, state.R_WB));
        }
        // Instantaneous transitions (plan -> COM shift, judged -> swing, ...) run in the
        // same tick; a handful at most.
        for _ in 0..8 {
            match self.advance(state) {
                Ok(true) => continue,
                Ok(false) => break,
                Err(e) => {
                    self.push(Event::Fault(Fault::Internal(e.clone())));
                    if matches!(self.phase, Phase::PutDown { .. }) {
                        // The put-down itself failed: stop where the legs are.
                        let reason = self.pending_stop.take().unwrap_or(StopReason::Error(e));
                        self.hard_stop(reason);
                    } else {
                        self.stop_with(StopReason::Error(e));
                    }
                    break;
                }
            }
        }
        self.measure_roll();
        self.guard_reach(state);
        self.guard_swing_targets();
        self.guard_swing_force();
        let trunk = self
            .trunk
            .unwrap_or(TrunkTarget::hold(state.p_WB, state.R_WB));
        let out = self.controller.command(&trunk, &self.legs)?;
        let (tau, forces, held, saturated, fault) = (
            out.tau,
            out.forces,
            out.held_last_command,
            out.saturated,
            out.fault.clone(),
        );
        let any_sat = saturated.iter().any(|&s| s);
        if held && let Some(e) = fault {
            self.push(Event::Fault(Fault::ControllerHeld(e)));
        }
        if any_sat && !self.was_saturated {
            self.push(Event::Fault(Fault::SaturationBegan(saturated)));
        }
        self.was_saturated = any_sat;
        if let Some(f) = &forces {
            self.check_margin(f, &(state.v_WB - trunk.v_WB), gap_s);
        }
        self.output.time_s = state.time_s;
        self.output.tau = tau;
        self.output.trunk = trunk;
        self.output.legs = self.legs;
        self.output.phase = self.phase_kind();
        self.output.forces = forces;
        self.output.held_last_command = held;
        self.output.saturated = saturated;
        Ok(&self.output)
    }

    /// Stops the walk: the legs hold where they are and the trunk its target.
    pub fn stop(&mut self) {
        if !self.is_stopped() {
            self.stop_with(StopReason::Requested);
        }
    }

    fn push(&mut self, e: Event) {
        // The queue holds twice the most a tick emits; drop nothing silently: the last
        // slot is kept for a stop.
        if self.output.events.try_push(e).is_err()
            && let Some(last) = self.output.events.last_mut()
        {
            *last = Event::Fault(Fault::Internal(LocomotionError::Internal {
                what: "event queue overflow",
            }));
        }
    }

    /// Stops the walk on four legs: a lifted leg (one alone) is put down first and the
    /// stop reported once it stands; otherwise at once ([`Self::hard_stop`]). A stop
    /// asked while one waits for its put-down keeps the first reason.
    fn stop_with(&mut self, reason: StopReason) {
        if self.pending_stop.is_some() {
            return;
        }
        // A stop while the foot returns to stop: put down where it is, the first reason.
        let reason = self.stop_after_return.take().unwrap_or(reason);
        if let Phase::PutDown { resume, .. } = &mut self.phase {
            *resume = false;
            self.pending_stop = Some(reason);
            return;
        }
        // A put-down foot held after a slide stands again with its watched cone (its
        // normal turned by the slides), not with a new put-down's guess.
        if let Phase::Steady { watch: Some(w), .. } = self.phase
            && w.held
        {
            self.legs[w.leg.index()] = LegCommand::Stance(w.cone);
            self.push(Event::PutDown {
                leg: w.leg,
                cone: w.cone,
            });
            return self.hard_stop(reason);
        }
        let mut lifted = Leg::ALL
            .into_iter()
            .filter(|l| matches!(self.legs[l.index()], LegCommand::Swing(_)));
        match (lifted.next(), lifted.next(), self.last_time_s) {
            (Some(leg), None, Some(t)) if !matches!(self.phase, Phase::Stopped) => {
                self.pending_stop = Some(reason);
                self.begin_put_down(leg, t, false);
            }
            _ => self.hard_stop(reason),
        }
    }

    /// Stops at once: every lifted leg holds where it is.
    fn hard_stop(&mut self, reason: StopReason) {
        for leg in Leg::ALL {
            if matches!(self.legs[leg.index()], LegCommand::Swing(_)) {
                self.hold_leg(leg);
            }
        }
        self.phase = Phase::Stopped;
        self.push(Event::Stopped(reason));
    }

    /// Puts `leg` down where it is: its target descends from its foot's position at three
    /// times the swing speed, to the gait's `max_landing_depth_m` below it at most, and
    /// on contact the foot stands with a cone along the exploration's normal (when the
    /// leg is exploring here and has touched three times; world z otherwise) and
    /// [`PUT_DOWN_MU`]. With no contact `settle_s` after the target stopped, the foot
    /// holds where it is. While the trunk steadies after an abort, the standing foot is
    /// watched for sliding (`watch_put_down`).
    fn begin_put_down(&mut self, leg: Leg, t: f64, resume: bool) {
        // Only the exploration in progress knows this ground: the explorer keeps the
        // leg's last estimate after it, which is of another foothold.
        let exploring = matches!(self.phase, Phase::Probe | Phase::Judge { .. });
        let estimate = self.probe.explorer().estimate();
        let normal = if exploring && self.probe.leg() == leg && estimate.touches >= 3 {
            estimate.normal_W.into_inner()
        } else {
            Vector3::z()
        };
        // Both normals are unit: the cone cannot be refused.
        let Ok(cone) = FrictionCone::new(normal, PUT_DOWN_MU, 0.0) else {
            let reason = self.pending_stop.take().unwrap_or(StopReason::Requested);
            return self.hard_stop(reason);
        };
        self.detector.reset();
        self.landing_observer.set_leg(leg);
        self.phase = Phase::PutDown {
            t0: t,
            start: *self.data.foot_position(leg),
            leg,
            cone,
            resume,
        };
    }

    /// Reports a lost force margin ([`Fault::StanceMarginLost`], once while it lasts) and,
    /// when the trunk is also driven off its path (its velocity less the target's,
    /// low-passed over [`MARGIN_FILTER_S`], above [`STEADY_SPEED_MPS`]: a push), aborts a
    /// step whose leg is lifted: the leg is put down ([`Event::StepAborted`]). Measured on
    /// the crate's robot (two ice tiles, seed 4, 1.5 m): the margin was lost six times
    /// while a leg swung, from the narrow cones of iced footholds alone; aborting on the
    /// residual alone put the leg down each time and a stance foot slid 4.5 mm, against
    /// 0.027 mm without the aborts.
    fn check_margin(&mut self, forces: &StanceForces, v_err_W: &Vector3<f64>, dt_s: f64) {
        let weight = self.model.total_mass() * crate::wbc::model::STANDARD_GRAVITY;
        let r = forces.wrench_residual;
        let a = -(-dt_s / MARGIN_FILTER_S).exp_m1();
        let ema = &mut self.residual_ema;
        ema[0] += a * (r.fixed_rows::<3>(0).norm() - ema[0]);
        ema[1] += a * (r.fixed_rows::<3>(3).norm() - ema[1]);
        self.v_err_ema += (v_err_W - self.v_err_ema) * a;
        let driven_off = self.v_err_ema.norm() > STEADY_SPEED_MPS;
        let (rf, rm) = (ema[0], ema[1]);
        let lost = rf > MARGIN_RESIDUAL_FRACTION * weight
            || rm > MARGIN_RESIDUAL_FRACTION * weight * self.settings.gait.body_height_m;
        if lost && !self.margin_lost {
            self.push(Event::Fault(Fault::StanceMarginLost {
                residual_force_n: rf,
                residual_moment_nm: rm,
            }));
        }
        self.margin_lost = lost;
        // Only a margin lost while the trunk is driven off its path (a push) aborts: with
        // the trunk on its path the residual is the controller's own transient (narrow
        // cones on ice or a steep tile), and putting a foot down there did harm.
        if !lost
            || !driven_off
            || self.pending_stop.is_some()
            || !self.settings.gait.abort_on_lost_margin
        {
            return;
        }
        let lifted = matches!(
            self.phase,
            Phase::Swing { .. }
                | Phase::Probe
                | Phase::Judge { .. }
                | Phase::Land { .. }
                | Phase::Press(_)
        );
        let (Some(step), Some(t)) = (self.step.as_ref(), self.last_time_s) else {
            return;
        };
        let leg = step.current.leg;
        if lifted && matches!(self.legs[leg.index()], LegCommand::Swing(_)) {
            let phase = self.phase_kind();
            self.push(Event::StepAborted { leg, phase });
            if let Some(reason) = self.stop_after_return.take() {
                // The walk was stopping: the foot is put down here and the stop made.
                return self.stop_with(reason);
            }
            self.aborts_in_step += 1;
            if self.aborts_in_step >= MAX_ABORTS_PER_STEP {
                let aborts = self.aborts_in_step;
                self.stop_with(StopReason::StanceUnheld { leg, aborts });
            } else {
                self.begin_put_down(leg, t, true);
            }
        }
    }

    fn hold_leg(&mut self, leg: Leg) {
        let p = *self.data.foot_position(leg);
        self.legs[leg.index()] = LegCommand::Swing(SwingCommand::impedance(
            p,
            Vector3::zeros(),
            self.settings.gait.swing_stiffness_npm,
            self.settings.gait.swing_damping_nspm,
        ));
    }

    fn feet(&self) -> [Vector3<f64>; 4] {
        std::array::from_fn(|i| *self.data.foot_position(Leg::ALL[i]))
    }

    /// The highest base height (world z, m) with the base at `xy_W` (m) and orientation
    /// `R_WB` at which every foot of `feet` (centres, world, m) is within
    /// [`REACH_FRACTION`] of the legs' extension of its hip flexion joint (the joints
    /// where they are now, in the base frame). `+∞` when no foot limits it; a foot
    /// farther than that horizontally is left out (no height reaches it).
    fn reachable_height(
        &self,
        xy_W: &Vector2<f64>,
        R_WB: &UnitQuaternion<f64>,
        feet: &[Vector3<f64>; 4],
    ) -> f64 {
        let X_WB = self.data.base_pose();
        let e = self.max_hip_to_foot_m;
        let mut z = f64::INFINITY;
        for leg in Leg::ALL {
            let Some(X_WH) = self.data.joint_pose(leg, 1) else {
                continue;
            };
            let p_BH =
                X_WB.inverse_transform_point(&nalgebra::Point3::from(X_WH.translation.vector));
            let offset = R_WB * p_BH.coords;
            if let Some(hip_z) = highest_hip(e, &(xy_W + offset.xy()), &feet[leg.index()]) {
                z = z.min(hip_z - offset.z);
            }
        }
        z
    }

    /// Keeps the trunk target no higher than the height at which a stance foot would be
    /// [`REACH_FRACTION`] of the legs' extension from its hip flexion joint, measured at
    /// this tick: the foot-to-hip vectors of the sensed joints and attitude, with the hips
    /// moved by the trunk target's height less the sensed base height (the lowest such
    /// height over the stance legs; a foot horizontally beyond the cap is left out, as in
    /// [`Self::reachable_height`], since no height reaches it). Every tick, in every phase.
    ///
    /// A centre-of-mass shift's goal is capped the same way when it is planned, with the
    /// trunk at its target attitude and the feet where they were then; the trunk's
    /// tracking error during the shift is not in that plan. On the steep field (compact
    /// robot, seed 1008, inclination 0–0.5 rad) the front stance foot reached its knee stop
    /// at the end of a shift whose goal was capped to 0.97: the trunk stood within 2 mm of
    /// the goal, but its attitude and the foot's estimate put the hip 1.1 cm farther than
    /// planned. The foot lifted off under a 28 N command and the robot fell.
    fn guard_reach(&mut self, state: &RobotState) {
        let Some(trunk) = &mut self.trunk else {
            return;
        };
        let e = self.max_hip_to_foot_m;
        let mut cap = f64::INFINITY;
        for leg in Leg::ALL {
            if !matches!(self.legs[leg.index()], LegCommand::Stance(_)) {
                continue;
            }
            let Some(X_WH) = self.data.joint_pose(leg, 1) else {
                continue;
            };
            let hip = X_WH.translation.vector;
            if let Some(hip_z) = highest_hip(e, &hip.xy(), self.data.foot_position(leg)) {
                // The base may stand this much higher (negative: lower) than now.
                cap = cap.min(state.p_WB.z + hip_z - hip.z);
            }
        }
        if trunk.p_WB.z > cap {
            trunk.p_WB.z = cap;
            trunk.v_WB.z = trunk.v_WB.z.min(0.0);
        }
    }

    /// Bounds the lifted leg's vertical impedance force ([`SwingCommand::vertical_limits`])
    /// by what the three stance feet hold with every foot keeping its force floor
    /// ([`ProbeDriver::swing_force_cap`], three SOCPs once per lift, counted in
    /// [`TickOutput::extra_solves`]). With four feet down, or two legs lifted (a stop
    /// holding both), nothing is bounded and the cap is forgotten.
    fn guard_swing_force(&mut self) {
        let mut lifted = Leg::ALL
            .into_iter()
            .filter(|l| matches!(self.legs[l.index()], LegCommand::Swing(_)));
        let (Some(leg), None) = (lifted.next(), lifted.next()) else {
            self.swing_cap = None;
            return;
        };
        let cap = match self.swing_cap {
            Some((l, cap)) if l == leg => cap,
            _ => {
                let max_n = self.controller.settings().max_swing_impedance_force_n;
                let cap =
                    self.probe
                        .swing_force_cap(&self.model, &self.data, &self.legs, leg, max_n);
                self.output.extra_solves += 3;
                self.swing_cap = Some((leg, cap));
                cap
            }
        };
        if let (Some(cap), LegCommand::Swing(sc)) = (cap, &mut self.legs[leg.index()]) {
            sc.vertical_limits = Some(cap);
        }
    }

    /// Keeps every swing (and probing) foot's target at least `min_foot_below_hip_m` below
    /// its hip flexion joint, measured at this tick: the folded leg's hip-to-foot distance
    /// plus the share of the extension [`REACH_FRACTION`] leaves, so that no knee is asked
    /// past its folding stop. A target the leg cannot reach makes the swing impedance pull
    /// through the joint stops on the trunk instead of the foot: on the steep field
    /// (compact robot, seed 1001) a search hover 1.5 cm above the trunk's base, over a tile
    /// boundary rising 0.27 m, lifted the trunk 1.4 cm in 0.2 s, a stance foot on a
    /// 0.5 rad tile reached its knee stop, lost its load and slid 17.9 mm. Lower targets
    /// are left as they are (a foot below the legs' reach hangs from its hip).
    fn guard_swing_targets(&mut self) {
        for leg in Leg::ALL {
            let LegCommand::Swing(sc) = &mut self.legs[leg.index()] else {
                continue;
            };
            let Some(X_WH) = self.data.joint_pose(leg, 1) else {
                continue;
            };
            let top = X_WH.translation.vector.z - self.min_foot_below_hip_m;
            if sc.p_WF_des.z > top {
                sc.p_WF_des.z = top;
                sc.v_WF_des.z = sc.v_WF_des.z.min(0.0);
            }
        }
    }

    /// The extra distance of the centre of mass from the support triangle's edges, m,
    /// that gives each of the three support feet (all but `lifted`, at the corners `tri`,
    /// x-y) the normal force its cone's apex offset needs
    /// ([`crate::wbc::StanceForceSettings::force_error_n`]): standing on three feet, foot
    /// `i` at height `h_i` over the opposite edge carries `W d / h_i` of the weight `W`
    /// when the centre of mass is `d` inside that edge, so the offset `a_i` needs
    /// `d >= a_i h_i / W` ([`force_floor_margin`]). The largest over the three feet (every
    /// edge gets it). Zero without the room.
    fn force_floor_margin(&self, lifted: Leg, tri: &[Vector2<f64>; 3]) -> f64 {
        let c = self.controller.settings();
        let s = &c.stance;
        if s.force_error_n <= 0.0 {
            return 0.0;
        }
        let weight = self.controller.model().total_mass() * crate::wbc::model::STANDARD_GRAVITY;
        let mut floor = [0.0; 3];
        for (slot, leg) in floor
            .iter_mut()
            .zip(Leg::ALL.iter().filter(|&&l| l != lifted))
        {
            let LegCommand::Stance(cone) = self.legs[leg.index()] else {
                continue;
            };
            let mu = narrowed_mu(s.cone_mode, s.friction_margin_rad, &cone).unwrap_or(0.0);
            *slot = crate::wbc::apex_offset(
                s.friction_model,
                mu,
                s.force_error_n,
                s.max_normal_force_n,
            );
        }
        force_floor_margin(tri, floor, weight)
    }

    /// Progress of the trunk toward the goal since the start, m, and the distance to cover.
    fn progress(&self, p_WB: &Vector3<f64>) -> (f64, f64) {
        let Some(start) = self.start_W else {
            return (0.0, f64::INFINITY);
        };
        let to_goal = (self.goal_W - start).xy();
        let total = to_goal.norm();
        if total <= 0.0 {
            return (0.0, 0.0);
        }
        let moved = (p_WB - start).xy();
        (moved.dot(&to_goal) / total, total)
    }

    /// Starts a detour away from `leg`'s side, if one is left: the walk heads for a point
    /// one stance width to the side (the stuck foot's track moves onto the one its
    /// opposite foot walked) and the planner's heading lookahead ahead of the feet's
    /// centre. False when detours are off or used up.
    fn start_detour(&mut self, leg: Leg) -> bool {
        let Some(start) = self.start_W else {
            return false;
        };
        if self.detours_in_row >= self.settings.gait.max_detours {
            return false;
        }
        let along = (self.goal_W - start).xy();
        let Some(u) = along.try_normalize(1e-9) else {
            return false;
        };
        let feet_B = &self.settings.gait.nominal_feet_B;
        let (length, width) = stance_size(feet_B);
        let side = feet_B[leg.index()][1].signum();
        let left = Vector2::new(-u.y, u.x);
        let centre = feet_centre(&self.feet());
        // A crab step: the body keeps its heading along the walk and the stance moves one
        // stance width sideways, away from the stuck leg, and half a stance length ahead
        // (a turn toward a waypoint ahead was measured to leave the stuck foot on the
        // same tile: the heading lookahead limits the turn to ~23 deg).
        let ahead = u * (0.5 * length) - left * (side * width);
        let waypoint_W = Vector3::new(centre.x + ahead.x, centre.y + ahead.y, centre.z);
        if self
            .plugin
            .planner_mut()
            .hold_heading(Some(u.y.atan2(u.x)))
            .is_err()
        {
            return false;
        }
        self.detour_W = Some(waypoint_W);
        self.push(Event::Detour { leg, waypoint_W });
        self.detours_in_row += 1;
        self.steps_without_progress = 0;
        true
    }

    /// Ends a detour: no waypoint, the planner's heading released.
    fn end_detour(&mut self) {
        self.detour_W = None;
        // Releasing cannot fail (only a non-finite yaw is refused).
        let _ = self.plugin.planner_mut().hold_heading(None);
    }

    fn next_stance(&self, leg: Leg) -> NextStance {
        NextStance {
            feet: stance_contacts(&self.model, &self.data, &self.legs, Some(leg)),
            p_WCom: *self.data.com(),
            mass_kg: self.model.total_mass(),
            com_margin_m: self.settings.gait.com_margin_m,
            foot_radius_m: self.model.leg(leg).foot_radius.unwrap_or(0.0),
        }
    }

    fn record(&mut self, record: FootholdRecord) {
        if record.decision == FootholdDecision::Rejected {
            self.last_rejected_leg = Some(record.leg);
        }
        self.push(Event::FootholdDecided(record));
    }

    fn swing_to(
        &mut self,
        leg: Leg,
        to_W: Vector3<f64>,
        clearance_m: f64,
        time_s: f64,
        next: AfterSwing,
    ) -> Result<()> {
        let from = *self.data.foot_position(leg);
        let traj = SwingTrajectory::new(
            from,
            to_W,
            clearance_m,
            self.settings.gait.swing_speed_mps,
            time_s,
        )?;
        self.phase = Phase::Swing { traj, next };
        Ok(())
    }

    /// Swings `leg` to `above_W` (world, m, over where its foot is to stand) and lands it
    /// there for `purpose`, its landing checked against `expected` (a point of the
    /// foothold's plane, world, m; `None`: no check). A landing that is pressed lands
    /// first at the far end of the stance's roll path ([`HapticCrawl::roll_ahead`], the
    /// step's heading `yaw_rad`) and is pressed there along the roll and against it, then
    /// steps back ([`HapticCrawl::step_back`]): the presses there test the ground the stance will roll
    /// onto, which the landing where the foot stands does not reach.
    #[allow(clippy::too_many_arguments)]
    fn swing_to_land(
        &mut self,
        leg: Leg,
        purpose: Landing,
        above_W: Vector3<f64>,
        expected: Option<Vector3<f64>>,
        clearance_m: f64,
        yaw_rad: f64,
        t: f64,
    ) -> Result<()> {
        let ahead = self.roll_ahead(leg, &purpose, yaw_rad);
        self.swing_to(
            leg,
            above_W + ahead.unwrap_or_else(Vector3::zeros),
            clearance_m,
            t,
            AfterSwing::Land(purpose, expected, ahead.map(|_| above_W)),
        )
    }

    /// The stance roll of `leg` the crawl lands with (heading frame, m): the one measured
    /// over its last whole stance on a landed foothold, or before one was measured the
    /// one the gait derives ([`StanceRoll::derived`]).
    pub fn stance_roll(&self, leg: Leg) -> StanceRoll {
        self.measured_stance_roll(leg)
            .unwrap_or_else(|| StanceRoll::derived(self.settings.gait.stance_roll_B[leg.index()]))
    }

    /// `leg`'s contact roll over its last whole stance on a landed foothold; `None`
    /// before its first such stance ended.
    pub fn measured_stance_roll(&self, leg: Leg) -> Option<StanceRoll> {
        self.measured_roll[leg.index()]
    }

    /// Follows each standing leg's roll (the shank's turn since its stance began, `r θ ×
    /// n`: `θ` the shank's rotation vector, `n` the foothold's normal; a noise of
    /// 0.005 rad in the orientation is 0.1 mm of roll on a 0.02 m foot) and ends the
    /// measurement of a leg whose stance ended this tick.
    fn measure_roll(&mut self) {
        let yaw = self.data.base_pose().rotation.euler_angles().2;
        let to_heading = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -yaw);
        for leg in Leg::ALL {
            let i = leg.index();
            let Some(track) = self.roll_track[i].as_mut() else {
                continue;
            };
            if !matches!(self.legs[i], LegCommand::Stance(_)) {
                self.measured_roll[i] = Some(track.roll);
                self.roll_track[i] = None;
                continue;
            }
            let Some(x) = self.data.joint_pose(leg, 2) else {
                continue;
            };
            let radius = self.model.leg(leg).foot_radius.unwrap_or(0.0);
            let d = to_heading * rolled(&track.shank0, &x.rotation, &track.normal, radius);
            track.roll.add([d.x, d.y]);
        }
    }

    /// Where `leg`'s foot centre lands on an explored foothold whose slides were made
    /// with the foot centre at `stand` (world, m): the centre of the leg's stance roll's
    /// path ([`HapticCrawl::stance_roll`], turned by the step's heading `yaw_rad`) behind
    /// it, along the foothold's plane (`cone`'s normal). Over the stance the contact then
    /// rolls about the explored point (about half a roll behind it to half a roll ahead)
    /// instead of from the point to a whole roll ahead: on the compact robot a foot
    /// landed 5.7 mm short of a tile boundary rolled 5.8 mm onto the next tile (mu* 0.337
    /// under an estimate of 0.545; every `[sensors]` value ×3, seed 1002 at 39eab94).
    fn roll_centred(
        &self,
        leg: Leg,
        stand: &Vector3<f64>,
        cone: &FrictionCone,
        yaw_rad: f64,
    ) -> Vector3<f64> {
        let [x, y] = self.stance_roll(leg).centre_B;
        let back = heading_to_world(yaw_rad, -x, -y);
        let n = cone.normal().into_inner();
        stand + (back - n * n.dot(&back))
    }

    /// The duration of a centre-of-mass shift of `distance_m` (horizontal, m), s: the
    /// gait's `com_shift_s`, or longer where the shift's peak acceleration (a smoothstep's,
    /// `6 d / T²`) would ask the stance for more horizontal force than the whole weight
    /// on its weakest cone could give: `T = sqrt(6 d / (g mu_min))`, `mu_min` the smallest
    /// shrunk coefficient of the stance legs' cones (zero for a cone too uncertain to
    /// shrink). At most ten times `com_shift_s`. Measured on the crate's robot (two ice
    /// tiles, seed 9, 1.2 m): a 0.31 m shift in 0.6 s (5.2 m/s² at its start) with RF on
    /// an iced tile (mu estimate 0.083) left the stance 0.11 of the weight short, and the
    /// front foot that had just landed, held at its 1 N floor, was dragged 25 mm.
    fn com_shift_duration(&self, distance_m: f64) -> f64 {
        let base = self.settings.gait.com_shift_s;
        let mu_min = self
            .legs
            .iter()
            .filter_map(|l| match l {
                LegCommand::Stance(cone) => Some(cone.shrunk_mu().unwrap_or(0.0)),
                LegCommand::Swing(_) => None,
            })
            .fold(f64::INFINITY, f64::min);
        let a_max = crate::wbc::model::STANDARD_GRAVITY * mu_min;
        let needed = if a_max > 0.0 {
            (6.0 * distance_m / a_max).sqrt()
        } else {
            f64::INFINITY
        };
        needed.clamp(base, 10.0 * base)
    }

    /// Advances the phase machine; true when another transition should run this tick.
    fn advance(&mut self, state: &RobotState) -> Result<bool> {
        let t = state.time_s;
        match self.phase {
            Phase::Stopped => Ok(false),
            Phase::Settle { t0 } => {
                let t0 = t0.unwrap_or(t);
                if t - t0 >= self.settings.gait.settle_s {
                    self.start_W = Some(state.p_WB);
                    self.phase = Phase::Plan;
                    Ok(true)
                } else {
                    self.phase = Phase::Settle { t0: Some(t0) };
                    Ok(false)
                }
            }
            Phase::Plan => self.plan(state),
            Phase::ComShift {
                t0,
                duration,
                start,
                goal,
                r0,
                r1,
            } => {
                let u = ((t - t0) / duration).clamp(0.0, 1.0);
                let h = u * u * (3.0 - 2.0 * u);
                // The smoothstep's rate and acceleration, 1/s and 1/s² (zero once done).
                let (dh, ddh) = if u < 1.0 {
                    (
                        6.0 * u * (1.0 - u) / duration,
                        6.0 * (1.0 - 2.0 * u) / (duration * duration),
                    )
                } else {
                    (0.0, 0.0)
                };
                let mass = self.model.total_mass();
                if let Some(trunk) = &mut self.trunk {
                    trunk.p_WB = start + (goal - start) * h;
                    trunk.R_WB = r0.slerp(&r1, h);
                    // The motion's velocity and the force of its acceleration as
                    // feed-forward, so that the trunk follows the shift instead of lagging
                    // it by the PD's `kd / kp` times its speed.
                    trunk.v_WB = (goal - start) * dh;
                    trunk.w_WB = (r1 * r0.inverse()).scaled_axis() * dh;
                    let f = (goal - start) * (mass * ddh);
                    trunk.wrench_ff = nalgebra::Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0);
                }
                if u >= 1.0 {
                    let current = self.current_step()?;
                    self.begin_attempt(&current, t)?;
                    Ok(true)
                } else {
                    Ok(false)
                }
            }
            Phase::Swing { traj, next } => {
                let leg = self.current_step()?.leg;
                let (p, v, done) = traj.sample(t);
                let g = &self.settings.gait;
                self.legs[leg.index()] = LegCommand::Swing(SwingCommand::impedance(
                    p,
                    v,
                    g.swing_stiffness_npm,
                    g.swing_damping_nspm,
                ));
                if !done {
                    return Ok(false);
                }
                match next {
                    AfterSwing::Probe(p_star) => {
                        self.probe.set_leg(leg);
                        self.probe.start(p_star, &self.data, t)?;
                        self.last_slides = 0;
                        self.phase = Phase::Probe;
                    }
                    AfterSwing::Land(purpose, expected, stand) => {
                        self.detector.reset();
                        self.landing_observer.set_leg(leg);
                        // The descent starts at the foot's height but under the swing's
                        // aim, not under wherever the foot lags it: the impedance closes
                        // the lag on the way down, and the foot lands where it was sent
                        // (from under the foot, the crate's robot's front feet landed
                        // 2–3 mm behind an explored foothold's aim).
                        let foot = self.data.foot_position(leg);
                        self.phase = Phase::Land {
                            t0: t,
                            start: Vector3::new(p.x, p.y, foot.z),
                            purpose,
                            expected,
                            stand,
                        };
                    }
                }
                Ok(true)
            }
            Phase::Recall { hover, centre } => {
                let leg = self.current_step()?.leg;
                let Some(decision) = self.poll_plugin()? else {
                    return Ok(false);
                };
                match decision {
                    Decision::Reused(cone) | Decision::Accepted(cone) => {
                        let clearance = self.settings.gait.swing_clearance_m;
                        let yaw = self.current_step()?.yaw_rad;
                        self.swing_to_land(
                            leg,
                            Landing::Reused(cone),
                            hover,
                            Some(centre),
                            clearance,
                            yaw,
                            t,
                        )?;
                    }
                    Decision::Rejected(reason) => {
                        let current = self.current_step()?;
                        self.record(FootholdRecord {
                            leg,
                            decision: FootholdDecision::Rejected,
                            reason: Some(reason),
                            position_W: current.foothold_W,
                            cone: None,
                            estimate: None,
                            time_s: t,
                        });
                        self.next_alternative(reason, t)?;
                    }
                }
                Ok(true)
            }
            Phase::Probe => {
                let leg = self.current_step()?.leg;
                let tick = self
                    .probe
                    .tick(&self.model, &self.data, state, &self.legs)?;
                self.output.extra_solves += tick.cap_solves;
                self.legs[leg.index()] = tick.leg_command;
                let explorer = self.probe.explorer();
                let slides = explorer.estimate().slides;
                if slides > self.last_slides {
                    self.last_slides = slides;
                    if let Some(outcome) = explorer.last_slide().copied() {
                        self.push(Event::SlideDone { leg, outcome });
                    }
                }
                if !self.probe.explorer().is_done() {
                    return Ok(false);
                }
                let estimate = *self.probe.explorer().estimate();
                let current = self.current_step()?;
                let stance = self.next_stance(leg);
                self.plugin.begin_judge(&current, &estimate, &stance)?;
                self.phase = Phase::Judge { estimate };
                Ok(false)
            }
            Phase::Judge { estimate } => {
                let leg = self.current_step()?.leg;
                let Some(decision) = self.poll_plugin()? else {
                    return Ok(false);
                };
                match decision {
                    Decision::Accepted(cone) | Decision::Reused(cone) => {
                        // The touches and slides leave the foot off the foothold's centre:
                        // step back onto the stand point where the slides were made, behind
                        // it by the centre of the leg's roll path, so that the contact rolls
                        // over it.
                        let stand = estimate
                            .stand_point()
                            .unwrap_or(*self.data.foot_position(leg));
                        let yaw = self.current_step()?.yaw_rad;
                        let centre = self.roll_centred(leg, &stand, &cone, yaw);
                        let above = centre + Vector3::z() * self.settings.gait.recentre_height_m;
                        self.swing_to_land(
                            leg,
                            Landing::Accepted(cone, estimate),
                            above,
                            Some(centre),
                            0.0,
                            yaw,
                            t,
                        )?;
                    }
                    Decision::Rejected(reason) => {
                        let current = self.current_step()?;
                        let position_W = estimate.stand_point().unwrap_or(current.foothold_W);
                        self.record(FootholdRecord {
                            leg,
                            decision: FootholdDecision::Rejected,
                            reason: Some(reason),
                            position_W,
                            cone: None,
                            estimate: Some(estimate),
                            time_s: t,
                        });
                        self.next_alternative(reason, t)?;
                    }
                }
                Ok(true)
            }
            Phase::Press(mut press) => {
                let leg = self.current_step()?.leg;
                let (centre, _) = foot_motion(&self.data, leg, state);
                let rot = self.data.joint_pose(leg, 2).map(|x| x.rotation);
                if press.r_ref.is_none() {
                    press.r_ref = rot;
                }
                let radius = self.model.leg(leg).foot_radius.unwrap_or(0.0);
                let p = match (rot, press.r_ref) {
                    (Some(r), Some(r0)) => centre - rolled(&r0, &r, &press.normal, radius),
                    _ => centre,
                };
                let el = t - press.t0;
                if el < PRESS_WINDOW_S {
                    press.start_sum += p;
                    press.start_n += 1;
                }
                if el >= PRESS_RAMP_S + 0.5 * PRESS_HOLD_S {
                    press.end_sum += p;
                    press.end_n += 1;
                }
                if el >= PRESS_RAMP_S + PRESS_HOLD_S && press.start_n > 0 && press.end_n > 0 {
                    return self.end_press(leg, &press, t);
                }
                // A foot already sliding away ends the press at once: one sample beyond
                // `slid_threshold_m` from the start window's mean.
                if el >= PRESS_WINDOW_S && press.start_n > 0 {
                    let moved = press.moved(&p);
                    if moved > self.slid_threshold_m(press.start_n) {
                        press.end_sum = p;
                        press.end_n = 1;
                        return self.end_press(leg, &press, t);
                    }
                }
                let frac = (0.1 + 0.9 * el / PRESS_RAMP_S).min(1.0);
                self.legs[leg.index()] = LegCommand::Swing(
                    SwingCommand::force_only(press.force_W * frac, true).touching(press.normal),
                );
                self.phase = Phase::Press(press);
                Ok(false)
            }
            Phase::PutDown {
                t0,
                start,
                leg,
                cone,
                resume,
            } => {
                let (_, touched) = self.detect_touch(leg, state)?;
                let g = &self.settings.gait;
                // A put-down races a fall: its target descends at three times the swing's
                // speed (the impedance's force cap then sets the pace). Measured on the
                // compact robot (push of 0.15 of the weight toward the swinging foot, 0.17 m
                // above the ground): at the swing's speed the foot took 0.27 s to land and
                // the robot, tipping meanwhile, fell.
                //
                // The target stops at the landing's depth below the start, and the put-down
                // gives up `settle_s` after it got there: the foot lags its target (by
                // 0.12 m in that fall, when a limit on the target's depth alone gave up with
                // the foot 5 cm above the ground, and the robot fell on three legs).
                let speed = 3.0 * g.swing_speed_mps;
                let descending = speed * (t - t0) < g.max_landing_depth_m;
                let depth = (speed * (t - t0)).min(g.max_landing_depth_m);
                let given_up = t - t0 > g.max_landing_depth_m / speed + g.settle_s;
                if touched || given_up {
                    if touched {
                        self.legs[leg.index()] = LegCommand::Stance(cone);
                        self.push(Event::PutDown { leg, cone });
                    } else {
                        // No ground within the landing depth: the foot holds where it is.
                        self.hold_leg(leg);
                    }
                    if resume {
                        let watch = touched.then(|| {
                            let (p, shank0) = foot_and_shank(&self.data, leg, state);
                            SlideWatch::new(leg, cone, &p, shank0, t)
                        });
                        self.phase = Phase::Steady {
                            t0: t,
                            since: None,
                            watch,
                        };
                    } else {
                        let reason = self.pending_stop.take().unwrap_or(StopReason::Requested);
                        self.hard_stop(reason);
                    }
                    return Ok(false);
                }
                self.legs[leg.index()] = LegCommand::Swing(SwingCommand::impedance(
                    start - Vector3::z() * depth,
                    -Vector3::z() * if descending { speed } else { 0.0 },
                    g.swing_stiffness_npm,
                    g.swing_damping_nspm,
                ));
                Ok(false)
            }
            Phase::Steady {
                t0,
                since,
                mut watch,
            } => {
                if let Some(w) = watch.as_mut() {
                    self.watch_put_down(w, state, t);
                }
                // The velocity error low-passed as for the abort (`check_margin`): one
                // sample's carries the sensor noise (at three times the default noise,
                // 0.03 m/s per axis, its norm is above 0.05 m/s in about half the samples,
                // and no put-down was ever steady for `settle_s`: every push that aborted
                // a step stopped the walk, `StanceUnheld`).
                let steady = !self.margin_lost && self.v_err_ema.norm() < STEADY_SPEED_MPS;
                let since = if steady { since.or(Some(t)) } else { None };
                let settle = self.settings.gait.settle_s;
                match since {
                    Some(s0) if t - s0 >= settle => {
                        let current = self.current_step()?;
                        self.push(Event::StepResumed { leg: current.leg });
                        self.begin_attempt(&current, t)?;
                        Ok(true)
                    }
                    _ if t - t0 > 10.0 * settle => {
                        let leg = self.current_step()?.leg;
                        let aborts = self.aborts_in_step;
                        self.stop_with(StopReason::StanceUnheld { leg, aborts });
                        Ok(false)
                    }
                    _ => {
                        self.phase = Phase::Steady { t0, since, watch };
                        Ok(false)
                    }
                }
            }
            Phase::Land {
                t0,
                start,
                purpose,
                expected,
                stand,
            } => {
                let leg = self.current_step()?.leg;
                let (p, touched) = self.detect_touch(leg, state)?;
                let g = &self.settings.gait;
                let depth = g.landing_speed_mps * (t - t0);
                if touched {
                    // The foot must have stopped on the foothold's plane: its centre where
                    // the explored patch puts it, within the gait's tolerance.
                    let n = purpose.cone().normal().into_inner();
                    let offset = expected.map(|e| (n.dot(&(p - e)), e));
                    let max = g.max_landing_offset_m;
                    let target = start - Vector3::z() * depth;
                    match offset {
                        // Above the plane while the descent's target has not yet passed
                        // below it: a contact detected early (the leg's own dynamics can
                        // fool the detector) or a graze; the descent goes on below.
                        Some((d, e)) if d > max && n.dot(&(target - e)) > -max => {
                            self.detector.reset();
                        }
                        Some((d, _)) if d.abs() > max => {
                            let reason = RejectReason::LandedOffPlane { offset_m: d };
                            self.record(FootholdRecord {
                                leg,
                                decision: FootholdDecision::Rejected,
                                reason: Some(reason),
                                position_W: p,
                                cone: Some(*purpose.cone()),
                                estimate: purpose.estimate(),
                                time_s: t,
                            });
                            if matches!(purpose, Landing::Fallback(_) | Landing::Returned(_)) {
                                self.stop_with(StopReason::NoGround { leg });
                                return Ok(false);
                            }
                            self.next_alternative(reason, t)?;
                            return Ok(true);
                        }
                        _ => {
                            if self.presses(&purpose) {
                                let kind = match stand {
                                    Some(stand) => PressKind::Ahead {
                                        reversed: false,
                                        stand,
                                        expected,
                                    },
                                    None => PressKind::First,
                                };
                                self.begin_press(leg, purpose, t, &p, kind)?;
                            } else {
                                self.stand_on(leg, purpose, t);
                            }
                            return Ok(true);
                        }
                    }
                }
                if depth > g.max_landing_depth_m {
                    // No ground where it was expected: the foothold is rejected and the
                    // next shift tried (a failed fallback ends the walk: it was the last).
                    if matches!(purpose, Landing::Fallback(_) | Landing::Returned(_)) {
                        self.stop_with(StopReason::NoGround { leg });
                        return Ok(false);
                    }
                    let position_W = *self.data.foot_position(leg);
                    self.record(FootholdRecord {
                        leg,
                        decision: FootholdDecision::Rejected,
                        reason: Some(RejectReason::NoContact),
                        position_W,
                        cone: None,
                        estimate: purpose.estimate(),
                        time_s: t,
                    });
                    self.next_alternative(RejectReason::NoContact, t)?;
                    return Ok(true);
                }
                self.legs[leg.index()] = LegCommand::Swing(SwingCommand::impedance(
                    start - Vector3::z() * depth,
                    -Vector3::z() * g.landing_speed_mps,
                    g.swing_stiffness_npm,
                    g.swing_damping_nspm,
                ));
                Ok(false)
            }
        }
    }

    /// One tick of the landing detector for `leg`'s descending foot: its centre (world,
    /// m) and whether contact was detected (from the foot's motion and the force its
    /// observer estimates; [`ContactDetector`]).
    fn detect_touch(&mut self, leg: Leg, state: &RobotState) -> Result<(Vector3<f64>, bool)> {
        let (p, v) = foot_motion(&self.data, leg, state);
        self.landing_observer
            .update(&self.model, &self.data, state)?;
        let f = swing_foot_force(
            self.settings.probe.force_estimate,
            &self.landing_observer,
            &self.model,
            &self.data,
            leg,
            state,
            &Vector3::z(),
        );
        let touched = self.detector.update(&p, &v, &f, &Vector3::z())?.is_some();
        Ok((p, touched))
    }

    /// One poll of the plugin's pending judgement, counting the SOCPs it solved.
    fn poll_plugin(&mut self) -> Result<Option<Decision>> {
        let before = self.plugin.pending_solves().unwrap_or(0);
        let decision = self.plugin.poll(self.settings.judge_solves_per_tick)?;
        let after = self.plugin.pending_solves().unwrap_or(0);
        // The bound of solves left drops by what this poll solved (an early verdict drops
        // it further: then at least one was solved when any was left).
        let solved = before
            .saturating_sub(after)
            .min(self.settings.judge_solves_per_tick);
        self.output.extra_solves += solved.max(u32::from(before > 0));
        Ok(decision)
    }

    fn current_step(&self) -> Result<PlannedStep> {
        self.step
            .as_ref()
            .map(|s| s.current)
            .ok_or(LocomotionError::Internal {
                what: "no step in progress",
            })
    }

    fn plan(&mut self, state: &RobotState) -> Result<bool> {
        let (progress, total) = self.progress(&state.p_WB);
        if progress >= total {
            self.stop_with(StopReason::ReachedGoal);
            return Ok(false);
        }
        if self.steps_without_progress >= self.settings.gait.max_steps_without_progress {
            // Stuck in place: detour away from the leg that was rejected last, if any.
            let stuck = self.last_rejected_leg;
            if !stuck.is_some_and(|leg| self.start_detour(leg)) {
                self.stop_with(StopReason::NoProgress {
                    steps: self.steps_without_progress,
                });
                return Ok(false);
            }
        }
        let feet_W = self.feet();
        // A detour's waypoint is passed once the feet's centre is level with it along the
        // walk (or the planner calls it reached); then the walk heads for the goal again.
        if let Some(w) = self.detour_W {
            let centre = feet_centre(&feet_W);
            if self.progress(&centre).0 >= self.progress(&w).0 {
                self.end_detour();
            }
        }
        let mut planned =
            self.plugin
                .next_step(state, &feet_W, &self.detour_W.unwrap_or(self.goal_W));
        if matches!(planned, Ok(None)) && self.detour_W.is_some() {
            self.end_detour();
            planned = self.plugin.next_step(state, &feet_W, &self.goal_W);
        }
        let step = match planned {
            Ok(Some(step)) => step,
            Ok(None) => {
                self.stop_with(StopReason::ReachedGoal);
                return Ok(false);
            }
            Err(e) => {
                self.stop_with(StopReason::Planner(e));
                return Ok(false);
            }
        };
        // The centre of mass over the three feet other than the step's leg (as little as
        // the margin requires, from the feet's centre), the trunk at its height over them,
        // lowered where a foot would be out of the legs' reach (`REACH_FRACTION`).
        let feet = self.feet();
        let mut tri = [Vector2::zeros(); 3];
        for (slot, l) in tri
            .iter_mut()
            .zip(Leg::ALL.iter().filter(|&&l| l != step.leg))
        {
            *slot = feet[l.index()].xy();
        }
        let centre = feet_centre(&feet);
        let margin = self.settings.gait.com_margin_m;
        // The margin plus the room that lets each support foot carry the smallest normal
        // force its cone's force-error room needs; where the triangle is too small for
        // both, the gait's margin alone (the controller then keeps the force floor it
        // can, as before the room existed).
        let floor = self.force_floor_margin(step.leg, &tri);
        let target = match support_point(&tri, &centre.xy(), margin + floor)
            .or_else(|_| support_point(&tri, &centre.xy(), margin))
        {
            Ok(p) => p,
            Err(e) => {
                self.stop_with(StopReason::Planner(e));
                return Ok(false);
            }
        };
        let com = *self.data.com();
        let trunk = self
            .trunk
            .unwrap_or(TrunkTarget::hold(state.p_WB, state.R_WB));
        let r1 = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), step.yaw_rad);
        let goal_xy = Vector2::new(
            state.p_WB.x + target.x - com.x,
            state.p_WB.y + target.y - com.y,
        );
        let height = (centre.z + self.settings.gait.body_height_m)
            .min(self.reachable_height(&goal_xy, &r1, &feet));
        let goal = Vector3::new(goal_xy.x, goal_xy.y, height);
        let duration = self.com_shift_duration((goal - trunk.p_WB).xy().norm());
        self.phase = Phase::ComShift {
            t0: state.time_s,
            duration,
            start: trunk.p_WB,
            goal,
            r0: trunk.R_WB,
            r1,
        };
        let origin = match self.legs[step.leg.index()] {
            LegCommand::Stance(cone) => Some((*self.data.foot_position(step.leg), cone)),
            LegCommand::Swing(_) => None,
        };
        self.step = Some(StepState {
            step,
            current: step,
            attempt: 0,
            candidates: ArrayVec::new(),
            origin,
        });
        Ok(false)
    }

    /// Starts trying `step`'s foothold: swing above it (fixed cone), recall it, or swing
    /// above it to explore.
    fn begin_attempt(&mut self, step: &PlannedStep, t: f64) -> Result<()> {
        let leg = step.leg;
        let top = self
            .feet()
            .iter()
            .map(|f| f.z)
            .fold(f64::NEG_INFINITY, f64::max);
        let g = &self.settings.gait;
        let search_z = top.max(step.foothold_W.z) + g.search_height_m;
        let hover = Vector3::new(step.foothold_W.x, step.foothold_W.y, search_z);
        let clearance = g.swing_clearance_m;
        if let Some(mu) = self.settings.fixed_cone_mu {
            let cone = FrictionCone::new(Vector3::z(), mu, 0.0)?;
            return self.swing_to_land(
                leg,
                Landing::Fixed(cone),
                hover,
                None,
                clearance,
                step.yaw_rad,
                t,
            );
        }
        let stance = self.next_stance(leg);
        if self.plugin.begin_recall(step, &stance)? {
            // The foot lands at the planned foothold, within the reuse radius of where the
            // recalled one was explored; its landing is checked against that one's plane.
            let centre = self
                .plugin
                .nearest_known(&step.foothold_W)
                .map_or(step.foothold_W, |k| k.centre_W);
            self.phase = Phase::Recall { hover, centre };
            return Ok(());
        }
        let p_star = hover - Vector3::z() * self.settings.explorer.pattern.hover_height_m;
        self.swing_to(leg, hover, clearance, t, AfterSwing::Probe(p_star))
    }

    /// After a rejection: the next shift, else the fallback, else give up.
    fn next_alternative(&mut self, reason: RejectReason, t: f64) -> Result<()> {
        let Some(st) = self.step.as_mut() else {
            return Err(LocomotionError::Internal {
                what: "no step in progress",
            });
        };
        if let RejectReason::TooSteep { cone, centre_W, .. } = reason {
            // Beyond the capacity the oldest candidates are kept (the list only grows
            // with shifts, bounded by the plugin's max_retries).
            let _ = st.candidates.try_push((centre_W, cone));
        }
        st.attempt += 1;
        let attempt = st.attempt;
        let step = st.step;
        let next = self.plugin.alternative(&step, attempt).or_else(|| {
            let k = attempt.checked_sub(self.plugin.settings().max_retries + 1)?;
            self.known_alternative(&step, k as usize, attempt)
        });
        if let Some(next) = next {
            if let Some(st) = self.step.as_mut() {
                st.current = next;
            }
            return self.begin_attempt(&next, t);
        }
        let plugin = self.plugin.settings();
        // The fallback keeps the plugin's margin and half its lateral allowance.
        let slack = plugin.friction_margin_rad + 0.5 * plugin.lateral_force_fraction.atan();
        let fallback = self
            .step
            .as_ref()
            .and_then(|st| best_fallback(&st.candidates, slack));
        match fallback {
            Some((stand, cone)) => {
                let centre = self.roll_centred(step.leg, &stand, &cone, step.yaw_rad);
                let above = centre + Vector3::z() * self.settings.gait.search_height_m;
                let clearance = self.settings.gait.swing_clearance_m;
                self.swing_to_land(
                    step.leg,
                    Landing::Fallback(cone),
                    above,
                    Some(centre),
                    clearance,
                    step.yaw_rad,
                    t,
                )
            }
            None => {
                // A detour: the foot goes back to where it stood, the walk sidesteps.
                let origin = self.step.as_ref().and_then(|st| st.origin);
                if let Some((p, cone)) = origin
                    && self.start_detour(step.leg)
                {
                    return self.return_to(step.leg, p, cone, step.yaw_rad, t);
                }
                let p = *self.data.foot_position(step.leg);
                self.record(FootholdRecord {
                    leg: step.leg,
                    decision: FootholdDecision::GivenUp,
                    reason: None,
                    position_W: p,
                    cone: None,
                    estimate: None,
                    time_s: t,
                });
                let reason = StopReason::NoFoothold {
                    leg: step.leg,
                    shifts: attempt.saturating_sub(1),
                };
                // The foot goes back onto the foothold it stood on, then the walk stops:
                // put down where it is, it would stand on the ground it just rejected.
                if let Some((p, cone)) = origin {
                    self.stop_after_return = Some(reason);
                    return self.return_to(step.leg, p, cone, step.yaw_rad, t);
                }
                self.stop_with(reason);
                Ok(())
            }
        }
    }

    /// Swings `leg` back onto the foothold it stood on before its step (`p`, world, m,
    /// with its `cone`), landed as [`Landing::Returned`] (the step's heading `yaw_rad`).
    fn return_to(
        &mut self,
        leg: Leg,
        p: Vector3<f64>,
        cone: FrictionCone,
        yaw: f64,
        t: f64,
    ) -> Result<()> {
        let above = p + Vector3::z() * self.settings.gait.search_height_m;
        let clearance = self.settings.gait.swing_clearance_m;
        self.swing_to_land(
            leg,
            Landing::Returned(cone),
            above,
            Some(p),
            clearance,
            yaw,
            t,
        )
    }

    /// The `k`-th nearest (0 first) foothold explored and accepted before, by any leg,
    /// that `step`'s leg could stand on instead of the planned foothold (see
    /// [`KnownSearch`]): twice the planner's `shift_m` (the outer ring of shifts) is the
    /// reach, the plugin's reuse radius says where the leg already stands, and two foot
    /// radii keep it off another foot. At most [`MAX_KNOWN_ALTERNATIVES`]; it is recalled
    /// and judged in this stance like any foothold within the reuse radius. `attempt` is
    /// recorded as the step's shift count.
    fn known_alternative(&self, step: &PlannedStep, k: usize, attempt: u32) -> Option<PlannedStep> {
        if k >= MAX_KNOWN_ALTERNATIVES {
            return None;
        }
        let leg = step.leg;
        let mut others = [(Vector3::zeros(), 0.0); 3];
        for (slot, other) in others
            .iter_mut()
            .zip(Leg::ALL.iter().filter(|&&l| l != leg))
        {
            let r = self.model.leg(*other).foot_radius.unwrap_or(0.0);
            *slot = (*self.data.foot_position(*other), 2.0 * r);
        }
        let search = KnownSearch {
            foothold_W: step.foothold_W,
            com_W: step.com_target_W,
            yaw_rad: step.yaw_rad,
            side: self.settings.planner.nominal_feet_B[leg.index()][1].signum(),
            reach_m: 2.0 * self.settings.planner.shift_m,
            here_W: *self.data.foot_position(leg),
            in_place_m: self.plugin.settings().reuse_radius_m,
            others,
        };
        search.nearest(self.plugin.known(), k).map(|c| PlannedStep {
            foothold_W: c,
            shift: attempt,
            ..*step
        })
    }

    /// Starts the press test of `leg`'s foot landed at `p` (centre, world, m) on an
    /// explored foothold. The foot pushes into the foothold with a tangential part of
    /// [`PRESS_CONE_FRACTION`] of its shrunk cone (a force the stance controller may
    /// command there), downhill on a tilted foothold and outward on a flat one: a foot on
    /// an edge whose touches fit a tilted plane, or on ground slipperier than its
    /// estimate (slides that straddled a tile boundary), slides off under it. The normal
    /// part is what the stance can take without the foot (the probe's cap with that tangential part) up to a third of the
    /// weight, the share a foot takes at most in the four-foot stance the landing begins.
    /// A stance that leaves the press less than the touch threshold's force stands the
    /// foot without the test.
    ///
    /// `reversed` starts the second press, whose tangential part points the other way:
    /// a foot on the low side of a step, its sphere resting on the step's corner, holds
    /// when pushed toward the step and rolls off the corner when pushed away from it
    /// (compact robot, every `[sensors]` value ×3, seed 1001 at 59ff50c: RF's stand
    /// point 6.6 mm from a 2.6 mm step, pressed outward into the step; its slides toward
    /// the step all held, its estimate 0.758 on mu* 0.70, and in stance it rolled off the
    /// corner by 4.76 mm). A load of either sign along the axis is one the stance
    /// controller may command, so the foot stands only when it holds both.
    ///
    /// [`PressKind::Ahead`] are the two presses at the far end of the stance's roll path,
    /// where the foot landed first, their tangential parts along the roll and against it.
    /// A sphere foot whose roll carries it over the corner of a step down (a tile that
    /// sank after it was explored, its neighbour not) rests there on the corner, its
    /// contact normal tilted along the roll by `asin(d / r)` (`d` past the edge, `r` the
    /// radius), and a load against the roll slides it off: the crate's robot, sinking 0.2,
    /// seed 0, 3 m at 12507a0, landed 0.1 mm from such a corner (its stand point 4.9 mm
    /// past it), rolled over it, and slid 11.4 mm as the shift unloaded it. A roll that
    /// runs into a step up rests on that step's corner, its normal tilted back, and a
    /// load along the roll slides it off: sinking 0.2, seed 1, 3 m at 377fd28 (one press
    /// ahead, against the roll), LF's far end rested on a riser's corner 5.3 mm above its
    /// plane and held; in stance the sphere rolled 3 mm into the corner and, wedged
    /// between slope and corner, its contact slid 9.6 mm as the shank kept turning. At the
    /// landing where the foot stands either corner is ahead and untested: the height
    /// check and the presses there see a plane.
    fn begin_press(
        &mut self,
        leg: Leg,
        purpose: Landing,
        t: f64,
        p: &Vector3<f64>,
        kind: PressKind,
    ) -> Result<()> {
        let cone = *purpose.cone();
        let normal = cone.normal();
        let n = normal.into_inner();
        let weight = self.controller.model().total_mass() * crate::wbc::model::STANDARD_GRAVITY;
        // The ground's reaction on the foot is `s (n - ratio d)`: `d` the push's direction
        // along the surface, `down_t` the downhill tangent (the tangential part of -z).
        let down_t = -Vector3::z() + n * n.z;
        let tilt_tan = down_t.norm() / n.z.max(1e-9);
        // The tangential part: 0.8 of the shrunk cone, a load the stance controller may
        // command there, so that a foot on ground slipperier than estimated slides now
        // rather than in stance. Downhill where the foothold is tilted by at least half
        // that ratio (the way gravity loads it), else outward from the centre of mass
        // (the way a splayed stance loads its feet).
        let ratio = (PRESS_CONE_FRACTION * cone.shrunk_mu().unwrap_or(0.0)).max(0.0);
        let out = p - self.data.com();
        let out_t = out - n * n.dot(&out);
        let fallback =
            || Unit::new_normalize(surface_frame(normal).matrix().column(0).into_owned());
        let first = if tilt_tan >= 0.5 * ratio {
            Unit::try_new(down_t, 1e-9).unwrap_or_else(fallback)
        } else {
            Unit::try_new(out_t, 1e-9).unwrap_or_else(fallback)
        };
        let dir = match kind {
            PressKind::Ahead {
                stand, reversed, ..
            } => {
                let along = Unit::try_new(along_plane(&n, (p - stand).xy()), 1e-9).unwrap_or(first);
                if reversed { -along } else { along }
            }
            PressKind::First => first,
            PressKind::Reversed => -first,
        };
        let request = PressRequest {
            p_W: *p,
            normal_W: *normal,
            dir_W: dir,
            ratio,
            max_normal_force_n: weight / 3.0,
        };
        let cap = self
            .probe
            .press_cap(&self.model, &self.data, &self.legs, leg, &request);
        self.output.extra_solves += 2;
        let min = self.probe.explorer().settings().detector.force_threshold_n;
        if cap.is_nan() || cap < min {
            return self.after_presses(leg, purpose, t, kind);
        }
        self.phase = Phase::Press(Press {
            t0: t,
            purpose,
            normal: n,
            force_W: -(n - dir.into_inner() * ratio) * cap,
            kind,
            force_n: cap,
            r_ref: None,
            start_sum: Vector3::zeros(),
            start_n: 0,
            end_sum: Vector3::zeros(),
            end_n: 0,
        });
        Ok(())
    }

    /// Ends a press: when the foot's contact point's mean position moved along the
    /// surface by at most `max(2 slip_displacement_m, (slip_noise_z + 1) σ)` (the
    /// explorer's slide settings, σ the measured position noise of the two windows'
    /// means), the first press is followed by the reversed one and the reversed one by
    /// standing; else the foothold is rejected ([`RejectReason::SlidUnderLoad`]), the plugin
    /// remembers it so, and the step's next alternative is tried.
    fn end_press(&mut self, leg: Leg, press: &Press, t: f64) -> Result<bool> {
        let a = press.start_mean();
        let displacement_m = press.moved(&(press.end_sum / f64::from(press.end_n)));
        let sigma = self.press_sigma(press.start_n, press.end_n);
        let s = &self.probe.explorer().settings().slide;
        // One standard deviation and twice the slip displacement more than a slide's
        // threshold: the displacements of still feet under the press have a heavier tail
        // than the noise alone (measured over 104 presses on flat footholds of two 1.5 m
        // walks, both robots: 7 beyond 0.7 of the slide's 3 σ threshold, where the noise
        // gives 3.7, and one beyond it), while a foot off an edge moves millimetres.
        let threshold = (2.0 * s.slip_displacement_m).max((s.slip_noise_z + 1.0) * sigma);
        let reversed = matches!(
            press.kind,
            PressKind::Reversed | PressKind::Ahead { reversed: true, .. }
        );
        let ahead = matches!(press.kind, PressKind::Ahead { .. });
        self.push(Event::Pressed {
            leg,
            reversed,
            ahead,
            force_n: press.force_n,
            displacement_m,
            threshold_m: threshold,
        });
        if displacement_m <= threshold {
            match press.kind.reversed() {
                Some(kind) => {
                    let p = *self.data.foot_position(leg);
                    self.begin_press(leg, press.purpose, t, &p, kind)?;
                }
                None => self.after_presses(leg, press.purpose, t, press.kind)?,
            }
            return Ok(true);
        }
        let reason = RejectReason::SlidUnderLoad {
            displacement_m,
            force_n: press.force_n,
            threshold_m: threshold,
            reversed,
            ahead,
        };
        let position_W = *self.data.foot_position(leg);
        self.record(FootholdRecord {
            leg,
            decision: FootholdDecision::Rejected,
            reason: Some(reason),
            position_W,
            cone: Some(*press.purpose.cone()),
            estimate: press.purpose.estimate(),
            time_s: t,
        });
        let centre = press
            .purpose
            .estimate()
            .and_then(|e| e.contact_centre())
            .unwrap_or(a);
        self.plugin.overrule(&centre, reason);
        self.next_alternative(reason, t)?;
        Ok(true)
    }

    /// What follows the last press of `kind`'s pair (or a press the stance leaves too
    /// little force for): at the roll path's far end the step back, where the foot
    /// stands the stance.
    fn after_presses(&mut self, leg: Leg, purpose: Landing, t: f64, kind: PressKind) -> Result<()> {
        match kind {
            PressKind::Ahead {
                stand, expected, ..
            } => self.step_back(leg, purpose, t, &stand, expected),
            PressKind::First | PressKind::Reversed => {
                self.stand_on(leg, purpose, t);
                Ok(())
            }
        }
    }

    /// Steps `leg`'s foot, landed at the far end of its roll path, back to where it
    /// stands, under the aim `stand` (world, m; its height is not used): over the
    /// foothold's plane (`purpose`'s cone) by the gait's `recentre_height_m`, and down
    /// again, its landing checked against `expected` (a point of the plane, world, m;
    /// `None`: no check) and pressed there as any landing.
    fn step_back(
        &mut self,
        leg: Leg,
        purpose: Landing,
        t: f64,
        stand: &Vector3<f64>,
        expected: Option<Vector3<f64>>,
    ) -> Result<()> {
        let foot = *self.data.foot_position(leg);
        let n = purpose.cone().normal().into_inner();
        let above = foot
            + along_plane(&n, (stand - foot).xy())
            + Vector3::z() * self.settings.gait.recentre_height_m;
        self.swing_to(
            leg,
            above,
            0.0,
            t,
            AfterSwing::Land(purpose, expected, None),
        )
    }

    /// Whether a landing for `purpose` is pressed before the foot stands
    /// ([`super::settings::GaitSettings::landing_press`]).
    fn presses(&self, purpose: &Landing) -> bool {
        match self.settings.gait.landing_press {
            LandingPress::Off => false,
            LandingPress::Explored => {
                matches!(purpose, Landing::Accepted(..) | Landing::Reused(_))
            }
            LandingPress::All => true,
        }
    }

    /// Where the far end of `leg`'s roll path lies from where the foot stands (world, m,
    /// along the plane of `purpose`'s cone): the stance roll's horizontal travel
    /// ([`HapticCrawl::stance_roll`], turned by the step's heading `yaw_rad`). `None`
    /// where the landing is not pressed, or the roll is too short to reach a corner the
    /// press could tell from the ground where the foot stands (no more than twice the
    /// explorer's slip displacement).
    fn roll_ahead(&self, leg: Leg, purpose: &Landing, yaw_rad: f64) -> Option<Vector3<f64>> {
        if !self.presses(purpose) {
            return None;
        }
        let [x, y] = self.stance_roll(leg).travel_B;
        let travel = heading_to_world(yaw_rad, x, y);
        let n = purpose.cone().normal().into_inner();
        let along = along_plane(&n, travel.xy());
        let slip_m = self.probe.explorer().settings().slide.slip_displacement_m;
        (along.norm() > 2.0 * slip_m).then_some(along)
    }

    /// The displacement along the surface (m) beyond which a foot that stood still since
    /// a mean of `n` samples of its position is sliding, judged from one sample: twice
    /// the explorer's slip displacement, and at least 6 σ of the difference per axis (a
    /// still foot's two-axis displacement crosses it in exp(-18), ~2e-8, of its
    /// samples).
    fn slid_threshold_m(&self, n: u32) -> f64 {
        self.slide_threshold_for_m(1.0 / f64::from(n.max(1)) + 1.0)
    }

    /// Twice the explorer's slip displacement, and at least 6 σ of a displacement whose
    /// variance per axis is `var` times one foot-position sample's, m.
    fn slide_threshold_for_m(&self, var: f64) -> f64 {
        let explorer = self.probe.explorer();
        let slip_m = explorer.settings().slide.slip_displacement_m;
        (2.0 * slip_m).max(6.0 * explorer.position_noise_m() * var.sqrt())
    }

    /// A put-down foot stands on ground nobody explored, with a cone along a guessed
    /// normal, and is watched for sliding ([`Self::slid_threshold_m`] from where it
    /// stood). While the stance's force margin needs it or the trunk is still driven off
    /// its path (the push, as in [`Self::check_margin`]), a slide turns its cone's normal
    /// at right angles to the slide's chord and it stands on; after that, a foot that slid is
    /// held in place, and it stands again when the margin runs out
    /// ([`Event::PutDownSlid`]). Measured on the crate's robot (all five faults, seed 5):
    /// a foot put down by a probe's abort on an iced tile inclined 0.24 rad, with the
    /// cone along world z (two touches made), carried 85 N after the push and slid
    /// 0.27 m in the 1.6 s until the step resumed. Holding it as soon as the margin
    /// held, with the trunk still driven off, the compact robot's margin ran out again
    /// within 3–20 ms, seven times in 0.2 s.
    fn watch_put_down(&mut self, w: &mut SlideWatch, state: &RobotState, t: f64) {
        let (centre, rot) = foot_and_shank(&self.data, w.leg, state);
        if w.held {
            if self.margin_lost {
                w.restart(&centre, rot, t);
                w.held = false;
                self.legs[w.leg.index()] = LegCommand::Stance(w.cone);
                self.push(Event::PutDown {
                    leg: w.leg,
                    cone: w.cone,
                });
            }
            return;
        }
        let n = w.cone.normal().into_inner();
        let radius = self.model.leg(w.leg).foot_radius.unwrap_or(0.0);
        let p = unrolled(&centre, w.at.shank0, rot, &n, radius);
        w.at.add(&p, t);
        // The same sample, less the roll since the foot first stood.
        let p_origin = unrolled(&centre, w.origin.shank0, rot, &n, radius);
        w.origin.add(&p_origin, t);
        let a = -(-(t - w.t_last).max(0.0) / MARGIN_FILTER_S).exp_m1();
        w.ema += (p - w.ema) * a;
        // The low-pass's variance in units of a sample's (independent samples; exact for
        // uneven ticks and from its first sample on).
        w.ema_var = (1.0 - a) * (1.0 - a) * w.ema_var + a * a;
        w.t_last = t;
        let anchor = w.at.mean();
        // Two tests of the displacement along the surface (a foot that settles or sinks
        // along the normal has not slid): one sample against where it stood (a fast
        // slide, found at once) and, once that is a whole window's mean, the low-passed
        // position against it (a creep, found at a fraction of the one-sample threshold).
        let along = |d: Vector3<f64>| (d - n * n.dot(&d)).norm();
        let tests = [
            Some((p - anchor, self.slid_threshold_m(w.at.n))),
            w.at.complete(t).then(|| {
                let var = 1.0 / f64::from(w.at.n.max(1)) + w.ema_var;
                (w.ema - anchor, self.slide_threshold_for_m(var))
            }),
        ];
        let Some((slide, threshold_m)) =
            tests.into_iter().flatten().find(|(d, th)| along(*d) > *th)
        else {
            return;
        };
        let moved = along(slide);
        let pushed = self.v_err_ema.norm() > STEADY_SPEED_MPS;
        let cone = if !self.margin_lost && !pushed {
            self.hold_leg(w.leg);
            w.held = true;
            None
        } else {
            // Still needed: the ground's plane holds the slide, so its normal is at right
            // angles to it. The nearest such normal to the first cone's: a foot put down
            // with world z on a plane inclined by θ, sliding straight down it, gets the
            // plane's normal exactly (n - (n·d) d = cos θ n_true). The direction is the
            // chord from where the foot first stood to where it is (it lies in the plane
            // however the path bends, and its noise shrinks as the slide grows; turning
            // from each slide's own direction in turn, off by up to 1/6 rad at the
            // one-sample threshold, drifted the normal 0.83 rad from world z within
            // 0.35 s at three times the default noise). A normal more than 45° off world
            // z is not taken: that is no ground a foot stands on (the foot went over an
            // edge).
            let n0 = w.first_normal;
            let chord = p_origin - w.origin.mean();
            let turned = (along(chord) > self.slid_threshold_m(w.origin.n))
                .then(|| chord.try_normalize(1e-12))
                .flatten()
                .and_then(|d| (n0 - d * n0.dot(&d)).try_normalize(1e-9));
            if let Some(c) = turned
                .filter(|m| m.z >= std::f64::consts::FRAC_1_SQRT_2)
                .and_then(|m| FrictionCone::new(m, PUT_DOWN_MU, 0.0).ok())
            {
                w.cone = c;
                self.legs[w.leg.index()] = LegCommand::Stance(c);
            }
            // Measured again from here.
            w.restart(&centre, rot, t);
            Some(w.cone)
        };
        self.push(Event::PutDownSlid {
            leg: w.leg,
            displacement_m: moved,
            threshold_m,
            cone,
        });
    }

    /// The standard deviation of the difference of two means of `n_a` and `n_b` foot
    /// positions, m (per axis), from the explorer's measured position noise.
    fn press_sigma(&self, n_a: u32, n_b: u32) -> f64 {
        self.probe.explorer().position_noise_m()
            * (1.0 / f64::from(n_a) + 1.0 / f64::from(n_b)).sqrt()
    }

    fn stand_on(&mut self, leg: Leg, purpose: Landing, t: f64) {
        let (cone, decision, estimate) = match purpose {
            Landing::Fixed(c) => (c, FootholdDecision::Fixed, None),
            Landing::Reused(c) => (c, FootholdDecision::Reused, None),
            Landing::Accepted(c, e) => (c, FootholdDecision::Accepted, Some(e)),
            Landing::Fallback(c) => (c, FootholdDecision::AcceptedLowMargin, None),
            Landing::Returned(c) => (c, FootholdDecision::Returned, None),
        };
        let p = *self.data.foot_position(leg);
        self.record(FootholdRecord {
            leg,
            decision,
            reason: None,
            position_W: p,
            cone: Some(cone),
            estimate,
            time_s: t,
        });
        self.legs[leg.index()] = LegCommand::Stance(cone);
        self.roll_track[leg.index()] = self.data.joint_pose(leg, 2).map(|x| RollTrack {
            shank0: x.rotation,
            normal: *cone.normal(),
            roll: StanceRoll::default(),
        });
        self.push(Event::StepDone { leg, cone });
        // Progress watchdog: a quarter stride gained toward the goal resets it.
        let state_progress = self.progress(&self.data.base_pose().translation.vector).0;
        if state_progress >= self.best_progress_m + 0.25 * self.settings.gait.stride_m {
            self.best_progress_m = state_progress;
            self.steps_without_progress = 0;
            self.detours_in_row = 0;
        } else {
            self.steps_without_progress += 1;
        }
        self.step = None;
        self.aborts_in_step = 0;
        self.phase = Phase::Plan;
        if let Some(reason) = self.stop_after_return.take() {
            self.hard_stop(reason);
        }
    }

    /// Compares the robot state's applied torques with the layer's last command: a joint
    /// that gave less than commanded by more than [`ACTUATOR_SHORTFALL_FRACTION`] of the
    /// model's limit has shown its actuator's limit. The controller is limited to it (and
    /// the leg's stance force with it: [`Controller::limit_joint_torque`]), and the
    /// limit reported ([`Fault::ActuatorLimited`]) the first time and whenever it shows
    /// 5 % lower again.
    fn check_actuators(&mut self, state: &RobotState) {
        if !self.output.time_s.is_finite() {
            return;
        }
        let model_lim = self.model.effort_limits();
        for leg in Leg::ALL {
            let mut joints = [false; 3];
            for (k, shown) in joints.iter_mut().enumerate() {
                let j = 3 * leg.index() + k;
                let (cmd, got) = (self.output.tau[j], state.tau_applied[j]);
                let short = cmd.abs() - got.abs();
                // A zero reading is no reading (a driver that reports no torques, a
                // state built at rest): only a torque of the command's sign counts.
                if cmd * got <= 0.0 || short <= ACTUATOR_SHORTFALL_FRACTION * model_lim[j] {
                    continue;
                }
                let limit_nm = got.abs();
                if limit_nm < 0.95 * self.actuator_limit_nm[j]
                    && self.controller.limit_joint_torque(j, limit_nm).is_ok()
                {
                    self.actuator_limit_nm[j] = limit_nm;
                    *shown = true;
                }
            }
            if joints.iter().any(|&s| s) {
                let i = 3 * leg.index();
                self.push(Event::Fault(Fault::ActuatorLimited {
                    leg,
                    joints,
                    limit_nm: std::array::from_fn(|k| self.actuator_limit_nm[i + k]),
                    model_limit_nm: std::array::from_fn(|k| model_lim[i + k]),
                }));
            }
        }
    }
}

/// Of the too-steep candidates of one step, the least inclined, with its cone at the
/// lowest coefficient any of them measured (picking the largest of noisy estimates would
/// pick an overestimate), when that cone's shrunk coefficient holds a vertical force with
/// at least `min_slack_rad` to spare.
fn best_fallback(
    candidates: &[(Vector3<f64>, FrictionCone)],
    min_slack_rad: f64,
) -> Option<(Vector3<f64>, FrictionCone)> {
    let mu_floor = candidates
        .iter()
        .map(|c| c.1.mu())
        .fold(f64::INFINITY, f64::min);
    let (centre, cone) = *candidates
        .iter()
        .max_by(|a, b| a.1.normal().z.total_cmp(&b.1.normal().z))?;
    let cone = FrictionCone::new(
        cone.normal().into_inner(),
        mu_floor,
        cone.angle_error_bound(),
    )
    .ok()?;
    let inclination = cone.normal().z.clamp(-1.0, 1.0).acos();
    let shrunk = cone.shrunk_mu().ok()?;
    (shrunk.atan() - inclination >= min_slack_rad).then_some((centre, cone))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::KnownFoothold;

    fn known(x: f64, y: f64, accepted: bool) -> KnownFoothold {
        let cone = FrictionCone::new(Vector3::z(), 0.7, 0.0).unwrap();
        KnownFoothold {
            centre_W: Vector3::new(x, y, 0.0),
            decision: if accepted {
                Decision::Accepted(cone)
            } else {
                Decision::Rejected(RejectReason::NoContact)
            },
        }
    }

    /// A left hind leg planned at (0.5, 0.2), body heading +x with its COM at (0.7, 0),
    /// standing at (0.3, 0.2); another foot at (0.6, 0.25).
    fn search() -> KnownSearch {
        KnownSearch {
            foothold_W: Vector3::new(0.5, 0.2, 0.0),
            com_W: Vector3::new(0.7, 0.0, 0.0),
            yaw_rad: 0.0,
            side: 1.0,
            reach_m: 0.1,
            here_W: Vector3::new(0.3, 0.2, 0.0),
            in_place_m: 0.03,
            others: [
                (Vector3::new(0.6, 0.25, 0.0), 0.04),
                (Vector3::new(1.0, -0.2, 0.0), 0.04),
                (Vector3::new(0.4, -0.2, 0.0), 0.04),
            ],
        }
    }

    /// A swing target above the folded leg's reach is lowered to
    /// `min_foot_below_hip_m` under its hip flexion joint (with no upward speed), and a
    /// target below it is left, on both robots and every leg; the folded distance is the
    /// closed form of the compact robot's in-line thigh and calf at its knee's folding
    /// stop (−2.70 rad).
    #[test]
    fn a_swing_target_above_the_folded_leg_is_lowered_and_a_lower_one_left() {
        for name in ["quadruped.toml", "compact.toml"] {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("assets")
                .join(name);
            let file = crate::locomotion::RobotFile::load(&path).unwrap();
            let model = file.model().unwrap();
            let s = crate::locomotion::LocomotionSettings {
                fixed_cone_mu: Some(0.7),
                ..Default::default()
            }
            .resolve(&model, &file.gait)
            .unwrap();
            let facts = super::super::geometry::RobotFacts::of(&model).unwrap();
            if name == "compact.toml" {
                let l = 0.213_f64;
                let closed = (2.0 * l * l * (1.0 + (-2.70_f64).cos())).sqrt();
                assert!((facts.fold_m - closed).abs() < 1e-9, "{}", facts.fold_m);
            }
            assert!(
                facts.fold_m >= 0.0 && facts.fold_m < facts.extension_m,
                "{name}"
            );
            let cone = FrictionCone::new(Vector3::z(), 0.8, 0.0).unwrap();
            let mut crawl =
                HapticCrawl::new(&model, s.clone(), cone, Vector3::new(3.0, 0.0, 0.0)).unwrap();
            let q = nalgebra::SVector::<f64, 12>::from_column_slice(&s.gait.standing_q);
            let p = Vector3::new(0.0, 0.0, s.gait.body_height_m);
            model
                .update(&mut crawl.data, &p, &UnitQuaternion::identity(), &q)
                .unwrap();
            assert!(crawl.min_foot_below_hip_m > facts.fold_m, "{name}");
            for leg in Leg::ALL {
                let hip = crawl.data.joint_pose(leg, 1).unwrap().translation.vector;
                let foot = *crawl.data.foot_position(leg);
                let high = hip + Vector3::new(0.02, 0.0, 0.01);
                crawl.legs[leg.index()] =
                    LegCommand::Swing(SwingCommand::impedance(high, Vector3::z(), 1500.0, 50.0));
                crawl.guard_swing_targets();
                let LegCommand::Swing(sc) = crawl.legs[leg.index()] else {
                    panic!("{name} {leg:?}: not a swing");
                };
                let top = hip.z - crawl.min_foot_below_hip_m;
                assert!((sc.p_WF_des.z - top).abs() < 1e-12, "{name} {leg:?}");
                assert_eq!(sc.p_WF_des.xy(), high.xy(), "{name} {leg:?}");
                assert!(sc.v_WF_des.z <= 0.0, "{name} {leg:?}");
                crawl.legs[leg.index()] = LegCommand::Swing(SwingCommand::impedance(
                    foot,
                    Vector3::zeros(),
                    1500.0,
                    50.0,
                ));
                crawl.guard_swing_targets();
                let LegCommand::Swing(sc) = crawl.legs[leg.index()] else {
                    panic!("{name} {leg:?}: not a swing");
                };
                assert_eq!(sc.p_WF_des, foot, "{name} {leg:?}");
            }
        }
    }

    #[test]
    fn known_alternatives_are_the_nearest_admissible_footholds_in_order() {
        let list = [
            known(0.58, 0.20, true),  // 8 cm: admissible, second
            known(0.47, 0.18, true),  // 3.6 cm: admissible, first
            known(0.52, 0.21, false), // rejected before
            known(0.62, 0.25, true),  // under the other foot
            known(0.50, -0.05, true), // across the body (lateral < 0)
            known(0.65, 0.20, true),  // beyond the reach
            known(0.40, 0.26, true),  // 11.7 cm: beyond the reach
        ];
        let s = search();
        assert_eq!(s.nearest(&list, 0), Some(Vector3::new(0.47, 0.18, 0.0)));
        assert_eq!(s.nearest(&list, 1), Some(Vector3::new(0.58, 0.20, 0.0)));
        assert_eq!(s.nearest(&list, 2), None);
        // Where the leg already stands is no step.
        let s = KnownSearch {
            here_W: Vector3::new(0.47, 0.19, 0.0),
            ..search()
        };
        assert_eq!(s.nearest(&list, 0), Some(Vector3::new(0.58, 0.20, 0.0)));
        // The side is taken in the heading frame: turned by 180°, left is -y.
        let s = KnownSearch {
            yaw_rad: std::f64::consts::PI,
            ..search()
        };
        assert_eq!(s.nearest(&list, 0), None);
    }
}
