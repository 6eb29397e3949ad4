//! Quadruped model from a URDF (immutable [`RobotModel`]) and its kinematics
//! workspace ([`RobotData`]), split as Pinocchio's `Model` + `Data`.
//!
//! The model is built once from any quadruped URDF whose legs are chains of 3 revolute
//! joints. Links joined by fixed joints (foot adapters, inertia links, a massless root)
//! are folded into one rigid body each; meshes are never read. Which link is a foot and
//! which joints form a leg comes from a [`QuadrupedDescription`].
//!
//! Conventions: world frame W with z up and gravity `(0, 0, -9.81)` m/s²; base frame B
//! is the base link's frame; the base twist is `(v_WB, w_WB)`, the linear velocity of
//! B's origin and the angular velocity, both expressed in W. Joint angles are ordered
//! by [`Leg::ALL`], then base to foot (`q[3 * leg.index() + k]`).

use std::collections::HashMap;

use nalgebra::{
    Isometry3, Matrix3, Rotation3, SMatrix, SVector, Translation3, Unit, UnitQuaternion, Vector3,
};
use serde::{Deserialize, Serialize};

use super::Leg;
use super::error::{Result, WbcError, finite_all};

/// Standard gravity, m/s² (world frame: gravity is `(0, 0, -STANDARD_GRAVITY)`).
pub const STANDARD_GRAVITY: f64 = 9.81;

/// Gravity acceleration in the world frame, m/s².
pub fn gravity_W() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -STANDARD_GRAVITY)
}

/// Generalised velocity dimension of the floating-base quadruped: 6 base + 12 joints.
pub const NV: usize = 18;

/// Which URDF elements form one leg.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LegDescription {
    /// The foot link; the foot point is this link's frame origin (for a sphere foot,
    /// its centre).
    pub foot_link: String,
    /// The leg's 3 revolute joints, from the base to the foot (hip ab/ad, hip flexion,
    /// knee for an ANYmal-like leg).
    pub joints: [String; 3],
}

/// Which URDF elements form the quadruped: the floating base link and the 4 legs.
///
/// The default matches `assets/quadruped.urdf` (base `base`, joints `LF_HAA`,
/// `LF_HFE`, `LF_KFE`, foot `LF_FOOT`, and so on for `RF`, `LH`, `RH`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuadrupedDescription {
    /// The link whose frame is the floating base frame B.
    pub base_link: String,
    /// The legs, in the order of [`Leg::ALL`] (LF, RF, LH, RH).
    pub legs: [LegDescription; 4],
}

impl Default for QuadrupedDescription {
    fn default() -> Self {
        let leg = |p: &str| LegDescription {
            foot_link: format!("{p}_FOOT"),
            joints: [format!("{p}_HAA"), format!("{p}_HFE"), format!("{p}_KFE")],
        };
        Self {
            base_link: "base".to_string(),
            legs: [leg("LF"), leg("RF"), leg("LH"), leg("RH")],
        }
    }
}

/// Mass properties of one rigid body, in the body's own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBodyInertia {
    /// Mass, kg (zero for a massless body).
    pub mass: f64,
    /// Centre of mass in the body frame, m (zero for a massless body).
    pub p_BCom: Vector3<f64>,
    /// Rotational inertia about the centre of mass, body-frame axes, kg·m².
    pub I_Com: Matrix3<f64>,
}

impl RigidBodyInertia {
    const ZERO: Self = Self {
        mass: 0.0,
        p_BCom: Vector3::new(0.0, 0.0, 0.0),
        I_Com: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// Adds a body whose COM is at `p` (this body's frame) with inertia `I` about its
    /// COM in this body's axes (parallel-axis theorem).
    fn add(&mut self, mass: f64, p: Vector3<f64>, I: Matrix3<f64>) {
        let total = self.mass + mass;
        if total <= 0.0 {
            return;
        }
        let com = (self.p_BCom * self.mass + p * mass) / total;
        let shift =
            |m: f64, d: Vector3<f64>| m * (Matrix3::identity() * d.dot(&d) - d * d.transpose());
        self.I_Com = self.I_Com + shift(self.mass, self.p_BCom - com) + I + shift(mass, p - com);
        self.p_BCom = com;
        self.mass = total;
    }
}

/// Kinetic terms of one leg, for the generalised-momentum observer and the foot's
/// effective mass: with the base still the kinetic energy is `T = ½ q̇ᵀ M(q) q̇`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegKinetics {
    /// Joint-space mass matrix `M(q)`, kg·m².
    pub mass_matrix: Matrix3<f64>,
    /// Generalised momentum `p = ∂T/∂q̇` (`M(q) q̇` with the base still), N·m·s.
    pub momentum: Vector3<f64>,
    /// `∂T/∂q` (`½ q̇ᵀ (∂M/∂q) q̇ = Cᵀ(q, q̇) q̇` with the base still), N·m: with it the
    /// leg's equation of motion is `ṗ = τ − g(q) + ∂T/∂q + τ_ext`.
    pub dT_dq: Vector3<f64>,
}

