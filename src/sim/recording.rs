//! A 3-D recording of a wedge walk or an exploration trial for the rerun viewer (feature
//! `rerun`).
//!
//! [`RerunRecorder`] is a [`SimObserver`]: hand it to [`crate::sim::walk::walk_observed`] or
//! [`crate::sim::exploration::run_exploration_trial_observed`] and it writes an `.rrd` file
//! on the timeline `sim_time` (simulated seconds). The file opens in the viewer of the
//! pinned version, [`RERUN_VERSION`]: `pip install rerun-sdk==0.36.3`, then `rerun FILE`.
//! [`read_recording`] reads a file back with rerun's own decoder.
//!
//! Entities (world frame: z up, m; forces drawn at [`RerunRecorder::force_scale_m_per_n`]):
//!
//! | path | what |
//! |---|---|
//! | `world/terrain` | the tiles as one mesh (static), coloured by mu: red at mu ≤ 0.1, yellow at 0.55, green at mu ≥ 1 |
//! | `world/terrain/labels` | one point per tile centre labelled with its true mu and inclination (static) |
//! | `world/robot/trunk` | the base's URDF collision box (or a box through the hips) |
//! | `world/robot/legs` | capsules hip–thigh–shank–foot, from the model's kinematics at the true state |
//! | `world/robot/feet` | the foot spheres: dark in stance, light in swing |
//! | `world/robot/com` | the centre of mass |
//! | `world/forces/commanded` | each stance foot's SOCP force, an arrow at the foot's contact point |
//! | `world/forces/contact` | the simulator's true contact force of each foot in contact, beside it |
//! | `world/footholds/NNNN/touches` | the touch points (foot centres at contact) of the exploration that led to decision `NNNN` |
//! | `world/footholds/NNNN/plane` | the fitted plane as a square patch on the surface under the touches |
//! | `world/footholds/NNNN/slides/JJ` | the foot-centre path of slide `JJ`: green stuck, red slipped |
//! | `world/footholds/NNNN/cone_estimated` | the estimated cone (normal, mu): blue, red when its mu is above the true one |
//! | `world/footholds/NNNN/cone_used` | the shrunk cone the controller used for the stance foot (its `mu_used`), green |
//! | `world/footholds/NNNN/cone_true` | the true cone of the tile under the foothold, orange |
//! | `plots/friction/median`, `plots/friction/reported` | the friction posterior's median and the estimate it would report now (Bisection: the conservative quantile; Paper: the probed ratio), per slide |
//! | `plots/friction/ratio` | the force ratio of each slide |
//! | `plots/slide_normal_force_cap_n` | the slide's normal-force cap, N |
//! | `plots/stance_slip_mm/LF` … `RH` | each stance foot's slip in its contact episode, mm |
//! | `plots/com_margin_mm` | the centre of mass's distance inside the support polygon of the stance feet, mm (negative: outside) |
//! | `log/footholds` | one text line per foothold decision with its reason |
//!
//! Decisions are numbered `NNNN` from 0 in the order the walk reports them (the walk's
//! JSON `footholds` list has the same order); an exploration trial has one, `0000`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector2, Vector3};
use rerun::RecordingStream;
use rerun::archetypes::{
    Arrows3D, Boxes3D, Capsules3D, LineStrips3D, Mesh3D, Points3D, Scalars, SeriesLines, TextLog,
};
use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, Horizontal, SelectionPanel, Spatial3DView, TextLogView,
    TimePanel, TimeSeriesView, Vertical,
};
use rerun::components::{Color, RotationQuat, TextLogLevel, Translation3D};
use rerun::datatypes::Quaternion;

use super::observe::{SimObserver, TickView};
use super::terrain::Terrain;
use super::world::SimWorld;
use crate::estimation::{Classification, FootholdEstimate, FrictionCone, surface_frame};
use crate::locomotion::{Event, FootholdDecision, FootholdRecord};
use crate::wbc::model::STANDARD_GRAVITY;
use crate::wbc::{Leg, LegCommand, RobotData, RobotModel};

/// The rerun version this crate writes, and whose viewer opens its files
/// (`pip install rerun-sdk==0.36.3`).
pub const RERUN_VERSION: &str = "0.36.3";

/// The timeline of every temporal entity: simulated time, s.
pub const TIMELINE: &str = "sim_time";

/// Rate of the robot's shapes, forces and time series, Hz (simulated time).
pub const ROBOT_RATE_HZ: f64 = 50.0;

/// What can go wrong with a recording.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// The recording cannot be written at this path (a missing folder, a folder as the
    /// path, no permission).
    #[error("cannot write a recording to {}: {reason}", path.display())]
    BadPath {
        /// The path.
        path: PathBuf,
        /// Why, in words.
        reason: String,
    },
    /// rerun refused a log call or could not flush the file.
    #[error("the recording failed: {0}")]
    Rerun(String),
    /// A recording could not be read back.
    #[error("cannot read the recording {}: {reason}", path.display())]
    Read {
        /// The path.
        path: PathBuf,
        /// Why, in words.
        reason: String,
    },
}

