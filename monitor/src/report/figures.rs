//! What each figure shows, as data: panels, series (already decimated for drawing), axis
//! ranges and legends. [`super::render`] only draws these; tests read them directly.
//!
//! | file | paper | panels |
//! |---|---|---|
//! | `fig3_htmo.png` | Fig. 3 | rows hip / knee × one column per level: τ_crt, τ_h and the HTMO estimate T_o |
//! | `fig4_wearer.png` | Fig. 4 | one row per level × columns hip / knee: q_d, q_ed and the wearer's q_h |
//! | `fig<N>_controllers_p<NNN>.png` | Figs. 5–7 | columns hip / knee; rows q_e vs q_ed, q_e − q_ed, τ_Jh vs τ_Jhd, τ_Jh − τ_Jhd, the motor torque τ_con; one colour per controller, each run's own target (q_ed, τ_Jhd differ between controllers) dashed in its colour |
//!
//! Figs. 3 and 4 show one run per level: the APC run when there is one (the paper's
//! figures are of the proposed controller), else the first run that did not diverge.
//! `N` of the controller figures counts from 5 over the levels present, in increasing
//! order, so the paper's 35 / 70 / 100 % give `fig5_controllers_p035.png` …
//! `fig7_controllers_p100.png`.
//!
//! The τ_con row (not in the paper) shows the motor torque's chatter, which the straps
//! filter out of τ_Jh (MODEL.md [I-16]): min/max decimation draws a sample-to-sample
//! oscillation as a filled band whose width is the oscillation's. Its runs are drawn in
//! decreasing `tau_con_step_rms`, so a chattering run's band lies under the smooth curves.
//!
//! A diverged run (reported by its metrics, or detected in its trace) and a run whose
//! trace ends well before the others' do not widen the y-axis: every panel's range is
//! that of the other runs with a 5 % margin, the diverged curve is clipped at it, and
//! its legend entry says when it diverged.

use super::inputs::{Level, Run};
use super::style::PALETTE;
use exo_shared::params::ControllerKind;
use exo_shared::trace::TraceRow;

pub use super::style::Rgb;

/// Reference curves (q_d, τ_h): black.
pub const BLACK: Rgb = Rgb(0, 0, 0);
/// Secondary references (τ_crt, q_ed in Fig. 4): grey.
pub const GREY: Rgb = Rgb(130, 130, 130);

/// The colour of a controller, the same in every figure.
pub fn controller_color(c: ControllerKind) -> Rgb {
    match c {
        ControllerKind::Apc => PALETTE[0],       // blue
        ControllerKind::Lqr => PALETTE[1],       // orange
        ControllerKind::LqrPaper => PALETTE[4],  // purple
        ControllerKind::Aansmc => PALETTE[2],    // green
        ControllerKind::ApcRobust => PALETTE[9], // cyan
    }
}

/// Colours for runs of an unknown controller, in order of appearance: the rest of the
/// palette (red, brown, pink, grey, olive).
const OTHER_COLORS: [Rgb; 5] = [PALETTE[3], PALETTE[5], PALETTE[6], PALETTE[7], PALETTE[8]];

/// How a series is stroked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LineStyle {
    /// Colour.
    pub color: Rgb,
    /// Stroke width, px.
    pub width: u32,
    /// Dashed (targets and estimates) or solid.
    pub dashed: bool,
    /// Unconnected dots of `width` px radius (measured samples) instead of a line.
    pub markers: bool,
}

impl LineStyle {
    fn solid(color: Rgb, width: u32) -> Self {
        Self { color, width, dashed: false, markers: false }
    }
    fn dashed(color: Rgb, width: u32) -> Self {
        Self { color, width, dashed: true, markers: false }
    }
    fn markers(color: Rgb, radius: u32) -> Self {
        Self { color, width: radius, dashed: false, markers: true }
    }
}

/// Colour of a gait file's raw samples.
const SAMPLES: Rgb = PALETTE[1];
/// At most this many raw gait samples per panel (evenly thinned beyond).
const MAX_MARKERS: usize = 150;

