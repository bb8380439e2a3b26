//! `exo-monitor foxglove`: the live loop in the Foxglove app, served over the Foxglove
//! WebSocket protocol (subprotocol `foxglove.sdk.v1`) by the `foxglove` crate's server.
//!
//! The bridge is one more [`Sink`] of the monitor's drain: it attaches like every live
//! mode (polled subscribers in the monitors' slots, waiting for a pipeline that starts
//! later), and each sample drained is offered to its channel. Nothing here runs in or
//! next to a loop process; the server's tokio threads are the monitor's, on its CPU.
//!
//! | topic | schema | one message per | fields |
//! |---|---|---|---|
//! | `/exo/truth` | `exo_aan.PlantTruth` | `--rate` slot | the trace row, as `exo-monitor record` writes it ([`record`](crate::live::record)) |
//! | `/exo/state` | `exo_aan.JointState` | `--rate` slot | measured q_h, q̇_h, q_e, q̇_e, `plant_mode` |
//! | `/exo/estimate` | `exo_aan.TorqueEstimate` | `--rate` slot | T_o, `compute_ns` |
//! | `/exo/command` | `exo_aan.TorqueCommand` | `--rate` slot | τ_con, u, q_ed, q̇_ed, q̈_ed, τ_Jhd, τ_crt, T_o, `compute_ns`, `mode` |
//! | `/exo/health/<process>` | `exo_aan.Health` | heartbeat (10 Hz) | as recorded: state, cycles, misses by kind, latency windows, mode cycles |
//! | `/exo/log` | `foxglove.Log` | event | the plant's mode changes (armed, hold, safe mode, re-armed), lost truth samples, a new plant run, process state changes and restarts |
//!
//! Every message is JSON with a JSON Schema (the same encodings as the MCAP recording);
//! every field is a flat number with its unit in its schema title, so each is one plot
//! series. **Decimation**: a 1 kHz channel sends the first sample of each `1/rate` slot
//! of *simulated* time (slot = ⌊t·rate⌋), so `--rate` messages per simulated second
//! whatever the host does; 1000 sends every sample. **Times**: the log time is the
//! sample's simulated time in ns (as in the MCAP recording, so a live view and a
//! recording of the same run line up), and every message carries the publisher's
//! CLOCK_MONOTONIC stamp `stamp_ns`.
//!
//! **Read-only.** The server advertises no capability: no client publishing, no
//! parameters, no services, no assets. A client can subscribe and watch; what it sends
//! besides subscriptions is refused by the server (a client `advertise` gets an error
//! status) and nothing reaches the monitor, which holds only subscribers anyway.

use crate::live::attach::Sink;
use crate::live::json::plant_mode_name;
use crate::live::record::{
    HEALTH_SCHEMA, MESSAGE_ENCODING, RecordError, SCHEMA_ENCODING, TRUTH_SCHEMA, TRUTH_TOPIC, health_message,
    health_schema, health_topic, push_f64, push_u64, sim_time_ns, truth_message, truth_schema,
};
use exo_shared::trace::PlantMode;
use exo_shared::wire::{Health, JointState, PlantTruth, ProcessKind, StageState, TorqueCommand, TorqueEstimate};
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};
use serde_json::{Value, json};
use std::collections::{BTreeMap, HashMap};
use std::net::SocketAddr;
use std::sync::Arc;

/// Default address: loopback only. Any other address is the user's explicit choice.
pub const DEFAULT_BIND: &str = "127.0.0.1:8765";
/// Default rate of the 1 kHz channels, messages per simulated second.
pub const DEFAULT_RATE_HZ: u32 = 100;
/// Highest rate: every sample of a 1 kHz loop.
pub const MAX_RATE_HZ: u32 = 1000;
/// Messages the server queues per client before it drops the oldest (≈ 3 s of every
/// channel at 1 kHz).
pub const BACKLOG: usize = 16_384;
/// Topic of the joint states.
pub const STATE_TOPIC: &str = "/exo/state";
/// Topic of the estimates.
pub const ESTIMATE_TOPIC: &str = "/exo/estimate";
/// Topic of the commands.
pub const COMMAND_TOPIC: &str = "/exo/command";
/// Topic of the log messages.
pub const LOG_TOPIC: &str = "/exo/log";
/// Schema name of the log messages: Foxglove's own, shown by its Log panel.
pub const LOG_SCHEMA: &str = "foxglove.Log";

/// The bridge's settings (flags, validated).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FoxgloveConfig {
    /// Address and port to serve on (port 0: any free port, printed at start).
    pub bind: SocketAddr,
    /// Messages per simulated second on the 1 kHz channels, 1 ..= [`MAX_RATE_HZ`].
    pub rate_hz: u32,
}

/// Keeps the first sample of each slot of simulated time (slot = ⌊t·rate⌋).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decimator {
    rate_hz: u32,
    last: Option<u64>,
}

