//! Watching a simulated run tick by tick: the hook that a recording (feature `rerun`:
//! `sim::recording::RerunRecorder`) or any other evaluation plugs into.
//!
//! A driver loop ([`crate::sim::walk::walk_observed`],
//! [`crate::sim::exploration::run_exploration_trial_observed`]) hands its observer a
//! [`TickView`] after every control period. Without an observer (`None`) the loops do
//! exactly what they did before: nothing is built or called.

use crate::estimation::FootholdEstimate;
use crate::locomotion::{Event, ProbeDriver};
use crate::wbc::{Leg, LegCommand, StanceForces};

use super::world::SimWorld;

/// What one control tick did, seen after the world stepped its control period.
#[derive(Clone, Copy)]
pub struct TickView<'a> {
    /// The world after the tick's control period: its time, ground truth (true state and
    /// contact forces), evaluation record (slip) and terrain.
    pub world: &'a SimWorld,
    /// The leg commands the controller was given this tick.
    pub legs: &'a [LegCommand; 4],
    /// The commanded (SOCP) stance forces of this tick, ground reaction forces on the robot,
    /// world, N (`None` when the controller held its last command or solved no SOCP).
    pub forces: Option<&'a StanceForces>,
    /// The probe driver while a leg explores (touches, settles or slides) or its
    /// exploration is judged, and in the tick of the exploration's decision; `None`
    /// otherwise.
    pub probe: Option<&'a ProbeDriver>,
    /// The locomotion layer's events of this tick (empty in an exploration trial, which runs
    /// no layer).
    pub events: &'a [Event],
}

/// Watches a simulated run. Every method has a default that does nothing.
pub trait SimObserver {
    /// Before the first tick, with the robot standing in its world.
    fn on_start(&mut self, _world: &SimWorld) {}

    /// After every control tick.
    fn on_tick(&mut self, _tick: &TickView<'_>) {}

    /// An exploration trial's exploration ended with `estimate` (a walk reports its
    /// explorations as [`Event::FootholdDecided`] in [`TickView::events`] instead).
    fn on_exploration_end(&mut self, _world: &SimWorld, _leg: Leg, _estimate: &FootholdEstimate) {}
}
