//! Pushes on the trunk (`[faults] push_weight_fraction`, `push_duration_s`,
//! `push_interval_s`, and [`WalkDriver::push_trunk`]): while a leg probes, a push its
//! three-legged stance cannot hold makes the stance's force margin run out; the layer
//! aborts the probe, puts the foot down where it is, waits until the trunk is steady and
//! probes again. The walk goes on, nothing falls, and no stance foot slips more than
//! 1 mm outside the push and the 0.5 s after it (the campaign's bar).
#![cfg(feature = "sim")]

#[path = "common/mod.rs"]
mod common;

use common::robot;
use haptic_foothold::locomotion::{Event, GaitOverrides, PhaseKind};
use haptic_foothold::sim::{
    FaultSettings, RandomWedgeSettings, SensorNoiseSettings, WalkDriver, WalkEventKind, WalkReport,
    WalkSettings,
};
use haptic_foothold::wbc::{Leg, LegCommand};
use nalgebra::Vector3;

/// The campaign's bars for a walk with pushes: no fall, and no stance foot slipped more
/// than 1 mm outside the pushes and the 0.5 s after each.
fn assert_no_fall_nor_slip_outside_pushes(name: &str, r: &WalkReport) {
    assert!(!r.fell, "{name}: fell");
    assert!(
        r.max_stance_slip_outside_push_m <= 1e-3,
        "{name}: stance slip {} mm outside the push",
        1e3 * r.max_stance_slip_outside_push_m
    );
}

/// When to push: once a probe touches, or at the top of a swing.
#[derive(Clone, Copy)]
enum When {
    /// The first tick of the first probe's touching phase.
    Probing,
    /// The first tick of a swing with the foot at least this far (m) above the lowest
    /// stance foot.
    SwingAbove(f64),
}

/// Pushes the robot `name` (gait overridden by `gait`) toward its lifted foot (the corner
/// its stance lacks) with `fraction` of its weight for 0.3 s at `when` (0.15: the
/// campaign's push, lasting half as long again), and walks on until that leg has stepped
/// after resuming.
fn push_lifted(name: &str, fraction: f64, when: When, gait: impl Fn(&mut GaitOverrides)) {
    let (mut file, model) = robot(name);
    gait(&mut file.gait);
    let settings = WalkSettings {
        length_m: 1.0,
        ..Default::default()
    };
    let mut d = WalkDriver::new(&model, &file.gait, &settings).unwrap();
    let weight = model.total_mass() * 9.81;
    let mut pushed: Option<(f64, Leg)> = None;
    let mut stepped_after = false;
    while !stepped_after && d.world().time() < 60.0 {
        assert!(d.tick(&mut |_| {}, None).unwrap(), "{name}: the walk ended");
        let out = d.crawl().last_output();
        let lifted = Leg::ALL
            .into_iter()
            .find(|l| matches!(out.legs[l.index()], LegCommand::Swing(_)));
        let feet = d.world().ground_truth().feet;
        let now = match (when, lifted) {
            (When::Probing, Some(_)) => d.crawl().phase() == PhaseKind::Touching,
            (When::SwingAbove(h), Some(leg)) => {
                let low = Leg::ALL
                    .into_iter()
                    .filter(|l| *l != leg)
                    .map(|l| feet[l.index()].p_W.z)
                    .fold(f64::INFINITY, f64::min);
                d.crawl().phase() == PhaseKind::Swinging && feet[leg.index()].p_W.z - low >= h
            }
            (_, None) => false,
        };
        if let (None, true, Some(leg)) = (pushed, now, lifted) {
            let foot = feet[leg.index()].p_W;
            let com = d.world().ground_truth().state.p_WB;
            let dir = Vector3::new(foot.x - com.x, foot.y - com.y, 0.0).normalize();
            let t = d.world().time();
            d.push_trunk(&(dir * fraction * weight), 0.3).unwrap();
            pushed = Some((t, leg));
        }
        if let Some((t, leg)) = pushed {
            stepped_after = d.world().time() > t + 1.0
                && d.crawl()
                    .last_output()
                    .events
                    .iter()
                    .any(|e| matches!(e, Event::StepDone { leg: l, .. } if *l == leg));
        }
    }
    let (t_push, leg) = pushed.unwrap_or_else(|| panic!("{name}: no push"));
    let r = d.finish();
    let at = |f: &dyn Fn(&WalkEventKind) -> bool| {
        r.events
            .iter()
            .find(|e| e.leg == Some(leg) && f(&e.kind))
            .map(|e| e.time_s)
    };
    let aborted = at(&|k| matches!(k, WalkEventKind::StepAborted { .. }))
        .unwrap_or_else(|| panic!("{name}: no abort: {:?}", r.events));
    let down = at(&|k| matches!(k, WalkEventKind::PutDown { .. })).unwrap();
    let resumed = at(&|k| matches!(k, WalkEventKind::StepResumed)).unwrap();
    println!(
        "{name}: pushed at {t_push:.2} s, aborted {:.3} s later, put down {:.3} s later, resumed {:.2} s later; slip {:.3} mm ({:.3} mm outside the push)",
        aborted - t_push,
        down - t_push,
        resumed - t_push,
        1e3 * r.max_stance_slip_m,
        1e3 * r.max_stance_slip_outside_push_m
    );
    assert!(
        aborted >= t_push && aborted < t_push + 0.3,
        "{name}: aborted at {aborted}"
    );
    assert!(
        down > aborted && down < t_push + 0.6,
        "{name}: put down at {down}"
    );
    assert!(
        resumed > t_push + 0.3,
        "{name}: resumed at {resumed}, during the push"
    );
    // The probe resumed: the leg explored again and stands on a foothold decided after it.
    assert!(
        r.footholds
            .iter()
            .any(|f| f.leg == leg && f.time_s > resumed && f.is_stance()),
        "{name}: no foothold after resuming"
    );
    assert_no_fall_nor_slip_outside_pushes(name, &r);
}

