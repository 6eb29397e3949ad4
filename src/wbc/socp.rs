//! The stance-force SOCP, solved with clarabel.
//!
//! Unknowns: the ground reaction forces `f = [f_LF; f_RF; f_LH; f_RH]` (N, world frame,
//! on the robot). With `r_i = p_i - p_Com` and `G = [I I I I; [r_1]x ... [r_4]x]` (6×12)
//! the problem is
//!
//! ```text
//! minimise   ½ ||G f - w||²_W + ½ eps ||f||²              (Tracking::LeastSquares)
//!   or       ½ eps ||f||²   subject to  G f = w           (Tracking::Exact)
//! subject to f_i in its friction cone:  ||f_i - (n_i·f_i) n_i|| <= mu_i n_i·f_i
//!            f_min <= n_i·f_i <= f_max                     (stance foot i)
//!            f_i = 0                                       (swing foot i)
//! ```
//!
//! where `w = w_des - w_ext` is the desired wrench about the COM minus that of the known
//! external forces. Each friction cone is one 3-dim second-order cone
//! `-[mu nᵀ; t1ᵀ; t2ᵀ] f_i + s = 0` (scalar first), with the tangents of the cone's
//! surface frame. [`FrictionModel::InscribedPyramid`] replaces it by the 4 faces
//! `|t_k·f| <= (mu/√2) n·f` (the pyramid whose edges touch the cone) for comparison.
//!
//! **Least squares, measured from its unconstrained optimum.** In
//! [`Tracking::LeastSquares`] the unknowns are `g_i`, foot i's force in its cone frame
//! `R_i = [t1 t2 n]`, measured from `f0`, the minimiser without cones or bounds:
//! `f_i = f0_i + R_i g_i`, with `f0 = Gᵀ (G Gᵀ + eps W⁻¹)⁻¹ w` (one 6×6 Cholesky solve).
//! The cost is then `½ gᵀ P g` with `P = (GR)ᵀ W (GR) + eps I` (dense 12×12) and no
//! linear term: the true cost less its value at `f0`, zero when nothing is active. This
//! keeps out the constant `½ wᵀ W w` (~1e5 for a standing robot) against which clarabel's
//! relative duality gap would stop with the internal (squeeze) forces, which only the
//! small `eps` term fixes, off by ~0.3 N; with it out they are right to well below
//! 1e-3 N (tested against the closed-form solution). In the cone frame each cone is
//! `||(g_t1, g_t2)|| <= mu g_n` and each bound acts on `g_n` alone (one entry of `A` per
//! row); `f0` moves to `b`. The KKT system is 32×32 (the former formulation with 6 slack
//! unknowns `y = W^½ (G f - w)` and 6 equality rows was 44×44 and took 1.12× the
//! instructions with the same numerics). [`Tracking::Exact`] of four feet keeps `f` in
//! world and the rows `G f = w`.
//!
//! **Exact tracking of three feet, in the internal forces.** Every `f` with `G f = w` is
//! `f0 + N z`: `f0 = Gᵀ (G Gᵀ)⁻¹ w` the least-norm solution (one 6×6 Cholesky solve) and
//! the columns of `N` the three squeezes along the stance's edges (`+u` on one foot, `-u`
//! on the other, `u` along the edge: no net force, no net torque), a basis of the null
//! space of `G` for three non-collinear contacts. The unknowns are the three `z`, the
//! cost `½ eps ||f||²` becomes `½ eps zᵀ NᵀN z` (`Nᵀ f0 = 0`, so no linear term), and the
//! equality rows are gone: an 18×18 KKT system instead of 30×30, quasi-definite, solved
//! with the least-squares numerics. On 256 seeded 3-foot requests (148 infeasible) it
//! takes 350 k instructions per solve against 920 k (0.38×), with the same verdict on
//! every one and forces within 3.3 mN. These are the haptic judge's problems
//! ([`crate::planning::HapticPlugin`]). Collinear contacts (`G` of rank 5) are decided
//! with the rows.
//!
//! **No solve when nothing is active.** Least squares measures its unknowns from the
//! unconstrained optimum `f0`, and the internal-force form (3-foot exact requests) from
//! the least-norm solution of `G f = w`: each the optimum without cones and bounds. When
//! `f0` lies inside every cone and bound it is also the optimum with them, and
//! [`StanceForceSolver::solve`] returns it as it is (`iterations` 0): exactly, where
//! clarabel would answer to its tolerance. A standing or walking stance rarely has an
//! active cone, so most control ticks and most of the haptic judge's requests are of that
//! kind; on the wbc bench's 64 random 4-foot problems (tilts to 0.5 rad, mu down to 0.2,
//! lateral forces to 60 N), 20.
//!
//! **One active cone in closed form (least squares).** When `f0` breaks a cone, the
//! commonest optimum has that cone alone active (on the wbc bench's 64 problems: 21 of
//! the 44 that `f0` does not answer, and 42 % of clarabel's iterations). With only cone
//! `k` active the optimum is the projection of foot `k`'s apex-shifted force
//! `c = R_kᵀ f0_k - apex_k e3` onto its cone in the metric `S⁻¹`, `S = (P⁻¹)_kk`, the
//! other feet following at no cost: a one-dimensional root for the cone's multiplier,
//! strictly decreasing on its bracket (derived at `TickValues::with_cone_active`). For
//! each cone `f0` breaks, most broken first, that optimum is computed; the first one
//! that keeps every other cone and every bound satisfies the whole problem's KKT
//! conditions (the other multipliers zero) and, the problem being convex, is its
//! optimum: the answer, with no clarabel solve (`iterations` and `solves` 0). Else
//! clarabel decides as below. On 600 seeded problems (the unit test
//! `fast_paths_give_the_bounded_optimum`) the closed form answered 138, each at a cost
//! no higher than clarabel's answer to 1e-12 relative; on the bench it took `cone_4_feet`
//! from 57.5 µs to 38.0 µs (clarabel's defaults: 118.4 µs to 65.3 µs), one run each,
//! idle.
//!
//! **Cones first, bounds when they bind (least squares).** The normal-force bounds
//! `f_min <= n·f <= f_max` are rarely active: `f_max` (1000 N) never for a robot of these
//! sizes, `f_min` when the wrench would unload a foot. When `f0` keeps them, the problem
//! is first solved with the cones alone (12 rows instead of 20 for four feet, a 24×24 KKT
//! system instead of 32×32, cone degree 4 instead of 12); a relaxation's optimum that
//! satisfies the dropped constraints is the optimum of the whole problem, so it is the
//! answer when it keeps the bounds (to [`StanceForceSettings::max_violation_rel`]), and
//! otherwise the bounded problem is solved too (`iterations` counts both). When `f0`
//! already breaks a bound, the bounded problem is solved directly. On the bench's
//! problems: 10.0 iterations per 4-foot problem instead of 11.5, 9.5 per 3-foot one
//! instead of 10.6, before the unsolved answers.
//!
//! **A loose relaxation, polished to the exact optimum** ([`SolverNumerics::polish`],
//! on by default). The relaxation needs clarabel only to find which cones are active:
//! it is solved to a duality gap of [`POLISH_TOL_GAP`] (1e-4 instead of 1e-8), and the
//! KKT conditions of the cones it finds active are then solved exactly, by Newton's
//! method on their multipliers (`TickValues::polish`), and verified (every multiplier
//! positive, every other cone kept); a relaxation whose loose optimum breaks a bound
//! goes straight to the bounded problem (solved to `tol_gap`, which alone always gives
//! the right answer), and one whose polish is not verified is solved again to
//! `tol_gap`. On the bench's 64 four-foot problems: 3.08 interior-point iterations per
//! problem against 4.30 without the polish, every polish verified; on the unit test's
//! 600 problems every polished answer costs at most 1.1e-9 relative above clarabel's
//! answer to the bounded problem at `tol_gap` (which meets its cones only to its
//! feasibility tolerance).
//!
//! **Set up once.** Per tracking mode, five clarabel solvers are built in
//! [`StanceForceSolver::new`], with presolve and verbose off and a fixed sparsity
//! pattern each: one with unknowns for all four feet and one for each 3-foot stance (9
//! unknowns, a 24×24 KKT system in least squares; 653 k instructions per solve against
//! 872 k for a 3-foot problem in the 4-foot pattern; 3 internal-force unknowns in exact
//! tracking). The 4-foot one also serves 2- and
//! 1-foot stances: a swing foot keeps its rows, its columns of `G` are zero and its bounds
//! are `0 <= n·f <= 1 N`, so its optimum is exactly zero, and zero is what is reported.
//! Each [`StanceForceSolver::solve`] picks the variant of its stance and only rewrites
//! the values of `P`, `A` and `b`.

use arrayvec::ArrayVec;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};

use super::Leg;
use super::csc::{CscLayout, Emitter};
use super::error::{Result, WbcError, finite_all, in_range};
use crate::estimation::FrictionCone;

/// Which friction coefficient the SOCP uses for a cone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum ConeMode {
    /// The cone's coefficient as it is.
    Nominal,
    /// The shrunk coefficient `tan(atan(mu) - delta)` of [`FrictionCone::shrunk_mu`]:
    /// the force is then inside every cone whose normal is within the cone's angle-error
    /// bound `delta` of the estimate and whose coefficient is at least `mu`.
    #[default]
    Shrunk,
}

/// How friction is modelled in the SOCP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum FrictionModel {
    /// The exact (round) Coulomb cone, one second-order cone per foot.
    #[default]
    Cone,
    /// The 4-sided pyramid inscribed in the cone (linear constraints), the model of the
    /// open-source controllers; for comparison.
    InscribedPyramid,
}

/// How the desired wrench is tracked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Tracking {
    /// Weighted least squares: the closest wrench the cones allow.
    #[default]
    LeastSquares,
    /// A hard request `G f = w`: a wrench the cones and bounds cannot produce is
    /// reported as [`WbcError::Infeasible`].
    Exact,
}

/// Settings of the stance-force SOCP. Build with `Default` and change fields;
/// [`StanceForceSettings::validate`] (called by [`StanceForceSolver::new`]) rejects bad
/// values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StanceForceSettings {
    /// Diagonal of the wrench weight `W`: 3 force rows (1/N²) then 3 torque rows about
    /// the COM (1/(N·m)²). Default `[10, 10, 10, 100, 100, 100]`.
    pub wrench_weights: [f64; 6],
    /// Regularisation `eps` of `½ eps ||f||²`, 1/N²; it picks the smallest internal
    /// (squeeze) forces among those giving the same wrench. Default `1e-6`.
    pub regularization: f64,
    /// Smallest normal force of a stance foot, N. Default 1.
    pub min_normal_force_n: f64,
    /// Largest normal force of a stance foot, N. Default 1000.
    pub max_normal_force_n: f64,
    /// Nominal or shrunk friction coefficients. Default [`ConeMode::Shrunk`].
    pub cone_mode: ConeMode,
    /// Cone or inscribed pyramid. Default [`FrictionModel::Cone`].
    pub friction_model: FrictionModel,
    /// clarabel's absolute and relative duality-gap tolerance (dimensionless). Default
    /// 1e-8: with the unknowns measured from the unconstrained optimum and the default
    /// `regularization`, squeeze forces
    /// come out right to ~1e-5 N; 1e-9 and below make clarabel stall
    /// (`InsufficientProgress`) on some problems with active bounds.
    pub tol_gap: f64,
    /// clarabel's feasibility tolerance (dimensionless). Default 1e-9.
    pub tol_feas: f64,
    /// clarabel's iteration limit. Default 50.
    pub max_iterations: u32,
    /// Post-check: largest accepted cone or bound violation of the solver's forces,
    /// relative to `max(|f_i|, 1 N)`; violations up to this are projected away (the
    /// returned forces are inside their cones and bounds), larger ones are an error.
    /// Default 1e-6.
    pub max_violation_rel: f64,
    /// Post-check of [`Tracking::Exact`]: largest accepted `||G f - w|| / max(||w||, 1)`.
    /// Default 1e-6.
    pub exact_residual_rel: f64,
    /// clarabel's numerical safeguards (equilibration, regularisation, iterative
    /// refinement) of the least-squares problems and of the probe-cap SOCP
    /// ([`super::ProbeCapSolver`]). Default [`SolverNumerics::tuned`].
    pub numerics: SolverNumerics,
    /// The same for the [`Tracking::Exact`] problems with the rows `G f = w` (four feet,
    /// or three collinear ones; three feet are solved in their internal forces, without
    /// equality rows, with `numerics`). Default
    /// [`SolverNumerics::exact_tracking`]: their equality rows `G f = w` put a zero block
    /// in the KKT matrix, which is then not quasi-definite, and without static
    /// regularisation clarabel stalled (`InsufficientProgress`) on a feasible 3-foot
    /// request of the zero-slip proptests.
    pub exact_numerics: SolverNumerics,
    /// Every stance cone's half-angle is narrowed by this, rad, after the cone mode:
    /// the coefficient used is `tan(max(atan(mu) - margin, atan(mu)/2))`. Room for the
    /// error between the commanded and the produced contact force. Default 0 here (a bare
    /// SOCP uses its cones to their edge); [`super::ControllerSettings::default`] sets
    /// 0.03, the margin the haptic plugin's judge keeps
    /// ([`crate::planning::HapticPluginSettings::friction_margin_rad`]), so that every
    /// stance the judge accepted stays feasible for the controller. In `[0, 0.5]`.
    pub friction_margin_rad: f64,
    /// The largest error between the commanded and the produced contact force of a stance
    /// foot, N: every force is kept this far inside its (narrowed) cone, so that any force
    /// within this distance of the command is inside the cone too. Unlike
    /// `friction_margin_rad`, which leaves room proportional to the force, this room is
    /// absolute: it is what keeps a lightly loaded foot from slipping. For a cone of
    /// half-angle `α = atan(mu)` the set of such forces is the cone with its apex moved
    /// along the normal by `force_error_n / sin α` ([`apex_offset`]); that is also the
    /// smallest normal force the foot can carry. In [`Tracking::LeastSquares`] the apex
    /// is at first at most the foot's share of the wrench without cones (`n·f0`, the
    /// unconstrained optimum), so that a lightly loaded foot gets the room its share
    /// allows and no normal force the wrench does not ask for; a foot that the cones then
    /// load beyond that share gets the room its solved normal force affords, and the
    /// problem is solved again (so every foot solved to at least the full apex has the
    /// full room); [`Tracking::Exact`] (the haptic judge,
    /// the probe cap) keeps the full room, so the stances it accepts have it. Default 0 here;
    /// [`super::ControllerSettings::default`] and the haptic judge use
    /// [`DEFAULT_FORCE_ERROR_N`]. In `[0, 1e4]` N.
    pub force_error_n: f64,
}

