//! The momentum matrices of a leg (`RobotModel::leg_momentum`), which the controller's
//! swing-reaction feed-forward uses, against independent quantities of the same model:
//! the linear matrix is the derivative of the leg's mass-weighted centre of mass, the
//! mass matrix is `leg_mass_matrix`, and the angular momentum about the hip axis is the
//! hip's generalised momentum `(M q̇)₀`. On both robots in `assets/` and every leg. With
//! feature `sim`: the compact robot's hind leg swung on three feet rocks the trunk a tenth
//! as much with the feed-forward as without, and a swaying stance with its legs' inertia in
//! the torques (`stance_inertia_feedforward`) produces the commanded foot forces.

#![allow(non_snake_case)]

use haptic_foothold::locomotion::RobotFile;
use haptic_foothold::wbc::{Leg, RobotData, RobotModel};
use nalgebra::{SVector, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn robots() -> Vec<RobotModel> {
    ["quadruped.toml", "compact.toml"]
        .iter()
        .map(|f| {
            let path = format!("{}/assets/{f}", env!("CARGO_MANIFEST_DIR"));
            RobotFile::load(&path).unwrap().model().unwrap()
        })
        .collect()
}

/// The kinematics at joint angles `q` with the base at the origin, level.
fn at_origin(model: &RobotModel, q: &SVector<f64, 12>) -> RobotData {
    let mut data = model.make_data();
    model
        .update(&mut data, &Vector3::zeros(), &UnitQuaternion::identity(), q)
        .unwrap();
    data
}

fn com_times_mass(model: &RobotModel, q: &SVector<f64, 12>) -> Vector3<f64> {
    *at_origin(model, q).com() * model.total_mass()
}

#[test]
fn leg_momentum_matches_the_com_derivative_the_mass_matrix_and_the_hip_momentum() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for model in robots() {
        for leg in Leg::ALL {
            for _ in 0..5 {
                let li = leg.index();
                let mut q = SVector::<f64, 12>::zeros();
                let q_leg = Vector3::new(
                    rng.random_range(-0.3..0.3),
                    rng.random_range(0.2..1.0),
                    rng.random_range(-1.8..-0.8),
                );
                q.fixed_rows_mut::<3>(3 * li).copy_from(&q_leg);
                let m = model.leg_momentum(leg, &q_leg);
                // Linear: d(m c)/dq by central differences of the whole robot's COM (the
                // other bodies do not move with this leg's joints).
                let h = 1e-6;
                for j in 0..3 {
                    let (mut qp, mut qm) = (q, q);
                    qp[3 * li + j] += h;
                    qm[3 * li + j] -= h;
                    let d = (com_times_mass(&model, &qp) - com_times_mass(&model, &qm)) / (2.0 * h);
                    let err = (d - m.linear.column(j)).norm();
                    assert!(err < 1e-6, "{leg:?} joint {j}: linear column off by {err}");
                }
                let M = model.leg_mass_matrix(leg, &q_leg);
                assert!((M - m.mass_matrix).norm() < 1e-12 * (1.0 + M.norm()));
                // Angular: about the hip joint's origin, along its axis, the leg's angular
                // momentum is the hip's generalised momentum.
                let data = at_origin(&model, &q);
                let X0 = data.joint_pose(leg, 0).unwrap();
                let o0 = X0.translation.vector;
                let a0 = X0.rotation * model.leg(leg).joints[0].axis_J.into_inner();
                for _ in 0..3 {
                    let qd = Vector3::new(
                        rng.random_range(-5.0..5.0),
                        rng.random_range(-5.0..5.0),
                        rng.random_range(-5.0..5.0),
                    );
                    let l_o0 = m.angular * qd - o0.cross(&(m.linear * qd));
                    let p0 = (m.mass_matrix * qd)[0];
                    let err = (a0.dot(&l_o0) - p0).abs();
                    assert!(
                        err < 1e-9 * (1.0 + p0.abs()),
                        "{leg:?}: hip momentum {p0} against {}",
                        a0.dot(&l_o0)
                    );
                }
            }
        }
    }
}

