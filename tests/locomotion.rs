//! The locomotion layer without a simulator (runs in the embedded build,
//! `--no-default-features`): phase transitions from scripted measurements, bad input
//! refused with a typed error and the command held, no allocation per tick beyond the
//! SOCP solver's own, the gait derived from the model for two robots, and settings the
//! robot cannot honour refused with the key and the limit.
#![allow(non_snake_case)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

#[path = "common/mod.rs"]
mod common;

use common::{robot, standing_state};
use haptic_foothold::FrictionCone;
use haptic_foothold::locomotion::{
    Event, Fault, FootholdDecision, GaitOverrides, HapticCrawl, LocomotionError,
    LocomotionSettings, PhaseKind, ResolvedSettings, RobotFacts, RobotFile, TickOutput,
};
use haptic_foothold::planning::RejectReason;
use haptic_foothold::wbc::{
    Leg, RobotModel, RobotState, StanceContact, StanceForceSettings, StanceForceSolver,
    StanceProblem, Tracking,
};
use nalgebra::{SVector, UnitQuaternion, Vector3, Vector6};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    // Only the measuring thread counts (tests run in parallel threads).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

const DT: f64 = 0.0025;

/// The settings of the scripted runs. Their robot states never move: once a leg lifts,
/// the three-legged stance cannot hold the trunk it believes unshifted and the stance's
/// force margin runs out at once, so the abort on a lost margin is off here (it is tested
/// in the simulator: `tests/faults_push.rs`).
fn resolved(file: &RobotFile, model: &RobotModel, fixed: Option<f64>) -> ResolvedSettings {
    let mut settings = LocomotionSettings {
        fixed_cone_mu: fixed,
        ..Default::default()
    };
    settings.gait.abort_on_lost_margin = false;
    settings.resolve(model, &file.gait).unwrap()
}

/// The torques that make the residual force estimate of `leg` read `f_W` (the ground
/// reaction on the robot, N): `tau = g - Jᵀ f`.
fn pressing(model: &RobotModel, state: &mut RobotState, leg: Leg, f_W: Vector3<f64>) {
    let mut data = model.make_data();
    model
        .update(&mut data, &state.p_WB, &state.R_WB, &state.q)
        .unwrap();
    let tau = data.gravity_torques(leg) - data.foot_jacobian(leg).transpose() * f_W;
    state
        .tau_applied
        .fixed_rows_mut::<3>(3 * leg.index())
        .copy_from(&tau);
}

fn new_crawl(file: &RobotFile, model: &RobotModel, fixed: Option<f64>) -> HapticCrawl {
    let s = resolved(file, model, fixed);
    let cone = FrictionCone::new(Vector3::z(), 0.8, 0.0).unwrap();
    HapticCrawl::new(model, s, cone, Vector3::new(3.0, 0.0, 0.0)).unwrap()
}

fn phases_of(outputs: &[(PhaseKind, Vec<Event>)]) -> Vec<PhaseKind> {
    let mut v: Vec<PhaseKind> = Vec::new();
    for (p, _) in outputs {
        if v.last() != Some(p) {
            v.push(*p);
        }
    }
    v
}

/// Fixed-cone mode on scripted measurements: settle, COM shift, swing, landing; a
/// landing detected from the residual force gives a foothold decision and a step done,
/// then the next COM shift begins.
#[test]
fn scripted_measurements_drive_settle_shift_swing_land_and_the_next_step() {
    for name in ["quadruped.toml", "compact.toml"] {
        let (file, model) = robot(name);
        let s = resolved(&file, &model, Some(0.7));
        let mut crawl = new_crawl(&file, &model, Some(0.7));
        let mut log: Vec<(PhaseKind, Vec<Event>)> = Vec::new();
        let mut swing_leg = None;
        let mut t = 0.0;
        let threshold = s.explorer.detector.force_threshold_n;
        for _ in 0..4000 {
            t += DT;
            let mut state = standing_state(&model, &s, t);
            if let Some(leg) = swing_leg
                && log.last().map(|l| l.0) == Some(PhaseKind::Landing)
            {
                pressing(&model, &mut state, leg, Vector3::z() * (3.0 * threshold));
            }
            let out = crawl.step(&state).unwrap();
            if out.phase == PhaseKind::Swinging && swing_leg.is_none() {
                swing_leg = Leg::ALL.into_iter().find(|l| {
                    matches!(
                        out.legs[l.index()],
                        haptic_foothold::wbc::LegCommand::Swing(_)
                    )
                });
            }
            let done = out
                .events
                .iter()
                .any(|e| matches!(e, Event::StepDone { .. }));
            log.push((out.phase, out.events.to_vec()));
            if done {
                // One more tick: the next COM shift has begun.
                t += DT;
                let out = crawl.step(&standing_state(&model, &s, t)).unwrap();
                log.push((out.phase, out.events.to_vec()));
                break;
            }
        }
        let phases = phases_of(&log);
        assert_eq!(
            phases,
            vec![
                PhaseKind::Settling,
                PhaseKind::ComShift,
                PhaseKind::Swinging,
                PhaseKind::Landing,
                PhaseKind::ComShift,
            ],
            "{name}"
        );
        let events: Vec<&Event> = log.iter().flat_map(|l| l.1.iter()).collect();
        let decided = events
            .iter()
            .find_map(|e| match e {
                Event::FootholdDecided(r) => Some(*r),
                _ => None,
            })
            .unwrap();
        assert_eq!(decided.decision, FootholdDecision::Fixed, "{name}");
        assert_eq!(decided.decision.name(), "fixed");
        assert_eq!(Some(decided.leg), swing_leg, "{name}");
        assert!((decided.cone.unwrap().mu() - 0.7).abs() < 1e-12);
        // The settle lasted its setting, the COM shift its duration.
        let settle_ticks = log
            .iter()
            .take_while(|l| l.0 == PhaseKind::Settling)
            .count();
        assert!(
            (settle_ticks as f64 * DT - s.gait.settle_s).abs() <= 2.0 * DT,
            "{name}: settled {settle_ticks} ticks"
        );
    }
}