impl Decimator {
    /// `rate_hz` slots per simulated second.
    pub fn new(rate_hz: u32) -> Self {
        Self { rate_hz: rate_hz.max(1), last: None }
    }

    /// True when the sample valid at `t_sim_s` opens a new slot. A slot before the last
    /// one (a new run on the prefix, time starting again) opens a slot too.
    pub fn keep(&mut self, t_sim_s: f64) -> bool {
        let slot = (u128::from(sim_time_ns(t_sim_s)) * u128::from(self.rate_hz) / 1_000_000_000) as u64;
        if self.last == Some(slot) {
            return false;
        }
        self.last = Some(slot);
        true
    }
}

/// Severity of a log message (`foxglove.Log` level codes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u8)]
pub enum Level {
    /// Routine detail (a held command).
    Debug = 1,
    /// A state change.
    Info = 2,
    /// Safe mode, lost samples.
    Warning = 3,
}

/// One log message.
#[derive(Debug, Clone, PartialEq)]
pub struct LogEntry {
    /// Severity.
    pub level: Level,
    /// Simulated time it is about, s.
    pub t_sim_s: f64,
    /// Who it is about: `plant`, `observer`, `controller`, `monitor`.
    pub name: &'static str,
    /// What happened.
    pub message: String,
}

/// Turns the sample streams into log messages: the plant's mode changes (from every
/// truth row, so at the exact cycle), gaps and restarts of the truth stream, and each
/// process's state changes and restarts (from heartbeats). Pure: tests feed it samples.
#[derive(Debug, Clone, Default)]
pub struct EventWatch {
    /// (seq, mode, simulated time the mode began at) of the latest truth row.
    plant: Option<(u64, PlantMode, f64)>,
    /// (pid, state) of each stage's latest heartbeat, in [`ProcessKind::STAGES`] order.
    procs: [Option<(u32, StageState)>; 3],
}

fn at(t: &PlantTruth) -> String {
    format!("k = {} (t = {:.3} s)", t.seq, t.t_sim_s)
}

impl EventWatch {
    /// Takes a truth row; pushes what it says onto `out`.
    pub fn on_truth(&mut self, t: &PlantTruth, out: &mut Vec<LogEntry>) {
        let mode = t.row().plant_mode;
        let log = |out: &mut Vec<LogEntry>, level, message| {
            out.push(LogEntry { level, t_sim_s: t.t_sim_s, name: "plant", message });
        };
        let Some((last_seq, last_mode, since)) = self.plant else {
            log(out, Level::Info, format!("attached at {}: plant {}", at(t), plant_mode_name(mode)));
            self.plant = Some((t.seq, mode, t.t_sim_s));
            return;
        };
        if t.seq <= last_seq {
            log(
                out,
                Level::Info,
                format!("a new plant run: seq restarted at {}, plant {}", at(t), plant_mode_name(mode)),
            );
            self.plant = Some((t.seq, mode, t.t_sim_s));
            return;
        }
        if t.seq > last_seq + 1 {
            let lost = t.seq - last_seq - 1;
            log(out, Level::Warning, format!("{lost} truth samples lost before {} (the monitor read too late)", at(t)));
        }
        let mut since = since;
        if mode != last_mode {
            let ms = (t.t_sim_s - since) * 1e3;
            let (level, message) = match (last_mode, mode) {
                (_, PlantMode::Safe) => (
                    Level::Warning,
                    format!(
                        "safe mode at {} (after {}): the plant ramps to its safe torque, assistance stops",
                        at(t),
                        plant_mode_name(last_mode)
                    ),
                ),
                (PlantMode::Safe, PlantMode::Tracking) => {
                    (Level::Info, format!("re-armed at {} after {ms:.0} ms in safe mode", at(t)))
                }
                (PlantMode::Disarmed, PlantMode::Tracking) => {
                    (Level::Info, format!("armed at {}: the controller's commands are applied", at(t)))
                }
                (_, PlantMode::Hold) => {
                    (Level::Debug, format!("hold at {}: a missed command, the last one held", at(t)))
                }
                (PlantMode::Hold, PlantMode::Tracking) => {
                    (Level::Debug, format!("tracking again at {} after {ms:.0} ms of hold", at(t)))
                }
                (from, to) => {
                    (Level::Info, format!("{} → {} at {}", plant_mode_name(from), plant_mode_name(to), at(t)))
                }
            };
            log(out, level, message);
            since = t.t_sim_s;
        }
        self.plant = Some((t.seq, mode, since));
    }

