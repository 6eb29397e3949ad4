//! Adapters between the controller (`crate::wbc`) and the simulated robot.
//!
//! [`SphereFootCompensation`]: the controller models a stance foot as a point at the
//! sphere's centre `p_F` and commands `tau = -J_legᵀ f`. A real sphere foot carries the
//! ground reaction `f` at the contact point `c = p_F - r n` (radius `r`, surface normal
//! `n`), so the leg also needs the torques of the moment `(c - p_F) × f = -r n × f`:
//! `tau_k = -w_k · ((c - p_F) × f)` for the leg's joint axes `w_k` (world). On flat
//! ground `f` is nearly along `n` and the moment vanishes; on a 0.3 rad slope it is
//! about 0.75 N·m per foot, and without it the trunk settles about 5 mm off its target.
//! It reads only what a driver has: the sensors, the cones it gave the controller and
//! the forces the controller chose. (It belongs in the controller; it lives here as an
//! adapter so that `wbc` is unchanged.)

use nalgebra::{SVector, Vector3};

use super::error::Result;
use super::sensors::Sensors;
use crate::wbc::{Leg, LegCommand, RobotData, RobotModel, StanceForces};

/// Extra stance torques for sphere feet (see the module docs); owns its kinematics
/// workspace, allocates nothing per call.
#[derive(Debug, Clone)]
pub struct SphereFootCompensation {
    model: RobotModel,
    data: RobotData,
    radius_m: [f64; 4],
}

impl SphereFootCompensation {
    /// For a model and its feet's radii, m (e.g. [`super::SimWorld::foot_radii`]).
    pub fn new(model: &RobotModel, radius_m: [f64; 4]) -> Self {
        Self {
            model: model.clone(),
            data: model.make_data(),
            radius_m,
        }
    }

    /// The extra joint torques, N·m, for the stance legs of `legs` carrying `forces`
    /// (ground reaction forces on the robot, world), at the measured configuration.
    /// Zero for swing legs and when `forces` is `None` (the controller held its command).
    ///
    /// # Errors
    /// The model's error for a NaN or infinite configuration.
    pub fn torques(
        &mut self,
        sensors: &Sensors,
        legs: &[LegCommand; 4],
        forces: Option<&StanceForces>,
    ) -> Result<SVector<f64, 12>> {
        let mut tau = SVector::<f64, 12>::zeros();
        let Some(forces) = forces else {
            return Ok(tau);
        };
        self.model
            .update(&mut self.data, &sensors.p_WB, &sensors.R_WB, &sensors.q)?;
        for leg in Leg::ALL {
            let li = leg.index();
            let LegCommand::Stance(cone) = &legs[li] else {
                continue;
            };
            let f = forces.force(leg);
            let lever: Vector3<f64> = -cone.normal().into_inner() * self.radius_m[li];
            let moment = lever.cross(f);
            for k in 0..3 {
                if let Some(X) = self.data.joint_pose(leg, k) {
                    let w = X.rotation * self.model.leg(leg).joints[k].axis_J.into_inner();
                    tau[3 * li + k] = -w.dot(&moment);
                }
            }
        }
        Ok(tau)
    }
}
