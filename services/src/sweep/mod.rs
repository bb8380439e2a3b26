//! `exo-sim sweep`: a robustness study in one command. The runs are the cross product of
//! controllers × patients × every `--vary KEY=VALUES` list; each is one [`simulate`] of
//! its own scenario, independent and deterministic (seeded noise), made one per thread.
//!
//! A varied key is a dotted scenario key (`plant.exo_mass_scale`, `sensor.velocity`,
//! `observer.ell_1_s`) and VALUES a TOML array literal: `[0.8, 1.0, 1.2]`,
//! `["exact", "dirty-derivative"]`, and for an array-valued key an array of arrays,
//! `[[50, 50], [100, 100]]`. A run's scenario is the base scenario written as TOML
//! ([`Scenario::to_toml_string`]), the key set at its dotted path, read back and
//! validated — exactly what a scenario file with that value gives, so every key can be
//! varied with the types and ranges of a file, and an unknown key or a bad value is
//! refused, naming both, before anything runs ([`plan`]).
//!
//! Run order (and the order of `metrics.json` and `table.md`): patients, then the
//! `--vary` lists in the order given (the first one outermost), then the controllers, so
//! the controllers of one sweep cell are next to each other.
//!
//! Output ([`write_outputs`]): `metrics.json` (the matrix's [`MetricsFile`], every run
//! with its varied keys in [`RunRecord::varied`]), `table.md`, `scenario.toml` (the base
//! scenario) and one figure per metric ([`plot`]), plus `traces/` when asked.

pub mod plot;

use crate::sim::{SimError, simulate};
use exo_shared::metrics::{Metrics, MetricsFile, RunRecord};
use exo_shared::params::{ControllerKind, Scenario, check_flag, check_run_flags};
use exo_shared::trace::write_trace;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Scenario keys that have their own flag and cannot be varied.
const FLAG_KEYS: [(&str, &str); 3] =
    [("run.controller", "--controllers"), ("run.patient", "--patients"), ("run.duration_s", "--duration-s")];

/// Why a sweep was refused before it ran (exit code 2 of `exo-sim`). Every message names
/// the flag, and the key and value where there is one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SweepError {
    /// `--vary` without `=`.
    #[error("--vary {arg}: missing `=`; write KEY=VALUES, e.g. --vary 'plant.exo_mass_scale=[0.8, 1.0, 1.2]'")]
    MissingEquals {
        /// The argument as given.
        arg: String,
    },
    /// VALUES is not a TOML array literal.
    #[error("--vary {key}={values}: VALUES must be a TOML array, e.g. [0.8, 1.0, 1.2]{detail}")]
    NotAnArray {
        /// The key.
        key: String,
        /// VALUES as given.
        values: String,
        /// The TOML parser's message, if it did not parse at all (`" (…)"`), or empty.
        detail: String,
    },
    /// VALUES is `[]`.
    #[error("--vary {key}={values}: the list is empty")]
    EmptyList {
        /// The key.
        key: String,
        /// VALUES as given.
        values: String,
    },
    /// The same value twice in one list.
    #[error("--vary {key}: the value {value} is given twice")]
    DuplicateValue {
        /// The key.
        key: String,
        /// The value, as TOML.
        value: String,
    },
    /// The key is not in the scenario.
    #[error("--vary {key}: unknown scenario key ({detail}; scenarios/default.toml lists every key)")]
    UnknownKey {
        /// The key.
        key: String,
        /// Which part of it is missing.
        detail: String,
    },
    /// The key has its own flag.
    #[error("--vary {key}: set by {flag}, not by --vary")]
    FlagKey {
        /// The key.
        key: String,
        /// The flag that sets it.
        flag: &'static str,
    },
    /// The same key in two `--vary`.
    #[error("--vary {key}: the key is given twice")]
    DuplicateKey {
        /// The key.
        key: String,
    },
    /// A value the scenario refuses: wrong type or out of range.
    #[error("--vary {key}={value}: {reason}")]
    BadValue {
        /// The key.
        key: String,
        /// The value, as TOML.
        value: String,
        /// Why (the parser's or [`Scenario::validate`]'s message).
        reason: String,
    },
    /// Values that are fine one by one but not together (e.g. a sub-step that does not
    /// divide a varied control period).
    #[error("--vary {values}: {reason}")]
    BadCombination {
        /// The run's varied values, `key=value, …`.
        values: String,
        /// [`Scenario::validate`]'s message.
        reason: String,
    },
    /// `--controllers` names no controller, an unknown one or one twice.
    #[error("--controllers {list}: {reason}")]
    BadControllers {
        /// The list as given.
        list: String,
        /// Why, e.g. "unknown controller `pid` (allowed: …)".
        reason: String,
    },
    /// `--patients` has an item that is not a number in [0, 1], or one twice.
    #[error("{reason}")]
    BadPatients {
        /// Why, starting with `--patients VALUE:`.
        reason: String,
    },
    /// `--duration-s` out of range.
    #[error("{reason}")]
    BadDuration {
        /// Why, starting with `--duration-s VALUE:`.
        reason: String,
    },
}