    /// Takes a heartbeat; pushes a process's first sight, state change or restart onto
    /// `out`. (The plant's safe state is left to [`Self::on_truth`], which sees the cycle.)
    pub fn on_health(&mut self, h: &Health, out: &mut Vec<LogEntry>) {
        let Some(kind) = h.process_kind() else { return };
        let Some(i) = ProcessKind::STAGES.iter().position(|k| *k == kind) else { return };
        let Some(state) = h.stage_state() else { return };
        let state = if state == StageState::Safe { StageState::Running } else { state };
        let t_sim_s = if h.t_sim_s.is_finite() { h.t_sim_s } else { 0.0 };
        let message = match self.procs[i] {
            None => format!("{} (pid {}): {}", kind.name(), h.pid, state.name()),
            Some((pid, _)) if pid != h.pid => {
                format!("{} restarted: pid {pid} → {} ({})", kind.name(), h.pid, state.name())
            }
            Some((_, last)) if last != state => format!("{}: {} → {}", kind.name(), last.name(), state.name()),
            Some(_) => return,
        };
        self.procs[i] = Some((h.pid, state));
        out.push(LogEntry { level: Level::Info, t_sim_s, name: kind.name(), message });
    }
}

/// The JSON message of a log entry (`foxglove.Log`; its timestamp = the log time).
pub fn log_message(buf: &mut Vec<u8>, e: &LogEntry) {
    let ns = sim_time_ns(e.t_sim_s);
    buf.clear();
    let v = json!({
        "timestamp": {"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000},
        "level": e.level as u8,
        "message": e.message,
        "name": e.name,
        "file": "",
        "line": 0,
    });
    let _ = serde_json::to_writer(&mut *buf, &v);
}

/// The JSON Schema of `foxglove.Log` (Foxglove's published schema, JSON form).
pub fn log_schema() -> Value {
    let levels: Vec<Value> = ["UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"]
        .iter()
        .enumerate()
        .map(|(i, n)| json!({"title": n, "const": i}))
        .collect();
    json!({
        "title": LOG_SCHEMA,
        "description": "A log message",
        "type": "object",
        "properties": {
            "timestamp": {
                "type": "object", "title": "time", "description": "Timestamp of log message (simulated time)",
                "properties": {
                    "sec": {"type": "integer", "minimum": 0},
                    "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
                },
            },
            "level": {"title": "foxglove.LogLevel", "description": "Log level", "oneOf": levels},
            "message": {"type": "string", "description": "Log message"},
            "name": {"type": "string", "description": "Process or node name"},
            "file": {"type": "string", "description": "Filename"},
            "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
        },
    })
}

/// How a field is read from a sample.
enum Get<T> {
    /// An integer.
    Int(fn(&T) -> u64),
    /// A number (a non-finite one is written `null`).
    Num(fn(&T) -> f64),
    /// A number per joint: `<name>_hip`, `<name>_knee`.
    Joints(fn(&T) -> [f64; 2]),
}

/// One field of a message: its name, its title (with the unit) and how it is read.
struct Field<T> {
    name: &'static str,
    title: &'static str,
    get: Get<T>,
}

const fn int<T>(name: &'static str, title: &'static str, get: fn(&T) -> u64) -> Field<T> {
    Field { name, title, get: Get::Int(get) }
}

const fn num<T>(name: &'static str, title: &'static str, get: fn(&T) -> f64) -> Field<T> {
    Field { name, title, get: Get::Num(get) }
}

const fn joints<T>(name: &'static str, title: &'static str, get: fn(&T) -> [f64; 2]) -> Field<T> {
    Field { name, title, get: Get::Joints(get) }
}

const JOINTS: [&str; 2] = ["hip", "knee"];

const STATE_FIELDS: &[Field<JointState>] = &[
    int("seq", "sample index k", |s| s.seq),
    num("t_sim_s", "simulated time t = k·Δt [s]", |s| s.t_sim_s),
    int("stamp_ns", "CLOCK_MONOTONIC at publication [ns]", |s| s.stamp_ns),
    joints("q_h", "measured human angle q_h [rad]", |s| s.q_h_rad),
    joints("dq_h", "measured human velocity q̇_h [rad/s]", |s| s.dq_h_rad_s),
    joints("q_e", "measured exoskeleton angle q_e [rad]", |s| s.q_e_rad),
    joints("dq_e", "measured exoskeleton velocity q̇_e [rad/s]", |s| s.dq_e_rad_s),
    int("plant_mode", "what the plant did with the previous command: 0 tracking, 1 hold, 2 safe, 3 disarmed", |s| {
        u64::from(s.plant_mode)
    }),
];

const ESTIMATE_FIELDS: &[Field<TorqueEstimate>] = &[
    int("seq", "sample index k", |e| e.seq),
    num("t_sim_s", "simulated time t = k·Δt [s]", |e| e.t_sim_s),
    int("stamp_ns", "CLOCK_MONOTONIC at publication [ns]", |e| e.stamp_ns),
    int("state_seq", "seq of the joint state it answers", |e| e.state_seq),
    joints("t_o", "HTMO estimate T_o of the wearer's torque [N·m]", |e| e.t_o_nm),
    int("compute_ns", "the observer's compute time for this sample [ns]", |e| e.compute_ns),
    int("samples_since_start", "samples since the observer (re)started", |e| e.samples_since_start),
];

const COMMAND_FIELDS: &[Field<TorqueCommand>] = &[
    int("seq", "sample index k", |c| c.seq),
    num("t_sim_s", "simulated time t = k·Δt [s]", |c| c.t_sim_s),
    int("stamp_ns", "CLOCK_MONOTONIC at publication [ns]", |c| c.stamp_ns),
    int("state_seq", "seq of the joint state it answers", |c| c.state_seq),
    joints("tau_con", "motor torque command τ_con [N·m]", |c| c.tau_con_nm),
    joints("u", "tracking law output u [N·m]", |c| c.u_nm),
    joints("q_ed", "target exoskeleton trajectory q_ed [rad]", |c| c.q_ed_rad),
    joints("dq_ed", "target velocity q̇_ed [rad/s]", |c| c.dq_ed_rad_s),
    joints("ddq_ed", "target acceleration q̈_ed [rad/s²]", |c| c.ddq_ed_rad_s2),
    joints("tau_jhd", "desired interaction torque τ_Jhd [N·m]", |c| c.tau_jhd_nm),
    joints("tau_crt", "required torque τ_crt, nominal model [N·m]", |c| c.tau_crt_nm),
    joints("t_o", "HTMO estimate T_o used [N·m]", |c| c.t_o_nm),
    int("compute_ns", "the controller's compute time for this sample [ns]", |c| c.compute_ns),
    int("controller", "controller law code", |c| u64::from(c.controller)),
    int("mode", "0 tracking, 1 settling (a just-started stage)", |c| u64::from(c.mode)),
];

fn key(buf: &mut Vec<u8>, first: &mut bool, name: &str, joint: Option<&str>) {
    buf.extend_from_slice(if *first { b"{\"" } else { b",\"" });
    *first = false;
    buf.extend_from_slice(name.as_bytes());
    if let Some(j) = joint {
        buf.push(b'_');
        buf.extend_from_slice(j.as_bytes());
    }
    buf.extend_from_slice(b"\":");
}

/// The flat JSON object of a sample's `fields`.
fn message<T>(buf: &mut Vec<u8>, fields: &[Field<T>], x: &T) {
    buf.clear();
    let mut first = true;
    for f in fields {
        match f.get {
            Get::Int(g) => {
                key(buf, &mut first, f.name, None);
                push_u64(buf, g(x));
            }
            Get::Num(g) => {
                key(buf, &mut first, f.name, None);
                push_f64(buf, g(x));
            }
            Get::Joints(g) => {
                for (j, v) in JOINTS.iter().zip(g(x)) {
                    key(buf, &mut first, f.name, Some(j));
                    push_f64(buf, v);
                }
            }
        }
    }
    buf.push(b'}');
}

/// The JSON Schema of a message of `fields`; a joint's title is the field's with the
/// joint named before the unit ("measured human angle q_h, knee [rad]").
fn schema<T>(title: &str, description: &str, fields: &[Field<T>]) -> Value {
    let mut props = serde_json::Map::new();
    for f in fields {
        match f.get {
            Get::Int(_) => {
                props.insert(f.name.into(), json!({"type": "integer", "title": f.title}));
            }
            Get::Num(_) => {
                props.insert(f.name.into(), json!({"type": ["number", "null"], "title": f.title}));
            }
            Get::Joints(_) => {
                for j in JOINTS {
                    let t = match f.title.rsplit_once(" [") {
                        Some((what, unit)) => format!("{what}, {j} [{unit}"),
                        None => format!("{}, {j}", f.title),
                    };
                    props.insert(format!("{}_{j}", f.name), json!({"type": ["number", "null"], "title": t}));
                }
            }
        }
    }
    let required: Vec<&String> = props.keys().collect();
    json!({"title": title, "description": description, "type": "object", "properties": props, "required": required})
}

/// The JSON Schema of `/exo/state` messages.
pub fn state_schema() -> Value {
    schema("exo_aan.JointState", "The plant's measured joint state of one sample (what the stages see)", STATE_FIELDS)
}

/// The JSON Schema of `/exo/estimate` messages.
pub fn estimate_schema() -> Value {
    schema("exo_aan.TorqueEstimate", "The observer's estimate of the wearer's torque for one sample", ESTIMATE_FIELDS)
}

/// The JSON Schema of `/exo/command` messages.
pub fn command_schema() -> Value {
    schema(
        "exo_aan.TorqueCommand",
        "The controller's command for one sample, with its intermediate terms",
        COMMAND_FIELDS,
    )
}

/// The JSON message of a joint state.
pub fn state_message(buf: &mut Vec<u8>, s: &JointState) {
    message(buf, STATE_FIELDS, s);
}

/// The JSON message of an estimate.
pub fn estimate_message(buf: &mut Vec<u8>, e: &TorqueEstimate) {
    message(buf, ESTIMATE_FIELDS, e);
}

/// The JSON message of a command.
pub fn command_message(buf: &mut Vec<u8>, c: &TorqueCommand) {
    message(buf, COMMAND_FIELDS, c);
}

/// The bridge could not start.
#[derive(Debug, thiserror::Error)]
#[error("Foxglove server on {addr}: {reason}")]
pub struct FoxgloveError {
    /// The address asked for.
    pub addr: SocketAddr,
    /// Why (e.g. the address is in use or not this host's).
    pub reason: String,
}

/// One channel and what it has sent.
struct Out {
    ch: Arc<RawChannel>,
    /// `None`: every sample (heartbeats, log).
    every: Option<Decimator>,
    sent: u64,
}

impl Out {
    fn new(
        ctx: &Arc<Context>,
        topic: &str,
        schema_name: &str,
        schema: &Value,
        every: Option<Decimator>,
    ) -> Result<Self, String> {
        let ch = ctx
            .channel_builder(topic)
            .message_encoding(MESSAGE_ENCODING)
            .schema(Schema::new(schema_name, SCHEMA_ENCODING, schema.to_string().into_bytes()))
            .build_raw()
            .map_err(|e| e.to_string())?;
        Ok(Self { ch, every, sent: 0 })
    }

    /// Offers a sample valid at `t_sim_s`: kept by the decimator and wanted by a client,
    /// it is written by `write` into `buf` and sent.
    fn offer(&mut self, buf: &mut Vec<u8>, t_sim_s: f64, write: impl FnOnce(&mut Vec<u8>)) {
        if self.every.as_mut().is_some_and(|d| !d.keep(t_sim_s)) || !self.ch.has_sinks() {
            return;
        }
        write(buf);
        self.ch.log_with_meta(buf, PartialMetadata::with_log_time(sim_time_ns(t_sim_s)));
        self.sent += 1;
    }
}

/// The Foxglove bridge: the server and its channels, fed by the drain.
pub struct Bridge {
    server: Option<WebSocketServerHandle>,
    /// The channels' context: the server holds it weakly, so the bridge keeps it alive.
    _ctx: Arc<Context>,
    url: String,
    rate_hz: u32,
    truth: Out,
    state: Out,
    estimate: Out,
    command: Out,
    /// In [`ProcessKind::STAGES`] order.
    health: [Out; 3],
    log: Out,
    events: EventWatch,
    pending: Vec<LogEntry>,
    buf: Vec<u8>,
}

impl std::fmt::Debug for Bridge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bridge").field("url", &self.url).field("rate_hz", &self.rate_hz).finish_non_exhaustive()
    }
}

