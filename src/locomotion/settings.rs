//! Settings of the haptic crawl, and their resolution against a robot.
//!
//! [`LocomotionSettings`] is what a user writes (a TOML file maps onto it): every
//! geometric quantity is optional and derived from the robot model when left out, and
//! the sections for the controller, the explorer, the probe driver, the planner and the
//! plugin are optional too: left out, they are the defaults tuned on the crate's own
//! robot carried over by the robot's scale ([`super::geometry`]); given, they are used
//! as they are. [`LocomotionSettings::resolve`] does that and refuses what the robot cannot
//! honour, naming the key and the limit.

use nalgebra::{SVector, Vector3};
use serde::{Deserialize, Serialize};

use super::error::{LocomotionError, Result};
use super::geometry::{
    RobotFacts, STRIDE_OF_STANCE_LENGTH, composite_inertia, min_support_inradius, stance_roll,
    stance_size, standing_pose,
};
use super::probe::ProbeSettings;
use super::robot_file::GaitOverrides;
use crate::estimation::ExplorerSettings;
use crate::planning::{CrawlSettings, HapticPluginSettings};
use crate::validate::in_range;
use crate::wbc::model::STANDARD_GRAVITY;
use crate::wbc::{ControllerSettings, Leg, RobotModel};

/// The crate's own robot's tuned standing joint angles (the reference of every default).
const REFERENCE_STANDING_Q: [f64; 12] = [
    0.0, 0.6, -1.2, 0.0, 0.6, -1.2, 0.0, -0.6, 1.2, 0.0, -0.6, 1.2,
];
/// The crate's own robot's tuned nominal feet, base frame, m.
const REFERENCE_FEET_B: [[f64; 2]; 4] = [
    [0.382, 0.216],
    [0.382, -0.216],
    [-0.382, 0.216],
    [-0.382, -0.216],
];

