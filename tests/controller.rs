//! The controller: trunk PD to a wrench with gravity, SOCP forces to stance torques
//! `-J_iᵀ f_i` plus gravity compensation, swing impedance and force-only mode, torque
//! limits with saturation reported, and holding the last good command on a failure.
#![allow(non_snake_case, clippy::needless_range_loop)]

use haptic_foothold::FrictionCone;
use haptic_foothold::wbc::model::STANDARD_GRAVITY;
use haptic_foothold::wbc::{
    Controller, ControllerInput, ControllerSettings, Leg, LegCommand, RobotModel, RobotState,
    SwingCommand, TrunkTarget, WbcError,
};
use nalgebra::{Matrix3, SVector, UnitQuaternion, Vector3};

fn standing_q() -> SVector<f64, 12> {
    SVector::<f64, 12>::from_column_slice(&[
        0.0, 0.6, -1.2, 0.0, 0.6, -1.2, 0.0, -0.6, 1.2, 0.0, -0.6, 1.2,
    ])
}

fn standing_input(cone: FrictionCone) -> ControllerInput {
    let p = Vector3::new(0.0, 0.0, 0.5);
    ControllerInput {
        state: RobotState::at_rest(0.0, p, UnitQuaternion::identity(), standing_q()),
        trunk: TrunkTarget::hold(p, UnitQuaternion::identity()),
        legs: [LegCommand::Stance(cone); 4],
    }
}

fn controller() -> Controller {
    Controller::new(
        RobotModel::quadruped().unwrap(),
        ControllerSettings::default(),
    )
    .unwrap()
}

#[test]
fn standing_forces_carry_the_weight_and_map_to_stance_torques() {
    // The static map exactly: without the stance legs' inertia feed-forward, which adds
    // the torques of the trunk's acceleration (zero at rest, up to the SOCP's tolerance;
    // checked at the end).
    let mut c = Controller::new(
        RobotModel::quadruped().unwrap(),
        ControllerSettings {
            stance_inertia_feedforward: false,
            ..Default::default()
        },
    )
    .unwrap();
    let m = c.model().total_mass();
    let input = standing_input(FrictionCone::exact(Vector3::z(), 0.7).unwrap());
    let out = c.step(&input).unwrap().clone();
    let forces = out.forces.unwrap();
    let total: Vector3<f64> = forces.f_W.iter().sum();
    assert!((total.z - m * STANDARD_GRAVITY).abs() < 1e-3, "{total}");
    assert!(total.xy().norm() < 1e-3);
    assert!(!out.any_saturated() && !out.held_last_command && out.fault.is_none());
    let data = c.data();
    for leg in Leg::ALL {
        let i = leg.index();
        let expect =
            -(data.foot_jacobian(leg).transpose() * forces.f_W[i]) + data.gravity_torques(leg);
        assert!((out.tau.fixed_rows::<3>(3 * i) - expect).amax() < 1e-12);
        // Knee torques of a standing ANYmal-like robot: tens of N m, well within 80.
        assert!(
            out.tau[3 * i + 2].abs() > 5.0 && out.tau[3 * i + 2].abs() < 40.0,
            "{leg:?} {}",
            out.tau
        );
    }
    // The torque about the COM is zero (static balance).
    let mut torque = Vector3::zeros();
    for leg in Leg::ALL {
        torque += (data.foot_position(leg) - data.com()).cross(forces.force(leg));
    }
    assert!(torque.norm() < 1e-3, "{torque}");
    // With the feed-forward (the default), at rest the torques are the static ones.
    let tau_static = out.tau;
    let mut c = controller();
    let out = c.step(&input).unwrap();
    assert!(
        (out.tau - tau_static).amax() < 1e-3,
        "{}",
        out.tau - tau_static
    );
}

#[test]
fn trunk_pd_adds_restoring_wrench() {
    let mut c = controller();
    let mut input = standing_input(FrictionCone::exact(Vector3::z(), 0.8).unwrap());
    input.trunk.p_WB.z += 0.01;
    input.trunk.R_WB = UnitQuaternion::from_euler_angles(0.02, 0.0, 0.0);
    input.state.v_WB.x = 0.1;
    let s = ControllerSettings::default();
    let m = c.model().total_mass();
    let out = c.step(&input).unwrap();
    let w = out.wrench_des;
    assert!((w[2] - (m * STANDARD_GRAVITY + s.kp_linear[2] * 0.01)).abs() < 1e-9);
    assert!((w[0] + s.kd_linear[0] * 0.1).abs() < 1e-9);
    assert!((w[3] - s.kp_angular[0] * 0.02).abs() < 1e-9);
}

