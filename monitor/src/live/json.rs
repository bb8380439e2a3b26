//! The headless output: one JSON object per line, a line per second while the monitor
//! runs and a final `{"summary": …}` line when it ends.
//!
//! Per-second line (every key always present; `null` where nothing is known yet):
//!
//! ```text
//! {"t_wall_s": 3.0,                       seconds since the monitor started
//!  "t_sim_s": 2.871,                      simulated time of the latest truth sample
//!  "prefix": "exo-aan",
//!  "attached": {"state": true, "estimate": true, "command": true, "truth": true, "health": true},
//!  "plant_mode": "tracking",              of the latest truth sample (tracking|hold|safe|disarmed)
//!  "processes": {
//!    "plant": {"state": "running",        absent|starting|ready|running|safe|stopping|stalled|dead|stopped
//!              "pid": 1234, "rate_hz": 1000.0, "cycles": 2872, "heartbeat_age_ms": 41.2,
//!              "misses": {"command_late": 0, "command_missing": 0, "command_invalid": 0,
//!                         "stale_input": 0, "budget_overrun": 0, "late_start": 3},
//!              "safe_mode_entries": 0, "rearms": 0,
//!              "compute_ns": LAT, "input_latency_ns": LAT, "sense_to_actuate_ns": LAT,
//!              "stream": {"received", "lost", "first_seq", "last_seq", "restarts"}},
//!    "observer": {… the same without sense_to_actuate_ns …},
//!    "controller": {…}},
//!  "tracking_rms_rad": {"exo": [hip, knee], "human": [hip, knee]},   t ≥ 1 s, or null
//!  "samples": {"received": 2872, "lost": 0, "first_seq": 0, "last_seq": 2871, "restarts": 0},
//!  "record": {…}}                         record only: rows and messages written so far
//!                                         (foxglove: "foxglove": {"url", "rate_hz", "clients", "messages": {topic: n}})
//! ```
//!
//! `LAT` = `{"window_s", "count", "p50", "p99", "p999", "max"}` in ns. `window_s` says what
//! it covers: 5 (sliding, from every sample: sense→actuate from `truth`, observer and
//! controller compute from `estimate` / `command`), 0.1 (the process's latest heartbeat
//! window: plant compute, every input latency), or `null` in the summary (since attaching).
//! `samples` is the truth stream, one sample per cycle: `lost` counts the gaps in its `seq`
//! (samples overwritten in the monitor's 4096-sample buffer), never silently. `stream` is a
//! process's own data stream (state, estimate, command), which the monitor only samples:
//! its `lost` is informational.
//!
//! Summary line: `{"summary": {…the per-second keys, with the latencies since attaching…,
//! "exit": "signal"|"duration"|"plant-stopped"|"quit", "heartbeats": N}}`.

use crate::live::state::{Liveness, MonitorState, ProcessView};
use exo_shared::wire::{Health, LatencySummary, MissKind, ProcessKind};
use serde_json::{Map, Value, json};

/// A latency summary as `{"window_s", "count", "p50", "p99", "p999", "max"}` (ns).
pub fn latency(s: &LatencySummary, window_s: Option<f64>) -> Value {
    json!({
        "window_s": window_s, "count": s.count, "p50": s.p50_ns, "p99": s.p99_ns,
        "p999": s.p999_ns, "max": s.max_ns,
    })
}

/// A heartbeat's miss counters by name.
pub fn misses(h: &Health) -> Value {
    let mut m = Map::new();
    for k in MissKind::ALL {
        m.insert(k.name().to_owned(), h.miss(k).into());
    }
    Value::Object(m)
}

fn round(x: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    (x * f).round() / f
}

/// One process; `totals`: latencies since attaching instead of the sliding windows.
pub fn process(p: &ProcessView, st: &MonitorState, totals: bool) -> Value {
    let now = st.now_ns;
    let h = p.last;
    let compute = if totals && p.compute_total.count() > 0 {
        latency(&p.compute_total.summary(), None)
    } else {
        let (s, w) = p.compute_summary(now);
        latency(&s, Some(w))
    };
    let mut o = json!({
        "state": p.liveness(now).name(),
        "pid": h.map(|h| h.pid),
        "rate_hz": p.rate_hz(now).map(|r| round(r, 1)),
        "cycles": h.map(|h| h.cycles),
        "heartbeat_age_ms": p.age_ns(now).map(|a| round(a as f64 * 1e-6, 1)),
        "misses": h.as_ref().map(misses),
        "safe_mode_entries": h.map(|h| h.safe_mode_entries),
        "rearms": h.map(|h| h.rearms),
        "compute_ns": compute,
        "input_latency_ns": h.map(|h| latency(&h.input_latency, Some(0.1))),
        "stream": p.stream.to_json(),
    });
    if p.kind == ProcessKind::Plant {
        o["sense_to_actuate_ns"] = sense_to_actuate(st, totals);
        o["faults"] = h.map_or(Value::Null, |h| faults(&h));
    }
    o
}

