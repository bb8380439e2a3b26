//! `exo-monitor report`: the paper's Figs. 3–7 as PNG and the metrics table, from trace
//! CSVs and/or a metrics file (`exo-sim matrix --out DIR --traces` writes both).
//!
//! Output, all in the output directory (each file written under a temporary name and
//! renamed, so a failure never leaves a half-written file):
//!
//! | file | what |
//! |---|---|
//! | `fig3_htmo.png` | HTMO estimate T_o vs true patient torque τ_h per level (paper Fig. 3) |
//! | `fig4_wearer.png` | wearer trajectory q_h vs q_d and q_ed per level (paper Fig. 4) |
//! | `fig<N>_controllers_p<NNN>.png` | controller comparison at one level (paper Figs. 5–7) |
//! | `table.md` | the metrics table, one row per run |
//! | `report.md` | the figures with one-line captions, then the table |
//!
//! See [`figures`] for what each panel shows and how diverged runs are clipped.

pub mod figures;
pub mod inputs;
pub mod render;
pub mod style;
pub mod table;

use crate::font::{self, FontError};
use exo_shared::trace::TraceError;
use figures::Figure;
use inputs::Run;
use std::path::{Path, PathBuf};

/// What to report on and where.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ReportConfig {
    /// Trace CSVs given on their own (`--trace`).
    pub traces: Vec<PathBuf>,
    /// A metrics file (`--matrix`); its runs' `trace` paths are relative to its folder.
    pub matrix: Option<PathBuf>,
    /// The output directory (created if missing).
    pub out: PathBuf,
    /// The TrueType font; `None`: [`font::DEFAULT_FONT`].
    pub font: Option<PathBuf>,
}

/// The report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Neither traces nor a metrics file were given.
    #[error("no input: give --trace FILE... and/or --matrix METRICS.json")]
    NoInput,
    /// An input file does not exist.
    #[error("{what} {} does not exist{}", path.display(), named_by.as_ref().map_or(String::new(), |m| format!(" (named by {})", m.display())))]
    MissingInput {
        /// The file.
        path: PathBuf,
        /// Which input it is: `trace`, `metrics file`.
        what: &'static str,
        /// The metrics file that names it, for a run's trace.
        named_by: Option<PathBuf>,
    },
    /// The metrics file could not be read or parsed.
    #[error("metrics file {path}: {reason}")]
    BadMetrics {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A trace could not be read.
    #[error("unreadable trace {0}")]
    Trace(#[source] TraceError),
    /// A trace has a header but no rows.
    #[error("trace {path} has no rows")]
    EmptyTrace {
        /// The file.
        path: PathBuf,
    },
    /// None of the runs has a trace.
    #[error("nothing to plot: {reason}")]
    NothingToPlot {
        /// Why.
        reason: String,
    },
    /// The font could not be loaded.
    #[error(transparent)]
    Font(#[from] FontError),
    /// The output directory cannot be created or written.
    #[error("output directory {path} is not writable: {reason}")]
    OutDir {
        /// The directory.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A figure could not be drawn.
    #[error("{file}: {reason}")]
    Draw {
        /// The figure's file name.
        file: String,
        /// Why.
        reason: String,
    },
    /// An output file could not be written (after the report had started).
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

impl ReportError {
    /// Whether the error is in what was asked for (bad flags, inputs, output directory
    /// or `--font`), as opposed to a failure while making the report.
    pub fn is_bad_input(&self) -> bool {
        match self {
            Self::NoInput
            | Self::MissingInput { .. }
            | Self::BadMetrics { .. }
            | Self::Trace(_)
            | Self::EmptyTrace { .. }
            | Self::NothingToPlot { .. }
            | Self::OutDir { .. }
            | Self::Font(FontError::GivenMissing { .. } | FontError::Invalid { .. }) => true,
            Self::Font(FontError::DefaultMissing { .. }) | Self::Draw { .. } | Self::Write { .. } => false,
        }
    }
}

/// What a report made.
#[derive(Debug, Clone)]
pub struct ReportSummary {
    /// The runs read, in table order.
    pub runs: Vec<Run>,
    /// The figures, as drawn.
    pub figures: Vec<Figure>,
    /// Every file written, in order.
    pub files: Vec<PathBuf>,
}

/// Makes the report: reads every input first (nothing is written if one is bad), then
/// the font, then writes the figures, table.md and finally report.md.
pub fn run(cfg: &ReportConfig) -> Result<ReportSummary, ReportError> {
    if cfg.traces.is_empty() && cfg.matrix.is_none() {
        return Err(ReportError::NoInput);
    }
    let runs = inputs::load(&cfg.traces, cfg.matrix.as_deref())?;
    let figures = figures::build(&runs);
    if figures.is_empty() {
        let reason = match &cfg.matrix {
            Some(m) => format!(
                "no run of {} has a trace (make the matrix with `exo-sim matrix --out DIR --traces`, or add --trace FILE)",
                m.display()
            ),
            None => "no trace given".to_owned(),
        };
        return Err(ReportError::NothingToPlot { reason });
    }
    let font = font::load(cfg.font.as_deref())?;
    prepare_out_dir(&cfg.out)?;

    let mut files = Vec::new();
    let pngs = render_all(&figures, &font)?;
    for (fig, bytes) in figures.iter().zip(pngs) {
        files.push(write_atomic(&cfg.out, &fig.file_name, &bytes)?);
    }
    let table = table::markdown(&runs);
    files.push(write_atomic(&cfg.out, "table.md", table.as_bytes())?);
    files.push(write_atomic(&cfg.out, "report.md", report_md(cfg, &runs, &figures, &table).as_bytes())?);
    Ok(ReportSummary { runs, figures, files })
}

/// Renders every figure, on two threads (the machine has two cores and the figures are
/// independent); the PNGs come back in figure order.
fn render_all(figures: &[Figure], font: &font::Font) -> Result<Vec<Vec<u8>>, ReportError> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    type Slot = std::sync::Mutex<Option<Result<Vec<u8>, String>>>;
    let slots: Vec<Slot> = figures.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..2.min(figures.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(fig) = figures.get(i) else { break };
                    let png = render::png(fig, font);
                    *slots[i].lock().unwrap_or_else(|p| p.into_inner()) = Some(png);
                }
            });
        }
    });
    figures
        .iter()
        .zip(slots)
        .map(|(fig, slot)| {
            let result = slot.into_inner().unwrap_or_else(|p| p.into_inner());
            let result = result.unwrap_or_else(|| Err("not rendered".to_owned()));
            result.map_err(|reason| ReportError::Draw { file: fig.file_name.clone(), reason })
        })
        .collect()
}