/// Counts of what a recording holds, from [`RerunRecorder::finish`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RecordingSummary {
    /// Foothold decisions (a trial's exploration counts as one).
    pub decisions: usize,
    /// Touches recorded, over all footholds.
    pub touches: usize,
    /// Slides recorded.
    pub slides: usize,
    /// Robot frames (shapes, forces, time series) at [`ROBOT_RATE_HZ`].
    pub robot_frames: usize,
}

/// A cone waiting for the controller's first tick on it: (decision, cone, apex).
type PendingCone = (usize, FrictionCone, Vector3<f64>);

/// Writes a walk or a trial to an `.rrd` file; see the [module docs](self) for what it
/// holds. Build it with [`RerunRecorder::create`] before the run (a bad path fails there),
/// pass it as the run's observer, then call [`RerunRecorder::finish`]. One recorder
/// records one run.
pub struct RerunRecorder {
    rec: RecordingStream,
    path: PathBuf,
    model: RobotModel,
    data: RobotData,
    force_scale_m_per_n: f64,
    /// The last robot frame's index, `floor(t * ROBOT_RATE_HZ)`.
    last_frame: Option<i64>,
    /// The number of the next decision (the exploration in progress is recorded under it).
    decisions: usize,
    touches_seen: usize,
    slides_seen: u32,
    slide_path: Vec<[f32; 3]>,
    /// The decision each leg stands on, and its foothold (world, m).
    stance_on: [Option<(usize, Vector3<f64>)>; 4],
    pending_used: [Option<PendingCone>; 4],
    summary: RecordingSummary,
    error: Option<RecordingError>,
}

fn f32x3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// The crate's surface frame of `n` ([`surface_frame`]) as its tangents and unit normal.
fn tangents(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let m = surface_frame(&Unit::new_normalize(*n)).into_inner();
    (
        m.column(0).into_owned(),
        m.column(1).into_owned(),
        m.column(2).into_owned(),
    )
}

fn quat(q: &UnitQuaternion<f64>) -> RotationQuat {
    let c = q.coords;
    RotationQuat::from(Quaternion::from_xyzw([
        c.x as f32, c.y as f32, c.z as f32, c.w as f32,
    ]))
}

/// Colour of a friction coefficient: red at mu ≤ 0.1, yellow at 0.55, green at mu ≥ 1.
fn mu_colour(mu: f64, shade: f64) -> Color {
    let t = ((mu - 0.1) / 0.9).clamp(0.0, 1.0);
    let (r, g, b) = if t < 0.5 {
        (230.0, 60.0 + 2.0 * t * 170.0, 40.0)
    } else {
        (
            230.0 - 2.0 * (t - 0.5) * 190.0,
            230.0 - 2.0 * (t - 0.5) * 70.0,
            40.0,
        )
    };
    Color::from_rgb((r * shade) as u8, (g * shade) as u8, (b * shade) as u8)
}

const BLUE: [u8; 4] = [60, 120, 255, 255];
const RED: [u8; 4] = [230, 30, 30, 255];
const GREEN: [u8; 4] = [40, 200, 80, 255];
const ORANGE: [u8; 4] = [255, 150, 0, 255];

impl RerunRecorder {
    /// Opens `path` for writing (the file is created now) and prepares the kinematics of
    /// `model`, the robot that will be recorded.
    ///
    /// # Errors
    /// [`RecordingError::BadPath`] when `path` is a folder, its folder does not exist, or
    /// the file cannot be created; nothing is written then.
    pub fn create(path: &Path, model: &RobotModel) -> Result<Self, RecordingError> {
        let bad = |reason: String| RecordingError::BadPath {
            path: path.to_path_buf(),
            reason,
        };
        if path.as_os_str().is_empty() {
            return Err(bad("the path is empty".into()));
        }
        if path.is_dir() {
            return Err(bad("it is a folder".into()));
        }
        if let Some(parent) = path.parent()
            && !parent.as_os_str().is_empty()
            && !parent.exists()
        {
            return Err(bad(format!(
                "the folder {} does not exist",
                parent.display()
            )));
        }
        if let Some(parent) = path.parent()
            && parent.exists()
            && !parent.is_dir()
        {
            return Err(bad(format!("{} is not a folder", parent.display())));
        }
        // Enabled explicitly: the environment variable RERUN=off must not turn a requested
        // recording into no file.
        let rec = rerun::RecordingStreamBuilder::new("haptic_foothold")
            .enabled(true)
            .save(path)
            .map_err(|e| bad(e.to_string()))?;
        if !rec.is_enabled() {
            return Err(bad("rerun disabled the recording".into()));
        }
        let weight = model.total_mass() * STANDARD_GRAVITY;
        let mut recorder = Self {
            rec,
            path: path.to_path_buf(),
            model: model.clone(),
            data: model.make_data(),
            // A foot carrying a quarter of the robot's weight draws a 0.15 m arrow.
            force_scale_m_per_n: if weight > 0.0 {
                0.15 / (0.25 * weight)
            } else {
                1e-3
            },
            last_frame: None,
            decisions: 0,
            touches_seen: 0,
            slides_seen: 0,
            slide_path: Vec::with_capacity(1024),
            stance_on: [None; 4],
            pending_used: [None; 4],
            summary: RecordingSummary::default(),
            error: None,
        };
        recorder.log_series_styles();
        let r = default_blueprint().send(&recorder.rec, BlueprintActivation::default());
        recorder.keep(r);
        Ok(recorder)
    }