/// The compact robot, the default walk settings resolved for it, and the walk's world
/// (the robot standing on the flat start area).
#[cfg(feature = "sim")]
fn compact_on_walk_start() -> (
    RobotModel,
    haptic_foothold::sim::WalkSettings,
    haptic_foothold::locomotion::ResolvedSettings,
    haptic_foothold::sim::SimWorld,
) {
    use haptic_foothold::sim::{WalkSettings, walk_world};
    let path = format!("{}/assets/compact.toml", env!("CARGO_MANIFEST_DIR"));
    let file = RobotFile::load(&path).unwrap();
    let model = file.model().unwrap();
    let settings = WalkSettings::default();
    let resolved = settings.resolve(&model, &file.gait).unwrap();
    let world = walk_world(&model, &settings, &resolved).unwrap();
    (model, settings, resolved, world)
}

/// A hind leg of the compact robot swung back and forth in the air at the gait's stride and
/// swing speed while the other three stand (flat start area of a walk's world, trunk
/// shifted over the stance triangle first). Returns the largest trunk angular rate, rad/s,
/// and the smallest true normal force of a stance foot, N, during the swing.
#[cfg(feature = "sim")]
fn rocking(feedforward: bool) -> (f64, f64) {
    use haptic_foothold::FrictionCone;
    use haptic_foothold::wbc::{
        Controller, ControllerInput, LegCommand, SwingCommand, TrunkTarget,
    };

    let (model, settings, resolved, mut world) = compact_on_walk_start();
    let mut cs = resolved.controller.clone();
    cs.swing_reaction_feedforward = feedforward;
    let mut controller = Controller::new(model.clone(), cs).unwrap();
    let cone = FrictionCone::exact(Vector3::z(), settings.terrain.start_mu).unwrap();
    let swing_leg = Leg::LeftHind;
    let feet = world.ground_truth().feet.map(|f| f.p_WF);
    let start = world.ground_truth().state;
    let stance: Vec<Leg> = Leg::ALL.into_iter().filter(|l| *l != swing_leg).collect();
    let centroid = stance.iter().map(|l| feet[l.index()]).sum::<Vector3<f64>>() / 3.0;
    let mut trunk = TrunkTarget::hold(start.p_WB, start.R_WB);
    let mut legs = [LegCommand::Stance(cone); 4];
    let g = &resolved.gait;
    let omega = 2.0 * g.swing_speed_mps / g.stride_m;
    let p0 = feet[swing_leg.index()];
    let (mut max_w, mut min_fn) = (0.0_f64, f64::INFINITY);
    let dt = world.settings().physics.control_period_s;
    let t_end = 4.0;
    let mut t = 0.0_f64;
    while t < t_end {
        // 1.5 s: shift the trunk over the stance triangle; 0.3 s: lift; then swing.
        let s = (t / 1.5).min(1.0);
        let xy = start.p_WB + (centroid - start.p_WB) * s;
        trunk.p_WB = Vector3::new(xy.x, xy.y, start.p_WB.z);
        if t >= 1.5 {
            let lift = ((t - 1.5) / 0.3).min(1.0) * g.swing_clearance_m;
            let ts = (t - 1.8).max(0.0);
            let x = 0.5 * g.stride_m * (omega * ts).sin();
            let vx = 0.5 * g.stride_m * omega * (omega * ts).cos() * f64::from(t >= 1.8);
            legs[swing_leg.index()] = LegCommand::Swing(SwingCommand::impedance(
                p0 + Vector3::new(x, 0.0, lift),
                Vector3::new(vx, 0.0, 0.0),
                g.swing_stiffness_npm,
                g.swing_damping_nspm,
            ));
        }
        let state = world.sense();
        let out = controller
            .step(&ControllerInput { state, trunk, legs })
            .unwrap();
        world.apply(&out.tau).unwrap();
        world.step_control_period().unwrap();
        t += dt;
        if t > 1.8 {
            let truth = world.ground_truth();
            max_w = max_w.max(truth.state.w_WB.norm());
            for l in &stance {
                min_fn = min_fn.min(truth.feet[l.index()].normal_force());
            }
        }
    }
    assert!(!world.record().fell);
    (max_w, min_fn)
}