/// The plant's graded faults: `{"warning", "non_fatal", "fatal", "by_kind": {...}}`.
fn faults(h: &exo_shared::wire::Health) -> Value {
    let mut kinds = serde_json::Map::new();
    for k in exo_shared::wire::FaultKind::ALL {
        kinds.insert(k.name().to_owned(), h.faults[k as usize].into());
    }
    let [w, n, f] = h.fault_grades;
    json!({ "warning": w, "non_fatal": n, "fatal": f, "by_kind": kinds })
}

fn sense_to_actuate(st: &MonitorState, totals: bool) -> Value {
    if totals {
        latency(&st.sense_to_actuate_total.summary(), None)
    } else {
        let w = &st.sense_to_actuate;
        latency(&w.summary(st.now_ns), Some(w.span_s() as f64))
    }
}

/// The per-second line (`extra`: what the recorder or the Foxglove bridge adds, under
/// its key `record` or `foxglove`).
pub fn line(st: &MonitorState, extra: Option<(&str, Value)>) -> Value {
    let mut o = common(st, false);
    if let Some((k, v)) = extra {
        o[k] = v;
    }
    o
}

/// The final line's object (wrapped as `{"summary": …}` by [`summary_line`]).
pub fn summary(st: &MonitorState, exit: &str, extra: Option<(&str, Value)>) -> Value {
    let mut o = common(st, true);
    o["exit"] = exit.into();
    o["heartbeats"] = st.heartbeats.into();
    if let Some((k, v)) = extra {
        o[k] = v;
    }
    o
}

/// `{"summary": summary(…)}`.
pub fn summary_line(summary: &Value) -> Value {
    json!({ "summary": summary })
}

fn common(st: &MonitorState, totals: bool) -> Value {
    let mut processes = Map::new();
    for p in &st.processes {
        processes.insert(p.kind.name().to_owned(), process(p, st, totals));
    }
    let rms = st.rms.rms();
    json!({
        "t_wall_s": round(st.wall_s(), 3),
        "t_sim_s": st.t_sim_s(),
        "prefix": st.prefix,
        "attached": st.attached.to_json(),
        "plant_mode": st.plant_mode().map(plant_mode_name),
        "processes": processes,
        "tracking_rms_rad": {
            "exo": rms.map(|r| r.0),
            "human": rms.map(|r| r.1),
        },
        "samples": st.truth.to_json(),
        "last_error": st.last_error,
    })
}

/// The name of a plant mode (tracking, hold, safe, disarmed).
pub fn plant_mode_name(m: exo_shared::trace::PlantMode) -> &'static str {
    use exo_shared::trace::PlantMode;
    match m {
        PlantMode::Tracking => "tracking",
        PlantMode::Hold => "hold",
        PlantMode::Safe => "safe",
        PlantMode::Disarmed => "disarmed",
    }
}

/// The one-line human summary for stderr.
pub fn stderr_summary(st: &MonitorState, exit: &str) -> String {
    let states: Vec<String> =
        st.processes.iter().map(|p| format!("{} {}", p.kind.name(), p.liveness(st.now_ns).name())).collect();
    let mut s = format!(
        "exo-monitor: {exit} after {:.1} s: {} truth samples received, {} lost (gaps in seq); {}",
        st.wall_s(),
        st.truth.received,
        st.truth.lost,
        states.join(", ")
    );
    if st.truth.lost > 0 {
        s.push_str(&format!(
            "\nexo-monitor: WARNING: {} samples were lost: the monitor did not read for longer than its {}-sample buffer",
            st.truth.lost,
            exo_shared::services::TRUTH_MONITOR_BUFFER
        ));
    }
    s
}

