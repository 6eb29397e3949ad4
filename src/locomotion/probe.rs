//! The probing leg's driver: runs an [`Explorer`] on one leg from proprioceptive signals,
//! turns its commands into the controller's [`LegCommand`], and caps the slides' normal
//! force so the stance stays inside its cones.
//!
//! The explorer sees only what a robot without foot sensors has: the foot position and
//! velocity from the joint encoders and trunk state through the model's kinematics
//! ([`foot_motion`]), and the foot force from the leg's dynamics: a generalised-momentum
//! observer ([`LegForceObserver`]) started when the exploration starts, with the foot in
//! the air. The kinematics are the tick's own (the controller's [`RobotData`], updated
//! once from the tick's [`RobotState`]).
//!
//! **The slide force cap, in bounded work per tick.** When the explorer starts settling
//! before a slide, the driver holds it settling ([`Explorer::hold_settling`]) and runs one
//! SOCP per tick: first whether the stance holds the robot without the probe (an
//! exact-wrench [`StanceForceSolver`] solve), then, for each of the four slide directions
//! `±t1, ±t2` of the surface frame, the largest normal force `s` with which the probe may
//! press at the next slide's ratio while the stance forces stay in their cones
//! ([`ProbeCapSolver::at_cap_only`], one 13-variable SOCP maximising `s`; with `s = 0`
//! feasible the whole ramp `[0, s]` is, by convexity). The cap is the smallest of the four
//! times [`ProbeSettings::normal_force_safety`]; then the slide may start. Five solves,
//! five ticks (12.5 ms at 400 Hz), within the explorer's 25 ms settling; each about the
//! cost of the controller's own SOCP.

use nalgebra::{Matrix3, Unit, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use super::error::{LocomotionError, Result};
use crate::estimation::{
    Explorer, ExplorerPhase, ExplorerSettings, FootCommand, FootMeasurement, Tracking,
    surface_frame,
};
use crate::validate::in_range;
use crate::wbc::model::STANDARD_GRAVITY;
use crate::wbc::{
    Leg, LegCommand, LegForceObserver, ObserverSettings, ProbeCapProblem, ProbeCapSolver,
    RobotData, RobotModel, RobotState, StanceContact, StanceForceSettings, StanceForceSolver,
    StanceProblem, SwingCommand, VerticalForceLimits,
};

/// Settings of a probing leg's driver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProbeSettings {
    /// Swing-foot stiffness while approaching and moving between touches, N/m.
    /// Default 1500 (the crate's robot; scaled by the mass ratio when derived).
    pub stiffness_npm: f64,
    /// Swing-foot damping, N·s/m. Default 60.
    pub damping_nspm: f64,
    /// The cap on the slides' normal force is this fraction of the largest normal force
    /// the stance can bear, in (0, 1]. Default 0.6.
    pub normal_force_safety: f64,
    /// The momentum observer that estimates the foot's ground force (touches and
    /// landings are detected from it).
    pub observer: ObserverSettings,
    /// Where the swinging foot's ground force comes from. Default the observer.
    pub force_estimate: ForceEstimate,
}

/// The source of a swinging foot's ground-force estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ForceEstimate {
    /// The generalised-momentum observer on the leg's dynamics ([`LegForceObserver`]).
    #[default]
    Observer,
    /// The static joint-torque residual ([`static_foot_force`]): wrong on a leg that
    /// lags its swing target; kept to measure what the observer changes.
    StaticResidual,
}

/// A joint closer than this to a limit is at it, rad: its limit's torque (which the
/// observer sees as an external torque) is not a ground force.
pub const JOINT_LIMIT_MARGIN_RAD: f64 = 0.02;

/// Whether a joint of `leg` is within [`JOINT_LIMIT_MARGIN_RAD`] of a position limit at the
/// joint angles `q` (rad, all 12).
pub fn leg_at_joint_limit(model: &RobotModel, q: &nalgebra::SVector<f64, 12>, leg: Leg) -> bool {
    model.leg(leg).joints.iter().enumerate().any(|(k, j)| {
        let a = q[3 * leg.index() + k];
        a <= j.lower_rad + JOINT_LIMIT_MARGIN_RAD || a >= j.upper_rad - JOINT_LIMIT_MARGIN_RAD
    })
}

