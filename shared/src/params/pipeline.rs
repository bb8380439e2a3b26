//! `[pipeline]`: deadlines, budgets and the miss policy of the multi-process pipeline.

use super::Validator;
use serde::{Deserialize, Serialize};

/// Deadlines, budgets and the miss policy of the multi-process pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineParams {
    /// Time from the start of a plant cycle (state published) within which the
    /// command answering it must arrive, µs; must be below the period. Default 500.
    pub command_budget_us: f64,
    /// The observer's own compute budget per sample, µs. Default 200.
    pub observer_budget_us: f64,
    /// The controller's own compute budget per sample, µs. Default 300.
    pub controller_budget_us: f64,
    /// A plant cycle whose timer wakes later than this after its nominal start counts
    /// as a late start, µs. Default 200.
    pub late_start_us: f64,
    /// Consecutive missing cycles after which the plant enters safe mode; fewer are
    /// bridged by holding the last good command. Default 3.
    pub safe_after_misses: u32,
    /// Consecutive fresh, settled commands that re-arm the plant after safe mode.
    /// Default 100 (100 ms).
    pub rearm_after_cycles: u32,
    /// Ramp from the applied torque to the safe torque on entering safe mode, s.
    /// Default 0.01: the last tracking torque, held open loop, accelerates the joint
    /// (a 50 ms ramp let a 22-cycle outage drive the knee to 6.4 rad/s; see
    /// tests/tests/outage.rs).
    pub safe_ramp_s: f64,
    /// Ramp from the safe torque back to the controller's on re-arming, s. Default 0.05.
    pub rearm_ramp_s: f64,
    /// Joint damping of the safe torque τ_safe = G_e(q_e) − d q̇_e, N·m·s/rad, [hip, knee].
    /// Default [2.0, 1.0].
    pub safe_damping_nm_s_rad: [f64; 2],
    /// Commands a (re)started controller flags as settling (not counted for re-arming),
    /// and samples an observer needs after (re)start to settle. Default 50.
    pub settle_cycles: u32,
    /// How long the plant waits for its peers (observer, controller) to be ready, s.
    /// Default 30.
    pub ready_timeout_s: f64,
    /// Lock-step: how long the plant waits for one command before giving up, s.
    /// Default 10.
    pub lockstep_timeout_s: f64,
    /// How the stages wake each other on the loop's services: `"futex"` (a futex word in
    /// shared memory, exo-aan's iceoryx2 service variant `exo_shared::futex`) or
    /// `"socket"` (iceoryx2's `ipc::Service`: a Unix datagram per notification). The
    /// data path is iceoryx2's shared memory either way. Default `"futex"` (the faster in
    /// `services/bench`).
    pub event: EventVariant,
}

/// The event mechanism of the loop's services (`pipeline.event`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EventVariant {
    /// A futex word in shared memory per listener (`exo_shared::futex::Service`).
    #[default]
    Futex,
    /// iceoryx2's `ipc::Service` events: a Unix datagram socket per listener.
    Socket,
}

impl EventVariant {
    /// The scenario value (`futex`, `socket`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Futex => "futex",
            Self::Socket => "socket",
        }
    }
}

impl Default for PipelineParams {
    fn default() -> Self {
        Self {
            command_budget_us: 500.0,
            observer_budget_us: 200.0,
            controller_budget_us: 300.0,
            late_start_us: 200.0,
            safe_after_misses: 3,
            rearm_after_cycles: 100,
            safe_ramp_s: 0.01,
            rearm_ramp_s: 0.05,
            safe_damping_nm_s_rad: [2.0, 1.0],
            settle_cycles: 50,
            ready_timeout_s: 30.0,
            lockstep_timeout_s: 10.0,
            event: EventVariant::Futex,
        }
    }
}

impl PipelineParams {
    /// `[pipeline]`'s part of [`super::Scenario::validate`]; the budgets are bounded by the
    /// control period `run.control_period_s`.
    pub(super) fn validate(&self, v: &mut Validator, control_period_s: f64) {
        let period_us = control_period_s * 1e6;
        v.range("pipeline.command_budget_us", self.command_budget_us, 1.0, period_us * 0.999_999);
        v.range("pipeline.observer_budget_us", self.observer_budget_us, 1.0, period_us * 0.999_999);
        v.range("pipeline.controller_budget_us", self.controller_budget_us, 1.0, period_us * 0.999_999);
        v.range("pipeline.late_start_us", self.late_start_us, 1.0, 1e6);
        v.range("pipeline.safe_after_misses", f64::from(self.safe_after_misses), 1.0, 1000.0);
        v.range("pipeline.rearm_after_cycles", f64::from(self.rearm_after_cycles), 1.0, 1e6);
        v.range("pipeline.safe_ramp_s", self.safe_ramp_s, 0.0, 10.0);
        v.range("pipeline.rearm_ramp_s", self.rearm_ramp_s, 0.0, 10.0);
        for (i, d) in self.safe_damping_nm_s_rad.iter().enumerate() {
            v.range(&format!("pipeline.safe_damping_nm_s_rad[{i}]"), *d, 0.0, 100.0);
        }
        v.range("pipeline.settle_cycles", f64::from(self.settle_cycles), 0.0, 1e6);
        v.range("pipeline.ready_timeout_s", self.ready_timeout_s, 0.1, 3600.0);
        v.range("pipeline.lockstep_timeout_s", self.lockstep_timeout_s, 0.1, 3600.0);
    }
}
