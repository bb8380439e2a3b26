//! `latency.json` and `BENCHMARKS.md` from the outcomes of a run.
//!
//! # `latency.json` (schema `exo-aan-bench/1`)
//!
//! ```text
//! {
//!   "schema": "exo-aan-bench/1",
//!   "mode": "full" | "quick",
//!   "started_utc", "wall_s",
//!   "machine": { "nproc", "kernel", "cpu_model", "preemption", "loadavg_at_start", "root", … },
//!   "stressor": "stress-ng --cpu 2 …" | "builtin (…)",
//!   "monitor": "exo-monitor" | "bench-attach",
//!   "durations": { "key_s", "short_s", "compute_s", "chain_s", "timer_s", "floor_stress_s", "busy_s", "lockstep_sim_s" },
//!   "configurations": { NAME: CONFIGURATION, … },
//!   "ratios": { NAME: number | null, … },
//!   "goals": [ GOAL, … ],
//!   "math_step": { "source", "laws": { "apc" | "lqr" | "aansmc": { "ns_per_step", "mean_ns", "ci95_ns", "steps_per_s" } } },
//!   "lockstep": { "steps_per_s", "cycles", "wall_time_s", "sense_to_actuate_ns", "placement", "error" }
//! }
//!
//! CONFIGURATION = {
//!   "kind": "pipeline" | "floor-a" | "floor-b" | "floor-c",
//!   "transport": "iceoryx2" | "uds" | "none",
//!   "wait": "event" | "busy-poll" | "timer",
//!   "metric": what "percentiles" measure (sense→actuate; the chain's round trip; the
//!             timer's wake-up lateness; the observer + controller compute),
//!   "percentiles": PERCENTILES,              // ns
//!   "misses_per_million": number,            // deadline misses per 10^6 cycles
//!   "misses": { "total", "by_kind": { kind: count } },
//!   "late_1ms_per_million": number | null,   // wake-ups > 1 ms late (floors, UDS plant)
//!   "cycles", "duration_s", "wall_s",
//!   "placement": { "name", "plant" | "observer" | "controller": { "cpu", "fifo_priority", "mlockall", "dma_latency_zero" }, "monitor_cpu" },
//!   "fifo", "dma_latency", "stress": null | stressor, "monitor": null | monitor, "key", "factorial",
//!   "hops": { "plant_to_observer", "observer_to_controller", "controller_to_plant": PERCENTILES } | null,
//!   "compute": { "observer", "controller": PERCENTILES } | null,
//!   "wake_lateness": PERCENTILES | null,
//!   "cdf": [[level %, ns], …],               // level 100 = max
//!   "cpu_busy_pct": [cpu0, cpu1, …],         // the whole machine during the run (incl. steal)
//!   "cpu_steal_pct": [cpu0, cpu1, …],        // vCPU time the hypervisor gave to others
//!   "rt": { "fifo_requested", "fifo_applied", "dma_requested", "dma_applied", "warnings": [..] },
//!   "same_as": null | NAME,                  // not run: identical settings to NAME
//!   "error": null | text,
//!   "notes": text
//! }
//! PERCENTILES = { "count", "p50", "p90", "p99", "p999", "p9999", "max" }   // ns
//! GOAL = { "id", "goal", "configuration", "measured", "target", "unit", "met": bool | null,
//!          "reason", "closest": { "configuration", "value" } | null }
//! ```

use crate::bench::plan::{Config, Durations, What, names};
use crate::bench::run::Outcome;
use crate::bench::stats::{KEYS, Percentiles, per_million};
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;

/// The schema tag of `latency.json`.
pub const SCHEMA: &str = "exo-aan-bench/1";

/// The ratio keys of `latency.json`'s `"ratios"`.
pub const RATIO_KEYS: [&str; 16] = [
    "pipeline_over_floor_b_p50",
    "pipeline_over_floor_b_p99",
    "pipeline_over_floor_b_stress_p50",
    "pipeline_over_floor_b_stress_p99",
    "pipeline_over_floor_a_plus_b_p50",
    "pipeline_over_uds_p50",
    "pipeline_over_uds_p99",
    "pipeline_misses_over_timer_misses",
    "pipeline_misses_over_timer_misses_stress",
    "monitor_attached_over_detached_p50",
    "monitor_attached_over_detached_p99",
    "detached_repeat_over_detached_p50",
    "detached_repeat_over_detached_p99",
    "busy_poll_uds_over_iox_hop_p50",
    "busy_poll_uds_over_iox_hop_p99",
    "busy_poll_uds_over_iox_p50",
];

/// The goal ids, in the issue's order.
pub const GOAL_IDS: [&str; 7] = [
    "p50_within_1.3x_floor_b",
    "p99_within_50us",
    "p9999_within_250us",
    "misses_within_timer_floor",
    "iceoryx2_not_slower_than_uds_event",
    "iceoryx2_10x_uds_busy_poll",
    "monitor_changes_p99_within_5pct",
];

/// The keys every configuration entry has.
pub const CONFIG_KEYS: [&str; 29] = [
    "kind",
    "transport",
    "wait",
    "metric",
    "percentiles",
    "misses_per_million",
    "misses",
    "late_1ms_per_million",
    "cycles",
    "duration_s",
    "wall_s",
    "placement",
    "fifo",
    "dma_latency",
    "stress",
    "monitor",
    "key",
    "factorial",
    "hops",
    "compute",
    "wake_lateness",
    "cdf",
    "cpu_busy_pct",
    "cpu_steal_pct",
    "rt",
    "same_as",
    "error",
    "notes",
    "name",
];

/// The figures of one configuration, as the report uses them.
#[derive(Debug, Clone)]
pub struct Figures {
    /// The configuration.
    pub config: Config,
    /// The main latency.
    pub p: Percentiles,
    /// Hops (pipeline and chain): plant→observer, observer→controller, controller→plant.
    pub hops: Option<[Percentiles; 3]>,
    /// Observer and controller compute (pipeline).
    pub compute: Option<[Percentiles; 2]>,
    /// Wake-up lateness of the clock.
    pub lateness: Option<Percentiles>,
    /// Cycles.
    pub cycles: u64,
    /// Misses by kind.
    pub misses: BTreeMap<String, u64>,
    /// Wake-ups more than 1 ms late, where known.
    pub late_1ms: Option<u64>,
    /// CDF points.
    pub cdf: Vec<(f64, u64)>,
    /// CPU busy %.
    pub cpu_busy_pct: Vec<f64>,
    /// vCPU steal %.
    pub cpu_steal_pct: Vec<f64>,
    /// Wall time, s.
    pub wall_s: f64,
    /// RT requested/applied.
    pub rt: Value,
    /// Failure text.
    pub error: Option<String>,
    /// Monitor used.
    pub monitor: Option<String>,
    /// Stressor used.
    pub stressor: Option<String>,
    /// How the plant's run ended (`exit` of its summary), pipelines only.
    pub plant_exit: Option<String>,
}

impl Figures {
    /// Deadline misses in total.
    pub fn misses_total(&self) -> u64 {
        self.misses.values().sum()
    }

