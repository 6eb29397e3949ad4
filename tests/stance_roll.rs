//! A sphere foot rolls along the ground while it stands, as the base moves over it and
//! the shank turns. The crawl measures each leg's roll over its stances (from the shank's
//! turn) and lands an explored foothold that far behind the stand point where the slides
//! were made that the contact's path over the stance is centred on the explored point.
#![cfg(feature = "sim")]

use haptic_foothold::locomotion::{Event, FootholdDecision, RobotFile, StanceRoll};
use haptic_foothold::sim::{WalkDriver, WalkSettings};
use haptic_foothold::wbc::{Leg, LegCommand};
use nalgebra::{Vector2, Vector3};

/// One stance on an explored foothold: the stand point (foot centre, world, m), the roll
/// the crawl landed with and whether it was measured, the foot centre where the stance
/// began and where it is, and its largest horizontal distance from the stand point.
#[derive(Debug, Clone, Copy)]
struct Stance {
    stand: Vector3<f64>,
    used: StanceRoll,
    measured: bool,
    first: Option<Vector3<f64>>,
    last: Vector3<f64>,
    max_from_stand_m: f64,
}

fn v(a: [f64; 2]) -> Vector2<f64> {
    Vector2::new(a[0], a[1])
}

/// Both robots walk the default field for 100 s (x is the heading). Over every whole
/// stance on a foothold explored in that walk:
/// - the foot travels forward by 0.5–1.2 of the gait's derived roll (the model) and
///   sideways by at most a fifth of it, and the crawl's measured roll is the true travel
///   within 1 mm;
/// - the foot stays within the path's half extent, plus the difference of this path's
///   centre from the centre it was landed with, plus 2.5 mm of landing error, of the
///   stand point. The landing error is where the stance began against the aim, with the
///   presses' rolling of the sphere: 0.97–2.24 mm over the compact robot's 13 stances
///   of this walk with the presses ahead and the step back (9135fbe), where 1.5 mm had
///   held before them;
/// - landed with a measured roll, it stays within the path's half extent plus 2.8 mm
///   (the landing error and 1.3 mm of change of the path's centre from one stance to the
///   next) of the stand point: measured 4.5–5.3 mm on the compact robot, 5.8–7.5 mm on
///   the crate's. Landed on the stand point, as before, it ended a whole roll from it
///   (9.5–10.5 mm and 5.7–6.5 mm), beyond this bound by the path centre's 3.7–5.6 mm.
#[test]
fn an_explored_foot_rolls_over_its_stand_point_instead_of_away_from_it() {
    for name in ["quadruped.toml", "compact.toml"] {
        let path = format!("{}/assets/{name}", env!("CARGO_MANIFEST_DIR"));
        let file = RobotFile::load(&path).unwrap();
        let model = file.model().unwrap();
        let settings = WalkSettings::default();
        let derived = settings
            .resolve(&model, &file.gait)
            .unwrap()
            .gait
            .stance_roll_B;
        for r in &derived {
            assert!(r[0] > 0.0 && r[1].abs() < 0.2 * r[0], "{name}: {derived:?}");
        }
        let mut d = WalkDriver::new(&model, &file.gait, &settings).unwrap();
        let mut stances: [Option<Stance>; 4] = [None; 4];
        let (mut checked, mut strict) = (0, 0);
        while d.tick(&mut |_| {}, None).unwrap() && d.world().time() < 100.0 {
            let out = d.crawl().last_output();
            for e in &out.events {
                if let Event::FootholdDecided(r) = e
                    && r.decision == FootholdDecision::Accepted
                    && let Some(stand) = r.estimate.and_then(|e| e.stand_point())
                {
                    let crawl = d.crawl();
                    stances[r.leg.index()] = Some(Stance {
                        stand,
                        used: crawl.stance_roll(r.leg),
                        measured: crawl.measured_stance_roll(r.leg).is_some(),
                        first: None,
                        last: stand,
                        max_from_stand_m: 0.0,
                    });
                }
            }
            let truth = d.world().ground_truth();
            for (i, slot) in stances.iter_mut().enumerate() {
                let standing = matches!(out.legs[i], LegCommand::Stance(_))
                    && truth.feet[i].normal_force() > 1.0;
                let Some(s) = slot.as_mut() else { continue };
                if standing {
                    let p = truth.feet[i].p_WF;
                    s.first.get_or_insert(p);
                    s.last = p;
                    s.max_from_stand_m = s.max_from_stand_m.max((p - s.stand).xy().norm());
                    continue;
                }
                if let Some(first) = s.first {
                    let travel = (s.last - first).xy();
                    let r = v(derived[i]).norm();
                    let Some(roll) = d.crawl().measured_stance_roll(Leg::ALL[i]) else {
                        panic!("{name} leg {i}: a stance ended unmeasured");
                    };
                    assert!(
                        (0.5 * r..=1.2 * r).contains(&travel.x) && travel.y.abs() <= 0.2 * r,
                        "{name} leg {i}: travelled {:.2?} mm for a derived roll of {:.2} mm",
                        1e3 * travel,
                        1e3 * r
                    );
                    assert!(
                        (v(roll.travel_B) - travel).norm() <= 1e-3,
                        "{name} leg {i}: measured {:.2?} mm, travelled {:.2?} mm",
                        1e3 * v(roll.travel_B),
                        1e3 * travel
                    );
                    let bound = v(roll.half_extent_B).norm()
                        + (v(roll.centre_B) - v(s.used.centre_B)).norm()
                        + 2.5e-3;
                    assert!(
                        s.max_from_stand_m <= bound,
                        "{name} leg {i}: {:.2} mm from its stand point, bound {:.2} mm ({roll:?}, landed with {:?})",
                        1e3 * s.max_from_stand_m,
                        1e3 * bound,
                        s.used
                    );
                    if s.measured {
                        // Landed with the last stance's path: its centre moves by at most
                        // 1.3 mm from one stance to the next on this field.
                        strict += 1;
                        let centred = v(roll.half_extent_B).norm() + 2.8e-3;
                        assert!(
                            s.max_from_stand_m <= centred,
                            "{name} leg {i}: {:.2} mm from its stand point, bound {:.2} mm",
                            1e3 * s.max_from_stand_m,
                            1e3 * centred
                        );
                    }
                    println!(
                        "{name} leg {i}: travelled {:.2} mm (derived {:.2} mm), path centre {:.2?} mm, landed with {:.2?} mm ({}), at most {:.2} mm from the stand point",
                        1e3 * travel.x,
                        1e3 * r,
                        roll.centre_B.map(|c| 1e3 * c),
                        s.used.centre_B.map(|c| 1e3 * c),
                        if s.measured { "measured" } else { "derived" },
                        1e3 * s.max_from_stand_m
                    );
                    checked += 1;
                }
                *slot = None;
            }
        }
        assert!(
            checked >= 8,
            "{name}: only {checked} explored stances ended"
        );
        assert!(
            strict >= 4,
            "{name}: only {strict} stances landed with a measured roll"
        );
    }
}