/// True for states in which a process is not cycling any more.
pub fn is_finished(l: Liveness) -> bool {
    matches!(l, Liveness::Stopping | Liveness::Stopped | Liveness::Dead)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::state::tests::{S, heartbeat, truth};
    use exo_shared::wire::{StageState, TorqueEstimate};

    fn state() -> MonitorState {
        let mut st = MonitorState::new("run7", 1000 * S - 2 * S);
        st.attached.truth = true;
        st.attached.health = true;
        for i in 0..=10u64 {
            let mut h = heartbeat(ProcessKind::Plant, 11, 1000 * S + i * S / 10, i * 100, StageState::Running);
            h.misses[MissKind::CommandLate as usize] = 2;
            h.misses[MissKind::LateStart as usize] = 5;
            h.compute = LatencySummary { count: 100, p50_ns: 12_000, p99_ns: 15_000, p999_ns: 16_000, max_ns: 17_000 };
            st.on_health(&h);
        }
        st.on_health(&heartbeat(ProcessKind::Observer, 12, 1000 * S, 0, StageState::Running));
        for seq in 0..1100 {
            st.on_truth(&truth(seq));
        }
        st.on_estimate(&TorqueEstimate {
            seq: 0,
            t_sim_s: 0.0,
            stamp_ns: 1001 * S,
            state_seq: 0,
            t_o_nm: [0.0; 2],
            compute_ns: 3000,
            samples_since_start: 0,
        });
        st.now_ns = 1001 * S + S / 10;
        st
    }

    #[test]
    fn the_line_has_every_documented_key() {
        let st = state();
        let l = line(&st, None);
        for k in ["t_wall_s", "t_sim_s", "prefix", "attached", "plant_mode", "processes", "tracking_rms_rad", "samples"]
        {
            assert!(l.get(k).is_some(), "missing {k}: {l}");
        }
        assert_eq!(l["t_wall_s"], 3.1);
        assert_eq!(l["prefix"], "run7");
        assert_eq!(l["plant_mode"], "tracking");
        assert_eq!(l["samples"]["received"], 1100);
        assert_eq!(l["samples"]["lost"], 0);
        let plant = &l["processes"]["plant"];
        assert_eq!(plant["state"], "running");
        assert_eq!(plant["pid"], 11);
        assert_eq!(plant["rate_hz"], 1000.0);
        assert_eq!(plant["cycles"], 1000);
        assert_eq!(plant["misses"]["command_late"], 2);
        assert_eq!(plant["misses"]["late_start"], 5);
        assert_eq!(plant["compute_ns"]["p99"], 15_000);
        assert_eq!(plant["compute_ns"]["window_s"], 0.1);
        assert_eq!(plant["sense_to_actuate_ns"]["window_s"], 5.0);
        assert!(plant["sense_to_actuate_ns"]["count"].as_u64().unwrap() > 0);
        let obs = &l["processes"]["observer"];
        assert_eq!(obs["state"], "dead", "its only heartbeat is 1.1 s old");
        assert_eq!(obs["rate_hz"], 0.0);
        assert_eq!(obs["compute_ns"]["count"], 1);
        assert!(obs.get("sense_to_actuate_ns").is_none());
        let ctl = &l["processes"]["controller"];
        assert_eq!(ctl["state"], "absent");
        assert!(ctl["pid"].is_null() && ctl["misses"].is_null() && ctl["rate_hz"].is_null());
        let exo = l["tracking_rms_rad"]["exo"].as_array().unwrap();
        assert!((exo[0].as_f64().unwrap() - 0.002).abs() < 1e-12);
        // One line of text, parseable back.
        let text = l.to_string();
        assert!(!text.contains('\n'));
        let back: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(back, l);
    }

    #[test]
    fn the_summary_wraps_totals_and_the_exit_reason() {
        let st = state();
        let s = summary(&st, "signal", Some(("record", json!({"csv_rows": 1100}))));
        assert_eq!(s["exit"], "signal");
        assert_eq!(s["record"]["csv_rows"], 1100);
        assert!(s["processes"]["plant"]["sense_to_actuate_ns"]["window_s"].is_null());
        assert_eq!(s["processes"]["plant"]["sense_to_actuate_ns"]["count"], 1100);
        let wrapped = summary_line(&s);
        assert_eq!(wrapped["summary"]["samples"]["received"], 1100);
        let text = stderr_summary(&st, "signal");
        assert!(text.contains("1100 truth samples received, 0 lost"), "{text}");
        assert!(!text.contains("WARNING"));
    }

    #[test]
    fn lost_samples_are_reported_on_stderr() {
        let mut st = state();
        st.on_truth(&truth(1200));
        let text = stderr_summary(&st, "duration");
        assert!(text.contains("100 lost"), "{text}");
        assert!(text.contains("WARNING: 100 samples were lost"), "{text}");
    }
}
