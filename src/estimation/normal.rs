//! Stopping criteria of the surface-normal exploration (paper §III-C, corrected in DESIGN.md).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::error::{EstimationError, Result, in_range, positive};
use super::plane::PlaneFit;
use super::stats::student_t_cdf;

/// The paper's Normal-Gamma criterion.
///
/// The residuals `x_v = (v/||v||)·n` of all `V = K(K-1)/2` pair vectors are modelled
/// `N(mu_D, 1/rho)` with a Normal-Gamma prior `NG(m0, kappa0, alpha0, beta0)`; the
/// criterion stops when the posterior-predictive probability `P(|x| <= eps_x)` (Student-t,
/// `2 alpha` degrees of freedom) reaches `threshold`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PaperNormalCriterion {
    /// Tolerance on a residual `x` (a cosine, dimensionless). Default 0.1.
    pub eps_x: f64,
    /// Probability to reach, in (0, 1). Default 0.8.
    pub threshold: f64,
    /// Prior mean `m0` of the residual. Default 0 (the paper's).
    pub m0: f64,
    /// Prior strength `kappa0` (> 0). Default 1 (the paper's).
    pub kappa0: f64,
    /// Prior shape `alpha0` (> 0). Default 0.1 (the paper's).
    pub alpha0: f64,
    /// Prior rate `beta0` (> 0). Default 0.1 (the paper's).
    pub beta0: f64,
}

impl Default for PaperNormalCriterion {
    fn default() -> Self {
        Self {
            eps_x: 0.1,
            threshold: 0.8,
            m0: 0.0,
            kappa0: 1.0,
            alpha0: 0.1,
            beta0: 0.1,
        }
    }
}

/// The calibrated criterion: a closed-form lower bound on the probability that the
/// normal's angle error is at most `eps_rad`.
///
/// With residual precision `rho ~ Gamma(alpha0 + (K-3)/2, beta0 + ½ Σ r_k²)` (shape, rate),
/// `beta0 = alpha0 sigma0²` from the sensing noise `sigma0` of
/// [`super::plane::PlaneFitSettings::contact_noise_sigma_m`], and the smallest eigenvalue
/// `s_min` of the in-plane scatter, the slope error `e` satisfies
/// `P(||e|| <= tan eps) >= 1 - (1 + s_min tan²(eps) / (2 beta))^(-alpha)`.
/// The bound is exact for touch patterns with an isotropic scatter. It is calibrated when
/// the prior describes the noise of the contacts (the default shape 1.5 with a 1 mm
/// scale matches noise levels spread between 0.5 and 2 mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibratedNormalCriterion {
    /// Angle-error tolerance, rad, in (0, pi/2). Default 0.03.
    pub eps_rad: f64,
    /// Probability to reach, in (0, 1). Default 0.9.
    pub probability: f64,
    /// Shape `alpha0` of the Gamma prior of the residual precision (> 0). Default 1.5.
    pub noise_prior_shape: f64,
}

impl Default for CalibratedNormalCriterion {
    fn default() -> Self {
        Self {
            eps_rad: 0.03,
            probability: 0.9,
            noise_prior_shape: 1.5,
        }
    }
}

/// Which stopping criterion decides that the normal is known well enough.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", deny_unknown_fields)]
pub enum NormalCriterion {
    /// The paper's Normal-Gamma criterion on pair-vector residuals.
    Paper(PaperNormalCriterion),
    /// The calibrated closed-form bound on the angle error.
    Calibrated(CalibratedNormalCriterion),
}

impl Default for NormalCriterion {
    fn default() -> Self {
        NormalCriterion::Calibrated(CalibratedNormalCriterion::default())
    }
}

/// What a criterion computed from a fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NormalConfidence {
    /// The probability the criterion computed (Paper: `P(|x| <= eps_x)`; Calibrated: the
    /// lower bound on `P(angle error <= eps)`).
    pub probability: f64,
    /// Whether it reached the threshold.
    pub satisfied: bool,
    /// An angle-error bound the estimate holds with at least the criterion's probability,
    /// rad: Calibrated: `eps_rad` when satisfied, otherwise the angle at which the bound
    /// reaches the probability; Paper: `atan` of the residual tolerance's analogue from the
    /// calibrated bound with the paper's threshold (the Paper criterion has no angle of
    /// its own).
    pub angle_error_bound_rad: f64,
}

impl NormalCriterion {
    /// The paper's criterion with its defaults.
    pub fn paper() -> Self {
        NormalCriterion::Paper(PaperNormalCriterion::default())
    }

    /// The calibrated criterion with its defaults.
    pub fn calibrated() -> Self {
        NormalCriterion::Calibrated(CalibratedNormalCriterion::default())
    }