/// The tracking error between the commanded and the produced contact force of a stance
/// foot that the controller's and the haptic judge's cones leave room for by default, N.
///
/// Measured in the simulator (`rapier`, 1 kHz): over 1.5 m wedge walks (seed 0) of the
/// crate's robot (343 N) and of the compact one (135 N), the tangential part of the
/// produced minus the commanded force of every stance foot that did not slip, among
/// the feet commanded below 20 N (the ones the error can push out of their cones). Its
/// 99th percentile was 0.85–1.0 N and its 99.9th 1.3–1.7 N for both robots, with the
/// default sensor noise and with none (the error comes from the robot's own dynamics,
/// swing legs and trunk accelerations, not from the noise; with noise ×3 the crate's
/// robot gave 1.6 N and 2.7 N). 1.5 N covers the 99.9th percentile at the default noise.
/// Without the room, the compact robot's stance feet carrying 2–9 N slipped 1–11 mm.
pub const DEFAULT_FORCE_ERROR_N: f64 = 1.5;

/// The most extra solves of a least-squares stance problem that raise a loaded foot's
/// force-error room to what its solved normal force affords
/// ([`StanceForceSolver::solve`]).
const ROOM_PASSES: usize = 3;

/// The shift of a cone's apex along its normal that keeps every force of the shifted
/// cone `force_error_n` inside the original one, N: `e √(1 + k²) / k` for the slope `k`
/// of the constraint's faces (`mu` for the round cone, `mu / √2` for the inscribed
/// pyramid's), the distance from a point on the axis to a face being `k f_n / √(1 + k²)`.
/// Capped at `max_n / 2` so that the normal-force bounds keep room (a nearly frictionless
/// cone cannot be made safe against a tangential error at any normal force); zero for
/// `force_error_n = 0`.
pub fn apex_offset(model: FrictionModel, mu: f64, force_error_n: f64, max_n: f64) -> f64 {
    if force_error_n <= 0.0 {
        return 0.0;
    }
    let k = match model {
        FrictionModel::Cone => mu,
        FrictionModel::InscribedPyramid => mu * std::f64::consts::FRAC_1_SQRT_2,
    };
    if k <= 0.0 {
        return 0.5 * max_n;
    }
    (force_error_n * (1.0 + k * k).sqrt() / k).min(0.5 * max_n)
}

/// clarabel's numerical safeguards for the controller's SOCPs.
///
/// Default of the least-squares and probe-cap problems ([`SolverNumerics::tuned`]): static
/// regularisation, equilibration and iterative refinement off, dynamic regularisation on.
/// The exact-wrench problems keep static regularisation and refinement
/// ([`SolverNumerics::exact_tracking`]). Why, for these tiny, well-scaled problems:
/// - **Static regularisation** adds `1e-8` to the KKT diagonal, against a cost curvature of
///   `eps = 1e-6` (the regularisation) in the directions of the squeeze forces: 1 % of
///   it, which iterative refinement then has to undo (~3 extra KKT solves per solve,
///   measured), and with the dense `P` of the least-squares problem clarabel stops with
///   `InsufficientProgress` on 14 of the 64 bench problems. Without it the factorisation is
///   exact: `P` is positive definite (`eps > 0`) and the cone blocks negative definite, so
///   the quasi-definite LDLᵀ exists. That argument fails for [`Tracking::Exact`], whose
///   equality rows `G f = w` put a zero block on the diagonal: there static regularisation
///   (and refinement to undo it) stays on.
/// - **Iterative refinement** then has nothing left to correct.
/// - **Equilibration**: the data are already scaled in N and m; it cost 1.6 more
///   iterations per solve (11.5 without, 13.1 with).
/// - **Polish** ([`SolverNumerics::polish`]): the least-squares relaxation is solved to
///   a gap of [`POLISH_TOL_GAP`] and its exact optimum computed from the active cones it
///   finds (see the module docs); 3.08 instead of 4.30 iterations per problem on the
///   bench's 4-foot problems.
///
/// Measured by instruction count (valgrind, deterministic) on the 64 seeded 4-foot
/// least-squares problems of the wbc bench: these numerics 947 k instructions per solve
/// (11.5 iterations); clarabel's defaults on the same formulation 1660 k (0.57×, and 14
/// stalls), on the former slack formulation 1851 k (0.51×). The optimum is the same:
/// the cost of every solution is within 2e-9 of the former formulation's (and up to 1e-6
/// below it). `cargo bench --bench wbc` compares `stance_socp/cone_4_feet` with
/// `cone_4_feet_clarabel_defaults` ([`SolverNumerics::clarabel_defaults`]) in one run;
/// `HF_BENCH_NUMERICS=e,i,s,d,p` adds a run of another combination (of `numerics`; the
/// bench's problems are least squares).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SolverNumerics {
    /// Ruiz equilibration of the problem data (clarabel's `equilibrate_enable`).
    /// Default false.
    pub equilibrate: bool,
    /// Iterative refinement of each KKT solve (`iterative_refinement_enable`).
    /// Default false.
    pub iterative_refinement: bool,
    /// Static regularisation of the KKT matrix (`static_regularization_enable`).
    /// Default false.
    pub static_regularization: bool,
    /// Dynamic regularisation of small pivots (`dynamic_regularization_enable`).
    /// Default true.
    pub dynamic_regularization: bool,
    /// Least squares only: solve the cones-only relaxation loosely (duality gap
    /// [`POLISH_TOL_GAP`], feasibility [`POLISH_TOL_FEAS`]) and then the KKT conditions
    /// of the cones it finds active exactly (Newton on their multipliers, see
    /// [`StanceForceSolver::solve`]); the answer is taken only when those conditions
    /// are verified (every multiplier positive, every other cone kept), else the
    /// relaxation is solved again to `tol_gap`. The answer is then the exact optimum,
    /// not one within the solver's tolerance. Default true in [`SolverNumerics::tuned`],
    /// false elsewhere.
    pub polish: bool,
}

impl Default for SolverNumerics {
    fn default() -> Self {
        Self::tuned()
    }
}

impl SolverNumerics {
    /// The crate's default: exact factorisation (no static regularisation), no
    /// refinement, no equilibration, dynamic regularisation on, the cones-only
    /// relaxation solved loosely and polished (see the type's docs).
    pub fn tuned() -> Self {
        Self {
            equilibrate: false,
            iterative_refinement: false,
            static_regularization: false,
            dynamic_regularization: true,
            polish: true,
        }
    }

    /// The default of [`StanceForceSettings::exact_numerics`]: static regularisation and
    /// iterative refinement on (the zero block of the equality rows needs them),
    /// equilibration off.
    pub fn exact_tracking() -> Self {
        Self {
            equilibrate: false,
            iterative_refinement: true,
            static_regularization: true,
            dynamic_regularization: true,
            polish: false,
        }
    }

    /// clarabel's own defaults (every safeguard on): the baseline of the benches.
    pub fn clarabel_defaults() -> Self {
        Self {
            equilibrate: true,
            iterative_refinement: true,
            static_regularization: true,
            dynamic_regularization: true,
            polish: false,
        }
    }
}

impl Default for StanceForceSettings {
    fn default() -> Self {
        Self {
            wrench_weights: [10.0, 10.0, 10.0, 100.0, 100.0, 100.0],
            regularization: 1e-6,
            min_normal_force_n: 1.0,
            max_normal_force_n: 1000.0,
            cone_mode: ConeMode::Shrunk,
            friction_model: FrictionModel::Cone,
            tol_gap: 1e-8,
            tol_feas: 1e-9,
            max_iterations: 50,
            max_violation_rel: 1e-6,
            exact_residual_rel: 1e-6,
            numerics: SolverNumerics::default(),
            exact_numerics: SolverNumerics::exact_tracking(),
            friction_margin_rad: 0.0,
            force_error_n: 0.0,
        }
    }
}

impl StanceForceSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`WbcError::NonFinite`] or [`WbcError::OutOfRange`] naming the field.
    pub fn validate(&self) -> Result<()> {
        for &w in &self.wrench_weights {
            in_range("wrench_weights", w, 1e-12, 1e12, "[1e-12, 1e12]")?;
        }
        in_range(
            "regularization",
            self.regularization,
            1e-12,
            1e6,
            "[1e-12, 1e6]",
        )?;
        in_range(
            "min_normal_force_n",
            self.min_normal_force_n,
            0.0,
            1e6,
            "[0, 1e6] N",
        )?;
        in_range(
            "max_normal_force_n",
            self.max_normal_force_n,
            self.min_normal_force_n.max(1e-6),
            1e7,
            "(max(min_normal_force_n, 0), 1e7] N",
        )?;
        in_range("tol_gap", self.tol_gap, 1e-14, 1e-3, "[1e-14, 1e-3]")?;
        in_range("tol_feas", self.tol_feas, 1e-14, 1e-3, "[1e-14, 1e-3]")?;
        in_range(
            "max_iterations",
            f64::from(self.max_iterations),
            1.0,
            1e4,
            "[1, 10000]",
        )?;
        in_range(
            "max_violation_rel",
            self.max_violation_rel,
            0.0,
            1.0,
            "[0, 1]",
        )?;
        in_range(
            "exact_residual_rel",
            self.exact_residual_rel,
            0.0,
            1.0,
            "[0, 1]",
        )?;
        in_range(
            "friction_margin_rad",
            self.friction_margin_rad,
            0.0,
            0.5,
            "[0, 0.5] rad",
        )?;
        in_range("force_error_n", self.force_error_n, 0.0, 1e4, "[0, 1e4] N")?;
        Ok(())
    }
}

/// A stance foot: where it is and the friction cone of its foothold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceContact {
    /// Contact point in world, m.
    pub p_WF: Vector3<f64>,
    /// The foothold's cone (normal in world).
    pub cone: FrictionCone,
}

/// A known force on the robot (e.g. the ground's reaction to a probing foot).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExternalForce {
    /// Where it acts, world, m.
    pub p_W: Vector3<f64>,
    /// The force on the robot, world, N.
    pub f_W: Vector3<f64>,
}

/// One tick's stance-force problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceProblem<'a> {
    /// The stance feet, indexed by [`Leg::index`]; `None` for a swing foot.
    pub contacts: [Option<StanceContact>; 4],
    /// Centre of mass, world, m (the moment point of the wrench).
    pub p_WCom: Vector3<f64>,
    /// Desired total wrench on the robot from the ground and the known external forces,
    /// about the COM, world frame: `[force (N); torque (N·m)]`.
    pub wrench_des: Vector6<f64>,
    /// Known external forces on the robot (their wrench is subtracted from the request).
    pub external: &'a [ExternalForce],
    /// Least squares or a hard request.
    pub tracking: Tracking,
}