    /// Arrow length per newton of the force arrows, m/N: a foot carrying a quarter of the
    /// robot's weight draws a 0.15 m arrow.
    pub fn force_scale_m_per_n(&self) -> f64 {
        self.force_scale_m_per_n
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flushes the file and returns what it holds.
    ///
    /// # Errors
    /// The first error of any log call during the run, or of the flush.
    pub fn finish(self) -> Result<RecordingSummary, RecordingError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        self.rec
            .flush_blocking()
            .map_err(|e| RecordingError::Rerun(e.to_string()))?;
        Ok(self.summary)
    }

    fn keep<E: std::fmt::Display>(&mut self, r: Result<(), E>) {
        if let Err(e) = r
            && self.error.is_none()
        {
            self.error = Some(RecordingError::Rerun(e.to_string()));
        }
    }

    fn log<A: rerun::AsComponents + ?Sized>(&mut self, path: &str, a: &A) {
        let r = self.rec.log(path, a);
        self.keep(r);
    }

    fn log_static<A: rerun::AsComponents + ?Sized>(&mut self, path: &str, a: &A) {
        let r = self.rec.log_static(path, a);
        self.keep(r);
    }

    fn scalar(&mut self, path: &str, value: f64) {
        if value.is_finite() {
            self.log(path, &Scalars::single(value));
        }
    }

    fn log_series_styles(&mut self) {
        let styles: [(&str, [u8; 4], &str); 5] = [
            ("plots/friction/median", BLUE, "posterior median"),
            ("plots/friction/reported", GREEN, "reported estimate"),
            ("plots/friction/ratio", [140, 140, 140, 255], "slide ratio"),
            (
                "plots/slide_normal_force_cap_n",
                ORANGE,
                "slide normal-force cap, N",
            ),
            ("plots/com_margin_mm", [200, 80, 200, 255], "COM margin, mm"),
        ];
        for (path, colour, name) in styles {
            self.log_static(
                path,
                &SeriesLines::new().with_colors([colour]).with_names([name]),
            );
        }
        for leg in Leg::ALL {
            let path = format!("plots/stance_slip_mm/{}", leg.short_name());
            self.log_static(
                &path,
                &SeriesLines::new().with_names([format!("{} stance slip, mm", leg.short_name())]),
            );
        }
    }

    fn set_time(&self, time_s: f64) {
        self.rec.set_duration_secs(TIMELINE, time_s.max(0.0));
    }

