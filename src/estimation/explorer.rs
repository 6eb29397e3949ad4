//! The haptic explorer: one state machine per exploring foot.
//!
//! It touches the ground around a planned foothold, fits the plane, checks the normal
//! criterion (touching more where needed), then slides the foot with a scheduled
//! normal force until the friction criterion stops, and reports a [`FootholdEstimate`].
//! It is stepped at the control rate with a [`FootMeasurement`] and returns a
//! [`FootCommand`]; it owns no clock, does no I/O and allocates nothing per step.

use nalgebra::{Unit, Vector3};
use serde::{Deserialize, Serialize};

use super::cone::FrictionCone;
use super::error::{EstimationError, Result, finite, finite_vec, in_range, positive};
use super::friction::{FrictionEstimator, FrictionStrategy};
use super::normal::NormalCriterion;
use super::plane::{Classification, PlaneFitSettings, fit_plane};
use super::touch::{ContactDetector, ContactDetectorSettings, MAX_TOUCHES, TouchPattern};

/// Settings of the sliding probes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlideSettings {
    /// Length of one slide command, m. Default 0.015.
    pub length_m: f64,
    /// Commanded sliding speed, m/s. Default 0.12.
    pub speed_mps: f64,
    /// Tangential stiffness `K` of the impedance law, N/m. Default 2000.
    pub stiffness_npm: f64,
    /// Tangential damping `D` of the impedance law, N·s/m. Default 150.
    pub damping_nspm: f64,
    /// Largest normal force the foot may press with, N. Default 80.
    pub max_normal_force_n: f64,
    /// Normal force held while settling between slides, N. Default 20.
    pub preload_n: f64,
    /// Time to settle (press with the preload) before each slide, s. Default 0.025.
    pub settle_s: f64,
    /// A slide is "stuck" (`z = 1`) when the mean tangential velocity mismatch over its
    /// second half is at least this fraction of the commanded speed (the foot moved at
    /// under a quarter of it). Default 0.75.
    pub mismatch_fraction: f64,
}

impl Default for SlideSettings {
    fn default() -> Self {
        Self {
            length_m: 0.015,
            speed_mps: 0.12,
            stiffness_npm: 2000.0,
            damping_nspm: 150.0,
            max_normal_force_n: 80.0,
            preload_n: 20.0,
            settle_s: 0.025,
            mismatch_fraction: 0.75,
        }
    }
}

impl SlideSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] or [`EstimationError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        positive("length_m", self.length_m)?;
        positive("speed_mps", self.speed_mps)?;
        positive("stiffness_npm", self.stiffness_npm)?;
        in_range("damping_nspm", self.damping_nspm, 0.0, 1e9, ">= 0")?;
        positive("max_normal_force_n", self.max_normal_force_n)?;
        in_range(
            "preload_n",
            self.preload_n,
            0.0,
            self.max_normal_force_n,
            "[0, max_normal_force_n]",
        )?;
        in_range("settle_s", self.settle_s, 0.0, 10.0, "[0, 10]")?;
        in_range(
            "mismatch_fraction",
            self.mismatch_fraction,
            1e-6,
            1.0,
            "(0, 1]",
        )?;
        Ok(())
    }

    fn duration(&self) -> f64 {
        self.length_m / self.speed_mps
    }
}

/// Settings of the foot's free motions between touches.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionSettings {
    /// Approach speed along the normal guess, m/s. Default 0.25.
    pub approach_speed_mps: f64,
    /// Average speed of the moves between touches, m/s. Default 0.8.
    pub transfer_speed_mps: f64,
    /// Shortest move between touches, s. Default 0.04.
    pub min_transfer_s: f64,
    /// Lift along the normal after a touch before moving on, m. Default 0.01.
    pub retract_m: f64,
    /// The approach gives up this far below `p*` (along the approach), m. Default 0.1.
    pub max_depth_m: f64,
    /// Until three touches give a plane, a move to the next touch clears a surface rising
    /// this steeply toward it, rad: the hover target is raised by the horizontal distance
    /// from the known contacts (from `p*` before the first) times its tangent, so the foot
    /// does not scrape up an unseen slope. Default 0.55 (0 turns it off).
    pub slope_clearance_rad: f64,
    /// The approach descends through that extra clearance at this speed, then at
    /// `approach_speed_mps`, m/s. Default 0.6.
    pub fast_approach_speed_mps: f64,
}

impl Default for MotionSettings {
    fn default() -> Self {
        Self {
            approach_speed_mps: 0.25,
            transfer_speed_mps: 0.8,
            min_transfer_s: 0.04,
            retract_m: 0.01,
            max_depth_m: 0.1,
            slope_clearance_rad: 0.55,
            fast_approach_speed_mps: 0.6,
        }
    }
}

impl MotionSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] or [`EstimationError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        positive("approach_speed_mps", self.approach_speed_mps)?;
        positive("transfer_speed_mps", self.transfer_speed_mps)?;
        positive("min_transfer_s", self.min_transfer_s)?;
        positive("retract_m", self.retract_m)?;
        positive("max_depth_m", self.max_depth_m)?;
        in_range(
            "slope_clearance_rad",
            self.slope_clearance_rad,
            0.0,
            1.4,
            "[0, 1.4] rad",
        )?;
        positive("fast_approach_speed_mps", self.fast_approach_speed_mps)?;
        Ok(())
    }
}

