//! `exo-bench-node --role ROLE`: the benchmark's own processes, next to the real stage
//! binaries (which the benchmark runs as they are for the iceoryx2 pipeline).
//!
//! | role | what | transport |
//! |---|---|---|
//! | `plant`, `observer`, `controller` | the pipeline's stages — the same stage objects ([`PlantStage`], [`ObserverStage`], [`ControllerStage`]) and loops as `exo-plant`, `exo-observer`, `exo-controller` | `--transport uds` (Unix datagrams, [`crate::bench::uds`]) or `iox` (iceoryx2, the pipeline's services) |
//! | `chain-head`, `chain-hop1`, `chain-hop2` | floor (b): a bare three-hop event chain with the pipeline's payloads (state → estimate → command) and no compute; the head is a 1 kHz clock like the plant | iceoryx2, the pipeline's services and settings |
//! | `timer` | floor (c): a bare 1 kHz absolute-deadline timer loop (like cyclictest) | — |
//! | `compute` | floor (a): the three stages as plain function calls at 1 kHz | — |
//! | `attach` | a read-only monitor stand-in: polls every service at 50 Hz | iceoryx2 |
//! | `stress` | the built-in CPU stressor: one busy thread per CPU at SCHED_OTHER, nice 0 | — |
//!
//! Every timed role takes the stages' placement flags (`--cpu --fifo --mlockall
//! --dma-latency`, applied with [`exo_shared::rt::apply`]) and writes a summary JSON with
//! the stage binaries' keys (`sense_to_actuate_ns`, `command_hop_ns`, `input_latency_ns`,
//! `compute_ns`, `wake_lateness_ns`, `misses`, `cycles`, `rt`) plus `cdf` points.
//!
//! `--wait spin` (observer and controller roles) busy-polls with non-blocking receives
//! instead of sleeping in `ppoll`, in a window around the input's expected arrival that is
//! bounded per input ([`SPIN_MAX_NS`]; see `next_input`), so that a spinner under
//! SCHED_FIFO cannot starve its CPU; the spin loop checks the termination flag on every
//! turn. (An unbounded spinner at SCHED_OTHER, like `exo-observer --spin`, shares its CPU
//! with whatever else runs there — on this shared VM a build in another cgroup took half
//! of it and 70 % of the cycles missed; nice does not help across cgroups.)
//!
//! Like `exo-plant`, the benchmark's clocked roles leave the handshake cycle 0 (which
//! waits for the peers without a deadline) out of their latency histograms.
//!
//! Exit codes: 0 done (duration reached or SIGINT/SIGTERM), 1 runtime failure, 2 bad
//! command line, 3 the peers never answered (30 s), 4 the plant diverged.

use crate::bench::stats::cdf_json;
use crate::bench::uds::{Addr, Dgram, Fanout};
use crate::staged::{Cut, StagedLoop};
use exo_controller::process::Paired;
use exo_controller::stage::ControllerStage;
use exo_observer::stage::ObserverStage;
use exo_plant::cycle::{self, Clock, Ports, Timing, Unscripted};
use exo_plant::stage::PlantStage;
use exo_shared::ipc::{Ipc, IpcError};
use exo_shared::rt::{self, RtConfig, RtReport, Wait};
use exo_shared::serve::{NoHook, Responder, ServeConfig, serve};
use exo_shared::services::{
    COMMAND, ESTIMATE, HEALTH, MONITOR_BUFFER, STATE, TRUTH, TRUTH_MONITOR_BUFFER, validate_prefix,
};
use exo_shared::stage::{EventLog, Heartbeat};
use exo_shared::timing::{Latency, Misses};
use exo_shared::transport::{Discard, Receiver, Sender};
use exo_shared::wire::{
    CommandMode, Health, JointState, MissKind, PlantTruth, ProcessKind, TorqueCommand, TorqueEstimate,
};
use exo_shared::{Command, JointMeasurement, Scenario, shutdown};
use nalgebra::Vector2;
use std::path::PathBuf;

