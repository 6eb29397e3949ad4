//! [`RobotState`]: the one measurement of the robot that every consumer of a control tick
//! reads — the whole-body controller, the probe driver, the planner's view, the locomotion
//! layer — and that the simulator's sensors produce.
//!
//! A robot's loop samples it once per tick (joint encoders, the state estimator's trunk
//! pose and twist, the torques applied last tick) and hands the same value to everyone,
//! so the kinematics are updated once per tick from one sample.

use nalgebra::{SVector, UnitQuaternion, Vector3};

use super::error::{Result, WbcError};

/// One sample of the robot's state, as a robot driver hands it to its controller.
///
/// Frames: world W (z up), base B (the base link's frame). Joint vectors are ordered by
/// [`super::Leg::ALL`], then base to foot (`q[3 * leg.index() + k]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// Time of the sample, s (the caller's clock; the crate owns none).
    pub time_s: f64,
    /// Base position, world, m.
    pub p_WB: Vector3<f64>,
    /// Base orientation (base frame B in world).
    pub R_WB: UnitQuaternion<f64>,
    /// Linear velocity of the base frame's origin, world, m/s.
    pub v_WB: Vector3<f64>,
    /// Angular velocity of the base, world, rad/s.
    pub w_WB: Vector3<f64>,
    /// Joint angles, rad.
    pub q: SVector<f64, 12>,
    /// Joint rates, rad/s.
    pub qd: SVector<f64, 12>,
    /// The joint torques in effect since the last tick (the last command after the
    /// actuators' limits), N·m.
    pub tau_applied: SVector<f64, 12>,
}

impl RobotState {
    /// A robot at rest at `time_s` in the given configuration: zero twist, zero joint
    /// rates and torques.
    pub fn at_rest(
        time_s: f64,
        p_WB: Vector3<f64>,
        R_WB: UnitQuaternion<f64>,
        q: SVector<f64, 12>,
    ) -> Self {
        Self {
            time_s,
            p_WB,
            R_WB,
            v_WB: Vector3::zeros(),
            w_WB: Vector3::zeros(),
            q,
            qd: SVector::zeros(),
            tau_applied: SVector::zeros(),
        }
    }

    /// Checks every field: all numbers finite, the orientation a unit quaternion (to
    /// 1e-6).
    ///
    /// # Errors
    /// [`WbcError::NonFinite`] naming the field (`time_s`, `p_WB`, `R_WB`, `v_WB`, `w_WB`,
    /// `q`, `qd`, `tau_applied`), or [`WbcError::OutOfRange`] for a quaternion that is not
    /// of unit norm (`R_WB`).
    pub fn validate(&self) -> Result<()> {
        let checks: [(&'static str, bool); 8] = [
            ("time_s", self.time_s.is_finite()),
            ("p_WB", self.p_WB.iter().all(|x| x.is_finite())),
            ("R_WB", self.R_WB.coords.iter().all(|x| x.is_finite())),
            ("v_WB", self.v_WB.iter().all(|x| x.is_finite())),
            ("w_WB", self.w_WB.iter().all(|x| x.is_finite())),
            ("q", self.q.iter().all(|x| x.is_finite())),
            ("qd", self.qd.iter().all(|x| x.is_finite())),
            (
                "tau_applied",
                self.tau_applied.iter().all(|x| x.is_finite()),
            ),
        ];
        for (what, ok) in checks {
            if !ok {
                return Err(WbcError::NonFinite { what });
            }
        }
        let norm = self.R_WB.coords.norm();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(WbcError::OutOfRange {
                what: "R_WB",
                value: norm,
                allowed: "a unit quaternion (norm 1 within 1e-6)",
            });
        }
        Ok(())
    }

    /// Heading of the base: the yaw of its x axis about world z, rad in `(-pi, pi]`.
    pub fn yaw_rad(&self) -> f64 {
        let x = self.R_WB * Vector3::x();
        x.y.atan2(x.x)
    }
}
