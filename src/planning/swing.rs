//! Swing-foot trajectories that clear the terrain: up, across, down.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::error::{Result, finite_vec, in_range};

/// A swing from lift-off to a hover point above the next foothold (world frame): the
/// foot rises vertically to `clearance` above the higher end, moves across at that
/// height, and descends to the hover point. Each leg of the path is a cubic ease, so the
/// velocity is continuous and zero at the corners.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SwingTrajectory {
    waypoints_W: [Vector3<f64>; 4],
    durations_s: [f64; 3],
    t0_s: f64,
}

impl SwingTrajectory {
    /// A swing from `from_W` to `to_W` (m) starting at `t0_s`, rising `clearance_m` above
    /// the higher of the two, at an average speed `speed_mps` (m/s).
    ///
    /// # Errors
    /// [`super::PlanningError::NonFinite`] or [`super::PlanningError::OutOfRange`] for bad
    /// input.
    pub fn new(
        from_W: Vector3<f64>,
        to_W: Vector3<f64>,
        clearance_m: f64,
        speed_mps: f64,
        t0_s: f64,
    ) -> Result<Self> {
        finite_vec("swing start", &from_W)?;
        finite_vec("swing end", &to_W)?;
        in_range("clearance_m", clearance_m, 0.0, 2.0, "[0, 2]")?;
        in_range("speed_mps", speed_mps, 1e-3, 20.0, "[0.001, 20]")?;
        super::error::finite("swing start time", t0_s)?;
        let top = from_W.z.max(to_W.z) + clearance_m;
        let up = Vector3::new(from_W.x, from_W.y, top);
        let over = Vector3::new(to_W.x, to_W.y, top);
        let waypoints_W = [from_W, up, over, to_W];
        let mut durations_s = [0.0; 3];
        for (k, d) in durations_s.iter_mut().enumerate() {
            *d = ((waypoints_W[k + 1] - waypoints_W[k]).norm() / speed_mps).max(0.02);
        }
        Ok(Self {
            waypoints_W,
            durations_s,
            t0_s,
        })
    }

    /// Total duration, s.
    pub fn duration(&self) -> f64 {
        self.durations_s.iter().sum()
    }

    /// The highest point of the path, world z, m.
    pub fn apex_z(&self) -> f64 {
        self.waypoints_W[1].z
    }

    /// Desired position (m) and velocity (m/s) at `t_s`, and whether the swing is over.
    pub fn sample(&self, t_s: f64) -> (Vector3<f64>, Vector3<f64>, bool) {
        let mut tau = t_s - self.t0_s;
        for k in 0..3 {
            let d = self.durations_s[k];
            if tau < d {
                let s = (tau / d).max(0.0);
                let h = s * s * (3.0 - 2.0 * s);
                let dh = 6.0 * s * (1.0 - s) / d;
                let delta = self.waypoints_W[k + 1] - self.waypoints_W[k];
                return (self.waypoints_W[k] + delta * h, delta * dh, false);
            }
            tau -= d;
        }
        (self.waypoints_W[3], Vector3::zeros(), true)
    }
}
