//! The landing press: a landed foot pushes down before it stands, and a foothold it slides
//! on under that push is rejected. In the simulator, with the crate's robot and a fixed
//! cone that promises more grip than a sloped patch has.
#![cfg(feature = "sim")]

use haptic_foothold::FrictionCone;
use haptic_foothold::locomotion::{
    Event, GaitSettings, HapticCrawl, LandingPress, LocomotionSettings, RobotFile,
};
use haptic_foothold::planning::RejectReason;
use haptic_foothold::sim::{SimSettings, SimWorld, StandingSettings, TerrainSettings, TileSpec};
use haptic_foothold::wbc::Leg;
use nalgebra::Vector3;

/// What became of the first step, with the press set to `press`: the crate's robot in
/// fixed-cone mode (mu 0.9, flat normal) whose first foot (LH) lands on a patch sloped
/// 0.3 rad with mu 0.15 (a raised block 5 cm high at its centre), in flat ground of mu
/// 0.8. Returns the events up to the first
/// step done or the first rejection, and the largest slip of LH in stance after it.
fn first_step(press: LandingPress) -> (Vec<Event>, f64) {
    first_step_on(
        press,
        TileSpec {
            center_xy_m: [-0.22, 0.22],
            size_xy_m: [0.22, 0.3],
            // Raised above the flat tile everywhere on it (the flat tile's collider lies
            // under it), by 5 mm at its lowest edge.
            center_height_m: 0.05,
            inclination_rad: 0.3,
            direction_rad: std::f64::consts::FRAC_PI_2,
            mu: 0.15,
        },
    )
}

/// As [`first_step`], with LH's patch `patch`.
fn first_step_on(press: LandingPress, patch: TileSpec) -> (Vec<Event>, f64) {
    first_step_on_tiles(press, vec![patch])
}

/// As [`first_step`], with the tiles `patches` laid over the flat ground.
fn first_step_on_tiles(press: LandingPress, patches: Vec<TileSpec>) -> (Vec<Event>, f64) {
    let file = RobotFile::load(RobotFile::quadruped_default_path()).unwrap();
    let model = file.model().unwrap();
    let settings = LocomotionSettings {
        fixed_cone_mu: Some(0.9),
        gait: GaitSettings {
            landing_press: press,
            ..Default::default()
        },
        ..Default::default()
    };
    let resolved = settings.resolve(&model, &file.gait).unwrap();
    let mut tiles = patches;
    tiles.push(TileSpec::flat([0.0, 0.0], [20.0, 20.0], 0.8));
    let mut world = SimWorld::new(
        &model,
        SimSettings {
            terrain: TerrainSettings::FixedTiles(tiles),
            ..Default::default()
        },
    )
    .unwrap();
    world
        .stand(&StandingSettings {
            base_xy_m: [0.0, 0.0],
            base_height_m: resolved.gait.standing_base_height_m,
            q_nominal: resolved.gait.standing_q,
            ..Default::default()
        })
        .unwrap();
    let cone = FrictionCone::new(Vector3::z(), 0.8, 0.0).unwrap();
    let mut crawl = HapticCrawl::new(&model, resolved, cone, Vector3::new(3.0, 0.0, 0.0)).unwrap();
    let mut events = Vec::new();
    let mut done_at = None;
    let mut slip: f64 = 0.0;
    for tick in 0..20_000 {
        let state = world.sense();
        let out = crawl.step(&state).unwrap();
        world.apply(&out.tau).unwrap();
        for e in &out.events {
            if done_at.is_some() {
                break;
            }
            events.push(e.clone());
            if matches!(
                e,
                Event::StepDone {
                    leg: Leg::LeftHind,
                    ..
                }
            ) {
                world.restart_contact_episode(Leg::LeftHind);
                done_at = Some(tick);
            }
        }
        let rejected = events.iter().any(|e| {
            matches!(e, Event::FootholdDecided(r) if matches!(r.reason, Some(RejectReason::SlidUnderLoad { .. })))
        });
        world.step_control_period().unwrap();
        if let Some(k) = done_at {
            slip = slip.max(world.record().slip_m[Leg::LeftHind.index()]);
            // A second in stance shows whether the foot holds.
            if tick > k + 400 {
                break;
            }
        }
        if rejected {
            break;
        }
    }
    (events, slip)
}

