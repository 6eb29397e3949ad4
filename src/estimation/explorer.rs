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
use super::friction::{FrictionEstimator, FrictionStrategy, SlideLikelihood};
use super::normal::NormalCriterion;
use super::plane::{Classification, PlaneFitSettings, fit_plane};
use super::touch::{
    CONTACT_ERROR_Z, ContactDetector, ContactDetectorSettings, MAX_CONTACT_WINDOW, MAX_TOUCHES,
    TouchPattern,
};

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
    /// Time to settle (press with the preload) before each slide, s: its second half,
    /// with the foot still, gives the slide's start position. Default 0.025.
    pub settle_s: f64,
    /// Smallest displacement along the slide that reads as a slip, m: what a stuck foot
    /// may give (contact and sole compliance) without sliding. Default 0.5e-3.
    pub slip_displacement_m: f64,
    /// The slip threshold in standard deviations of the measured displacement's noise
    /// (when that is larger than `slip_displacement_m`): 3 calls a still foot slipped in
    /// 0.13 % of slides. Default 3.
    pub slip_noise_z: f64,
    /// The foot's effective mass along a slide, kg, used to turn the slip threshold into
    /// the creep fraction of the friction likelihood when the driver does not set it per
    /// slide ([`Explorer::set_slide_effective_mass`]). Default 1.5.
    pub effective_mass_kg: f64,
    /// A slide is lengthened in time (the same length at a lower speed) until the excess
    /// of the ratio over `mu*` that it cannot tell from a stick (its creep fraction, from
    /// the measured noise, the threshold and the creep model) is at most this, or it
    /// reaches `max_duration_factor` times `length_m / speed_mps`. Default 0.01.
    pub max_creep_fraction: f64,
    /// The longest slide, as a multiple of `length_m / speed_mps`, in [1, 20]. Default 4.
    pub max_duration_factor: f64,
    /// Standard deviation of the tangential force the ground sees against the commanded
    /// one, N: it blurs the slip edge by `force_sigma_n / largest tangential force` (relative),
    /// on top of `ratio_sigma`. Default 0.25: the largest per-group estimate of the
    /// likelihood fit described at
    /// [`crate::estimation::BisectionFriction::ratio_sigma`] (pooled 95 % interval
    /// [0, 0.15] N), on the crate's robot's scale (the layer scales it by the robot's mass).
    pub force_sigma_n: f64,
    /// Time constant of the first-order low-pass filter on the slide's tangential force
    /// command, s (0: none). The impedance force carries the position and velocity noise
    /// (`K σ_p` and `D σ_v` per tick); the normal force follows it at the ratio, so
    /// unfiltered it chatters between nothing and several times its mean (in the
    /// simulator with rapier's friction in its relax pass only, the foot then slid on the
    /// chatter 10–30 % below `mu*`; with friction in both passes, the simulator's default,
    /// it held in the same trial: `tests/proprioception.rs`). A filter of `τ` passes `√(Δt / 2τ)` of white
    /// noise at tick `Δt` (a quarter at 400 Hz for the default 0.02) and delays the force by
    /// `τ`, a tenth of the shortest slide; the creep model includes it. Default 0.02.
    pub force_filter_s: f64,
    /// A slide that leaves the foot farther than this from where the slides began (the
    /// centre touch, where the foot will stand), along the surface, m, is followed by a
    /// return: the foot lifts and touches down there again before the next slide, so that
    /// every slide is made on the patch the foot will stand on. A slipping slide moves the
    /// foot 10–25 mm; without returns, measured at noise ×3 on the compact robot, the
    /// foot wandered 3 cm from its centre touch across a tile boundary, stuck there at
    /// ratios up to 0.47 on mu* 0.87 and the estimate for the landed tile (mu* 0.40) was
    /// 0.465. Default 0.00375, a quarter of the slide length (the layer scales it with
    /// the robot): every slide then starts within that of the stand point, about the
    /// scatter of the returns' own touchdowns (1–3.4 mm measured in
    /// `tests/haptic_exploration.rs`), so a foot that slipped is nearly always returned.
    /// With a slide length (the default before), a slip that ended 8 mm from the stand
    /// point and 1 cm past a tile boundary left the next slides sticking on the other
    /// tile: crate's robot, noise ×3, seed 1000, 0.858 on a landed mu* 0.402, 22 slides,
    /// 4.05 mm of stance slip; with a quarter, the same walk had no estimate above mu*
    /// and 0.021 mm. Slips end early ([`EARLY_SLIP_FACTOR`]) and a return is one move
    /// (`tests/haptic_exploration.rs`: mean exploration 2.95 s against 2.89 s with a
    /// slide length and no early end, 3.34 s with a quarter alone).
    pub return_distance_m: f64,
    /// Whether each slide's likelihood carries the ratio error of the normal's tilt
    /// ([`SlideOutcome::tilt_sigma`], always measured and reported). Default false: with
    /// it on and the likelihood refitted (`examples/proprio_eval`, 1716 slides, seed 12:
    /// the ratio error beyond the tilt fits to 0), the friction-by-slope tables
    /// (`paper_eval --friction-by-slope --trials 1`) took fewer slides (compact ×1 6.6
    /// against 7.3, crate's ×1 6.7 against 7.1) but came out above `mu*` as often or more
    /// (2, 1 and 1 estimates of 120 against 1, 1 and 0 on the crate's ×1 and ×3 and the
    /// compact ×1 tables, by at most 0.003); with a ratio error of 0.0075 kept, none came
    /// out above, but the mean exploration time of `tests/haptic_exploration.rs` rose to
    /// 3.01 s against its bar of 3 s. The tilt now enters Bisection's posterior as one
    /// unknown per foothold, the slides' directions given
    /// ([`crate::estimation::BisectionFriction::tilt_nodes`], on by default); this flag
    /// adds it again as independent noise per slide, on top of that.
    pub tilt_in_likelihood: bool,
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
            slip_displacement_m: 0.5e-3,
            slip_noise_z: 3.0,
            effective_mass_kg: 1.5,
            max_creep_fraction: 0.01,
            max_duration_factor: 4.0,
            force_sigma_n: 0.25,
            force_filter_s: 0.02,
            tilt_in_likelihood: false,
            return_distance_m: 0.015 / 4.0,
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
        positive("slip_displacement_m", self.slip_displacement_m)?;
        positive("return_distance_m", self.return_distance_m)?;
        in_range("slip_noise_z", self.slip_noise_z, 0.0, 10.0, "[0, 10]")?;
        in_range(
            "effective_mass_kg",
            self.effective_mass_kg,
            1e-4,
            1e4,
            "(0, 1e4] kg",
        )?;
        in_range(
            "max_creep_fraction",
            self.max_creep_fraction,
            1e-6,
            0.5,
            "(0, 0.5]",
        )?;
        in_range(
            "max_duration_factor",
            self.max_duration_factor,
            1.0,
            20.0,
            "[1, 20]",
        )?;
        in_range("force_sigma_n", self.force_sigma_n, 0.0, 1e4, "[0, 1e4] N")?;
        in_range("force_filter_s", self.force_filter_s, 0.0, 1.0, "[0, 1] s")?;
        Ok(())
    }

    fn duration(&self) -> f64 {
        self.length_m / self.speed_mps
    }

    /// The creep model of a slide: a foot of effective mass `mass_kg` pushed with the
    /// impedance law `f = K (v t − x) + D (v − ẋ)` (speed `v = length_m / duration_s`)
    /// through the low-pass filter `force_filter_s` (started at [`Self::initial_force`]),
    /// its normal force `f / ratio` capped at `normal_cap_n` (the tangential force then
    /// `ratio × cap`), on ground of `mu* = (1 − excess) ratio`: the net force is
    /// `excess × f`, so `m ẍ = excess f`. Integrated over 200 steps from rest. Returns the
    /// mean displacement over the judging window (the slide's last quarter) and the final
    /// one, m. Valid for a foot that stays on its path (small excess), which is where the
    /// slip threshold lies.
    pub fn creep_displacement(
        &self,
        duration_s: f64,
        ratio: f64,
        normal_cap_n: f64,
        mass_kg: f64,
        excess: f64,
    ) -> (f64, f64) {
        const STEPS: usize = 200;
        let v = self.length_m / duration_s;
        let dt = duration_s / STEPS as f64;
        let f_max = normal_cap_n * ratio;
        let alpha = self.filter_gain(dt);
        let mut f_filt = self.initial_force(ratio, normal_cap_n);
        let (mut x, mut xd) = (0.0_f64, 0.0_f64);
        let (mut sum, mut n) = (0.0, 0);
        for k in 0..STEPS {
            let t = k as f64 * dt;
            let raw = self.stiffness_npm * (v * t - x) + self.damping_nspm * (v - xd);
            f_filt += alpha * (raw - f_filt);
            let f = f_filt.clamp(0.0, f_max);
            xd += excess.max(0.0) * f / mass_kg * dt;
            x += xd * dt;
            if t + dt >= 0.75 * duration_s {
                sum += x;
                n += 1;
            }
        }
        (sum / n.max(1) as f64, x)
    }

    /// The tangential force a slide at `ratio` starts from, N: the one whose normal force
    /// is the settling's preload (capped), so the foot is not unloaded when it starts.
    pub fn initial_force(&self, ratio: f64, normal_cap_n: f64) -> f64 {
        ratio * self.preload_n.min(normal_cap_n)
    }

    /// The force filter's gain over a step of `dt` s: `1 − exp(−dt / force_filter_s)`
    /// (1 without a filter).
    fn filter_gain(&self, dt: f64) -> f64 {
        if self.force_filter_s > 0.0 {
            1.0 - (-dt.max(0.0) / self.force_filter_s).exp()
        } else {
            1.0
        }
    }

    /// The smallest excess whose window displacement reaches `threshold_m` (bisection on
    /// [0, 0.5]; 0.5 when even that stays below), and the slope there, m per unit excess.
    fn creep_edge(
        &self,
        duration_s: f64,
        ratio: f64,
        normal_cap_n: f64,
        mass_kg: f64,
        threshold_m: f64,
    ) -> (f64, f64) {
        let w = |e: f64| {
            self.creep_displacement(duration_s, ratio, normal_cap_n, mass_kg, e)
                .0
        };
        let (mut lo, mut hi) = (0.0, 0.5);
        if w(hi) < threshold_m {
            return (0.5, (w(0.5) - w(0.45)) / 0.05);
        }
        for _ in 0..14 {
            let mid = 0.5 * (lo + hi);
            if w(mid) < threshold_m {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let d = 1e-3;
        (hi, (w(hi + d) - w(hi)) / d)
    }
}

/// Settings of the foot's free motions between touches.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionSettings {
    /// Approach speed along the normal guess, m/s. Default 0.25.
    pub approach_speed_mps: f64,
    /// Peak speed of the moves between touches, m/s: each move is a cubic smoothstep whose
    /// duration is 1.5 × distance / this (its peak speed is 1.5 times its average).
    /// Default 0.8.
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
    /// Estimated ground reaction force on the foot, N (for example from a momentum
    /// observer on the leg's dynamics, `wbc::LegForceObserver`; no foot sensor needed).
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
    /// Whether this stick was ambiguous ([`AMBIGUOUS_SLIP_Z`]): it was not given to the
    /// friction posterior, and the next slide repeats it (the same ratio and direction)
    /// for twice the duration.
    pub repeated: bool,
    /// The foot's measured displacement along the slide direction, m: the mean position
    /// over the slide's last quarter minus the mean over the settling's second half.
    pub displacement_m: f64,
    /// The displacement above which the slide read as a slip, m.
    pub threshold_m: f64,
    /// The displacement's noise, m (standard deviation, from the measured position noise).
    pub noise_m: f64,
    /// The relative excess of the ratio over `mu*` below which this slide could not read
    /// as a slip (the likelihood's creep fraction `c`, with the edge at an excess
    /// `1 − mu*/ratio = c / (1 + c)`), from the threshold, the foot's effective mass and
    /// the commanded force profile ([`SlideSettings::creep_displacement`]).
    pub creep_fraction: f64,
    /// How long the slide was planned to last, s (its creep model's duration).
    pub duration_s: f64,
    /// Whether the slide ended before its last quarter on a clear slip (a block of
    /// samples displaced beyond [`EARLY_SLIP_FACTOR`] times the threshold and
    /// [`EARLY_SLIP_Z`] noise deviations above it).
    pub ended_early: bool,
    /// How long the slide lasted, s (less than `duration_s` when it ended early).
    pub elapsed_s: f64,
    /// The foot's effective mass along it, kg.
    pub effective_mass_kg: f64,
    /// The normal-force cap in force, N.
    pub normal_force_cap_n: f64,
    /// The slide's largest commanded tangential force, N (the scale of the force error).
    pub tangential_force_n: f64,
    /// The slip edge's relative blur from the displacement noise (the noise over the creep
    /// model's slope at the edge, relative to the ratio).
    pub edge_sigma: f64,
    /// The ratio's relative error from the estimated normal's tilt along the slide:
    /// a normal off by `θ` toward the slide makes the true ratio
    /// `tan(atan(ratio) ± θ) ≈ ratio ± θ (1 + ratio²)`, so this is
    /// `σ_θ (1 + ratio²) / ratio` with `σ_θ` the fit's standard deviation of the tilt
    /// along the slide axis (see [`Explorer::slide_tilt_sigma_rad`]).
    pub tilt_sigma: f64,
    /// The likelihood's extra relative ratio error of this slide, on top of
    /// [`crate::estimation::BisectionFriction::ratio_sigma`]: `edge_sigma`,
    /// `force_sigma_n / tangential_force_n` and (with
    /// [`SlideSettings::tilt_in_likelihood`]) `tilt_sigma` in quadrature, at most 1.
    pub extra_sigma: f64,
}

