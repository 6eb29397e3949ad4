//! Faults of the world for the wedge walk (the `[faults]` section of its settings): what
//! the simulator does to the robot's world, seeded on its own. The locomotion layer is not
//! told; how it reacts is its own (no special case in the simulator).
//!
//! The faults: pushes on the trunk (`push_weight_fraction`, `push_duration_s`,
//! `push_interval_s`), ice tiles (`ice_tiles`), tiles that sink after their exploration
//! (`sink_probability`, `sink_depth_m`), sensor dropouts (`sensor_dropout_probability`,
//! `sensor_dropout_ticks`) and a weak leg (`weak_leg`, `weak_leg_factor`). Each draws from
//! its own stream of the faults' seed, so turning one on does not move the others.

use nalgebra::{Quaternion, SVector, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::error::{Result, SimError, in_range};
use super::terrain::{RandomWedgeSettings, Terrain, TileId};
use crate::wbc::{Leg, RobotState};

/// The friction coefficient of an ice tile.
pub const ICE_MU: f64 = 0.1;

/// The most ice tiles a walk may ask for.
pub const MAX_ICE_TILES: usize = 1000;

/// The longest sensor dropout a walk may ask for, ticks.
pub const MAX_DROPOUT_TICKS: u32 = 100_000;

/// The longest sinking a walk may ask for, m.
pub const MAX_SINK_DEPTH_M: f64 = 0.5;

/// Faults of the walk's world, all off by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultSettings {
    /// Seed of the faults' own generator (which tiles, ...), independent of the terrain's
    /// and the sensors'. Default 0.
    pub seed: u64,
    /// A horizontal push on the trunk (at its centre of mass), as a fraction of the
    /// robot's weight, in `[0, 2]`. Pushes come at random times (a Poisson process of
    /// mean interval `push_interval_s`, whatever the layer is doing, probes included) in
    /// a uniformly random direction. Default 0 (no pushes).
    pub push_weight_fraction: f64,
    /// How long each push lasts, s, in `[0.001, 10]`. Default 0.2.
    pub push_duration_s: f64,
    /// The mean time between the starts of two pushes, s, in `[0.1, 1e5]` (a push does
    /// not begin while one lasts). Default 20.
    pub push_interval_s: f64,
    /// This many tiles on the walking line (see [`ice_tile_candidates`]), chosen by
    /// `seed`, get `mu = ICE_MU` (0.1) whatever the terrain's range. Default 0.
    pub ice_tiles: usize,
    /// The chance, per explored foothold that the layer accepts, that its tile drops by
    /// `sink_depth_m` after the exploration and before the foot lands on it, in `[0, 1]`:
    /// drawn when the layer's phase goes from judging to swinging (the foot leaves the
    /// explored patch to land on it). A tile sinks once at most. A tile another foot
    /// stands on is left where it is (that would be ground giving way under a stance
    /// foot, another fault), and the walk's events say so. Default 0.
    pub sink_probability: f64,
    /// How far a sinking tile drops, m, in `(0, 0.5]`. Default 0.03.
    pub sink_depth_m: f64,
    /// Per control tick, the chance that a sensor dropout begins: the robot state the
    /// layer gets has NaN in every field for `sensor_dropout_ticks` ticks (the driver then
    /// applies the layer's last command). In `[0, 1]`. Default 0.
    pub sensor_dropout_probability: f64,
    /// The length of a sensor dropout, control ticks, in `[1, 100000]`. Default 4.
    pub sensor_dropout_ticks: u32,
    /// A leg whose actuators give only `weak_leg_factor` of their torque limits (the
    /// URDF's `effort`); the model and the layer are not told. Its short name: "LF",
    /// "RF", "LH" or "RH". Default none.
    pub weak_leg: Option<String>,
    /// The weak leg's share of its torque limits, in `(0, 1]`. Default 0.7.
    pub weak_leg_factor: f64,
}

impl Default for FaultSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            push_weight_fraction: 0.0,
            push_duration_s: 0.2,
            push_interval_s: 20.0,
            ice_tiles: 0,
            sink_probability: 0.0,
            sink_depth_m: 0.03,
            sensor_dropout_probability: 0.0,
            sensor_dropout_ticks: 4,
            weak_leg: None,
            weak_leg_factor: 0.7,
        }
    }
}