/// Timing and geometry of the crawl. Geometric fields left `None` come from the robot
/// file's `[gait]` table, else from the model ([`super::geometry`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaitSettings {
    /// Height of the base origin above the mean height of the feet's centres, m.
    /// Derived: hip depth plus 0.76 of the legs' extension, the hip-to-foot distance with
    /// the knee as straight as its limits allow (0.44 m on the crate's robot).
    pub body_height_m: Option<f64>,
    /// Nominal foot positions relative to the base, base frame x-y, m (LF, RF, LH, RH).
    /// Derived: under the hip flexion joints.
    pub nominal_feet_B: Option<[[f64; 2]; 4]>,
    /// Forward distance of one gait cycle, m. Derived: a quarter of the stance length.
    pub stride_m: Option<f64>,
    /// The swing rises this far above the higher of its ends, m. Derived: 0.1 m scaled by
    /// the reach ratio.
    pub swing_clearance_m: Option<f64>,
    /// A foothold's search starts this far above the highest foot, m. Derived: 0.1 m
    /// scaled by the reach ratio.
    pub search_height_m: Option<f64>,
    /// A landing gives up this far below its start, m. Derived: 0.35 m scaled.
    pub max_landing_depth_m: Option<f64>,
    /// After an accepted exploration the foot steps back onto the centre of its touches
    /// from this far above it, m. Derived: 0.02 m scaled.
    pub recentre_height_m: Option<f64>,
    /// Radius of the touch pattern around a foothold, m. Derived: 0.05 m scaled.
    pub touch_radius_m: Option<f64>,
    /// Smallest distance of the centre of mass from the support triangle's edges before a
    /// lift, m. Derived: 0.06 m scaled by the support inradius ratio.
    pub com_margin_m: Option<f64>,
    /// Swing stiffness, N/m. Derived: 1500 N/m scaled by the mass ratio.
    pub swing_stiffness_npm: Option<f64>,
    /// Largest distance, along the foothold's normal, between where a landing foot's
    /// centre stops and where the explored patch puts it (the centre of its touches), m;
    /// a landing beyond it is rejected ([`crate::planning::RejectReason::LandedOffPlane`])
    /// and the next shift tried. Derived: half the foot radius (15 mm on the crate's
    /// robot), or 0.01 m scaled for a point foot. Why: a foot resting against the side
    /// or the top corner of a step stands with its centre up to a radius off the tile's
    /// plane, while a landing on the explored patch stops within the scatter of the
    /// touches (about 1 mm of plane-fit residual at the default noise); half a radius is
    /// far from both.
    pub max_landing_offset_m: Option<f64>,
    /// Swing damping, N·s/m. Derived: 60 N·s/m scaled by the mass ratio.
    pub swing_damping_nspm: Option<f64>,
    /// The longest time between two good robot states the gait rides out holding its
    /// last command, s; a longer gap stops the walk ([`crate::locomotion::StopReason::SensorGap`]).
    /// Derived: the time a free fall takes over a tenth of the body height,
    /// `sqrt(0.2 h / g)` (0.095 s on the crate's robot, 38 ticks at 400 Hz): blind, the
    /// held torques are all that keeps the trunk up, and that is the drop after which a
    /// stance cannot be trusted to be where it was.
    pub max_sensor_gap_s: Option<f64>,
    /// Time to move the centre of mass before a lift, s: a smoothstep of the trunk target
    /// whose velocity and acceleration (times the mass) are fed forward. Default 0.6. The
    /// shortest: a longer shift, or one over a slippery stance, takes as long as its peak
    /// acceleration needs to stay within the weakest stance cone (at most ten times this).
    pub com_shift_s: f64,
    /// Mean speed of a swing, m/s. Default 0.6.
    pub swing_speed_mps: f64,
    /// Descent speed of a landing, m/s. Default 0.2.
    pub landing_speed_mps: f64,
    /// Time to stand still before the first step, s. Default 0.3.
    pub settle_s: f64,
    /// The walk stops ([`super::StopReason::NoProgress`]) after this many steps in a row
    /// without the trunk gaining a quarter of a stride toward the goal. Default 12.
    pub max_steps_without_progress: u32,
    /// Detours in a row (without a quarter stride of progress between them) before the
    /// walk stops. A detour starts where the walk would otherwise stop (a leg without an
    /// acceptable foothold, or no progress): the stuck foot goes back to the foothold it
    /// stood on and the stance moves, as a crab step with the body's heading held, to a
    /// point one stance width to the side, away from that foot, and half a stance length
    /// ahead, so the stuck foot moves onto the track its opposite foot walked.
    /// 0 turns detours off. Default 0 (off). An earlier detour that turned the body
    /// toward a waypoint instead was measured on the crate's robot (seeds 4 and 5, where
    /// the walk stops without detours): the body turned only about 23°, the stuck foot
    /// met the same tile again and stance feet slid 25–27 mm while the robot turned on
    /// steep, slippery tiles.
    pub max_detours: u32,
    /// Whether a step is aborted when the stance's force margin runs out while the leg
    /// is lifted and the trunk is driven off its path (a push): the leg is put down where
    /// it is and the step starts again once the trunk is steady
    /// ([`crate::locomotion::Event::StepAborted`]; [`crate::locomotion::MARGIN_RESIDUAL_FRACTION`]).
    /// Off, the lost margin is still reported ([`crate::locomotion::Fault::StanceMarginLost`]).
    /// Default true.
    pub abort_on_lost_margin: bool,
    /// Which landings are pressed before the foot stands: the landed foot pushes down
    /// (tilted into its cone) with up to a fifth of the weight while the other three
    /// feet stand, and a foot that moves along the surface under it is rejected
    /// ([`crate::planning::RejectReason::SlidUnderLoad`]). A pressed landing lands first
    /// at the far end of the stance's roll path and is pressed there along the roll and
    /// against it, then steps back and is pressed both ways where it stands. Default
    /// [`LandingPress::Explored`].
    pub landing_press: LandingPress,
}

/// Which landings the crawl presses before the foot stands ([`GaitSettings::landing_press`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum LandingPress {
    /// None.
    Off,
    /// Landings on explored footholds (accepted or reused): about 1.4 s each
    /// (four presses of 0.3 s, and the step back from the roll's far end). A foot
    /// whose touches fit a plane across an edge slides off it under the press.
    #[default]
    Explored,
    /// Every landing, fixed and fallback cones and returns included.
    All,
}

impl Default for GaitSettings {
    fn default() -> Self {
        Self {
            body_height_m: None,
            nominal_feet_B: None,
            stride_m: None,
            swing_clearance_m: None,
            search_height_m: None,
            max_landing_depth_m: None,
            recentre_height_m: None,
            touch_radius_m: None,
            com_margin_m: None,
            swing_stiffness_npm: None,
            max_landing_offset_m: None,
            swing_damping_nspm: None,
            max_sensor_gap_s: None,
            com_shift_s: 0.6,
            swing_speed_mps: 0.6,
            landing_speed_mps: 0.2,
            settle_s: 0.3,
            max_steps_without_progress: 12,
            max_detours: 0,
            abort_on_lost_margin: true,
            landing_press: LandingPress::Explored,
        }
    }
}