    fn terrain(&mut self, terrain: &Terrain) {
        let tiles = terrain.tiles();
        let corners = |t: &super::terrain::TileSpec| {
            let [cx, cy] = t.center_xy_m;
            let [hx, hy] = [0.5 * t.size_xy_m[0], 0.5 * t.size_xy_m[1]];
            [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)].map(|(dx, dy)| {
                let (x, y) = (cx + dx, cy + dy);
                Vector3::new(x, y, t.plane_height(x, y))
            })
        };
        let floor = tiles
            .iter()
            .flat_map(|t| corners(t).map(|c| c.z))
            .fold(0.0_f64, f64::min)
            - 0.05;
        let mut positions: Vec<[f32; 3]> = Vec::with_capacity(tiles.len() * 20);
        let mut normals: Vec<[f32; 3]> = Vec::with_capacity(tiles.len() * 20);
        let mut colours: Vec<Color> = Vec::with_capacity(tiles.len() * 20);
        let mut triangles: Vec<[u32; 3]> = Vec::with_capacity(tiles.len() * 10);
        let mut labels_at: Vec<[f32; 3]> = Vec::with_capacity(tiles.len());
        let mut labels: Vec<String> = Vec::with_capacity(tiles.len());
        for t in tiles {
            let c = corners(t);
            let n = t.normal().into_inner();
            let mut quad = |p: [Vector3<f64>; 4], n: Vector3<f64>, shade: f64| {
                let base = positions.len() as u32;
                for v in &p {
                    positions.push(f32x3(v));
                    normals.push(f32x3(&n));
                    colours.push(mu_colour(t.mu, shade));
                }
                triangles.push([base, base + 1, base + 2]);
                triangles.push([base, base + 2, base + 3]);
            };
            quad(c, n, 1.0);
            for i in 0..4 {
                let (a, b) = (c[i], c[(i + 1) % 4]);
                let down = |p: Vector3<f64>| Vector3::new(p.x, p.y, floor);
                let edge = b - a;
                let out = Vector3::new(edge.y, -edge.x, 0.0).normalize();
                quad([down(a), down(b), b, a], out, 0.6);
            }
            let [x, y] = t.center_xy_m;
            labels_at.push(f32x3(&Vector3::new(x, y, t.plane_height(x, y) + 0.002)));
            labels.push(format!("mu {:.2}, {:.2} rad", t.mu, t.inclination_rad));
        }
        self.log_static(
            "world/terrain",
            &Mesh3D::new(positions)
                .with_triangle_indices(triangles)
                .with_vertex_normals(normals)
                .with_vertex_colors(colours),
        );
        self.log_static(
            "world/terrain/labels",
            &Points3D::new(labels_at)
                .with_radii([0.004_f32])
                .with_colors([[30, 30, 30, 255]])
                .with_labels(labels),
        );
    }

    fn foot_radius(&self, leg: Leg) -> f64 {
        self.model.leg(leg).foot_radius.unwrap_or(0.0)
    }

    /// A cone as wire lines: apex, axis `n`, coefficient `mu`, slant height from the foot
    /// radius (2.5 radii along the axis, at least 5 cm).
    fn cone_strips(
        &self,
        leg: Leg,
        apex: &Vector3<f64>,
        n: &Vector3<f64>,
        mu: f64,
    ) -> Vec<Vec<[f32; 3]>> {
        let h = (2.5 * self.foot_radius(leg)).max(0.05);
        let (t1, t2, n) = tangents(n);
        let centre = apex + n * h;
        let rim = |k: usize, m: usize| {
            let a = std::f64::consts::TAU * k as f64 / m as f64;
            centre + (t1 * a.cos() + t2 * a.sin()) * (mu.max(0.0) * h)
        };
        let mut strips = vec![(0..=32).map(|k| f32x3(&rim(k, 32))).collect::<Vec<_>>()];
        for k in 0..8 {
            strips.push(vec![f32x3(apex), f32x3(&rim(k, 8))]);
        }
        strips.push(vec![f32x3(apex), f32x3(&centre)]);
        strips
    }

    /// Logs `cone` = (apex, axis, mu), world, as wire lines on `path`.
    fn log_cone(
        &mut self,
        path: &str,
        leg: Leg,
        cone: (&Vector3<f64>, &Vector3<f64>, f64),
        colour: [u8; 4],
        label: String,
    ) {
        let (apex, n, mu) = cone;
        let strips = self.cone_strips(leg, apex, n, mu);
        let count = strips.len();
        let mut labels = vec![String::new(); count];
        labels[0] = label;
        self.log(
            path,
            &LineStrips3D::new(strips)
                .with_colors([colour])
                .with_radii([0.0015_f32])
                .with_labels(labels),
        );
    }

    /// Touches, fitted plane, estimated and true cones of decision `k` at `p` (a foot
    /// centre, world, m); returns the true mu under the contact point (NaN off the field).
    fn log_foothold(
        &mut self,
        world: &SimWorld,
        k: usize,
        leg: Leg,
        p: &Vector3<f64>,
        estimate: Option<&FootholdEstimate>,
        cone: Option<&FrictionCone>,
    ) -> f64 {
        let r = self.foot_radius(leg);
        let prefix = format!("world/footholds/{k:04}");
        // The estimated cone: an exploration's when it made one (planar, slid, no failure),
        // else the cone the foot stands on (reused, fixed, fallback).
        let est = match (estimate, cone) {
            (Some(e), _) => e.cone().ok().map(|c| (c.normal().into_inner(), c.mu())),
            (None, Some(c)) => Some((c.normal().into_inner(), c.mu())),
            (None, None) => None,
        };
        // The ground truth under the contact point (the foot centre minus its radius along
        // the normal), as `WalkFoothold::mu_true_landed`.
        let n_guess = est.map_or(Vector3::z(), |(n, _)| n);
        let contact = p - n_guess * r;
        let truth = world.terrain().surface_at(contact.x, contact.y);
        let mu_true = truth.map_or(f64::NAN, |t| t.mu);
        if let Some(e) = estimate
            && e.touches > 0
        {
            let points: Vec<[f32; 3]> = e.contacts().iter().map(f32x3).collect();
            self.log(
                &format!("{prefix}/touches"),
                &Points3D::new(points)
                    .with_radii([(0.25 * r).max(0.003) as f32])
                    .with_colors([[255, 230, 0, 255]]),
            );
            self.summary.touches += e.touches;
            let planar = matches!(e.classification, Classification::Planar { .. });
            if e.touches >= 3
                && let Some(c) = e.contact_centre()
            {
                let n = e.normal_W.into_inner();
                let centre = c - n * r;
                let half = e
                    .contacts()
                    .iter()
                    .map(|q| (q - c).norm())
                    .fold(0.0_f64, f64::max)
                    + r;
                let (t1, t2, _) = tangents(&n);
                let corners: Vec<[f32; 3]> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                    .iter()
                    .map(|(a, b)| f32x3(&(centre + (t1 * *a + t2 * *b) * half)))
                    .collect();
                let colour = if planar {
                    [80, 160, 255, 110]
                } else {
                    [255, 60, 60, 110]
                };
                self.log(
                    &format!("{prefix}/plane"),
                    &Mesh3D::new(corners)
                        .with_triangle_indices([[0_u32, 1, 2], [0, 2, 3]])
                        .with_vertex_normals([f32x3(&n); 4])
                        .with_albedo_factor(colour),
                );
            }
        }
        if let Some((n, mu)) = est {
            let over = mu > mu_true;
            self.log_cone(
                &format!("{prefix}/cone_estimated"),
                leg,
                (&(p - n * r), &n, mu),
                if over { RED } else { BLUE },
                format!("mu {mu:.3}"),
            );
        }
        if let Some(t) = truth {
            let n = t.normal_W.into_inner();
            self.log_cone(
                &format!("{prefix}/cone_true"),
                leg,
                (&(p - n * r), &n, t.mu),
                ORANGE,
                format!("mu* {:.2}", t.mu),
            );
        }
        mu_true
    }

    fn decision(&mut self, world: &SimWorld, record: &FootholdRecord) {
        let k = self.decisions;
        self.decisions += 1;
        self.summary.decisions += 1;
        self.touches_seen = 0;
        self.slides_seen = 0;
        self.slide_path.clear();
        let p = record.position_W;
        let mu_true = self.log_foothold(
            world,
            k,
            record.leg,
            &p,
            record.estimate.as_ref(),
            record.cone.as_ref(),
        );
        let (mu, touches, slides) = match (&record.estimate, &record.cone) {
            (Some(e), _) => (e.mu, e.touches, e.slides),
            (None, Some(c)) => (c.mu(), 0, 0),
            (None, None) => (0.0, 0, 0),
        };
        let reason = record
            .reason
            .map(|r| format!(", reason {r:?}"))
            .unwrap_or_default();
        let text = format!(
            "#{k:04} {} {} at ({:.3}, {:.3}, {:.3}) m: mu* {mu_true:.2}, mu {mu:.3}, touches {touches}, slides {slides}{reason}",
            record.leg.short_name(),
            record.decision.name(),
            p.x,
            p.y,
            p.z,
        );
        let level = match record.decision {
            FootholdDecision::Rejected | FootholdDecision::GivenUp => TextLogLevel::WARN,
            _ => TextLogLevel::INFO,
        };
        self.log("log/footholds", &TextLog::new(text).with_level(level));
        if record.decision.is_stance() {
            self.stance_on[record.leg.index()] = Some((k, p));
        }
    }

    fn exploration(&mut self, tick: &TickView<'_>) {
        let Some(probe) = tick.probe else {
            return;
        };
        let leg = probe.leg();
        let explorer = probe.explorer();
        let e = explorer.estimate();
        let k = self.decisions;
        if e.touches < self.touches_seen {
            self.touches_seen = 0;
            self.slides_seen = 0;
        }
        if e.touches > self.touches_seen {
            let points: Vec<[f32; 3]> = e.contacts().iter().map(f32x3).collect();
            let r = self.foot_radius(leg);
            self.log(
                &format!("world/footholds/{k:04}/touches"),
                &Points3D::new(points)
                    .with_radii([(0.25 * r).max(0.003) as f32])
                    .with_colors([[255, 230, 0, 255]]),
            );
            self.touches_seen = e.touches;
        }
        if matches!(
            explorer.phase(),
            crate::estimation::ExplorerPhase::Settling | crate::estimation::ExplorerPhase::Sliding
        ) {
            let foot = tick.world.ground_truth().feet[leg.index()].p_WF;
            self.slide_path.push(f32x3(&foot));
        }
        if e.slides > self.slides_seen {
            let j = e.slides;
            self.slides_seen = e.slides;
            self.summary.slides += 1;
            let (stuck, ratio) = explorer
                .last_slide()
                .map_or((false, f64::NAN), |s| (s.stuck, s.ratio));
            let path = std::mem::take(&mut self.slide_path);
            if path.len() >= 2 {
                self.log(
                    &format!("world/footholds/{k:04}/slides/{j:02}"),
                    &LineStrips3D::new([path])
                        .with_colors([if stuck { GREEN } else { RED }])
                        .with_radii([0.002_f32])
                        .with_labels([format!(
                            "ratio {ratio:.3} {}",
                            if stuck { "stuck" } else { "slipped" }
                        )]),
                );
            }
            let friction = explorer.friction();
            if let Ok(median) = friction.quantile(0.5) {
                self.scalar("plots/friction/median", median);
            }
            self.scalar("plots/friction/reported", friction.estimate().mu);
            self.scalar("plots/friction/ratio", ratio);
            self.scalar(
                "plots/slide_normal_force_cap_n",
                explorer.normal_force_cap(),
            );
        }
    }

    fn used_cones(&mut self, tick: &TickView<'_>) {
        let Some(forces) = tick.forces else {
            return;
        };
        for leg in Leg::ALL {
            let i = leg.index();
            if let Some((k, cone, apex)) = self.pending_used[i]
                && matches!(tick.legs[i], LegCommand::Stance(_))
                && forces.mu_used[i] > 0.0
            {
                let n = cone.normal().into_inner();
                let mu = forces.mu_used[i];
                self.log_cone(
                    &format!("world/footholds/{k:04}/cone_used"),
                    leg,
                    (&apex, &n, mu),
                    GREEN,
                    format!("used {mu:.3}"),
                );
                self.pending_used[i] = None;
            }
        }
    }

    fn arrows(
        &mut self,
        path: &str,
        origins: Vec<[f32; 3]>,
        vectors: Vec<[f32; 3]>,
        colour: [u8; 4],
    ) {
        self.log(
            path,
            &Arrows3D::from_vectors(vectors)
                .with_origins(origins)
                .with_colors([colour])
                .with_radii([0.004_f32]),
        );
    }

    fn robot_frame(&mut self, tick: &TickView<'_>) {
        let truth = tick.world.ground_truth();
        let s = &truth.state;
        let r = self.model.update(&mut self.data, &s.p_WB, &s.R_WB, &s.q);
        if r.is_err() {
            // A non-finite true state (the physics diverged): kept for `finish`.
            self.keep(r);
            return;
        }
        self.summary.robot_frames += 1;
        let X_WB: Isometry3<f64> = *self.data.base_pose();
        let (centre, rotation, half) = match self.model.base_box() {
            Some(b) => {
                let X = X_WB * b.X_BC;
                (X.translation.vector, X.rotation, b.half_extents_m)
            }
            None => {
                let hips: Vec<Vector3<f64>> = Leg::ALL
                    .iter()
                    .filter_map(|&l| self.data.joint_pose(l, 0))
                    .map(|X| {
                        X_WB.inverse_transform_point(&X.translation.vector.into())
                            .coords
                    })
                    .collect();
                let hx = hips.iter().map(|h| h.x.abs()).fold(0.05, f64::max);
                let hy = hips.iter().map(|h| h.y.abs()).fold(0.05, f64::max);
                (X_WB.translation.vector, X_WB.rotation, [hx, hy, 0.05])
            }
        };
        self.log(
            "world/robot/trunk",
            &Boxes3D::from_centers_and_half_sizes(
                [f32x3(&centre)],
                [[half[0] as f32, half[1] as f32, half[2] as f32]],
            )
            .with_quaternions([quat(&rotation)])
            .with_colors([[120, 120, 140, 255]]),
        );
        let mut lengths = Vec::with_capacity(12);
        let mut radii = Vec::with_capacity(12);
        let mut translations = Vec::with_capacity(12);
        let mut rotations = Vec::with_capacity(12);
        let mut feet = Vec::with_capacity(4);
        let mut foot_radii = Vec::with_capacity(4);
        let mut foot_colours = Vec::with_capacity(4);
        for leg in Leg::ALL {
            let r = self.foot_radius(leg).max(0.01);
            let mut chain: Vec<Vector3<f64>> = (0..3)
                .filter_map(|k| self.data.joint_pose(leg, k))
                .map(|X| X.translation.vector)
                .collect();
            chain.push(*self.data.foot_position(leg));
            for w in chain.windows(2) {
                let d = w[1] - w[0];
                let length = d.norm();
                if length < 1e-3 {
                    continue;
                }
                let q = UnitQuaternion::rotation_between(&Vector3::z(), &d).unwrap_or_else(|| {
                    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
                });
                lengths.push(length as f32);
                radii.push((0.6 * r) as f32);
                translations.push(Translation3D::from(f32x3(&w[0])));
                rotations.push(quat(&q));
            }
            feet.push(f32x3(self.data.foot_position(leg)));
            foot_radii.push(r as f32);
            let stance = matches!(tick.legs[leg.index()], LegCommand::Stance(_));
            foot_colours.push(if stance {
                [40, 40, 60, 255]
            } else {
                [200, 200, 230, 255]
            });
        }
        self.log(
            "world/robot/legs",
            &Capsules3D::from_lengths_and_radii(lengths, radii)
                .with_translations(translations)
                .with_quaternions(rotations)
                .with_colors([[90, 90, 110, 255]]),
        );
        self.log(
            "world/robot/feet",
            &Points3D::new(feet)
                .with_radii(foot_radii)
                .with_colors(foot_colours),
        );
        let com = *self.data.com();
        self.log(
            "world/robot/com",
            &Points3D::new([f32x3(&com)])
                .with_radii([0.015_f32])
                .with_colors([[200, 80, 200, 255]]),
        );

        // Forces: the SOCP's on stance feet, the simulator's on feet in contact.
        // A tick whose controller held its last command has no forces: no arrows then.
        let scale = self.force_scale_m_per_n;
        let (mut origins, mut vectors) = (Vec::with_capacity(4), Vec::with_capacity(4));
        if let Some(forces) = tick.forces {
            for leg in Leg::ALL {
                if matches!(tick.legs[leg.index()], LegCommand::Stance(_)) {
                    origins.push(f32x3(&truth.feet[leg.index()].p_W));
                    vectors.push(f32x3(&(forces.f_W[leg.index()] * scale)));
                }
            }
        }
        self.arrows(
            "world/forces/commanded",
            origins,
            vectors,
            [0, 200, 220, 255],
        );
        let (mut origins, mut vectors) = (Vec::with_capacity(4), Vec::with_capacity(4));
        for foot in &truth.feet {
            if foot.normal_force() > 1.0 {
                // Beside the commanded arrow: 1 cm off along world y.
                origins.push(f32x3(&(foot.p_W + Vector3::new(0.0, 0.01, 0.0))));
                vectors.push(f32x3(&(foot.f_W * scale)));
            }
        }
        self.arrows("world/forces/contact", origins, vectors, [230, 0, 160, 255]);

        // Time series.
        let record = tick.world.record();
        let mut support = Vec::with_capacity(4);
        for leg in Leg::ALL {
            let i = leg.index();
            if matches!(tick.legs[i], LegCommand::Stance(_)) {
                self.scalar(
                    &format!("plots/stance_slip_mm/{}", leg.short_name()),
                    record.slip_m[i] * 1e3,
                );
                support.push(truth.feet[i].p_W.xy());
            }
        }
        if let Some(m) = support_margin(&support, &com.xy()) {
            self.scalar("plots/com_margin_mm", m * 1e3);
        }
    }
}