/// In haptic mode the swing ends in touches, not in a landing.
#[test]
fn haptic_mode_explores_before_it_lands() {
    let (file, model) = robot("quadruped.toml");
    let s = resolved(&file, &model, None);
    let mut crawl = new_crawl(&file, &model, None);
    let mut t = 0.0;
    let mut seen = Vec::new();
    for _ in 0..2000 {
        t += DT;
        let out = crawl.step(&standing_state(&model, &s, t)).unwrap();
        assert!(
            !out.events
                .iter()
                .any(|e| matches!(e, Event::StepDone { .. })),
            "landed before exploring"
        );
        if seen.last() != Some(&out.phase) {
            seen.push(out.phase);
        }
        if out.phase == PhaseKind::Touching {
            break;
        }
    }
    assert_eq!(
        seen,
        vec![
            PhaseKind::Settling,
            PhaseKind::ComShift,
            PhaseKind::Swinging,
            PhaseKind::Touching
        ]
    );
}

fn same_output(a: &TickOutput, b: &TickOutput) -> bool {
    a.tau == b.tau && a.phase == b.phase && a.legs == b.legs && a.events == b.events
}

/// Every bad field is refused with its name; the layer is unchanged (a twin that never saw
/// the bad samples gives identical outputs afterwards) and its last output is the command
/// to hold.
#[test]
fn bad_measurements_are_refused_by_field_and_change_nothing() {
    let (file, model) = robot("quadruped.toml");
    let s = resolved(&file, &model, None);
    let mut a = new_crawl(&file, &model, None);
    let mut b = new_crawl(&file, &model, None);
    let mut t = 0.0;
    type Spoil = fn(&mut RobotState);
    let spoilers: [(&str, Spoil); 8] = [
        ("time_s", |s| s.time_s = f64::NAN),
        ("p_WB", |s| s.p_WB.y = f64::INFINITY),
        ("R_WB", |s| {
            s.R_WB =
                UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(f64::NAN, 0.0, 0.0, 0.0))
        }),
        ("v_WB", |s| s.v_WB.z = f64::NAN),
        ("w_WB", |s| s.w_WB.x = f64::NEG_INFINITY),
        ("q", |s| s.q[4] = f64::NAN),
        ("qd", |s| s.qd[11] = f64::NAN),
        ("tau_applied", |s| s.tau_applied[0] = f64::NAN),
    ];
    for k in 0..600 {
        t += DT;
        let state = standing_state(&model, &s, t);
        if k % 50 == 25 {
            let held = a.last_output().clone();
            for (field, spoil) in spoilers {
                let mut bad = state;
                spoil(&mut bad);
                match a.step(&bad) {
                    Err(LocomotionError::InvalidMeasurement { field: f, .. }) => {
                        assert_eq!(f, field)
                    }
                    other => panic!("{field}: expected an invalid measurement, got {other:?}"),
                }
                assert!(
                    same_output(a.last_output(), &held),
                    "{field} changed the output"
                );
            }
            // Time not after the last tick's.
            let mut stale = state;
            stale.time_s = t - DT;
            assert!(matches!(
                a.step(&stale),
                Err(LocomotionError::TimeNotIncreasing { .. })
            ));
            let mut unnormalised = state;
            unnormalised.R_WB =
                UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(2.0, 0.0, 0.0, 0.0));
            assert!(matches!(
                a.step(&unnormalised),
                Err(LocomotionError::InvalidMeasurement { field: "R_WB", .. })
            ));
            assert!(same_output(a.last_output(), &held));
        }
        let mut oa = a.step(&state).unwrap().clone();
        let ob = b.step(&state).unwrap().clone();
        if k % 50 == 25 {
            // The resuming tick reports the 9 refused samples (8 spoilt fields and the
            // unnormalised quaternion; the stale time is not a lost sample), one tick
            // apart from the last good one; that report is the only difference.
            let at = oa
                .events
                .iter()
                .position(|e| matches!(e, Event::Fault(Fault::SensorDropout { .. })))
                .expect("the dropout is reported");
            assert!(
                matches!(oa.events[at], Event::Fault(Fault::SensorDropout { ticks: 9, gap_s }) if (gap_s - DT).abs() < 1e-12),
                "{:?}",
                oa.events[at]
            );
            oa.events.remove(at);
        }
        assert!(
            same_output(&oa, &ob),
            "tick {k}: the bad samples changed the layer"
        );
    }
    assert_ne!(
        a.phase(),
        PhaseKind::Settling,
        "the script never left settling"
    );
}

