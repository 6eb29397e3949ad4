//! The slide normal-force cap of a probing foot, as one clarabel SOCP per slide direction.
//!
//! While a probing foot slides on a foothold it presses with a normal force `s` (N) along
//! the foothold's outward normal `n` and drags with a tangential force `ratio · s` along a
//! unit slide direction `t ⟂ n` (world frame). The ground's reaction **on the robot** at
//! the probe's contact point `p` (m, world) is then
//!
//! ```text
//! f_ext(s) = s (n - ratio t) = s e,        e = n - ratio t.
//! ```
//!
//! The other (stance) feet must keep the trunk's wrench while it acts: with `r_i = p_i - c`
//! about the centre of mass `c`, `G = [I ...; [r_i]x ...]` (6×12, columns of a swing foot
//! zero) and `g = [e; (p - c) × e]`, the ground reaction forces `f = [f_LF; f_RF; f_LH; f_RH]`
//! (N, world, on the robot) must satisfy the **exact** wrench balance
//!
//! ```text
//! G f + g s = w,        w = w_des - w_other   ([N; N·m] about c, world)
//! ```
//!
//! where `w_other` is the wrench of the other known external forces, with every stance
//! force in its cone `||f_i - (n_i·f_i) n_i|| <= mu_i n_i·f_i` and
//! `f_min <= n_i·f_i <= f_max` (the same cones, [`super::ConeMode`], [`FrictionModel`] and bounds
//! as [`super::StanceForceSolver`] with [`super::Tracking::Exact`]).
//!
//! **What is maximised.** The feasible set of `s` is an interval (the projection of a
//! convex set). The slide ramps the normal force up from zero, so the cap is the largest
//! `s` in `[0, s_max]` such that *every* force of the ramp `[0, s]` can be held; by
//! convexity that is the case exactly when `0` and `s` both are. The SOCP therefore carries
//! two force blocks, `f⁰` for `s = 0` and `f¹` for the cap, and solves
//!
//! ```text
//! minimise   -s + ½ eps ||f⁰||²
//! subject to G f⁰ = w,  G f¹ + g s = w,  0 <= s <= s_max,
//!            f⁰_i and f¹_i in cone i and within the normal-force bounds.
//! ```
//!
//! The blocks share no constraint, so the answer is the largest feasible `s` of the
//! single-block problem whenever `s = 0` is feasible, and the problem is infeasible
//! ([`WbcError::Infeasible`]) exactly when `s = 0` is (a stance that needs the probe's
//! push to stand is not a stance to start a slide from). The regulariser acts on `f⁰`
//! only (it fixes that block's squeeze forces and does not bias `s`); `f¹` has no
//! quadratic term, so the maximum is not traded against force size.
//!
//! **clarabel conventions** (DESIGN.md): `P` upper triangle only (here diagonal), each
//! friction cone one 3-dim second-order cone `-[mu nᵀ; t1ᵀ; t2ᵀ] f_i + s = 0` (scalar
//! first), `verbose` and presolve off, a fixed sparsity pattern set up once in
//! [`ProbeCapSolver::new`]: every foot keeps its rows in both blocks whether it is in
//! stance or not (a swing foot's columns of `G` are zero and its bounds are
//! `0 <= n·f <= 1 N`). Each [`ProbeCapSolver::max_normal_force`] only rewrites the values
//! of `A` and `b` (`update_A`, `update_b`).
//!
//! **Post-check.** As in the stance-force SOCP, each block's forces are checked against
//! their cones and bounds (violation relative to `max(|f_i|, 1 N)` at most
//! [`StanceForceSettings::max_violation_rel`]), projected into them, and their wrench
//! residual `||G f + g s - w|| / max(||w||, 1)` must be below
//! [`StanceForceSettings::exact_residual_rel`]. A solution that fails is not returned
//! ([`WbcError::InaccurateSolution`]). A passing cap is reduced by
//! [`ProbeCapSolver::BACKOFF_REL`] of `s_max` (1e-6 of it, 1 mN for `s_max` = 1000 N)
//! before it is returned, so that it does not sit above the true maximum by the
//! solver's feasibility tolerance.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{Unit, Vector3, Vector6};