/// Creates the output directory and checks that a file can be created in it.
fn prepare_out_dir(dir: &Path) -> Result<(), ReportError> {
    let err = |reason: String| ReportError::OutDir { path: dir.to_owned(), reason };
    if dir.exists() && !dir.is_dir() {
        return Err(err("it exists and is not a directory".to_owned()));
    }
    std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
    let probe = dir.join(format!(".exo-monitor-probe-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| err(e.to_string()))?;
    // Nothing to do when the probe cannot be removed: it is empty and hidden.
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Writes `dir/name` by writing `dir/.name.tmp-PID` and renaming it over the target;
/// on failure the temporary file is removed.
pub fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> Result<PathBuf, ReportError> {
    let path = dir.join(name);
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, &path));
    if let Err(source) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(ReportError::Write { path, source });
    }
    Ok(path)
}

fn report_md(cfg: &ReportConfig, runs: &[Run], figures: &[Figure], table: &str) -> String {
    let mut out = String::from("# exo-aan report\n\n");
    if let Some(m) = &cfg.matrix {
        out.push_str(&format!("Metrics file: `{}`.", m.display()));
        out.push(' ');
    }
    let given: Vec<String> = cfg.traces.iter().map(|t| format!("`{}`", t.display())).collect();
    if !given.is_empty() {
        out.push_str(&format!("Traces: {}.", given.join(", ")));
        out.push(' ');
    }
    out.push_str(&format!("{} runs.\n", runs.len()));
    let diverged: Vec<String> = runs
        .iter()
        .filter_map(|r| {
            r.diverged_at_s().map(|t| format!("{} at {} diverged at {t:.3} s", r.label, r.level().describe()))
        })
        .collect();
    if !diverged.is_empty() {
        out.push_str(&format!(
            "\nDiverged: {}. Their curves are clipped to the other runs' range.\n",
            diverged.join("; ")
        ));
    }
    let untraced = runs.iter().filter(|r| r.rows.is_empty()).count();
    if untraced > 0 {
        out.push_str(&format!("\n{untraced} run(s) without a trace appear in the table only.\n"));
    }
    out.push_str("\n## Figures\n");
    for fig in figures {
        out.push_str(&format!("\n![{}]({})\n\n*{}*\n", fig.title, fig.file_name, fig.caption));
    }
    out.push_str("\n## Metrics\n\nAlso in [table.md](table.md).\n\n");
    out.push_str(table.strip_prefix("# Metrics\n\n").unwrap_or(table));
    out
}
