//! The look every figure of the project shares: `exo-monitor report`'s figures, the
//! `exo-sim sweep` figures and the benchmark's `latency_cdf.png` take their text sizes,
//! text and line colours and palette from here, and draw their text with
//! [`super::render::draw_texts`] (so a change of look lands once).

use plotters::style::RGBColor;

/// A colour, 8-bit sRGB.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// `0xRRGGBB` as a colour.
    pub const fn hex(rgb: u32) -> Self {
        Self((rgb >> 16) as u8, (rgb >> 8) as u8, rgb as u8)
    }

    /// This colour mixed with white: 0 → itself, 1 → white.
    pub fn lighter(self, amount: f64) -> Self {
        let mix = |c: u8| (f64::from(c) + (255.0 - f64::from(c)) * amount.clamp(0.0, 1.0)).round() as u8;
        Self(mix(self.0), mix(self.1), mix(self.2))
    }

    /// The colour as plotters takes it.
    pub const fn plotters(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }

    /// The colour as [`super::render::TextJob`] and RGB buffers take it.
    pub const fn bytes(self) -> [u8; 3] {
        [self.0, self.1, self.2]
    }
}

/// A figure's title.
pub const TITLE_PX: f32 = 24.0;
/// A panel's title.
pub const PANEL_TITLE_PX: f32 = 16.0;
/// A legend entry.
pub const LEGEND_PX: f32 = 16.0;
/// An axis' description (`t [s]`, the quantity and its unit).
pub const AXIS_PX: f32 = 15.0;
/// Tick labels, and notes in the margins.
pub const TICK_PX: f32 = 14.0;

/// Background of every figure.
pub const BACKGROUND: Rgb = Rgb(255, 255, 255);
/// Titles, legend text, axis descriptions, the axis frame and tick marks.
pub const TEXT: Rgb = Rgb(0, 0, 0);
/// Tick labels.
pub const TICK_TEXT: Rgb = Rgb(40, 40, 40);
/// Notes and secondary labels (a clipped axis, the names of the sweep's label rows).
pub const NOTE: Rgb = Rgb(120, 120, 120);
/// Grid lines.
pub const GRID: Rgb = Rgb(228, 228, 228);

/// The palette (matplotlib's "tab10", in its order): lines without a colour of their
/// own take `PALETTE[i % PALETTE.len()]`, and the controllers' colours
/// ([`super::figures::controller_color`]) are picked from it.
pub const PALETTE: [Rgb; 10] = {
    const HEX: [u32; 10] =
        [0x1f77b4, 0xff7f0e, 0x2ca02c, 0xd62728, 0x9467bd, 0x8c564b, 0xe377c2, 0x7f7f7f, 0xbcbd22, 0x17becf];
    let mut out = [Rgb(0, 0, 0); 10];
    let mut i = 0;
    while i < HEX.len() {
        out[i] = Rgb::hex(HEX[i]);
        i += 1;
    }
    out
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_palette_is_tab10_and_its_colours_differ() {
        assert_eq!(PALETTE[0], Rgb(31, 119, 180));
        assert_eq!(PALETTE[1], Rgb(255, 127, 14));
        assert_eq!(PALETTE[9], Rgb(23, 190, 207));
        for (i, a) in PALETTE.iter().enumerate() {
            assert!(PALETTE[i + 1..].iter().all(|b| b != a), "{a:?} twice");
            assert_ne!(*a, BACKGROUND);
        }
        assert_eq!(Rgb::hex(0x102030).bytes(), [0x10, 0x20, 0x30]);
        assert_eq!(Rgb(255, 0, 10).lighter(0.5), Rgb(255, 128, 133));
    }
}
