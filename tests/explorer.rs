//! The explorer state machine against a kinematic foot on a plane with Coulomb friction
//! (no physics engine): touches, fit, criterion, slides, report, and bad input.

use haptic_foothold::estimation::synthetic::slope_normal;
use haptic_foothold::estimation::{
    Classification, EstimationError, ExplorationFailure, Explorer, ExplorerPhase, ExplorerSettings,
    FootCommand, FootMeasurement, FrictionStrategy, NormalCriterion, STAND_POINT_OFFSET_Z,
    SlideSettings, Tracking,
};
use nalgebra::{Unit, Vector3};

const DT: f64 = 0.0025;
/// Stiffness of the controller's swing impedance in this model, N/m.
const K_SWING: f64 = 1500.0;

/// Ground made of one or two planes (a ridge along x = 0 when `normal_right` differs).
struct Ground {
    normal_left: Unit<Vector3<f64>>,
    normal_right: Unit<Vector3<f64>>,
    mu: f64,
    /// Height of a step up on the side `x + y > 5 mm` (a diagonal tile boundary), m.
    step_m: f64,
    /// Another friction beyond a line: `(point, direction, mu)`, the points `p` with
    /// `(p - point)·direction > 0` have friction `mu` (a tile boundary in friction only).
    grip: Option<(Vector3<f64>, Vector3<f64>, f64)>,
}

impl Ground {
    /// Flat ground at z = 0 with friction `mu`.
    fn flat(mu: f64) -> Self {
        Self {
            normal_left: Vector3::z_axis(),
            normal_right: Vector3::z_axis(),
            mu,
            step_m: 0.0,
            grip: None,
        }
    }

    fn mu_at(&self, p: &Vector3<f64>) -> f64 {
        match self.grip {
            Some((point, dir, mu)) if (p - point).dot(&dir) > 0.0 => mu,
            _ => self.mu,
        }
    }

    fn normal_at(&self, p: &Vector3<f64>) -> Unit<Vector3<f64>> {
        if p.x >= 0.0 {
            self.normal_right
        } else {
            self.normal_left
        }
    }
    /// Signed height of `p` above the ground (along the local normal); both planes pass
    /// through the origin.
    fn height(&self, p: &Vector3<f64>) -> f64 {
        let step = if p.x + p.y > 0.005 { self.step_m } else { 0.0 };
        self.normal_at(p).dot(p) - step
    }
}

/// A point foot that follows its command unless the ground stops it.
struct Foot {
    p: Vector3<f64>,
    v: Vector3<f64>,
    f: Vector3<f64>,
}

impl Foot {
    fn apply(&mut self, g: &Ground, cmd: &FootCommand) {
        let old = self.p;
        match cmd.tracking {
            Tracking::Impedance => {
                let target = cmd.position_W;
                let h = g.height(&target);
                if h >= 0.0 {
                    self.p = target;
                    self.f = Vector3::zeros();
                } else {
                    // Pressed into the ground: a foot already on it sticks where it landed
                    // (friction holds a foot pushed mostly along the normal); one arriving
                    // lands where its command crosses the surface.
                    let n = g.normal_at(&target).into_inner();
                    if g.height(&self.p) > 1e-12 {
                        self.p = target - n * h;
                    }
                    self.f = n * (-g.height(&target).min(0.0) * K_SWING);
                }
            }
            Tracking::ForceOnly => {
                let n = g.normal_at(&self.p).into_inner();
                let push = -n.dot(&cmd.force_W);
                let f_t = cmd.force_W + n * push;
                if push > 0.0 && f_t.norm() <= g.mu_at(&self.p) * push {
                    // Stuck: the ground balances the push.
                } else if push > 0.0 {
                    // Slides: follows the commanded tangential motion on the surface.
                    let target = cmd.position_W;
                    self.p = target - n * g.height(&target);
                }
                self.f = -cmd.force_W;
            }
        }
        self.v = (self.p - old) / DT;
    }
}

