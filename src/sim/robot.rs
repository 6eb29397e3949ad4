//! The quadruped in rapier: the crate's own [`RobotModel`] (folded URDF) as a multibody
//! with a free trunk and 12 revolute joints, sphere feet, and joint torques applied as
//! equal and opposite link torques.
//!
//! Frames: rapier body `k` of a leg has the frame of the model's joint `k` (after its
//! rotation), exactly as [`RobotModel::update`] chains them (`X_PJ · Rot(axis_J, q)`);
//! the root body's frame is the base frame B shifted to the base's centre of mass (so
//! that rapier's root velocity is the COM velocity), and every conversion goes back to B.

use nalgebra::{Isometry3, SVector, Translation3, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::{
    CoefficientCombineRule, ColliderBuilder, ColliderHandle, ColliderSet, GenericJointBuilder,
    InteractionGroups, JointAxesMask, JointAxis, MassProperties, MultibodyJointHandle,
    MultibodyJointSet, RigidBodyBuilder, RigidBodyHandle, RigidBodySet,
};
use serde::{Deserialize, Serialize};

use super::error::{Result, SimError, in_range};
use super::math::{mat_to_glam, pose_from_glam, pose_to_glam, to_glam};
use crate::wbc::{Leg, RobotModel, RobotState};

/// Settings of the robot's rapier model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotSimSettings {
    /// Friction coefficient of the foot colliders. With the combine rule `Min` on both
    /// sides, the effective coefficient is `min(foot, tile)`, the tile's as long as this is
    /// higher than every tile's. Default 10.
    pub foot_friction: f64,
    /// Radius of a foot sphere when the URDF's foot link has no collision sphere, m.
    /// Default 0.03.
    pub default_foot_radius_m: f64,
    /// The trunk's box collider (so that a fallen robot lands on its trunk rather than
    /// through the ground).
    /// - `None` (the default): the URDF's box, [`RobotModel::base_box`] (the first box
    ///   `<collision>` of the base link or of a link fixed to it), with its centre and axes
    ///   as the URDF places it; no trunk collider when the URDF has no such box.
    /// - `Some(h)`: an explicit override, a box of half extents `h` (m) centred on the
    ///   base frame's origin with the base frame's axes, whatever the URDF says.
    pub trunk_box_half_extents_m: Option<[f64; 3]>,
    /// Whether rapier enforces the URDF's joint position limits. Default true.
    pub joint_limits: bool,
}

impl Default for RobotSimSettings {
    fn default() -> Self {
        Self {
            foot_friction: 10.0,
            default_foot_radius_m: 0.03,
            trunk_box_half_extents_m: None,
            joint_limits: true,
        }
    }
}

impl RobotSimSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`SimError::NonFinite`] or [`SimError::OutOfRange`] naming the field.
    pub fn validate(&self) -> Result<()> {
        in_range("foot_friction", self.foot_friction, 0.0, 1e3, "[0, 1e3]")?;
        in_range(
            "default_foot_radius_m",
            self.default_foot_radius_m,
            1e-3,
            1.0,
            "[1e-3, 1] m",
        )?;
        if let Some(h) = &self.trunk_box_half_extents_m {
            for &x in h {
                in_range("trunk_box_half_extents_m", x, 1e-3, 10.0, "[1e-3, 10] m")?;
            }
        }
        Ok(())
    }
}

/// A configuration of the robot at rest: base pose and joint angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotConfiguration {
    /// Base position, world, m.
    pub p_WB: Vector3<f64>,
    /// Base orientation (base frame B in world).
    pub R_WB: UnitQuaternion<f64>,
    /// Joint angles, rad, ordered by [`Leg::ALL`] then base to foot.
    pub q: SVector<f64, 12>,
}