/// Every setting of the explorer.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExplorerSettings {
    /// Where to touch.
    pub pattern: TouchPattern,
    /// How a touchdown is detected.
    pub detector: ContactDetectorSettings,
    /// Plane fit and classification.
    pub plane: PlaneFitSettings,
    /// When the normal is known well enough.
    pub normal_criterion: NormalCriterion,
    /// How the friction coefficient is probed.
    pub friction: FrictionStrategy,
    /// Sliding probes.
    pub slide: SlideSettings,
    /// Free motions.
    pub motion: MotionSettings,
}

impl ExplorerSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// The first validation error of a part.
    pub fn validate(&self) -> Result<()> {
        self.pattern.validate()?;
        self.detector.validate()?;
        self.plane.validate()?;
        self.normal_criterion.validate()?;
        self.friction.validate()?;
        self.slide.validate()?;
        self.motion.validate()?;
        Ok(())
    }
}

/// What the robot measures at the exploring foot each control tick (world frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FootMeasurement {
    /// Time, s (any origin; must increase from step to step).
    pub time_s: f64,
    /// Foot position, m.
    pub position_W: Vector3<f64>,
    /// Foot velocity, m/s.
    pub velocity_W: Vector3<f64>,
    /// Estimated ground reaction force on the foot, N (from the impedance error or the
    /// joint-torque residual; no foot sensor).
    pub force_W: Vector3<f64>,
}

/// How the controller should track a [`FootCommand`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Tracking {
    /// Cartesian impedance to the desired position and velocity plus the feed-forward force.
    Impedance,
    /// The feed-forward force only (the explorer closes its own loop, e.g. while sliding).
    ForceOnly,
}

/// The exploring foot's command (world frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FootCommand {
    /// Desired foot position, m.
    pub position_W: Vector3<f64>,
    /// Desired foot velocity, m/s.
    pub velocity_W: Vector3<f64>,
    /// Feed-forward force the foot applies to the ground, N (the paper's `f_w`; the ground
    /// reaction on the robot is its negative).
    pub force_W: Vector3<f64>,
    /// How to track it.
    pub tracking: Tracking,
}

/// The outcome of one slide, for logs and plots.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlideOutcome {
    /// The tangential/normal force ratio the slide applied.
    pub ratio: f64,
    /// Whether the foot stuck (`z = 1`).
    pub stuck: bool,
    /// Mean tangential velocity mismatch over the slide's second half, m/s.
    pub mean_mismatch_mps: f64,
}

/// Why an exploration ended without a usable estimate of the whole foothold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ExplorationFailure {
    /// An approach went `max_depth_m` below the target without a contact.
    NoContact,
    /// The touches never spanned a plane within `max_touches`.
    Collinear,
}

/// The result of exploring one foothold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FootholdEstimate {
    /// Contact points, world frame, m (the first `touches` entries are valid).
    pub contacts_W: [Vector3<f64>; MAX_TOUCHES],
    /// Touches made.
    pub touches: usize,
    /// Estimated outward normal, world frame (unset without a fit: `+z`).
    pub normal_W: Unit<Vector3<f64>>,
    /// Angle-error bound of the normal at the criterion's probability, rad.
    pub angle_error_bound_rad: f64,
    /// The normal criterion's probability at the end.
    pub normal_probability: f64,
    /// Whether the normal criterion was met (false: `max_touches` ended it).
    pub normal_converged: bool,
    /// Planar, collinear or non-planar.
    pub classification: Classification,
    /// Estimated (conservative) friction coefficient; 0 when no slide was made.
    pub mu: f64,
    /// The friction criterion's probability that the true coefficient is at least `mu`.
    pub mu_confidence: f64,
    /// Whether the friction criterion was met.
    pub mu_converged: bool,
    /// Slides made.
    pub slides: u32,
    /// Time from start to the report, s.
    pub time_used_s: f64,
    /// Why the exploration failed, if it did.
    pub failure: Option<ExplorationFailure>,
}

