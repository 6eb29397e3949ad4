//! The whole-body stance controller: trunk PD to a desired wrench, the stance-force
//! SOCP, stance torques `tau = -J_iᵀ f_i` plus gravity compensation, swing-foot
//! Cartesian impedance, and the URDF's torque limits.
//!
//! A stance foot is a sphere of the URDF's foot radius `r`: the ground force acts at the
//! contact point `p_F - r n` (n the cone's normal), which is where the SOCP takes its
//! moment arm and whose Jacobian `J_C = J_F - [lever]x J_w` maps the force to torques.
//!
//! Frames and conventions as in [`crate::wbc::model`]: world W (z up), base B, joint
//! angles ordered by [`Leg::ALL`] then base to foot.

use nalgebra::{Matrix3, SVector, UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use super::Leg;
use super::error::{Result, WbcError, finite_all, in_range};
use super::model::{RobotData, RobotModel, STANDARD_GRAVITY};
use super::socp::{
    ExternalForce, StanceContact, StanceForceSettings, StanceForceSolver, StanceForces,
    StanceProblem, Tracking,
};
use super::state::RobotState;
use crate::estimation::FrictionCone;

/// Settings of the controller. Build with `Default` and change fields;
/// [`ControllerSettings::validate`] (called by [`Controller::new`]) rejects bad values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerSettings {
    /// Trunk position stiffness per world axis, N/m. Default `[1500, 1500, 2000]`.
    pub kp_linear: [f64; 3],
    /// Trunk velocity damping per world axis, N·s/m. Default `[150, 150, 200]`.
    pub kd_linear: [f64; 3],
    /// Trunk orientation stiffness per world axis, N·m/rad. Default `[400, 400, 300]`.
    pub kp_angular: [f64; 3],
    /// Trunk angular-velocity damping per world axis, N·m·s/rad. Default `[40, 40, 30]`.
    pub kd_angular: [f64; 3],
    /// Fraction of each URDF torque limit (`effort`) the controller may command,
    /// in `(0, 1]`. Default 1.
    pub torque_limit_fraction: f64,
    /// Largest force of a swing foot's impedance part `K (p_des - p) + D (v_des - v)`, N
    /// (the feed-forward force is not limited): a swing foot that hits an unseen edge
    /// pushes the robot with at most this. Default 30.
    pub max_swing_impedance_force_n: f64,
    /// Adds the momentum rate of each freely swinging leg ([`SwingCommand::is_free_swing`])
    /// to the trunk's desired wrench,
    /// so that the stance feet supply it instead of the trunk. The leg's joint
    /// accelerations are taken as `q̈ = M(q)⁻¹ Jᵀ F` for its swing force `F` (the torques
    /// beyond gravity compensation, base held still); the wrench is the leg bodies' linear
    /// momentum rate and their angular momentum rate about the robot's centre of mass
    /// ([`super::RobotModel::leg_momentum`]). Without it a fast swing's reaction rocks the
    /// trunk: measured on the compact robot (default field, seed 2), a hind swing at
    /// 1 m/s with impedance forces up to 22 N pitched the trunk by ±0.035 rad and unloaded
    /// the front stance foot opposite it from 33 N to 1 N for 0.15 s, and that foot slid.
    /// Default true.
    pub swing_reaction_feedforward: bool,
    /// Adds each stance leg's own inertial torques to its command, so that the foot pushes
    /// on the ground with the SOCP's force while the trunk accelerates. With the foot
    /// fixed and the base translating with acceleration `a` (world), the leg's joints
    /// accelerate by `q̈ = -J⁻¹ a` (`J` the foot Jacobian in world) and the leg's rows of
    /// the floating-base dynamics need `M_ll q̈ + M_lbᵀ a` more torque than the static
    /// `g - Jᵀ f` (`M_ll`, `M_lb` from [`super::RobotModel::leg_momentum`]: its mass matrix
    /// and linear momentum matrix). `a` is the acceleration the solved forces give: the
    /// trunk PD's request (the desired wrench's force less gravity, over the robot's
    /// mass) plus the part of the desired force the SOCP could not produce, over the mass.
    /// With the request alone, the stance of `tests/sim_standing.rs` swaying on a 0.3 rad
    /// tile with its feet at 3/4 of mu slid 18 mm (0.03 mm with the produced part): the
    /// cones cut the request, and the legs were driven for an acceleration that did not
    /// happen. Rotation and the velocity
    /// (Coriolis) terms are left out. Without it, a leg's inertia takes its share of the
    /// trunk's acceleration from the foot's force. Measured on four feet, flat ground, the
    /// trunk swayed 3 cm at 1.1–1.5 Hz (2.7 m/s² peak; `tests/swing_reaction.rs`), the
    /// true minus the commanded foot force: RMS 0.82 N and largest 1.30 N without, 0.18 N
    /// and 0.35 N with, on the crate's robot (4 kg legs); 0.33 N and 0.62 N without, 0.12 N
    /// and 0.26 N with, on the compact one. On the steep field's walk (crate's robot, seed
    /// 1001) at the end of a centre-of-mass shift at 0.4 m/s, a foot commanded 57 N along
    /// the normal got 48 N with the tangential force it was commanded (31 N), used the
    /// whole of its 0.654 cone and slid 5.4 mm. Default true.
    pub stance_inertia_feedforward: bool,
    /// The stance-force SOCP. Default [`StanceForceSettings::default`] with
    /// `friction_margin_rad` 0.03 (the haptic judge's margin, so that the forces keep room
    /// for tracking error: measured on the compact robot without it, the commanded force
    /// used 0.90–0.94 of the true cone and the contact force 1.00), and `force_error_n`
    /// [`super::DEFAULT_FORCE_ERROR_N`] (the same room, absolute, for lightly loaded feet).
    pub stance: StanceForceSettings,
}