/// One `--vary KEY=VALUES`, parsed (the key is checked against the scenario by [`plan`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Vary {
    /// Dotted scenario key.
    pub key: String,
    /// The values, in order (at least one, no two equal).
    pub values: Vec<toml::Value>,
}

impl Vary {
    /// Parses `KEY=VALUES`, VALUES a TOML array literal.
    pub fn parse(arg: &str) -> Result<Self, SweepError> {
        let Some((key, values)) = arg.split_once('=') else {
            return Err(SweepError::MissingEquals { arg: arg.to_owned() });
        };
        let (key, values) = (key.trim().to_owned(), values.trim().to_owned());
        let not_array = |detail: String| SweepError::NotAnArray { key: key.clone(), values: values.clone(), detail };
        let doc: toml::Table =
            toml::from_str(&format!("v = {values}")).map_err(|e| not_array(format!(" ({})", e.message().trim())))?;
        let list = match (doc.len(), doc.get("v")) {
            (1, Some(toml::Value::Array(list))) => list.clone(),
            _ => return Err(not_array(String::new())),
        };
        if list.is_empty() {
            return Err(SweepError::EmptyList { key, values });
        }
        for (i, v) in list.iter().enumerate() {
            if list[..i].contains(v) {
                return Err(SweepError::DuplicateValue { key, value: v.to_string() });
            }
        }
        Ok(Self { key, values: list })
    }
}

/// `--controllers a,b,c`: each name one of [`ControllerKind::ALL`]'s; an unknown one is
/// "unknown controller `pid` (allowed: …)", as `--controller` says it.
pub fn parse_controllers(list: &str) -> Result<Vec<ControllerKind>, SweepError> {
    let bad = |reason: String| SweepError::BadControllers { list: list.to_owned(), reason };
    let allowed = ControllerKind::ALL.map(ControllerKind::name).join(", ");
    let mut out = Vec::new();
    for name in list.split(',').map(str::trim) {
        if name.is_empty() {
            return Err(bad(format!("an empty name (allowed: {allowed})")));
        }
        let c = ControllerKind::from_name(name)
            .ok_or_else(|| bad(format!("unknown controller `{name}` (allowed: {allowed})")))?;
        if out.contains(&c) {
            return Err(bad(format!("`{name}` is given twice")));
        }
        out.push(c);
    }
    Ok(out)
}

/// `--patients 0,0.5,1`: each a participation in [0, 1].
pub fn parse_patients(list: &str) -> Result<Vec<f64>, SweepError> {
    let mut out: Vec<f64> = Vec::new();
    for item in list.split(',').map(str::trim) {
        let p: f64 = item
            .parse()
            .map_err(|_| SweepError::BadPatients { reason: format!("--patients {item}: not a number (in {list})") })?;
        check_flag("--patients", p, 0.0, 1.0, " (the wearer's share of the required torque)")
            .map_err(|reason| SweepError::BadPatients { reason })?;
        if out.contains(&p) {
            return Err(SweepError::BadPatients { reason: format!("--patients {list}: {item} is given twice") });
        }
        out.push(p);
    }
    Ok(out)
}

/// What to sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSpec {
    /// The scenario everything else comes from (`--config`, or the defaults).
    pub base: Scenario,
    /// The controllers, in order.
    pub controllers: Vec<ControllerKind>,
    /// The participations, in order.
    pub patients: Vec<f64>,
    /// Simulated duration of each run, s; `None`: the base scenario's.
    pub duration_s: Option<f64>,
    /// The varied keys, in order.
    pub vary: Vec<Vary>,
}

/// One run of a sweep: its scenario, checked, and the values it varied.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedRun {
    /// The run's whole scenario (controller, patient and duration set).
    pub scenario: Scenario,
    /// (key, value) per `--vary`, in the order of the flags.
    pub varied: Vec<(String, toml::Value)>,
}

impl PlannedRun {
    /// The varied values as the metrics file records them (key → JSON value).
    pub fn varied_json(&self) -> BTreeMap<String, serde_json::Value> {
        self.varied.iter().map(|(k, v)| (k.clone(), serde_json::to_value(v).expect("a TOML value is JSON"))).collect()
    }