/// Every setting of the haptic crawl.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LocomotionSettings {
    /// Land every foot with a flat-ground cone of this coefficient and explore nothing
    /// (the open-source controllers' configuration). Default none.
    pub fixed_cone_mu: Option<f64>,
    /// The gait.
    pub gait: GaitSettings,
    /// The whole-body controller; derived when left out.
    pub controller: Option<ControllerSettings>,
    /// The haptic explorer; derived when left out.
    pub explorer: Option<ExplorerSettings>,
    /// The probing leg's driver; derived when left out.
    pub probe: Option<ProbeSettings>,
    /// The crawl planner; derived when left out.
    pub planner: Option<CrawlSettings>,
    /// The haptic plugin; derived when left out.
    pub plugin: Option<HapticPluginSettings>,
    /// Stance-check SOCPs of the plugin's judge per control tick (>= 1). Default 1.
    pub judge_solves_per_tick: u32,
}

impl Default for LocomotionSettings {
    fn default() -> Self {
        Self {
            fixed_cone_mu: None,
            gait: GaitSettings::default(),
            controller: None,
            explorer: None,
            probe: None,
            planner: None,
            plugin: None,
            judge_solves_per_tick: 1,
        }
    }
}

/// How the robot compares with the crate's own robot, the reference of every default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotScale {
    /// Mass over the reference's (35 kg).
    pub mass_ratio: f64,
    /// Reach over the reference's (0.58 m).
    pub length_ratio: f64,
    /// Composite inertia about the COM in the standing pose over the reference's, per
    /// world axis (x, y, z).
    pub inertia_ratio: [f64; 3],
    /// Smallest support-triangle inradius of the nominal feet over the reference's.
    pub inradius_ratio: f64,
}

/// The gait with every quantity decided.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedGait {
    /// Base origin above the mean of the foot centres, m.
    pub body_height_m: f64,
    /// Nominal feet, base frame x-y, m.
    pub nominal_feet_B: [[f64; 2]; 4],
    /// Stride, m.
    pub stride_m: f64,
    /// Swing clearance, m.
    pub swing_clearance_m: f64,
    /// Search height above the highest foot, m.
    pub search_height_m: f64,
    /// Deepest landing below its start, m.
    pub max_landing_depth_m: f64,
    /// Recentring height, m.
    pub recentre_height_m: f64,
    /// COM margin before a lift, m.
    pub com_margin_m: f64,
    /// Swing stiffness, N/m.
    pub swing_stiffness_npm: f64,
    /// Swing damping, N·s/m.
    pub swing_damping_nspm: f64,
    /// The longest gap between good robot states ridden out, s.
    pub max_sensor_gap_s: f64,
    /// Shortest COM shift time, s ([`GaitSettings::com_shift_s`]).
    pub com_shift_s: f64,
    /// Swing speed, m/s.
    pub swing_speed_mps: f64,
    /// Landing speed, m/s.
    pub landing_speed_mps: f64,
    /// Settling time, s.
    pub settle_s: f64,
    /// Steps without progress before the walk stops (or detours).
    pub max_steps_without_progress: u32,
    /// Detours in a row before the walk stops.
    pub max_detours: u32,
    /// Whether a step is aborted when the stance's force margin runs out.
    pub abort_on_lost_margin: bool,
    /// Which landings are pressed before the foot stands.
    pub landing_press: LandingPress,
    /// Largest landing offset from the foothold's plane, m.
    pub max_landing_offset_m: f64,
    /// Base origin above the mean ground under the feet when standing, m.
    pub standing_base_height_m: f64,
    /// Standing joint angles, rad (legs LF, RF, LH, RH, base to foot).
    pub standing_q: [f64; 12],
    /// Each leg's stance roll, base frame x-y, m (legs LF, RF, LH, RH): how far its
    /// sphere foot's contact rolls along the ground over one stance
    /// ([`super::geometry::stance_roll`]; zero for a point foot): the crawl's roll
    /// before it has measured one ([`super::HapticCrawl::stance_roll`]). Derived, not a
    /// setting.
    pub stance_roll_B: [[f64; 2]; 4],
}