/// Exit codes of `exo-bench-node`: the stages' own (0 done, 1 failure, 2 usage, 3 the
/// peers never answered the handshake, 4 the plant diverged).
pub use exo_shared::stage::exit;

/// Which process to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Role {
    /// The plant (`--transport`).
    Plant,
    /// The observer (`--transport`).
    Observer,
    /// The controller (`--transport`).
    Controller,
    /// Floor (b): the clock and end of the bare iceoryx2 chain.
    ChainHead,
    /// Floor (b): state → estimate.
    ChainHop1,
    /// Floor (b): estimate → command.
    ChainHop2,
    /// Floor (c): the bare timer loop.
    Timer,
    /// Floor (a): the three stages as function calls.
    Compute,
    /// A read-only monitor stand-in.
    Attach,
    /// The built-in CPU stressor.
    Stress,
}

/// How the observer and controller roles wait for input (the stages' own flag).
pub use exo_shared::transport::WaitMode;

/// Which transport the stage roles use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// iceoryx2, the pipeline's services and settings ([`exo_shared::ipc`]).
    Iox,
    /// Unix datagrams ([`crate::bench::uds`]).
    Uds,
}

impl Transport {
    /// The report's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Iox => "iceoryx2",
            Self::Uds => "uds",
        }
    }
}

/// The command line of `exo-bench-node`.
#[derive(Debug, Clone, clap::Parser)]
#[command(name = "exo-bench-node", version, about = "A process of the exo-aan latency benchmark (services/bench)")]
pub struct NodeArgs {
    /// What to be.
    #[arg(long, value_enum)]
    pub role: Role,
    /// How the observer and controller roles wait for input.
    #[arg(long, value_enum, default_value = "event")]
    pub wait: WaitMode,
    /// The stage roles' transport.
    #[arg(long, value_enum, default_value = "uds")]
    pub transport: Transport,
    /// Run prefix (iceoryx2 services, socket names): 1–40 of A-Z a-z 0-9 _ -.
    #[arg(long)]
    pub prefix: String,
    /// Pin to this CPU.
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// SCHED_FIFO at this priority.
    #[arg(long, value_name = "PRIO")]
    pub fifo: Option<i32>,
    /// Lock all memory.
    #[arg(long)]
    pub mlockall: bool,
    /// Hold /dev/cpu_dma_latency at 0.
    #[arg(long)]
    pub dma_latency: bool,
    /// Run length of the clocked roles (plant, chain-head, timer, compute), s.
    #[arg(long = "duration-s", value_name = "S", default_value_t = 10.0)]
    pub duration_s: f64,
    /// Scenario TOML [default: built-in defaults].
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Write the summary JSON here at exit.
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// Stressor threads [default: one per online CPU].
    #[arg(long)]
    pub threads: Option<usize>,
}

impl NodeArgs {
    fn rt(&self) -> RtConfig {
        RtConfig {
            cpu: self.cpu,
            fifo_priority: self.fifo,
            mlockall: self.mlockall,
            dma_latency_zero: self.dma_latency,
        }
    }
}

/// A failure of a benchmark process.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct NodeError(pub String);

impl From<std::io::Error> for NodeError {
    fn from(e: std::io::Error) -> Self {
        Self(e.to_string())
    }
}

impl From<IpcError> for NodeError {
    fn from(e: IpcError) -> Self {
        Self(e.to_string())
    }
}

/// Socket port names of the UDS pipeline (under `exo-bench/<prefix>/`).
pub mod ports {
    /// The plant's command input.
    pub const COMMAND: &str = "command";
    /// The observer's state input.
    pub const OBSERVER_STATE: &str = "observer-state";
    /// The controller's state input (read when an estimate arrives, never waited on).
    pub const CONTROLLER_STATE: &str = "controller-state";
    /// The controller's estimate input.
    pub const CONTROLLER_ESTIMATE: &str = "controller-estimate";
}