    /// `key=value key=value` (for progress lines and messages).
    pub fn varied_text(&self, sep: &str) -> String {
        self.varied.iter().map(|(k, v)| format!("{k}={}", value_text(v))).collect::<Vec<_>>().join(sep)
    }
}

/// A checked sweep: every run's scenario built and validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The varied keys, in the order of the flags.
    pub keys: Vec<String>,
    /// The runs, in run order (see the module doc).
    pub runs: Vec<PlannedRun>,
    /// The base scenario.
    pub base: Scenario,
}

/// Every combination of one item per list, the first list outermost; `lists.len() == 0`
/// gives one empty combination. The count is the product of the lengths.
pub fn cross_product<T: Clone>(lists: &[Vec<T>]) -> Vec<Vec<T>> {
    let mut out = vec![Vec::new()];
    for list in lists {
        out = out
            .iter()
            .flat_map(|prefix| list.iter().map(move |v| [prefix.clone(), vec![v.clone()]].concat()))
            .collect();
    }
    out
}

/// Sets `key` (dotted) in a scenario table. The key must exist: the base table is a
/// whole scenario with every key written out. `Err` says which part is missing.
pub fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let (last, parents) = parts.split_last().expect("split gives at least one part");
    let mut t = table;
    for (i, part) in parents.iter().enumerate() {
        let here = parts[..=i].join(".");
        t = match t.get_mut(*part) {
            Some(toml::Value::Table(next)) => next,
            Some(_) => return Err(format!("`{here}` is a value, not a table")),
            None if i == 0 => return Err(format!("no table `{here}`")),
            None => return Err(format!("no table `{here}` in `{}`", parts[..i].join("."))),
        };
    }
    let full = parts.join(".");
    match t.get_mut(*last) {
        Some(slot) => {
            *slot = value;
            Ok(())
        }
        None if parents.is_empty() => Err(format!("no table `{full}`")),
        None => Err(format!("no key `{last}` in `{}`", parents.join("."))),
    }
}

/// The scenario `base` with `values` set, read back from TOML (not yet validated).
/// `Err((key, reason))`: the value of `key` was refused.
fn scenario_with(base: &toml::Table, values: &[(String, toml::Value)]) -> Result<Scenario, (String, String)> {
    let mut t = base.clone();
    for (k, v) in values {
        set_key(&mut t, k, v.clone()).map_err(|r| (k.clone(), r))?;
    }
    toml::Value::Table(t).try_into::<Scenario>().map_err(|e| {
        let key = values.last().map_or(String::new(), |(k, _)| k.clone());
        (key, e.message().trim().to_owned())
    })
}

/// Checks a sweep and builds every run's scenario. Nothing runs: a bad controller,
/// patient, duration, key or value is an error naming it.
pub fn plan(spec: &SweepSpec) -> Result<Plan, SweepError> {
    if let Err(reason) = check_run_flags(None, spec.duration_s) {
        return Err(SweepError::BadDuration { reason });
    }
    let base_table: toml::Table =
        toml::from_str(&spec.base.to_toml_string()).expect("a scenario reads back from its own TOML");
    let mut keys: Vec<String> = Vec::new();
    for v in &spec.vary {
        if let Some((_, flag)) = FLAG_KEYS.iter().find(|(k, _)| *k == v.key) {
            return Err(SweepError::FlagKey { key: v.key.clone(), flag });
        }
        if keys.contains(&v.key) {
            return Err(SweepError::DuplicateKey { key: v.key.clone() });
        }
        set_key(&mut base_table.clone(), &v.key, toml::Value::Boolean(false))
            .map_err(|detail| SweepError::UnknownKey { key: v.key.clone(), detail })?;
        keys.push(v.key.clone());
    }
    let finish = |mut s: Scenario, c: ControllerKind, p: f64| {
        s.run.controller = c;
        s.run.patient = p;
        if let Some(d) = spec.duration_s {
            s.run.duration_s = d;
        }
        // A recorded gait (reference.file) is read and fitted for every scenario.
        s.validate().and_then(|()| s.resolve()).map(|()| s).map_err(|e| e.to_string())
    };
    let (first_c, first_p) = (spec.controllers.first().copied(), spec.patients.first().copied());
    let (Some(first_c), Some(first_p)) = (first_c, first_p) else {
        return Err(SweepError::BadControllers { list: String::new(), reason: "no controller or patient".to_owned() });
    };
    // Each value on its own, so that the message names it rather than a combination.
    for v in &spec.vary {
        let hint = base_table_value(&base_table, &v.key).is_some_and(|b| b.is_array());
        for value in &v.values {
            let bad = |reason: String| SweepError::BadValue { key: v.key.clone(), value: value_text(value), reason };
            let s = scenario_with(&base_table, &[(v.key.clone(), value.clone())]).map_err(|(_, r)| {
                if hint && !value.is_array() {
                    bad(format!("{r} (an array-valued key takes an array of arrays, e.g. [[50, 50], [100, 100]])"))
                } else {
                    bad(r)
                }
            })?;
            finish(s, first_c, first_p).map_err(bad)?;
        }
    }
    let lists: Vec<Vec<(String, toml::Value)>> =
        spec.vary.iter().map(|v| v.values.iter().map(|x| (v.key.clone(), x.clone())).collect()).collect();
    let mut runs = Vec::new();
    for &p in &spec.patients {
        for varied in cross_product(&lists) {
            let s = scenario_with(&base_table, &varied).map_err(|(key, reason)| SweepError::BadValue {
                value: varied.iter().find(|(k, _)| *k == key).map_or(String::new(), |(_, v)| value_text(v)),
                key,
                reason,
            })?;
            for &c in &spec.controllers {
                let run = PlannedRun { scenario: s.clone(), varied: varied.clone() };
                let scenario = finish(s.clone(), c, p).map_err(|reason| SweepError::BadCombination {
                    values: if varied.is_empty() { "(none)".to_owned() } else { run.varied_text(", ") },
                    reason,
                })?;
                runs.push(PlannedRun { scenario, ..run });
            }
        }
    }
    Ok(Plan { keys, runs, base: spec.base.clone() })
}