/// Settings resolved against one robot: what [`super::HapticCrawl`] runs with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedSettings {
    /// Fixed-cone mode.
    pub fixed_cone_mu: Option<f64>,
    /// The gait.
    pub gait: ResolvedGait,
    /// The controller.
    pub controller: ControllerSettings,
    /// The explorer.
    pub explorer: ExplorerSettings,
    /// The probe driver.
    pub probe: ProbeSettings,
    /// The planner.
    pub planner: CrawlSettings,
    /// The plugin.
    pub plugin: HapticPluginSettings,
    /// Judge SOCPs per tick.
    pub judge_solves_per_tick: u32,
    /// The robot's scale against the reference.
    pub scale: RobotScale,
}

/// The reference explorer (the crate's robot's tuned values), before scaling: the
/// defaults with a search 0.3 m deep (the ground under a foothold on wedges may lie 15 cm
/// below the highest foot).
pub fn reference_explorer() -> ExplorerSettings {
    let mut s = ExplorerSettings::default();
    s.motion.max_depth_m = 0.3;
    s
}

fn pick(setting: Option<f64>, file: Option<f64>, derived: f64) -> f64 {
    setting.or(file).unwrap_or(derived)
}

impl LocomotionSettings {
    /// Checks the fields that do not depend on the robot.
    ///
    /// # Errors
    /// [`LocomotionError::OutOfRange`] / [`LocomotionError::NonFinite`] naming the field,
    /// and the validation errors of the given sections.
    pub fn validate(&self) -> Result<()> {
        if let Some(mu) = self.fixed_cone_mu {
            in_range::<LocomotionError>("fixed_cone_mu", mu, 0.01, 5.0, "[0.01, 5]")?;
        }
        let g = &self.gait;
        let lengths = [
            ("gait.body_height_m", g.body_height_m, 0.01, 5.0),
            ("gait.stride_m", g.stride_m, 1e-3, 2.0),
            ("gait.swing_clearance_m", g.swing_clearance_m, 0.0, 1.0),
            ("gait.search_height_m", g.search_height_m, 0.0, 1.0),
            ("gait.max_landing_depth_m", g.max_landing_depth_m, 0.01, 2.0),
            ("gait.recentre_height_m", g.recentre_height_m, 0.0, 0.5),
            ("gait.touch_radius_m", g.touch_radius_m, 1e-3, 0.5),
            ("gait.com_margin_m", g.com_margin_m, 0.0, 0.5),
            ("gait.swing_stiffness_npm", g.swing_stiffness_npm, 1.0, 1e6),
            ("gait.swing_damping_nspm", g.swing_damping_nspm, 0.0, 1e5),
            ("gait.max_sensor_gap_s", g.max_sensor_gap_s, 1e-3, 10.0),
            (
                "gait.max_landing_offset_m",
                g.max_landing_offset_m,
                1e-4,
                0.5,
            ),
        ];
        for (what, v, lo, hi) in lengths {
            if let Some(v) = v {
                in_range::<LocomotionError>(what, v, lo, hi, "see the field's documentation")?;
            }
        }
        if let Some(feet) = &g.nominal_feet_B {
            for f in feet {
                in_range::<LocomotionError>("gait.nominal_feet_B", f[0], -5.0, 5.0, "[-5, 5] m")?;
                in_range::<LocomotionError>("gait.nominal_feet_B", f[1], -5.0, 5.0, "[-5, 5] m")?;
            }
        }
        in_range::<LocomotionError>(
            "gait.com_shift_s",
            g.com_shift_s,
            0.01,
            10.0,
            "[0.01, 10] s",
        )?;
        in_range::<LocomotionError>(
            "gait.swing_speed_mps",
            g.swing_speed_mps,
            0.01,
            10.0,
            "[0.01, 10] m/s",
        )?;
        in_range::<LocomotionError>(
            "gait.landing_speed_mps",
            g.landing_speed_mps,
            0.01,
            2.0,
            "[0.01, 2] m/s",
        )?;
        in_range::<LocomotionError>("gait.settle_s", g.settle_s, 0.0, 60.0, "[0, 60] s")?;
        if g.max_steps_without_progress == 0 {
            return Err(LocomotionError::OutOfRange {
                what: "gait.max_steps_without_progress",
                value: 0.0,
                allowed: ">= 1",
            });
        }
        if g.max_detours > 100 {
            return Err(LocomotionError::OutOfRange {
                what: "gait.max_detours",
                value: f64::from(g.max_detours),
                allowed: "[0, 100]",
            });
        }
        if self.judge_solves_per_tick == 0 {
            return Err(LocomotionError::OutOfRange {
                what: "judge_solves_per_tick",
                value: 0.0,
                allowed: ">= 1",
            });
        }
        if let Some(c) = &self.controller {
            c.validate()?;
        }
        if let Some(e) = &self.explorer {
            e.validate()?;
        }
        if let Some(p) = &self.probe {
            p.validate()?;
        }
        if let Some(p) = &self.planner {
            p.validate()?;
        }
        if let Some(p) = &self.plugin {
            p.validate()?;
        }
        Ok(())
    }