/// Period of the input waits' timeout (termination checks) and of the handshake's
/// re-publication, ns.
const POLL_NS: u64 = 100_000_000;
/// How long a clocked role waits for its peers' first answer, ns.
const READY_NS: u64 = 30_000_000_000;
/// Late-start threshold of the timer floor (the plant's `pipeline.late_start_us`), ns.
const LATE_START_NS: u64 = 200_000;

/// Runs the role; returns the exit code.
pub fn run(args: &NodeArgs) -> u8 {
    if let Err(e) = validate_prefix(&args.prefix) {
        eprintln!("exo-bench-node: --prefix: {e}");
        return exit::USAGE;
    }
    if args.wait == WaitMode::Spin && !matches!(args.role, Role::Observer | Role::Controller) {
        eprintln!("exo-bench-node: --wait spin applies to the observer and controller roles only");
        return exit::USAGE;
    }
    if !(args.duration_s.is_finite() && args.duration_s > 0.0) {
        eprintln!("exo-bench-node: --duration-s must be a positive number of seconds");
        return exit::USAGE;
    }
    let scenario = match &args.scenario {
        Some(p) => Scenario::from_file(p),
        None => Ok(Scenario::default()),
    };
    let scenario = match scenario {
        Ok(s) => s,
        Err(e) => {
            eprintln!("exo-bench-node: {e}");
            return exit::USAGE;
        }
    };
    if let Err(e) = shutdown::install() {
        eprintln!("exo-bench-node: installing the signal handler: {e}");
        return exit::FAILURE;
    }

    let result = match args.role {
        Role::Plant => plant(args, &scenario),
        Role::Observer => observer(args, &scenario),
        Role::Controller => controller(args, &scenario),
        Role::ChainHead => chain_head(args),
        Role::ChainHop1 => chain_hop(args, 1),
        Role::ChainHop2 => chain_hop(args, 2),
        Role::Timer => timer(args),
        Role::Compute => compute(args, &scenario),
        Role::Attach => attach(args),
        Role::Stress => stress(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("exo-bench-node {:?}: {e}", args.role);
            exit::FAILURE
        }
    }
}

fn rt_json(r: &RtReport) -> serde_json::Value {
    serde_json::json!({ "applied": r.applied, "warnings": r.warnings })
}

fn write(args: &NodeArgs, v: &serde_json::Value) -> Result<(), NodeError> {
    if let Some(p) = &args.summary {
        exo_shared::stage::write_summary(p, v)?;
    }
    Ok(())
}

fn cycles_of(args: &NodeArgs, period_ns: u64) -> u64 {
    (args.duration_s * 1e9 / period_ns as f64).round().max(1.0) as u64
}

/// The benchmark's clocked floors: [`Clock`] (the plant's own), plus the late starts
/// (wake-ups more than `pipeline.late_start_us` late, as the plant counts them).
struct Clocked {
    clock: Clock,
    late_start: u64,
}

impl Clocked {
    fn new(period_ns: u64, first_ns: u64) -> Self {
        Self { clock: Clock::new(period_ns, first_ns), late_start: 0 }
    }

    /// Waits for the next cycle (`clocked`) and returns its start; `None` on termination.
    fn start(&mut self, clocked: bool) -> Option<u64> {
        if !clocked {
            return Some(rt::now_ns());
        }
        let (t, late) = self.clock.tick()?;
        self.late_start += u64::from(late > LATE_START_NS);
        Some(t)
    }
}

// ---------------------------------------------------------------------------------------
// The pipeline's stages over either transport: the stages' own loops
// ---------------------------------------------------------------------------------------

/// The receivers' addresses of a socket port.
fn addrs(args: &NodeArgs, to: &[&str]) -> Result<Vec<Addr>, NodeError> {
    Ok(to.iter().map(|p| Addr::new(&args.prefix, p)).collect::<Result<_, _>>()?)
}