    /// A short name: `"paper"` or `"calibrated"`.
    pub fn name(&self) -> &'static str {
        match self {
            NormalCriterion::Paper(_) => "paper",
            NormalCriterion::Calibrated(_) => "calibrated",
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] or [`EstimationError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        match self {
            NormalCriterion::Paper(p) => {
                positive("eps_x", p.eps_x)?;
                in_range("threshold", p.threshold, 1e-12, 1.0 - 1e-12, "(0, 1)")?;
                in_range("m0", p.m0, -1.0, 1.0, "[-1, 1]")?;
                positive("kappa0", p.kappa0)?;
                positive("alpha0", p.alpha0)?;
                positive("beta0", p.beta0)?;
            }
            NormalCriterion::Calibrated(c) => {
                in_range(
                    "eps_rad",
                    c.eps_rad,
                    1e-12,
                    std::f64::consts::FRAC_PI_2 - 1e-9,
                    "(0, pi/2)",
                )?;
                in_range("probability", c.probability, 1e-12, 1.0 - 1e-12, "(0, 1)")?;
                positive("noise_prior_shape", c.noise_prior_shape)?;
            }
        }
        Ok(())
    }

    /// Evaluates the criterion on a fit of `contacts_W` (the same points, world frame, m).
    /// `noise_sigma_m` is the sensing noise of the contacts
    /// ([`super::plane::PlaneFitSettings::contact_noise_sigma_m`]).
    ///
    /// # Errors
    /// [`EstimationError::TooFewContacts`] when `contacts_W` does not match the fit,
    /// or a validation error of the criterion.
    pub fn evaluate(
        &self,
        fit: &PlaneFit,
        contacts_W: &[Vector3<f64>],
        noise_sigma_m: f64,
    ) -> Result<NormalConfidence> {
        self.validate()?;
        positive("noise_sigma_m", noise_sigma_m)?;
        if contacts_W.len() != fit.contacts {
            return Err(EstimationError::TooFewContacts {
                count: contacts_W.len(),
                required: fit.contacts,
            });
        }
        let calibrated = |c: &CalibratedNormalCriterion| {
            let (alpha, beta) = c.noise_posterior(fit, noise_sigma_m);
            (alpha, beta, fit.in_plane_scatter_min())
        };
        match self {
            NormalCriterion::Calibrated(c) => {
                let (alpha, beta, s_min) = calibrated(c);
                let t = c.eps_rad.tan();
                let probability = 1.0 - (1.0 + s_min * t * t / (2.0 * beta)).powf(-alpha);
                // Angle at which the bound reaches the requested probability.
                let q = (1.0 - c.probability).powf(-1.0 / alpha) - 1.0;
                let tan_bound = (2.0 * beta * q / s_min.max(f64::MIN_POSITIVE)).sqrt();
                Ok(NormalConfidence {
                    probability,
                    satisfied: probability >= c.probability,
                    angle_error_bound_rad: tan_bound.atan(),
                })
            }
            NormalCriterion::Paper(p) => {
                let n = fit.normal_W.into_inner();
                // Pass 1: mean of the residuals over all pairs; pass 2: scatter.
                let mut count = 0usize;
                let mut sum = 0.0;
                for_each_pair_residual(contacts_W, &n, |x| {
                    count += 1;
                    sum += x;
                });
                let v = count as f64;
                let mean = sum / v;
                let mut ss = 0.0;
                for_each_pair_residual(contacts_W, &n, |x| ss += (x - mean) * (x - mean));
                let kappa = p.kappa0 + v;
                let m = (p.kappa0 * p.m0 + v * mean) / kappa;
                let alpha = p.alpha0 + 0.5 * v;
                let beta = p.beta0
                    + 0.5 * ss
                    + p.kappa0 * v * (mean - p.m0) * (mean - p.m0) / (2.0 * kappa);
                let scale = (beta * (kappa + 1.0) / (alpha * kappa)).sqrt();
                let dof = 2.0 * alpha;
                let probability = student_t_cdf((p.eps_x - m) / scale, dof)
                    - student_t_cdf((-p.eps_x - m) / scale, dof);
                // The Paper criterion has no angle of its own: report the calibrated
                // bound at the paper's threshold with the default noise prior.
                let c = CalibratedNormalCriterion::default();
                let (alpha_c, beta_c, s_min) = calibrated(&c);
                let q = (1.0 - p.threshold).powf(-1.0 / alpha_c) - 1.0;
                let tan_bound = (2.0 * beta_c * q / s_min.max(f64::MIN_POSITIVE)).sqrt();
                Ok(NormalConfidence {
                    probability,
                    satisfied: probability >= p.threshold,
                    angle_error_bound_rad: tan_bound.atan(),
                })
            }
        }
    }
}

impl CalibratedNormalCriterion {
    /// The Gamma posterior `(α, β)` of the contacts' noise precision after `fit`, with
    /// the prior of shape `noise_prior_shape` and scale from `noise_sigma_m` (m):
    /// `α = α0 + (K − 3)/2`, `β = α0 σ0² + RSS / 2`.
    pub(crate) fn noise_posterior(&self, fit: &PlaneFit, noise_sigma_m: f64) -> (f64, f64) {
        let a0 = self.noise_prior_shape;
        let alpha = a0 + 0.5 * (fit.contacts as f64 - 3.0);
        let beta = a0 * noise_sigma_m * noise_sigma_m + 0.5 * fit.residual_sum_sq();
        (alpha, beta)
    }
}

/// Calls `f` with `(v/||v||)·n` for every pair vector `v = c_i - c_j`, `i < j`
/// (pairs of zero length are skipped).
fn for_each_pair_residual(contacts_W: &[Vector3<f64>], n: &Vector3<f64>, mut f: impl FnMut(f64)) {
    for (i, ci) in contacts_W.iter().enumerate() {
        for cj in contacts_W.iter().skip(i + 1) {
            let v = ci - cj;
            let len = v.norm();
            if len > 0.0 {
                f(v.dot(n) / len);
            }
        }
    }
}
