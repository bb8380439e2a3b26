//! `exo-faulty-controller`: the controller process with a fault injected into its
//! output — a test tool for the plant's safety envelope and miss policy. Never run it
//! against a device.
//!
//!   exo-faulty-controller <exo-controller flags> --fault KIND --at-s T [--cycles N]
//!
//! KIND: `late` (each command of the window delayed by 800 µs: beyond the 500 µs
//! budget), `missing` (not sent), `nan` (τ_con = NaN), `huge` (τ_con = 10⁶ N·m: beyond
//! the command range), `saturate` (hip τ_con = 100 N·m: beyond the 60 N·m torque limit,
//! within the range), `rom` (the knee driven into hyperextension with +40 N·m).
//! The window starts at simulated time T and lasts N commands (default 1).

use clap::Parser;
use exo_controller::process::{ProcessArgs, run};
use exo_shared::params::ControllerKind;
use exo_shared::serve::{Hook, HookAction};
use exo_shared::stage::{StageArgs, exit};
use exo_shared::wire::TorqueCommand;
use exo_shared::{alloc, stage};
use std::process::ExitCode;

#[global_allocator]
static ALLOC: alloc::CountingAllocator = alloc::CountingAllocator;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Fault {
    Late,
    Missing,
    Nan,
    Huge,
    Saturate,
    Rom,
}

#[derive(Parser, Debug)]
#[command(name = "exo-faulty-controller", about = "exo-controller with an injected fault (tests only)")]
struct Cli {
    #[command(flatten)]
    stage: StageArgs,
    /// Tracking law.
    #[arg(long, value_parser = |s: &str| ControllerKind::from_name(s).ok_or(format!("unknown controller `{s}`")))]
    controller: Option<ControllerKind>,
    /// The fault.
    #[arg(long, value_enum)]
    fault: Fault,
    /// Simulated time at which the fault starts, s.
    #[arg(long = "at-s")]
    at_s: f64,
    /// Commands affected.
    #[arg(long, default_value_t = 1)]
    cycles: u64,
}

struct Inject {
    fault: Fault,
    at_s: f64,
    left: u64,
}

impl Hook<TorqueCommand> for Inject {
    fn before_send(&mut self, c: &mut TorqueCommand) -> HookAction {
        if c.t_sim_s + 1e-9 < self.at_s || self.left == 0 {
            return HookAction::Send;
        }
        self.left -= 1;
        match self.fault {
            Fault::Late => HookAction::DelayNs(800_000),
            Fault::Missing => HookAction::Drop,
            Fault::Nan => {
                c.tau_con_nm = [f64::NAN, c.tau_con_nm[1]];
                HookAction::Send
            }
            Fault::Huge => {
                c.tau_con_nm = [1e6, -1e6];
                HookAction::Send
            }
            Fault::Saturate => {
                c.tau_con_nm[0] = 100.0;
                HookAction::Send
            }
            Fault::Rom => {
                c.tau_con_nm[1] = 40.0;
                HookAction::Send
            }
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    stage::init_logging(&cli.stage.log);
    let mut hook = Inject { fault: cli.fault, at_s: cli.at_s, left: cli.cycles };
    let args = ProcessArgs { stage: cli.stage, controller: cli.controller, spin: false };
    match run(args, &mut hook, "exo-controller") {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("exo-faulty-controller: {e:#}");
            ExitCode::from(exit::FAILURE)
        }
    }
}
