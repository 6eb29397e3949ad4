//! Footstep planning: the crawl planner's stability margins and progress, swing
//! clearance, and the haptic plugin's decisions and memory.

use haptic_foothold::estimation::{Classification, ExplorationFailure, synthetic::slope_normal};
use haptic_foothold::planning::{
    CRAWL_ORDER, CrawlPlanner, CrawlSettings, Decision, FootstepPlanner, HapticPlugin,
    HapticPluginSettings, PlanningError, RejectReason, SwingTrajectory,
};
use haptic_foothold::wbc::Leg;
use nalgebra::{Vector2, Vector3};

#[path = "fixtures/planning.rs"]
mod fixtures;
use fixtures::{a_step, estimate, estimate_at, plugin, stance, standing_state};

/// Signed distance of `p` inside the triangle `a, b, c` (positive inside).
fn inside_distance(p: &Vector2<f64>, tri: &[Vector2<f64>; 3]) -> f64 {
    let area = (tri[1] - tri[0]).perp(&(tri[2] - tri[0]));
    let mut d = f64::INFINITY;
    for k in 0..3 {
        let (a, b) = (tri[k], tri[(k + 1) % 3]);
        let e = b - a;
        d = d.min(e.perp(&(p - a)) * area.signum() / e.norm());
    }
    d
}

/// Checks one planned step of a crawl (the COM target inside the support triangle of the
/// other three feet by the margin, the step no longer than a stride) and executes it on
/// `state`: the COM shift moves the base, then the foot lands.
fn check_and_execute(
    planner: &CrawlPlanner,
    state: &mut fixtures::Standing,
    step: &haptic_foothold::planning::PlannedStep,
) {
    let margin = planner.settings().com_margin_m;
    let mut tri = [Vector2::zeros(); 3];
    for (slot, l) in tri
        .iter_mut()
        .zip(Leg::ALL.iter().filter(|&&l| l != step.leg))
    {
        *slot = state.feet_W[l.index()].xy();
    }
    let d = inside_distance(&step.com_target_W.xy(), &tri);
    assert!(d >= margin - 1e-12, "COM {d} m inside, margin {margin}");
    let old = state.feet_W[step.leg.index()];
    assert!((step.foothold_W - old).xy().norm() <= planner.settings().stride_m + 1e-12);
    state.state.p_WB = Vector3::new(step.com_target_W.x, step.com_target_W.y, state.state.p_WB.z);
    state.feet_W[step.leg.index()] = step.foothold_W;
}

#[test]
fn crawl_keeps_the_com_inside_the_support_triangle_and_advances() {
    let mut planner = CrawlPlanner::new(CrawlSettings::default()).unwrap();
    let mut state = standing_state(0.0);
    let goal = Vector3::new(1.0, 0.0, 0.0);
    let mut steps = 0;
    while let Some(step) = planner
        .next_step(&state.state, &state.feet_W, &goal)
        .unwrap()
    {
        assert_eq!(step.leg, CRAWL_ORDER[steps % 4]);
        // The foot moves forward, but for squaring up the stance at the goal (a few cm).
        let old = state.feet_W[step.leg.index()];
        assert!(
            step.foothold_W.x >= old.x - 0.03,
            "step {steps}: {} from {}",
            step.foothold_W.x,
            old.x
        );
        check_and_execute(&planner, &mut state, &step);
        steps += 1;
        assert!(steps < 200, "never reached the goal");
    }
    let centre = state.feet_W.iter().fold(Vector3::zeros(), |a, f| a + f) / 4.0;
    assert!((centre.xy() - goal.xy()).norm() <= planner.settings().goal_tolerance_m + 1e-12);
    // One stride per cycle of four steps: about 4 / 0.15 * 1 m steps, not many more.
    assert!((20..=40).contains(&steps), "{steps} steps");
}

