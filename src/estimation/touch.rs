//! Touch pattern around a planned foothold and contact detection from proprioception.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::error::{EstimationError, Result, finite, in_range, positive};

/// Where the foot touches around a planned foothold `p*` (paper eq. 2):
/// `p*_k = p* + [a cos t_k, a sin t_k, z]`, world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TouchPattern {
    /// Radius `a` of the pattern, m (about the foot size). Default 0.05.
    pub radius_m: f64,
    /// Height `z` of each approach's start above `p*` (after the first touch: above the
    /// surface the touches so far predict), m. Default 0.02.
    pub hover_height_m: f64,
    /// Touches made before the first fit, `K >= 3`. Default 4.
    pub initial_touches: usize,
    /// Most touches of the ring per foothold (at most [`MAX_TOUCHES`] − 1, which leaves a
    /// slot for the centre touch). Default 16.
    pub max_touches: usize,
    /// Angle `t_0` of the first touch, rad. Default 0.
    pub first_angle_rad: f64,
    /// Once the ring of touches has converged on a planar fit, touch once more at the
    /// pattern's centre `p*`, where the foot will stand, and fit again with it: a step or
    /// an edge between the ring's touches that a tilted plane fits exactly (two adjacent
    /// touches high, two low) leaves the centre off that plane. The slides then start from
    /// that centre touch, on the patch the foot lands on. Default true.
    pub centre_touch: bool,
}

/// The most touches an explorer can store.
pub const MAX_TOUCHES: usize = 32;

impl Default for TouchPattern {
    fn default() -> Self {
        Self {
            radius_m: 0.05,
            hover_height_m: 0.02,
            initial_touches: 4,
            max_touches: 16,
            first_angle_rad: 0.0,
            centre_touch: true,
        }
    }
}

impl TouchPattern {
    /// Checks every field.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] or [`EstimationError::NonFinite`] naming the field
    /// (`initial_touches < 3` among them).
    pub fn validate(&self) -> Result<()> {
        positive("radius_m", self.radius_m)?;
        finite("hover_height_m", self.hover_height_m)?;
        finite("first_angle_rad", self.first_angle_rad)?;
        if self.initial_touches < 3 {
            return Err(EstimationError::OutOfRange {
                what: "initial_touches",
                value: self.initial_touches as f64,
                allowed: ">= 3",
            });
        }
        if self.max_touches < self.initial_touches || self.max_touches > MAX_TOUCHES - 1 {
            return Err(EstimationError::OutOfRange {
                what: "max_touches",
                value: self.max_touches as f64,
                allowed: "[initial_touches, 31]",
            });
        }
        Ok(())
    }

    /// Angle `t_k` of initial touch `k` (evenly spread), rad.
    pub fn initial_angle(&self, k: usize) -> f64 {
        self.first_angle_rad + std::f64::consts::TAU * k as f64 / self.initial_touches as f64
    }

    /// The centre touch's target: `hover_height_m` above `p_star_W` (world frame, m).
    pub fn centre_target(&self, p_star_W: &Vector3<f64>) -> Vector3<f64> {
        p_star_W + Vector3::new(0.0, 0.0, self.hover_height_m)
    }

    /// The target `p*_k` for angle `t_k` around `p_star_W` (world frame, m).
    pub fn target(&self, p_star_W: &Vector3<f64>, angle_rad: f64) -> Vector3<f64> {
        p_star_W
            + Vector3::new(
                self.radius_m * angle_rad.cos(),
                self.radius_m * angle_rad.sin(),
                self.hover_height_m,
            )
    }

    /// The angle a new touch should take: the middle of the largest angular gap between
    /// the touches made so far (`used_rad`, any order, any branch), the direction the
    /// current set is missing most. With no touches it is `first_angle_rad`.
    pub fn missing_angle(&self, used_rad: &[f64]) -> f64 {
        let tau = std::f64::consts::TAU;
        let mut best_gap = -1.0;
        let mut best_mid = self.first_angle_rad;
        for (i, &a) in used_rad.iter().enumerate() {
            let a = a.rem_euclid(tau);
            // Smallest positive angular distance from `a` to the next touch counterclockwise.
            let mut gap = tau;
            for (j, &b) in used_rad.iter().enumerate() {
                if i == j {
                    continue;
                }
                let d = (b.rem_euclid(tau) - a).rem_euclid(tau);
                if d > 1e-12 && d < gap {
                    gap = d;
                }
            }
            if gap > best_gap + 1e-12 {
                best_gap = gap;
                best_mid = a + 0.5 * gap;
            }
        }
        best_mid
    }
}

