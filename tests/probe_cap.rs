//! The probe-cap SOCP against a bisection on the normal force with the exact-wrench
//! stance-force SOCP, on seeded random stances of the crate's robot; infeasible stances
//! and bad inputs.
#![allow(non_snake_case, clippy::needless_range_loop)]

mod common;

use haptic_foothold::FrictionCone;
use haptic_foothold::wbc::model::STANDARD_GRAVITY;
use haptic_foothold::wbc::{
    ExternalForce, FrictionModel, Leg, ProbeCapProblem, ProbeCapSolver, RobotModel, StanceContact,
    StanceForceSettings, StanceForceSolver, StanceProblem, Tracking, WbcError,
};
use nalgebra::{SVector, Unit, UnitQuaternion, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One seeded instance: 3 stance feet of the crate's robot around a standing pose, on
/// random cones (normal tilted up to 0.4 rad, mu 0.3–1.0, angle-error bound up to 0.3 of
/// the half-angle), the COM inside the stance triangle (`com_scale` > 1 moves it out),
/// and a random probe at the fourth foot.
struct Case {
    contacts: [Option<StanceContact>; 4],
    p_WCom: Vector3<f64>,
    wrench_des: Vector6<f64>,
    p_W: Vector3<f64>,
    normal_W: Unit<Vector3<f64>>,
    slide_dir_W: Unit<Vector3<f64>>,
    ratio: f64,
    max_normal_force_n: f64,
}

impl Case {
    fn problem(&self) -> ProbeCapProblem<'_> {
        ProbeCapProblem {
            contacts: self.contacts,
            p_WCom: self.p_WCom,
            wrench_des: self.wrench_des,
            p_W: self.p_W,
            normal_W: self.normal_W,
            slide_dir_W: self.slide_dir_W,
            ratio: self.ratio,
            max_normal_force_n: self.max_normal_force_n,
            other_external: &[],
        }
    }

    /// Whether the exact-wrench stance SOCP holds the wrench with the probe at `s` N.
    fn feasible(&self, solver: &mut StanceForceSolver, s: f64) -> bool {
        let external = [ExternalForce {
            p_W: self.p_W,
            f_W: (self.normal_W.into_inner() - self.slide_dir_W.into_inner() * self.ratio) * s,
        }];
        solver
            .solve(&StanceProblem {
                contacts: self.contacts,
                p_WCom: self.p_WCom,
                wrench_des: self.wrench_des,
                external: &external,
                tracking: Tracking::Exact,
            })
            .is_ok()
    }
}