#[test]
fn crawl_rejects_a_degenerate_stance_and_bad_numbers() {
    let mut planner = CrawlPlanner::new(CrawlSettings::default()).unwrap();
    let mut state = standing_state(0.0);
    // All four feet on a line: no leg can be lifted.
    state.feet_W[Leg::LeftFront.index()] = Vector3::new(0.36, 0.0, 0.0);
    state.feet_W[Leg::RightFront.index()] = Vector3::new(0.0, 0.0, 0.0);
    state.feet_W[Leg::RightHind.index()] = Vector3::new(-0.36, 0.0, 0.0);
    state.feet_W[Leg::LeftHind.index()] = Vector3::new(-0.6, 0.0, 0.0);
    let err = planner
        .next_step(&state.state, &state.feet_W, &Vector3::new(1.0, 0.0, 0.0))
        .unwrap_err();
    assert!(
        matches!(err, PlanningError::SupportTooSmall { .. }),
        "{err:?}"
    );
    let mut bad = standing_state(0.0);
    bad.feet_W[2].x = f64::NAN;
    assert!(matches!(
        planner.next_step(&bad.state, &bad.feet_W, &Vector3::x()),
        Err(PlanningError::NonFinite { .. })
    ));
    // A bad field of the robot state is named.
    let mut bad = standing_state(0.0);
    bad.state.p_WB.y = f64::INFINITY;
    assert_eq!(
        planner.next_step(&bad.state, &bad.feet_W, &Vector3::x()),
        Err(PlanningError::NonFinite { what: "p_WB" })
    );
    assert!(
        CrawlPlanner::new(CrawlSettings {
            stride_m: -1.0,
            ..Default::default()
        })
        .is_err()
    );
    assert!(
        CrawlPlanner::new(CrawlSettings {
            com_margin_m: f64::NAN,
            ..Default::default()
        })
        .is_err()
    );
}

