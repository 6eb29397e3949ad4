//! The gait's geometry and the robot's scale, derived from the robot model.
//!
//! What the model supplies: the hip positions, the leg lengths (hip flexion to knee to
//! foot), the foot radius, the joint and torque limits, the mass and the inertia. From
//! them, unless a setting or the robot file overrides it:
//!
//! - **Nominal feet** (base frame x-y): under the hip flexion joint, plus the lateral
//!   offset of the hip-to-thigh link (the foot's `y` with the leg straight, `q = 0`).
//! - **Reach** `L`: thigh plus shank length, averaged over the legs (the length scale).
//! - **Extension** `E`: the longest hip-flexion-to-foot distance the knee's joint range
//!   allows, the least over the legs. It is `L` when the knee can straighten; a knee
//!   stopped short of straight (the compact robot's calf stops 0.92 rad from straight:
//!   0.382 m of its 0.426 m) reaches less.
//! - **Body height** (base origin above the mean of the foot centres): the hip flexion
//!   joint's depth below the base plus [`BODY_HEIGHT_OF_REACH`] `× E`, the fraction at
//!   which the crate's own robot was tuned (0.44 m of its 0.58 m reach): the knee is bent
//!   enough to reach a foothold a stride ahead and a tile's step down.
//! - **Stride**: a quarter of the stance length (front to hind nominal feet), so a hind
//!   foot lands where a front foot stood four cycles before and reuses its exploration.
//! - **Standing pose**: the legs' inverse kinematics to the nominal feet at the body
//!   height, the knee started at the middle of its joint range (so it bends the way its
//!   limits allow, whatever the knee arrangement).
//! - **Stance roll** ([`stance_roll`]): how far a sphere foot's contact rolls along the
//!   ground over one stance, as the base advances a stride over the standing foot and the
//!   shank turns: `r θ × z`, `θ` the shank's rotation between the inverse kinematics with
//!   the foot half a stride ahead of and half a stride behind its nominal position.
//!
//! The **scale** of the robot against the crate's own robot (the reference every default
//! was tuned on) carries those defaults over by dynamic similarity: lengths by the reach
//! ratio, forces, stiffnesses and damping by the mass ratio (equal accelerations for equal
//! errors), the trunk's angular gains by the ratio of the composite inertia per axis, and
//! the centre-of-mass margins by the ratio of the support triangles' inradii.

use nalgebra::{Matrix3, SVector, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::error::{LocomotionError, Result};
use crate::planning::incentre;
use crate::wbc::{Leg, RobotData, RobotModel};

/// Body height as a fraction of the leg's reach (thigh plus shank) below the hip flexion
/// joint: the crate's robot was tuned at 0.44 m of its 0.58 m (0.7586).
pub const BODY_HEIGHT_OF_REACH: f64 = 0.44 / 0.58;

/// The stride is this fraction of the stance length (a quarter: a hind foot then lands
/// on a front foot's old, explored foothold).
pub const STRIDE_OF_STANCE_LENGTH: f64 = 0.25;

/// The largest body height accepted, as a fraction of the hip depth plus the reach:
/// beyond it the legs are nearly straight and cannot reach down a step.
pub const MAX_BODY_HEIGHT_OF_REACH: f64 = 0.95;

/// Facts of a robot model that the gait is derived from (base frame at `q = 0`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotFacts {
    /// Total mass, kg.
    pub mass_kg: f64,
    /// Thigh plus shank length (hip flexion joint to knee to foot point), mean over the
    /// legs, m.
    pub reach_m: f64,
    /// Longest distance from the hip flexion joint to the foot point that the knee's
    /// joint range allows (the knee as straight as its limits let it be), the least over
    /// the legs, m.
    pub extension_m: f64,
    /// Shortest distance from the hip flexion joint to the foot point that the knee's
    /// joint range allows (the knee as folded as its limits let it be), the greatest over
    /// the legs, m: no foot comes closer to its hip than this.
    pub fold_m: f64,
    /// Depth of the hip flexion joints below the base origin, mean, m.
    pub hip_depth_m: f64,
    /// Foot x-y with the leg under its hip flexion joint, base frame, m (LF, RF, LH, RH).
    pub feet_under_hips_B: [[f64; 2]; 4],
    /// Smallest foot-sphere radius, m (0 for point feet).
    pub foot_radius_m: f64,
}