/// The plant: [`exo_plant::cycle::run`], the loop of `exo-plant`, over either transport,
/// with its truth samples and heartbeats discarded (nobody reads them here; the
/// heartbeat's bookkeeping is kept).
fn plant(args: &NodeArgs, s: &Scenario) -> Result<u8, NodeError> {
    match args.transport {
        Transport::Iox => {
            let ipc = Ipc::new(&args.prefix, "bench-plant")?;
            let states = ipc.publisher::<JointState>(&STATE)?;
            let commands = ipc.subscriber::<TorqueCommand>(&COMMAND, 1)?;
            plant_over(args, s, &states, &commands)
        }
        Transport::Uds => {
            let commands = Dgram::bind(&Addr::new(&args.prefix, ports::COMMAND)?)?;
            // The controller's copy goes first: it is only read when the estimate arrives,
            // while the observer's copy wakes the observer, which preempts this process at
            // once under the default priorities (iceoryx2 likewise delivers to every
            // subscriber before it notifies any listener).
            let states = Fanout::new(addrs(args, &[ports::CONTROLLER_STATE, ports::OBSERVER_STATE])?)?;
            plant_over(args, s, &states, &commands)
        }
    }
}

fn plant_over<S: Sender<JointState>, R: Receiver<TorqueCommand>>(
    args: &NodeArgs,
    s: &Scenario,
    states: &S,
    commands: &R,
) -> Result<u8, NodeError> {
    let mut stage = PlantStage::new(s).map_err(|e| NodeError(format!("initial state: {e}")))?;
    let timing = Timing::new(s, false, cycles_of(args, s.period_ns()));
    let mut hb = Heartbeat::with_sender(Discard, ProcessKind::Plant);
    let mut log = EventLog::start("bench-plant");
    let (_rt, report) = rt::apply(&args.rt());
    let started = rt::now_ns();
    let ports = Ports { states, commands, truth: &Discard };
    let (end, stats) = cycle::run(timing, ports, &mut stage, &mut hb, &mut log, None, &mut Unscripted);
    let wall_s = (rt::now_ns() - started) as f64 * 1e-9;
    let mut v = cycle::summary(&stage, &stats, end, false, wall_s);
    v["transport"] = args.transport.name().into();
    v["cdf"] = cdf_json(&stats.s2a.total);
    v["hop_cdf"] = cdf_json(&stats.hop.total);
    v["rt"] = rt_json(&report);
    write(args, &v)?;
    Ok(end.code())
}

/// The observer: [`exo_shared::serve`], the loop of `exo-observer`, over either transport.
fn observer(args: &NodeArgs, s: &Scenario) -> Result<u8, NodeError> {
    let mut stage = ObserverStage::for_scenario(s);
    match args.transport {
        Transport::Iox => {
            let ipc = Ipc::new(&args.prefix, "bench-observer")?;
            let states = ipc.subscriber::<JointState>(&STATE, 1)?;
            let estimates = ipc.publisher::<TorqueEstimate>(&ESTIMATE)?;
            serve_over(args, s, "observer", &mut stage, &states, &estimates)
        }
        Transport::Uds => {
            let states = Dgram::bind(&Addr::new(&args.prefix, ports::OBSERVER_STATE)?)?;
            let estimates = Fanout::new(addrs(args, &[ports::CONTROLLER_ESTIMATE])?)?;
            serve_over(args, s, "observer", &mut stage, &states, &estimates)
        }
    }
}

