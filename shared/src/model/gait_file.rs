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

use crate::params::{GaitFileParams, GaitFormat, InDegrees};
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

/// Why a gait file could not be read or fitted. Every message names what is wrong (the
/// setting, column, line or frame, the value); the file's path is named by the caller
/// (`ScenarioError::Reference`) except for [`GaitFileError::Io`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GaitFileError {
    /// The file could not be opened or read.
    #[error("cannot read the gait file {path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// The OS's reason.
        reason: String,
    },
    /// `format = "auto"` and the extension is none of the known ones.
    #[error(
        "cannot tell the gait file's format from its extension {extension:?}: the known ones are .mot, .sto, .c3d \
         and .csv (any case); rename the file or set reference.file.format = \"mot\" | \"sto\" | \"c3d\" | \"csv\""
    )]
    UnknownFormat {
        /// The extension found (empty if none).
        extension: String,
    },
    /// A setting of `[reference.file]` is out of its range.
    #[error("reference.file.{key} = {value}: {reason}")]
    Setting {
        /// The key, e.g. `harmonics`.
        key: String,
        /// Its value.
        value: String,
        /// What it must be.
        reason: String,
    },
    /// `in_degrees = "auto"` and the file does not say its unit.
    #[error("{reason}; set reference.file.in_degrees = true (degrees) or false (radians)")]
    UnknownUnit {
        /// Why the unit cannot be told.
        reason: String,
    },
    /// The file's header is malformed (no `endheader`, no column names, a bad `inDegrees=`).
    #[error("malformed header: {reason}")]
    Header {
        /// What is wrong, with the line.
        reason: String,
    },
    /// A data row is malformed (wrong number of values, a value that is no number).
    #[error("malformed row at line {line}: {reason}")]
    Row {
        /// The line in the file, from 1.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A column asked for is not in the file.
    #[error("no column {column:?} (reference.file.{key}); columns found: {}", found.join(", "))]
    MissingColumn {
        /// The setting, `hip_column` or `knee_column`.
        key: String,
        /// The column asked for.
        column: String,
        /// The columns the file has.
        found: Vec<String>,
    },
    /// The file has no time column.
    #[error("no time column (looked for {expected}); columns found: {}", found.join(", "))]
    MissingTime {
        /// The names looked for.
        expected: String,
        /// The columns the file has.
        found: Vec<String>,
    },
    /// More than one column or point matches the name asked for.
    #[error("{name:?} (reference.file.{key}) is ambiguous: it matches {}; give the full name", matches.join(", "))]
    Ambiguous {
        /// The setting.
        key: String,
        /// The name asked for.
        name: String,
        /// The columns or point labels it matches.
        matches: Vec<String>,
    },
    /// The time column does not increase strictly.
    #[error("the time does not increase at {at}: t = {t_s} s after t = {previous_s} s")]
    NotMonotonic {
        /// Where: `line N`, `frame N` or `sample N`.
        at: String,
        /// The time there, s.
        t_s: f64,
        /// The time of the sample before, s.
        previous_s: f64,
    },
    /// A time or angle is NaN, infinite or (C3D) an invalid point.
    #[error("{column:?} at {at} has no finite value ({value}); remove or fill the gap")]
    NonFinite {
        /// The column (or point label).
        column: String,
        /// Where: `line N`, `frame N (t = … s)` or `sample N`.
        at: String,
        /// What was found.
        value: String,
    },
    /// Too few samples for the harmonics.
    #[error(
        "too few samples for {harmonics} harmonics: the file has {samples}, the fit needs at least {needed} \
         (2 × harmonics + 2); use a longer file or fewer reference.file.harmonics"
    )]
    TooFewSamples {
        /// Samples in the file.
        samples: usize,
        /// Harmonics asked for.
        harmonics: u32,
        /// Samples needed.
        needed: usize,
    },
    /// `period_s` is longer than the samples cover.
    #[error(
        "reference.file.period_s = {period_s} s is longer than the file covers: its samples span {span_s} s \
         (t = {first_s} s … {last_s} s), and the period may exceed that by one sample step at most ({max_s} s)"
    )]
    PeriodTooLong {
        /// The period asked for, s.
        period_s: f64,
        /// last − first sample time, s.
        span_s: f64,
        /// The first sample's time, s.
        first_s: f64,
        /// The last sample's time, s.
        last_s: f64,
        /// The longest period accepted, s.
        max_s: f64,
    },
    /// The samples do not determine the series (e.g. the same few phases repeated).
    #[error(
        "the samples do not determine {harmonics} harmonics of a {period_s} s cycle (condition number {condition:.3e}); \
         use fewer reference.file.harmonics or check period_s"
    )]
    IllConditioned {
        /// Harmonics asked for.
        harmonics: u32,
        /// The period, s.
        period_s: f64,
        /// The design matrix's condition number.
        condition: f64,
    },
    /// The fit's RMS residual exceeds `max_fit_residual_deg`.
    #[error(
        "the {joint} column {column:?} is not fitted well enough: RMS residual {residual_deg:.4}° > \
         reference.file.max_fit_residual_deg = {max_deg}°; raise harmonics, check period_s (one gait cycle), or \
         raise the limit"
    )]
    ResidualTooLarge {
        /// `hip` or `knee`.
        joint: String,
        /// The column.
        column: String,
        /// The RMS residual, degrees.
        residual_deg: f64,
        /// The limit, degrees.
        max_deg: f64,
    },
    /// The file is not a C3D file the reader understands.
    #[error("not a readable C3D file: {reason}")]
    C3d {
        /// The reader's reason.
        reason: String,
    },
    /// A C3D point asked for is not in the file.
    #[error(
        "no C3D point {point:?} (reference.file.{key}; a label \"<subject>:{point}\" matches too); point labels \
         found: {}",
        found.join(", ")
    )]
    MissingPoint {
        /// The setting, `hip_column` or `knee_column`.
        key: String,
        /// The point asked for.
        point: String,
        /// The point labels the file has.
        found: Vec<String>,
    },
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

