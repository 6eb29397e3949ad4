//! Sensor dropouts (`[faults] sensor_dropout_probability`, `sensor_dropout_ticks`): the
//! robot state arrives with NaN in every field. The layer refuses it and changes nothing,
//! the caller holds its last command (the drives its joint hold), the first good sample
//! reports the dropout, and a gap longer than the gait's `max_sensor_gap_s` stops the walk
//! with the reason.
#![cfg(feature = "sim")]

#[path = "common/mod.rs"]
mod common;

use common::{robot, standing_state};
use haptic_foothold::FrictionCone;
use haptic_foothold::locomotion::{
    Event, Fault, HapticCrawl, LocomotionError, LocomotionSettings, PhaseKind, ResolvedSettings,
    RobotFile, StopReason, TickOutput,
};
use haptic_foothold::sim::faults::lost_robot_state;
use haptic_foothold::sim::{FaultSettings, SimError, WalkEventKind, WalkSettings, walk};
use haptic_foothold::wbc::RobotModel;
use nalgebra::Vector3;

const DT: f64 = 0.0025;

fn resolved(file: &RobotFile, model: &RobotModel) -> ResolvedSettings {
    LocomotionSettings {
        fixed_cone_mu: Some(0.8),
        ..Default::default()
    }
    .resolve(model, &file.gait)
    .unwrap()
}

fn new_crawl(model: &RobotModel, s: &ResolvedSettings) -> HapticCrawl {
    let cone = FrictionCone::new(Vector3::z(), 0.8, 0.0).unwrap();
    HapticCrawl::new(model, s.clone(), cone, Vector3::new(3.0, 0.0, 0.0)).unwrap()
}

fn same_command(a: &TickOutput, b: &TickOutput) -> bool {
    a.tau == b.tau
        && a.phase == b.phase
        && a.legs == b.legs
        && a.trunk == b.trunk
        && a.hold == b.hold
}

/// During a dropout every sample is refused and the command to hold is the last good one,
/// with no state change: a twin that never saw the lost samples (nor their ticks) gives the
/// same commands afterwards. The resuming tick reports the dropout, and the walk goes on
/// (it leaves settling and shifts its centre of mass on both robots).
#[test]
fn a_dropout_holds_the_last_command_and_walking_resumes() {
    for name in ["quadruped.toml", "compact.toml"] {
        let (file, model) = robot(name);
        let s = resolved(&file, &model);
        let mut a = new_crawl(&model, &s);
        let mut b = new_crawl(&model, &s);
        let mut dropouts = 0;
        let mut k = 0usize;
        let mut phases = Vec::new();
        let mut stops = Vec::new();
        while k < 1200 {
            let t = k as f64 * DT;
            if k % 97 == 40 {
                // Four ticks lost: each refused, the held command unchanged.
                let held = a.last_output().clone();
                for _ in 0..4 {
                    match a.step(&lost_robot_state()) {
                        Err(LocomotionError::InvalidMeasurement { .. }) => {}
                        other => panic!("{name}: a lost sample was not refused: {other:?}"),
                    }
                    assert!(same_command(a.last_output(), &held), "{name}");
                    assert_eq!(a.last_output().events, held.events, "{name}");
                    assert_eq!(a.phase(), held.phase, "{name}");
                }
                k += 4;
                dropouts += 1;
                let t = k as f64 * DT;
                let state = standing_state(&model, &s, t);
                let mut oa = a.step(&state).unwrap().clone();
                let ob = b.step(&state).unwrap().clone();
                let at = oa
                    .events
                    .iter()
                    .position(|e| matches!(e, Event::Fault(Fault::SensorDropout { .. })))
                    .unwrap_or_else(|| panic!("{name}: the dropout is not reported"));
                match oa.events[at] {
                    Event::Fault(Fault::SensorDropout { ticks, gap_s }) => {
                        assert_eq!(ticks, 4);
                        assert!((gap_s - 5.0 * DT).abs() < 1e-9, "{gap_s}");
                    }
                    _ => unreachable!(),
                }
                oa.events.remove(at);
                assert!(
                    same_command(&oa, &ob) && oa.events == ob.events,
                    "{name}: the dropout changed the layer"
                );
                k += 1;
                continue;
            }
            let state = standing_state(&model, &s, t);
            let oa = a.step(&state).unwrap().clone();
            let ob = b.step(&state).unwrap().clone();
            assert!(same_command(&oa, &ob) && oa.events == ob.events, "{name}");
            for e in &oa.events {
                if let Event::Stopped(r) = e {
                    stops.push(r.clone());
                }
            }
            if phases.last() != Some(&oa.phase) {
                phases.push(oa.phase);
            }
            k += 1;
        }
        assert!(dropouts >= 10, "{name}: {dropouts}");
        assert!(
            phases.contains(&PhaseKind::ComShift),
            "{name}: the walk did not go on: {phases:?}"
        );
        // No stop for want of samples. (The synthetic state never moves: once a leg
        // lifts, the three-legged stance cannot hold the trunk it believes unshifted, and
        // the layer may stop for that: `StopReason::StanceUnheld`.)
        assert!(
            stops
                .iter()
                .all(|r| !matches!(r, StopReason::SensorGap { .. })),
            "{name}: {stops:?}"
        );
    }
}