/// Standard deviation of `fit`'s normal tilt along its first in-plane axis (the slide
/// axis), rad: `√(β / (α S))`, `S` the contacts' scatter along that axis
/// ([`super::plane::PlaneFit::in_plane_scatter_max`]): the scale of the tilt's Student-t
/// posterior (the least-squares slope's variance is `σ² / S`), with the normal
/// criterion's Gamma posterior `(α, β)` on the contact noise precision
/// (`CalibratedNormalCriterion::noise_posterior`, scale from `noise_sigma_m`).
fn slide_tilt_sigma(
    fit: &super::plane::PlaneFit,
    noise_sigma_m: f64,
    criterion: &NormalCriterion,
) -> f64 {
    let prior = match criterion {
        NormalCriterion::Calibrated(c) => *c,
        NormalCriterion::Paper(_) => super::normal::CalibratedNormalCriterion::default(),
    };
    let (alpha, beta) = prior.noise_posterior(fit, noise_sigma_m);
    // The tilt's marginal posterior is a Student-t with `2α` degrees of freedom and scale
    // `√(β / (α S))`, the posterior the normal criterion evaluates; its scale stands for
    // the Gaussian's standard deviation.
    let var = beta / alpha.max(1e-9);
    let s = fit.in_plane_scatter_max();
    if s > 0.0 && var.is_finite() {
        (var / s).sqrt()
    } else {
        0.0
    }
}