#[test]
fn a_push_during_a_probe_aborts_it_and_the_probe_resumes_crate_robot() {
    push_lifted("quadruped.toml", 0.15, When::Probing, |_| {});
}

#[test]
fn a_push_during_a_probe_aborts_it_and_the_probe_resumes_compact_robot() {
    push_lifted("compact.toml", 0.15, When::Probing, |_| {});
}

/// A push at the top of a high swing: the swing's search height is raised to 0.6 of the
/// landing depth, and the push, toward the lifted foot, comes once that foot is at least
/// half the search height above the lowest stance foot. The put-down
/// follows the foot down to the ground, however far it lags its target. (In the campaign,
/// compact robot, seed 0, a put-down from 0.17 m gave up with the foot 5 cm above the
/// ground and the robot fell on three legs.)
fn push_at_the_top_of_a_high_swing(name: &str) {
    let (file, model) = robot(name);
    let s = WalkSettings::default().resolve(&model, &file.gait).unwrap();
    let search = 0.6 * s.gait.max_landing_depth_m;
    push_lifted(name, 0.15, When::SwingAbove(0.5 * search), |g| {
        g.search_height_m = Some(search)
    });
}

#[test]
fn a_push_at_the_top_of_a_high_swing_puts_the_foot_down_crate_robot() {
    push_at_the_top_of_a_high_swing("quadruped.toml");
}

#[test]
fn a_push_at_the_top_of_a_high_swing_puts_the_foot_down_compact_robot() {
    push_at_the_top_of_a_high_swing("compact.toml");
}

