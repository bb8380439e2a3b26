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
use crate::bench::uds::{Addr, Dgram, Pod};
use exo_controller::stage::ControllerStage;
use exo_observer::stage::ObserverStage;
use exo_plant::stage::{Offer, PlantStage};
use exo_shared::ipc::{Ipc, IpcError, Rx, Tx, Wire};
use exo_shared::rt::{self, RtConfig, RtReport, Sleep, Wait};
use exo_shared::services::{
    COMMAND, ESTIMATE, HEALTH, MONITOR_BUFFER, STATE, ServiceSpec, TRUTH, TRUTH_MONITOR_BUFFER, validate_prefix,
};
use exo_shared::timing::{Latency, Misses};
use exo_shared::wire::{CommandMode, Health, JointState, MissKind, PlantTruth, TorqueCommand, TorqueEstimate};
use exo_shared::{Command, JointMeasurement, Scenario, shutdown};
use nalgebra::Vector2;
use std::os::fd::RawFd;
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

/// How a stage waits for its input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum WaitMode {
    /// Sleep in `ppoll` on the socket / listener descriptor.
    Event,
    /// Busy-poll with non-blocking receives, in a bounded window around the input's
    /// expected arrival ([`SPIN_MAX_NS`] per input).
    Spin,
}

impl WaitMode {
    /// The flag value.
    pub fn name(self) -> &'static str {
        match self {
            Self::Event => "event",
            Self::Spin => "spin",
        }
    }
}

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
/// A wake-up this late misses the 1 kHz deadline itself, ns.
const LATE_PERIOD_NS: u64 = 1_000_000;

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

/// Sleeps until `next` (absolute); false when termination was requested meanwhile.
fn sleep_until(next: u64) -> bool {
    loop {
        match rt::sleep_until_ns(next) {
            Sleep::Reached => return true,
            Sleep::Interrupted if shutdown::termination_requested() => return false,
            Sleep::Interrupted => {}
        }
    }
}

/// The clock bookkeeping every clocked role shares with `exo-plant`: absolute deadlines,
/// `next += period`, a wake-up more than a period late re-anchors the schedule.
struct Clock {
    period_ns: u64,
    next: u64,
    lateness: Latency,
    late_start: u64,
    late_period: u64,
}

impl Clock {
    fn new(period_ns: u64) -> Self {
        Self { period_ns, next: 0, lateness: Latency::new(), late_start: 0, late_period: 0 }
    }

    /// Waits for the next cycle (`clocked`) and returns its start; `None` on termination.
    fn start(&mut self, clocked: bool) -> Option<u64> {
        if clocked && !sleep_until(self.next) {
            return None;
        }
        let t = rt::now_ns();
        if clocked {
            let late = t.saturating_sub(self.next);
            self.lateness.record(late);
            if late > LATE_START_NS {
                self.late_start += 1;
            }
            if late > LATE_PERIOD_NS {
                self.late_period += 1;
            }
            if late > self.period_ns {
                self.next = t;
            }
        }
        Some(t)
    }

    /// Schedules the next cycle.
    fn advance(&mut self, clocked: bool) {
        self.next = if clocked { self.next + self.period_ns } else { rt::now_ns() + self.period_ns };
    }
}

// ---------------------------------------------------------------------------------------
// The pipeline's stages over either transport
// ---------------------------------------------------------------------------------------

/// A receiving port: an iceoryx2 subscriber + listener, or a bound datagram socket. (One
/// per process, built once: the size difference of the variants does not matter.)
#[allow(clippy::large_enum_variant)]
enum RxPort<T: Wire + Pod> {
    Iox(Rx<T>),
    Uds(Dgram),
}

impl<T: Wire + Pod> RxPort<T> {
    fn fd(&self) -> RawFd {
        match self {
            Self::Iox(r) => r.fd(),
            Self::Uds(d) => d.fd(),
        }
    }