/// Why an exploration ended without a usable estimate of the whole foothold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ExplorationFailure {
    /// An approach went `max_depth_m` below the target without a contact.
    NoContact,
    /// The touches never spanned a plane within `max_touches`.
    Collinear,
    /// A slide left the fitted plane: over the slide's last quarter the foot's centre
    /// lay this far from the plane through the touches (along its normal, m; negative
    /// below), beyond [`PLANE_OFFSET_Z`] standard deviations of that mean and at least
    /// [`crate::estimation::ContactDetectorSettings::max_contact_error_m`]. The touches
    /// fitted one plane but the patch is not one: a sphere foot near a step touches the
    /// step's edge, and the centres of such contacts can lie on a ramp that a plane fits
    /// (seen on the default field, seed 8: a stand point 8 mm from a 2.5 cm step, RMS
    /// residual 0.2 mm, the foot then slid 9.6 mm off the edge in stance).
    OffPlane {
        /// Signed distance of the foot centre from the fitted plane, m.
        offset_m: f64,
    },
    /// The centre touch, where the foot will stand, lay off the plane through the ring's
    /// touches by more than [`STAND_POINT_OFFSET_Z`] standard deviations of its offset
    /// under that plane: the ring spans a step or a crease that the plane blends (seen on
    /// the compact robot's steep field, seed 1001: a stand point 14 mm from a 4 mm step,
    /// the ring's three touches past it lifted a plane 0.069 rad off the stand point's
    /// tile, the centre touch lay 1.72 mm below it, 6.0 deviations, while the
    /// fit of all nine passed the plane test at p = 0.013; the slides toward the step met
    /// its edge and read mu 0.738 on the tile's 0.700).
    StandPointOffPlane {
        /// Signed distance of the centre touch from the ring's plane along its normal, m
        /// (negative below).
        offset_m: f64,
        /// Its standard deviation under the plane, m.
        sigma_m: f64,
    },
}

/// Standard deviations of the centre touch's offset from the ring's plane beyond which
/// the exploration ends ([`ExplorationFailure::StandPointOffPlane`]): 4, a two-sided
/// Gaussian tail of 6e-5 a foothold. The offset over its deviation is calibrated: over
/// 475 footholds of eight walks (both robots; the default, noise x3 and steep fields;
/// slopes to 0.35 rad; the first 200-500 s of each) its RMS was 0.85-0.97 and its
/// largest 2.50.
pub const STAND_POINT_OFFSET_Z: f64 = 4.0;

/// Standard deviations of the foot centre's mean over a slide's last quarter (its
/// measured position noise and the contact noise of the plane, in quadrature) beyond
/// which a slide that left the fitted plane ends the exploration
/// ([`ExplorationFailure::OffPlane`]): 4, a two-sided Gaussian tail of 6e-5 a slide.
pub const PLANE_OFFSET_Z: f64 = 4.0;

/// A slide ends before its last quarter when the mean displacement of a block of half as
/// many samples as that quarter is planned to hold (at least 4) is beyond both
/// `EARLY_SLIP_FACTOR` times the slide's slip threshold and that threshold plus
/// [`EARLY_SLIP_Z`] deviations of the block's displacement noise: a clear slip, which the
/// last quarter would read as one too (a foot's slip only grows). A still foot reaches
/// the bar in under 3.2e-5 of the blocks (the one-sided tail beyond 4 deviations, the
/// threshold ignored); blocks are disjoint, about 6 looks in a slide. The slide is read
/// as slipped with the threshold and creep model it was planned with, so the likelihood
/// does not change. It saves the rest of the slide (measured in
/// `tests/haptic_exploration.rs`: slips ended at 0.035–0.06 s of 0.125 s, 4–8 mm along)
/// and makes the return to where the slides began shorter.
pub const EARLY_SLIP_FACTOR: f64 = 2.0;

/// The noise deviations above the slip threshold a block must show to end a slide early
/// (see [`EARLY_SLIP_FACTOR`]): 4.
pub const EARLY_SLIP_Z: f64 = 4.0;