#[test]
fn swing_impedance_and_force_only_modes() {
    let mut c = controller();
    let cone = FrictionCone::exact(Vector3::z(), 0.8).unwrap();
    let mut input = standing_input(cone);
    c.step(&input).unwrap();
    let p_foot = *c.data().foot_position(Leg::RightFront);
    // Impedance: stiffness 500 N/m, damping 20 N s/m, a 2 cm error, joint rates 0.1 rad/s.
    let sc = SwingCommand::impedance(
        p_foot + Vector3::new(0.0, 0.0, 0.02),
        Vector3::zeros(),
        500.0,
        20.0,
    );
    input.legs[1] = LegCommand::Swing(sc);
    input.state.qd[3] = 0.1;
    let out = c.step(&input).unwrap().clone();
    let data = c.data();
    let J = data.foot_jacobian(Leg::RightFront);
    let v = J * input.state.qd.fixed_rows::<3>(3);
    let F = Vector3::new(0.0, 0.0, 500.0 * 0.02) - v * 20.0;
    let expect = J.transpose() * F + data.gravity_torques(Leg::RightFront);
    assert!((out.tau.fixed_rows::<3>(3) - expect).amax() < 1e-12);
    assert_eq!(out.forces.unwrap().f_W[1], Vector3::zeros());

    // Force-only probing: the foot applies exactly 40 N down and 10 N along x to the
    // ground; the reaction enters the stance balance.
    let f_ff = Vector3::new(10.0, 0.0, -40.0);
    input.legs[1] = LegCommand::Swing(SwingCommand::force_only(f_ff, true));
    input.state.qd[3] = 0.3; // damping is zero: the rate must not matter
    let out = c.step(&input).unwrap().clone();
    let data = c.data();
    let J = data.foot_jacobian(Leg::RightFront);
    let expect = J.transpose() * f_ff + data.gravity_torques(Leg::RightFront);
    assert!((out.tau.fixed_rows::<3>(3) - expect).amax() < 1e-12);
    let ext = out.external[1].unwrap();
    assert_eq!(ext.f_W, -f_ff);
    let forces = out.forces.unwrap();
    let total: Vector3<f64> = forces.f_W.iter().sum::<Vector3<f64>>() + ext.f_W;
    let w = out.wrench_des;
    assert!(
        (total - Vector3::new(w[0], w[1], w[2])).norm() < 1e-3,
        "{total} vs {w}"
    );
    for leg in [Leg::LeftFront, Leg::LeftHind, Leg::RightHind] {
        assert!(cone.is_inside(forces.force(leg), 1e-9));
    }
}

#[test]
fn torque_limits_are_enforced_and_reported() {
    let settings = ControllerSettings {
        torque_limit_fraction: 0.2,
        // This test is about torque limits: let the impedance force through.
        max_swing_impedance_force_n: 1e5,
        ..Default::default()
    };
    let mut c = Controller::new(RobotModel::quadruped().unwrap(), settings).unwrap();
    let mut input = standing_input(FrictionCone::exact(Vector3::z(), 0.8).unwrap());
    input.legs[0] = LegCommand::Swing(SwingCommand {
        stiffness: Matrix3::identity() * 1e5,
        ..SwingCommand::impedance(Vector3::new(1.0, 1.0, 1.0), Vector3::zeros(), 0.0, 0.0)
    });
    let out = c.step(&input).unwrap().clone();
    assert!(out.any_saturated());
    for j in 0..12 {
        assert!(
            out.tau[j].abs() <= 16.0 + 1e-12,
            "joint {j}: {}",
            out.tau[j]
        );
    }
    assert!(out.saturated[..3].iter().any(|&s| s));
}

#[test]
fn swing_impedance_force_is_capped_but_not_the_feed_forward() {
    let mut c = controller();
    let cap = c.settings().max_swing_impedance_force_n;
    let mut input = standing_input(FrictionCone::exact(Vector3::z(), 0.8).unwrap());
    let f_ff = Vector3::new(0.0, 0.0, -25.0);
    input.legs[0] = LegCommand::Swing(SwingCommand {
        stiffness: Matrix3::identity() * 1e5,
        f_ff_W: f_ff,
        pushes_on_ground: true,
        ..SwingCommand::impedance(Vector3::new(1.0, 1.0, 1.0), Vector3::zeros(), 0.0, 0.0)
    });
    let out = c.step(&input).unwrap().clone();
    // The reaction entered as an external force is -F with F = capped impedance + ff.
    let F = -out.external[0].unwrap().f_W;
    assert!(
        ((F - f_ff).norm() - cap).abs() < 1e-9,
        "impedance part {}",
        (F - f_ff).norm()
    );
}