/// The controller: [`exo_shared::serve`] with [`Paired`], the loop of `exo-controller`,
/// over either transport.
fn controller(args: &NodeArgs, s: &Scenario) -> Result<u8, NodeError> {
    let mut stage = ControllerStage::new(s.clone(), s.run.controller);
    stage.prepare().map_err(|e| NodeError(format!("building the controller: {e}")))?;
    match args.transport {
        Transport::Iox => {
            let ipc = Ipc::new(&args.prefix, "bench-controller")?;
            let states = ipc.poller::<JointState>(&STATE, 1)?;
            let estimates = ipc.subscriber::<TorqueEstimate>(&ESTIMATE, 1)?;
            let commands = ipc.publisher::<TorqueCommand>(&COMMAND)?;
            let mut paired = Paired { stage: &mut stage, states: &states };
            serve_over(args, s, "controller", &mut paired, &estimates, &commands)
        }
        Transport::Uds => {
            let states = Dgram::bind(&Addr::new(&args.prefix, ports::CONTROLLER_STATE)?)?;
            let estimates = Dgram::bind(&Addr::new(&args.prefix, ports::CONTROLLER_ESTIMATE)?)?;
            let commands = Fanout::new(addrs(args, &[ports::COMMAND])?)?;
            let mut paired = Paired { stage: &mut stage, states: &states };
            serve_over(args, s, "controller", &mut paired, &estimates, &commands)
        }
    }
}

fn serve_over<A: Responder, R: Receiver<A::Input>, S: Sender<A::Output>>(
    args: &NodeArgs,
    s: &Scenario,
    process: &'static str,
    stage: &mut A,
    rx: &R,
    tx: &S,
) -> Result<u8, NodeError> {
    let kind = if process == "observer" { ProcessKind::Observer } else { ProcessKind::Controller };
    let mut hb = Heartbeat::with_sender(Discard, kind);
    let mut log = EventLog::start(process);
    let (_rt, report) = rt::apply(&args.rt());
    let cfg = ServeConfig { wait: args.wait, period_ns: s.period_ns() };
    let served = serve(stage, rx, tx, &mut hb, &mut log, &mut NoHook, cfg);
    let mut v = served.summary(stage.handled(), stage.misses());
    v["process"] = process.into();
    v["transport"] = args.transport.name().into();
    v["wait"] = args.wait.name().into();
    v["cdf"] = cdf_json(&served.input.total);
    v["rt"] = rt_json(&report);
    write(args, &v)?;
    Ok(if served.failure.is_some() { exit::FAILURE } else { exit::OK })
}

// ---------------------------------------------------------------------------------------
// Floor (b): the bare iceoryx2 chain
// ---------------------------------------------------------------------------------------

fn zero_measurement() -> JointMeasurement {
    let z = Vector2::zeros();
    JointMeasurement { q_h: z, dq_h: z, q_e: z, dq_e: z }
}

fn zero_command() -> Command {
    let z = Vector2::zeros();
    Command { tau_con: z, u: z, q_ed: z, dq_ed: z, ddq_ed: z, tau_Jhd: z, tau_crt: z, t_o: z }
}

/// A command answering an earlier cycle: if that cycle was counted as missing, it was
/// late instead (as `exo-plant` re-classifies).
fn late_answer(c: &TorqueCommand, pending: &mut Option<u64>, m: &mut Misses) {
    if *pending == Some(c.state_seq) {
        m.sub(MissKind::CommandMissing);
        m.add(MissKind::CommandLate);
        *pending = None;
    }
}