/// The robot's handles in rapier.
#[derive(Debug, Clone)]
pub(crate) struct SimRobot {
    pub(crate) root: RigidBodyHandle,
    /// Rigid body moved by joint `k` of each leg.
    pub(crate) links: [[RigidBodyHandle; 3]; 4],
    /// Multibody joint handle of joint `k` of each leg.
    joints: [[MultibodyJointHandle; 3]; 4],
    /// Multibody link id of the body moved by joint `k` of each leg.
    link_ids: [[usize; 3]; 4],
    /// Foot colliders.
    pub(crate) feet: [ColliderHandle; 4],
    /// Foot sphere radii, m.
    pub(crate) foot_radius_m: [f64; 4],
    /// Foot points in body 2's frame, m.
    p_2F: [Vector3<f64>; 4],
    /// Joint axes in the child body's frame.
    axis_J: [[Vector3<f64>; 3]; 4],
    /// Base COM in the base frame: the root body's frame is B shifted by it, m.
    p_BCom: Vector3<f64>,
    /// Torque limits, N·m.
    effort_limits: SVector<f64, 12>,
    /// Scratch of the generalised displacement (length = multibody DoFs).
    displacement: Vec<f64>,
}

impl SimRobot {
    /// Builds the multibody from the model; the robot starts at the model's zero
    /// configuration with the base at the origin (call [`SimRobot::set_configuration`]).
    pub(crate) fn build(
        model: &RobotModel,
        settings: &RobotSimSettings,
        groups: InteractionGroups,
        bodies: &mut RigidBodySet,
        colliders: &mut ColliderSet,
        multibody_joints: &mut MultibodyJointSet,
    ) -> Result<Self> {
        settings.validate()?;
        let base = model.base_inertia();
        let p_BCom = base.p_BCom;
        let root = bodies.insert(
            RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .additional_mass_properties(MassProperties::with_inertia_matrix(
                    to_glam(&Vector3::zeros()),
                    base.mass,
                    mat_to_glam(&base.I_Com),
                ))
                .build(),
        );
        // The trunk box in the base frame: the override at B's origin, or the URDF's.
        let trunk_box = match settings.trunk_box_half_extents_m {
            Some(h) => Some((h, Isometry3::identity())),
            None => model.base_box().map(|b| (b.half_extents_m, b.X_BC)),
        };
        if let Some((h, X_BC)) = trunk_box {
            // The root body's frame is B shifted to the base COM.
            let X_RC = Translation3::from(-p_BCom) * X_BC;
            colliders.insert_with_parent(
                ColliderBuilder::cuboid(h[0], h[1], h[2])
                    .position(pose_to_glam(&X_RC))
                    .density(0.0)
                    .friction(0.5)
                    .collision_groups(groups)
                    .build(),
                root,
                bodies,
            );
        }
        let mut links = [[root; 3]; 4];
        let mut joints = [[MultibodyJointHandle::invalid(); 3]; 4];
        let mut feet = [ColliderHandle::invalid(); 4];
        let mut foot_radius_m = [settings.default_foot_radius_m; 4];
        let mut p_2F = [Vector3::zeros(); 4];
        let mut axis_J = [[Vector3::x(); 3]; 4];
        let root_from_base =
            Isometry3::from_parts(Translation3::from(-p_BCom), UnitQuaternion::identity());
        for leg in Leg::ALL {
            let li = leg.index();
            let lm = model.leg(leg);
            let mut parent = root;
            for k in 0..3 {
                let jm = &lm.joints[k];
                let b = &lm.bodies[k];
                let link = bodies.insert(
                    RigidBodyBuilder::dynamic()
                        .can_sleep(false)
                        .additional_mass_properties(MassProperties::with_inertia_matrix(
                            to_glam(&b.p_BCom),
                            b.mass,
                            mat_to_glam(&b.I_Com),
                        ))
                        .build(),
                );
                // Joint frame: rapier's revolute DoF turns about the frame's x axis, so
                // rotate x onto the model's axis; the same rotation on both sides keeps
                // zero angle at the model's zero.
                let axis = jm.axis_J.into_inner();
                let Q =
                    UnitQuaternion::rotation_between(&Vector3::x(), &axis).unwrap_or_else(|| {
                        // axis = -x: a half turn about z.
                        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
                    });
                let Q_iso = Isometry3::from_parts(Translation3::identity(), Q);
                let X_PJ = if k == 0 {
                    root_from_base * jm.X_PJ
                } else {
                    jm.X_PJ
                };
                let mut builder = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                    .local_frame1(pose_to_glam(&(X_PJ * Q_iso)))
                    .local_frame2(pose_to_glam(&Q_iso))
                    .contacts_enabled(false);
                if settings.joint_limits && jm.lower_rad.is_finite() && jm.upper_rad.is_finite() {
                    builder = builder.limits(JointAxis::AngX, [jm.lower_rad, jm.upper_rad]);
                }
                let handle = multibody_joints
                    .insert(parent, link, builder.build(), true)
                    .ok_or(SimError::RobotBuild {
                        reason: "multibody joint refused",
                    })?;
                joints[li][k] = handle;
                links[li][k] = link;
                axis_J[li][k] = axis;
                parent = link;
            }
            let radius = lm.foot_radius.unwrap_or(settings.default_foot_radius_m);
            foot_radius_m[li] = radius;
            p_2F[li] = lm.p_2F;
            feet[li] = colliders.insert_with_parent(
                foot_collider(radius, settings, groups)
                    .translation(to_glam(&lm.p_2F))
                    .build(),
                links[li][2],
                bodies,
            );
        }
        let (mb, _) = multibody_joints
            .get_mut(joints[0][0])
            .ok_or(SimError::RobotBuild {
                reason: "no multibody",
            })?;
        mb.damping_mut().fill(0.0);
        mb.set_self_contacts_enabled(false);
        let ndofs = mb.ndofs();
        let mut link_ids = [[0usize; 3]; 4];
        for (li, leg_links) in links.iter().enumerate() {
            for (k, &h) in leg_links.iter().enumerate() {
                link_ids[li][k] = mb.links().position(|l| l.rigid_body_handle() == h).ok_or(
                    SimError::RobotBuild {
                        reason: "rigid body is not a link of the multibody",
                    },
                )?;
            }
        }
        if ndofs != 18 {
            return Err(SimError::RobotBuild {
                reason: "the multibody does not have 18 degrees of freedom",
            });
        }
        Ok(Self {
            root,
            links,
            joints,
            link_ids,
            feet,
            foot_radius_m,
            p_2F,
            axis_J,
            p_BCom,
            effort_limits: model.effort_limits(),
            displacement: vec![0.0; ndofs],
        })
    }