fn random_case(rng: &mut ChaCha8Rng, model: &RobotModel, com_scale: f64) -> Case {
    let mut data = model.make_data();
    let q = SVector::<f64, 12>::from_column_slice(&[
        0.0, 0.6, -1.2, 0.0, 0.6, -1.2, 0.0, -0.6, 1.2, 0.0, -0.6, 1.2,
    ]) + SVector::<f64, 12>::from_fn(|_, _| rng.random_range(-0.1..0.1));
    let p_WB = Vector3::new(
        rng.random_range(-0.05..0.05),
        rng.random_range(-0.05..0.05),
        0.5 + rng.random_range(-0.03..0.03),
    );
    let R_WB = UnitQuaternion::from_euler_angles(
        rng.random_range(-0.05..0.05),
        rng.random_range(-0.05..0.05),
        rng.random_range(-0.2..0.2),
    );
    model.update(&mut data, &p_WB, &R_WB, &q).unwrap();
    let probe = rng.random_range(0..4);
    let mut contacts = [None; 4];
    let mut stance_xy = Vec::new();
    for leg in Leg::ALL {
        if leg.index() == probe {
            continue;
        }
        let n = common::tilted_normal(
            rng.random_range(0.0..0.4),
            rng.random_range(0.0..std::f64::consts::TAU),
        );
        let mu: f64 = rng.random_range(0.3..1.0);
        let cone = FrictionCone::new(n, mu, rng.random_range(0.0..0.3) * mu.atan()).unwrap();
        let r = model.leg(leg).foot_radius.unwrap_or(0.0);
        let p = data.foot_position(leg) - n * r;
        stance_xy.push(p);
        contacts[leg.index()] = Some(StanceContact { p_WF: p, cone });
    }
    // The COM at random barycentric coordinates of the stance triangle (horizontal),
    // at the model's COM height.
    let (a, b): (f64, f64) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
    let (a, b) = if a + b > 1.0 {
        (1.0 - a, 1.0 - b)
    } else {
        (a, b)
    };
    let centroid = (stance_xy[0] + stance_xy[1] + stance_xy[2]) / 3.0;
    let inside =
        stance_xy[0] + (stance_xy[1] - stance_xy[0]) * a + (stance_xy[2] - stance_xy[0]) * b;
    let mut p_WCom = centroid + (inside - centroid) * com_scale;
    p_WCom.z = data.com().z;
    let m = model.total_mass();
    let wrench_des = Vector6::new(
        rng.random_range(-10.0..10.0),
        rng.random_range(-10.0..10.0),
        m * STANDARD_GRAVITY + rng.random_range(-20.0..20.0),
        rng.random_range(-5.0..5.0),
        rng.random_range(-5.0..5.0),
        rng.random_range(-5.0..5.0),
    );
    let probe_leg = Leg::ALL[probe];
    let p_W = data.foot_position(probe_leg)
        + Vector3::new(
            rng.random_range(-0.03..0.03),
            rng.random_range(-0.03..0.03),
            rng.random_range(-0.03..0.03),
        );
    let n = Unit::new_normalize(common::tilted_normal(
        rng.random_range(0.0..0.4),
        rng.random_range(0.0..std::f64::consts::TAU),
    ));
    let frame = haptic_foothold::estimation::surface_frame(&n);
    let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    let t = frame.matrix().column(0) * phi.cos() + frame.matrix().column(1) * phi.sin();
    Case {
        contacts,
        p_WCom,
        wrench_des,
        p_W,
        normal_W: n,
        slide_dir_W: Unit::new_normalize(t.into_owned()),
        ratio: rng.random_range(0.2..1.0),
        max_normal_force_n: rng.random_range(50.0..600.0),
    }
}

