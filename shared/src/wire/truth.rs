//! Producer: exo-plant. Consumers: exo-monitor only.
//!
//! What the plant knows and a real device could not measure — the true state, the
//! patient's own torque τ_h, the true interaction torque τ_Jh, the reference q_d — plus
//! what it did in the cycle (applied torque, mode) and the command fields it used: one
//! sample is one trace row. No controller-side process subscribes to this service.

use crate::trace::{PlantMode, TraceRow};
use iceoryx2::prelude::*;

/// The plant's record of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("exo_aan.PlantTruth.v1")]
pub struct PlantTruth {
    /// Sample index k.
    pub seq: u64,
    /// t = k Δt, s.
    pub t_sim_s: f64,
    /// CLOCK_MONOTONIC at publication, ns.
    pub stamp_ns: u64,
    /// Gait reference q_d, rad.
    pub q_d_rad: [f64; 2],
    /// True human angles, rad.
    pub q_h_rad: [f64; 2],
    /// True human velocities, rad/s.
    pub dq_h_rad_s: [f64; 2],
    /// True exoskeleton angles, rad.
    pub q_e_rad: [f64; 2],
    /// True exoskeleton velocities, rad/s.
    pub dq_e_rad_s: [f64; 2],
    /// The patient's own torque τ_h, N·m.
    pub tau_h_nm: [f64; 2],
    /// True interaction torque on the human τ_Jh, N·m.
    pub tau_jh_nm: [f64; 2],
    /// Required torque of the plant's true human model, N·m.
    pub tau_crt_true_nm: [f64; 2],
    /// The command's q_ed, rad (of the command applied or held).
    pub q_ed_rad: [f64; 2],
    /// The command's T_o, N·m.
    pub tau_hat_nm: [f64; 2],
    /// The command's τ_crt (nominal model), N·m.
    pub tau_crt_nm: [f64; 2],
    /// The command's τ_Jhd, N·m.
    pub tau_jhd_nm: [f64; 2],
    /// Motor torque applied over [k, k+1), N·m.
    pub tau_con_nm: [f64; 2],
    /// State published → command received, ns (0 when no command answered in time).
    pub sense_to_actuate_ns: u64,
    /// [`PlantMode`] code.
    pub plant_mode: u32,
}

impl PlantTruth {
    /// The trace row this sample is.
    pub fn row(&self) -> TraceRow {
        TraceRow {
            t_s: self.t_sim_s,
            q_d: self.q_d_rad,
            q_h: self.q_h_rad,
            dq_h: self.dq_h_rad_s,
            q_e: self.q_e_rad,
            dq_e: self.dq_e_rad_s,
            q_ed: self.q_ed_rad,
            tau_h: self.tau_h_nm,
            t_o: self.tau_hat_nm,
            tau_crt: self.tau_crt_nm,
            tau_jhd: self.tau_jhd_nm,
            tau_jh: self.tau_jh_nm,
            tau_con: self.tau_con_nm,
            plant_mode: u8::try_from(self.plant_mode).ok().and_then(PlantMode::from_code).unwrap_or_default(),
        }
    }

    /// The sample of a trace row.
    pub fn from_row(
        seq: u64,
        stamp_ns: u64,
        r: &TraceRow,
        tau_crt_true_nm: [f64; 2],
        sense_to_actuate_ns: u64,
    ) -> Self {
        Self {
            seq,
            t_sim_s: r.t_s,
            stamp_ns,
            q_d_rad: r.q_d,
            q_h_rad: r.q_h,
            dq_h_rad_s: r.dq_h,
            q_e_rad: r.q_e,
            dq_e_rad_s: r.dq_e,
            tau_h_nm: r.tau_h,
            tau_jh_nm: r.tau_jh,
            tau_crt_true_nm,
            q_ed_rad: r.q_ed,
            tau_hat_nm: r.t_o,
            tau_crt_nm: r.tau_crt,
            tau_jhd_nm: r.tau_jhd,
            tau_con_nm: r.tau_con,
            sense_to_actuate_ns,
            plant_mode: u32::from(r.plant_mode.code()),
        }
    }
}
