//! The momentum observer against the leg's own equation of motion, integrated here from
//! the model (`ṗ = τ − g + ∂T/∂q + τ_ext`, `p = M q̇`): it reads zero while a leg swings
//! hard after a far target with no external force (where the static residual reads the
//! drive torque as a ground force), converges to an applied foot force, and rejects bad
//! input with its state unchanged.

use haptic_foothold::locomotion::static_foot_force;
use haptic_foothold::wbc::{
    Leg, LegForceObserver, ObserverSettings, RobotData, RobotModel, RobotState,
};
use nalgebra::{SVector, UnitQuaternion, Vector3};

const DT: f64 = 0.0025;

fn heavy() -> RobotModel {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/heavy_legs.toml"
    );
    haptic_foothold::locomotion::RobotFile::load(path)
        .unwrap()
        .model()
        .unwrap()
}

/// One leg of `model` with the base fixed at the origin, integrated with a PD drive toward
/// `target` and an external foot force `f_ext` (world, on the robot). Returns the largest
/// |f| along z the observer and the static residual read over the run, and the last
/// observer force.
fn swing(
    model: &RobotModel,
    leg: Leg,
    target: Vector3<f64>,
    f_ext: Vector3<f64>,
) -> (f64, f64, Vector3<f64>) {
    let mut data: RobotData = model.make_data();
    let mut obs = LegForceObserver::new(leg, ObserverSettings::default()).unwrap();
    let li = leg.index();
    let mut q = SVector::<f64, 12>::zeros();
    q[3 * li + 1] = 0.6;
    q[3 * li + 2] = -1.2;
    let mut p = Vector3::zeros();
    let (mut max_obs, mut max_static) = (0.0_f64, 0.0_f64);
    let mut last = Vector3::zeros();
    let mut tau_prev = SVector::<f64, 12>::zeros();
    for k in 0..400 {
        let t = k as f64 * DT;
        let ql = q.fixed_rows::<3>(3 * li).into_owned();
        let kin = model.leg_kinetics(leg, &ql, &Vector3::zeros());
        let mass = kin.mass_matrix;
        let qd_l = mass.try_inverse().unwrap() * p;
        let kin = model.leg_kinetics(leg, &ql, &qd_l);
        update_at_origin(model, &mut data, &q);
        let mut qd = SVector::<f64, 12>::zeros();
        qd.fixed_rows_mut::<3>(3 * li).copy_from(&qd_l);
        let state = RobotState {
            time_s: t,
            p_WB: Vector3::zeros(),
            R_WB: UnitQuaternion::identity(),
            v_WB: Vector3::zeros(),
            w_WB: Vector3::zeros(),
            q,
            qd,
            tau_applied: tau_prev,
        };
        let r = obs.update(model, &data, &state).unwrap();
        assert!(r.iter().all(|x| x.is_finite()));
        let f_obs = obs.foot_force_W(&data);
        let f_static = static_foot_force(&data, leg, &state);
        assert!(ql[2].abs() > 0.3, "the knee straightened: {ql}");
        if t > 0.15 {
            max_obs = max_obs.max(f_obs.z.abs());
            max_static = max_static.max(f_static.z.abs());
        }
        last = f_obs;
        // A stiff Cartesian PD (the swing impedance) toward the target, plus gravity.
        let jac = *data.foot_jacobian(leg);
        let foot = *data.foot_position(leg);
        let v = jac * qd_l;
        let f_cmd = (target - foot) * 1500.0 - v * 60.0;
        let tau_l = jac.transpose() * f_cmd + data.gravity_torques(leg);
        let mut tau = SVector::<f64, 12>::zeros();
        tau.fixed_rows_mut::<3>(3 * li).copy_from(&tau_l);
        // The leg's dynamics over the next interval, with the external foot force.
        let tau_ext = jac.transpose() * f_ext;
        p += (tau_l - data.gravity_torques(leg) + kin.dT_dq + tau_ext) * DT;
        let qd_next = mass.try_inverse().unwrap() * p;
        for j in 0..3 {
            q[3 * li + j] += qd_next[j] * DT;
        }
        tau_prev = tau;
    }
    (max_obs, max_static, last)
}

/// The foot of `leg` in the start pose of [`swing`] (hip flexion 0.6 rad, knee −1.2 rad,
/// base at the origin), world, m.
fn start_foot(model: &RobotModel, leg: Leg) -> Vector3<f64> {
    let mut data = model.make_data();
    let mut q = SVector::<f64, 12>::zeros();
    q[3 * leg.index() + 1] = 0.6;
    q[3 * leg.index() + 2] = -1.2;
    update_at_origin(model, &mut data, &q);
    *data.foot_position(leg)
}

/// The kinematics of joint angles `q` with the base at the origin, level.
fn update_at_origin(model: &RobotModel, data: &mut RobotData, q: &SVector<f64, 12>) {
    model
        .update(data, &Vector3::zeros(), &UnitQuaternion::identity(), q)
        .unwrap();
}

#[test]
fn a_leg_lagging_a_far_swing_target_reads_no_force() {
    let model = heavy();
    for leg in [Leg::RightFront, Leg::LeftHind] {
        // A target 7 cm ahead of and 5 cm below where the foot starts (the knee stays
        // bent): the heavy leg lags it.
        let target = start_foot(&model, leg) + Vector3::new(0.07, 0.0, -0.05);
        let (obs, stat, _) = swing(&model, leg, target, Vector3::zeros());
        println!(
            "{}: observer {obs:.3} N, static residual {stat:.1} N",
            leg.short_name()
        );
        assert!(obs < 1.0, "observer read {obs} N with no external force");
        assert!(stat > 8.0, "the static residual read only {stat} N");
    }
}

#[test]
fn the_observer_converges_to_an_applied_foot_force() {
    let model = heavy();
    let leg = Leg::RightFront;
    // Hold the start position against an upward push of 20 N (and a sideways 5 N).
    let target = start_foot(&model, leg);
    let f_ext = Vector3::new(5.0, 0.0, 20.0);
    let (_, _, last) = swing(&model, leg, target, f_ext);
    assert!(
        (last - f_ext).norm() < 0.5,
        "observer {last} against {f_ext}"
    );
}

#[test]
fn bad_input_is_rejected_and_changes_nothing() {
    let model = heavy();
    let leg = Leg::LeftFront;
    let mut data = model.make_data();
    let state = RobotState::at_rest(
        0.0,
        Vector3::zeros(),
        UnitQuaternion::identity(),
        SVector::zeros(),
    );
    model
        .update(&mut data, &state.p_WB, &state.R_WB, &state.q)
        .unwrap();
    let mut obs = LegForceObserver::new(leg, ObserverSettings::default()).unwrap();
    obs.update(&model, &data, &state).unwrap();
    let before = obs;
    let mut bad = state;
    bad.time_s = 0.01;
    bad.qd[1] = f64::NAN;
    assert!(obs.update(&model, &data, &bad).is_err());
    assert_eq!(obs, before);
    let mut early = state;
    early.time_s = -1.0;
    assert!(obs.update(&model, &data, &early).is_err());
    assert_eq!(obs, before);
    assert!(
        LegForceObserver::new(
            leg,
            ObserverSettings {
                gain_per_s: f64::NAN,
                ..Default::default()
            }
        )
        .is_err()
    );
    assert!(
        LegForceObserver::new(
            leg,
            ObserverSettings {
                gain_per_s: 0.0,
                ..Default::default()
            }
        )
        .is_err()
    );
}
