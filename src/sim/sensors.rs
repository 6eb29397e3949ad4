//! What a real robot senses: joint encoders, and the trunk pose and twist that an IMU
//! plus a state estimator give, each with a seeded noise model; and the commanded
//! torques. Nothing here comes from the simulator's contact data.

use nalgebra::{SVector, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::error::{Result, in_range};
use crate::wbc::RobotState;

/// Sensor noise: independent zero-mean Gaussian noise, white per sample, with these
/// standard deviations. Build with `Default` and change fields; validated by
/// [`SensorNoiseSettings::validate`] (called when the world is built).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorNoiseSettings {
    /// Master switch: false gives exact readings. Default true.
    pub enabled: bool,
    /// Seed of the noise generator. Default 1.
    pub seed: u64,
    /// Joint angle noise, rad. Default 1e-3.
    pub joint_angle_rad: f64,
    /// Joint rate noise, rad/s. Default 0.02.
    pub joint_velocity_rad_s: f64,
    /// Trunk position noise per world axis, m. Default 5e-4.
    pub trunk_position_m: f64,
    /// Trunk orientation noise, rad: a rotation vector with this deviation per axis
    /// (base frame) composed with the true orientation. Default 1e-3.
    pub trunk_orientation_rad: f64,
    /// Trunk linear velocity noise per world axis, m/s. Default 0.01.
    pub trunk_velocity_m_s: f64,
    /// Trunk angular velocity (gyroscope) noise per world axis, rad/s. Default 0.01
    /// (not fixed by the simulator issue; a typical MEMS gyro is better).
    pub trunk_angular_velocity_rad_s: f64,
}

impl Default for SensorNoiseSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            seed: 1,
            joint_angle_rad: 1e-3,
            joint_velocity_rad_s: 0.02,
            trunk_position_m: 5e-4,
            trunk_orientation_rad: 1e-3,
            trunk_velocity_m_s: 0.01,
            trunk_angular_velocity_rad_s: 0.01,
        }
    }
}

impl SensorNoiseSettings {
    /// No noise at all.
    pub fn off() -> Self {
        Self {
            enabled: false,
            ..Self::default()
        }
    }

    /// These settings with every standard deviation multiplied by `factor` (switch and
    /// seed kept); [`SensorNoiseSettings::validate`] checks the result.
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            joint_angle_rad: self.joint_angle_rad * factor,
            joint_velocity_rad_s: self.joint_velocity_rad_s * factor,
            trunk_position_m: self.trunk_position_m * factor,
            trunk_orientation_rad: self.trunk_orientation_rad * factor,
            trunk_velocity_m_s: self.trunk_velocity_m_s * factor,
            trunk_angular_velocity_rad_s: self.trunk_angular_velocity_rad_s * factor,
            ..self.clone()
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`super::SimError::NonFinite`] or [`super::SimError::OutOfRange`] naming the field.
    pub fn validate(&self) -> Result<()> {
        in_range(
            "joint_angle_rad",
            self.joint_angle_rad,
            0.0,
            1.0,
            "[0, 1] rad",
        )?;
        in_range(
            "joint_velocity_rad_s",
            self.joint_velocity_rad_s,
            0.0,
            100.0,
            "[0, 100] rad/s",
        )?;
        in_range(
            "trunk_position_m",
            self.trunk_position_m,
            0.0,
            1.0,
            "[0, 1] m",
        )?;
        in_range(
            "trunk_orientation_rad",
            self.trunk_orientation_rad,
            0.0,
            1.0,
            "[0, 1] rad",
        )?;
        in_range(
            "trunk_velocity_m_s",
            self.trunk_velocity_m_s,
            0.0,
            100.0,
            "[0, 100] m/s",
        )?;
        in_range(
            "trunk_angular_velocity_rad_s",
            self.trunk_angular_velocity_rad_s,
            0.0,
            100.0,
            "[0, 100] rad/s",
        )
    }
}

/// The noise generator: seeded once, advanced by every sample.
#[derive(Debug, Clone)]
pub(crate) struct SensorNoise {
    settings: SensorNoiseSettings,
    rng: ChaCha8Rng,
}

impl SensorNoise {
    pub(crate) fn new(settings: SensorNoiseSettings) -> Result<Self> {
        settings.validate()?;
        let rng = ChaCha8Rng::seed_from_u64(settings.seed);
        Ok(Self { settings, rng })
    }

    fn gauss(&mut self, sigma: f64) -> f64 {
        let z: f64 = StandardNormal.sample(&mut self.rng);
        sigma * z
    }

    fn gauss3(&mut self, sigma: f64) -> Vector3<f64> {
        Vector3::new(self.gauss(sigma), self.gauss(sigma), self.gauss(sigma))
    }

    /// A noisy sample of the true state at `time_s` with the torques in effect
    /// `tau_applied` (those are known exactly: they are the robot's own command).
    pub(crate) fn sample(
        &mut self,
        time_s: f64,
        truth: &RobotState,
        tau_applied: &SVector<f64, 12>,
    ) -> RobotState {
        let mut s = RobotState {
            time_s,
            tau_applied: *tau_applied,
            ..*truth
        };
        if !self.settings.enabled {
            return s;
        }
        let n = self.settings.clone();
        for i in 0..12 {
            s.q[i] += self.gauss(n.joint_angle_rad);
        }
        for i in 0..12 {
            s.qd[i] += self.gauss(n.joint_velocity_rad_s);
        }
        s.p_WB += self.gauss3(n.trunk_position_m);
        s.R_WB =
            truth.R_WB * UnitQuaternion::from_scaled_axis(self.gauss3(n.trunk_orientation_rad));
        s.v_WB += self.gauss3(n.trunk_velocity_m_s);
        s.w_WB += self.gauss3(n.trunk_angular_velocity_rad_s);
        s
    }
}