impl Bridge {
    /// Creates the channels and starts the server on `cfg.bind` (`prefix` is shown as
    /// the server's name). The server's threads are started from a thread that blocks
    /// SIGINT/SIGTERM, so the process's signals keep going to the drain thread.
    pub fn start(cfg: &FoxgloveConfig, prefix: &str) -> Result<Self, FoxgloveError> {
        let fail = |reason: String| FoxgloveError { addr: cfg.bind, reason };
        let ctx = Context::new();
        let every = Some(Decimator::new(cfg.rate_hz));
        let truth = Out::new(&ctx, TRUTH_TOPIC, TRUTH_SCHEMA, &truth_schema(), every).map_err(fail)?;
        let state = Out::new(&ctx, STATE_TOPIC, "exo_aan.JointState", &state_schema(), every).map_err(fail)?;
        let estimate =
            Out::new(&ctx, ESTIMATE_TOPIC, "exo_aan.TorqueEstimate", &estimate_schema(), every).map_err(fail)?;
        let command = Out::new(&ctx, COMMAND_TOPIC, "exo_aan.TorqueCommand", &command_schema(), every).map_err(fail)?;
        let hs = health_schema();
        let [a, b, c] = ProcessKind::STAGES;
        let health = [
            Out::new(&ctx, &health_topic(a), HEALTH_SCHEMA, &hs, None).map_err(fail)?,
            Out::new(&ctx, &health_topic(b), HEALTH_SCHEMA, &hs, None).map_err(fail)?,
            Out::new(&ctx, &health_topic(c), HEALTH_SCHEMA, &hs, None).map_err(fail)?,
        ];
        let log = Out::new(&ctx, LOG_TOPIC, LOG_SCHEMA, &log_schema(), None).map_err(fail)?;
        let info = HashMap::from([
            ("prefix".to_owned(), prefix.to_owned()),
            ("rate_hz".to_owned(), cfg.rate_hz.to_string()),
            ("monitor".to_owned(), format!("exo-monitor {}", env!("CARGO_PKG_VERSION"))),
        ]);
        // No `.capabilities(…)`: none is advertised (no client publish, parameters,
        // services or assets), so the server takes nothing from its clients.
        let server = WebSocketServer::new()
            .context(&ctx)
            .name(format!("exo-aan {prefix}"))
            .bind(cfg.bind.ip().to_string(), cfg.bind.port())
            .message_backlog_size(BACKLOG)
            .server_info(info);
        let handle = std::thread::Builder::new()
            .name("exo-monitor-foxglove".into())
            .spawn(move || {
                let _ = exo_shared::signal::block_in_current_thread();
                server.start_blocking().map_err(|e| e.to_string())
            })
            .map_err(|e| fail(e.to_string()))?
            .join()
            .map_err(|_| fail("the server thread panicked".into()))?
            .map_err(fail)?;
        let url = match cfg.bind {
            SocketAddr::V4(a) => format!("ws://{}:{}", a.ip(), handle.port()),
            SocketAddr::V6(a) => format!("ws://[{}]:{}", a.ip(), handle.port()),
        };
        Ok(Self {
            server: Some(handle),
            _ctx: ctx,
            url,
            rate_hz: cfg.rate_hz,
            truth,
            state,
            estimate,
            command,
            health,
            log,
            events: EventWatch::default(),
            pending: Vec::new(),
            buf: Vec::with_capacity(2048),
        })
    }