/// A slide read as stuck whose displacement is beyond this many deviations of its noise
/// (while under the threshold of `slip_noise_z`, 3 by default) is ambiguous: it may be a
/// foot creeping at a ratio just above `mu*` that did not travel the threshold in the
/// slide's time. It is not given to the posterior; the same slide (ratio, direction) is
/// made again for twice the duration, where the creep travels about four times as far
/// ([`SlideSettings::creep_displacement`]: the excess force accelerates the foot), and
/// that one is read. A still foot is repeated in 2.3 % of its slides (the one-sided tail
/// beyond 2). Seen in the crate's ×3 friction-by-slope table (0.3 rad, mu* 0.8, seed
/// 204000): three downhill slides 0.4–2.3 % over mu* crept 2.8–2.9 mm against a 3.9 mm
/// threshold (2.2 deviations) and read as stuck; the estimate came out 0.801.
pub const AMBIGUOUS_SLIP_Z: f64 = 2.0;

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
    /// Whether the ring of touches ended on the normal criterion (false: `max_touches`
    /// ended it). The centre touch's refit, after the ring, updates
    /// [`Self::normal_probability`] and [`Self::angle_error_bound_rad`] but not this.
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
    /// The touch at the pattern's centre (where the slides started and where the foot
    /// should stand), world frame, m; `None` when none was made.
    pub centre_contact_W: Option<Vector3<f64>>,
    /// The per-sample foot position noise measured over the exploration's still windows,
    /// m (see [`Explorer::position_noise_m`]).
    pub position_noise_m: f64,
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

    /// Where the foot should stand on this foothold, world, m: the centre touch when one
    /// was made (the slides started there), otherwise the centre of the contacts; `None`
    /// before the first touch.
    pub fn stand_point(&self) -> Option<Vector3<f64>> {
        self.centre_contact_W.or_else(|| self.contact_centre())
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

/// A slide under way: along `dir_W` from `anchor_W` (where the command starts) for
/// `duration_s` from `t0`; `start_W` is the settled mean position (of `start_samples`) the
/// displacement is measured from, `end` sums the last quarter's positions.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SlideState {
    anchor_W: Vector3<f64>,
    start_W: Vector3<f64>,
    start_samples: u32,
    dir_W: Vector3<f64>,
    t0: f64,
    duration_s: f64,
    end: Window,
    /// Samples the last quarter is planned to hold (at least 1).
    end_len: u32,
    /// Whether this slide repeats an ambiguous one ([`AMBIGUOUS_SLIP_Z`]).
    repeat: bool,
    /// Positions (relative to `start_W`) of the current block of `block_len` samples
    /// before the last quarter, for the early end of a clear slip ([`EARLY_SLIP_Z`]).
    block: Window,
    /// Samples per block: half of `end_len`, at least 4.
    block_len: u32,
    /// The largest commanded tangential force of the slide so far, N.
    force_max_n: f64,
    /// The filtered tangential force along `dir_W`, N ([`SlideSettings::force_filter_s`]).
    force_filt_n: f64,
    /// Time of the previous tick of the slide, s.
    t_prev: f64,
}

/// Sums of positions (relative to a reference) over a window of samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Window {
    n: u32,
    sum: Vector3<f64>,
    sum_sq: f64,
}

impl Window {
    fn add(&mut self, d: Vector3<f64>) {
        self.n += 1;
        self.sum += d;
        self.sum_sq += d.norm_squared();
    }

    fn mean(&self) -> Vector3<f64> {
        if self.n == 0 {
            Vector3::zeros()
        } else {
            self.sum / self.n as f64
        }
    }

    /// Sum of squared deviations from the mean, m², and its degrees of freedom.
    fn scatter(&self) -> (f64, f64) {
        if self.n < 2 {
            return (0.0, 0.0);
        }
        let n = self.n as f64;
        (
            (self.sum_sq - n * self.mean().norm_squared()).max(0.0),
            3.0 * (n - 1.0),
        )
    }
}

/// Degrees of freedom the noise prior is worth: one 8-sample debounce window's (3 axes).
const NOISE_PRIOR_DOF: f64 = 21.0;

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
    /// Press with the preload before a slide; the second half's positions are summed
    /// (relative to `anchor_W`) for the slide's start position and the noise.
    Settle {
        anchor_W: Vector3<f64>,
        t0: f64,
        still: Window,
    },
    /// Slide with ratio `mu_k` (see [`SlideState`]).
    Slide(SlideState),
    Done,
}