/// Bisection on `s` with the exact-wrench stance SOCP between a feasible `lo` and an
/// infeasible `hi`, to a bracket of `tol` N; returns the bracket's midpoint.
fn bisect(case: &Case, solver: &mut StanceForceSolver, mut lo: f64, mut hi: f64, tol: f64) -> f64 {
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        if case.feasible(solver, mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Agreement with the bisection on 1000 seeded instances for `settings`; returns
/// (instances with a cap, at the max, infeasible, worst |cap - bisection| N).
fn agreement(settings: StanceForceSettings, count: usize, seed: u64) -> (usize, usize, usize, f64) {
    let model = RobotModel::quadruped().unwrap();
    let mut cap = ProbeCapSolver::new(settings.clone()).unwrap();
    let mut reference = StanceForceSolver::new(settings).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut ok, mut at_max, mut infeasible, mut worst) = (0, 0, 0, 0.0f64);
    let (mut above, mut max_iter) = (f64::NEG_INFINITY, 0u32);
    let mut sum = 0.0;
    let start = std::time::Instant::now();
    let mut solve_time = std::time::Duration::ZERO;
    for trial in 0..count {
        let case = random_case(&mut rng, &model, 1.0);
        let t0 = std::time::Instant::now();
        let result = cap.max_normal_force(&case.problem());
        solve_time += t0.elapsed();
        max_iter = max_iter.max(cap.iterations());
        match result {
            Ok(s) => {
                ok += 1;
                assert!(
                    (0.0..=case.max_normal_force_n).contains(&s),
                    "trial {trial}: cap {s} outside [0, {}]",
                    case.max_normal_force_n
                );
                assert!(
                    case.feasible(&mut reference, (s - 0.01).max(0.0)),
                    "trial {trial}: infeasible 10 mN below the cap {s}"
                );
                assert!(
                    case.feasible(&mut reference, 0.0),
                    "trial {trial}: s = 0 infeasible with cap {s}"
                );
                let s_max = case.max_normal_force_n;
                if s < s_max - 1e-3 {
                    let hi = (s + 0.05).min(s_max);
                    if hi < s_max {
                        assert!(
                            !case.feasible(&mut reference, hi),
                            "trial {trial}: feasible 50 mN above the cap {s} (max {s_max})"
                        );
                    }
                    // Bisection: s - 0.01 is feasible; s + 0.05 (or s_max) is the upper end.
                    let upper_feasible = hi >= s_max && case.feasible(&mut reference, s_max);
                    let b = if upper_feasible {
                        s_max
                    } else {
                        bisect(&case, &mut reference, (s - 0.01).max(0.0), hi, 1e-5)
                    };
                    let d = (s - b).abs();
                    sum += d;
                    above = above.max(s - b);
                    worst = worst.max(d);
                    assert!(
                        d <= 1e-3,
                        "trial {trial}: cap {s} vs bisection {b} (max {s_max})"
                    );
                } else {
                    at_max += 1;
                    assert!(
                        case.feasible(&mut reference, s_max),
                        "trial {trial}: cap at the max {s_max} but the max is infeasible"
                    );
                }
            }
            Err(WbcError::Infeasible { .. }) => {
                infeasible += 1;
                assert!(
                    !case.feasible(&mut reference, 0.0),
                    "trial {trial}: reported infeasible but s = 0 is feasible"
                );
            }
            Err(e) => panic!("trial {trial}: {e}"),
        }
    }
    println!(
        "probe cap vs bisection ({:?}, {:?}): {count} instances, {ok} with a cap ({at_max} at the max), {infeasible} infeasible at s = 0; worst |cap - bisection| {worst:.2e} N, mean {:.2e} N over {} bisected, largest cap - bisection {above:.2e} N; at most {max_iter} iterations, {:.1} us per cap solve; {:.1} s in all",
        cap.settings().friction_model,
        cap.settings().cone_mode,
        sum / (ok - at_max).max(1) as f64,
        ok - at_max,
        solve_time.as_secs_f64() * 1e6 / count as f64,
        start.elapsed().as_secs_f64(),
    );
    (ok, at_max, infeasible, worst)
}

#[test]
fn cap_matches_a_bisection_with_the_exact_stance_socp() {
    let (ok, at_max, _, worst) = agreement(StanceForceSettings::default(), 1000, 7);
    assert!(ok >= 900, "only {ok} instances with a cap");
    assert!(
        ok - at_max >= 300,
        "only {} caps below the max",
        ok - at_max
    );
    assert!(worst <= 1e-3);
}

#[test]
fn cap_matches_a_bisection_with_the_inscribed_pyramid() {
    let settings = StanceForceSettings {
        friction_model: FrictionModel::InscribedPyramid,
        ..Default::default()
    };
    let (ok, _, _, worst) = agreement(settings, 200, 8);
    assert!(ok >= 150, "only {ok} instances with a cap");
    assert!(worst <= 1e-3);
}

/// A COM far outside the stance triangle is infeasible; so is a COM just outside it on
/// the probe's side even when the probe's push could hold it (the slide starts at zero).
#[test]
fn infeasible_stances_are_errors() {
    let model = RobotModel::quadruped().unwrap();
    let mut cap = ProbeCapSolver::new(StanceForceSettings::default()).unwrap();
    let mut reference = StanceForceSolver::new(StanceForceSettings::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for trial in 0..200 {
        let mut case = random_case(&mut rng, &model, 1.0);
        case.p_WCom.x += if trial % 2 == 0 { 1.5 } else { -1.5 };
        assert!(!case.feasible(&mut reference, 0.0));
        match cap.max_normal_force(&case.problem()) {
            Err(WbcError::Infeasible { .. }) => {}
            other => panic!("trial {trial}: {other:?}"),
        }
    }
    // COM outside the triangle: find instances where s = 0 fails but a push would hold.
    let mut found = 0;
    for _ in 0..2000 {
        let case = random_case(&mut rng, &model, 1.6);
        if case.feasible(&mut reference, 0.0) {
            continue;
        }
        let pushed = (1..=40).any(|k| case.feasible(&mut reference, 10.0 * k as f64));
        match cap.max_normal_force(&case.problem()) {
            Err(WbcError::Infeasible { .. }) => {}
            other => panic!("s = 0 infeasible but {other:?}"),
        }
        if pushed {
            found += 1;
        }
    }
    println!("{found} stances that only the probe's push holds, all reported infeasible");
    assert!(found >= 5, "only {found} stances that the push holds");
    // The solver still works.
    let case = random_case(&mut ChaCha8Rng::seed_from_u64(1), &model, 0.5);
    assert!(cap.max_normal_force(&case.problem()).is_ok());
}

#[test]
fn bad_inputs_are_typed_errors_and_leave_the_solver_usable() {
    let model = RobotModel::quadruped().unwrap();
    let mut cap = ProbeCapSolver::new(StanceForceSettings::default()).unwrap();
    let case = random_case(&mut ChaCha8Rng::seed_from_u64(5), &model, 0.5);
    let good = cap.max_normal_force(&case.problem()).unwrap();
    let n = case.normal_W.into_inner();
    let t = case.slide_dir_W.into_inner();
    let stance_leg = Leg::ALL
        .into_iter()
        .find(|l| case.contacts[l.index()].is_some())
        .unwrap();
    let mut bad_contact = case.contacts;
    if let Some(c) = &mut bad_contact[stance_leg.index()] {
        c.p_WF.y = f64::INFINITY;
    }
    let nan_ext = [ExternalForce {
        p_W: Vector3::zeros(),
        f_W: Vector3::new(f64::NAN, 0.0, 0.0),
    }];
    let base = case.problem();
    let cases: Vec<(ProbeCapProblem<'_>, &str)> = vec![
        (
            ProbeCapProblem {
                p_W: Vector3::new(f64::NAN, 0.0, 0.0),
                ..base
            },
            "probe point p_W",
        ),
        (
            ProbeCapProblem {
                p_WCom: Vector3::new(0.0, f64::NAN, 0.0),
                ..base
            },
            "COM position",
        ),
        (
            ProbeCapProblem {
                wrench_des: Vector6::repeat(f64::INFINITY),
                ..base
            },
            "desired wrench",
        ),
        (
            ProbeCapProblem {
                ratio: -0.1,
                ..base
            },
            "ratio",
        ),
        (
            ProbeCapProblem {
                ratio: f64::NAN,
                ..base
            },
            "ratio",
        ),
        (
            ProbeCapProblem {
                max_normal_force_n: 0.0,
                ..base
            },
            "max_normal_force_n",
        ),
        (
            ProbeCapProblem {
                max_normal_force_n: -5.0,
                ..base
            },
            "max_normal_force_n",
        ),
        (
            ProbeCapProblem {
                normal_W: Unit::new_unchecked(n * 1.001),
                ..base
            },
            "normal_W length",
        ),
        (
            ProbeCapProblem {
                normal_W: Unit::new_unchecked(Vector3::new(f64::NAN, 0.0, 1.0)),
                ..base
            },
            "normal_W",
        ),
        (
            ProbeCapProblem {
                slide_dir_W: Unit::new_unchecked(t * 0.99),
                ..base
            },
            "slide_dir_W length",
        ),
        (
            ProbeCapProblem {
                slide_dir_W: Unit::new_normalize(t + n * 0.01),
                ..base
            },
            "normal_W · slide_dir_W",
        ),
        (
            ProbeCapProblem {
                contacts: bad_contact,
                ..base
            },
            "contact position",
        ),
        (
            ProbeCapProblem {
                other_external: &nan_ext,
                ..base
            },
            "external force",
        ),
    ];
    for (pb, field) in &cases {
        let what = match cap.max_normal_force(pb) {
            Err(WbcError::NonFinite { what }) | Err(WbcError::OutOfRange { what, .. }) => what,
            other => panic!("{field}: {other:?}"),
        };
        assert_eq!(what, *field);
        assert_eq!(cap.max_normal_force(&base).unwrap(), good, "after {field}");
    }
    assert_eq!(
        cap.max_normal_force(&ProbeCapProblem {
            contacts: [None; 4],
            ..base
        }),
        Err(WbcError::NoStanceFoot)
    );
    assert_eq!(cap.max_normal_force(&base).unwrap(), good);
    // A cap limited by the probe's max is the max (less the documented back-off).
    let small = ProbeCapProblem {
        max_normal_force_n: 1.0,
        ..base
    };
    let s = cap.max_normal_force(&small).unwrap();
    assert!(
        (s - (1.0 - ProbeCapSolver::BACKOFF_REL)).abs() < 1e-9,
        "{s}"
    );
    // Bad settings are rejected at setup.
    let bad = StanceForceSettings {
        tol_gap: f64::NAN,
        ..Default::default()
    };
    assert!(matches!(
        ProbeCapSolver::new(bad),
        Err(WbcError::NonFinite { what: "tol_gap" })
    ));
}

/// The cap-only solver (one force block) gives the whole-ramp solver's cap wherever the
/// stance holds at `s = 0` — the check the locomotion layer makes first, with the
/// exact-wrench stance SOCP — and a positive cap for stances that only hold with the
/// probe's push (which the whole-ramp solver reports as infeasible).
#[test]
fn the_cap_only_solver_agrees_where_the_stance_holds_without_the_probe() {
    let model = RobotModel::quadruped().unwrap();
    let settings = StanceForceSettings::default();
    let mut ramp = ProbeCapSolver::new(settings.clone()).unwrap();
    let mut cap_only = ProbeCapSolver::at_cap_only(settings.clone()).unwrap();
    let mut reference = StanceForceSolver::new(settings).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut compared, mut push_only, mut worst) = (0, 0, 0.0f64);
    for trial in 0..600 {
        let case = random_case(&mut rng, &model, 1.0);
        let holds_at_zero = case.feasible(&mut reference, 0.0);
        match (ramp.max_normal_force(&case.problem()), holds_at_zero) {
            (Ok(a), true) => {
                let b = cap_only.max_normal_force(&case.problem()).unwrap();
                worst = worst.max((a - b).abs());
                assert!(
                    (a - b).abs() < 1e-3,
                    "trial {trial}: ramp {a} N, cap only {b} N"
                );
                compared += 1;
            }
            (Err(WbcError::Infeasible { .. }), false) => {
                if cap_only.max_normal_force(&case.problem()).is_ok() {
                    push_only += 1;
                }
            }
            (other, holds) => {
                panic!("trial {trial}: ramp {other:?} with s = 0 feasible: {holds}")
            }
        }
    }
    println!("compared {compared}, worst {worst:.2e} N, push-only stances {push_only}");
    assert!(compared > 400 && push_only > 0);
}

/// With the force error's room (every stance force kept 1.5 N inside its cone), the cap
/// still matches a bisection with the exact stance SOCP of the same settings.
#[test]
fn cap_matches_a_bisection_with_the_force_error_room() {
    let settings = StanceForceSettings {
        force_error_n: haptic_foothold::wbc::DEFAULT_FORCE_ERROR_N,
        ..StanceForceSettings::default()
    };
    let (ok, at_max, _, worst) = agreement(settings, 1000, 8);
    assert!(ok >= 800, "only {ok} instances with a cap");
    assert!(
        ok - at_max >= 300,
        "only {} caps below the max",
        ok - at_max
    );
    assert!(worst <= 1e-3);
}