fn run(settings: ExplorerSettings, ground: &Ground, p_star: Vector3<f64>) -> Explorer {
    run_observed(settings, ground, p_star, &mut |_, _| {})
}

/// [`run`], calling `observe` with the explorer and its command after every step (it may
/// change the explorer, e.g. cap the normal force).
fn run_observed(
    settings: ExplorerSettings,
    ground: &Ground,
    p_star: Vector3<f64>,
    observe: &mut dyn FnMut(&mut Explorer, &FootCommand),
) -> Explorer {
    run_moved(settings, ground, p_star, &mut |ex, cmd, _| observe(ex, cmd))
}

/// [`run_observed`], whose `observe` may also move the foot after the ground has acted
/// on its command.
fn run_moved(
    settings: ExplorerSettings,
    ground: &Ground,
    p_star: Vector3<f64>,
    observe: &mut dyn FnMut(&mut Explorer, &FootCommand, &mut Foot),
) -> Explorer {
    let mut ex = Explorer::new(settings).unwrap();
    let mut foot = Foot {
        p: p_star + Vector3::new(0.0, 0.0, 0.08),
        v: Vector3::zeros(),
        f: Vector3::zeros(),
    };
    ex.start(p_star, foot.p, Vector3::z(), 0.0).unwrap();
    let mut t = 0.0;
    while !ex.is_done() {
        t += DT;
        assert!(t < 60.0, "explorer did not finish, phase {}", ex.phase());
        let m = FootMeasurement {
            time_s: t,
            position_W: foot.p,
            velocity_W: foot.v,
            force_W: foot.f,
        };
        let cmd = ex.step(&m).unwrap();
        foot.apply(ground, &cmd);
        observe(&mut ex, &cmd, &mut foot);
    }
    ex
}

fn settings(criterion: NormalCriterion, friction: FrictionStrategy) -> ExplorerSettings {
    ExplorerSettings {
        normal_criterion: criterion,
        friction,
        ..Default::default()
    }
}