/// Momentum matrices of one leg's bodies at given joint angles, in the base frame B with
/// the base held still: the leg's linear momentum is `linear q̇` (N·s) and its angular
/// momentum about the base origin is `angular q̇` (N·m·s). With the joint accelerations
/// `q̈` of a leg in the air, `linear q̈` and `angular q̈` are the rates of change of that
/// momentum: the wrench the rest of the robot must supply to swing the leg
/// ([`RobotModel::leg_momentum`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegMomentum {
    /// Joint-space mass matrix `M(q)`, kg·m² (as [`RobotModel::leg_mass_matrix`]).
    pub mass_matrix: Matrix3<f64>,
    /// `Σ m Jv` over the leg's bodies, base frame, kg·m per rad.
    pub linear: Matrix3<f64>,
    /// `Σ (c × m Jv + I Jω)` over the leg's bodies, about the base origin, base frame,
    /// kg·m² per rad.
    pub angular: Matrix3<f64>,
}

/// One massive body of a leg at given joint angles, base frame
/// (`RobotModel::for_each_leg_body`).
struct LegBody {
    mass: f64,
    c: Vector3<f64>,
    I: Matrix3<f64>,
    Jv: Matrix3<f64>,
    Jw: Matrix3<f64>,
}

/// One revolute joint of a leg.
#[derive(Debug, Clone, PartialEq)]
pub struct JointModel {
    /// The joint's URDF name.
    pub name: String,
    /// Pose of the joint frame J in its parent body's frame P at zero angle.
    pub X_PJ: Isometry3<f64>,
    /// Unit rotation axis in the joint frame.
    pub axis_J: Unit<Vector3<f64>>,
    /// Lower position limit, rad (`-inf` for a continuous joint).
    pub lower_rad: f64,
    /// Upper position limit, rad (`+inf` for a continuous joint).
    pub upper_rad: f64,
    /// Velocity limit, rad/s.
    pub velocity_limit: f64,
    /// Torque limit (URDF `effort`), N·m.
    pub effort_limit: f64,
}

/// One leg: 3 joints, the 3 bodies they move, and the foot point.
#[derive(Debug, Clone, PartialEq)]
pub struct LegModel {
    /// The joints from base to foot.
    pub joints: [JointModel; 3],
    /// Body `k` is moved by joint `k`; its frame is joint `k`'s frame (it rotates with
    /// the joint). Fixed-attached links (foot adapters, the foot) are folded in.
    pub bodies: [RigidBodyInertia; 3],
    /// The foot point in body 2's frame, m.
    pub p_2F: Vector3<f64>,
    /// The foot link's URDF name.
    pub foot_link: String,
    /// Radius of the foot link's collision sphere, m, when it has one.
    pub foot_radius: Option<f64>,
}

/// A box collision shape of the base body, from the URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct BaseCollisionBox {
    /// The link that holds the `<collision>` box: the base link or a link fixed to it.
    pub link: String,
    /// Half extents along the box's own axes, m (half the URDF `size`).
    pub half_extents_m: [f64; 3],
    /// Pose of the box frame C (its centre and axes) in the base frame B: the link's
    /// pose in B times the collision's `<origin>`.
    pub X_BC: Isometry3<f64>,
}

/// Immutable quadruped model, built once from a URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    base_link: String,
    base: RigidBodyInertia,
    base_box: Option<BaseCollisionBox>,
    legs: [LegModel; 4],
    total_mass: f64,
}

/// Preallocated kinematics workspace of a [`RobotModel`]: filled by
/// [`RobotModel::update`], read by the controller. It holds no heap data.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotData {
    X_WB: Isometry3<f64>,
    q: SVector<f64, 12>,
    /// Joint frames in world, per leg, base to foot.
    X_WJ: [[Isometry3<f64>; 3]; 4],
    p_WF: [Vector3<f64>; 4],
    J_leg: [Matrix3<f64>; 4],
    p_WCom: Vector3<f64>,
    tau_gravity: [Vector3<f64>; 4],
}

impl Default for RobotData {
    fn default() -> Self {
        Self {
            X_WB: Isometry3::identity(),
            q: SVector::zeros(),
            X_WJ: [[Isometry3::identity(); 3]; 4],
            p_WF: [Vector3::zeros(); 4],
            J_leg: [Matrix3::zeros(); 4],
            p_WCom: Vector3::zeros(),
            tau_gravity: [Vector3::zeros(); 4],
        }
    }
}