/// A gait file's raw samples repeated every cycle T over the figure's time range
/// (sample times relative to the file's first, as the fit takes them, MODEL.md [I-17]).
fn gait_markers(g: &crate::report::inputs::GaitOverlay, joint: usize, (x0, x1): (f64, f64)) -> Vec<(f64, f64)> {
    let Some(&t_first) = g.samples.time_s.first() else { return Vec::new() };
    let mut points = Vec::new();
    let (first, last) = ((x0 / g.period_s).floor() as i64, (x1 / g.period_s).ceil() as i64);
    for cycle in first..=last {
        for (t, q) in g.samples.time_s.iter().zip(&g.samples.q_rad[joint]) {
            let at = cycle as f64 * g.period_s + (t - t_first);
            if at >= x0 && at <= x1 && (t - t_first) < g.period_s {
                points.push((at, *q));
            }
        }
    }
    let step = points.len().div_ceil(MAX_MARKERS).max(1);
    points.into_iter().step_by(step).collect()
}

/// One curve of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// What it is (shown in the figure's legend).
    pub label: String,
    /// Stroke.
    pub style: LineStyle,
    /// (t [s], value) points, min/max-decimated to about two per pixel column.
    pub points: Vec<(f64, f64)>,
    /// Whether the panel's y-range was fitted to this series (false for diverged runs).
    pub fits_range: bool,
}

/// One set of axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Title above the axes.
    pub title: String,
    /// y-axis description with unit.
    pub y_label: String,
    /// t range, s.
    pub x_range: (f64, f64),
    /// Value range.
    pub y_range: (f64, f64),
    /// The curves, drawn in order.
    pub series: Vec<Series>,
}

impl Panel {
    /// Whether any curve leaves the y-range (a diverged run clipped).
    pub fn clipped(&self) -> bool {
        let (lo, hi) = self.y_range;
        self.series.iter().any(|s| s.points.iter().any(|&(_, y)| y < lo || y > hi))
    }
}

/// One entry of a figure's legend.
#[derive(Debug, Clone, PartialEq)]
pub struct LegendEntry {
    /// Text.
    pub label: String,
    /// The line sample drawn beside it.
    pub style: LineStyle,
}

/// One PNG.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// File name inside the output directory.
    pub file_name: String,
    /// Title drawn on top.
    pub title: String,
    /// One-line caption for report.md.
    pub caption: String,
    /// Size in pixels (width, height).
    pub size: (u32, u32),
    /// Rows × columns of panels.
    pub grid: (usize, usize),
    /// The legend under the title.
    pub legend: Vec<LegendEntry>,
    /// The panels, row by row.
    pub panels: Vec<Panel>,
}

/// Points kept per series: about two per pixel column of the widest panel.
const BUCKETS: usize = 900;
/// Margin added on both sides of a fitted y-range, as a fraction of its span.
const Y_MARGIN: f64 = 0.05;
/// A trace that ends before this fraction of the longest one of its figure is treated
/// like a diverged run (`exo-sim` only stops a run early when it diverges).
const EARLY_END_FRACTION: f64 = 0.95;

const JOINTS: [&str; 2] = ["hip", "knee"];

/// Title of the controller figures' τ_con row.
pub const MOTOR_TORQUE_TITLE: &str = "motor torque τ_con";

/// Every figure the runs allow (runs without a trace are left out).
pub fn build(runs: &[Run]) -> Vec<Figure> {
    let with_trace: Vec<&Run> = runs.iter().filter(|r| !r.rows.is_empty()).collect();
    if with_trace.is_empty() {
        return Vec::new();
    }
    let colors = Colors::new(&with_trace);
    let mut levels: Vec<Level> = with_trace.iter().map(|r| r.level()).collect();
    levels.sort();
    levels.dedup();
    let showcase: Vec<(Level, &Run)> = levels.iter().map(|&l| (l, showcase_run(&with_trace, l))).collect();
    let mut figures = vec![fig3(&showcase, &colors), fig4(&showcase, &colors)];
    for (i, &level) in levels.iter().enumerate() {
        let at: Vec<&Run> = with_trace.iter().copied().filter(|r| r.level() == level).collect();
        figures.push(fig_controllers(5 + i, level, &at, &colors));
    }
    figures
}

