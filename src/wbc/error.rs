//! Typed errors of the robot model, the stance-force SOCP and the controller.

use clarabel::solver::SolverStatus;
use thiserror::Error;

use super::Leg;

/// Errors of [`crate::wbc`]: loading a robot model, solving for stance forces, and
/// running the controller.
///
/// Model errors name the URDF element (link or joint) at fault. Solver errors carry
/// the clarabel status. A failing operation leaves the object it was called on as it
/// was (the controller, which holds its last good command instead, says so in its
/// output).
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum WbcError {
    /// The URDF text could not be read or parsed.
    #[error("malformed URDF: {message}")]
    MalformedUrdf {
        /// What the parser reported.
        message: String,
    },
    /// The URDF's links and joints do not form one tree.
    #[error("URDF is not a tree: {reason}")]
    NotATree {
        /// What is wrong (e.g. two roots, a link with two parents).
        reason: String,
    },
    /// A link named by the description or by a joint is not in the URDF.
    #[error("link `{link}` not found in the URDF")]
    MissingLink {
        /// The link's name.
        link: String,
    },
    /// A foot link named by the description is not in the URDF.
    #[error("foot link `{link}` of leg {leg:?} not found in the URDF")]
    MissingFootLink {
        /// The leg whose foot is missing.
        leg: Leg,
        /// The foot link's name.
        link: String,
    },
    /// A joint named by the description is not in the URDF.
    #[error("joint `{joint}` of leg {leg:?} not found in the URDF")]
    MissingJoint {
        /// The leg the joint should belong to.
        leg: Leg,
        /// The joint's name.
        joint: String,
    },
    /// A joint between the base and a foot is neither revolute nor continuous.
    #[error("joint `{joint}` of leg {leg:?} is {joint_type}, a leg needs 3 revolute joints")]
    NotRevolute {
        /// The leg.
        leg: Leg,
        /// The joint's name.
        joint: String,
        /// The joint's URDF type.
        joint_type: String,
    },
    /// The movable joints between the base and a foot are not the 3 joints the
    /// description lists, in that order (base to foot).
    #[error(
        "leg {leg:?}: joints from base to foot `{foot_link}` are {found:?}, expected {expected:?}"
    )]
    NotThreeJointChain {
        /// The leg.
        leg: Leg,
        /// The foot link.
        foot_link: String,
        /// The joints the description lists, base to foot.
        expected: Vec<String>,
        /// The movable joints found on the path from the base to the foot, base to foot.
        found: Vec<String>,
    },
    /// A movable joint belongs to no leg: its links' mass would be ignored.
    #[error("movable joint `{joint}` belongs to no leg")]
    UnassignedJoint {
        /// The joint's name.
        joint: String,
    },
    /// The base link is not rigidly attached to the URDF's root link.
    #[error("base link `{base_link}` is not rigidly attached to the root link `{root_link}`")]
    BaseNotAtRoot {
        /// The base link named by the description.
        base_link: String,
        /// The URDF's root link.
        root_link: String,
    },
    /// A leg joint has no usable `<limit>` (zero effort or velocity, or `lower >= upper`
    /// for a revolute joint).
    #[error("joint `{joint}` has no usable limits: {reason}")]
    MissingLimits {
        /// The joint's name.
        joint: String,
        /// What is missing.
        reason: &'static str,
    },
    /// A joint's axis is zero or not finite.
    #[error("joint `{joint}` has an invalid axis")]
    InvalidAxis {
        /// The joint's name.
        joint: String,
    },
    /// A link's inertial element is not physically valid.
    #[error("link `{link}` has an invalid inertial: {reason}")]
    InvalidInertial {
        /// The link's name.
        link: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// A number in the URDF is NaN or infinite.
    #[error("non-finite number in URDF element `{element}`")]
    NonFiniteUrdf {
        /// The link or joint holding it.
        element: String,
    },
    /// A number given at run time is NaN or infinite.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Which input held it.
        what: &'static str,
    },
    /// A setting or argument is outside its allowed range.
    #[error("{what} = {value} is out of range ({allowed})")]
    OutOfRange {
        /// The setting or argument.
        what: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, in words.
        allowed: &'static str,
    },
    /// A stance foot's cone is too uncertain for the shrunk mode: its angle-error bound
    /// is not below the cone's half-angle, so only a zero force would be safe.
    #[error("leg {leg:?}: angle-error bound {delta_rad} rad is not below atan({mu})")]
    ConeTooUncertain {
        /// The leg.
        leg: Leg,
        /// The cone's friction coefficient.
        mu: f64,
        /// Its angle-error bound, rad.
        delta_rad: f64,
    },
    /// No stance foot was given, but a wrench was requested.
    #[error("no stance foot")]
    NoStanceFoot,
    /// The solver proved the problem infeasible (e.g. an exact wrench request that the
    /// cones and force bounds cannot produce). No force is returned.
    #[error("stance-force problem infeasible (solver status {status:?})")]
    Infeasible {
        /// clarabel's status.
        status: SolverStatus,
    },
    /// The solver stopped without a solution (iteration limit, numerical error, ...).
    #[error("stance-force solver failed (status {status:?})")]
    SolverFailed {
        /// clarabel's status.
        status: SolverStatus,
    },
    /// The solver reported success but the solution does not pass the post-check
    /// (wrench residual of an exact request, or a cone or bound violated).
    #[error(
        "stance-force solution rejected (status {status:?}): residual {residual:.3e}, violation {violation_rel:.3e}"
    )]
    InaccurateSolution {
        /// clarabel's status.
        status: SolverStatus,
        /// Relative wrench residual `||G f - w|| / max(||w||, 1)` (exact requests only, else 0).
        residual: f64,
        /// Largest cone or bound violation relative to `max(|f_i|, 1 N)`.
        violation_rel: f64,
    },
    /// clarabel refused the problem data at setup or update.
    #[error("solver setup failed: {message}")]
    SolverSetup {
        /// clarabel's message.
        message: String,
    },
}

/// Shorthand for results of this module.
pub type Result<T> = std::result::Result<T, WbcError>;

crate::validate::from_invalid!(WbcError);

/// Checks that `value` is finite and inside `[lo, hi]` (see [`crate::validate`]).
pub(crate) fn in_range(
    what: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<f64> {
    crate::validate::in_range(what, value, lo, hi, allowed)
}

/// Checks that every value is finite (see [`crate::validate`]).
pub(crate) fn finite_all<'a>(
    what: &'static str,
    values: impl IntoIterator<Item = &'a f64>,
) -> Result<()> {
    crate::validate::finite_all(what, values)
}