/// A good sample after more than the gait's `max_sensor_gap_s` stops the walk with the
/// gap and the limit; the derived limit is the free-fall time over a tenth of the body
/// height.
#[test]
fn a_gap_longer_than_the_limit_stops_the_walk() {
    let (file, model) = robot("quadruped.toml");
    let s = resolved(&file, &model);
    let limit = s.gait.max_sensor_gap_s;
    let expected = (0.2 * s.gait.body_height_m / 9.81).sqrt();
    assert!((limit - expected).abs() < 1e-12, "{limit} vs {expected}");
    assert!((0.05..0.2).contains(&limit), "{limit}");
    let mut c = new_crawl(&model, &s);
    let mut t = 0.0;
    for _ in 0..100 {
        t += DT;
        c.step(&standing_state(&model, &s, t)).unwrap();
    }
    // Lost samples for just under the limit: the walk rides it out.
    let ticks = (limit / DT).floor() as usize - 1;
    for _ in 0..ticks {
        assert!(c.step(&lost_robot_state()).is_err());
    }
    t += (ticks + 1) as f64 * DT;
    c.step(&standing_state(&model, &s, t)).unwrap();
    assert!(!c.is_stopped());
    // Then a gap beyond it.
    for _ in 0..(ticks + 5) {
        assert!(c.step(&lost_robot_state()).is_err());
    }
    t += (ticks + 6) as f64 * DT;
    let out = c.step(&standing_state(&model, &s, t)).unwrap().clone();
    assert!(c.is_stopped());
    let stop = out.events.iter().find_map(|e| match e {
        Event::Stopped(r) => Some(r.clone()),
        _ => None,
    });
    match stop {
        Some(StopReason::SensorGap { gap_s, limit_s }) => {
            assert!(gap_s > limit_s && limit_s == limit, "{gap_s} {limit_s}");
        }
        other => panic!("expected a sensor-gap stop, got {other:?}"),
    }
}

/// A 1 m walk with a dropout of 4 ticks started with chance 0.002 per tick: every dropout
/// is held and reported on resuming, and the walk gets across without a fall or a stance
/// slip above 1 mm.
#[test]
fn a_walk_rides_out_its_dropouts() {
    let (file, model) = robot("quadruped.toml");
    let settings = WalkSettings {
        length_m: 1.0,
        faults: FaultSettings {
            seed: 1,
            sensor_dropout_probability: 0.002,
            ..Default::default()
        },
        ..Default::default()
    };
    let report = walk(&model, &file.gait, &settings, &mut |_| {}).unwrap();
    let applied = report
        .events
        .iter()
        .filter(|e| matches!(e.kind, WalkEventKind::SensorDropout { ticks: 4 }))
        .count();
    let reported = report
        .events
        .iter()
        .filter(|e| {
            matches!(&e.kind, WalkEventKind::LayerFault { fault } if fault.starts_with("SensorDropout { ticks: 4"))
        })
        .count();
    println!(
        "{}: {:.2} m, {:.1} s, {applied} dropouts, {reported} reported, slip {:.3} mm",
        report.stop_reason,
        report.distance_m,
        report.sim_time_s,
        report.max_stance_slip_m * 1e3
    );
    assert!(applied > 20, "{applied}");
    assert!(
        reported == applied || reported + 1 == applied,
        "{applied} applied, {reported} reported"
    );
    assert!(!report.fell);
    assert!(report.reached_goal, "{}", report.stop_reason);
    assert!(report.max_stance_slip_m <= 1e-3);
}

#[test]
fn bad_dropout_settings_are_refused() {
    for (p, ticks, what) in [
        (1.5, 4, "faults.sensor_dropout_probability"),
        (-0.1, 4, "faults.sensor_dropout_probability"),
        (0.01, 0, "faults.sensor_dropout_ticks"),
        (0.01, 100_001, "faults.sensor_dropout_ticks"),
    ] {
        let f = FaultSettings {
            sensor_dropout_probability: p,
            sensor_dropout_ticks: ticks,
            ..Default::default()
        };
        assert!(
            matches!(f.validate(), Err(SimError::OutOfRange { what: w, .. }) if w == what),
            "{p} {ticks}"
        );
    }
    let f = FaultSettings {
        sensor_dropout_probability: f64::NAN,
        ..Default::default()
    };
    assert!(f.validate().is_err());
    assert_eq!(FaultSettings::default().sensor_dropout_ticks, 4);
    let mut g = LocomotionSettings::default();
    g.gait.max_sensor_gap_s = Some(0.0);
    assert!(g.validate().is_err());
}

