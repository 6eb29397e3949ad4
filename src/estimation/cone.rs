//! The friction cone a foothold carries, and the surface frame built from a normal.

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use serde::{Deserialize, Serialize};

use super::error::{EstimationError, Result, finite_vec, in_range, positive};

/// A deterministic surface frame `R_WS` (surface S in world W) whose z axis is `normal_W`.
///
/// The x axis is the world x axis projected onto the surface (or the world y axis
/// when the normal is within 45° of world x), so the tangent basis is a continuous
/// function of the normal on each of those two regions and the same normal always
/// gives the same frame.
pub fn surface_frame(normal_W: &Unit<Vector3<f64>>) -> Rotation3<f64> {
    let n = normal_W.into_inner();
    let seed = if n.x.abs() < std::f64::consts::FRAC_1_SQRT_2 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let t1 = (seed - n * n.dot(&seed)).normalize();
    let t2 = n.cross(&t1);
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[t1, t2, n]))
}

/// A Coulomb friction cone at a foothold, in the world frame.
///
/// A ground reaction force `f` (the force of the ground **on the robot**, N, world
/// frame) is inside the cone when `n·f >= 0` and `||f - (n·f) n|| <= mu (n·f)`.
///
/// `angle_error_bound_rad` (`delta`) bounds the angle between `normal` and the true
/// surface normal; [`FrictionCone::shrunk_mu`] gives the coefficient
/// `tan(atan(mu) - delta)` whose cone around the estimated normal lies inside every
/// true cone with a normal within `delta` and a coefficient `mu* >= mu`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrictionCone {
    normal_W: Unit<Vector3<f64>>,
    mu: f64,
    angle_error_bound_rad: f64,
}

impl FrictionCone {
    /// Largest friction coefficient accepted (a cone half-angle of about 89.4°).
    pub const MU_MAX: f64 = 100.0;

    /// Builds a cone from an outward surface normal (world frame, any non-zero length:
    /// it is normalised), a friction coefficient `mu` in `[0, MU_MAX]`, and an angle-error
    /// bound of the normal in `[0, pi/2)` rad.
    ///
    /// # Errors
    /// [`EstimationError::NonFinite`] for NaN or infinite input,
    /// [`EstimationError::OutOfRange`] for a zero normal, a negative or too large `mu`,
    /// or a bound outside `[0, pi/2)`.
    pub fn new(normal_W: Vector3<f64>, mu: f64, angle_error_bound_rad: f64) -> Result<Self> {
        finite_vec("cone normal", &normal_W)?;
        let norm = normal_W.norm();
        if norm <= 1e-12 {
            return Err(EstimationError::OutOfRange {
                what: "cone normal length",
                value: norm,
                allowed: "> 1e-12",
            });
        }
        in_range("mu", mu, 0.0, Self::MU_MAX, "[0, 100]")?;
        in_range(
            "angle_error_bound_rad",
            angle_error_bound_rad,
            0.0,
            std::f64::consts::FRAC_PI_2 - 1e-9,
            "[0, pi/2)",
        )?;
        Ok(Self {
            normal_W: Unit::new_normalize(normal_W),
            mu,
            angle_error_bound_rad,
        })
    }

    /// A cone known exactly (angle-error bound zero).
    ///
    /// # Errors
    /// As [`FrictionCone::new`].
    pub fn exact(normal_W: Vector3<f64>, mu: f64) -> Result<Self> {
        Self::new(normal_W, mu, 0.0)
    }

    /// Outward unit surface normal, world frame.
    pub fn normal(&self) -> &Unit<Vector3<f64>> {
        &self.normal_W
    }

    /// Friction coefficient (dimensionless).
    pub fn mu(&self) -> f64 {
        self.mu
    }

    /// Bound on the angle between this normal and the true one, rad.
    pub fn angle_error_bound(&self) -> f64 {
        self.angle_error_bound_rad
    }

    /// The surface frame `R_WS` of this cone (see [`surface_frame`]).
    pub fn frame(&self) -> Rotation3<f64> {
        surface_frame(&self.normal_W)
    }

    /// The shrunk coefficient `tan(atan(mu) - delta)`: a force inside the cone of this
    /// coefficient around [`Self::normal`] is inside every cone whose normal lies within
    /// `delta` of it and whose coefficient is at least `mu`.
    ///
    /// # Errors
    /// [`EstimationError::ConeTooUncertain`] when `delta >= atan(mu)`: no force but zero
    /// is then safe.
    pub fn shrunk_mu(&self) -> Result<f64> {
        let half_angle = self.mu.atan() - self.angle_error_bound_rad;
        if half_angle > 0.0 {
            Ok(half_angle.tan())
        } else {
            Err(EstimationError::ConeTooUncertain {
                mu: self.mu,
                delta_rad: self.angle_error_bound_rad,
            })
        }
    }

    /// The cone with the shrunk coefficient and a zero angle-error bound.
    ///
    /// # Errors
    /// As [`FrictionCone::shrunk_mu`].
    pub fn shrunk(&self) -> Result<Self> {
        Ok(Self {
            normal_W: self.normal_W,
            mu: self.shrunk_mu()?,
            angle_error_bound_rad: 0.0,
        })
    }

    /// Normal and tangential parts of a force `f_W` (N): `(n·f, ||f - (n·f) n||)`.
    pub fn split(&self, f_W: &Vector3<f64>) -> (f64, f64) {
        let f_n = self.normal_W.dot(f_W);
        let f_t = (f_W - self.normal_W.into_inner() * f_n).norm();
        (f_n, f_t)
    }

    /// Signed margin `mu (n·f) - ||f_t||` in newtons: positive strictly inside, zero on the
    /// boundary, negative outside. Note that a force pointing into the surface
    /// (`n·f < 0`) always has a negative margin.
    pub fn margin(&self, f_W: &Vector3<f64>) -> f64 {
        let (f_n, f_t) = self.split(f_W);
        self.mu * f_n - f_t
    }

    /// Whether `f_W` (N, world frame) lies inside the cone up to `tol_n` newtons
    /// (`margin >= -tol` and `n·f >= -tol`). A NaN force is never inside.
    pub fn is_inside(&self, f_W: &Vector3<f64>, tol_n: f64) -> bool {
        let (f_n, _) = self.split(f_W);
        let m = self.margin(f_W);
        m >= -tol_n && f_n >= -tol_n
    }

    /// Whether the cone around `other_normal` with coefficient `mu` could be the true one
    /// under this estimate: the angle between the normals is at most the bound.
    ///
    /// # Errors
    /// [`EstimationError::NonFinite`] or [`EstimationError::OutOfRange`] for a bad normal.
    pub fn covers_normal(&self, other_normal_W: &Vector3<f64>) -> Result<bool> {
        finite_vec("other normal", other_normal_W)?;
        positive("other normal length", other_normal_W.norm())?;
        let cos = self
            .normal_W
            .dot(&other_normal_W.normalize())
            .clamp(-1.0, 1.0);
        Ok(cos.acos() <= self.angle_error_bound_rad)
    }
}