impl Phase {
    fn kind(&self) -> ExplorerPhase {
        match self {
            Phase::Idle => ExplorerPhase::Idle,
            Phase::Retract { .. } => ExplorerPhase::Retracting,
            Phase::Approach { .. } => ExplorerPhase::Approaching,
            Phase::Settle { .. } => ExplorerPhase::Settling,
            Phase::Slide(_) => ExplorerPhase::Sliding,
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
    slide_axis_W: Unit<Vector3<f64>>,
    /// Standard deviation of the fitted normal's tilt along the slide axis, rad (see
    /// [`Explorer::slide_tilt_sigma_rad`]).
    slide_tilt_sigma_rad: f64,
    max_normal_force_n: f64,
    last_slide: Option<SlideOutcome>,
    settle_held: bool,
    /// Pooled scatter of the foot positions over still windows (touch debounces, settling),
    /// m², and its degrees of freedom: the measured position noise.
    noise_ss_m2: f64,
    noise_dof: f64,
    /// The effective mass for the coming slide, kg.
    slide_mass_kg: f64,
    /// The last interval between measurements, s (the control period).
    tick_s: f64,
    /// The shortest contact window of this exploration's touches, samples.
    min_window: u32,
    /// Where the centre touch is: not yet asked for, under way, made.
    centre: CentreTouch,
    /// Where the slides began (the contact of the touch they start from), world, m.
    slide_home_W: Option<Vector3<f64>>,
    /// The foot is on its way back to `slide_home_W` (lift and touch again) after a slide
    /// that left it farther than [`SlideSettings::return_distance_m`].
    returning: bool,
    /// The duration of the next slide when it repeats an ambiguous one
    /// ([`AMBIGUOUS_SLIP_Z`]), s.
    repeat_duration_s: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum CentreTouch {
    NotYet,
    Approaching,
    Made,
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
            slide_axis_W: Vector3::x_axis(),
            slide_tilt_sigma_rad: 0.0,
            max_normal_force_n: settings.slide.max_normal_force_n,
            last_slide: None,
            settle_held: false,
            noise_ss_m2: 0.0,
            noise_dof: 0.0,
            slide_mass_kg: settings.slide.effective_mass_kg,
            tick_s: 0.0025,
            min_window: settings.detector.debounce_samples,
            centre: CentreTouch::NotYet,
            slide_home_W: None,
            returning: false,
            repeat_duration_s: None,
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

    /// Sets the foot's effective mass along the coming slides, kg (for example
    /// `1 / (dᵀ J M⁻¹ Jᵀ d)` from the leg's mass matrix): it turns the slip threshold into
    /// the slide's creep fraction. [`Explorer::start`] restores
    /// [`SlideSettings::effective_mass_kg`].
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] or [`EstimationError::NonFinite`] for a mass
    /// outside (0, 1e4] kg (state unchanged).
    pub fn set_slide_effective_mass(&mut self, mass_kg: f64) -> Result<()> {
        in_range("slide effective mass", mass_kg, 1e-4, 1e4, "(0, 1e4] kg")?;
        self.slide_mass_kg = mass_kg;
        Ok(())
    }

    /// Standard deviation of the fitted normal's tilt along the slide axis, rad, from
    /// the last fit before the slides (0 before it): the scale `√(β / (α S))` of the
    /// tilt's Student-t posterior, with `S = Σ ((c_k − c̄)·a)²` the touches' scatter along
    /// the slide axis `a` (m²) and `α`, `β` the normal criterion's Gamma posterior on the
    /// contact noise precision (the measured sensor noise of a contact as its prior, the
    /// fit's residuals as the data).
    pub fn slide_tilt_sigma_rad(&self) -> f64 {
        self.slide_tilt_sigma_rad
    }

    /// The per-sample foot position noise, m (standard deviation per axis): the pooled
    /// scatter of the positions over the windows in which the foot stood still (the
    /// touches' debounce windows, the settling before each slide), with a prior of
    /// [`PlaneFitSettings::contact_noise_sigma_m`] `× √debounce_samples` worth one
    /// debounce window.
    pub fn position_noise_m(&self) -> f64 {
        let n = self.settings.detector.debounce_samples as f64;
        let s0 = self.settings.plane.contact_noise_sigma_m * n.sqrt();
        ((NOISE_PRIOR_DOF * s0 * s0 + self.noise_ss_m2) / (NOISE_PRIOR_DOF + self.noise_dof)).sqrt()
    }

    /// The plane fit's settings with the contact noise measured so far: the per-sample
    /// noise over the contact window's mean, at least the configured contact noise.
    fn plane_settings(&self) -> PlaneFitSettings {
        // Never below the configured contact noise: it also covers what is not sensor
        // noise (the foot's roll and scrape on a slope), which still windows do not show.
        PlaneFitSettings {
            contact_noise_sigma_m: self
                .measured_contact_noise_m()
                .max(self.settings.plane.contact_noise_sigma_m),
            ..self.settings.plane
        }
    }

    /// The sensor noise of a contact position, m: the measured per-sample noise over the
    /// contact window's mean.
    fn measured_contact_noise_m(&self) -> f64 {
        let n = self.min_window.min(self.detector.window()) as f64;
        self.position_noise_m() / n.sqrt()
    }

    /// The standard deviation a contact's mean is averaged down to, m: the plane fit's
    /// contact noise [`PlaneFitSettings::contact_noise_sigma_m`], at most
    /// [`ContactDetectorSettings::max_contact_error_m`] over [`CONTACT_ERROR_Z`].
    fn contact_target_sigma(&self) -> f64 {
        self.settings
            .plane
            .contact_noise_sigma_m
            .min(self.settings.detector.max_contact_error_m / CONTACT_ERROR_Z)
    }

    /// Samples to average a contact over: enough for the measured per-sample noise to
    /// give [`Self::contact_target_sigma`], `(sigma_p / sigma_c)²`, at least the debounce
    /// and at most 64.
    fn contact_window(&self) -> u32 {
        let debounce = self.settings.detector.debounce_samples;
        let r = self.position_noise_m() / self.contact_target_sigma();
        ((r * r).ceil() as u32).clamp(debounce, MAX_CONTACT_WINDOW.max(debounce))
    }

    fn add_noise(&mut self, ss_m2: f64, dof: f64) {
        self.noise_ss_m2 += ss_m2;
        self.noise_dof += dof;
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
        self.detector.set_baseline(0.0);
        self.p_star_W = p_star_W;
        self.normal_guess_W = Unit::new_normalize(normal_guess_W);
        self.report = empty_report();
        self.report.normal_W = self.normal_guess_W;
        self.start_time_s = time_s;
        self.last_time_s = f64::NEG_INFINITY;
        self.slide_tilt_sigma_rad = 0.0;
        self.max_normal_force_n = self.settings.slide.max_normal_force_n;
        self.settle_held = false;
        self.last_slide = None;
        self.noise_ss_m2 = 0.0;
        self.noise_dof = 0.0;
        self.slide_mass_kg = self.settings.slide.effective_mass_kg;
        self.centre = CentreTouch::NotYet;
        self.slide_home_W = None;
        self.returning = false;
        self.repeat_duration_s = None;
        self.min_window = u32::MAX;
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
        if self.last_time_s.is_finite() {
            self.tick_s = m.time_s - self.last_time_s;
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
                    self.detector.set_baseline(m.force_W.dot(&n));
                    let window = self.contact_window();
                    self.detector.set_window(window);
                    self.detector.set_target_sigma(self.contact_target_sigma());
                    self.min_window = self.min_window.min(window);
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
            Phase::Settle {
                anchor_W,
                t0,
                mut still,
            } => {
                let s = self.settings.slide;
                if t - t0 >= 0.5 * s.settle_s {
                    still.add(m.position_W - anchor_W);
                }
                if !self.settle_held && t - t0 >= s.settle_s && still.n > 0 {
                    let (ss, dof) = still.scatter();
                    self.add_noise(ss, dof);
                    let dir = self.slide_direction();
                    let repeat = self.repeat_duration_s.take();
                    let duration_s = repeat.unwrap_or_else(|| self.plan_slide(still.n));
                    self.phase = Phase::Slide(SlideState {
                        repeat: repeat.is_some(),
                        anchor_W: m.position_W,
                        start_W: anchor_W + still.mean(),
                        start_samples: still.n,
                        dir_W: dir,
                        t0: t,
                        duration_s,
                        end: Window::default(),
                        block: Window::default(),
                        end_len: self.end_samples(duration_s),
                        block_len: (self.end_samples(duration_s) / 2).max(4),
                        force_max_n: 0.0,
                        force_filt_n: s
                            .initial_force(self.friction.next_ratio(), self.max_normal_force_n),
                        t_prev: t,
                    });
                } else {
                    self.phase = Phase::Settle {
                        anchor_W,
                        t0,
                        still,
                    };
                }
                Ok(FootCommand {
                    position_W: anchor_W,
                    velocity_W: Vector3::zeros(),
                    force_W: -n * s.preload_n,
                    tracking: Tracking::ForceOnly,
                })
            }
            Phase::Slide(st) => self.slide_step(m, st),
        }
    }

    fn slide_step(&mut self, m: &FootMeasurement, mut st: SlideState) -> Result<FootCommand> {
        let s = self.settings.slide;
        let n = self.normal_guess_W.into_inner();
        let t = m.time_s;
        let duration = st.duration_s;
        let speed = s.length_m / duration;
        let tau = (t - st.t0).min(duration);
        let p_des = st.anchor_W + st.dir_W * (speed * tau);
        let v_des = st.dir_W * speed;
        let mu_k = self.friction.next_ratio();
        // Slip is judged from the displacement over the slide's last quarter, or over a
        // block of as many samples before it that already shows a clear slip.
        let mut early = false;
        if t - st.t0 >= 0.75 * duration {
            st.end.add(m.position_W - st.start_W);
        } else {
            st.block.add(m.position_W - st.start_W);
            if st.block.n >= st.block_len {
                let (_, threshold) = self.slip_threshold(st.start_samples, st.end_len);
                let (noise, _) = self.slip_threshold(st.start_samples, st.block.n);
                let bar = (EARLY_SLIP_FACTOR * threshold).max(threshold + EARLY_SLIP_Z * noise);
                if st.dir_W.dot(&st.block.mean()) > bar {
                    st.end = st.block;
                    early = true;
                } else {
                    st.block = Window::default();
                }
            }
        }
        if early || (t - st.t0 >= duration && st.end.n > 0) {
            // The foot must still be on the fitted plane (see `ExplorationFailure::OffPlane`).
            let offset = self.plane_offset(&(st.start_W + st.end.mean()));
            let offset_sigma = ((self.position_noise_m() / (st.end.n as f64).sqrt()).powi(2)
                + self.contact_target_sigma().powi(2))
            .sqrt();
            if offset.abs()
                > (PLANE_OFFSET_Z * offset_sigma).max(self.settings.detector.max_contact_error_m)
            {
                self.finish(t, Some(ExplorationFailure::OffPlane { offset_m: offset }));
                return Ok(hold(m.position_W));
            }
            let displacement = st.dir_W.dot(&st.end.mean());
            // The threshold and the creep model of the slide as planned: an early end
            // reads the slip the last quarter would have read.
            let (noise, threshold) =
                self.slip_threshold(st.start_samples, if early { st.end_len } else { st.end.n });
            let stuck = !early && displacement < threshold;
            let (eps_c, slope) = s.creep_edge(
                duration,
                mu_k,
                self.max_normal_force_n,
                self.slide_mass_kg,
                threshold,
            );
            let eps_sigma = if slope > 0.0 { noise / slope } else { 0.5 };
            let creep_fraction = eps_c / (1.0 - eps_c);
            // The force error relative to the slide's largest tangential force: a fixed
            // error in newtons weighs more on a light slide (low ratio, low normal-force
            // cap).
            let force_rel = if st.force_max_n > 0.0 {
                s.force_sigma_n / st.force_max_n
            } else {
                1.0
            };
            let edge = eps_sigma / (1.0 - eps_c);
            let tilt = self.slide_tilt_sigma_rad * (1.0 + mu_k * mu_k) / mu_k.max(1e-6);
            let tilt_used = if s.tilt_in_likelihood { tilt } else { 0.0 };
            let extra_sigma = (edge * edge + force_rel * force_rel + tilt_used * tilt_used)
                .sqrt()
                .min(1.0);
            let likelihood = SlideLikelihood {
                creep_fraction,
                extra_sigma,
                direction: self.friction.next_direction(),
            };
            let ratio = mu_k;
            // A stick whose displacement is already most of the way to the threshold may
            // be a creep: the same slide again, twice as long, tells (once per ratio, and
            // only when twice fits within `max_duration_factor`).
            let longest = s.duration() * s.max_duration_factor;
            let repeat = stuck
                && !st.repeat
                && displacement > AMBIGUOUS_SLIP_Z * noise
                && 2.0 * duration <= longest * (1.0 + 1e-9);
            if repeat {
                self.repeat_duration_s = Some(2.0 * duration);
            } else {
                self.friction.observe_slide(stuck, Some(likelihood))?;
            }
            self.last_slide = Some(SlideOutcome {
                ratio,
                stuck,
                repeated: repeat,
                displacement_m: displacement,
                threshold_m: threshold,
                noise_m: noise,
                creep_fraction,
                duration_s: duration,
                ended_early: early,
                elapsed_s: t - st.t0,
                effective_mass_kg: self.slide_mass_kg,
                normal_force_cap_n: self.max_normal_force_n,
                tangential_force_n: st.force_max_n,
                edge_sigma: edge,
                tilt_sigma: tilt,
                extra_sigma,
            });
            self.report.slides += 1;
            if !repeat && self.friction.is_done() {
                self.finish(t, None);
                return Ok(hold(m.position_W));
            }
            // Back to where the slides began when this one left the foot too far from it.
            if let Some(home) = self.slide_home_W {
                let d = m.position_W - home;
                if (d - n * n.dot(&d)).norm() > s.return_distance_m {
                    self.returning = true;
                    self.begin_transfer(m.position_W, 0.0, t);
                    return Ok(hold(m.position_W));
                }
            }
            self.phase = Phase::Settle {
                anchor_W: m.position_W,
                t0: t,
                still: Window::default(),
            };
            return Ok(FootCommand {
                position_W: m.position_W,
                velocity_W: Vector3::zeros(),
                force_W: -n * s.preload_n,
                tracking: Tracking::ForceOnly,
            });
        }
        // f_t = d dᵀ [K p~ + D ṗ~]: the impedance force along the slide direction only (a
        // foot that does not move reads no force across it), never pulling back; the normal
        // part presses with ||f_t|| / mu_k. Taken in full, the part across `d` would be
        // the position and velocity noise alone: it adds to ||f_t|| and so to the normal
        // force without pushing along `d`, and the ratio along the slide falls below mu_k
        // by about (1 - cos θ), θ the noise's angle (4 % at three times the default noise).
        // (`d` lies in the fitted plane, so its component needs no projection first.)
        // Filtered (see `SlideSettings::force_filter_s`), as in the creep model.
        let along = st.dir_W.dot(
            &(s.stiffness_npm * (p_des - m.position_W) + s.damping_nspm * v_des
                - s.damping_nspm * m.velocity_W),
        );
        st.force_filt_n += s.filter_gain(t - st.t_prev) * (along - st.force_filt_n);
        st.t_prev = t;
        let mut f_t = st.dir_W * st.force_filt_n.max(0.0);
        let mut f_n = f_t.norm() / mu_k;
        if f_n > self.max_normal_force_n {
            // Cap the normal force and scale the tangential one: the ratio stays mu_k.
            f_t *= self.max_normal_force_n / f_n;
            f_n = self.max_normal_force_n;
        }
        st.force_max_n = st.force_max_n.max(f_t.norm());
        self.phase = Phase::Slide(st);
        Ok(FootCommand {
            position_W: p_des,
            velocity_W: v_des,
            force_W: f_t - n * f_n,
            tracking: Tracking::ForceOnly,
        })
    }

    /// The displacement noise (m) and the slip threshold (m) of a slide whose start is
    /// the mean of `start_samples` positions and whose end that of `end_samples`:
    /// `noise = sigma_p √(1/n_start + 1/n_end)` with the measured per-sample noise, and
    /// `threshold = max(slip_displacement_m, slip_noise_z × noise)`.
    fn slip_threshold(&self, start_samples: u32, end_samples: u32) -> (f64, f64) {
        let s = self.settings.slide;
        let noise = self.position_noise_m()
            * (1.0 / start_samples.max(1) as f64 + 1.0 / end_samples.max(1) as f64).sqrt();
        (noise, s.slip_displacement_m.max(s.slip_noise_z * noise))
    }

    /// Signed distance of the foot centre `p_W` (world, m) from the plane fitted through
    /// the touches (their centroid, the estimate's normal), m; positive above.
    fn plane_offset(&self, p_W: &Vector3<f64>) -> f64 {
        // Slides come after a planar fit, so there are contacts; without any the offset
        // is taken from the origin of the world, which no slide reaches.
        let centroid = self.report.contact_centre().unwrap_or_else(Vector3::zeros);
        self.report.normal_W.dot(&(p_W - centroid))
    }

    /// The centre touch `c`'s signed distance from the plane through the ring's touches
    /// (all but the last contact), along that plane's normal, m, and its standard
    /// deviation under the plane, m: the measured contact noise
    /// ([`Self::measured_contact_noise_m`], the sensor's alone, without the plane fit's
    /// configured floor) times `√(1 + h)`, `h = 1/K + Σ_j (u·v_j)² / S_j` the leverage of
    /// the point (`K` ring touches, `u` its in-plane offset from their centroid, `v_j` the
    /// in-plane axes, `S_j` the ring's scatter along them). `None` with fewer than 4 ring
    /// touches or a ring that fits no plane.
    fn stand_point_offset(&self, c: Vector3<f64>) -> Option<(f64, f64)> {
        let touches = self.report.touches;
        if touches < 5 {
            return None;
        }
        let ring = &self.report.contacts_W[..touches - 1];
        let fit = fit_plane(ring, &Vector3::z(), &self.plane_settings()).ok()?;
        let u = c - fit.centroid_W;
        let mut leverage = 1.0 / ring.len() as f64;
        for axis in &fit.in_plane_axes_W {
            let spread: f64 = ring
                .iter()
                .map(|p| (p - fit.centroid_W).dot(axis).powi(2))
                .sum();
            if spread > 0.0 {
                leverage += u.dot(axis).powi(2) / spread;
            }
        }
        let sigma = self.measured_contact_noise_m() * (1.0 + leverage).sqrt();
        (sigma > 0.0 && sigma.is_finite()).then(|| (fit.normal_W.dot(&u), sigma))
    }

    /// The coming slide's duration, s: the shortest of `length_m / speed_mps` times 1,
    /// 1.1, 1.2, ..., 2 (steps of 0.1), 3, 4, 6, 8, 12, 16, 20 (up to
    /// `max_duration_factor`) whose creep fraction is at most `max_creep_fraction` with the
    /// measured noise (the longest allowed when none is). The steps of 0.1 up to twice
    /// the base duration (the grid was 1, 1.5, 2 there) give the shortest slide the same
    /// creep bound allows: in the exploration test's flat mu* 0.4 trial (crate's robot,
    /// default noise), 7 of 8 slides took 1.5 times the base duration (0.19 s), where 1.2
    /// (0.15 s) already met the bound; the exploration took 3.39 s instead of 3.55 s.
    fn plan_slide(&self, start_samples: u32) -> f64 {
        let s = self.settings.slide;
        let base = s.duration();
        let mu_k = self.friction.next_ratio();
        let mut chosen = base * s.max_duration_factor;
        const FACTORS: [f64; 18] = [
            1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0,
            20.0,
        ];
        for f in FACTORS {
            if f > s.max_duration_factor {
                break;
            }
            let duration = base * f;
            let (_, threshold) = self.slip_threshold(start_samples, self.end_samples(duration));
            let (eps_c, _) = s.creep_edge(
                duration,
                mu_k,
                self.max_normal_force_n,
                self.slide_mass_kg,
                threshold,
            );
            if eps_c <= s.max_creep_fraction {
                chosen = duration;
                break;
            }
        }
        chosen
    }

    /// Samples the last quarter of a slide of `duration_s` holds at the measured tick.
    fn end_samples(&self, duration_s: f64) -> u32 {
        let tick = self.tick_s.max(1e-5);
        ((0.25 * duration_s / tick).floor() as u32).max(1)
    }

    /// The outward normal the foot approaches along (world frame, unit): the fit so far,
    /// or the guess given to [`Explorer::start`].
    pub fn normal_guess(&self) -> Vector3<f64> {
        self.normal_guess_W.into_inner()
    }

    /// The next slide's direction, world frame (unit): along the in-plane principal axis
    /// of the touches, alternating sign, so the foot stays over the touched patch.
    pub fn slide_direction(&self) -> Vector3<f64> {
        self.slide_axis_W.into_inner() * self.friction.next_direction()
    }

    fn on_contact(&mut self, c: Vector3<f64>, t: f64) -> FootCommand {
        let scatter = self.detector.last_scatter();
        self.add_noise(scatter.sum_sq_m2, scatter.dof);
        if self.returning {
            // Back where the slides began: settle and slide again (not a touch of the
            // plane's).
            self.returning = false;
            self.phase = Phase::Settle {
                anchor_W: c,
                t0: t,
                still: Window::default(),
            };
            return hold(c);
        }
        let k = self.report.touches;
        self.report.contacts_W[k] = c;
        self.report.touches = k + 1;
        let pattern = self.settings.pattern;
        let touches = self.report.touches;
        if self.centre == CentreTouch::Approaching {
            self.centre = CentreTouch::Made;
            self.report.centre_contact_W = Some(c);
            if let Some((offset_m, sigma_m)) = self.stand_point_offset(c)
                && offset_m.abs() > STAND_POINT_OFFSET_Z * sigma_m
            {
                self.finish(
                    t,
                    Some(ExplorationFailure::StandPointOffPlane { offset_m, sigma_m }),
                );
                return hold(c);
            }
        }
        if touches < pattern.initial_touches {
            let angle = pattern.initial_angle(touches);
            self.begin_transfer(c, angle, t);
            return hold(c);
        }
        let contacts = &self.report.contacts_W[..touches];
        let plane = self.plane_settings();
        match fit_plane(contacts, &Vector3::z(), &plane) {
            Ok(fit) => {
                self.report.classification = fit.classification;
                self.report.normal_W = fit.normal_W;
                let conf = self.settings.normal_criterion.evaluate(
                    &fit,
                    contacts,
                    plane.contact_noise_sigma_m,
                );
                if let Ok(conf) = conf {
                    self.report.normal_probability = conf.probability;
                    // The centre touch's refit updates the probability and the bound, not
                    // how the ring ended (measured: on flat tiles the refit with a point
                    // at the centroid fell below the criterion in 2 of about 130
                    // footholds of a walk, a normal then 0.005 rad off).
                    if self.centre != CentreTouch::Made {
                        self.report.normal_converged = conf.satisfied;
                    }
                    self.report.angle_error_bound_rad = conf.angle_error_bound_rad;
                }
                if !fit.classification.is_planar() {
                    self.finish(t, None);
                    return hold(c);
                }
                self.normal_guess_W = fit.normal_W;
                let ring_done = self.report.normal_converged
                    || touches >= pattern.max_touches
                    || self.centre == CentreTouch::Made;
                if ring_done {
                    self.slide_axis_W = fit.in_plane_axes_W[0];
                    // The tilt's prior noise is the measured sensor noise alone: the
                    // residuals carry the rest (roll, scrape) as data.
                    self.slide_tilt_sigma_rad = slide_tilt_sigma(
                        &fit,
                        self.measured_contact_noise_m(),
                        &self.settings.normal_criterion,
                    );
                    if pattern.centre_touch && self.centre == CentreTouch::NotYet {
                        // Touch where the foot will stand, then fit again with it.
                        self.centre = CentreTouch::Approaching;
                        self.begin_transfer(c, 0.0, t);
                        return hold(c);
                    }
                    self.slide_home_W = Some(c);
                    if self.friction.slides() == 0 {
                        // The joint (mu*, tilt) posterior of the slides (Bisection). A
                        // finite value in [0, 0.5] before the first slide cannot be
                        // refused; a non-finite scale (none here) would be the widest.
                        let sigma = self.slide_tilt_sigma_rad;
                        let sigma = if sigma.is_finite() {
                            sigma.clamp(0.0, 0.5)
                        } else {
                            0.5
                        };
                        let set = self.friction.set_tilt_sigma(sigma);
                        debug_assert!(set.is_ok());
                    }
                    self.phase = Phase::Settle {
                        anchor_W: c,
                        t0: t,
                        still: Window::default(),
                    };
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
        if !self.returning
            && let Some(a) = self.angles.get_mut(k)
        {
            *a = angle;
        }
        let n = self.normal_guess_W.into_inner();
        let motion = self.settings.motion;
        let lifted = from_W + n * motion.retract_m;
        let lift = Segment {
            from_W,
            to_W: lifted,
            t0: t,
            duration: (motion.retract_m / motion.transfer_speed_mps).max(motion.min_transfer_s),
        };
        let home = self.slide_home_W.filter(|_| self.returning);
        let mut target = if let Some(h) = home {
            h
        } else if self.centre == CentreTouch::Approaching {
            self.settings.pattern.centre_target(&self.p_star_W)
        } else {
            self.settings.pattern.target(&self.p_star_W, angle)
        };
        // Horizontal distance from what is known of the ground (p* before the first
        // touch, then the contacts' centroid) while no plane is known; 0 once one is.
        let mut unknown_run = (target.xy() - self.p_star_W.xy()).norm();
        if k > 0 {
            // Hover above the surface the touches so far predict, not above p*: shorter
            // approaches. The plane through the contacts once there are three (it needs no
            // criterion), before that the plane through their centroid normal to the guess.
            let contacts = &self.report.contacts_W[..k];
            let plane = self.plane_settings();
            let (centroid, normal) = match fit_plane(contacts, &Vector3::z(), &plane) {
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
            // A return to where the slides began approaches from less than the hover
            // height (that spot has been touched, the plane is known there): from a
            // quarter of it, but at least 4 σ of the measured position noise above the
            // plane, so that the approach starts clear of the ground.
            let full = self.settings.pattern.hover_height_m;
            let hover = if home.is_some() {
                (0.25 * full).max(4.0 * self.position_noise_m()).min(full)
            } else {
                full
            };
            target.z = centroid.z + dz + hover;
        }
        let fast_m = unknown_run * motion.slope_clearance_rad.tan();
        target.z += fast_m;
        if home.is_some() {
            // A return goes straight to its low hover above where the slides began, in
            // one move (no lift of `retract_m` first): the foot leaves the surface along
            // the way, and a return costs one short move, an approach from the low hover
            // and the settle.
            let duration = ((target - from_W).norm() * 1.5 / motion.transfer_speed_mps)
                .max(motion.min_transfer_s);
            let lift = Segment {
                from_W,
                to_W: target,
                t0: t,
                duration,
            };
            self.phase = Phase::Retract {
                lift,
                transfer: Segment {
                    from_W: target,
                    to_W: target,
                    t0: t + duration,
                    duration: 1e-6,
                },
                fast_m,
            };
            return;
        }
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
        self.report.position_noise_m = self.position_noise_m();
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
        centre_contact_W: None,
        position_noise_m: 0.0,
    }
}
