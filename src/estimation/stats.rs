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

/// Gauss–Hermite nodes and weights for the standard normal distribution (`n` points,
/// `n >= 1`): `Σ w_k f(x_k) ≈ E[f(X)]`, `X ~ N(0, 1)`, exact for polynomials of degree up to
/// `2n − 1`. Golub–Welsch: the nodes are the eigenvalues of the symmetric tridiagonal
/// Jacobi matrix of the probabilists' Hermite polynomials (off-diagonal `√k`), the weights
/// the squared first components of its unit eigenvectors. Returned in ascending order of
/// node; allocates (call at construction).
pub(crate) fn gauss_hermite_normal(n: usize) -> (Vec<f64>, Vec<f64>) {
    let n = n.max(1);
    let mut jacobi = nalgebra::DMatrix::<f64>::zeros(n, n);
    for k in 1..n {
        let b = (k as f64).sqrt();
        jacobi[(k - 1, k)] = b;
        jacobi[(k, k - 1)] = b;
    }
    let eig = jacobi.symmetric_eigen();
    let mut pairs: Vec<(f64, f64)> = (0..n)
        .map(|k| (eig.eigenvalues[k], eig.eigenvectors[(0, k)].powi(2)))
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = pairs.iter().map(|p| p.1).sum();
    let nodes = pairs.iter().map(|p| p.0).collect();
    let weights = pairs.iter().map(|p| p.1 / total).collect();
    (nodes, weights)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_hermite_integrates_normal_moments() {
        for n in [1usize, 2, 5, 9, 11] {
            let (x, w) = gauss_hermite_normal(n);
            assert_eq!(x.len(), n);
            let m = |p: i32| x.iter().zip(&w).map(|(x, w)| w * x.powi(p)).sum::<f64>();
            assert!((m(0) - 1.0).abs() < 1e-12);
            assert!(m(1).abs() < 1e-10);
            if n >= 2 {
                assert!((m(2) - 1.0).abs() < 1e-10, "n {n}: {}", m(2));
            }
            if n >= 3 {
                assert!((m(4) - 3.0).abs() < 1e-9, "n {n}: {}", m(4));
            }
            assert!(x.windows(2).all(|p| p[0] < p[1]));
        }
        // The 3-point rule: nodes 0, ±√3, weights 2/3 and 1/6.
        let (x, w) = gauss_hermite_normal(3);
        assert!((x[2] - 3f64.sqrt()).abs() < 1e-12 && (w[1] - 2.0 / 3.0).abs() < 1e-12);
    }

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