/// The index of the column `wanted` (setting `key`): exact, else the only
/// case-insensitive match.
fn find_column(names: &[String], wanted: &str, key: &str) -> Result<usize, GaitFileError> {
    let wanted = wanted.trim();
    if let Some(i) = names.iter().position(|n| n == wanted) {
        return Ok(i);
    }
    let matches: Vec<usize> = (0..names.len()).filter(|&i| names[i].eq_ignore_ascii_case(wanted)).collect();
    match matches.as_slice() {
        [i] => Ok(*i),
        [] => {
            Err(GaitFileError::MissingColumn { key: key.to_owned(), column: wanted.to_owned(), found: names.to_vec() })
        }
        _ => Err(GaitFileError::Ambiguous {
            key: key.to_owned(),
            name: wanted.to_owned(),
            matches: matches.iter().map(|&i| names[i].clone()).collect(),
        }),
    }
}

/// The index of the time column: the first of `candidates` present (any case).
fn find_time(names: &[String], candidates: &[&str]) -> Result<usize, GaitFileError> {
    candidates.iter().find_map(|c| names.iter().position(|n| n.eq_ignore_ascii_case(c))).ok_or_else(|| {
        GaitFileError::MissingTime {
            expected: candidates.iter().map(|c| format!("{c:?}")).collect::<Vec<_>>().join(" or "),
            found: names.to_vec(),
        }
    })
}

/// The unit for a text format: `in_degrees` if set, else the header's (if any), else
/// an error with `why`.
fn text_unit(p: &GaitFileParams, header: Option<bool>, why: &str) -> Result<bool, GaitFileError> {
    match (p.in_degrees, header) {
        (InDegrees::Set(d), _) => Ok(d),
        (InDegrees::Auto, Some(d)) => Ok(d),
        (InDegrees::Auto, None) => Err(GaitFileError::UnknownUnit { reason: why.to_owned() }),
    }
}

/// Column names and data rows (line number from 1, fields) of a text table.
struct Table<'a> {
    names: Vec<String>,
    rows: Vec<(usize, Vec<&'a str>)>,
}

impl Table<'_> {
    /// The time and both columns, checked (field counts, numbers, finite, increasing).
    fn extract(&self, time_names: &[&str], p: &GaitFileParams, in_degrees: bool) -> Result<Raw, GaitFileError> {
        let it = find_time(&self.names, time_names)?;
        let ic = [
            find_column(&self.names, &p.hip_column, "hip_column")?,
            find_column(&self.names, &p.knee_column, "knee_column")?,
        ];
        let mut time_s = Vec::with_capacity(self.rows.len());
        let mut value = [Vec::with_capacity(self.rows.len()), Vec::with_capacity(self.rows.len())];
        for (line, fields) in &self.rows {
            if fields.len() != self.names.len() {
                return Err(GaitFileError::Row {
                    line: *line,
                    reason: format!("{} values, but the header names {} columns", fields.len(), self.names.len()),
                });
            }
            let number = |i: usize| -> Result<f64, GaitFileError> {
                let v: f64 = fields[i].parse().map_err(|_| GaitFileError::Row {
                    line: *line,
                    reason: format!("column {:?}: {:?} is not a number", self.names[i], fields[i]),
                })?;
                if !v.is_finite() {
                    return Err(GaitFileError::NonFinite {
                        column: self.names[i].clone(),
                        at: format!("line {line}"),
                        value: fields[i].to_owned(),
                    });
                }
                Ok(v)
            };
            time_s.push(number(it)?);
            value[0].push(number(ic[0])?);
            value[1].push(number(ic[1])?);
        }
        check_increasing(&time_s, |k| format!("line {}", self.rows[k].0))?;
        Ok(Raw { time_s, value, columns: [self.names[ic[0]].clone(), self.names[ic[1]].clone()], in_degrees })
    }
}

/// OpenSim `.mot` / `.sto`: header up to `endheader`, column names, whitespace rows.
fn read_opensim(text: &str, p: &GaitFileParams) -> Result<Raw, GaitFileError> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim()));
    let mut header_degrees = None;
    let mut ended = false;
    for (line, l) in lines.by_ref() {
        if l.eq_ignore_ascii_case("endheader") {
            ended = true;
            break;
        }
        if let Some((key, value)) = l.split_once('=')
            && key.trim().eq_ignore_ascii_case("inDegrees")
        {
            header_degrees = Some(match value.trim().to_ascii_lowercase().as_str() {
                "yes" | "true" => true,
                "no" | "false" => false,
                other => {
                    return Err(GaitFileError::Header {
                        reason: format!("line {line}: inDegrees={other:?}, expected yes or no"),
                    });
                }
            });
        }
    }
    if !ended {
        return Err(GaitFileError::Header {
            reason: "no line `endheader`: an OpenSim .mot / .sto file has a header ending with a line `endheader`, \
                     then a row of column names and the data rows"
                .to_owned(),
        });
    }
    let mut lines = lines.filter(|(_, l)| !l.is_empty());
    let Some((_, names)) = lines.next() else {
        return Err(GaitFileError::Header { reason: "no row of column names after `endheader`".to_owned() });
    };
    let names: Vec<String> = if names.contains('\t') {
        names.split('\t').map(str::trim).filter(|n| !n.is_empty()).map(str::to_owned).collect()
    } else {
        names.split_whitespace().map(str::to_owned).collect()
    };
    let rows = lines.map(|(line, l)| (line, l.split_whitespace().collect())).collect();
    let in_degrees = text_unit(
        p,
        header_degrees,
        "in_degrees = \"auto\", but the file's header has no inDegrees=yes|no line to tell degrees from radians",
    )?;
    Table { names, rows }.extract(&["time"], p, in_degrees)
}

/// CSV: `#` comments and blank lines skipped, one header row, comma-separated values.
fn read_csv(text: &str, p: &GaitFileParams) -> Result<Raw, GaitFileError> {
    let in_degrees = text_unit(
        p,
        None,
        "a CSV file does not say whether its angles are degrees or radians (in_degrees = \"auto\")",
    )?;
    let mut lines =
        text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((_, header)) = lines.next() else {
        return Err(GaitFileError::Header { reason: "the CSV file has no header row (column names)".to_owned() });
    };
    let names: Vec<String> = split_csv(header).into_iter().map(str::to_owned).collect();
    let rows = lines.map(|(line, l)| (line, split_csv(l))).collect();
    Table { names, rows }.extract(&CSV_TIME_COLUMNS, p, in_degrees)
}

/// The fields of a CSV line, trimmed of spaces and surrounding quotes.
fn split_csv(line: &str) -> Vec<&str> {
    line.split(',').map(|f| f.trim().trim_matches('"').trim()).collect()
}

