//! Benchmarks of the whole-body controller, side by side in one run:
//! the stance-force SOCP for 3 and 4 feet with the reused solver (exact cone), the 4-foot
//! problems again with clarabel's default numerics explicitly (`cone_4_feet_clarabel_defaults`,
//! the baseline for any change of `SolverNumerics::default`, today the same numerics;
//! `HF_BENCH_NUMERICS=e,i,s,d,p` adds one more 4-foot run with those flags of
//! `SolverNumerics`, 1 or 0; `HF_BENCH_TOL=gap,feas` one with those clarabel tolerances:
//! measured on 2026-12-23 beside a walk, `1e-6,1e-9` took 6.27 iterations per problem
//! against the default's 7.36 and 0.86 of its time, `1e-7,1e-9` 6.75 and 0.96), the same
//! problems with the 4-sided inscribed pyramid (linear constraints, also clarabel), and
//! the whole control tick (kinematics + SOCP + torques), and the probe-cap SOCP (the
//! largest slide normal force for one direction, one solve). Before timing, prints how
//! often the pyramid cannot track a wrench that the cone tracks (1000 seeded instances).
#![allow(clippy::needless_range_loop, dead_code)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use haptic_foothold::FrictionCone;
use haptic_foothold::wbc::{
    ConeMode, Controller, ControllerInput, ControllerSettings, FrictionModel, LegCommand,
    ProbeCapProblem, ProbeCapSolver, RobotModel, RobotState, SolverNumerics, StanceForceSettings,
    StanceForceSolver, StanceProblem, Tracking, TrunkTarget, WbcError,
};
use nalgebra::{SVector, Unit, UnitQuaternion, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn settings(model: FrictionModel) -> StanceForceSettings {
    StanceForceSettings {
        cone_mode: ConeMode::Nominal,
        friction_model: model,
        ..Default::default()
    }
}

/// Seeded least-squares problems with `feet` stance feet.
fn problems(feet: usize, count: usize) -> Vec<(common::Instance, Vector6<f64>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(42 + feet as u64);
    (0..count)
        .map(|_| {
            let params: [common::FootParams; 4] = std::array::from_fn(|_| {
                (
                    rng.random_range(0.0..0.5),
                    rng.random_range(0.0..std::f64::consts::TAU),
                    rng.random_range(0.2..1.0),
                    rng.random_range(-0.05..0.05),
                    rng.random_range(-0.05..0.05),
                    rng.random_range(-0.05..0.05),
                )
            });
            let swing = (feet == 3).then(|| rng.random_range(0..4));
            let inst = common::instance(&params, swing, 0.0);
            let w = Vector6::new(
                rng.random_range(-60.0..60.0),
                rng.random_range(-60.0..60.0),
                rng.random_range(250.0..450.0),
                rng.random_range(-20.0..20.0),
                rng.random_range(-20.0..20.0),
                rng.random_range(-20.0..20.0),
            );
            (inst, w)
        })
        .collect()
}

fn pyramid_tracking_failures() {
    let mut cone = StanceForceSolver::new(settings(FrictionModel::Cone)).unwrap();
    let mut pyramid = StanceForceSolver::new(settings(FrictionModel::InscribedPyramid)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let (n, mut cone_ok, mut pyr_fail) = (1000, 0, 0);
    for _ in 0..n {
        let (inst, w) = common::comparison_instance(&mut rng);
        let pb = StanceProblem {
            contacts: inst.contacts,
            p_WCom: inst.p_WCom,
            wrench_des: w,
            external: &[],
            tracking: Tracking::Exact,
        };
        if cone.solve(&pb).is_ok() {
            cone_ok += 1;
            if matches!(pyramid.solve(&pb), Err(WbcError::Infeasible { .. })) {
                pyr_fail += 1;
            }
        }
    }
    println!(
        "pyramid vs cone: the cone tracks {cone_ok}/{n} seeded wrenches exactly; the inscribed pyramid cannot track {pyr_fail} of them ({:.1} %)",
        100.0 * pyr_fail as f64 / cone_ok as f64
    );
}

/// The least-squares request of a seeded problem.
fn least_squares(inst: &common::Instance, w: &Vector6<f64>) -> StanceProblem<'static> {
    StanceProblem {
        contacts: inst.contacts,
        p_WCom: inst.p_WCom,
        wrench_des: *w,
        external: &[],
        tracking: Tracking::LeastSquares,
    }
}

fn bench_socp(c: &mut Criterion) {
    pyramid_tracking_failures();
    let mut group = c.benchmark_group("stance_socp");
    // The default numerics for both friction models, and the same cone problems with
    // clarabel's own defaults: the baseline of the ratio.
    let mut cases = Vec::new();
    for model in [FrictionModel::Cone, FrictionModel::InscribedPyramid] {
        for feet in [3usize, 4] {
            let name = format!(
                "{}_{feet}_feet",
                match model {
                    FrictionModel::Cone => "cone",
                    FrictionModel::InscribedPyramid => "pyramid",
                }
            );
            cases.push((name, settings(model), feet));
        }
    }
    cases.push((
        "cone_4_feet_clarabel_defaults".to_string(),
        StanceForceSettings {
            numerics: SolverNumerics::clarabel_defaults(),
            ..settings(FrictionModel::Cone)
        },
        4,
    ));
    if let Ok(extra) = std::env::var("HF_BENCH_NUMERICS") {
        // Side experiments: "e,i,s,d,p" flags (1/0) of SolverNumerics, 4 feet.
        let f: Vec<bool> = extra.split(',').map(|v| v.trim() == "1").collect();
        if f.len() == 5 {
            cases.push((
                format!("cone_4_feet_numerics_{}", extra.replace(',', "")),
                StanceForceSettings {
                    numerics: SolverNumerics {
                        equilibrate: f[0],
                        iterative_refinement: f[1],
                        static_regularization: f[2],
                        dynamic_regularization: f[3],
                        polish: f[4],
                    },
                    ..settings(FrictionModel::Cone)
                },
                4,
            ));
        }
    }
    if let Ok(extra) = std::env::var("HF_BENCH_TOL") {
        // Side experiments: "gap,feas" tolerances, 4 feet, the default numerics.
        let t: Vec<f64> = extra
            .split(',')
            .filter_map(|v| v.trim().parse().ok())
            .collect();
        if t.len() == 2 {
            cases.push((
                format!("cone_4_feet_tol_{}", extra.replace(',', "_")),
                StanceForceSettings {
                    tol_gap: t[0],
                    tol_feas: t[1],
                    ..settings(FrictionModel::Cone)
                },
                4,
            ));
        }
    }
    for (name, s, feet) in cases {
        let probs = problems(feet, 64);
        let mut solver = StanceForceSolver::new(s).unwrap();
        // What the timed loop does: clarabel iterations per solve (0 for an answer
        // without a solve) and how many problems end with an active cone or bound.
        let (mut iters, mut solved, mut answered) = (0u32, 0usize, 0usize);
        for (inst, w) in &probs {
            if let Ok(f) = solver.solve(&least_squares(inst, w)) {
                answered += 1;
                iters += f.iterations;
                solved += usize::from(f.iterations > 0);
            }
        }
        println!(
            "{name}: {answered}/{} answered, {solved} with a solve, {:.2} iterations per problem",
            probs.len(),
            iters as f64 / probs.len() as f64
        );
        let mut k = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                let (inst, w) = &probs[k % probs.len()];
                k += 1;
                black_box(solver.solve(black_box(&least_squares(inst, w))).is_ok())
            })
        });
    }
    group.finish();
}