/// The viewer's layout of a recording: the 3-D scene on the left, the time series and the
/// decisions' log on the right.
fn default_blueprint() -> Blueprint {
    Blueprint::new(
        Horizontal::new([
            Spatial3DView::new("world").with_origin("world").into(),
            Vertical::new([
                TimeSeriesView::new("friction posterior per slide")
                    .with_origin("plots/friction")
                    .into(),
                TimeSeriesView::new("slide normal-force cap, N")
                    .with_origin("plots/slide_normal_force_cap_n")
                    .into(),
                TimeSeriesView::new("stance slip, mm")
                    .with_origin("plots/stance_slip_mm")
                    .into(),
                TimeSeriesView::new("COM margin, mm")
                    .with_origin("plots/com_margin_mm")
                    .into(),
                TextLogView::new("foothold decisions")
                    .with_origin("log")
                    .into(),
            ])
            .into(),
        ])
        .with_column_shares([3.0, 2.0]),
    )
    // Opened after the run, the viewer shows its end: every foothold's touches, slides and
    // cones; scrub back along `sim_time` from there.
    .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
    .with_time_panel(
        TimePanel::new()
            .with_timeline(TIMELINE)
            .with_play_state(PlayState::Following),
    )
}

/// Signed distance of `p` inside the convex hull of `points` (at least 3, not all on a
/// line), m: positive inside, negative outside; `None` for a degenerate support.
pub fn support_margin(points: &[Vector2<f64>], p: &Vector2<f64>) -> Option<f64> {
    if points.len() < 3 {
        return None;
    }
    // Andrew's monotone chain, counter-clockwise.
    let mut pts: Vec<Vector2<f64>> = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let mut hull: Vec<Vector2<f64>> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Vector2<f64>>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for q in iter {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(*q);
        }
        hull.pop();
    }
    if hull.len() < 3 {
        return None;
    }
    let mut margin = f64::INFINITY;
    for i in 0..hull.len() {
        let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
        let e = b - a;
        let len = e.norm();
        if len < 1e-12 {
            continue;
        }
        margin = margin.min(cross(&a, &b, p) / len);
    }
    margin.is_finite().then_some(margin)
}

