//! Producer: exo-observer. Consumers: exo-controller, exo-monitor.
//!
//! The HTMO's estimate T_o of the wearer's own torque for one joint state.

use iceoryx2::prelude::*;

/// Human-torque estimate answering one joint state.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("exo_aan.TorqueEstimate.v1")]
pub struct TorqueEstimate {
    /// The observer's own publication counter.
    pub seq: u64,
    /// Simulated time of the state it answers, s.
    pub t_sim_s: f64,
    /// CLOCK_MONOTONIC at publication, ns.
    pub stamp_ns: u64,
    /// `seq` of the joint state this estimate answers.
    pub state_seq: u64,
    /// T_o = τ̂_htotal, N·m.
    pub t_o_nm: [f64; 2],
    /// The observer's compute time for this sample, ns.
    pub compute_ns: u64,
    /// Samples the observer has processed since it (re)started: the estimate settles
    /// within ≈ 5/ℓ (50 samples at ℓ = 100 1/s).
    pub samples_since_start: u64,
}