    /// The newest pending sample without blocking and without touching the notifications
    /// (iceoryx2: shared memory only; a socket has no other way than `recv`).
    #[inline]
    fn poll(&self) -> Option<T> {
        match self {
            Self::Iox(r) => r.latest().ok().flatten(),
            Self::Uds(d) => d.latest::<T>(),
        }
    }

    /// The newest pending sample (consuming every pending one and, for iceoryx2, the
    /// pending notifications), without blocking.
    #[inline]
    fn latest(&self) -> Option<T> {
        match self {
            Self::Iox(r) => {
                r.clear_events();
                r.latest().ok().flatten()
            }
            Self::Uds(d) => d.latest::<T>(),
        }
    }

    /// Every pending sample, oldest first.
    #[inline]
    fn drain(&self, mut f: impl FnMut(&T)) {
        match self {
            Self::Iox(r) => {
                r.clear_events();
                let _ = r.drain(f);
            }
            Self::Uds(d) => {
                while let Some(v) = d.recv::<T>() {
                    f(&v);
                }
            }
        }
    }
}

/// A sending port: an iceoryx2 publisher + notifier, or a socket and the receivers'
/// addresses (one datagram per receiver, in order).
#[allow(clippy::large_enum_variant)]
enum TxPort<T: Wire + Pod> {
    Iox(Tx<T>),
    Uds(Dgram, Vec<Addr>),
}

impl<T: Wire + Pod> TxPort<T> {
    /// Sends; false when a receiver was not reached.
    #[inline]
    fn send(&self, v: &T) -> bool {
        match self {
            Self::Iox(t) => t.send(*v).is_ok(),
            Self::Uds(d, to) => to.iter().fold(true, |ok, a| d.send(a, v) & ok),
        }
    }
}

fn iox(args: &NodeArgs, node: &str) -> Result<Option<Ipc>, NodeError> {
    Ok(match args.transport {
        Transport::Iox => Some(Ipc::new(&args.prefix, node)?),
        Transport::Uds => None,
    })
}

fn rx_port<T: Wire + Pod>(
    ipc: &Option<Ipc>,
    args: &NodeArgs,
    spec: &ServiceSpec,
    port: &str,
) -> Result<RxPort<T>, NodeError> {
    Ok(match ipc {
        Some(i) => RxPort::Iox(i.subscriber::<T>(spec, 1)?),
        None => RxPort::Uds(Dgram::bind(&Addr::new(&args.prefix, port)?)?),
    })
}

fn tx_port<T: Wire + Pod>(
    ipc: &Option<Ipc>,
    args: &NodeArgs,
    spec: &ServiceSpec,
    to: &[&str],
) -> Result<TxPort<T>, NodeError> {
    Ok(match ipc {
        Some(i) => TxPort::Iox(i.publisher::<T>(spec)?),
        None => {
            TxPort::Uds(Dgram::unbound()?, to.iter().map(|p| Addr::new(&args.prefix, p)).collect::<Result<_, _>>()?)
        }
    })
}