    /// Deadline misses per 10⁶ cycles.
    pub fn mpm(&self) -> f64 {
        per_million(self.misses_total(), self.cycles)
    }
}

fn pct(v: &Value) -> Percentiles {
    Percentiles::from_json(v).unwrap_or_default()
}

fn cdf_of(v: &Value) -> Option<Vec<(f64, u64)>> {
    let a = v.as_array()?;
    let pts: Vec<(f64, u64)> = a.iter().filter_map(|p| Some((p.get(0)?.as_f64()?, p.get(1)?.as_u64()?))).collect();
    (!pts.is_empty()).then_some(pts)
}

fn misses_of(v: &Value) -> BTreeMap<String, u64> {
    v.as_object().map(|m| m.iter().filter_map(|(k, v)| Some((k.clone(), v.as_u64()?))).collect()).unwrap_or_default()
}

/// What the summaries say about SCHED_FIFO and the DMA-latency request.
fn rt_of(c: &Config, s: &BTreeMap<String, Value>) -> Value {
    let mut warnings = Vec::new();
    let (mut fifo_ok, mut dma_ok) = (true, !c.dma);
    let requested = [
        ("plant", &c.placement.plant),
        ("observer", &c.placement.observer),
        ("controller", &c.placement.controller),
        ("chain-head", &c.placement.plant),
        ("chain-hop1", &c.placement.observer),
        ("chain-hop2", &c.placement.controller),
        ("timer", &c.placement.plant),
        ("compute", &c.placement.plant),
    ];
    for (name, rt) in requested {
        let Some(sum) = s.get(name) else { continue };
        let applied: Vec<&str> =
            sum["rt"]["applied"].as_array().into_iter().flatten().filter_map(Value::as_str).collect();
        for w in sum["rt"]["warnings"].as_array().into_iter().flatten().filter_map(Value::as_str) {
            warnings.push(format!("{name}: {w}"));
        }
        if rt.fifo_priority.is_some() && !applied.iter().any(|l| l.starts_with("SCHED_FIFO")) {
            fifo_ok = false;
        }
        if rt.dma_latency_zero && applied.iter().any(|l| l.contains("cpu_dma_latency")) {
            dma_ok = true;
        }
    }
    json!({
        "fifo_requested": c.fifo,
        "fifo_applied": c.fifo && fifo_ok,
        "dma_requested": c.dma,
        "dma_applied": c.dma && dma_ok,
        "warnings": warnings,
    })
}

/// The figures of an outcome.
pub fn figures(o: &Outcome) -> Figures {
    let s = &o.summaries;
    let get = |n: &str| s.get(n).cloned().unwrap_or(Value::Null);
    let c = &o.config;
    let (p, hops, compute, lateness, cycles, misses, late_1ms, cdf) = match c.what {
        What::Pipeline { .. } => {
            let (pl, ob, ct) = (get("plant"), get("observer"), get("controller"));
            let p = pct(&pl["sense_to_actuate_ns"]);
            (
                p,
                Some([pct(&ob["input_latency_ns"]), pct(&ct["input_latency_ns"]), pct(&pl["command_hop_ns"])]),
                Some([pct(&ob["compute_ns"]), pct(&ct["compute_ns"])]),
                Some(pct(&pl["wake_lateness_ns"])),
                pl["cycles"].as_u64().unwrap_or(0),
                misses_of(&pl["misses"]),
                pl["late_1ms"].as_u64(),
                cdf_of(&pl["cdf"]).unwrap_or_else(|| p.points()),
            )
        }
        What::Chain => {
            let (h, h1, h2) = (get("chain-head"), get("chain-hop1"), get("chain-hop2"));
            let p = pct(&h["sense_to_actuate_ns"]);
            (
                p,
                Some([pct(&h1["input_latency_ns"]), pct(&h2["input_latency_ns"]), pct(&h["command_hop_ns"])]),
                None,
                Some(pct(&h["wake_lateness_ns"])),
                h["cycles"].as_u64().unwrap_or(0),
                misses_of(&h["misses"]),
                h["late_1ms"].as_u64(),
                cdf_of(&h["cdf"]).unwrap_or_else(|| p.points()),
            )
        }
        What::Timer => {
            let t = get("timer");
            let p = pct(&t["wake_lateness_ns"]);
            (
                p,
                None,
                None,
                Some(p),
                t["cycles"].as_u64().unwrap_or(0),
                misses_of(&t["misses"]),
                t["late_1ms"].as_u64(),
                cdf_of(&t["cdf"]).unwrap_or_else(|| p.points()),
            )
        }
        What::Compute => {
            let t = get("compute");
            let p = pct(&t["sense_to_actuate_ns"]);
            (
                p,
                None,
                None,
                Some(pct(&t["wake_lateness_ns"])),
                t["cycles"].as_u64().unwrap_or(0),
                BTreeMap::new(),
                None,
                cdf_of(&t["cdf"]).unwrap_or_else(|| p.points()),
            )
        }
    };
    Figures {
        config: c.clone(),
        p,
        hops,
        compute,
        lateness,
        cycles,
        misses,
        late_1ms,
        cdf,
        cpu_busy_pct: o.cpu_busy_pct.clone(),
        cpu_steal_pct: o.cpu_steal_pct.clone(),
        wall_s: o.wall_s,
        rt: rt_of(c, s),
        error: o.error.clone(),
        monitor: o.monitor.clone(),
        stressor: o.stressor.clone(),
        plant_exit: s.get("plant").and_then(|p| p["exit"].as_str()).map(str::to_owned),
    }
}

fn pj(p: &Percentiles) -> Value {
    serde_json::to_value(p).expect("plain struct")
}

fn metric(w: &What) -> &'static str {
    match w {
        What::Pipeline { .. } => "sense→actuate: state published by the plant → its command received by the plant",
        What::Chain => "round trip of the bare chain: state published by the head → its command received by the head",
        What::Timer => "wake-up lateness of the 1 kHz absolute-deadline timer",
        What::Compute => "observer + controller compute per sample, in process (what sense→actuate computes)",
    }
}

fn notes(f: &Figures, d: &Durations) -> String {
    let c = &f.config;
    let mut n = Vec::new();
    if let Some(t) = &c.same_as {
        n.push(format!(
            "not run separately: identical settings to {t} (same CPU, same policy), whose figures these are"
        ));
    }
    match c.what {
        What::Pipeline { node: false, .. } => {
            n.push("exo-observer, exo-controller, exo-plant (release binaries) over iceoryx2".into());
        }
        What::Pipeline { node: true, iceoryx2, busy_poll, .. } => {
            n.push(format!(
                "exo-bench-node plant/observer/controller roles: the same stage objects and loops as the binaries, over {}",
                if iceoryx2 { "iceoryx2" } else { "Unix datagrams" }
            ));
            if busy_poll {
                n.push("observer and controller busy-poll (non-blocking receives) in a window from 150 µs before the expected input, at most 400 µs per input, then sleep on the event; the plant sleeps on its command's event".into());
            }
        }
        What::Chain => n.push("exo-bench-node chain-*: the pipeline's payloads and services, no compute".into()),
        What::Timer => n.push("exo-bench-node timer: clock_nanosleep(TIMER_ABSTIME) at 1 kHz, nothing else; misses = wake-ups > 200 µs late (the plant's late_start)".into()),
        What::Compute => n.push("exo-bench-node compute: PlantStage, ObserverStage, ControllerStage as function calls at 1 kHz".into()),
    }
    if c.factorial && !c.key && c.same_as.is_none() {
        n.push(format!("short run ({} s) of the factorial", d.short_s));
    }
    if let Some(pl) = f.plant_exit.as_deref().filter(|e| *e != "completed" && *e != "signal") {
        n.push(format!("the plant ended early ({pl}) after {} cycles: its safety envelope stopped the run", f.cycles));
    }
    if f.cycles > 0 && f.cycles < 10_000 {
        n.push("fewer than 10^4 cycles: p99.99 is (nearly) the max".into());
    }
    n.join("; ")
}

