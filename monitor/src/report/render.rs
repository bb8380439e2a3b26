//! Draws a [`Figure`] with plotters' bitmap backend into an RGB buffer and encodes it as
//! PNG in memory (so the caller can write the file atomically).
//!
//! Its text and PNG step ([`TextJob`], [`finish`]) is that of every figure of the
//! project: the sweep's and the benchmark's figures draw their shapes with plotters, then
//! hand their buffer and texts to [`finish`].

use super::figures::{Figure, Panel};
use super::style::{
    AXIS_PX, BACKGROUND, GRID, LEGEND_PX, NOTE, PANEL_TITLE_PX, Rgb, TEXT, TICK_PX, TICK_TEXT, TITLE_PX,
};
use crate::font::Font;
use plotters::coord::Shift;
use plotters::prelude::*;

const LEGEND_ROW_PX: i32 = 24;
const LEGEND_SAMPLE_PX: i32 = 36;

/// The figure as PNG bytes.
pub fn png(fig: &Figure, font: &Font) -> Result<Vec<u8>, String> {
    let (w, h) = fig.size;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    let texts = draw(fig, font, &mut rgb).map_err(|e| format!("drawing: {e}"))?;
    finish(&mut rgb, fig.size, &texts, Some(font)).map_err(|e| format!("encoding PNG: {e}"))
}

/// The last step of every figure of the project, after plotters has drawn its shapes
/// into `rgb` (RGB8, `w × h`): rasterises `texts` into it with `font` (none without a
/// font: the figure then has no text) and encodes it as PNG.
pub fn finish(
    rgb: &mut [u8],
    (w, h): (u32, u32),
    texts: &[TextJob],
    font: Option<&Font>,
) -> Result<Vec<u8>, png::EncodingError> {
    if let Some(font) = font {
        for t in texts {
            draw_text(font, rgb, (w, h), t);
        }
    }
    encode_png(rgb, w, h)
}

/// RGB8 pixels → PNG.
pub fn encode_png(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Balanced);
    let mut writer = enc.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(out)
}

/// Horizontal anchor of a text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HAlign {
    /// `at` is the left end of the line.
    Left,
    /// `at` is the middle of the line.
    Center,
    /// `at` is the right end of the line.
    Right,
}

/// Vertical anchor of a text (of its line box, ascent to descent).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VAlign {
    /// `at` is the top of the line box.
    Top,
    /// `at` is the middle of the line box.
    Middle,
}

/// A text to rasterise after plotters has drawn the shapes (plotters draws no text: see
/// [`crate::font`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TextJob {
    /// The text, one line.
    pub text: String,
    /// The anchor point, px from the figure's top-left corner.
    pub at: (i32, i32),
    /// Size, px per em-height ([`super::style`]'s `*_PX`).
    pub px: f32,
    /// Which point of the line box `at` is.
    pub align: (HAlign, VAlign),
    /// Colour.
    pub color: Rgb,
    /// Rotated 90° counter-clockwise, centred on `at` (a y-axis description); `align`
    /// is then not used.
    pub vertical: bool,
}

impl TextJob {
    /// A horizontal text.
    pub fn new(text: impl Into<String>, at: (i32, i32), px: f32, align: (HAlign, VAlign), color: Rgb) -> Self {
        Self { text: text.into(), at, px, align, color, vertical: false }
    }
}