/// `exo-plant`'s real-time loop over either transport: cycle k publishes the state, waits
/// for the command answering it until `pipeline.command_budget_us` after the publication,
/// applies it or the miss policy's torque, integrates, sleeps until k + 1. Cycle 0 is the
/// handshake (re-published every 100 ms until answered, at most 30 s).
fn plant(args: &NodeArgs, s: &Scenario) -> Result<u8, NodeError> {
    let ipc = iox(args, "bench-plant")?;
    let cmd_rx: RxPort<TorqueCommand> = rx_port(&ipc, args, &COMMAND, ports::COMMAND)?;
    // Over sockets, the controller's copy goes first: it is only read when the estimate
    // arrives, while the observer's copy wakes the observer, which preempts this process at
    // once under the default priorities (iceoryx2 likewise delivers to every subscriber
    // before it notifies any listener).
    let state_tx: TxPort<JointState> = tx_port(&ipc, args, &STATE, &[ports::CONTROLLER_STATE, ports::OBSERVER_STATE])?;
    let mut stage = PlantStage::new(s).map_err(|e| NodeError(format!("initial state: {e}")))?;
    let period_ns = (s.run.control_period_s * 1e9).round() as u64;
    let budget_ns = (s.pipeline.command_budget_us * 1e3) as u64;
    let own_budget_ns = ((s.run.control_period_s * 1e6 - s.pipeline.command_budget_us) * 1e3) as u64;
    let total = cycles_of(args, period_ns);
    let (_rt, report) = rt::apply(&args.rt());
    let (mut s2a, mut hop, mut compute) = (Latency::new(), Latency::new(), Latency::new());
    let mut clock = Clock::new(period_ns);
    let mut send_failures = 0u64;
    let started = rt::now_ns();
    let mut end = "completed";
    'cycles: for cycle in 0..total {
        if shutdown::termination_requested() {
            end = "signal";
            break;
        }
        let clocked = cycle > 0;
        if clock.start(clocked).is_none() {
            end = "signal";
            break;
        }
        // Commands that arrive now answer earlier cycles: late.
        cmd_rx.drain(|c| {
            stage.offer(c);
        });
        let mut st = stage.begin();
        st.stamp_ns = rt::now_ns();
        // The handshake cycle may find no receiver yet: only clocked failures count.
        send_failures += u64::from(!state_tx.send(&st) && clocked);
        let t_pub = st.stamp_ns;
        let deadline = clocked.then_some(t_pub + budget_ns);
        let mut republish = t_pub + POLL_NS;
        loop {
            cmd_rx.drain(|c| {
                if stage.offer(c) == Offer::Taken && clocked {
                    hop.record(rt::now_ns().saturating_sub(c.stamp_ns));
                }
            });
            if stage.has_command() {
                break;
            }
            match rt::wait_readable_until(cmd_rx.fd(), Some(deadline.unwrap_or(republish))) {
                Wait::Readable => {}
                Wait::Interrupted if shutdown::termination_requested() => {
                    end = "signal";
                    break 'cycles;
                }
                Wait::Interrupted => {}
                Wait::Timeout if deadline.is_some() => {
                    cmd_rx.drain(|c| {
                        stage.offer(c);
                    });
                    break;
                }
                Wait::Timeout => {
                    let now = rt::now_ns();
                    if now - t_pub >= READY_NS {
                        eprintln!("exo-bench-node plant: no command for the handshake cycle in 30 s");
                        end = "peers-not-ready";
                        break 'cycles;
                    }
                    st.stamp_ns = now;
                    state_tx.send(&st);
                    republish = now + POLL_NS;
                }
            }
        }
        let t_cmd = rt::now_ns();
        if stage.has_command() && clocked {
            s2a.record(t_cmd - t_pub);
        }
        if let Err(d) = stage.finish() {
            eprintln!("exo-bench-node plant: {d}");
            end = "diverged";
            break;
        }
        let own = rt::now_ns() - t_cmd;
        compute.record(own);
        if clocked && own > own_budget_ns {
            stage.misses_mut().add(MissKind::BudgetOverrun);
        }
        clock.advance(clocked);
    }
    let wall_s = (rt::now_ns() - started) as f64 * 1e-9;
    let mut misses = *stage.misses();
    for _ in 0..clock.late_start {
        misses.add(MissKind::LateStart);
    }
    let c = stage.counts();
    write(
        args,
        &serde_json::json!({
            "process": "plant",
            "transport": args.transport.name(),
            "mode": "realtime",
            "cycles": c.published,
            "published": c.published,
            "in_time": c.in_time,
            "misses": misses.to_json(),
            "late_1ms": clock.late_period,
            "safe_mode_entries": stage.policy().safe_entries(),
            "sense_to_actuate_ns": s2a.to_json(),
            "command_hop_ns": hop.to_json(),
            "compute_ns": compute.to_json(),
            "wake_lateness_ns": clock.lateness.to_json(),
            "cdf": cdf_json(&s2a),
            "hop_cdf": cdf_json(&hop),
            "send_failures": send_failures,
            "wall_time_s": wall_s,
            "steps_per_s": c.published as f64 / wall_s.max(1e-9),
            "rt": rt_json(&report),
            "exit": end,
        }),
    )?;
    Ok(match end {
        "completed" | "signal" => exit::OK,
        "diverged" => exit::DIVERGED,
        _ => exit::PEERS,
    })
}