fn entry(f: &Figures, d: &Durations) -> Value {
    let c = &f.config;
    let (transport, wait) = match c.what {
        What::Pipeline { iceoryx2, busy_poll, .. } => {
            (if iceoryx2 { "iceoryx2" } else { "uds" }, if busy_poll { "busy-poll" } else { "event" })
        }
        What::Chain => ("iceoryx2", "event"),
        What::Timer | What::Compute => ("none", "timer"),
    };
    let mut by_kind = Map::new();
    for (k, v) in &f.misses {
        by_kind.insert(k.clone(), (*v).into());
    }
    json!({
        "name": c.name,
        "kind": c.what.kind(),
        "transport": transport,
        "wait": wait,
        "metric": metric(&c.what),
        "percentiles": pj(&f.p),
        "misses_per_million": f.mpm(),
        "misses": { "total": f.misses_total(), "by_kind": by_kind },
        "late_1ms_per_million": f.late_1ms.map(|n| per_million(n, f.cycles)),
        "cycles": f.cycles,
        "duration_s": c.duration_s,
        "wall_s": f.wall_s,
        "placement": c.placement,
        "fifo": c.fifo,
        "dma_latency": c.dma,
        "stress": f.stressor,
        "monitor": f.monitor,
        "key": c.key,
        "factorial": c.factorial,
        "hops": f.hops.as_ref().map(|h| json!({ "plant_to_observer": pj(&h[0]), "observer_to_controller": pj(&h[1]), "controller_to_plant": pj(&h[2]) })),
        "compute": f.compute.as_ref().map(|h| json!({ "observer": pj(&h[0]), "controller": pj(&h[1]) })),
        "wake_lateness": f.lateness.as_ref().map(pj),
        "cdf": f.cdf.iter().map(|(l, v)| json!([l, v])).collect::<Vec<_>>(),
        "cpu_busy_pct": f.cpu_busy_pct,
        "cpu_steal_pct": f.cpu_steal_pct,
        "rt": f.rt,
        "same_as": c.same_as,
        "error": f.error,
        "notes": notes(f, d),
    })
}

fn ratio(a: f64, b: f64) -> Option<f64> {
    (b > 0.0 && a.is_finite() && b.is_finite()).then(|| a / b)
}

/// The computed ratios and goal verdicts.
#[derive(Debug, Clone)]
pub struct Verdicts {
    /// Ratio name → value.
    pub ratios: BTreeMap<&'static str, Option<f64>>,
    /// The goals.
    pub goals: Vec<Value>,
}

fn us(ns: u64) -> String {
    fmt_us(ns as f64)
}

/// A latency in µs with sensible digits.
pub fn fmt_us(ns: f64) -> String {
    let u = ns / 1000.0;
    if u < 10.0 {
        format!("{u:.2}")
    } else if u < 1000.0 {
        format!("{u:.1}")
    } else {
        format!("{u:.0}")
    }
}

fn fmt_ratio(r: Option<f64>) -> String {
    r.map_or("—".into(), |r| format!("{r:.2}"))
}

/// The pipeline configurations that ran (not aliases, no error), for "closest" searches.
fn measured_pipelines(all: &BTreeMap<String, Figures>) -> Vec<&Figures> {
    all.values()
        .filter(|f| {
            matches!(f.config.what, What::Pipeline { .. })
                && f.config.same_as.is_none()
                && f.error.is_none()
                && f.p.count > 0
        })
        .collect()
}

