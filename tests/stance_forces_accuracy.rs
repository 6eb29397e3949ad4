//! Accuracy and behaviour of the stance-force SOCP beyond the zero-slip properties:
//! internal (squeeze) forces against the closed-form least-squares solution, the
//! reused solver against a fresh one, swing feet, shrunk-mode and input errors.
#![allow(non_snake_case, clippy::needless_range_loop)]

mod common;

use common::{instance, nominal_foot};
use haptic_foothold::FrictionCone;
use haptic_foothold::wbc::{
    ConeMode, Leg, StanceContact, StanceForceSettings, StanceForceSolver, StanceProblem, Tracking,
    WbcError,
};
use nalgebra::{Matrix3, SMatrix, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn nominal_settings() -> StanceForceSettings {
    StanceForceSettings {
        cone_mode: ConeMode::Nominal,
        ..Default::default()
    }
}

fn random_feet(rng: &mut ChaCha8Rng, max_tilt: f64) -> [common::FootParams; 4] {
    std::array::from_fn(|_| {
        (
            rng.random_range(0.0..max_tilt),
            rng.random_range(0.0..std::f64::consts::TAU),
            rng.random_range(0.6..1.0),
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
        )
    })
}

/// `G` of the stance feet (6×12, zero columns for a swing foot): force rows identity,
/// torque rows `[p_i - p_Com]x`.
fn grasp_matrix(inst: &common::Instance) -> SMatrix<f64, 6, 12> {
    let mut G = SMatrix::<f64, 6, 12>::zeros();
    for i in 0..4 {
        if let Some(c) = &inst.contacts[i] {
            G.fixed_view_mut::<3, 3>(0, 3 * i)
                .copy_from(&Matrix3::identity());
            G.fixed_view_mut::<3, 3>(3, 3 * i)
                .copy_from(&(c.p_WF - inst.p_WCom).cross_matrix());
        }
    }
    G
}

/// The instance's problem for wrench `w` with no external force, solved.
fn solve(
    solver: &mut StanceForceSolver,
    inst: &common::Instance,
    w: Vector6<f64>,
    tracking: Tracking,
) -> Result<haptic_foothold::wbc::StanceForces, WbcError> {
    solver.solve(&StanceProblem {
        contacts: inst.contacts,
        p_WCom: inst.p_WCom,
        wrench_des: w,
        external: &[],
        tracking,
    })
}

/// Whether the 12-vector of forces `f` is strictly inside every stance foot's cone and
/// bounds (1 N of margin).
fn strictly_inside(
    inst: &common::Instance,
    f: &SMatrix<f64, 12, 1>,
    s: &StanceForceSettings,
) -> bool {
    (0..4).all(|i| match &inst.contacts[i] {
        None => true,
        Some(c) => {
            let f = f.fixed_rows::<3>(3 * i).into_owned();
            let f_n = c.cone.normal().dot(&f);
            c.cone.margin(&f) > 1.0
                && f_n > s.min_normal_force_n + 1.0
                && f_n < s.max_normal_force_n - 1.0
        }
    })
}

/// Where no cone or bound is active, the SOCP's answer is the unconstrained weighted
/// least-squares solution `f = (GᵀWG + eps I)⁻¹ GᵀW w`, computed here with a Cholesky
/// factorisation. Its internal (squeeze) forces, which only the small `eps` term fixes,
/// must match to 1e-3 N (DESIGN.md: without the slack formulation they are off by ~0.3 N).
#[test]
fn squeeze_forces_match_the_closed_form_to_a_millinewton() {
    let settings = nominal_settings();
    let mut solver = StanceForceSolver::new(settings.clone()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut checked, mut worst, mut worst_internal) = (0, 0.0f64, 0.0f64);
    for trial in 0..400 {
        let swing = (trial % 2 == 1).then(|| rng.random_range(0..4));
        let inst = instance(&random_feet(&mut rng, 0.3), swing, 0.0);
        // A wrench made of mostly normal forces, so that the cones are inactive.
        let f_s = common::forces_in_cones(&mut rng, &inst, 40.0..150.0, 0.3);
        let w = common::wrench_of(&inst.contacts, &f_s, &inst.p_WCom);
        // Closed form over the stance feet.
        let G = grasp_matrix(&inst);
        let W = SMatrix::<f64, 6, 6>::from_diagonal(&Vector6::from(settings.wrench_weights));
        let H =
            G.transpose() * W * G + SMatrix::<f64, 12, 12>::identity() * settings.regularization;
        let f_cf = H.cholesky().unwrap().solve(&(G.transpose() * W * w));
        // Keep the trials where the closed form is strictly inside every cone and bound.
        if !strictly_inside(&inst, &f_cf, &settings) {
            continue;
        }
        let sol = solve(&mut solver, &inst, w, Tracking::LeastSquares).unwrap();
        let mut f_socp = SMatrix::<f64, 12, 1>::zeros();
        for i in 0..4 {
            f_socp.fixed_rows_mut::<3>(3 * i).copy_from(&sol.f_W[i]);
        }
        let err = (f_socp - f_cf).amax();
        // The internal part: the component in the null space of G.
        let P_null = SMatrix::<f64, 12, 12>::identity() - G.pseudo_inverse(1e-12).unwrap() * G;
        let err_internal = (P_null * (f_socp - f_cf)).amax();
        worst = worst.max(err);
        worst_internal = worst_internal.max(err_internal);
        checked += 1;
    }
    println!(
        "squeeze check: {checked} trials, worst force error {worst:.3e} N, worst internal-force error {worst_internal:.3e} N"
    );
    assert!(
        checked >= 150,
        "only {checked} trials with inactive constraints"
    );
    assert!(worst < 1e-3, "worst force error {worst:e} N");
    assert!(worst_internal < 1e-3);
}

/// The solver is set up once; updating its values must give the same answer as a
/// solver freshly set up for each problem, whatever came before (stance sets change).
#[test]
fn reused_solver_matches_a_fresh_one() {
    let mut reused = StanceForceSolver::new(StanceForceSettings::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for trial in 0..60 {
        let swing = (trial % 3 != 0).then(|| rng.random_range(0..4));
        let inst = instance(&random_feet(&mut rng, 0.5), swing, 0.1);
        let w = Vector6::new(
            rng.random_range(-80.0..80.0),
            rng.random_range(-80.0..80.0),
            rng.random_range(100.0..500.0),
            rng.random_range(-30.0..30.0),
            rng.random_range(-30.0..30.0),
            rng.random_range(-30.0..30.0),
        );
        for tracking in [Tracking::LeastSquares, Tracking::Exact] {
            let pb = StanceProblem {
                contacts: inst.contacts,
                p_WCom: inst.p_WCom,
                wrench_des: w,
                external: &[],
                tracking,
            };
            let a = reused.solve(&pb);
            let b = StanceForceSolver::new(StanceForceSettings::default())
                .unwrap()
                .solve(&pb);
            match (a, b) {
                (Ok(a), Ok(b)) => {
                    for i in 0..4 {
                        assert!(
                            (a.f_W[i] - b.f_W[i]).amax() < 1e-3,
                            "{:?} vs {:?}",
                            a.f_W[i],
                            b.f_W[i]
                        );
                    }
                }
                (Err(a), Err(b)) => {
                    assert_eq!(std::mem::discriminant(&a), std::mem::discriminant(&b))
                }
                (a, b) => panic!("reused {a:?} vs fresh {b:?}"),
            }
        }
    }
}

#[test]
fn swing_feet_get_exactly_zero_and_two_feet_work() {
    let mut solver = StanceForceSolver::new(nominal_settings()).unwrap();
    let mut contacts = [None; 4];
    for leg in [Leg::LeftFront, Leg::RightHind] {
        contacts[leg.index()] = Some(StanceContact {
            p_WF: nominal_foot(leg),
            cone: FrictionCone::exact(Vector3::z(), 0.7).unwrap(),
        });
    }
    // A diagonal pair can hold the weight with the COM on the diagonal.
    let w = Vector6::new(0.0, 0.0, 343.35, 0.0, 0.0, 0.0);
    let sol = solver
        .solve(&StanceProblem {
            contacts,
            p_WCom: Vector3::zeros(),
            wrench_des: w,
            external: &[],
            tracking: Tracking::Exact,
        })
        .unwrap();
    assert_eq!(sol.f_W[Leg::RightFront.index()], Vector3::zeros());
    assert_eq!(sol.f_W[Leg::LeftHind.index()], Vector3::zeros());
    assert!(
        (sol.f_W[0].z - 343.35 / 2.0).abs() < 1e-3 && (sol.f_W[3].z - 343.35 / 2.0).abs() < 1e-3
    );
    assert!(sol.wrench_residual.norm() < 1e-4);
}

#[test]
fn known_external_force_is_balanced() {
    // The probing foot pushes 60 N down on the ground: the ground pushes 60 N up on the
    // robot there, so the three stance feet carry m g - 60 N.
    let mut solver = StanceForceSolver::new(nominal_settings()).unwrap();
    let mut contacts = [None; 4];
    for leg in [Leg::LeftFront, Leg::LeftHind, Leg::RightHind] {
        contacts[leg.index()] = Some(StanceContact {
            p_WF: nominal_foot(leg),
            cone: FrictionCone::exact(Vector3::z(), 0.7).unwrap(),
        });
    }
    let p_probe = nominal_foot(Leg::RightFront) + Vector3::new(0.05, 0.0, 0.0);
    let ext = [haptic_foothold::wbc::ExternalForce {
        p_W: p_probe,
        f_W: Vector3::new(0.0, 0.0, 60.0),
    }];
    let p_WCom = Vector3::new(-0.05, 0.04, 0.0);
    let w = Vector6::new(0.0, 0.0, 343.35, 0.0, 0.0, 0.0);
    let sol = solver
        .solve(&StanceProblem {
            contacts,
            p_WCom,
            wrench_des: w,
            external: &ext,
            tracking: Tracking::Exact,
        })
        .unwrap();
    let total: Vector3<f64> = sol.f_W.iter().sum();
    assert!((total.z - (343.35 - 60.0)).abs() < 1e-4, "{total}");
    let mut torque = (p_probe - p_WCom).cross(&ext[0].f_W);
    for i in 0..4 {
        if let Some(c) = &contacts[i] {
            torque += (c.p_WF - p_WCom).cross(&sol.f_W[i]);
        }
    }
    assert!(torque.norm() < 1e-4, "{torque}");
}

#[test]
fn too_uncertain_cone_is_an_error_in_shrunk_mode_only() {
    let mut shrunk = StanceForceSolver::new(StanceForceSettings::default()).unwrap();
    let mut nominal = StanceForceSolver::new(nominal_settings()).unwrap();
    let mut contacts = [None; 4];
    for leg in Leg::ALL {
        let delta = if leg == Leg::LeftHind {
            0.6f64.atan() + 0.01
        } else {
            0.05
        };
        contacts[leg.index()] = Some(StanceContact {
            p_WF: nominal_foot(leg),
            cone: FrictionCone::new(Vector3::z(), 0.6, delta).unwrap(),
        });
    }
    let pb = StanceProblem {
        contacts,
        p_WCom: Vector3::zeros(),
        wrench_des: Vector6::new(0.0, 0.0, 343.0, 0.0, 0.0, 0.0),
        external: &[],
        tracking: Tracking::LeastSquares,
    };
    assert!(matches!(
        shrunk.solve(&pb),
        Err(WbcError::ConeTooUncertain {
            leg: Leg::LeftHind,
            ..
        })
    ));
    assert!(nominal.solve(&pb).is_ok());
}

#[test]
fn bad_input_and_settings_are_rejected() {
    let mut solver = StanceForceSolver::new(nominal_settings()).unwrap();
    let inst = instance(&[(0.1, 0.0, 0.7, 0.0, 0.0, 0.0); 4], None, 0.0);
    let mut pb = StanceProblem {
        contacts: inst.contacts,
        p_WCom: Vector3::zeros(),
        wrench_des: Vector6::new(0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0),
        external: &[],
        tracking: Tracking::LeastSquares,
    };
    assert!(matches!(solver.solve(&pb), Err(WbcError::NonFinite { .. })));
    pb.wrench_des[2] = 300.0;
    pb.contacts = [None; 4];
    assert_eq!(solver.solve(&pb), Err(WbcError::NoStanceFoot));
    for bad in [
        StanceForceSettings {
            regularization: -1.0,
            ..Default::default()
        },
        StanceForceSettings {
            min_normal_force_n: 10.0,
            max_normal_force_n: 5.0,
            ..Default::default()
        },
        StanceForceSettings {
            tol_gap: f64::NAN,
            ..Default::default()
        },
        StanceForceSettings {
            wrench_weights: [1.0, 1.0, 0.0, 1.0, 1.0, 1.0],
            ..Default::default()
        },
        StanceForceSettings {
            friction_margin_rad: -0.01,
            ..Default::default()
        },
        StanceForceSettings {
            friction_margin_rad: f64::INFINITY,
            ..Default::default()
        },
    ] {
        assert!(StanceForceSolver::new(bad.clone()).is_err(), "{bad:?}");
    }
    let s = StanceForceSettings::default();
    let json = serde_json::to_string(&s).unwrap();
    assert_eq!(
        serde_json::from_str::<StanceForceSettings>(&json).unwrap(),
        s
    );
    let partial: StanceForceSettings =
        serde_json::from_str(r#"{"max_normal_force_n": 500.0}"#).unwrap();
    assert_eq!(partial.max_normal_force_n, 500.0);
    assert!(serde_json::from_str::<StanceForceSettings>(r#"{"max_normal_force": 500.0}"#).is_err());
}

/// With a friction margin the forces stay inside the narrowed cone
/// `tan(max(atan(mu) - margin, atan(mu)/2))`, which is what `mu_used` reports; a wrench
/// that needs more friction than the narrowed cones give is missed, not produced.
#[test]
fn friction_margin_narrows_every_cone() {
    let margin = 0.05;
    let settings = StanceForceSettings {
        friction_margin_rad: margin,
        ..nominal_settings()
    };
    let mut solver = StanceForceSolver::new(settings).unwrap();
    let mut plain = StanceForceSolver::new(nominal_settings()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut at_edge, mut missed_more) = (0, 0);
    for trial in 0..300 {
        let swing = (trial % 2 == 1).then(|| rng.random_range(0..4));
        let mut feet = random_feet(&mut rng, 0.4);
        for f in feet.iter_mut() {
            f.2 = rng.random_range(0.05..1.0);
        }
        let inst = instance(&feet, swing, 0.0);
        // Large horizontal requests, so that the cones are active.
        let w = Vector6::new(
            rng.random_range(-150.0..150.0),
            rng.random_range(-150.0..150.0),
            rng.random_range(200.0..450.0),
            rng.random_range(-20.0..20.0),
            rng.random_range(-20.0..20.0),
            rng.random_range(-20.0..20.0),
        );
        let pb = StanceProblem {
            contacts: inst.contacts,
            p_WCom: inst.p_WCom,
            wrench_des: w,
            external: &[],
            tracking: Tracking::LeastSquares,
        };
        let sol = solver.solve(&pb).unwrap();
        let free = plain.solve(&pb).unwrap();
        for i in 0..4 {
            let Some(c) = &inst.contacts[i] else {
                assert_eq!(sol.f_W[i], Vector3::zeros());
                continue;
            };
            let half = c.cone.mu().atan();
            let mu = (half - margin).max(0.5 * half).tan();
            assert!(
                (sol.mu_used[i] - mu).abs() < 1e-12,
                "mu_used {}",
                sol.mu_used[i]
            );
            let f = sol.f_W[i];
            let f_n = c.cone.normal().dot(&f);
            let f_t = (f - c.cone.normal().into_inner() * f_n).norm();
            assert!(
                f_t <= mu * f_n + 1e-9 * f.norm().max(1.0),
                "trial {trial} foot {i}"
            );
            if f_t > 0.99 * mu * f_n {
                at_edge += 1;
            }
        }
        if sol.wrench_residual.norm() > free.wrench_residual.norm() + 1e-3 {
            missed_more += 1;
        }
    }
    assert!(at_edge > 100, "only {at_edge} forces at the narrowed edge");
    assert!(
        missed_more > 20,
        "the margin changed only {missed_more} answers"
    );
}

/// A 3-foot exact request is solved in its internal forces (`f = G⁺ w + N z`). Where no
/// cone or bound is active the answer is the least-norm solution `G⁺ w` itself (the
/// minimiser of `½ eps ||f||²` subject to `G f = w`), computed here with a
/// pseudo-inverse: it must match to 1e-3 N and track the wrench to 1e-6 relative, and it
/// is returned without a clarabel solve.
#[test]
fn three_foot_exact_requests_are_the_least_norm_forces() {
    let settings = nominal_settings();
    let mut solver = StanceForceSolver::new(settings.clone()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut checked, mut worst) = (0, 0.0f64);
    for _ in 0..300 {
        let swing = rng.random_range(0..4);
        let inst = instance(&random_feet(&mut rng, 0.3), Some(swing), 0.0);
        let f_s = common::forces_in_cones(&mut rng, &inst, 60.0..150.0, 0.2);
        let w = common::wrench_of(&inst.contacts, &f_s, &inst.p_WCom);
        let G = grasp_matrix(&inst);
        let f_ln = G.pseudo_inverse(1e-12).unwrap() * w;
        if !strictly_inside(&inst, &f_ln, &settings) {
            continue;
        }
        let sol = solve(&mut solver, &inst, w, Tracking::Exact).unwrap();
        // Inside every cone the least-norm solution is the optimum: no solve is needed.
        assert_eq!(sol.iterations, 0, "an inactive exact request was solved");
        assert_eq!(sol.f_W[swing], Vector3::zeros());
        for i in 0..4 {
            let err = (sol.f_W[i] - f_ln.fixed_rows::<3>(3 * i)).amax();
            worst = worst.max(err);
        }
        assert!(sol.wrench_residual.norm() <= 1e-6 * w.norm());
        checked += 1;
    }
    println!("least-norm check: {checked} trials, worst force error {worst:.3e} N");
    assert!(checked >= 100, "only {checked} trials with inactive cones");
    assert!(worst < 1e-3, "worst force error {worst:e} N");
}

/// Three collinear contacts have no internal-force basis (`G` loses rank): the exact
/// request is decided with the rows `G f = w` instead. A wrench the line of feet can
/// produce is tracked; one with a torque about that line is infeasible.
#[test]
fn three_collinear_feet_are_decided_with_the_wrench_rows() {
    let mut solver = StanceForceSolver::new(nominal_settings()).unwrap();
    let cone = FrictionCone::exact(Vector3::z(), 0.7).unwrap();
    let mut contacts = [None; 4];
    for (i, x) in [(0, 0.3), (1, 0.0), (2, -0.3)] {
        contacts[i] = Some(StanceContact {
            p_WF: Vector3::new(x, 0.0, -0.45),
            cone,
        });
    }
    let along = Vector6::new(0.0, 0.0, 300.0, 0.0, -20.0, 0.0);
    let sol = solver
        .solve(&StanceProblem {
            contacts,
            p_WCom: Vector3::zeros(),
            wrench_des: along,
            external: &[],
            tracking: Tracking::Exact,
        })
        .unwrap();
    assert_eq!(sol.f_W[3], Vector3::zeros());
    assert!(sol.wrench_residual.norm() <= 1e-6 * along.norm());
    for f in &sol.f_W[..3] {
        assert!(cone.margin(f) >= -1e-7 * f.norm());
    }
    // A roll torque about the line of feet (x) that no foot on it can produce.
    let about = Vector6::new(0.0, 0.0, 300.0, 10.0, 0.0, 0.0);
    let err = solver
        .solve(&StanceProblem {
            contacts,
            p_WCom: Vector3::zeros(),
            wrench_des: about,
            external: &[],
            tracking: Tracking::Exact,
        })
        .unwrap_err();
    assert!(
        matches!(
            err,
            WbcError::Infeasible { .. } | WbcError::InaccurateSolution { .. }
        ),
        "{err:?}"
    );
}

/// With `force_error_n = e`, every stance force of an exact request is at least `e` from
/// the boundary of its cone (or of the inscribed pyramid's faces): any force within `e`
/// of the command is inside the cone. In least squares the room is `e` for a foot whose
/// share of the wrench without cones (`n·f0`, the closed-form optimum) or whose solved
/// normal force reaches the apex offset, and `e n·f0 / apex` below both (no normal force
/// the wrench does not ask for, but a foot the cones load to the apex keeps the whole
/// room: the compact robot's steep-field fall of seed 1004 was a foot loaded to
/// 7-17 N on a share near 0 N, at its cone's edge without room).
/// The room is active (forces at exactly that distance) on a large share of requests.
#[test]
fn force_error_room_keeps_every_force_within_it_inside_its_cone() {
    use haptic_foothold::wbc::{FrictionModel, apex_offset};
    let e = 2.0;
    for model in [FrictionModel::Cone, FrictionModel::InscribedPyramid] {
        let settings = StanceForceSettings {
            force_error_n: e,
            friction_model: model,
            ..nominal_settings()
        };
        let mut solver = StanceForceSolver::new(settings.clone()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        let (mut at_room, mut checked, mut exact_solved) = (0, 0, 0);
        let mut beyond_share = 0;
        for trial in 0..400 {
            let swing = (trial % 2 == 1).then(|| rng.random_range(0..4));
            let mut feet = random_feet(&mut rng, 0.4);
            for f in feet.iter_mut() {
                f.2 = rng.random_range(0.1..1.0);
            }
            let inst = instance(&feet, swing, 0.0);
            let w = Vector6::new(
                rng.random_range(-80.0..80.0),
                rng.random_range(-80.0..80.0),
                rng.random_range(100.0..450.0),
                rng.random_range(-30.0..30.0),
                rng.random_range(-30.0..30.0),
                rng.random_range(-10.0..10.0),
            );
            let tracking = if trial % 3 == 0 {
                Tracking::Exact
            } else {
                Tracking::LeastSquares
            };
            let sol = match solve(&mut solver, &inst, w, tracking) {
                Ok(s) => s,
                Err(WbcError::Infeasible { .. }) if tracking == Tracking::Exact => continue,
                Err(err) => panic!("trial {trial}: {err}"),
            };
            if tracking == Tracking::Exact {
                exact_solved += 1;
            }
            // The least-squares optimum without cones or bounds.
            let G = grasp_matrix(&inst);
            let Wm = SMatrix::<f64, 6, 6>::from_diagonal(&Vector6::from(settings.wrench_weights));
            let H = G.transpose() * Wm * G
                + SMatrix::<f64, 12, 12>::identity() * settings.regularization;
            let f0 = H.cholesky().unwrap().solve(&(G.transpose() * Wm * w));
            for i in 0..4 {
                let Some(c) = &inst.contacts[i] else {
                    continue;
                };
                let f = sol.f_W[i];
                let n = c.cone.normal().into_inner();
                let f_n = n.dot(&f);
                let mu = sol.mu_used[i];
                let apex = apex_offset(model, mu, e, settings.max_normal_force_n);
                // Distance from f to the boundary of the cone (or to the pyramid's
                // nearest face).
                let room = match model {
                    FrictionModel::Cone => {
                        (mu * f_n - (f - n * f_n).norm()) / (1.0 + mu * mu).sqrt()
                    }
                    FrictionModel::InscribedPyramid => {
                        let k = mu * std::f64::consts::FRAC_1_SQRT_2;
                        let R = c.cone.frame();
                        let (a1, a2) = (R.matrix().column(0).dot(&f), R.matrix().column(1).dot(&f));
                        (k * f_n - a1.abs().max(a2.abs())) / (1.0 + k * k).sqrt()
                    }
                };
                let tol = 1e-6 * f.norm().max(1.0);
                let (apex, want) = if tracking == Tracking::Exact {
                    (apex, e)
                } else {
                    let share = n.dot(&f0.fixed_rows::<3>(3 * i).into_owned()).max(0.0);
                    let a = apex.min(share);
                    // A foot the cones load to the full apex or more has the full room,
                    // whatever its share.
                    if f_n >= apex {
                        if share < apex {
                            beyond_share += 1;
                        }
                        (a, e)
                    } else {
                        (a, e * a / apex)
                    }
                };
                assert!(
                    room >= want - tol,
                    "{model:?} trial {trial} foot {i}: {room} N from the boundary, f_n {f_n}"
                );
                assert!(
                    f_n >= apex - tol,
                    "{model:?} trial {trial} foot {i}: f_n {f_n} below {apex}"
                );
                checked += 1;
                if want > 0.5 * e && room < want + 1e-3 {
                    at_room += 1;
                }
            }
        }
        assert!(checked > 1000, "{model:?}: only {checked} forces checked");
        assert!(
            exact_solved > 50,
            "{model:?}: only {exact_solved} exact requests solved"
        );
        assert!(
            at_room > 150,
            "{model:?}: only {at_room} forces at the room's edge"
        );
        println!("{model:?}: {beyond_share} least-squares feet loaded beyond their share");
        assert!(
            beyond_share > 5,
            "{model:?}: only {beyond_share} least-squares feet loaded beyond their share"
        );
    }
}

/// The apex offset is the room over the sine of the half-angle, zero without room, and
/// capped at half the largest normal force.
#[test]
fn apex_offset_is_the_room_over_the_half_angle_sine() {
    use haptic_foothold::wbc::{FrictionModel, apex_offset};
    let mu: f64 = 0.5;
    let d = apex_offset(FrictionModel::Cone, mu, 1.5, 1000.0);
    assert!((d - 1.5 / mu.atan().sin()).abs() < 1e-12, "{d}");
    let k = mu / 2f64.sqrt();
    let d = apex_offset(FrictionModel::InscribedPyramid, mu, 1.5, 1000.0);
    assert!((d - 1.5 / k.atan().sin()).abs() < 1e-12, "{d}");
    assert_eq!(apex_offset(FrictionModel::Cone, mu, 0.0, 1000.0), 0.0);
    assert_eq!(apex_offset(FrictionModel::Cone, 1e-6, 1.5, 1000.0), 500.0);
    for bad in [f64::NAN, -0.1, f64::INFINITY, 2e4] {
        let s = StanceForceSettings {
            force_error_n: bad,
            ..nominal_settings()
        };
        assert!(
            matches!(
                StanceForceSolver::new(s),
                Err(WbcError::OutOfRange { .. } | WbcError::NonFinite { .. })
            ),
            "force_error_n {bad} accepted"
        );
    }
}