/// How early before the expected next input a busy-poller starts spinning, ns.
pub const SPIN_GUARD_NS: u64 = 150_000;
/// The most a busy-poller spins for one input, ns; then it sleeps on the event.
pub const SPIN_MAX_NS: u64 = 400_000;

/// Waits for the next input on `rx` and returns the newest pending sample (`None` after
/// a 100 ms timeout or a signal).
///
/// - event: `ppoll` on the descriptor;
/// - spin: sleep on the descriptor until [`SPIN_GUARD_NS`] before the input is due (one
///   period after the last one: the plant is periodic), then poll without blocking for at
///   most [`SPIN_MAX_NS`] — checking the termination flag on every turn — then sleep on the
///   descriptor. The spin is bounded per input (≈ 20 % of a CPU at 1 kHz), which is what
///   makes it safe under SCHED_FIFO; an input that comes outside the window is taken on its
///   event, as in event mode.
#[inline]
fn next_input<T: Wire + Pod>(
    rx: &RxPort<T>,
    wait: WaitMode,
    last_rx_ns: Option<u64>,
    period_ns: u64,
    how: &mut SpinStats,
) -> Option<T> {
    if wait == WaitMode::Spin {
        if let Some(last) = last_rx_ns {
            let open = last + period_ns - SPIN_GUARD_NS;
            while rt::now_ns() < open && !shutdown::termination_requested() {
                if let Wait::Readable = rt::wait_readable_until(rx.fd(), Some(open))
                    && let Some(v) = rx.latest()
                {
                    how.before_window += 1;
                    return Some(v);
                }
            }
        }
        let close = rt::now_ns() + SPIN_MAX_NS;
        while !shutdown::termination_requested() {
            if let Some(v) = rx.poll() {
                how.spun += 1;
                return Some(v);
            }
            if rt::now_ns() >= close {
                break;
            }
            std::hint::spin_loop();
        }
    }
    match rt::wait_readable_until(rx.fd(), Some(rt::now_ns() + POLL_NS)) {
        Wait::Readable => {
            let v = rx.latest();
            how.on_event += u64::from(v.is_some());
            v
        }
        Wait::Timeout | Wait::Interrupted => None,
    }
}

/// How a busy-poller got its inputs.
#[derive(Debug, Clone, Copy, Default)]
struct SpinStats {
    /// Woken by the event before the spin window opened.
    before_window: u64,
    /// Found while spinning.
    spun: u64,
    /// Woken by the event (event mode, or after the window closed).
    on_event: u64,
}

impl SpinStats {
    fn json(&self) -> serde_json::Value {
        serde_json::json!({ "before_window": self.before_window, "spun": self.spun, "on_event": self.on_event })
    }
}