impl RobotFacts {
    /// Reads the facts off a model.
    ///
    /// # Errors
    /// [`LocomotionError::Geometry`] when the legs have no length.
    pub fn of(model: &RobotModel) -> Result<Self> {
        let mut data = model.make_data();
        model.update(
            &mut data,
            &Vector3::zeros(),
            &UnitQuaternion::identity(),
            &SVector::zeros(),
        )?;
        let mut reach = 0.0;
        let mut hip_depth = 0.0;
        let mut feet = [[0.0; 2]; 4];
        let mut radius = f64::INFINITY;
        for leg in Leg::ALL {
            let (Some(hfe), Some(kfe)) = (data.joint_pose(leg, 1), data.joint_pose(leg, 2)) else {
                return Err(LocomotionError::Geometry {
                    reason: format!("leg {} has no joint frames", leg.short_name()),
                });
            };
            let p_hfe = hfe.translation.vector;
            let p_kfe = kfe.translation.vector;
            let p_f = *data.foot_position(leg);
            reach += 0.25 * ((p_kfe - p_hfe).norm() + (p_f - p_kfe).norm());
            hip_depth += 0.25 * (-p_hfe.z);
            feet[leg.index()] = [p_hfe.x, p_f.y];
            radius = radius.min(model.leg(leg).foot_radius.unwrap_or(0.0));
        }
        if reach.is_nan() || reach <= 1e-3 || !reach.is_finite() {
            return Err(LocomotionError::Geometry {
                reason: format!("leg reach {reach} m"),
            });
        }
        let (extension, fold) = knee_limited_extension(model, &mut data)?;
        Ok(Self {
            mass_kg: model.total_mass(),
            reach_m: reach,
            extension_m: extension,
            fold_m: fold,
            hip_depth_m: hip_depth,
            feet_under_hips_B: feet,
            foot_radius_m: if radius.is_finite() { radius } else { 0.0 },
        })
    }

    /// The derived body height, m: the hip depth plus [`BODY_HEIGHT_OF_REACH`] of the
    /// knee-limited extension.
    pub fn derived_body_height_m(&self) -> f64 {
        self.hip_depth_m + BODY_HEIGHT_OF_REACH * self.extension_m
    }

    /// The largest body height the legs can honour, m: [`MAX_BODY_HEIGHT_OF_REACH`] of
    /// the hip depth plus the knee-limited extension.
    pub fn max_body_height_m(&self) -> f64 {
        MAX_BODY_HEIGHT_OF_REACH * (self.hip_depth_m + self.extension_m)
    }
}

/// Knee angles sampled over each knee's joint range to find its straightest pose.
const KNEE_SAMPLES: usize = 256;

/// The longest hip-flexion-to-foot distance each leg's knee range allows, the least over
/// the legs, and the shortest, the greatest over the legs, m: the distance is sampled
/// over the knee's range (other joints at zero; a continuous knee over a full turn). The
/// distance is unimodal in the knee angle (largest with thigh and shank in line), so the
/// samples bracket the longest to within `L (range / 256)² / 8`, below 0.02 mm for any
/// leg under 1 m; the shortest lies at a limit of the range (or at the fold, thigh and
/// shank doubled back), which the samples include.
fn knee_limited_extension(model: &RobotModel, data: &mut RobotData) -> Result<(f64, f64)> {
    let mut best = [0.0f64; 4];
    let mut least = [f64::INFINITY; 4];
    for k in 0..=KNEE_SAMPLES {
        let mut q = SVector::<f64, 12>::zeros();
        for leg in Leg::ALL {
            let knee = &model.leg(leg).joints[2];
            let lo = knee.lower_rad.max(-std::f64::consts::PI);
            let hi = knee.upper_rad.min(std::f64::consts::PI);
            q[3 * leg.index() + 2] = lo + (hi - lo) * (k as f64 / KNEE_SAMPLES as f64);
        }
        model.update(data, &Vector3::zeros(), &UnitQuaternion::identity(), &q)?;
        for leg in Leg::ALL {
            let Some(hfe) = data.joint_pose(leg, 1) else {
                return Err(LocomotionError::Geometry {
                    reason: format!("leg {} has no joint frames", leg.short_name()),
                });
            };
            let d = (data.foot_position(leg) - hfe.translation.vector).norm();
            best[leg.index()] = best[leg.index()].max(d);
            least[leg.index()] = least[leg.index()].min(d);
        }
    }
    let extension = best.iter().copied().fold(f64::INFINITY, f64::min);
    let fold = least.iter().copied().fold(0.0, f64::max);
    if extension.is_nan() || extension <= 1e-3 || !extension.is_finite() {
        return Err(LocomotionError::Geometry {
            reason: format!("leg extension {extension} m"),
        });
    }
    Ok((extension, fold))
}

