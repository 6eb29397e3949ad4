//! Zero-slip property tests of the stance-force SOCP (10 000 random instances in all):
//! 3 or 4 stance feet on wedges tilted up to 0.5 rad in random directions, mu in
//! [0.2, 1.0], random wrenches. Every returned force lies inside its cone; in the
//! shrunk mode inside every true cone the estimate allows; a feasible exact wrench is
//! tracked to 1e-6 relative; an infeasible hard request is reported, never answered.
#![allow(non_snake_case, clippy::needless_range_loop)]

mod common;

use std::cell::RefCell;

use common::{Instance, foot_strategy, force_in_cone, instance, rotate_away, wrench_strategy};
use haptic_foothold::FrictionCone;
use haptic_foothold::wbc::{
    ConeMode, StanceForceSettings, StanceForceSolver, StanceForces, StanceProblem, Tracking,
    WbcError,
};
use nalgebra::{Vector3, Vector6};
use proptest::prelude::*;

const CASES: u32 = 2500;

thread_local! {
    static NOMINAL: RefCell<StanceForceSolver> = RefCell::new(
        StanceForceSolver::new(StanceForceSettings { cone_mode: ConeMode::Nominal, ..Default::default() }).unwrap(),
    );
    static SHRUNK: RefCell<StanceForceSolver> =
        RefCell::new(StanceForceSolver::new(StanceForceSettings::default()).unwrap());
}

fn swing_of(three: bool, which: usize) -> Option<usize> {
    three.then_some(which)
}

fn problem(inst: &Instance, w: Vector6<f64>, tracking: Tracking) -> StanceProblem<'static> {
    StanceProblem {
        contacts: inst.contacts,
        p_WCom: inst.p_WCom,
        wrench_des: w,
        external: &[],
        tracking,
    }
}