/// A tick allocates nothing beyond what clarabel allocates inside its solves (its solve
/// timer): through settling, COM shift, swing and touching, allocations per tick stay
/// within those of the SOCPs the tick solved.
#[test]
fn a_tick_allocates_nothing_of_its_own() {
    // What one clarabel solve allocates, measured on a bare stance solve whose cones are
    // active (a sideways force beyond what mu 0.7 holds: a wrench inside every cone is
    // answered without a solve).
    let model = RobotModel::quadruped().unwrap();
    let mut solver = StanceForceSolver::new(StanceForceSettings::default()).unwrap();
    let cone = FrictionCone::new(Vector3::z(), 0.7, 0.0).unwrap();
    let mut contacts = [None; 4];
    for (i, (x, y)) in [(0.38, 0.22), (0.38, -0.22), (-0.38, 0.22), (-0.38, -0.22)]
        .into_iter()
        .enumerate()
    {
        contacts[i] = Some(StanceContact {
            p_WF: Vector3::new(x, y, 0.0),
            cone,
        });
    }
    let problem = StanceProblem {
        contacts,
        p_WCom: Vector3::new(0.0, 0.0, 0.45),
        wrench_des: Vector6::new(
            0.8 * model.total_mass() * 9.81,
            0.0,
            model.total_mass() * 9.81,
            0.0,
            0.0,
            0.0,
        ),
        external: &[],
        tracking: Tracking::LeastSquares,
    };
    assert!(solver.solve(&problem).unwrap().iterations > 0);
    COUNTING.with(|c| c.set(true));
    let before = ALLOCS.load(Ordering::SeqCst);
    solver.solve(&problem).unwrap();
    let per_solve = ALLOCS.load(Ordering::SeqCst) - before;
    COUNTING.with(|c| c.set(false));
    println!("one clarabel solve allocates {per_solve} times");

    let (file, _) = robot("quadruped.toml");
    let s = resolved(&file, &model, None);
    let mut crawl = new_crawl(&file, &model, None);
    let mut t = 0.0;
    let mut phases = std::collections::BTreeSet::new();
    let mut worst_excess = 0i64;
    for k in 0..1200 {
        t += DT;
        let state = standing_state(&model, &s, t);
        COUNTING.with(|c| c.set(k > 0));
        let before = ALLOCS.load(Ordering::SeqCst);
        let out = crawl.step(&state).unwrap();
        let n = ALLOCS.load(Ordering::SeqCst) - before;
        COUNTING.with(|c| c.set(false));
        // The controller's clarabel solves (at least one counted: a held command made
        // one that failed) and the layer's others.
        let controller = out.forces.as_ref().map_or(1, |f| f.solves.max(1));
        let solves = (controller + out.extra_solves) as usize;
        if n > solves * per_solve {
            println!(
                "tick {k} ({:?}): {n} allocations for {solves} solves",
                out.phase
            );
        }
        worst_excess = worst_excess.max(n as i64 - (solves * per_solve) as i64);
        phases.insert(format!("{:?}", out.phase));
    }
    println!("phases covered: {phases:?}");
    for p in ["Settling", "ComShift", "Swinging", "Touching"] {
        assert!(phases.contains(p), "the script never reached {p}");
    }
    assert!(
        worst_excess <= 0,
        "a tick allocated {worst_excess} times more than its SOCPs"
    );
}