fn base_table_value<'a>(t: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let mut parts = key.split('.');
    let mut v = t.get(parts.next()?)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    Some(v)
}

/// A TOML value in short form: strings without quotes, floats in their shortest form
/// (`1e-4` rather than `0.0001`), arrays as `[a, b]`.
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(x) => number_text(*x),
        toml::Value::Array(a) => format!("[{}]", a.iter().map(value_text).collect::<Vec<_>>().join(", ")),
        other => other.to_string(),
    }
}

/// A JSON value (as `metrics.json` records it) in the short form of [`value_text`].
pub fn json_text(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Number(n) => n.as_f64().filter(|_| n.is_f64()).map_or(n.to_string(), number_text),
        serde_json::Value::Array(a) => format!("[{}]", a.iter().map(json_text).collect::<Vec<_>>().join(", ")),
        other => other.to_string(),
    }
}

fn number_text(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-3..1e6).contains(&x.abs()) { format!("{x:e}") } else { format!("{x}") }
}

/// How long a set of runs took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Runs made.
    pub runs: usize,
    /// Worker threads.
    pub threads: usize,
    /// Wall time from the first run's start to the last one's end, s.
    pub wall_s: f64,
    /// The runs' own CPU time (each worker thread's, summed), s: their wall time on one
    /// thread.
    pub cpu_s: f64,
}

impl Timing {
    /// CPU time of the runs over wall time: the speed-up over running them one after
    /// another on one thread.
    pub fn speedup(&self) -> f64 {
        if self.wall_s > 0.0 { self.cpu_s / self.wall_s } else { 1.0 }
    }
}

impl std::fmt::Display for Timing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} runs in {:.1} s on {} thread{} (speed-up {:.2}× over one thread)",
            self.runs,
            self.wall_s,
            self.threads,
            if self.threads == 1 { "" } else { "s" },
            self.speedup()
        )
    }
}

/// CPU time of the calling thread, s.
fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec and CLOCK_THREAD_CPUTIME_ID exists on
    // every Linux; on failure `ts` stays zero (the speed-up then reads low, nothing else).
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// The default number of worker threads: one per core the process may use.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs `work(i)` for i in 0..n on `jobs` threads (fewer if there are fewer items), each
/// thread taking the next index when it is done; `done(i, finished, &result)` is called
/// on the worker as each finishes (`finished` counts from 1). Results come back in index
/// order, with the timing.
pub fn run_parallel<T: Send>(
    n: usize,
    jobs: usize,
    work: impl Fn(usize) -> T + Sync,
    done: impl Fn(usize, usize, &T) + Sync,
) -> (Vec<T>, Timing) {
    let threads = jobs.clamp(1, n.max(1));
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let cpu_ns = AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<T>>> = (0..n).map(|_| Mutex::new(None)).collect();
    let started = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    let cpu0 = thread_cpu_s();
                    let r = work(i);
                    cpu_ns.fetch_add(((thread_cpu_s() - cpu0) * 1e9) as usize, Ordering::Relaxed);
                    done(i, finished.fetch_add(1, Ordering::Relaxed) + 1, &r);
                    *slots[i].lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
                }
            });
        }
    });
    let wall_s = started.elapsed().as_secs_f64();
    let results = slots
        .into_iter()
        .map(|s| s.into_inner().unwrap_or_else(|p| p.into_inner()).expect("every index was run"))
        .collect();
    let cpu_s = cpu_ns.into_inner() as f64 * 1e-9;
    (results, Timing { runs: n, threads, wall_s, cpu_s })
}