#[cfg(feature = "sim")]
#[test]
fn the_swing_reaction_feedforward_keeps_the_trunk_still_and_the_stance_loaded() {
    let (w_off, fn_off) = rocking(false);
    let (w_on, fn_on) = rocking(true);
    println!("without: trunk rate {w_off:.3} rad/s, lightest stance foot {fn_off:.1} N");
    println!("with:    trunk rate {w_on:.3} rad/s, lightest stance foot {fn_on:.1} N");
    // Measured: 0.32 rad/s without, 0.028 with (0.09x). A quarter leaves room for another
    // machine's float order while still requiring that most of the reaction is gone.
    assert!(w_on < 0.25 * w_off, "{w_on} against {w_off}");
    assert!(fn_on > fn_off, "{fn_on} against {fn_off}");
}

/// The robot of `file` (in `assets/`) standing on four feet on flat ground (mu 1, no
/// sensor noise), its trunk swayed by `(a sin(2π 1.5 t), a (cos(2π 1.1 t) - 1), 0)` with
/// `a` = 3 cm: a peak acceleration of 2.7 m/s², above the gait's centre-of-mass shift
/// (about 1.7 m/s² for 10 cm in 0.6 s). Returns the RMS and the largest norm of the
/// difference between a foot's true contact force and the force the SOCP commanded, N,
/// over every foot and tick after the first second of 6 s.
#[cfg(feature = "sim")]
fn swaying(file: &str, feedforward: bool) -> (f64, f64) {
    use haptic_foothold::FrictionCone;
    use haptic_foothold::sim::{
        SensorNoiseSettings, SimSettings, SimWorld, SlopeSettings, StandingSettings,
        TerrainSettings, WalkSettings,
    };
    use haptic_foothold::wbc::{Controller, ControllerInput, LegCommand, TrunkTarget};

    let path = format!("{}/assets/{file}", env!("CARGO_MANIFEST_DIR"));
    let robot = RobotFile::load(&path).unwrap();
    let model = robot.model().unwrap();
    let resolved = WalkSettings::default()
        .resolve(&model, &robot.gait)
        .unwrap();
    let settings = SimSettings {
        terrain: TerrainSettings::Slope(SlopeSettings {
            inclination_rad: 0.0,
            direction_rad: 0.0,
            mu: 1.0,
        }),
        sensors: SensorNoiseSettings {
            enabled: false,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut world = SimWorld::new(&model, settings).unwrap();
    let standing = StandingSettings {
        base_height_m: resolved.gait.standing_base_height_m,
        q_nominal: resolved.gait.standing_q,
        ..Default::default()
    };
    let start = world.stand(&standing).unwrap();
    let mut settings = resolved.controller.clone();
    settings.stance_inertia_feedforward = feedforward;
    let mut controller = Controller::new(model.clone(), settings).unwrap();
    let legs = [LegCommand::Stance(FrictionCone::exact(Vector3::z(), 1.0).unwrap()); 4];
    let mut trunk = TrunkTarget::hold(start.p_WB, start.R_WB);
    let (a, tau) = (0.03, 2.0 * std::f64::consts::PI);
    let (mut sum2, mut n, mut worst) = (0.0, 0usize, 0.0_f64);
    while world.time() < 6.0 {
        let t = world.time();
        trunk.p_WB = start.p_WB
            + Vector3::new(
                a * (tau * 1.5 * t).sin(),
                a * ((tau * 1.1 * t).cos() - 1.0),
                0.0,
            );
        let state = world.sense();
        let out = controller
            .step(&ControllerInput { state, trunk, legs })
            .unwrap()
            .clone();
        world.apply(&out.tau).unwrap();
        world.step_control_period().unwrap();
        if let (Some(f), true) = (out.forces, t >= 1.0) {
            let truth = world.ground_truth();
            for leg in Leg::ALL {
                let e = (truth.feet[leg.index()].f_W - f.force(leg)).norm();
                sum2 += e * e;
                n += 1;
                worst = worst.max(e);
            }
        }
    }
    assert!(!world.record().fell);
    assert!(n > 0);
    ((sum2 / n as f64).sqrt(), worst)
}

/// With each stance leg's own inertia in its torques
/// (`ControllerSettings::stance_inertia_feedforward`), the feet push with the forces the
/// SOCP commands while the trunk accelerates; without it, the legs' inertia takes its
/// share of the trunk's acceleration from the feet. Measured (this test, both robots):
/// the crate's robot RMS 0.82 N and largest 1.30 N without, 0.18 N and 0.35 N with; the
/// compact robot 0.33 N and 0.62 N without, 0.12 N and 0.26 N with. With it the error
/// stays well inside the cones' 1.5 N room for tracking error (`DEFAULT_FORCE_ERROR_N`).
/// (Before a loaded foot's force-error room was raised in a second solve, the largest
/// errors were 5.2 and 7.6 N without and 1.9 N with on the compact robot: ticks where the
/// SOCP left a foot at its cone's edge with no room.)
#[cfg(feature = "sim")]
#[test]
fn the_stance_inertia_feedforward_makes_the_feet_push_as_commanded() {
    for file in ["quadruped.toml", "compact.toml"] {
        let (rms_off, max_off) = swaying(file, false);
        let (rms_on, max_on) = swaying(file, true);
        println!(
            "{file}: |true - commanded| foot force RMS {rms_off:.3} N, largest {max_off:.2} N \
             without; {rms_on:.3} N, {max_on:.2} N with"
        );
        assert!(rms_on < 0.5 * rms_off, "{file}: {rms_on} against {rms_off}");
        assert!(max_on < 0.5 * max_off, "{file}: {max_on} against {max_off}");
        assert!(rms_on < 0.25, "{file}: {rms_on}");
        assert!(
            max_on < 0.5 * haptic_foothold::wbc::DEFAULT_FORCE_ERROR_N,
            "{file}: {max_on}"
        );
    }
}

/// The compact robot on three feet (left hind lifted) on the flat start area of a walk's
/// world, its centre of mass the gait's margin inside the edge opposite the diagonal
/// foot (right front), so that foot carries a small share of the weight, as on a
/// crawl's marginal stance. The lifted foot's target jumps 5 cm up and back every
/// 0.25 s (a probe's retracts between touches), with the swing's stiffness and damping;
/// with `capped`, its vertical impedance force is bounded by
/// [`haptic_foothold::locomotion::ProbeDriver::swing_force_cap`] as the crawl bounds it.
/// Returns the smallest commanded and true normal force of the diagonal foot after the
/// first jump, N, the force floor of its cone ([`haptic_foothold::wbc::apex_offset`]),
/// N, and the swing foot's vertical travel, m.
#[cfg(feature = "sim")]
fn retracting(capped: bool) -> (f64, f64, f64, f64) {
    use haptic_foothold::FrictionCone;
    use haptic_foothold::locomotion::ProbeDriver;
    use haptic_foothold::wbc::{Controller, LegCommand, SwingCommand, TrunkTarget, apex_offset};
    use nalgebra::Vector2;

    let (model, settings, resolved, mut world) = compact_on_walk_start();
    let cs = resolved.controller.clone();
    let mut controller = Controller::new(model.clone(), cs.clone()).unwrap();
    let mut probe = ProbeDriver::new(
        Leg::LeftHind,
        model.total_mass(),
        resolved.explorer,
        resolved.probe.clone(),
        cs.stance.clone(),
    )
    .unwrap();
    let mu = settings.terrain.start_mu;
    let cone = FrictionCone::exact(Vector3::z(), mu).unwrap();
    let (swing_leg, diagonal) = (Leg::LeftHind, Leg::RightFront);
    let feet = world.ground_truth().feet.map(|f| f.p_WF);
    let start = world.ground_truth().state;
    // The edge opposite the diagonal foot (left front to right hind), and the point the
    // gait's margin inside it, toward the diagonal foot.
    let (a, b) = (
        feet[Leg::LeftFront.index()].xy(),
        feet[Leg::RightHind.index()].xy(),
    );
    let d = feet[diagonal.index()].xy();
    let mid = (a + b) / 2.0;
    let along = (b - a).normalize();
    let inward = {
        let n = Vector2::new(-along.y, along.x);
        if n.dot(&(d - mid)) > 0.0 { n } else { -n }
    };
    // The crawl's placement: the gait's margin plus the room for each support foot's
    // force floor ([`haptic_foothold::planning::force_floor_margin`]).
    let s = &cs.stance;
    let narrowed = (mu.atan() - s.friction_margin_rad).tan();
    let floor = apex_offset(
        s.friction_model,
        narrowed,
        s.force_error_n,
        s.max_normal_force_n,
    );
    let weight = model.total_mass() * haptic_foothold::wbc::model::STANDARD_GRAVITY;
    let tri = [a, b, d];
    let room = haptic_foothold::planning::force_floor_margin(&tri, [floor; 3], weight);
    let com_xy = mid + inward * (resolved.gait.com_margin_m + room);
    let com0 = {
        let mut data = model.make_data();
        model
            .update(&mut data, &start.p_WB, &start.R_WB, &start.q)
            .unwrap();
        *data.com()
    };
    let mut trunk = TrunkTarget::hold(start.p_WB, start.R_WB);
    let mut legs = [LegCommand::Stance(cone); 4];
    let g = &resolved.gait;
    let p0 = feet[swing_leg.index()];
    let dt = world.settings().physics.control_period_s;
    let (mut min_cmd, mut min_true) = (f64::INFINITY, f64::INFINITY);
    let (mut z_lo, mut z_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut cap = None;
    let mut t = 0.0_f64;
    while t < 4.5 {
        // 1.5 s: shift the trunk; 0.3 s: lift; then the target jumps.
        let s = (t / 1.5).min(1.0);
        let shift = (com_xy - com0.xy()) * s;
        trunk.p_WB = Vector3::new(start.p_WB.x + shift.x, start.p_WB.y + shift.y, start.p_WB.z);
        let state = world.sense();
        controller.prepare(&state).unwrap();
        if t >= 1.5 {
            let lift = ((t - 1.5) / 0.3).min(1.0) * g.swing_clearance_m;
            let up = t >= 2.0 && ((t - 2.0) / 0.25).floor() as i64 % 2 == 0;
            let target = p0 + Vector3::z() * (lift + if up { 0.05 } else { 0.0 });
            let mut sc = SwingCommand::impedance(
                target,
                Vector3::zeros(),
                g.swing_stiffness_npm,
                g.swing_damping_nspm,
            );
            if capped {
                if cap.is_none() {
                    legs[swing_leg.index()] = LegCommand::Swing(sc);
                    cap = probe.swing_force_cap(
                        &model,
                        controller.data(),
                        &legs,
                        swing_leg,
                        cs.max_swing_impedance_force_n,
                    );
                    assert!(cap.is_some(), "the stance holds the robot");
                }
                sc = sc.with_vertical_limits(cap.unwrap());
            }
            legs[swing_leg.index()] = LegCommand::Swing(sc);
        }
        let out = controller.command(&trunk, &legs).unwrap().clone();
        world.apply(&out.tau).unwrap();
        world.step_control_period().unwrap();
        t += dt;
        if t > 2.0 {
            let truth = world.ground_truth();
            if let Some(f) = &out.forces {
                min_cmd = min_cmd.min(f.f_W[diagonal.index()].z);
            }
            min_true = min_true.min(truth.feet[diagonal.index()].normal_force());
            let z = truth.feet[swing_leg.index()].p_WF.z;
            z_lo = z_lo.min(z);
            z_hi = z_hi.max(z);
        }
    }
    assert!(!world.record().fell);
    (min_cmd, min_true, floor, z_hi - z_lo)
}

#[cfg(feature = "sim")]
#[test]
fn a_lifted_foot_bounded_by_the_stance_keeps_the_diagonal_foot_above_its_force_floor() {
    let (cmd_free, true_free, floor, travel_free) = retracting(false);
    let (cmd_cap, true_cap, _, travel_cap) = retracting(true);
    println!(
        "unbounded: diagonal foot commanded >= {cmd_free:.2} N, true >= {true_free:.2} N, swing travel {:.1} mm",
        travel_free * 1e3
    );
    println!(
        "bounded:   diagonal foot commanded >= {cmd_cap:.2} N, true >= {true_cap:.2} N, swing travel {:.1} mm; floor {floor:.2} N",
        travel_cap * 1e3
    );
    // The case the bound is for: without it the retracts take the foot below its floor.
    assert!(cmd_free < floor, "{cmd_free} against the floor {floor}");
    assert!(cmd_cap >= floor, "{cmd_cap} against the floor {floor}");
    // The bounded foot still moves most of its 5 cm.
    assert!(travel_cap > 0.03, "{travel_cap}");
}

/// In a walk (both robots, default field, seed 0) the crawl bounds each lifted leg from
/// its stance: over the first 40 s, every tick with one leg lifted carries its
/// `vertical_limits`, within the controller's own limit; with the centre of mass where
/// the crawl puts it the compact robot's lift bound is below that limit (the stance, not
/// the controller, decides it).
#[cfg(feature = "sim")]
#[test]
fn the_crawl_bounds_every_lifted_leg_from_its_stance() {
    use haptic_foothold::sim::{WalkDriver, WalkSettings};
    use haptic_foothold::wbc::LegCommand;
    for (name, binds) in [("quadruped.toml", false), ("compact.toml", true)] {
        let path = format!("{}/assets/{name}", env!("CARGO_MANIFEST_DIR"));
        let file = RobotFile::load(&path).unwrap();
        let model = file.model().unwrap();
        let settings = WalkSettings::default();
        let mut d = WalkDriver::new(&model, &file.gait, &settings).unwrap();
        let max = settings
            .resolve(&model, &file.gait)
            .unwrap()
            .controller
            .max_swing_impedance_force_n;
        let (mut lifted_ticks, mut lowest_lift) = (0, f64::INFINITY);
        while d.tick(&mut |_| {}, None).unwrap() && d.world().time() < 40.0 {
            let out = d.crawl().last_output();
            let swings: Vec<_> = out
                .legs
                .iter()
                .filter_map(|l| match l {
                    LegCommand::Swing(sc) => Some(*sc),
                    LegCommand::Stance(_) => None,
                })
                .collect();
            if let [sc] = swings[..] {
                lifted_ticks += 1;
                let Some(l) = sc.vertical_limits else {
                    panic!(
                        "{name}: a lifted leg without bounds at {} s",
                        d.world().time()
                    );
                };
                assert!(
                    (0.0..=max).contains(&l.lift_n) && (0.0..=max).contains(&l.press_n),
                    "{name}: {l:?} against {max}"
                );
                lowest_lift = lowest_lift.min(l.lift_n);
            }
        }
        println!(
            "{name}: {lifted_ticks} ticks lifted, lowest lift bound {lowest_lift:.2} N of {max:.2} N"
        );
        assert!(lifted_ticks > 1000, "{name}: {lifted_ticks}");
        if binds {
            assert!(lowest_lift < max, "{name}: {lowest_lift} against {max}");
        }
    }
}