/// The gait of the crate's robot comes from its robot file; the compact robot's, whose file
/// overrides nothing, from its URDF: feet under the hips, body height 0.76 of the legs'
/// knee-limited extension below the hips, stride a quarter of the stance, a standing pose that puts the feet
/// there, gains scaled by mass and inertia.
#[test]
fn the_gait_is_derived_from_the_model() {
    let (qfile, qmodel) = robot("quadruped.toml");
    let q = resolved(&qfile, &qmodel, None);
    assert!((q.gait.body_height_m - 0.44).abs() < 1e-12);
    assert!((q.gait.stride_m - 0.191).abs() < 1e-12);
    assert!((q.scale.mass_ratio - 1.0).abs() < 1e-12);
    assert!((q.scale.length_ratio - 1.0).abs() < 1e-12);
    for k in 0..3 {
        assert!((q.scale.inertia_ratio[k] - 1.0).abs() < 1e-9);
    }
    assert_eq!(
        q.controller,
        haptic_foothold::wbc::ControllerSettings::default()
    );

    let (cfile, cmodel) = robot("compact.toml");
    assert_eq!(
        cfile.gait,
        GaitOverrides::default(),
        "compact.toml overrides nothing"
    );
    let c = resolved(&cfile, &cmodel, None);
    let facts = RobotFacts::of(&cmodel).unwrap();
    assert!(facts.mass_kg > 12.0 && facts.mass_kg < 15.0);
    let h = c.gait.body_height_m;
    // Its calf stops 0.92 rad short of straight: the hip-to-foot distance reaches
    // 2 × 0.213 × cos(0.46) = 0.382 m of the 0.426 m of its links, and the body height is
    // 0.76 of that (the legs keep the crate's robot's room to reach down).
    let extension = 2.0 * 0.213 * (0.5f64 * 0.92).cos();
    assert!(
        (facts.extension_m - extension).abs() < 1e-4,
        "extension {}",
        facts.extension_m
    );
    assert!((facts.reach_m - 0.426).abs() < 1e-9);
    assert!(
        (h - (facts.hip_depth_m + 0.44 / 0.58 * facts.extension_m)).abs() < 1e-9,
        "body height {h}"
    );
    // The crate's robot's knee straightens to within 0.1 rad: its extension is its reach.
    let qfacts = RobotFacts::of(&qmodel).unwrap();
    assert!(qfacts.reach_m - qfacts.extension_m < 2e-3 && qfacts.extension_m <= qfacts.reach_m);
    for (i, f) in c.gait.nominal_feet_B.iter().enumerate() {
        assert_eq!(*f, facts.feet_under_hips_B[i]);
    }
    let length = c.gait.nominal_feet_B[0][0] - c.gait.nominal_feet_B[2][0];
    assert!((c.gait.stride_m - 0.25 * length).abs() < 1e-9);
    // The standing pose puts the feet where the gait wants them, within the joint limits.
    let mut data = cmodel.make_data();
    let qs = SVector::<f64, 12>::from_column_slice(&c.gait.standing_q);
    cmodel
        .update(
            &mut data,
            &Vector3::zeros(),
            &UnitQuaternion::identity(),
            &qs,
        )
        .unwrap();
    for leg in Leg::ALL {
        let p = data.foot_position(leg);
        let want = c.gait.nominal_feet_B[leg.index()];
        assert!((p - Vector3::new(want[0], want[1], -h)).norm() < 1e-6);
        for k in 0..3 {
            let j = &cmodel.leg(leg).joints[k];
            let v = qs[3 * leg.index() + k];
            assert!(v >= j.lower_rad && v <= j.upper_rad);
        }
    }
    let m = c.scale.mass_ratio;
    assert!((m - facts.mass_kg / 35.0).abs() < 1e-9);
    let d = haptic_foothold::wbc::ControllerSettings::default();
    assert!((c.controller.kp_linear[2] - d.kp_linear[2] * m).abs() < 1e-9);
    assert!((c.controller.kp_angular[0] - d.kp_angular[0] * c.scale.inertia_ratio[0]).abs() < 1e-9);
    assert!((c.explorer.detector.force_threshold_n - 8.0 * m).abs() < 1e-9);
}

/// Settings the robot cannot honour are refused with the key and the limit.
#[test]
fn unhonourable_settings_name_the_key_and_the_limit() {
    for name in ["quadruped.toml", "compact.toml"] {
        let (file, model) = robot(name);
        let facts = RobotFacts::of(&model).unwrap();
        let mut s = LocomotionSettings::default();
        s.gait.body_height_m = Some(1.0);
        match s.resolve(&model, &file.gait) {
            Err(LocomotionError::Unhonourable { key, limit, .. }) => {
                assert_eq!(key, "gait.body_height_m");
                assert!(limit.contains(&format!("{:.3}", facts.max_body_height_m())));
            }
            other => panic!("{name}: {other:?}"),
        }
        let mut s = LocomotionSettings::default();
        let mut c = haptic_foothold::wbc::ControllerSettings::default();
        c.stance.max_normal_force_n = facts.mass_kg * 9.81 / 3.0 - 1.0;
        s.controller = Some(c);
        match s.resolve(&model, &file.gait) {
            Err(LocomotionError::Unhonourable { key, .. }) => {
                assert_eq!(key, "controller.stance.max_normal_force_n")
            }
            other => panic!("{name}: {other:?}"),
        }
        let mut s = LocomotionSettings::default();
        s.gait.com_margin_m = Some(0.45);
        match s.resolve(&model, &file.gait) {
            Err(LocomotionError::Unhonourable { key, .. }) => assert_eq!(key, "gait.com_margin_m"),
            other => panic!("{name}: {other:?}"),
        }
        let mut s = LocomotionSettings::default();
        s.gait.nominal_feet_B = Some([[2.0, 0.5], [2.0, -0.5], [-2.0, 0.5], [-2.0, -0.5]]);
        match s.resolve(&model, &file.gait) {
            Err(LocomotionError::Unhonourable { key, .. }) => {
                assert_eq!(key, "gait.nominal_feet_B")
            }
            other => panic!("{name}: {other:?}"),
        }
        let s = LocomotionSettings {
            judge_solves_per_tick: 0,
            ..Default::default()
        };
        assert!(matches!(
            s.resolve(&model, &file.gait),
            Err(LocomotionError::OutOfRange {
                what: "judge_solves_per_tick",
                ..
            })
        ));
    }
}