/// The solution of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceForces {
    /// Ground reaction force on the robot at each foot, world, N (exactly zero for a
    /// swing foot).
    pub f_W: [Vector3<f64>; 4],
    /// The friction coefficient used for each stance foot (nominal or shrunk; 0 for swing).
    pub mu_used: [f64; 4],
    /// `G f + w_ext - w_des`: what the forces miss of the request, `[N; N·m]`.
    pub wrench_residual: Vector6<f64>,
    /// clarabel's status (`Solved` or `AlmostSolved`).
    pub status: SolverStatus,
    /// Interior-point iterations (0 when no clarabel solve was needed: the unconstrained
    /// optimum, or a 3-foot exact request's least-norm solution, inside the cones and
    /// bounds, or a least-squares optimum with one active cone, solved in closed form).
    pub iterations: u32,
    /// clarabel solves made for this answer: 0 when no solve was needed (the cases of
    /// `iterations` 0), else 1 to 3: the cones-only relaxation solved loosely and
    /// polished ([`SolverNumerics::polish`]), solved again to the full tolerance when
    /// the polish is not verified, and the bounded problem when the relaxation's optimum
    /// breaks a bound; plus any solve again that raised a loaded foot's force-error room
    /// ([`StanceForceSettings::force_error_n`]).
    pub solves: u32,
}

impl StanceForces {
    /// The force of `leg`, N.
    pub fn force(&self, leg: Leg) -> &Vector3<f64> {
        &self.f_W[leg.index()]
    }
}

/// Rows: for [`Tracking::Exact`] the 6 equality rows `G f = w` first; then the bounds
/// (2 per foot), then the pyramid faces (4 per foot, pyramid model only) or the
/// second-order cones (3 per foot, cone model only).
const EQ_ROWS: usize = 6;
/// Upper normal-force bound of a swing foot's (decoupled) rows, N.
const SWING_MAX_NORMAL_FORCE_N: f64 = 1.0;

/// How a problem's unknowns are laid out (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Form {
    /// [`Tracking::LeastSquares`]: cone-frame forces `g` measured from the unconstrained
    /// optimum `f0`.
    LeastSquares,
    /// [`Tracking::Exact`] with world forces `f` and the rows `G f = w`.
    ExactRows,
    /// [`Tracking::Exact`] of a 3-foot stance in its internal forces: `f = f0 + N z`
    /// with `f0` the least-norm solution of `G f = w` and the columns of `N` the three
    /// squeezes along the stance's edges (a basis of the null space of `G`).
    ExactInternal,
}

/// Number of equality rows of a form.
fn eq_rows(form: Form) -> usize {
    match form {
        Form::ExactRows => EQ_ROWS,
        Form::LeastSquares | Form::ExactInternal => 0,
    }
}

/// The internal-force modes of a 3-foot stance: mode `m` squeezes the pair
/// `INTERNAL_PAIRS[m]` (positions in the problem's foot order) along the line between
/// the two contacts: `+u` on the first foot, `-u` on the second, `u` the unit vector from
/// the first contact to the second. Net force and torque are zero for any contact
/// points, and for three non-collinear contacts the three modes span the null space of
/// `G` (9 unknowns, rank 6).
const INTERNAL_PAIRS: [(usize, usize); 3] = [(0, 1), (0, 2), (1, 2)];

/// Per foot of a 3-foot stance (position in the problem's foot order), the modes that
/// act on it and their signs (from [`INTERNAL_PAIRS`]).
const INCIDENCE: [[(usize, f64); 2]; 3] = [
    [(0, 1.0), (1, 1.0)],
    [(0, -1.0), (2, 1.0)],
    [(1, -1.0), (2, -1.0)],
];

/// Most safeguarded Newton steps for the multiplier of the one-active-cone closed form
/// ([`TickValues::with_cone_active`]); it converges in well under 100 from `λ = 0`
/// (bisection alone would halve the bracket to rounding in about 60).
const ONE_CONE_ROOT_STEPS: usize = 100;

/// clarabel's duality-gap tolerance of the loose solve that [`SolverNumerics::polish`]
/// polishes (absolute and relative). Measured on the wbc bench's 64 four-foot problems:
/// 2.94 interior-point iterations per problem at 1e-4, 3.31 at 1e-5, 3.64 at 1e-6,
/// against 4.30 at the default 1e-8; the polish only needs the active set.
pub const POLISH_TOL_GAP: f64 = 1e-4;
/// clarabel's feasibility tolerance of the loose solve ([`POLISH_TOL_GAP`]).
pub const POLISH_TOL_FEAS: f64 = 1e-6;
/// A cone counts as active in the loose solve when its slack's distance to the cone's
/// surface is at most this fraction of its normal part ([`SolverNumerics::polish`]); a
/// wrong guess is mended by the polish's rounds or rejected by its verification.
const POLISH_ACTIVE_REL: f64 = 1e-2;
/// Most add-or-drop rounds of the polish's active set.
const POLISH_ROUNDS: usize = 4;
/// Most Newton steps for the active cones' multipliers (quadratic convergence from
/// the loose solve's multipliers takes a handful).
const POLISH_NEWTON_STEPS: usize = 30;
/// An active cone's `v_jᵀ D_j v_j` counts as zero below this fraction of `|v_j|²`
/// (the force then lies on the cone's surface to about half of it, relative).
const POLISH_RESIDUAL_REL: f64 = 1e-9;

/// What [`TickValues::polish`] found.
enum Polish {
    /// The relaxation's exact optimum, which keeps every bound: the answer (per foot,
    /// world, N).
    Optimal([Vector3<f64>; 4]),
    /// The relaxation's exact optimum breaks a bound: the bounded problem decides.
    BreaksBounds,
    /// Not verified: the relaxation is solved again to the full tolerance.
    Failed,
}

/// Shortest edge, m, of a 3-foot stance solved in its internal forces; a shorter one
/// (two contacts at one point) is solved with the rows `G f = w` instead.
const MIN_INTERNAL_EDGE_M: f64 = 1e-6;

/// Smallest sine of the angle between two edges of a 3-foot stance solved in its
/// internal forces. Below it the contacts are (nearly) collinear: `G` loses rank (the
/// null space grows to 4 dimensions, which the three squeezes, then parallel, do not
/// span) or is badly conditioned, and the rows `G f = w` decide instead. 1e-3 (0.06°)
/// is far below any stance a robot stands on (the haptic judge rejects support
/// triangles thinner than its COM margin long before).
const MIN_INTERNAL_SINE: f64 = 1e-3;

/// Largest relative residual `||G f0 - w|| / max(||w||, 1)` of the least-norm solution
/// for [`Form::ExactInternal`]: a larger one means `G` has lost rank (collinear
/// contacts), and the rows `G f = w` decide instead.
const MAX_LEAST_NORM_RESIDUAL_REL: f64 = 1e-10;

/// The values of one tick, in the solver's terms.
#[derive(Debug, Clone, Copy)]
struct TickValues {
    /// Per foot: normal, tangents, coefficient, `r = p - p_Com`, stance flag.
    n: [Vector3<f64>; 4],
    t1: [Vector3<f64>; 4],
    t2: [Vector3<f64>; 4],
    mu: [f64; 4],
    /// Per foot: the apex offset along the normal that keeps the force error's room, N
    /// ([`apex_offset`]; zero for a swing foot).
    apex: [f64; 4],
    r: [Vector3<f64>; 4],
    stance: [bool; 4],
    /// Per foot: the upper bound of its normal force, N (the settings' `max_normal_force_n`
    /// or the leg's cap, [`StanceForceSolver::set_leg_max_normal_force`]).
    hi: [f64; 4],
    /// The wrench the ground forces must produce, `w_des - w_ext`.
    w: Vector6<f64>,
    /// The point the unknowns are measured from (N, per foot): the unconstrained
    /// least-squares optimum in [`Form::LeastSquares`], the least-norm solution of
    /// `G f = w` in [`Form::ExactInternal`], zero in [`Form::ExactRows`].
    f0: [Vector3<f64>; 4],
    /// The unit vectors of the internal-force modes ([`INTERNAL_PAIRS`]), world, in
    /// [`Form::ExactInternal`].
    modes: [Vector3<f64>; 3],
}

impl TickValues {
    fn nominal() -> Self {
        let r = [
            Vector3::new(0.3, 0.2, -0.45),
            Vector3::new(0.3, -0.2, -0.45),
            Vector3::new(-0.3, 0.2, -0.45),
            Vector3::new(-0.3, -0.2, -0.45),
        ];
        Self {
            n: [Vector3::z(); 4],
            t1: [Vector3::x(); 4],
            t2: [Vector3::y(); 4],
            mu: [0.7; 4],
            apex: [0.0; 4],
            r,
            stance: [true; 4],
            hi: [1000.0; 4],
            w: Vector6::new(0.0, 0.0, 350.0, 0.0, 0.0, 0.0),
            f0: [Vector3::new(0.0, 0.0, 87.5); 4],
            modes: [Vector3::zeros(); 3],
        }
    }

    /// Sets `f0` to the minimiser of `½ ||G f - w||²_W + ½ eps ||f||²` without cones or
    /// bounds: `f0 = Gᵀ (G Gᵀ + eps W⁻¹)⁻¹ w` (push-through identity; the 6×6 matrix is
    /// positive definite for any stance, so its Cholesky factor exists).
    ///
    /// # Errors
    /// [`WbcError::SolverSetup`] if the factorisation fails (it cannot for finite data).
    fn set_unconstrained_optimum(&mut self, weights: &[f64; 6], eps: f64) -> Result<()> {
        self.f0 = self
            .least_norm(Some((weights, eps)))
            .ok_or_else(|| WbcError::SolverSetup {
                message: "internal: G Gᵀ + eps W⁻¹ is not positive definite".to_string(),
            })?;
        Ok(())
    }