#[test]
fn solver_failure_holds_the_last_good_command() {
    let mut c = controller();
    let good = FrictionCone::new(Vector3::z(), 0.7, 0.05).unwrap();
    let input = standing_input(good);
    let first = c.step(&input).unwrap().tau;
    // A cone too uncertain for the (default) shrunk mode: the SOCP refuses it.
    let mut bad = input;
    bad.legs[2] = LegCommand::Stance(FrictionCone::new(Vector3::z(), 0.3, 0.4).unwrap());
    bad.trunk.p_WB.z += 0.05;
    let out = c.step(&bad).unwrap().clone();
    assert!(out.held_last_command);
    assert!(matches!(
        out.fault,
        Some(WbcError::ConeTooUncertain {
            leg: Leg::LeftHind,
            ..
        })
    ));
    assert_eq!(out.tau, first);
    assert!(out.forces.is_none());
    // Back to good input: a fresh command again.
    let out = c.step(&input).unwrap();
    assert!(!out.held_last_command && out.fault.is_none());
    // Without any good command yet, the failure is an error.
    let mut fresh = controller();
    assert!(fresh.step(&bad).is_err());
}

#[test]
fn non_finite_input_is_rejected_without_touching_state() {
    let mut c = controller();
    let input = standing_input(FrictionCone::exact(Vector3::z(), 0.7).unwrap());
    c.step(&input).unwrap();
    let data_before = c.data().clone();
    let mut bad = input;
    bad.state.qd[5] = f64::INFINITY;
    assert!(matches!(c.step(&bad), Err(WbcError::NonFinite { .. })));
    let mut bad = input;
    bad.state.q[0] = f64::NAN;
    assert!(matches!(c.step(&bad), Err(WbcError::NonFinite { .. })));
    assert_eq!(c.data(), &data_before);
}

#[test]
fn settings_are_validated_and_serde() {
    let bad = ControllerSettings {
        kp_linear: [-1.0, 0.0, 0.0],
        ..Default::default()
    };
    assert!(Controller::new(RobotModel::quadruped().unwrap(), bad).is_err());
    let bad = ControllerSettings {
        torque_limit_fraction: 1.5,
        ..Default::default()
    };
    assert!(bad.validate().is_err());
    let s = ControllerSettings::default();
    let json = serde_json::to_string(&s).unwrap();
    assert_eq!(
        serde_json::from_str::<ControllerSettings>(&json).unwrap(),
        s
    );
}

#[test]
fn a_swing_commands_vertical_limits_scale_its_impedance_force_and_bad_ones_are_refused() {
    use haptic_foothold::wbc::VerticalForceLimits;
    let mut c = controller();
    let global = c.settings().max_swing_impedance_force_n;
    let mut input = standing_input(FrictionCone::exact(Vector3::z(), 0.8).unwrap());
    c.prepare(&input.state).unwrap();
    // Targets far up and far down (beyond the global limit), a little sideways.
    for dir in [Vector3::new(0.3, 0.0, 1.0), Vector3::new(0.3, 0.0, -1.0)] {
        let base = SwingCommand {
            stiffness: Matrix3::identity() * 1e5,
            pushes_on_ground: true,
            ..SwingCommand::impedance(
                *c.data().foot_position(Leg::LeftFront) + dir,
                Vector3::zeros(),
                0.0,
                0.0,
            )
        };
        for (lift, press) in [
            (0.2 * global, 0.4 * global),
            (4.0 * global, 4.0 * global),
            (0.0, 0.0),
        ] {
            input.legs[0] = LegCommand::Swing(base.with_vertical_limits(VerticalForceLimits {
                lift_n: lift,
                press_n: press,
            }));
            let out = c.step(&input).unwrap().clone();
            let F = -out.external[0].unwrap().f_W;
            let bound = if dir.z > 0.0 { lift } else { press };
            let expected_z = bound.min(global * dir.z.abs() / dir.norm());
            assert!(
                (F.z.abs() - expected_z).abs() < 1e-9 * global.max(1.0),
                "limits ({lift}, {press}), target {dir:?}: vertical force {}",
                F.z
            );
            // The direction is kept.
            assert!(
                F.norm() < 1e-12 || (F.normalize() - dir.normalize()).norm() < 1e-3,
                "{F:?}"
            );
        }
    }
    let before = c.output().tau;
    for bad in [-1.0, f64::NAN, f64::INFINITY] {
        input.legs[0] = LegCommand::Swing(
            SwingCommand::impedance(Vector3::zeros(), Vector3::zeros(), 100.0, 1.0)
                .with_vertical_limits(VerticalForceLimits {
                    lift_n: bad,
                    press_n: 1.0,
                }),
        );
        assert!(
            c.command(&input.trunk, &input.legs).is_err(),
            "{bad} accepted"
        );
        assert_eq!(c.output().tau, before, "{bad} changed the output");
    }
}
