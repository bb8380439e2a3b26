//! `latency_cdf.png`: the latency distributions of the key configurations and floors.
//!
//! x: latency in µs, log scale; y: the percentile on a "nines" scale (−log10(1 − p):
//! 50 % at 0.3, 90 % at 1, 99 % at 2, 99.9 % at 3 …), so the tail — where the
//! configurations differ — gets the room; a line ends at its max (placed at
//! 1 − 1/count). Sizes, colours and palette are `exo-monitor report`'s
//! ([`exo_monitor::report::style`]). plotters draws the lines into an RGB buffer; the text
//! and the PNG are the report's last step ([`render::finish`]: the project's one font
//! code, [`exo_monitor::font`], DejaVu Sans read at run time, Debian
//! `fonts-dejavu-core`); without the font the figure has no text and the report says so.

use exo_monitor::font;
use exo_monitor::report::render::{self, HAlign, TextJob, VAlign};
use exo_monitor::report::style::{AXIS_PX, BACKGROUND, GRID, LEGEND_PX, PALETTE, TEXT, TICK_PX, TICK_TEXT, TITLE_PX};
use plotters::prelude::*;
use std::path::Path;

/// The font the figure's text uses (the monitor's default font).
pub const FONT: &str = font::DEFAULT_FONT;

/// One line of the figure.
#[derive(Debug, Clone)]
pub struct Line {
    /// Legend text.
    pub label: String,
    /// (percentile level %, latency ns), ascending.
    pub points: Vec<(f64, u64)>,
    /// Values recorded (places the max).
    pub count: u64,
    /// Dashed (floors).
    pub dashed: bool,
}

const W: u32 = 1400;
const H: u32 = 860;
const LEFT: i32 = 90;
const RIGHT: i32 = 430;
const TOP: i32 = 60;
const BOTTOM: i32 = 70;

/// −log10(1 − p/100), with the max at 1 − 1/count.
fn nines(level: f64, count: u64) -> f64 {
    let q = if level >= 100.0 { 1.0 - 1.0 / count.max(2) as f64 } else { level / 100.0 };
    -(1.0 - q).max(1e-9).log10()
}