/// A push while a probe's foot is over an inclined iced tile, on its first touch:
/// the foot is put down on that tile with a cone along world z (the normal is not known
/// yet), and on a 0.22–0.28 rad slope of μ 0.1 no force in that cone holds. While the
/// push needs the foot it stands, and each slide turns its cone's normal at right angles
/// to the slide's chord; once the margin holds and the trunk is no longer driven off, a foot
/// that slid is held in place ([`Event::PutDownSlid`]). No stance foot slides outside
/// the push and the 0.5 s after it, the last turned normal is within 0.6 of world z's
/// angle from the ground's, and the step resumes after the hold. (In the campaign, all five faults, seed 5: such a foot
/// carried 85 N after the push and slid 0.27 m on the crate's robot, 127 mm outside the
/// push on the compact robot. Here, without the watch, the put-down foot slid 56 mm
/// outside the push on the crate's robot and 1.6 mm on the compact one.)
///
/// `expect_hold`: whether the hold must come. With the press ahead (2026-12-24) the
/// walks at the default noise reach their first steep probe at other times, and there
/// the foot slid only while the push still needed it; its turned normal then held it
/// (0.060 rad off the ground's on the crate's robot, 0.009 rad on the compact one, and
/// 0.007 and 0.005 mm outside the push), so no hold was called for. At three times the
/// noise the hold comes.
fn push_while_probing_inclined_ice(name: &str, noise_scale: f64, expect_hold: bool) {
    let (file, model) = robot(name);
    let settings = WalkSettings {
        sensors: SensorNoiseSettings::default().scaled(noise_scale),
        length_m: 1.0,
        terrain: RandomWedgeSettings {
            inclination_rad: [0.22, 0.28],
            // Ice beyond the start area: a foot put down there slides on whatever tile it
            // slides onto.
            mu: [0.1, 0.1],
            // Only the tiles under the standing robot flat: the first probes reach the
            // slopes.
            start_half_extent_m: [0.25, 0.5],
            ..Default::default()
        },
        ..Default::default()
    };
    let mut d = WalkDriver::new(&model, &file.gait, &settings).unwrap();
    let weight = model.total_mass() * 9.81;
    let mut pushed: Option<(f64, Leg, f64)> = None;
    let mut turned = None;
    while d.world().time() < 120.0 {
        assert!(
            d.tick(&mut |_| {}, None).unwrap(),
            "{name}: the walk ended at {:.2} s: {:?}",
            d.world().time(),
            d.report().events.last()
        );
        if let Some((t, leg, _)) = pushed {
            if d.world().time() > t + 3.0 {
                break;
            }
            // Each turned normal, with the true normal under the foot.
            for e in &d.crawl().last_output().events {
                if let Event::PutDownSlid {
                    leg: l,
                    cone: Some(c),
                    ..
                } = e
                    && *l == leg
                {
                    let p = d.world().ground_truth().feet[leg.index()].p_W;
                    if let Some(g) = d.world().terrain().surface_at(p.x, p.y) {
                        turned = Some((c.normal().into_inner(), g.normal_W.into_inner()));
                    }
                }
            }
            continue;
        }
        let out = d.crawl().last_output();
        let Some(leg) = Leg::ALL
            .into_iter()
            .find(|l| matches!(out.legs[l.index()], LegCommand::Swing(_)))
        else {
            continue;
        };
        if d.crawl().phase() != PhaseKind::Touching {
            continue;
        }
        let foot = d.world().ground_truth().feet[leg.index()].p_W;
        let Some(ground) = d.world().terrain().surface_at(foot.x, foot.y) else {
            continue;
        };
        let tilt = ground.normal_W.z.acos();
        // Well inside the tile: the put-down comes down on it.
        let inside = d.world().terrain().tile(ground.tile).is_some_and(|t| {
            (0..2).all(|k| (foot[k] - t.center_xy_m[k]).abs() < 0.5 * t.size_xy_m[k] - 0.05)
        });
        if tilt < 0.2 || !inside {
            continue;
        }
        let com = d.world().ground_truth().state.p_WB;
        let dir = Vector3::new(foot.x - com.x, foot.y - com.y, 0.0).normalize();
        let t = d.world().time();
        d.push_trunk(&(dir * 0.15 * weight), 0.3).unwrap();
        pushed = Some((t, leg, tilt));
    }
    let (t_push, leg, tilt) =
        pushed.unwrap_or_else(|| panic!("{name}: no probe over a steep tile"));
    let r = d.finish();
    let at = |f: &dyn Fn(&WalkEventKind) -> bool| {
        r.events
            .iter()
            .find(|e| e.leg == Some(leg) && e.time_s >= t_push && f(&e.kind))
            .map(|e| e.time_s)
    };
    let aborted = at(&|k| matches!(k, WalkEventKind::StepAborted { .. }));
    let down = at(&|k| matches!(k, WalkEventKind::PutDown { .. }));
    let slid = r.events.iter().find_map(|e| match e.kind {
        WalkEventKind::PutDownSlid { displacement_m, .. }
            if e.leg == Some(leg) && e.time_s >= t_push =>
        {
            Some((e.time_s, displacement_m))
        }
        _ => None,
    });
    let held = r.events.iter().find_map(|e| match e.kind {
        WalkEventKind::PutDownSlid { normal_W: None, .. }
            if e.leg == Some(leg) && e.time_s >= t_push =>
        {
            Some(e.time_s)
        }
        _ => None,
    });
    let resumed = at(&|k| matches!(k, WalkEventKind::StepResumed));

    println!(
        "{name}: pushed at {t_push:.2} s over a {tilt:.3} rad iced tile; aborted {aborted:?}, put down {down:?}, slid {slid:?}, held {held:?}, resumed {resumed:?}; slip {:.3} mm ({:.3} mm outside the push)",
        1e3 * r.max_stance_slip_m,
        1e3 * r.max_stance_slip_outside_push_m
    );
    assert!(aborted.is_some() && down.is_some(), "{name}: no put-down");
    let (t_slid, _) = slid.unwrap_or_else(|| panic!("{name}: the put-down foot did not slide"));
    assert!(t_slid >= down.unwrap(), "{name}: slid before standing");
    // The last turned normal, against the true normal of the tile under the foot then.
    let (n, n_true) = turned.unwrap_or_else(|| panic!("{name}: no normal turned by a slide"));
    let off = n.dot(&n_true).clamp(-1.0, 1.0).acos();
    let z_off = n_true.z.clamp(-1.0, 1.0).acos();
    println!(
        "{name}: the last turned normal is {off:.3} rad off the ground's (world z: {z_off:.3} rad)"
    );
    assert!(off < 0.6 * z_off, "{name}: turned normal {off} rad off");
    assert!(
        held.is_some() || !expect_hold,
        "{name}: the put-down foot was not held"
    );
    assert!(
        resumed.is_some_and(|t| t > held.unwrap_or(t_slid)),
        "{name}: the step did not resume after the slide and the hold"
    );
    assert_no_fall_nor_slip_outside_pushes(name, &r);
}