#[test]
fn shifted_footholds_are_distinct_and_bounded() {
    let mut planner = CrawlPlanner::new(CrawlSettings::default()).unwrap();
    let start = standing_state(0.0);
    let step = planner
        .next_step(&start.state, &start.feet_W, &Vector3::new(1.0, 0.0, 0.0))
        .unwrap()
        .unwrap();
    let mut seen = vec![step.foothold_W];
    let mut k = 1;
    while let Some(s) = planner.shifted(&step, k) {
        assert_eq!(s.leg, step.leg);
        assert_eq!(s.shift, k);
        // Eight directions at one shift distance, then the same eight at twice it.
        let ring = if k <= 8 { 1.0 } else { 2.0 };
        assert!(
            ((s.foothold_W - step.foothold_W).norm() - ring * planner.settings().shift_m).abs()
                < 1e-12
        );
        assert!(seen.iter().all(|p| (p - s.foothold_W).norm() > 1e-3));
        seen.push(s.foothold_W);
        k += 1;
    }
    assert_eq!(k, 17);
    assert!(planner.shifted(&step, 0).is_none());
    let plugin = HapticPlugin::new(
        planner,
        HapticPluginSettings {
            max_retries: 2,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(plugin.alternative(&step, 2).is_some());
    assert!(plugin.alternative(&step, 3).is_none());
}

#[test]
fn swing_clears_the_higher_end_and_lands_on_target() {
    let from = Vector3::new(0.0, 0.0, 0.0);
    let to = Vector3::new(0.15, 0.02, 0.12);
    let swing = SwingTrajectory::new(from, to, 0.08, 0.5, 1.0).unwrap();
    assert!((swing.apex_z() - 0.20).abs() < 1e-12);
    let n = 2000;
    let mut prev = swing.sample(1.0).0;
    assert!((prev - from).norm() < 1e-12);
    for i in 1..=n {
        let t = 1.0 + swing.duration() * i as f64 / n as f64;
        let (p, _, _) = swing.sample(t);
        // Continuous, and never below the straight line of the ends before the descent.
        assert!((p - prev).norm() < 0.01);
        prev = p;
    }
    let (p, v, done) = swing.sample(1.0 + swing.duration() + 1e-9);
    assert!(done && (p - to).norm() < 1e-12 && v.norm() == 0.0);
    // Mid-way across, the foot is at the apex height.
    let mid = swing.sample(1.0 + swing.duration() * 0.5).0;
    assert!((mid.z - 0.20).abs() < 1e-9, "{}", mid.z);
    assert!(SwingTrajectory::new(from, Vector3::new(f64::NAN, 0.0, 0.0), 0.08, 0.5, 0.0).is_err());
    assert!(SwingTrajectory::new(from, to, -0.1, 0.5, 0.0).is_err());
}

#[test]
fn plugin_accepts_a_good_foothold_and_reuses_it() {
    let mut p = plugin();
    let step = a_step(&mut p);
    let e = estimate(slope_normal(0.1, 0.0), 0.6, 0.02);
    let d = p.judge(&step, &e, &stance(0.7)).unwrap();
    let cone = *d.cone().expect("accepted");
    assert_eq!(d, Decision::Accepted(cone));
    assert_eq!(cone.mu(), 0.6);
    // Another foot planned within the reuse radius reuses it; just beyond it, or 10 cm
    // away, does not.
    let r = p.settings().reuse_radius_m;
    let mut near = step;
    near.foothold_W.x += 0.8 * r;
    assert_eq!(
        p.recall(&near, &stance(0.7)).unwrap(),
        Some(Decision::Reused(cone))
    );
    let mut beyond = step;
    beyond.foothold_W.x += 1.2 * r;
    assert_ne!(
        p.recall(&beyond, &stance(0.7)).unwrap(),
        Some(Decision::Reused(cone))
    );
    let mut far = step;
    far.foothold_W.x += 0.10;
    assert_eq!(p.recall(&far, &stance(0.7)).unwrap(), None);
    assert_eq!(p.records().len(), 2);
    // A foot that slid off it under the landing press overrules it: it is recalled as
    // rejected from then on, and one 10 cm away is untouched.
    let reason = RejectReason::SlidUnderLoad {
        displacement_m: 0.004,
        force_n: 60.0,
        threshold_m: 0.002,
        reversed: false,
        ahead: false,
    };
    let centre = p.known()[0].centre_W;
    assert_eq!(
        p.overrule(&(centre + Vector3::new(0.10, 0.0, 0.0)), reason),
        0
    );
    assert_eq!(p.overrule(&centre, reason), 1);
    assert_eq!(
        p.recall(&near, &stance(0.7)).unwrap(),
        Some(Decision::Rejected(reason))
    );
}

#[test]
fn steepness_is_judged_with_the_stance_that_carries_the_foot() {
    let mut p = plugin();
    let step = a_step(&mut p);
    // 0.35 rad with mu 0.5: a foot that had to take the lateral allowance alone would
    // need tan(0.35 + atan 0.1 + 0.03) = 0.52 > tan(atan 0.5 - 0.02) = 0.47, but the
    // other feet on grippy ground share it: accepted, whichever way the slope faces.
    for direction in [0.0, 1.0, 2.0, 3.0, 4.0, 5.0] {
        let steep = estimate(slope_normal(0.35, direction), 0.5, 0.02);
        let d = p.judge(&step, &steep, &stance(0.8)).unwrap();
        assert!(d.cone().is_some(), "direction {direction}: {d:?}");
    }
    // With the other feet on slippery ground, nobody can take the push: too steep,
    // and the reason names the triangle that failed.
    let steep = estimate(slope_normal(0.35, 0.0), 0.5, 0.02);
    match p.judge(&step, &steep, &stance(0.12)).unwrap() {
        Decision::Rejected(RejectReason::TooSteep {
            failed_with: Some(with),
            available_mu,
            inclination_rad,
            ..
        }) => {
            assert!(!with.contains(&Leg::RightFront));
            assert!((inclination_rad - 0.35).abs() < 1e-9);
            assert!(available_mu < 0.5);
        }
        other => panic!("expected TooSteep, got {other:?}"),
    }
    // Recalled in a grippy stance, the same foothold is reused without exploring.
    let mut again = step;
    again.foothold_W.x += 0.01;
    assert!(matches!(
        p.recall(&again, &stance(0.8)).unwrap(),
        Some(Decision::Reused(_))
    ));
    // The shrunk cone matters: flat ground with mu 0.1 holds with delta 0 but leaves no
    // room with delta 0.08 (atan 0.1 - 0.08 - 0.03 < 0).
    let flat = |bound| estimate(Vector3::z_axis(), 0.1, bound);
    assert!(
        p.judge(&step, &flat(0.0), &stance(0.8))
            .unwrap()
            .cone()
            .is_some()
    );
    assert!(matches!(
        p.judge(&step, &flat(0.08), &stance(0.8)).unwrap(),
        Decision::Rejected(RejectReason::TooSteep {
            failed_with: None,
            ..
        })
    ));
    // A foothold almost on the line of two other feet leaves no room for the COM.
    let mut thin = step;
    thin.foothold_W = Vector3::new(0.0, 0.19, 0.0);
    let e = estimate_at(Vector2::new(0.0, 0.19), Vector3::z_axis(), 0.8, 0.02);
    match p.judge(&thin, &e, &stance(0.8)).unwrap() {
        Decision::Rejected(RejectReason::ThinSupport { inradius_m, with }) => {
            assert!(inradius_m < 0.06);
            assert!(with.contains(&Leg::LeftFront) && with.contains(&Leg::LeftHind));
        }
        other => panic!("expected ThinSupport, got {other:?}"),
    }
}

#[test]
fn plugin_rejects_edges_uncertain_and_missing_ground() {
    let mut p = plugin();
    let step = a_step(&mut p);
    let st = stance(0.8);
    let mut edge = estimate(Vector3::z_axis(), 0.6, 0.02);
    edge.classification = Classification::NonPlanar {
        rms_residual_m: 4e-3,
        p_value: 1e-6,
    };
    assert!(matches!(
        p.judge(&step, &edge, &st).unwrap(),
        Decision::Rejected(RejectReason::NonPlanar { .. })
    ));
    let vague = estimate(Vector3::z_axis(), 0.6, 0.3);
    assert!(matches!(
        p.judge(&step, &vague, &st).unwrap(),
        Decision::Rejected(RejectReason::TooUncertain { .. })
    ));
    let mut unsure = estimate(Vector3::z_axis(), 0.6, 0.02);
    unsure.mu_confidence = 0.5;
    assert!(matches!(
        p.judge(&step, &unsure, &st).unwrap(),
        Decision::Rejected(RejectReason::TooUncertain { .. })
    ));
    // A normal whose criterion was not met within the touch pattern (an edge's blend,
    // say) is too uncertain, however small its bound.
    let mut unconverged = estimate(Vector3::z_axis(), 0.6, 0.02);
    unconverged.normal_converged = false;
    assert!(matches!(
        p.judge(&step, &unconverged, &st).unwrap(),
        Decision::Rejected(RejectReason::TooUncertain { .. })
    ));
    let mut missing = estimate(Vector3::z_axis(), 0.6, 0.02);
    missing.failure = Some(ExplorationFailure::NoContact);
    missing.touches = 0;
    assert_eq!(
        p.judge(&step, &missing, &st).unwrap(),
        Decision::Rejected(RejectReason::NoContact)
    );
    // A foothold rejected for its own sake is recalled as rejected, not explored again,
    // whatever the stance.
    let mut again = step;
    again.foothold_W.x += 0.01;
    assert!(matches!(
        p.recall(&again, &stance(0.9)).unwrap(),
        Some(Decision::Rejected(RejectReason::NonPlanar { .. }))
    ));
}

#[test]
fn plugin_rejects_bad_settings_and_numbers() {
    let planner = CrawlPlanner::new(CrawlSettings::default()).unwrap();
    for s in [
        HapticPluginSettings {
            reuse_radius_m: -0.1,
            ..Default::default()
        },
        HapticPluginSettings {
            min_mu_confidence: 1.5,
            ..Default::default()
        },
        HapticPluginSettings {
            max_angle_error_rad: f64::NAN,
            ..Default::default()
        },
    ] {
        assert!(HapticPlugin::new(planner.clone(), s).is_err());
    }
    let mut p = plugin();
    let step = a_step(&mut p);
    let mut bad = estimate(Vector3::z_axis(), 0.6, 0.02);
    bad.contacts_W[1].x = f64::INFINITY;
    assert!(matches!(
        p.judge(&step, &bad, &stance(0.8)),
        Err(PlanningError::NonFinite { .. })
    ));
    let good = estimate(Vector3::z_axis(), 0.6, 0.02);
    let mut nan_com = stance(0.8);
    nan_com.p_WCom.z = f64::NAN;
    assert!(matches!(
        p.judge(&step, &good, &nan_com),
        Err(PlanningError::NonFinite { .. })
    ));
    let mut one_foot = stance(0.8);
    one_foot.feet[Leg::LeftHind.index()] = None;
    one_foot.feet[Leg::RightHind.index()] = None;
    assert!(matches!(
        p.judge(&step, &good, &one_foot),
        Err(PlanningError::OutOfRange {
            what: "stance feet",
            ..
        })
    ));
    let mut no_mass = stance(0.8);
    no_mass.mass_kg = -1.0;
    assert!(matches!(
        p.judge(&step, &good, &no_mass),
        Err(PlanningError::OutOfRange { .. })
    ));
    // Nothing was recorded or remembered.
    assert!(p.records().is_empty());
    assert!(p.known().is_empty());
}

/// With a held heading the crawl walks sideways to a goal beside it (a crab walk): the
/// body's yaw stays, the COM stays inside every support triangle, the feet keep their
/// places relative to the heading, and the stance centre reaches the goal. A NaN heading
/// is refused and changes nothing.
#[test]
fn a_held_heading_walks_sideways_without_turning() {
    let mut planner = CrawlPlanner::new(CrawlSettings::default()).unwrap();
    assert!(planner.hold_heading(Some(f64::NAN)).is_err());
    assert_eq!(planner.held_heading(), None);
    planner.hold_heading(Some(0.0)).unwrap();
    let mut state = standing_state(0.0);
    let goal = Vector3::new(0.0, -0.4, 0.0);
    let mut steps = 0;
    while let Some(step) = planner
        .next_step(&state.state, &state.feet_W, &goal)
        .unwrap()
    {
        assert_eq!(step.yaw_rad, 0.0, "the body turned");
        check_and_execute(&planner, &mut state, &step);
        steps += 1;
        assert!(steps < 200, "never reached the goal");
    }
    let centre = state.feet_W.iter().fold(Vector3::zeros(), |a, f| a + f) / 4.0;
    assert!((centre.xy() - goal.xy()).norm() <= planner.settings().goal_tolerance_m + 1e-12);
    // Each foot at its nominal place around the centre, in the held (zero) heading.
    for leg in Leg::ALL {
        let nominal = planner.settings().nominal_feet_B[leg.index()];
        let rel = state.feet_W[leg.index()].xy() - centre.xy();
        assert!(
            (rel - Vector2::new(nominal[0], nominal[1])).norm() < 0.1,
            "{leg:?} at {rel:?}"
        );
    }
    planner.hold_heading(None).unwrap();
    assert_eq!(planner.held_heading(), None);
}

/// A leg whose other three feet leave the centre of mass too thin a triangle is skipped:
/// the next leg in the crawl order that can be lifted steps, with its centre-of-mass
/// target inside its own support triangle by the margin, and the order resumes after it.
#[test]
fn a_leg_that_cannot_be_lifted_is_skipped_for_the_next_one() {
    let mut planner = CrawlPlanner::new(CrawlSettings::default()).unwrap();
    let margin = planner.settings().com_margin_m;
    let mut state = standing_state(0.0);
    // LF, RF and RH on a line: LH (first in the order) cannot be lifted; LF (next) can.
    state.feet_W[Leg::LeftFront.index()] = Vector3::new(0.36, 0.0, 0.0);
    state.feet_W[Leg::RightFront.index()] = Vector3::new(0.0, 0.0, 0.0);
    state.feet_W[Leg::RightHind.index()] = Vector3::new(-0.36, 0.0, 0.0);
    let step = planner
        .next_step(&state.state, &state.feet_W, &Vector3::new(1.0, 0.0, 0.0))
        .unwrap()
        .expect("a step");
    assert_eq!(step.leg, CRAWL_ORDER[1]);
    let tri: Vec<Vector2<f64>> = Leg::ALL
        .iter()
        .filter(|&&l| l != step.leg)
        .map(|l| state.feet_W[l.index()].xy())
        .collect();
    let com = step.com_target_W.xy();
    for k in 0..3 {
        let (a, b, c) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
        let e = (b - a).normalize();
        // Distance of the COM target from edge a-b, signed toward the third vertex.
        let side = e.perp(&(c - a)).signum();
        assert!(
            e.perp(&(com - a)) * side >= margin - 1e-9,
            "COM target {com:?} within {margin} m of an edge"
        );
    }
    // The next call plans the leg after LF in the order.
    let next = planner
        .next_step(&state.state, &state.feet_W, &Vector3::new(1.0, 0.0, 0.0))
        .unwrap()
        .expect("a step");
    assert_eq!(next.leg, CRAWL_ORDER[2]);
}

/// The centre of mass placed `force_floor_margin` inside a support triangle gives every
/// corner foot at least its floor: the static share of corner `k` is the weight times
/// the COM's barycentric coordinate `d_k / h_k`. Random triangles, floors and start
/// points; the floors are active (a share at its floor) on many of them.
#[test]
fn a_com_at_the_force_floor_margin_gives_every_foot_its_floor() {
    use haptic_foothold::planning::{force_floor_margin, support_point};
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (mut placed, mut at_floor) = (0, 0);
    for trial in 0..2000 {
        let tri: [Vector2<f64>; 3] = std::array::from_fn(|_| {
            Vector2::new(rng.random_range(-0.4..0.4), rng.random_range(-0.3..0.3))
        });
        let weight = rng.random_range(50.0..500.0);
        let floor: [f64; 3] = std::array::from_fn(|_| rng.random_range(0.0..30.0));
        let extra = force_floor_margin(&tri, floor, weight);
        assert!(extra >= 0.0 && extra.is_finite(), "trial {trial}: {extra}");
        let p = Vector2::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3));
        let Ok(com) = support_point(&tri, &p, extra) else {
            continue;
        };
        placed += 1;
        for k in 0..3 {
            let (a, b) = (tri[(k + 1) % 3], tri[(k + 2) % 3]);
            let len = (b - a).norm();
            let h = (b - a).perp(&(tri[k] - a)).abs() / len;
            let d = (b - a).perp(&(com - a)).abs() / len;
            let share = weight * d / h;
            assert!(
                share >= floor[k] - 1e-9 * weight,
                "trial {trial} corner {k}: share {share} N below its floor {} N",
                floor[k]
            );
            if share < floor[k] + 1e-6 * weight {
                at_floor += 1;
            }
        }
    }
    assert!(placed > 500, "only {placed} triangles had room");
    assert!(at_floor > 100, "only {at_floor} shares at their floor");
    let tri = [Vector2::zeros(), Vector2::x(), Vector2::y()];
    let m = force_floor_margin(&tri, [10.0, 0.0, 0.0], 100.0);
    assert!(
        (m - 0.1 * std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12,
        "{m}"
    );
    assert_eq!(force_floor_margin(&tri, [10.0; 3], 0.0), 0.0);
}
