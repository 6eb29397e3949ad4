//! A weak leg (`[faults] weak_leg`, `weak_leg_factor`): its actuators give only a share of
//! the model's torque limits and the layer is not told. It finds out from the robot
//! state's applied torques: the limit is reported (`Fault::ActuatorLimited`), the
//! controller clips the leg's joints to it and caps the leg's stance force, and the walk
//! goes on or stops with a reason. Nothing falls.
#![cfg(feature = "sim")]

#[path = "common/mod.rs"]
mod common;

use common::robot;
use haptic_foothold::locomotion::{Event, Fault};
use haptic_foothold::sim::{FaultSettings, SimError, WalkDriver, WalkEventKind, WalkSettings};
use haptic_foothold::wbc::Leg;

fn weak_walk(name: &str, factor: f64) {
    let (file, model) = robot(name);
    let settings = WalkSettings {
        length_m: 1.0,
        faults: FaultSettings {
            weak_leg: Some("LF".into()),
            weak_leg_factor: factor,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut d = WalkDriver::new(&model, &file.gait, &settings).unwrap();
    let model_lim = model.effort_limits();
    let mut shown = [f64::INFINITY; 3];
    let mut reported_at = None;
    while d.world().time() < 60.0 {
        let going = d.tick(&mut |_| {}, None).unwrap();
        let out = d.crawl().last_output();
        for e in &out.events {
            if let Event::Fault(Fault::ActuatorLimited {
                leg,
                limit_nm,
                model_limit_nm,
                ..
            }) = e
            {
                assert_eq!(
                    *leg,
                    Leg::LeftFront,
                    "{name}: only the weak leg falls short"
                );
                for k in 0..3 {
                    assert_eq!(model_limit_nm[k], model_lim[k]);
                    if limit_nm[k].is_finite() {
                        // What the actuator gave: the weak limit.
                        let expected = factor * model_lim[k];
                        assert!(
                            (limit_nm[k] - expected).abs() < 1e-9 * expected,
                            "{name}: {limit_nm:?}"
                        );
                    }
                }
                shown = *limit_nm;
                reported_at.get_or_insert(d.world().time());
            }
        }
        // From the report on, the commands keep within what the leg showed it gives.
        for (k, limit) in shown.iter().enumerate() {
            assert!(
                out.tau[k].abs() <= limit + 1e-9,
                "{name}: joint {k} commanded {} N·m",
                out.tau[k]
            );
        }
        if !going || reported_at.is_some_and(|t| d.world().time() > t + 5.0) {
            break;
        }
    }
    let t = reported_at.unwrap_or_else(|| panic!("{name}: no saturation reported"));
    let r = d.finish();
    println!(
        "{name}: weak LF at {factor} reported at {t:.2} s, then {} at {:.2} m, slip {:.3} mm",
        r.stop_reason,
        r.distance_m,
        1e3 * r.max_stance_slip_m
    );
    assert!(!r.fell, "{name}: fell");
    assert!(
        r.events
            .iter()
            .any(|e| matches!(e.kind, WalkEventKind::WeakLeg { factor: f } if f == factor)),
        "{name}: the fault is not in the events"
    );
}

#[test]
fn a_weak_leg_is_found_reported_and_kept_within_its_limits_crate_robot() {
    weak_walk("quadruped.toml", 0.3);
}

#[test]
fn a_weak_leg_is_found_reported_and_kept_within_its_limits_compact_robot() {
    weak_walk("compact.toml", 0.3);
}

#[test]
fn bad_weak_leg_settings_are_refused() {
    let s = WalkSettings {
        faults: FaultSettings {
            weak_leg: Some("LX".into()),
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(matches!(
        s.validate(),
        Err(SimError::UnknownName {
            what: "faults.weak_leg",
            ..
        })
    ));
    for factor in [0.0, 1.5, f64::NAN] {
        let s = WalkSettings {
            faults: FaultSettings {
                weak_leg: Some("RH".into()),
                weak_leg_factor: factor,
                ..Default::default()
            },
            ..Default::default()
        };
        assert!(s.validate().is_err(), "{factor}");
    }
    let ok: WalkSettings =
        toml::from_str("[faults]\nweak_leg = \"RH\"\nweak_leg_factor = 0.7\n").unwrap();
    assert_eq!(ok.faults.weak_leg().unwrap(), Some(Leg::RightHind));
}