/// `exo-observer`'s loop over either transport.
fn observer(args: &NodeArgs, s: &Scenario) -> Result<u8, NodeError> {
    let ipc = iox(args, "bench-observer")?;
    let rx: RxPort<JointState> = rx_port(&ipc, args, &STATE, ports::OBSERVER_STATE)?;
    let tx: TxPort<TorqueEstimate> = tx_port(&ipc, args, &ESTIMATE, &[ports::CONTROLLER_ESTIMATE])?;
    let dt = s.run.control_period_s;
    let period_ns = (dt * 1e9).round() as u64;
    let budget_ns = (s.pipeline.observer_budget_us * 1e3) as u64;
    let mut stage = ObserverStage::for_scenario(s);
    let (_rt, report) = rt::apply(&args.rt());
    let (mut compute, mut input) = (Latency::new(), Latency::new());
    let mut send_failures = 0u64;
    let mut last_rx = None;
    let mut how = SpinStats::default();
    while !shutdown::termination_requested() {
        let Some(st) = next_input(&rx, args.wait, last_rx, period_ns, &mut how) else { continue };
        let t_rx = rt::now_ns();
        last_rx = Some(t_rx);
        input.record(t_rx.saturating_sub(st.stamp_ns));
        if let Some(mut e) = stage.on_state(&st) {
            let t_done = rt::now_ns();
            e.compute_ns = t_done - t_rx;
            e.stamp_ns = t_done;
            send_failures += u64::from(!tx.send(&e));
            compute.record(e.compute_ns);
            if e.compute_ns > budget_ns {
                stage.misses_mut().add(MissKind::BudgetOverrun);
            }
        }
    }
    write(
        args,
        &serde_json::json!({
            "process": "observer",
            "transport": args.transport.name(),
            "wait": args.wait.name(),
            "inputs": how.json(),
            "cycles": stage.handled(),
            "misses": stage.misses().to_json(),
            "compute_ns": compute.to_json(),
            "input_latency_ns": input.to_json(),
            "cdf": cdf_json(&input),
            "send_failures": send_failures,
            "rt": rt_json(&report),
            "exit": "signal",
        }),
    )?;
    Ok(exit::OK)
}

/// `exo-controller`'s loop over either transport: wakes on estimates, pairs each with its
/// state (the newest pending on the state port), publishes the command to the plant.
fn controller(args: &NodeArgs, s: &Scenario) -> Result<u8, NodeError> {
    let ipc = iox(args, "bench-controller")?;
    let state_rx: RxPort<JointState> = rx_port(&ipc, args, &STATE, ports::CONTROLLER_STATE)?;
    let est_rx: RxPort<TorqueEstimate> = rx_port(&ipc, args, &ESTIMATE, ports::CONTROLLER_ESTIMATE)?;
    let tx: TxPort<TorqueCommand> = tx_port(&ipc, args, &COMMAND, &[ports::COMMAND])?;
    let period_ns = (s.run.control_period_s * 1e9).round() as u64;
    let budget_ns = (s.pipeline.controller_budget_us * 1e3) as u64;
    let mut stage = ControllerStage::new(s.clone(), s.run.controller);
    stage.prepare().map_err(|e| NodeError(format!("building the controller: {e}")))?;
    let (_rt, report) = rt::apply(&args.rt());
    let (mut compute, mut input) = (Latency::new(), Latency::new());
    let mut send_failures = 0u64;
    let mut failure = None;
    let mut last_rx = None;
    let mut how = SpinStats::default();
    while !shutdown::termination_requested() {
        let Some(e) = next_input(&est_rx, args.wait, last_rx, period_ns, &mut how) else { continue };
        let t_rx = rt::now_ns();
        last_rx = Some(t_rx);
        input.record(t_rx.saturating_sub(e.stamp_ns));
        if let Some(st) = state_rx.latest() {
            stage.on_state(&st);
        }
        match stage.on_estimate(&e) {
            Ok(Some(mut c)) => {
                let t_done = rt::now_ns();
                c.compute_ns = t_done - t_rx;
                c.stamp_ns = t_done;
                send_failures += u64::from(!tx.send(&c));
                compute.record(c.compute_ns);
                if c.compute_ns > budget_ns {
                    stage.misses_mut().add(MissKind::BudgetOverrun);
                }
            }
            Ok(None) => {}
            Err(err) => {
                failure = Some(err.to_string());
                break;
            }
        }
    }
    write(
        args,
        &serde_json::json!({
            "process": "controller",
            "transport": args.transport.name(),
            "wait": args.wait.name(),
            "inputs": how.json(),
            "cycles": stage.handled(),
            "misses": stage.misses().to_json(),
            "compute_ns": compute.to_json(),
            "input_latency_ns": input.to_json(),
            "cdf": cdf_json(&input),
            "send_failures": send_failures,
            "rt": rt_json(&report),
            "exit": failure.clone().unwrap_or_else(|| "signal".into()),
        }),
    )?;
    Ok(if failure.is_some() { exit::FAILURE } else { exit::OK })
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
    let mut clock = Clock::new(period_ns);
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
        clock.advance(clocked);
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
            "late_1ms": clock.late_period,
            "sense_to_actuate_ns": s2a.to_json(),
            "command_hop_ns": hop.to_json(),
            "wake_lateness_ns": clock.lateness.to_json(),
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
    let mut clock = Clock::new(period_ns);
    clock.next = rt::now_ns() + period_ns;
    let mut cycles = 0u64;
    let started = rt::now_ns();
    for _ in 0..total {
        if clock.start(true).is_none() {
            break;
        }
        cycles += 1;
        clock.advance(true);
    }
    let wall_s = (rt::now_ns() - started) as f64 * 1e-9;
    write(
        args,
        &serde_json::json!({
            "process": "timer",
            "cycles": cycles,
            "misses": { "late_start": clock.late_start },
            "late_1ms": clock.late_period,
            "wake_lateness_ns": clock.lateness.to_json(),
            "cdf": cdf_json(&clock.lateness),
            "wall_time_s": wall_s,
            "rt": rt_json(&report),
            "exit": if shutdown::termination_requested() { "signal" } else { "completed" },
        }),
    )?;
    Ok(exit::OK)
}