/// The chain's clock: publishes a joint state every 1 ms (absolute deadlines) and waits
/// for the command that answers it until the plant's command budget (500 µs), exactly
/// like `exo-plant` but with nothing computed.
fn chain_head(args: &NodeArgs) -> Result<u8, NodeError> {
    let ipc = Ipc::new(&args.prefix, "bench-chain-head")?;
    let tx = ipc.publisher::<JointState>(&STATE)?;
    let rx = ipc.subscriber::<TorqueCommand>(&COMMAND, 1)?;
    let s = Scenario::default();
    let period_ns = (s.run.control_period_s * 1e9).round() as u64;
    let budget_ns = (s.pipeline.command_budget_us * 1e3) as u64;
    let total = cycles_of(args, period_ns);
    let (_rt, report) = rt::apply(&args.rt());
    let (mut s2a, mut hop) = (Latency::new(), Latency::new());
    let mut clock = Clocked::new(period_ns, 0);
    let mut misses = Misses::default();
    let mut pending_missing: Option<u64> = None;
    let (mut published, mut in_time) = (0u64, 0u64);
    let mut st = JointState::new(0, 0.0, 0, &zero_measurement());
    let started = rt::now_ns();
    let mut end = "completed";
    'cycles: for cycle in 0..total {
        let clocked = cycle > 0;
        let Some(_) = clock.start(clocked) else {
            end = "signal";
            break;
        };
        let _ = rx.drain(|c| late_answer(c, &mut pending_missing, &mut misses));
        st.seq = cycle;
        st.t_sim_s = cycle as f64 * s.run.control_period_s;
        st.stamp_ns = rt::now_ns();
        tx.send(st)?;
        published += 1;
        let t_pub = st.stamp_ns;
        let deadline = clocked.then_some(t_pub + budget_ns);
        let mut republish = t_pub + POLL_NS;
        let mut got = false;
        loop {
            let _ = rx.drain(|c| {
                if c.state_seq == cycle && !got {
                    got = true;
                    if clocked {
                        hop.record(rt::now_ns().saturating_sub(c.stamp_ns));
                    }
                } else {
                    late_answer(c, &mut pending_missing, &mut misses);
                }
            });
            if got {
                break;
            }
            match rt::wait_readable_until(rx.fd(), Some(deadline.unwrap_or(republish))) {
                Wait::Readable => rx.clear_events(),
                Wait::Interrupted if shutdown::termination_requested() => {
                    end = "signal";
                    break 'cycles;
                }
                Wait::Interrupted => {}
                Wait::Timeout if deadline.is_some() => {
                    let _ = rx.drain(|c| got |= c.state_seq == cycle);
                    break;
                }
                Wait::Timeout => {
                    let now = rt::now_ns();
                    if now - t_pub >= READY_NS {
                        eprintln!("exo-bench-node chain-head: no answer to the handshake in 30 s");
                        end = "peers-not-ready";
                        break 'cycles;
                    }
                    st.stamp_ns = now;
                    tx.send(st)?;
                    republish = now + POLL_NS;
                }
            }
        }
        if got {
            in_time += 1;
            pending_missing = None;
            if clocked {
                s2a.record(rt::now_ns() - t_pub);
            }
        } else {
            misses.add(MissKind::CommandMissing);
            pending_missing = Some(cycle);
        }
        clock.clock.advance(clocked);
    }
    let wall_s = (rt::now_ns() - started) as f64 * 1e-9;
    for _ in 0..clock.late_start {
        misses.add(MissKind::LateStart);
    }
    write(
        args,
        &serde_json::json!({
            "process": "chain-head",
            "transport": "iceoryx2",
            "cycles": published,
            "in_time": in_time,
            "misses": misses.to_json(),
            "late_1ms": clock.clock.late_1ms,
            "sense_to_actuate_ns": s2a.to_json(),
            "command_hop_ns": hop.to_json(),
            "wake_lateness_ns": clock.clock.lateness.to_json(),
            "cdf": cdf_json(&s2a),
            "hop_cdf": cdf_json(&hop),
            "wall_time_s": wall_s,
            "rt": rt_json(&report),
            "exit": end,
        }),
    )?;
    Ok(if end == "peers-not-ready" { exit::PEERS } else { exit::OK })
}

