//! The haptic plugin's stance judge spread over control ticks: a plugin driven with
//! `begin_judge` / `begin_recall` and `poll` (one SOCP per poll, or a few) decides and
//! records exactly what a twin calling the one-shot `judge` / `recall` does, on seeded
//! random stances and estimates; a job never needs more than `MAX_JUDGE_SOLVES` solves;
//! misuse is a typed error that changes nothing; and a poll allocates no more than the one
//! clarabel solve inside it (counted with a per-thread counting global allocator).
//!
//! Runs without the `sim` feature.
#![allow(non_snake_case)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use haptic_foothold::FrictionCone;
use haptic_foothold::estimation::synthetic::slope_normal;
use haptic_foothold::estimation::{Classification, ExplorationFailure, FootholdEstimate};
use haptic_foothold::planning::{
    CrawlPlanner, CrawlSettings, Decision, HapticPlugin, HapticPluginSettings, MAX_JUDGE_SOLVES,
    NextStance, PlannedStep, PlanningError, RejectReason,
};
use haptic_foothold::wbc::{
    ConeMode, Leg, StanceContact, StanceForceSettings, StanceForceSolver, StanceProblem, Tracking,
};
use nalgebra::{Vector2, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[path = "fixtures/planning.rs"]
mod fixtures;
use fixtures::{RF_AT, a_step, estimate, estimate_at, plugin, stance};

// ---- Allocation counting, per thread (the test harness runs tests in parallel). ----

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Heap allocations (alloc, alloc_zeroed, realloc) made by `f` on this thread.
fn allocations<T>(f: impl FnOnce() -> T) -> (usize, T) {
    let before = ALLOCS.with(Cell::get);
    let out = f();
    (ALLOCS.with(Cell::get) - before, out)
}

// ---- Random scenarios. ----

/// One call of a scenario.
#[derive(Debug, Clone)]
enum Action {
    Judge(PlannedStep, Box<FootholdEstimate>, NextStance),
    Recall(PlannedStep, NextStance),
}

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// Random plugin settings around the defaults.
fn random_settings(rng: &mut ChaCha8Rng) -> HapticPluginSettings {
    HapticPluginSettings {
        lateral_force_fraction: uniform(rng, 0.0, 0.4),
        friction_margin_rad: uniform(rng, 0.0, 0.08),
        force_error_n: uniform(rng, 0.0, 3.0),
        use_shrunk_cone: rng.random_bool(0.7),
        ..Default::default()
    }
}

/// The stance `leg` joins: the other feet near their nominal places on random slopes and
/// frictions (one of them lifted now and then), a random COM, mass and margin.
fn random_stance(rng: &mut ChaCha8Rng, leg: Leg) -> NextStance {
    let crawl = CrawlSettings::default();
    let mut feet = [None; 4];
    let lifted = if rng.random_bool(0.2) {
        Some(Leg::ALL[rng.random_range(0..4)])
    } else {
        None
    };
    for l in Leg::ALL {
        if l == leg || Some(l) == lifted {
            continue;
        }
        let [x, y] = crawl.nominal_feet_B[l.index()];
        let normal = slope_normal(
            uniform(rng, 0.0, 0.4),
            uniform(rng, 0.0, std::f64::consts::TAU),
        );
        let cone = FrictionCone::new(
            normal.into_inner(),
            uniform(rng, 0.05, 1.0),
            uniform(rng, 0.0, 0.05),
        )
        .unwrap();
        feet[l.index()] = Some(StanceContact {
            p_WF: Vector3::new(
                x + uniform(rng, -0.05, 0.05),
                y + uniform(rng, -0.05, 0.05),
                uniform(rng, -0.05, 0.05),
            ),
            cone,
        });
    }
    NextStance {
        feet,
        p_WCom: Vector3::new(
            uniform(rng, -0.05, 0.05),
            uniform(rng, -0.05, 0.05),
            uniform(rng, 0.35, 0.5),
        ),
        mass_kg: uniform(rng, 10.0, 50.0),
        com_margin_m: uniform(rng, 0.02, 0.1),
        foot_radius_m: 0.03,
    }
}

/// A step of `leg` to near its nominal place (now and then close to the body's midline,
/// so that a support triangle is thin).
fn random_step(rng: &mut ChaCha8Rng, leg: Leg) -> PlannedStep {
    let [x, y] = CrawlSettings::default().nominal_feet_B[leg.index()];
    let y = if rng.random_bool(0.15) {
        y * uniform(rng, 0.0, 0.4)
    } else {
        y + uniform(rng, -0.05, 0.05)
    };
    PlannedStep {
        leg,
        foothold_W: Vector3::new(x + uniform(rng, -0.02, 0.12), y, 0.0),
        com_target_W: Vector3::zeros(),
        yaw_rad: 0.0,
        shift: rng.random_range(0..3),
    }
}

/// An exploration of `step`'s foothold: mostly planar on a random slope, now and then an
/// edge, no ground or an uncertain one.
fn random_estimate(rng: &mut ChaCha8Rng, step: &PlannedStep) -> FootholdEstimate {
    let normal = slope_normal(
        uniform(rng, 0.0, 0.6),
        uniform(rng, 0.0, std::f64::consts::TAU),
    );
    let mut e = estimate_at(
        step.foothold_W.xy(),
        normal,
        uniform(rng, 0.1, 1.0),
        uniform(rng, 0.0, 0.12),
    );
    match rng.random_range(0..20) {
        0 => {
            e.classification = Classification::NonPlanar {
                rms_residual_m: 4e-3,
                p_value: 1e-6,
            }
        }
        1 => {
            e.failure = Some(ExplorationFailure::NoContact);
            e.touches = 0;
        }
        2 => e.mu_confidence = 0.5,
        _ => {}
    }
    e
}

/// A scenario of judgements and recalls near earlier footholds.
fn scenario(seed: u64) -> (HapticPluginSettings, Vec<Action>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let settings = random_settings(&mut rng);
    let mut actions = Vec::new();
    let mut judged: Vec<PlannedStep> = Vec::new();
    for _ in 0..8 {
        let leg = Leg::ALL[rng.random_range(0..4)];
        if !judged.is_empty() && rng.random_bool(0.4) {
            let mut step = judged[rng.random_range(0..judged.len())];
            step.foothold_W.x += uniform(&mut rng, -0.04, 0.04);
            step.foothold_W.y += uniform(&mut rng, -0.02, 0.02);
            let stance = random_stance(&mut rng, step.leg);
            actions.push(Action::Recall(step, stance));
        } else {
            let step = random_step(&mut rng, leg);
            let e = random_estimate(&mut rng, &step);
            let stance = random_stance(&mut rng, leg);
            judged.push(step);
            actions.push(Action::Judge(step, Box::new(e), stance));
        }
    }
    (settings, actions)
}

fn plugin_with(settings: HapticPluginSettings) -> HapticPlugin<CrawlPlanner> {
    HapticPlugin::new(
        CrawlPlanner::new(CrawlSettings::default()).unwrap(),
        settings,
    )
    .unwrap()
}

/// Polls the pending job with budgets from `budget` until it is decided; the decision
/// and the number of polls. Checks the bound of the solves left on the way.
fn drive(p: &mut HapticPlugin<CrawlPlanner>, mut budget: impl FnMut() -> u32) -> (Decision, u32) {
    let mut left = p.pending_solves().expect("a job is pending");
    assert!(left <= MAX_JUDGE_SOLVES, "{left} solves");
    let mut polls = 0;
    loop {
        let max_solves = budget();
        polls += 1;
        match p.poll(max_solves).unwrap() {
            Some(d) => {
                assert_eq!(p.pending_solves(), None);
                return (d, polls);
            }
            None => {
                // A poll that stops short spent its whole budget.
                let now = p.pending_solves().expect("still pending");
                assert!(
                    now + max_solves <= left,
                    "{left} -> {now} with {max_solves}"
                );
                left = now;
                assert!(
                    polls < MAX_JUDGE_SOLVES,
                    "more than {MAX_JUDGE_SOLVES} polls"
                );
            }
        }
    }
}

/// Tallies of the decisions seen, to show the scenarios reach every exit of the check.
#[derive(Debug, Default)]
struct Tally {
    accepted: u32,
    reused: u32,
    too_steep_failed: u32,
    too_steep_no_room: u32,
    thin: u32,
    other_rejected: u32,
    no_recall: u32,
    most_polls: u32,
}

impl Tally {
    fn add(&mut self, d: &Decision, polls: u32) {
        match d {
            Decision::Accepted(_) => self.accepted += 1,
            Decision::Reused(_) => self.reused += 1,
            Decision::Rejected(RejectReason::TooSteep {
                failed_with: Some(_),
                ..
            }) => self.too_steep_failed += 1,
            Decision::Rejected(RejectReason::TooSteep {
                failed_with: None, ..
            }) => self.too_steep_no_room += 1,
            Decision::Rejected(RejectReason::ThinSupport { .. }) => self.thin += 1,
            Decision::Rejected(_) => self.other_rejected += 1,
        }
        self.most_polls = self.most_polls.max(polls);
    }
}

#[test]
fn polled_judgements_match_the_one_shot_ones() {
    let mut tally = Tally::default();
    for seed in 0..60 {
        let (settings, actions) = scenario(seed);
        let mut one_shot = plugin_with(settings);
        let mut by_one = plugin_with(settings);
        let mut by_some = plugin_with(settings);
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
        for (k, action) in actions.iter().enumerate() {
            let ctx = format!("seed {seed}, action {k}: {action:?}");
            match action {
                Action::Judge(step, e, stance) => {
                    let want = one_shot.judge(step, e, stance).unwrap();
                    by_one.begin_judge(step, e, stance).unwrap();
                    let (got, polls) = drive(&mut by_one, || 1);
                    assert_eq!(got, want, "{ctx}");
                    tally.add(&got, polls);
                    by_some.begin_judge(step, e, stance).unwrap();
                    let (got, _) = drive(&mut by_some, || rng.random_range(1..=5));
                    assert_eq!(got, want, "{ctx}");
                }
                Action::Recall(step, stance) => {
                    let want = one_shot.recall(step, stance).unwrap();
                    let started = by_one.begin_recall(step, stance).unwrap();
                    assert_eq!(started, want.is_some(), "{ctx}");
                    if started {
                        let (got, polls) = drive(&mut by_one, || 1);
                        assert_eq!(Some(got), want, "{ctx}");
                        tally.add(&got, polls);
                    } else {
                        tally.no_recall += 1;
                        assert_eq!(by_one.pending_solves(), None);
                        assert_eq!(by_one.poll(1), Err(PlanningError::NoPendingJudgement));
                    }
                    if by_some.begin_recall(step, stance).unwrap() {
                        let (got, _) = drive(&mut by_some, || rng.random_range(1..=5));
                        assert_eq!(Some(got), want, "{ctx}");
                    }
                }
            }
            for p in [&by_one, &by_some] {
                assert_eq!(p.records(), one_shot.records(), "{ctx}");
                assert_eq!(p.known(), one_shot.known(), "{ctx}");
            }
        }
    }
    println!("{tally:?}");
    assert!(tally.accepted > 0 && tally.reused > 0, "{tally:?}");
    assert!(
        tally.too_steep_failed > 0 && tally.too_steep_no_room > 0,
        "{tally:?}"
    );
    assert!(tally.thin > 0 && tally.other_rejected > 0, "{tally:?}");
    assert!(tally.no_recall > 0, "{tally:?}");
    // Some jobs ran all twelve solves, one per poll.
    assert_eq!(tally.most_polls, MAX_JUDGE_SOLVES, "{tally:?}");
}

#[test]
fn a_job_decided_without_the_stance_check_needs_no_solve() {
    let mut p = plugin();
    let step = a_step(&mut p);
    let mut edge = estimate(Vector3::z_axis(), 0.6, 0.02);
    edge.classification = Classification::NonPlanar {
        rms_residual_m: 4e-3,
        p_value: 1e-6,
    };
    p.begin_judge(&step, &edge, &stance(0.8)).unwrap();
    assert_eq!(p.pending_solves(), Some(0));
    assert!(p.records().is_empty(), "recorded only when polled");
    assert!(matches!(
        p.poll(1).unwrap(),
        Some(Decision::Rejected(RejectReason::NonPlanar { .. }))
    ));
    assert_eq!(p.records().len(), 1);
    assert_eq!(p.known().len(), 1);
    // A good foothold needs the whole check: 3 triangles × 4 corners.
    let good = estimate(Vector3::z_axis(), 0.6, 0.02);
    p.begin_judge(&step, &good, &stance(0.8)).unwrap();
    assert_eq!(p.pending_solves(), Some(MAX_JUDGE_SOLVES));
    let (d, polls) = drive(&mut p, || 1);
    assert!(matches!(d, Decision::Accepted(_)));
    assert_eq!(polls, MAX_JUDGE_SOLVES);
}

#[test]
fn polling_without_a_job_or_budget_is_an_error_that_changes_nothing() {
    let mut p = plugin();
    assert_eq!(p.poll(1), Err(PlanningError::NoPendingJudgement));
    assert_eq!(p.pending_solves(), None);
    let step = a_step(&mut p);
    let good = estimate(Vector3::z_axis(), 0.6, 0.02);
    let st = stance(0.8);
    p.begin_judge(&step, &good, &st).unwrap();
    assert_eq!(p.poll(1), Ok(None));
    let left = p.pending_solves();
    assert!(matches!(
        p.poll(0),
        Err(PlanningError::OutOfRange {
            what: "max_solves",
            ..
        })
    ));
    assert_eq!(p.pending_solves(), left);
    assert!(p.records().is_empty() && p.known().is_empty());
    // The job goes on as if poll(0) had not happened.
    let mut twin = plugin();
    let want = twin.judge(&step, &good, &st).unwrap();
    assert_eq!(drive(&mut p, || 1).0, want);
    assert_eq!(p.records(), twin.records());
    assert_eq!(p.known(), twin.known());
    // Finished: nothing pending any more.
    assert_eq!(p.poll(1), Err(PlanningError::NoPendingJudgement));
    assert!(matches!(p.poll(0), Err(PlanningError::OutOfRange { .. })));
    // No foothold within the reuse radius: no job.
    let mut far = step;
    far.foothold_W.x += 0.2;
    assert!(!p.begin_recall(&far, &st).unwrap());
    assert_eq!(p.poll(1), Err(PlanningError::NoPendingJudgement));
}

#[test]
fn a_new_job_discards_the_pending_one_and_bad_input_keeps_it() {
    let mut p = plugin();
    let step = a_step(&mut p);
    let st = stance(0.8);
    let first = estimate(Vector3::z_axis(), 0.6, 0.02);
    p.begin_judge(&step, &first, &st).unwrap();
    assert_eq!(p.poll(1), Ok(None));
    // Bad input to a new job: the same errors as the one-shot call, and the pending job
    // stays as it was.
    let left = p.pending_solves();
    let mut bad = first;
    bad.contacts_W[1].x = f64::INFINITY;
    let mut one_foot = st;
    one_foot.feet[Leg::LeftHind.index()] = None;
    one_foot.feet[Leg::RightHind.index()] = None;
    let mut no_mass = st;
    no_mass.mass_kg = -1.0;
    let mut nan_com = st;
    nan_com.p_WCom.z = f64::NAN;
    let mut twin = plugin();
    for (e, s) in [
        (&bad, &st),
        (&first, &one_foot),
        (&first, &no_mass),
        (&first, &nan_com),
    ] {
        let err = p.begin_judge(&step, e, s).unwrap_err();
        assert_eq!(Err(err), twin.judge(&step, e, s));
        assert_eq!(p.pending_solves(), left);
    }
    // A second job replaces the first, which is never recorded.
    let second = estimate_at(
        Vector2::new(RF_AT[0] + 0.05, RF_AT[1]),
        slope_normal(0.2, 1.0),
        0.7,
        0.02,
    );
    let mut step2 = step;
    step2.foothold_W.x += 0.05;
    p.begin_judge(&step2, &second, &st).unwrap();
    let got = drive(&mut p, || 1).0;
    let want = twin.judge(&step2, &second, &st).unwrap();
    assert_eq!(got, want);
    assert_eq!(p.records(), twin.records());
    assert_eq!(p.known(), twin.known());
    assert_eq!(p.records().len(), 1);
    // A recall replaces a pending judgement too.
    p.begin_judge(&step, &first, &st).unwrap();
    assert_eq!(p.poll(1), Ok(None));
    assert!(p.begin_recall(&step2, &st).unwrap());
    let got = drive(&mut p, || 1).0;
    assert_eq!(Some(got), twin.recall(&step2, &st).unwrap());
    assert_eq!(p.records(), twin.records());
    assert_eq!(p.known(), twin.known());
}

/// The exact-wrench problem of the plugin's first support triangle for the right front
/// foot on flat ground: held when `mu` is large, infeasible when it is tiny.
fn bare_problem(mu: f64, lateral_N: f64) -> StanceProblem<'static> {
    let st = stance(mu);
    let mut contacts = st.feet;
    contacts[Leg::RightHind.index()] = None;
    contacts[Leg::RightFront.index()] = Some(StanceContact {
        p_WF: Vector3::new(RF_AT[0], RF_AT[1], 0.0),
        cone: FrictionCone::exact(Vector3::z(), mu).unwrap(),
    });
    let centroid = contacts
        .iter()
        .flatten()
        .fold(Vector3::zeros(), |a, c| a + c.p_WF)
        / 3.0;
    StanceProblem {
        contacts,
        p_WCom: Vector3::new(centroid.x, centroid.y, 0.45),
        wrench_des: Vector6::new(lateral_N, 0.0, 343.0, 0.0, 0.0, 0.0),
        external: &[],
        tracking: Tracking::Exact,
    }
}

