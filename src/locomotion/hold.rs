//! What a joint-level drive holds while the layer has no good robot state.
//!
//! During a sensor dropout the layer refuses the state and the caller keeps applying
//! [`super::TickOutput::tau`] ([`super::HapticCrawl::last_output`]). The layer rides out a
//! gap up to the gait's `max_sensor_gap_s` on those torques alone. Held longer they are
//! open loop: a leg in the air, or a trunk not exactly in balance, drifts while they stay
//! the same (a 1 s dropout of the crate's robot on the wedge field, held torques only,
//! fell). Every motor drive has its own encoder and runs its own loop, so the output also
//! says what the drives do past that time: [`JointHold`]. Once no new command has come for
//! [`JointHold::engage_after_s`], each drive latches its joint angle and holds it with a
//! stiffness and damping derived from the model, on top of the held torque. The robot
//! becomes a statue in that pose: on three legs with the centre of mass inside their
//! triangle (the gait's margin), or on four; the layer stops the walk on its next good
//! sample.

use nalgebra::{SVector, Vector3};

use crate::wbc::{Leg, RobotModel};

use super::LocomotionError;
use super::geometry::RobotFacts;

/// The fraction of the body height a held joint at its torque limit lets the foot move
/// (at the leg's extension). The same tenth as the gait's `max_sensor_gap_s`: the drop
/// after which a stance cannot be trusted to be where it was.
pub const HOLD_DEFLECTION_FRACTION: f64 = 0.1;

/// A joint-space hold for the drives, past [`JointHold::engage_after_s`] without a new
/// command: `tau_i = tau_held_i + kp_i (q_latched_i − q_i) − kd_i qd_i`, clipped to the
/// joint's limit, with `q_latched` each drive's own angle when the hold engaged. Joints
/// ordered as the robot state's `q` (legs in [`Leg::ALL`] order, base to foot).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointHold {
    /// Time without a new command after which the drives hold their pose, s: the gait's
    /// `max_sensor_gap_s`, the longest gap the layer rides out on the held torques alone
    /// (and after which it stops the walk).
    pub engage_after_s: f64,
    /// Stiffness per joint, N·m/rad: the joint's torque limit over the angle that moves the
    /// foot [`HOLD_DEFLECTION_FRACTION`] of the body height at the leg's extension.
    pub kp_nm_per_rad: SVector<f64, 12>,
    /// Damping per joint, N·m·s/rad: critical for the free leg at the standing pose,
    /// `2 sqrt(kp M_ii)` with `M` the leg's joint-space mass matrix.
    pub kd_nms_per_rad: SVector<f64, 12>,
}

impl JointHold {
    /// The hold of `model`, its gains derived at the standing pose `standing_q` (rad) with
    /// the gait's body height `body_height_m` (m), engaging after `engage_after_s` (s).
    ///
    /// # Errors
    /// [`LocomotionError::Geometry`] when the gains or the time come out non-finite or not
    /// positive (a joint without a torque limit or mass, a body height not positive).
    pub fn of_model(
        model: &RobotModel,
        standing_q: &[f64; 12],
        body_height_m: f64,
        engage_after_s: f64,
    ) -> Result<Self, LocomotionError> {
        let facts = RobotFacts::of(model)?;
        let theta_rad = HOLD_DEFLECTION_FRACTION * body_height_m / facts.extension_m;
        let limits = model.effort_limits();
        let mut kp = SVector::<f64, 12>::zeros();
        let mut kd = SVector::<f64, 12>::zeros();
        for leg in Leg::ALL {
            let i = 3 * leg.index();
            let q_leg = Vector3::new(standing_q[i], standing_q[i + 1], standing_q[i + 2]);
            let m = model.leg_mass_matrix(leg, &q_leg);
            for k in 0..3 {
                kp[i + k] = limits[i + k] / theta_rad;
                kd[i + k] = 2.0 * (kp[i + k] * m[(k, k)]).sqrt();
            }
        }
        let good = |v: &SVector<f64, 12>| v.iter().all(|x| x.is_finite() && *x > 0.0);
        let time_ok = engage_after_s.is_finite() && engage_after_s > 0.0;
        if !(theta_rad.is_finite() && theta_rad > 0.0 && time_ok && good(&kp) && good(&kd)) {
            return Err(LocomotionError::Geometry {
                reason: format!(
                    "the joint hold's gains are not finite and positive (deflection \
                     {theta_rad} rad, engaging after {engage_after_s} s; kp {:?}, kd {:?})",
                    kp.as_slice(),
                    kd.as_slice()
                ),
            });
        }
        Ok(Self {
            engage_after_s,
            kp_nm_per_rad: kp,
            kd_nms_per_rad: kd,
        })
    }

    /// The torques a drive applies `held_s` (s) after the last new command `tau_held`
    /// (N·m, not clipped): `tau_held` alone before [`JointHold::engage_after_s`], then
    /// with the joint springs and dampers toward the angles `q_latched` (rad) it latched
    /// on its own measured angles `q` (rad) and velocities `qd` (rad/s).
    pub fn torques(
        &self,
        tau_held: &SVector<f64, 12>,
        held_s: f64,
        q_latched: &SVector<f64, 12>,
        q: &SVector<f64, 12>,
        qd: &SVector<f64, 12>,
    ) -> SVector<f64, 12> {
        if !self.engaged(held_s) {
            return *tau_held;
        }
        tau_held + self.kp_nm_per_rad.component_mul(&(q_latched - q))
            - self.kd_nms_per_rad.component_mul(qd)
    }

    /// Whether the drives hold their pose `held_s` (s) after the last new command.
    pub fn engaged(&self, held_s: f64) -> bool {
        held_s >= self.engage_after_s
    }
}