/// Settings of contact detection from proprioceptive signals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactDetectorSettings {
    /// Estimated ground force along the approach normal that signals contact, N. Default 8.
    pub force_threshold_n: f64,
    /// Mean foot speed along the approach over the window below which the foot counts as
    /// stopped, m/s. Default 0.05.
    pub speed_threshold_mps: f64,
    /// Consecutive pressed samples (the debounce; the explorer lengthens it when the
    /// position noise is larger, see [`ContactDetector::set_window`]), over which the mean
    /// normal speed must be below the speed threshold; the contact position is their mean
    /// foot position. Default 8.
    pub debounce_samples: u32,
    /// The largest error of a contact position along any axis to allow, m: the explorer
    /// averages a contact until the standard deviation of its mean is at most this over
    /// [`CONTACT_ERROR_Z`] (and at most the plane fit's contact noise), so a contact lies
    /// beyond it about once in 1.7 million. Default 2e-3.
    pub max_contact_error_m: f64,
}

/// Standard deviations of a contact's mean that [`ContactDetectorSettings::max_contact_error_m`]
/// stands for: 5, a two-sided Gaussian tail of 5.7e-7.
pub const CONTACT_ERROR_Z: f64 = 5.0;

impl Default for ContactDetectorSettings {
    fn default() -> Self {
        Self {
            force_threshold_n: 8.0,
            speed_threshold_mps: 0.05,
            debounce_samples: 8,
            max_contact_error_m: 2e-3,
        }
    }
}

