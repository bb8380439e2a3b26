//! A recorded gait as the reference q_d (MODEL.md [I-17], beyond the paper): an OpenSim
//! `.mot` / `.sto`, a C3D or a CSV file, mapped to this project's joint convention and
//! fitted by least squares with a periodic Fourier series — Eqs. (33)–(34) generalised to
//! `n` harmonics — so that q̇_d and q̈_d are analytic.
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | τ = t − t_0 | time since the file's first sample | s |
//! | ω = 2π / T | fundamental frequency of the cycle T | rad/s |
//! | c_0, a_i, b_i | offset and coefficients per joint | rad |
//!
//! q(τ) = c_0 + Σ_{i=1..n} (a_i sin iωτ + b_i cos iωτ)

/// The most harmonics a fit may use.
pub const MAX_HARMONICS: usize = 16;

/// A periodic Fourier series per joint [hip, knee], in radians, in this project's
/// convention (hip 90° = thigh hanging, knee flexion negative):
/// `q_j(τ) = c0[j] + Σ_{i=1..n} (a[j][i−1] sin iωτ + b[j][i−1] cos iωτ)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FourierSeries {
    /// ω, rad/s.
    pub omega: f64,
    /// Harmonics used, 1..=[`MAX_HARMONICS`]; entries beyond are 0.
    pub n: usize,
    /// c_0 per joint, rad.
    pub c0: [f64; 2],
    /// Sine coefficients per joint, rad.
    pub a: [[f64; MAX_HARMONICS]; 2],
    /// Cosine coefficients per joint, rad.
    pub b: [[f64; MAX_HARMONICS]; 2],
}

/// A gait file read and fitted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FittedGait {
    /// The fitted series (τ = 0 at the file's first sample).
    pub series: FourierSeries,
    /// RMS of (sample − fit) per joint [hip, knee], degrees.
    pub residual_deg: [f64; 2],
    /// Samples used.
    pub samples: usize,
    /// The cycle T, s.
    pub period_s: f64,
}

mod error;
mod formats;
#[cfg(test)]
mod tests;

pub use error::GaitFileError;

use crate::params::{GaitFileParams, GaitFormat, InDegrees};
use formats::{read_c3d, read_csv, read_opensim};
use nalgebra::DMatrix;
use std::path::Path;

/// The names a CSV time column may have (compared case-insensitively, in this order).
pub const CSV_TIME_COLUMNS: [&str; 3] = ["time", "time_s", "t"];

/// The relative tolerance on "period_s at most the span plus one sample step".
const PERIOD_TOLERANCE: f64 = 1e-6;

/// The largest condition number of the fit's design matrix accepted (a larger one means
/// the samples do not determine the harmonics, e.g. they cover too little of the cycle).
const MAX_CONDITION: f64 = 1e8;

impl FourierSeries {
    /// q(τ) per joint [hip, knee], rad, at τ (s since the file's first sample).
    pub fn value(&self, tau_s: f64) -> [f64; 2] {
        let mut q = self.c0;
        for i in 0..self.n.min(MAX_HARMONICS) {
            let (s, c) = ((i + 1) as f64 * self.omega * tau_s).sin_cos();
            for j in 0..2 {
                q[j] += self.a[j][i] * s + self.b[j][i] * c;
            }
        }
        q
    }
}

/// The samples of a gait file: time and the two joint angles, mapped to this project's
/// convention (hip 90° = thigh hanging, knee flexion negative), q = offset + sign × value.
#[derive(Debug, Clone, PartialEq)]
pub struct GaitSamples {
    /// Time of each sample, s: the file's time column (C3D: frame index / point rate,
    /// from 0).
    pub time_s: Vec<f64>,
    /// The mapped angles [hip, knee] per sample, rad.
    pub q_rad: [Vec<f64>; 2],
    /// The columns read [hip, knee] as the file names them (C3D: the point label and the
    /// component, e.g. `Subject:RHipAngles[0]`).
    pub columns: [String; 2],
    /// The format read (never [`GaitFormat::Auto`]).
    pub format: GaitFormat,
    /// Whether the file's angles were read as degrees (else radians).
    pub in_degrees: bool,
}

/// What a format reader hands over: time and the raw (unmapped) values of both columns.
struct Raw {
    time_s: Vec<f64>,
    value: [Vec<f64>; 2],
    columns: [String; 2],
    in_degrees: bool,
}