    /// Resolves every setting against `model`, with the robot file's `[gait]` overrides
    /// `file` (settings given here win over the file, the file over the derivation).
    ///
    /// # Errors
    /// The errors of [`LocomotionSettings::validate`], and
    /// [`LocomotionError::Unhonourable`] naming the key and the robot's limit for a body
    /// height beyond the legs' reach, nominal feet the legs cannot reach, a stance force
    /// bound three feet cannot carry the weight with, standing torques beyond the URDF's
    /// limits, or a COM margin beyond the support triangles' inradius.
    pub fn resolve(&self, model: &RobotModel, file: &GaitOverrides) -> Result<ResolvedSettings> {
        self.validate()?;
        let reference = RobotModel::quadruped()?;
        let ref_facts = RobotFacts::of(&reference)?;
        let facts = RobotFacts::of(model)?;
        let g = &self.gait;

        let body_height = pick(
            g.body_height_m,
            file.body_height_m,
            facts.derived_body_height_m(),
        );
        if body_height > facts.max_body_height_m() {
            return Err(LocomotionError::Unhonourable {
                key: "gait.body_height_m",
                value: body_height,
                limit: format!(
                    "at most {:.3} m: {} of the hip depth {:.3} m plus the legs' extension \
                     {:.3} m (the knees as straight as their limits allow)",
                    facts.max_body_height_m(),
                    super::geometry::MAX_BODY_HEIGHT_OF_REACH,
                    facts.hip_depth_m,
                    facts.extension_m
                ),
            });
        }
        let feet = g
            .nominal_feet_B
            .or(file.nominal_feet_B)
            .unwrap_or(facts.feet_under_hips_B);
        let length_ratio = facts.reach_m / ref_facts.reach_m;
        let mass_ratio = facts.mass_kg / ref_facts.mass_kg;
        let inradius = min_support_inradius(&feet);
        let inradius_ratio = inradius / min_support_inradius(&REFERENCE_FEET_B);
        let (stance_length, _) = stance_size(&feet);
        let stride = pick(
            g.stride_m,
            file.stride_m,
            STRIDE_OF_STANCE_LENGTH * stance_length,
        );
        if stride.is_nan() || stride <= 0.0 {
            return Err(LocomotionError::Unhonourable {
                key: "gait.nominal_feet_B",
                value: stance_length,
                limit: "front feet must be ahead of the hind feet".to_string(),
            });
        }

        // Standing pose: the file's (or the IK's at the body height).
        let feet_B: [Vector3<f64>; 4] =
            std::array::from_fn(|i| Vector3::new(feet[i][0], feet[i][1], -body_height));
        let standing_q: [f64; 12] = match file.standing_q {
            Some(q) if g.body_height_m.is_none() && g.nominal_feet_B.is_none() => q,
            _ => {
                let q = standing_pose(model, &feet_B)?;
                std::array::from_fn(|i| q[i])
            }
        };
        let standing_base_height = match file.standing_base_height_m {
            Some(h) if g.body_height_m.is_none() => h,
            _ => body_height + facts.foot_radius_m,
        };

        // Inertia ratio in the standing poses.
        let inertia_of = |m: &RobotModel, q: &[f64; 12]| -> Result<nalgebra::Matrix3<f64>> {
            let mut data = m.make_data();
            m.update(
                &mut data,
                &Vector3::zeros(),
                &nalgebra::UnitQuaternion::identity(),
                &SVector::<f64, 12>::from_column_slice(q),
            )?;
            Ok(composite_inertia(m, &data))
        };
        let I = inertia_of(model, &standing_q)?;
        let I_ref = inertia_of(&reference, &REFERENCE_STANDING_Q)?;
        let inertia_ratio = [
            I[(0, 0)] / I_ref[(0, 0)],
            I[(1, 1)] / I_ref[(1, 1)],
            I[(2, 2)] / I_ref[(2, 2)],
        ];
        let scale = RobotScale {
            mass_ratio,
            length_ratio,
            inertia_ratio,
            inradius_ratio,
        };

        let com_margin = g.com_margin_m.unwrap_or(0.06 * inradius_ratio);
        if com_margin >= inradius {
            return Err(LocomotionError::Unhonourable {
                key: "gait.com_margin_m",
                value: com_margin,
                limit: format!("below {inradius:.3} m, the smallest support triangle's inradius"),
            });
        }
        let gait = ResolvedGait {
            body_height_m: body_height,
            nominal_feet_B: feet,
            stride_m: stride,
            swing_clearance_m: pick(
                g.swing_clearance_m,
                file.swing_clearance_m,
                0.1 * length_ratio,
            ),
            search_height_m: pick(g.search_height_m, file.search_height_m, 0.1 * length_ratio),
            max_landing_depth_m: pick(
                g.max_landing_depth_m,
                file.max_landing_depth_m,
                0.35 * length_ratio,
            ),
            recentre_height_m: g.recentre_height_m.unwrap_or(0.02 * length_ratio),
            com_margin_m: com_margin,
            swing_stiffness_npm: g.swing_stiffness_npm.unwrap_or(1500.0 * mass_ratio),
            swing_damping_nspm: g.swing_damping_nspm.unwrap_or(60.0 * mass_ratio),
            max_sensor_gap_s: g
                .max_sensor_gap_s
                .unwrap_or((0.2 * body_height / crate::wbc::model::STANDARD_GRAVITY).sqrt()),
            com_shift_s: g.com_shift_s,
            swing_speed_mps: g.swing_speed_mps,
            landing_speed_mps: g.landing_speed_mps,
            settle_s: g.settle_s,
            max_steps_without_progress: g.max_steps_without_progress,
            max_detours: g.max_detours,
            abort_on_lost_margin: g.abort_on_lost_margin,
            landing_press: g.landing_press,
            max_landing_offset_m: g
                .max_landing_offset_m
                .unwrap_or(if facts.foot_radius_m > 0.0 {
                    0.5 * facts.foot_radius_m
                } else {
                    0.01 * length_ratio
                }),
            standing_base_height_m: standing_base_height,
            standing_q,
            stance_roll_B: stance_roll(model, &feet_B, stride)?,
        };

        let controller = match &self.controller {
            Some(c) => c.clone(),
            None => scale_controller(&ControllerSettings::default(), &scale),
        };
        let weight = facts.mass_kg * STANDARD_GRAVITY;
        if 3.0 * controller.stance.max_normal_force_n < weight {
            return Err(LocomotionError::Unhonourable {
                key: "controller.stance.max_normal_force_n",
                value: controller.stance.max_normal_force_n,
                limit: format!(
                    "at least {:.1} N: three stance feet must carry the weight {:.1} N",
                    weight / 3.0,
                    weight
                ),
            });
        }
        check_standing_torques(model, &gait, &controller, weight)?;

        let explorer = match &self.explorer {
            Some(e) => *e,
            None => {
                let mut e = scale_explorer(&reference_explorer(), &scale);
                if let Some(r) = g.touch_radius_m.or(file.touch_radius_m) {
                    e.pattern.radius_m = r;
                }
                e
            }
        };
        let probe = match &self.probe {
            Some(p) => p.clone(),
            None => scale_probe(&ProbeSettings::default(), &scale),
        };
        let planner = match &self.planner {
            Some(p) => *p,
            None => {
                let mut p = CrawlSettings {
                    stride_m: stride,
                    nominal_feet_B: feet,
                    ..CrawlSettings::default()
                };
                p.com_margin_m *= inradius_ratio;
                p.shift_m *= length_ratio;
                p.goal_tolerance_m *= length_ratio;
                p
            }
        };
        if planner.com_margin_m >= inradius {
            return Err(LocomotionError::Unhonourable {
                key: "planner.com_margin_m",
                value: planner.com_margin_m,
                limit: format!("below {inradius:.3} m, the smallest support triangle's inradius"),
            });
        }
        let plugin = match &self.plugin {
            Some(p) => *p,
            None => HapticPluginSettings {
                reuse_radius_m: HapticPluginSettings::default().reuse_radius_m * length_ratio,
                ..HapticPluginSettings::default()
            },
        };
        Ok(ResolvedSettings {
            fixed_cone_mu: self.fixed_cone_mu,
            gait,
            controller,
            explorer,
            probe,
            planner,
            plugin,
            judge_solves_per_tick: self.judge_solves_per_tick,
            scale,
        })
    }
}