/// A landing that finds no ground within the landing depth rejects the foothold
/// (`NoContact`) and swings to the next shift instead of stopping the walk.
#[test]
fn a_landing_without_ground_tries_the_next_shift() {
    let (file, model) = robot("quadruped.toml");
    let s = resolved(&file, &model, Some(0.7));
    let mut crawl = new_crawl(&file, &model, Some(0.7));
    let mut t = 0.0;
    let mut landing_ticks = 0usize;
    let mut rejected = None;
    let mut after = Vec::new();
    for _ in 0..6000 {
        t += DT;
        // Never pressing: the torques are the legs' gravity compensation, so every foot's
        // residual force reads zero.
        let mut state = standing_state(&model, &s, t);
        for leg in Leg::ALL {
            pressing(&model, &mut state, leg, Vector3::zeros());
        }
        let out = crawl.step(&state).unwrap();
        if out.phase == PhaseKind::Landing && rejected.is_none() {
            landing_ticks += 1;
        }
        for e in &out.events {
            if let Event::FootholdDecided(r) = e
                && r.decision == FootholdDecision::Rejected
                && rejected.is_none()
            {
                rejected = Some(*r);
            }
            assert!(!matches!(e, Event::StepDone { .. }), "stood on no ground");
        }
        if rejected.is_some() {
            after.push(out.phase);
            if after.len() > 3 {
                break;
            }
        }
    }
    let r = rejected.expect("no rejection after the landing depth");
    assert_eq!(
        r.reason,
        Some(haptic_foothold::planning::RejectReason::NoContact)
    );
    // It descended for the landing depth at the landing speed, then swung to a shift.
    let expected = s.gait.max_landing_depth_m / s.gait.landing_speed_mps / DT;
    assert!(
        (landing_ticks as f64 - expected).abs() <= 3.0,
        "{landing_ticks} landing ticks, expected {expected:.0}"
    );
    assert!(after.contains(&PhaseKind::Swinging), "{after:?}");
}

/// Runs the fixed-cone crawl on scripted measurements in which no foothold has ground,
/// until the walk stops or `ticks` pass; after a detour begins or a leg gives up, a landing
/// of that leg finds ground (it goes back to where it stood). Returns the events in order.
fn run_without_ground(max_detours: u32, ticks: usize) -> (ResolvedSettings, Vec<Event>) {
    run_without_ground_lifted(max_detours, ticks, 0.0)
}

/// As [`run_without_ground`], with the whole robot measured `lift_m` higher while the
/// detouring leg lands (so that leg's foot stops that far above where it stood).
fn run_without_ground_lifted(
    max_detours: u32,
    ticks: usize,
    lift_m: f64,
) -> (ResolvedSettings, Vec<Event>) {
    let (file, model) = robot("quadruped.toml");
    let mut settings = LocomotionSettings {
        fixed_cone_mu: Some(0.7),
        ..Default::default()
    };
    settings.gait.max_detours = max_detours;
    // Scripted states: see `resolved`.
    settings.gait.abort_on_lost_margin = false;
    let s = settings.resolve(&model, &file.gait).unwrap();
    let cone = FrictionCone::new(Vector3::z(), 0.8, 0.0).unwrap();
    let mut crawl = HapticCrawl::new(&model, s.clone(), cone, Vector3::new(3.0, 0.0, 0.0)).unwrap();
    let mut events = Vec::new();
    let mut detouring: Option<Leg> = None;
    let mut t = 0.0;
    for _ in 0..ticks {
        t += DT;
        let mut state = standing_state(&model, &s, t);
        for leg in Leg::ALL {
            pressing(&model, &mut state, leg, Vector3::zeros());
        }
        if let Some(leg) = detouring
            && crawl.last_output().phase == PhaseKind::Landing
        {
            pressing(&model, &mut state, leg, Vector3::new(0.0, 0.0, 60.0));
            state.p_WB.z += lift_m;
        }
        let out = crawl.step(&state).unwrap();
        let mut stopped = false;
        for e in &out.events {
            match e {
                Event::Detour { leg, .. } => detouring = Some(*leg),
                // A leg that gives up goes back to where it stood too.
                Event::FootholdDecided(r) if r.decision == FootholdDecision::GivenUp => {
                    detouring = Some(r.leg)
                }
                Event::StepDone { leg, .. } if Some(*leg) == detouring => detouring = None,
                Event::Stopped(_) => stopped = true,
                _ => {}
            }
            events.push(e.clone());
        }
        if stopped || events.iter().any(|e| matches!(e, Event::StepDone { .. })) {
            break;
        }
    }
    (s, events)
}

#[test]
fn a_leg_without_a_foothold_goes_back_and_the_walk_detours_away_from_it() {
    let (s, events) = run_without_ground(2, 40_000);
    let rejected = events
        .iter()
        .filter(
            |e| matches!(e, Event::FootholdDecided(r) if r.decision == FootholdDecision::Rejected),
        )
        .count();
    assert_eq!(
        rejected as u32,
        s.plugin.max_retries + 1,
        "every shift rejected before the detour"
    );
    let Some((leg, waypoint)) = events.iter().find_map(|e| match e {
        Event::Detour { leg, waypoint_W } => Some((*leg, *waypoint_W)),
        _ => None,
    }) else {
        panic!("no detour: {events:?}")
    };
    // One stance width to the side away from the stuck leg, half a stance length ahead of
    // the feet's centre (the scripted robot stands at the origin, goal along +x).
    let feet = s.gait.nominal_feet_B;
    let width = 0.5 * ((feet[0][1] - feet[1][1]).abs() + (feet[2][1] - feet[3][1]).abs());
    let length = 0.5 * ((feet[0][0] - feet[2][0]).abs() + (feet[1][0] - feet[3][0]).abs());
    let side = feet[leg.index()][1].signum();
    assert!(
        (waypoint.y + side * width).abs() < 0.02,
        "waypoint {waypoint:?} not {width} m away from {leg:?}'s side"
    );
    assert!(
        (waypoint.x - 0.5 * length).abs() < 0.05,
        "waypoint {waypoint:?}"
    );
    // The leg went back to the foothold it stood on, with its cone, and stands again.
    let returned = events
        .iter()
        .find_map(|e| match e {
            Event::FootholdDecided(r) if r.decision == FootholdDecision::Returned => Some(*r),
            _ => None,
        })
        .expect("no return to the old foothold");
    assert_eq!(returned.leg, leg);
    assert!(returned.cone.is_some_and(|c| (c.mu() - 0.8).abs() < 1e-12));
    assert!(
        events
            .iter()
            .any(|e| matches!(e, Event::StepDone { leg: l, .. } if *l == leg))
    );
    assert!(
        !events.iter().any(|e| matches!(e, Event::Stopped(_))),
        "a detour is not a stop"
    );
}

