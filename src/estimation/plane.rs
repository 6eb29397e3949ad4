//! Plane fit from contact points (paper §III-B, corrected in DESIGN.md).

use nalgebra::{Matrix3, SymmetricEigen, Unit, Vector3};
use serde::{Deserialize, Serialize};

use super::error::{EstimationError, Result, finite_vec, positive};

/// Settings of the plane fit and its classification.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlaneFitSettings {
    /// Two contacts closer than this are duplicates, m. Default 1e-4.
    pub min_separation_m: f64,
    /// Minimum ratio `l2 / l1` of the eigenvalues of `D Dᵀ` for the contacts to span a
    /// plane; below it they are collinear. Default 0.01 (an in-plane spread across the
    /// line of at least a tenth of the spread along it).
    pub min_spread_ratio: f64,
    /// Standard deviation of a contact point's position error along the normal, m.
    /// Sets the non-planarity test and the noise prior of the `Calibrated` criterion.
    /// Default 1e-3.
    pub contact_noise_sigma_m: f64,
    /// False-alarm probability of the non-planarity test: the contacts are non-planar
    /// when `Σ r_k² / sigma²` exceeds the `1 - p` quantile of `chi²(K - 3)`, in (0, 1).
    /// Default 1e-3.
    pub nonplanar_false_alarm: f64,
}

impl Default for PlaneFitSettings {
    fn default() -> Self {
        Self {
            min_separation_m: 1e-4,
            min_spread_ratio: 0.01,
            contact_noise_sigma_m: 1e-3,
            nonplanar_false_alarm: 1e-3,
        }
    }
}

