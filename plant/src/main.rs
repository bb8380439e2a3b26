//! `exo-plant`: the simulated wearer + exoskeleton as a process, and the pipeline's
//! clock.
//!
//! Real-time mode (default): absolute-deadline 1 kHz cycles (`clock_nanosleep`,
//! `TIMER_ABSTIME`). Cycle k: publish the joint state s_k; wait for the command
//! answering s_k until `pipeline.command_budget_us` after the cycle's start; apply it
//! (or the miss policy's torque) over [k, k+1); integrate; sleep until k+1. Cycle 0 is
//! a handshake: it waits (up to `pipeline.ready_timeout_s`) for its first command, and
//! the periodic clock starts after it.
//!
//! Lock-step mode (`--lockstep`): no clock; each cycle waits for its command (up to
//! `pipeline.lockstep_timeout_s`, re-publishing its state every 100 ms for peers that
//! start late), so a run goes as fast as the IPC allows and its trace is bit-identical
//! to `exo-sim run`.
//!
//! Readiness: before cycle 0 the plant waits for heartbeats in state ready/running from
//! an observer and a controller (up to `pipeline.ready_timeout_s`).
//!
//! Exit codes: 0 the run's duration completed or SIGINT/SIGTERM, 1 runtime failure,
//! 2 bad command line or scenario, 3 peers not ready / lock-step got no command,
//! 4 the simulation diverged, 5 a fatal fault of the safety envelope.

use anyhow::{Context, Result};
use clap::Parser;
use exo_plant::stage::{Offer, PlantStage, Stop};
use exo_shared::ipc::{Ipc, Poll, Rx, Tx};
use exo_shared::rt::{self, Sleep, Wait};
use exo_shared::services::{COMMAND, HEALTH, MONITOR_BUFFER, STATE, TRUTH};
use exo_shared::stage::{EventLog, Heartbeat, StageArgs, StageEvent, exit};
use exo_shared::timing::{Latency, LatencyPair};
use exo_shared::trace::{PlantMode, TraceSink};
use exo_shared::wire::{Health, JointState, MissKind, PlantTruth, ProcessKind, StageState, TorqueCommand};
use exo_shared::{alloc, shutdown, stage};
use std::path::PathBuf;
use std::process::ExitCode;

#[global_allocator]
static ALLOC: alloc::CountingAllocator = alloc::CountingAllocator;

/// Cycles after which the cycle counts as steady state for the allocation check.
const WARM_UP: u64 = 100;
/// Rows the trace ring holds (≈ 65 s at 1 kHz; the writer keeps up by far).
const TRACE_RING: usize = 1 << 16;
/// Re-publication period of a waiting state, ns.
const REPUBLISH_NS: u64 = 100_000_000;

#[derive(Parser, Debug)]
#[command(name = "exo-plant", version, about = "The simulated wearer + exoskeleton and clock of the exo-aan pipeline")]
struct Cli {
    #[command(flatten)]
    stage: StageArgs,
    /// Lock-step: advance only when the command of the current cycle has arrived (no clock).
    #[arg(long)]
    lockstep: bool,
    /// Write the trace CSV here (exo-sim's columns), from a writer thread.
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// Simulated duration, s [default: the scenario's run.duration_s].
    #[arg(long = "duration-s", value_name = "S", allow_negative_numbers = true)]
    duration_s: Option<f64>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    stage::init_logging(&cli.stage.log);
    stage::exit_code("exo-plant", run(cli))
}

/// How the run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum End {
    Completed,
    Signal,
    PeersNotReady,
    LockstepTimeout,
    Diverged,
    Fatal,
}

impl End {
    fn name(self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::Signal => "signal",
            Self::PeersNotReady => "peers-not-ready",
            Self::LockstepTimeout => "lockstep-timeout",
            Self::Diverged => "diverged",
            Self::Fatal => "fatal-fault",
        }
    }
    fn code(self) -> u8 {
        match self {
            Self::Completed | Self::Signal => exit::OK,
            Self::PeersNotReady | Self::LockstepTimeout => exit::PEERS,
            Self::Diverged => exit::DIVERGED,
            Self::Fatal => exit::FATAL,
        }
    }
}

