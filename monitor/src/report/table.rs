//! The metrics table (Markdown): one row per run, every metric of
//! [`exo_shared::metrics`] in the units of its doc table (rad, N·m, N·m/s), hip / knee,
//! four significant digits, `—` for a metric that is null.

use super::inputs::Run;
use exo_shared::metrics::Metrics;

/// The columns after controller and patient: header (with unit) and accessor.
type Column = (&'static str, fn(&Metrics) -> Option<[f64; 2]>);

/// The [I-14] metric columns, in the order of the metrics doc table.
pub const METRIC_COLUMNS: [Column; 10] = [
    ("exo err RMS q_e − q_ed [rad]", |m| m.exo_err_rms),
    ("exo err max [rad]", |m| m.exo_err_max),
    ("human err RMS q_h − q_d [rad]", |m| m.human_err_rms),
    ("HTMO err RMS T_o − τ_h [N·m]", |m| m.htmo_err_rms),
    ("τ_Jh RMS [N·m]", |m| m.int_torque_rms),
    ("τ_Jh − τ_Jhd RMS [N·m]", |m| m.int_torque_err_rms),
    ("dτ_Jh/dt RMS [N·m/s]", |m| m.int_torque_dot_rms),
    ("τ_Jh 5 Hz high-pass RMS [N·m]", |m| m.int_torque_hp5hz_rms),
    ("τ_con peak [N·m]", |m| m.tau_con_peak),
    ("τ_con step RMS τ_con,k − τ_con,k−1 [N·m]", |m| m.tau_con_step_rms),
];

/// A number with four significant digits, plain notation from 1e-4 to 1e6, else
/// scientific (`1.234e-5`); non-finite values as `NaN`, `inf`, `-inf`.
pub fn fmt_sig(x: f64) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "NaN".to_owned()
        } else if x > 0.0 {
            "inf".to_owned()
        } else {
            "-inf".to_owned()
        };
    }
    if x == 0.0 {
        return "0".to_owned();
    }
    let mag = x.abs().log10().floor();
    if !(-4.0..6.0).contains(&mag) {
        return format!("{x:.3e}");
    }
    let decimals = (3.0 - mag).max(0.0) as usize;
    format!("{x:.decimals$}")
}

/// One metric cell: `hip / knee`, or `—`.
pub fn fmt_pair(v: Option<[f64; 2]>) -> String {
    v.map_or("—".to_owned(), |[h, k]| format!("{} / {}", fmt_sig(h), fmt_sig(k)))
}

/// A participation p as percent: `35 %`, or `12.5 %` when not whole.
pub fn fmt_percent(p: f64) -> String {
    let pct = p * 100.0;
    if (pct - pct.round()).abs() < 1e-9 { format!("{:.0} %", pct.round()) } else { format!("{} %", fmt_sig(pct)) }
}

fn cell(text: &str) -> String {
    text.replace('|', "\\|")
}

/// The whole table.md.
pub fn markdown(runs: &[Run]) -> String {
    let mut out = String::from("# Metrics\n\n");
    out.push_str(
        "Per joint as hip / knee, over t ≥ 1 s (MODEL.md [I-14]); `—`: not measurable (the run diverged before 1.1 s).\n\n",
    );
    let mut header = vec!["controller", "patient"];
    header.extend(METRIC_COLUMNS.iter().map(|c| c.0));
    header.extend(["diverged at [s]", "metrics from", "trace"]);
    out.push_str(&format!("| {} |\n", header.join(" | ")));
    out.push_str(&format!("|{}\n", "---|".repeat(header.len())));
    for r in runs {
        let mut row = vec![cell(&r.label), r.patient.map_or("—".to_owned(), fmt_percent)];
        row.extend(METRIC_COLUMNS.iter().map(|c| fmt_pair((c.1)(&r.metrics))));
        row.push(r.metrics.diverged_at_s.map_or("—".to_owned(), |t| format!("{t:.3}")));
        row.push(if r.from_metrics_file { "metrics file" } else { "measured from trace" }.to_owned());
        row.push(r.trace_path.as_ref().map_or("—".to_owned(), |p| cell(&p.display().to_string())));
        out.push_str(&format!("| {} |\n", row.join(" | ")));
    }
    if runs.iter().any(|r| !r.from_metrics_file) {
        out.push_str(
            "\n\"measured from trace\": computed here with `exo_shared::metrics::Metrics::of` (sample period from the \
             t_s column; divergence = the first non-finite or > 1e4 state q_h, q̇_h, q_e, q̇_e).\n",
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_significant_digits() {
        assert_eq!(fmt_sig(0.001621911869479042), "0.001622");
        assert_eq!(fmt_sig(0.013173352024077217), "0.01317");
        assert_eq!(fmt_sig(7.030011005468367), "7.030");
        assert_eq!(fmt_sig(2246.46), "2246");
        assert_eq!(fmt_sig(358529.4), "358529");
        assert_eq!(fmt_sig(-12.5), "-12.50");
        assert_eq!(fmt_sig(3.2e-6), "3.200e-6");
        assert_eq!(fmt_sig(2.5e7), "2.500e7");
        assert_eq!(fmt_sig(0.0), "0");
        assert_eq!(fmt_sig(f64::NAN), "NaN");
        assert_eq!(fmt_pair(None), "—");
        assert_eq!(fmt_percent(0.35), "35 %");
        assert_eq!(fmt_percent(1.0), "100 %");
        assert_eq!(fmt_percent(0.125), "12.50 %");
        assert_eq!(fmt_pair(Some([1.0, 0.5])), "1.000 / 0.5000");
    }
}