impl Default for ControllerSettings {
    fn default() -> Self {
        Self {
            kp_linear: [1500.0, 1500.0, 2000.0],
            kd_linear: [150.0, 150.0, 200.0],
            kp_angular: [400.0, 400.0, 300.0],
            kd_angular: [40.0, 40.0, 30.0],
            torque_limit_fraction: 1.0,
            max_swing_impedance_force_n: 30.0,
            swing_reaction_feedforward: true,
            stance_inertia_feedforward: true,
            stance: StanceForceSettings {
                friction_margin_rad: 0.03,
                force_error_n: super::DEFAULT_FORCE_ERROR_N,
                ..StanceForceSettings::default()
            },
        }
    }
}

impl ControllerSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`WbcError::NonFinite`] or [`WbcError::OutOfRange`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let gains = [
            ("kp_linear", &self.kp_linear),
            ("kd_linear", &self.kd_linear),
            ("kp_angular", &self.kp_angular),
            ("kd_angular", &self.kd_angular),
        ];
        for (what, g) in gains {
            for &x in g {
                in_range(what, x, 0.0, 1e7, "[0, 1e7]")?;
            }
        }
        in_range(
            "max_swing_impedance_force_n",
            self.max_swing_impedance_force_n,
            0.0,
            1e5,
            "[0, 1e5] N",
        )?;
        in_range(
            "torque_limit_fraction",
            self.torque_limit_fraction,
            1e-6,
            1.0,
            "(0, 1]",
        )?;
        self.stance.validate()
    }
}

/// Where the trunk should be: pose and twist of the base frame B in world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrunkTarget {
    /// Desired base position, world, m.
    pub p_WB: Vector3<f64>,
    /// Desired base orientation.
    pub R_WB: UnitQuaternion<f64>,
    /// Desired base linear velocity, world, m/s.
    pub v_WB: Vector3<f64>,
    /// Desired base angular velocity, world, rad/s.
    pub w_WB: Vector3<f64>,
    /// Feed-forward wrench added to the PD's, about the COM, world: `[N; N·m]`.
    pub wrench_ff: Vector6<f64>,
}

impl TrunkTarget {
    /// Hold a pose still.
    pub fn hold(p_WB: Vector3<f64>, R_WB: UnitQuaternion<f64>) -> Self {
        Self {
            p_WB,
            R_WB,
            v_WB: Vector3::zeros(),
            w_WB: Vector3::zeros(),
            wrench_ff: Vector6::zeros(),
        }
    }
}