/// The run shown in Figs. 3 and 4 for a level: APC if present, else the first
/// non-diverged one, else the first.
fn showcase_run<'a>(runs: &[&'a Run], level: Level) -> &'a Run {
    let at: Vec<&Run> = runs.iter().copied().filter(|r| r.level() == level).collect();
    let ok = |r: &&Run| r.diverged_at_s().is_none();
    at.iter()
        .copied()
        .filter(ok)
        .find(|r| r.controller == Some(ControllerKind::Apc))
        .or_else(|| at.iter().copied().find(ok))
        .unwrap_or(at[0])
}

/// Colours per run: the controller's, or the next free one of [`OTHER_COLORS`] per label.
struct Colors {
    others: Vec<String>,
}

impl Colors {
    fn new(runs: &[&Run]) -> Self {
        let mut others = Vec::new();
        for r in runs {
            if r.controller.is_none() && !others.contains(&r.label) {
                others.push(r.label.clone());
            }
        }
        Self { others }
    }

    fn of(&self, run: &Run) -> Rgb {
        match run.controller {
            Some(c) => controller_color(c),
            None => {
                let i = self.others.iter().position(|l| *l == run.label).unwrap_or(0);
                OTHER_COLORS[i % OTHER_COLORS.len()]
            }
        }
    }
}

fn x_range(runs: &[&Run]) -> (f64, f64) {
    let t0 = runs.iter().filter_map(|r| r.rows.first()).map(|r| r.t_s).fold(f64::INFINITY, f64::min);
    // The last sample holds for one period: a 10 s run at 1 kHz ends at 9.999 s + 1 ms.
    let t1 = runs.iter().map(|r| r.end_s() + super::inputs::period_s(&r.rows)).fold(f64::NEG_INFINITY, f64::max);
    if t0.is_finite() && t1 > t0 { (t0, t1) } else { (t0.min(0.0), t0.max(0.0) + 1.0) }
}

/// One decimation bucket: its index, the (t, value) of its minimum and of its maximum.
type Bucket = (usize, (f64, f64), (f64, f64));

/// `value(row)` over the run, min/max-decimated into [`BUCKETS`] time buckets over
/// `x_range` (so an oscillation faster than a pixel still shows as its envelope).
/// Non-finite values are dropped.
pub fn decimate(rows: &[TraceRow], x_range: (f64, f64), value: impl Fn(&TraceRow) -> f64) -> Vec<(f64, f64)> {
    let (x0, x1) = x_range;
    let width = (x1 - x0) / BUCKETS as f64;
    let mut out = Vec::with_capacity(2 * BUCKETS + 2);
    let mut bucket: Option<Bucket> = None;
    let flush = |out: &mut Vec<(f64, f64)>, b: Option<Bucket>| {
        if let Some((_, lo, hi)) = b {
            let (first, second) = if lo.0 <= hi.0 { (lo, hi) } else { (hi, lo) };
            out.push(first);
            if second != first {
                out.push(second);
            }
        }
    };
    for r in rows {
        let y = value(r);
        if !y.is_finite() || !r.t_s.is_finite() {
            continue;
        }
        let k = if width > 0.0 { ((r.t_s - x0) / width).floor().max(0.0) as usize } else { 0 };
        let p = (r.t_s, y);
        match &mut bucket {
            Some((i, lo, hi)) if *i == k => {
                if y < lo.1 {
                    *lo = p;
                }
                if y > hi.1 {
                    *hi = p;
                }
            }
            _ => {
                flush(&mut out, bucket.take());
                bucket = Some((k, p, p));
            }
        }
    }
    flush(&mut out, bucket);
    out
}

