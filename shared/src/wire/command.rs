//! Producer: exo-controller. Consumers: exo-plant, exo-monitor.
//!
//! The motor torque for one joint state, with what the controller computed on the way
//! (so the plant's trace and the monitor can show it).

use crate::samples::Command;
use crate::wire::{arr, vec2};
use iceoryx2::prelude::*;

/// What the controller says about its own output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CommandMode {
    /// Normal operation.
    Tracking = 0,
    /// The controller (or the observer feeding it) started mid-run and has not settled
    /// yet: the command is valid, but the plant does not count it towards re-arming.
    Settling = 1,
}

impl CommandMode {
    /// From the wire code.
    pub fn from_code(c: u32) -> Option<Self> {
        match c {
            0 => Some(Self::Tracking),
            1 => Some(Self::Settling),
            _ => None,
        }
    }
}

/// Torque command answering one joint state.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("exo_aan.TorqueCommand.v1")]
pub struct TorqueCommand {
    /// The controller's own publication counter.
    pub seq: u64,
    /// Simulated time of the state it answers, s.
    pub t_sim_s: f64,
    /// CLOCK_MONOTONIC at publication, ns.
    pub stamp_ns: u64,
    /// `seq` of the joint state this command answers.
    pub state_seq: u64,
    /// Motor torque τ_con to hold over [k, k+1), N·m.
    pub tau_con_nm: [f64; 2],
    /// Control law output u = τ_con + τ_Je, N·m.
    pub u_nm: [f64; 2],
    /// Target trajectory q_ed, rad.
    pub q_ed_rad: [f64; 2],
    /// q̇_ed, rad/s.
    pub dq_ed_rad_s: [f64; 2],
    /// q̈_ed, rad/s².
    pub ddq_ed_rad_s2: [f64; 2],
    /// Desired interaction torque τ_Jhd, N·m.
    pub tau_jhd_nm: [f64; 2],
    /// Required torque τ_crt (nominal model), N·m.
    pub tau_crt_nm: [f64; 2],
    /// The T_o this command used, N·m.
    pub t_o_nm: [f64; 2],
    /// The controller's compute time for this sample, ns.
    pub compute_ns: u64,
    /// [`ControllerKind::code`](crate::ControllerKind::code) of the law.
    pub controller: u32,
    /// [`CommandMode`] code.
    pub mode: u32,
}

impl TorqueCommand {
    /// The wire form of a command.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        seq: u64,
        t_sim_s: f64,
        stamp_ns: u64,
        state_seq: u64,
        c: &Command,
        compute_ns: u64,
        controller: u32,
        mode: CommandMode,
    ) -> Self {
        Self {
            seq,
            t_sim_s,
            stamp_ns,
            state_seq,
            tau_con_nm: arr(&c.tau_con),
            u_nm: arr(&c.u),
            q_ed_rad: arr(&c.q_ed),
            dq_ed_rad_s: arr(&c.dq_ed),
            ddq_ed_rad_s2: arr(&c.ddq_ed),
            tau_jhd_nm: arr(&c.tau_Jhd),
            tau_crt_nm: arr(&c.tau_crt),
            t_o_nm: arr(&c.t_o),
            compute_ns,
            controller,
            mode: mode as u32,
        }
    }

    /// The command it carries (bit-exact).
    pub fn command(&self) -> Command {
        Command {
            tau_con: vec2(self.tau_con_nm),
            u: vec2(self.u_nm),
            q_ed: vec2(self.q_ed_rad),
            dq_ed: vec2(self.dq_ed_rad_s),
            ddq_ed: vec2(self.ddq_ed_rad_s2),
            tau_Jhd: vec2(self.tau_jhd_nm),
            tau_crt: vec2(self.tau_crt_nm),
            t_o: vec2(self.t_o_nm),
        }
    }
}