    /// The address clients connect to (`ws://host:port`, the real port when bound to 0).
    pub fn url(&self) -> &str {
        &self.url
    }

    fn channels(&self) -> impl Iterator<Item = &Out> {
        [&self.truth, &self.state, &self.estimate, &self.command].into_iter().chain(&self.health).chain([&self.log])
    }

    /// Messages sent per topic.
    pub fn counts(&self) -> BTreeMap<String, u64> {
        self.channels().map(|o| (o.ch.topic().to_owned(), o.sent)).collect()
    }

    /// `{"url", "rate_hz", "clients", "messages": {topic: n}}` so far.
    pub fn progress(&self) -> Value {
        json!({
            "url": self.url,
            "rate_hz": self.rate_hz,
            "clients": self.server.as_ref().map_or(0, WebSocketServerHandle::client_count),
            "messages": self.counts(),
        })
    }

    /// Stops the server (its clients are disconnected) and reports what was sent.
    pub fn finish(mut self) -> Value {
        let report = self.progress();
        if let Some(s) = self.server.take() {
            s.stop().wait_blocking();
        }
        report
    }

    fn flush_log(&mut self) {
        let (log, buf) = (&mut self.log, &mut self.buf);
        for e in self.pending.drain(..) {
            log.offer(buf, e.t_sim_s, |b| log_message(b, &e));
        }
    }
}