    /// `Gᵀ (G Gᵀ + eps W⁻¹)⁻¹ w` over the stance feet (`reg = Some((W, eps))`), or the
    /// least-norm solution `Gᵀ (G Gᵀ)⁻¹ w` of `G f = w` (`reg = None`); `None` when the
    /// 6×6 matrix has no Cholesky factor (without `eps`: `G` not of full rank).
    fn least_norm(&self, reg: Option<(&[f64; 6], f64)>) -> Option<[Vector3<f64>; 4]> {
        let mut m = nalgebra::Matrix6::<f64>::zeros();
        for i in (0..4).filter(|&i| self.stance[i]) {
            let rx = self.r[i].cross_matrix();
            let mut gi = nalgebra::Matrix6x3::<f64>::zeros();
            gi.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&nalgebra::Matrix3::identity());
            gi.fixed_view_mut::<3, 3>(3, 0).copy_from(&rx);
            m += gi * gi.transpose();
        }
        if let Some((weights, eps)) = reg {
            for k in 0..6 {
                m[(k, k)] += eps / weights[k];
            }
        }
        let lambda = m.cholesky()?.solve(&self.w);
        let (lf, lt) = (
            lambda.fixed_rows::<3>(0).into_owned(),
            lambda.fixed_rows::<3>(3).into_owned(),
        );
        // [r]xᵀ λ_τ = λ_τ × r.
        Some(std::array::from_fn(|i| {
            if self.stance[i] {
                lf + lt.cross(&self.r[i])
            } else {
                Vector3::zeros()
            }
        }))
    }

    /// Prepares [`Form::ExactInternal`] for the 3-foot stance `feet` (in the problem's
    /// column order): the least-norm `f0` and the modes' unit vectors. `false` (nothing
    /// usable set) when the contacts are (nearly) collinear or two coincide: then `G`
    /// has lost rank and the rows `G f = w` must decide.
    fn set_internal(&mut self, feet: &[usize]) -> bool {
        for (m, &(a, b)) in INTERNAL_PAIRS.iter().enumerate() {
            let (Some(&ia), Some(&ib)) = (feet.get(a), feet.get(b)) else {
                return false;
            };
            let d = self.r[ib] - self.r[ia];
            let len = d.norm();
            if len.is_nan() || len <= MIN_INTERNAL_EDGE_M {
                return false;
            }
            self.modes[m] = d / len;
        }
        let sine = self.modes[0].cross(&self.modes[1]).norm();
        if sine.is_nan() || sine < MIN_INTERNAL_SINE {
            return false;
        }
        let Some(f0) = self.least_norm(None) else {
            return false;
        };
        let rel = (self.wrench_of(&f0) - self.w).norm() / self.w.norm().max(1.0);
        if rel.is_nan() || rel > MAX_LEAST_NORM_RESIDUAL_REL {
            return false;
        }
        self.f0 = f0;
        true
    }

    /// The wrench about the COM of the stance feet's forces `f`, `[N; N·m]`.
    fn wrench_of(&self, f: &[Vector3<f64>; 4]) -> Vector6<f64> {
        (0..4)
            .filter(|&i| self.stance[i])
            .fold(Vector6::zeros(), |mut w, i| {
                w.fixed_rows_mut::<3>(0).add_assign(&f[i]);
                w.fixed_rows_mut::<3>(3).add_assign(&self.r[i].cross(&f[i]));
                w
            })
    }

    /// `f0` as the answer, without a solve (`iterations` 0, status `Solved`): for a
    /// problem whose `f0` is the optimum ([`Self::f0_is_feasible`]).
    fn unsolved_answer(&self) -> StanceForces {
        StanceForces {
            f_W: self.f0,
            mu_used: self.mu,
            wrench_residual: self.wrench_of(&self.f0) - self.w,
            status: SolverStatus::Solved,
            iterations: 0,
            solves: 0,
        }
    }

    /// Whether every stance foot's normal force of `f0` lies inside its bounds.
    fn f0_within_bounds(&self, settings: &StanceForceSettings) -> bool {
        (0..4).filter(|&i| self.stance[i]).all(|i| {
            bound_violation(
                settings.min_normal_force_n,
                self.hi[i],
                self.n[i].dot(&self.f0[i]),
            ) <= 0.0
        })
    }

    /// Whether `f0` lies inside every stance foot's cone (or pyramid) and normal-force
    /// bounds, and is zero on every swing foot.
    fn f0_is_feasible(&self, settings: &StanceForceSettings) -> bool {
        (0..4).all(|i| {
            let f = self.f0[i];
            if !self.stance[i] {
                return f == Vector3::zeros();
            }
            let f_n = self.n[i].dot(&f);
            let bounds = f_n >= settings.min_normal_force_n && f_n <= self.hi[i];
            bounds
                && self.inside_cone(settings, i, &f, self.apex[i])
                && f.iter().all(|c| c.is_finite())
        })
    }

    /// Whether stance foot `i`'s force `f` lies inside its cone (or pyramid) with its apex
    /// moved along the normal by `apex`, N.
    fn inside_cone(
        &self,
        settings: &StanceForceSettings,
        i: usize,
        f: &Vector3<f64>,
        apex: f64,
    ) -> bool {
        let f_n = self.n[i].dot(f);
        let f_a = f_n - apex;
        match settings.friction_model {
            FrictionModel::Cone => (f - self.n[i] * f_n).norm() <= self.mu[i] * f_a,
            FrictionModel::InscribedPyramid => {
                let k = self.mu[i] * std::f64::consts::FRAC_1_SQRT_2 * f_a;
                self.t1[i].dot(f).abs() <= k && self.t2[i].dot(f).abs() <= k
            }
        }
    }

    /// The Hessian `P = (GR)ᵀ W (GR) + eps I` of the least-squares cost in the cone-frame
    /// unknowns `g` of all four feet (12×12; a swing foot's block is `eps I` and couples
    /// to nothing): the same values [`emit_P`] gives clarabel.
    fn least_squares_hessian(
        &self,
        settings: &StanceForceSettings,
    ) -> nalgebra::SMatrix<f64, 12, 12> {
        let frames = frames(self);
        let mut j = nalgebra::SMatrix::<f64, 6, 12>::zeros();
        for i in (0..4).filter(|&i| self.stance[i]) {
            j.fixed_view_mut::<3, 3>(0, 3 * i).copy_from(&frames[i]);
            j.fixed_view_mut::<3, 3>(3, 3 * i)
                .copy_from(&(self.r[i].cross_matrix() * frames[i]));
        }
        let w = nalgebra::SVector::<f64, 6>::from_row_slice(&settings.wrench_weights);
        let mut wj = j;
        for (row, &wk) in w.iter().enumerate() {
            wj.row_mut(row).scale_mut(wk);
        }
        let mut p = j.transpose() * wj;
        for k in 0..12 {
            p[(k, k)] += settings.regularization;
        }
        p
    }

    /// The least-squares optimum in closed form when exactly one cone is active and no
    /// bound (see the module docs, "One active cone"): for each cone `f0` breaks, most
    /// broken first, the optimum with that cone alone; the first that keeps every other
    /// cone and every bound is the optimum of the whole problem (its KKT conditions hold
    /// with the other multipliers zero, and the problem is convex). `None` when none
    /// does (two or more cones or a bound active), for the round cone only, or when the
    /// data are degenerate: clarabel decides then. Per foot, world, N; zero on a swing
    /// foot.
    fn one_cone_optimum(&self, settings: &StanceForceSettings) -> Option<[Vector3<f64>; 4]> {
        if settings.friction_model != FrictionModel::Cone {
            return None;
        }
        let mut broken: ArrayVec<(f64, usize), 4> = (0..4)
            .filter(|&i| self.stance[i])
            .filter_map(|i| {
                let f = self.f0[i];
                let f_n = self.n[i].dot(&f);
                let excess = (f - self.n[i] * f_n).norm() - self.mu[i] * (f_n - self.apex[i]);
                (excess > 0.0).then_some((excess, i))
            })
            .collect();
        if broken.is_empty() {
            return None;
        }
        broken.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
        let chol = self.least_squares_hessian(settings).cholesky()?;
        broken
            .iter()
            .find_map(|&(_, k)| self.with_cone_active(settings, &chol, k))
    }

    /// The optimum of the least-squares cost with cone `k` as its only constraint, if it
    /// keeps every other constraint (see [`Self::one_cone_optimum`]).
    ///
    /// With `S = (P⁻¹)_kk` (3×3) and `c = R_kᵀ f0_k - apex_k e3` (where `f0` puts foot
    /// `k`'s apex-shifted force, outside its cone), the cone-frame force `v = c + g_k` is
    /// the projection of `c` onto the cone `||v_t|| <= mu v_n` in the metric `S⁻¹`. Its
    /// KKT conditions give `v = (I + λ S D)⁻¹ c` with `D = diag(1, 1, -mu²)` and `λ >= 0`
    /// the root of `q(λ) = vᵀ D v = 0`. With `S = L Lᵀ` and `Lᵀ D L = Q diag(b) Qᵀ`
    /// (two `b` positive, one negative, by Sylvester's law of inertia), `β = Qᵀ L⁻¹ c`:
    /// `q(λ) = Σ b_j β_j² / (1 + λ b_j)²`, strictly decreasing on `[0, -1/b_neg)` from
    /// `q(0) = cᵀ D c > 0` to `-∞`, so the root is unique and a safeguarded Newton
    /// iteration finds it. Then `v = L Q (β_j / (1 + λ b_j))`, the cone's multiplier
    /// `y = λ (-v_t, mu² v_n)` (on the dual cone's boundary, `vᵀ y = 0`) and
    /// `g = P⁻¹ E_k y`.
    fn with_cone_active(
        &self,
        settings: &StanceForceSettings,
        chol: &nalgebra::Cholesky<f64, nalgebra::Const<12>>,
        k: usize,
    ) -> Option<[Vector3<f64>; 4]> {
        let mut e = nalgebra::SMatrix::<f64, 12, 3>::zeros();
        e.fixed_view_mut::<3, 3>(3 * k, 0).fill_with_identity();
        let x = chol.solve(&e);
        let s_kk = x.fixed_view::<3, 3>(3 * k, 0).into_owned();
        let l = (0.5 * (s_kk + s_kk.transpose())).cholesky()?.l();
        let mu2 = self.mu[k] * self.mu[k];
        let d = nalgebra::Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -mu2));
        let eig = (l.transpose() * d * l).symmetric_eigen();
        let c = Vector3::new(
            self.t1[k].dot(&self.f0[k]),
            self.t2[k].dot(&self.f0[k]),
            self.n[k].dot(&self.f0[k]) - self.apex[k],
        );
        let beta = eig.eigenvectors.transpose() * l.solve_lower_triangular(&c)?;
        let b = eig.eigenvalues;
        let negative: ArrayVec<usize, 3> = (0..3).filter(|&j| b[j] < 0.0).collect();
        let &[neg] = negative.as_slice() else {
            return None;
        };
        if (0..3).any(|j| j != neg && b[j] <= 0.0) {
            return None;
        }
        // q and its derivative at λ.
        let q = |lam: f64| {
            (0..3).fold((0.0, 0.0), |(q, dq), j| {
                let den = 1.0 + lam * b[j];
                let t = b[j] * beta[j] * beta[j] / (den * den);
                (q + t, dq - 2.0 * t * b[j] / den)
            })
        };
        if q(0.0).0 <= 0.0 {
            // c in the cone's negative (polar side): the projection is the apex.
            return None;
        }
        let (mut lo, mut hi) = (0.0, -1.0 / b[neg]);
        let mut lam = 0.0;
        let mut converged = false;
        for _ in 0..ONE_CONE_ROOT_STEPS {
            let (qv, dq) = q(lam);
            if qv > 0.0 {
                lo = lam;
            } else {
                hi = lam;
            }
            let mut next = lam - qv / dq;
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            if (next - lam).abs() <= 4.0 * f64::EPSILON * next.abs() || hi - lo <= 0.0 {
                lam = next;
                converged = true;
                break;
            }
            lam = next;
        }
        if !converged || !lam.is_finite() {
            return None;
        }
        let u = Vector3::from_fn(|j, _| beta[j] / (1.0 + lam * b[j]));
        let v = l * (eig.eigenvectors * u);
        if v.z <= 0.0 || !v.iter().all(|x| x.is_finite()) {
            return None;
        }
        let y = Vector3::new(-v.x, -v.y, mu2 * v.z) * lam;
        let g = x * y;
        let frames = frames(self);
        let f: [Vector3<f64>; 4] = std::array::from_fn(|i| {
            if self.stance[i] {
                self.f0[i] + frames[i] * g.fixed_rows::<3>(3 * i)
            } else {
                Vector3::zeros()
            }
        });
        let keeps = (0..4).filter(|&i| self.stance[i]).all(|i| {
            let f_n = self.n[i].dot(&f[i]);
            bound_violation(settings.min_normal_force_n, self.hi[i], f_n) <= 0.0
                && (i == k || self.inside_cone(settings, i, &f[i], self.apex[i]))
                && f[i].iter().all(|c| c.is_finite())
        });
        keeps.then_some(f)
    }

    /// The exact optimum of the cones-only least-squares relaxation from a loose solve of
    /// it (`feet` its columns' feet, `z` and `s` clarabel's dual and slack, three rows
    /// per foot, scalar first: `s = (mu v_n, v_t)` for the apex-shifted cone-frame force
    /// `v`). A cone is taken as active when its slack lies within [`POLISH_ACTIVE_REL`]
    /// of the cone's surface, relative to its normal part, with the multiplier
    /// `λ = z_0 / s_0` (from `z = λ (...)`, see [`Self::with_cone_active`]) as the start.
    /// For the active set `A`, `v = c - P⁻¹ E_A y_A` with `y_j = λ_j (-v_t, mu² v_n)`,
    /// i.e. `(I + P⁻¹ Λ D) v = c` (12×12; every foot's `v`, the inactive ones follow at
    /// no cost), and Newton's method solves `v_jᵀ D_j v_j = 0` for the `λ_j`. A negative
    /// multiplier leaves the set, a broken cone outside it joins it, and the solve is
    /// repeated (at most [`POLISH_ROUNDS`] times). Verified: every multiplier positive,
    /// every active force on its cone's surface with a positive normal part, every other
    /// cone kept; then the KKT conditions hold and, the problem being convex, it is the
    /// optimum.
    fn polish(
        &self,
        settings: &StanceForceSettings,
        feet: &[usize],
        z: &[f64],
        s: &[f64],
    ) -> Polish {
        if settings.friction_model != FrictionModel::Cone {
            return Polish::Failed;
        }
        let Some(chol) = self.least_squares_hessian(settings).cholesky() else {
            return Polish::Failed;
        };
        let pinv = chol.inverse();
        let mut c = nalgebra::SVector::<f64, 12>::zeros();
        for i in (0..4).filter(|&i| self.stance[i]) {
            c[3 * i] = self.t1[i].dot(&self.f0[i]);
            c[3 * i + 1] = self.t2[i].dot(&self.f0[i]);
            c[3 * i + 2] = self.n[i].dot(&self.f0[i]) - self.apex[i];
        }
        let mut active = [false; 4];
        let mut lam = [0.0; 4];
        for (k, &i) in feet.iter().enumerate() {
            let (Some(&s0), Some(&s1), Some(&s2), Some(&z0)) = (
                s.get(3 * k),
                s.get(3 * k + 1),
                s.get(3 * k + 2),
                z.get(3 * k),
            ) else {
                return Polish::Failed;
            };
            if self.stance[i] && s0 > 0.0 && s0 - s1.hypot(s2) <= POLISH_ACTIVE_REL * s0 {
                active[i] = true;
                lam[i] = (z0 / s0).max(0.0);
            }
        }
        for _ in 0..POLISH_ROUNDS {
            let Some((v, solved)) = self.active_cone_newton(&pinv, &c, &active, &lam) else {
                return Polish::Failed;
            };
            lam = solved;
            // A negative multiplier: that cone is not active.
            let dropped = (0..4)
                .filter(|&i| active[i] && lam[i] < 0.0)
                .min_by(|&a, &b| lam[a].total_cmp(&lam[b]));
            if let Some(j) = dropped {
                active[j] = false;
                lam[j] = 0.0;
                continue;
            }
            // A broken cone outside the set: it is active.
            let excess = |i: usize| {
                let vi = v.fixed_rows::<3>(3 * i);
                vi[0].hypot(vi[1]) - self.mu[i] * vi[2]
            };
            let broken = (0..4)
                .filter(|&i| self.stance[i] && !active[i] && excess(i) > 0.0)
                .max_by(|&a, &b| excess(a).total_cmp(&excess(b)));
            if let Some(j) = broken {
                active[j] = true;
                lam[j] = 0.0;
                continue;
            }
            if (0..4).any(|i| active[i] && v[3 * i + 2] <= 0.0) {
                return Polish::Failed;
            }
            let frames = frames(self);
            let f: [Vector3<f64>; 4] = std::array::from_fn(|i| {
                if self.stance[i] {
                    frames[i]
                        * (v.fixed_rows::<3>(3 * i).into_owned()
                            + Vector3::new(0.0, 0.0, self.apex[i]))
                } else {
                    Vector3::zeros()
                }
            });
            if !f.iter().all(|x| x.iter().all(|c| c.is_finite())) {
                return Polish::Failed;
            }
            let keeps = (0..4).filter(|&i| self.stance[i]).all(|i| {
                bound_violation(
                    settings.min_normal_force_n,
                    self.hi[i],
                    self.n[i].dot(&f[i]),
                ) <= 0.0
            });
            return if keeps {
                Polish::Optimal(f)
            } else {
                Polish::BreaksBounds
            };
        }
        Polish::Failed
    }

    /// Newton's method for the multipliers `λ` of the active cones (see [`Self::polish`]),
    /// from `lam`: the apex-shifted cone-frame forces `v` of every foot (3 rows per foot)
    /// and the multipliers, once every active cone's `v_jᵀ D_j v_j` is zero to
    /// [`POLISH_RESIDUAL_REL`] of `|v_j|²`; `None` without convergence in
    /// [`POLISH_NEWTON_STEPS`] steps or for a singular system.
    fn active_cone_newton(
        &self,
        pinv: &nalgebra::SMatrix<f64, 12, 12>,
        c: &nalgebra::SVector<f64, 12>,
        active: &[bool; 4],
        lam: &[f64; 4],
    ) -> Option<(nalgebra::SVector<f64, 12>, [f64; 4])> {
        let mut lam = *lam;
        let d = |i: usize| Vector3::new(1.0, 1.0, -self.mu[i] * self.mu[i]);
        for _ in 0..POLISH_NEWTON_STEPS {
            // M = I + P⁻¹ Λ D: the columns of P⁻¹ scaled by λ_i D_i.
            let mut m = *pinv;
            for col in 0..12 {
                let i = col / 3;
                let scale = if active[i] {
                    lam[i] * d(i)[col % 3]
                } else {
                    0.0
                };
                m.column_mut(col).scale_mut(scale);
                m[(col, col)] += 1.0;
            }
            let lu = m.lu();
            let v = lu.solve(c)?;
            let mut f = nalgebra::Vector4::<f64>::zeros();
            let mut done = true;
            for i in (0..4).filter(|&i| active[i]) {
                let vi = v.fixed_rows::<3>(3 * i);
                f[i] = vi.dot(&vi.component_mul(&d(i)));
                done &= f[i].abs() <= POLISH_RESIDUAL_REL * vi.norm_squared();
            }
            if done {
                return Some((v, lam));
            }
            // J_ji = 2 v_jᵀ D_j (dv/dλ_i)_j, dv/dλ_i = -M⁻¹ P⁻¹ E_i D_i v_i.
            let mut jac = nalgebra::Matrix4::<f64>::identity();
            for i in (0..4).filter(|&i| active[i]) {
                let dv_i = v.fixed_rows::<3>(3 * i).component_mul(&d(i));
                let rhs = -(pinv.fixed_columns::<3>(3 * i) * dv_i);
                let dv = lu.solve(&rhs)?;
                for j in (0..4).filter(|&j| active[j]) {
                    let vj = v.fixed_rows::<3>(3 * j).component_mul(&d(j));
                    jac[(j, i)] = 2.0 * vj.dot(&dv.fixed_rows::<3>(3 * j));
                }
            }
            let step = jac.lu().solve(&(-f))?;
            for i in (0..4).filter(|&i| active[i]) {
                lam[i] += step[i];
            }
            if !lam.iter().all(|l| l.is_finite()) {
                return None;
            }
        }
        None
    }

    /// Foot `k`'s (position in the 3-foot problem) force change for the internal-force
    /// unknowns `z`, N, world.
    fn internal_force(&self, k: usize, z: &[f64]) -> Vector3<f64> {
        INCIDENCE[k]
            .iter()
            .fold(Vector3::zeros(), |acc, &(m, sign)| {
                acc + self.modes[m] * (sign * z.get(m).copied().unwrap_or(0.0))
            })
    }
}