impl RobotData {
    /// Pose of the base frame B in world, as last given to [`RobotModel::update`].
    pub fn base_pose(&self) -> &Isometry3<f64> {
        &self.X_WB
    }

    /// Joint angles, rad, as last given.
    pub fn joint_angles(&self) -> &SVector<f64, 12> {
        &self.q
    }

    /// Foot point of `leg` in world, m.
    pub fn foot_position(&self, leg: Leg) -> &Vector3<f64> {
        &self.p_WF[leg.index()]
    }

    /// Leg Jacobian `J_leg` (3×3): the foot point's world-frame velocity per rate of the
    /// leg's 3 joints (m/s per rad/s), with the base held still. A stance leg carrying
    /// ground reaction force `f` needs the joint torques `-J_legᵀ f`.
    pub fn foot_jacobian(&self, leg: Leg) -> &Matrix3<f64> {
        &self.J_leg[leg.index()]
    }

    /// Pose of joint `k` (0 = hip, 2 = knee) of `leg` in world, after its rotation.
    pub fn joint_pose(&self, leg: Leg, k: usize) -> Option<&Isometry3<f64>> {
        self.X_WJ[leg.index()].get(k)
    }

    /// Centre of mass of the whole robot in world, m.
    pub fn com(&self) -> &Vector3<f64> {
        &self.p_WCom
    }

    /// Gravity-compensation torques of `leg`'s joints, N·m: the torques that hold the
    /// leg's own bodies against gravity (the joint rows of the gravity vector; the same
    /// for a stance and a swing leg).
    pub fn gravity_torques(&self, leg: Leg) -> &Vector3<f64> {
        &self.tau_gravity[leg.index()]
    }
}

fn iso_from_pose(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = pose.xyz.0;
    let [r, p, w] = pose.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, w),
    )
}

fn pose_finite(pose: &urdf_rs::Pose) -> bool {
    pose.xyz
        .0
        .iter()
        .chain(pose.rpy.0.iter())
        .all(|v| v.is_finite())
}

/// Which body a link belongs to: the base body or the body moved by a joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BodyKey {
    Base,
    Joint(usize),
}

impl RobotModel {
    /// Reads a URDF file and builds the model.
    ///
    /// # Errors
    /// [`WbcError::MalformedUrdf`] if the file cannot be read or parsed, and the errors
    /// of [`RobotModel::from_urdf_str`].
    pub fn from_urdf_file(
        path: impl AsRef<std::path::Path>,
        description: &QuadrupedDescription,
    ) -> Result<Self> {
        let text = std::fs::read_to_string(path.as_ref()).map_err(|e| WbcError::MalformedUrdf {
            message: format!("{}: {e}", path.as_ref().display()),
        })?;
        Self::from_urdf_str(&text, description)
    }

    /// The crate's own quadruped (`assets/quadruped.urdf`, embedded at compile time)
    /// with the default description.
    ///
    /// # Errors
    /// None in practice (the asset is tested); the signature keeps the loader's errors.
    pub fn quadruped() -> Result<Self> {
        Self::from_urdf_str(QUADRUPED_URDF, &QuadrupedDescription::default())
    }