/// A run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The loop could not be built.
    #[error("run {index} ({what}): {source}")]
    Sim {
        /// Index in the plan.
        index: usize,
        /// Controller, patient and varied values.
        what: String,
        /// Why.
        source: SimError,
    },
    /// Its trace could not be written.
    #[error("writing {}: {source}", path.display())]
    Trace {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// The trace file of run `index`, relative to the output directory.
pub fn trace_name(index: usize, run: &PlannedRun) -> String {
    let s = &run.scenario.run;
    format!("traces/run{index:03}_{}_p{:03}.csv", s.controller, (s.patient * 100.0).round())
}

/// Makes run `index` of the plan; with `out`, writes its trace to `out/`[`trace_name`].
pub fn run_one(plan: &Plan, index: usize, traces_in: Option<&Path>) -> Result<RunRecord, RunError> {
    let run = &plan.runs[index];
    let s = &run.scenario;
    let r = simulate(s).map_err(|source| RunError::Sim { index, what: describe(run), source })?;
    let mut rec = r.record(s);
    rec.varied = run.varied_json();
    if let Some(out) = traces_in {
        let name = trace_name(index, run);
        let path = out.join(&name);
        write_trace(&path, &r.rows).map_err(|source| RunError::Trace { path, source })?;
        rec.trace = Some(name);
    }
    Ok(rec)
}

fn describe(run: &PlannedRun) -> String {
    let s = &run.scenario.run;
    let v = run.varied_text(" ");
    format!("{:<10} p = {:.2}{}{v}", s.controller.name(), s.patient, if v.is_empty() { "" } else { " " })
}

/// The progress line of a finished run: `[ 3/12] apc p = 0.50 key=value: exo err RMS …`.
pub fn progress_line(finished: usize, total: usize, run: &PlannedRun, rec: &RunRecord) -> String {
    let w = total.to_string().len();
    let e = rec.metrics.exo_err_rms.map_or("—".to_owned(), |[h, k]| format!("{h:.4} / {k:.4} rad"));
    let d = rec.metrics.diverged_at_s.map_or(String::new(), |t| format!(", diverged at {t:.3} s"));
    format!("[{finished:>w$}/{total}] {}: exo err RMS {e}{d}", describe(run))
}

/// A metric of the table and the figures.
#[derive(Debug, Clone, Copy)]
pub struct MetricSpec {
    /// Field name in `metrics.json`, and the figure's file stem.
    pub name: &'static str,
    /// What it is, for titles.
    pub title: &'static str,
    /// Unit after scaling.
    pub unit: &'static str,
    /// Factor from the metrics file's unit to `unit`.
    pub scale: f64,
    /// The [hip, knee] value of a run.
    pub get: fn(&Metrics) -> Option<[f64; 2]>,
}

/// The key metrics of a sweep, in table order.
pub const METRICS: [MetricSpec; 4] = [
    MetricSpec {
        name: "exo_err_rms",
        title: "exo tracking error RMS, q_e − q_ed",
        unit: "mrad",
        scale: 1e3,
        get: |m| m.exo_err_rms,
    },
    MetricSpec {
        name: "int_torque_err_rms",
        title: "interaction torque error RMS, τ_Jh − τ_Jhd",
        unit: "N·m",
        scale: 1.0,
        get: |m| m.int_torque_err_rms,
    },
    MetricSpec {
        name: "tau_con_peak",
        title: "peak motor torque, max |τ_con|",
        unit: "N·m",
        scale: 1.0,
        get: |m| m.tau_con_peak,
    },
    MetricSpec {
        name: "tau_con_step_rms",
        title: "motor torque step RMS, τ_con,k − τ_con,k−1",
        unit: "N·m",
        scale: 1.0,
        get: |m| m.tau_con_step_rms,
    },
];

/// `table.md`: a header saying what was swept, then one row per run: controller,
/// patient, the varied values, the [`METRICS`] (hip / knee, four significant digits) and
/// when it diverged.
pub fn table_md(plan: &Plan, file: &MetricsFile, config: Option<&Path>) -> String {
    use exo_monitor::report::table::fmt_sig;
    let mut out = String::from("# Sweep\n\n");
    let base = config.map_or("the built-in defaults".to_owned(), |p| format!("`{}`", p.display()));
    out.push_str(&format!("{} runs on {base}", file.runs.len()));
    if let Some(r) = plan.runs.first() {
        out.push_str(&format!(", {} s each", r.scenario.run.duration_s));
    }
    out.push_str(". Metrics over t ≥ 1 s, hip / knee.\n\n");
    let mut header = vec!["controller".to_owned(), "patient".to_owned()];
    header.extend(plan.keys.iter().map(|k| format!("`{k}`")));
    header.extend(METRICS.iter().map(|m| format!("{} [{}]", m.title.replace('|', "\\|"), m.unit)));
    header.push("diverged at [s]".to_owned());
    out.push_str(&format!("| {} |\n", header.join(" | ")));
    out.push_str(&format!("|{}\n", "---|".repeat(header.len())));
    for r in &file.runs {
        let mut row = vec![r.controller.to_string(), format!("{:.2}", r.patient)];
        row.extend(plan.keys.iter().map(|k| r.varied.get(k).map_or("—".to_owned(), json_text).replace('|', "\\|")));
        for m in METRICS {
            row.push(
                (m.get)(&r.metrics)
                    .map_or("—".to_owned(), |[h, k]| format!("{} / {}", fmt_sig(h * m.scale), fmt_sig(k * m.scale))),
            );
        }
        row.push(r.metrics.diverged_at_s.map_or("—".to_owned(), |t| format!("{t:.3}")));
        out.push_str(&format!("| {} |\n", row.join(" | ")));
    }
    out
}

/// What [`write_outputs`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// Every file, in order.
    pub files: Vec<PathBuf>,
    /// Whether the figures have text (the font was found).
    pub figure_text: bool,
}