use super::Leg;
use super::csc::{CscLayout, Emitter};
use super::error::{Result, WbcError, finite_all, in_range};
use super::socp::{
    ExternalForce, FrictionModel, StanceContact, StanceForceSettings, apex_offset, clarabel_solver,
    cone_terms,
};

/// One probe-cap problem: the stance, the trunk's wrench, and the probing foot's slide.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeCapProblem<'a> {
    /// The stance feet, indexed by [`Leg::index`]; `None` for a swing foot (the probing
    /// foot is one of them). At least one must be `Some`.
    pub contacts: [Option<StanceContact>; 4],
    /// Centre of mass, world, m (the moment point of the wrench).
    pub p_WCom: Vector3<f64>,
    /// Desired total wrench on the robot from the ground, the probe and the other known
    /// external forces, about the COM, world frame: `[force (N); torque (N·m)]`.
    pub wrench_des: Vector6<f64>,
    /// The probe's contact point, world, m.
    pub p_W: Vector3<f64>,
    /// The foothold's outward surface normal `n` at the probe, world, unit (to 1e-6).
    pub normal_W: Unit<Vector3<f64>>,
    /// The slide direction `t` of the probing foot, world, unit and orthogonal to
    /// `normal_W` (both to 1e-6). The tangential reaction on the robot is `-ratio s t`.
    pub slide_dir_W: Unit<Vector3<f64>>,
    /// Tangential to normal force ratio of the slide, dimensionless, `>= 0`.
    pub ratio: f64,
    /// Largest normal force `s_max` the probe may use, N, `> 0`.
    pub max_normal_force_n: f64,
    /// Other known external forces on the robot (their wrench is subtracted from the
    /// request, as [`super::StanceProblem::external`]).
    pub other_external: &'a [ExternalForce],
}

/// The rows and columns of the SOCP for `blocks` force blocks (2: `f⁰` and `f¹`, the whole
/// ramp; 1: `f¹` alone, the cap only): unknowns `[f⁰; f¹; s]`, rows: the equalities (6 per
/// block), the normal-force bounds (2 per foot per block), the two bounds of `s`, then the
/// cones (3 per foot per block) or pyramid faces (4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Layout {
    blocks: usize,
}

impl Layout {
    const fn num_vars(self) -> usize {
        12 * self.blocks + 1
    }
    const fn s_col(self) -> usize {
        12 * self.blocks
    }
    const fn eq_rows(self) -> usize {
        6 * self.blocks
    }
    const fn bound_row0(self) -> usize {
        self.eq_rows()
    }
    const fn s_row0(self) -> usize {
        self.bound_row0() + 8 * self.blocks
    }
    const fn face_row0(self) -> usize {
        self.s_row0() + 2
    }
    /// The block that carries the probe's force (the last).
    const fn cap_block(self) -> usize {
        self.blocks - 1
    }
    fn num_rows(self, model: FrictionModel) -> usize {
        match model {
            FrictionModel::Cone => self.face_row0() + 12 * self.blocks,
            FrictionModel::InscribedPyramid => self.face_row0() + 16 * self.blocks,
        }
    }
}

/// Upper normal-force bound of a swing foot's (decoupled) rows, N.
const SWING_MAX_NORMAL_FORCE_N: f64 = 1.0;
/// Tolerance of the unit length and orthogonality of the probe's directions.
const DIRECTION_TOL: f64 = 1e-6;

/// One problem's values in the solver's terms.
#[derive(Debug, Clone, Copy)]
struct Values {
    n: [Vector3<f64>; 4],
    t1: [Vector3<f64>; 4],
    t2: [Vector3<f64>; 4],
    mu: [f64; 4],
    /// Per foot: the apex offset of the force error's room, N ([`super::apex_offset`]).
    apex: [f64; 4],
    r: [Vector3<f64>; 4],
    stance: [bool; 4],
    /// `[e; (p - c) × e]`, the wrench of the probe's reaction per newton of `s`.
    g: Vector6<f64>,
    /// `w_des - w_other`.
    w: Vector6<f64>,
    s_max: f64,
}