/// A leg that gives up goes back onto the foothold it stood on, with its cone, before the
/// walk stops: put down where it was, it would stand on the ground it just rejected.
#[test]
fn without_detours_a_leg_without_a_foothold_gives_up_returns_and_stops() {
    let (_, events) = run_without_ground(0, 40_000);
    assert!(!events.iter().any(|e| matches!(e, Event::Detour { .. })));
    let at = |f: &dyn Fn(&Event) -> bool| events.iter().position(f);
    let given_up =
        at(&|e| matches!(e, Event::FootholdDecided(r) if r.decision == FootholdDecision::GivenUp))
            .expect("no give-up");
    let returned =
        at(&|e| matches!(e, Event::FootholdDecided(r) if r.decision == FootholdDecision::Returned))
            .expect("no return to the old foothold");
    let stopped = at(&|e| {
        matches!(
            e,
            Event::Stopped(haptic_foothold::locomotion::StopReason::NoFoothold { .. })
        )
    })
    .unwrap_or_else(|| panic!("{events:?}"));
    assert!(given_up < returned && returned < stopped, "{events:?}");
    assert!(
        !events.iter().any(|e| matches!(e, Event::PutDown { .. })),
        "put down instead of returned: {events:?}"
    );
}

/// A landing whose foot stops off the foothold's plane (here 3 cm above where it stood,
/// twice the derived tolerance of half the foot radius) is not stood on: it is rejected
/// as `LandedOffPlane` with its offset, and a failed return ends the walk (`NoGround`).
/// Within the tolerance (5 mm) the same return is stood on.
#[test]
fn a_landing_off_the_foothold_plane_is_rejected() {
    let (s, events) = run_without_ground_lifted(2, 40_000, 0.03);
    assert!(
        (s.gait.max_landing_offset_m - 0.015).abs() < 1e-9,
        "{}",
        s.gait.max_landing_offset_m
    );
    let offset = events
        .iter()
        .find_map(|e| match e {
            Event::FootholdDecided(r) => match r.reason {
                Some(RejectReason::LandedOffPlane { offset_m }) => Some(offset_m),
                _ => None,
            },
            _ => None,
        })
        .expect("no landing rejected off its plane");
    assert!((offset - 0.03).abs() < 2e-3, "offset {offset}");
    assert!(
        events.iter().any(|e| matches!(
            e,
            Event::Stopped(haptic_foothold::locomotion::StopReason::NoGround { .. })
        )),
        "{events:?}"
    );
    let (_, events) = run_without_ground_lifted(2, 40_000, 0.005);
    assert!(events.iter().any(
        |e| matches!(e, Event::FootholdDecided(r) if r.decision == FootholdDecision::Returned)
    ));
}

/// The standing state of [`standing_state`] with the base `base_drop_m` lower and `leg`'s
/// foot `drop_m` lower (world) than standing, the other feet where they stood, by Newton
/// steps on each leg's joints: a trunk lowered over a foot on a lower tile.
fn lowered_state(
    model: &RobotModel,
    s: &ResolvedSettings,
    base_drop_m: f64,
    leg: Leg,
    drop_m: f64,
    time_s: f64,
) -> RobotState {
    let mut state = standing_state(model, s, time_s);
    let mut data = model.make_data();
    model
        .update(&mut data, &state.p_WB, &state.R_WB, &state.q)
        .unwrap();
    let targets: Vec<Vector3<f64>> = Leg::ALL
        .iter()
        .map(|&l| data.foot_position(l) - Vector3::z() * if l == leg { drop_m } else { 0.0 })
        .collect();
    state.p_WB.z -= base_drop_m;
    for _ in 0..50 {
        model
            .update(&mut data, &state.p_WB, &state.R_WB, &state.q)
            .unwrap();
        for l in Leg::ALL {
            let e = targets[l.index()] - data.foot_position(l);
            let dq = data.foot_jacobian(l).try_inverse().unwrap() * e;
            for k in 0..3 {
                state.q[3 * l.index() + k] += dq[k];
            }
        }
    }
    model
        .update(&mut data, &state.p_WB, &state.R_WB, &state.q)
        .unwrap();
    for l in Leg::ALL {
        assert!((data.foot_position(l) - targets[l.index()]).norm() < 1e-8);
        for k in 0..3 {
            let j = &model.leg(l).joints[k];
            let v = state.q[3 * l.index() + k];
            assert!(v >= j.lower_rad && v <= j.upper_rad, "{l:?} joint {k}: {v}");
        }
    }
    state
}

