//! Special functions for the posteriors, on top of `statrs`.

use statrs::function::beta::checked_beta_reg;
use statrs::function::erf::erfc;

/// Regularised incomplete beta function `I_x(a, b)`, `x` clamped to `[0, 1]`; NaN for
/// `a <= 0` or `b <= 0` (callers pass positive shapes).
pub(crate) fn incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    checked_beta_reg(a, b, x.clamp(0.0, 1.0)).unwrap_or(f64::NAN)
}

/// CDF of Student's t distribution with `dof > 0` degrees of freedom at `t`.
pub(crate) fn student_t_cdf(t: f64, dof: f64) -> f64 {
    if t.is_infinite() {
        return if t > 0.0 { 1.0 } else { 0.0 };
    }
    let x = dof / (dof + t * t);
    let tail = 0.5 * incomplete_beta(x, 0.5 * dof, 0.5);
    if t > 0.0 { 1.0 - tail } else { tail }
}

/// CDF of the standard normal distribution.
pub(crate) fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn student_t_matches_known_values() {
        // t-table: P(T <= 2.015) = 0.95 for 5 dof; P(T <= 1.0) = 0.75 for 1 dof (Cauchy).
        assert!((student_t_cdf(2.015, 5.0) - 0.95).abs() < 1e-4);
        assert!((student_t_cdf(1.0, 1.0) - 0.75).abs() < 1e-12);
        assert!((student_t_cdf(0.0, 3.0) - 0.5).abs() < 1e-12);
        assert!((student_t_cdf(-2.015, 5.0) - 0.05).abs() < 1e-4);
    }

    #[test]
    fn normal_cdf_matches_known_values() {
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-15);
        assert!((normal_cdf(1.959_963_985) - 0.975).abs() < 1e-9);
    }

    #[test]
    fn incomplete_beta_uniform_is_identity() {
        assert!((incomplete_beta(0.3, 1.0, 1.0) - 0.3).abs() < 1e-12);
        // I_x(a, 1) = x^a
        assert!((incomplete_beta(0.5, 3.0, 1.0) - 0.125).abs() < 1e-12);
    }
}