#[test]
fn a_foot_that_slides_under_the_press_is_not_stood_on() {
    let (events, _) = first_step(LandingPress::All);
    let pressed: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            Event::Pressed {
                leg: Leg::LeftHind,
                displacement_m,
                threshold_m,
                force_n,
                ..
            } => Some((*displacement_m, *threshold_m, *force_n)),
            _ => None,
        })
        .collect();
    println!("presses of LH: {pressed:?}");
    print_decisions(&events);
    let &(d, thr, f) = pressed.first().expect("the landing was not pressed");
    assert!(d > thr, "displacement {d} m within the threshold {thr} m");
    assert!(f > 10.0, "press force {f} N");
    assert!(
        events.iter().any(|e| matches!(e,
            Event::FootholdDecided(r) if r.leg == Leg::LeftHind
                && matches!(r.reason, Some(RejectReason::SlidUnderLoad { displacement_m, .. }) if displacement_m == d))),
        "no SlidUnderLoad rejection: {events:?}"
    );
    assert!(
        !events.iter().any(|e| matches!(
            e,
            Event::StepDone {
                leg: Leg::LeftHind,
                ..
            }
        )),
        "LH stood on the slippery patch"
    );
}

/// The same landing without the press: the foot stands on the patch and slides in
/// stance (so the test above can fail).
#[test]
fn without_the_press_the_foot_stands_and_slides() {
    let (events, slip) = first_step(LandingPress::Off);
    assert!(
        !events.iter().any(|e| matches!(e, Event::Pressed { .. })),
        "pressed with the press off"
    );
    assert!(
        events.iter().any(|e| matches!(
            e,
            Event::StepDone {
                leg: Leg::LeftHind,
                ..
            }
        )),
        "LH did not stand: {events:?}"
    );
    println!("LH stance slip without the press: {:.2} mm", slip * 1e3);
    assert!(slip > 1e-3, "LH slid only {slip} m in stance");
}

/// A flat patch of `mu` raised 1 cm where LH lands first.
fn flat_patch(mu: f64) -> TileSpec {
    TileSpec {
        center_xy_m: [-0.22, 0.22],
        size_xy_m: [0.22, 0.3],
        center_height_m: 0.01,
        inclination_rad: 0.0,
        direction_rad: 0.0,
        mu,
    }
}

/// LH's presses among `events` at the far end of its roll path (`ahead`) or where it
/// stands: (reversed, displacement, threshold), m.
fn lh_pressed(events: &[Event], ahead: bool) -> Vec<(bool, f64, f64)> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::Pressed {
                leg: Leg::LeftHind,
                ahead: a,
                reversed,
                displacement_m,
                threshold_m,
                ..
            } if *a == ahead => Some((*reversed, *displacement_m, *threshold_m)),
            _ => None,
        })
        .collect()
}

/// LH's presses where it stands: (displacement, threshold), m.
fn lh_presses(events: &[Event]) -> Vec<(f64, f64)> {
    lh_pressed(events, false)
        .into_iter()
        .map(|(_, d, t)| (d, t))
        .collect()
}

/// LH's presses at the far end of its roll path: (displacement, threshold), m.
fn lh_ahead_presses(events: &[Event]) -> Vec<(f64, f64)> {
    lh_pressed(events, true)
        .into_iter()
        .map(|(_, d, t)| (d, t))
        .collect()
}

/// A pair of presses (`what`) of which the first held and the second, reversed, slid,
/// and the foothold rejected as slid under that reversed press (the pair at the roll
/// path's far end if `ahead`, else where the foot stands).
fn assert_first_holds_second_slides(
    events: &[Event],
    pair: &[(bool, f64, f64)],
    ahead: bool,
    what: &str,
) {
    assert_eq!(pair.len(), 2, "{what}: not pressed both ways: {pair:?}");
    let (r0, d0, t0) = pair[0];
    assert!(
        !r0 && d0 <= t0,
        "{what}: the first press moved the foot {d0} m (threshold {t0} m)"
    );
    let (r1, d1, t1) = pair[1];
    assert!(
        r1 && d1 > t1,
        "{what}: the reversed press moved the foot only {d1} m (threshold {t1} m)"
    );
    assert_eq!(
        lh_rejecting_press(events),
        Some((true, ahead)),
        "{what}: not rejected by the reversed press as slid: {events:?}"
    );
}

/// A flat patch slipperier than the cone says (fixed cone mu 0.9 on mu 0.3, a raised block
/// 1 cm high): a vertical press could not tell, the press's tangential part (0.8 of the
/// shrunk cone) slides the foot and the foothold is rejected.
#[test]
fn a_flat_foothold_slipperier_than_its_cone_is_rejected_by_the_press() {
    let (events, _) = first_step_on(LandingPress::All, flat_patch(0.3));
    // The first press, at the roll path's far end, already slides it.
    let pressed: Vec<_> = lh_ahead_presses(&events)
        .into_iter()
        .chain(lh_presses(&events))
        .collect();
    println!("presses of LH on the flat patch: {pressed:?}");
    let &(d, thr) = pressed.first().expect("the landing was not pressed");
    assert!(d > thr, "displacement {d} m within the threshold {thr} m");
    assert_eq!(
        lh_rejecting_press(&events),
        Some((false, true)),
        "not rejected by the first press ahead as slid: {events:?}"
    );
}