/// A hop of the bare chain: hop 1 answers each state with an estimate, hop 2 each
/// estimate with a command, stamped at publication; nothing else.
fn chain_hop(args: &NodeArgs, which: u8) -> Result<u8, NodeError> {
    let ipc = Ipc::new(&args.prefix, &format!("bench-chain-hop{which}"))?;
    let mut input = Latency::new();
    let mut handled = 0u64;
    let report;
    if which == 1 {
        let rx = ipc.subscriber::<JointState>(&STATE, 1)?;
        let tx = ipc.publisher::<TorqueEstimate>(&ESTIMATE)?;
        report = rt::apply(&args.rt());
        while !shutdown::termination_requested() {
            if let Wait::Readable = rt::wait_readable_until(rx.fd(), Some(rt::now_ns() + POLL_NS)) {
                rx.clear_events();
            }
            if let Some(s) = rx.latest()? {
                let now = rt::now_ns();
                input.record(now.saturating_sub(s.stamp_ns));
                handled += 1;
                tx.send(TorqueEstimate {
                    seq: handled,
                    t_sim_s: s.t_sim_s,
                    stamp_ns: rt::now_ns(),
                    state_seq: s.seq,
                    t_o_nm: [0.0; 2],
                    compute_ns: 0,
                    samples_since_start: handled,
                })?;
            }
        }
    } else {
        let rx = ipc.subscriber::<TorqueEstimate>(&ESTIMATE, 1)?;
        let tx = ipc.publisher::<TorqueCommand>(&COMMAND)?;
        let mut cmd = TorqueCommand::new(0, 0.0, 0, 0, &zero_command(), 0, 0, CommandMode::Tracking);
        report = rt::apply(&args.rt());
        while !shutdown::termination_requested() {
            if let Wait::Readable = rt::wait_readable_until(rx.fd(), Some(rt::now_ns() + POLL_NS)) {
                rx.clear_events();
            }
            if let Some(e) = rx.latest()? {
                let now = rt::now_ns();
                input.record(now.saturating_sub(e.stamp_ns));
                handled += 1;
                cmd.seq = handled;
                cmd.t_sim_s = e.t_sim_s;
                cmd.state_seq = e.state_seq;
                cmd.stamp_ns = rt::now_ns();
                tx.send(cmd)?;
            }
        }
    }
    let (_guard, report) = report;
    write(
        args,
        &serde_json::json!({
            "process": format!("chain-hop{which}"),
            "transport": "iceoryx2",
            "cycles": handled,
            "input_latency_ns": input.to_json(),
            "cdf": cdf_json(&input),
            "rt": rt_json(&report),
            "exit": "signal",
        }),
    )?;
    Ok(exit::OK)
}

// ---------------------------------------------------------------------------------------
// Floors (c) and (a)
// ---------------------------------------------------------------------------------------

/// A bare 1 kHz `clock_nanosleep(TIMER_ABSTIME)` loop: its late wake-ups are the
/// machine's own miss floor.
fn timer(args: &NodeArgs) -> Result<u8, NodeError> {
    let period_ns = 1_000_000;
    let total = cycles_of(args, period_ns);
    let (_rt, report) = rt::apply(&args.rt());
    let mut clock = Clocked::new(period_ns, rt::now_ns() + period_ns);
    let mut cycles = 0u64;
    let started = rt::now_ns();
    for _ in 0..total {
        if clock.start(true).is_none() {
            break;
        }
        cycles += 1;
        clock.clock.advance(true);
    }
    let wall_s = (rt::now_ns() - started) as f64 * 1e-9;
    write(
        args,
        &serde_json::json!({
            "process": "timer",
            "cycles": cycles,
            "misses": { "late_start": clock.late_start },
            "late_1ms": clock.clock.late_1ms,
            "wake_lateness_ns": clock.clock.lateness.to_json(),
            "cdf": cdf_json(&clock.clock.lateness),
            "wall_time_s": wall_s,
            "rt": rt_json(&report),
            "exit": if shutdown::termination_requested() { "signal" } else { "completed" },
        }),
    )?;
    Ok(exit::OK)
}