/// A centre-of-mass shift never asks a stance leg for more than `REACH_FRACTION` of its
/// knee-limited extension. The trunk stands lowered with a foot on lower ground; the body
/// height over the feet's mean would raise the trunk and put that foot beyond the cap
/// (checked), and the shift's goal is lowered instead. On the compact robot, whose knee stops 0.92 rad short of
/// straight, such a foot reached its knee stop and lifted off in a walk (steep field,
/// seed 1008) before this cap.
#[test]
fn a_shift_keeps_a_lower_foot_within_the_legs_reach() {
    use haptic_foothold::locomotion::REACH_FRACTION;
    for name in ["quadruped.toml", "compact.toml"] {
        let (file, model) = robot(name);
        let s = resolved(&file, &model, Some(0.7));
        let facts = RobotFacts::of(&model).unwrap();
        let e = REACH_FRACTION * facts.extension_m;
        for low in Leg::ALL {
            // The drop `D` of the foot, and of the base with it (the three other legs bend),
            // at which the body height over the feet's mean would put the foot at 0.99 of
            // the extension from its hip: the base rises by 3 D / 4 less than the foot fell.
            let mut data = model.make_data();
            let st = standing_state(&model, &s, 0.0);
            model.update(&mut data, &st.p_WB, &st.R_WB, &st.q).unwrap();
            let hip = data.joint_pose(low, 1).unwrap().translation.vector;
            let foot = *data.foot_position(low);
            let d_xy = (hip - foot).xy().norm();
            let hip_below_base = st.p_WB.z - hip.z;
            let want = 0.99 * facts.extension_m;
            let drop = (4.0 / 3.0)
                * ((want * want - d_xy * d_xy).sqrt() - (s.gait.body_height_m - hip_below_base));
            assert!(drop > 0.0, "{name}: {drop}");
            let mut crawl = new_crawl(&file, &model, Some(0.7));
            let mut t = 0.0;
            let mut goal = None;
            let mut state = lowered_state(&model, &s, drop, low, drop, t);
            for _ in 0..4000 {
                t += DT;
                state.time_s = t;
                let out = crawl.step(&state).unwrap();
                if out.phase == PhaseKind::ComShift {
                    goal = Some((out.trunk.p_WB, out.trunk.R_WB));
                } else if goal.is_some() {
                    break;
                }
            }
            let (p_goal, R_goal) = goal.unwrap_or_else(|| panic!("{name}: no shift"));
            // Every foot within the cap of its hip at the goal (the joints as measured),
            // and the lowered one beyond it at the body height over the feet's mean.
            model
                .update(&mut data, &state.p_WB, &state.R_WB, &state.q)
                .unwrap();
            let feet: Vec<Vector3<f64>> =
                Leg::ALL.iter().map(|&l| *data.foot_position(l)).collect();
            let X_WB = *data.base_pose();
            let mean_z = feet.iter().map(|f| f.z).sum::<f64>() / 4.0;
            let nominal = Vector3::new(p_goal.x, p_goal.y, mean_z + s.gait.body_height_m);
            let mut worst = 0.0f64;
            let mut low_nominal = 0.0;
            for leg in Leg::ALL {
                let p_BH = X_WB.inverse_transform_point(&nalgebra::Point3::from(
                    data.joint_pose(leg, 1).unwrap().translation.vector,
                ));
                let offset = R_goal * p_BH.coords;
                worst = worst.max((p_goal + offset - feet[leg.index()]).norm());
                if leg == low {
                    low_nominal = (nominal + offset - feet[leg.index()]).norm();
                }
            }
            println!(
                "{name}, {low:?} {:.1} mm lower: largest hip-to-foot {worst:.4} m at the goal \
                 (z {:.4} m), {low_nominal:.4} m at the body height alone (z {:.4} m), cap {e:.4} m",
                1e3 * drop,
                p_goal.z,
                nominal.z
            );
            assert!(worst <= e + 1e-6, "{name} {low:?}: {worst} > {e}");
            assert!(low_nominal > e, "{name} {low:?}: {low_nominal}");
        }
    }
}

