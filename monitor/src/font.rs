//! The one font the figures use, loaded at run time, and its rasteriser.
//!
//! plotters' own text support either links fontconfig and freetype (feature `ttf`, which
//! needs their `-dev` packages to build) or, with `ab_glyph`, places glyphs with a
//! truncated per-glyph baseline (a decimal point sits a pixel or two above the digits at
//! tick-label sizes). So plotters draws no text here: the report rasterises every text
//! itself with `ab_glyph` (pure Rust) from a TrueType file read at run time —
//! [`DEFAULT_FONT`] (Debian package `fonts-dejavu-core`) or the file given with `--font`.

use ab_glyph::{Font as _, FontVec, PxScale, ScaleFont, point};
use std::path::{Path, PathBuf};

/// The font used when no `--font` is given (Debian package `fonts-dejavu-core`).
pub const DEFAULT_FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// The Debian package that ships [`DEFAULT_FONT`].
pub const DEFAULT_FONT_PACKAGE: &str = "fonts-dejavu-core";

/// The font could not be loaded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FontError {
    /// The default font file cannot be read.
    #[error(
        "cannot read the font {path}: {reason}; install the Debian package {DEFAULT_FONT_PACKAGE} \
         (apt-get install {DEFAULT_FONT_PACKAGE}) or pass --font FILE.ttf"
    )]
    DefaultMissing {
        /// The file.
        path: PathBuf,
        /// Why it could not be read.
        reason: String,
    },
    /// The file given with `--font` cannot be read.
    #[error("cannot read the font given with --font, {path}: {reason}")]
    GivenMissing {
        /// The file.
        path: PathBuf,
        /// Why it could not be read.
        reason: String,
    },
    /// The file is not a TrueType/OpenType font.
    #[error("{path} is not a TrueType/OpenType font file")]
    Invalid {
        /// The file.
        path: PathBuf,
    },
}

/// A loaded font.
pub struct Font {
    face: FontVec,
    path: PathBuf,
}

impl std::fmt::Debug for Font {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Font").field("path", &self.path).finish_non_exhaustive()
    }
}

/// Loads `path`, or [`DEFAULT_FONT`] when `None`.
pub fn load(path: Option<&Path>) -> Result<Font, FontError> {
    let file = path.unwrap_or(Path::new(DEFAULT_FONT)).to_owned();
    let bytes = match std::fs::read(&file) {
        Ok(b) => b,
        Err(e) if path.is_none() => return Err(FontError::DefaultMissing { path: file, reason: e.to_string() }),
        Err(e) => return Err(FontError::GivenMissing { path: file, reason: e.to_string() }),
    };
    let face = FontVec::try_from_vec(bytes).map_err(|_| FontError::Invalid { path: file.clone() })?;
    Ok(Font { face, path: file })
}

impl Font {
    /// The file it was read from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Width and line height (ascent − descent) of `text` at `px` pixels per em-height, px.
    pub fn measure(&self, text: &str, px: f32) -> (f32, f32) {
        let f = self.face.as_scaled(PxScale::from(px));
        let mut width = 0.0;
        let mut prev = None;
        for c in text.chars() {
            let id = f.glyph_id(c);
            if let Some(p) = prev {
                width += f.kern(p, id);
            }
            width += f.h_advance(id);
            prev = Some(id);
        }
        (width, f.ascent() - f.descent())
    }

    /// Rasterises `text` on one line whose box has its top-left corner at (0, 0) and
    /// its baseline at y = ascent; calls `pixel(x, y, coverage)` for every covered pixel.
    pub fn rasterize(&self, text: &str, px: f32, mut pixel: impl FnMut(i32, i32, f32)) {
        let f = self.face.as_scaled(PxScale::from(px));
        let baseline = f.ascent();
        let mut caret = 0.0;
        let mut prev = None;
        for c in text.chars() {
            let id = f.glyph_id(c);
            if let Some(p) = prev {
                caret += f.kern(p, id);
            }
            let glyph = id.with_scale_and_position(px, point(caret, baseline));
            caret += f.h_advance(id);
            prev = Some(id);
            if let Some(outline) = self.face.outline_glyph(glyph) {
                let b = outline.px_bounds();
                let (x0, y0) = (b.min.x as i32, b.min.y as i32);
                outline.draw(|x, y, cov| pixel(x0 + x as i32, y0 + y as i32, cov));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_default_font_names_the_file_and_the_package() {
        let e = FontError::DefaultMissing { path: PathBuf::from(DEFAULT_FONT), reason: "No such file".to_owned() };
        let msg = e.to_string();
        assert!(msg.contains(DEFAULT_FONT) && msg.contains("fonts-dejavu-core"), "{msg}");
        let e = load(Some(Path::new("/nonexistent/font.ttf"))).unwrap_err();
        assert!(matches!(e, FontError::GivenMissing { .. }) && e.to_string().contains("/nonexistent/font.ttf"));
    }

    #[test]
    fn a_file_that_is_no_font_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.ttf");
        std::fs::write(&p, b"not a font").unwrap();
        assert_eq!(load(Some(&p)).unwrap_err(), FontError::Invalid { path: p });
    }

    #[test]
    fn digits_and_the_decimal_point_share_the_baseline() {
        let Ok(font) = load(None) else { return }; // needs fonts-dejavu-core; the report tests say so
        let bottom = |s: &str| {
            let mut max_y = i32::MIN;
            font.rasterize(s, 13.0, |_, y, c| {
                if c > 0.2 {
                    max_y = max_y.max(y);
                }
            });
            max_y
        };
        assert_eq!(bottom("."), bottom("1"));
        let (w, h) = font.measure("1.0", 13.0);
        assert!(w > 10.0 && h > 12.0, "{w} {h}");
    }
}