    /// Parses URDF text and builds the model.
    ///
    /// # Errors
    /// [`WbcError::MalformedUrdf`] (unparsable text), [`WbcError::NotATree`],
    /// [`WbcError::MissingLink`], [`WbcError::MissingFootLink`],
    /// [`WbcError::MissingJoint`], [`WbcError::NotRevolute`],
    /// [`WbcError::NotThreeJointChain`], [`WbcError::UnassignedJoint`],
    /// [`WbcError::BaseNotAtRoot`], [`WbcError::MissingLimits`],
    /// [`WbcError::InvalidAxis`], [`WbcError::InvalidInertial`],
    /// [`WbcError::NonFiniteUrdf`].
    pub fn from_urdf_str(urdf: &str, description: &QuadrupedDescription) -> Result<Self> {
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| WbcError::MalformedUrdf {
            message: e.to_string(),
        })?;
        Self::from_urdf_robot(&robot, description)
    }

    /// Builds the model from an already parsed urdf-rs robot.
    ///
    /// # Errors
    /// As [`RobotModel::from_urdf_str`], but for parsing.
    pub fn from_urdf_robot(
        robot: &urdf_rs::Robot,
        description: &QuadrupedDescription,
    ) -> Result<Self> {
        let nl = robot.links.len();
        let link_index: HashMap<&str, usize> = robot
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.as_str(), i))
            .collect();
        if link_index.len() != nl {
            return Err(WbcError::NotATree {
                reason: "two links share a name".to_string(),
            });
        }
        let joint_index: HashMap<&str, usize> = robot
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.name.as_str(), i))
            .collect();
        let find_link = |name: &str| {
            link_index
                .get(name)
                .copied()
                .ok_or_else(|| WbcError::MissingLink {
                    link: name.to_string(),
                })
        };

        // Tree structure: parent joint of each link, children of each link.
        let mut parent_joint: Vec<Option<usize>> = vec![None; nl];
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); nl];
        for (ji, joint) in robot.joints.iter().enumerate() {
            if !pose_finite(&joint.origin) || !joint.axis.xyz.0.iter().all(|v| v.is_finite()) {
                return Err(WbcError::NonFiniteUrdf {
                    element: joint.name.clone(),
                });
            }
            let parent = find_link(&joint.parent.link)?;
            let child = find_link(&joint.child.link)?;
            if parent_joint[child].is_some() {
                return Err(WbcError::NotATree {
                    reason: format!("link `{}` has two parent joints", joint.child.link),
                });
            }
            parent_joint[child] = Some(ji);
            children[parent].push(ji);
        }
        let roots: Vec<usize> = (0..nl).filter(|&l| parent_joint[l].is_none()).collect();
        let root = match roots.as_slice() {
            [r] => *r,
            [] => {
                return Err(WbcError::NotATree {
                    reason: "no root link (empty robot or a cycle)".to_string(),
                });
            }
            _ => {
                return Err(WbcError::NotATree {
                    reason: format!(
                        "several root links: {}",
                        roots
                            .iter()
                            .map(|&l| robot.links[l].name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                });
            }
        };

        // Zero-configuration poses relative to the root, and the body of each link.
        let mut X_RL: Vec<Option<Isometry3<f64>>> = vec![None; nl];
        let mut body_of: Vec<BodyKey> = vec![BodyKey::Base; nl];
        X_RL[root] = Some(Isometry3::identity());
        let mut stack = vec![root];
        while let Some(l) = stack.pop() {
            let X = X_RL[l].unwrap_or_else(Isometry3::identity);
            for &ji in &children[l] {
                let joint = &robot.joints[ji];
                let child = link_index[joint.child.link.as_str()];
                X_RL[child] = Some(X * iso_from_pose(&joint.origin));
                body_of[child] = if joint.joint_type == urdf_rs::JointType::Fixed {
                    body_of[l]
                } else {
                    BodyKey::Joint(ji)
                };
                stack.push(child);
            }
        }
        if X_RL.iter().any(Option::is_none) {
            return Err(WbcError::NotATree {
                reason: "some links are not reachable from the root (a cycle)".to_string(),
            });
        }
        let X_RL: Vec<Isometry3<f64>> = X_RL.into_iter().flatten().collect();

        let base_li = find_link(&description.base_link)?;
        if body_of[base_li] != BodyKey::Base {
            return Err(WbcError::BaseNotAtRoot {
                base_link: description.base_link.clone(),
                root_link: robot.links[root].name.clone(),
            });
        }
        // Frame of each body relative to the root at zero configuration.
        let body_frame = |key: BodyKey| -> Isometry3<f64> {
            match key {
                BodyKey::Base => X_RL[base_li],
                BodyKey::Joint(ji) => X_RL[link_index[robot.joints[ji].child.link.as_str()]],
            }
        };

        // Mass properties of each body.
        let inertia_of = |key: BodyKey| -> Result<RigidBodyInertia> {
            let X_RBody = body_frame(key);
            let mut acc = RigidBodyInertia::ZERO;
            for (li, link) in robot.links.iter().enumerate() {
                if body_of[li] != key {
                    continue;
                }
                let (m, p_LC, I_C) = link_inertial(link)?;
                if m == 0.0 {
                    continue;
                }
                let X_BL = X_RBody.inverse() * X_RL[li];
                let X_BC = X_BL * p_LC.0;
                let R_BC = X_BL.rotation.to_rotation_matrix() * p_LC.1;
                let I_B = R_BC.matrix() * I_C * R_BC.matrix().transpose();
                acc.add(m, X_BC.translation.vector, I_B);
            }
            Ok(acc)
        };

        let base = inertia_of(BodyKey::Base)?;
        let base_box = base_collision_box(robot, &body_of, &X_RL, base_li)?;
        let mut total_mass = base.mass;
        let mut used_joints = vec![false; robot.joints.len()];
        let mut legs = Vec::with_capacity(4);
        for (leg, desc) in Leg::ALL.iter().zip(description.legs.iter()) {
            let leg = *leg;
            let mut jis = [0usize; 3];
            for (k, name) in desc.joints.iter().enumerate() {
                jis[k] = *joint_index
                    .get(name.as_str())
                    .ok_or_else(|| WbcError::MissingJoint {
                        leg,
                        joint: name.clone(),
                    })?;
            }
            let foot_li = *link_index.get(desc.foot_link.as_str()).ok_or_else(|| {
                WbcError::MissingFootLink {
                    leg,
                    link: desc.foot_link.clone(),
                }
            })?;
            // Movable joints from the foot up to the base body.
            let mut found = Vec::new();
            let mut l = foot_li;
            while let Some(ji) = parent_joint[l] {
                let joint = &robot.joints[ji];
                if joint.joint_type != urdf_rs::JointType::Fixed {
                    if !matches!(
                        joint.joint_type,
                        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
                    ) {
                        return Err(WbcError::NotRevolute {
                            leg,
                            joint: joint.name.clone(),
                            joint_type: format!("{:?}", joint.joint_type).to_lowercase(),
                        });
                    }
                    found.push(ji);
                }
                l = link_index[joint.parent.link.as_str()];
                if body_of[l] == BodyKey::Base {
                    break;
                }
            }
            found.reverse();
            if found.as_slice() != jis.as_slice() {
                return Err(WbcError::NotThreeJointChain {
                    leg,
                    foot_link: desc.foot_link.clone(),
                    expected: desc.joints.to_vec(),
                    found: found
                        .iter()
                        .map(|&ji| robot.joints[ji].name.clone())
                        .collect(),
                });
            }
            let mut joints = Vec::with_capacity(3);
            let mut bodies = [RigidBodyInertia::ZERO; 3];
            for (k, &ji) in jis.iter().enumerate() {
                let joint = &robot.joints[ji];
                used_joints[ji] = true;
                let parent_key = body_of[link_index[joint.parent.link.as_str()]];
                let X_PJ = body_frame(parent_key).inverse() * body_frame(BodyKey::Joint(ji));
                let axis = Vector3::from(joint.axis.xyz.0);
                let axis_J = Unit::try_new(axis, 1e-12).ok_or_else(|| WbcError::InvalidAxis {
                    joint: joint.name.clone(),
                })?;
                let lim = &joint.limit;
                if ![lim.lower, lim.upper, lim.effort, lim.velocity]
                    .iter()
                    .all(|v| v.is_finite())
                {
                    return Err(WbcError::NonFiniteUrdf {
                        element: joint.name.clone(),
                    });
                }
                if lim.effort.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                    return Err(WbcError::MissingLimits {
                        joint: joint.name.clone(),
                        reason: "no <limit> element or effort <= 0",
                    });
                }
                if lim.velocity.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                    return Err(WbcError::MissingLimits {
                        joint: joint.name.clone(),
                        reason: "velocity limit <= 0",
                    });
                }
                let (lower_rad, upper_rad) = if joint.joint_type == urdf_rs::JointType::Continuous {
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else if lim.lower < lim.upper {
                    (lim.lower, lim.upper)
                } else {
                    return Err(WbcError::MissingLimits {
                        joint: joint.name.clone(),
                        reason: "revolute joint with lower >= upper",
                    });
                };
                bodies[k] = inertia_of(BodyKey::Joint(ji))?;
                total_mass += bodies[k].mass;
                joints.push(JointModel {
                    name: joint.name.clone(),
                    X_PJ,
                    axis_J,
                    lower_rad,
                    upper_rad,
                    velocity_limit: lim.velocity,
                    effort_limit: lim.effort,
                });
            }
            let p_2F = (body_frame(BodyKey::Joint(jis[2])).inverse() * X_RL[foot_li])
                .translation
                .vector;
            let foot_radius =
                robot.links[foot_li]
                    .collision
                    .iter()
                    .find_map(|c| match c.geometry {
                        urdf_rs::Geometry::Sphere { radius } => Some(radius),
                        _ => None,
                    });
            let joints: [JointModel; 3] = joints.try_into().map_err(|_| WbcError::NotATree {
                reason: "internal: leg without 3 joints".to_string(),
            })?;
            legs.push(LegModel {
                joints,
                bodies,
                p_2F,
                foot_link: desc.foot_link.clone(),
                foot_radius,
            });
        }
        if let Some(ji) = (0..robot.joints.len()).find(|&ji| {
            !used_joints[ji] && robot.joints[ji].joint_type != urdf_rs::JointType::Fixed
        }) {
            return Err(WbcError::UnassignedJoint {
                joint: robot.joints[ji].name.clone(),
            });
        }
        let legs: [LegModel; 4] = legs.try_into().map_err(|_| WbcError::NotATree {
            reason: "internal: not 4 legs".to_string(),
        })?;
        Ok(Self {
            base_link: description.base_link.clone(),
            base,
            base_box,
            legs,
            total_mass,
        })
    }

    /// The first box `<collision>` of the base body (the base link first, then the links
    /// fixed to it, in URDF order), or `None` when it has no box. Boxes with a zero or
    /// negative size are skipped.
    pub fn base_box(&self) -> Option<&BaseCollisionBox> {
        self.base_box.as_ref()
    }

    /// Half extents of [`RobotModel::base_box`], m, along the box's own axes (its centre
    /// and axes in the base frame are [`BaseCollisionBox::X_BC`]).
    pub fn base_box_half_extents(&self) -> Option<[f64; 3]> {
        self.base_box.as_ref().map(|b| b.half_extents_m)
    }

    /// Total mass of the robot, kg.
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }

    /// Mass properties of the base body (base link plus everything fixed to it), base frame.
    pub fn base_inertia(&self) -> &RigidBodyInertia {
        &self.base
    }

    /// The base link's URDF name.
    pub fn base_link(&self) -> &str {
        &self.base_link
    }

    /// The model of one leg.
    pub fn leg(&self, leg: Leg) -> &LegModel {
        &self.legs[leg.index()]
    }

    /// Torque limits of all 12 joints, N·m, ordered as the joint angles.
    pub fn effort_limits(&self) -> SVector<f64, 12> {
        SVector::from_fn(|i, _| self.legs[i / 3].joints[i % 3].effort_limit)
    }

    /// A fresh workspace for this model.
    pub fn make_data(&self) -> RobotData {
        RobotData::default()
    }

    /// Computes, for a base pose `p_WB` (m, world) and `R_WB` and joint angles `q`
    /// (rad, ordered by [`Leg::ALL`], base to foot): joint frames, foot positions, leg
    /// Jacobians, the centre of mass and the legs' gravity-compensation torques, into
    /// `data`. Allocates nothing.
    ///
    /// # Errors
    /// [`WbcError::NonFinite`] for NaN or infinite input; `data` is then unchanged.
    pub fn update(
        &self,
        data: &mut RobotData,
        p_WB: &Vector3<f64>,
        R_WB: &UnitQuaternion<f64>,
        q: &SVector<f64, 12>,
    ) -> Result<()> {
        finite_all("base position", p_WB.iter())?;
        finite_all("base orientation", R_WB.coords.iter())?;
        finite_all("joint angles", q.iter())?;
        let X_WB = Isometry3::from_parts(Translation3::from(*p_WB), *R_WB);
        data.X_WB = X_WB;
        data.q = *q;
        let mut mc = X_WB * nalgebra::Point3::from(self.base.p_BCom);
        let mut m_com = mc.coords * self.base.mass;
        let g = STANDARD_GRAVITY;
        for leg in Leg::ALL {
            let li = leg.index();
            let lm = &self.legs[li];
            let mut X = X_WB;
            let mut p_Wc = [Vector3::zeros(); 3];
            for k in 0..3 {
                let jm = &lm.joints[k];
                let rot = UnitQuaternion::from_axis_angle(&jm.axis_J, q[3 * li + k]);
                X = X * jm.X_PJ * Isometry3::from_parts(Translation3::identity(), rot);
                data.X_WJ[li][k] = X;
                p_Wc[k] = (X * nalgebra::Point3::from(lm.bodies[k].p_BCom)).coords;
                m_com += p_Wc[k] * lm.bodies[k].mass;
            }
            let p_WF = (X * nalgebra::Point3::from(lm.p_2F)).coords;
            data.p_WF[li] = p_WF;
            for k in 0..3 {
                let Xk = &data.X_WJ[li][k];
                let w = Xk.rotation * lm.joints[k].axis_J.into_inner();
                let o = Xk.translation.vector;
                data.J_leg[li].set_column(k, &w.cross(&(p_WF - o)));
                let mut tau = 0.0;
                for (j, c) in p_Wc.iter().enumerate().skip(k) {
                    tau += lm.bodies[j].mass * g * w.cross(&(c - o)).z;
                }
                data.tau_gravity[li][k] = tau;
            }
        }
        if self.total_mass > 0.0 {
            mc = nalgebra::Point3::from(m_com / self.total_mass);
        }
        data.p_WCom = mc.coords;
        Ok(())
    }

    /// Joint-space mass matrix `M(q)` of `leg`'s three joints, kg·m² (N·m per rad/s²), at
    /// joint angles `q_leg` (rad, base to foot): the sum over the leg's bodies of
    /// `m Jvᵀ Jv + Jωᵀ I Jω` (COM Jacobians in the base frame). It depends on the leg's
    /// own angles only. Allocates nothing.
    pub fn leg_mass_matrix(&self, leg: Leg, q_leg: &Vector3<f64>) -> Matrix3<f64> {
        self.leg_energy(
            leg,
            q_leg,
            &Vector3::zeros(),
            &Vector3::zeros(),
            &Vector3::zeros(),
        )
        .2
    }

    /// The momentum matrices of `leg`'s bodies at joint angles `q_leg` (rad, base to foot),
    /// base frame: see [`LegMomentum`]. They depend on the leg's own angles only.
    /// Allocates nothing.
    pub fn leg_momentum(&self, leg: Leg, q_leg: &Vector3<f64>) -> LegMomentum {
        let mut out = LegMomentum {
            mass_matrix: Matrix3::zeros(),
            linear: Matrix3::zeros(),
            angular: Matrix3::zeros(),
        };
        self.for_each_leg_body(leg, q_leg, |b| {
            out.mass_matrix += b.Jv.transpose() * b.Jv * b.mass + b.Jw.transpose() * b.I * b.Jw;
            let mJv = b.Jv * b.mass;
            out.linear += mJv;
            out.angular += b.c.cross_matrix() * mJv + b.I * b.Jw;
        });
        out
    }

    /// Calls `f` with each massive body of `leg` at joint angles `q_leg`: its mass, its
    /// centre of mass `c` and inertia `I` about it, and its COM Jacobians `Jv`, `Jω` (all
    /// in the base frame).
    fn for_each_leg_body(&self, leg: Leg, q_leg: &Vector3<f64>, mut f: impl FnMut(&LegBody)) {
        let lm = &self.legs[leg.index()];
        let mut X = Isometry3::identity();
        let mut axes = [Vector3::zeros(); 3];
        let mut origins = [Vector3::zeros(); 3];
        for k in 0..3 {
            let jm = &lm.joints[k];
            let rot = UnitQuaternion::from_axis_angle(&jm.axis_J, q_leg[k]);
            X = X * jm.X_PJ * Isometry3::from_parts(Translation3::identity(), rot);
            axes[k] = X.rotation * jm.axis_J.into_inner();
            origins[k] = X.translation.vector;
            let body = &lm.bodies[k];
            if body.mass <= 0.0 {
                continue;
            }
            let c = (X * nalgebra::Point3::from(body.p_BCom)).coords;
            let R = X.rotation.to_rotation_matrix();
            let I = R.matrix() * body.I_Com * R.matrix().transpose();
            let mut Jv = Matrix3::zeros();
            let mut Jw = Matrix3::zeros();
            for j in 0..=k {
                Jv.set_column(j, &axes[j].cross(&(c - origins[j])));
                Jw.set_column(j, &axes[j]);
            }
            f(&LegBody {
                mass: body.mass,
                c,
                I,
                Jv,
                Jw,
            });
        }
    }

    /// Kinetic energy (J), generalised momentum `∂T/∂q̇` (N·m·s) and mass matrix of `leg`'s
    /// bodies at joint angles `q_leg` and rates `qd_leg`, with the base moving at `v_B`
    /// (its origin's velocity) and `w_B` (angular velocity), both in the base frame.
    fn leg_energy(
        &self,
        leg: Leg,
        q_leg: &Vector3<f64>,
        qd_leg: &Vector3<f64>,
        v_B: &Vector3<f64>,
        w_B: &Vector3<f64>,
    ) -> (f64, Vector3<f64>, Matrix3<f64>) {
        let mut M = Matrix3::zeros();
        let mut p = Vector3::zeros();
        let mut T = 0.0;
        self.for_each_leg_body(leg, q_leg, |b| {
            M += b.Jv.transpose() * b.Jv * b.mass + b.Jw.transpose() * b.I * b.Jw;
            let v = v_B + w_B.cross(&b.c) + b.Jv * qd_leg;
            let w = w_B + b.Jw * qd_leg;
            p += b.Jv.transpose() * v * b.mass + b.Jw.transpose() * (b.I * w);
            T += 0.5 * b.mass * v.norm_squared() + 0.5 * w.dot(&(b.I * w));
        });
        (T, p, M)
    }

    /// The leg's kinetic terms at joint angles `q_leg` (rad) and rates `qd_leg` (rad/s),
    /// base held still: see [`LegKinetics`]. Allocates nothing.
    pub fn leg_kinetics(
        &self,
        leg: Leg,
        q_leg: &Vector3<f64>,
        qd_leg: &Vector3<f64>,
    ) -> LegKinetics {
        self.leg_kinetics_moving_base(leg, q_leg, qd_leg, &Vector3::zeros(), &Vector3::zeros())
    }

    /// The leg's kinetic terms with the base moving at `v_B` (its origin's velocity, m/s)
    /// and `w_B` (angular velocity, rad/s), both in the base frame: the momentum then holds
    /// the base's share, `p = ∂T/∂q̇`, and `∂T/∂q` is taken at that base twist (central
    /// differences of the kinetic energy, step 1e-6 rad). Allocates nothing.
    pub fn leg_kinetics_moving_base(
        &self,
        leg: Leg,
        q_leg: &Vector3<f64>,
        qd_leg: &Vector3<f64>,
        v_B: &Vector3<f64>,
        w_B: &Vector3<f64>,
    ) -> LegKinetics {
        let (_, momentum, M) = self.leg_energy(leg, q_leg, qd_leg, v_B, w_B);
        let h = 1e-6;
        let mut dT_dq = Vector3::zeros();
        for j in 0..3 {
            let mut qp = *q_leg;
            let mut qm = *q_leg;
            qp[j] += h;
            qm[j] -= h;
            let tp = self.leg_energy(leg, &qp, qd_leg, v_B, w_B).0;
            let tm = self.leg_energy(leg, &qm, qd_leg, v_B, w_B).0;
            dT_dq[j] = (tp - tm) / (2.0 * h);
        }
        LegKinetics {
            mass_matrix: M,
            momentum,
            dT_dq,
        }
    }

    /// Floating-base foot Jacobian (3×18) of `leg` at the configuration in `data`: the
    /// foot point's world velocity per generalised velocity `(v_WB, w_WB, qdot)` (base
    /// linear and angular velocity in world, then the 12 joint rates).
    pub fn foot_jacobian_floating(&self, data: &RobotData, leg: Leg) -> SMatrix<f64, 3, NV> {
        let li = leg.index();
        let mut J = SMatrix::<f64, 3, NV>::zeros();
        let r = data.p_WF[li] - data.X_WB.translation.vector;
        J.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        J.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-r.cross_matrix()));
        J.fixed_view_mut::<3, 3>(0, 6 + 3 * li)
            .copy_from(&data.J_leg[li]);
        J
    }
}