/// A C3D label without padding.
fn clean_label(label: &str) -> String {
    label.trim_matches(|c: char| c.is_whitespace() || c == '\0').to_owned()
}

/// The index of the point `wanted` among `labels`: exact, else `<prefix>:wanted`, each
/// first as spelt then in any case; more than one prefixed match is ambiguous.
fn find_point(labels: &[String], wanted: &str, key: &str) -> Result<usize, GaitFileError> {
    let wanted = wanted.trim();
    let suffix = |l: &String, ci: bool| {
        l.rsplit_once(':').is_some_and(|(_, name)| if ci { name.eq_ignore_ascii_case(wanted) } else { name == wanted })
    };
    type Rule<'r> = &'r dyn Fn(&String) -> bool;
    let rules: [Rule; 4] =
        [&|l| l == wanted, &|l| l.eq_ignore_ascii_case(wanted), &|l| suffix(l, false), &|l| suffix(l, true)];
    for rule in rules {
        let matches: Vec<usize> = (0..labels.len()).filter(|&i| rule(&labels[i])).collect();
        match matches.as_slice() {
            [] => {}
            [i] => return Ok(*i),
            _ => {
                return Err(GaitFileError::Ambiguous {
                    key: key.to_owned(),
                    name: wanted.to_owned(),
                    matches: matches.iter().map(|&i| labels[i].clone()).collect(),
                });
            }
        }
    }
    Err(GaitFileError::MissingPoint { key: key.to_owned(), point: wanted.to_owned(), found: labels.to_vec() })
}

