//! What a sweep writes: `metrics.json`, `table.md`, the base `scenario.toml` and one
//! figure per metric.

use super::*;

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