impl PlaneFitSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] or [`EstimationError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        positive("min_separation_m", self.min_separation_m)?;
        super::error::in_range(
            "min_spread_ratio",
            self.min_spread_ratio,
            1e-12,
            1.0,
            "(0, 1]",
        )?;
        positive("contact_noise_sigma_m", self.contact_noise_sigma_m)?;
        super::error::in_range(
            "nonplanar_false_alarm",
            self.nonplanar_false_alarm,
            1e-300,
            1.0 - 1e-12,
            "(0, 1)",
        )?;
        Ok(())
    }
}

/// How the contacts were classified, with the numbers that decided it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Classification {
    /// The contacts lie on a plane within the sensing noise.
    Planar {
        /// RMS distance of the contacts from the fitted plane, m.
        rms_residual_m: f64,
        /// Probability of residuals at least this large on a true plane with the
        /// configured noise (`chi²(K - 3)` upper tail; 1 for `K = 3`).
        p_value: f64,
    },
    /// The contacts do not span a plane; touch again across the line.
    Collinear {
        /// `l2 / l1` of `D Dᵀ`.
        spread_ratio: f64,
        /// The configured minimum.
        min_ratio: f64,
    },
    /// The contacts do not lie on one plane (an edge or an uneven foothold).
    NonPlanar {
        /// RMS distance of the contacts from the fitted plane, m.
        rms_residual_m: f64,
        /// The `chi²(K - 3)` upper-tail probability, below the false-alarm setting.
        p_value: f64,
    },
}

impl Classification {
    /// Whether the foothold is planar.
    pub fn is_planar(&self) -> bool {
        matches!(self, Classification::Planar { .. })
    }
}

/// A plane fitted to contact points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlaneFit {
    /// Outward unit normal, world frame, signed toward the robot.
    pub normal_W: Unit<Vector3<f64>>,
    /// Mean of the contact points, world frame, m.
    pub centroid_W: Vector3<f64>,
    /// Eigenvalues `l1 >= l2 >= l3` of `A = D Dᵀ`, m².
    pub eigenvalues: [f64; 3],
    /// Eigenvectors `v1, v2` (in-plane) belonging to `l1, l2`, world frame.
    pub in_plane_axes_W: [Unit<Vector3<f64>>; 2],
    /// Number of contacts `K`.
    pub contacts: usize,
    /// Sum of squared residuals `Σ ((c_k - c̄)·n)²`, m².
    pub residual_sum_sq_m2: f64,
    /// Planar or non-planar (a collinear set is an error, not a fit).
    pub classification: Classification,
}

impl PlaneFit {
    /// Sum of squared residuals `Σ ((c_k - c̄)·n)²` in m² (equal to `l3 / K`, but
    /// computed from the residuals themselves, which is exact to rounding).
    pub fn residual_sum_sq(&self) -> f64 {
        self.residual_sum_sq_m2
    }

    /// Largest eigenvalue of the in-plane scatter `Σ u_k u_kᵀ` (2×2), m² (`l1 / K`): the
    /// scatter along `in_plane_axes_W[0]`.
    pub fn in_plane_scatter_max(&self) -> f64 {
        self.eigenvalues[0] / self.contacts as f64
    }

    /// Smallest eigenvalue of the in-plane scatter `Σ u_k u_kᵀ` (2×2), m² (`l2 / K`).
    pub fn in_plane_scatter_min(&self) -> f64 {
        self.eigenvalues[1] / self.contacts as f64
    }

    /// RMS distance of the contacts from the plane, m.
    pub fn rms_residual(&self) -> f64 {
        (self.residual_sum_sq() / self.contacts as f64).sqrt()
    }
}

/// Fits a plane to contact points `c_k` (world frame, m).
///
/// `A = D Dᵀ` over all pair differences `c_i - c_j`, `i < j`, equals `K Σ (c_k - c̄)(c_k - c̄)ᵀ`;
/// it is formed from the centred points, which is the same matrix in `O(K)`. The normal is
/// the eigenvector of the smallest eigenvalue, signed so that `normal · toward_W >= 0`
/// (`toward_W` points from the surface to the robot, e.g. world up).
///
/// # Errors
/// [`EstimationError::TooFewContacts`] for fewer than 3 points, [`EstimationError::NonFinite`]
/// for a NaN or infinite coordinate, [`EstimationError::DuplicateContacts`] for two points
/// closer than `min_separation_m`, [`EstimationError::Collinear`] when the points do not
/// span a plane. Settings are validated first.
pub fn fit_plane(
    contacts_W: &[Vector3<f64>],
    toward_W: &Vector3<f64>,
    settings: &PlaneFitSettings,
) -> Result<PlaneFit> {
    settings.validate()?;
    finite_vec("toward direction", toward_W)?;
    positive("toward direction length", toward_W.norm())?;
    let k = contacts_W.len();
    if k < 3 {
        return Err(EstimationError::TooFewContacts {
            count: k,
            required: 3,
        });
    }
    for c in contacts_W {
        finite_vec("contact point", c)?;
    }
    for (i, ci) in contacts_W.iter().enumerate() {
        for (j, cj) in contacts_W.iter().enumerate().skip(i + 1) {
            let d = (ci - cj).norm();
            if d < settings.min_separation_m {
                return Err(EstimationError::DuplicateContacts {
                    first: i,
                    second: j,
                    distance_m: d,
                    min_separation_m: settings.min_separation_m,
                });
            }
        }
    }
    let kf = k as f64;
    let centroid = contacts_W.iter().fold(Vector3::zeros(), |acc, c| acc + c) / kf;
    let mut scatter = Matrix3::zeros();
    for c in contacts_W {
        let d = c - centroid;
        scatter += d * d.transpose();
    }
    let a = scatter * kf;
    let eig = SymmetricEigen::new(a);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
    let l = [
        eig.eigenvalues[order[0]].max(0.0),
        eig.eigenvalues[order[1]].max(0.0),
        eig.eigenvalues[order[2]].max(0.0),
    ];
    let spread_ratio = if l[0] > 0.0 { l[1] / l[0] } else { 0.0 };
    if spread_ratio.is_nan() || spread_ratio < settings.min_spread_ratio {
        return Err(EstimationError::Collinear {
            spread_ratio,
            min_ratio: settings.min_spread_ratio,
        });
    }
    let v1: Vector3<f64> = eig.eigenvectors.column(order[0]).into_owned();
    let v2: Vector3<f64> = eig.eigenvectors.column(order[1]).into_owned();
    let mut n: Vector3<f64> = eig.eigenvectors.column(order[2]).into_owned();
    if n.dot(toward_W) < 0.0 {
        n = -n;
    }
    let n_unit = n.normalize();
    let residual_sum_sq: f64 = contacts_W
        .iter()
        .map(|c| {
            let r = (c - centroid).dot(&n_unit);
            r * r
        })
        .sum();
    let rms = (residual_sum_sq / kf).sqrt();
    let p_value = if k > 3 {
        let sigma = settings.contact_noise_sigma_m;
        let chi2 = residual_sum_sq / (sigma * sigma);
        // The upper tail is 1 at chi2 = 0 (an exact plane).
        statrs::function::gamma::checked_gamma_ur(0.5 * (kf - 3.0), 0.5 * chi2).unwrap_or(1.0)
    } else {
        1.0
    };
    let classification = if p_value < settings.nonplanar_false_alarm {
        Classification::NonPlanar {
            rms_residual_m: rms,
            p_value,
        }
    } else {
        Classification::Planar {
            rms_residual_m: rms,
            p_value,
        }
    };
    Ok(PlaneFit {
        normal_W: Unit::new_normalize(n),
        centroid_W: centroid,
        eigenvalues: l,
        in_plane_axes_W: [Unit::new_normalize(v1), Unit::new_normalize(v2)],
        contacts: k,
        residual_sum_sq_m2: residual_sum_sq,
        classification,
    })
}