/// Length and width of the stance `feet` (base frame x-y, by [`crate::wbc::Leg::index`]),
/// m: the mean of the left and right sides' front-to-hind distances, and the mean of the
/// front and hind pairs' left-to-right distances.
pub fn stance_size(feet: &[[f64; 2]; 4]) -> (f64, f64) {
    (
        0.5 * ((feet[0][0] - feet[2][0]) + (feet[1][0] - feet[3][0])),
        0.5 * ((feet[0][1] - feet[1][1]).abs() + (feet[2][1] - feet[3][1]).abs()),
    )
}

/// The smallest inradius of the four support triangles of `feet` (x-y), m.
pub fn min_support_inradius(feet: &[[f64; 2]; 4]) -> f64 {
    let mut r = f64::INFINITY;
    for skip in 0..4 {
        let mut tri = [Vector2::zeros(); 3];
        let mut k = 0;
        for (i, f) in feet.iter().enumerate() {
            if i != skip {
                tri[k] = Vector2::new(f[0], f[1]);
                k += 1;
            }
        }
        r = r.min(incentre(&tri[0], &tri[1], &tri[2]).1);
    }
    r
}

/// Rotational inertia of the whole robot about its centre of mass in configuration
/// `data` (updated), world axes, kg·m².
pub fn composite_inertia(model: &RobotModel, data: &RobotData) -> Matrix3<f64> {
    let com = *data.com();
    let shift = |m: f64, d: Vector3<f64>| m * (Matrix3::identity() * d.dot(&d) - d * d.transpose());
    let X_WB = data.base_pose();
    let b = model.base_inertia();
    let R = X_WB.rotation.to_rotation_matrix();
    let mut I = R.matrix() * b.I_Com * R.matrix().transpose()
        + shift(
            b.mass,
            X_WB * nalgebra::Point3::from(b.p_BCom) - nalgebra::Point3::from(com),
        );
    for leg in Leg::ALL {
        let lm = model.leg(leg);
        for k in 0..3 {
            let Some(X) = data.joint_pose(leg, k) else {
                continue;
            };
            let body = &lm.bodies[k];
            let R = X.rotation.to_rotation_matrix();
            let p = X * nalgebra::Point3::from(body.p_BCom);
            I += R.matrix() * body.I_Com * R.matrix().transpose()
                + shift(body.mass, p - nalgebra::Point3::from(com));
        }
    }
    I
}

/// Joint angles that put each foot at `feet_B` (base frame, m) with the base level at the
/// origin, by damped Newton iterations from a bent-knee guess (knee at the middle of its
/// range, hip flexion at minus half of it).
///
/// # Errors
/// [`LocomotionError::Unhonourable`] (`gait.nominal_feet_B`) when a leg cannot reach its
/// foot within 1e-6 m inside its joint limits.
pub fn standing_pose(model: &RobotModel, feet_B: &[Vector3<f64>; 4]) -> Result<SVector<f64, 12>> {
    let mut data = model.make_data();
    let mut q = SVector::<f64, 12>::zeros();
    for leg in Leg::ALL {
        let lm = model.leg(leg);
        let knee = &lm.joints[2];
        let mid = if knee.lower_rad.is_finite() && knee.upper_rad.is_finite() {
            0.5 * (knee.lower_rad + knee.upper_rad)
        } else {
            -1.2
        };
        let i = 3 * leg.index();
        q[i + 2] = mid;
        q[i + 1] = (-0.5 * mid).clamp(lm.joints[1].lower_rad, lm.joints[1].upper_rad);
    }
    let origin = Vector3::zeros();
    let level = UnitQuaternion::identity();
    for leg in Leg::ALL {
        let li = leg.index();
        let lm = model.leg(leg);
        let target = feet_B[li];
        let mut residual = f64::INFINITY;
        for _ in 0..200 {
            model.update(&mut data, &origin, &level, &q)?;
            let e = target - data.foot_position(leg);
            residual = e.norm();
            if residual < 1e-10 {
                break;
            }
            let J: Matrix3<f64> = *data.foot_jacobian(leg);
            let A = J.transpose() * J + Matrix3::identity() * 1e-6;
            let Some(dq) = A.lu().solve(&(J.transpose() * e)) else {
                break;
            };
            for k in 0..3 {
                let j = &lm.joints[k];
                q[3 * li + k] = (q[3 * li + k] + dq[k]).clamp(j.lower_rad, j.upper_rad);
            }
        }
        if residual > 1e-6 {
            return Err(LocomotionError::Unhonourable {
                key: "gait.nominal_feet_B",
                value: residual,
                limit: format!(
                    "leg {} cannot reach ({:.3}, {:.3}, {:.3}) m in the base frame within its \
                     joint limits (residual {:.4} m)",
                    leg.short_name(),
                    target.x,
                    target.y,
                    target.z,
                    residual
                ),
            });
        }
    }
    Ok(q)
}

