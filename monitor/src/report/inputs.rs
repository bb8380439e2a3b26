//! The report's inputs: trace CSVs ([`exo_shared::trace`]) and metrics files
//! ([`exo_shared::metrics::MetricsFile`]), read into labelled [`Run`]s.
//!
//! A run is labelled by its metrics record when it has one (controller, patient,
//! divergence time); a trace given on its own is labelled by its file stem, parsed as
//! `<controller>_p<NNN>` (the names `exo-sim matrix --traces` writes, e.g. `apc_p035` →
//! controller `apc`, patient 35 %) when it has that shape, else the whole stem is the label.

use super::ReportError;
use exo_shared::metrics::{Metrics, MetricsFile};
use exo_shared::model::gait_file::{self, GaitSamples};
use exo_shared::params::{ControllerKind, Scenario};
use exo_shared::trace::{TraceRow, read_trace};
use std::path::{Path, PathBuf};

/// A state (q_h, q̇_h, q_e, q̇_e) above this in magnitude, or a non-finite one, marks
/// divergence (MODEL.md [I-14]).
pub const DIVERGENCE_LIMIT: f64 = 1e4;

/// Sample period assumed when a trace has fewer than two rows or odd time stamps, s.
pub const DEFAULT_PERIOD_S: f64 = 1e-3;

/// The patient level a run belongs to: participation p in percent, or unknown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Level {
    /// p × 100, rounded.
    Percent(u32),
    /// Neither a metrics record nor the file name says.
    Unknown,
}

impl Level {
    /// From a participation p in [0, 1].
    pub fn of_patient(p: Option<f64>) -> Self {
        match p {
            Some(p) if p.is_finite() && p >= 0.0 => Self::Percent((p * 100.0).round() as u32),
            _ => Self::Unknown,
        }
    }

    /// The tag used in file names: `p035`, or `unlabelled`.
    pub fn file_tag(self) -> String {
        match self {
            Self::Percent(n) => format!("p{n:03}"),
            Self::Unknown => "unlabelled".to_owned(),
        }
    }

    /// Human-readable: `p = 35 %`, or `patient level unknown`.
    pub fn describe(self) -> String {
        match self {
            Self::Percent(n) => format!("p = {n} %"),
            Self::Unknown => "patient level unknown".to_owned(),
        }
    }
}

/// One run to report on: a metrics record, a trace, or both.
#[derive(Debug, Clone)]
pub struct Run {
    /// Legend and table label: the controller's name, or the trace's file stem.
    pub label: String,
    /// The controller, when known.
    pub controller: Option<ControllerKind>,
    /// Patient participation p in [0, 1], when known.
    pub patient: Option<f64>,
    /// The trace file, when the run has one.
    pub trace_path: Option<PathBuf>,
    /// The trace (empty for a metrics record without a trace).
    pub rows: Vec<TraceRow>,
    /// The [I-14] metrics: from the metrics record, else measured from the trace.
    pub metrics: Metrics,
    /// Whether the metrics come from a metrics file (else they were measured here).
    pub from_metrics_file: bool,
    /// The raw samples of the recorded gait the run followed, when its run directory's
    /// effective scenario (`scenario.toml` beside the trace) has `source = "file"`.
    pub gait: Option<GaitOverlay>,
}

/// A recorded gait's samples, for the wearer figure (MODEL.md [I-17]).
#[derive(Debug, Clone)]
pub struct GaitOverlay {
    /// The gait file read.
    pub path: PathBuf,
    /// Its samples, in this project's convention.
    pub samples: GaitSamples,
    /// The cycle the fit used, s.
    pub period_s: f64,
}

impl GaitOverlay {
    /// The gait of the run whose trace is `trace`: found through the run directory's
    /// effective scenario beside it. `Ok(None)` without a scenario there or for the
    /// paper's series; an error when the scenario or its gait file cannot be read.
    pub fn beside(trace: &Path) -> Result<Option<Self>, String> {
        let scenario = trace.parent().unwrap_or(Path::new("")).join("scenario.toml");
        if !scenario.exists() {
            return Ok(None);
        }
        let s = Scenario::from_file(&scenario).map_err(|e| e.to_string())?;
        let Some(fit) = s.reference.fitted else { return Ok(None) };
        let path = PathBuf::from(&s.reference.file.path);
        let samples = gait_file::read(&path, &s.reference.file).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Some(Self { path, samples, period_s: fit.period_s }))
    }
}

