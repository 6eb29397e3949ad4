//! The ground force on a swinging foot from the leg's dynamics: a generalised-momentum
//! observer (De Luca and Mattone, 2003) on the leg's three joints.
//!
//! The leg's equation of motion with the base held still is
//! `ṗ = τ − g(q) + ∂T/∂q + τ_ext` with `p = M(q) q̇` ([`super::LegKinetics`]). The observer
//! `r = K (p(t) − p(t₀) − ∫ (τ − g + ∂T/∂q + r) dt)` then follows the external joint
//! torque through a first-order filter, `ṙ = K (τ_ext − r)`, without joint accelerations.
//! The ground reaction on the foot is `f = J⁻ᵀ r` (the foot's contact torques are
//! `τ_ext = Jᵀ f`).
//!
//! Why it matters: the static residual `−J⁻ᵀ (τ − g)` is the swing impedance's own
//! commanded force whenever the leg does not accelerate, so a foot lagging its target
//! reads as pressed. The observer accounts for the torque that moves the leg, so a lag
//! reads as nothing. What it neglects is the base's acceleration (the leg's bodies are
//! carried by a trunk that, standing on the other legs, is nearly still) and unmodelled
//! joint friction.
//!
//! Noise: white joint-rate noise `σ` enters `r` as about `K M σ` per sample, so the gain
//! trades the detection delay `1/K` against that noise. With the default 50 /s and the
//! crate's robot (`M` ≈ 0.1 kg·m²), 0.02 rad/s of rate noise is ≈ 0.1 N·m, well under the
//! 8 N touch threshold's joint torques.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::Leg;
use super::error::{Result, WbcError, finite_all};
use super::model::{RobotData, RobotModel};
use super::state::RobotState;
use crate::validate::in_range;

/// Settings of the momentum observer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObserverSettings {
    /// Observer gain `K`, 1/s: the bandwidth of the force estimate (its time constant is
    /// `1/K`). Default 50 (20 ms: the touch detector's 8-sample debounce at 400 Hz).
    pub gain_per_s: f64,
    /// Include the trunk's measured twist in the leg's momentum (the leg is carried by a
    /// moving base) instead of holding the base still. Default true.
    pub moving_base: bool,
}

impl Default for ObserverSettings {
    fn default() -> Self {
        Self {
            gain_per_s: 50.0,
            moving_base: true,
        }
    }
}

impl ObserverSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`WbcError::OutOfRange`] or [`WbcError::NonFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        in_range::<WbcError>(
            "observer.gain_per_s",
            self.gain_per_s,
            1e-3,
            1e4,
            "(0, 1e4] 1/s",
        )?;
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Running {
    time_s: f64,
    p0: Vector3<f64>,
    integral: Vector3<f64>,
    /// `∂T/∂q − g` at the last sample, N·m.
    last_rest: Vector3<f64>,
    r: Vector3<f64>,
}

/// The momentum observer of one leg. Start it (or [`LegForceObserver::reset`] it) while
/// the foot is free, then feed it every tick with [`LegForceObserver::update`]. Allocates
/// nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegForceObserver {
    leg: Leg,
    settings: ObserverSettings,
    running: Option<Running>,
}

impl LegForceObserver {
    /// An observer of `leg`.
    ///
    /// # Errors
    /// A validation error of the settings.
    pub fn new(leg: Leg, settings: ObserverSettings) -> Result<Self> {
        settings.validate()?;
        Ok(Self {
            leg,
            settings,
            running: None,
        })
    }

    /// The observed leg.
    pub fn leg(&self) -> Leg {
        self.leg
    }

    /// Observes another leg from the next update on (and forgets the past).
    pub fn set_leg(&mut self, leg: Leg) {
        self.leg = leg;
        self.running = None;
    }

    /// Forgets the past: the next update starts the observer with zero external torque
    /// (call it while the foot is free).
    pub fn reset(&mut self) {
        self.running = None;
    }

    /// Whether the observer has started (seen a sample since the last reset).
    pub fn is_running(&self) -> bool {
        self.running.is_some()
    }

    /// Feeds one tick: `state` (its `tau_applied` are the torques applied since the last
    /// sample) and `data`, the kinematics of `state`. Returns the estimated external
    /// joint torques of the leg, N·m. A second call at the same time returns the same
    /// estimate without integrating again. The first call after a reset starts the
    /// observer and returns zero.
    ///
    /// # Errors
    /// [`WbcError::NonFinite`] for NaN or infinite joint states or torques, and
    /// [`WbcError::OutOfRange`] for a time before the last sample; the state is then
    /// unchanged.
    pub fn update(
        &mut self,
        model: &RobotModel,
        data: &RobotData,
        state: &RobotState,
    ) -> Result<Vector3<f64>> {
        let li = self.leg.index();
        let q = state.q.fixed_rows::<3>(3 * li).into_owned();
        let qd = state.qd.fixed_rows::<3>(3 * li).into_owned();
        let tau = state.tau_applied.fixed_rows::<3>(3 * li).into_owned();
        finite_all("joint angles", q.iter())?;
        finite_all("joint rates", qd.iter())?;
        finite_all("applied torques", tau.iter())?;
        finite_all("trunk velocity", state.v_WB.iter().chain(state.w_WB.iter()))?;
        finite_all("trunk orientation", state.R_WB.coords.iter())?;
        finite_all("time", std::iter::once(&state.time_s))?;
        let kin = if self.settings.moving_base {
            let R = state.R_WB.inverse();
            model.leg_kinetics_moving_base(self.leg, &q, &qd, &(R * state.v_WB), &(R * state.w_WB))
        } else {
            model.leg_kinetics(self.leg, &q, &qd)
        };
        let rest = kin.dT_dq - data.gravity_torques(self.leg);
        let k = self.settings.gain_per_s;
        match &mut self.running {
            None => {
                self.running = Some(Running {
                    time_s: state.time_s,
                    p0: kin.momentum,
                    integral: Vector3::zeros(),
                    last_rest: rest,
                    r: Vector3::zeros(),
                });
                Ok(Vector3::zeros())
            }
            Some(run) => {
                let dt = state.time_s - run.time_s;
                if dt < 0.0 {
                    return Err(WbcError::OutOfRange {
                        what: "observer time",
                        value: state.time_s,
                        allowed: "not before the last sample",
                    });
                }
                if dt == 0.0 {
                    return Ok(run.r);
                }
                // The applied torque is constant over the interval; g and ∂T/∂q change
                // with the state (trapezoid).
                let drive = tau + 0.5 * (rest + run.last_rest);
                let integral = run.integral + (drive + run.r) * dt;
                let r = (kin.momentum - run.p0 - integral) * k;
                run.integral = integral;
                run.last_rest = rest;
                run.r = r;
                run.time_s = state.time_s;
                Ok(r)
            }
        }
    }

    /// The last external joint-torque estimate, N·m (zero before the first update).
    pub fn external_torques(&self) -> Vector3<f64> {
        self.running.map_or_else(Vector3::zeros, |r| r.r)
    }

    /// The estimated ground reaction force on the foot, N, world frame: `J⁻ᵀ r` with the
    /// leg Jacobian of `data` (zero where it is singular).
    pub fn foot_force_W(&self, data: &RobotData) -> Vector3<f64> {
        let J = data.foot_jacobian(self.leg);
        J.transpose()
            .lu()
            .solve(&self.external_torques())
            .unwrap_or_else(Vector3::zeros)
    }
}