impl Sink for Bridge {
    fn truth(&mut self, t: &PlantTruth) -> Result<(), RecordError> {
        self.events.on_truth(t, &mut self.pending);
        self.flush_log();
        self.truth.offer(&mut self.buf, t.t_sim_s, |b| truth_message(b, t));
        Ok(())
    }

    fn health(&mut self, h: &Health) -> Result<(), RecordError> {
        self.events.on_health(h, &mut self.pending);
        self.flush_log();
        let Some(i) = h.process_kind().and_then(|k| ProcessKind::STAGES.iter().position(|s| *s == k)) else {
            return Ok(()); // not a loop stage
        };
        self.health[i].offer(&mut self.buf, h.t_sim_s, |b| {
            b.clear();
            let _ = serde_json::to_writer(&mut *b, &health_message(h));
        });
        Ok(())
    }

    fn state(&mut self, s: &JointState) {
        self.state.offer(&mut self.buf, s.t_sim_s, |b| state_message(b, s));
    }

    fn estimate(&mut self, e: &TorqueEstimate) {
        self.estimate.offer(&mut self.buf, e.t_sim_s, |b| estimate_message(b, e));
    }

    fn command(&mut self, c: &TorqueCommand) {
        self.command.offer(&mut self.buf, c.t_sim_s, |b| command_message(b, c));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::state::tests::{S, heartbeat, truth};

    fn keys(v: &Value) -> Vec<String> {
        v.as_object().unwrap().keys().cloned().collect()
    }

    #[test]
    fn the_decimator_keeps_rate_samples_per_simulated_second() {
        for rate in [1, 7, 100, 300, 999, 1000] {
            let mut d = Decimator::new(rate);
            let kept = (0..3000u64).filter(|k| d.keep(*k as f64 * 1e-3)).count();
            assert_eq!(kept as u32, 3 * rate, "rate {rate}");
        }
        // At 100 Hz: the first sample of every 10 ms slot.
        let mut d = Decimator::new(100);
        let kept: Vec<u64> = (0..35u64).filter(|k| d.keep(*k as f64 * 1e-3)).collect();
        assert_eq!(kept, [0, 10, 20, 30]);
        // A run starting again opens a slot at once; a repeated time does not.
        assert!(d.keep(0.0));
        assert!(!d.keep(0.0));
        assert!(!d.keep(0.009));
        assert!(d.keep(0.010));
    }

    #[test]
    fn messages_match_their_schemas_and_carry_units_in_the_titles() {
        let s = JointState {
            seq: 7,
            t_sim_s: 0.007,
            stamp_ns: 99,
            q_h_rad: [0.1, f64::NAN],
            dq_h_rad_s: [0.0; 2],
            q_e_rad: [0.3, 0.4],
            dq_e_rad_s: [0.0; 2],
            plant_mode: 2,
        };
        let mut buf = Vec::new();
        state_message(&mut buf, &s);
        let v: Value = serde_json::from_slice(&buf).unwrap();
        assert_eq!(keys(&v), keys(&state_schema()["properties"]));
        assert_eq!(
            (v["seq"].as_u64(), v["q_e_knee"].as_f64(), v["plant_mode"].as_u64()),
            (Some(7), Some(0.4), Some(2))
        );
        assert!(v["q_h_knee"].is_null());
        assert_eq!(state_schema()["properties"]["q_e_knee"]["title"], "measured exoskeleton angle q_e, knee [rad]");

        let e = TorqueEstimate {
            seq: 3,
            t_sim_s: 0.003,
            stamp_ns: 5,
            state_seq: 3,
            t_o_nm: [1.5, -2.0],
            compute_ns: 1200,
            samples_since_start: 4,
        };
        estimate_message(&mut buf, &e);
        let v: Value = serde_json::from_slice(&buf).unwrap();
        assert_eq!(keys(&v), keys(&estimate_schema()["properties"]));
        assert_eq!(v["t_o_knee"].as_f64(), Some(-2.0));
        assert_eq!(
            estimate_schema()["properties"]["t_o_hip"]["title"],
            "HTMO estimate T_o of the wearer's torque, hip [N·m]"
        );

        let c = TorqueCommand {
            seq: 3,
            t_sim_s: 0.003,
            stamp_ns: 6,
            state_seq: 3,
            tau_con_nm: [0.1 + 0.2, 2.0],
            u_nm: [0.0; 2],
            q_ed_rad: [0.5, 0.6],
            dq_ed_rad_s: [0.0; 2],
            ddq_ed_rad_s2: [0.0; 2],
            tau_jhd_nm: [-1.0, 1.0],
            tau_crt_nm: [0.0; 2],
            t_o_nm: [0.0; 2],
            compute_ns: 3000,
            controller: 0,
            mode: 1,
        };
        command_message(&mut buf, &c);
        let v: Value = serde_json::from_slice(&buf).unwrap();
        assert_eq!(keys(&v), keys(&command_schema()["properties"]));
        assert_eq!(v["tau_con_hip"].as_f64().unwrap().to_bits(), (0.1f64 + 0.2).to_bits());
        assert_eq!((v["tau_jhd_hip"].as_f64(), v["mode"].as_u64()), (Some(-1.0), Some(1)));
        assert_eq!(command_schema()["properties"]["ddq_ed_knee"]["title"], "target acceleration q̈_ed, knee [rad/s²]");
        // The truth channel is the recording's: its titles carry the units too.
        assert_eq!(truth_schema()["properties"]["tau_jh_hip"]["title"], "true interaction torque τ_Jh, hip [N·m]");
    }

    fn row(seq: u64, mode: PlantMode) -> PlantTruth {
        let mut t = truth(seq);
        t.plant_mode = u32::from(mode.code());
        t
    }

    #[test]
    fn mode_changes_become_log_messages_at_their_cycle() {
        let mut w = EventWatch::default();
        let mut out = Vec::new();
        let modes = [
            (0, PlantMode::Disarmed),
            (5, PlantMode::Tracking),
            (100, PlantMode::Hold),
            (102, PlantMode::Safe),
            (160, PlantMode::Tracking),
        ];
        let mode_at = |k: u64| modes.iter().rev().find(|(from, _)| k >= *from).unwrap().1;
        for k in 0..200 {
            if k == 150 {
                continue; // one sample lost
            }
            w.on_truth(&row(k, mode_at(k)), &mut out);
        }
        let got: Vec<(Level, &str)> = out.iter().map(|e| (e.level, e.message.as_str())).collect();
        assert_eq!(got.len(), 6, "{got:#?}");
        assert!(got[0].1.starts_with("attached at k = 0 (t = 0.000 s): plant disarmed"), "{got:?}");
        assert_eq!(got[1], (Level::Info, "armed at k = 5 (t = 0.005 s): the controller's commands are applied"));
        assert_eq!(got[2].0, Level::Debug);
        assert!(got[3].1.starts_with("safe mode at k = 102 (t = 0.102 s) (after hold)"), "{got:?}");
        assert_eq!(got[3].0, Level::Warning);
        assert_eq!(
            got[4],
            (Level::Warning, "1 truth samples lost before k = 151 (t = 0.151 s) (the monitor read too late)")
        );
        assert_eq!(got[5], (Level::Info, "re-armed at k = 160 (t = 0.160 s) after 58 ms in safe mode"));
        assert_eq!(out[5].t_sim_s, 0.160);
        // A new run: seq starts again.
        out.clear();
        w.on_truth(&row(0, PlantMode::Disarmed), &mut out);
        assert!(out[0].message.starts_with("a new plant run"), "{out:?}");
        // The log message is foxglove.Log JSON with the simulated time as its timestamp.
        let mut buf = Vec::new();
        log_message(&mut buf, &LogEntry { level: Level::Warning, t_sim_s: 12.345, name: "plant", message: "m".into() });
        let v: Value = serde_json::from_slice(&buf).unwrap();
        assert_eq!(v["timestamp"], json!({"sec": 12, "nsec": 345_000_000}));
        assert_eq!(
            (v["level"].as_u64(), v["name"].as_str(), v["message"].as_str()),
            (Some(3), Some("plant"), Some("m"))
        );
        for k in keys(&v) {
            assert!(log_schema()["properties"].get(&k).is_some(), "{k}");
        }
    }

    #[test]
    fn process_state_changes_and_restarts_are_logged_once() {
        let mut w = EventWatch::default();
        let mut out = Vec::new();
        let beats = [
            heartbeat(ProcessKind::Controller, 10, S, 0, StageState::Starting),
            heartbeat(ProcessKind::Controller, 10, 2 * S, 0, StageState::Ready),
            heartbeat(ProcessKind::Controller, 10, 3 * S, 5, StageState::Running),
            heartbeat(ProcessKind::Controller, 10, 4 * S, 9, StageState::Running),
            heartbeat(ProcessKind::Plant, 11, 4 * S, 9, StageState::Running),
            heartbeat(ProcessKind::Plant, 11, 5 * S, 9, StageState::Safe),
            heartbeat(ProcessKind::Controller, 12, 5 * S, 0, StageState::Starting),
            heartbeat(ProcessKind::Monitor, 13, 5 * S, 0, StageState::Running),
        ];
        for h in &beats {
            w.on_health(h, &mut out);
        }
        let got: Vec<&str> = out.iter().map(|e| e.message.as_str()).collect();
        assert_eq!(
            got,
            [
                "controller (pid 10): starting",
                "controller: starting → ready",
                "controller: ready → running",
                "plant (pid 11): running",
                "controller restarted: pid 10 → 12 (starting)",
            ]
        );
    }

    #[test]
    fn the_shipped_layout_plots_fields_that_exist() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/foxglove/exo-aan-layout.json");
        let layout: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let mut schemas = BTreeMap::from([
            (TRUTH_TOPIC.to_owned(), truth_schema()),
            (STATE_TOPIC.to_owned(), state_schema()),
            (ESTIMATE_TOPIC.to_owned(), estimate_schema()),
            (COMMAND_TOPIC.to_owned(), command_schema()),
            (LOG_TOPIC.to_owned(), log_schema()),
        ]);
        for k in ProcessKind::STAGES {
            schemas.insert(health_topic(k), health_schema());
        }
        let tree = layout["layout"].to_string();
        let mut fields = 0;
        for (id, panel) in layout["configById"].as_object().unwrap() {
            assert!(tree.contains(&format!("\"{id}\"")), "panel {id} is not placed in the layout");
            let mut paths: Vec<&str> =
                panel["paths"].as_array().into_iter().flatten().map(|p| p["value"].as_str().unwrap()).collect();
            paths.extend(panel["topicToRender"].as_str().or(panel["topicPath"].as_str()));
            for p in paths {
                let (topic, path) = p.split_once('.').unwrap_or((p, ""));
                let mut s = schemas.get(topic).unwrap_or_else(|| panic!("{id}: no topic {topic}"));
                for f in path.split('.').filter(|f| !f.is_empty()) {
                    s = &s["properties"][f];
                    assert!(!s.is_null(), "{id}: {p}: no field {f}");
                    fields += 1;
                }
            }
        }
        assert!(fields >= 20, "{fields}");
    }