/// Cartesian impedance command of a swing foot, world frame:
/// `F = K (p_des - p) + D (v_des - v) + f_ff` is the force the foot applies to what it
/// touches (the ground reaction on the robot is `-F`), realised by `tau = J_legᵀ F`
/// plus the leg's gravity compensation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingCommand {
    /// Desired foot position, world, m.
    pub p_WF_des: Vector3<f64>,
    /// Desired foot velocity, world, m/s.
    pub v_WF_des: Vector3<f64>,
    /// Stiffness `K`, world axes, N/m (symmetric positive semi-definite in use).
    pub stiffness: Matrix3<f64>,
    /// Damping `D`, world axes, N·s/m.
    pub damping: Matrix3<f64>,
    /// Feed-forward force the foot applies to the ground, world, N (`-GRF`).
    pub f_ff_W: Vector3<f64>,
    /// Whether the foot pushes on the ground (a probing foot): the reaction `-F` then
    /// enters the stance-force balance as a known external force at the foot.
    pub pushes_on_ground: bool,
    /// Outward normal of the surface the foot touches, world (unit), when it is in
    /// contact: the force then acts at the sphere foot's contact point `p_F - r n`, and
    /// the torques are those of that point (`None`: at the foot centre, for free swings).
    pub contact_normal_W: Option<Vector3<f64>>,
    /// Bounds of the impedance force's (`K e + D ė`) vertical part, N, below
    /// [`ControllerSettings::max_swing_impedance_force_n`] (`None`: that limit alone). A
    /// leg pushes on the trunk with the opposite of the force it applies to its foot.
    /// Standing on three feet, a lifted foot pulled up (the trunk pulled down at the hip,
    /// beyond the support's edge) unloads the stance foot diagonal to it, and a foot pushed
    /// down unloads the two beside it; a locomotion layer bounds each by what the stance
    /// holds with every foot keeping its force floor
    /// ([`crate::locomotion::ProbeDriver::swing_force_cap`]). The feed-forward `f_ff_W` is
    /// not limited.
    pub vertical_limits: Option<VerticalForceLimits>,
}

/// Bounds of the vertical (world z) part of a swing foot's impedance force, N, each at
/// least 0 ([`SwingCommand::vertical_limits`]). A force beyond either is scaled down whole
/// (its direction kept) until its vertical part meets the bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerticalForceLimits {
    /// The largest upward part (the foot pulled up, the trunk pulled down at the hip), N.
    pub lift_n: f64,
    /// The largest downward part (the foot pushed down, the trunk pushed up), N.
    pub press_n: f64,
}

impl VerticalForceLimits {
    /// `F` (N, world) scaled down whole until its vertical part is within the bounds.
    pub fn apply(&self, F: Vector3<f64>) -> Vector3<f64> {
        let bound = if F.z > 0.0 { self.lift_n } else { self.press_n };
        if F.z.abs() > bound {
            F * (bound / F.z.abs())
        } else {
            F
        }
    }
}

impl SwingCommand {
    /// A free swing: isotropic stiffness (N/m) and damping (N·s/m), no feed-forward.
    pub fn impedance(
        p_WF_des: Vector3<f64>,
        v_WF_des: Vector3<f64>,
        stiffness: f64,
        damping: f64,
    ) -> Self {
        Self {
            p_WF_des,
            v_WF_des,
            stiffness: Matrix3::identity() * stiffness,
            damping: Matrix3::identity() * damping,
            f_ff_W: Vector3::zeros(),
            pushes_on_ground: false,
            contact_normal_W: None,
            vertical_limits: None,
        }
    }

    /// Force-only mode: stiffness and damping zero, the foot applies exactly `f_ff_W`
    /// (N, world) to the ground (used by the haptic explorer while sliding).
    pub fn force_only(f_ff_W: Vector3<f64>, pushes_on_ground: bool) -> Self {
        Self {
            p_WF_des: Vector3::zeros(),
            v_WF_des: Vector3::zeros(),
            stiffness: Matrix3::zeros(),
            damping: Matrix3::zeros(),
            f_ff_W,
            pushes_on_ground,
            contact_normal_W: None,
            vertical_limits: None,
        }
    }

    /// The same command with its impedance force's vertical part bounded
    /// ([`SwingCommand::vertical_limits`]).
    pub fn with_vertical_limits(mut self, limits: VerticalForceLimits) -> Self {
        self.vertical_limits = Some(limits);
        self
    }

    /// Whether this is a swing under impedance alone: no feed-forward force, not pushing
    /// on the ground, not touching a surface. Only then does the controller take the
    /// leg's torques as accelerating the leg
    /// ([`ControllerSettings::swing_reaction_feedforward`]); a foot that presses on the
    /// ground with a feed-forward force (the explorer's settling and slides) does not
    /// accelerate, the ground takes the force.
    pub fn is_free_swing(&self) -> bool {
        !self.pushes_on_ground
            && self.contact_normal_W.is_none()
            && self.f_ff_W.iter().all(|x| *x == 0.0)
    }