impl Values {
    fn nominal() -> Self {
        Self {
            n: [Vector3::z(); 4],
            t1: [Vector3::x(); 4],
            t2: [Vector3::y(); 4],
            mu: [0.7; 4],
            apex: [0.0; 4],
            r: [
                Vector3::new(0.3, 0.2, -0.45),
                Vector3::new(0.3, -0.2, -0.45),
                Vector3::new(-0.3, 0.2, -0.45),
                Vector3::new(-0.3, -0.2, -0.45),
            ],
            stance: [true, true, true, false],
            g: Vector6::new(0.3, 0.0, 1.0, 0.2, -0.3, 0.1),
            w: Vector6::new(0.0, 0.0, 350.0, 0.0, 0.0, 0.0),
            s_max: 100.0,
        }
    }
}

/// The probe-cap SOCP with its clarabel solver, set up once and reused.
pub struct ProbeCapSolver {
    settings: StanceForceSettings,
    solver: DefaultSolver<f64>,
    a: CscLayout,
    b: Vec<f64>,
    layout: Layout,
}

impl std::fmt::Debug for ProbeCapSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ProbeCapSolver")
            .field("settings", &self.settings)
            .field("nnz_A", &self.a.len())
            .field("m", &self.b.len())
            .finish()
    }
}