/// Reads a gait file (MODEL.md [I-17]): picks the time and the `hip_column` /
/// `knee_column` columns (C3D: points and `hip_component` / `knee_component`), converts to
/// radians and maps to this project's convention, q = offset + sign × value.
///
/// `path` is the file to read (`p.path` is not used: the scenario resolves it). The
/// format is `p.format`, or from the extension (`.mot`, `.sto`, `.c3d`, `.csv`, any case).
///
/// - `.mot` / `.sto`: any header up to a line `endheader` (`inDegrees=yes|no` in it gives
///   the unit for `in_degrees = "auto"`), a row of column names (tab-separated, or
///   whitespace-separated if it has no tab), whitespace-separated rows; the time column is
///   `time` (any case).
/// - CSV: lines starting with `#` and blank lines are skipped; the first other line names
///   the columns, comma-separated (surrounding quotes and spaces stripped); the time column
///   is the first of [`CSV_TIME_COLUMNS`] found (any case), in seconds; `in_degrees` must
///   be set.
/// - C3D: points by label (trimmed; `Subject:NAME` matches `NAME`); time = frame index /
///   point rate from 0; degrees for `in_degrees = "auto"` unless `POINT:ANGLE_UNITS`
///   says radians; an invalid point (negative residual) is an error.
///
/// Columns are matched exactly, else case-insensitively if only one column matches. The
/// time must increase strictly and every value read must be finite.
pub fn read(path: &Path, p: &GaitFileParams) -> Result<GaitSamples, GaitFileError> {
    check_mapping(p)?;
    let format = resolve_format(path, p.format)?;
    if format == GaitFormat::C3d {
        check_component("hip_component", p.hip_component)?;
        check_component("knee_component", p.knee_component)?;
    }
    let io = |e: std::io::Error| GaitFileError::Io { path: path.display().to_string(), reason: e.to_string() };
    let raw = match format {
        GaitFormat::C3d => read_c3d(&std::fs::read(path).map_err(io)?, p)?,
        text_format => {
            let text = std::fs::read_to_string(path).map_err(io)?;
            let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
            if text_format == GaitFormat::Csv { read_csv(text, p)? } else { read_opensim(text, p)? }
        }
    };
    let map =
        |value: &[f64], offset_deg: f64, sign: f64| -> Vec<f64> {
            value
                .iter()
                .map(|&v| {
                    if raw.in_degrees {
                        (offset_deg + sign * v).to_radians()
                    } else {
                        offset_deg.to_radians() + sign * v
                    }
                })
                .collect()
        };
    let q_rad = [
        map(&raw.value[0], p.hip_map_offset_deg, p.hip_map_sign),
        map(&raw.value[1], p.knee_map_offset_deg, p.knee_map_sign),
    ];
    Ok(GaitSamples { time_s: raw.time_s, q_rad, columns: raw.columns, format, in_degrees: raw.in_degrees })
}

/// Fits the periodic Fourier series of MODEL.md [I-17] to the samples by linear least
/// squares, per joint: q_j(τ) = c_0 + Σ_{i=1..n} (a_i sin iωτ + b_i cos iωτ) with
/// n = `p.harmonics`, ω = 2π/T, T = `p.period_s` or (absent) the span from the first to
/// the last sample, τ = t − t_first. Solved by SVD of the design matrix (off the hot path).
///
/// Refuses: `harmonics` outside 1..=[`MAX_HARMONICS`]; fewer than 2·n + 2 samples; a
/// non-positive `period_s`, or one longer than the span plus one mean sample step (a
/// cycle sampled without its closing sample is fine); samples that do not determine the
/// series; a fit whose RMS residual exceeds `max_fit_residual_deg` on either joint (the
/// error names the column and both numbers). The residual is reported per joint, degrees.
pub fn fit(s: &GaitSamples, p: &GaitFileParams) -> Result<FittedGait, GaitFileError> {
    if !(1..=MAX_HARMONICS as u32).contains(&p.harmonics) {
        return Err(setting("harmonics", p.harmonics, format!("must be 1 to {MAX_HARMONICS}")));
    }
    if !(p.max_fit_residual_deg.is_finite() && p.max_fit_residual_deg > 0.0) {
        return Err(setting("max_fit_residual_deg", p.max_fit_residual_deg, "must be a positive number of degrees"));
    }
    let m = s.time_s.len();
    if s.q_rad.iter().any(|q| q.len() != m) {
        return Err(GaitFileError::Row {
            line: 0,
            reason: format!(
                "the samples have {m} times but {} hip and {} knee angles",
                s.q_rad[0].len(),
                s.q_rad[1].len()
            ),
        });
    }
    check_finite("time", &s.time_s, |k| format!("sample {k}"))?;
    for j in 0..2 {
        check_finite(&s.columns[j], &s.q_rad[j], |k| format!("sample {k}"))?;
    }
    check_increasing(&s.time_s, |k| format!("sample {k}"))?;
    let n = p.harmonics as usize;
    let needed = 2 * n + 2;
    if m < needed {
        return Err(GaitFileError::TooFewSamples { samples: m, harmonics: p.harmonics, needed });
    }
    let (first_s, last_s) = (s.time_s[0], s.time_s[m - 1]);
    let span_s = last_s - first_s;
    let period_s = match p.period_s {
        None => span_s,
        Some(t) => {
            if !(t.is_finite() && t > 0.0) {
                return Err(setting("period_s", t, "must be a positive number of seconds (one gait cycle)"));
            }
            let max_s = span_s + span_s / (m - 1) as f64;
            if t > max_s * (1.0 + PERIOD_TOLERANCE) {
                return Err(GaitFileError::PeriodTooLong { period_s: t, span_s, first_s, last_s, max_s });
            }
            t
        }
    };
    let omega = std::f64::consts::TAU / period_s;
    let cols = 2 * n + 1;
    let mut a = DMatrix::<f64>::zeros(m, cols);
    for (r, &t) in s.time_s.iter().enumerate() {
        let tau = t - first_s;
        a[(r, 0)] = 1.0;
        for i in 1..=n {
            let (si, ci) = (i as f64 * omega * tau).sin_cos();
            a[(r, 2 * i - 1)] = si;
            a[(r, 2 * i)] = ci;
        }
    }
    let b = DMatrix::<f64>::from_fn(m, 2, |r, j| s.q_rad[j][r]);
    let svd = a.clone().svd(true, true);
    let (smax, smin) = (svd.singular_values.max(), svd.singular_values.min());
    let condition = if smin > 0.0 { smax / smin } else { f64::INFINITY };
    if condition.is_nan() || condition > MAX_CONDITION {
        return Err(GaitFileError::IllConditioned { harmonics: p.harmonics, period_s, condition });
    }
    let x = svd.solve(&b, 0.0).map_err(|e| GaitFileError::IllConditioned {
        harmonics: p.harmonics,
        period_s,
        condition: if e.is_empty() { condition } else { f64::INFINITY },
    })?;
    let residual = b - &a * &x;
    let mut series =
        FourierSeries { omega, n, c0: [0.0; 2], a: [[0.0; MAX_HARMONICS]; 2], b: [[0.0; MAX_HARMONICS]; 2] };
    let mut residual_deg = [0.0; 2];
    for j in 0..2 {
        series.c0[j] = x[(0, j)];
        for i in 1..=n {
            series.a[j][i - 1] = x[(2 * i - 1, j)];
            series.b[j][i - 1] = x[(2 * i, j)];
        }
        residual_deg[j] = (residual.column(j).norm_squared() / m as f64).sqrt().to_degrees();
    }
    for (j, joint) in ["hip", "knee"].into_iter().enumerate() {
        if residual_deg[j].is_nan() || residual_deg[j] > p.max_fit_residual_deg {
            return Err(GaitFileError::ResidualTooLarge {
                joint: joint.to_owned(),
                column: s.columns[j].clone(),
                residual_deg: residual_deg[j],
                max_deg: p.max_fit_residual_deg,
            });
        }
    }
    Ok(FittedGait { series, residual_deg, samples: m, period_s })
}