/// Writes `metrics.json`, `table.md`, `scenario.toml` and one figure per metric into
/// `out` (which exists).
pub fn write_outputs(out: &Path, plan: &Plan, file: &MetricsFile, config: Option<&Path>) -> std::io::Result<Outputs> {
    let mut files = Vec::new();
    let mut put = |name: &str, bytes: &[u8]| -> std::io::Result<()> {
        let path = out.join(name);
        std::fs::write(&path, bytes)?;
        files.push(path);
        Ok(())
    };
    put("metrics.json", (serde_json::to_string_pretty(file).map_err(std::io::Error::other)? + "\n").as_bytes())?;
    put("table.md", table_md(plan, file, config).as_bytes())?;
    put("scenario.toml", plan.base.to_toml_string().as_bytes())?;
    let font = exo_monitor::font::load(None).ok();
    for m in METRICS {
        let png = plot::figure(&m, &plan.keys, file, font.as_ref()).map_err(std::io::Error::other)?;
        put(&format!("{}.png", m.name), &png)?;
    }
    Ok(Outputs { files, figure_text: font.is_some() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(vary: &[&str]) -> SweepSpec {
        SweepSpec {
            base: Scenario::default(),
            controllers: vec![ControllerKind::Apc, ControllerKind::Lqr],
            patients: vec![0.35, 1.0],
            duration_s: Some(1.5),
            vary: vary.iter().map(|a| Vary::parse(a).unwrap()).collect(),
        }
    }

    #[test]
    fn the_cross_product_has_the_product_of_the_lengths() {
        let c = cross_product(&[vec![1, 2, 3], vec![10, 20], vec![7]]);
        assert_eq!(c.len(), 6);
        assert_eq!(c[0], [1, 10, 7]);
        assert_eq!(c[1], [1, 20, 7]);
        assert_eq!(c[5], [3, 20, 7]);
        assert_eq!(cross_product::<i32>(&[]), vec![Vec::<i32>::new()]);
        assert!(cross_product(&[vec![1], vec![]]).is_empty());
    }

    #[test]
    fn a_plan_has_one_run_per_combination_with_its_values_set_and_recorded() {
        let p =
            plan(&spec(&["plant.exo_mass_scale=[0.8, 1.0, 1.2]", "sensor.velocity=[\"exact\", \"dirty-derivative\"]"]))
                .unwrap();
        // 2 controllers × 2 patients × 3 × 2.
        assert_eq!(p.runs.len(), 24);
        assert_eq!(p.keys, ["plant.exo_mass_scale", "sensor.velocity"]);
        // Patients outermost, then the --vary lists in order, controllers innermost.
        let r = &p.runs[3];
        assert_eq!(r.scenario.run.controller, ControllerKind::Lqr);
        assert_eq!(r.scenario.run.patient, 0.35);
        assert_eq!(r.scenario.run.duration_s, 1.5);
        assert_eq!(r.scenario.plant.exo_mass_scale, 0.8);
        assert_eq!(r.scenario.sensor.velocity, exo_shared::params::VelocitySource::DirtyDerivative);
        let j = r.varied_json();
        assert_eq!(j["plant.exo_mass_scale"], serde_json::json!(0.8));
        assert_eq!(j["sensor.velocity"], serde_json::json!("dirty-derivative"));
        assert_eq!(p.runs[23].scenario.run.patient, 1.0);
        assert_eq!(p.runs[23].scenario.plant.exo_mass_scale, 1.2);
        // Everything else is the base scenario's.
        let mut expect = Scenario::default();
        expect.run.controller = ControllerKind::Lqr;
        expect.run.patient = 0.35;
        expect.run.duration_s = 1.5;
        expect.plant.exo_mass_scale = 0.8;
        expect.sensor.velocity = exo_shared::params::VelocitySource::DirtyDerivative;
        assert_eq!(r.scenario, expect);
    }

    #[test]
    fn an_array_valued_key_takes_an_array_of_arrays() {
        let p = plan(&spec(&["observer.ell_1_s=[[50,50],[100, 200.5]]"])).unwrap();
        assert_eq!(p.runs.len(), 8);
        assert_eq!(p.runs[0].scenario.observer.ell_1_s, [50.0, 50.0]);
        assert_eq!(p.runs[2].scenario.observer.ell_1_s, [100.0, 200.5]);
        assert_eq!(p.runs[2].varied_json()["observer.ell_1_s"], serde_json::json!([100, 200.5]));
        assert_eq!(p.runs[2].varied_text(" "), "observer.ell_1_s=[100, 200.5]");
        // A flat array is a list of scalars: refused, with the hint.
        let e = plan(&spec(&["observer.ell_1_s=[50, 100]"])).unwrap_err();
        assert!(
            matches!(&e, SweepError::BadValue { key, value, .. } if key == "observer.ell_1_s" && value == "50"),
            "{e}"
        );
        assert!(e.to_string().contains("array of arrays"), "{e}");
    }

    #[test]
    fn a_value_in_a_leg_table_and_an_integer_for_a_float_work() {
        let p = plan(&spec(&["model.human.thigh_mass_kg=[9, 9.5]", "sensor.noise_seed=[1, 2]"])).unwrap();
        assert_eq!(p.runs[0].scenario.model.human.thigh_mass_kg, 9.0);
        assert_eq!(p.runs[0].scenario.model.human.shank_mass_kg, exo_shared::params::LegParams::HUMAN.shank_mass_kg);
        assert_eq!(p.runs[2].scenario.sensor.noise_seed, 2);
    }

    #[test]
    fn the_dotted_setter_finds_keys_and_names_the_missing_part() {
        let mut t: toml::Table = toml::from_str(&Scenario::default().to_toml_string()).unwrap();
        set_key(&mut t, "plant.exo_mass_scale", toml::Value::Float(1.25)).unwrap();
        let s: Scenario = toml::Value::Table(t.clone()).try_into().unwrap();
        assert_eq!(s.plant.exo_mass_scale, 1.25);
        assert_eq!(
            set_key(&mut t, "plant.exo_mass", toml::Value::Float(1.0)).unwrap_err(),
            "no key `exo_mass` in `plant`"
        );
        assert_eq!(set_key(&mut t, "plnt.exo_mass_scale", toml::Value::Float(1.0)).unwrap_err(), "no table `plnt`");
        assert_eq!(
            set_key(&mut t, "plant.exo_mass_scale.x", toml::Value::Float(1.0)).unwrap_err(),
            "`plant.exo_mass_scale` is a value, not a table"
        );
        assert_eq!(
            set_key(&mut t, "model.leg.x", toml::Value::Float(1.0)).unwrap_err(),
            "no table `model.leg` in `model`"
        );
    }

    #[test]
    fn bad_keys_and_values_are_refused_naming_them() {
        let err = |arg: &str| plan(&spec(&[arg])).unwrap_err();
        let e = err("plant.exo_mass=[1.0]");
        assert!(matches!(&e, SweepError::UnknownKey { key, .. } if key == "plant.exo_mass"), "{e}");
        let e = err("plant.exo_mass_scale=[1.0, \"heavy\"]");
        assert!(
            matches!(&e, SweepError::BadValue { key, value, .. } if key == "plant.exo_mass_scale" && value == "heavy"),
            "{e}"
        );
        let e = err("plant.exo_mass_scale=[1.0, -0.5]");
        assert!(
            e.to_string().starts_with("--vary plant.exo_mass_scale=-0.5: scenario key `plant.exo_mass_scale`"),
            "{e}"
        );
        let e = err("sensor.velocity=[\"exact\", \"guess\"]");
        assert!(e.to_string().contains("guess"), "{e}");
        let e = err("run.patient=[0.5]");
        assert_eq!(e, SweepError::FlagKey { key: "run.patient".into(), flag: "--patients" });
        let e = plan(&spec(&["plant.exo_mass_scale=[1.0]", "plant.exo_mass_scale=[1.1]"])).unwrap_err();
        assert!(matches!(e, SweepError::DuplicateKey { .. }), "{e}");
        let p = |a: &str| Vary::parse(a).unwrap_err();
        assert!(matches!(p("plant.exo_mass_scale"), SweepError::MissingEquals { .. }));
        assert!(matches!(p("plant.exo_mass_scale=0.8"), SweepError::NotAnArray { .. }));
        assert!(matches!(p("plant.exo_mass_scale=[0.8"), SweepError::NotAnArray { .. }));
        assert!(matches!(p("plant.exo_mass_scale=[1]\nx = 2"), SweepError::NotAnArray { .. }));
        assert!(matches!(p("plant.exo_mass_scale=[]"), SweepError::EmptyList { .. }));
        assert!(matches!(p("plant.exo_mass_scale=[1.0, 1.0]"), SweepError::DuplicateValue { .. }));
        assert!(p("plant.exo_mass_scale=[]").to_string().starts_with("--vary plant.exo_mass_scale=[]"));
    }

    #[test]
    fn values_fine_alone_but_not_together_name_the_combination() {
        // A 0.6 ms period takes the default 40 µs sub-step (15 per period) and 250 µs
        // divides the default 1 ms period, but 0.6 ms / 250 µs = 2.4 sub-steps.
        let e = plan(&spec(&["run.control_period_s=[1e-3, 6e-4]", "plant.substep_s=[4e-5, 2.5e-4]"])).unwrap_err();
        let SweepError::BadCombination { values, reason } = &e else { panic!("{e}") };
        assert_eq!(values, "run.control_period_s=6e-4, plant.substep_s=2.5e-4");
        assert!(reason.contains("plant.substep_s"), "{e}");
    }

    #[test]
    fn controllers_and_patients_are_checked() {
        assert_eq!(parse_controllers("apc, lqr").unwrap(), [ControllerKind::Apc, ControllerKind::Lqr]);
        let e = parse_controllers("apc,pid").unwrap_err().to_string();
        assert!(e.contains("unknown controller `pid`") && e.starts_with("--controllers"), "{e}");
        assert!(parse_controllers("apc,apc").is_err() && parse_controllers("apc,").is_err());
        assert_eq!(parse_patients("0,0.5,1").unwrap(), [0.0, 0.5, 1.0]);
        assert!(parse_patients("0,1.5").unwrap_err().to_string().starts_with("--patients 1.5"));
        assert!(parse_patients("x").unwrap_err().to_string().starts_with("--patients x"));
        assert!(parse_patients("NaN").is_err() && parse_patients("0.5,0.5").is_err());
    }

    #[test]
    fn parallel_results_come_back_in_order_and_every_one_is_reported() {
        let seen = Mutex::new(Vec::new());
        let (r, t) = run_parallel(7, 3, |i| i * i, |i, n, v| seen.lock().unwrap().push((i, n, *v)));
        assert_eq!(r, [0, 1, 4, 9, 16, 25, 36]);
        assert_eq!((t.runs, t.threads), (7, 3));
        let mut seen = seen.into_inner().unwrap();
        let mut counts: Vec<usize> = seen.iter().map(|s| s.1).collect();
        counts.sort_unstable();
        assert_eq!(counts, [1, 2, 3, 4, 5, 6, 7]);
        seen.sort_unstable();
        assert!(seen.iter().enumerate().all(|(i, s)| s.0 == i && s.2 == i * i));
        assert_eq!(run_parallel(2, 8, |i| i, |_, _, _| ()).1.threads, 2);
    }

    #[test]
    fn values_print_short() {
        assert_eq!(value_text(&toml::Value::Float(1e-4)), "1e-4");
        assert_eq!(value_text(&toml::Value::Float(0.8)), "0.8");
        assert_eq!(value_text(&toml::Value::String("exact".into())), "exact");
        assert_eq!(json_text(&serde_json::json!([50, 1e-4])), "[50, 1e-4]");
        assert_eq!(json_text(&serde_json::json!(1.0)), "1");
    }
}