/// The controller's settings tuned on the crate's robot, carried over to a robot of
/// `scale`: linear trunk gains, the swing impedance cap and the stance force bound by the
/// mass ratio, angular gains by the inertia ratio per axis.
pub fn scale_controller(c: &ControllerSettings, scale: &RobotScale) -> ControllerSettings {
    let mut c = c.clone();
    for k in 0..3 {
        c.kp_linear[k] *= scale.mass_ratio;
        c.kd_linear[k] *= scale.mass_ratio;
        c.kp_angular[k] *= scale.inertia_ratio[k];
        c.kd_angular[k] *= scale.inertia_ratio[k];
    }
    c.max_swing_impedance_force_n *= scale.mass_ratio;
    c.stance.max_normal_force_n *= scale.mass_ratio;
    c
}

/// The explorer's settings tuned on the crate's robot, carried over to a robot of
/// `scale`: the pattern, hover, slide, retract and search lengths and the slip
/// displacement floor by the length ratio; the contact force threshold, slide stiffness,
/// damping, forces, the slide's force error and its default effective mass by the mass
/// ratio. Speeds, times, probabilities and noise priors (facts of the sensors) are kept.
pub fn scale_explorer(e: &ExplorerSettings, scale: &RobotScale) -> ExplorerSettings {
    let (l, m) = (scale.length_ratio, scale.mass_ratio);
    let mut e = *e;
    e.pattern.radius_m *= l;
    e.pattern.hover_height_m *= l;
    e.detector.force_threshold_n *= m;
    e.slide.length_m *= l;
    e.slide.stiffness_npm *= m;
    e.slide.damping_nspm *= m;
    e.slide.max_normal_force_n *= m;
    e.slide.preload_n *= m;
    e.slide.force_sigma_n *= m;
    e.slide.effective_mass_kg *= m;
    e.slide.slip_displacement_m *= l;
    e.slide.return_distance_m *= l;
    e.motion.retract_m *= l;
    e.motion.max_depth_m *= l;
    e
}