#[test]
fn a_poll_allocates_no_more_than_one_solve() {
    // One bare solve of the plugin's kind (nominal cones, exact wrench), held and not.
    let mut solver = StanceForceSolver::new(StanceForceSettings {
        cone_mode: ConeMode::Nominal,
        ..Default::default()
    })
    .unwrap();
    let held = bare_problem(0.8, 34.0);
    let not_held = bare_problem(0.01, 100.0);
    let (first_solve, r) = allocations(|| solver.solve(&held));
    assert!(r.is_ok(), "{r:?}");
    let (_, r) = allocations(|| solver.solve(&not_held));
    assert!(r.is_err(), "{r:?}");
    let mut per_solve_held = 0;
    let mut per_solve_not_held = 0;
    for _ in 0..10 {
        let (n, r) = allocations(|| solver.solve(&held));
        assert!(r.is_ok());
        per_solve_held = per_solve_held.max(n);
        let (n, r) = allocations(|| solver.solve(&not_held));
        assert!(r.is_err());
        per_solve_not_held = per_solve_not_held.max(n);
    }
    let per_solve = per_solve_held.max(per_solve_not_held);

    // Every poll(1) of the random scenarios, after a first judgement has warmed up the
    // plugin's solver.
    let mut most_per_poll = 0;
    let mut total = 0;
    let mut polls = 0u32;
    for seed in 0..20 {
        let (settings, actions) = scenario(seed);
        let mut p = plugin_with(settings);
        let step = a_step(&mut p);
        p.judge(&step, &estimate(Vector3::z_axis(), 0.6, 0.02), &stance(0.8))
            .unwrap();
        for action in &actions {
            let started = match action {
                Action::Judge(step, e, stance) => {
                    p.begin_judge(step, e, stance).unwrap();
                    true
                }
                Action::Recall(step, stance) => p.begin_recall(step, stance).unwrap(),
            };
            if !started {
                continue;
            }
            loop {
                let (n, d) = allocations(|| p.poll(1).unwrap());
                most_per_poll = most_per_poll.max(n);
                total += n;
                polls += 1;
                if d.is_some() {
                    break;
                }
            }
        }
    }
    println!(
        "heap allocations: first bare solve {first_solve}, bare solve {per_solve_held} \
         (held) / {per_solve_not_held} (not held); poll(1): at most {most_per_poll}, \
         {:.2} on average over {polls} polls",
        total as f64 / polls as f64
    );
    assert!(
        most_per_poll <= per_solve,
        "a poll allocated {most_per_poll} times, a bare solve {per_solve}"
    );
}