/// The y-range of a panel: the extent of the series with `fits_range` (all series if
/// none has it), widened by [`Y_MARGIN`] on both sides.
pub fn fit_y_range(series: &[Series]) -> (f64, f64) {
    let extent = |only_fitting: bool| {
        series
            .iter()
            .filter(|s| s.fits_range || !only_fitting)
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| (lo.min(y), hi.max(y)))
    };
    let (mut lo, mut hi) = extent(true);
    if lo > hi {
        (lo, hi) = extent(false);
    }
    if lo > hi {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span <= f64::EPSILON * lo.abs().max(hi.abs()).max(1.0) {
        let pad = 0.1 * lo.abs().max(1e-3);
        return (lo - pad, hi + pad);
    }
    (lo - Y_MARGIN * span, hi + Y_MARGIN * span)
}

fn panel(title: String, y_label: &str, x_range: (f64, f64), series: Vec<Series>) -> Panel {
    let y_range = fit_y_range(&series);
    Panel { title, y_label: y_label.to_owned(), x_range, y_range, series }
}

fn series(label: &str, style: LineStyle, points: Vec<(f64, f64)>, fits_range: bool) -> Series {
    Series { label: label.to_owned(), style, points, fits_range }
}

fn who(run: &Run) -> String {
    if run.controller.is_some() { run.label.to_uppercase() } else { run.label.clone() }
}

fn fig3(showcase: &[(Level, &Run)], colors: &Colors) -> Figure {
    let runs: Vec<&Run> = showcase.iter().map(|s| s.1).collect();
    let xr = x_range(&runs);
    let mut panels = Vec::new();
    for (j, joint) in JOINTS.iter().enumerate() {
        for &(level, run) in showcase {
            let c = colors.of(run);
            let s = vec![
                series(
                    "τ_crt",
                    LineStyle::solid(GREY.lighter(0.3), 1),
                    decimate(&run.rows, xr, |r| r.tau_crt[j]),
                    true,
                ),
                series("τ_h", LineStyle::solid(BLACK, 2), decimate(&run.rows, xr, |r| r.tau_h[j]), true),
                series("T_o", LineStyle::dashed(c, 2), decimate(&run.rows, xr, |r| r.t_o[j]), true),
            ];
            panels.push(panel(format!("{joint}, {} ({})", level.describe(), who(run)), "torque [N·m]", xr, s));
        }
    }
    let mut legend = vec![
        LegendEntry { label: "τ_h: true patient torque".to_owned(), style: LineStyle::solid(BLACK, 2) },
        LegendEntry {
            label: "τ_crt = τ_htotald: required torque".to_owned(),
            style: LineStyle::solid(GREY.lighter(0.3), 1),
        },
    ];
    for run in distinct_by_label(&runs) {
        legend.push(LegendEntry {
            label: format!("T_o: HTMO estimate ({})", who(run)),
            style: LineStyle::dashed(colors.of(run), 2),
        });
    }
    Figure {
        file_name: "fig3_htmo.png".to_owned(),
        title: "HTMO estimate T_o vs true patient torque τ_h (upper: hip, lower: knee)".to_owned(),
        caption: format!(
            "Fig. 3 — HTMO estimate T_o against the true patient torque τ_h at {} ({} runs; upper row hip, lower row knee).",
            levels_text(showcase),
            names(&runs)
        ),
        size: (520 * showcase.len().max(2) as u32, 900),
        grid: (2, showcase.len()),
        legend,
        panels,
    }
}