/// Draws the figure and writes it as a PNG. Returns whether text could be drawn.
pub fn write(path: &Path, title: &str, lines: &[Line]) -> Result<bool, String> {
    let mut rgb = BACKGROUND.bytes().repeat((W * H) as usize);
    let lines: Vec<&Line> = lines.iter().filter(|l| l.points.iter().any(|p| p.1 > 0)).collect();
    let xs: Vec<f64> = lines.iter().flat_map(|l| l.points.iter().map(|p| p.1.max(1) as f64 / 1000.0)).collect();
    let x_lo = 10f64.powf(xs.iter().copied().fold(f64::INFINITY, f64::min).max(0.01).log10().floor());
    let x_hi = 10f64.powf(xs.iter().copied().fold(0.1, f64::max).log10().ceil()).max(x_lo * 10.0);
    let y_hi = lines.iter().map(|l| nines(100.0, l.count)).fold(3.0, f64::max).ceil().min(7.0);
    let mut texts = Vec::new();
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (W, H)).into_drawing_area();
        let err = |e: &dyn std::fmt::Debug| format!("drawing {}: {e:?}", path.display());
        let plot_area = root.margin(TOP as u32, BOTTOM as u32, LEFT as u32, RIGHT as u32);
        let mut chart = ChartBuilder::on(&plot_area)
            .build_cartesian_2d((x_lo..x_hi).log_scale(), 0.0..y_hi)
            .map_err(|e| err(&e))?;
        let grid = GRID.plotters();
        // Decades on x, nines on y.
        let mut x = x_lo;
        while x <= x_hi * 1.0001 {
            chart.draw_series(LineSeries::new([(x, 0.0), (x, y_hi)], grid.stroke_width(1))).map_err(|e| err(&e))?;
            let (px, py) = chart.backend_coord(&(x, 0.0));
            let label = if x < 1.0 { format!("{x}") } else { format!("{x:.0}") };
            texts.push(TextJob::new(label, (px, py + 8), TICK_PX, (HAlign::Center, VAlign::Top), TICK_TEXT));
            x *= 10.0;
        }
        let levels = [
            (0.0, "0 %"),
            (50.0, "50 %"),
            (90.0, "90 %"),
            (99.0, "99 %"),
            (99.9, "99.9 %"),
            (99.99, "99.99 %"),
            (99.999, "99.999 %"),
            (99.9999, "99.9999 %"),
        ];
        for (lvl, label) in levels {
            let y = nines(lvl, 0);
            if y > y_hi {
                break;
            }
            chart.draw_series(LineSeries::new([(x_lo, y), (x_hi, y)], grid.stroke_width(1))).map_err(|e| err(&e))?;
            let (px, py) = chart.backend_coord(&(x_lo, y));
            texts.push(TextJob::new(label, (px - 8, py), TICK_PX, (HAlign::Right, VAlign::Middle), TICK_TEXT));
        }
        // Frame.
        let (x0, y0) = chart.backend_coord(&(x_lo, y_hi));
        let (x1, y1) = chart.backend_coord(&(x_hi, 0.0));
        root.draw(&Rectangle::new([(x0, y0), (x1, y1)], TEXT.plotters().stroke_width(1))).map_err(|e| err(&e))?;
        for (i, l) in lines.iter().enumerate() {
            // The palette's ten colours, then black (never a colour twice).
            let color = PALETTE.get(i).copied().unwrap_or(TEXT).plotters();
            let pts: Vec<(f64, f64)> = l
                .points
                .iter()
                .map(|&(lvl, ns)| ((ns.max(1) as f64 / 1000.0).clamp(x_lo, x_hi), nines(lvl, l.count)))
                .collect();
            if l.dashed {
                for w in pts.windows(2) {
                    let (a, b) = (chart.backend_coord(&w[0]), chart.backend_coord(&w[1]));
                    let len = (((b.0 - a.0).pow(2) + (b.1 - a.1).pow(2)) as f64).sqrt();
                    let n = (len / 8.0).ceil().max(1.0) as i32;
                    for k in (0..n).step_by(2) {
                        let t0 = f64::from(k) / f64::from(n);
                        let t1 = (f64::from(k + 1) / f64::from(n)).min(1.0);
                        let at =
                            |t: f64| (a.0 + ((b.0 - a.0) as f64 * t) as i32, a.1 + ((b.1 - a.1) as f64 * t) as i32);
                        root.draw(&PathElement::new(vec![at(t0), at(t1)], color.stroke_width(3)))
                            .map_err(|e| err(&e))?;
                    }
                }
            } else {
                chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(3))).map_err(|e| err(&e))?;
            }
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled()))).map_err(|e| err(&e))?;
            // Legend.
            let ly = TOP + 30 + i as i32 * 30;
            let lx = W as i32 - RIGHT + 30;
            let sample: &[(i32, i32)] = if l.dashed { &[(0, 16), (24, 40)] } else { &[(0, 40)] };
            for &(a, b) in sample {
                root.draw(&PathElement::new(vec![(lx + a, ly), (lx + b, ly)], color.stroke_width(3)))
                    .map_err(|e| err(&e))?;
            }
            texts.push(TextJob::new(l.label.clone(), (lx + 50, ly), LEGEND_PX, (HAlign::Left, VAlign::Middle), TEXT));
        }
        let centre = LEFT + (W as i32 - LEFT - RIGHT) / 2;
        texts.push(TextJob::new(title, (centre, 28), TITLE_PX, (HAlign::Center, VAlign::Middle), TEXT));
        let x_label = "latency [µs], log scale";
        texts.push(TextJob::new(x_label, (centre, H as i32 - 22), AXIS_PX, (HAlign::Center, VAlign::Middle), TEXT));
        texts.push(TextJob::new("percentile", (12, TOP - 18), AXIS_PX, (HAlign::Left, VAlign::Middle), TEXT));
        root.present().map_err(|e| err(&e))?;
    }
    let font = font::load(None).ok();
    let png =
        render::finish(&mut rgb, (W, H), &texts, font.as_ref()).map_err(|e| format!("{}: {e}", path.display()))?;
    std::fs::write(path, png).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(font.is_some())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nines_spread_the_tail() {
        assert!((nines(90.0, 0) - 1.0).abs() < 1e-9);
        assert!((nines(99.9, 0) - 3.0).abs() < 1e-9);
        assert!((nines(100.0, 1000) - 3.0).abs() < 1e-9);
    }

    #[test]
    fn a_figure_is_written() {
        let dir = std::env::temp_dir().join(format!("exo-bench-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("cdf.png");
        let lines = vec![
            Line {
                label: "a".into(),
                points: vec![(50.0, 5_000), (99.0, 20_000), (100.0, 300_000)],
                count: 10_000,
                dashed: false,
            },
            Line {
                label: "b".into(),
                points: vec![(0.0, 900), (50.0, 3_000), (100.0, 9_000)],
                count: 100,
                dashed: true,
            },
        ];
        let with_text = write(&p, "test", &lines).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
        let mut rgb = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut rgb).unwrap();
        assert_eq!((info.width, info.height), (W, H));
        // The lines in the palette's first two colours; the title (centred over the
        // plot, 28 px from the top) dark when the font is there.
        for c in &PALETTE[..2] {
            assert!(rgb.chunks(3).any(|p| p == c.bytes()), "no pixel of {c:?}");
        }
        let title_band = &rgb[(20 * W * 3) as usize..(36 * W * 3) as usize];
        assert_eq!(title_band.chunks(3).any(|p| p.iter().all(|&v| v < 128)), with_text);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