/// [`GaitOverlay::beside`], a failure reported on stderr (the figures do without it).
fn gait_beside(trace: &Path) -> Option<GaitOverlay> {
    GaitOverlay::beside(trace).unwrap_or_else(|e| {
        eprintln!("exo-monitor report: warning: no gait-file overlay for {}: {e}", trace.display());
        None
    })
}

impl Run {
    /// The patient level.
    pub fn level(&self) -> Level {
        Level::of_patient(self.patient)
    }

    /// Time of the last trace row, s (0 without a trace).
    pub fn end_s(&self) -> f64 {
        self.rows.last().map_or(0.0, |r| r.t_s)
    }

    /// Time of divergence as reported or detected, s.
    pub fn diverged_at_s(&self) -> Option<f64> {
        self.metrics.diverged_at_s
    }
}

/// Parses the `<controller>_p<NNN>` stem convention: `apc_p035` → (`apc`, 35).
pub fn parse_stem(stem: &str) -> Option<(&str, u32)> {
    let (name, digits) = stem.rsplit_once("_p")?;
    if name.is_empty() || digits.is_empty() || digits.len() > 3 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some((name, digits.parse().ok()?))
}

/// Reads every input: the metrics file's runs (with their traces) first, in file order,
/// then each `--trace` that is not one of those, in command-line order.
pub fn load(traces: &[PathBuf], matrix: Option<&Path>) -> Result<Vec<Run>, ReportError> {
    let mut runs = Vec::new();
    let mut matrix_traces = Vec::new();
    if let Some(path) = matrix {
        let file = read_metrics_file(path)?;
        let dir = path.parent().unwrap_or(Path::new(""));
        for rec in file.runs {
            let label = rec.controller.name().to_owned();
            let (trace_path, rows) = match &rec.trace {
                Some(rel) => {
                    let p = dir.join(rel);
                    let rows = read_rows(&p, Some(path))?;
                    matrix_traces.push(std::fs::canonicalize(&p).unwrap_or_else(|_| p.clone()));
                    (Some(p), rows)
                }
                None => (None, Vec::new()),
            };
            let gait = trace_path.as_deref().and_then(gait_beside);
            runs.push(Run {
                label,
                controller: Some(rec.controller),
                patient: Some(rec.patient),
                trace_path,
                rows,
                metrics: rec.metrics,
                from_metrics_file: true,
                gait,
            });
        }
    }
    for p in traces {
        let canonical = std::fs::canonicalize(p).unwrap_or_else(|_| p.clone());
        if matrix_traces.contains(&canonical) {
            continue;
        }
        let rows = read_rows(p, None)?;
        runs.push(run_of_trace(p, rows));
    }
    Ok(runs)
}

fn read_metrics_file(path: &Path) -> Result<MetricsFile, ReportError> {
    if !path.exists() {
        return Err(ReportError::MissingInput { path: path.to_owned(), what: "metrics file", named_by: None });
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| ReportError::BadMetrics { path: path.to_owned(), reason: e.to_string() })?;
    serde_json::from_str(&text).map_err(|e| ReportError::BadMetrics { path: path.to_owned(), reason: e.to_string() })
}

fn read_rows(path: &Path, named_by: Option<&Path>) -> Result<Vec<TraceRow>, ReportError> {
    if !path.exists() {
        let named_by = named_by.map(Path::to_owned);
        return Err(ReportError::MissingInput { path: path.to_owned(), what: "trace", named_by });
    }
    let rows = read_trace(path).map_err(ReportError::Trace)?;
    if rows.is_empty() {
        return Err(ReportError::EmptyTrace { path: path.to_owned() });
    }
    Ok(rows)
}