impl FootholdEstimate {
    /// The contact points.
    pub fn contacts(&self) -> &[Vector3<f64>] {
        &self.contacts_W[..self.touches]
    }

    /// The centre of the contact points (foot centres at the touches), world, m; `None`
    /// before the first touch.
    pub fn contact_centre(&self) -> Option<Vector3<f64>> {
        (self.touches > 0).then(|| {
            self.contacts().iter().fold(Vector3::zeros(), |a, c| a + c) / self.touches as f64
        })
    }

    /// The friction cone of this foothold (normal, `mu`, angle-error bound).
    ///
    /// # Errors
    /// [`EstimationError::WrongPhase`] for a failed or non-planar exploration or one
    /// without slides; otherwise as [`FrictionCone::new`].
    pub fn cone(&self) -> Result<FrictionCone> {
        if self.failure.is_some() || !self.classification.is_planar() || self.slides == 0 {
            return Err(EstimationError::WrongPhase {
                phase: "not a planar, explored foothold",
                action: "build a friction cone",
            });
        }
        FrictionCone::new(
            self.normal_W.into_inner(),
            self.mu,
            self.angle_error_bound_rad,
        )
    }
}

/// A smooth point-to-point move (cubic ease), world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    from_W: Vector3<f64>,
    to_W: Vector3<f64>,
    t0: f64,
    duration: f64,
}

impl Segment {
    fn sample(&self, t: f64) -> (Vector3<f64>, Vector3<f64>, bool) {
        let s = ((t - self.t0) / self.duration).clamp(0.0, 1.0);
        let h = s * s * (3.0 - 2.0 * s);
        let dh = 6.0 * s * (1.0 - s) / self.duration;
        let d = self.to_W - self.from_W;
        (self.from_W + d * h, d * dh, s >= 1.0)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Idle,
    /// Lift, then move above the next target.
    Retract {
        lift: Segment,
        transfer: Segment,
        fast_m: f64,
    },
    /// Descend along `-n` from `start_W` until contact, the first `fast_m` at the fast
    /// approach speed.
    Approach {
        start_W: Vector3<f64>,
        t0: f64,
        fast_m: f64,
    },
    /// Press with the preload before a slide.
    Settle {
        anchor_W: Vector3<f64>,
        t0: f64,
    },
    /// Slide along `dir_W` with ratio `mu_k`.
    Slide {
        anchor_W: Vector3<f64>,
        dir_W: Vector3<f64>,
        t0: f64,
        mismatch_sum: f64,
        samples: u32,
    },
    Done,
}

impl Phase {
    fn kind(&self) -> ExplorerPhase {
        match self {
            Phase::Idle => ExplorerPhase::Idle,
            Phase::Retract { .. } => ExplorerPhase::Retracting,
            Phase::Approach { .. } => ExplorerPhase::Approaching,
            Phase::Settle { .. } => ExplorerPhase::Settling,
            Phase::Slide { .. } => ExplorerPhase::Sliding,
            Phase::Done => ExplorerPhase::Done,
        }
    }
}

/// What the explorer is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ExplorerPhase {
    /// Not started.
    Idle,
    /// Lifting off after a touch and moving to the next touch's start.
    Retracting,
    /// Descending toward the surface until contact.
    Approaching,
    /// Pressing with the preload before a slide.
    Settling,
    /// Sliding with the scheduled force ratio.
    Sliding,
    /// Finished: the estimate is final.
    Done,
}

impl ExplorerPhase {
    /// Lower-case name: `idle`, `retracting`, `approaching`, `settling`, `sliding`, `done`.
    pub const fn name(self) -> &'static str {
        match self {
            ExplorerPhase::Idle => "idle",
            ExplorerPhase::Retracting => "retracting",
            ExplorerPhase::Approaching => "approaching",
            ExplorerPhase::Settling => "settling",
            ExplorerPhase::Sliding => "sliding",
            ExplorerPhase::Done => "done",
        }
    }
}