/// The same flat patch with a cone its grip honours (fixed cone mu 0.9 on mu 0.9): neither
/// press's tangential part (outward, then reversed) slides the foot, and it stands.
#[test]
fn a_flat_foothold_that_holds_its_cone_passes_the_press() {
    let (events, slip) = first_step_on(LandingPress::All, flat_patch(0.9));
    let pressed = lh_presses(&events);
    println!("presses of LH on the grippy patch: {pressed:?}, stance slip {slip} m");
    assert_eq!(pressed.len(), 2, "not pressed both ways: {pressed:?}");
    for &(d, thr) in &pressed {
        assert!(d <= thr, "displacement {d} m beyond the threshold {thr} m");
    }
    assert!(
        events.iter().any(|e| matches!(
            e,
            Event::StepDone {
                leg: Leg::LeftHind,
                ..
            }
        )),
        "LH did not stand: {events:?}"
    );
    assert!(slip <= 1e-3, "LH slid {slip} m in stance");
}

/// LH's first step lands 8 mm from a 4 mm step up on its outward side (both levels mu
/// 0.9, a fixed cone of 0.9, the crate's robot with 3 cm sphere feet): the sphere rests on
/// the step's corner. Pushed outward, into the step, the corner holds it (the first press
/// alone would have let it stand); pushed the other way it rolls off the corner, and the
/// reversed press rejects the foothold. The case of the compact robot's seed 1001 at ×3
/// noise (README, the landing press).
#[test]
fn a_foot_on_a_step_corner_is_rejected_by_the_reversed_press() {
    // LH lands under its swing's aim at x = -0.261 (before the landing descended under
    // the aim, at -0.267, 6 mm behind it): the edge is 8 mm behind that.
    let x_edge = -0.261 - 0.008;
    let low = TileSpec {
        center_xy_m: [0.5 * (x_edge - 0.11), 0.22],
        size_xy_m: [-0.11 - x_edge, 0.3],
        center_height_m: 0.01,
        inclination_rad: 0.0,
        direction_rad: 0.0,
        mu: 0.9,
    };
    let high = TileSpec {
        center_xy_m: [0.5 * (x_edge - 0.45), 0.22],
        size_xy_m: [x_edge + 0.45, 0.3],
        center_height_m: 0.014,
        ..low
    };
    let (events, _) = first_step_on_tiles(LandingPress::All, vec![low, high]);
    print_decisions(&events);
    let ahead = lh_ahead_presses(&events);
    println!("LH's presses ahead of the step: {ahead:?}");
    assert!(
        ahead.len() == 2 && ahead.iter().all(|(d, thr)| d <= thr),
        "the presses at the roll's far end, away from the step, did not hold: {ahead:?}"
    );
    let presses = lh_pressed(&events, false);
    println!("presses of LH at the step: {presses:?}");
    assert_first_holds_second_slides(&events, &presses, false, "outward, where it stands");
}

/// A raised block of mu 0.9 under LH's first landing, 2 cm high, its front edge `x_edge`
/// (m) and the flat ground beyond it.
fn block_to(x_edge: f64) -> TileSpec {
    TileSpec {
        center_xy_m: [0.5 * (x_edge - 0.45), 0.22],
        size_xy_m: [x_edge + 0.45, 0.3],
        center_height_m: 0.02,
        inclination_rad: 0.0,
        direction_rad: 0.0,
        mu: 0.9,
    }
}

/// LH's first step lands 4 mm behind the front edge of a 2 cm step down (a tile that sank
/// after its exploration, its neighbour not: the crate's robot, sinking 0.2, seed 0 at
/// 12507a0). The landing there and both presses see a flat patch; the stance's roll
/// (about 1 cm forward on this robot) would carry the sphere over the corner. The foot
/// lands first at the roll path's far end, on the corner, and the press there, against
/// the roll, slides it off: the foothold is rejected before the foot stands.
#[test]
fn a_roll_path_over_a_step_down_is_rejected_by_the_press_ahead() {
    let x_edge = -0.261 + 0.004;
    let (events, _) = first_step_on_tiles(LandingPress::All, vec![block_to(x_edge)]);
    print_decisions(&events);
    let ahead = lh_ahead_presses(&events);
    println!("LH's press at the roll's far end: {ahead:?}");
    let &(d, thr) = ahead.first().expect("no press at the roll path's far end");
    assert!(d > thr, "displacement {d} m within the threshold {thr} m");
    assert!(
        lh_presses(&events).is_empty(),
        "pressed where it stands after the press ahead slid"
    );
    assert_eq!(
        lh_rejecting_press(&events),
        Some((false, true)),
        "not rejected by the first press ahead as slid: {events:?}"
    );
    assert!(!lh_stood(&events), "LH stood by the step");
}