    /// The same command with the foot touching a surface of outward normal `normal_W`
    /// (world; normalised here, a zero vector means no contact point correction).
    pub fn touching(mut self, normal_W: Vector3<f64>) -> Self {
        let norm = normal_W.norm();
        self.contact_normal_W = if norm > 0.0 && norm.is_finite() {
            Some(normal_W / norm)
        } else {
            None
        };
        self
    }
}

/// What one leg does this tick.
// Kept by value in a fixed array of four: boxing the larger variant would allocate every tick.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LegCommand {
    /// The foot stands on a foothold with this friction cone.
    Stance(FrictionCone),
    /// The foot swings (or probes) under Cartesian impedance.
    Swing(SwingCommand),
}

/// Everything the controller reads in one tick: the robot's state (one [`RobotState`]
/// sample) and the commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerInput {
    /// The robot's measured state this tick.
    pub state: RobotState,
    /// Trunk target.
    pub trunk: TrunkTarget,
    /// Per leg ([`Leg::index`]): stance or swing.
    pub legs: [LegCommand; 4],
}

/// What the controller commands and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerOutput {
    /// Joint torques, N·m, within the torque limits.
    pub tau: SVector<f64, 12>,
    /// Which joints were clipped to their limit this tick.
    pub saturated: [bool; 12],
    /// The desired wrench about the COM of this tick, world, `[N; N·m]`.
    pub wrench_des: Vector6<f64>,
    /// The stance forces of this tick (`None` when the solver failed).
    pub forces: Option<StanceForces>,
    /// The known external forces on the robot (probing feet) this tick.
    pub external: [Option<ExternalForce>; 4],
    /// True when the SOCP failed and `tau` is the last good command.
    pub held_last_command: bool,
    /// The solver error of this tick, if any.
    pub fault: Option<WbcError>,
}

impl ControllerOutput {
    /// Whether any joint torque was clipped.
    pub fn any_saturated(&self) -> bool {
        self.saturated.iter().any(|&s| s)
    }
}

/// The controller: owns the model, its workspace and the SOCP solver, all set up once;
/// [`Controller::step`] allocates nothing.
#[derive(Debug)]
pub struct Controller {
    model: RobotModel,
    data: RobotData,
    solver: StanceForceSolver,
    settings: ControllerSettings,
    tau_max: SVector<f64, 12>,
    /// Per leg, whether a joint's limit was lowered ([`Controller::limit_joint_torque`]).
    limited_legs: [bool; 4],
    last_good: Option<SVector<f64, 12>>,
    output: ControllerOutput,
    /// The state of the last [`Controller::prepare`], if any.
    state: Option<RobotState>,
}

impl Controller {
    /// Builds the controller for a model.
    ///
    /// # Errors
    /// The errors of [`ControllerSettings::validate`] and [`StanceForceSolver::new`].
    pub fn new(model: RobotModel, settings: ControllerSettings) -> Result<Self> {
        settings.validate()?;
        let solver = StanceForceSolver::new(settings.stance.clone())?;
        let tau_max = model.effort_limits() * settings.torque_limit_fraction;
        let data = model.make_data();
        Ok(Self {
            model,
            data,
            solver,
            settings,
            tau_max,
            limited_legs: [false; 4],
            last_good: None,
            state: None,
            output: ControllerOutput {
                tau: SVector::zeros(),
                saturated: [false; 12],
                wrench_des: Vector6::zeros(),
                forces: None,
                external: [None; 4],
                held_last_command: false,
                fault: None,
            },
        })
    }