/// The three stages as plain function calls at 1 kHz ([`StagedLoop`], the one in-process
/// composition): what sense→actuate costs in compute alone (observer + controller), and
/// the whole step with the plant.
fn compute(args: &NodeArgs, s: &Scenario) -> Result<u8, NodeError> {
    let period_ns = s.period_ns();
    let mut staged = StagedLoop::new(s).map_err(|e| NodeError(format!("initial state: {e}")))?;
    staged.prepare().map_err(|e| NodeError(format!("building the controller: {e}")))?;
    let total = cycles_of(args, period_ns);
    let (_rt, report) = rt::apply(&args.rt());
    let (mut s2a, mut step) = (Latency::new(), Latency::new());
    let mut clock = Clocked::new(period_ns, rt::now_ns() + period_ns);
    let mut cycles = 0u64;
    for _ in 0..total {
        if clock.start(true).is_none() {
            break;
        }
        let t0 = rt::now_ns();
        let st = staged.plant.begin(t0);
        if let Some(c) = staged.answer(&st, Cut::NONE) {
            s2a.record(rt::now_ns() - t0);
            staged.plant.offer(&c);
        }
        if let Err(d) = staged.plant.finish() {
            eprintln!("exo-bench-node compute: {d}");
            return Ok(exit::DIVERGED);
        }
        step.record(rt::now_ns() - t0);
        cycles += 1;
        clock.clock.advance(true);
    }
    write(
        args,
        &serde_json::json!({
            "process": "compute",
            "cycles": cycles,
            "sense_to_actuate_ns": s2a.to_json(),
            "step_ns": step.to_json(),
            "wake_lateness_ns": clock.clock.lateness.to_json(),
            "misses": { "late_start": clock.late_start },
            "cdf": cdf_json(&s2a),
            "rt": rt_json(&report),
            "exit": if shutdown::termination_requested() { "signal" } else { "completed" },
        }),
    )?;
    Ok(exit::OK)
}

// ---------------------------------------------------------------------------------------
// Attach and stress
// ---------------------------------------------------------------------------------------

/// A read-only attach like the monitor's: one polled subscriber per service (no
/// listener, nothing the loop waits on), drained at 50 Hz until SIGTERM.
fn attach(args: &NodeArgs) -> Result<u8, NodeError> {
    let ipc = Ipc::new(&args.prefix, "bench-attach")?;
    let health = ipc.poller::<Health>(&HEALTH, MONITOR_BUFFER)?;
    let truth = ipc.poller::<PlantTruth>(&TRUTH, TRUTH_MONITOR_BUFFER)?;
    let state = ipc.poller::<JointState>(&STATE, MONITOR_BUFFER)?;
    let estimate = ipc.poller::<TorqueEstimate>(&ESTIMATE, MONITOR_BUFFER)?;
    let command = ipc.poller::<TorqueCommand>(&COMMAND, MONITOR_BUFFER)?;
    let (_rt, report) = rt::apply(&args.rt());
    let mut n = [0usize; 5];
    let mut next = rt::now_ns();
    while !shutdown::termination_requested() {
        n[0] += health.drain(|_| {})?;
        n[1] += truth.drain(|_| {})?;
        n[2] += state.drain(|_| {})?;
        n[3] += estimate.drain(|_| {})?;
        n[4] += command.drain(|_| {})?;
        next += 20_000_000;
        let _ = rt::sleep_until_ns(next);
    }
    write(
        args,
        &serde_json::json!({
            "process": "attach",
            "samples": { "health": n[0], "truth": n[1], "state": n[2], "estimate": n[3], "command": n[4] },
            "rt": rt_json(&report),
            "exit": "signal",
        }),
    )?;
    Ok(exit::OK)
}

/// One busy thread per CPU (or `--threads`), SCHED_OTHER, until SIGTERM.
fn stress(args: &NodeArgs) -> Result<u8, NodeError> {
    let threads = args.threads.unwrap_or_else(rt::online_cpus).max(1);
    let workers: Vec<_> = (0..threads)
        .map(|i| {
            std::thread::Builder::new().name(format!("stress-{i}")).spawn(|| {
                let mut x = 1.0f64;
                while !shutdown::termination_requested() {
                    for _ in 0..100_000 {
                        x = std::hint::black_box(x.mul_add(1.000_000_1, 1e-9));
                    }
                }
                x
            })
        })
        .collect::<Result<_, _>>()?;
    while !shutdown::termination_requested() {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    for w in workers {
        let _ = w.join();
    }
    Ok(exit::OK)
}