/// [`read`] then [`fit`] (MODEL.md [I-17]): the samples (for figures) and the fitted series.
pub fn load(path: &Path, p: &GaitFileParams) -> Result<(GaitSamples, FittedGait), GaitFileError> {
    let samples = read(path, p)?;
    let fitted = fit(&samples, p)?;
    Ok((samples, fitted))
}

fn setting(key: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> GaitFileError {
    GaitFileError::Setting { key: key.to_owned(), value: value.to_string(), reason: reason.into() }
}

fn check_mapping(p: &GaitFileParams) -> Result<(), GaitFileError> {
    for (key, sign) in [("hip_map_sign", p.hip_map_sign), ("knee_map_sign", p.knee_map_sign)] {
        if sign != 1.0 && sign != -1.0 {
            return Err(setting(key, sign, "must be 1 or -1"));
        }
    }
    for (key, offset) in [("hip_map_offset_deg", p.hip_map_offset_deg), ("knee_map_offset_deg", p.knee_map_offset_deg)]
    {
        if !offset.is_finite() {
            return Err(setting(key, offset, "must be a finite number of degrees"));
        }
    }
    Ok(())
}

fn check_component(key: &str, component: u8) -> Result<(), GaitFileError> {
    if component > 2 {
        return Err(setting(key, component, "must be 0, 1 or 2 (the point's x, y or z component)"));
    }
    Ok(())
}

/// The format to read: `format`, or from the extension for `auto`.
fn resolve_format(path: &Path, format: GaitFormat) -> Result<GaitFormat, GaitFileError> {
    if format != GaitFormat::Auto {
        return Ok(format);
    }
    let extension = path.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_default();
    match extension.to_ascii_lowercase().as_str() {
        "mot" => Ok(GaitFormat::Mot),
        "sto" => Ok(GaitFormat::Sto),
        "c3d" => Ok(GaitFormat::C3d),
        "csv" => Ok(GaitFormat::Csv),
        _ => Err(GaitFileError::UnknownFormat { extension }),
    }
}

fn check_finite(column: &str, values: &[f64], at: impl Fn(usize) -> String) -> Result<(), GaitFileError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(k) => Err(GaitFileError::NonFinite { column: column.to_owned(), at: at(k), value: values[k].to_string() }),
        None => Ok(()),
    }
}

fn check_increasing(time_s: &[f64], at: impl Fn(usize) -> String) -> Result<(), GaitFileError> {
    for k in 1..time_s.len() {
        if time_s[k].is_nan() || time_s[k] <= time_s[k - 1] {
            return Err(GaitFileError::NotMonotonic { at: at(k), t_s: time_s[k], previous_s: time_s[k - 1] });
        }
    }
    Ok(())
}
