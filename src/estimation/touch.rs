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
    /// Most touches per foothold (at most [`MAX_TOUCHES`]). Default 16.
    pub max_touches: usize,
    /// Angle `t_0` of the first touch, rad. Default 0.
    pub first_angle_rad: f64,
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
        if self.max_touches < self.initial_touches || self.max_touches > MAX_TOUCHES {
            return Err(EstimationError::OutOfRange {
                what: "max_touches",
                value: self.max_touches as f64,
                allowed: "[initial_touches, 32]",
            });
        }
        Ok(())
    }

    /// Angle `t_k` of initial touch `k` (evenly spread), rad.
    pub fn initial_angle(&self, k: usize) -> f64 {
        self.first_angle_rad + std::f64::consts::TAU * k as f64 / self.initial_touches as f64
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
    /// Foot speed along the approach below which the foot counts as stopped, m/s.
    /// Default 0.05.
    pub speed_threshold_mps: f64,
    /// Consecutive samples both conditions must hold (the debounce); the contact position
    /// is their mean foot position. Default 8.
    pub debounce_samples: u32,
}

impl Default for ContactDetectorSettings {
    fn default() -> Self {
        Self {
            force_threshold_n: 8.0,
            speed_threshold_mps: 0.05,
            debounce_samples: 8,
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
        Ok(())
    }
}

/// Detects a touchdown from the measured foot velocity and the estimated ground force
/// (from the impedance error or the joint-torque residual), with a debounce.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactDetector {
    settings: ContactDetectorSettings,
    count: u32,
    sum_p_W: Vector3<f64>,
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
            sum_p_W: Vector3::zeros(),
        })
    }

    /// Forgets the samples seen so far.
    pub fn reset(&mut self) {
        self.count = 0;
        self.sum_p_W = Vector3::zeros();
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
        let pressed = f_W.dot(n_W) >= self.settings.force_threshold_n;
        let stopped = v_W.dot(n_W).abs() <= self.settings.speed_threshold_mps;
        if pressed && stopped {
            self.count += 1;
            self.sum_p_W += p_W;
            if self.count >= self.settings.debounce_samples {
                let c = self.sum_p_W / self.count as f64;
                self.reset();
                return Ok(Some(c));
            }
        } else {
            self.reset();
        }
        Ok(None)
    }
}