    /// Torque limits, N·m.
    pub(crate) fn effort_limits(&self) -> &SVector<f64, 12> {
        &self.effort_limits
    }

    /// Scales `leg`'s three torque limits by `factor` (a weak leg).
    pub(crate) fn scale_leg_effort(&mut self, leg: Leg, factor: f64) {
        for k in 0..3 {
            self.effort_limits[3 * leg.index() + k] *= factor;
        }
    }

    /// Puts the robot at rest in a configuration (teleport: velocities zeroed).
    pub(crate) fn set_configuration(
        &mut self,
        config: &RobotConfiguration,
        bodies: &mut RigidBodySet,
        multibody_joints: &mut MultibodyJointSet,
    ) -> Result<()> {
        let X_WB = Isometry3::from_parts(Translation3::from(config.p_WB), config.R_WB);
        let X_WR = X_WB * Translation3::from(self.p_BCom);
        let root = bodies.get_mut(self.root).ok_or(SimError::RobotBuild {
            reason: "root body missing",
        })?;
        root.set_position(pose_to_glam(&X_WR), true);
        let (mb, _) = multibody_joints
            .get_mut(self.joints[0][0])
            .ok_or(SimError::RobotBuild {
                reason: "no multibody",
            })?;
        self.displacement.iter_mut().for_each(|d| *d = 0.0);
        for leg in Leg::ALL {
            let li = leg.index();
            for k in 0..3 {
                let link = mb.link(self.link_ids[li][k]).ok_or(SimError::RobotBuild {
                    reason: "multibody link missing",
                })?;
                let current = link.joint().coords()[3];
                self.displacement[link.assembly_id()] = config.q[3 * li + k] - current;
            }
        }
        mb.apply_displacements(&self.displacement);
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(bodies, true);
        mb.update_rigid_bodies(bodies, true);
        for h in std::iter::once(self.root).chain(self.links.iter().flatten().copied()) {
            if let Some(rb) = bodies.get_mut(h) {
                rb.set_linvel(to_glam(&Vector3::zeros()), true);
                rb.set_angvel(to_glam(&Vector3::zeros()), true);
                rb.reset_forces(true);
                rb.reset_torques(true);
            }
        }
        Ok(())
    }

