//! Tiles that sink (`[faults] sink_probability`, `sink_depth_m`): once the layer has judged
//! an exploration good and the foot swings to land, the tile drops. The landing finds the
//! ground lower than explored and the foothold is rejected, not trusted; the leg explores
//! again and stands only on ground explored after the drop.
#![cfg(feature = "sim")]

#[path = "common/mod.rs"]
mod common;

use common::robot;
use haptic_foothold::planning::RejectReason;
use haptic_foothold::sim::{FaultSettings, WalkDriver, WalkEventKind, WalkSettings};

fn sinking_walk(name: &str) {
    let (file, model) = robot(name);
    let settings = WalkSettings {
        length_m: 1.0,
        faults: FaultSettings {
            seed: 0,
            sink_probability: 1.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut d = WalkDriver::new(&model, &file.gait, &settings).unwrap();
    let mut sink = None;
    let mut stood_after = false;
    while !stood_after && d.world().time() < 60.0 {
        assert!(d.tick(&mut |_| {}, None).unwrap(), "{name}: the walk ended");
        let r = d.report();
        if sink.is_none() {
            sink = r.events.iter().find_map(|e| match e.kind {
                WalkEventKind::TileSank { tile, depth_m } => {
                    Some((e.time_s, e.leg.unwrap(), tile, depth_m))
                }
                _ => None,
            });
        }
        if let Some((t, leg, _, _)) = sink {
            stood_after = r
                .footholds
                .iter()
                .any(|f| f.leg == leg && f.time_s > t && f.is_stance());
        }
    }
    let (t, leg, tile, depth) = sink.unwrap_or_else(|| panic!("{name}: nothing sank"));
    assert_eq!(depth, 0.03);
    let r = d.finish();
    let after: Vec<_> = r
        .footholds
        .iter()
        .filter(|f| f.leg == leg && f.time_s > t)
        .collect();
    let first = after.first().unwrap();
    println!(
        "{name}: tile {} sank at {t:.2} s under {}; next decision {:?} {:?}, then {:?}",
        tile.0,
        leg.short_name(),
        first.decision,
        first.reason,
        after.iter().skip(1).map(|f| f.decision).collect::<Vec<_>>()
    );
    // The landing on the sunk tile is rejected: the ground is not where it was explored.
    assert!(
        matches!(
            first.reason,
            Some(
                RejectReason::LandedOffPlane { .. }
                    | RejectReason::NoContact
                    | RejectReason::SlidUnderLoad { .. }
            )
        ),
        "{name}: {:?} {:?}",
        first.decision,
        first.reason
    );
    if let Some(RejectReason::LandedOffPlane { offset_m }) = first.reason {
        assert!(
            (offset_m + depth).abs() < 0.01,
            "{name}: offset {offset_m} m"
        );
    }
    // The foothold it stands on next was explored after the drop.
    let stood = after.iter().find(|f| f.is_stance()).unwrap();
    assert!(
        stood.touches > 0 && stood.slides > 0,
        "{name}: stood on {:?}",
        stood.decision
    );
    assert!(
        !r.fell && r.max_stance_slip_m <= 1e-3,
        "{name}: slip {} m",
        r.max_stance_slip_m
    );
    // The sunk tile is reported once.
    let sank = r
        .events
        .iter()
        .filter(|e| matches!(e.kind, WalkEventKind::TileSank { tile: x, .. } if x == tile))
        .count();
    assert_eq!(sank, 1);
}

#[test]
fn a_sunk_tile_is_found_on_landing_and_explored_again_crate_robot() {
    sinking_walk("quadruped.toml");
}

#[test]
fn a_sunk_tile_is_found_on_landing_and_explored_again_compact_robot() {
    sinking_walk("compact.toml");
}

#[test]
fn bad_sink_settings_are_refused() {
    common::assert_faults_refused(vec![
        FaultSettings {
            sink_probability: 1.5,
            ..Default::default()
        },
        FaultSettings {
            sink_probability: f64::NAN,
            ..Default::default()
        },
        FaultSettings {
            sink_depth_m: 0.0,
            ..Default::default()
        },
        FaultSettings {
            sink_depth_m: 2.0,
            ..Default::default()
        },
    ]);
}