fn fig4(showcase: &[(Level, &Run)], colors: &Colors) -> Figure {
    let runs: Vec<&Run> = showcase.iter().map(|s| s.1).collect();
    let xr = x_range(&runs);
    let mut panels = Vec::new();
    for &(level, run) in showcase {
        let c = colors.of(run);
        for (j, joint) in JOINTS.iter().enumerate() {
            let mut s = vec![
                series("q_ed", LineStyle::solid(GREY, 1), decimate(&run.rows, xr, |r| r.q_ed[j]), true),
                series("q_h", LineStyle::solid(c, 2), decimate(&run.rows, xr, |r| r.q_h[j]), true),
                series("q_d", LineStyle::dashed(BLACK, 2), decimate(&run.rows, xr, |r| r.q_d[j]), true),
            ];
            if let Some(g) = &run.gait {
                // Under the curves, so the fit q_d stays visible through the samples.
                s.insert(0, series("gait file", LineStyle::markers(SAMPLES, 2), gait_markers(g, j, xr), true));
            }
            panels.push(panel(format!("{joint}, {} ({})", level.describe(), who(run)), "angle [rad]", xr, s));
        }
    }
    let mut legend = vec![LegendEntry { label: "q_d: gait reference".to_owned(), style: LineStyle::dashed(BLACK, 2) }];
    for run in distinct_by_label(&runs) {
        legend.push(LegendEntry {
            label: format!("q_h: wearer ({})", who(run)),
            style: LineStyle::solid(colors.of(run), 2),
        });
    }
    legend.push(LegendEntry { label: "q_ed: exo target".to_owned(), style: LineStyle::solid(GREY, 1) });
    if let Some(g) = runs.iter().find_map(|r| r.gait.as_ref()) {
        let name = g.path.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        legend.push(LegendEntry {
            label: format!("{name}: the gait file's samples (q_d is their fit)"),
            style: LineStyle::markers(SAMPLES, 2),
        });
    }
    let samples_note = runs.iter().find_map(|r| r.gait.as_ref()).map_or_else(String::new, |g| {
        format!(" Dots: the samples of the gait file {}, which q_d fits.", g.path.display())
    });
    Figure {
        file_name: "fig4_wearer.png".to_owned(),
        title: "Wearer trajectory q_h vs reference q_d (left: hip, right: knee)".to_owned(),
        caption: format!(
            "Fig. 4 — wearer trajectory q_h against the gait reference q_d and the exo target q_ed at {} ({} runs; left hip, right knee).{samples_note}",
            levels_text(showcase),
            names(&runs)
        ),
        size: (1400, 60 + 330 * showcase.len() as u32),
        grid: (showcase.len(), 2),
        legend,
        panels,
    }
}

