//! `[reference]`: the gait reference q_d, the paper's Fourier series or a recorded gait
//! from `[reference.file]`.

use super::Validator;
use serde::{Deserialize, Serialize};

/// Where the gait reference q_d comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceSource {
    /// The paper's Fourier series, Eqs. (33)–(34), with the `[reference]` coefficients
    /// (default; bit for bit the paper's gait).
    Fourier,
    /// A recorded gait read from `[reference.file]` and fitted by a periodic Fourier
    /// series (MODEL.md [I-17]).
    File,
}

/// The gait reference: the paper's Fourier series of Eqs. (33)–(34), coefficients in
/// degrees (MODEL.md [I-1]), or a recorded gait from a file (MODEL.md [I-17]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceParams {
    /// `fourier` (default) or `file` (then `[reference.file]` says which).
    pub source: ReferenceSource,
    /// Fundamental angular frequency ω, rad/s. Default 0.4π (period 5 s).
    pub omega_rad_s: f64,
    /// Hip offset q_h0, degrees (added to 90°). Default 10.07.
    pub hip_offset_deg: f64,
    /// Hip sine coefficients a_h[1..4], degrees.
    pub hip_sin_deg: [f64; 4],
    /// Hip cosine coefficients b_h[1..4], degrees.
    pub hip_cos_deg: [f64; 4],
    /// Knee offset q_k0, degrees. Default −17.49.
    pub knee_offset_deg: f64,
    /// Knee sine coefficients a_k[1..4], degrees.
    pub knee_sin_deg: [f64; 4],
    /// Knee cosine coefficients b_k[1..4], degrees.
    pub knee_cos_deg: [f64; 4],
    /// The recorded gait (read only when `source = "file"`).
    pub file: GaitFileParams,
    /// The file's fitted series, filled by [`Scenario::resolve`](super::Scenario::resolve) (never in a file).
    #[serde(skip)]
    pub fitted: Option<crate::model::gait_file::FittedGait>,
}

impl Default for ReferenceParams {
    fn default() -> Self {
        Self {
            source: ReferenceSource::Fourier,
            omega_rad_s: 0.4 * std::f64::consts::PI,
            hip_offset_deg: 10.07,
            hip_sin_deg: [-2.874, -2.423, 1.227, -0.1462],
            hip_cos_deg: [18.53, -2.016, -0.3704, 0.201],
            knee_offset_deg: -17.49,
            knee_sin_deg: [17.62, -2.469, -3.82, -0.1346],
            knee_cos_deg: [-1.494, 11.72, 1.014, 0.2165],
            file: GaitFileParams::default(),
            fitted: None,
        }
    }
}

/// The format of a gait file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GaitFormat {
    /// From the file name's extension (`.mot`, `.sto`, `.c3d`, `.csv`; default).
    Auto,
    /// OpenSim motion file (header up to `endheader`, then tab-separated columns).
    Mot,
    /// OpenSim storage file (same layout as `.mot`).
    Sto,
    /// C3D motion capture file; the columns are point names (e.g. `RHipAngles`).
    C3d,
    /// Comma-separated values with one header row; needs `in_degrees` set.
    Csv,
}

/// Whether a gait file's angles are in degrees: `true`, `false` or `"auto"` (default:
/// from the header's `inDegrees=` for `.mot` / `.sto`, degrees for C3D angle points; a
/// CSV needs it set).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InDegrees {
    /// `true` (degrees) or `false` (radians).
    Set(bool),
    /// `"auto"`.
    Auto,
}