impl FaultSettings {
    /// Checks every field that does not depend on the field and the robot.
    ///
    /// # Errors
    /// [`SimError::OutOfRange`] for a value outside the range its field states (for
    /// example `ice_tiles` above [`MAX_ICE_TILES`], a probability outside `[0, 1]`, a
    /// `weak_leg` that is not a leg's short name); [`SimError::NonFinite`] for a NaN or
    /// infinite number.
    pub fn validate(&self) -> Result<()> {
        in_range(
            "faults.push_weight_fraction",
            self.push_weight_fraction,
            0.0,
            2.0,
            "[0, 2]",
        )?;
        in_range(
            "faults.push_duration_s",
            self.push_duration_s,
            0.001,
            10.0,
            "[0.001, 10] s",
        )?;
        in_range(
            "faults.push_interval_s",
            self.push_interval_s,
            0.1,
            1e5,
            "[0.1, 1e5] s",
        )?;
        in_range(
            "faults.sink_probability",
            self.sink_probability,
            0.0,
            1.0,
            "[0, 1]",
        )?;
        in_range(
            "faults.sink_depth_m",
            self.sink_depth_m,
            1e-6,
            MAX_SINK_DEPTH_M,
            "(0, 0.5] m",
        )?;
        in_range(
            "faults.weak_leg_factor",
            self.weak_leg_factor,
            1e-6,
            1.0,
            "(0, 1]",
        )?;
        self.weak_leg()?;
        if self.ice_tiles > MAX_ICE_TILES {
            return Err(SimError::OutOfRange {
                what: "faults.ice_tiles",
                value: self.ice_tiles as f64,
                allowed: "[0, 1000]",
            });
        }
        in_range(
            "faults.sensor_dropout_probability",
            self.sensor_dropout_probability,
            0.0,
            1.0,
            "[0, 1]",
        )?;
        if !(1..=MAX_DROPOUT_TICKS).contains(&self.sensor_dropout_ticks) {
            return Err(SimError::OutOfRange {
                what: "faults.sensor_dropout_ticks",
                value: self.sensor_dropout_ticks as f64,
                allowed: "[1, 100000]",
            });
        }
        Ok(())
    }

    /// Whether any fault is on.
    pub fn any(&self) -> bool {
        self.push_weight_fraction > 0.0
            || self.ice_tiles > 0
            || self.sink_probability > 0.0
            || self.sensor_dropout_probability > 0.0
            || self.weak_leg.is_some()
    }

    /// The weak leg, parsed from its short name.
    ///
    /// # Errors
    /// [`SimError::UnknownName`] (`faults.weak_leg`) for a name other than "LF", "RF",
    /// "LH" or "RH".
    pub fn weak_leg(&self) -> Result<Option<Leg>> {
        let Some(name) = &self.weak_leg else {
            return Ok(None);
        };
        Leg::ALL
            .into_iter()
            .find(|l| l.short_name() == name.as_str())
            .map(Some)
            .ok_or_else(|| SimError::UnknownName {
                what: "faults.weak_leg",
                name: name.clone(),
                allowed: "\"LF\", \"RF\", \"LH\" or \"RH\"",
            })
    }
}

/// The faults' generator for one kind of fault: its own stream of the faults' seed.
pub(crate) fn fault_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// The tiles on the walking line, in index order: those outside the flat start area whose
/// square meets the strip the feet walk in, from the start centre to `length_m` + one tile
/// ahead along world x. The strip's half-width is the farthest standing foot from the
/// walking line (`feet_W`, world, m) plus `margin_m` (the planner's search about a nominal
/// foothold).
pub fn ice_tile_candidates(
    terrain: &Terrain,
    field: &RandomWedgeSettings,
    length_m: f64,
    feet_W: &[Vector3<f64>; 4],
    margin_m: f64,
) -> Vec<TileId> {
    let [cx, cy] = field.start_center_m;
    let half_width = feet_W.iter().map(|p| (p.y - cy).abs()).fold(0.0, f64::max) + margin_m;
    let (x_lo, x_hi) = (cx, cx + length_m + field.tile_size_m);
    terrain
        .tiles()
        .iter()
        .enumerate()
        .filter(|(_, t)| {
            let [tx, ty] = t.center_xy_m;
            let [hx, hy] = [0.5 * t.size_xy_m[0], 0.5 * t.size_xy_m[1]];
            !field.in_start_area(tx, ty)
                && tx + hx > x_lo
                && tx - hx < x_hi
                && ty + hy > cy - half_width
                && ty - hy < cy + half_width
        })
        .map(|(i, _)| TileId(i as u32))
        .collect()
}

/// `count` of `candidates`, drawn without repetition by `seed`, in index order.
///
/// # Errors
/// [`SimError::OutOfRange`] (`faults.ice_tiles`) when there are fewer candidates than
/// `count`: the walking line has no more tiles to ice.
pub fn choose_tiles(candidates: &[TileId], count: usize, seed: u64) -> Result<Vec<TileId>> {
    if count > candidates.len() {
        return Err(SimError::OutOfRange {
            what: "faults.ice_tiles (more than the tiles on the walking line)",
            value: count as f64,
            allowed: "at most the tiles on the walking line of this field and length_m",
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pool = candidates.to_vec();
    pool.shuffle(&mut rng);
    pool.truncate(count);
    pool.sort();
    Ok(pool)
}

/// What a robot driver delivers during a sensor dropout: NaN in every field (time, pose,
/// twist, joint angles and rates, applied torques).
pub fn lost_robot_state() -> RobotState {
    let nan = f64::NAN;
    RobotState {
        time_s: nan,
        p_WB: Vector3::repeat(nan),
        R_WB: UnitQuaternion::new_unchecked(Quaternion::new(nan, nan, nan, nan)),
        v_WB: Vector3::repeat(nan),
        w_WB: Vector3::repeat(nan),
        q: SVector::repeat(nan),
        qd: SVector::repeat(nan),
        tau_applied: SVector::repeat(nan),
    }
}