impl ContactDetectorSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] or [`EstimationError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        positive("force_threshold_n", self.force_threshold_n)?;
        positive("speed_threshold_mps", self.speed_threshold_mps)?;
        in_range(
            "debounce_samples",
            self.debounce_samples as f64,
            1.0,
            10_000.0,
            "[1, 10000]",
        )?;
        positive("max_contact_error_m", self.max_contact_error_m)?;
        Ok(())
    }
}

/// Detects a touchdown from the measured foot velocity and the estimated ground force
/// (for example a momentum observer's), over a window of pressed samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactDetector {
    settings: ContactDetectorSettings,
    count: u32,
    /// The window's first position (the sums are taken relative to it).
    ref_W: Vector3<f64>,
    sum_p_W: Vector3<f64>,
    sum_sq_m2: f64,
    sum_vn: f64,
    window: u32,
    baseline_n: f64,
    target_sigma_m: f64,
    last_scatter: WindowScatter,
}

/// The longest window a contact is averaged over when its own scatter asks for more
/// samples ([`ContactDetector::set_target_sigma`]), samples.
pub const MAX_CONTACT_WINDOW: u32 = 64;

/// The scatter of the foot positions over a confirmed contact's debounce window: the sum
/// of squared distances from their mean, m², and its degrees of freedom (`3 (n − 1)` for
/// `n` samples). With the foot still, `sum_sq_m2 / dof` estimates the per-sample position
/// noise variance per axis.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WindowScatter {
    /// Sum of squared deviations from the window's mean, m².
    pub sum_sq_m2: f64,
    /// Degrees of freedom.
    pub dof: f64,
}

impl ContactDetector {
    /// A detector with validated settings.
    ///
    /// # Errors
    /// A validation error of the settings.
    pub fn new(settings: ContactDetectorSettings) -> Result<Self> {
        settings.validate()?;
        Ok(Self {
            settings,
            count: 0,
            ref_W: Vector3::zeros(),
            sum_p_W: Vector3::zeros(),
            sum_sq_m2: 0.0,
            sum_vn: 0.0,
            window: settings.debounce_samples,
            baseline_n: 0.0,
            target_sigma_m: f64::INFINITY,
            last_scatter: WindowScatter::default(),
        })
    }

    /// Forgets the samples seen so far.
    pub fn reset(&mut self) {
        self.count = 0;
        self.sum_p_W = Vector3::zeros();
        self.sum_sq_m2 = 0.0;
        self.sum_vn = 0.0;
    }

    /// Confirms contacts over `samples` samples from now on (at least the settings'
    /// `debounce_samples`, at most 10 000): a longer window averages the contact position
    /// over more samples when the position noise is larger.
    pub fn set_window(&mut self, samples: u32) {
        self.window = samples.clamp(self.settings.debounce_samples, 10_000);
    }

    /// Counts a sample as pressed when its force along the normal exceeds `baseline_n`
    /// plus the threshold, N (clamped to at least 0; [`ContactDetector::reset`] keeps it):
    /// the force an approach starts with (a lagging estimate of an earlier graze) is not a
    /// touch, only a rise above it is.
    pub fn set_baseline(&mut self, baseline_n: f64) {
        self.baseline_n = if baseline_n.is_finite() {
            baseline_n.max(0.0)
        } else {
            0.0
        };
    }

    /// Keeps averaging a contact past its window while the window's own position scatter
    /// says its mean is known worse than `sigma_m` (m; the per-axis sample variance over
    /// the samples so far, divided by their count), up to [`MAX_CONTACT_WINDOW`] samples.
    /// Infinite (the default) confirms at the window.
    pub fn set_target_sigma(&mut self, sigma_m: f64) {
        self.target_sigma_m = if sigma_m > 0.0 {
            sigma_m
        } else {
            f64::INFINITY
        };
    }

    /// The samples a contact is confirmed over.
    pub fn window(&self) -> u32 {
        self.window
    }

    /// The position scatter over the window of the last confirmed contact (zero before
    /// the first).
    pub fn last_scatter(&self) -> WindowScatter {
        self.last_scatter
    }

    /// Feeds one sample: foot position `p_W` (m), velocity `v_W` (m/s), estimated ground
    /// reaction force on the foot `f_W` (N), all world frame, and the outward normal guess
    /// `n_W` along which the foot approaches (it moves along `-n_W`). Returns the contact
    /// position (the mean foot position over the debounce window) once contact is
    /// confirmed; the detector then starts over.
    ///
    /// # Errors
    /// [`EstimationError::NonFinite`] for a NaN or infinite input (state unchanged).
    pub fn update(
        &mut self,
        p_W: &Vector3<f64>,
        v_W: &Vector3<f64>,
        f_W: &Vector3<f64>,
        n_W: &Vector3<f64>,
    ) -> Result<Option<Vector3<f64>>> {
        for (what, x) in [
            ("foot position", p_W),
            ("foot velocity", v_W),
            ("foot force", f_W),
            ("approach normal", n_W),
        ] {
            super::error::finite_vec(what, x)?;
        }
        // Pressed in every sample of the window; stopped on the window's mean normal
        // speed (a per-sample speed test fails on velocity noise alone).
        let pressed = f_W.dot(n_W) >= self.baseline_n + self.settings.force_threshold_n;
        if pressed {
            if self.count == 0 {
                self.ref_W = *p_W;
            }
            let d = p_W - self.ref_W;
            self.count += 1;
            self.sum_p_W += d;
            self.sum_sq_m2 += d.norm_squared();
            self.sum_vn += v_W.dot(n_W);
            if self.count >= self.window {
                let n = self.count as f64;
                let mean = self.sum_p_W / n;
                let ss = (self.sum_sq_m2 - n * mean.norm_squared()).max(0.0);
                let var = ss / (3.0 * (n - 1.0).max(1.0));
                let needed = var / (self.target_sigma_m * self.target_sigma_m);
                if n < needed && self.count < MAX_CONTACT_WINDOW.max(self.window) {
                    return Ok(None);
                }
                let stopped = (self.sum_vn / n).abs() <= self.settings.speed_threshold_mps;
                if !stopped {
                    self.reset();
                    return Ok(None);
                }
                self.last_scatter = WindowScatter {
                    sum_sq_m2: ss,
                    dof: 3.0 * (n - 1.0),
                };
                let c = self.ref_W + mean;
                self.reset();
                return Ok(Some(c));
            }
        } else {
            self.reset();
        }
        Ok(None)
    }
}