fn fig_controllers(number: usize, level: Level, runs: &[&Run], colors: &Colors) -> Figure {
    let xr = x_range(runs);
    let longest = runs.iter().map(|r| r.end_s()).fold(0.0, f64::max);
    let ended_early = |r: &Run| r.end_s() < EARLY_END_FRACTION * longest;
    let fits = |r: &Run| r.diverged_at_s().is_none() && !ended_early(r);
    let labels = unique_labels(runs);
    type Value = fn(&TraceRow, usize) -> f64;
    let rows: [(&str, &str, Value, Option<Value>); 5] = [
        ("exo trajectory q_e (solid) vs target q_ed (dashed)", "angle [rad]", |r, j| r.q_e[j], Some(|r, j| r.q_ed[j])),
        ("exo tracking error q_e − q_ed", "error [rad]", |r, j| r.q_e[j] - r.q_ed[j], None),
        (
            "interaction torque τ_Jh (solid) vs desired τ_Jhd (dashed)",
            "torque [N·m]",
            |r, j| r.tau_jh[j],
            Some(|r, j| r.tau_jhd[j]),
        ),
        ("interaction torque error τ_Jh − τ_Jhd", "torque error [N·m]", |r, j| r.tau_jh[j] - r.tau_jhd[j], None),
        (MOTOR_TORQUE_TITLE, "torque [N·m]", |r, j| r.tau_con[j], None),
    ];
    // Diverged runs first, so that the others are drawn over their clipped oscillation.
    let mut order: Vec<(&Run, &String)> = runs.iter().copied().zip(&labels).collect();
    order.sort_by_key(|(r, _)| fits(r));
    let mut panels = Vec::new();
    for (title, y_label, actual, target) in rows {
        for (j, joint) in JOINTS.iter().enumerate() {
            let mut order = order.clone();
            if title == MOTOR_TORQUE_TITLE {
                // Then the more chattering runs first (beneath); stable, unmeasured last.
                let chatter = |r: &Run| r.metrics.tau_con_step_rms.map_or(f64::NEG_INFINITY, |v| v[j]);
                order.sort_by(|a, b| fits(a.0).cmp(&fits(b.0)).then(chatter(b.0).total_cmp(&chatter(a.0))));
            }
            let mut s = Vec::new();
            if let Some(target) = target {
                for &(run, label) in &order {
                    let style = LineStyle::dashed(colors.of(run).lighter(0.25), 1);
                    s.push(series(label, style, decimate(&run.rows, xr, |r| target(r, j)), fits(run)));
                }
            }
            for &(run, label) in &order {
                // Diverged runs thin: their clipped oscillation would cover the others.
                let width = if target.is_some() && fits(run) { 2 } else { 1 };
                let style = LineStyle::solid(colors.of(run), width);
                s.push(series(label, style, decimate(&run.rows, xr, |r| actual(r, j)), fits(run)));
            }
            panels.push(panel(format!("{joint}: {title}"), y_label, xr, s));
        }
    }
    let mut legend: Vec<LegendEntry> = runs
        .iter()
        .zip(&labels)
        .map(|(run, label)| {
            let note = match run.diverged_at_s() {
                Some(t) => format!(" — diverged at {t:.3} s (clipped)"),
                None if ended_early(run) => format!(" — trace ends at {:.3} s (clipped)", run.end_s()),
                None => String::new(),
            };
            LegendEntry { label: format!("{label}{note}"), style: LineStyle::solid(colors.of(run), 2) }
        })
        .collect();
    legend.push(LegendEntry { label: "dashed: the run's own target".to_owned(), style: LineStyle::dashed(GREY, 1) });
    let names: Vec<String> = labels.iter().map(|l| l.to_uppercase()).collect();
    Figure {
        file_name: format!("fig{number}_controllers_{}.png", level.file_tag()),
        title: format!("Controller comparison at {} (left: hip, right: knee)", level.describe()),
        caption: format!(
            "Fig. {number} — {} at {}: exo trajectory and tracking error, interaction torque and its error, motor torque τ_con (left hip, right knee).",
            names.join(" / "),
            level.describe()
        ),
        size: (1400, 1860),
        grid: (5, 2),
        legend,
        panels,
    }
}

/// Labels of the runs of one figure, with `#2`, `#3` … appended to repeated ones.
fn unique_labels(runs: &[&Run]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in runs {
        let n = runs.iter().take(out.len()).filter(|o| o.label == r.label).count();
        out.push(if n == 0 { r.label.clone() } else { format!("{} #{}", r.label, n + 1) });
    }
    out
}

fn distinct_by_label<'a>(runs: &[&'a Run]) -> Vec<&'a Run> {
    let mut out: Vec<&Run> = Vec::new();
    for r in runs {
        if !out.iter().any(|o| o.label == r.label) {
            out.push(r);
        }
    }
    out
}

fn names(runs: &[&Run]) -> String {
    let v: Vec<String> = distinct_by_label(runs).into_iter().map(who).collect();
    v.join(" / ")
}