/// One clarabel problem (one tracking mode), set up once.
///
/// [`Tracking::LeastSquares`]: the unknowns are `d = f - f0`, measured from the
/// unconstrained optimum `f0`, with `P = GᵀWG + eps I` (dense 12×12, rewritten each
/// tick) and `q = 0`; the cost is then `½ dᵀ P d`, the true cost less its value at `f0`,
/// which is zero when no cone or bound is active (why not `f` itself with
/// `q = -GᵀWw`: that cost carries the constant `-½ wᵀWw`, ~1e5 for a standing robot,
/// against which clarabel's relative gap stops with the squeeze forces off by ~0.3 N).
/// The cones and bounds are shifted by `f0` (`b` changes, `A` keeps its per-foot
/// blocks). The KKT system is 32×32 with the cone model.
///
/// [`Tracking::Exact`] of four feet ([`Form::ExactRows`]): unknowns `f`, `P = eps I`,
/// and the rows `G f = w`. Of three feet ([`Form::ExactInternal`]): the three
/// internal-force unknowns `z` (`f = f0 + N z`, `f0` the least-norm solution), `P = eps
/// NᵀN` (the same `½ eps ||f||²` less a constant, as `Nᵀ f0 = 0`), no equality rows: a
/// KKT system of 18×18 instead of 30×30, quasi-definite, so it takes the
/// least-squares numerics.
struct Qp {
    solver: DefaultSolver<f64>,
    a: CscLayout,
    p: CscLayout,
    b: Vec<f64>,
    form: Form,
    /// The feet with unknowns, in column order (3 columns each).
    feet: ArrayVec<usize, 4>,
    /// Whether the normal-force bounds are rows (false: cones only, the relaxation
    /// tried first in least squares).
    bounds: bool,
}

impl std::fmt::Debug for Qp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Qp")
            .field("form", &self.form)
            .field("feet", &self.feet)
            .field("nnz_A", &self.a.len())
            .field("nnz_P", &self.p.len())
            .field("m", &self.b.len())
            .finish()
    }
}

impl Qp {
    fn num_rows(model: FrictionModel, form: Form, feet: usize, bounds: bool) -> usize {
        eq_rows(form)
            + if bounds { 2 * feet } else { 0 }
            + match model {
                FrictionModel::Cone => 3 * feet,
                FrictionModel::InscribedPyramid => 4 * feet,
            }
    }

    /// A problem with unknowns for `feet` only (the others are in swing);
    /// [`Form::ExactInternal`] needs exactly three.
    fn new(
        settings: &StanceForceSettings,
        form: Form,
        feet: &[usize],
        bounds: bool,
    ) -> Result<Self> {
        let feet: ArrayVec<usize, 4> = feet.iter().copied().collect();
        let nf = feet.len();
        // Three internal-force unknowns, or three force components per foot.
        let n = if form == Form::ExactInternal {
            3
        } else {
            3 * nf
        };
        let m = Self::num_rows(settings.friction_model, form, nf, bounds);
        let mut v = TickValues::nominal();
        for i in 0..4 {
            v.stance[i] = feet.contains(&i);
        }
        match form {
            Form::LeastSquares => {
                v.set_unconstrained_optimum(&settings.wrench_weights, settings.regularization)?
            }
            Form::ExactRows => v.f0 = [Vector3::zeros(); 4],
            Form::ExactInternal => {
                if nf != 3 || !v.set_internal(&feet) {
                    return Err(WbcError::SolverSetup {
                        message: "internal: the internal-force problem needs three feet"
                            .to_string(),
                    });
                }
            }
        }
        let record = |emit: &dyn Fn(&mut Emitter<'_>)| {
            let mut rec = Emitter::Record(Vec::new());
            emit(&mut rec);
            match rec {
                Emitter::Record(e) => e,
                Emitter::Write { .. } => Vec::new(),
            }
        };
        let a_entries = record(&|e| emit_A(settings, form, &feet, bounds, &v, e));
        let p_entries = record(&|e| emit_P(settings, form, &feet, &v, e));
        let (A, a) = CscLayout::build(m, n, &a_entries);
        let (P, p) = CscLayout::build(n, n, &p_entries);
        let mut b = vec![0.0; m];
        fill_b(settings, form, &feet, bounds, &v, &mut b);
        let q = vec![0.0; n];
        let mut cones = Vec::with_capacity(6);
        if form == Form::ExactRows {
            cones.push(SupportedConeT::ZeroConeT(EQ_ROWS));
        }
        match settings.friction_model {
            FrictionModel::Cone => {
                if bounds {
                    cones.push(SupportedConeT::NonnegativeConeT(2 * nf));
                }
                cones.extend(std::iter::repeat_n(SupportedConeT::SecondOrderConeT(3), nf));
            }
            FrictionModel::InscribedPyramid => cones.push(SupportedConeT::NonnegativeConeT(
                if bounds { 2 * nf } else { 0 } + 4 * nf,
            )),
        }
        let numerics = match form {
            Form::LeastSquares | Form::ExactInternal => &settings.numerics,
            Form::ExactRows => &settings.exact_numerics,
        };
        let mut solver = clarabel_solver(settings, numerics, &P, &q, &A, &b, &cones)?;
        // One solve of the nominal data at setup: clarabel's first solve of an instance
        // allocates more than later ones, and a tick must not be the first user of a
        // variant (the allocation tests count this).
        solver.solve();
        Ok(Self {
            solver,
            a,
            p,
            b,
            form,
            feet,
            bounds,
        })
    }

    /// Whether this (least-squares) problem's solution keeps every stance foot's
    /// normal-force bounds, within the post-check's relative tolerance
    /// ([`StanceForceSettings::max_violation_rel`]).
    fn keeps_bounds(&self, settings: &StanceForceSettings, v: &TickValues) -> bool {
        self.feet.iter().enumerate().all(|(k, &i)| {
            if !v.stance[i] {
                return true;
            }
            let f = self.force(k, i, v);
            let viol = bound_violation(settings.min_normal_force_n, v.hi[i], v.n[i].dot(&f))
                / f.norm().max(1.0);
            viol <= settings.max_violation_rel
        })
    }

    /// Foot `i`'s force (world, N) in the solution, `k` its position in the columns.
    fn force(&self, k: usize, i: usize, v: &TickValues) -> Vector3<f64> {
        let x = &self.solver.solution.x;
        let at = |c: usize| x.get(3 * k + c).copied().unwrap_or(f64::NAN);
        match self.form {
            Form::LeastSquares => v.f0[i] + v.t1[i] * at(0) + v.t2[i] * at(1) + v.n[i] * at(2),
            Form::ExactRows => Vector3::new(at(0), at(1), at(2)),
            Form::ExactInternal => v.f0[i] + v.internal_force(k, x),
        }
    }

    fn solve(
        &mut self,
        settings: &StanceForceSettings,
        v: &TickValues,
    ) -> Result<(SolverStatus, u32)> {
        let internal = |what: &str, count: usize, len: usize| WbcError::SolverSetup {
            message: format!("internal: {count} entries of {what} emitted, pattern has {len}"),
        };
        let mut w = self.a.writer();
        emit_A(settings, self.form, &self.feet, self.bounds, v, &mut w);
        let count = w.count();
        if count != self.a.len() {
            return Err(internal("A", count, self.a.len()));
        }
        let mut w = self.p.writer();
        emit_P(settings, self.form, &self.feet, v, &mut w);
        let count = w.count();
        if count != self.p.len() {
            return Err(internal("P", count, self.p.len()));
        }
        fill_b(settings, self.form, &self.feet, self.bounds, v, &mut self.b);
        let err = |e: clarabel::solver::DataUpdateError| WbcError::SolverSetup {
            message: e.to_string(),
        };
        if self.form != Form::ExactRows {
            self.solver.update_P(&self.p.nzval).map_err(err)?;
        }
        self.solver.update_A(&self.a.nzval).map_err(err)?;
        self.solver.update_b(&self.b).map_err(err)?;
        self.solver.solve();
        Ok((self.solver.solution.status, self.solver.solution.iterations))
    }
}