    #[test]
    fn the_server_binds_loopback_on_a_free_port_and_reports_its_url() {
        let cfg = FoxgloveConfig { bind: "127.0.0.1:0".parse().unwrap(), rate_hz: 100 };
        let mut b = Bridge::start(&cfg, "unit").unwrap();
        assert!(b.url().starts_with("ws://127.0.0.1:") && !b.url().ends_with(":0"), "{}", b.url());
        // Without a client nothing is sent (and nothing is formatted).
        for k in 0..50 {
            b.truth(&row(k, PlantMode::Tracking)).unwrap();
        }
        let p = b.progress();
        assert_eq!((p["clients"].as_u64(), p["messages"][TRUTH_TOPIC].as_u64()), (Some(0), Some(0)));
        assert_eq!(p["messages"].as_object().unwrap().len(), 8, "{p}");
        // The same port again is refused with the address named.
        let port: u16 = b.url().rsplit(':').next().unwrap().parse().unwrap();
        let again = FoxgloveConfig { bind: SocketAddr::from(([127, 0, 0, 1], port)), rate_hz: 100 };
        let e = Bridge::start(&again, "unit").unwrap_err();
        assert!(e.to_string().contains(&format!("127.0.0.1:{port}")), "{e}");
        b.finish();
    }
}
