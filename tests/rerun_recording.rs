//! A short wedge walk recorded for the rerun viewer (feature `rerun`), read back with
//! rerun's own decoder: the entities are there, every decided foothold has one estimated and
//! one true cone, every touch one point, stance feet carry force arrows. Bad paths fail
//! before anything runs.
#![cfg(feature = "rerun")]

use std::path::{Path, PathBuf};

use haptic_foothold::locomotion::RobotFile;
use haptic_foothold::sim::recording::{
    RecordingError, RerunRecorder, read_recording, support_margin,
};
use haptic_foothold::sim::{
    ProbeSite, Terrain, TerrainSettings, TrialSettings, WalkSettings,
    run_exploration_trial_observed, walk_observed,
};
use haptic_foothold::wbc::RobotModel;
use nalgebra::Vector2;

fn quadruped_model() -> RobotModel {
    RobotFile::load(RobotFile::quadruped_default_path())
        .unwrap()
        .model()
        .unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hf_rerun_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The walk of the test: 0.5 m of the default field with the crate's robot, or, to check
/// longer walks by hand, `HF_RRD_TEST_LENGTH` (m), `HF_RRD_TEST_SEED` and
/// `HF_RRD_TEST_ROBOT` (a robot file).
#[test]
fn a_short_walk_writes_a_recording_that_reads_back() {
    let robot = RobotFile::load(
        std::env::var("HF_RRD_TEST_ROBOT")
            .map(PathBuf::from)
            .unwrap_or_else(|_| RobotFile::quadruped_default_path()),
    )
    .unwrap();
    let model = robot.model().unwrap();
    let mut settings = WalkSettings {
        length_m: std::env::var("HF_RRD_TEST_LENGTH").map_or(0.5, |v| v.parse().unwrap()),
        ..Default::default()
    };
    if let Ok(seed) = std::env::var("HF_RRD_TEST_SEED") {
        settings.terrain.seed = seed.parse().unwrap();
        settings.sensors.seed = settings.terrain.seed;
    }
    let path = scratch("walk.rrd");
    let mut recorder = RerunRecorder::create(&path, &model).unwrap();
    let report = walk_observed(
        &model,
        &robot.gait,
        &settings,
        &mut |_| {},
        Some(&mut recorder),
    )
    .unwrap();
    let summary = recorder.finish().unwrap();
    println!("{}: {:.2} m", report.stop_reason, report.distance_m);
    assert!(!report.fell, "{}", report.stop_reason);
    assert_eq!(summary.decisions, report.footholds.len());
    let explored: Vec<usize> = (0..report.footholds.len())
        .filter(|&k| report.footholds[k].touches > 0)
        .collect();
    assert!(
        explored.len() >= 3,
        "the walk explored {} footholds",
        explored.len()
    );

    let contents = read_recording(&path).unwrap();
    let paths = contents.entity_paths();
    for entity in [
        "world/terrain",
        "world/terrain/labels",
        "world/robot/trunk",
        "world/robot/legs",
        "world/robot/feet",
        "world/robot/com",
        "world/forces/commanded",
        "world/forces/contact",
        "plots/friction/median",
        "plots/friction/reported",
        "plots/slide_normal_force_cap_n",
        "plots/com_margin_mm",
        "plots/stance_slip_mm/LF",
        "log/footholds",
    ] {
        assert!(paths.contains(entity), "no entity {entity} in {paths:?}");
    }

    // The terrain: one mesh with the field's tiles, 4 faces of 4 vertices plus the top.
    let terrain = contents
        .latest("world/terrain", "Mesh3D:vertex_positions")
        .unwrap();
    assert_eq!(terrain.time_s, None, "the terrain is static");
    let tiles = Terrain::new(&TerrainSettings::RandomWedges(settings.terrain.clone()))
        .unwrap()
        .tiles()
        .len();
    assert_eq!(terrain.instances, 20 * tiles);
    assert_eq!(
        contents
            .latest("world/terrain/labels", "Points3D:labels")
            .unwrap()
            .instances,
        tiles
    );

    // One text line per decision, in order, naming the decision.
    assert_eq!(contents.text_log.len(), report.footholds.len());
    for (k, (line, f)) in contents.text_log.iter().zip(&report.footholds).enumerate() {
        assert!(
            line.starts_with(&format!("#{k:04} {}", f.leg.short_name())),
            "{line}"
        );
        assert!(line.contains(f.decision.name()), "{line}");
    }

    // Cones and touches per decided foothold.
    let mut used = 0;
    for (k, f) in report.footholds.iter().enumerate() {
        let prefix = format!("world/footholds/{k:04}");
        // An exploration's cone when it slid (planar, no failure), else the stood-on cone.
        let has_estimate = f.slides > 0 || (f.touches == 0 && f.mu_est > 0.0);
        let estimated = contents
            .rows_of(&format!("{prefix}/cone_estimated"), "LineStrips3D:strips")
            .len();
        assert_eq!(estimated, usize::from(has_estimate), "decision {k}: {f:?}");
        let truth = contents
            .rows_of(&format!("{prefix}/cone_true"), "LineStrips3D:strips")
            .len();
        assert_eq!(truth, usize::from(f.mu_true.is_finite()), "decision {k}");
        if f.touches > 0 {
            let touches = contents
                .latest(&format!("{prefix}/touches"), "Points3D:positions")
                .unwrap();
            assert_eq!(touches.instances, f.touches, "decision {k}");
        } else {
            assert!(!paths.contains(format!("{prefix}/touches").as_str()));
        }
        let slides = paths
            .iter()
            .filter(|p| p.starts_with(&format!("{prefix}/slides/")))
            .count();
        assert_eq!(slides, f.slides as usize, "decision {k}: slide paths");
        let u = contents
            .rows_of(&format!("{prefix}/cone_used"), "LineStrips3D:strips")
            .len();
        // One used cone per foothold stood on, logged on its first controlled tick (the
        // walk may end on the tick of its last landing).
        let last = k + 1 == report.footholds.len();
        if f.is_stance() && !last {
            assert_eq!(u, 1, "decision {k}: {f:?}");
        } else {
            assert!(u <= usize::from(f.is_stance()), "decision {k}: {f:?}");
        }
        used += u;
    }
    println!(
        "{} decisions, {} explored, {used} used cones, {} touches, {} slides, {} robot frames",
        report.footholds.len(),
        explored.len(),
        summary.touches,
        summary.slides,
        summary.robot_frames
    );
    // Slides: one friction point per slide.
    let slides: usize = report.footholds.iter().map(|f| f.slides as usize).sum();
    assert_eq!(summary.slides, slides);
    assert_eq!(
        contents
            .rows_of("plots/friction/median", "Scalars:scalars")
            .len(),
        slides
    );

    // Force arrows: every commanded-force frame has an arrow per stance foot (3 or 4).
    let arrows = contents.rows_of("world/forces/commanded", "Arrows3D:vectors");
    assert!(arrows.len() as f64 >= 0.9 * report.sim_time_s * 50.0);
    // (none in a frame whose controller held its last command)
    assert!(
        arrows
            .iter()
            .all(|r| (3..=4).contains(&r.instances) || (r.instances == 0 && report.held_ticks > 0))
    );
    assert!(arrows.iter().any(|r| r.instances == 3), "no probing stance");
    // The robot at 50 Hz of simulated time.
    let trunk = contents.rows_of("world/robot/trunk", "Boxes3D:half_sizes");
    assert_eq!(trunk.len(), summary.robot_frames);
    assert!((trunk.len() as f64 - report.sim_time_s * 50.0).abs() <= 2.0);
    std::fs::remove_file(&path).unwrap();
}

/// One exploration trial (paper_eval's unit) recorded: its one decision, `0000`, holds
/// every touch, every slide path, the estimated and the true cone, and no used cone.
#[test]
fn an_exploration_trial_is_recorded_as_one_foothold() {
    let model = quadruped_model();
    let path = scratch("trial.rrd");
    let mut recorder = RerunRecorder::create(&path, &model).unwrap();
    let site = ProbeSite {
        inclination_rad: 0.3,
        direction_rad: 1.0,
        mu: 0.6,
    };
    let r = run_exploration_trial_observed(
        &model,
        &site,
        &TrialSettings::default(),
        true,
        7,
        Some(&mut recorder),
    )
    .unwrap();
    let summary = recorder.finish().unwrap();
    assert!(
        r.estimate.failure.is_none() && r.estimate.slides > 0,
        "{r:?}"
    );
    assert_eq!(summary.decisions, 1);
    assert_eq!(summary.touches, r.estimate.touches);
    assert_eq!(summary.slides, r.estimate.slides as usize);
    let contents = read_recording(&path).unwrap();
    let paths = contents.entity_paths();
    let prefix = "world/footholds/0000";
    assert_eq!(
        contents
            .latest(&format!("{prefix}/touches"), "Points3D:positions")
            .unwrap()
            .instances,
        r.estimate.touches
    );
    let slides = paths
        .iter()
        .filter(|p| p.starts_with(&format!("{prefix}/slides/")))
        .count();
    assert_eq!(slides, r.estimate.slides as usize);
    for cone in ["cone_estimated", "cone_true"] {
        assert_eq!(
            contents
                .rows_of(&format!("{prefix}/{cone}"), "LineStrips3D:strips")
                .len(),
            1,
            "{cone}"
        );
    }
    assert!(!paths.contains(format!("{prefix}/cone_used").as_str()));
    assert!(paths.contains(format!("{prefix}/plane").as_str()));
    assert_eq!(contents.text_log.len(), 1);
    assert!(
        contents.text_log[0].starts_with("#0000 RF explored"),
        "{}",
        contents.text_log[0]
    );
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn bad_recording_paths_fail_before_anything_runs() {
    let model = quadruped_model();
    let missing = scratch("no_such_folder").join("walk.rrd");
    let folder = scratch("");
    let unwritable = Path::new("/proc/haptic_foothold_walk.rrd");
    let file = scratch("a_file");
    std::fs::write(&file, b"x").unwrap();
    let under_a_file = file.join("walk.rrd");
    for path in [
        missing.as_path(),
        folder.as_path(),
        unwritable,
        under_a_file.as_path(),
        Path::new(""),
    ] {
        match RerunRecorder::create(path, &model) {
            Err(RecordingError::BadPath { reason, .. }) => {
                assert!(!reason.is_empty());
                println!("{}: {reason}", path.display());
            }
            Err(other) => panic!("{}: {other}", path.display()),
            Ok(_) => panic!("{} was accepted", path.display()),
        }
    }
    assert!(!missing.exists());
    // Not a recording: a clear read error.
    let junk = scratch("junk.rrd");
    std::fs::write(&junk, b"not a recording").unwrap();
    assert!(matches!(
        read_recording(&junk),
        Err(RecordingError::Read { .. })
    ));
    assert!(matches!(
        read_recording(&missing),
        Err(RecordingError::Read { .. })
    ));
}

#[test]
fn the_com_margin_is_the_distance_inside_the_support_polygon() {
    let square = [
        Vector2::new(0.0, 0.0),
        Vector2::new(1.0, 0.0),
        Vector2::new(1.0, 1.0),
        Vector2::new(0.0, 1.0),
    ];
    let m = support_margin(&square, &Vector2::new(0.5, 0.25)).unwrap();
    assert!((m - 0.25).abs() < 1e-12);
    // Outside: negative, the distance to the nearest edge's line.
    let m = support_margin(&square, &Vector2::new(0.5, -0.1)).unwrap();
    assert!((m + 0.1).abs() < 1e-12);
    // A triangle in any order.
    let tri = [
        Vector2::new(0.0, 0.0),
        Vector2::new(0.0, 2.0),
        Vector2::new(2.0, 0.0),
    ];
    let m = support_margin(&tri, &Vector2::new(0.5, 0.5)).unwrap();
    assert!((m - 0.5).abs() < 1e-12);
    // Degenerate supports have no margin.
    assert!(support_margin(&square[..2], &Vector2::zeros()).is_none());
    let line = [
        Vector2::new(0.0, 0.0),
        Vector2::new(1.0, 0.0),
        Vector2::new(2.0, 0.0),
    ];
    assert!(support_margin(&line, &Vector2::zeros()).is_none());
}