/// Emits the upper triangle of `P` (always the same pattern, in the same order):
/// `GᵀWG + eps I` in least squares (zero blocks for a swing foot but its `eps`), `eps I`
/// in exact tracking with rows, `eps NᵀN` (dense 3×3) in internal forces.
#[allow(non_snake_case)]
fn emit_P(
    settings: &StanceForceSettings,
    form: Form,
    feet: &[usize],
    v: &TickValues,
    e: &mut Emitter<'_>,
) {
    let eps = settings.regularization;
    match form {
        Form::ExactRows => {
            for k in 0..3 * feet.len() {
                e.push(k, k, eps);
            }
            return;
        }
        Form::ExactInternal => {
            let mut ntn = nalgebra::Matrix3::<f64>::zeros();
            for foot in &INCIDENCE {
                for &(m, sm) in foot {
                    for &(l, sl) in foot {
                        ntn[(m, l)] += sm * sl * v.modes[m].dot(&v.modes[l]);
                    }
                }
            }
            for col in 0..3 {
                for row in 0..=col {
                    e.push(row, col, eps * ntn[(row, col)]);
                }
            }
            return;
        }
        Form::LeastSquares => {}
    }
    let wf = nalgebra::Matrix3::from_diagonal(&Vector3::new(
        settings.wrench_weights[0],
        settings.wrench_weights[1],
        settings.wrench_weights[2],
    ));
    let wt = nalgebra::Matrix3::from_diagonal(&Vector3::new(
        settings.wrench_weights[3],
        settings.wrench_weights[4],
        settings.wrench_weights[5],
    ));
    // The columns of G for foot i in its cone frame `R_i = [t1 t2 n]`: `[R_i; [r_i]x R_i]`.
    let frames = frames(v);
    let torque_cols = std::array::from_fn::<_, 4, _>(|i| v.r[i].cross_matrix() * frames[i]);
    for (ka, &a) in feet.iter().enumerate() {
        for (kb, &b) in feet.iter().enumerate().skip(ka) {
            let on = if v.stance[a] && v.stance[b] { 1.0 } else { 0.0 };
            // Block (a, b) of (GR)ᵀ W (GR).
            let h = frames[a].transpose() * wf * frames[b]
                + torque_cols[a].transpose() * wt * torque_cols[b];
            for l in 0..3 {
                for k in 0..3 {
                    let (row, col) = (3 * ka + k, 3 * kb + l);
                    if row > col {
                        continue;
                    }
                    let mut val = on * h[(k, l)];
                    if row == col {
                        val += eps;
                    }
                    e.push(row, col, val);
                }
            }
        }
    }
}

/// The cone frames `R_i = [t1 t2 n]` (world) of the four feet.
fn frames(v: &TickValues) -> [nalgebra::Matrix3<f64>; 4] {
    std::array::from_fn(|i| nalgebra::Matrix3::from_columns(&[v.t1[i], v.t2[i], v.n[i]]))
}

/// Emits the entries of `A` (always the same pattern, in the same order).
#[allow(non_snake_case)]
fn emit_A(
    settings: &StanceForceSettings,
    form: Form,
    feet: &[usize],
    bounds: bool,
    v: &TickValues,
    e: &mut Emitter<'_>,
) {
    let bound0 = eq_rows(form);
    let face0 = bound0 + if bounds { 2 * feet.len() } else { 0 };
    for (k, &i) in feet.iter().enumerate() {
        let col = 3 * k;
        if form == Form::ExactInternal {
            // Foot k's rows applied to its modes' columns: `f_i = f0_i + Σ s u_m z_m`.
            let Some(incidence) = INCIDENCE.get(k) else {
                continue;
            };
            for &(m, sign) in incidence {
                let u = v.modes[m] * sign;
                let un = v.n[i].dot(&u);
                if bounds {
                    e.push(bound0 + 2 * k, m, un);
                    e.push(bound0 + 2 * k + 1, m, -un);
                }
            }
            for &(m, sign) in incidence {
                let u = v.modes[m] * sign;
                let (un, u1, u2) = (v.n[i].dot(&u), v.t1[i].dot(&u), v.t2[i].dot(&u));
                match settings.friction_model {
                    FrictionModel::Cone => {
                        let row = face0 + 3 * k;
                        e.push(row, m, -v.mu[i] * un);
                        e.push(row + 1, m, -u1);
                        e.push(row + 2, m, -u2);
                    }
                    FrictionModel::InscribedPyramid => {
                        let row = face0 + 4 * k;
                        let kn = v.mu[i] * std::f64::consts::FRAC_1_SQRT_2 * un;
                        e.push(row, m, u1 - kn);
                        e.push(row + 1, m, -u1 - kn);
                        e.push(row + 2, m, u2 - kn);
                        e.push(row + 3, m, -u2 - kn);
                    }
                }
            }
            continue;
        }
        if form == Form::ExactRows {
            let (r, on) = (v.r[i], if v.stance[i] { 1.0 } else { 0.0 });
            // Columns of G for f_i: force rows identity, torque rows [r]x.
            // [r]x e_x = (0, rz, -ry), e_y -> (-rz, 0, rx), e_z -> (ry, -rx, 0).
            e.push(0, col, on);
            e.push(4, col, r.z * on);
            e.push(5, col, -r.y * on);
            e.push(1, col + 1, on);
            e.push(3, col + 1, -r.z * on);
            e.push(5, col + 1, r.x * on);
            e.push(2, col + 2, on);
            e.push(3, col + 2, r.y * on);
            e.push(4, col + 2, -r.x * on);
        }
        if form == Form::LeastSquares {
            // Unknowns g_i in the cone frame (f_i = f0_i + R_i g_i): the bounds act on
            // g_n, the cone is `||(g_t1, g_t2)|| <= mu g_n` (the pyramid
            // `|g_tk| <= (mu/√2) g_n`), shifted by f0 in `b`.
            if bounds {
                e.push(bound0 + 2 * k, col + 2, 1.0);
                e.push(bound0 + 2 * k + 1, col + 2, -1.0);
            }
            match settings.friction_model {
                FrictionModel::Cone => {
                    let row = face0 + 3 * k;
                    e.push(row, col + 2, -v.mu[i]);
                    e.push(row + 1, col, -1.0);
                    e.push(row + 2, col + 1, -1.0);
                }
                FrictionModel::InscribedPyramid => {
                    let row = face0 + 4 * k;
                    let k = v.mu[i] * std::f64::consts::FRAC_1_SQRT_2;
                    e.push(row, col, 1.0);
                    e.push(row, col + 2, -k);
                    e.push(row + 1, col, -1.0);
                    e.push(row + 1, col + 2, -k);
                    e.push(row + 2, col + 1, 1.0);
                    e.push(row + 2, col + 2, -k);
                    e.push(row + 3, col + 1, -1.0);
                    e.push(row + 3, col + 2, -k);
                }
            }
            continue;
        }
        // Bounds: n·f <= f_max, -n·f <= -f_min.
        if bounds {
            for c in 0..3 {
                e.push(bound0 + 2 * k, col + c, v.n[i][c]);
                e.push(bound0 + 2 * k + 1, col + c, -v.n[i][c]);
            }
        }
        match settings.friction_model {
            FrictionModel::Cone => {
                let row = face0 + 3 * k;
                for c in 0..3 {
                    e.push(row, col + c, -v.mu[i] * v.n[i][c]);
                    e.push(row + 1, col + c, -v.t1[i][c]);
                    e.push(row + 2, col + c, -v.t2[i][c]);
                }
            }
            FrictionModel::InscribedPyramid => {
                let row = face0 + 4 * k;
                let k = v.mu[i] * std::f64::consts::FRAC_1_SQRT_2;
                for c in 0..3 {
                    let kn = k * v.n[i][c];
                    e.push(row, col + c, v.t1[i][c] - kn);
                    e.push(row + 1, col + c, -v.t1[i][c] - kn);
                    e.push(row + 2, col + c, v.t2[i][c] - kn);
                    e.push(row + 3, col + c, -v.t2[i][c] - kn);
                }
            }
        }
    }
}

/// Writes `b`: the rows of `A` applied to `f0` moved to the right-hand side
/// (`A (f0 + d) + s = b0` becomes `A d + s = b0 - A f0`).
fn fill_b(
    settings: &StanceForceSettings,
    form: Form,
    feet: &[usize],
    bounds: bool,
    v: &TickValues,
    b: &mut [f64],
) {
    let bound0 = eq_rows(form);
    let face0 = bound0 + if bounds { 2 * feet.len() } else { 0 };
    if form == Form::ExactRows {
        for (k, bk) in b.iter_mut().take(EQ_ROWS).enumerate() {
            *bk = v.w[k];
        }
    }
    for (k, &i) in feet.iter().enumerate() {
        // A swing foot: `0 <= n·f <= 1 N`. Its columns of G are zero, so only
        // `½ eps ||f||²` acts on it and its optimum is exactly zero (reported as such).
        // The bound `n·f <= 0` would force zero too, but leaves the feasible set without
        // interior, which stalls the interior-point method.
        let (lo, hi) = if v.stance[i] {
            (settings.min_normal_force_n, v.hi[i])
        } else {
            (0.0, SWING_MAX_NORMAL_FORCE_N)
        };
        let (n, f0) = (v.n[i], v.f0[i]);
        let nf0 = n.dot(&f0);
        if bounds {
            b[bound0 + 2 * k] = hi - nf0;
            b[bound0 + 2 * k + 1] = -lo + nf0;
        }
        // The cone's apex moved along the normal by the force error's room.
        let nfa = nf0 - v.apex[i];
        match settings.friction_model {
            FrictionModel::Cone => {
                let row = face0 + 3 * k;
                b[row] = v.mu[i] * nfa;
                b[row + 1] = v.t1[i].dot(&f0);
                b[row + 2] = v.t2[i].dot(&f0);
            }
            FrictionModel::InscribedPyramid => {
                let row = face0 + 4 * k;
                let kn = v.mu[i] * std::f64::consts::FRAC_1_SQRT_2 * nfa;
                let (a1, a2) = (v.t1[i].dot(&f0), v.t2[i].dot(&f0));
                b[row] = -(a1 - kn);
                b[row + 1] = -(-a1 - kn);
                b[row + 2] = -(a2 - kn);
                b[row + 3] = -(-a2 - kn);
            }
        }
    }
}
/// A cone in the solver's terms: normal `n`, tangents `t1`, `t2` (world), coefficient.
pub(crate) type ConeTerms = (Vector3<f64>, Vector3<f64>, Vector3<f64>, f64);

