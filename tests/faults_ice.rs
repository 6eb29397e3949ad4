//! The ice fault of the wedge walk (`[faults] ice_tiles`): tiles on the walking line get
//! mu = 0.1 and the layer, not told, must find them slippery. On a 1 m walk: the iced
//! tiles are reported as faults, a foothold on one is explored and decided, and no stance
//! foot stands on an iced tile with a coefficient above 0.11 (the fault campaign's bar).
#![cfg(feature = "sim")]

use haptic_foothold::locomotion::RobotFile;
use haptic_foothold::sim::faults::ICE_MU;
use haptic_foothold::sim::{
    FaultSettings, SimError, WalkEventKind, WalkReport, WalkSettings, walk,
};

fn robot(name: &str) -> RobotFile {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets")
        .join(name);
    RobotFile::load(path).unwrap()
}

fn iced_walk(robot: &RobotFile, ice_tiles: usize, seed: u64) -> WalkReport {
    let model = robot.model().unwrap();
    let settings = WalkSettings {
        length_m: 1.0,
        faults: FaultSettings {
            seed,
            ice_tiles,
            ..Default::default()
        },
        ..Default::default()
    };
    walk(&model, &robot.gait, &settings, &mut |_| {}).unwrap()
}

/// The walk's reaction to its iced tiles: each reported once, at least one foothold on one
/// explored and decided (else the walk never met the fault), every stance foothold there
/// at mu <= 0.11, no fall.
fn check_reaction(report: &WalkReport, ice_tiles: usize) {
    println!(
        "{}: distance {:.2} m, {:.1} s, {} footholds, max stance slip {:.3} mm",
        report.stop_reason,
        report.distance_m,
        report.sim_time_s,
        report.footholds.len(),
        report.max_stance_slip_m * 1e3
    );
    let iced: Vec<_> = report
        .events
        .iter()
        .filter_map(|e| match e.kind {
            WalkEventKind::IceTile { tile, mu, .. } => Some((tile, mu)),
            _ => None,
        })
        .collect();
    assert_eq!(iced.len(), ice_tiles, "{:?}", report.events);
    for (i, (tile, mu)) in iced.iter().enumerate() {
        assert_eq!(*mu, ICE_MU);
        assert!(iced[..i].iter().all(|(t, _)| t != tile), "{tile:?} twice");
    }
    let mut met = 0;
    for e in &report.events {
        if let WalkEventKind::FootholdOnFaultedTile {
            tile,
            decision,
            mu_est,
            mu_true,
            ..
        } = &e.kind
        {
            met += 1;
            assert!(e.leg.is_some());
            assert!(iced.iter().any(|(t, _)| t == tile), "{tile:?} not iced");
            assert!((mu_true - ICE_MU).abs() < 1e-12, "mu* {mu_true}");
            if decision.is_stance() {
                assert!(
                    *mu_est <= 0.11,
                    "a stance foothold on ice with mu {mu_est}: {e:?}"
                );
            }
        }
    }
    assert!(met > 0, "no foothold on an iced tile: {:?}", report.events);
    // The same from the foothold records' ground truth, for every stance foothold.
    for f in report.footholds.iter().filter(|f| f.is_stance()) {
        if f.mu_true == ICE_MU {
            assert!(f.mu_est <= 0.11, "{f:?}");
        }
    }
    assert!(!report.fell, "the robot fell: {}", report.stop_reason);
}

#[test]
fn iced_tiles_are_found_slippery_on_the_crates_robot() {
    check_reaction(&iced_walk(&robot("quadruped.toml"), 2, 0), 2);
}

#[test]
fn an_iced_tile_is_found_slippery_on_the_compact_robot() {
    check_reaction(&iced_walk(&robot("compact.toml"), 1, 3), 1);
}

#[test]
fn more_ice_than_the_walking_line_has_is_refused() {
    let robot = robot("quadruped.toml");
    let model = robot.model().unwrap();
    let settings = WalkSettings {
        length_m: 1.0,
        faults: FaultSettings {
            seed: 0,
            ice_tiles: 50,
            ..Default::default()
        },
        ..Default::default()
    };
    let err = walk(&model, &robot.gait, &settings, &mut |_| {}).unwrap_err();
    assert!(
        matches!(err, SimError::OutOfRange { what, .. } if what.starts_with("faults.ice_tiles")),
        "{err}"
    );
    let settings = WalkSettings {
        faults: FaultSettings {
            seed: 0,
            ice_tiles: 1001,
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(matches!(
        settings.validate(),
        Err(SimError::OutOfRange {
            what: "faults.ice_tiles",
            ..
        })
    ));
    // A key that is not a fault is refused, not ignored.
    let e = toml::from_str::<WalkSettings>("[faults]\npush_fraction = 0.15\n");
    assert!(e.is_err());
    let ok = toml::from_str::<WalkSettings>("[faults]\nseed = 4\nice_tiles = 2\n").unwrap();
    assert_eq!(
        ok.faults,
        FaultSettings {
            seed: 4,
            ice_tiles: 2,
            ..Default::default()
        }
    );
    assert_eq!(WalkSettings::default().faults, FaultSettings::default());
    assert!(!FaultSettings::default().any());
}