/// A gap longer than the limit while a leg probes: the layer puts the probing foot down
/// where it is and reports the stop once it stands, so the robot stops on four legs (both
/// robots, in the simulator: the caller holds the last command through the gap).
#[test]
fn a_gap_while_a_leg_probes_stops_on_four_legs() {
    use haptic_foothold::sim::walk_world;
    use haptic_foothold::wbc::LegCommand;
    for name in ["quadruped.toml", "compact.toml"] {
        let (file, model) = robot(name);
        let settings = WalkSettings::default();
        let s = settings.resolve(&model, &file.gait).unwrap();
        let mut world = walk_world(&model, &settings, &s).unwrap();
        let cone = FrictionCone::new(Vector3::z(), settings.terrain.start_mu, 0.0).unwrap();
        let mut crawl =
            HapticCrawl::new(&model, s.clone(), cone, Vector3::new(3.0, 0.0, 0.0)).unwrap();
        let gap_ticks = (s.gait.max_sensor_gap_s / DT).ceil() as usize + 5;
        let mut lost = 0usize;
        let mut gap_done = false;
        let (mut put_down, mut stopped) = (None, None);
        while world.time() < 30.0 && stopped.is_none() {
            if lost > 0 {
                lost -= 1;
                assert!(crawl.step(&lost_robot_state()).is_err());
            } else {
                let out = crawl.step(&world.sense()).unwrap();
                for e in &out.events {
                    match e {
                        Event::PutDown { leg, .. } => put_down = Some(*leg),
                        Event::Stopped(r) => stopped = Some((r.clone(), out.legs)),
                        _ => {}
                    }
                }
                if !gap_done && out.phase == PhaseKind::Touching {
                    gap_done = true;
                    lost = gap_ticks;
                }
            }
            // The robot's loop: under a refused sample the drives keep the last command
            // (and past the gap limit hold their pose).
            let out = crawl.last_output();
            if lost > 0 {
                world.apply_held(&out.tau, &out.hold).unwrap();
            } else {
                world.apply(&out.tau).unwrap();
            }
            world.step_control_period().unwrap();
        }
        assert!(gap_done, "{name}: no probe began");
        let (reason, legs) = stopped.unwrap_or_else(|| panic!("{name}: no stop"));
        assert!(
            matches!(reason, StopReason::SensorGap { .. }),
            "{name}: {reason:?}"
        );
        assert!(
            put_down.is_some(),
            "{name}: the probing foot was not put down"
        );
        assert!(
            legs.iter().all(|l| matches!(l, LegCommand::Stance(_))),
            "{name}: stopped with a leg in the air"
        );
        assert!(crawl.is_stopped());
        // It stands: a second of holding, no fall.
        let t_stop = world.time();
        while world.time() < t_stop + 1.0 {
            let out = crawl.step(&world.sense()).unwrap();
            let tau = out.tau;
            world.apply(&tau).unwrap();
            world.step_control_period().unwrap();
        }
        assert!(!world.record().fell, "{name}: fell after the stop");
        println!("{name}: stopped on four legs at {t_stop:.2} s after a gap of {gap_ticks} ticks");
    }
}

