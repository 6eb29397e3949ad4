//! Faults of the world for the wedge walk (the `[faults]` section of its settings): what
//! the simulator does to the robot's world, seeded on its own. The locomotion layer is not
//! told; how it reacts is its own (no special case in the simulator).
//!
//! Implemented so far: ice tiles (`ice_tiles`) and sensor dropouts
//! (`sensor_dropout_probability`, `sensor_dropout_ticks`). The other faults of the
//! campaign (pushes, sinking tiles, a weak leg) are not yet, and their keys are refused
//! as unknown rather than silently ignored.

use nalgebra::{Quaternion, SVector, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::error::{Result, SimError, in_range};
use super::terrain::{RandomWedgeSettings, Terrain, TileId};
use crate::wbc::RobotState;

/// The friction coefficient of an ice tile.
pub const ICE_MU: f64 = 0.1;

/// The most ice tiles a walk may ask for.
pub const MAX_ICE_TILES: usize = 1000;

/// The longest sensor dropout a walk may ask for, ticks.
pub const MAX_DROPOUT_TICKS: u32 = 100_000;

/// Faults of the walk's world, all off by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultSettings {
    /// Seed of the faults' own generator (which tiles, ...), independent of the terrain's
    /// and the sensors'. Default 0.
    pub seed: u64,
    /// This many tiles on the walking line (see [`ice_tile_candidates`]), chosen by
    /// `seed`, get `mu = ICE_MU` (0.1) whatever the terrain's range. Default 0.
    pub ice_tiles: usize,
    /// Per control tick, the chance that a sensor dropout begins: the robot state the
    /// layer gets has NaN in every field for `sensor_dropout_ticks` ticks (the driver then
    /// applies the layer's last command). In `[0, 1]`. Default 0.
    pub sensor_dropout_probability: f64,
    /// The length of a sensor dropout, control ticks, in `[1, 100000]`. Default 4.
    pub sensor_dropout_ticks: u32,
}

impl Default for FaultSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            ice_tiles: 0,
            sensor_dropout_probability: 0.0,
            sensor_dropout_ticks: 4,
        }
    }
}

impl FaultSettings {
    /// Checks every field that does not depend on the field and the robot.
    ///
    /// # Errors
    /// [`SimError::OutOfRange`] for `ice_tiles` above [`MAX_ICE_TILES`], a dropout
    /// probability outside `[0, 1]` or a dropout length outside `[1, 100000]` ticks;
    /// [`SimError::NonFinite`] for a NaN or infinite probability.
    pub fn validate(&self) -> Result<()> {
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
        self.ice_tiles > 0 || self.sensor_dropout_probability > 0.0
    }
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
