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

mod output;
pub mod plot;
mod run;
#[cfg(test)]
mod tests;

pub use output::{METRICS, MetricSpec, Outputs, table_md, write_outputs};
pub use run::{RunError, Timing, default_jobs, progress_line, run_one, run_parallel, trace_name};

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