/// The first usable box collision of the base body (see [`RobotModel::base_box`]).
fn base_collision_box(
    robot: &urdf_rs::Robot,
    body_of: &[BodyKey],
    X_RL: &[Isometry3<f64>],
    base_li: usize,
) -> Result<Option<BaseCollisionBox>> {
    let X_BR = X_RL[base_li].inverse();
    let order = std::iter::once(base_li)
        .chain((0..robot.links.len()).filter(|&li| li != base_li && body_of[li] == BodyKey::Base));
    for li in order {
        let link = &robot.links[li];
        for c in &link.collision {
            let urdf_rs::Geometry::Box { size } = &c.geometry else {
                continue;
            };
            if !size.0.iter().all(|v| v.is_finite()) || !pose_finite(&c.origin) {
                return Err(WbcError::NonFiniteUrdf {
                    element: link.name.clone(),
                });
            }
            if size.0.iter().any(|&v| v <= 0.0) {
                continue;
            }
            return Ok(Some(BaseCollisionBox {
                link: link.name.clone(),
                half_extents_m: size.0.map(|v| 0.5 * v),
                X_BC: X_BR * X_RL[li] * iso_from_pose(&c.origin),
            }));
        }
    }
    Ok(None)
}

/// The link's inertial: mass, COM pose in the link frame (translation and rotation
/// of the inertia axes), inertia matrix about the COM in those axes.
#[allow(clippy::type_complexity)]
fn link_inertial(
    link: &urdf_rs::Link,
) -> Result<(f64, (Translation3<f64>, Rotation3<f64>), Matrix3<f64>)> {
    let inertial = &link.inertial;
    let i = &inertial.inertia;
    let m = inertial.mass.value;
    let vals = [m, i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz];
    if !vals.iter().all(|v| v.is_finite()) || !pose_finite(&inertial.origin) {
        return Err(WbcError::NonFiniteUrdf {
            element: link.name.clone(),
        });
    }
    if m < 0.0 {
        return Err(WbcError::InvalidInertial {
            link: link.name.clone(),
            reason: "negative mass",
        });
    }
    let I = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    let eig = I.symmetric_eigenvalues();
    let scale = eig.abs().max().max(1e-300);
    if eig.min() < -1e-12 * scale {
        return Err(WbcError::InvalidInertial {
            link: link.name.clone(),
            reason: "inertia matrix not positive semi-definite",
        });
    }
    let X = iso_from_pose(&inertial.origin);
    Ok((m, (X.translation, X.rotation.to_rotation_matrix()), I))
}

/// The text of `assets/quadruped.urdf`.
pub const QUADRUPED_URDF: &str = include_str!("../../assets/quadruped.urdf");