/// A stance foot's cone in the solver's terms: normal, the tangents of the cone's surface
/// frame (world), and the coefficient the mode uses (nominal or shrunk).
/// A clarabel solver for a problem of fixed sparsity whose values are updated each tick:
/// verbose and presolve off (so `update_*` may reuse the factorisation), zeros kept in the
/// pattern, the settings' tolerances and iteration limit. Shared by the stance-force and
/// probe-cap SOCPs.
///
/// # Errors
/// [`WbcError::SolverSetup`] with clarabel's message.
pub(crate) fn clarabel_solver(
    settings: &StanceForceSettings,
    numerics: &SolverNumerics,
    P: &CscMatrix<f64>,
    q: &[f64],
    A: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> Result<DefaultSolver<f64>> {
    let setup = |e: &dyn std::fmt::Display| WbcError::SolverSetup {
        message: e.to_string(),
    };
    let cs: DefaultSettings<f64> = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .tol_gap_abs(settings.tol_gap)
        .tol_gap_rel(settings.tol_gap)
        .tol_feas(settings.tol_feas)
        .max_iter(settings.max_iterations)
        .equilibrate_enable(numerics.equilibrate)
        .iterative_refinement_enable(numerics.iterative_refinement)
        .static_regularization_enable(numerics.static_regularization)
        .dynamic_regularization_enable(numerics.dynamic_regularization)
        .build()
        .map_err(|e| setup(&e))?;
    let solver = DefaultSolver::new(P, q, A, b, cones, cs).map_err(|e| setup(&e))?;
    if !solver.is_data_update_allowed() {
        return Err(WbcError::SolverSetup {
            message: "clarabel does not allow data updates".to_string(),
        });
    }
    Ok(solver)
}

/// The coefficient the stance SOCP uses for `cone`: `mu` ([`ConeMode::Nominal`]) or the
/// shrunk one ([`ConeMode::Shrunk`]), its half-angle narrowed by `margin_rad` (at most to
/// half): `tan(max(atan(mu) - margin, atan(mu)/2))`. `None` for a cone too uncertain to
/// shrink.
pub(crate) fn narrowed_mu(mode: ConeMode, margin_rad: f64, cone: &FrictionCone) -> Option<f64> {
    let mu = match mode {
        ConeMode::Nominal => cone.mu(),
        ConeMode::Shrunk => cone.shrunk_mu().ok()?,
    };
    Some(if margin_rad > 0.0 {
        let half_angle = mu.atan();
        (half_angle - margin_rad).max(0.5 * half_angle).tan()
    } else {
        mu
    })
}

pub(crate) fn cone_terms(
    mode: ConeMode,
    margin_rad: f64,
    leg: Leg,
    c: &StanceContact,
) -> Result<ConeTerms> {
    let mu = narrowed_mu(mode, margin_rad, &c.cone).ok_or(WbcError::ConeTooUncertain {
        leg,
        mu: c.cone.mu(),
        delta_rad: c.cone.angle_error_bound(),
    })?;
    let R = c.cone.frame();
    Ok((
        c.cone.normal().into_inner(),
        R.matrix().column(0).into_owned(),
        R.matrix().column(1).into_owned(),
        mu,
    ))
}

/// The feet of the 3-foot stance without foot `j`, in the problems' column order.
fn three_feet(j: usize) -> ArrayVec<usize, 4> {
    (0..4).filter(|&i| i != j).collect()
}

/// The stance-force SOCP with its clarabel solvers, set up once and reused every tick.
#[derive(Debug)]
pub struct StanceForceSolver {
    settings: StanceForceSettings,
    /// Per tracking mode: index 0 the problem with unknowns for all four feet (used
    /// with 4, 2 or 1 stance feet, a swing foot's unknowns pinned to zero), index
    /// `1 + j` the one without foot j (used when exactly foot j is in swing: 9 unknowns,
    /// 5 rows fewer: a 24×24 KKT system instead of 32×32).
    least_squares: Vec<Qp>,
    /// The same least-squares variants with the cones only (no normal-force bound
    /// rows): solved first; their optimum is the bounded problem's whenever it satisfies
    /// the bounds (a relaxation's optimum that is feasible for the original is optimal
    /// for it), else the bounded variant is solved too.
    relaxed: Vec<Qp>,
    /// The same relaxations with clarabel's tolerances loosened to [`POLISH_TOL_GAP`]
    /// and [`POLISH_TOL_FEAS`], whose answers are polished
    /// ([`SolverNumerics::polish`]; empty when it is off).
    relaxed_loose: Vec<Qp>,
    exact: Vec<Qp>,
    /// Per leg, a cap of its normal force below the settings' bound, N (infinite: none).
    leg_max_normal_force_n: [f64; 4],
}

impl StanceForceSolver {
    /// Validates the settings and sets up both solvers (least squares and exact).
    ///
    /// # Errors
    /// The errors of [`StanceForceSettings::validate`], or [`WbcError::SolverSetup`].
    pub fn new(settings: StanceForceSettings) -> Result<Self> {
        settings.validate()?;
        let variants = |four, three, bounds| -> Result<Vec<Qp>> {
            let mut v = vec![Qp::new(&settings, four, &[0, 1, 2, 3], bounds)?];
            for j in 0..4 {
                v.push(Qp::new(&settings, three, &three_feet(j), bounds)?);
            }
            Ok(v)
        };
        let least_squares = variants(Form::LeastSquares, Form::LeastSquares, true)?;
        let relaxed = variants(Form::LeastSquares, Form::LeastSquares, false)?;
        let exact = variants(Form::ExactRows, Form::ExactInternal, true)?;
        let relaxed_loose =
            if settings.numerics.polish && settings.friction_model == FrictionModel::Cone {
                let loose = StanceForceSettings {
                    tol_gap: POLISH_TOL_GAP.max(settings.tol_gap),
                    tol_feas: POLISH_TOL_FEAS.max(settings.tol_feas),
                    ..settings.clone()
                };
                let mut v = vec![Qp::new(&loose, Form::LeastSquares, &[0, 1, 2, 3], false)?];
                for j in 0..4 {
                    v.push(Qp::new(&loose, Form::LeastSquares, &three_feet(j), false)?);
                }
                v
            } else {
                Vec::new()
            };
        Ok(Self {
            settings,
            least_squares,
            relaxed,
            relaxed_loose,
            exact,
            leg_max_normal_force_n: [f64::INFINITY; 4],
        })
    }

    /// Caps `leg`'s normal force at `max_n` N, below the settings' `max_normal_force_n`
    /// (a leg that cannot give more: a weak actuator), from the next solve on; `None`
    /// removes the cap. A cap below `min_normal_force_n` acts as that floor (a stance
    /// foot always presses with it).
    ///
    /// # Errors
    /// [`WbcError::NonFinite`] or [`WbcError::OutOfRange`] for a NaN, infinite or
    /// negative cap; the cap in effect is then kept.
    pub fn set_leg_max_normal_force(&mut self, leg: Leg, max_n: Option<f64>) -> Result<()> {
        let cap = match max_n {
            Some(n) => {
                crate::validate::in_range::<WbcError>(
                    "leg max normal force",
                    n,
                    0.0,
                    f64::MAX,
                    ">= 0 N",
                )?;
                n
            }
            None => f64::INFINITY,
        };
        self.leg_max_normal_force_n[leg.index()] = cap;
        Ok(())
    }

    /// `leg`'s normal-force cap, N (`None`: only the settings' bound).
    pub fn leg_max_normal_force(&self, leg: Leg) -> Option<f64> {
        let cap = self.leg_max_normal_force_n[leg.index()];
        cap.is_finite().then_some(cap)
    }

    /// The settings in use.
    pub fn settings(&self) -> &StanceForceSettings {
        &self.settings
    }

    /// Solves one tick's problem. Allocates nothing. A least-squares problem whose
    /// unconstrained optimum, or a 3-foot exact request whose least-norm solution, lies
    /// inside the cones and bounds (see the module docs) is answered with it, without a
    /// clarabel solve (`iterations` 0, status `Solved`); so is a least-squares problem
    /// whose optimum has exactly one active cone and no active bound, in closed form;
    /// else a least-squares problem is solved with its cones alone first when the
    /// unconstrained optimum keeps the bounds.
    ///
    /// # Errors
    /// [`WbcError::NonFinite`] for bad input; [`WbcError::NoStanceFoot`];
    /// [`WbcError::ConeTooUncertain`] in [`ConeMode::Shrunk`] for a cone whose bound is
    /// not below its half-angle; [`WbcError::Infeasible`] or
    /// [`WbcError::SolverFailed`] for a solver status other than `Solved` or
    /// `AlmostSolved`; [`WbcError::InaccurateSolution`] when the solution fails the
    /// post-check. No force is returned with an error.
    pub fn solve(&mut self, problem: &StanceProblem<'_>) -> Result<StanceForces> {
        finite_all("COM position", problem.p_WCom.iter())?;
        finite_all("desired wrench", problem.wrench_des.iter())?;
        let mut v = TickValues {
            n: [Vector3::z(); 4],
            t1: [Vector3::x(); 4],
            t2: [Vector3::y(); 4],
            mu: [0.0; 4],
            apex: [0.0; 4],
            r: [Vector3::zeros(); 4],
            stance: [false; 4],
            hi: [self.settings.max_normal_force_n; 4],
            w: problem.wrench_des,
            f0: [Vector3::zeros(); 4],
            modes: [Vector3::zeros(); 3],
        };
        for ext in problem.external {
            finite_all("external force", ext.f_W.iter().chain(ext.p_W.iter()))?;
            let r = ext.p_W - problem.p_WCom;
            v.w.fixed_rows_mut::<3>(0).sub_assign(&ext.f_W);
            v.w.fixed_rows_mut::<3>(3).sub_assign(&r.cross(&ext.f_W));
        }
        for leg in Leg::ALL {
            let i = leg.index();
            if let Some(c) = &problem.contacts[i] {
                finite_all("contact position", c.p_WF.iter())?;
                let (n, t1, t2, mu) = cone_terms(
                    self.settings.cone_mode,
                    self.settings.friction_margin_rad,
                    leg,
                    c,
                )?;
                v.t1[i] = t1;
                v.t2[i] = t2;
                v.n[i] = n;
                v.mu[i] = mu;
                v.apex[i] = apex_offset(
                    self.settings.friction_model,
                    mu,
                    self.settings.force_error_n,
                    self.settings.max_normal_force_n,
                );
                v.r[i] = c.p_WF - problem.p_WCom;
                v.stance[i] = true;
                v.hi[i] = self
                    .settings
                    .max_normal_force_n
                    .min(self.leg_max_normal_force_n[i])
                    .max(self.settings.min_normal_force_n);
            }
        }
        if !v.stance.iter().any(|&s| s) {
            return Err(WbcError::NoStanceFoot);
        }
        let full_apex = v.apex;
        if problem.tracking == Tracking::LeastSquares {
            v.set_unconstrained_optimum(
                &self.settings.wrench_weights,
                self.settings.regularization,
            )?;
            // The room is never bought with more normal force than the wrench asks of a
            // foot: an apex above the foot's unconstrained normal force `n·f0` would be a
            // floor the wrench cannot balance, and standing on three feet the surplus
            // tips the trunk away from that foot (measured on the compact robot: a foot
            // held at 6 N against a 2 N share rolled the trunk over in 0.9 s).
            for i in 0..4 {
                if v.stance[i] {
                    v.apex[i] = v.apex[i].min(v.n[i].dot(&v.f0[i]).max(0.0));
                }
            }
        }
        let swing = match v.stance.iter().filter(|&&s| s).count() {
            3 => v.stance.iter().position(|&s| !s),
            _ => None,
        };
        let mut answer = self.solve_values(problem.tracking, v, swing)?;
        if problem.tracking != Tracking::LeastSquares {
            return Ok(answer);
        }
        // A foot whose room was cut to its unconstrained share, but which the cones gave
        // more normal force than that, carries its force near the cone's edge without the
        // room the force error needs (measured on the compact robot's steep field, seed
        // 1004: a foot with a share near 0 N was solved to 7-17 N at the edge of its
        // cone, the contact force reached the true cone and the foot slid 111 mm). Its
        // room is raised to what the solved normal force affords (never more than the
        // full room, never a floor above the normal force the wrench was balanced with)
        // and the problem solved again, until no foot needs more room (at most
        // `ROOM_PASSES` more solves: each pass only raises apexes). At the end every
        // foot with a normal force of at least its full apex has its full room.
        for _ in 0..ROOM_PASSES {
            let mut raised = false;
            for (i, &full) in full_apex.iter().enumerate() {
                if !v.stance[i] || v.apex[i] >= full {
                    continue;
                }
                let f = answer.f_W[i];
                let f_n = v.n[i].dot(&f);
                if f_n > v.apex[i] && !v.inside_cone(&self.settings, i, &f, full) {
                    v.apex[i] = full.min(f_n);
                    raised = true;
                }
            }
            if !raised {
                break;
            }
            match self.solve_values(problem.tracking, v, swing) {
                Ok(mut next) => {
                    next.iterations += answer.iterations;
                    next.solves += answer.solves;
                    answer = next;
                }
                // The last answer keeps every constraint of its own (smaller) room.
                Err(_) => break,
            }
        }
        Ok(answer)
    }

    /// The forces of `v` (its apexes set), by the tracking's form: `f0` when it is the
    /// optimum, else the solved problem.
    fn solve_values(
        &mut self,
        tracking: Tracking,
        mut v: TickValues,
        swing: Option<usize>,
    ) -> Result<StanceForces> {
        if tracking == Tracking::LeastSquares && v.f0_is_feasible(&self.settings) {
            // The unconstrained optimum inside every cone and bound is the optimum: no
            // solve (exact, where the solver's answer would differ by its tolerance).
            return Ok(v.unsolved_answer());
        }
        if tracking == Tracking::LeastSquares
            && let Some(raw) = v.one_cone_optimum(&self.settings)
            && let Ok(answer) = polished(
                &self.settings,
                &v,
                tracking,
                SolverStatus::Solved,
                0,
                0,
                &raw,
            )
        {
            // Exactly one cone active: its closed form (no clarabel solve).
            return Ok(answer);
        }
        let variant = swing.map_or(0, |j| 1 + j);
        let mut relaxed_iterations = 0;
        let mut relaxed_solves = 0;
        let mut bounds_break = false;
        if tracking == Tracking::LeastSquares
            && v.f0_within_bounds(&self.settings)
            && let Some(loose) = self.relaxed_loose.get_mut(variant)
        {
            // The cones alone, solved loosely and polished to their exact optimum.
            let (status, iterations) = loose.solve(&self.settings, &v)?;
            if matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved)
                && !loose.keeps_bounds(&self.settings, &v)
            {
                // The relaxation's optimum breaks a bound (a wrong call only costs time:
                // the bounded problem below is the whole problem).
                bounds_break = true;
            } else if matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
                let sol = &loose.solver.solution;
                match v.polish(&self.settings, &loose.feet, &sol.z, &sol.s) {
                    Polish::Optimal(raw) => {
                        if let Ok(answer) =
                            polished(&self.settings, &v, tracking, status, iterations, 1, &raw)
                        {
                            return Ok(answer);
                        }
                    }
                    Polish::BreaksBounds => bounds_break = true,
                    Polish::Failed => {}
                }
            }
            relaxed_iterations = iterations;
            relaxed_solves = 1;
        }
        if tracking == Tracking::LeastSquares && !bounds_break && v.f0_within_bounds(&self.settings)
        {
            // The cones alone first, when the unconstrained optimum keeps the bounds (else
            // they are likely active): their optimum is the answer when it keeps them too.
            let relaxed = &mut self.relaxed[variant];
            let (status, iterations) = relaxed.solve(&self.settings, &v)?;
            if matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved)
                && relaxed.keeps_bounds(&self.settings, &v)
            {
                return finish(
                    &self.settings,
                    relaxed,
                    &v,
                    tracking,
                    status,
                    relaxed_iterations + iterations,
                    relaxed_solves + 1,
                );
            }
            relaxed_iterations += iterations;
            relaxed_solves += 1;
        }
        let qp = match (tracking, swing) {
            (Tracking::LeastSquares, _) => &mut self.least_squares[variant],
            // Three feet in their internal forces, unless the contacts are collinear
            // (then the 4-foot rows, the swing foot pinned, decide).
            (Tracking::Exact, Some(j)) if v.set_internal(&three_feet(j)) => &mut self.exact[1 + j],
            (Tracking::Exact, _) => &mut self.exact[0],
        };
        if qp.form == Form::ExactInternal && v.f0_is_feasible(&self.settings) {
            // The point the unknowns are measured from, the least-norm solution of
            // `G f = w`, is the optimum without cones and bounds; inside every cone and
            // bound it is the optimum with them too: no solve is needed, and it is exact
            // (the solver's answer would differ by its tolerance).
            return Ok(v.unsolved_answer());
        }
        let (status, iterations) = qp.solve(&self.settings, &v)?;
        finish(
            &self.settings,
            qp,
            &v,
            tracking,
            status,
            relaxed_iterations + iterations,
            relaxed_solves + 1,
        )
    }
}