/// A trace without a metrics record: labelled by its stem, measured here.
fn run_of_trace(path: &Path, rows: Vec<TraceRow>) -> Run {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let (label, controller, patient) = match parse_stem(&stem) {
        Some((name, pct)) => (name.to_owned(), ControllerKind::from_name(name), Some(f64::from(pct) / 100.0)),
        None => (stem.clone(), ControllerKind::from_name(&stem), None),
    };
    let metrics = measure(&rows);
    let gait = gait_beside(path);
    Run { label, controller, patient, trace_path: Some(path.to_owned()), rows, metrics, from_metrics_file: false, gait }
}

/// The [I-14] metrics of a trace: [`Metrics::of`] with the period taken from the `t_s`
/// column, measured up to the first diverged row (non-finite or above
/// [`DIVERGENCE_LIMIT`] state) when there is one.
pub fn measure(rows: &[TraceRow]) -> Metrics {
    let dt_s = period_s(rows);
    let diverged = rows.iter().position(|r| {
        [r.q_h, r.dq_h, r.q_e, r.dq_e].iter().flatten().any(|v| !v.is_finite() || v.abs() > DIVERGENCE_LIMIT)
    });
    match diverged {
        Some(k) => Metrics::of(&rows[..k], dt_s, Some(rows[k].t_s)),
        None => Metrics::of(rows, dt_s, None),
    }
}

/// The mean sample period of a trace, s ([`DEFAULT_PERIOD_S`] when it cannot be told).
pub fn period_s(rows: &[TraceRow]) -> f64 {
    match (rows.first(), rows.last()) {
        (Some(a), Some(b)) if rows.len() >= 2 => {
            let dt = (b.t_s - a.t_s) / (rows.len() - 1) as f64;
            if dt.is_finite() && dt > 0.0 { dt } else { DEFAULT_PERIOD_S }
        }
        _ => DEFAULT_PERIOD_S,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stems_of_the_matrix_parse() {
        assert_eq!(parse_stem("apc_p035"), Some(("apc", 35)));
        assert_eq!(parse_stem("lqr-paper_p100"), Some(("lqr-paper", 100)));
        assert_eq!(parse_stem("my_run_p7"), Some(("my_run", 7)));
        assert_eq!(parse_stem("apc"), None);
        assert_eq!(parse_stem("apc_p"), None);
        assert_eq!(parse_stem("_p035"), None);
        assert_eq!(parse_stem("apc_pxyz"), None);
        assert_eq!(parse_stem("apc_p1000"), None);
    }

    #[test]
    fn levels_sort_known_first_and_tag_files() {
        let mut v = [Level::Unknown, Level::of_patient(Some(1.0)), Level::of_patient(Some(0.35))];
        v.sort();
        assert_eq!(v, [Level::Percent(35), Level::Percent(100), Level::Unknown]);
        assert_eq!(Level::Percent(35).file_tag(), "p035");
        assert_eq!(Level::of_patient(Some(0.7)), Level::Percent(70));
    }

    #[test]
    fn a_trace_is_labelled_by_its_stem() {
        let rows = vec![TraceRow::default(); 3];
        let r = run_of_trace(Path::new("/x/lqr-paper_p070.csv"), rows.clone());
        assert_eq!(
            (r.label.as_str(), r.controller, r.patient),
            ("lqr-paper", Some(ControllerKind::LqrPaper), Some(0.7))
        );
        let r = run_of_trace(Path::new("/x/warmup.csv"), rows);
        assert_eq!((r.label.as_str(), r.controller, r.level()), ("warmup", None, Level::Unknown));
    }

    #[test]
    fn divergence_is_detected_in_a_trace_without_metrics() {
        let rows: Vec<TraceRow> = (0..1500)
            .map(|k| {
                let t = k as f64 * 1e-3;
                TraceRow { t_s: t, q_e: [if t >= 1.2 { 2e4 } else { 0.1 }, 0.0], ..Default::default() }
            })
            .collect();
        let m = measure(&rows);
        assert_eq!(m.diverged_at_s, Some(rows[1200].t_s));
        // Measured on [1, 1.2) s only: the error is 0.1 there.
        assert!((m.exo_err_rms.unwrap()[0] - 0.1).abs() < 1e-12);
        assert!((period_s(&rows) - 1e-3).abs() < 1e-15);
    }
}
