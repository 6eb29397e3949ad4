//! The haptic plugin: wraps any [`FootstepPlanner`], explores each planned foothold
//! before the foot commits to it, attaches its friction cone or rejects it.
//!
//! # Bounded work per control tick
//!
//! Judging a foothold in the stance it joins solves up to [`MAX_JUDGE_SOLVES`]
//! exact-wrench SOCPs (3 support triangles × 4 corners of the lateral allowance, about
//! 1.5 ms in all), more than a 2.5 ms control tick can spend on it. The check is
//! therefore resumable: [`HapticPlugin::begin_judge`] / [`HapticPlugin::begin_recall`]
//! validate the input, make the cheap decisions and set up a pending job kept inside the
//! plugin (no heap allocation), and [`HapticPlugin::poll`] runs at most a given number
//! of SOCPs of it per call, returning the decision once it is made. The triangles and
//! corners are evaluated in the same order and with the same early exits as the one-shot
//! [`HapticPlugin::judge`] / [`HapticPlugin::recall`], which are themselves a `begin_*`
//! followed by polls without a limit: there is one implementation of the check, and the
//! decision does not depend on how the work is spread over ticks.
//!
//! ```text
//! plugin.begin_judge(&step, &estimate, &stance)?;   // while the leg settles
//! // each control tick, within its budget:
//! if let Some(decision) = plugin.poll(1)? { /* recorded; act on it */ }
//! ```

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::crawl::{FootstepPlanner, PlannedStep, force_floor_margin, support_point};
use super::error::{PlanningError, Result, finite, finite_vec, in_range};
use crate::estimation::{Classification, ExplorationFailure, FootholdEstimate, FrictionCone};
use crate::wbc::model::STANDARD_GRAVITY;
use crate::wbc::{
    ConeMode, Leg, RobotState, StanceContact, StanceForceSettings, StanceForceSolver,
    StanceProblem, Tracking, WbcError, apex_offset,
};

/// Settings of the haptic plugin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HapticPluginSettings {
    /// Shifted footholds tried after a rejection before the step is given up. Default 10
    /// (the crawl planner's eight directions at one shift distance, then back and forward
    /// at twice it).
    pub max_retries: u32,
    /// A planned foothold this close (horizontally) to an explored one reuses its
    /// estimate, m. Default 0.015: the explorer's slide return distance
    /// ([`crate::estimation::SlideSettings::return_distance_m`]), the radius around the
    /// centre touch within which the slides measured the friction; beyond it the estimate
    /// would be carried onto ground no slide touched (measured: with 0.03 the compact
    /// robot, default field seed 4 at 35f0bed, reused an estimate of 0.411 from a tile of
    /// mu* 0.394 on the neighbouring tile of mu* 0.306, 3 cm away; the foot slid 54 mm and
    /// the robot fell).
    pub reuse_radius_m: f64,
    /// A foothold whose normal's angle-error bound exceeds this is too uncertain, rad.
    /// Default 0.1.
    pub max_angle_error_rad: f64,
    /// A foothold whose friction confidence is below this is too uncertain, in [0, 1].
    /// Default 0.8.
    pub min_mu_confidence: f64,
    /// Horizontal force the next stances must be able to add to the weight, in any
    /// direction, as a fraction of the weight (trunk accelerations, the crawl's COM
    /// shifts). Default 0.1.
    pub lateral_force_fraction: f64,
    /// Every cone of the stance check is narrowed by this angle, rad: the forces keep
    /// this much room to the cones' boundaries. Default 0.03.
    pub friction_margin_rad: f64,
    /// Every force of the stance check is kept this far inside its narrowed cone, N
    /// ([`crate::wbc::StanceForceSettings::force_error_n`]): the controller's room for its
    /// force tracking error, so that every stance the judge accepted stays feasible for
    /// the controller. A foot of the stance must then carry at least
    /// `force_error_n √(1 + mu²) / mu`. Default [`crate::wbc::DEFAULT_FORCE_ERROR_N`].
    pub force_error_n: f64,
    /// Judge with the shrunk coefficients `tan(atan(mu) - delta)` (safe under each
    /// normal's error bound) rather than `mu` itself. Default true.
    pub use_shrunk_cone: bool,
    /// A foothold whose normal criterion was not met within the touch pattern's
    /// `max_touches` ([`FootholdEstimate::normal_converged`] false) is too uncertain.
    /// Default true. Measured (compact robot, every `[sensors]` value ×3, seeds
    /// 1000–1008 at f4dd220): 5 of 1118 explorations ran to the last touch, every one
    /// 1.4–2.7 cm from a tile boundary with normal errors of 0.006–0.042 rad; one of
    /// them, accepted with a blended normal 0.042 rad off, carried the walk's only stance
    /// slip above 1 mm (1.66 mm). The other 1113 ended before the last touch, and in 64
    /// `proprio_eval` explorations (seed 41: both robots, ×1 and ×3, flat mu* 0.3 and
    /// 0.9, 0.3 and 0.5 rad sites) every one met the criterion.
    pub require_normal_converged: bool,
}

