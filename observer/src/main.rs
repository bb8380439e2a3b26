//! `exo-observer`: the HTMO as a process. Waits for each joint state (event wake-up, or
//! busy polling with `--spin`), answers it with the torque estimate T_o, and reports its
//! health every 100 ms.
//!
//! Exit codes: 0 stopped by SIGINT/SIGTERM, 1 runtime failure, 2 bad command line or
//! scenario.

use anyhow::Result;
use clap::Parser;
use exo_observer::stage::ObserverStage;
use exo_shared::ipc::Ipc;
use exo_shared::rt;
use exo_shared::services::{ESTIMATE, STATE};
use exo_shared::stage::{EventLog, Heartbeat, StageArgs, StageEvent, exit};
use exo_shared::timing::LatencyPair;
use exo_shared::wire::{JointState, MissKind, ProcessKind, StageState, TorqueEstimate};
use exo_shared::{alloc, shutdown, stage};
use std::process::ExitCode;

#[global_allocator]
static ALLOC: alloc::CountingAllocator = alloc::CountingAllocator;

/// Samples after which the cycle counts as steady state for the allocation check.
const WARM_UP: u64 = 100;

#[derive(Parser, Debug)]
#[command(
    name = "exo-observer",
    version,
    about = "The human torque-momentum observer (HTMO) stage of the exo-aan pipeline"
)]
struct Cli {
    #[command(flatten)]
    stage: StageArgs,
    /// Busy-poll for states instead of sleeping on event wake-ups (benchmarks; refuses
    /// SCHED_FIFO, which would starve the CPU).
    #[arg(long)]
    spin: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    stage::init_logging(&cli.stage.log);
    stage::exit_code("exo-observer", run(cli))
}

fn run(mut cli: Cli) -> Result<u8> {
    let scenario = match cli.stage.scenario() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("exo-observer: {e}");
            return Ok(exit::USAGE);
        }
    };
    if let Err(e) = cli.stage.check() {
        eprintln!("exo-observer: {e}");
        return Ok(exit::USAGE);
    }
    if cli.spin && cli.stage.fifo.is_some() {
        tracing::warn!("exo-observer: --spin with SCHED_FIFO would starve its CPU: running SCHED_OTHER");
        cli.stage.fifo = None;
    }
    shutdown::install()?;
    let budget_ns = (scenario.pipeline.observer_budget_us * 1e3) as u64;

    let ipc = Ipc::new(&cli.stage.prefix, "exo-observer")?;
    let states = ipc.subscriber::<JointState>(&STATE, 1)?;
    let estimates = ipc.publisher::<TorqueEstimate>(&ESTIMATE)?;
    let mut hb = Heartbeat::new(&ipc, ProcessKind::Observer)?;
    let mut stage = ObserverStage::for_scenario(&scenario);
    let (_rt, rt_report) = stage::apply_rt("exo-observer", &cli.stage.rt());
    let mut log = EventLog::start("observer");
    let (mut compute, mut input) = (LatencyPair::default(), LatencyPair::default());
    hb.state(StageState::Ready, rt::now_ns());
    tracing::info!("exo-observer: ready on {}/{}", cli.stage.prefix, STATE.name);

    let mut t_sim = 0.0;
    let mut hot = false;
    let mut last_input_ns = 0;
    while !shutdown::termination_requested() {
        let got = states.wait_latest(cli.spin, hb.wait_until(last_input_ns))?;
        if let Some(s) = got {
            let t_rx = rt::now_ns();
            last_input_ns = t_rx;
            input.record(t_rx.saturating_sub(s.stamp_ns));
            if let Some(mut e) = stage.on_state(&s) {
                let t_done = rt::now_ns();
                e.compute_ns = t_done - t_rx;
                e.stamp_ns = t_done;
                estimates.send(e)?;
                compute.record(e.compute_ns);
                if e.compute_ns > budget_ns {
                    stage.misses_mut().add(MissKind::BudgetOverrun);
                }
                t_sim = s.t_sim_s;
                if hb.health.state != StageState::Running as u32 {
                    hb.health.state = StageState::Running as u32;
                    log.push(StageEvent {
                        t_sim_s: t_sim,
                        what: "first state answered (seq, 0)",
                        a: s.seq,
                        b: 0,
                        warn: false,
                    });
                }
            }
            if !hot && stage.handled() >= WARM_UP {
                hot = true;
                alloc::set_thread_hot(true);
            }
        }
        hb.beat_stage(rt::now_ns(), last_input_ns, t_sim, stage.handled(), stage.misses(), &mut compute, &mut input);
    }
    alloc::set_thread_hot(false);
    hb.state(StageState::Stopping, rt::now_ns());
    tracing::info!(
        "exo-observer: stopping after {} samples ({} misses), signal {:?}",
        stage.handled(),
        stage.misses().total(),
        shutdown::which()
    );
    if let Some(path) = &cli.stage.summary {
        let summary = serde_json::json!({
            "process": "observer",
            "cycles": stage.handled(),
            "misses": stage.misses().to_json(),
            "compute_ns": compute.total.to_json(),
            "input_latency_ns": input.total.to_json(),
            "hot_allocations": alloc::hot_allocations(),
            "iceoryx2_loan_allocations": alloc::ipc_allocations(),
            "events_dropped": log.dropped(),
            "rt": { "applied": rt_report.applied, "warnings": rt_report.warnings },
            "exit": "signal",
        });
        stage::write_summary(path, &summary)?;
    }
    Ok(exit::OK)
}