/// The plant's ports.
struct Ports {
    states: Tx<JointState>,
    commands: Rx<TorqueCommand>,
    truth: Tx<PlantTruth>,
    health: Poll<Health>,
}

fn run(cli: Cli) -> Result<u8> {
    let mut scenario = match cli.stage.scenario() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("exo-plant: {e}");
            return Ok(exit::USAGE);
        }
    };
    if let Some(d) = cli.duration_s {
        if !(d.is_finite() && d > 0.0 && d <= 1e6) {
            eprintln!("exo-plant: --duration-s {d}: must be a number of seconds > 0 and ≤ 1e6");
            return Ok(exit::USAGE);
        }
        scenario.run.duration_s = d;
    }
    if let Err(e) = cli.stage.check() {
        eprintln!("exo-plant: {e}");
        return Ok(exit::USAGE);
    }
    if let Some(Err(e)) = cli.trace.as_ref().map(|p| stage::check_output_path("--trace", p)) {
        eprintln!("exo-plant: {e}");
        return Ok(exit::USAGE);
    }
    shutdown::install()?;

    let ipc = Ipc::new(&cli.stage.prefix, "exo-plant")?;
    let ports = Ports {
        states: ipc.publisher::<JointState>(&STATE)?,
        commands: ipc.subscriber::<TorqueCommand>(&COMMAND, 1)?,
        truth: ipc.publisher::<PlantTruth>(&TRUTH)?,
        health: ipc.poller::<Health>(&HEALTH, MONITOR_BUFFER)?,
    };
    let mut hb = Heartbeat::new(&ipc, ProcessKind::Plant)?;
    let mut stage = PlantStage::new(&scenario)?;
    let mut sink = match &cli.trace {
        Some(p) => Some(TraceSink::create(p, TRACE_RING).with_context(|| format!("creating {}", p.display()))?),
        None => None,
    };
    let (_rt, rt_report) = stage::apply_rt("exo-plant", &cli.stage.rt());
    let mut log = EventLog::start("plant");
    hb.state(StageState::Ready, rt::now_ns());

    let mut l = Loop {
        lockstep: cli.lockstep,
        period_ns: (scenario.run.control_period_s * 1e9).round() as u64,
        budget_ns: (scenario.pipeline.command_budget_us * 1e3) as u64,
        own_budget_ns: ((scenario.run.control_period_s * 1e6 - scenario.pipeline.command_budget_us) * 1e3) as u64,
        late_ns: (scenario.pipeline.late_start_us * 1e3) as u64,
        ready_timeout_ns: (scenario.pipeline.ready_timeout_s * 1e9) as u64,
        lockstep_timeout_ns: (scenario.pipeline.lockstep_timeout_s * 1e9) as u64,
        s2a: LatencyPair::default(),
        hop: LatencyPair::default(),
        compute: LatencyPair::default(),
        lateness: Latency::new(),
    };
    let started = rt::now_ns();
    let end = match wait_for_peers(&ports.health, &mut hb, l.ready_timeout_ns) {
        false => End::PeersNotReady,
        true => {
            tracing::info!(
                "exo-plant: peers ready; {} mode, {} cycles of {} µs",
                if l.lockstep { "lock-step" } else { "real-time" },
                scenario.steps(),
                l.period_ns / 1000
            );
            l.cycles(&scenario, &ports, &mut stage, &mut hb, &mut log, &mut sink)
        }
    };
    let wall_s = (rt::now_ns() - started) as f64 * 1e-9;
    alloc::set_thread_hot(false);
    hb.health.state = StageState::Stopping as u32;
    hb.health.faults = stage.faults().as_array();
    hb.health.fault_grades = stage.faults().by_grade();
    hb.publish(rt::now_ns());
    let (rows_written, rows_dropped) = match sink {
        Some(s) => {
            let dropped = s.dropped();
            (s.finish().context("writing the trace")?, dropped)
        }
        None => (0, 0),
    };
    let c = stage.counts();
    tracing::info!(
        "exo-plant: {} after {} cycles in {:.2} s: {} in time, {} misses, {} safe-mode entries; sense→actuate p50 {} µs, p99 {} µs",
        end.name(),
        c.published,
        wall_s,
        c.in_time,
        stage.misses().total(),
        stage.policy().safe_entries(),
        l.s2a.total.percentile(50.0) / 1000,
        l.s2a.total.percentile(99.0) / 1000
    );
    if let Some(path) = &cli.stage.summary {
        let m = stage.misses();
        let summary = serde_json::json!({
            "process": "plant",
            "mode": if l.lockstep { "lockstep" } else { "realtime" },
            "cycles": c.published,
            "published": c.published,
            "in_time": c.in_time,
            "misses": m.to_json(),
            "accounted": c.in_time + m.get(MissKind::CommandLate) + m.get(MissKind::CommandMissing) + m.get(MissKind::CommandInvalid),
            "safe_mode_entries": stage.policy().safe_entries(),
            "faults": stage.faults().to_json(),
            "rearms": stage.policy().rearms(),
            "mode_cycles": {
                "tracking": c.mode_cycles[PlantMode::Tracking.code() as usize],
                "hold": c.mode_cycles[PlantMode::Hold.code() as usize],
                "safe": c.mode_cycles[PlantMode::Safe.code() as usize],
                "disarmed": c.mode_cycles[PlantMode::Disarmed.code() as usize],
            },
            "sense_to_actuate_ns": l.s2a.total.to_json(),
            "command_hop_ns": l.hop.total.to_json(),
            "compute_ns": l.compute.total.to_json(),
            "wake_lateness_ns": l.lateness.to_json(),
            "wall_time_s": wall_s,
            "steps_per_s": c.published as f64 / wall_s.max(1e-9),
            "simulated_s": stage.plant().time_s(),
            "trace_rows_written": rows_written,
            "trace_rows_dropped": rows_dropped,
            "hot_allocations": alloc::hot_allocations(),
            "iceoryx2_loan_allocations": alloc::ipc_allocations(),
            "events_dropped": log.dropped(),
            "rt": { "applied": rt_report.applied, "warnings": rt_report.warnings },
            "exit": end.name(),
            "exit_code": end.code(),
        });
        stage::write_summary(path, &summary)?;
    }
    Ok(end.code())
}

