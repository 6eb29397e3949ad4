//! The footstep-planner interface and a static crawl-gait planner.

use nalgebra::{Rotation3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::error::{PlanningError, Result, finite, finite_vec, in_range, valid_state};
use crate::wbc::{Leg, RobotState};

/// One planned step of a static gait: shift the centre of mass, then move one leg.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlannedStep {
    /// The leg that moves.
    pub leg: Leg,
    /// The nominal foothold, world, m (`z` is the planner's guess of the ground height).
    pub foothold_W: Vector3<f64>,
    /// Where the centre of mass should be (horizontally) before the leg lifts, world, m:
    /// inside the other three feet's support triangle with the configured margin.
    pub com_target_W: Vector3<f64>,
    /// Base heading to hold during the step, rad.
    pub yaw_rad: f64,
    /// How often this step has been shifted away from the planner's first choice.
    pub shift: u32,
}

/// The interface a locomotion stack implements: the next footholds, given the robot
/// state, where its feet are and a goal. [`super::HapticPlugin`] wraps any
/// implementation.
pub trait FootstepPlanner {
    /// The next step towards `goal_W` (world, m; only `x, y` matter), or `None` when the
    /// goal is reached. `state` is the tick's measurement
    /// ([`crate::wbc::RobotState`]); `feet_W` are the foot centres (world, m, by
    /// [`Leg::index`]) from the model's kinematics of that state
    /// ([`crate::wbc::RobotData::foot_position`]).
    ///
    /// # Errors
    /// Bad input (a field of `state` or a foot position not finite), or a stance that
    /// leaves no room for the centre of mass.
    fn next_step(
        &mut self,
        state: &RobotState,
        feet_W: &[Vector3<f64>; 4],
        goal_W: &Vector3<f64>,
    ) -> Result<Option<PlannedStep>>;

    /// An alternative to a rejected step, `attempt = 1, 2, …`: the same leg, the foothold
    /// moved. `None` when the planner has no more alternatives.
    fn shifted(&self, step: &PlannedStep, attempt: u32) -> Option<PlannedStep>;
}

/// Settings of the crawl planner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CrawlSettings {
    /// Forward distance of one gait cycle (each foot moves this far), and the longest
    /// step, m. Default 0.191: a quarter of the default stance length, so a hind foot
    /// lands where a front foot stood four cycles before (and reuses its exploration).
    pub stride_m: f64,
    /// Nominal foot positions relative to the base, base frame (x forward, y left), m,
    /// by [`Leg::index`]. Default: the nominal stance of `assets/quadruped.urdf`, 0.764 m
    /// long and 0.432 m wide.
    pub nominal_feet_B: [[f64; 2]; 4],
    /// Smallest horizontal distance from the COM target to the support triangle's
    /// edges, m. Default 0.04.
    pub com_margin_m: f64,
    /// Distance by which a rejected foothold is moved per shift, m. Default 0.07.
    pub shift_m: f64,
    /// The heading is taken toward the goal as seen from at least this far away, m
    /// (a small sideways offset then turns the body only a little). Default 1.0.
    pub heading_lookahead_m: f64,
    /// The goal is reached when the centre of the four feet is this close to it
    /// (horizontally), m.
    /// Default 0.05.
    pub goal_tolerance_m: f64,
}

impl Default for CrawlSettings {
    fn default() -> Self {
        Self {
            stride_m: 0.191,
            nominal_feet_B: [
                [0.382, 0.216],
                [0.382, -0.216],
                [-0.382, 0.216],
                [-0.382, -0.216],
            ],
            com_margin_m: 0.04,
            shift_m: 0.07,
            heading_lookahead_m: 1.0,
            goal_tolerance_m: 0.05,
        }
    }
}