impl std::fmt::Display for ExplorerPhase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The haptic explorer of one foot.
#[derive(Debug, Clone, PartialEq)]
pub struct Explorer {
    settings: ExplorerSettings,
    detector: ContactDetector,
    friction: FrictionEstimator,
    phase: Phase,
    p_star_W: Vector3<f64>,
    normal_guess_W: Unit<Vector3<f64>>,
    angles: [f64; MAX_TOUCHES],
    report: FootholdEstimate,
    start_time_s: f64,
    last_time_s: f64,
    slide_sign: f64,
    slide_axis_W: Unit<Vector3<f64>>,
    max_normal_force_n: f64,
    last_slide: Option<SlideOutcome>,
    settle_held: bool,
}

impl Explorer {
    /// An idle explorer.
    ///
    /// # Errors
    /// A validation error of the settings.
    pub fn new(settings: ExplorerSettings) -> Result<Self> {
        settings.validate()?;
        Ok(Self {
            settings,
            detector: ContactDetector::new(settings.detector)?,
            friction: FrictionEstimator::new(&settings.friction)?,
            phase: Phase::Idle,
            p_star_W: Vector3::zeros(),
            normal_guess_W: Vector3::z_axis(),
            angles: [0.0; MAX_TOUCHES],
            report: empty_report(),
            start_time_s: 0.0,
            last_time_s: f64::NEG_INFINITY,
            slide_sign: 1.0,
            slide_axis_W: Vector3::x_axis(),
            max_normal_force_n: settings.slide.max_normal_force_n,
            last_slide: None,
            settle_held: false,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &ExplorerSettings {
        &self.settings
    }

    /// The current phase.
    pub fn phase(&self) -> ExplorerPhase {
        self.phase.kind()
    }

    /// Holds the foot settling (pressing with the preload) after its settling time while
    /// `held` is true, so a driver can finish work the next slide needs (the normal-force
    /// cap) before it starts. [`Explorer::start`] releases it.
    pub fn hold_settling(&mut self, held: bool) {
        self.settle_held = held;
    }

    /// Whether the exploration has ended ([`Self::estimate`] is final).
    pub fn is_done(&self) -> bool {
        matches!(self.phase, Phase::Done)
    }

    /// The friction estimator (for its posterior, e.g. in plots).
    pub fn friction(&self) -> &FrictionEstimator {
        &self.friction
    }

    /// The outcome of the most recent slide of this exploration, if any.
    pub fn last_slide(&self) -> Option<&SlideOutcome> {
        self.last_slide.as_ref()
    }

    /// The normal-force cap in force for the slides, N.
    pub fn normal_force_cap(&self) -> f64 {
        self.max_normal_force_n
    }

    /// The estimate so far (final once [`Self::is_done`]).
    pub fn estimate(&self) -> &FootholdEstimate {
        &self.report
    }

    /// Caps the normal force of the slides for the coming steps (e.g. so the stance legs
    /// stay inside their cones), N; at most the configured `max_normal_force_n`.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] for a cap that is not positive (state unchanged).
    pub fn set_normal_force_cap(&mut self, cap_n: f64) -> Result<()> {
        positive("normal force cap", cap_n)?;
        self.max_normal_force_n = cap_n.min(self.settings.slide.max_normal_force_n);
        Ok(())
    }

    /// Starts exploring around the planned foothold `p_star_W` (world, m) from the foot's
    /// current position `foot_W` at `time_s`, with an outward normal guess `normal_guess_W`
    /// (e.g. world up). Any previous exploration is discarded.
    ///
    /// Positions are the foot point's (the sphere's centre for a sphere foot), so `p_star_W`
    /// is where that point would be standing on the foothold, or anywhere above it: the
    /// first move goes to `hover_height_m` above it (plus the slope clearance of
    /// [`MotionSettings::slope_clearance_rad`]) and the approach descends from there.
    ///
    /// # Errors
    /// [`EstimationError::NonFinite`] or [`EstimationError::OutOfRange`] for bad input
    /// (state unchanged).
    pub fn start(
        &mut self,
        p_star_W: Vector3<f64>,
        foot_W: Vector3<f64>,
        normal_guess_W: Vector3<f64>,
        time_s: f64,
    ) -> Result<()> {
        finite_vec("planned foothold", &p_star_W)?;
        finite_vec("foot position", &foot_W)?;
        finite_vec("normal guess", &normal_guess_W)?;
        positive("normal guess length", normal_guess_W.norm())?;
        finite("start time", time_s)?;
        self.friction.reset();
        self.detector.reset();
        self.p_star_W = p_star_W;
        self.normal_guess_W = Unit::new_normalize(normal_guess_W);
        self.report = empty_report();
        self.report.normal_W = self.normal_guess_W;
        self.start_time_s = time_s;
        self.last_time_s = f64::NEG_INFINITY;
        self.slide_sign = 1.0;
        self.max_normal_force_n = self.settings.slide.max_normal_force_n;
        self.settle_held = false;
        self.last_slide = None;
        let angle = self.settings.pattern.initial_angle(0);
        self.begin_transfer(foot_W, angle, time_s);
        Ok(())
    }

    /// One control tick: takes the measurement and returns the foot command.
    ///
    /// # Errors
    /// [`EstimationError::NonFinite`] for a bad measurement,
    /// [`EstimationError::TimeNotIncreasing`] for a time not after the previous one,
    /// [`EstimationError::WrongPhase`] when idle. The state is unchanged on error.
    pub fn step(&mut self, m: &FootMeasurement) -> Result<FootCommand> {
        finite("measurement time", m.time_s)?;
        finite_vec("foot position", &m.position_W)?;
        finite_vec("foot velocity", &m.velocity_W)?;
        finite_vec("foot force", &m.force_W)?;
        if matches!(self.phase, Phase::Idle) {
            return Err(EstimationError::WrongPhase {
                phase: "idle",
                action: "step",
            });
        }
        if m.time_s <= self.last_time_s {
            return Err(EstimationError::TimeNotIncreasing {
                time_s: m.time_s,
                previous_s: self.last_time_s,
            });
        }
        self.last_time_s = m.time_s;
        let t = m.time_s;
        let n = self.normal_guess_W.into_inner();
        match self.phase {
            Phase::Idle | Phase::Done => Ok(hold(m.position_W)),
            Phase::Retract {
                lift,
                transfer,
                fast_m,
            } => {
                let (p, v, lift_done) = lift.sample(t);
                if !lift_done {
                    return Ok(impedance(p, v));
                }
                let (p, v, done) = transfer.sample(t);
                if done {
                    self.phase = Phase::Approach {
                        start_W: transfer.to_W,
                        t0: t,
                        fast_m,
                    };
                    self.detector.reset();
                }
                Ok(impedance(p, v))
            }
            Phase::Approach {
                start_W,
                t0,
                fast_m,
            } => {
                // The detector only errs on non-finite input, checked above.
                let contact = self
                    .detector
                    .update(&m.position_W, &m.velocity_W, &m.force_W, &n)?;
                if let Some(c) = contact {
                    return Ok(self.on_contact(c, t));
                }
                let motion = self.settings.motion;
                let t_fast = fast_m / motion.fast_approach_speed_mps;
                let (depth, speed) = if t - t0 < t_fast {
                    (
                        motion.fast_approach_speed_mps * (t - t0),
                        motion.fast_approach_speed_mps,
                    )
                } else {
                    (
                        fast_m + motion.approach_speed_mps * (t - t0 - t_fast),
                        motion.approach_speed_mps,
                    )
                };
                let travel_limit =
                    self.settings.pattern.hover_height_m.max(0.0) + motion.max_depth_m + fast_m;
                if depth > travel_limit {
                    self.finish(t, Some(ExplorationFailure::NoContact));
                    return Ok(hold(m.position_W));
                }
                Ok(impedance(start_W - n * depth, -n * speed))
            }
            Phase::Settle { anchor_W, t0 } => {
                if !self.settle_held && t - t0 >= self.settings.slide.settle_s {
                    let dir = self.slide_direction();
                    self.phase = Phase::Slide {
                        anchor_W: m.position_W,
                        dir_W: dir,
                        t0: t,
                        mismatch_sum: 0.0,
                        samples: 0,
                    };
                }
                Ok(FootCommand {
                    position_W: anchor_W,
                    velocity_W: Vector3::zeros(),
                    force_W: -n * self.settings.slide.preload_n,
                    tracking: Tracking::ForceOnly,
                })
            }
            Phase::Slide {
                anchor_W,
                dir_W,
                t0,
                mismatch_sum,
                samples,
            } => self.slide_step(m, anchor_W, dir_W, t0, mismatch_sum, samples),
        }
    }

    fn slide_step(
        &mut self,
        m: &FootMeasurement,
        anchor_W: Vector3<f64>,
        dir_W: Vector3<f64>,
        t0: f64,
        mut mismatch_sum: f64,
        mut samples: u32,
    ) -> Result<FootCommand> {
        let s = self.settings.slide;
        let n = self.normal_guess_W.into_inner();
        let t = m.time_s;
        let tau = (t - t0).min(s.duration());
        let p_des = anchor_W + dir_W * (s.speed_mps * tau);
        let v_des = dir_W * s.speed_mps;
        let project = |x: Vector3<f64>| x - n * n.dot(&x);
        // Slip is judged on the second half of the slide.
        if t - t0 >= 0.5 * s.duration() {
            mismatch_sum += project(v_des - m.velocity_W).norm();
            samples += 1;
        }
        if t - t0 >= s.duration() && samples > 0 {
            let mean_mismatch = mismatch_sum / samples as f64;
            let stuck = mean_mismatch >= s.mismatch_fraction * s.speed_mps;
            let ratio = self.friction.next_ratio();
            self.friction.observe(stuck)?;
            self.last_slide = Some(SlideOutcome {
                ratio,
                stuck,
                mean_mismatch_mps: mean_mismatch,
            });
            self.report.slides = self.friction.slides();
            self.slide_sign = -self.slide_sign;
            if self.friction.is_done() {
                self.finish(t, None);
                return Ok(hold(m.position_W));
            }
            self.phase = Phase::Settle {
                anchor_W: m.position_W,
                t0: t,
            };
            return Ok(FootCommand {
                position_W: m.position_W,
                velocity_W: Vector3::zeros(),
                force_W: -n * s.preload_n,
                tracking: Tracking::ForceOnly,
            });
        }
        self.phase = Phase::Slide {
            anchor_W,
            dir_W,
            t0,
            mismatch_sum,
            samples,
        };
        let mu_k = self.friction.next_ratio();
        // f_t = (I - n nᵀ)[K p~ + D ṗ~]; the normal part presses with ||f_t|| / mu_k.
        let mut f_t = project(
            s.stiffness_npm * (p_des - m.position_W) + s.damping_nspm * v_des
                - s.damping_nspm * m.velocity_W,
        );
        let mut f_n = f_t.norm() / mu_k;
        if f_n > self.max_normal_force_n {
            // Cap the normal force and scale the tangential one: the ratio stays mu_k.
            f_t *= self.max_normal_force_n / f_n;
            f_n = self.max_normal_force_n;
        }
        Ok(FootCommand {
            position_W: p_des,
            velocity_W: v_des,
            force_W: f_t - n * f_n,
            tracking: Tracking::ForceOnly,
        })
    }

    /// The next slide's direction: along the in-plane principal axis of the touches,
    /// alternating sign, so the foot stays over the touched patch.
    fn slide_direction(&self) -> Vector3<f64> {
        self.slide_axis_W.into_inner() * self.slide_sign
    }

    fn on_contact(&mut self, c: Vector3<f64>, t: f64) -> FootCommand {
        let k = self.report.touches;
        self.report.contacts_W[k] = c;
        self.report.touches = k + 1;
        let pattern = self.settings.pattern;
        let touches = self.report.touches;
        if touches < pattern.initial_touches {
            let angle = pattern.initial_angle(touches);
            self.begin_transfer(c, angle, t);
            return hold(c);
        }
        let contacts = &self.report.contacts_W[..touches];
        match fit_plane(contacts, &Vector3::z(), &self.settings.plane) {
            Ok(fit) => {
                self.report.classification = fit.classification;
                self.report.normal_W = fit.normal_W;
                let conf = self.settings.normal_criterion.evaluate(
                    &fit,
                    contacts,
                    self.settings.plane.contact_noise_sigma_m,
                );
                if let Ok(conf) = conf {
                    self.report.normal_probability = conf.probability;
                    self.report.normal_converged = conf.satisfied;
                    self.report.angle_error_bound_rad = conf.angle_error_bound_rad;
                }
                if !fit.classification.is_planar() {
                    self.finish(t, None);
                    return hold(c);
                }
                self.normal_guess_W = fit.normal_W;
                if self.report.normal_converged || touches >= pattern.max_touches {
                    self.slide_axis_W = fit.in_plane_axes_W[0];
                    self.phase = Phase::Settle { anchor_W: c, t0: t };
                    return hold(c);
                }
            }
            Err(e) => {
                // Collinear or duplicate touches: touch again where the set is missing.
                let spread_ratio = match e {
                    EstimationError::Collinear { spread_ratio, .. } => spread_ratio,
                    _ => 0.0,
                };
                self.report.classification = Classification::Collinear {
                    spread_ratio,
                    min_ratio: self.settings.plane.min_spread_ratio,
                };
                if touches >= pattern.max_touches {
                    self.finish(t, Some(ExplorationFailure::Collinear));
                    return hold(c);
                }
            }
        }
        let angle = pattern.missing_angle(&self.angles[..touches]);
        self.begin_transfer(c, angle, t);
        hold(c)
    }

    fn begin_transfer(&mut self, from_W: Vector3<f64>, angle: f64, t: f64) {
        let k = self.report.touches;
        self.angles[k] = angle;
        let n = self.normal_guess_W.into_inner();
        let motion = self.settings.motion;
        let lifted = from_W + n * motion.retract_m;
        let lift = Segment {
            from_W,
            to_W: lifted,
            t0: t,
            duration: (motion.retract_m / motion.transfer_speed_mps).max(motion.min_transfer_s),
        };
        let mut target = self.settings.pattern.target(&self.p_star_W, angle);
        // Horizontal distance from what is known of the ground (p* before the first
        // touch, then the contacts' centroid) while no plane is known; 0 once one is.
        let mut unknown_run = (target.xy() - self.p_star_W.xy()).norm();
        if k > 0 {
            // Hover above the surface the touches so far predict, not above p*: shorter
            // approaches. The plane through the contacts once there are three (it needs no
            // criterion), before that the plane through their centroid normal to the guess.
            let contacts = &self.report.contacts_W[..k];
            let (centroid, normal) = match fit_plane(contacts, &Vector3::z(), &self.settings.plane)
            {
                Ok(fit) => {
                    unknown_run = 0.0;
                    (fit.centroid_W, fit.normal_W.into_inner())
                }
                Err(_) => {
                    let centroid = contacts.iter().fold(Vector3::zeros(), |a, c| a + c) / k as f64;
                    unknown_run = (target.xy() - centroid.xy()).norm();
                    (centroid, n)
                }
            };
            let nz = normal.z.max(0.2);
            let dz =
                -(normal.x * (target.x - centroid.x) + normal.y * (target.y - centroid.y)) / nz;
            target.z = centroid.z + dz + self.settings.pattern.hover_height_m;
        }
        let fast_m = unknown_run * motion.slope_clearance_rad.tan();
        target.z += fast_m;
        let transfer = Segment {
            from_W: lifted,
            to_W: target,
            t0: t + lift.duration,
            duration: ((target - lifted).norm() * 1.5 / motion.transfer_speed_mps)
                .max(motion.min_transfer_s),
        };
        self.phase = Phase::Retract {
            lift,
            transfer,
            fast_m,
        };
    }

    fn finish(&mut self, t: f64, failure: Option<ExplorationFailure>) {
        if self.friction.slides() > 0 {
            let f = self.friction.estimate();
            self.report.mu = f.mu;
            self.report.mu_confidence = f.confidence;
            self.report.mu_converged = f.converged;
        }
        self.report.failure = failure;
        self.report.time_used_s = t - self.start_time_s;
        self.phase = Phase::Done;
    }
}

fn impedance(p: Vector3<f64>, v: Vector3<f64>) -> FootCommand {
    FootCommand {
        position_W: p,
        velocity_W: v,
        force_W: Vector3::zeros(),
        tracking: Tracking::Impedance,
    }
}

fn hold(p: Vector3<f64>) -> FootCommand {
    impedance(p, Vector3::zeros())
}

fn empty_report() -> FootholdEstimate {
    FootholdEstimate {
        contacts_W: [Vector3::zeros(); MAX_TOUCHES],
        touches: 0,
        normal_W: Vector3::z_axis(),
        angle_error_bound_rad: std::f64::consts::FRAC_PI_2 - 1e-9,
        normal_probability: 0.0,
        normal_converged: false,
        classification: Classification::Collinear {
            spread_ratio: 0.0,
            min_ratio: 0.0,
        },
        mu: 0.0,
        mu_confidence: 0.0,
        mu_converged: false,
        slides: 0,
        time_used_s: 0.0,
        failure: None,
    }
}