    /// The true state at `time_s` with the torques in effect `tau`, read from rapier.
    pub(crate) fn state(
        &self,
        bodies: &RigidBodySet,
        multibody_joints: &MultibodyJointSet,
        time_s: f64,
        tau: &SVector<f64, 12>,
    ) -> Result<RobotState> {
        let root = bodies.get(self.root).ok_or(SimError::RobotBuild {
            reason: "root body missing",
        })?;
        let X_WR = pose_from_glam(root.position());
        let X_WB = X_WR * Translation3::from(-self.p_BCom);
        let (mb, _) = multibody_joints
            .get(self.joints[0][0])
            .ok_or(SimError::RobotBuild {
                reason: "no multibody",
            })?;
        // The root's free-joint rates are the root frame origin's (the base COM's) linear
        // velocity and the angular velocity, both in world. (The rigid bodies' own
        // velocities are those of the start of the step: read the multibody's.)
        let vel = mb.generalized_velocity();
        let v_WR = Vector3::new(vel[0], vel[1], vel[2]);
        let w_WB = Vector3::new(vel[3], vel[4], vel[5]);
        let p_WB = X_WB.translation.vector;
        let v_WB = v_WR + w_WB.cross(&(p_WB - X_WR.translation.vector));
        let mut q = SVector::<f64, 12>::zeros();
        let mut qd = SVector::<f64, 12>::zeros();
        for leg in Leg::ALL {
            let li = leg.index();
            for k in 0..3 {
                let link = mb.link(self.link_ids[li][k]).ok_or(SimError::RobotBuild {
                    reason: "multibody link missing",
                })?;
                q[3 * li + k] = link.joint().coords()[3];
                qd[3 * li + k] = vel[link.assembly_id()];
            }
        }
        Ok(RobotState {
            time_s,
            p_WB,
            R_WB: X_WB.rotation,
            v_WB,
            w_WB,
            q,
            qd,
            tau_applied: *tau,
        })
    }

    /// World position of each foot point (sphere centre), m, from rapier's link poses.
    pub(crate) fn foot_positions(&self, bodies: &RigidBodySet) -> [Vector3<f64>; 4] {
        let mut p = [Vector3::zeros(); 4];
        for leg in Leg::ALL {
            let li = leg.index();
            if let Some(rb) = bodies.get(self.links[li][2]) {
                p[li] =
                    (pose_from_glam(rb.position()) * nalgebra::Point3::from(self.p_2F[li])).coords;
            }
        }
        p
    }

    /// Sets this step's user torques: for joint torque `tau`, `+tau a` on the child link
    /// and `-tau a` on the parent, `a` the joint axis in world. Resets all user forces first
    /// (rapier keeps them across steps).
    pub(crate) fn apply_joint_torques(&self, tau: &SVector<f64, 12>, bodies: &mut RigidBodySet) {
        for h in std::iter::once(self.root).chain(self.links.iter().flatten().copied()) {
            if let Some(rb) = bodies.get_mut(h) {
                rb.reset_forces(false);
                rb.reset_torques(false);
            }
        }
        for leg in Leg::ALL {
            let li = leg.index();
            for k in 0..3 {
                let child = self.links[li][k];
                let parent = if k == 0 {
                    self.root
                } else {
                    self.links[li][k - 1]
                };
                let Some(rb) = bodies.get(child) else {
                    continue;
                };
                let a_W = rb.rotation() * to_glam(&self.axis_J[li][k]);
                let torque = a_W * tau[3 * li + k];
                if let Some(rb) = bodies.get_mut(child) {
                    rb.add_torque(torque, false);
                }
                if let Some(rb) = bodies.get_mut(parent) {
                    rb.add_torque(-torque, false);
                }
            }
        }
    }
}

/// The collider of a sphere foot: massless (the link carries the mass), high friction
/// with the combine rule `Min` (the tile's coefficient wins), no restitution.
pub(crate) fn foot_collider(
    radius_m: f64,
    settings: &RobotSimSettings,
    groups: InteractionGroups,
) -> ColliderBuilder {
    ColliderBuilder::ball(radius_m)
        .density(0.0)
        .friction(settings.foot_friction)
        .friction_combine_rule(CoefficientCombineRule::Min)
        .restitution(0.0)
        .collision_groups(groups)
}