/// Every tick, the trunk target stands no higher than puts a stance foot `REACH_FRACTION`
/// of the extension from its hip flexion joint, measured at that tick: with one foot
/// lowered so that it stands at 0.99 of the extension from its hip (the knee 0.02–0.03
/// rad from its stop on the compact robot), the first tick's target (holding where the
/// trunk stands) is lowered until that foot is exactly at the cap, and a level stance is
/// left where it stands. On the steep field (compact robot, seed 1008) a foot within the
/// cap at the shift's planned goal still reached its knee stop as the trunk's attitude
/// drifted, lifted off and the robot fell.
#[test]
fn the_trunk_target_keeps_every_stance_foot_within_the_legs_reach() {
    use haptic_foothold::locomotion::REACH_FRACTION;
    for name in ["quadruped.toml", "compact.toml"] {
        let (file, model) = robot(name);
        let s = resolved(&file, &model, Some(0.7));
        let facts = RobotFacts::of(&model).unwrap();
        let e = REACH_FRACTION * facts.extension_m;
        let mut data = model.make_data();
        // A level stance: no foot near the cap, the target is where the trunk stands.
        let st = standing_state(&model, &s, DT);
        let mut crawl = new_crawl(&file, &model, Some(0.7));
        let out = crawl.step(&st).unwrap();
        assert_eq!(out.trunk.p_WB, st.p_WB, "{name}");
        for low in Leg::ALL {
            model.update(&mut data, &st.p_WB, &st.R_WB, &st.q).unwrap();
            let hip = data.joint_pose(low, 1).unwrap().translation.vector;
            let foot = *data.foot_position(low);
            let d_xy = (hip - foot).xy().norm();
            let want = 0.99 * facts.extension_m;
            let drop = (want * want - d_xy * d_xy).sqrt() - (hip.z - foot.z);
            assert!(drop > 0.0, "{name}: {drop}");
            let state = lowered_state(&model, &s, 0.0, low, drop, DT);
            model
                .update(&mut data, &state.p_WB, &state.R_WB, &state.q)
                .unwrap();
            let before = (data.joint_pose(low, 1).unwrap().translation.vector
                - data.foot_position(low))
            .norm();
            assert!(before > e + 1e-3, "{name} {low:?}: {before}");
            let mut crawl = new_crawl(&file, &model, Some(0.7));
            let out = crawl.step(&state).unwrap();
            let lowered = state.p_WB.z - out.trunk.p_WB.z;
            // The hip moved down with the trunk by `lowered`: the foot at the cap.
            let at_target = (data.joint_pose(low, 1).unwrap().translation.vector
                - Vector3::z() * lowered
                - data.foot_position(low))
            .norm();
            println!(
                "{name}, {low:?} {:.1} mm lower: hip-to-foot {before:.4} m, target lowered \
                 {:.1} mm to {at_target:.4} m (cap {e:.4} m)",
                1e3 * drop,
                1e3 * lowered
            );
            assert!(lowered > 0.0, "{name} {low:?}: {lowered}");
            assert!(
                (at_target - e).abs() < 1e-9,
                "{name} {low:?}: {at_target} vs {e}"
            );
            assert!(out.trunk.v_WB.z <= 0.0, "{name} {low:?}");
        }
    }
}

/// The centre-of-mass shift's trunk target carries its own velocity and the force of its
/// acceleration (`TrunkTarget::v_WB`, `wrench_ff`): the finite differences of its position
/// over the shift, and nothing once it is done. Without them the trunk PD lags a moving
/// target by `kd / kp` times its speed (0.1 s): on the steep field the compact robot's
/// trunk still moved at 0.2 m/s, 2 cm short of its goal, when the next leg lifted.
#[test]
fn the_shift_feeds_its_velocity_and_acceleration_forward() {
    for name in ["quadruped.toml", "compact.toml"] {
        let (file, model) = robot(name);
        let s = resolved(&file, &model, Some(0.7));
        let mut crawl = new_crawl(&file, &model, Some(0.7));
        let m = model.total_mass();
        let mut t = 0.0;
        let mut shift = Vec::new();
        let mut after = None;
        for _ in 0..4000 {
            t += DT;
            let out = crawl.step(&standing_state(&model, &s, t)).unwrap();
            if out.phase == PhaseKind::ComShift {
                shift.push(out.trunk);
            } else if !shift.is_empty() {
                after = Some(out.trunk);
                break;
            }
        }
        assert!(shift.len() > 100, "{name}: {} shift ticks", shift.len());
        let moved = (shift[shift.len() - 1].p_WB - shift[0].p_WB).norm();
        assert!(moved > 0.01, "{name}: moved {moved}");
        let (mut worst_v, mut worst_f, mut peak_v) = (0.0f64, 0.0f64, 0.0f64);
        for k in 1..shift.len() - 1 {
            let v = (shift[k + 1].p_WB - shift[k - 1].p_WB) / (2.0 * DT);
            let a = (shift[k + 1].p_WB - 2.0 * shift[k].p_WB + shift[k - 1].p_WB) / (DT * DT);
            worst_v = worst_v.max((shift[k].v_WB - v).norm());
            worst_f = worst_f.max((shift[k].wrench_ff.fixed_rows::<3>(0) - a * m).norm());
            peak_v = peak_v.max(v.norm());
        }
        assert!(peak_v > 0.02, "{name}: peak speed {peak_v}");
        // Central differences of a cubic: exact for the velocity up to O(DT²) of the
        // jerk, for the acceleration to O(DT²) of its (zero) fourth derivative.
        assert!(worst_v < 1e-3 * peak_v, "{name}: velocity off by {worst_v}");
        assert!(
            worst_f < 1e-3 * m * peak_v / s.gait.com_shift_s,
            "{name}: force off by {worst_f}"
        );
        let after = after.unwrap();
        assert_eq!(after.v_WB, Vector3::zeros(), "{name}");
        assert_eq!(after.wrench_ff, Vector6::zeros(), "{name}");
    }
}