#[test]
fn explorer_recovers_normal_and_a_conservative_mu() {
    for (slope, azimuth, mu) in [(0.0, 0.0, 0.5), (0.3, 1.0, 0.8), (0.5, -2.0, 0.35)] {
        let n = slope_normal(slope, azimuth);
        let ground = Ground {
            normal_left: n,
            normal_right: n,
            mu,
            step_m: 0.0,
            grip: None,
        };
        for friction in [FrictionStrategy::bisection(), FrictionStrategy::paper()] {
            let ex = run(
                settings(NormalCriterion::calibrated(), friction),
                &ground,
                Vector3::zeros(),
            );
            let e = ex.estimate();
            assert!(e.failure.is_none(), "{e:?}");
            assert!(e.classification.is_planar());
            assert!(e.touches >= 4 && e.touches <= 16);
            assert!(
                (e.normal_W.into_inner() - n.into_inner()).norm() < 1e-6,
                "normal {:?}",
                e.normal_W
            );
            assert!(e.slides > 0);
            assert!(
                e.mu <= mu + 1e-9 && mu - e.mu < 0.05,
                "{}: mu {} vs {mu}",
                friction.name(),
                e.mu
            );
            assert!(e.time_used_s > 0.0);
            println!(
                "slope {slope} mu* {mu} {}: touches {} slides {} mu {:.3} time {:.2} s",
                friction.name(),
                e.touches,
                e.slides,
                e.mu,
                e.time_used_s
            );
            let cone = e.cone().unwrap();
            assert_eq!(cone.mu(), e.mu);
            // Every contact lies on the plane.
            for c in e.contacts() {
                assert!(ground.height(c).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn bisection_is_faster_than_the_paper_schedule() {
    let n = slope_normal(0.2, 0.3);
    let ground = Ground {
        normal_left: n,
        normal_right: n,
        mu: 0.6,
        step_m: 0.0,
        grip: None,
    };
    let b = run(
        settings(NormalCriterion::calibrated(), FrictionStrategy::bisection()),
        &ground,
        Vector3::zeros(),
    );
    let p = run(
        settings(NormalCriterion::calibrated(), FrictionStrategy::paper()),
        &ground,
        Vector3::zeros(),
    );
    assert!(b.estimate().slides < p.estimate().slides);
    assert!(b.estimate().time_used_s < p.estimate().time_used_s);
}

#[test]
fn an_edge_is_reported_non_planar_without_slides() {
    let ground = Ground {
        normal_left: Vector3::z_axis(),
        normal_right: slope_normal(0.4, 0.0),
        mu: 0.6,
        step_m: 0.0,
        grip: None,
    };
    let ex = run(
        settings(NormalCriterion::calibrated(), FrictionStrategy::bisection()),
        &ground,
        Vector3::zeros(),
    );
    let e = ex.estimate();
    assert!(
        matches!(e.classification, Classification::NonPlanar { .. }),
        "{:?}",
        e.classification
    );
    assert_eq!(e.slides, 0);
    assert!(e.cone().is_err());
}

#[test]
fn a_step_inside_the_pattern_is_found_by_the_centre_touch() {
    // A 1 cm step along the diagonal: the ring's two touches at 0 and 90 degrees are high,
    // the two at 180 and 270 low, and a tilted plane fits all four exactly. The centre,
    // where the foot would stand, lies on the low side, 5 mm off that plane.
    let ground = Ground {
        normal_left: Vector3::z_axis(),
        normal_right: Vector3::z_axis(),
        mu: 0.6,
        step_m: 0.01,
        grip: None,
    };
    let mut s = settings(NormalCriterion::calibrated(), FrictionStrategy::bisection());
    // The ring alone: its four touches, no more (more touches in between would see it).
    s.pattern.max_touches = 4;
    s.pattern.centre_touch = false;
    let ring_only = run(s, &ground, Vector3::zeros());
    // Without the centre touch the blended surface passes as a plane (the case it fixes).
    assert!(
        ring_only.estimate().classification.is_planar(),
        "{:?}",
        ring_only.estimate().classification
    );
    s.pattern.centre_touch = true;
    let ex = run(s, &ground, Vector3::zeros());
    let e = ex.estimate();
    // Rejected by the centre's own offset from the ring's plane, or by the refit of all
    // five.
    assert!(
        matches!(e.classification, Classification::NonPlanar { .. })
            || matches!(
                e.failure,
                Some(ExplorationFailure::StandPointOffPlane { .. })
            ),
        "{:?} {:?}",
        e.classification,
        e.failure
    );
    assert_eq!(e.slides, 0);
    assert!(e.cone().is_err());
    // The centre touch approaches along the ring's (tilted) normal, so it lands a few
    // millimetres from the centre.
    let c = e.centre_contact_W.expect("the centre touch was made");
    assert!(c.xy().norm() < 0.01, "{c}");
}

#[test]
fn slides_start_from_the_centre_touch_and_the_foot_stands_there() {
    let ground = Ground::flat(0.5);
    let p_star = Vector3::new(0.3, -0.2, 0.0);
    let mut max_off: f64 = 0.0;
    let ex = run_observed(
        settings(NormalCriterion::calibrated(), FrictionStrategy::bisection()),
        &ground,
        p_star,
        &mut |ex, cmd| {
            if matches!(ex.phase(), ExplorerPhase::Sliding | ExplorerPhase::Settling) {
                max_off = max_off.max((cmd.position_W - p_star).xy().norm());
            }
        },
    );
    let e = ex.estimate();
    assert!(e.slides > 0 && e.mu <= 0.5, "{e:?}");
    let stand = e.stand_point().unwrap();
    assert!((stand - p_star).xy().norm() < 1e-9, "{stand}");
    // The slides stay within a slide length (plus the anchor's drift) of the centre.
    let s = ExplorerSettings::default().slide;
    assert!(max_off <= 2.0 * s.length_m, "{max_off}");
}

#[test]
fn a_missing_ground_is_reported() {
    // The ground is 0.5 m below the planned foothold: no touch within max_depth.
    let ground = Ground::flat(0.6);
    let ex = run(
        settings(NormalCriterion::calibrated(), FrictionStrategy::bisection()),
        &ground,
        Vector3::new(0.0, 0.0, 0.5),
    );
    assert_eq!(ex.estimate().failure, Some(ExplorationFailure::NoContact));
    assert_eq!(ex.estimate().touches, 0);
}

#[test]
fn bad_measurements_are_rejected_and_change_nothing() {
    let mut ex = Explorer::new(ExplorerSettings::default()).unwrap();
    let good = FootMeasurement {
        time_s: 0.1,
        position_W: Vector3::new(0.0, 0.0, 0.1),
        velocity_W: Vector3::zeros(),
        force_W: Vector3::zeros(),
    };
    assert!(matches!(
        ex.step(&good),
        Err(EstimationError::WrongPhase { .. })
    ));
    ex.start(Vector3::zeros(), good.position_W, Vector3::z(), 0.0)
        .unwrap();
    ex.step(&good).unwrap();
    let before = ex.clone();
    let mut bads = Vec::new();
    for bad in [f64::NAN, f64::INFINITY] {
        bads.push(FootMeasurement {
            time_s: bad,
            ..good
        });
        bads.push(FootMeasurement {
            position_W: Vector3::new(bad, 0.0, 0.0),
            time_s: 0.2,
            ..good
        });
        bads.push(FootMeasurement {
            velocity_W: Vector3::new(0.0, bad, 0.0),
            time_s: 0.2,
            ..good
        });
        bads.push(FootMeasurement {
            force_W: Vector3::new(0.0, 0.0, bad),
            time_s: 0.2,
            ..good
        });
    }
    for b in &bads {
        assert!(
            matches!(ex.step(b), Err(EstimationError::NonFinite { .. })),
            "{b:?}"
        );
        assert_eq!(ex, before);
    }
    // Time must increase.
    assert!(matches!(
        ex.step(&good),
        Err(EstimationError::TimeNotIncreasing { .. })
    ));
    assert_eq!(ex, before);
    // Bad starts and caps are rejected too.
    assert!(
        ex.start(
            Vector3::new(f64::NAN, 0.0, 0.0),
            good.position_W,
            Vector3::z(),
            0.0
        )
        .is_err()
    );
    assert!(
        ex.start(Vector3::zeros(), good.position_W, Vector3::zeros(), 0.0)
            .is_err()
    );
    assert!(ex.set_normal_force_cap(-1.0).is_err());
    assert!(ex.set_normal_force_cap(f64::NAN).is_err());
    assert_eq!(ex, before);
}

#[test]
fn slide_force_keeps_the_ratio_under_the_cap() {
    let n = slope_normal(0.25, 0.7);
    let ground = Ground {
        normal_left: n,
        normal_right: n,
        mu: 0.9,
        step_m: 0.0,
        grip: None,
    };
    let mut checked = 0;
    let mut was_sliding = false;
    run_observed(
        settings(NormalCriterion::calibrated(), FrictionStrategy::bisection()),
        &ground,
        Vector3::zeros(),
        &mut |ex, cmd| {
            if ex.estimate().touches == 0 {
                ex.set_normal_force_cap(30.0).unwrap();
            }
            // A command of the slide itself (not the settle step that starts it).
            let sliding = ex.phase() == ExplorerPhase::Sliding;
            if was_sliding && sliding {
                let ratio = ex.friction().next_ratio();
                let en = ex.estimate().normal_W.into_inner();
                let push = -en.dot(&cmd.force_W);
                let f_t = (cmd.force_W + en * push).norm();
                assert!(push <= 30.0 + 1e-9, "normal force {push}");
                if push > 1e-6 {
                    assert!(
                        (f_t / push - ratio).abs() < 1e-9,
                        "ratio {} vs {ratio}",
                        f_t / push
                    );
                    checked += 1;
                }
            }
            was_sliding = sliding;
        },
    );
    assert!(checked > 10);
}

#[test]
fn settings_round_trip_through_serde_and_reject_bad_values() {
    let s = ExplorerSettings::default();
    let json = serde_json::to_string(&s).unwrap();
    let back: ExplorerSettings = serde_json::from_str(&json).unwrap();
    assert_eq!(s, back);
    let mut bad = ExplorerSettings::default();
    bad.pattern.initial_touches = 2;
    assert!(Explorer::new(bad).is_err());
    let mut bad = ExplorerSettings::default();
    bad.slide.speed_mps = 0.0;
    assert!(Explorer::new(bad).is_err());
    let mut bad = ExplorerSettings::default();
    bad.detector.force_threshold_n = f64::NAN;
    assert!(Explorer::new(bad).is_err());
    assert!(serde_json::from_str::<ExplorerSettings>(r#"{"no_such_key": 1}"#).is_err());
}

/// The lowest height (along the normal) of the foot command above the ground during
/// the moves between touches of one exploration.
fn lowest_transfer_command(settings: ExplorerSettings, ground: &Ground) -> f64 {
    let mut lowest = f64::INFINITY;
    run_observed(settings, ground, Vector3::zeros(), &mut |ex, cmd| {
        if ex.phase() == ExplorerPhase::Retracting {
            lowest = lowest.min(ground.height(&cmd.position_W));
        }
    });
    lowest
}

#[test]
fn moves_between_touches_clear_an_unseen_slope() {
    // A 0.5 rad slope, p* given at the height of the ground under it: before three touches
    // give a plane the explorer cannot know which way it rises, and moves as if it rose
    // toward each next touch at up to `slope_clearance_rad`.
    let mut worst_without = f64::INFINITY;
    for k in 0..8 {
        let azimuth = std::f64::consts::TAU * k as f64 / 8.0;
        let n = slope_normal(0.5, azimuth);
        let ground = Ground {
            normal_left: n,
            normal_right: n,
            mu: 0.8,
            step_m: 0.0,
            grip: None,
        };
        let mut s = settings(NormalCriterion::calibrated(), FrictionStrategy::bisection());
        let lowest = lowest_transfer_command(s, &ground);
        assert!(
            lowest > -1e-9,
            "azimuth {azimuth:.2}: command {lowest} m into the slope"
        );
        s.motion.slope_clearance_rad = 0.0;
        worst_without = worst_without.min(lowest_transfer_command(s, &ground));
    }
    // Without the clearance the moves cut into the slope where it rises toward them.
    assert!(worst_without < -5e-3, "{worst_without}");
}

#[test]
fn the_creep_model_matches_its_closed_form_and_grows_with_the_excess() {
    let s = ExplorerSettings::default().slide;
    let (t, ratio, mass) = (0.125, 0.6, 1.5);
    // Uncapped and a tiny excess: the foot barely moves, so the impedance force is
    // f_raw(t) = D v + K v t. Unfiltered, x(T) = e/m (D v T²/2 + K v T³/6).
    let e = 1e-4;
    let v = s.length_m / t;
    let (k, d) = (s.stiffness_npm, s.damping_nspm);
    let unfiltered = SlideSettings {
        force_filter_s: 0.0,
        ..s
    };
    let closed = e / mass * (d * v * t * t / 2.0 + k * v * t * t * t / 6.0);
    let (_, final_m) = unfiltered.creep_displacement(t, ratio, 1e6, mass, e);
    assert!(
        (final_m - closed).abs() <= 0.02 * closed,
        "{final_m} against {closed}"
    );
    // Filtered with time constant tau from f0 = ratio × preload:
    // f(t) = f_raw(t) − K v tau + c e^(−t/tau), c = f0 − D v + K v tau, so
    // x(T) = e/m (D v T²/2 + K v T³/6 − K v tau T²/2 + c tau (T − tau (1 − e^(−T/tau)))).
    let tau = s.force_filter_s;
    assert!(tau > 0.0);
    let f0 = s.initial_force(ratio, 1e6);
    assert_eq!(f0, ratio * s.preload_n);
    let c = f0 - d * v + k * v * tau;
    let closed_filtered = e / mass
        * (d * v * t * t / 2.0 + k * v * t * t * t / 6.0 - k * v * tau * t * t / 2.0
            + c * tau * (t - tau * (1.0 - (-t / tau).exp())));
    let (_, final_m) = s.creep_displacement(t, ratio, 1e6, mass, e);
    assert!(
        (final_m - closed_filtered).abs() <= 0.02 * closed_filtered,
        "{final_m} against {closed_filtered}"
    );
    // No excess, no travel; more excess, more travel; a heavier foot travels less.
    assert_eq!(s.creep_displacement(t, ratio, 40.0, mass, 0.0), (0.0, 0.0));
    assert_eq!(s.creep_displacement(t, ratio, 40.0, mass, -0.1), (0.0, 0.0));
    let mut last = 0.0;
    for e in [0.005, 0.01, 0.02, 0.05] {
        let (window, final_m) = s.creep_displacement(t, ratio, 40.0, mass, e);
        assert!(
            window > last && final_m >= window,
            "{e}: {window} {final_m}"
        );
        last = window;
        let (heavy, _) = s.creep_displacement(t, ratio, 40.0, 3.0 * mass, e);
        assert!(heavy < window);
    }
    // A lower normal-force cap pushes less, so the foot travels less.
    let (capped, _) = s.creep_displacement(t, ratio, 10.0, mass, 0.02);
    let (free, _) = s.creep_displacement(t, ratio, 1e6, mass, 0.02);
    assert!(capped < free);
}

/// A low step inside the pattern but away from the stand point: the compact robot's steep
/// field, seed 1001, where a 4 mm step 14 mm from the centre touch lifted the ring's
/// plane 0.069 rad off the stand point's tile and the fit of every touch still passed the
/// plane test (its contact noise floor covers roll and scrape). The centre touch lies off
/// the ring's plane by many deviations of the measured contact noise, and the foothold
/// is rejected before any slide; the same step beyond the pattern leaves a foothold
/// that is accepted with a conservative estimate.
#[test]
fn a_low_step_beside_the_stand_point_rejects_the_foothold() {
    let ground = Ground {
        step_m: 0.004,
        ..Ground::flat(0.5)
    };
    // The step's line is `x + y = 5 mm`; the stand point lies `d` from it on the low side.
    let at = |d: f64| {
        let k = (0.005 - d * std::f64::consts::SQRT_2) / 2.0;
        Vector3::new(k, k, 0.0)
    };
    let base = settings(NormalCriterion::calibrated(), FrictionStrategy::bisection());
    let reach = base.pattern.radius_m;
    // Without the centre touch every touch fits one (tilted) plane.
    let mut ring = base;
    ring.pattern.centre_touch = false;
    let blended = run(ring, &ground, at(0.5 * reach));
    let b = blended.estimate();
    assert!(b.classification.is_planar(), "{:?}", b.classification);
    let ex = run(base, &ground, at(0.5 * reach));
    let e = ex.estimate();
    match e.failure {
        Some(ExplorationFailure::StandPointOffPlane { offset_m, sigma_m }) => {
            println!(
                "offset {offset_m:.5} m, {:.1} deviations",
                offset_m / sigma_m
            );
            assert!(offset_m < 0.0 && offset_m.abs() > STAND_POINT_OFFSET_Z * sigma_m);
        }
        other => panic!(
            "expected StandPointOffPlane, got {other:?} ({:?})",
            e.classification
        ),
    }
    assert_eq!(e.slides, 0);
    assert!(e.cone().is_err());
    // The step beyond the pattern: a plain flat foothold.
    let far = run(base, &ground, at(2.0 * reach));
    let f = far.estimate();
    assert_eq!(f.failure, None, "{f:?}");
    assert!(
        f.classification.is_planar() && f.slides > 0 && f.mu <= 0.5,
        "{f:?}"
    );
}

/// A sphere foot near a step touches the step's edge, and such contacts can fit one plane
/// (default field, seed 8). A slide that then leaves the fitted plane (here: the foot
/// drops 1 cm off an edge during the first slide) ends the exploration as `OffPlane`
/// instead of estimating friction on a surface that is not there; on the plane itself
/// the same exploration gives its estimate.
#[test]
fn a_slide_that_leaves_the_fitted_plane_rejects_the_foothold() {
    let ground = Ground::flat(0.5);
    let p_star = Vector3::new(0.3, -0.2, 0.0);
    for drop_m in [0.0, 0.01] {
        let mut dropped = false;
        let ex = run_moved(
            settings(NormalCriterion::calibrated(), FrictionStrategy::bisection()),
            &ground,
            p_star,
            &mut |ex, _, foot| {
                // From the first slide on, the ground under the foot is `drop_m` lower
                // (the flat ground is z = 0): it slid off the edge it touched.
                dropped |= ex.phase() == ExplorerPhase::Sliding;
                if dropped && matches!(ex.phase(), ExplorerPhase::Sliding | ExplorerPhase::Settling)
                {
                    foot.p.z = -drop_m;
                }
            },
        );
        let e = ex.estimate();
        if drop_m == 0.0 {
            assert_eq!(e.failure, None, "{e:?}");
            assert!(e.slides > 0 && e.mu <= 0.5);
        } else {
            match e.failure {
                Some(ExplorationFailure::OffPlane { offset_m }) => {
                    assert!((offset_m + drop_m).abs() < 1e-3, "{offset_m}")
                }
                other => panic!("expected OffPlane, got {other:?}"),
            }
            assert!(e.cone().is_err());
        }
    }
}

/// Slides that slip carry the foot a slide length at a time; one that then sticks beyond
/// a friction boundary reads the other tile's grip. A return to where the slides began
/// keeps every slide on the patch the foot stands on: the estimate is conservative for
/// it. The boundary lies 0.3 slide lengths (4.5 mm) from the centre touch along the
/// first slide, just beyond the default return distance; past it the friction is 0.9,
/// at the centre 0.3. Without returns (a return
/// distance of 1 m) the same exploration overestimates, so the test can fail.
#[test]
fn slides_return_to_the_centre_touch_and_stay_on_its_patch() {
    let p_star = Vector3::new(0.2, 0.1, 0.0);
    let base = settings(NormalCriterion::calibrated(), FrictionStrategy::bisection());
    // The first slide's direction and the centre touch, on uniform ground.
    let mut first_dir = None;
    let ex = run_observed(base, &Ground::flat(0.3), p_star, &mut |ex, _| {
        if first_dir.is_none() && ex.phase() == ExplorerPhase::Sliding {
            first_dir = Some(ex.slide_direction());
        }
    });
    let (dir, home) = (first_dir.unwrap(), ex.estimate().stand_point().unwrap());
    let length = base.slide.length_m;
    let ground = Ground {
        grip: Some((home + dir * (0.3 * length), dir, 0.9)),
        ..Ground::flat(0.3)
    };
    // The default return distance, a quarter of the slide length.
    assert!(base.slide.return_distance_m < 0.3 * length);
    let with_returns = base;
    let e = *run(with_returns, &ground, p_star).estimate();
    println!("with returns: mu {:.3}, {} slides", e.mu, e.slides);
    assert!(e.failure.is_none(), "{e:?}");
    assert!(
        e.mu <= 0.3,
        "estimate {} above the stand point's mu 0.3",
        e.mu
    );
    let without = ExplorerSettings {
        slide: SlideSettings {
            return_distance_m: 1.0,
            ..base.slide
        },
        ..base
    };
    let e = *run(without, &ground, p_star).estimate();
    println!("without returns: mu {:.3}, {} slides", e.mu, e.slides);
    assert!(e.mu > 0.31, "without returns the estimate was {}", e.mu);
}

/// A foot that creeps at every ratio above `MU_C` (0.5) on ground that would hold it up
/// to 0.9: a slide of the base duration moves it, over the slide's last quarter, 0.8 of
/// the slip threshold (a stick the threshold cannot tell from a still foot, beyond
/// `AMBIGUOUS_SLIP_Z` deviations of the noise), one of twice the duration four times as
/// far. Each such stick is not given to the posterior but repeated, at the same ratio and
/// direction, for twice as long; that one reads the creep as a slip, so the estimate
/// stays at or below `MU_C`. Read as sticks, the first ambiguous slides (above `MU_C`)
/// would have put the estimate above it, so the test can fail.
#[test]
fn an_ambiguous_stick_is_repeated_twice_as_long_and_the_creep_reads_as_a_slip() {
    const MU_C: f64 = 0.5;
    let mut s = settings(NormalCriterion::calibrated(), FrictionStrategy::bisection());
    // Every slide at the base duration (the creep below is scaled to it).
    s.slide.max_creep_fraction = 0.5;
    let base = s.slide.length_m / s.slide.speed_mps;
    // The slide under way: start time, start position, direction, creep rate (m/s²).
    let mut current: Option<(f64, Vector3<f64>, Vector3<f64>, f64)> = None;
    let mut t = 0.0;
    let mut seen = 0;
    // (ratio, repeated, duration, stuck) of every slide.
    let mut slides: Vec<(f64, bool, f64, bool)> = Vec::new();
    let ex = run_moved(
        s,
        &Ground::flat(0.9),
        Vector3::zeros(),
        &mut |ex, cmd, foot| {
            t += DT;
            let sliding = ex.phase() == ExplorerPhase::Sliding;
            if sliding && current.is_none() {
                let n = ex.settings().slide;
                let start_samples = (0.5 * n.settle_s / DT).floor().max(1.0);
                let end_samples = (0.25 * base / DT).floor().max(1.0);
                let noise =
                    ex.position_noise_m() * (1.0 / start_samples + 1.0 / end_samples).sqrt();
                let threshold = n.slip_displacement_m.max(n.slip_noise_z * noise);
                // The last quarter's mean of a t² creep is about (0.875 T)² a.
                let a = 0.8 * threshold / (0.875 * base).powi(2);
                current = Some((t, foot.p, ex.slide_direction(), a));
            }
            if !sliding {
                current = None;
            }
            if let Some((t0, p0, dir, a)) = current {
                let up = -cmd.force_W.z;
                let ratio = cmd.force_W.xy().norm() / up.max(1e-9);
                if up > 0.0 && ratio > MU_C {
                    foot.p = p0 + dir * (a * (t - t0).powi(2));
                }
            }
            if ex.estimate().slides > seen {
                seen = ex.estimate().slides;
                let o = *ex.last_slide().unwrap();
                slides.push((o.ratio, o.repeated, o.duration_s, o.stuck));
            }
        },
    );
    let e = ex.estimate();
    for (k, sl) in slides.iter().enumerate() {
        println!(
            "slide {k}: ratio {:.3} repeated {} duration {:.3} s stuck {}",
            sl.0, sl.1, sl.2, sl.3
        );
    }
    assert!(e.failure.is_none(), "{e:?}");
    let repeats: Vec<usize> = (0..slides.len()).filter(|&k| slides[k].1).collect();
    assert!(!repeats.is_empty(), "no ambiguous stick was repeated");
    for &k in &repeats {
        let (ratio, _, duration, stuck) = slides[k];
        assert!(stuck && ratio > MU_C);
        let next = slides.get(k + 1).expect("a repeat follows");
        assert!(
            (next.0 - ratio).abs() < 1e-12,
            "the repeat's ratio {}",
            next.0
        );
        assert!(
            (next.2 - 2.0 * duration).abs() < 1e-9,
            "the repeat's duration {}",
            next.2
        );
        assert!(!next.1, "a repeat is read");
        assert!(!next.3, "the repeat read the creep as a slip");
    }
    // Only the read slides entered the posterior.
    assert_eq!(
        ex.friction().slides() as usize,
        slides.len() - repeats.len()
    );
    assert!(
        e.mu <= MU_C,
        "estimate {} above the creep onset {MU_C}",
        e.mu
    );
}