fn closest(
    all: &BTreeMap<String, Figures>,
    key: impl Fn(&Figures) -> Option<f64>,
    eligible: impl Fn(&Figures) -> bool,
) -> Value {
    measured_pipelines(all)
        .into_iter()
        .filter(|f| eligible(f))
        .filter_map(|f| key(f).map(|v| (f, v)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(Value::Null, |(f, v)| json!({ "configuration": f.config.name, "value": v }))
}

#[allow(clippy::too_many_arguments)]
fn goal(
    id: &str,
    text: &str,
    cfg: &str,
    measured: Option<f64>,
    target: f64,
    unit: &str,
    met: Option<bool>,
    reason: String,
    closest: Value,
) -> Value {
    json!({
        "id": id, "goal": text, "configuration": cfg, "measured": measured, "target": target, "unit": unit,
        "met": met, "reason": reason, "closest": closest,
    })
}

/// Ratios and goal verdicts (with reasons and the closest configuration to each missed goal).
pub fn verdicts(all: &BTreeMap<String, Figures>) -> Verdicts {
    let g = |n: &str| all.get(n).filter(|f| f.error.is_none() && f.p.count > 0);
    let p = |n: &str, k: &str| g(n).and_then(|f| f.p.get(k)).map(|v| v as f64);
    let mpm = |n: &str| g(n).map(Figures::mpm);
    let spin_hops = |n: &str, k: &str| {
        g(n).and_then(|f| f.hops.as_ref()).map(|h| (h[0].get(k).unwrap_or(0) + h[1].get(k).unwrap_or(0)) as f64)
    };
    let r = |a: Option<f64>, b: Option<f64>| a.zip(b).and_then(|(a, b)| ratio(a, b));
    let (k1, fb, fa, fc) = (names::DEFAULT_IDLE, names::FLOOR_B, names::FLOOR_A, names::FLOOR_C);
    let mut ratios = BTreeMap::new();
    ratios.insert("pipeline_over_floor_b_p50", r(p(k1, "p50"), p(fb, "p50")));
    ratios.insert("pipeline_over_floor_b_p99", r(p(k1, "p99"), p(fb, "p99")));
    ratios.insert(
        "pipeline_over_floor_b_stress_p50",
        r(p(names::DEFAULT_STRESS, "p50"), p(names::FLOOR_B_STRESS, "p50")),
    );
    ratios.insert(
        "pipeline_over_floor_b_stress_p99",
        r(p(names::DEFAULT_STRESS, "p99"), p(names::FLOOR_B_STRESS, "p99")),
    );
    ratios.insert(
        "pipeline_over_floor_a_plus_b_p50",
        r(p(k1, "p50"), p(fa, "p50").zip(p(fb, "p50")).map(|(a, b)| a + b)),
    );
    ratios.insert("pipeline_over_uds_p50", r(p(k1, "p50"), p(names::UDS_IDLE, "p50")));
    ratios.insert("pipeline_over_uds_p99", r(p(k1, "p99"), p(names::UDS_IDLE, "p99")));
    ratios.insert("pipeline_misses_over_timer_misses", r(mpm(k1), mpm(fc)));
    ratios
        .insert("pipeline_misses_over_timer_misses_stress", r(mpm(names::DEFAULT_STRESS), mpm(names::FLOOR_C_STRESS)));
    // Detached / attached / detached: the attached run against the mean of the detached
    // runs on either side of it (cancels a drift of the machine across the three), and
    // the two detached runs against each other (what two identical runs differ by).
    let rep = names::DEFAULT_IDLE_REPEAT;
    let detached = |q: &str| p(k1, q).zip(p(rep, q)).map(|(a, b)| (a + b) / 2.0).or_else(|| p(k1, q));
    ratios.insert("monitor_attached_over_detached_p50", r(p(names::MONITOR, "p50"), detached("p50")));
    ratios.insert("monitor_attached_over_detached_p99", r(p(names::MONITOR, "p99"), detached("p99")));
    ratios.insert("detached_repeat_over_detached_p50", r(p(rep, "p50"), p(k1, "p50")));
    ratios.insert("detached_repeat_over_detached_p99", r(p(rep, "p99"), p(k1, "p99")));
    ratios.insert(
        "busy_poll_uds_over_iox_hop_p50",
        r(spin_hops(names::UDS_BUSY, "p50"), spin_hops(names::IOX_BUSY, "p50")),
    );
    ratios.insert(
        "busy_poll_uds_over_iox_hop_p99",
        r(spin_hops(names::UDS_BUSY, "p99"), spin_hops(names::IOX_BUSY, "p99")),
    );
    ratios.insert("busy_poll_uds_over_iox_p50", r(p(names::UDS_BUSY, "p50"), p(names::IOX_BUSY, "p50")));

    let fmt = |v: Option<f64>| v.map_or("—".to_owned(), fmt_us);
    let mut goals = Vec::new();

    // 1. p50 ≤ 1.3 × floor (b).
    let r1 = ratios["pipeline_over_floor_b_p50"];
    let met1 = r1.map(|r| r <= 1.3);
    let compute50 = g(k1).and_then(|f| f.compute.as_ref()).map(|c| (c[0].p50 + c[1].p50) as f64);
    let reason1 = match met1 {
        Some(true) => {
            format!("sense→actuate p50 {} µs against the bare chain's {} µs", fmt(p(k1, "p50")), fmt(p(fb, "p50")))
        }
        Some(false) => format!(
            "the bare chain (floor b, {} µs p50) computes nothing; the pipeline adds the observer's and the controller's compute ({} µs p50 as measured in the stages; {} µs in one process, floor a) and the controller's read of the state service: floor (a) + floor (b) = {} µs against the pipeline's {} µs (ratio {}). With compute at {:.0} % of the chain, 1.3 × the chain is out of reach for any placement; what is left over the sum is the stages' cold caches after each 1 ms gap",
            fmt(p(fb, "p50")),
            fmt(compute50),
            fmt(p(fa, "p50")),
            fmt(p(fa, "p50").zip(p(fb, "p50")).map(|(a, b)| a + b)),
            fmt(p(k1, "p50")),
            fmt_ratio(ratios["pipeline_over_floor_a_plus_b_p50"]),
            p(fa, "p50").zip(p(fb, "p50")).map_or(0.0, |(a, b)| 100.0 * a / b),
        ),
        None => "not measured".into(),
    };
    let fb50 = p(fb, "p50");
    goals.push(goal(
        GOAL_IDS[0],
        "sense→actuate p50 ≤ 1.3 × floor (b), the bare three-hop iceoryx2 chain",
        k1,
        r1,
        1.3,
        "ratio",
        met1,
        reason1,
        closest(all, |f| fb50.and_then(|b| ratio(f.p.p50 as f64, b)), |f| !f.config.stress),
    ));

    // 2. p99 ≤ 50 µs.
    let v2 = p(k1, "p99");
    let met2 = v2.map(|v| v <= 50_000.0);
    let reason2 = match met2 {
        Some(true) => format!("p99 {} µs", fmt(v2)),
        Some(false) => format!(
            "p99 {} µs; the bare chain's own p99 is {} µs and the bare 1 kHz timer wakes up to {} µs late at p99 (floor c): the stages sleep ≈ 1 ms between samples, and on this VM a wake-up after an idle gap, and every wake-up of another process, can cost tens of µs (a halted vCPU is woken through the hypervisor; ≈ 36 µs cross-core, PLATFORM.md). The sum of three such hops and two computations sets the 99th percentile",
            fmt(v2),
            fmt(p(fb, "p99")),
            fmt(p(fc, "p99")),
        ),
        None => "not measured".into(),
    };
    goals.push(goal(
        GOAL_IDS[1],
        "sense→actuate p99 ≤ 50 µs",
        k1,
        v2,
        50_000.0,
        "ns",
        met2,
        reason2,
        closest(all, |f| Some(f.p.p99 as f64), |_| true),
    ));

    // 3. p99.99 ≤ 250 µs.
    let v3 = p(k1, "p9999");
    let met3 = v3.map(|v| v <= 250_000.0);
    let reason3 = match met3 {
        Some(true) => format!("p99.99 {} µs", fmt(v3)),
        Some(false) => format!(
            "p99.99 {} µs; the same run's floors at p99.99: bare chain {} µs, timer lateness {} µs (max {} µs): the hypervisor stalls the vCPU now and then (PLATFORM.md: 5–40 ms), and a stall inside the sense→actuate window lands in its tail, whatever the pipeline does",
            fmt(v3),
            fmt(p(fb, "p9999")),
            fmt(p(fc, "p9999")),
            fmt(p(fc, "max")),
        ),
        None => "not measured".into(),
    };
    goals.push(goal(
        GOAL_IDS[2],
        "sense→actuate p99.99 ≤ 250 µs",
        k1,
        v3,
        250_000.0,
        "ns",
        met3,
        reason3,
        closest(all, |f| Some(f.p.p9999 as f64), |f| f.cycles >= 10_000),
    ));

    // 4. Misses ≤ the timer floor's.
    let (m1, mc) = (mpm(k1), mpm(fc));
    let met4 = m1.zip(mc).map(|(a, b)| a <= b);
    let kinds = g(k1).map(|f| {
        f.misses.iter().filter(|(_, v)| **v > 0).map(|(k, v)| format!("{v} {k}")).collect::<Vec<_>>().join(", ")
    });
    let late = g(k1).map(|f| per_million(f.misses.get("late_start").copied().unwrap_or(0), f.cycles));
    let reason4 = match met4 {
        Some(true) => format!(
            "{:.0} misses per 10^6 cycles against the bare timer's {:.0} ({})",
            m1.unwrap_or(0.0),
            mc.unwrap_or(0.0),
            kinds.clone().unwrap_or_default()
        ),
        Some(false) => format!(
            "{:.0} misses per 10^6 cycles ({}) against the bare timer's {:.0} per 10^6 wake-ups > 200 µs late: the pipeline's late starts alone are {:.0} per 10^6 (the timer's own kind; the two runs are separate minutes on a VM whose stalls come in bursts), the rest are cycles whose command came after the 500 µs budget — a stall that hits between publication and command",
            m1.unwrap_or(0.0),
            kinds.unwrap_or_default(),
            mc.unwrap_or(0.0),
            late.unwrap_or(0.0),
        ),
        None => "not measured".into(),
    };
    goals.push(goal(
        GOAL_IDS[3],
        "deadline misses ≤ the bare timer floor's (per 10^6 cycles)",
        k1,
        m1,
        mc.unwrap_or(f64::NAN),
        "per 10^6 cycles",
        met4,
        reason4,
        closest(all, |f| Some(f.mpm()), |f| f.cycles >= 10_000 && !f.config.stress),
    ));

    // 5. iceoryx2 at least as fast as UDS, event mode, p50 and p99.
    let (i50, u50, i99, u99) = (p(k1, "p50"), p(names::UDS_IDLE, "p50"), p(k1, "p99"), p(names::UDS_IDLE, "p99"));
    let met5 = i50.zip(u50).zip(i99.zip(u99)).map(|((a, b), (c, d))| a <= b && c <= d);
    let hop = |n: &str, i: usize| g(n).and_then(|f| f.hops.as_ref()).map(|h| h[i].p50 as f64);
    let hops5 = (0..3)
        .map(|i| format!("{} vs {}", fmt(hop(k1, i)), fmt(hop(names::UDS_IDLE, i))))
        .collect::<Vec<_>>()
        .join(", ");
    let reason5 = match met5 {
        Some(true) => format!(
            "iceoryx2 p50 {} / p99 {} µs, UDS {} / {} µs; hops p50 iceoryx2 vs UDS (state, estimate, command): {hops5} µs",
            fmt(i50),
            fmt(i99),
            fmt(u50),
            fmt(u99)
        ),
        Some(false) => format!(
            "iceoryx2 p50 {} / p99 {} µs, UDS {} / {} µs; hops p50 iceoryx2 vs UDS (state, estimate, command): {hops5} µs. In event mode an iceoryx2 hop is a Unix-datagram wake-up (its event service) plus the sample in shared memory, so it pays one datagram like the UDS hop plus the notification's and the subscriber's bookkeeping; the 100-byte payload copy that shared memory saves is worth nanoseconds. Zero-copy wins on large payloads and in busy-poll mode, not with 1 kHz wake-ups of ~100-byte samples",
            fmt(i50),
            fmt(i99),
            fmt(u50),
            fmt(u99)
        ),
        None => "not measured".into(),
    };
    goals.push(goal(
        GOAL_IDS[4],
        "iceoryx2 at least as fast as UDS at p50 and p99, event mode",
        k1,
        r(i50, u50),
        1.0,
        "ratio iceoryx2 / UDS p50 (p99 in the reason)",
        met5,
        reason5,
        Value::Null,
    ));

    // 6. ≥ 10× faster in busy-poll mode (the busy-polled hops).
    let r6 = ratios["busy_poll_uds_over_iox_hop_p50"];
    let met6 = r6.map(|r| r >= 10.0);
    let hop0 = |n: &str, k: &str| g(n).and_then(|f| f.hops.as_ref()).and_then(|h| h[0].get(k)).map(|v| v as f64);
    let reason6 = match met6 {
        Some(v) => format!(
            "the two busy-polled hops (state → observer, estimate → controller) p50 sum: iceoryx2 {} µs, UDS {} µs ({}×; p99 {}×); end to end {} vs {} µs ({}×). The one hop whose reader spins alone on its CPU, state → observer: iceoryx2 {} µs, UDS {} µs p50 ({}×){}",
            fmt(spin_hops(names::IOX_BUSY, "p50")),
            fmt(spin_hops(names::UDS_BUSY, "p50")),
            fmt_ratio(r6),
            fmt_ratio(ratios["busy_poll_uds_over_iox_hop_p99"]),
            fmt(p(names::IOX_BUSY, "p50")),
            fmt(p(names::UDS_BUSY, "p50")),
            fmt_ratio(ratios["busy_poll_uds_over_iox_p50"]),
            fmt(hop0(names::IOX_BUSY, "p50")),
            fmt(hop0(names::UDS_BUSY, "p50")),
            fmt_ratio(r(hop0(names::UDS_BUSY, "p50"), hop0(names::IOX_BUSY, "p50"))),
            if v {
                String::new()
            } else {
                ". Two vCPUs cannot give each spinner and the plant a CPU of its own: the controller spins on the plant's CPU, so the estimate → controller and command → plant hops are context switches between the plant and the spinner on one vCPU (≈ 10–15 µs here, against ≈ 3 µs for an event wake-up between SCHED_FIFO stages that never spin), and the stamps include the publisher's own send (iceoryx2: loan, write, send and the notification's datagrams). Busy-polling only pays off with a core per spinner; on this VM, with ≈ 5–10 % of each vCPU stolen by the host, even the lone spinner's hop stays in the µs range (PLATFORM.md measured ≈ 0.4 µs for a bare iceoryx2 busy-poll hop on an idle host)".into()
            }
        ),
        None => "not measured".into(),
    };
    goals.push(goal(
        GOAL_IDS[5],
        "iceoryx2 ≥ 10 × faster than UDS in busy-poll mode (busy-polled hops, p50)",
        names::IOX_BUSY,
        r6,
        10.0,
        "ratio UDS / iceoryx2",
        met6,
        reason6,
        Value::Null,
    ));

    // 7. The monitor changes p99 by ≤ 5 %.
    let r7 = ratios["monitor_attached_over_detached_p99"];
    let met7 = r7.map(|r| (r - 1.0).abs() <= 0.05);
    let busy = |n: &str| g(n).map(|f| f.cpu_busy_pct.iter().map(|v| format!("{v:.0}")).collect::<Vec<_>>().join("/"));
    let aa = ratios["detached_repeat_over_detached_p99"];
    let change7 = 100.0 * (r7.unwrap_or(1.0) - 1.0);
    let reason7 = match met7 {
        Some(v) => format!(
            "p99 attached {} µs against {} µs, the mean of the detached runs before ({} µs) and after it ({} µs): {:+.1} %; p50 {} vs {} µs ({:+.1} %). The two detached runs differ from each other by {} at p99 — the run-to-run noise of this machine, against which a {change7:+.1} % change is {}. CPU busy (cpu0/cpu1 %): attached {}, detached {} / {}{}",
            fmt(p(names::MONITOR, "p99")),
            fmt(detached("p99")),
            fmt(p(k1, "p99")),
            fmt(p(rep, "p99")),
            100.0 * (r7.unwrap_or(1.0) - 1.0),
            fmt(p(names::MONITOR, "p50")),
            fmt(detached("p50")),
            100.0 * (ratios["monitor_attached_over_detached_p50"].unwrap_or(1.0) - 1.0),
            aa.map_or("— (no repeat)".into(), |a| format!("{:+.1} %", 100.0 * (a - 1.0))),
            match aa {
                Some(a) if (r7.unwrap_or(1.0) - 1.0).abs() <= (a - 1.0).abs() => "within that noise",
                Some(_) => "larger than that noise",
                None => "not comparable",
            },
            busy(names::MONITOR).unwrap_or_default(),
            busy(k1).unwrap_or_default(),
            busy(rep).unwrap_or_default(),
            if v {
                String::new()
            } else {
                ". The monitor runs on the other CPU as an ordinary process and only polls (no listener, no notifier); on the loop's CPU it adds one more subscriber queue to each publication".into()
            }
        ),
        None => "not measured".into(),
    };
    goals.push(goal(
        GOAL_IDS[6],
        "attaching the monitor changes sense→actuate p99 by ≤ 5 %",
        names::MONITOR,
        r7,
        1.05,
        "ratio attached / detached p99",
        met7,
        reason7,
        Value::Null,
    ));
    Verdicts { ratios, goals }
}

/// Everything the report is made of.
#[derive(Debug)]
pub struct Report {
    /// `latency.json`.
    pub json: Value,
    /// `BENCHMARKS.md`.
    pub markdown: String,
}

/// Context of the run.
#[derive(Debug, Clone)]
pub struct RunInfo {
    /// `--quick`.
    pub quick: bool,
    /// The durations.
    pub durations: Durations,
    /// Machine facts.
    pub machine: Value,
    /// The stressor used.
    pub stressor: Option<String>,
    /// The monitor used.
    pub monitor: Option<String>,
    /// Start time, UTC (RFC 3339).
    pub started_utc: String,
    /// Wall time of the whole benchmark, s.
    pub wall_s: f64,
    /// The math step.
    pub math_step: Value,
    /// The lock-step run.
    pub lockstep: Value,
    /// The command that reproduces this report.
    pub command: String,
}

/// Builds both files' contents.
pub fn build(outcomes: &[Outcome], info: &RunInfo) -> Report {
    let mut all: BTreeMap<String, Figures> = BTreeMap::new();
    for o in outcomes {
        all.insert(o.config.name.clone(), figures(o));
    }
    // Aliases share their target's figures.
    for o in outcomes {
        if let Some(t) = &o.config.same_as
            && let Some(src) = all.get(t).cloned()
        {
            let mut f = src;
            f.config = o.config.clone();
            all.insert(o.config.name.clone(), f);
        }
    }
    let v = verdicts(&all);
    let mut configurations = Map::new();
    for o in outcomes {
        configurations.insert(o.config.name.clone(), entry(&all[&o.config.name], &info.durations));
    }
    let mut ratios = Map::new();
    for k in RATIO_KEYS {
        ratios.insert(k.into(), v.ratios.get(k).copied().flatten().map_or(Value::Null, |x| json!(x)));
    }
    let json = json!({
        "schema": SCHEMA,
        "mode": if info.quick { "quick" } else { "full" },
        "started_utc": info.started_utc,
        "wall_s": info.wall_s,
        "command": info.command,
        "machine": info.machine,
        "stressor": info.stressor,
        "monitor": info.monitor,
        "durations": info.durations,
        "configurations": configurations,
        "ratios": ratios,
        "goals": v.goals,
        "math_step": info.math_step,
        "lockstep": info.lockstep,
    });
    let markdown = markdown(outcomes, &all, &v, info);
    Report { json, markdown }
}

fn row_p(p: &Percentiles) -> String {
    KEYS.iter().map(|k| us(p.get(k).unwrap_or(0))).collect::<Vec<_>>().join(" | ")
}

fn placement_text(c: &Config) -> String {
    let p = &c.placement;
    let one = |r: &exo_shared::rt::RtConfig| {
        let mut s = r.cpu.map_or("any CPU".to_owned(), |c| format!("CPU {c}"));
        if let Some(f) = r.fifo_priority {
            s.push_str(&format!(" FIFO {f}"));
        }
        if r.dma_latency_zero {
            s.push_str(" +dma");
        }
        s
    };
    format!("plant {}, observer {}, controller {}", one(&p.plant), one(&p.observer), one(&p.controller))
}

fn markdown(outcomes: &[Outcome], all: &BTreeMap<String, Figures>, v: &Verdicts, info: &RunInfo) -> String {
    let d = &info.durations;
    let m = &info.machine;
    let mut s = String::new();
    let push = |s: &mut String, t: &str| {
        s.push_str(t);
        s.push('\n');
    };
    push(&mut s, "# exo-aan pipeline latency benchmark\n");
    if info.quick {
        push(
            &mut s,
            "> **`--quick` run** (CI smoke test): every configuration shrunk to a second or two. The figures are not measurements; run `services/bench` for those.\n",
        );
    }
    push(
        &mut s,
        &format!("Measured {} in one run of `{}` ({:.0} s in all).\n", info.started_utc, info.command, info.wall_s),
    );
    push(
        &mut s,
        "Reproduce: `services/bench [--quick] [--out DIR]` (builds the release binaries, installs stress-ng if missing, takes the machine-wide lock of the multi-process tests, writes `DIR/BENCHMARKS.md`, `DIR/latency.json`, `DIR/latency_cdf.png`, and every process's summary and log under `DIR/raw/`). All times in µs; percentiles from hdrhistogram (3 significant digits).\n",
    );

    push(&mut s, "## Machine\n");
    push(&mut s, "| | |\n|---|---|");
    for (k, label) in [
        ("nproc", "CPUs online"),
        ("cpu_model", "CPU"),
        ("kernel", "kernel"),
        ("preemption", "preemption (debugfs)"),
        ("loadavg_at_start", "load average at start"),
        ("sched_rt_runtime_us", "sched_rt_runtime_us"),
        ("root", "root"),
    ] {
        let val = match &m[k] {
            Value::String(t) => t.clone(),
            Value::Null => "—".into(),
            other => other.to_string(),
        };
        push(&mut s, &format!("| {label} | {val} |"));
    }
    push(&mut s, &format!("| stressor | {} |", info.stressor.clone().unwrap_or_else(|| "—".into())));
    push(&mut s, &format!("| monitor | {} |", info.monitor.clone().unwrap_or_else(|| "—".into())));
    let fifo_req = all.values().filter(|f| f.config.fifo && f.config.same_as.is_none()).count();
    let fifo_ok =
        all.values().filter(|f| f.config.fifo && f.config.same_as.is_none() && f.rt["fifo_applied"] == true).count();
    let dma_req = all.values().filter(|f| f.config.dma && f.config.same_as.is_none()).count();
    let dma_ok =
        all.values().filter(|f| f.config.dma && f.config.same_as.is_none() && f.rt["dma_applied"] == true).count();
    push(
        &mut s,
        &format!(
            "| SCHED_FIFO applied (from the processes' rt reports) | in {fifo_ok} of the {fifo_req} runs that asked for it |"
        ),
    );
    push(
        &mut s,
        &format!(
            "| /dev/cpu_dma_latency held (from the plant's rt report) | in {dma_ok} of the {dma_req} runs that asked for it |"
        ),
    );
    push(&mut s, "");

    push(&mut s, "## What ran, how long\n");
    push(
        &mut s,
        &format!(
            "Crossing every factor (3 placements × SCHED_FIFO on/off × `/dev/cpu_dma_latency` held/not × idle/stressed = 24 pipeline configurations) at 60 s each would take 24 minutes. So: the **key configurations** — the supervisor's default idle and stressed, the same pipeline over Unix sockets, the default with the monitor attached — run {} s each (the monitor run is followed by a detached repeat half as long: detached / attached / detached, so that the monitor is compared against both sides and the two detached runs show the machine's run-to-run noise); the **other 18 factorial configurations {} s each** (their p99.99 rests on few samples: read it as a max). \"All loop stages on one core\" with SCHED_FIFO off is exactly the default placement with SCHED_FIFO off (same CPU, same policy), so those 4 are measured once and listed under both names. Floors, at the default placement and next to the key runs: (a) compute only {} s, (b) bare iceoryx2 chain {} s idle and {} s stressed, (c) bare 1 kHz timer {} s idle (as long as the key runs, since misses are rare) and {} s stressed. Busy-poll {} s per transport. Idle block first; then the stressor starts once and the whole stressed block runs under it. Lock-step: {} simulated s. Math step: criterion with 1 s warm-up and 2 s measurement per law (or in-process timing in `--quick`).\n",
            d.key_s,
            d.short_s,
            d.compute_s,
            d.chain_s,
            d.floor_stress_s,
            d.timer_s,
            d.floor_stress_s,
            d.busy_s,
            d.lockstep_sim_s
        ),
    );
    push(
        &mut s,
        "Placements (SCHED_FIFO priorities when on; `+dma` = holds `/dev/cpu_dma_latency` at 0; every stage `mlockall`):\n",
    );
    let mut seen = Vec::new();
    for o in outcomes {
        let c = &o.config;
        if matches!(c.what, What::Pipeline { .. })
            && c.fifo
            && (c.dma || c.placement.name == "busy-poll")
            && !seen.contains(&c.placement.name)
        {
            seen.push(c.placement.name);
            push(&mut s, &format!("- **{}**: {}", c.placement.name, placement_text(c)));
        }
    }
    push(&mut s, "- monitor (when attached): CPU 0, SCHED_OTHER, as the supervisor starts it\n");

    push(&mut s, "## Key configurations and floors\n");
    push(&mut s, "| configuration | what | p50 | p90 | p99 | p99.9 | p99.99 | max | misses / 10^6 | cycles | s |");
    push(&mut s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for n in [
        names::DEFAULT_IDLE,
        names::MONITOR,
        names::DEFAULT_IDLE_REPEAT,
        names::UDS_IDLE,
        names::DEFAULT_STRESS,
        names::NODE_IOX,
        names::IOX_BUSY,
        names::UDS_BUSY,
        names::FLOOR_A,
        names::FLOOR_B,
        names::FLOOR_B_STRESS,
        names::FLOOR_C,
        names::FLOOR_C_STRESS,
    ] {
        if let Some(f) = all.get(n) {
            let what = match f.config.what {
                What::Pipeline { iceoryx2, busy_poll, monitor, node } => format!(
                    "sense→actuate, {}{}{}{}",
                    if iceoryx2 { "iceoryx2" } else { "UDS" },
                    if node && iceoryx2 { ", bench-node stages" } else { "" },
                    if busy_poll { ", busy-poll" } else { "" },
                    if monitor {
                        ", monitor attached"
                    } else if n == names::DEFAULT_IDLE_REPEAT {
                        ", detached again after the monitor run"
                    } else {
                        ""
                    }
                ),
                What::Chain => "floor (b): bare chain round trip".into(),
                What::Timer => "floor (c): timer wake-up lateness".into(),
                What::Compute => "floor (a): observer + controller compute".into(),
            };
            let misses = if matches!(f.config.what, What::Compute) { "—".into() } else { format!("{:.0}", f.mpm()) };
            push(
                &mut s,
                &format!(
                    "| `{n}` | {what}{} | {} | {misses} | {} | {} |",
                    if f.config.stress { " (stressed)" } else { "" },
                    row_p(&f.p),
                    f.cycles,
                    f.config.duration_s
                ),
            );
        }
    }
    push(
        &mut s,
        "\nMisses: every miss the plant counts (`late_start` = its timer woke > 200 µs late; `command_missing` / `command_late` = no command within the 500 µs budget; `budget_overrun`), per 10^6 cycles; for the timer floor, wake-ups > 200 µs late. The CDF of these lines is [`latency_cdf.png`](latency_cdf.png).\n",
    );

    push(&mut s, "## Ratios\n");
    push(&mut s, "| ratio | value |\n|---|---|");
    let labels: [(&str, &str); 16] = [
        ("pipeline_over_floor_b_p50", "pipeline / floor (b), p50 (idle)"),
        ("pipeline_over_floor_b_p99", "pipeline / floor (b), p99 (idle)"),
        ("pipeline_over_floor_b_stress_p50", "pipeline / floor (b), p50 (stressed)"),
        ("pipeline_over_floor_b_stress_p99", "pipeline / floor (b), p99 (stressed)"),
        ("pipeline_over_floor_a_plus_b_p50", "pipeline / (floor (a) + floor (b)), p50"),
        ("pipeline_over_uds_p50", "pipeline / UDS pipeline, p50"),
        ("pipeline_over_uds_p99", "pipeline / UDS pipeline, p99"),
        ("pipeline_misses_over_timer_misses", "pipeline misses / timer-floor misses (idle)"),
        ("pipeline_misses_over_timer_misses_stress", "pipeline misses / timer-floor misses (stressed)"),
        ("monitor_attached_over_detached_p50", "monitor attached / detached (mean of the runs before and after), p50"),
        ("monitor_attached_over_detached_p99", "monitor attached / detached (mean of the runs before and after), p99"),
        ("detached_repeat_over_detached_p50", "detached repeat / detached (two identical runs: the noise), p50"),
        ("detached_repeat_over_detached_p99", "detached repeat / detached (two identical runs: the noise), p99"),
        ("busy_poll_uds_over_iox_hop_p50", "busy-poll: UDS / iceoryx2, busy-polled hops, p50"),
        ("busy_poll_uds_over_iox_hop_p99", "busy-poll: UDS / iceoryx2, busy-polled hops, p99"),
        ("busy_poll_uds_over_iox_p50", "busy-poll: UDS / iceoryx2, sense→actuate p50"),
    ];
    for (k, label) in labels {
        push(&mut s, &format!("| {label} | {} |", fmt_ratio(v.ratios.get(k).copied().flatten())));
    }
    push(
        &mut s,
        "\n(A ratio is \"—\" when its denominator is 0 or was not measured; e.g. a timer floor without a single miss.)\n",
    );

    push(&mut s, "## Goals\n");
    push(&mut s, "| goal | measured | verdict | why / closest configuration |\n|---|---|---|---|");
    for goal in &v.goals {
        let unit = goal["unit"].as_str().unwrap_or("");
        let measured = match goal["measured"].as_f64() {
            Some(x) if unit == "ns" => format!("{} µs", fmt_us(x)),
            Some(x) if unit.starts_with("per") => format!("{x:.0} / 10^6"),
            Some(x) => format!("{x:.2}"),
            None => "—".into(),
        };
        let verdict = match goal["met"].as_bool() {
            Some(true) => "**met**",
            Some(false) => "**missed**",
            None => "not measured",
        };
        let closest = match (&goal["closest"], goal["met"].as_bool()) {
            (Value::Object(c), Some(false)) => {
                let val = c["value"].as_f64().unwrap_or(0.0);
                let val = if unit == "ns" {
                    format!("{} µs", fmt_us(val))
                } else if unit.starts_with("per") {
                    format!("{val:.0} / 10^6")
                } else {
                    format!("{val:.2}")
                };
                format!(" Closest: `{}` ({val}).", c["configuration"].as_str().unwrap_or("?"))
            }
            _ => String::new(),
        };
        push(
            &mut s,
            &format!(
                "| {} (`{}`) | {measured} | {verdict} | {}.{closest} |",
                goal["goal"].as_str().unwrap_or(""),
                goal["configuration"].as_str().unwrap_or(""),
                goal["reason"].as_str().unwrap_or("")
            ),
        );
    }
    push(&mut s, "");

    push(&mut s, "## Hops of the key configurations (p50 / p99)\n");
    push(
        &mut s,
        "| configuration | plant → observer | observer compute | observer → controller | controller compute | controller → plant | sense→actuate |",
    );
    push(&mut s, "|---|---|---|---|---|---|---|");
    for n in [
        names::DEFAULT_IDLE,
        names::MONITOR,
        names::DEFAULT_IDLE_REPEAT,
        names::UDS_IDLE,
        names::DEFAULT_STRESS,
        names::IOX_BUSY,
        names::UDS_BUSY,
        names::FLOOR_B,
        names::FLOOR_B_STRESS,
    ] {
        let Some(f) = all.get(n) else { continue };
        let Some(h) = &f.hops else { continue };
        let pp = |p: &Percentiles| format!("{} / {}", us(p.p50), us(p.p99));
        let (oc, cc) = f.compute.as_ref().map_or(("—".into(), "—".into()), |c| (pp(&c[0]), pp(&c[1])));
        push(
            &mut s,
            &format!("| `{n}` | {} | {oc} | {} | {cc} | {} | {} |", pp(&h[0]), pp(&h[1]), pp(&h[2]), pp(&f.p)),
        );
    }
    push(
        &mut s,
        "\nA hop = publish stamp → received by the next process (after its wake-up). In the chain (floor b) the \"hops\" are the same services with nothing computed.\n",
    );

    push(&mut s, "## The factorial: placement × SCHED_FIFO × DMA latency × stress\n");
    push(
        &mut s,
        "| configuration | placement | FIFO | dma | load | p50 | p90 | p99 | p99.9 | p99.99 | max | misses / 10^6 | cycles | CPU busy % (cpu0/cpu1) | stolen by the host % (cpu0/cpu1) |",
    );
    push(&mut s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for o in outcomes.iter().filter(|o| o.config.factorial) {
        let f = &all[&o.config.name];
        let c = &f.config;
        let name = match &c.same_as {
            Some(t) => format!("`{}` (= `{t}`)", c.name),
            None => format!("`{}`", c.name),
        };
        push(
            &mut s,
            &format!(
                "| {name} | {} | {} | {} | {} | {} | {:.0} | {} | {} | {} |",
                c.placement.name,
                if c.fifo { "on" } else { "off" },
                if c.dma { "held" } else { "—" },
                if c.stress { "stressed" } else { "idle" },
                row_p(&f.p),
                f.mpm(),
                f.cycles,
                f.cpu_busy_pct.iter().map(|v| format!("{v:.0}")).collect::<Vec<_>>().join("/"),
                f.cpu_steal_pct.iter().map(|v| format!("{v:.0}")).collect::<Vec<_>>().join("/"),
            ),
        );
    }
    push(&mut s, "");

    push(&mut s, "## Math step and lock-step\n");
    push(&mut s, &format!("Math step ({}):\n", info.math_step["source"].as_str().unwrap_or("?")));
    push(&mut s, "| law | time per step | steps/s per core |\n|---|---|---|");
    if let Some(laws) = info.math_step["laws"].as_object() {
        for (k, l) in laws {
            let ns = l["ns_per_step"].as_f64().unwrap_or(0.0);
            push(&mut s, &format!("| {k} | {} µs | {:.0} |", fmt_us(ns), l["steps_per_s"].as_f64().unwrap_or(0.0)));
        }
    }
    let ls = &info.lockstep;
    push(
        &mut s,
        &format!(
            "\nLock-step pipeline (exo-plant --lockstep, default placement, {} simulated s): **{} steps/s**{}.\n",
            d.lockstep_sim_s,
            ls["steps_per_s"].as_f64().map_or("—".into(), |v| format!("{v:.0}")),
            ls["error"].as_str().map_or(String::new(), |e| format!(" (failed: {e})"))
        ),
    );

    let failed: Vec<&Figures> = all.values().filter(|f| f.error.is_some()).collect();
    let warned: Vec<(&str, String)> = all
        .values()
        .filter(|f| f.config.same_as.is_none())
        .flat_map(|f| {
            f.rt["warnings"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(Value::as_str)
                .map(|w| (f.config.name.as_str(), w.to_owned()))
        })
        .collect();
    push(&mut s, "## Notes\n");
    push(
        &mut s,
        "- The figures of different configurations come from different minutes of a shared 2-vCPU VM: other builds and the host's stalls vary between them (the CPU busy column shows the machine's load during each run). Ratios are taken between runs of the same benchmark run, minutes apart.",
    );
    push(
        &mut s,
        "- Every runner leaves the handshake cycle 0 (the plant waits for its peers' first command without a deadline) out of its histograms.",
    );
    push(
        &mut s,
        "- The UDS stages are `exo-bench-node --role uds-*`: the same stage objects and the same loop as the binaries, without the heartbeat, the truth sample and the trace writer of `exo-plant` (all of which come after the command, outside sense→actuate).",
    );
    for f in &failed {
        push(&mut s, &format!("- **`{}` failed**: {}", f.config.name, f.error.clone().unwrap_or_default()));
    }
    for (n, w) in warned.iter().take(20) {
        push(&mut s, &format!("- `{n}`: refused by the OS: {w}"));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fmt_us_keeps_three_digits() {
        assert_eq!(fmt_us(1_234.0), "1.23");
        assert_eq!(fmt_us(12_345.0), "12.3");
        assert_eq!(fmt_us(1_234_567.0), "1235");
        assert_eq!(fmt_ratio(None), "—");
    }

    #[test]
    fn ratios_need_a_positive_denominator() {
        assert_eq!(ratio(1.0, 0.0), None);
        assert_eq!(ratio(3.0, 2.0), Some(1.5));
    }
}