/// The swinging foot's estimated ground force, N, world frame: from the observer or the
/// static residual as `source` says. While a joint of the leg is at a position limit
/// ([`leg_at_joint_limit`]), its torque row holds the stop's reaction, not the ground's: the
/// force is then taken along the approach normal `normal_W`, `f = λ n`, with `λ` fitted
/// to the free joints' external torques alone (`τ_j = J_jᵀ n λ`), so a leg stretched to a
/// stop in the air reads nothing while a foot pressing the ground still reads its push.
pub fn swing_foot_force(
    source: ForceEstimate,
    observer: &LegForceObserver,
    model: &RobotModel,
    data: &RobotData,
    leg: Leg,
    state: &RobotState,
    normal_W: &Vector3<f64>,
) -> Vector3<f64> {
    let f = match source {
        ForceEstimate::Observer => observer.foot_force_W(data),
        ForceEstimate::StaticResidual => static_foot_force(data, leg, state),
    };
    if !leg_at_joint_limit(model, &state.q, leg) {
        return f;
    }
    let tau = match source {
        ForceEstimate::Observer => observer.external_torques(),
        ForceEstimate::StaticResidual => data.foot_jacobian(leg).transpose() * f,
    };
    let J = data.foot_jacobian(leg);
    let (mut num, mut den) = (0.0, 0.0);
    for (k, j) in model.leg(leg).joints.iter().enumerate() {
        let a = state.q[3 * leg.index() + k];
        if a <= j.lower_rad + JOINT_LIMIT_MARGIN_RAD || a >= j.upper_rad - JOINT_LIMIT_MARGIN_RAD {
            continue;
        }
        let g = J.column(k).dot(normal_W);
        num += g * tau[k];
        den += g * g;
    }
    if den <= 1e-12 {
        return Vector3::zeros();
    }
    normal_W * (num / den)
}

impl Default for ProbeSettings {
    fn default() -> Self {
        Self {
            stiffness_npm: 1500.0,
            damping_nspm: 60.0,
            normal_force_safety: 0.6,
            observer: ObserverSettings::default(),
            force_estimate: ForceEstimate::Observer,
        }
    }
}