/// Waits for ready/running heartbeats from an observer and a controller.
fn wait_for_peers(health: &Poll<Health>, hb: &mut Heartbeat, timeout_ns: u64) -> bool {
    let deadline = rt::now_ns() + timeout_ns;
    let (mut observer, mut controller) = (false, false);
    let mut last_log = rt::now_ns();
    while rt::now_ns() < deadline && !shutdown::termination_requested() {
        let _ = health.drain(|h| {
            let up = matches!(h.stage_state(), Some(StageState::Ready | StageState::Running));
            match h.process_kind() {
                Some(ProcessKind::Observer) => observer = up,
                Some(ProcessKind::Controller) => controller = up,
                _ => {}
            }
        });
        if observer && controller {
            return true;
        }
        let now = rt::now_ns();
        if hb.due(now) {
            hb.publish(now);
        }
        if now - last_log > 5_000_000_000 {
            tracing::info!("exo-plant: waiting for peers (observer ready: {observer}, controller ready: {controller})");
            last_log = now;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    if !shutdown::termination_requested() {
        tracing::error!(
            "exo-plant: peers not ready after {} s (observer ready: {observer}, controller ready: {controller})",
            timeout_ns / 1_000_000_000
        );
    }
    false
}

/// The cycle loop and its timing state.
struct Loop {
    lockstep: bool,
    period_ns: u64,
    budget_ns: u64,
    own_budget_ns: u64,
    late_ns: u64,
    ready_timeout_ns: u64,
    lockstep_timeout_ns: u64,
    s2a: LatencyPair,
    hop: LatencyPair,
    compute: LatencyPair,
    lateness: Latency,
}

/// What the wait for a cycle's command ended with.
enum Waited {
    Got,
    Deadline,
    Timeout,
    Signal,
}

impl Loop {
    fn cycles(
        &mut self,
        scenario: &exo_shared::Scenario,
        ports: &Ports,
        stage: &mut PlantStage,
        hb: &mut Heartbeat,
        log: &mut EventLog,
        sink: &mut Option<TraceSink>,
    ) -> End {
        let total = scenario.steps();
        let mut next = 0u64;
        for cycle in 0..total {
            if shutdown::termination_requested() {
                return End::Signal;
            }
            let clocked = !self.lockstep && cycle > 0;
            if clocked {
                // Absolute deadlines: next += period keeps the mean period exact; a
                // wake-up later than a whole period re-anchors the schedule instead of
                // bursting through the missed cycles.
                loop {
                    match rt::sleep_until_ns(next) {
                        Sleep::Reached => break,
                        Sleep::Interrupted if shutdown::termination_requested() => return End::Signal,
                        Sleep::Interrupted => {}
                    }
                }
            }
            let t_start = rt::now_ns();
            if clocked {
                let late = t_start.saturating_sub(next);
                self.lateness.record(late);
                if late > self.late_ns {
                    stage.misses_mut().add(MissKind::LateStart);
                }
                if late > self.period_ns {
                    next = t_start;
                }
            }
            // Commands that arrive now answer earlier cycles: late.
            let _ = ports.commands.drain(|c| {
                stage.offer(c);
            });
            let mut st = stage.begin();
            st.stamp_ns = rt::now_ns();
            if ports.states.send(st).is_err() {
                return End::Signal;
            }
            let t_pub = st.stamp_ns;
            let waited = if clocked {
                self.wait_command(ports, stage, Some(t_pub + self.budget_ns), None, &mut st)
            } else {
                let limit = if self.lockstep { self.lockstep_timeout_ns } else { self.ready_timeout_ns };
                self.wait_command(ports, stage, None, Some(t_pub + limit), &mut st)
            };
            let t_cmd = rt::now_ns();
            match waited {
                Waited::Signal => return End::Signal,
                Waited::Timeout => {
                    alloc::set_thread_hot(false);
                    tracing::error!(
                        "exo-plant: no command for cycle {cycle} within {} s",
                        if self.lockstep { self.lockstep_timeout_ns } else { self.ready_timeout_ns } / 1_000_000_000
                    );
                    return if self.lockstep { End::LockstepTimeout } else { End::PeersNotReady };
                }
                Waited::Got | Waited::Deadline => {}
            }
            let s2a = if stage.has_command() {
                let ns = t_cmd - t_pub;
                // The handshake cycle (0) waits for peers without a deadline; it is not a
                // latency of the running loop, so it stays out of the histogram.
                if clocked || self.lockstep {
                    self.s2a.record(ns);
                }
                ns
            } else {
                0
            };
            let was = stage.mode();
            let done = match stage.finish() {
                Ok(c) => c,
                Err(stop) => {
                    // The loop ends here: its error report may allocate.
                    alloc::set_thread_hot(false);
                    tracing::error!("exo-plant: {stop}");
                    return match stop {
                        Stop::Diverged(_) => End::Diverged,
                        Stop::Fatal { .. } => End::Fatal,
                    };
                }
            };
            if done.decision.mode != was {
                let (what, warn) = match done.decision.mode {
                    PlantMode::Safe => ("entered safe mode (cycle, misses in a row)", true),
                    PlantMode::Tracking if was == PlantMode::Safe => ("re-armed (cycle, rearms)", false),
                    PlantMode::Hold => ("holding the last command (cycle, misses)", true),
                    _ => ("tracking (cycle, 0)", false),
                };
                log.push(StageEvent {
                    t_sim_s: done.row.t_s,
                    what,
                    a: cycle,
                    b: if done.decision.mode == PlantMode::Tracking {
                        stage.policy().rearms()
                    } else {
                        stage.misses().total()
                    },
                    warn,
                });
            }
            let t_now = rt::now_ns();
            let _ = ports.truth.send(PlantTruth::from_row(cycle, t_now, &done.row, done.tau_crt_true, s2a));
            if let Some(s) = sink.as_mut() {
                s.push(done.row);
            }
            let own = t_now - t_cmd;
            self.compute.record(own);
            if clocked && own > self.own_budget_ns {
                stage.misses_mut().add(MissKind::BudgetOverrun);
            }
            if hb.due(t_now) {
                let c = *stage.counts();
                let h = &mut hb.health;
                h.state = if stage.mode() == PlantMode::Safe { StageState::Safe } else { StageState::Running } as u32;
                h.t_sim_s = done.row.t_s;
                h.cycles = c.published;
                h.misses = stage.misses().as_array();
                h.safe_mode_entries = stage.policy().safe_entries();
                h.rearms = stage.policy().rearms();
                h.mode_cycles = c.mode_cycles;
                h.faults = stage.faults().as_array();
                h.fault_grades = stage.faults().by_grade();
                h.compute = self.compute.take_window();
                h.input_latency = self.hop.take_window();
                h.sense_to_actuate = self.s2a.take_window();
                hb.publish(t_now);
            }
            if cycle == WARM_UP {
                alloc::set_thread_hot(true);
            }
            // The clock starts after the handshake cycle (and is unused in lock-step).
            next = if clocked { next + self.period_ns } else { rt::now_ns() + self.period_ns };
        }
        End::Completed
    }

    /// Waits for the command answering the current cycle until `deadline` (real-time)
    /// or, without a deadline, until `give_up` while re-publishing the state every
    /// 100 ms.
    fn wait_command(
        &mut self,
        ports: &Ports,
        stage: &mut PlantStage,
        deadline: Option<u64>,
        give_up: Option<u64>,
        st: &mut JointState,
    ) -> Waited {
        let mut republish = rt::now_ns() + REPUBLISH_NS;
        loop {
            let mut hop = 0;
            let _ = ports.commands.drain(|c| {
                if stage.offer(c) == Offer::Taken {
                    hop = rt::now_ns().saturating_sub(c.stamp_ns);
                }
            });
            if stage.has_command() {
                if deadline.is_some_and(|d| rt::now_ns() > d) {
                    // Woken after the budget (a stall): the command is late, not applied.
                    stage.expire();
                    return Waited::Deadline;
                }
                self.hop.record(hop);
                return Waited::Got;
            }
            let until = deadline.unwrap_or(republish);
            match rt::wait_readable_until(ports.commands.fd(), Some(until)) {
                Wait::Readable => ports.commands.clear_events(),
                Wait::Interrupted if shutdown::termination_requested() => return Waited::Signal,
                Wait::Interrupted => {}
                Wait::Timeout if deadline.is_some() => {
                    // One last look: a command that landed at the deadline is late too.
                    let _ = ports.commands.drain(|c| {
                        stage.offer(c);
                    });
                    stage.expire();
                    return Waited::Deadline;
                }
                Wait::Timeout => {
                    let now = rt::now_ns();
                    if give_up.is_some_and(|g| now >= g) {
                        return Waited::Timeout;
                    }
                    if shutdown::termination_requested() {
                        return Waited::Signal;
                    }
                    st.stamp_ns = now;
                    let _ = ports.states.send(*st);
                    republish = now + REPUBLISH_NS;
                }
            }
        }
    }
}