/// The three stages as plain function calls at 1 kHz: what sense→actuate costs in
/// compute alone (observer + controller), and the whole step with the plant.
fn compute(args: &NodeArgs, s: &Scenario) -> Result<u8, NodeError> {
    let dt = s.run.control_period_s;
    let period_ns = (dt * 1e9).round() as u64;
    let mut plant = PlantStage::new(s).map_err(|e| NodeError(format!("initial state: {e}")))?;
    let mut observer = ObserverStage::for_scenario(s);
    let mut controller = ControllerStage::new(s.clone(), s.run.controller);
    controller.prepare().map_err(|e| NodeError(format!("building the controller: {e}")))?;
    let total = cycles_of(args, period_ns);
    let (_rt, report) = rt::apply(&args.rt());
    let (mut s2a, mut step) = (Latency::new(), Latency::new());
    let mut clock = Clock::new(period_ns);
    clock.next = rt::now_ns() + period_ns;
    let mut cycles = 0u64;
    for _ in 0..total {
        if clock.start(true).is_none() {
            break;
        }
        let st = plant.begin();
        let t0 = rt::now_ns();
        if let Some(e) = observer.on_state(&st) {
            controller.on_state(&st);
            if let Some(c) = controller.on_estimate(&e).map_err(|e| NodeError(e.to_string()))? {
                let t1 = rt::now_ns();
                s2a.record(t1 - t0);
                plant.offer(&c);
            }
        }
        if let Err(d) = plant.finish() {
            eprintln!("exo-bench-node compute: {d}");
            return Ok(exit::DIVERGED);
        }
        step.record(rt::now_ns() - t0);
        cycles += 1;
        clock.advance(true);
    }
    write(
        args,
        &serde_json::json!({
            "process": "compute",
            "cycles": cycles,
            "sense_to_actuate_ns": s2a.to_json(),
            "step_ns": step.to_json(),
            "wake_lateness_ns": clock.lateness.to_json(),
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
        sleep_until(next);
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