/// `Ok` for clarabel's `Solved` and `AlmostSolved`; [`WbcError::Infeasible`] for an
/// (almost) infeasible status, [`WbcError::SolverFailed`] for any other. Shared by the
/// stance-force and probe-cap SOCPs.
pub(crate) fn solved(status: SolverStatus) -> Result<()> {
    match status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(()),
        SolverStatus::PrimalInfeasible
        | SolverStatus::AlmostPrimalInfeasible
        | SolverStatus::DualInfeasible
        | SolverStatus::AlmostDualInfeasible => Err(WbcError::Infeasible { status }),
        _ => Err(WbcError::SolverFailed { status }),
    }
}

/// How far a normal force `f_n` (N) lies outside the normal-force bounds `[lo, hi]`, N
/// (0 inside).
fn bound_violation(lo: f64, hi: f64, f_n: f64) -> f64 {
    (lo - f_n).max(f_n - hi).max(0.0)
}

/// The forces of a solved problem: the status checked, each force polished into its cone
/// and bounds, the post-check applied.
fn finish(
    settings: &StanceForceSettings,
    qp: &Qp,
    v: &TickValues,
    tracking: Tracking,
    status: SolverStatus,
    iterations: u32,
    solves: u32,
) -> Result<StanceForces> {
    solved(status)?;
    let mut raw = [Vector3::zeros(); 4];
    for (k, &i) in qp.feet.iter().enumerate() {
        if v.stance[i] {
            raw[i] = qp.force(k, i, v);
        }
    }
    polished(settings, v, tracking, status, iterations, solves, &raw)
}

/// The answer of solved forces `raw` (world, N, per foot; a swing foot's is ignored):
/// each force polished into its cone and bounds, the post-check applied.
fn polished(
    settings: &StanceForceSettings,
    v: &TickValues,
    tracking: Tracking,
    status: SolverStatus,
    iterations: u32,
    solves: u32,
    raw: &[Vector3<f64>; 4],
) -> Result<StanceForces> {
    let mut f_W = [Vector3::zeros(); 4];
    let mut violation: f64 = 0.0;
    for i in (0..4).filter(|&i| v.stance[i]) {
        let f = raw[i];
        if !f.iter().all(|c| c.is_finite()) {
            return Err(WbcError::SolverFailed { status });
        }
        let (lo, hi) = (settings.min_normal_force_n, v.hi[i]);
        let f_n = v.n[i].dot(&f);
        let f_t_W = f - v.n[i] * f_n;
        let f_t = f_t_W.norm();
        let scale = f.norm().max(1.0);
        // With the apex moved by the force error's room (the inscribed pyramid's
        // moved set lies inside the round cone with the same apex).
        let f_a = f_n - v.apex[i];
        let viol = (f_t - v.mu[i] * f_a).max(bound_violation(lo, hi, f_n)) / scale;
        violation = violation.max(viol);
        // Polish: the interior-point solution may sit outside its cone or bounds by
        // the solver's feasibility tolerance (~1e-7 relative). Project it back, so
        // that every returned force is inside its cone; a larger violation is
        // rejected below.
        let f_n_p = f_n.clamp(lo, hi);
        let f_t_max = v.mu[i] * (f_n_p - v.apex[i]).max(0.0);
        let f = if f_t > f_t_max && f_t > 0.0 {
            v.n[i] * f_n_p + f_t_W * (f_t_max / f_t)
        } else {
            v.n[i] * f_n_p + f_t_W
        };
        f_W[i] = f;
    }
    let residual = v.wrench_of(&f_W) - v.w;
    let rel = residual.norm() / v.w.norm().max(1.0);
    let residual_bad = tracking == Tracking::Exact
        && rel.partial_cmp(&settings.exact_residual_rel) != Some(std::cmp::Ordering::Less);
    if violation > settings.max_violation_rel || residual_bad || !rel.is_finite() {
        return Err(WbcError::InaccurateSolution {
            status,
            residual: if tracking == Tracking::Exact {
                rel
            } else {
                0.0
            },
            violation_rel: violation,
        });
    }
    Ok(StanceForces {
        f_W,
        mu_used: v.mu,
        wrench_residual: residual,
        status,
        iterations,
        solves,
    })
}

use std::ops::{AddAssign, SubAssign};

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic stream in [0, 1) (no test dependency needed in the crate).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    /// The answer of `solve` (the unconstrained optimum when it is feasible, else the
    /// one-active-cone closed form when its optimum keeps every other constraint, else
    /// the cones-only relaxation when its optimum keeps the bounds, else the bounded
    /// problem)
    /// equals the bounded problem's own optimum: on 600 seeded least-squares problems with
    /// 3 and 4 feet, tilts to 0.5 rad, mu 0.2–1.0 and a floor of 1 or 30 N (so that the
    /// lower bound is often active), every answer has the bounded optimum's cost (to 1e-6
    /// relative) and wrench (to 1e-3 N) and keeps its floor, and each path is taken at
    /// least once.
    #[test]
    fn fast_paths_give_the_bounded_optimum() {
        let mut rng = Lcg(7);
        let mut paths = [0usize; 4];
        let mut worst_relaxed = f64::NEG_INFINITY;
        for case in 0..600 {
            let settings = StanceForceSettings {
                cone_mode: ConeMode::Nominal,
                min_normal_force_n: if case % 2 == 0 { 1.0 } else { 30.0 },
                ..Default::default()
            };
            let mut solver = StanceForceSolver::new(settings.clone()).unwrap();
            let swing = (case % 3 == 0).then_some(case % 4);
            let nominal = [(0.3, 0.2), (0.3, -0.2), (-0.3, 0.2), (-0.3, -0.2)];
            let contacts: [Option<StanceContact>; 4] = std::array::from_fn(|i| {
                let (tilt, az, mu) = (
                    rng.range(0.0, 0.5),
                    rng.range(0.0, std::f64::consts::TAU),
                    rng.range(0.2, 1.0),
                );
                let n = Vector3::new(tilt.sin() * az.cos(), tilt.sin() * az.sin(), tilt.cos());
                let p = Vector3::new(
                    nominal[i].0 + rng.range(-0.05, 0.05),
                    nominal[i].1 + rng.range(-0.05, 0.05),
                    -0.45 + rng.range(-0.05, 0.05),
                );
                (swing != Some(i)).then(|| StanceContact {
                    p_WF: p,
                    cone: FrictionCone::exact(n, mu).unwrap(),
                })
            });
            let w = Vector6::new(
                rng.range(-60.0, 60.0),
                rng.range(-60.0, 60.0),
                rng.range(150.0, 450.0),
                rng.range(-30.0, 30.0),
                rng.range(-30.0, 30.0),
                rng.range(-10.0, 10.0),
            );
            let problem = StanceProblem {
                contacts,
                p_WCom: Vector3::zeros(),
                wrench_des: w,
                external: &[],
                tracking: Tracking::LeastSquares,
            };
            let Ok(fast) = solver.solve(&problem) else {
                continue;
            };
            // The same tick's values, solved with the bound rows.
            let mut v = TickValues::nominal();
            for i in 0..4 {
                v.stance[i] = false;
                if let Some(c) = &problem.contacts[i] {
                    let (n, t1, t2, mu) =
                        cone_terms(ConeMode::Nominal, 0.0, Leg::ALL[i], c).unwrap();
                    (v.n[i], v.t1[i], v.t2[i], v.mu[i]) = (n, t1, t2, mu);
                    v.apex[i] = 0.0;
                    v.r[i] = c.p_WF;
                    v.stance[i] = true;
                }
            }
            v.w = w;
            v.set_unconstrained_optimum(&settings.wrench_weights, settings.regularization)
                .unwrap();
            let variant = swing.map_or(0, |j| 1 + j);
            let qp = &mut solver.least_squares[variant];
            let (status, iterations) = qp.solve(&settings, &v).unwrap();
            let bounded = finish(
                &settings,
                qp,
                &v,
                Tracking::LeastSquares,
                status,
                iterations,
                1,
            )
            .unwrap();
            // Both answers are optimal to the solver's tolerance: their costs agree and so
            // do their wrenches. (The individual forces agree only to what the cost's
            // flattest directions, the squeezes held by `eps` alone, let a stop at the gap
            // tolerance leave: up to `sqrt(2 gap / eps)`, measured here at ~0.01 N.)
            let cost = |f: &[Vector3<f64>; 4]| {
                let r = v.wrench_of(f) - v.w;
                let wr: f64 = (0..6)
                    .map(|k| settings.wrench_weights[k] * r[k] * r[k])
                    .sum();
                0.5 * wr
                    + 0.5
                        * settings.regularization
                        * f.iter().map(|x| x.norm_squared()).sum::<f64>()
            };
            let (jf, jb) = (cost(&fast.f_W), cost(&bounded.f_W));
            assert!(
                jf <= jb + 1e-6 * jb.max(1.0),
                "case {case}: cost {jf} against the bounded {jb}"
            );
            let dw = (v.wrench_of(&fast.f_W) - v.wrench_of(&bounded.f_W)).norm();
            assert!(dw < 1e-3, "case {case}: wrenches {dw} apart");
            for i in (0..4).filter(|&i| v.stance[i]) {
                let f_n = v.n[i].dot(&fast.f_W[i]);
                assert!(
                    f_n >= settings.min_normal_force_n - 1e-9,
                    "case {case}: {f_n} N"
                );
            }
            let f0_feasible = v.f0_is_feasible(&settings);
            paths[if f0_feasible {
                0
            } else if fast.solves == 0 {
                // The one-active-cone closed form: exactly one cone holds the force on
                // its surface, the others and every bound have room.
                let on_surface = (0..4)
                    .filter(|&i| v.stance[i])
                    .filter(|&i| {
                        let f = fast.f_W[i];
                        let f_n = v.n[i].dot(&f);
                        let gap = v.mu[i] * f_n - (f - v.n[i] * f_n).norm();
                        gap <= 1e-9 * f.norm().max(1.0)
                    })
                    .count();
                assert_eq!(
                    on_surface, 1,
                    "case {case}: closed form with {on_surface} active"
                );
                // The closed form is the exact optimum: clarabel's (feasible, polished)
                // answer costs no less, to rounding.
                assert!(
                    jf <= jb * (1.0 + 1e-12),
                    "case {case}: closed form {jf} above clarabel's {jb}"
                );
                1
            } else if fast.iterations < iterations + 1 && v.f0_within_bounds(&settings) {
                // The cones-only relaxation (polished to its exact optimum by default):
                // no costlier than clarabel's answer to the bounded problem.
                worst_relaxed = worst_relaxed.max((jf - jb) / jb.max(1e-12));
                2
            } else {
                3
            }] += 1;
        }
        println!(
            "unsolved, one cone, relaxed, bounded: {paths:?}; relaxed answers' cost at most \
             {worst_relaxed:.1e} relative above clarabel's bounded one"
        );
        // Measured 1.1e-9: clarabel's answer meets its cones to its feasibility tolerance
        // only, which can buy it that little cost.
        assert!(worst_relaxed <= 1e-8, "{worst_relaxed}");
        assert!(paths.iter().all(|&p| p > 0), "{paths:?}");
    }
}
