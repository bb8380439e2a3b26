//! `exo-observer`: the HTMO as a process. Waits for each joint state (event wake-up, or
//! bounded busy polling with `--spin`), answers it with the torque estimate T_o, and
//! reports its health every 100 ms. The cycle is [`exo_shared::serve`]; the stage is
//! [`ObserverStage`].
//!
//! Exit codes: 0 stopped by SIGINT/SIGTERM, 1 runtime failure, 2 bad command line or
//! scenario.

use anyhow::Result;
use clap::Parser;
use exo_observer::stage::ObserverStage;
use exo_shared::ipc::Ipc;
use exo_shared::rt;
use exo_shared::serve::{NoHook, ServeConfig, serve};
use exo_shared::services::{ESTIMATE, STATE};
use exo_shared::stage::{EventLog, Heartbeat, StageArgs, exit};
use exo_shared::wire::{JointState, ProcessKind, StageState, TorqueEstimate};
use exo_shared::{alloc, shutdown, stage};
use std::process::ExitCode;

#[global_allocator]
static ALLOC: alloc::CountingAllocator = alloc::CountingAllocator;

#[derive(Parser, Debug)]
#[command(
    name = "exo-observer",
    version,
    about = "The human torque-momentum observer (HTMO) stage of the exo-aan pipeline"
)]
struct Cli {
    #[command(flatten)]
    stage: StageArgs,
    /// Busy-poll for states (bounded, around each state's expected arrival) instead of
    /// sleeping on event wake-ups (benchmarks; refuses SCHED_FIFO).
    #[arg(long)]
    spin: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    stage::init_logging(&cli.stage.log);
    stage::exit_code("exo-observer", run(cli))
}

fn run(mut cli: Cli) -> Result<u8> {
    let scenario = match cli.stage.load() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("exo-observer: {e}");
            return Ok(exit::USAGE);
        }
    };
    let wait = cli.stage.wait_mode("exo-observer", cli.spin);
    shutdown::install()?;

    let ipc = Ipc::with_events(&cli.stage.prefix, "exo-observer", scenario.pipeline.event)?;
    let states = ipc.subscriber::<JointState>(&STATE, 1)?;
    let estimates = ipc.publisher::<TorqueEstimate>(&ESTIMATE)?;
    let mut hb = Heartbeat::new(&ipc, ProcessKind::Observer)?;
    let mut stage = ObserverStage::for_scenario(&scenario);
    let (_rt, rt_report) = stage::apply_rt("exo-observer", &cli.stage.rt());
    let mut log = EventLog::start("observer");
    hb.state(StageState::Ready, rt::now_ns());
    tracing::info!("exo-observer: ready on {}/{}", cli.stage.prefix, STATE.name);

    let cfg = ServeConfig { wait, period_ns: scenario.period_ns() };
    let served = serve(&mut stage, &states, &estimates, &mut hb, &mut log, &mut NoHook, cfg);
    hb.state(StageState::Stopping, rt::now_ns());
    tracing::info!(
        "exo-observer: stopping after {} samples ({} misses): {}",
        stage.handled(),
        stage.misses().total(),
        served.exit()
    );
    if let Some(path) = &cli.stage.summary {
        let mut summary = served.summary(stage.handled(), stage.misses());
        summary["process"] = "observer".into();
        stage::add_process_keys(&mut summary, &rt_report, log.dropped());
        stage::write_summary(path, &summary)?;
    }
    Ok(if served.failure.is_some() { exit::FAILURE } else { exit::OK })
}