fn bench_tick(c: &mut Criterion) {
    let mut controller = Controller::new(
        RobotModel::quadruped().unwrap(),
        ControllerSettings::default(),
    )
    .unwrap();
    let q = SVector::<f64, 12>::from_column_slice(&[
        0.0, 0.6, -1.2, 0.0, 0.6, -1.2, 0.0, -0.6, 1.2, 0.0, -0.6, 1.2,
    ]);
    let p = Vector3::new(0.0, 0.0, 0.5);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let inputs: Vec<ControllerInput> = (0..64)
        .map(|_| {
            let cone = FrictionCone::new(
                common::tilted_normal(rng.random_range(0.0..0.3), rng.random_range(0.0..6.0)),
                0.6,
                0.05,
            )
            .unwrap();
            let mut state = RobotState::at_rest(
                0.0,
                p + Vector3::new(
                    rng.random_range(-0.01..0.01),
                    rng.random_range(-0.01..0.01),
                    rng.random_range(-0.01..0.01),
                ),
                UnitQuaternion::from_euler_angles(
                    rng.random_range(-0.02..0.02),
                    rng.random_range(-0.02..0.02),
                    0.0,
                ),
                q + SVector::<f64, 12>::from_fn(|_, _| rng.random_range(-0.02..0.02)),
            );
            state.v_WB = Vector3::new(rng.random_range(-0.05..0.05), 0.0, 0.0);
            ControllerInput {
                state,
                trunk: TrunkTarget::hold(p, UnitQuaternion::identity()),
                legs: [LegCommand::Stance(cone); 4],
            }
        })
        .collect();
    let mut k = 0;
    c.bench_function("control_tick_4_feet", |b| {
        b.iter(|| {
            let input = &inputs[k % inputs.len()];
            k += 1;
            black_box(controller.step(black_box(input)).map(|o| o.tau[0]).ok())
        })
    });
}