impl SimObserver for RerunRecorder {
    fn on_start(&mut self, world: &SimWorld) {
        self.set_time(world.time());
        self.terrain(world.terrain());
    }

    fn on_tick(&mut self, tick: &TickView<'_>) {
        let t = tick.world.time();
        self.set_time(t);
        // The exploration first: a slide that ends in the tick of its decision belongs to
        // that decision.
        self.exploration(tick);
        for event in tick.events {
            match event {
                Event::FootholdDecided(record) => self.decision(tick.world, record),
                Event::StepDone { leg, cone } => {
                    let i = leg.index();
                    if let Some((k, p)) = self.stance_on[i].take() {
                        let n = cone.normal().into_inner();
                        self.pending_used[i] = Some((k, *cone, p - n * self.foot_radius(*leg)));
                    }
                }
                _ => {}
            }
        }
        self.used_cones(tick);
        // One frame in each 1/ROBOT_RATE_HZ slot of simulated time, whatever the control
        // period.
        let frame = (t * ROBOT_RATE_HZ + 1e-9).floor() as i64;
        if self.last_frame.is_none_or(|last| frame > last) {
            self.last_frame = Some(frame);
            self.robot_frame(tick);
        }
    }

    fn on_exploration_end(&mut self, world: &SimWorld, leg: Leg, estimate: &FootholdEstimate) {
        self.set_time(world.time());
        let k = self.decisions;
        self.decisions += 1;
        self.summary.decisions += 1;
        let p = estimate
            .contact_centre()
            .unwrap_or_else(|| world.ground_truth().feet[leg.index()].p_WF);
        let mu_true = self.log_foothold(world, k, leg, &p, Some(estimate), None);
        let text = format!(
            "#{k:04} {} explored at ({:.3}, {:.3}, {:.3}) m: mu* {mu_true:.2}, mu {:.3}, touches {}, slides {}, {:?}{}",
            leg.short_name(),
            p.x,
            p.y,
            p.z,
            estimate.mu,
            estimate.touches,
            estimate.slides,
            estimate.classification,
            estimate
                .failure
                .map(|f| format!(", failure {f:?}"))
                .unwrap_or_default()
        );
        self.log(
            "log/footholds",
            &TextLog::new(text).with_level(TextLogLevel::INFO),
        );
    }
}

