//! `exo-controller`: the target trajectory and the tracking law as a process. Wakes on
//! each torque estimate, pairs it with the joint state it answers, publishes the motor
//! torque command, and reports its health every 100 ms.
//!
//! Exit codes: 0 stopped by SIGINT/SIGTERM, 1 runtime failure (including a singular
//! target trajectory), 2 bad command line or scenario.

use clap::Parser;
use exo_controller::process::{ProcessArgs, run};
use exo_shared::serve::NoHook;
use exo_shared::{alloc, stage};
use std::process::ExitCode;

#[global_allocator]
static ALLOC: alloc::CountingAllocator = alloc::CountingAllocator;

fn main() -> ExitCode {
    let args = ProcessArgs::parse();
    stage::init_logging(&args.stage.log);
    stage::exit_code("exo-controller", run(args, &mut NoHook, "exo-controller"))
}
