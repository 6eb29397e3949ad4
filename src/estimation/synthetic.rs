//! Synthetic trials without physics: contacts sampled on a known plane with Gaussian
//! noise, and a slip oracle with force errors and misdetection. Used by the tests and
//! the `estimator_synthetic` example to measure accuracy and calibration.
//!
//! Randomness comes in through closures (a standard-normal and a uniform `[0, 1)`
//! sampler), so a caller's seeded RNG makes every trial reproducible.

use nalgebra::{Unit, Vector3};
use serde::{Deserialize, Serialize};

use super::error::{Result, finite, in_range, positive};
use super::friction::{FrictionEstimator, FrictionStrategy};
use super::normal::NormalCriterion;
use super::plane::{PlaneFitSettings, fit_plane};
use super::touch::{MAX_TOUCHES, TouchPattern};

/// The outward unit normal of a slope of inclination `slope_rad` whose steepest
/// ascent points along azimuth `azimuth_rad` (world frame, z up).
pub fn slope_normal(slope_rad: f64, azimuth_rad: f64) -> Unit<Vector3<f64>> {
    Unit::new_normalize(Vector3::new(
        -slope_rad.sin() * azimuth_rad.cos(),
        -slope_rad.sin() * azimuth_rad.sin(),
        slope_rad.cos(),
    ))
}

/// The outcome of one synthetic normal trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NormalTrial {
    /// Touches used.
    pub touches: usize,
    /// `||n - n*||²` of the final estimate.
    pub err_sq: f64,
    /// Angle between the final estimate and the true normal, rad.
    pub angle_err_rad: f64,
    /// The criterion's probability at the end.
    pub probability: f64,
    /// Whether the criterion stopped the trial (false: `max_touches` did).
    pub stopped: bool,
}

/// Runs the touch–fit–check loop of the explorer on a plane through `p_star_W` with
/// outward normal `normal_true_W`: each touch lands where the vertical line through its
/// pattern target meets the plane, plus isotropic Gaussian noise of `sigma_m` per axis.
///
/// # Errors
/// A validation error of the settings, or [`super::EstimationError::OutOfRange`] for a
/// bad `sigma_m` or a vertical plane.
pub fn normal_trial(
    pattern: &TouchPattern,
    plane: &PlaneFitSettings,
    criterion: &NormalCriterion,
    normal_true_W: &Unit<Vector3<f64>>,
    p_star_W: &Vector3<f64>,
    sigma_m: f64,
    gauss: &mut impl FnMut() -> f64,
) -> Result<NormalTrial> {
    pattern.validate()?;
    plane.validate()?;
    criterion.validate()?;
    in_range("sigma_m", sigma_m, 0.0, 1.0, "[0, 1]")?;
    positive("normal z component", normal_true_W.z)?;
    let n = normal_true_W.into_inner();
    let mut contacts = [Vector3::zeros(); MAX_TOUCHES];
    let mut angles = [0.0; MAX_TOUCHES];
    let mut last = NormalTrial {
        touches: 0,
        err_sq: f64::NAN,
        angle_err_rad: f64::NAN,
        probability: 0.0,
        stopped: false,
    };
    for k in 0..pattern.max_touches {
        let angle = if k < pattern.initial_touches {
            pattern.initial_angle(k)
        } else {
            pattern.missing_angle(&angles[..k])
        };
        angles[k] = angle;
        let target = pattern.target(p_star_W, angle);
        // Height of the plane under the target: n·(c - p*) = 0.
        let dx = target - p_star_W;
        let z = -(n.x * dx.x + n.y * dx.y) / n.z;
        let noise = Vector3::new(gauss(), gauss(), gauss()) * sigma_m;
        contacts[k] = p_star_W + Vector3::new(dx.x, dx.y, z) + noise;
        let touches = k + 1;
        last.touches = touches;
        if touches < pattern.initial_touches {
            continue;
        }
        let pts = &contacts[..touches];
        let Ok(fit) = fit_plane(pts, &Vector3::z(), plane) else {
            continue;
        };
        let conf = criterion.evaluate(&fit, pts, plane.contact_noise_sigma_m)?;
        let err = fit.normal_W.into_inner() - n;
        last.err_sq = err.norm_squared();
        last.angle_err_rad = fit.normal_W.dot(&n).clamp(-1.0, 1.0).acos();
        last.probability = conf.probability;
        last.stopped = conf.satisfied;
        if conf.satisfied {
            break;
        }
    }
    Ok(last)
}

/// A slip oracle: a probe at ratio `m` applies `m (1 + ratio_sigma g)` with `g` standard
/// normal; the foot truly sticks when that is at most `mu_true`; the detector reports the
/// wrong outcome with probability `misdetection`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlipOracle {
    /// The true friction coefficient.
    pub mu_true: f64,
    /// Relative standard deviation of the applied ratio.
    pub ratio_sigma: f64,
    /// Probability of a wrong slip reading, in [0, 0.5).
    pub misdetection: f64,
}

impl SlipOracle {
    /// Whether a probe at `ratio` reads as stuck (`z = 1`).
    pub fn probe(
        &self,
        ratio: f64,
        gauss: &mut impl FnMut() -> f64,
        uniform: &mut impl FnMut() -> f64,
    ) -> bool {
        let applied = ratio * (1.0 + self.ratio_sigma * gauss());
        let stuck = applied <= self.mu_true;
        if uniform() < self.misdetection {
            !stuck
        } else {
            stuck
        }
    }
}

/// The outcome of one synthetic friction trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrictionTrial {
    /// The reported coefficient.
    pub mu: f64,
    /// Slides used.
    pub slides: u32,
    /// Whether the criterion stopped it.
    pub converged: bool,
}

/// Runs `strategy` against `oracle` until it stops.
///
/// # Errors
/// A validation error of the strategy or of the oracle's numbers.
pub fn friction_trial(
    strategy: &FrictionStrategy,
    oracle: &SlipOracle,
    gauss: &mut impl FnMut() -> f64,
    uniform: &mut impl FnMut() -> f64,
) -> Result<FrictionTrial> {
    positive("mu_true", oracle.mu_true)?;
    finite("ratio_sigma", oracle.ratio_sigma)?;
    in_range("misdetection", oracle.misdetection, 0.0, 0.5, "[0, 0.5)")?;
    let mut est = FrictionEstimator::new(strategy)?;
    while !est.is_done() {
        let stuck = oracle.probe(est.next_ratio(), gauss, uniform);
        est.observe(stuck)?;
    }
    let e = est.estimate();
    Ok(FrictionTrial {
        mu: e.mu,
        slides: e.slides,
        converged: e.converged,
    })
}