/// One logged row of one component of one entity in a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedRow {
    /// Its time on [`TIMELINE`], s (`None` for static data).
    pub time_s: Option<f64>,
    /// Instances in the row (points, arrows, strips, vertices, …).
    pub instances: usize,
}

/// What an `.rrd` file holds, as read back by [`read_recording`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RecordingContents {
    /// Rows per `(entity path, component)`; entity paths without the leading `/`,
    /// components as rerun names them (`Points3D:positions`).
    pub rows: BTreeMap<(String, String), Vec<RecordedRow>>,
    /// The text of every `TextLog` row, in file order.
    pub text_log: Vec<String>,
}

impl RecordingContents {
    /// Every entity path that holds data.
    pub fn entity_paths(&self) -> BTreeSet<&str> {
        self.rows.keys().map(|(e, _)| e.as_str()).collect()
    }

    /// The rows of `component` of `entity` (empty when there are none).
    pub fn rows_of(&self, entity: &str, component: &str) -> &[RecordedRow] {
        self.rows
            .get(&(entity.to_string(), component.to_string()))
            .map_or(&[], Vec::as_slice)
    }

    /// The last row in time of `component` of `entity`: what the viewer shows at the end.
    pub fn latest(&self, entity: &str, component: &str) -> Option<RecordedRow> {
        self.rows_of(entity, component)
            .iter()
            .copied()
            .max_by(|a, b| {
                a.time_s
                    .unwrap_or(f64::NEG_INFINITY)
                    .total_cmp(&b.time_s.unwrap_or(f64::NEG_INFINITY))
            })
    }
}