/// Seeded probe-cap problems: 3 stance feet (4-foot instances with one foot lifted), the
/// weight as the wrench, a probe at the lifted foot with a random normal, slide
/// direction and ratio.
#[allow(clippy::type_complexity)]
fn probe_problems(
    count: usize,
) -> Vec<(
    common::Instance,
    Vector3<f64>,
    Vector3<f64>,
    Vector3<f64>,
    f64,
)> {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    (0..count)
        .map(|_| {
            let params: [common::FootParams; 4] = std::array::from_fn(|_| {
                (
                    rng.random_range(0.0..0.4),
                    rng.random_range(0.0..std::f64::consts::TAU),
                    rng.random_range(0.3..1.0),
                    rng.random_range(-0.05..0.05),
                    rng.random_range(-0.05..0.05),
                    rng.random_range(-0.05..0.05),
                )
            });
            let probe = rng.random_range(0..4);
            let mut inst = common::instance(&params, Some(probe), 0.0);
            inst.p_WCom = Vector3::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                0.0,
            );
            let n = common::tilted_normal(
                rng.random_range(0.0..0.4),
                rng.random_range(0.0..std::f64::consts::TAU),
            );
            let frame = haptic_foothold::estimation::surface_frame(&Unit::new_normalize(n));
            let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let t = (frame.matrix().column(0) * phi.cos() + frame.matrix().column(1) * phi.sin())
                .into_owned();
            let p = common::nominal_foot(haptic_foothold::wbc::Leg::ALL[probe]);
            (inst, p, n, t, rng.random_range(0.2..1.0))
        })
        .collect()
}

fn bench_probe_cap(c: &mut Criterion) {
    let probs = probe_problems(64);
    let mut solver = ProbeCapSolver::new(StanceForceSettings::default()).unwrap();
    let weight = Vector6::new(0.0, 0.0, 343.0, 0.0, 0.0, 0.0);
    let mut group = c.benchmark_group("probe_cap");
    let mut k = 0;
    group.bench_function("one_direction", |b| {
        b.iter(|| {
            let (inst, p, n, t, ratio) = &probs[k % probs.len()];
            k += 1;
            let pb = ProbeCapProblem {
                contacts: inst.contacts,
                p_WCom: inst.p_WCom,
                wrench_des: weight,
                p_W: *p,
                normal_W: Unit::new_unchecked(*n),
                slide_dir_W: Unit::new_unchecked(*t),
                ratio: *ratio,
                max_normal_force_n: 300.0,
                other_external: &[],
            };
            black_box(solver.max_normal_force(black_box(&pb)).ok())
        })
    });
    group.finish();
}

criterion_group!(benches, bench_socp, bench_tick, bench_probe_cap);
criterion_main!(benches);