impl ProbeSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`LocomotionError::OutOfRange`] or [`LocomotionError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        in_range::<LocomotionError>(
            "probe.stiffness_npm",
            self.stiffness_npm,
            1.0,
            1e6,
            "[1, 1e6] N/m",
        )?;
        in_range::<LocomotionError>(
            "probe.damping_nspm",
            self.damping_nspm,
            0.0,
            1e5,
            "[0, 1e5] N s/m",
        )?;
        in_range::<LocomotionError>(
            "probe.normal_force_safety",
            self.normal_force_safety,
            1e-3,
            1.0,
            "(0, 1]",
        )?;
        self.observer.validate()?;
        Ok(())
    }
}

/// What the probing leg's driver measured and did in one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeTick {
    /// The measurement handed to the explorer (world frame).
    pub measurement: FootMeasurement,
    /// The explorer's command.
    pub command: FootCommand,
    /// The probing leg's command for the controller.
    pub leg_command: LegCommand,
    /// SOCPs solved for the force cap this tick (0 or 1).
    pub cap_solves: u32,
}

/// The pending cap computation: the stance and slide it is for, and how far it got.
#[derive(Debug, Clone, Copy)]
struct CapJob {
    contacts: [Option<StanceContact>; 4],
    p_WCom: Vector3<f64>,
    p_W: Vector3<f64>,
    normal_W: Unit<Vector3<f64>>,
    dirs: [Unit<Vector3<f64>>; 4],
    ratio: f64,
    /// 0: the stance without the probe; `1..=4`: the slide directions.
    next: usize,
    best_n: f64,
}

/// Runs an [`Explorer`] on one leg from proprioceptive signals and turns its commands
/// into the controller's [`LegCommand`]; caps the slides' normal force from the stance.
#[derive(Debug)]
pub struct ProbeDriver {
    leg: Leg,
    settings: ProbeSettings,
    explorer: Explorer,
    cap_solver: ProbeCapSolver,
    stance_solver: StanceForceSolver,
    job: Option<CapJob>,
    was_settling: bool,
    min_cap_n: f64,
    weight_n: f64,
    observer: LegForceObserver,
}

impl ProbeDriver {
    /// A driver for `leg` of a robot of `mass_kg` with the explorer's and its own
    /// settings; `stance` are the controller's SOCP settings (so the cap matches what the
    /// controller can do).
    ///
    /// # Errors
    /// Validation errors of the settings.
    pub fn new(
        leg: Leg,
        mass_kg: f64,
        explorer: ExplorerSettings,
        settings: ProbeSettings,
        stance: StanceForceSettings,
    ) -> Result<Self> {
        settings.validate()?;
        in_range::<LocomotionError>("mass_kg", mass_kg, 1e-3, 1e5, "(0, 1e5] kg")?;
        Ok(Self {
            leg,
            explorer: Explorer::new(explorer)?,
            cap_solver: ProbeCapSolver::at_cap_only(stance.clone())?,
            stance_solver: StanceForceSolver::new(stance)?,
            job: None,
            was_settling: false,
            min_cap_n: f64::INFINITY,
            weight_n: mass_kg * STANDARD_GRAVITY,
            observer: LegForceObserver::new(leg, settings.observer)?,
            settings,
        })
    }

    /// The probing leg.
    pub fn leg(&self) -> Leg {
        self.leg
    }

    /// Probes with another leg from the next [`ProbeDriver::start`] on.
    pub fn set_leg(&mut self, leg: Leg) {
        self.leg = leg;
        self.observer.set_leg(leg);
    }

    /// The probing foot's force observer.
    pub fn observer(&self) -> &LegForceObserver {
        &self.observer
    }

    /// The explorer.
    pub fn explorer(&self) -> &Explorer {
        &self.explorer
    }

    /// The largest normal force `s`, N, with which `leg`'s foot may press on the ground
    /// as `press` describes while the stance feet of `legs` (all but `leg`) hold the
    /// weight: the slide cap's SOCP ([`ProbeCapSolver::max_normal_force`]), at most
    /// [`PressRequest::max_normal_force_n`], times [`ProbeSettings::normal_force_safety`].
    /// Zero when the stance does not hold the robot even without the press, or the solve
    /// fails. Two SOCPs.
    pub fn press_cap(
        &mut self,
        model: &RobotModel,
        data: &RobotData,
        legs: &[LegCommand; 4],
        leg: Leg,
        press: &PressRequest,
    ) -> f64 {
        let contacts = stance_contacts(model, data, legs, Some(leg));
        let weight = self.weight_wrench();
        if !self.holds_weight(&contacts, data) {
            return 0.0;
        }
        let r = model.leg(leg).foot_radius.unwrap_or(0.0);
        let problem = ProbeCapProblem {
            contacts,
            p_WCom: *data.com(),
            wrench_des: weight,
            p_W: press.p_W - press.normal_W.into_inner() * r,
            normal_W: press.normal_W,
            slide_dir_W: press.dir_W,
            ratio: press.ratio,
            max_normal_force_n: press.max_normal_force_n,
            other_external: &[],
        };
        let s = self.cap_solver.max_normal_force(&problem).unwrap_or(0.0);
        s * self.settings.normal_force_safety
    }

    /// The bounds of the vertical impedance force, N, of `leg`'s foot (lifted: swinging
    /// or probing) under which the stance feet of `legs` (all but `leg`) hold the weight
    /// with every force inside its cone with the force-error room
    /// ([`crate::wbc::StanceForceSettings::force_error_n`]): the largest downward
    /// ([`VerticalForceLimits::lift_n`]: the foot pulled up) and upward
    /// ([`VerticalForceLimits::press_n`]: the foot pushed down) force on the robot at the
    /// foot the slide cap's SOCP finds ([`ProbeCapSolver::max_normal_force`], ratio 0)
    /// times [`ProbeSettings::normal_force_safety`], each at most `max_n`. `None` when the
    /// stance does not hold the robot even without such a force, or a solve fails (no
    /// bound can be given). Three SOCPs.
    ///
    /// Why: a lifted leg pushes on the trunk with the opposite of the force it applies to
    /// its foot. Standing on three feet, the foot diagonal to the lifted one carries the
    /// part of the weight that the centre of mass's distance inside the opposite edge gives
    /// it, and a pull down on the trunk at the lifted foot, beyond that edge, takes it away.
    /// Seen on the compact robot (steep field, ×1 noise, seed 1001 at 5791011): the probing
    /// foot's retracts between touches, at the controller's impedance limit (11.8 N on that
    /// robot: 30 N scaled by the mass ratio), took the
    /// diagonal foot, on a 0.5 rad tile of mu* 0.65, from 12–35 N to its 1 N floor again and
    /// again; held there for 1.5 s it slid 10 cm, and the robot fell.
    pub fn swing_force_cap(
        &mut self,
        model: &RobotModel,
        data: &RobotData,
        legs: &[LegCommand; 4],
        leg: Leg,
        max_n: f64,
    ) -> Option<VerticalForceLimits> {
        let contacts = stance_contacts(model, data, legs, Some(leg));
        let weight = self.weight_wrench();
        if !self.holds_weight(&contacts, data) {
            return None;
        }
        let p = *data.foot_position(leg);
        let safety = self.settings.normal_force_safety;
        let mut cap = [0.0; 2];
        for (slot, sign) in cap.iter_mut().zip([-1.0, 1.0]) {
            let problem = ProbeCapProblem {
                contacts,
                p_WCom: *data.com(),
                wrench_des: weight,
                p_W: p,
                normal_W: Unit::new_unchecked(Vector3::z() * sign),
                slide_dir_W: Vector3::x_axis(),
                ratio: 0.0,
                max_normal_force_n: max_n / safety,
                other_external: &[],
            };
            *slot = (self.cap_solver.max_normal_force(&problem).ok()? * safety).min(max_n);
        }
        Some(VerticalForceLimits {
            lift_n: cap[0],
            press_n: cap[1],
        })
    }

    /// Whether `contacts` hold the robot's weight (the wrench `[0, 0, W, 0, 0, 0]` about
    /// the centre of mass of `data`) exactly, inside their cones: one SOCP.
    fn holds_weight(&mut self, contacts: &[Option<StanceContact>; 4], data: &RobotData) -> bool {
        self.stance_solver
            .solve(&StanceProblem {
                contacts: *contacts,
                p_WCom: *data.com(),
                wrench_des: self.weight_wrench(),
                external: &[],
                tracking: crate::wbc::Tracking::Exact,
            })
            .is_ok()
    }

    /// The wrench that holds the robot's weight, `[0, 0, W, 0, 0, 0]` (N; N·m about the
    /// centre of mass), world.
    fn weight_wrench(&self) -> Vector6<f64> {
        Vector6::new(0.0, 0.0, self.weight_n, 0.0, 0.0, 0.0)
    }

    /// The smallest normal-force cap set so far in this exploration, N (infinite before
    /// the first slide).
    pub fn min_normal_force_cap(&self) -> f64 {
        self.min_cap_n
    }

    /// Starts exploring around `p_star_W` (world, m) from the foot's position in `data`
    /// at `time_s`. The foot must be in the air: the force observer starts from zero.
    ///
    /// # Errors
    /// The explorer's errors for bad input (state unchanged).
    pub fn start(&mut self, p_star_W: Vector3<f64>, data: &RobotData, time_s: f64) -> Result<()> {
        let p = *data.foot_position(self.leg);
        self.explorer.start(p_star_W, p, Vector3::z(), time_s)?;
        self.observer.reset();
        self.was_settling = false;
        self.job = None;
        self.min_cap_n = f64::INFINITY;
        Ok(())
    }

    /// One tick: measures, advances the force cap by at most one SOCP, steps the
    /// explorer, and returns the probing leg's command. `data` holds this tick's
    /// kinematics of `state`; `stance` are the other legs' commands (their cones).
    ///
    /// # Errors
    /// Explorer and SOCP-setup errors.
    pub fn tick(
        &mut self,
        model: &RobotModel,
        data: &RobotData,
        state: &RobotState,
        stance: &[LegCommand; 4],
    ) -> Result<ProbeTick> {
        let (p, v) = foot_motion(data, self.leg, state);
        self.observer.update(model, data, state)?;
        let f = swing_foot_force(
            self.settings.force_estimate,
            &self.observer,
            model,
            data,
            self.leg,
            state,
            &self.explorer.normal_guess(),
        );
        let measurement = FootMeasurement {
            time_s: state.time_s,
            position_W: p,
            velocity_W: v,
            force_W: f,
        };
        let settling = self.explorer.phase() == ExplorerPhase::Settling;
        if settling && !self.was_settling {
            self.begin_cap(model, data, stance, &p);
        }
        self.was_settling = settling;
        let cap_solves = if self.job.is_some() {
            self.advance_cap()?;
            1
        } else {
            0
        };
        self.explorer.hold_settling(self.job.is_some());
        let command = self.explorer.step(&measurement)?;
        let k = self.settings.stiffness_npm;
        let d = self.settings.damping_nspm;
        let swing = match command.tracking {
            Tracking::Impedance => SwingCommand {
                f_ff_W: command.force_W,
                ..SwingCommand::impedance(command.position_W, command.velocity_W, k, d)
            },
            Tracking::ForceOnly => SwingCommand::force_only(command.force_W, true)
                .touching(self.explorer.estimate().normal_W.into_inner()),
        };
        Ok(ProbeTick {
            measurement,
            command,
            leg_command: LegCommand::Swing(swing),
            cap_solves,
        })
    }

    /// Snapshots the stance and the coming slide for the cap.
    fn begin_cap(
        &mut self,
        model: &RobotModel,
        data: &RobotData,
        stance: &[LegCommand; 4],
        p_W: &Vector3<f64>,
    ) {
        let contacts = stance_contacts(model, data, stance, Some(self.leg));
        let normal_W = self.explorer.estimate().normal_W;
        let m = slide_effective_mass(
            model,
            data,
            self.leg,
            &self.explorer.slide_direction(),
            &normal_W,
        );
        if let Some(m) = m {
            // Only a mass outside (0, 1e4] kg is refused: the explorer keeps its default.
            let _ = self.explorer.set_slide_effective_mass(m);
        }
        let frame = surface_frame(&normal_W);
        let t1 = Unit::new_normalize(frame.matrix().column(0).into_owned());
        let t2 = Unit::new_normalize(frame.matrix().column(1).into_owned());
        let r = model.leg(self.leg).foot_radius.unwrap_or(0.0);
        self.job = Some(CapJob {
            contacts,
            p_WCom: *data.com(),
            p_W: p_W - normal_W.into_inner() * r,
            normal_W,
            dirs: [t1, -t1, t2, -t2],
            ratio: self.explorer.friction().next_ratio(),
            next: 0,
            best_n: f64::INFINITY,
        });
    }

    /// One SOCP of the pending cap; sets the cap when the job is complete.
    fn advance_cap(&mut self) -> Result<()> {
        let Some(mut job) = self.job else {
            return Ok(());
        };
        let weight = self.weight_wrench();
        let max = self.explorer.settings().slide.max_normal_force_n;
        let finished = if job.next == 0 {
            // Does the stance hold the robot without the probe at all?
            let problem = StanceProblem {
                contacts: job.contacts,
                p_WCom: job.p_WCom,
                wrench_des: weight,
                external: &[],
                tracking: crate::wbc::Tracking::Exact,
            };
            if self.stance_solver.solve(&problem).is_err() {
                // Not even without the probe: press as lightly as the explorer allows.
                job.best_n = 0.0;
                true
            } else {
                false
            }
        } else {
            let problem = ProbeCapProblem {
                contacts: job.contacts,
                p_WCom: job.p_WCom,
                wrench_des: weight,
                p_W: job.p_W,
                normal_W: job.normal_W,
                slide_dir_W: job.dirs[job.next - 1],
                ratio: job.ratio,
                max_normal_force_n: max,
                other_external: &[],
            };
            // An error (no force of the slide can be held): press as lightly as allowed.
            let s = self.cap_solver.max_normal_force(&problem).unwrap_or(0.0);
            job.best_n = job.best_n.min(s);
            job.next == job.dirs.len() || job.best_n <= 0.0
        };
        job.next += 1;
        if finished {
            let cap = (job.best_n.min(max) * self.settings.normal_force_safety).max(1.0);
            self.explorer.set_normal_force_cap(cap)?;
            self.min_cap_n = self.min_cap_n.min(self.explorer.normal_force_cap());
            self.job = None;
        } else {
            self.job = Some(job);
        }
        Ok(())
    }
}

/// The effective mass of `leg`'s foot along the slide direction `dir_W` with its motion
/// along the surface normal `normal_W` held by the ground, kg: `1 / (dᵀΦd − (dᵀΦn)² /
/// (nᵀΦn))` with the foot's mobility `Φ = J M⁻¹ Jᵀ` (leg Jacobian and joint-space mass
/// matrix, base held still: a heavy standing trunk). `None` where `M` or the constrained
/// mobility is singular.
pub fn slide_effective_mass(
    model: &RobotModel,
    data: &RobotData,
    leg: Leg,
    dir_W: &Vector3<f64>,
    normal_W: &Unit<Vector3<f64>>,
) -> Option<f64> {
    let q = data
        .joint_angles()
        .fixed_rows::<3>(3 * leg.index())
        .into_owned();
    let M = model.leg_mass_matrix(leg, &q);
    let J = data.foot_jacobian(leg);
    let phi = J * M.try_inverse()? * J.transpose();
    let n = normal_W.into_inner();
    let nn = n.dot(&(phi * n));
    if nn <= 0.0 {
        return None;
    }
    let dd = dir_W.dot(&(phi * dir_W)) - dir_W.dot(&(phi * n)).powi(2) / nn;
    (dd > 0.0 && dd.is_finite()).then(|| 1.0 / dd)
}

/// The stance contacts of the legs commanded `Stance` (all but `except`): the sphere
/// feet's contact points (centre minus the radius along the cone's normal) with their
/// cones, from the kinematics in `data`.
pub fn stance_contacts(
    model: &RobotModel,
    data: &RobotData,
    legs: &[LegCommand; 4],
    except: Option<Leg>,
) -> [Option<StanceContact>; 4] {
    let mut contacts = [None; 4];
    for leg in Leg::ALL {
        if Some(leg) == except {
            continue;
        }
        if let LegCommand::Stance(cone) = &legs[leg.index()] {
            let r = model.leg(leg).foot_radius.unwrap_or(0.0);
            contacts[leg.index()] = Some(StanceContact {
                p_WF: data.foot_position(leg) - cone.normal().into_inner() * r,
                cone: *cone,
            });
        }
    }
    contacts
}

/// A press of a foot on the ground ([`ProbeDriver::press_cap`]): the ground's reaction on
/// the foot is `s (n - ratio t)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressRequest {
    /// The foot's centre, world, m.
    pub p_W: Vector3<f64>,
    /// `n`: the outward normal of the ground, world.
    pub normal_W: Unit<Vector3<f64>>,
    /// `t`: a unit direction along the ground, world.
    pub dir_W: Unit<Vector3<f64>>,
    /// The tangential part per newton of normal force, `>= 0`.
    pub ratio: f64,
    /// Largest normal force asked for, N.
    pub max_normal_force_n: f64,
}

/// A foot's position (m) and velocity (m/s), world frame, from what a robot without foot
/// sensors has: the kinematics in `data` (updated to `state`), the trunk twist and the
/// joint rates.
pub fn foot_motion(data: &RobotData, leg: Leg, state: &RobotState) -> (Vector3<f64>, Vector3<f64>) {
    let li = leg.index();
    let p = *data.foot_position(leg);
    let J: Matrix3<f64> = *data.foot_jacobian(leg);
    let qd = state.qd.fixed_rows::<3>(3 * li).into_owned();
    let v = state.v_WB + state.w_WB.cross(&(p - state.p_WB)) + J * qd;
    (p, v)
}

/// The static joint-torque residual `f = -J⁻ᵀ (tau_applied - tau_gravity)`, N, world frame
/// (zero where the leg Jacobian is singular): the ground reaction force on a foot that
/// does not accelerate. On a swinging leg it is the swing impedance's own commanded force
/// (a lagging foot reads as pressed), which is why touches are detected from a
/// [`LegForceObserver`] instead; kept to compare against it.
pub fn static_foot_force(data: &RobotData, leg: Leg, state: &RobotState) -> Vector3<f64> {
    let li = leg.index();
    let J: Matrix3<f64> = *data.foot_jacobian(leg);
    let residual =
        state.tau_applied.fixed_rows::<3>(3 * li).into_owned() - data.gravity_torques(leg);
    // tau - g = Jᵀ F (F: force the foot applies); the ground's reaction is -F.
    J.transpose()
        .lu()
        .solve(&residual)
        .map(|applied| -applied)
        .unwrap_or_else(Vector3::zeros)
}