/// Reads an `.rrd` file with rerun's own decoder (`re_log_encoding`) and lists what it
/// holds.
///
/// # Errors
/// [`RecordingError::Read`] when the file cannot be opened or is not a valid recording.
pub fn read_recording(path: &Path) -> Result<RecordingContents, RecordingError> {
    let err = |reason: String| RecordingError::Read {
        path: path.to_path_buf(),
        reason,
    };
    let file = std::fs::File::open(path).map_err(|e| err(e.to_string()))?;
    let reader = std::io::BufReader::new(file);
    let timeline = rerun::TimelineName::from(TIMELINE);
    let mut out = RecordingContents::default();
    for msg in re_log_encoding::DecoderApp::decode_lazy(reader) {
        let msg = msg.map_err(|e| err(e.to_string()))?;
        let rerun::log::LogMsg::ArrowMsg(_, arrow) = msg else {
            continue;
        };
        let chunk = rerun::log::Chunk::from_arrow_msg(&arrow).map_err(|e| err(e.to_string()))?;
        let entity = chunk.entity_path().to_string();
        let entity = entity.trim_start_matches('/').to_string();
        let times = chunk.timelines().get(&timeline).map(|c| c.times_raw());
        let components: Vec<_> = chunk.components_identifiers().collect();
        for component in components {
            let spans: Vec<usize> = chunk
                .iter_component_offsets(component)
                .map(|s| s.len)
                .collect();
            let rows_time: Vec<Option<f64>> = match times {
                Some(t) => {
                    let validity = chunk.components().get_array(component).and_then(|a| {
                        use rerun::external::arrow::array::Array as _;
                        a.nulls().cloned()
                    });
                    (0..chunk.num_rows())
                        .filter(|&r| validity.as_ref().is_none_or(|v| v.is_valid(r)))
                        .map(|r| Some(t[r] as f64 * 1e-9))
                        .collect()
                }
                None => vec![None; spans.len()],
            };
            let key = (entity.clone(), component.to_string());
            let rows = out.rows.entry(key).or_default();
            for (len, time_s) in spans.iter().zip(rows_time) {
                rows.push(RecordedRow {
                    time_s,
                    instances: *len,
                });
            }
            if component.as_str() == "TextLog:text" {
                for texts in chunk.iter_component::<rerun::components::Text>(component) {
                    for t in texts.as_slice() {
                        out.text_log.push(t.as_str().to_string());
                    }
                }
            }
        }
    }
    Ok(out)
}