/// The joint hold's gains come from the model: each joint's stiffness turns it by the
/// angle that moves the foot a tenth of the body height at the leg's extension when it
/// gives its torque limit, and its damping is critical for the free leg at the standing
/// pose; it engages after the gait's `max_sensor_gap_s`. Before that the drives keep the
/// held torques alone; after it, the held torques at the latched pose, pulled back toward
/// it.
#[test]
fn the_joint_hold_comes_from_the_model() {
    use haptic_foothold::locomotion::{HOLD_DEFLECTION_FRACTION, JointHold, RobotFacts};
    use haptic_foothold::wbc::Leg;
    use nalgebra::SVector;
    for name in ["quadruped.toml", "compact.toml"] {
        let (file, model) = robot(name);
        let s = resolved(&file, &model);
        let limit = s.gait.max_sensor_gap_s;
        let hold =
            JointHold::of_model(&model, &s.gait.standing_q, s.gait.body_height_m, limit).unwrap();
        assert_eq!(hold.engage_after_s, limit);
        let facts = RobotFacts::of(&model).unwrap();
        let theta = HOLD_DEFLECTION_FRACTION * s.gait.body_height_m / facts.extension_m;
        let limits = model.effort_limits();
        for leg in Leg::ALL {
            let i = 3 * leg.index();
            let q = &s.gait.standing_q;
            let m = model.leg_mass_matrix(leg, &Vector3::new(q[i], q[i + 1], q[i + 2]));
            for k in 0..3 {
                let (kp, kd) = (hold.kp_nm_per_rad[i + k], hold.kd_nms_per_rad[i + k]);
                assert!((kp * theta - limits[i + k]).abs() < 1e-9 * limits[i + k]);
                let critical = 2.0 * (kp * m[(k, k)]).sqrt();
                assert!(
                    (kd - critical).abs() < 1e-9 * critical,
                    "{name} {leg:?} {k}"
                );
            }
        }
        println!(
            "{name}: engages after {limit:.4} s; deflection {theta:.4} rad at the limit; kp {:.0}..{:.0} N·m/rad, kd {:.2}..{:.2} N·m·s/rad",
            hold.kp_nm_per_rad.min(),
            hold.kp_nm_per_rad.max(),
            hold.kd_nms_per_rad.min(),
            hold.kd_nms_per_rad.max()
        );
        let held = SVector::<f64, 12>::from_fn(|i, _| i as f64 - 5.0);
        let latched = SVector::<f64, 12>::from_column_slice(&s.gait.standing_q);
        let q = latched.add_scalar(0.01);
        let qd = SVector::<f64, 12>::repeat(0.1);
        let zero = SVector::<f64, 12>::zeros();
        assert!(!hold.engaged(0.99 * limit) && hold.engaged(limit));
        assert_eq!(hold.torques(&held, 0.99 * limit, &latched, &q, &qd), held);
        assert_eq!(hold.torques(&held, limit, &latched, &latched, &zero), held);
        let back = hold.torques(&zero, limit, &latched, &q, &qd);
        assert!(back.iter().all(|t| *t < 0.0), "{name}: {back:?}");
        // The crawl's output carries it, the same through refused samples.
        let mut c = new_crawl(&model, &s);
        assert_eq!(c.last_output().hold, hold);
        c.step(&standing_state(&model, &s, DT)).unwrap();
        assert!(c.step(&lost_robot_state()).is_err());
        assert_eq!(c.last_output().hold, hold);
    }
    let (file, model) = robot("quadruped.toml");
    let s = resolved(&file, &model);
    for bad in [0.0, -1.0, f64::NAN] {
        assert!(
            JointHold::of_model(&model, &s.gait.standing_q, s.gait.body_height_m, bad).is_err(),
            "{bad}"
        );
    }
}

/// A whole second without data in a walk (dropouts of 400 ticks, chance 0.001 per tick,
/// the seed of walks that fell when the drives held the torques alone: the crate's robot
/// slid 283 mm and fell, the compact one fell on both seeds tried): the drives hold the
/// last good pose ([`haptic_foothold::locomotion::JointHold`]), and on the first good
/// sample the walk stops on four legs with the gap, without a fall or a stance slip
/// above 1 mm.
#[test]
fn a_one_second_gap_is_held_by_the_drives_and_the_walk_stops_on_four_legs() {
    for name in ["quadruped.toml", "compact.toml"] {
        let (file, model) = robot(name);
        let mut settings = WalkSettings {
            length_m: 1.2,
            faults: FaultSettings {
                seed: 20,
                sensor_dropout_probability: 0.001,
                sensor_dropout_ticks: 400,
                ..Default::default()
            },
            ..Default::default()
        };
        settings.terrain.seed = 20;
        settings.sensors.seed = 20;
        let report = walk(&model, &file.gait, &settings, &mut |_| {}).unwrap();
        let gap = report.events.iter().find_map(|e| match &e.kind {
            WalkEventKind::LayerFault { fault } if fault.starts_with("SensorDropout") => {
                Some(fault.clone())
            }
            _ => None,
        });
        println!(
            "{name}: {} at {:.2} m, {:.1} s; {gap:?}; slip {:.3} mm",
            report.stop_reason,
            report.distance_m,
            report.sim_time_s,
            report.max_stance_slip_m * 1e3
        );
        assert!(
            gap.as_ref().is_some_and(|g| g.contains("ticks: 400")),
            "{name}: {gap:?}"
        );
        assert!(!report.fell, "{name}: fell");
        assert!(
            report.stop_reason.starts_with("no good robot state"),
            "{name}: {}",
            report.stop_reason
        );
        assert!(
            report.max_stance_slip_m <= 1e-3,
            "{name}: slip {} mm",
            report.max_stance_slip_m * 1e3
        );
    }
}