/// Every stance force inside its cone (with the coefficient used) and bounds; swing zero.
fn check_cones(
    inst: &Instance,
    sol: &StanceForces,
    settings: &StanceForceSettings,
) -> Result<(), TestCaseError> {
    for i in 0..4 {
        let f = sol.f_W[i];
        match &inst.contacts[i] {
            None => prop_assert_eq!(f, Vector3::zeros()),
            Some(c) => {
                let cone =
                    FrictionCone::exact(c.cone.normal().into_inner(), sol.mu_used[i]).unwrap();
                let margin = cone.margin(&f);
                prop_assert!(
                    margin >= -1e-7 * f.norm(),
                    "foot {} margin {:e} |f| {}",
                    i,
                    margin,
                    f.norm()
                );
                let f_n = c.cone.normal().dot(&f);
                prop_assert!(f_n >= settings.min_normal_force_n * (1.0 - 1e-7) - 1e-7);
                prop_assert!(f_n <= settings.max_normal_force_n * (1.0 + 1e-7));
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    /// Nominal mode, random wrenches: always solved (least squares), every force in its cone.
    #[test]
    fn nominal_forces_stay_inside_their_cones(
        feet in prop::array::uniform4(foot_strategy()),
        three in any::<bool>(), which in 0usize..4,
        w in wrench_strategy(),
    ) {
        let inst = instance(&feet, swing_of(three, which), 0.0);
        NOMINAL.with(|s| {
            let mut s = s.borrow_mut();
            let sol = s.solve(&problem(&inst, w, Tracking::LeastSquares));
            prop_assert!(sol.is_ok(), "{:?}", sol);
            let sol = sol.unwrap();
            for i in 0..4 {
                if let Some(c) = &inst.contacts[i] { prop_assert_eq!(sol.mu_used[i], c.cone.mu()); }
            }
            check_cones(&inst, &sol, s.settings())
        })?;
    }

    /// Shrunk mode: every force is inside every true cone whose normal lies within
    /// delta of the estimate (sampled inside and on the boundary of that set) and
    /// whose coefficient is at least the estimate's.
    #[test]
    fn shrunk_forces_are_safe_in_every_admissible_true_cone(
        feet in prop::array::uniform4(foot_strategy()),
        three in any::<bool>(), which in 0usize..4,
        delta_frac in 0.0..0.9f64,
        w in wrench_strategy(),
        true_cones in prop::collection::vec((0.0..1.0f64, 0.0..std::f64::consts::TAU, 0.0..1.0f64), 8),
    ) {
        let inst = instance(&feet, swing_of(three, which), delta_frac);
        SHRUNK.with(|s| {
            let mut s = s.borrow_mut();
            let sol = s.solve(&problem(&inst, w, Tracking::LeastSquares));
            prop_assert!(sol.is_ok(), "{:?}", sol);
            let sol = sol.unwrap();
            check_cones(&inst, &sol, s.settings())?;
            for i in 0..4 {
                let Some(c) = &inst.contacts[i] else { continue };
                prop_assert!((sol.mu_used[i] - c.cone.shrunk_mu().unwrap()).abs() < 1e-15);
                let f = sol.f_W[i];
                let delta = c.cone.angle_error_bound();
                for (k, &(s_angle, phi, s_mu)) in true_cones.iter().enumerate() {
                    // Half of the samples on the boundary of the delta set, with mu* = mu.
                    let (angle, mu_true) = if k % 2 == 0 {
                        (delta, c.cone.mu())
                    } else {
                        (delta * s_angle, c.cone.mu() + (1.0 - c.cone.mu()) * s_mu)
                    };
                    let n_true = rotate_away(&c.cone, angle, phi);
                    let truth = FrictionCone::exact(n_true, mu_true).unwrap();
                    let margin = truth.margin(&f);
                    prop_assert!(margin >= -1e-7 * f.norm(),
                        "foot {} true-cone margin {:e}, |f| {}, delta {}", i, margin, f.norm(), delta);
                }
            }
            Ok(())
        })?;
    }

    /// A wrench made of forces inside the cones (plus, half the time, a known external
    /// force) is tracked: least squares to 1e-6 relative, and the exact request solved.
    #[test]
    fn feasible_wrenches_are_tracked(
        feet in prop::array::uniform4(foot_strategy()),
        three in any::<bool>(), which in 0usize..4,
        samples in prop::array::uniform4((5.0..250.0f64, 0.0..0.999f64, 0.0..std::f64::consts::TAU)),
        ext in proptest::option::of((prop::array::uniform3(-60.0..60.0f64), prop::array::uniform3(-0.5..0.5f64))),
    ) {
        let inst = instance(&feet, swing_of(three, which), 0.0);
        let mut f = [Vector3::zeros(); 4];
        for i in 0..4 {
            if let Some(c) = &inst.contacts[i] {
                let (f_n, rho, phi) = samples[i];
                f[i] = force_in_cone(&c.cone, c.cone.mu(), f_n, rho, phi);
            }
        }
        let mut w = common::wrench_of(&inst.contacts, &f, &inst.p_WCom);
        let external = ext.map(|(fe, pe)| haptic_foothold::wbc::ExternalForce {
            p_W: Vector3::from(pe), f_W: Vector3::from(fe),
        });
        let ext_slice: Vec<_> = external.into_iter().collect();
        for e in &ext_slice {
            let t = (e.p_W - inst.p_WCom).cross(&e.f_W);
            for k in 0..3 { w[k] += e.f_W[k]; w[3 + k] += t[k]; }
        }
        NOMINAL.with(|s| {
            let mut s = s.borrow_mut();
            for tracking in [Tracking::LeastSquares, Tracking::Exact] {
                let pb = StanceProblem { external: &ext_slice, ..problem(&inst, w, tracking) };
                let sol = s.solve(&pb);
                prop_assert!(sol.is_ok(), "{:?}: {:?}", tracking, sol);
                let sol = sol.unwrap();
                check_cones(&inst, &sol, s.settings())?;
                // Residual recomputed here from the returned forces.
                let mut got = common::wrench_of(&inst.contacts, &sol.f_W, &inst.p_WCom);
                for e in &ext_slice {
                    let t = (e.p_W - inst.p_WCom).cross(&e.f_W);
                    for k in 0..3 { got[k] += e.f_W[k]; got[3 + k] += t[k]; }
                }
                let rel = (got - w).norm() / w.norm();
                prop_assert!(rel < 1e-6, "{:?}: relative residual {:e}", tracking, rel);
            }
            Ok(())
        })?;
    }

    /// A wrench that a separating certificate proves infeasible: the exact request is
    /// reported infeasible (never answered with a force); least squares still returns
    /// forces inside the cones.
    #[test]
    fn infeasible_hard_requests_are_reported(
        feet in prop::array::uniform4(foot_strategy()),
        three in any::<bool>(), which in 0usize..4,
        lam in prop::array::uniform5(-1.0..1.0f64),
        w0 in wrench_strategy(),
        gap in 0.01..0.5f64,
    ) {
        let inst = instance(&feet, swing_of(three, which), 0.0);
        // lambda = (lambda_F, lambda_tau) with g_i = lambda_F + lambda_tau x r_i in every dual cone,
        // so lambda . (G f) >= 0 for every admissible f.
        let mut scale = 1.0;
        let lambda = loop {
            let lf = Vector3::new(0.5 * lam[0] * scale, 0.5 * lam[1] * scale, 1.0);
            let lt = Vector3::new(lam[2], lam[3], lam[4]) * scale;
            let ok = inst.contacts.iter().flatten().all(|c| {
                let g = lf + lt.cross(&(c.p_WF - inst.p_WCom));
                let n = c.cone.normal().into_inner();
                let g_n = n.dot(&g);
                c.cone.mu() * (g - n * g_n).norm() <= g_n
            });
            if ok { break Vector6::new(lf.x, lf.y, lf.z, lt.x, lt.y, lt.z); }
            scale *= 0.5;
        };
        let delta = gap * lambda.norm() * (w0.norm() + 100.0);
        let w: Vector6<f64> = w0 - lambda * ((lambda.dot(&w0) + delta) / lambda.norm_squared());
        prop_assert!(lambda.dot(&w) < 0.0);
        NOMINAL.with(|s| {
            let mut s = s.borrow_mut();
            let hard = s.solve(&problem(&inst, w, Tracking::Exact));
            prop_assert!(matches!(hard, Err(WbcError::Infeasible { .. })), "{:?}", hard);
            let soft = s.solve(&problem(&inst, w, Tracking::LeastSquares));
            prop_assert!(soft.is_ok(), "{:?}", soft);
            check_cones(&inst, &soft.unwrap(), s.settings())
        })?;
    }
}
