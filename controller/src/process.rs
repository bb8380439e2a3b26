//! The controller process's loop, shared by `exo-controller` and by test tools that
//! inject faults into its output ([`CommandHook`]): wait for each estimate, pair it with
//! its state, compute, publish, report health every 100 ms.

use crate::stage::ControllerStage;
use anyhow::Result;
use exo_shared::ipc::Ipc;
use exo_shared::params::ControllerKind;
use exo_shared::rt;
use exo_shared::services::{COMMAND, ESTIMATE, STATE};
use exo_shared::stage::{EventLog, Heartbeat, StageArgs, StageEvent, exit};
use exo_shared::timing::LatencyPair;
use exo_shared::wire::{JointState, MissKind, ProcessKind, StageState, TorqueCommand, TorqueEstimate};
use exo_shared::{alloc, shutdown, stage};

/// Samples after which the cycle counts as steady state for the allocation check.
const WARM_UP: u64 = 100;

/// What the controller process is asked to do.
#[derive(Debug, Clone)]
pub struct ProcessArgs {
    /// The common stage flags.
    pub stage: StageArgs,
    /// Law override.
    pub controller: Option<ControllerKind>,
    /// Busy-poll instead of event wake-ups.
    pub spin: bool,
}

/// What to do with a command just before it is published.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HookAction {
    /// Publish it.
    Send,
    /// Do not publish it.
    Drop,
    /// Publish it after this many nanoseconds.
    DelayNs(u64),
}

/// A filter on the published commands (fault injection in tests; `exo-controller`
/// uses [`NoHook`]).
pub trait CommandHook {
    /// May change the command; decides whether and when it goes out.
    fn before_send(&mut self, cmd: &mut TorqueCommand) -> HookAction;
}

/// Publishes every command unchanged.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoHook;

impl CommandHook for NoHook {
    #[inline]
    fn before_send(&mut self, _cmd: &mut TorqueCommand) -> HookAction {
        HookAction::Send
    }
}

/// Runs the controller process until SIGINT/SIGTERM; returns the exit code
/// (`exo_shared::stage::exit`). `name` is the process name in logs and iceoryx2.
pub fn run(mut cli: ProcessArgs, hook: &mut dyn CommandHook, name: &str) -> Result<u8> {
    let scenario = match cli.stage.scenario() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{name}: {e}");
            return Ok(exit::USAGE);
        }
    };
    if let Err(e) = cli.stage.check() {
        eprintln!("{name}: {e}");
        return Ok(exit::USAGE);
    }
    if cli.spin && cli.stage.fifo.is_some() {
        tracing::warn!("{name}: --spin with SCHED_FIFO would starve its CPU: running SCHED_OTHER");
        cli.stage.fifo = None;
    }
    shutdown::install()?;
    let kind = cli.controller.unwrap_or(scenario.run.controller);
    let budget_ns = (scenario.pipeline.controller_budget_us * 1e3) as u64;

    let ipc = Ipc::new(&cli.stage.prefix, name)?;
    let states = ipc.subscriber::<JointState>(&STATE, 1)?;
    let estimates = ipc.subscriber::<TorqueEstimate>(&ESTIMATE, 1)?;
    let commands = ipc.publisher::<TorqueCommand>(&COMMAND)?;
    let mut hb = Heartbeat::new(&ipc, ProcessKind::Controller)?;
    hb.health.controller = kind.code();
    let mut stage = ControllerStage::new(scenario, kind);
    stage.prepare()?;
    let (_rt, rt_report) = stage::apply_rt(name, &cli.stage.rt());
    let mut log = EventLog::start("controller");
    let (mut compute, mut input) = (LatencyPair::default(), LatencyPair::default());
    hb.state(StageState::Ready, rt::now_ns());
    tracing::info!("{name}: {kind} ready on {}/{}", cli.stage.prefix, ESTIMATE.name);

    let mut t_sim = 0.0;
    let mut hot = false;
    let mut failure = None;
    let mut last_input_ns = 0;
    while !shutdown::termination_requested() {
        let got = estimates.wait_latest(cli.spin, hb.wait_until(last_input_ns))?;
        if let Some(e) = got {
            let t_rx = rt::now_ns();
            last_input_ns = t_rx;
            input.record(t_rx.saturating_sub(e.stamp_ns));
            if let Some(s) = states.latest()? {
                stage.on_state(&s);
            }
            match stage.on_estimate(&e) {
                Ok(Some(mut c)) => {
                    let t_done = rt::now_ns();
                    c.compute_ns = t_done - t_rx;
                    match hook.before_send(&mut c) {
                        HookAction::Send => {}
                        HookAction::Drop => continue,
                        HookAction::DelayNs(ns) => std::thread::sleep(std::time::Duration::from_nanos(ns)),
                    }
                    c.stamp_ns = rt::now_ns();
                    commands.send(c)?;
                    compute.record(c.compute_ns);
                    if c.compute_ns > budget_ns {
                        stage.misses_mut().add(MissKind::BudgetOverrun);
                    }
                    t_sim = c.t_sim_s;
                    if hb.health.state != StageState::Running as u32 {
                        hb.health.state = StageState::Running as u32;
                        log.push(StageEvent {
                            t_sim_s: t_sim,
                            what: "first command sent (state seq, mode)",
                            a: c.state_seq,
                            b: u64::from(c.mode),
                            warn: false,
                        });
                    }
                }
                Ok(None) => {}
                Err(err) => {
                    failure = Some(err);
                    break;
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
    let exit_reason = match &failure {
        Some(e) => format!("failure: {e}"),
        None => "signal".to_owned(),
    };
    tracing::info!(
        "exo-controller: stopping after {} commands ({} misses): {exit_reason}",
        stage.handled(),
        stage.misses().total()
    );
    if let Some(path) = &cli.stage.summary {
        let summary = serde_json::json!({
            "process": "controller",
            "controller": kind.name(),
            "cycles": stage.handled(),
            "misses": stage.misses().to_json(),
            "compute_ns": compute.total.to_json(),
            "input_latency_ns": input.total.to_json(),
            "hot_allocations": alloc::hot_allocations(),
            "iceoryx2_loan_allocations": alloc::ipc_allocations(),
            "events_dropped": log.dropped(),
            "rt": { "applied": rt_report.applied, "warnings": rt_report.warnings },
            "exit": exit_reason,
        });
        stage::write_summary(path, &summary)?;
    }
    Ok(if failure.is_some() { exit::FAILURE } else { exit::OK })
}