/// Emits the entries of `A` (always the same pattern, in the same order).
fn emit_A(l: Layout, model: FrictionModel, v: &Values, e: &mut Emitter<'_>) {
    for block in 0..l.blocks {
        let eq = 6 * block;
        for i in 0..4 {
            let col = 12 * block + 3 * i;
            let (r, on) = (v.r[i], if v.stance[i] { 1.0 } else { 0.0 });
            // Columns of G for f_i: force rows identity, torque rows [r]x.
            e.push(eq, col, on);
            e.push(eq + 4, col, r.z * on);
            e.push(eq + 5, col, -r.y * on);
            e.push(eq + 1, col + 1, on);
            e.push(eq + 3, col + 1, -r.z * on);
            e.push(eq + 5, col + 1, r.x * on);
            e.push(eq + 2, col + 2, on);
            e.push(eq + 3, col + 2, r.y * on);
            e.push(eq + 4, col + 2, -r.x * on);
            // Bounds: n·f <= f_max, -n·f <= -f_min.
            let brow = l.bound_row0() + 8 * block + 2 * i;
            for c in 0..3 {
                e.push(brow, col + c, v.n[i][c]);
                e.push(brow + 1, col + c, -v.n[i][c]);
            }
            match model {
                FrictionModel::Cone => {
                    let row = l.face_row0() + 12 * block + 3 * i;
                    for c in 0..3 {
                        e.push(row, col + c, -v.mu[i] * v.n[i][c]);
                        e.push(row + 1, col + c, -v.t1[i][c]);
                        e.push(row + 2, col + c, -v.t2[i][c]);
                    }
                }
                FrictionModel::InscribedPyramid => {
                    let row = l.face_row0() + 16 * block + 4 * i;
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
    // The probe's column: its wrench in the cap block's equality rows, and its bounds.
    for k in 0..6 {
        e.push(6 * l.cap_block() + k, l.s_col(), v.g[k]);
    }
    e.push(l.s_row0(), l.s_col(), 1.0);
    e.push(l.s_row0() + 1, l.s_col(), -1.0);
}

/// Writes `b`.
fn fill_b(l: Layout, settings: &StanceForceSettings, v: &Values, b: &mut [f64]) {
    for block in 0..l.blocks {
        for k in 0..6 {
            b[6 * block + k] = v.w[k];
        }
    }
    for block in 0..l.blocks {
        for i in 0..4 {
            // A swing foot: `0 <= n·f <= 1 N` (see the stance-force SOCP: a bound
            // `n·f <= 0` would leave the feasible set without interior).
            let (lo, hi) = if v.stance[i] {
                (settings.min_normal_force_n, settings.max_normal_force_n)
            } else {
                (0.0, SWING_MAX_NORMAL_FORCE_N)
            };
            let row = l.bound_row0() + 8 * block + 2 * i;
            b[row] = hi;
            b[row + 1] = -lo;
        }
    }
    b[l.s_row0()] = v.s_max;
    b[l.s_row0() + 1] = 0.0;
    for x in b.iter_mut().skip(l.face_row0()) {
        *x = 0.0;
    }
    // Each cone's apex moved along its normal by the force error's room
    // ([`super::apex_offset`]): `mu (n·f - d) >= ||f_t||`, each pyramid face
    // `k (n·f - d) >= ±t·f`.
    for block in 0..l.blocks {
        for i in 0..4 {
            match settings.friction_model {
                FrictionModel::Cone => {
                    b[l.face_row0() + 12 * block + 3 * i] = -v.mu[i] * v.apex[i];
                }
                FrictionModel::InscribedPyramid => {
                    let k = v.mu[i] * std::f64::consts::FRAC_1_SQRT_2;
                    let row = l.face_row0() + 16 * block + 4 * i;
                    for x in &mut b[row..row + 4] {
                        *x = -k * v.apex[i];
                    }
                }
            }
        }
    }
}

impl ProbeCapSolver {
    /// Fraction of `s_max` by which a cap that passed the post-check is reduced before
    /// it is returned (1e-6: 1 mN for `s_max` = 1000 N), so that the clarabel solution's
    /// feasibility error (tolerance [`StanceForceSettings::tol_feas`]) cannot put the cap
    /// above the true maximum.
    pub const BACKOFF_REL: f64 = 1e-6;

    /// Validates the settings (the same as the stance-force SOCP's, whose cones, cone
    /// mode, friction model, normal-force bounds, tolerances and post-check limits are
    /// used) and sets up the solver.
    ///
    /// # Errors
    /// The errors of [`StanceForceSettings::validate`], or [`WbcError::SolverSetup`].
    pub fn new(settings: StanceForceSettings) -> Result<Self> {
        Self::with_layout(settings, Layout { blocks: 2 })
    }

    /// A solver for the cap alone: the largest `s` at which the stance holds, without the
    /// `f⁰` block (13 unknowns instead of 25, about half the work). Exact when the caller
    /// has checked that the stance holds at `s = 0` (e.g. an exact-wrench
    /// [`super::StanceForceSolver`] solve without the probe): the feasible set of `s` is an
    /// interval, so the whole ramp `[0, s]` is then feasible. A stance that only holds with
    /// the probe's push is *not* reported by this solver.
    ///
    /// # Errors
    /// As [`ProbeCapSolver::new`].
    pub fn at_cap_only(settings: StanceForceSettings) -> Result<Self> {
        Self::with_layout(settings, Layout { blocks: 1 })
    }

    fn with_layout(settings: StanceForceSettings, l: Layout) -> Result<Self> {
        settings.validate()?;
        let m = l.num_rows(settings.friction_model);
        let v = Values::nominal();
        let mut rec = Emitter::Record(Vec::new());
        emit_A(l, settings.friction_model, &v, &mut rec);
        let entries = match rec {
            Emitter::Record(e) => e,
            Emitter::Write { .. } => Vec::new(),
        };
        let n = l.num_vars();
        let (A, a) = CscLayout::build(m, n, &entries);
        let mut b = vec![0.0; m];
        fill_b(l, &settings, &v, &mut b);
        // P: eps on f⁰ only (upper triangle: diagonal only); none for the cap alone (a
        // regulariser on f¹ would trade s against force size).
        let eps = settings.regularization;
        let reg = if l.blocks == 2 { 12 } else { 0 };
        let P = CscMatrix::new(
            n,
            n,
            (0..=n).map(|k| k.min(reg)).collect(),
            (0..reg).collect(),
            vec![eps; reg],
        );
        let mut q = vec![0.0; n];
        q[l.s_col()] = -1.0;
        let mut cones = vec![SupportedConeT::ZeroConeT(l.eq_rows())];
        let bounds = 8 * l.blocks + 2;
        match settings.friction_model {
            FrictionModel::Cone => {
                cones.push(SupportedConeT::NonnegativeConeT(bounds));
                cones.extend(std::iter::repeat_n(
                    SupportedConeT::SecondOrderConeT(3),
                    4 * l.blocks,
                ));
            }
            FrictionModel::InscribedPyramid => {
                cones.push(SupportedConeT::NonnegativeConeT(bounds + 16 * l.blocks));
            }
        }
        let solver = clarabel_solver(&settings, &settings.numerics, &P, &q, &A, &b, &cones)?;
        Ok(Self {
            settings,
            solver,
            a,
            b,
            layout: l,
        })
    }

    /// The settings in use.
    pub fn settings(&self) -> &StanceForceSettings {
        &self.settings
    }

    /// clarabel's interior-point iterations in the last [`ProbeCapSolver::max_normal_force`]
    /// that reached the solver (0 before the first).
    pub fn iterations(&self) -> u32 {
        self.solver.solution.iterations
    }

    /// The largest normal force `s` (N) in `[0, max_normal_force_n]` that the probe may
    /// press with along `normal_W` while dragging `ratio · s` along `slide_dir_W`, such
    /// that the stance feet hold the desired wrench exactly, inside their cones and
    /// normal-force bounds, for every force of the ramp `[0, s]` (see the module
    /// documentation). One SOCP; allocates nothing beyond clarabel's own work.
    ///
    /// # Errors
    /// [`WbcError::NonFinite`] or [`WbcError::OutOfRange`] naming the field for bad input
    /// (NaN or infinite values, `ratio < 0`, `max_normal_force_n <= 0`, directions not
    /// unit or not orthogonal to 1e-6); [`WbcError::NoStanceFoot`];
    /// [`WbcError::ConeTooUncertain`] in [`super::ConeMode::Shrunk`];
    /// [`WbcError::Infeasible`] with clarabel's status when even `s = 0` is infeasible;
    /// [`WbcError::SolverFailed`] for another unsuccessful status;
    /// [`WbcError::InaccurateSolution`] when the solution fails the post-check. The
    /// solver stays usable after any error.
    pub fn max_normal_force(&mut self, problem: &ProbeCapProblem<'_>) -> Result<f64> {
        let v = self.values(problem)?;
        let status = self.solve(&v)?;
        super::socp::solved(status)?;
        let x = &self.solver.solution.x;
        let l = self.layout;
        let s_raw = x[l.s_col()];
        if !s_raw.is_finite() {
            return Err(WbcError::SolverFailed { status });
        }
        let s = s_raw.clamp(0.0, v.s_max);
        let mut violation: f64 = 0.0;
        let mut residual: f64 = 0.0;
        for block in 0..l.blocks {
            let mut wrench = Vector6::zeros();
            for i in 0..4 {
                if !v.stance[i] {
                    continue;
                }
                let k = 12 * block + 3 * i;
                let f = Vector3::new(x[k], x[k + 1], x[k + 2]);
                let (f, viol) = self
                    .project(&v, i, &f)
                    .ok_or(WbcError::SolverFailed { status })?;
                violation = violation.max(viol);
                wrench.fixed_rows_mut::<3>(0).add_assign(&f);
                wrench.fixed_rows_mut::<3>(3).add_assign(&v.r[i].cross(&f));
            }
            if block == l.cap_block() {
                wrench += v.g * s;
            }
            let rel = (wrench - v.w).norm() / v.w.norm().max(1.0);
            residual = if rel.is_finite() {
                residual.max(rel)
            } else {
                f64::INFINITY
            };
        }
        let residual_bad = residual.partial_cmp(&self.settings.exact_residual_rel)
            != Some(std::cmp::Ordering::Less);
        if violation > self.settings.max_violation_rel || residual_bad {
            return Err(WbcError::InaccurateSolution {
                status,
                residual,
                violation_rel: violation,
            });
        }
        Ok((s - Self::BACKOFF_REL * v.s_max).max(0.0))
    }

    /// Checks and converts the problem; touches nothing of the solver.
    fn values(&self, problem: &ProbeCapProblem<'_>) -> Result<Values> {
        finite_all("COM position", problem.p_WCom.iter())?;
        finite_all("desired wrench", problem.wrench_des.iter())?;
        finite_all("probe point p_W", problem.p_W.iter())?;
        finite_all("normal_W", problem.normal_W.iter())?;
        finite_all("slide_dir_W", problem.slide_dir_W.iter())?;
        in_range("ratio", problem.ratio, 0.0, 1e3, "[0, 1000]")?;
        in_range(
            "max_normal_force_n",
            problem.max_normal_force_n,
            f64::MIN_POSITIVE,
            1e7,
            "(0, 1e7] N",
        )?;
        let (lo, hi) = (1.0 - DIRECTION_TOL, 1.0 + DIRECTION_TOL);
        in_range(
            "normal_W length",
            problem.normal_W.norm(),
            lo,
            hi,
            "1 ± 1e-6",
        )?;
        in_range(
            "slide_dir_W length",
            problem.slide_dir_W.norm(),
            lo,
            hi,
            "1 ± 1e-6",
        )?;
        in_range(
            "normal_W · slide_dir_W",
            problem.normal_W.dot(&problem.slide_dir_W),
            -DIRECTION_TOL,
            DIRECTION_TOL,
            "[-1e-6, 1e-6]",
        )?;
        let e = problem.normal_W.into_inner() - problem.slide_dir_W.into_inner() * problem.ratio;
        let r_p = problem.p_W - problem.p_WCom;
        let mut v = Values {
            n: [Vector3::z(); 4],
            t1: [Vector3::x(); 4],
            t2: [Vector3::y(); 4],
            mu: [0.0; 4],
            apex: [0.0; 4],
            r: [Vector3::zeros(); 4],
            stance: [false; 4],
            g: Vector6::zeros(),
            w: problem.wrench_des,
            s_max: problem.max_normal_force_n,
        };
        v.g.fixed_rows_mut::<3>(0).copy_from(&e);
        v.g.fixed_rows_mut::<3>(3).copy_from(&r_p.cross(&e));
        for ext in problem.other_external {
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
                v.n[i] = n;
                v.t1[i] = t1;
                v.t2[i] = t2;
                v.mu[i] = mu;
                v.apex[i] = apex_offset(
                    self.settings.friction_model,
                    mu,
                    self.settings.force_error_n,
                    self.settings.max_normal_force_n,
                );
                v.r[i] = c.p_WF - problem.p_WCom;
                v.stance[i] = true;
            }
        }
        if !v.stance.iter().any(|&s| s) {
            return Err(WbcError::NoStanceFoot);
        }
        Ok(v)
    }

    /// Writes the values into the solver and solves.
    fn solve(&mut self, v: &Values) -> Result<SolverStatus> {
        let mut w = self.a.writer();
        emit_A(self.layout, self.settings.friction_model, v, &mut w);
        let count = w.count();
        if count != self.a.len() {
            return Err(WbcError::SolverSetup {
                message: format!(
                    "internal: {count} entries emitted, pattern has {}",
                    self.a.len()
                ),
            });
        }
        fill_b(self.layout, &self.settings, v, &mut self.b);
        let err = |e: clarabel::solver::DataUpdateError| WbcError::SolverSetup {
            message: e.to_string(),
        };
        self.solver.update_A(&self.a.nzval).map_err(err)?;
        self.solver.update_b(&self.b).map_err(err)?;
        self.solver.solve();
        Ok(self.solver.solution.status)
    }

    /// Foot `i`'s force projected into its cone (or pyramid) and bounds, and its
    /// violation before the projection relative to `max(|f|, 1 N)`; `None` if not finite.
    fn project(&self, v: &Values, i: usize, f: &Vector3<f64>) -> Option<(Vector3<f64>, f64)> {
        if !f.iter().all(|c| c.is_finite()) {
            return None;
        }
        let (lo, hi) = (
            self.settings.min_normal_force_n,
            self.settings.max_normal_force_n,
        );
        let n = v.n[i];
        let f_n = n.dot(f);
        let f_t_W = f - n * f_n;
        let scale = f.norm().max(1.0);
        let f_n_p = f_n.clamp(lo, hi);
        let (viol_t, f_t_p) = match self.settings.friction_model {
            FrictionModel::Cone => {
                let f_t = f_t_W.norm();
                let f_t_max = v.mu[i] * (f_n_p - v.apex[i]).max(0.0);
                let f_t_p = if f_t > f_t_max && f_t > 0.0 {
                    f_t_W * (f_t_max / f_t)
                } else {
                    f_t_W
                };
                (f_t - v.mu[i] * (f_n - v.apex[i]), f_t_p)
            }
            FrictionModel::InscribedPyramid => {
                let k = v.mu[i] * std::f64::consts::FRAC_1_SQRT_2;
                let (a1, a2) = (v.t1[i].dot(f), v.t2[i].dot(f));
                let lim = k * (f_n_p - v.apex[i]).max(0.0);
                (
                    a1.abs().max(a2.abs()) - k * (f_n - v.apex[i]),
                    v.t1[i] * a1.clamp(-lim, lim) + v.t2[i] * a2.clamp(-lim, lim),
                )
            }
        };
        let viol = viol_t.max(lo - f_n).max(f_n - hi).max(0.0) / scale;
        Some((n * f_n_p + f_t_p, viol))
    }
}

use std::ops::{AddAssign, SubAssign};