/// C3D through `c3dio`: two points' components, time from the point rate.
fn read_c3d(bytes: &[u8], p: &GaitFileParams) -> Result<Raw, GaitFileError> {
    // The C3D header: parameter block number (≥ 2) and the key byte 0x50.
    if bytes.len() < 512 || bytes[0] < 2 || bytes[1] != 0x50 {
        return Err(GaitFileError::C3d {
            reason: "no C3D header (the first two bytes are not a parameter block number and 0x50)".to_owned(),
        });
    }
    // c3dio indexes the file's blocks as its header says; a damaged file must be an error,
    // not a panic of the caller.
    let c3d = std::panic::catch_unwind(|| c3dio::C3d::from_bytes(bytes).map_err(|e| format!("{e:?}")))
        .map_err(|_| GaitFileError::C3d { reason: "the reader failed on a damaged file".to_owned() })?
        .map_err(|reason| GaitFileError::C3d { reason })?;
    let points = &c3d.points;
    let mut labels: Vec<String> = points.labels.iter().map(|l| clean_label(l)).collect();
    // More than 255 points continue in POINT:LABELS2, LABELS3, …
    for k in 2.. {
        let Some(more) = c3d.parameters.get("POINT", &format!("LABELS{k}")) else { break };
        let more: Vec<String> = more.try_into().unwrap_or_default();
        labels.extend(more.iter().map(|l| clean_label(l)));
    }
    labels.truncate(points.cols());
    let ip = [find_point(&labels, &p.hip_column, "hip_column")?, find_point(&labels, &p.knee_column, "knee_column")?];
    let comp = [p.hip_component as usize, p.knee_component as usize];
    let rate_hz = f64::from(points.frame_rate);
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(GaitFileError::C3d { reason: format!("the point frame rate {rate_hz} Hz is not positive") });
    }
    let angle_units: Option<String> = c3d.parameters.get("POINT", "ANGLE_UNITS").and_then(|u| u.try_into().ok());
    let in_degrees = match p.in_degrees {
        InDegrees::Set(d) => d,
        InDegrees::Auto => !angle_units.is_some_and(|u| u.trim().to_ascii_lowercase().starts_with("rad")),
    };
    let columns = [0, 1].map(|j| format!("{}[{}]", labels[ip[j]], comp[j]));
    let frames = points.rows();
    let first_frame = usize::from(points.first_frame);
    let time_s: Vec<f64> = (0..frames).map(|k| k as f64 / rate_hz).collect();
    let mut value = [Vec::with_capacity(frames), Vec::with_capacity(frames)];
    for k in 0..frames {
        for j in 0..2 {
            let at = || format!("frame {} (t = {:.4} s)", first_frame + k, time_s[k]);
            let point =
                points.get(k, ip[j]).ok_or_else(|| GaitFileError::C3d { reason: format!("no data at {}", at()) })?;
            let v = f64::from(point.point[comp[j]]);
            if point.residual < 0.0 {
                return Err(GaitFileError::NonFinite {
                    column: columns[j].clone(),
                    at: at(),
                    value: format!("an invalid point, residual {}", point.residual),
                });
            }
            if !v.is_finite() {
                return Err(GaitFileError::NonFinite { column: columns[j].clone(), at: at(), value: v.to_string() });
            }
            value[j].push(v);
        }
    }
    Ok(Raw { time_s, value, columns, in_degrees })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};
    use std::f64::consts::TAU;
    use std::fs;
    use std::path::PathBuf;

    /// A unique folder per test, removed afterwards.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(test: &str) -> Self {
            let dir = std::env::temp_dir().join(format!("exo-gait-file-{}-{test}", std::process::id()));
            let _ = fs::remove_dir_all(&dir);
            fs::create_dir_all(&dir).unwrap();
            Self(dir)
        }

        fn write(&self, name: &str, text: &str) -> PathBuf {
            let path = self.0.join(name);
            fs::write(&path, text).unwrap();
            path
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = fs::remove_dir_all(&self.0);
        }
    }

    /// A known angle in the file's own convention, degrees: c0 + Σ_{i=1..3} (a sin iωτ + b cos iωτ).
    #[derive(Clone, Copy)]
    struct Wave {
        c0: f64,
        a: [f64; 3],
        b: [f64; 3],
    }

    impl Wave {
        fn at(&self, omega: f64, tau: f64) -> f64 {
            let mut v = self.c0;
            for i in 0..3 {
                let x = (i + 1) as f64 * omega * tau;
                v += self.a[i] * x.sin() + self.b[i] * x.cos();
            }
            v
        }
    }

    /// OpenSim's hip flexion and (gait2392) knee angle, negative in flexion, degrees.
    const HIP: Wave = Wave { c0: 20.0, a: [25.0, 0.0, 2.0], b: [-6.0, 5.0, 0.0] };
    const KNEE: Wave = Wave { c0: -30.0, a: [20.0, -3.0, 0.0], b: [0.0, 15.0, 1.5] };

    /// The fitted joint `j` is offset + sign × wave, every coefficient within `tol_deg`.
    fn assert_series(s: &FourierSeries, j: usize, offset_deg: f64, sign: f64, w: &Wave, tol_deg: f64) {
        let close = |what: &str, got_rad: f64, want_deg: f64| {
            let got = got_rad.to_degrees();
            assert!((got - want_deg).abs() < tol_deg, "joint {j} {what}: fitted {got}°, expected {want_deg}°");
        };
        close("c0", s.c0[j], offset_deg + sign * w.c0);
        for i in 0..MAX_HARMONICS {
            let (a, b) = if i < 3 { (sign * w.a[i], sign * w.b[i]) } else { (0.0, 0.0) };
            close(&format!("a[{}]", i + 1), s.a[j][i], a);
            close(&format!("b[{}]", i + 1), s.b[j][i], b);
        }
    }

    /// Rows `[time, hip, knee]` of the two waves at `times` (τ = t − t0), in degrees or radians.
    fn rows(times: &[f64], t0: f64, period_s: f64, degrees: bool) -> Vec<[f64; 3]> {
        let omega = TAU / period_s;
        let unit = |v: f64| if degrees { v } else { v.to_radians() };
        times.iter().map(|&t| [t, unit(HIP.at(omega, t - t0)), unit(KNEE.at(omega, t - t0))]).collect()
    }

    fn times(t0: f64, dt: f64, n: usize) -> Vec<f64> {
        (0..n).map(|k| t0 + k as f64 * dt).collect()
    }

    const OPENSIM4_HEADER: &str = "Coordinates\nversion=1\nnRows=121\nnColumns=5\ninDegrees=yes\n\nUnits are S.I. \
        units (second, meters, Newtons, ...)\nIf the header above contains a line with 'inDegrees', this indicates \
        whether rotational values are in degrees (yes) or radians (no).\n\nendheader\n";

    /// An OpenSim 4 `.mot`: header, tab-separated, with a column before and after ours.
    fn mot(header: &str, data: &[[f64; 3]]) -> String {
        let mut s = format!("{header}time\tpelvis_tilt\thip_flexion_r\tknee_angle_r\tankle_angle_r\n");
        for r in data {
            s += &format!("\t{:.9}\t{:.9}\t{:.12}\t{:.12}\t{:.9}\n", r[0], -3.0, r[1], r[2], 1.0);
        }
        s
    }

    fn file_params() -> GaitFileParams {
        GaitFileParams::default()
    }

    /// One cycle sampled at both ends (first and last sample at the same phase) fits
    /// exactly with the default period (the span); degrees from the header, the default
    /// mapping (hip +90°, knee as is).
    #[test]
    fn mot_one_cycle_both_ends_fits_exactly_with_the_default_period() {
        let dir = TempDir::new("mot_both_ends");
        let t = times(0.0, 0.01, 121);
        let path = dir.write("walk.mot", &mot(OPENSIM4_HEADER, &rows(&t, 0.0, 1.2, true)));
        let (samples, fit) = load(&path, &file_params()).unwrap();
        assert_eq!(samples.format, GaitFormat::Mot);
        assert!(samples.in_degrees);
        assert_eq!(samples.columns, ["hip_flexion_r".to_owned(), "knee_angle_r".to_owned()]);
        assert_eq!((samples.time_s.len(), fit.samples), (121, 121));
        assert!((samples.q_rad[0][0] - (90.0 + HIP.at(1.0, 0.0)).to_radians()).abs() < 1e-12);
        assert!((fit.period_s - 1.2).abs() < 1e-12 && (fit.series.omega - TAU / 1.2).abs() < 1e-10);
        assert_eq!(fit.series.n, 8);
        assert!(fit.residual_deg[0] < 1e-6 && fit.residual_deg[1] < 1e-6, "{:?}", fit.residual_deg);
        assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 1e-6);
        assert_series(&fit.series, 1, 0.0, 1.0, &KNEE, 1e-6);
        // value() is the series: at each sample, the sample.
        for k in [0, 37, 120] {
            let q = fit.series.value(samples.time_s[k]);
            assert!((q[0] - samples.q_rad[0][k]).abs() < 1e-9 && (q[1] - samples.q_rad[1][k]).abs() < 1e-9);
        }
    }

    /// The gait reference built from the fit is the same function as `value()` (the hip's
    /// sign flip of Eq. 33 is undone exactly).
    #[test]
    fn gait_reference_from_the_fit_is_the_series() {
        let dir = TempDir::new("reference");
        let path = dir.write("walk.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 121), 0.0, 1.2, true)));
        let (_, fit) = load(&path, &file_params()).unwrap();
        let g = crate::model::GaitReference::from_series(&fit.series);
        for k in 0..50 {
            let tau = k as f64 * 0.05;
            let (q, v) = (g.at(tau).q, fit.series.value(tau));
            assert!((q[0] - v[0]).abs() < 1e-12 && (q[1] - v[1]).abs() < 1e-12);
        }
    }

    /// An older `.mot` (no `version=`, whitespace-separated) in radians, two cycles without
    /// the closing sample, `period_s` set; a non-default mapping (signs −1, offsets).
    #[test]
    fn old_mot_in_radians_with_period_and_mapping() {
        let dir = TempDir::new("old_mot");
        let t = times(0.0, 0.008, 200);
        let mut text =
            "gait.mot\nnRows=200\nnColumns=3\ninDegrees=no\nendheader\ntime hip_flexion_r knee_angle_r\n".to_owned();
        for r in rows(&t, 0.0, 0.8, false) {
            text += &format!("{:.9}   {:.14} {:.14}\n", r[0], r[1], r[2]);
        }
        let path = dir.write("OLD.MOT", &text);
        let p = GaitFileParams {
            period_s: Some(0.8),
            hip_map_offset_deg: 100.0,
            hip_map_sign: -1.0,
            knee_map_offset_deg: 5.0,
            knee_map_sign: -1.0,
            ..file_params()
        };
        let (samples, fit) = load(&path, &p).unwrap();
        assert!(!samples.in_degrees);
        assert!((fit.series.omega - TAU / 0.8).abs() < 1e-12 && fit.period_s == 0.8);
        assert!(fit.residual_deg[0] < 1e-6 && fit.residual_deg[1] < 1e-6, "{:?}", fit.residual_deg);
        assert_series(&fit.series, 0, 100.0, -1.0, &HIP, 1e-6);
        assert_series(&fit.series, 1, 5.0, -1.0, &KNEE, 1e-6);
    }

    /// One cycle without its closing sample: `period_s` = span + one step is accepted and
    /// exact; the default period (the span) is not the cycle and does not fit exactly.
    #[test]
    fn one_cycle_without_the_closing_sample_needs_period_s() {
        let dir = TempDir::new("open_cycle");
        let path = dir.write("walk.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 100), 0.0, 1.0, true)));
        let (_, fit) = load(&path, &GaitFileParams { period_s: Some(1.0), ..file_params() }).unwrap();
        assert!(fit.residual_deg[0] < 1e-6 && fit.residual_deg[1] < 1e-6);
        assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 1e-6);
        let loose = GaitFileParams { max_fit_residual_deg: 90.0, ..file_params() };
        let (_, fit) = load(&path, &loose).unwrap();
        assert!(fit.residual_deg[0] > 0.01, "{:?}", fit.residual_deg);
    }

    /// A `.sto` in radians starting at t = 3.5 s: τ counts from the first sample; 1.5 cycles
    /// of a 2 s period.
    #[test]
    fn sto_in_radians_with_a_time_offset() {
        let dir = TempDir::new("sto");
        let t = times(3.5, 0.01, 301);
        let mut text =
            "Storage file\nversion=1\nnRows=301\nnColumns=3\ninDegrees=no\nendheader\ntime\thip_flexion_r\tknee_angle_r\n"
                .to_owned();
        for r in rows(&t, 3.5, 2.0, false) {
            text += &format!("{:.9}\t{:.14}\t{:.14}\n", r[0], r[1], r[2]);
        }
        let path = dir.write("ik.sto", &text);
        let (samples, fit) = load(&path, &GaitFileParams { period_s: Some(2.0), ..file_params() }).unwrap();
        assert_eq!(samples.format, GaitFormat::Sto);
        assert!((samples.time_s[0] - 3.5).abs() < 1e-12);
        assert!(fit.residual_deg[0] < 1e-6 && fit.residual_deg[1] < 1e-6, "{:?}", fit.residual_deg);
        assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 1e-6);
        assert_series(&fit.series, 1, 0.0, 1.0, &KNEE, 1e-6);
    }

    /// A CSV with comments, spaces and quotes, degrees set, Plug-in-Gait-like knee (flexion
    /// positive, sign −1), Gaussian noise of σ = 0.2°: the residual is about σ, the
    /// coefficients within a few standard errors.
    #[test]
    fn csv_with_noise_has_the_noise_as_residual() {
        let dir = TempDir::new("csv_noise");
        let sigma = 0.2;
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let noise = Normal::new(0.0, sigma).unwrap();
        let mut text = "# a recorded gait, angles in degrees\n\"Time\", hip_deg , knee_deg,grf\n".to_owned();
        for r in rows(&times(0.0, 0.001, 2001), 0.0, 2.0, true) {
            let (h, k) = (r[1] + noise.sample(&mut rng), -r[2] + noise.sample(&mut rng));
            text += &format!("{:.4},{h:.6},{k:.6},700\n", r[0]);
        }
        let path = dir.write("gait.CSV", &text);
        let p = GaitFileParams {
            hip_column: "hip_deg".to_owned(),
            knee_column: "KNEE_DEG".to_owned(),
            in_degrees: InDegrees::Set(true),
            knee_map_sign: -1.0,
            ..file_params()
        };
        let (samples, fit) = load(&path, &p).unwrap();
        assert_eq!((samples.format, samples.columns[1].as_str()), (GaitFormat::Csv, "knee_deg"));
        // E[RMS²] = σ² (1 − (2n + 1)/m).
        let expected = sigma * (1.0 - 17.0 / 2001.0f64).sqrt();
        for j in 0..2 {
            assert!((fit.residual_deg[j] - expected).abs() < 0.1 * sigma, "{:?} vs {expected}", fit.residual_deg);
        }
        // Standard error of a coefficient σ √(2/m) ≈ 0.006°.
        assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 0.04);
        // knee file value −KNEE, mapped with −1: KNEE again.
        assert_series(&fit.series, 1, 0.0, 1.0, &KNEE, 0.04);
    }

    /// CSV time column names: `time`, `time_s`, `t` (any case); radians when set so.
    #[test]
    fn csv_time_names_and_radians() {
        let dir = TempDir::new("csv_time");
        for name in ["time_s", "T"] {
            let mut text = format!("{name},hip_flexion_r,knee_angle_r\n");
            for r in rows(&times(0.0, 0.01, 101), 0.0, 1.0, false) {
                text += &format!("{},{:.14},{:.14}\n", r[0], r[1], r[2]);
            }
            let path = dir.write("g.csv", &text);
            let (_, fit) = load(&path, &GaitFileParams { in_degrees: InDegrees::Set(false), ..file_params() }).unwrap();
            assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 1e-6);
            assert_series(&fit.series, 1, 0.0, 1.0, &KNEE, 1e-6);
        }
    }

    /// A CSV with `in_degrees = "auto"` is refused: a CSV does not say its unit.
    #[test]
    fn csv_needs_in_degrees() {
        let dir = TempDir::new("csv_unit");
        let path = dir.write("g.csv", "time,hip_flexion_r,knee_angle_r\n0,1,2\n");
        let e = read(&path, &file_params()).unwrap_err();
        assert!(matches!(e, GaitFileError::UnknownUnit { .. }), "{e}");
        let m = e.to_string();
        assert!(m.contains("CSV") && m.contains("in_degrees = true"), "{m}");
    }

    const HIP_POINT: &str = "Subject:RHipAngles";

    /// A C3D with Plug-in Gait-like angle points written by c3dio: `points[k]` per frame
    /// (label, [x, y, z] or `None` for an invalid point).
    fn write_c3d(
        path: &Path,
        labels: &[&str],
        rate_hz: f32,
        frames: usize,
        point: impl Fn(usize, usize) -> Option<[f32; 3]>,
    ) {
        use c3dio::{C3d, MarkerPoint};
        let mut c3d = C3d::new();
        for group in ["POINT", "ANALOG", "EVENT", "EVENT_CONTEXT", "FORCE_PLATFORM", "MANUFACTURER", "SEG", "TRIAL"] {
            c3d.parameters.insert_group(group, String::new());
        }
        c3d.points.labels = labels.iter().map(|l| l.to_string()).collect();
        c3d.points.descriptions = labels.iter().map(|_| "angle".to_owned()).collect();
        c3d.points.units = ['d', 'e', 'g', ' '];
        c3d.points.frame_rate = rate_hz;
        c3d.points.scale_factor = 1.0;
        c3d.points.first_frame = 1;
        c3d.points.last_frame = frames as u16;
        for k in 0..frames {
            let row = (0..labels.len())
                .map(|i| match point(k, i) {
                    Some([x, y, z]) => MarkerPoint::new(x, y, z),
                    None => MarkerPoint { residual: -1.0, ..MarkerPoint::new(0.0, 0.0, 0.0) },
                })
                .collect();
            c3d.points.push_row(row);
        }
        c3d.write_path(path.to_path_buf()).unwrap();
    }

    /// The gait of HIP / KNEE at 100 Hz over one 1 s cycle (both ends): hip flexion in the
    /// hip point's x, the knee's flexion (positive, Plug-in Gait) in the knee point's z,
    /// other components and points hold decoys.
    fn gait_c3d(path: &Path) {
        let labels = ["LASI", HIP_POINT, "Subject:RKneeAngles ", "RAnkleAngles"];
        write_c3d(path, &labels, 100.0, 101, |k, i| {
            let tau = k as f64 / 100.0;
            let (h, kn) = (HIP.at(TAU, tau) as f32, -KNEE.at(TAU, tau) as f32);
            Some(match i {
                1 => [h, 7.0, -4.0],
                2 => [3.0, -9.0, kn],
                _ => [100.0, 200.0, 300.0],
            })
        });
    }

    /// C3D, read with the same crate that wrote it: points by name (the `Subject:` prefix
    /// and padding accepted), components, time from the frame rate, degrees for auto.
    #[test]
    fn c3d_angle_points() {
        let dir = TempDir::new("c3d");
        let path = dir.0.join("trial.c3d");
        gait_c3d(&path);
        let p = GaitFileParams {
            hip_column: "RHipAngles".to_owned(),
            knee_column: "RKneeAngles".to_owned(),
            knee_component: 2,
            knee_map_sign: -1.0,
            ..file_params()
        };
        let (samples, fit) = load(&path, &p).unwrap();
        assert_eq!(samples.format, GaitFormat::C3d);
        assert!(samples.in_degrees);
        assert_eq!(samples.columns, [format!("{HIP_POINT}[0]"), "Subject:RKneeAngles[2]".to_owned()]);
        assert_eq!(samples.time_s.len(), 101);
        assert!(samples.time_s[0] == 0.0 && (samples.time_s[100] - 1.0).abs() < 1e-12);
        assert!((fit.period_s - 1.0).abs() < 1e-9);
        // f32 storage: ~1e-5° rounding.
        assert!(fit.residual_deg[0] < 1e-4 && fit.residual_deg[1] < 1e-4, "{:?}", fit.residual_deg);
        assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 1e-4);
        assert_series(&fit.series, 1, 0.0, 1.0, &KNEE, 1e-4);
        // The full label works too.
        let full = GaitFileParams { hip_column: HIP_POINT.to_owned(), ..p };
        assert_eq!(read(&path, &full).unwrap().q_rad, samples.q_rad);
    }

    #[test]
    fn c3d_errors_name_points_components_and_frames() {
        let dir = TempDir::new("c3d_errors");
        let path = dir.0.join("trial.c3d");
        gait_c3d(&path);
        let p = GaitFileParams {
            hip_column: "LHipAngles".to_owned(),
            knee_column: "RKneeAngles".to_owned(),
            ..file_params()
        };
        let e = read(&path, &p).unwrap_err();
        assert!(
            matches!(&e, GaitFileError::MissingPoint { key, point, .. } if key == "hip_column" && point == "LHipAngles")
        );
        let m = e.to_string();
        assert!(
            m.contains("LHipAngles") && m.contains("LASI, Subject:RHipAngles, Subject:RKneeAngles, RAnkleAngles"),
            "{m}"
        );

        let p = GaitFileParams {
            hip_column: "RHipAngles".to_owned(),
            knee_column: "RKneeAngles".to_owned(),
            ..file_params()
        };
        let e = read(&path, &GaitFileParams { hip_component: 3, ..p.clone() }).unwrap_err();
        assert!(matches!(&e, GaitFileError::Setting { key, .. } if key == "hip_component"), "{e}");
        assert!(e.to_string().contains("0, 1 or 2"), "{e}");

        // Two subjects: the bare name is ambiguous, both labels are named.
        let two = dir.0.join("two.c3d");
        write_c3d(&two, &["A:RHipAngles", "B:RHipAngles", "RKneeAngles"], 100.0, 30, |_, _| Some([1.0, 2.0, 3.0]));
        let e = read(&two, &p).unwrap_err();
        assert!(e.to_string().contains("A:RHipAngles, B:RHipAngles"), "{e}");
        assert!(read(&two, &GaitFileParams { hip_column: "B:RHipAngles".to_owned(), ..p.clone() }).is_ok());

        // An invalid point (a gap) at frame 6 (the 6th frame, first frame 1).
        let gap = dir.0.join("gap.c3d");
        write_c3d(&gap, &["RHipAngles", "RKneeAngles"], 100.0, 30, |k, i| {
            (k != 5 || i != 1).then_some([1.0, 2.0, 3.0])
        });
        let e = read(&gap, &p).unwrap_err();
        assert!(
            matches!(&e, GaitFileError::NonFinite { column, at, .. } if column == "RKneeAngles[0]" && at.starts_with("frame 6 ")),
            "{e}"
        );

        // Not a C3D file.
        let junk = dir.write("junk.c3d", "time,hip\n0,1\n");
        let e = read(&junk, &p).unwrap_err();
        assert!(matches!(e, GaitFileError::C3d { .. }), "{e}");
        // A C3D header whose blocks are missing: an error, not a panic.
        let mut bytes = vec![0u8; 600];
        (bytes[0], bytes[1], bytes[16]) = (2, 0x50, 9);
        fs::write(dir.0.join("cut.c3d"), &bytes).unwrap();
        let e = read(&dir.0.join("cut.c3d"), &p).unwrap_err();
        assert!(matches!(e, GaitFileError::C3d { .. }), "{e}");
    }

    fn expect_err(path: &Path, p: &GaitFileParams) -> (GaitFileError, String) {
        let e = load(path, p).unwrap_err();
        let m = e.to_string();
        (e, m)
    }

    #[test]
    fn missing_file_and_unknown_extension() {
        let dir = TempDir::new("missing");
        let path = dir.0.join("nowhere.mot");
        let (e, m) = expect_err(&path, &file_params());
        assert!(matches!(e, GaitFileError::Io { .. }));
        assert!(m.contains("nowhere.mot") && m.contains("No such file"), "{m}");

        let path = dir.write("walk.txt", "x");
        let (e, m) = expect_err(&path, &file_params());
        assert_eq!(e, GaitFileError::UnknownFormat { extension: "txt".to_owned() });
        assert!(m.contains("\"txt\"") && m.contains(".mot, .sto, .c3d and .csv") && m.contains("format"), "{m}");
        // An explicit format reads any name.
        let path = dir.write("walk.txt", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 121), 0.0, 1.2, true)));
        assert!(load(&path, &GaitFileParams { format: GaitFormat::Mot, ..file_params() }).is_ok());
        let path = dir.write("walk", "x");
        assert_eq!(expect_err(&path, &file_params()).0, GaitFileError::UnknownFormat { extension: String::new() });
    }

    #[test]
    fn missing_columns_name_the_columns_found() {
        let dir = TempDir::new("columns");
        let path = dir.write("walk.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 121), 0.0, 1.2, true)));
        let (e, m) = expect_err(&path, &GaitFileParams { knee_column: "knee_angle_l".to_owned(), ..file_params() });
        assert!(matches!(&e, GaitFileError::MissingColumn { key, column, found }
            if key == "knee_column" && column == "knee_angle_l" && found.len() == 5));
        assert!(
            m.contains("\"knee_angle_l\"")
                && m.contains("time, pelvis_tilt, hip_flexion_r, knee_angle_r, ankle_angle_r"),
            "{m}"
        );

        let path = dir.write("g.csv", "seconds,hip_flexion_r,knee_angle_r\n0,1,2\n");
        let (e, m) = expect_err(&path, &GaitFileParams { in_degrees: InDegrees::Set(true), ..file_params() });
        assert!(matches!(e, GaitFileError::MissingTime { .. }));
        assert!(
            m.contains("\"time\" or \"time_s\" or \"t\"") && m.contains("seconds, hip_flexion_r, knee_angle_r"),
            "{m}"
        );
    }

    /// Text of a small `.mot` (degrees) with `body` as its data rows.
    fn small_mot(body: &str) -> String {
        format!("name\ninDegrees=yes\nendheader\ntime\thip_flexion_r\tknee_angle_r\tankle\n{body}")
    }

    #[test]
    fn malformed_rows_and_headers_name_the_line() {
        let dir = TempDir::new("malformed");
        // Line 6 holds a word.
        let path = dir.write("a.mot", &small_mot("0\t1\t2\t3\n0.1\tabc\t2\t3\n"));
        let (e, m) = expect_err(&path, &file_params());
        assert!(matches!(e, GaitFileError::Row { line: 6, .. }), "{m}");
        assert!(m.contains("line 6") && m.contains("hip_flexion_r") && m.contains("\"abc\""), "{m}");
        // Line 7 has a value missing.
        let path = dir.write("b.mot", &small_mot("0\t1\t2\t3\n0.1\t1\t2\t3\n0.2\t1\t2\n"));
        let (e, m) = expect_err(&path, &file_params());
        assert!(matches!(e, GaitFileError::Row { line: 7, .. }), "{m}");
        assert!(m.contains("3 values") && m.contains("4 columns"), "{m}");
        // CSV: line numbers count comments and blank lines too.
        let path = dir.write("c.csv", "# c\n\ntime,hip_flexion_r,knee_angle_r\n0,1,2\n0.1,,2\n");
        let (e, _) = expect_err(&path, &GaitFileParams { in_degrees: InDegrees::Set(true), ..file_params() });
        assert!(matches!(e, GaitFileError::Row { line: 5, .. }), "{e}");
        // No endheader.
        let path = dir.write("d.mot", "name\ninDegrees=yes\ntime\thip_flexion_r\tknee_angle_r\n0\t1\t2\n");
        let (e, m) = expect_err(&path, &file_params());
        assert!(matches!(e, GaitFileError::Header { .. }) && m.contains("endheader"), "{m}");
        // A bad inDegrees.
        let path = dir.write("e.mot", "name\ninDegrees=maybe\nendheader\ntime\thip_flexion_r\tknee_angle_r\n");
        let (e, m) = expect_err(&path, &file_params());
        assert!(matches!(e, GaitFileError::Header { .. }) && m.contains("line 2") && m.contains("maybe"), "{m}");
    }

    /// No `inDegrees=` in the header and `in_degrees = "auto"`: refused, asking to set it;
    /// set, the file reads.
    #[test]
    fn mot_without_in_degrees_needs_the_setting() {
        let dir = TempDir::new("no_unit");
        let mut text = "name\nnRows=121\nendheader\ntime\thip_flexion_r\tknee_angle_r\n".to_owned();
        for r in rows(&times(0.0, 0.01, 121), 0.0, 1.2, true) {
            text += &format!("{}\t{:.12}\t{:.12}\n", r[0], r[1], r[2]);
        }
        let path = dir.write("a.mot", &text);
        let (e, m) = expect_err(&path, &file_params());
        assert!(matches!(e, GaitFileError::UnknownUnit { .. }));
        assert!(m.contains("inDegrees") && m.contains("reference.file.in_degrees = true"), "{m}");
        let (_, fit) = load(&path, &GaitFileParams { in_degrees: InDegrees::Set(true), ..file_params() }).unwrap();
        assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 1e-6);
        // Setting it overrides the header: a degree file read as radians is not this gait.
        let path = dir.write("b.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 121), 0.0, 1.2, true)));
        let p = GaitFileParams { in_degrees: InDegrees::Set(false), ..file_params() };
        assert!((read(&path, &p).unwrap().q_rad[0][0] - (90f64.to_radians() + HIP.at(1.0, 0.0))).abs() < 1e-9);
        assert_eq!(p.in_degrees, InDegrees::Set(false));
        assert_eq!(file_params().in_degrees, InDegrees::Auto);
    }

    #[test]
    fn time_must_increase_and_values_be_finite() {
        let dir = TempDir::new("time");
        let path = dir.write("a.mot", &small_mot("0\t1\t2\t3\n0.1\t1\t2\t3\n0.05\t1\t2\t3\n"));
        let (e, m) = expect_err(&path, &file_params());
        assert_eq!(e, GaitFileError::NotMonotonic { at: "line 7".to_owned(), t_s: 0.05, previous_s: 0.1 });
        assert!(m.contains("line 7") && m.contains("0.05") && m.contains("0.1"), "{m}");
        let path = dir.write("b.mot", &small_mot("0\t1\t2\t3\n0.1\t1\t2\t3\n0.1\t1\t2\t3\n"));
        assert!(matches!(expect_err(&path, &file_params()).0, GaitFileError::NotMonotonic { .. }));
        // NaN in the knee column at line 6 (a NaN in a column not read is no matter).
        let path = dir.write("c.mot", &small_mot("0\t1\t2\tnan\n0.1\t1\tNaN\t3\n"));
        let (e, m) = expect_err(&path, &file_params());
        assert_eq!(
            e,
            GaitFileError::NonFinite {
                column: "knee_angle_r".to_owned(),
                at: "line 6".to_owned(),
                value: "NaN".to_owned()
            }
        );
        assert!(m.contains("knee_angle_r") && m.contains("line 6"), "{m}");
        let path = dir.write("d.mot", &small_mot("0\t1\t2\t3\ninf\t1\t2\t3\n"));
        assert!(
            matches!(expect_err(&path, &file_params()).0, GaitFileError::NonFinite { column, .. } if column == "time")
        );
    }

    #[test]
    fn too_few_samples_and_bad_periods() {
        let dir = TempDir::new("few");
        let path = dir.write("a.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.1, 10), 0.0, 0.9, true)));
        let (e, m) = expect_err(&path, &file_params());
        assert_eq!(e, GaitFileError::TooFewSamples { samples: 10, harmonics: 8, needed: 18 });
        assert!(m.contains("has 10") && m.contains("at least 18"), "{m}");
        let path = dir.write("b.mot", &small_mot(""));
        assert!(matches!(expect_err(&path, &file_params()).0, GaitFileError::TooFewSamples { samples: 0, .. }));

        let path = dir.write("c.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 121), 0.0, 1.2, true)));
        let (e, m) = expect_err(&path, &GaitFileParams { period_s: Some(1.5), ..file_params() });
        assert!(matches!(e, GaitFileError::PeriodTooLong { period_s: 1.5, .. }), "{m}");
        assert!(m.contains("1.5 s") && m.contains("span 1.2"), "{m}");
        for bad in [0.0, -1.0, f64::NAN] {
            let (e, m) = expect_err(&path, &GaitFileParams { period_s: Some(bad), ..file_params() });
            assert!(matches!(&e, GaitFileError::Setting { key, .. } if key == "period_s"), "{m}");
        }
        // 4 phases repeated over 3 cycles cannot determine 2 harmonics (5 unknowns).
        let path = dir.write("d.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.25, 12), 0.0, 1.0, true)));
        let p = GaitFileParams { harmonics: 2, period_s: Some(1.0), ..file_params() };
        assert!(matches!(expect_err(&path, &p).0, GaitFileError::IllConditioned { harmonics: 2, .. }));
    }

    #[test]
    fn settings_out_of_range() {
        let dir = TempDir::new("settings");
        let path = dir.write("a.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 121), 0.0, 1.2, true)));
        for h in [0, 17] {
            let (e, m) = expect_err(&path, &GaitFileParams { harmonics: h, ..file_params() });
            assert!(matches!(&e, GaitFileError::Setting { key, .. } if key == "harmonics"), "{m}");
            assert!(m.contains(&format!("harmonics = {h}")) && m.contains("1 to 16"), "{m}");
        }
        assert!(load(&path, &GaitFileParams { harmonics: 16, ..file_params() }).is_ok());
        let (e, m) = expect_err(&path, &GaitFileParams { knee_map_sign: 0.5, ..file_params() });
        assert!(matches!(&e, GaitFileError::Setting { key, .. } if key == "knee_map_sign"), "{m}");
        assert!(m.contains("0.5") && m.contains("1 or -1"), "{m}");
        let (e, _) = expect_err(&path, &GaitFileParams { hip_map_offset_deg: f64::INFINITY, ..file_params() });
        assert!(matches!(&e, GaitFileError::Setting { key, .. } if key == "hip_map_offset_deg"));
        let (e, _) = expect_err(&path, &GaitFileParams { max_fit_residual_deg: 0.0, ..file_params() });
        assert!(matches!(&e, GaitFileError::Setting { key, .. } if key == "max_fit_residual_deg"));
    }

    /// A knee like a square wave with 2 harmonics: refused, naming the column, its residual
    /// and the limit; a looser limit accepts it and reports the same residual.
    #[test]
    fn a_poor_fit_is_refused_naming_the_column() {
        let dir = TempDir::new("residual");
        let mut text = "name\ninDegrees=yes\nendheader\ntime\thip_flexion_r\tknee_angle_r\n".to_owned();
        for k in 0..=100 {
            let t = k as f64 * 0.01;
            let knee = if ((t * 4.0) as usize).is_multiple_of(2) { -10.0 } else { -50.0 };
            text += &format!("{t}\t{:.12}\t{knee}\n", 20.0 + 25.0 * (TAU * t).sin());
        }
        let path = dir.write("a.mot", &text);
        let p = GaitFileParams { harmonics: 2, ..file_params() };
        let (e, m) = expect_err(&path, &p);
        let GaitFileError::ResidualTooLarge { joint, column, residual_deg, max_deg } = e else { panic!("{m}") };
        assert_eq!((joint.as_str(), column.as_str(), max_deg), ("knee", "knee_angle_r", 1.0));
        assert!(residual_deg > 5.0, "{residual_deg}");
        assert!(m.contains("knee_angle_r") && m.contains(&format!("{residual_deg:.4}")) && m.contains("= 1°"), "{m}");
        let (_, fit) = load(&path, &GaitFileParams { max_fit_residual_deg: 30.0, ..p }).unwrap();
        assert!(fit.residual_deg[0] < 1e-6 && (fit.residual_deg[1] - residual_deg).abs() < 1e-9);
    }
}