/// Which press rejected LH's foothold as slid under it, as `(reversed, ahead)`
/// ([`RejectReason::SlidUnderLoad`]), if one did.
fn lh_rejecting_press(events: &[Event]) -> Option<(bool, bool)> {
    events.iter().find_map(|e| match e {
        Event::FootholdDecided(r) if r.leg == Leg::LeftHind => match r.reason {
            Some(RejectReason::SlidUnderLoad {
                reversed, ahead, ..
            }) => Some((reversed, ahead)),
            _ => None,
        },
        _ => None,
    })
}

/// Whether LH stood (its step done) in `events`.
fn lh_stood(events: &[Event]) -> bool {
    events.iter().any(|e| {
        matches!(
            e,
            Event::StepDone {
                leg: Leg::LeftHind,
                ..
            }
        )
    })
}

/// The same landing with the block reaching 15 cm further: both presses at the roll's far
/// end hold, the foot steps back, is pressed both ways where it stands, and stands there
/// (so the tests above and below fail without their steps).
#[test]
fn a_roll_path_on_the_block_passes_the_press_ahead() {
    let (events, slip) = first_step_on_tiles(LandingPress::All, vec![block_to(-0.11)]);
    let ahead = lh_ahead_presses(&events);
    let presses = lh_presses(&events);
    println!("LH's presses: ahead {ahead:?}, where it stands {presses:?}, stance slip {slip} m");
    assert!(
        ahead.len() == 2 && ahead.iter().all(|(d, thr)| d <= thr),
        "the presses ahead did not hold: {ahead:?}"
    );
    assert_eq!(presses.len(), 2, "not pressed both ways: {presses:?}");
    for &(d, thr) in &presses {
        assert!(d <= thr, "displacement {d} m beyond the threshold {thr} m");
    }
    let ahead_at = events
        .iter()
        .position(|e| matches!(e, Event::Pressed { ahead: true, .. }));
    let first_at = events
        .iter()
        .position(|e| matches!(e, Event::Pressed { ahead: false, .. }));
    assert!(
        ahead_at < first_at,
        "the press ahead came after: {events:?}"
    );
    let stood = events.iter().find_map(|e| match e {
        Event::FootholdDecided(r) if r.leg == Leg::LeftHind && r.reason.is_none() => {
            Some(r.position_W)
        }
        _ => None,
    });
    let stood = stood.expect("LH did not stand");
    println!("LH stood at {stood:?}");
    assert!(slip <= 1e-3, "LH slid {slip} m in stance");
}

/// LH's first step lands 31 mm behind a 1 cm step up (the crate's robot, 3 cm sphere
/// feet): where it stands the sphere is clear of the riser's corner, but its stance roll
/// (11.5 mm derived) would carry it to 20 mm from the edge, where it rests on the corner
/// and, wedged between the corner and the ground, its contact slides as the shank turns
/// (sinking 0.2, seed 1, 3 m at 377fd28: 9.6 mm). At the roll path's far end the sphere
/// rests on the corner, its contact normal tilted back; the press along the roll holds
/// (pushed into the corner), the reversed one slides it off, and the foothold is
/// rejected before the foot stands.
#[test]
fn a_roll_path_into_a_step_up_is_rejected_by_the_reversed_press_ahead() {
    let x_edge = -0.264 + 0.0115 + 0.020;
    let low = block_to(x_edge);
    let high = TileSpec {
        center_xy_m: [0.5 * (x_edge - 0.11), 0.22],
        size_xy_m: [-0.11 - x_edge, 0.3],
        center_height_m: 0.03,
        ..low
    };
    let (events, _) = first_step_on_tiles(LandingPress::All, vec![low, high]);
    print_decisions(&events);
    let ahead = lh_pressed(&events, true);
    println!("LH's presses at the roll's far end, by the riser: {ahead:?}");
    assert_first_holds_second_slides(
        &events,
        &ahead,
        true,
        "along the roll into the corner, ahead",
    );
    assert!(
        lh_presses(&events).is_empty(),
        "pressed where it stands after the press ahead slid"
    );
}

/// Prints the foothold decisions among `events`.
fn print_decisions(events: &[Event]) {
    for e in events {
        if let Event::FootholdDecided(r) = e {
            println!(
                "{:?} {:?} at {:?} {:?}",
                r.leg, r.decision, r.position_W, r.reason
            );
        }
    }
}
