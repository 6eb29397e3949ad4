//! The haptic plugin: wraps any [`FootstepPlanner`], explores each planned foothold
//! before the foot commits to it, attaches its friction cone or rejects it.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::crawl::{FootstepPlanner, PlannedStep, PlannerState, support_point};
use super::error::{PlanningError, Result, finite, finite_vec, in_range};
use crate::estimation::{Classification, ExplorationFailure, FootholdEstimate, FrictionCone};
use crate::wbc::model::STANDARD_GRAVITY;
use crate::wbc::{
    ConeMode, Leg, StanceContact, StanceForceSettings, StanceForceSolver, StanceProblem, Tracking,
    WbcError,
};

/// Settings of the haptic plugin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HapticPluginSettings {
    /// Shifted footholds tried after a rejection before the step is given up. Default 8.
    pub max_retries: u32,
    /// A planned foothold this close (horizontally) to an explored one reuses its
    /// estimate, m. Default 0.03.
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
    /// Judge with the shrunk coefficients `tan(atan(mu) - delta)` (safe under each
    /// normal's error bound) rather than `mu` itself. Default true.
    pub use_shrunk_cone: bool,
}

impl Default for HapticPluginSettings {
    fn default() -> Self {
        Self {
            max_retries: 8,
            reuse_radius_m: 0.03,
            max_angle_error_rad: 0.1,
            min_mu_confidence: 0.8,
            lateral_force_fraction: 0.1,
            friction_margin_rad: 0.03,
            use_shrunk_cone: true,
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

/// Outcome of the stance check.
enum StanceVerdict {
    Holds,
    NoRoom,
    Fails([Leg; 2]),
    Thin { inradius_m: f64, with: [Leg; 2] },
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
            ..Default::default()
        })?;
        Ok(Self {
            planner,
            settings,
            known: Vec::new(),
            records: Vec::new(),
            solver,
        })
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

    /// The planner's next step.
    ///
    /// # Errors
    /// The planner's.
    pub fn next_step(
        &mut self,
        state: &PlannerState,
        goal_W: &Vector3<f64>,
    ) -> Result<Option<PlannedStep>> {
        self.planner.next_step(state, goal_W)
    }

    /// The decision of an explored foothold within the reuse radius of `step`'s, if any.
    /// A foothold explored and judged before is judged again in `stance` (its cone may
    /// carry this stance's forces or not) and, when it holds, recorded as
    /// [`Decision::Reused`]; one rejected for its own sake (an edge, no ground, too
    /// uncertain) is returned as rejected again. Nothing is explored.
    ///
    /// # Errors
    /// [`PlanningError::NonFinite`] / [`PlanningError::OutOfRange`] for a bad `stance`.
    pub fn recall(&mut self, step: &PlannedStep, stance: &NextStance) -> Result<Option<Decision>> {
        let r2 = self.settings.reuse_radius_m * self.settings.reuse_radius_m;
        let Some(hit) = self
            .known
            .iter()
            .filter(|k| (k.centre_W.xy() - step.foothold_W.xy()).norm_squared() <= r2)
            .min_by(|a, b| {
                let da = (a.centre_W.xy() - step.foothold_W.xy()).norm_squared();
                let db = (b.centre_W.xy() - step.foothold_W.xy()).norm_squared();
                da.total_cmp(&db)
            })
            .copied()
        else {
            return Ok(None);
        };
        let cone = match hit.decision {
            Decision::Accepted(c) | Decision::Reused(c) => Some(c),
            Decision::Rejected(RejectReason::TooSteep { cone, .. }) => Some(cone),
            Decision::Rejected(_) => None,
        };
        let decision = match cone {
            Some(cone) => match self.in_stance(step.leg, &hit.centre_W, cone, stance)? {
                Decision::Accepted(c) => Decision::Reused(c),
                other => other,
            },
            None => hit.decision,
        };
        self.records.push(DecisionRecord {
            leg: step.leg,
            foothold_W: step.foothold_W,
            shift: step.shift,
            decision,
        });
        Ok(Some(decision))
    }

    /// Judges the exploration of `step`'s foothold as part of `stance`, records the
    /// decision and remembers the foothold.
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
        let decision = match self.decide(estimate)? {
            Decision::Accepted(cone) => self.in_stance(step.leg, &centre, cone, stance)?,
            other => other,
        };
        self.known.push(KnownFoothold {
            centre_W: centre,
            decision,
        });
        self.records.push(DecisionRecord {
            leg: step.leg,
            foothold_W: step.foothold_W,
            shift: step.shift,
            decision,
        });
        Ok(decision)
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
        if e.angle_error_bound_rad > s.max_angle_error_rad || e.mu_confidence < s.min_mu_confidence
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

    /// Judges a foothold's cone (its touches centred at `centre_W`) in `stance`:
    /// accepted when every support triangle it makes with two of the other feet, the
    /// centre of mass moved into it, holds the weight plus the lateral allowance in each
    /// horizontal direction with forces inside the narrowed cones (an exact-wrench SOCP
    /// per corner of the allowance; the feasible set is convex, so the corners cover it).
    fn in_stance(
        &mut self,
        leg: Leg,
        centre_W: &Vector3<f64>,
        cone: FrictionCone,
        stance: &NextStance,
    ) -> Result<Decision> {
        stance.validate()?;
        let inclination = cone.normal().z.clamp(-1.0, 1.0).acos();
        let available_mu = if self.settings.use_shrunk_cone {
            cone.shrunk_mu().unwrap_or(0.0)
        } else {
            cone.mu()
        };
        let too_steep = |failed_with| {
            Decision::Rejected(RejectReason::TooSteep {
                inclination_rad: inclination,
                available_mu,
                failed_with,
                cone,
                centre_W: *centre_W,
            })
        };
        Ok(match self.stance_verdict(leg, centre_W, &cone, stance)? {
            StanceVerdict::Holds => Decision::Accepted(cone),
            StanceVerdict::NoRoom => too_steep(None),
            StanceVerdict::Fails(with) => too_steep(Some(with)),
            StanceVerdict::Thin { inradius_m, with } => {
                Decision::Rejected(RejectReason::ThinSupport { inradius_m, with })
            }
        })
    }

    fn stance_verdict(
        &mut self,
        leg: Leg,
        centre_W: &Vector3<f64>,
        cone: &FrictionCone,
        stance: &NextStance,
    ) -> Result<StanceVerdict> {
        let Some(own) = self.narrowed(cone) else {
            return Ok(StanceVerdict::NoRoom);
        };
        let own_contact = StanceContact {
            p_WF: centre_W - cone.normal().into_inner() * stance.foot_radius_m,
            cone: own,
        };
        let mut others: Vec<(Leg, StanceContact)> = Vec::with_capacity(3);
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
                others.push((
                    l,
                    StanceContact {
                        p_WF: c.p_WF,
                        cone: narrowed,
                    },
                ));
            }
        }
        if others.len() < 2 {
            return Err(PlanningError::OutOfRange {
                what: "stance feet",
                value: others.len() as f64,
                allowed: "at least two feet besides the judged one",
            });
        }
        let centre4 = (others.iter().fold(own_contact.p_WF, |a, (_, c)| a + c.p_WF))
            / (others.len() + 1) as f64;
        let weight = finite("weight", stance.mass_kg * STANDARD_GRAVITY)?;
        let lateral = self.settings.lateral_force_fraction * weight;
        for i in 0..others.len() {
            for j in (i + 1)..others.len() {
                let (la, ca) = others[i];
                let (lb, cb) = others[j];
                let tri = [own_contact.p_WF.xy(), ca.p_WF.xy(), cb.p_WF.xy()];
                let com_xy = match support_point(&tri, &centre4.xy(), stance.com_margin_m) {
                    Ok(p) => p,
                    Err(PlanningError::SupportTooSmall { inradius_m, .. }) => {
                        return Ok(StanceVerdict::Thin {
                            inradius_m,
                            with: [la, lb],
                        });
                    }
                    Err(e) => return Err(e),
                };
                let mut contacts = [None; 4];
                contacts[leg.index()] = Some(own_contact);
                contacts[la.index()] = Some(ca);
                contacts[lb.index()] = Some(cb);
                let p_WCom = Vector3::new(com_xy.x, com_xy.y, stance.p_WCom.z);
                for (dx, dy) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
                    let wrench_des =
                        nalgebra::Vector6::new(lateral * dx, lateral * dy, weight, 0.0, 0.0, 0.0);
                    let problem = StanceProblem {
                        contacts,
                        p_WCom,
                        wrench_des,
                        external: &[],
                        tracking: Tracking::Exact,
                    };
                    match self.solver.solve(&problem) {
                        Ok(_) => {}
                        Err(WbcError::NonFinite { what }) => {
                            return Err(PlanningError::NonFinite { what });
                        }
                        // Infeasible, or no solution the post-check trusts: not held.
                        Err(_) => return Ok(StanceVerdict::Fails([la, lb])),
                    }
                }
            }
        }
        Ok(StanceVerdict::Holds)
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