/// The probe driver's settings carried over to a robot of `scale`: stiffness and damping
/// by the mass ratio.
pub fn scale_probe(p: &ProbeSettings, scale: &RobotScale) -> ProbeSettings {
    let mut p = p.clone();
    p.stiffness_npm *= scale.mass_ratio;
    p.damping_nspm *= scale.mass_ratio;
    p
}

/// In the standing pose on flat ground, each foot carrying a third of the weight (the
/// load of a three-legged stance with the COM at its centre) must need joint torques
/// within the controller's limits.
fn check_standing_torques(
    model: &RobotModel,
    gait: &ResolvedGait,
    controller: &ControllerSettings,
    weight: f64,
) -> Result<()> {
    let mut data = model.make_data();
    let q = SVector::<f64, 12>::from_column_slice(&gait.standing_q);
    model.update(
        &mut data,
        &Vector3::zeros(),
        &nalgebra::UnitQuaternion::identity(),
        &q,
    )?;
    let limits = model.effort_limits() * controller.torque_limit_fraction;
    let f = Vector3::new(0.0, 0.0, weight / 3.0);
    for leg in Leg::ALL {
        let tau = -(data.foot_jacobian(leg).transpose() * f) + data.gravity_torques(leg);
        for k in 0..3 {
            let j = 3 * leg.index() + k;
            if tau[k].abs() > limits[j] {
                return Err(LocomotionError::Unhonourable {
                    key: "gait.body_height_m",
                    value: gait.body_height_m,
                    limit: format!(
                        "standing on three legs needs {:.1} N·m at joint `{}`, beyond its \
                         limit {:.1} N·m",
                        tau[k].abs(),
                        model.leg(leg).joints[k].name,
                        limits[j]
                    ),
                });
            }
        }
    }
    Ok(())
}