/// Each leg's stance roll, base frame x-y, m: the displacement of a sphere foot's contact
/// point along level ground over one stance, as the base advances `stride_m` over the
/// standing foot. A sphere of radius `r` (the leg's own) fixed to the shank rolls without slipping: when
/// the shank turns by the rotation vector `θ` (base frame), the foot centre and its
/// contact move by `r θ × z`. `θ` is the shank's rotation between the legs' inverse
/// kinematics ([`standing_pose`]) with the feet at `feet_B + stride/2 x` (landed, ahead
/// of the hip) and at `feet_B - stride/2 x` (lifting, behind it), the base level.
///
/// The crawl lands an explored foothold behind the stand point where the slides were
/// made, by the centre of the contact's path over a stance, so that the path is centred
/// on the explored point instead of starting there; this is the path before the crawl
/// has measured one ([`super::HapticCrawl::stance_roll`]). It gives 11.5 mm on the
/// crate's robot (radius 0.03 m, stride 0.191 m) and 6.3 mm on the compact one (0.02 m,
/// 0.091 m); measured in walks on flat ground (seed 0, 200 s, every stance), the contact
/// ended 7.3–10.5 mm and 5.1–6.5 mm ahead of where it landed, laterally within 1.4 mm:
/// the trunk does not advance a whole stride over every foot at a level height.
///
/// # Errors
/// [`LocomotionError::Unhonourable`] (`gait.stride_m`) when a leg cannot reach half a
/// stride ahead of or behind its nominal foot within its joint limits.
pub fn stance_roll(
    model: &RobotModel,
    feet_B: &[Vector3<f64>; 4],
    stride_m: f64,
) -> Result<[[f64; 2]; 4]> {
    let unreachable = |_| LocomotionError::Unhonourable {
        key: "gait.stride_m",
        value: stride_m,
        limit: "every foot must reach half a stride ahead of and behind its nominal \
                position within its joint limits"
            .to_string(),
    };
    let shifted =
        |dx: f64| -> [Vector3<f64>; 4] { std::array::from_fn(|i| feet_B[i] + Vector3::x() * dx) };
    let q_landed = standing_pose(model, &shifted(0.5 * stride_m)).map_err(unreachable)?;
    let q_lifting = standing_pose(model, &shifted(-0.5 * stride_m)).map_err(unreachable)?;
    let origin = Vector3::zeros();
    let level = UnitQuaternion::identity();
    let mut landed = model.make_data();
    let mut lifting = model.make_data();
    model.update(&mut landed, &origin, &level, &q_landed)?;
    model.update(&mut lifting, &origin, &level, &q_lifting)?;
    let mut roll = [[0.0; 2]; 4];
    for leg in Leg::ALL {
        let (Some(a), Some(b)) = (landed.joint_pose(leg, 2), lifting.joint_pose(leg, 2)) else {
            return Err(LocomotionError::Internal {
                what: "a leg without its third joint's pose",
            });
        };
        let theta = (b.rotation * a.rotation.inverse()).scaled_axis();
        let d = theta.cross(&Vector3::z()) * model.leg(leg).foot_radius.unwrap_or(0.0);
        roll[leg.index()] = [d.x, d.y];
    }
    Ok(roll)
}
