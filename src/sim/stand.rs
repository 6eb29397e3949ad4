//! A standing configuration on the terrain, consistent with the controller's model:
//! the trunk level at a height above the ground, each foot sphere touching the tile
//! under its nominal position, the joint angles from the model's own leg kinematics.

use nalgebra::{Matrix3, SVector, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::error::{Result, SimError, finite_all, in_range};
use super::robot::RobotConfiguration;
use super::terrain::Terrain;
use crate::wbc::{Leg, RobotModel};

/// Where and how the robot stands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StandingSettings {
    /// Base position in the world `x`-`y` plane, m. Default `[0, 0]`.
    pub base_xy_m: [f64; 2],
    /// Yaw of the level trunk about world z, rad. Default 0.
    pub yaw_rad: f64,
    /// Height of the base origin above the mean terrain height under the feet, m.
    /// Default 0.51 (the nominal stance of `assets/quadruped.urdf`: foot centres 0.48 m
    /// below the base, feet of radius 0.03 m).
    pub base_height_m: f64,
    /// Nominal joint angles whose foot positions (in `x`-`y`) the stance keeps, rad,
    /// ordered by [`Leg::ALL`] then base to foot. Default: HAA 0, HFE +0.6 / KFE -1.2
    /// (front), HFE -0.6 / KFE +1.2 (hind), the URDF's nominal stance.
    pub q_nominal: [f64; 12],
    /// Feet start this far inside the ground along the normal, m (a small preload so the
    /// contacts exist from the first step; negative for a gap). Default 0.
    pub penetration_m: f64,
}

impl Default for StandingSettings {
    fn default() -> Self {
        Self {
            base_xy_m: [0.0, 0.0],
            yaw_rad: 0.0,
            base_height_m: 0.51,
            q_nominal: [
                0.0, 0.6, -1.2, 0.0, 0.6, -1.2, 0.0, -0.6, 1.2, 0.0, -0.6, 1.2,
            ],
            penetration_m: 0.0,
        }
    }
}

impl StandingSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] or [`SimError::OutOfRange`] naming the field.
    pub fn validate(&self) -> Result<()> {
        finite_all("base_xy_m", &self.base_xy_m)?;
        in_range("yaw_rad", self.yaw_rad, -1e3, 1e3, "[-1e3, 1e3] rad")?;
        in_range(
            "base_height_m",
            self.base_height_m,
            0.01,
            10.0,
            "[0.01, 10] m",
        )?;
        finite_all("q_nominal", &self.q_nominal)?;
        in_range(
            "penetration_m",
            self.penetration_m,
            -0.1,
            0.01,
            "[-0.1, 0.01] m",
        )
    }
}

/// The standing configuration: level trunk at `base_height_m` above the mean ground
/// height under the nominal feet, each foot centre at its nominal `x`-`y` and touching
/// its tile (centre `r / n_z` above the plane), joint angles by Newton iterations on the
/// model's leg kinematics.
///
/// # Errors
/// [`SimError::NoTerrain`] when a foot has no tile under it, [`SimError::Unreachable`]
/// when a leg cannot reach its foothold within 1e-9 m, and the settings' errors.
pub fn standing_configuration(
    model: &RobotModel,
    terrain: &Terrain,
    standing: &StandingSettings,
    foot_radius_m: &[f64; 4],
) -> Result<RobotConfiguration> {
    standing.validate()?;
    let R_WB = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), standing.yaw_rad);
    let q0 = SVector::<f64, 12>::from_column_slice(&standing.q_nominal);
    let mut data = model.make_data();
    let p0 = Vector3::new(standing.base_xy_m[0], standing.base_xy_m[1], 0.0);
    model.update(&mut data, &p0, &R_WB, &q0)?;
    // Foot targets: nominal x-y, on the tile under it.
    let mut targets = [Vector3::zeros(); 4];
    let mut mean_ground = 0.0;
    for leg in Leg::ALL {
        let li = leg.index();
        let p = data.foot_position(leg);
        let s = terrain
            .surface_at(p.x, p.y)
            .ok_or(SimError::NoTerrain { x: p.x, y: p.y })?;
        let n_z = s.normal_W.z.max(1e-6);
        targets[li] = Vector3::new(
            p.x,
            p.y,
            s.height_m + (foot_radius_m[li] - standing.penetration_m) / n_z,
        );
        mean_ground += 0.25 * s.height_m;
    }
    let p_WB = Vector3::new(
        standing.base_xy_m[0],
        standing.base_xy_m[1],
        mean_ground + standing.base_height_m,
    );
    let mut q = q0;
    for leg in Leg::ALL {
        let li = leg.index();
        let lm = model.leg(leg);
        let mut residual = f64::INFINITY;
        for _ in 0..100 {
            model.update(&mut data, &p_WB, &R_WB, &q)?;
            let e = targets[li] - data.foot_position(leg);
            residual = e.norm();
            if residual < 1e-12 {
                break;
            }
            let J: Matrix3<f64> = *data.foot_jacobian(leg);
            // Damped least squares: robust near singular (stretched) legs.
            let lambda = 1e-6;
            let A = J.transpose() * J + Matrix3::identity() * lambda;
            let Some(dq) = A.lu().solve(&(J.transpose() * e)) else {
                break;
            };
            for k in 0..3 {
                let j = &lm.joints[k];
                q[3 * li + k] = (q[3 * li + k] + dq[k]).clamp(j.lower_rad, j.upper_rad);
            }
        }
        model.update(&mut data, &p_WB, &R_WB, &q)?;
        residual = residual.min((targets[li] - data.foot_position(leg)).norm());
        if residual > 1e-9 {
            return Err(SimError::Unreachable {
                leg,
                residual_m: residual,
            });
        }
    }
    Ok(RobotConfiguration { p_WB, R_WB, q })
}