#[test]
fn a_put_down_foot_that_slides_on_inclined_ice_is_held_crate_robot() {
    push_while_probing_inclined_ice("quadruped.toml", 1.0, false);
}

#[test]
fn a_put_down_foot_that_slides_on_inclined_ice_is_held_compact_robot() {
    push_while_probing_inclined_ice("compact.toml", 1.0, false);
}

/// Three times the sensor noise: the slide thresholds (6 σ of the measured foot-position
/// noise) grow with it, and the bar still holds.
#[test]
fn a_put_down_foot_that_slides_on_inclined_ice_is_held_at_three_times_the_noise() {
    push_while_probing_inclined_ice("quadruped.toml", 3.0, true);
}

/// A walk with pushes drawn by the faults' seed: each push is logged with its force (the
/// fraction of the weight, horizontal), and the same seed gives the same pushes.
#[test]
fn pushes_are_seeded_and_sized_and_bad_settings_are_refused() {
    let (file, model) = robot("quadruped.toml");
    let settings = WalkSettings {
        length_m: 1.0,
        faults: FaultSettings {
            seed: 6,
            push_weight_fraction: 0.1,
            push_interval_s: 0.5,
            ..Default::default()
        },
        ..Default::default()
    };
    let pushes = |s: &WalkSettings| {
        let mut d = WalkDriver::new(&model, &file.gait, s).unwrap();
        while d.world().time() < 4.0 {
            d.tick(&mut |_| {}, None).unwrap();
        }
        d.finish()
            .events
            .into_iter()
            .filter_map(|e| match e.kind {
                WalkEventKind::Push {
                    force_W,
                    duration_s,
                    ..
                } => Some((e.time_s, force_W, duration_s)),
                _ => None,
            })
            .collect::<Vec<_>>()
    };
    let a = pushes(&settings);
    assert!(a.len() >= 2, "{a:?}");
    let weight = model.total_mass() * 9.81;
    for (_, f, duration) in &a {
        assert!((Vector3::from(*f).norm() - 0.1 * weight).abs() < 1e-9 && f[2] == 0.0);
        assert_eq!(*duration, 0.2);
    }
    for w in a.windows(2) {
        assert!(
            w[1].0 >= w[0].0 + 0.2,
            "a push began while one lasted: {a:?}"
        );
    }
    assert_eq!(a, pushes(&settings));
    common::assert_faults_refused(vec![
        FaultSettings {
            push_weight_fraction: -0.1,
            ..Default::default()
        },
        FaultSettings {
            push_weight_fraction: f64::NAN,
            ..Default::default()
        },
        FaultSettings {
            push_duration_s: 0.0,
            ..Default::default()
        },
        FaultSettings {
            push_interval_s: f64::INFINITY,
            ..Default::default()
        },
    ]);
}