impl CrawlSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`PlanningError::OutOfRange`] or [`PlanningError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        in_range("stride_m", self.stride_m, 1e-3, 2.0, "[0.001, 2]")?;
        for f in &self.nominal_feet_B {
            finite("nominal_feet_B", f[0])?;
            finite("nominal_feet_B", f[1])?;
        }
        in_range("com_margin_m", self.com_margin_m, 0.0, 1.0, "[0, 1]")?;
        in_range("shift_m", self.shift_m, 1e-3, 1.0, "[0.001, 1]")?;
        in_range(
            "goal_tolerance_m",
            self.goal_tolerance_m,
            1e-3,
            10.0,
            "[0.001, 10]",
        )?;
        Ok(())
    }
}

/// A static crawl gait: one leg at a time in the order LH, LF, RH, RF; before each
/// lift the centre of mass moves to the incentre of the other three feet (the point
/// with the largest margin), which must be at least `com_margin_m` inside. A leg whose
/// other three feet leave less is skipped for the next one in the order that can be
/// lifted (after shifted footholds the feet may stand so); only when no leg can be lifted
/// is the stance an error.
#[derive(Debug, Clone, PartialEq)]
pub struct CrawlPlanner {
    settings: CrawlSettings,
    phase: usize,
    /// A held body heading (yaw, rad): the feet then move straight toward the goal
    /// without the body turning (a crab step, for detours).
    held_yaw_rad: Option<f64>,
}

/// Crawl order: each hind leg is followed by the front leg on its side.
pub const CRAWL_ORDER: [Leg; 4] = [
    Leg::LeftHind,
    Leg::LeftFront,
    Leg::RightHind,
    Leg::RightFront,
];

impl CrawlPlanner {
    /// A planner starting its cycle with the left hind leg.
    ///
    /// # Errors
    /// A validation error of the settings.
    pub fn new(settings: CrawlSettings) -> Result<Self> {
        settings.validate()?;
        Ok(Self {
            settings,
            phase: 0,
            held_yaw_rad: None,
        })
    }

    /// Holds the body's heading at `yaw_rad` (world, rad, about +z), or releases it
    /// (`None`). With a held heading the stance moves straight toward the goal, sideways
    /// or diagonally if the goal is off the heading (a crab walk): the body does not turn.
    /// Without one (the default) the body heads for the goal.
    ///
    /// # Errors
    /// [`PlanningError::NonFinite`] for a NaN or infinite yaw; nothing changes.
    pub fn hold_heading(&mut self, yaw_rad: Option<f64>) -> Result<()> {
        if let Some(y) = yaw_rad {
            finite("yaw_rad", y)?;
        }
        self.held_yaw_rad = yaw_rad;
        Ok(())
    }

    /// The held heading, if any (rad).
    pub fn held_heading(&self) -> Option<f64> {
        self.held_yaw_rad
    }

    /// The settings.
    pub fn settings(&self) -> &CrawlSettings {
        &self.settings
    }
}

/// The centre (mean) of four foot positions, world, m.
pub fn feet_centre(feet_W: &[Vector3<f64>; 4]) -> Vector3<f64> {
    feet_W.iter().fold(Vector3::zeros(), |a, f| a + f) / 4.0
}

/// Incentre and inradius of the horizontal triangle `a, b, c`.
pub fn incentre(a: &Vector2<f64>, b: &Vector2<f64>, c: &Vector2<f64>) -> (Vector2<f64>, f64) {
    let (la, lb, lc) = ((b - c).norm(), (c - a).norm(), (a - b).norm());
    let perimeter = la + lb + lc;
    if perimeter <= 0.0 {
        return (*a, 0.0);
    }
    let centre = (a * la + b * lb + c * lc) / perimeter;
    let area2 = ((b - a).x * (c - a).y - (b - a).y * (c - a).x).abs();
    (centre, area2 / perimeter)
}

/// The distance from the support triangle's edges, m, at which the centre of mass gives
/// each corner foot at least its smallest normal force: standing on the three feet at
/// `tri` (x-y, m), the foot at corner `k`, at height `h_k` over the opposite edge,
/// carries `W d / h_k` of the weight `weight_n` (N) when the centre of mass is `d` inside
/// that edge, so `floor_n[k]` (N) needs `d >= floor_n[k] h_k / W`. The largest over the
/// corners; zero for a degenerate triangle or a bad weight.
pub fn force_floor_margin(tri: &[Vector2<f64>; 3], floor_n: [f64; 3], weight_n: f64) -> f64 {
    let mut extra: f64 = 0.0;
    for k in 0..3 {
        let (a, b) = (tri[(k + 1) % 3], tri[(k + 2) % 3]);
        let len = (b - a).norm();
        if len <= 0.0 {
            continue;
        }
        let h = (b - a).perp(&(tri[k] - a)).abs() / len;
        extra = extra.max(floor_n[k] * h / weight_n);
    }
    if extra.is_finite() && weight_n > 0.0 {
        extra
    } else {
        0.0
    }
}

/// The point of the horizontal triangle `tri` shrunk by `margin_m` (every edge moved
/// inward by the margin) closest to `p`: `p` itself when it already has the margin, so
/// the centre of mass moves no further than it must.
///
/// # Errors
/// [`PlanningError::SupportTooSmall`] when the triangle's inradius is below the margin.
pub fn support_point(
    tri: &[Vector2<f64>; 3],
    p: &Vector2<f64>,
    margin_m: f64,
) -> Result<Vector2<f64>> {
    let (centre, inradius) = incentre(&tri[0], &tri[1], &tri[2]);
    if inradius.is_nan() || margin_m.is_nan() || inradius <= margin_m {
        return Err(PlanningError::SupportTooSmall {
            inradius_m: inradius,
            margin_m,
        });
    }
    let scale = (inradius - margin_m) / inradius;
    let v = [
        centre + (tri[0] - centre) * scale,
        centre + (tri[1] - centre) * scale,
        centre + (tri[2] - centre) * scale,
    ];
    let orientation = (v[1] - v[0]).perp(&(v[2] - v[0])).signum();
    let inside = (0..3).all(|k| (v[(k + 1) % 3] - v[k]).perp(&(p - v[k])) * orientation >= 0.0);
    if inside {
        return Ok(*p);
    }
    let mut best = v[0];
    let mut best_d = f64::INFINITY;
    for k in 0..3 {
        let (a, b) = (v[k], v[(k + 1) % 3]);
        let e = b - a;
        let t = ((p - a).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
        let q = a + e * t;
        let d = (q - p).norm_squared();
        if d < best_d {
            best_d = d;
            best = q;
        }
    }
    Ok(best)
}

impl FootstepPlanner for CrawlPlanner {
    fn next_step(
        &mut self,
        state: &RobotState,
        feet_W: &[Vector3<f64>; 4],
        goal_W: &Vector3<f64>,
    ) -> Result<Option<PlannedStep>> {
        valid_state(state)?;
        for f in feet_W {
            finite_vec("foot position", f)?;
        }
        finite_vec("goal", goal_W)?;
        // Progress is measured at the centre of the four feet: the base follows it.
        let centre_feet = feet_centre(feet_W);
        let to_goal = Vector2::new(goal_W.x - centre_feet.x, goal_W.y - centre_feet.y);
        let distance = to_goal.norm();
        if distance <= self.settings.goal_tolerance_m {
            return Ok(None);
        }
        // Head for the goal, but through a point at least `heading_lookahead_m` ahead, so
        // a sideways offset near the goal does not turn the body.
        let yaw = self.held_yaw_rad.unwrap_or_else(|| {
            to_goal
                .y
                .atan2(to_goal.x.abs().max(self.settings.heading_lookahead_m) * to_goal.x.signum())
        });
        // The leg whose turn it is, unless the other three feet leave the centre of mass
        // too thin a triangle: then the next leg in the crawl order that can be lifted
        // (moving it changes the triangles; the order resumes after it).
        let mut chosen = None;
        let mut scheduled_inradius = None;
        for k in 0..CRAWL_ORDER.len() {
            let phase = (self.phase + k) % CRAWL_ORDER.len();
            let leg = CRAWL_ORDER[phase];
            let mut others = [Vector2::zeros(); 3];
            for (slot, l) in others
                .iter_mut()
                .zip(Leg::ALL.iter().filter(|&&l| l != leg))
            {
                *slot = feet_W[l.index()].xy();
            }
            let (centre, inradius) = incentre(&others[0], &others[1], &others[2]);
            scheduled_inradius.get_or_insert(inradius);
            if inradius >= self.settings.com_margin_m {
                chosen = Some((phase, leg, centre));
                break;
            }
        }
        let Some((phase, leg, centre)) = chosen else {
            return Err(PlanningError::SupportTooSmall {
                inradius_m: scheduled_inradius.unwrap_or(0.0),
                margin_m: self.settings.com_margin_m,
            });
        };
        // The foot lands at its nominal offset from the centre of the four feet, advanced
        // by 5/8 of a stride: in steady state every foot then moves exactly one stride per
        // cycle (the centre moves a quarter of each step), always forward. Near the goal
        // the advance shrinks so the stance centre stops at the goal.
        // With a held heading the advance points at the goal itself.
        let advance = (0.625 * self.settings.stride_m).min(distance);
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
        let centre_next = match self.held_yaw_rad {
            Some(_) => {
                let d = to_goal * (advance / distance);
                centre_feet + Vector3::new(d.x, d.y, 0.0)
            }
            None => centre_feet + rot * Vector3::new(advance, 0.0, 0.0),
        };
        let nominal = self.settings.nominal_feet_B[leg.index()];
        let offset = rot * Vector3::new(nominal[0], nominal[1], 0.0);
        let mut foothold = Vector3::new(
            centre_next.x + offset.x,
            centre_next.y + offset.y,
            centre_feet.z,
        );
        // No step longer than a stride (the first steps from a square stance would be).
        let foot = feet_W[leg.index()];
        let reach = Vector2::new(foothold.x - foot.x, foothold.y - foot.y);
        if reach.norm() > self.settings.stride_m {
            let capped = reach * (self.settings.stride_m / reach.norm());
            foothold.x = foot.x + capped.x;
            foothold.y = foot.y + capped.y;
        }
        self.phase = (phase + 1) % CRAWL_ORDER.len();
        Ok(Some(PlannedStep {
            leg,
            foothold_W: foothold,
            com_target_W: Vector3::new(centre.x, centre.y, state.p_WB.z),
            yaw_rad: yaw,
            shift: 0,
        }))
    }

    fn shifted(&self, step: &PlannedStep, attempt: u32) -> Option<PlannedStep> {
        // Back, forward, outward, inward, the diagonals backward, then forward (a foothold
        // near a tile corner needs a diagonal away from both seams): in the step's heading
        // frame, so a shift never crosses to the other side of the body.
        const D: f64 = std::f64::consts::FRAC_1_SQRT_2;
        const DIRS: [[f64; 2]; 8] = [
            [-1.0, 0.0],
            [1.0, 0.0],
            [0.0, 1.0],
            [0.0, -1.0],
            [-D, D],
            [-D, -D],
            [D, D],
            [D, -D],
        ];
        // Attempts 1-8 at one shift distance, 9-16 at twice it.
        let k = attempt.checked_sub(1)? as usize;
        let ring = 1.0 + (k / DIRS.len()) as f64;
        let d = if k < 2 * DIRS.len() {
            DIRS[k % DIRS.len()]
        } else {
            return None;
        };
        let side = self.settings.nominal_feet_B[step.leg.index()][1].signum();
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), step.yaw_rad);
        let shift = rot * Vector3::new(d[0], d[1] * side, 0.0) * (self.settings.shift_m * ring);
        Some(PlannedStep {
            foothold_W: step.foothold_W + shift,
            shift: attempt,
            ..*step
        })
    }
}