/// Draws `job` into the RGB8 buffer `rgb` of `w × h` pixels, blending its colour by the
/// glyphs' coverage; pixels outside the buffer are skipped.
pub fn draw_text(font: &Font, rgb: &mut [u8], (w, h): (u32, u32), job: &TextJob) {
    let (tw, th) = font.measure(&job.text, job.px);
    let mut put = |x: i32, y: i32, cov: f32| {
        if x < 0 || y < 0 || x >= w as i32 || y >= h as i32 {
            return;
        }
        let i = (y as usize * w as usize + x as usize) * 3;
        let Some(px) = rgb.get_mut(i..i + 3) else { return };
        let a = cov.clamp(0.0, 1.0);
        for (dst, c) in px.iter_mut().zip(job.color.bytes()) {
            *dst = (f32::from(*dst) + (f32::from(c) - f32::from(*dst)) * a).round() as u8;
        }
    };
    let (x, y) = (job.at.0 as f32, job.at.1 as f32);
    if job.vertical {
        // Local (gx, gy) of the horizontal line box tw × th → rotated box th × tw.
        let (ox, oy) = ((x - th / 2.0).round() as i32, (y + tw / 2.0).round() as i32);
        font.rasterize(&job.text, job.px, |gx, gy, cov| put(ox + gy, oy - gx, cov));
        return;
    }
    let ox = match job.align.0 {
        HAlign::Left => x,
        HAlign::Center => x - tw / 2.0,
        HAlign::Right => x - tw,
    };
    let oy = match job.align.1 {
        VAlign::Top => y,
        VAlign::Middle => y - th / 2.0,
    };
    let (ox, oy) = (ox.round() as i32, oy.round() as i32);
    font.rasterize(&job.text, job.px, |gx, gy, cov| put(ox + gx, oy + gy, cov));
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type DrawResult<T> = Result<T, DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>>;

/// Draws every line with plotters and returns the texts still to rasterise.
fn draw(fig: &Figure, font: &Font, rgb: &mut [u8]) -> DrawResult<Vec<TextJob>> {
    let mut texts = Vec::new();
    let root = BitMapBackend::with_buffer(rgb, fig.size).into_drawing_area();
    root.fill(&BACKGROUND.plotters())?;
    texts.push(TextJob::new(fig.title.clone(), (20, 12), TITLE_PX, (HAlign::Left, VAlign::Top), TEXT));
    let layout = legend_layout(font, fig);
    let legend_rows = layout.last().map_or(0, |e| e.1 + 1);
    let legend_top = 12 + TITLE_PX as i32 + 14;
    for (e, &(x, row)) in fig.legend.iter().zip(&layout) {
        let y = legend_top + row * LEGEND_ROW_PX + LEGEND_ROW_PX / 2;
        if e.style.markers {
            for x_dot in [x + 6, x + 18, x + 30] {
                root.draw(&Circle::new((x_dot, y), e.style.width.max(1) as i32, e.style.color.plotters().filled()))?;
            }
        }
        let segments: &[(i32, i32)] = match (e.style.markers, e.style.dashed) {
            (true, _) => &[],
            (false, true) => &[(0, 8), (14, 22), (28, 36)],
            (false, false) => &[(0, 36)],
        };
        for &(a, b) in segments {
            for dy in 0..e.style.width.max(1) as i32 {
                root.draw(&PathElement::new(vec![(x + a, y + dy), (x + b, y + dy)], e.style.color.plotters()))?;
            }
        }
        texts.push(TextJob::new(
            e.label.clone(),
            (x + LEGEND_SAMPLE_PX + 8, y),
            LEGEND_PX,
            (HAlign::Left, VAlign::Middle),
            TEXT,
        ));
    }
    let header = legend_top + legend_rows * LEGEND_ROW_PX + 6;
    let (_, body) = root.split_vertically(header);
    for (cell, panel) in body.split_evenly(fig.grid).iter().zip(&fig.panels) {
        draw_panel(&root, cell, panel, &mut texts)?;
    }
    root.present()?;
    Ok(texts)
}

/// Where each legend entry goes: (x, row), wrapping at the figure width.
fn legend_layout(font: &Font, fig: &Figure) -> Vec<(i32, i32)> {
    let width = fig.size.0 as i32;
    let (mut x, mut row) = (20, 0);
    let mut out = Vec::new();
    for e in &fig.legend {
        let item = LEGEND_SAMPLE_PX + 8 + font.measure(&e.label, LEGEND_PX).0.ceil() as i32 + 30;
        if x + item > width - 10 && x > 20 {
            x = 20;
            row += 1;
        }
        out.push((x, row));
        x += item;
    }
    out
}

fn draw_panel(root: &Area<'_>, cell: &Area<'_>, panel: &Panel, texts: &mut Vec<TextJob>) -> DrawResult<()> {
    let (x0, x1) = panel.x_range;
    let (y0, y1) = panel.y_range;
    let chart = ChartBuilder::on(cell)
        .margin_top(PANEL_TITLE_PX as u32 + 10)
        .margin_left(6)
        .margin_right(18)
        .margin_bottom(4)
        .x_label_area_size(44)
        .y_label_area_size(82)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let (xs, ys) = chart.plotting_area().get_pixel_range();
    let (left, right, top, bottom) = (xs.start, xs.end - 1, ys.start, ys.end - 1);
    let at = |x: f64, y: f64| chart.backend_coord(&(x, y));
    let line = |a: (i32, i32), b: (i32, i32), c: Rgb| root.draw(&PathElement::new(vec![a, b], c.plotters()));

    // Grid, ticks and tick labels (our own 1-2-5 ticks, so labels and lines agree).
    let xt = ticks(x0, x1, 10);
    let yt = ticks(y0, y1, 7);
    for &v in &xt.values {
        let (px, _) = at(v, y0);
        line((px, top), (px, bottom), GRID)?;
        line((px, bottom), (px, bottom + 5), TEXT)?;
        let label = tick_label(v, xt.decimals);
        texts.push(TextJob::new(label, (px, bottom + 8), TICK_PX, (HAlign::Center, VAlign::Top), TICK_TEXT));
    }
    for &v in &yt.values {
        let (_, py) = at(x0, v);
        line((left, py), (right, py), GRID)?;
        line((left - 5, py), (left, py), TEXT)?;
        let label = tick_label(v, yt.decimals);
        texts.push(TextJob::new(label, (left - 8, py), TICK_PX, (HAlign::Right, VAlign::Middle), TICK_TEXT));
    }

    // Thick lines are drawn as 1 px lines shifted by whole pixels: plotters strokes a
    // wide polyline as a polygon with mitred joins, and the sharp turns of a decimated
    // oscillation then throw spikes far outside the axes.
    let (pw, ph) = chart.plotting_area().dim_in_pixel();
    let px = ((x1 - x0) / f64::from(pw.max(1)), (y1 - y0) / f64::from(ph.max(1)));
    let mut chart = chart;
    for s in &panel.series {
        let thin = s.style.color.plotters().stroke_width(1);
        let w = s.style.width.max(1) as i32;
        if s.style.markers {
            let inside = s.points.iter().filter(|&&(_, y)| y >= y0 && y <= y1);
            chart.draw_series(inside.map(|&p| Circle::new(p, w, s.style.color.plotters().filled())))?;
            continue;
        }
        for seg in clip(&s.points, (y0, y1)) {
            for (dx, dy) in (0..w).flat_map(|i| (0..w).map(move |j| (i, j))) {
                let shifted = seg.iter().map(move |&(x, y)| (x + f64::from(dx) * px.0, y - f64::from(dy) * px.1));
                if s.style.dashed {
                    chart.draw_series(DashedLineSeries::new(shifted, 7, 5, thin))?;
                } else {
                    chart.draw_series(LineSeries::new(shifted, thin))?;
                }
            }
        }
    }
    root.draw(&Rectangle::new([(left, top), (right, bottom)], TEXT.plotters().stroke_width(1)))?;

    let centre_x = (left + right) / 2;
    texts.push(TextJob::new(
        panel.title.clone(),
        (centre_x, top - PANEL_TITLE_PX as i32 - 6),
        PANEL_TITLE_PX,
        (HAlign::Center, VAlign::Top),
        TEXT,
    ));
    texts.push(TextJob::new("t [s]", (centre_x, bottom + 26), AXIS_PX, (HAlign::Center, VAlign::Top), TEXT));
    texts.push(TextJob {
        vertical: true,
        ..TextJob::new(
            panel.y_label.clone(),
            (left - 70, (top + bottom) / 2),
            AXIS_PX,
            (HAlign::Center, VAlign::Middle),
            TEXT,
        )
    });
    if panel.clipped() {
        // Below the axes, right of "t [s]": inside them it would cover a curve.
        let note = "y clipped: see legend";
        texts.push(TextJob::new(note, (right, bottom + 26), TICK_PX, (HAlign::Right, VAlign::Top), NOTE));
    }
    Ok(())
}

/// Axis ticks: the multiples of a 1-2-5 step inside a range, and the decimals they need.
#[derive(Debug, Clone, PartialEq)]
struct Ticks {
    values: Vec<f64>,
    decimals: usize,
}

/// About `target` ticks over [lo, hi] at a step of 1, 2 or 5 × 10^k.
fn ticks(lo: f64, hi: f64, target: usize) -> Ticks {
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return Ticks { values: vec![lo], decimals: 2 };
    }
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let count = |step: f64| ((hi / step).floor() - (lo / step).ceil()) as i64 + 1;
    // The step whose tick count is nearest the target (the larger step on a tie).
    let step = [10.0, 5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * mag)
        .min_by_key(|&s| (count(s) - target as i64).abs())
        .unwrap_or(mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let values = (first..=last).map(|k| k as f64 * step).collect();
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    Ticks { values, decimals }
}

/// A tick label with `decimals` decimals, never `-0`.
fn tick_label(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') { s[1..].to_owned() } else { s }
}

/// Splits a polyline into the pieces inside `lo ≤ y ≤ hi`, cutting each segment that
/// crosses a bound at the crossing (so a clipped curve ends on the axis frame instead of
/// being squashed along it).
pub fn clip(points: &[(f64, f64)], (lo, hi): (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let inside = |y: f64| (lo..=hi).contains(&y);
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for (k, &p) in points.iter().enumerate() {
        if k == 0 {
            if inside(p.1) {
                cur.push(p);
            }
            continue;
        }
        let a = points[k - 1];
        // The segment a → p restricted to the band: parameters where it is inside.
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        let dy = p.1 - a.1;
        if dy == 0.0 {
            if !inside(a.1) {
                (t0, t1) = (1.0, 0.0);
            }
        } else {
            let (ta, tb) = ((lo - a.1) / dy, (hi - a.1) / dy);
            let (enter, leave) = if ta < tb { (ta, tb) } else { (tb, ta) };
            t0 = t0.max(enter);
            t1 = t1.min(leave);
        }
        if t0 > t1 {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            continue;
        }
        let at = |t: f64| (a.0 + t * (p.0 - a.0), (a.1 + t * dy).clamp(lo, hi));
        if t0 > 0.0 || cur.is_empty() {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            cur.push(at(t0));
        }
        if t1 < 1.0 {
            cur.push(at(t1));
            out.push(std::mem::take(&mut cur));
        } else {
            cur.push(p);
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out.retain(|s| !s.is_empty());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_cuts_at_the_bounds() {
        let p = [(0.0, 0.0), (1.0, 0.5), (2.0, 2.0), (3.0, 0.5), (4.0, 0.2)];
        let s = clip(&p, (0.0, 1.0));
        let near = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12;
        assert_eq!(s.len(), 2, "{s:?}");
        assert_eq!(s[0].len(), 3);
        assert!(near(s[0][1], (1.0, 0.5)) && near(s[0][2], (4.0 / 3.0, 1.0)), "{s:?}");
        assert!(near(s[1][0], (8.0 / 3.0, 1.0)), "{s:?}");
        assert_eq!(*s[1].last().unwrap(), (4.0, 0.2));
        // A diverging tail ends on the bound.
        let s = clip(&[(0.0, 0.5), (1.0, 1e9)], (0.0, 1.0));
        assert_eq!(s.len(), 1);
        assert_eq!(s[0][1].1, 1.0);
        // Entirely outside: nothing.
        assert!(clip(&[(0.0, 5.0), (1.0, 6.0)], (0.0, 1.0)).is_empty());
        // Crossing the whole band in one segment.
        let s = clip(&[(0.0, -1.0), (1.0, 2.0)], (0.0, 1.0));
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].len(), 2);
    }

    #[test]
    fn ticks_step_by_one_two_five() {
        let t = ticks(0.0, 10.0, 10);
        assert_eq!((t.values.len(), t.decimals), (11, 0));
        assert_eq!(tick_label(t.values[10], t.decimals), "10");
        let t = ticks(-0.0042, 0.0017, 7);
        assert_eq!(t.decimals, 3);
        assert_eq!(
            t.values.iter().map(|&v| tick_label(v, t.decimals)).collect::<Vec<_>>(),
            ["-0.004", "-0.003", "-0.002", "-0.001", "0.000", "0.001"]
        );
        let t = ticks(1.39, 2.45, 7);
        assert_eq!(
            t.values.iter().map(|&v| tick_label(v, t.decimals)).collect::<Vec<_>>(),
            ["1.4", "1.6", "1.8", "2.0", "2.2", "2.4"]
        );
        assert_eq!(tick_label(-0.0001, 2), "0.00");
        assert_eq!(ticks(1.0, 1.0, 5).values, [1.0]);
        // 1.46 / 7 = 0.21: a step of 0.2 (7 ticks) rather than 0.5 (3 ticks).
        assert_eq!(ticks(-1.49, -0.03, 7).values.len(), 7);
    }

    /// The pixels of a `w`-wide RGB8 buffer darker than mid-grey.
    fn inked(rgb: &[u8], w: u32) -> Vec<(i32, i32)> {
        let w = w as usize;
        (0..rgb.len() / 3).filter(|i| rgb[i * 3] < 128).map(|i| ((i % w) as i32, (i / w) as i32)).collect()
    }

    #[test]
    fn text_drawn_into_a_buffer_darkens_it_inside_its_box_only() {
        let Ok(font) = crate::font::load(None) else { return }; // needs fonts-dejavu-core; the report tests say so
        let (w, h) = (60u32, 30u32);
        let mut rgb = vec![255u8; (w * h * 3) as usize];
        // Partly off the left edge: the pixels there are skipped, not wrapped.
        let job = TextJob::new("H1", (-4, 5), 16.0, (HAlign::Left, VAlign::Top), Rgb(0, 0, 0));
        draw_text(&font, &mut rgb, (w, h), &job);
        let (tw, th) = font.measure("H1", 16.0);
        let ink = inked(&rgb, w);
        assert!(!ink.is_empty());
        assert!(ink.iter().all(|&(x, y)| (x as f32) < tw && y >= 5 && (y as f32) < 5.0 + th + 1.0), "{ink:?}");
    }

    #[test]
    fn the_anchor_is_the_named_point_of_the_line_box() {
        let Ok(font) = crate::font::load(None) else { return }; // needs fonts-dejavu-core
        let (w, h) = (200u32, 100u32);
        let (tw, th) = font.measure("Hx", TICK_PX);
        let bounds = |align| {
            let mut rgb = vec![255u8; (w * h * 3) as usize];
            draw_text(&font, &mut rgb, (w, h), &TextJob::new("Hx", (100, 50), TICK_PX, align, TEXT));
            let ink = inked(&rgb, w);
            let x = (ink.iter().map(|p| p.0).min().unwrap(), ink.iter().map(|p| p.0).max().unwrap());
            let y = (ink.iter().map(|p| p.1).min().unwrap(), ink.iter().map(|p| p.1).max().unwrap());
            (x, y)
        };
        // Right: the ink ends at the anchor; left: it starts there (within a pixel of
        // side bearing); middle: the line box straddles the anchor's y.
        let ((x0, x1), (y0, y1)) = bounds((HAlign::Right, VAlign::Middle));
        assert!(x1 < 100 && x0 as f32 >= 100.0 - tw - 1.0, "{x0} {x1}");
        assert!(y0 as f32 >= 50.0 - th / 2.0 - 1.0 && y1 as f32 <= 50.0 + th / 2.0 + 1.0 && y0 < 50, "{y0} {y1}");
        let ((x0, _), (y0, _)) = bounds((HAlign::Left, VAlign::Top));
        assert!((100..=102).contains(&x0) && y0 >= 50, "{x0} {y0}");
        let ((x0, x1), _) = bounds((HAlign::Center, VAlign::Top));
        assert!(x0 < 100 && x1 > 100 && (x0 + x1 - 200).abs() <= 2, "{x0} {x1}");
    }

    #[test]
    fn finish_draws_the_texts_only_with_a_font() {
        let (w, h) = (80u32, 40u32);
        let texts = [TextJob::new("Hip", (4, 4), TITLE_PX, (HAlign::Left, VAlign::Top), TEXT)];
        let decode = |bytes: Vec<u8>| {
            let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
            let mut buf = vec![0; reader.output_buffer_size().unwrap()];
            let info = reader.next_frame(&mut buf).unwrap();
            assert_eq!((info.width, info.height), (w, h));
            buf.truncate(info.buffer_size());
            buf
        };
        let blank = vec![255u8; (w * h * 3) as usize];
        assert_eq!(decode(finish(&mut blank.clone(), (w, h), &texts, None).unwrap()), blank);
        let Ok(font) = crate::font::load(None) else { return }; // needs fonts-dejavu-core
        let drawn = decode(finish(&mut blank.clone(), (w, h), &texts, Some(&font)).unwrap());
        assert!(inked(&drawn, w).len() > 20);
    }

    #[test]
    fn encoded_png_decodes_to_the_same_pixels() {
        let rgb: Vec<u8> = (0..4 * 3 * 3).map(|i| (i * 7) as u8).collect();
        let bytes = encode_png(&rgb, 4, 3).unwrap();
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (4, 3));
        assert_eq!(&buf[..info.buffer_size()], &rgb[..]);
    }
}
