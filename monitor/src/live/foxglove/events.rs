//! The plant's mode changes and process events as `foxglove.Log` messages.

use super::*;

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