impl Default for HapticPluginSettings {
    fn default() -> Self {
        Self {
            max_retries: 10,
            reuse_radius_m: 0.015,
            max_angle_error_rad: 0.1,
            min_mu_confidence: 0.8,
            lateral_force_fraction: 0.1,
            friction_margin_rad: 0.03,
            force_error_n: crate::wbc::DEFAULT_FORCE_ERROR_N,
            use_shrunk_cone: true,
            require_normal_converged: true,
        }
    }
}

impl HapticPluginSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`PlanningError::OutOfRange`] or [`PlanningError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        in_range(
            "max_retries",
            self.max_retries as f64,
            0.0,
            100.0,
            "[0, 100]",
        )?;
        in_range("reuse_radius_m", self.reuse_radius_m, 0.0, 1.0, "[0, 1]")?;
        in_range(
            "max_angle_error_rad",
            self.max_angle_error_rad,
            0.0,
            1.5,
            "[0, 1.5]",
        )?;
        in_range(
            "min_mu_confidence",
            self.min_mu_confidence,
            0.0,
            1.0,
            "[0, 1]",
        )?;
        in_range(
            "lateral_force_fraction",
            self.lateral_force_fraction,
            0.0,
            10.0,
            "[0, 10]",
        )?;
        in_range(
            "friction_margin_rad",
            self.friction_margin_rad,
            0.0,
            1.5,
            "[0, 1.5]",
        )?;
        in_range("force_error_n", self.force_error_n, 0.0, 1e4, "[0, 1e4] N")?;
        Ok(())
    }
}

/// Why a foothold was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum RejectReason {
    /// The touches do not lie on one plane (an edge between tiles, uneven ground).
    NonPlanar {
        /// RMS residual of the plane fit, m.
        rms_residual_m: f64,
        /// Its chi-square upper-tail probability.
        p_value: f64,
    },
    /// The touches never spanned a plane.
    Collinear,
    /// The approach found no ground.
    NoContact,
    /// A slide left the plane the touches fitted
    /// ([`crate::estimation::ExplorationFailure::OffPlane`]).
    OffPlane {
        /// Signed distance of the sliding foot's centre from the fitted plane along its
        /// normal, m (negative below).
        offset_m: f64,
    },
    /// The centre touch, where the foot would stand, lay off the plane through the other
    /// touches ([`crate::estimation::ExplorationFailure::StandPointOffPlane`]): a step
    /// or crease inside the touch pattern.
    StandPointOffPlane {
        /// Signed distance of the centre touch from the ring's plane along its normal, m
        /// (negative below).
        offset_m: f64,
        /// Its standard deviation under the plane, m.
        sigma_m: f64,
    },
    /// The foot landed off the foothold's plane: its centre stopped this far from where
    /// the plane puts it (along the normal, m; positive above), beyond the gait's
    /// `max_landing_offset_m`. The foot met something else than the explored patch,
    /// such as the side of a step between tiles.
    LandedOffPlane {
        /// Signed distance of the landed foot centre from the expected one along the
        /// foothold's normal, m.
        offset_m: f64,
    },
    /// The landed foot, pressed onto the foothold along its normal before it takes its
    /// share of the weight, moved along the surface by more than the slip threshold: it
    /// stands on something else than the explored patch (an edge whose touches fit the
    /// patch's plane, say).
    SlidUnderLoad {
        /// The foot's displacement along the surface between the press's start and end
        /// windows, m.
        displacement_m: f64,
        /// The normal force of the press, N.
        force_n: f64,
        /// The slip threshold the displacement broke, m.
        threshold_m: f64,
        /// Whether it was the second press of its pair (its tangential part the first's
        /// reversed).
        reversed: bool,
        /// Whether it was a press at the far end of the stance's roll path, before the
        /// foot would have stepped back to where it stands
        /// ([`crate::locomotion::HapticCrawl::stance_roll`]).
        ahead: bool,
    },
    /// The slope is too steep for the friction under the forces the next stances need:
    /// with the centre of mass over a support triangle this foothold makes with two of
    /// the other feet, no stance forces inside the (narrowed) cones hold the weight plus
    /// the lateral allowance.
    TooSteep {
        /// Inclination of the estimated normal from world up, rad.
        inclination_rad: f64,
        /// Coefficient available (shrunk or not, per the settings), before the margin.
        available_mu: f64,
        /// The other two feet of the triangle that failed; `None` when the cone leaves
        /// no room at all once narrowed by the margin.
        failed_with: Option<[Leg; 2]>,
        /// The foothold's cone, for a caller that must fall back on it.
        cone: FrictionCone,
        /// The centre of its touches, world, m.
        centre_W: Vector3<f64>,
    },
    /// With two of the other feet the foothold makes a support triangle too thin for the
    /// centre of mass with the gait's margin.
    ThinSupport {
        /// Inradius of that triangle (horizontal), m.
        inradius_m: f64,
        /// The other two feet of the triangle.
        with: [Leg; 2],
    },
    /// The estimate is not certain enough.
    TooUncertain {
        /// The normal's angle-error bound, rad.
        angle_error_bound_rad: f64,
        /// The friction confidence.
        mu_confidence: f64,
    },
}

/// What the plugin decided about a foothold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Decision {
    /// Explored and accepted with this cone.
    Accepted(FrictionCone),
    /// An earlier exploration within the reuse radius was used.
    Reused(FrictionCone),
    /// Rejected.
    Rejected(RejectReason),
}

impl Decision {
    /// The cone to stand on, if accepted or reused.
    pub fn cone(&self) -> Option<&FrictionCone> {
        match self {
            Decision::Accepted(c) | Decision::Reused(c) => Some(c),
            Decision::Rejected(_) => None,
        }
    }

    /// A short name: `"accepted"`, `"reused"`, `"rejected"`.
    pub fn name(&self) -> &'static str {
        match self {
            Decision::Accepted(_) => "accepted",
            Decision::Reused(_) => "reused",
            Decision::Rejected(_) => "rejected",
        }
    }
}

/// One decision, with what it was about.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DecisionRecord {
    /// The leg.
    pub leg: Leg,
    /// The foothold judged, world, m.
    pub foothold_W: Vector3<f64>,
    /// How many shifts away from the planner's first choice.
    pub shift: u32,
    /// The decision.
    pub decision: Decision,
}

/// An explored foothold kept for reuse.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KnownFoothold {
    /// Where it was explored (the mean of its contacts), world, m.
    pub centre_W: Vector3<f64>,
    /// The decision made about it.
    pub decision: Decision,
}

/// The stance a judged foothold joins: where the other feet stand with their cones and
/// what the robot weighs. The plugin checks every support triangle the foothold makes
/// with two of the other feet, with the centre of mass moved into it as a static gait
/// does before a lift.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NextStance {
    /// The other stance feet (contact points, world, m, and their cones), indexed by
    /// [`Leg::index`]; the judged leg's entry is ignored. At least two are needed.
    pub feet: [Option<StanceContact>; 4],
    /// Centre of mass, world, m: its height is kept, and horizontally it moves to the
    /// point of each triangle (with the margin) closest to the centre of the four feet.
    pub p_WCom: Vector3<f64>,
    /// Total mass, kg.
    pub mass_kg: f64,
    /// Margin of the centre of mass inside a support triangle, m (the gait's).
    pub com_margin_m: f64,
    /// Radius of the judged leg's foot, m: its contact point is the centre of its
    /// touches (foot centres) minus this along the normal.
    pub foot_radius_m: f64,
}

impl NextStance {
    fn validate(&self) -> Result<()> {
        finite_vec("centre of mass", &self.p_WCom)?;
        in_range("mass_kg", self.mass_kg, 1e-3, 1e5, "[0.001, 1e5] kg")?;
        in_range("com_margin_m", self.com_margin_m, 0.0, 1.0, "[0, 1] m")?;
        in_range("foot_radius_m", self.foot_radius_m, 0.0, 1.0, "[0, 1] m")?;
        for c in self.feet.iter().flatten() {
            finite_vec("stance contact", &c.p_WF)?;
        }
        Ok(())
    }
}

/// Most exact-wrench SOCPs one judgement needs: 3 support triangles (the judged foothold
/// with two of the other three feet) × 4 corners of the lateral allowance.
pub const MAX_JUDGE_SOLVES: u32 = (TRIANGLES.len() * CORNERS.len()) as u32;

/// The support triangles, as pairs of indices into the other feet (in [`Leg::ALL`]
/// order), in the order they are checked. With two other feet only the first exists.
const TRIANGLES: [(usize, usize); 3] = [(0, 1), (0, 2), (1, 2)];

/// The corners of the lateral allowance (horizontal directions, world), in the order
/// they are checked.
const CORNERS: [(f64, f64); 4] = [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)];

/// Outcome of the stance check.
#[derive(Debug, Clone, Copy)]
enum StanceVerdict {
    Holds,
    Fails([Leg; 2]),
    Thin { inradius_m: f64, with: [Leg; 2] },
}

/// The stance check of one foothold, resumable between SOCPs: everything it needs,
/// copied (no heap), and where it stands (triangle, corner).
#[derive(Debug, Clone, Copy)]
struct StanceCheck {
    /// The judged leg.
    leg: Leg,
    /// The foothold's cone (not narrowed), for the decision.
    cone: FrictionCone,
    /// The centre of its touches, world, m.
    centre_W: Vector3<f64>,
    /// Inclination of the cone's normal from world up, rad.
    inclination_rad: f64,
    /// Coefficient available (shrunk or not), before the margin.
    available_mu: f64,
    /// The judged foot's contact (world, m) with its narrowed cone.
    own: StanceContact,
    /// The other feet with their narrowed cones, in [`Leg::ALL`] order; only the first
    /// `n_others` entries are feet (the rest are placeholders, never read).
    others: [(Leg, StanceContact); 3],
    /// How many other feet (2 or 3).
    n_others: usize,
    /// Centre of the judged foot's and the other feet's contacts (horizontal), world, m.
    centre_xy_W: Vector2<f64>,
    /// Height of the centre of mass, world, m.
    com_z_m: f64,
    /// Margin of the centre of mass inside a triangle, m.
    com_margin_m: f64,
    /// Weight, N.
    weight_N: f64,
    /// Lateral allowance, N.
    lateral_N: f64,
    /// The triangle being checked (index into [`TRIANGLES`]).
    triangle: usize,
    /// The next corner of it to solve (index into [`CORNERS`]).
    corner: usize,
    /// Centre of mass moved into the current triangle, world, m, once it is reached.
    p_WCom: Option<Vector3<f64>>,
}

impl StanceCheck {
    /// How many support triangles there are.
    fn triangles(&self) -> usize {
        if self.n_others >= 3 {
            TRIANGLES.len()
        } else {
            1
        }
    }

    /// Upper bound of the SOCPs left.
    fn solves_left(&self) -> u32 {
        let left = self
            .triangles()
            .saturating_sub(self.triangle)
            .saturating_mul(CORNERS.len())
            .saturating_sub(self.corner);
        u32::try_from(left).unwrap_or(u32::MAX)
    }

    /// Runs the check on for at most `max_solves` SOCPs; the verdict once it is reached.
    /// Cheap steps (moving the centre of mass into the next triangle) run whatever the
    /// budget, so a thin triangle is found without waiting for a solve.
    fn run(
        &mut self,
        solver: &mut StanceForceSolver,
        max_solves: u32,
    ) -> Result<Option<StanceVerdict>> {
        let mut solves = 0u32;
        loop {
            if self.triangle >= self.triangles() {
                return Ok(Some(StanceVerdict::Holds));
            }
            // In range: `triangles()` <= 3 and the pairs index the first `n_others` feet.
            let (i, j) = TRIANGLES[self.triangle];
            let (la, ca) = self.others[i];
            let (lb, cb) = self.others[j];
            let p_WCom = match self.p_WCom {
                Some(p) => p,
                None => {
                    let tri = [self.own.p_WF.xy(), ca.p_WF.xy(), cb.p_WF.xy()];
                    // The margin plus the room for each foot's force floor (the apex
                    // offset of its narrowed cone), as the crawl places the centre of
                    // mass; the margin alone where the triangle is too small for both.
                    let st = solver.settings();
                    let floor = [self.own, ca, cb].map(|c| {
                        apex_offset(
                            st.friction_model,
                            c.cone.mu(),
                            st.force_error_n,
                            st.max_normal_force_n,
                        )
                    });
                    let extra = force_floor_margin(&tri, floor, self.weight_N);
                    let com_xy =
                        match support_point(&tri, &self.centre_xy_W, self.com_margin_m + extra)
                            .or_else(|_| support_point(&tri, &self.centre_xy_W, self.com_margin_m))
                        {
                            Ok(p) => p,
                            Err(PlanningError::SupportTooSmall { inradius_m, .. }) => {
                                return Ok(Some(StanceVerdict::Thin {
                                    inradius_m,
                                    with: [la, lb],
                                }));
                            }
                            Err(e) => return Err(e),
                        };
                    let p = Vector3::new(com_xy.x, com_xy.y, self.com_z_m);
                    self.p_WCom = Some(p);
                    p
                }
            };
            let Some(&(dx, dy)) = CORNERS.get(self.corner) else {
                // Every corner of this triangle holds: on to the next one.
                self.triangle += 1;
                self.corner = 0;
                self.p_WCom = None;
                continue;
            };
            if solves >= max_solves {
                return Ok(None);
            }
            let mut contacts = [None; 4];
            contacts[self.leg.index()] = Some(self.own);
            contacts[la.index()] = Some(ca);
            contacts[lb.index()] = Some(cb);
            let wrench_des = nalgebra::Vector6::new(
                self.lateral_N * dx,
                self.lateral_N * dy,
                self.weight_N,
                0.0,
                0.0,
                0.0,
            );
            let problem = StanceProblem {
                contacts,
                p_WCom,
                wrench_des,
                external: &[],
                tracking: Tracking::Exact,
            };
            solves += 1;
            match solver.solve(&problem) {
                Ok(_) => self.corner += 1,
                Err(WbcError::NonFinite { what }) => {
                    return Err(PlanningError::NonFinite { what });
                }
                // Infeasible, or no solution the post-check trusts: not held.
                Err(_) => return Ok(Some(StanceVerdict::Fails([la, lb]))),
            }
        }
    }

    /// The decision of a verdict.
    fn decision(&self, verdict: StanceVerdict) -> Decision {
        match verdict {
            StanceVerdict::Holds => Decision::Accepted(self.cone),
            StanceVerdict::Fails(with) => Decision::Rejected(RejectReason::TooSteep {
                inclination_rad: self.inclination_rad,
                available_mu: self.available_mu,
                failed_with: Some(with),
                cone: self.cone,
                centre_W: self.centre_W,
            }),
            StanceVerdict::Thin { inradius_m, with } => {
                Decision::Rejected(RejectReason::ThinSupport { inradius_m, with })
            }
        }
    }
}

/// What is left of a pending judgement.
// One of these lives in the plugin at a time: boxing the check would allocate per job.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
enum Work {
    /// Decided without (or before) any SOCP.
    Decided(Decision),
    /// The stance check runs.
    Check(StanceCheck),
}

/// What a finished judgement is recorded as.
#[derive(Debug, Clone, Copy)]
enum Purpose {
    /// An explored foothold (touches centred at `centre_W`, world, m): remembered in
    /// `known` and recorded.
    Judge { centre_W: Vector3<f64> },
    /// A recalled one: an acceptance is recorded as [`Decision::Reused`], nothing new is
    /// remembered.
    Recall,
}

/// A judgement begun by [`HapticPlugin::begin_judge`] or [`HapticPlugin::begin_recall`],
/// with what its record says (the leg, the planned foothold, world, m, and its shift).
#[derive(Debug, Clone, Copy)]
struct PendingJudgement {
    purpose: Purpose,
    leg: Leg,
    foothold_W: Vector3<f64>,
    shift: u32,
    work: Work,
}

/// Wraps a [`FootstepPlanner`]: before a foot commits to a planned foothold, the caller
/// explores it (with [`crate::estimation::Explorer`]) and hands the estimate to
/// [`HapticPlugin::judge`], which accepts it with its cone or rejects it with a reason;
/// [`HapticPlugin::alternative`] then asks the planner for a shifted foothold (bounded
/// retries). Explored footholds are remembered: [`HapticPlugin::recall`] returns the
/// estimate of one within the reuse radius, so another foot landing there does not
/// explore again.
#[derive(Debug)]
pub struct HapticPlugin<P> {
    planner: P,
    settings: HapticPluginSettings,
    known: Vec<KnownFoothold>,
    records: Vec<DecisionRecord>,
    solver: StanceForceSolver,
    pending: Option<PendingJudgement>,
}

impl<P: FootstepPlanner> HapticPlugin<P> {
    /// Wraps `planner`.
    ///
    /// # Errors
    /// A validation error of the settings; [`PlanningError::StanceSolver`] if the stance
    /// check's solver cannot be set up.
    pub fn new(planner: P, settings: HapticPluginSettings) -> Result<Self> {
        settings.validate()?;
        let solver = StanceForceSolver::new(StanceForceSettings {
            cone_mode: ConeMode::Nominal,
            force_error_n: settings.force_error_n,
            ..Default::default()
        })?;
        Ok(Self {
            planner,
            settings,
            known: Vec::new(),
            records: Vec::new(),
            solver,
            pending: None,
        })
    }

    /// The known foothold nearest to `foothold_W` (horizontally) within the reuse radius,
    /// if any: the one [`HapticPlugin::begin_recall`] recalls.
    pub fn nearest_known(&self, foothold_W: &Vector3<f64>) -> Option<&KnownFoothold> {
        let r2 = self.settings.reuse_radius_m * self.settings.reuse_radius_m;
        self.known
            .iter()
            .filter(|k| (k.centre_W.xy() - foothold_W.xy()).norm_squared() <= r2)
            .min_by(|a, b| {
                let da = (a.centre_W.xy() - foothold_W.xy()).norm_squared();
                let db = (b.centre_W.xy() - foothold_W.xy()).norm_squared();
                da.total_cmp(&db)
            })
    }

    /// Overrules what is known of the footholds explored within the reuse radius of
    /// `centre_W` (horizontally): each is remembered as rejected for `reason`, so that no
    /// foot lands there on its estimate again (a foothold the landed foot slid off under
    /// load, say). Returns how many were overruled.
    pub fn overrule(&mut self, centre_W: &Vector3<f64>, reason: RejectReason) -> usize {
        let r2 = self.settings.reuse_radius_m * self.settings.reuse_radius_m;
        let mut n = 0;
        for k in self
            .known
            .iter_mut()
            .filter(|k| (k.centre_W.xy() - centre_W.xy()).norm_squared() <= r2)
        {
            k.decision = Decision::Rejected(reason);
            n += 1;
        }
        n
    }

    /// The wrapped planner, to change its state (a held heading, say) between steps.
    pub fn planner_mut(&mut self) -> &mut P {
        &mut self.planner
    }

    /// The wrapped planner.
    pub fn planner(&self) -> &P {
        &self.planner
    }

    /// The settings.
    pub fn settings(&self) -> &HapticPluginSettings {
        &self.settings
    }

    /// Every decision so far, in order.
    pub fn records(&self) -> &[DecisionRecord] {
        &self.records
    }

    /// The explored footholds.
    pub fn known(&self) -> &[KnownFoothold] {
        &self.known
    }

    /// The planner's next step ([`FootstepPlanner::next_step`]).
    ///
    /// # Errors
    /// The planner's.
    pub fn next_step(
        &mut self,
        state: &RobotState,
        feet_W: &[Vector3<f64>; 4],
        goal_W: &Vector3<f64>,
    ) -> Result<Option<PlannedStep>> {
        self.planner.next_step(state, feet_W, goal_W)
    }

    /// The decision of an explored foothold within the reuse radius of `step`'s, if any.
    /// A foothold explored and judged before is judged again in `stance` (its cone may
    /// carry this stance's forces or not) and, when it holds, recorded as
    /// [`Decision::Reused`]; one rejected for its own sake (an edge, no ground, too
    /// uncertain) is returned as rejected again. Nothing is explored.
    ///
    /// This is [`HapticPlugin::begin_recall`] followed by [`HapticPlugin::poll`] until
    /// the decision is made (up to [`MAX_JUDGE_SOLVES`] SOCPs in one call); a pending
    /// judgement is discarded.
    ///
    /// # Errors
    /// [`PlanningError::NonFinite`] / [`PlanningError::OutOfRange`] for a bad `stance`.
    pub fn recall(&mut self, step: &PlannedStep, stance: &NextStance) -> Result<Option<Decision>> {
        if !self.begin_recall(step, stance)? {
            return Ok(None);
        }
        loop {
            if let Some(decision) = self.poll(u32::MAX)? {
                return Ok(Some(decision));
            }
        }
    }

    /// Judges the exploration of `step`'s foothold as part of `stance`, records the
    /// decision and remembers the foothold.
    ///
    /// This is [`HapticPlugin::begin_judge`] followed by [`HapticPlugin::poll`] until
    /// the decision is made (up to [`MAX_JUDGE_SOLVES`] SOCPs in one call); a pending
    /// judgement is discarded.
    ///
    /// # Errors
    /// [`PlanningError::NonFinite`] for an estimate or stance with non-finite numbers,
    /// [`PlanningError::OutOfRange`] for a bad stance (fewer than two other feet, a bad
    /// mass, margin or radius). Nothing is recorded on an error.
    pub fn judge(
        &mut self,
        step: &PlannedStep,
        estimate: &FootholdEstimate,
        stance: &NextStance,
    ) -> Result<Decision> {
        self.begin_judge(step, estimate, stance)?;
        loop {
            if let Some(decision) = self.poll(u32::MAX)? {
                return Ok(decision);
            }
        }
    }

    /// Begins the judgement of the exploration of `step`'s foothold as part of
    /// `stance`, to be finished by [`HapticPlugin::poll`], which then records it as
    /// [`HapticPlugin::judge`] does (the decision in [`HapticPlugin::records`], the
    /// foothold, centred on its touches in world, m, in [`HapticPlugin::known`]).
    ///
    /// The cheap part runs here: the input is validated and the estimate itself judged
    /// (no ground, an edge, too uncertain, no room in its cone once narrowed by the
    /// friction margin); when that already decides, the job is complete and the next
    /// poll returns the decision without a solve. Otherwise the stance check is set up:
    /// at most [`MAX_JUDGE_SOLVES`] SOCPs (see [`HapticPlugin::pending_solves`]).
    ///
    /// A judgement still pending (from either `begin_*`) is discarded, unrecorded. No
    /// heap allocation but, rarely, the growth of the records (reserved here so that the
    /// poll that finishes the job does not allocate).
    ///
    /// # Errors
    /// Those of [`HapticPlugin::judge`], before any solve. On an error nothing changes:
    /// a judgement pending before stays pending.
    pub fn begin_judge(
        &mut self,
        step: &PlannedStep,
        estimate: &FootholdEstimate,
        stance: &NextStance,
    ) -> Result<()> {
        finite_vec("foothold", &step.foothold_W)?;
        for c in estimate.contacts() {
            finite_vec("contact", c)?;
        }
        stance.validate()?;
        let centre = if estimate.touches > 0 {
            estimate
                .contacts()
                .iter()
                .fold(Vector3::zeros(), |a, c| a + c)
                / estimate.touches as f64
        } else {
            step.foothold_W
        };
        let work = match self.decide(estimate)? {
            Decision::Accepted(cone) => self.stance_check(step.leg, &centre, cone, stance)?,
            other => Work::Decided(other),
        };
        self.known.reserve(1);
        self.records.reserve(1);
        self.pending = Some(PendingJudgement {
            purpose: Purpose::Judge { centre_W: centre },
            leg: step.leg,
            foothold_W: step.foothold_W,
            shift: step.shift,
            work,
        });
        Ok(())
    }

    /// Begins the recall of an explored foothold within the reuse radius of `step`'s
    /// (horizontal distance, m), to be finished by [`HapticPlugin::poll`], which then
    /// records it as [`HapticPlugin::recall`] does.
    ///
    /// Returns `false` when no known foothold is within the radius: no job is started
    /// and nothing will be recorded (the caller explores). Returns `true` when a job was
    /// started: the nearest known foothold is judged again in `stance` when it was
    /// accepted, reused or found too steep before (a stance check of at most
    /// [`MAX_JUDGE_SOLVES`] SOCPs), or its earlier rejection is returned as it was (a
    /// complete job, no solve).
    ///
    /// Any successful call discards a judgement still pending, unrecorded.
    ///
    /// # Errors
    /// Those of [`HapticPlugin::recall`], before any solve. On an error nothing changes:
    /// a judgement pending before stays pending.
    pub fn begin_recall(&mut self, step: &PlannedStep, stance: &NextStance) -> Result<bool> {
        let Some(hit) = self.nearest_known(&step.foothold_W).copied() else {
            self.pending = None;
            return Ok(false);
        };
        let cone = match hit.decision {
            Decision::Accepted(c) | Decision::Reused(c) => Some(c),
            Decision::Rejected(RejectReason::TooSteep { cone, .. }) => Some(cone),
            Decision::Rejected(_) => None,
        };
        let work = match cone {
            Some(cone) => self.stance_check(step.leg, &hit.centre_W, cone, stance)?,
            None => Work::Decided(hit.decision),
        };
        self.records.reserve(1);
        self.pending = Some(PendingJudgement {
            purpose: Purpose::Recall,
            leg: step.leg,
            foothold_W: step.foothold_W,
            shift: step.shift,
            work,
        });
        Ok(true)
    }

    /// Runs the pending judgement on for at most `max_solves` exact-wrench SOCPs (one
    /// clarabel solve each, about 0.1 ms). Returns `Some(decision)` when the judgement is
    /// finished, and only then records it as [`HapticPlugin::judge`] /
    /// [`HapticPlugin::recall`] do and clears the job; `None` while SOCPs remain (call
    /// again, e.g. next control tick). The decision is the one the one-shot call makes,
    /// however the solves are spread. Allocates nothing but what clarabel's solve does.
    ///
    /// # Errors
    /// [`PlanningError::OutOfRange`] naming `max_solves` when it is 0, and
    /// [`PlanningError::NoPendingJudgement`] without a job: in both cases nothing
    /// changes. A [`PlanningError::NonFinite`] from the solver (which validated input
    /// does not produce) discards the job, unrecorded, as the one-shot call records
    /// nothing on an error.
    pub fn poll(&mut self, max_solves: u32) -> Result<Option<Decision>> {
        if max_solves == 0 {
            return Err(PlanningError::OutOfRange {
                what: "max_solves",
                value: 0.0,
                allowed: "at least 1",
            });
        }
        let Some(mut job) = self.pending.take() else {
            return Err(PlanningError::NoPendingJudgement);
        };
        let decision = match &mut job.work {
            Work::Decided(decision) => *decision,
            Work::Check(check) => match check.run(&mut self.solver, max_solves)? {
                Some(verdict) => match (job.purpose, check.decision(verdict)) {
                    (Purpose::Recall, Decision::Accepted(cone)) => Decision::Reused(cone),
                    (_, decision) => decision,
                },
                None => {
                    self.pending = Some(job);
                    return Ok(None);
                }
            },
        };
        if let Purpose::Judge { centre_W } = job.purpose {
            self.known.push(KnownFoothold { centre_W, decision });
        }
        self.records.push(DecisionRecord {
            leg: job.leg,
            foothold_W: job.foothold_W,
            shift: job.shift,
            decision,
        });
        Ok(Some(decision))
    }

    /// An upper bound of the SOCPs the pending judgement still needs (0 when the next
    /// [`HapticPlugin::poll`] finishes it without a solve, at most
    /// [`MAX_JUDGE_SOLVES`]); `None` without a pending judgement. A thin support
    /// triangle or a failing corner ends the check early.
    pub fn pending_solves(&self) -> Option<u32> {
        self.pending.as_ref().map(|job| match &job.work {
            Work::Decided(_) => 0,
            Work::Check(check) => check.solves_left(),
        })
    }

    fn decide(&self, e: &FootholdEstimate) -> Result<Decision> {
        let s = &self.settings;
        match e.failure {
            Some(ExplorationFailure::NoContact) => {
                return Ok(Decision::Rejected(RejectReason::NoContact));
            }
            Some(ExplorationFailure::Collinear) => {
                return Ok(Decision::Rejected(RejectReason::Collinear));
            }
            Some(ExplorationFailure::OffPlane { offset_m }) => {
                return Ok(Decision::Rejected(RejectReason::OffPlane { offset_m }));
            }
            Some(ExplorationFailure::StandPointOffPlane { offset_m, sigma_m }) => {
                return Ok(Decision::Rejected(RejectReason::StandPointOffPlane {
                    offset_m,
                    sigma_m,
                }));
            }
            None => {}
        }
        match e.classification {
            Classification::NonPlanar {
                rms_residual_m,
                p_value,
            } => {
                return Ok(Decision::Rejected(RejectReason::NonPlanar {
                    rms_residual_m,
                    p_value,
                }));
            }
            Classification::Collinear { .. } => {
                return Ok(Decision::Rejected(RejectReason::Collinear));
            }
            Classification::Planar { .. } => {}
        }
        let uncertain = Decision::Rejected(RejectReason::TooUncertain {
            angle_error_bound_rad: e.angle_error_bound_rad,
            mu_confidence: e.mu_confidence,
        });
        if e.angle_error_bound_rad > s.max_angle_error_rad
            || e.mu_confidence < s.min_mu_confidence
            || (s.require_normal_converged && !e.normal_converged)
        {
            return Ok(uncertain);
        }
        let Ok(cone) = e.cone() else {
            return Ok(uncertain);
        };
        if s.use_shrunk_cone && cone.shrunk_mu().is_err() {
            return Ok(uncertain);
        }
        if !cone.mu().is_finite() {
            return Err(PlanningError::NonFinite { what: "mu" });
        }
        Ok(Decision::Accepted(cone))
    }

    /// The cone narrowed for the stance check: the available coefficient (shrunk or
    /// not) with the friction margin taken off its half-angle; `None` when no room is
    /// left.
    fn narrowed(&self, cone: &FrictionCone) -> Option<FrictionCone> {
        let s = &self.settings;
        let mu = if s.use_shrunk_cone {
            cone.shrunk_mu().ok()?
        } else {
            cone.mu()
        };
        let angle = mu.atan() - s.friction_margin_rad;
        if angle <= 0.0 {
            return None;
        }
        FrictionCone::exact(cone.normal().into_inner(), angle.tan()).ok()
    }

    /// Sets up the judgement of a foothold's cone (its touches centred at `centre_W`)
    /// in `stance`: accepted when every support triangle it makes with two of the other
    /// feet, the centre of mass moved into it, holds the weight plus the lateral
    /// allowance in each horizontal direction with forces inside the narrowed cones (an
    /// exact-wrench SOCP per corner of the allowance; the feasible set is convex, so the
    /// corners cover it). Decided at once when the cone leaves no room once narrowed.
    fn stance_check(
        &self,
        leg: Leg,
        centre_W: &Vector3<f64>,
        cone: FrictionCone,
        stance: &NextStance,
    ) -> Result<Work> {
        stance.validate()?;
        let inclination_rad = cone.normal().z.clamp(-1.0, 1.0).acos();
        let available_mu = if self.settings.use_shrunk_cone {
            cone.shrunk_mu().unwrap_or(0.0)
        } else {
            cone.mu()
        };
        let Some(own) = self.narrowed(&cone) else {
            return Ok(Work::Decided(Decision::Rejected(RejectReason::TooSteep {
                inclination_rad,
                available_mu,
                failed_with: None,
                cone,
                centre_W: *centre_W,
            })));
        };
        let own = StanceContact {
            p_WF: centre_W - cone.normal().into_inner() * stance.foot_radius_m,
            cone: own,
        };
        // Filled in `Leg::ALL` order; entries past `n_others` are never read.
        let mut others = [(leg, own); 3];
        let mut n_others = 0;
        for l in Leg::ALL {
            if l == leg {
                continue;
            }
            if let Some(c) = stance.feet[l.index()] {
                // A foot whose cone leaves no room keeps a nearly frictionless one.
                let narrowed = self
                    .narrowed(&c.cone)
                    .or_else(|| FrictionCone::exact(c.cone.normal().into_inner(), 1e-3).ok());
                let Some(narrowed) = narrowed else {
                    return Err(PlanningError::NonFinite {
                        what: "stance cone",
                    });
                };
                if let Some(slot) = others.get_mut(n_others) {
                    *slot = (
                        l,
                        StanceContact {
                            p_WF: c.p_WF,
                            cone: narrowed,
                        },
                    );
                    n_others += 1;
                }
            }
        }
        if n_others < 2 {
            return Err(PlanningError::OutOfRange {
                what: "stance feet",
                value: n_others as f64,
                allowed: "at least two feet besides the judged one",
            });
        }
        let centre4 = others[..n_others]
            .iter()
            .fold(own.p_WF, |a, (_, c)| a + c.p_WF)
            / (n_others + 1) as f64;
        let weight_N = finite("weight", stance.mass_kg * STANDARD_GRAVITY)?;
        Ok(Work::Check(StanceCheck {
            leg,
            cone,
            centre_W: *centre_W,
            inclination_rad,
            available_mu,
            own,
            others,
            n_others,
            centre_xy_W: centre4.xy(),
            com_z_m: stance.p_WCom.z,
            com_margin_m: stance.com_margin_m,
            weight_N,
            lateral_N: self.settings.lateral_force_fraction * weight_N,
            triangle: 0,
            corner: 0,
            p_WCom: None,
        }))
    }

    /// A shifted alternative for a rejected `step` (`attempt` = 1, 2, … up to
    /// `max_retries`), from the wrapped planner.
    pub fn alternative(&self, step: &PlannedStep, attempt: u32) -> Option<PlannedStep> {
        if attempt == 0 || attempt > self.settings.max_retries {
            return None;
        }
        self.planner.shifted(step, attempt)
    }
}