fn levels_text(showcase: &[(Level, &Run)]) -> String {
    let v: Vec<String> = showcase.iter().map(|(l, _)| l.describe()).collect();
    v.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(n: usize, f: impl Fn(f64) -> f64) -> Vec<TraceRow> {
        (0..n).map(|k| k as f64 * 1e-3).map(|t| TraceRow { t_s: t, q_e: [f(t), 0.0], ..Default::default() }).collect()
    }

    #[test]
    fn decimation_keeps_the_envelope_of_a_fast_oscillation() {
        // 100 Hz oscillation of amplitude 1 over 10 s: far faster than 900 buckets show.
        let r = rows(10_000, |t| (2.0 * std::f64::consts::PI * 100.0 * t).sin());
        let p = decimate(&r, (0.0, 10.0), |r| r.q_e[0]);
        assert!(p.len() <= 2 * BUCKETS + 2 && p.len() > BUCKETS, "{}", p.len());
        let extent = |v: &mut dyn Iterator<Item = f64>| v.fold((f64::MAX, f64::MIN), |(a, b), y| (a.min(y), b.max(y)));
        // Every bucket keeps its extremes: the sampled peaks (±sin 72°) survive.
        assert_eq!(extent(&mut p.iter().map(|q| q.1)), extent(&mut r.iter().map(|r| r.q_e[0])));
        let in_first_bucket = r.iter().take_while(|r| r.t_s < 10.0 / BUCKETS as f64).map(|r| r.q_e[0]);
        let first = extent(&mut in_first_bucket.into_iter());
        assert_eq!((p[0].1.min(p[1].1), p[0].1.max(p[1].1)), first);
        assert!(p.windows(2).all(|w| w[0].0 <= w[1].0), "time order kept");
    }

    #[test]
    fn decimation_drops_non_finite_values() {
        let r = rows(100, |t| if t > 0.05 { f64::NAN } else { t });
        let p = decimate(&r, (0.0, 0.1), |r| r.q_e[0]);
        assert!(!p.is_empty() && p.iter().all(|q| q.1.is_finite()));
    }

    #[test]
    fn a_diverged_series_does_not_widen_the_range() {
        let ok = series("apc", LineStyle::solid(BLACK, 1), vec![(0.0, 1.0), (1.0, 2.0)], true);
        let bad = series("lqr-paper", LineStyle::solid(BLACK, 1), vec![(0.0, 1.5), (0.9, 5e3)], false);
        let (lo, hi) = fit_y_range(&[ok.clone(), bad.clone()]);
        assert!((lo - 0.95).abs() < 1e-12 && (hi - 2.05).abs() < 1e-12, "{lo} {hi}");
        // Only diverged series: their own range is used.
        let (lo, hi) = fit_y_range(&[bad]);
        assert!(lo < 1.5 && hi > 5e3);
        // A flat series gets a non-empty range.
        let flat = series("f", LineStyle::solid(BLACK, 1), vec![(0.0, 0.0), (1.0, 0.0)], true);
        let (lo, hi) = fit_y_range(&[flat]);
        assert!(lo < 0.0 && hi > 0.0);
    }

    #[test]
    fn repeated_labels_are_numbered() {
        let run = |label: &str| Run {
            label: label.to_owned(),
            controller: None,
            patient: None,
            trace_path: None,
            rows: Vec::new(),
            metrics: Default::default(),
            from_metrics_file: false,
            gait: None,
        };
        let (a, b, c) = (run("apc"), run("lqr"), run("apc"));
        assert_eq!(unique_labels(&[&a, &b, &c]), ["apc", "lqr", "apc #2"]);
    }

    /// The file's samples repeat every cycle over the figure's range, starting at the
    /// first sample's time (t = 0 of the run); the duplicated end sample of a cycle
    /// sampled at both ends is drawn once.
    #[test]
    fn gait_samples_repeat_every_cycle() {
        use exo_shared::model::gait_file::GaitSamples;
        use exo_shared::params::GaitFormat;
        let samples = GaitSamples {
            time_s: vec![2.0, 2.5, 3.0],
            q_rad: [vec![1.0, 2.0, 1.0], vec![-0.1, -0.2, -0.1]],
            columns: ["h".into(), "k".into()],
            format: GaitFormat::Mot,
            in_degrees: true,
        };
        let g = crate::report::inputs::GaitOverlay { path: "g.mot".into(), samples, period_s: 1.0 };
        let p = gait_markers(&g, 1, (0.0, 2.2));
        assert_eq!(p, [(0.0, -0.1), (0.5, -0.2), (1.0, -0.1), (1.5, -0.2), (2.0, -0.1)]);
    }
}