impl Serialize for InDegrees {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::Set(b) => s.serialize_bool(*b),
            Self::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for InDegrees {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = InDegrees;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("true, false or \"auto\"")
            }
            fn visit_bool<E: serde::de::Error>(self, b: bool) -> Result<InDegrees, E> {
                Ok(InDegrees::Set(b))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<InDegrees, E> {
                if v == "auto" {
                    Ok(InDegrees::Auto)
                } else {
                    Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// A recorded gait (MODEL.md [I-17]): which file, which columns, how its angles map to
/// this project's joint convention (hip 90° = thigh hanging, knee flexion negative),
/// `q = offset + sign × value`, and the Fourier fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaitFileParams {
    /// The file; a relative path is relative to the scenario file's folder. Required
    /// with `source = "file"`.
    pub path: String,
    /// File format. Default `auto` (from the extension).
    pub format: GaitFormat,
    /// Hip column (C3D: point name). Default `hip_flexion_r`.
    pub hip_column: String,
    /// Knee column (C3D: point name). Default `knee_angle_r`.
    pub knee_column: String,
    /// C3D only: component (0, 1, 2) of the hip point. Default 0 (sagittal in Plug-in Gait).
    pub hip_component: u8,
    /// C3D only: component (0, 1, 2) of the knee point. Default 0.
    pub knee_component: u8,
    /// Angle unit: `"auto"` (default), `true` (degrees) or `false` (radians).
    pub in_degrees: InDegrees,
    /// Hip: q_h = offset + sign × value, offset in degrees. Default 90.
    pub hip_map_offset_deg: f64,
    /// Hip sign, +1 or −1. Default +1.
    pub hip_map_sign: f64,
    /// Knee: q_k = offset + sign × value, offset in degrees. Default 0.
    pub knee_map_offset_deg: f64,
    /// Knee sign, +1 or −1. Default +1 (OpenSim gait2392: knee negative in flexion);
    /// −1 for Rajagopal's model and Plug-in Gait (knee flexion positive).
    pub knee_map_sign: f64,
    /// One gait cycle, s. Default (absent): the span from the first to the last time
    /// sample (one cycle sampled at both ends).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub period_s: Option<f64>,
    /// Harmonics of the periodic Fourier fit (1 to 16). Default 8.
    pub harmonics: u32,
    /// A fit whose RMS residual exceeds this on either joint is refused, degrees.
    /// Default 1.0.
    pub max_fit_residual_deg: f64,
}

impl Default for GaitFileParams {
    fn default() -> Self {
        Self {
            path: String::new(),
            format: GaitFormat::Auto,
            hip_column: "hip_flexion_r".to_owned(),
            knee_column: "knee_angle_r".to_owned(),
            hip_component: 0,
            knee_component: 0,
            in_degrees: InDegrees::Auto,
            hip_map_offset_deg: 90.0,
            hip_map_sign: 1.0,
            knee_map_offset_deg: 0.0,
            knee_map_sign: 1.0,
            period_s: None,
            harmonics: 8,
            max_fit_residual_deg: 1.0,
        }
    }
}

impl ReferenceParams {
    /// `[reference]`'s part of [`super::Scenario::validate`] (`[reference.file]` only with
    /// `source = "file"`).
    pub(super) fn validate(&self, v: &mut Validator) {
        v.positive("reference.omega_rad_s", self.omega_rad_s);
        v.finite("reference.hip_offset_deg", self.hip_offset_deg);
        v.finite("reference.knee_offset_deg", self.knee_offset_deg);
        if self.source == ReferenceSource::File {
            self.file.validate(v);
        }
        for (key, arr) in [
            ("reference.hip_sin_deg", &self.hip_sin_deg),
            ("reference.hip_cos_deg", &self.hip_cos_deg),
            ("reference.knee_sin_deg", &self.knee_sin_deg),
            ("reference.knee_cos_deg", &self.knee_cos_deg),
        ] {
            for (i, x) in arr.iter().enumerate() {
                v.finite(&format!("{key}[{i}]"), *x);
            }
        }
    }
}

impl GaitFileParams {
    /// `[reference.file]`'s ranges.
    fn validate(&self, v: &mut Validator) {
        if self.path.is_empty() {
            v.fail_text("reference.file.path", "\"\"", "must name the gait file when reference.source = \"file\"");
        }
        v.range(
            "reference.file.harmonics",
            f64::from(self.harmonics),
            1.0,
            crate::model::gait_file::MAX_HARMONICS as f64,
        );
        v.range("reference.file.hip_component", f64::from(self.hip_component), 0.0, 2.0);
        v.range("reference.file.knee_component", f64::from(self.knee_component), 0.0, 2.0);
        v.finite("reference.file.hip_map_offset_deg", self.hip_map_offset_deg);
        v.finite("reference.file.knee_map_offset_deg", self.knee_map_offset_deg);
        for (key, sign) in
            [("reference.file.hip_map_sign", self.hip_map_sign), ("reference.file.knee_map_sign", self.knee_map_sign)]
        {
            if sign != 1.0 && sign != -1.0 {
                v.fail(key, sign, "must be 1 or -1");
            }
        }
        if let Some(t) = self.period_s {
            v.positive("reference.file.period_s", t);
        }
        v.positive("reference.file.max_fit_residual_deg", self.max_fit_residual_deg);
    }
}