    /// A copy that continues exactly as this controller would: the same kinematics, last
    /// state, last output, last good command, torque limits and per-leg normal-force caps,
    /// with the SOCP solver built afresh from its settings (clarabel's solvers cannot be
    /// copied; each tick's solve sets all of their data, so a fresh solver answers as the
    /// used one does).
    ///
    /// # Errors
    /// The errors of [`StanceForceSolver::new`] and
    /// [`StanceForceSolver::set_leg_max_normal_force`] (none for settings this controller
    /// was built with).
    pub fn try_clone(&self) -> Result<Self> {
        let mut solver = StanceForceSolver::new(self.solver.settings().clone())?;
        for leg in Leg::ALL {
            solver.set_leg_max_normal_force(leg, self.solver.leg_max_normal_force(leg))?;
        }
        Ok(Self {
            model: self.model.clone(),
            data: self.data.clone(),
            solver,
            settings: self.settings.clone(),
            tau_max: self.tau_max,
            limited_legs: self.limited_legs,
            last_good: self.last_good,
            output: self.output.clone(),
            state: self.state,
        })
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The kinematics of the last tick.
    pub fn data(&self) -> &RobotData {
        &self.data
    }

    /// The state of the last [`Controller::prepare`], if any.
    pub fn state(&self) -> Option<&RobotState> {
        self.state.as_ref()
    }

    /// The output of the last [`Controller::command`].
    pub fn output(&self) -> &ControllerOutput {
        &self.output
    }

    /// The settings.
    pub fn settings(&self) -> &ControllerSettings {
        &self.settings
    }

    /// Torque limits in use, N·m.
    pub fn torque_limits(&self) -> &SVector<f64, 12> {
        &self.tau_max
    }

    /// Lowers joint `joint`'s torque limit (index as the joint angles) to `limit_nm`
    /// N·m, never raising it: an actuator that gave less than commanded (a weak or hot
    /// motor; the model's `effort` is then too high). From the next command on, the
    /// joint's torque is clipped to it and the stance foot of its leg is capped to the
    /// normal force the lowered limits hold (each tick: the last solved force of the leg,
    /// scaled until its torque from the force plus gravity meets the lowest margin of
    /// its limited joints, times 0.95; [`StanceForceSolver::set_leg_max_normal_force`]).
    ///
    /// # Errors
    /// [`WbcError::OutOfRange`] for a joint index above 11 or a negative limit,
    /// [`WbcError::NonFinite`] for a NaN or infinite one; the limits are then unchanged.
    pub fn limit_joint_torque(&mut self, joint: usize, limit_nm: f64) -> Result<()> {
        if joint >= 12 {
            return Err(WbcError::OutOfRange {
                what: "joint index",
                value: joint as f64,
                allowed: "0..12",
            });
        }
        crate::validate::in_range::<WbcError>(
            "joint torque limit",
            limit_nm,
            0.0,
            f64::MAX,
            ">= 0 N·m",
        )?;
        if limit_nm < self.tau_max[joint] {
            self.tau_max[joint] = limit_nm;
            self.limited_legs[joint / 3] = true;
        }
        Ok(())
    }

    /// The normal-force cap of each stance leg with a lowered joint limit, from its force
    /// of the last solve (see [`Controller::limit_joint_torque`]); `None` for the others.
    fn leg_force_cap(&self, leg: Leg, p_WC: &Vector3<f64>, n: &Vector3<f64>) -> Option<f64> {
        let i = leg.index();
        if !self.limited_legs[i] {
            return None;
        }
        let f = *self.output.forces.as_ref()?.force(leg);
        let f_n = n.dot(&f);
        if f_n <= 0.0 {
            return None;
        }
        // The joint torques of the force alone: -J_Cᵀ f at the contact point.
        let lever = p_WC - self.data.foot_position(leg);
        let moment = lever.cross(&f);
        let mut tau_f = -(self.data.foot_jacobian(leg).transpose() * f);
        for k in 0..3 {
            if let Some(X_WJ) = self.data.joint_pose(leg, k) {
                let axis_W = X_WJ.rotation * self.model.leg(leg).joints[k].axis_J.into_inner();
                tau_f[k] -= axis_W.dot(&moment);
            }
        }
        let g = self.data.gravity_torques(leg);
        let base = self.model.effort_limits() * self.settings.torque_limit_fraction;
        let mut scale = f64::INFINITY;
        for k in 0..3 {
            let j = 3 * i + k;
            if self.tau_max[j] >= base[j] || tau_f[k].abs() < 1e-9 {
                continue;
            }
            // |s tau_f + g| <= L for s >= 0: s <= (L - sign(tau_f) g) / |tau_f|.
            let s = (self.tau_max[j] - tau_f[k].signum() * g[k]) / tau_f[k].abs();
            scale = scale.min(s.max(0.0));
        }
        scale.is_finite().then_some(0.95 * scale * f_n)
    }

    /// The momentum matrices of `leg` at this tick's joint angles.
    fn leg_momentum(&self, leg: Leg) -> super::LegMomentum {
        let q_leg = self
            .data
            .joint_angles()
            .fixed_rows::<3>(3 * leg.index())
            .into_owned();
        self.model.leg_momentum(leg, &q_leg)
    }

    /// The momentum rate of `leg`'s bodies (world; force, then moment about the robot's
    /// centre of mass) under joint torques `tau_F` beyond gravity compensation, base held
    /// still: see [`ControllerSettings::swing_reaction_feedforward`]. Zero if the leg's
    /// mass matrix is singular (a massless leg).
    fn swing_reaction(&self, leg: Leg, tau_F: &Vector3<f64>) -> Vector6<f64> {
        let m = self.leg_momentum(leg);
        let Some(chol) = m.mass_matrix.cholesky() else {
            return Vector6::zeros();
        };
        let qdd = chol.solve(tau_F);
        let X_WB = self.data.base_pose();
        let p_rate = X_WB.rotation * (m.linear * qdd);
        let l_rate_B = X_WB.rotation * (m.angular * qdd);
        let l_rate = l_rate_B + (X_WB.translation.vector - self.data.com()).cross(&p_rate);
        let mut w = Vector6::zeros();
        w.fixed_rows_mut::<3>(0).copy_from(&p_rate);
        w.fixed_rows_mut::<3>(3).copy_from(&l_rate);
        w
    }

    /// The inertial torques of stance leg `leg` (N·m, base to foot) for its foot held
    /// still while the base translates with acceleration `a_W` (world, m/s²): see
    /// [`ControllerSettings::stance_inertia_feedforward`]. Zero where the foot Jacobian is
    /// singular (a straight leg).
    fn stance_inertia(&self, leg: Leg, a_W: &Vector3<f64>) -> Vector3<f64> {
        let J = self.data.foot_jacobian(leg);
        let scale = J.norm();
        let Some(J_inv) = J
            .try_inverse()
            .filter(|_| J.determinant().abs() >= 1e-6 * scale * scale * scale)
        else {
            return Vector3::zeros();
        };
        let m = self.leg_momentum(leg);
        let a_B = self.data.base_pose().rotation.inverse() * a_W;
        let qdd = -(J_inv * a_W);
        m.mass_matrix * qdd + m.linear.transpose() * a_B
    }

    /// The desired wrench about the COM from the trunk PD (gravity included), world,
    /// `[N; N·m]`, for the state and target given, using the COM in `self.data()`.
    fn trunk_wrench(&self, state: &RobotState, t: &TrunkTarget) -> Vector6<f64> {
        let s = &self.settings;
        let input = state;
        let m = self.model.total_mass();
        let e_p = t.p_WB - input.p_WB;
        let e_v = t.v_WB - input.v_WB;
        let e_R = (t.R_WB * input.R_WB.inverse()).scaled_axis();
        let e_w = t.w_WB - input.w_WB;
        let mut w = t.wrench_ff;
        for k in 0..3 {
            w[k] += s.kp_linear[k] * e_p[k] + s.kd_linear[k] * e_v[k];
            w[3 + k] += s.kp_angular[k] * e_R[k] + s.kd_angular[k] * e_w[k];
        }
        w[2] += m * STANDARD_GRAVITY;
        w
    }

    /// One control tick: [`Controller::prepare`] then [`Controller::command`].
    ///
    /// # Errors
    /// As those two.
    pub fn step(&mut self, input: &ControllerInput) -> Result<&ControllerOutput> {
        self.prepare(&input.state)?;
        self.command(&input.trunk, &input.legs)
    }

    /// Takes this tick's measurement and updates the kinematics from it (once per tick;
    /// [`Controller::data`] then holds them for every other consumer of the tick).
    ///
    /// # Errors
    /// [`WbcError::NonFinite`] / [`WbcError::OutOfRange`] naming the bad field of the
    /// state ([`RobotState::validate`]); the controller is then unchanged.
    pub fn prepare(&mut self, state: &RobotState) -> Result<()> {
        state.validate()?;
        self.model
            .update(&mut self.data, &state.p_WB, &state.R_WB, &state.q)?;
        self.state = Some(*state);
        Ok(())
    }

    /// The joint torques for the trunk target and leg commands, from the state of the
    /// last [`Controller::prepare`].
    ///
    /// # Errors
    /// [`WbcError::NonFinite`] for NaN or infinite commands (the controller is then
    /// unchanged), [`WbcError::OutOfRange`] (`state`) when no state was prepared, and the
    /// solver's error when it fails before any good command exists. A solver failure
    /// after a good command is not an error: the output then holds the last good torques,
    /// with `held_last_command` set and `fault` naming the failure.
    pub fn command(
        &mut self,
        trunk: &TrunkTarget,
        legs: &[LegCommand; 4],
    ) -> Result<&ControllerOutput> {
        let Some(state) = self.state else {
            return Err(WbcError::OutOfRange {
                what: "state",
                value: 0.0,
                allowed: "a state given to Controller::prepare first",
            });
        };
        let t = trunk;
        finite_all(
            "trunk target",
            t.p_WB
                .iter()
                .chain(t.R_WB.coords.iter())
                .chain(t.v_WB.iter())
                .chain(t.w_WB.iter())
                .chain(t.wrench_ff.iter()),
        )?;
        for cmd in legs {
            if let LegCommand::Swing(sc) = cmd {
                finite_all(
                    "swing command",
                    sc.p_WF_des
                        .iter()
                        .chain(sc.v_WF_des.iter())
                        .chain(sc.stiffness.iter())
                        .chain(sc.damping.iter())
                        .chain(sc.f_ff_W.iter())
                        .chain(sc.contact_normal_W.iter().flat_map(|n| n.iter()))
                        .chain(
                            sc.vertical_limits
                                .iter()
                                .flat_map(|l| [&l.lift_n, &l.press_n]),
                        ),
                )?;
                if let Some(l) = sc.vertical_limits
                    && (l.lift_n < 0.0 || l.press_n < 0.0)
                {
                    return Err(WbcError::OutOfRange {
                        what: "swing command vertical_limits",
                        value: l.lift_n.min(l.press_n),
                        allowed: "at least 0 N",
                    });
                }
            }
        }
        let input = &state;
        let mut wrench_des = self.trunk_wrench(input, trunk);
        // The PD's force, before the swing legs' reactions are added (the stance supplies
        // those without accelerating the trunk).
        let pd_force_W = wrench_des.fixed_rows::<3>(0).into_owned();
        let mut tau = SVector::<f64, 12>::zeros();
        let mut contacts = [None; 4];
        let mut external = [None; 4];
        let mut ext_list = [ExternalForce {
            p_W: Vector3::zeros(),
            f_W: Vector3::zeros(),
        }; 4];
        let mut n_ext = 0;
        let mut saturated = [false; 12];
        for leg in Leg::ALL {
            let i = leg.index();
            let p_WF = *self.data.foot_position(leg);
            match &legs[i] {
                LegCommand::Stance(cone) => {
                    // A sphere foot touches the ground at `p_F - r n`, not at its centre.
                    let p_WC = p_WF
                        - cone.normal().into_inner()
                            * self.model.leg(leg).foot_radius.unwrap_or(0.0);
                    contacts[i] = Some(StanceContact {
                        p_WF: p_WC,
                        cone: *cone,
                    });
                }
                LegCommand::Swing(sc) => {
                    let J = self.data.foot_jacobian(leg);
                    let qd_leg = input.qd.fixed_rows::<3>(3 * i).into_owned();
                    let v_WF = input.v_WB + input.w_WB.cross(&(p_WF - input.p_WB)) + J * qd_leg;
                    let mut F_imp =
                        sc.stiffness * (sc.p_WF_des - p_WF) + sc.damping * (sc.v_WF_des - v_WF);
                    let limit = self.settings.max_swing_impedance_force_n;
                    if F_imp.norm() > limit {
                        F_imp *= limit / F_imp.norm();
                    }
                    if let Some(l) = &sc.vertical_limits {
                        F_imp = l.apply(F_imp);
                    }
                    let F = F_imp + sc.f_ff_W;
                    let mut tau_leg = J.transpose() * F + self.data.gravity_torques(leg);
                    // In contact, F acts at the sphere's contact point p_F + lever.
                    let lever = sc.contact_normal_W.map_or_else(Vector3::zeros, |n| {
                        -n * self.model.leg(leg).foot_radius.unwrap_or(0.0)
                    });
                    let moment = lever.cross(&F);
                    for k in 0..3 {
                        if let Some(X_WJ) = self.data.joint_pose(leg, k) {
                            let axis_W =
                                X_WJ.rotation * self.model.leg(leg).joints[k].axis_J.into_inner();
                            tau_leg[k] += axis_W.dot(&moment);
                        }
                    }
                    // The swing leg's torques are clipped here, so that its reaction below
                    // is that of the torques it gets.
                    clip_torques(
                        tau_leg.as_mut_slice(),
                        &self.tau_max.as_slice()[3 * i..3 * i + 3],
                        &mut saturated[3 * i..3 * i + 3],
                    );
                    tau.fixed_rows_mut::<3>(3 * i).copy_from(&tau_leg);
                    if self.settings.swing_reaction_feedforward && sc.is_free_swing() {
                        let tau_F = tau_leg - self.data.gravity_torques(leg);
                        wrench_des += self.swing_reaction(leg, &tau_F);
                    }
                    if sc.pushes_on_ground {
                        let e = ExternalForce {
                            p_W: p_WF + lever,
                            f_W: -F,
                        };
                        external[i] = Some(e);
                        ext_list[n_ext] = e;
                        n_ext += 1;
                    }
                }
            }
        }
        let any_stance = contacts.iter().any(Option::is_some);
        for leg in Leg::ALL {
            if !self.limited_legs[leg.index()] {
                continue;
            }
            let cap = contacts[leg.index()].and_then(|c: StanceContact| {
                self.leg_force_cap(leg, &c.p_WF, &c.cone.normal().into_inner())
            });
            self.solver.set_leg_max_normal_force(leg, cap)?;
        }
        let forces = if any_stance {
            let problem = StanceProblem {
                contacts,
                p_WCom: *self.data.com(),
                wrench_des,
                external: &ext_list[..n_ext],
                tracking: Tracking::LeastSquares,
            };
            match self.solver.solve(&problem) {
                Ok(f) => Some(f),
                Err(e) => {
                    let Some(last) = self.last_good else {
                        return Err(e);
                    };
                    let out = &mut self.output;
                    out.tau = last;
                    out.saturated = [false; 12];
                    out.wrench_des = wrench_des;
                    out.forces = None;
                    out.external = external;
                    out.held_last_command = true;
                    out.fault = Some(e);
                    return Ok(&self.output);
                }
            }
        } else {
            None
        };
        if let Some(sol) = &forces {
            // The trunk's acceleration the solved forces give: the ground's total force
            // less the swing legs' reactions and gravity, over the mass.
            let a_trunk_W = if self.settings.stance_inertia_feedforward {
                let produced: Vector3<f64> = Leg::ALL
                    .iter()
                    .filter(|l| contacts[l.index()].is_some())
                    .map(|&l| *sol.force(l))
                    .chain(ext_list[..n_ext].iter().map(|e| e.f_W))
                    .sum();
                let m = self.model.total_mass();
                let reactions = wrench_des.fixed_rows::<3>(0) - pd_force_W;
                Some((produced - reactions - Vector3::z() * (m * STANDARD_GRAVITY)) / m)
            } else {
                None
            };
            for leg in Leg::ALL {
                let i = leg.index();
                if let Some(contact) = &contacts[i] {
                    let f = sol.force(leg);
                    // tau = -J_Cᵀ f for the contact point C = F + lever of the sphere foot:
                    // -J_Fᵀ f minus the joint-axis components of the moment lever × f.
                    let lever = contact.p_WF - self.data.foot_position(leg);
                    let moment = lever.cross(f);
                    let mut tau_leg = -(self.data.foot_jacobian(leg).transpose() * f)
                        + self.data.gravity_torques(leg);
                    if let Some(a_W) = &a_trunk_W {
                        tau_leg += self.stance_inertia(leg, a_W);
                    }
                    for k in 0..3 {
                        if let Some(X_WJ) = self.data.joint_pose(leg, k) {
                            let axis_W =
                                X_WJ.rotation * self.model.leg(leg).joints[k].axis_J.into_inner();
                            tau_leg[k] -= axis_W.dot(&moment);
                        }
                    }
                    tau.fixed_rows_mut::<3>(3 * i).copy_from(&tau_leg);
                }
            }
        }
        clip_torques(tau.as_mut_slice(), self.tau_max.as_slice(), &mut saturated);
        self.last_good = Some(tau);
        let out = &mut self.output;
        out.tau = tau;
        out.saturated = saturated;
        out.wrench_des = wrench_des;
        out.forces = forces;
        out.external = external;
        out.held_last_command = false;
        out.fault = None;
        Ok(&self.output)
    }
}

/// Clips each torque of `tau` to `±lim` (N·m) and marks the clipped ones in `saturated`
/// (marks already set stay set).
fn clip_torques(tau: &mut [f64], lim: &[f64], saturated: &mut [bool]) {
    for ((t, &l), s) in tau.iter_mut().zip(lim).zip(saturated.iter_mut()) {
        if *t > l || *t < -l {
            *s = true;
            *t = t.clamp(-l, l);
        }
    }
}
