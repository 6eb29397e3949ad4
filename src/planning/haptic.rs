//! The haptic plugin: wraps any [`FootstepPlanner`], explores each planned foothold
//! before the foot commits to it, attaches its friction cone or rejects it.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::crawl::{FootstepPlanner, PlannedStep, PlannerState};
use super::error::{PlanningError, Result, finite_vec, in_range};
use crate::estimation::{Classification, ExplorationFailure, FootholdEstimate, FrictionCone};
use crate::wbc::Leg;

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
    /// Lateral force the next stance may need, as a fraction of its vertical force
    /// (trunk accelerations, the crawl's COM shifts). Default 0.1.
    pub lateral_force_fraction: f64,
    /// Extra angle kept between the needed force and the cone's boundary, rad.
    /// Default 0.03.
    pub friction_margin_rad: f64,
    /// Judge steepness with the shrunk coefficient `tan(atan(mu) - delta)` (safe under the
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
    /// The slope is too steep for the friction under the forces the next stance needs.
    TooSteep {
        /// Inclination of the estimated normal from world up, rad.
        inclination_rad: f64,
        /// Coefficient the stance needs (`tan(inclination + atan(lateral) + margin)`).
        required_mu: f64,
        /// Coefficient available (shrunk or not, per the settings).
        available_mu: f64,
        /// The foothold's cone, for a caller that must fall back on it.
        cone: FrictionCone,
        /// The centre of its touches, world, m.
        centre_W: Vector3<f64>,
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

/// Wraps a [`FootstepPlanner`]: before a foot commits to a planned foothold, the caller
/// explores it (with [`crate::estimation::Explorer`]) and hands the estimate to
/// [`HapticPlugin::judge`], which accepts it with its cone or rejects it with a reason;
/// [`HapticPlugin::alternative`] then asks the planner for a shifted foothold (bounded
/// retries). Explored footholds are remembered: [`HapticPlugin::recall`] returns the
/// estimate of one within the reuse radius, so another foot landing there does not
/// explore again.
#[derive(Debug, Clone)]
pub struct HapticPlugin<P> {
    planner: P,
    settings: HapticPluginSettings,
    known: Vec<KnownFoothold>,
    records: Vec<DecisionRecord>,
}

impl<P: FootstepPlanner> HapticPlugin<P> {
    /// Wraps `planner`.
    ///
    /// # Errors
    /// A validation error of the settings.
    pub fn new(planner: P, settings: HapticPluginSettings) -> Result<Self> {
        settings.validate()?;
        Ok(Self {
            planner,
            settings,
            known: Vec::new(),
            records: Vec::new(),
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

    /// The decision of an explored foothold within the reuse radius of `step`'s, if any
    /// (recorded as [`Decision::Reused`] when it was accepted). A rejected one is
    /// returned as rejected again, without exploring.
    pub fn recall(&mut self, step: &PlannedStep) -> Option<Decision> {
        let r2 = self.settings.reuse_radius_m * self.settings.reuse_radius_m;
        let hit = self
            .known
            .iter()
            .filter(|k| (k.centre_W.xy() - step.foothold_W.xy()).norm_squared() <= r2)
            .min_by(|a, b| {
                let da = (a.centre_W.xy() - step.foothold_W.xy()).norm_squared();
                let db = (b.centre_W.xy() - step.foothold_W.xy()).norm_squared();
                da.total_cmp(&db)
            })?;
        let decision = match hit.decision {
            Decision::Accepted(c) | Decision::Reused(c) => Decision::Reused(c),
            rejected => rejected,
        };
        self.records.push(DecisionRecord {
            leg: step.leg,
            foothold_W: step.foothold_W,
            shift: step.shift,
            decision,
        });
        Some(decision)
    }

    /// Judges the exploration of `step`'s foothold, records the decision and remembers
    /// the foothold.
    ///
    /// # Errors
    /// [`PlanningError::NonFinite`] for an estimate with non-finite numbers.
    pub fn judge(&mut self, step: &PlannedStep, estimate: &FootholdEstimate) -> Result<Decision> {
        finite_vec("foothold", &step.foothold_W)?;
        for c in estimate.contacts() {
            finite_vec("contact", c)?;
        }
        let decision = self.decide(estimate)?;
        let centre = if estimate.touches > 0 {
            estimate
                .contacts()
                .iter()
                .fold(Vector3::zeros(), |a, c| a + c)
                / estimate.touches as f64
        } else {
            step.foothold_W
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
        let available_mu = if s.use_shrunk_cone {
            match cone.shrunk_mu() {
                Ok(mu) => mu,
                Err(_) => return Ok(uncertain),
            }
        } else {
            cone.mu()
        };
        let inclination = cone.normal().z.clamp(-1.0, 1.0).acos();
        let needed_angle = inclination + s.lateral_force_fraction.atan() + s.friction_margin_rad;
        let required_mu = if needed_angle < std::f64::consts::FRAC_PI_2 {
            needed_angle.tan()
        } else {
            f64::INFINITY
        };
        if required_mu > available_mu {
            let centre_W =
                e.contacts().iter().fold(Vector3::zeros(), |a, c| a + c) / e.touches.max(1) as f64;
            return Ok(Decision::Rejected(RejectReason::TooSteep {
                inclination_rad: inclination,
                required_mu,
                available_mu,
                cone,
                centre_W,
            }));
        }
        if !cone.mu().is_finite() {
            return Err(PlanningError::NonFinite { what: "mu" });
        }
        Ok(Decision::Accepted(cone))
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
