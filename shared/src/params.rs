//! Scenario parameters: every number of the model, the controllers and the simulation.
//!
//! A scenario is one TOML file. Every key is optional: a missing key takes the default
//! documented on its field, and the defaults reproduce the paper as MODEL.md reads it
//! (`scenarios/default.toml` spells every key out with its default). Unknown keys are
//! rejected with their name, so a typo can never silently fall back to a default.
//!
//! Units are in the field names (`_m`, `_kg`, `_s`, `_nm`, …); angles are radians unless
//! a name says `_deg`.

use crate::model::anthropometry::{Anthropometry, Sex};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Which tracking law drives the exoskeleton.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Adaptive parameter controller, Eqs. (27)–(32), MODEL.md [I-7].
    Apc,
    /// LQR with gains solved from the paper's Q, R by the CARE, MODEL.md [I-11].
    Lqr,
    /// LQR with the gains printed in the paper (unstable, kept to show it), MODEL.md [I-11].
    LqrPaper,
    /// Assist-as-needed sliding-mode controller, Eq. (38), MODEL.md [I-12].
    Aansmc,
    /// The APC made device-grade (sampled-loop gains, state estimation, a smooth target,
    /// robust adaptation), MODEL.md [I-15]. Beyond the paper.
    ApcRobust,
}

impl ControllerKind {
    /// The paper's four laws, in the order of its comparison (`exo-sim matrix`).
    pub const PAPER: [ControllerKind; 4] = [Self::Apc, Self::Lqr, Self::LqrPaper, Self::Aansmc];

    /// Every controller: the paper's four, then the ones beyond it.
    pub const ALL: [ControllerKind; 5] = [Self::Apc, Self::Lqr, Self::LqrPaper, Self::Aansmc, Self::ApcRobust];

    /// The names of [`Self::ALL`], comma-separated (for error messages).
    pub const NAMES: &'static str = "apc, lqr, lqr-paper, aansmc, apc-robust";

    /// The name used on the command line, in files and in metrics.
    pub fn name(self) -> &'static str {
        match self {
            Self::Apc => "apc",
            Self::Lqr => "lqr",
            Self::LqrPaper => "lqr-paper",
            Self::Aansmc => "aansmc",
            Self::ApcRobust => "apc-robust",
        }
    }

    /// Parses the command-line / file name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    /// [`Self::from_name`] for command-line parsers: the error names the value and the
    /// allowed names ("unknown controller `pid` (allowed: …)").
    pub fn parse_flag(name: &str) -> Result<Self, String> {
        Self::from_name(name).ok_or_else(|| format!("unknown controller `{name}` (allowed: {})", Self::NAMES))
    }

    /// Wire code of this controller (health and command samples carry it).
    pub fn code(self) -> u32 {
        match self {
            Self::Apc => 1,
            Self::Lqr => 2,
            Self::LqrPaper => 3,
            Self::Aansmc => 4,
            Self::ApcRobust => 5,
        }
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The whole scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// What to run and for how long.
    pub run: RunParams,
    /// Human and exoskeleton legs, straps, friction, gravity (Table 2).
    pub model: ModelParams,
    /// The gait reference q_d (Eqs. 33–34, MODEL.md [I-1]).
    pub reference: ReferenceParams,
    /// The simulated patient (MODEL.md [I-4], [I-9]).
    pub patient: PatientParams,
    /// The human torque-momentum observer (Eqs. 9–14, MODEL.md [I-5]).
    pub observer: ObserverParams,
    /// Target trajectory and tracking laws (Eqs. 15–38, MODEL.md [I-7]–[I-12]).
    pub controller: ControllerParams,
    /// Plant integration and the plant's deviation from the nominal model (MODEL.md [I-13]).
    pub plant: PlantParams,
    /// Measurement model (MODEL.md [I-13]).
    pub sensor: SensorParams,
    /// Joint-state estimation from the encoder angles (MODEL.md [I-15]); read by the
    /// observer and the controller alike, so both see the same estimates.
    pub estimator: EstimatorParams,
    /// Deadlines and the miss policy of the multi-process pipeline (ignored by exo-sim).
    pub pipeline: PipelineParams,
    /// The plant's safety envelope (pipeline only; ignored by exo-sim).
    pub safety: SafetyParams,
}

/// What to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunParams {
    /// Tracking law. Default `apc`.
    pub controller: ControllerKind,
    /// Patient participation p: the share of the required torque the wearer produces,
    /// 0 ≤ p ≤ 1 (the paper runs 0.35, 0.70, 1.00). Default 0.70.
    pub patient: f64,
    /// Simulated duration, s. Default 10.
    pub duration_s: f64,
    /// Control period Δt, s. The model is specified at 1 kHz; default 0.001.
    pub control_period_s: f64,
}

impl Default for RunParams {
    fn default() -> Self {
        Self { controller: ControllerKind::Apc, patient: 0.70, duration_s: 10.0, control_period_s: 1e-3 }
    }
}

/// How the Coriolis matrix is written where the form matters (MODEL.md [I-2]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CoriolisForm {
    /// Christoffel form: Ṁ − 2C skew-symmetric (default; the derivations need it).
    Christoffel,
    /// The paper's Eq. (2) form, used in the HTMO and in ψ_h3 (variant "paper Coriolis").
    Paper,
}

/// Human and exoskeleton models (Table 2 of the paper, MODEL.md [I-2], [I-3], [I-6]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "ModelFile", into = "ModelFile")]
pub struct ModelParams {
    /// Gravitational acceleration g, m/s². Default 9.8.
    pub gravity_m_s2: f64,
    /// Coriolis form used in the HTMO and the APC regressor. Default `christoffel`.
    pub coriolis: CoriolisForm,
    /// The wearer's leg; keys left out keep the Table-2 human values. Given by
    /// anthropometry instead (`body_mass_kg`, `height_m`, `sex`), it is derived from
    /// de Leva's table (MODEL.md [I-18], [`crate::model::anthropometry`]).
    pub human: LegParams,
    /// The anthropometry `human` was derived from, if it was (see
    /// [`Self::human_anthropometry`]).
    human_anthropometry: Option<Anthropometry>,
    /// The exoskeleton's leg; keys left out keep the Table-2 exoskeleton values.
    pub exo: LegParams,
    /// The two straps (thigh, shank).
    pub strap: StrapParams,
    /// Exoskeleton joint friction.
    pub friction: FrictionParams,
}

impl Default for ModelParams {
    fn default() -> Self {
        Self {
            gravity_m_s2: 9.8,
            coriolis: CoriolisForm::Christoffel,
            human: LegParams::HUMAN,
            human_anthropometry: None,
            exo: LegParams::EXO,
            strap: StrapParams::default(),
            friction: FrictionParams::default(),
        }
    }
}

impl ModelParams {
    /// The wearer from anthropometry: `human` becomes the leg derived from `a`
    /// (MODEL.md [I-18]).
    pub fn set_human_anthropometry(&mut self, a: Anthropometry) {
        self.human = a.leg();
        self.human_anthropometry = Some(a);
    }

    /// The anthropometry the wearer's leg was derived from, while it still describes
    /// `human` (`None` for a wearer given by segment values, or once `human` was changed
    /// after the derivation). The scenario's TOML then gives the wearer in that form.
    pub fn human_anthropometry(&self) -> Option<Anthropometry> {
        self.human_anthropometry.filter(|a| a.leg() == self.human)
    }
}

/// `[model]` as written in a file (and as [`Scenario::to_toml_string`] writes it).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct ModelFile {
    gravity_m_s2: f64,
    coriolis: CoriolisForm,
    human: HumanLeg,
    #[serde(deserialize_with = "deserialize_exo_leg")]
    exo: LegParams,
    strap: StrapParams,
    friction: FrictionParams,
}

impl Default for ModelFile {
    fn default() -> Self {
        ModelParams::default().into()
    }
}

impl From<ModelFile> for ModelParams {
    fn from(f: ModelFile) -> Self {
        Self {
            gravity_m_s2: f.gravity_m_s2,
            coriolis: f.coriolis,
            human: f.human.leg,
            human_anthropometry: f.human.anthropometry,
            exo: f.exo,
            strap: f.strap,
            friction: f.friction,
        }
    }
}

impl From<ModelParams> for ModelFile {
    fn from(m: ModelParams) -> Self {
        Self {
            gravity_m_s2: m.gravity_m_s2,
            coriolis: m.coriolis,
            human: HumanLeg { leg: m.human, anthropometry: m.human_anthropometry() },
            exo: m.exo,
            strap: m.strap,
            friction: m.friction,
        }
    }
}

/// The wearer's leg and, if it was given that way, its anthropometry.
#[derive(Clone, Serialize, Deserialize)]
#[serde(try_from = "HumanTable", into = "HumanTable")]
struct HumanLeg {
    leg: LegParams,
    anthropometry: Option<Anthropometry>,
}

/// `[model.human]` as written in a file: segment keys (any of the eight; the others keep
/// Table 2) or anthropometry (`body_mass_kg`, `height_m`, `sex`, all three), never both.
#[derive(Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct HumanTable {
    #[serde(skip_serializing_if = "Option::is_none")]
    thigh_length_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    thigh_com_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    thigh_mass_kg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    thigh_inertia_kg_m2: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    shank_length_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    shank_com_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    shank_mass_kg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    shank_inertia_kg_m2: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    body_mass_kg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    height_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    sex: Option<Sex>,
}

impl TryFrom<HumanTable> for HumanLeg {
    type Error = String;

    fn try_from(t: HumanTable) -> Result<Self, String> {
        let segment = PartialLeg {
            thigh_length_m: t.thigh_length_m,
            thigh_com_m: t.thigh_com_m,
            thigh_mass_kg: t.thigh_mass_kg,
            thigh_inertia_kg_m2: t.thigh_inertia_kg_m2,
            shank_length_m: t.shank_length_m,
            shank_com_m: t.shank_com_m,
            shank_mass_kg: t.shank_mass_kg,
            shank_inertia_kg_m2: t.shank_inertia_kg_m2,
        };
        let given = |keys: &[(&'static str, bool)]| -> Vec<&'static str> {
            keys.iter().filter(|(_, g)| *g).map(|(k, _)| *k).collect()
        };
        let anthropometric = given(&[
            ("body_mass_kg", t.body_mass_kg.is_some()),
            ("height_m", t.height_m.is_some()),
            ("sex", t.sex.is_some()),
        ]);
        if anthropometric.is_empty() {
            return Ok(Self { leg: segment.over(LegParams::HUMAN), anthropometry: None });
        }
        let segment_keys = given(&segment.given());
        let list = |keys: &[&str]| keys.iter().map(|k| format!("`model.human.{k}`")).collect::<Vec<_>>().join(", ");
        if !segment_keys.is_empty() {
            return Err(format!(
                "{} (anthropometry) and {} (segment values) cannot be given together: give the wearer either by \
                 body_mass_kg, height_m and sex, or by segment keys (MODEL.md [I-18])",
                list(&anthropometric),
                list(&segment_keys)
            ));
        }
        match (t.body_mass_kg, t.height_m, t.sex) {
            (Some(body_mass_kg), Some(height_m), Some(sex)) => {
                let a = Anthropometry { body_mass_kg, height_m, sex };
                Ok(Self { leg: a.leg(), anthropometry: Some(a) })
            }
            _ => {
                let missing = given(&[
                    ("body_mass_kg", t.body_mass_kg.is_none()),
                    ("height_m", t.height_m.is_none()),
                    ("sex", t.sex.is_none()),
                ]);
                Err(format!(
                    "{} missing: a wearer from anthropometry needs `model.human.body_mass_kg`, `model.human.height_m` \
                     and `model.human.sex` (\"female\" or \"male\"; de Leva's tables differ)",
                    list(&missing)
                ))
            }
        }
    }
}

impl From<HumanLeg> for HumanTable {
    fn from(h: HumanLeg) -> Self {
        match h.anthropometry {
            Some(a) => Self {
                body_mass_kg: Some(a.body_mass_kg),
                height_m: Some(a.height_m),
                sex: Some(a.sex),
                ..Self::default()
            },
            None => Self {
                thigh_length_m: Some(h.leg.thigh_length_m),
                thigh_com_m: Some(h.leg.thigh_com_m),
                thigh_mass_kg: Some(h.leg.thigh_mass_kg),
                thigh_inertia_kg_m2: Some(h.leg.thigh_inertia_kg_m2),
                shank_length_m: Some(h.leg.shank_length_m),
                shank_com_m: Some(h.leg.shank_com_m),
                shank_mass_kg: Some(h.leg.shank_mass_kg),
                shank_inertia_kg_m2: Some(h.leg.shank_inertia_kg_m2),
                ..Self::default()
            },
        }
    }
}

/// One 2-DOF leg (thigh + shank). Table 2; the inertias are about each segment's own
/// centre of mass (MODEL.md [I-2]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegParams {
    /// Thigh length L1 (hip to knee), m. Human 0.38, exo 0.38.
    pub thigh_length_m: f64,
    /// Hip to thigh centre of mass l1, m. Human 0.25, exo 0.25.
    pub thigh_com_m: f64,
    /// Thigh mass m1, kg. Human 8.171, exo 1.173.
    pub thigh_mass_kg: f64,
    /// Thigh inertia J1 about its centre of mass, kg·m². Human 0.123, exo 0.016.
    pub thigh_inertia_kg_m2: f64,
    /// Shank length L2, m (not used by the dynamics). Human 0.46, exo 0.39.
    pub shank_length_m: f64,
    /// Knee to shank centre of mass l2, m. Human 0.20, exo 0.20.
    pub shank_com_m: f64,
    /// Shank mass m2, kg. Human 3.859, exo 0.853.
    pub shank_mass_kg: f64,
    /// Shank inertia J2 about its centre of mass, kg·m². Human 0.109, exo 0.008.
    pub shank_inertia_kg_m2: f64,
}

impl LegParams {
    /// The wearer of Table 2.
    pub const HUMAN: Self = Self {
        thigh_length_m: 0.38,
        thigh_com_m: 0.25,
        thigh_mass_kg: 8.171,
        thigh_inertia_kg_m2: 0.123,
        shank_length_m: 0.46,
        shank_com_m: 0.20,
        shank_mass_kg: 3.859,
        shank_inertia_kg_m2: 0.109,
    };
    /// The exoskeleton of Table 2.
    pub const EXO: Self = Self {
        thigh_length_m: 0.38,
        thigh_com_m: 0.25,
        thigh_mass_kg: 1.173,
        thigh_inertia_kg_m2: 0.016,
        shank_length_m: 0.39,
        shank_com_m: 0.20,
        shank_mass_kg: 0.853,
        shank_inertia_kg_m2: 0.008,
    };

    /// The same leg with masses and inertias multiplied by `scale` (lengths unchanged):
    /// the plant-only model mismatch of MODEL.md [I-13].
    pub fn scaled_mass(self, scale: f64) -> Self {
        Self {
            thigh_mass_kg: self.thigh_mass_kg * scale,
            thigh_inertia_kg_m2: self.thigh_inertia_kg_m2 * scale,
            shank_mass_kg: self.shank_mass_kg * scale,
            shank_inertia_kg_m2: self.shank_inertia_kg_m2 * scale,
            ..self
        }
    }
}

/// A leg table as written in a file: every key optional, unknown keys refused.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PartialLeg {
    thigh_length_m: Option<f64>,
    thigh_com_m: Option<f64>,
    thigh_mass_kg: Option<f64>,
    thigh_inertia_kg_m2: Option<f64>,
    shank_length_m: Option<f64>,
    shank_com_m: Option<f64>,
    shank_mass_kg: Option<f64>,
    shank_inertia_kg_m2: Option<f64>,
}

impl PartialLeg {
    /// Each key with whether the file gave it.
    fn given(&self) -> [(&'static str, bool); 8] {
        [
            ("thigh_length_m", self.thigh_length_m.is_some()),
            ("thigh_com_m", self.thigh_com_m.is_some()),
            ("thigh_mass_kg", self.thigh_mass_kg.is_some()),
            ("thigh_inertia_kg_m2", self.thigh_inertia_kg_m2.is_some()),
            ("shank_length_m", self.shank_length_m.is_some()),
            ("shank_com_m", self.shank_com_m.is_some()),
            ("shank_mass_kg", self.shank_mass_kg.is_some()),
            ("shank_inertia_kg_m2", self.shank_inertia_kg_m2.is_some()),
        ]
    }

    fn over(self, base: LegParams) -> LegParams {
        LegParams {
            thigh_length_m: self.thigh_length_m.unwrap_or(base.thigh_length_m),
            thigh_com_m: self.thigh_com_m.unwrap_or(base.thigh_com_m),
            thigh_mass_kg: self.thigh_mass_kg.unwrap_or(base.thigh_mass_kg),
            thigh_inertia_kg_m2: self.thigh_inertia_kg_m2.unwrap_or(base.thigh_inertia_kg_m2),
            shank_length_m: self.shank_length_m.unwrap_or(base.shank_length_m),
            shank_com_m: self.shank_com_m.unwrap_or(base.shank_com_m),
            shank_mass_kg: self.shank_mass_kg.unwrap_or(base.shank_mass_kg),
            shank_inertia_kg_m2: self.shank_inertia_kg_m2.unwrap_or(base.shank_inertia_kg_m2),
        }
    }
}

fn deserialize_exo_leg<'de, D: serde::Deserializer<'de>>(d: D) -> Result<LegParams, D::Error> {
    Ok(PartialLeg::deserialize(d)?.over(LegParams::EXO))
}

/// Strap springs and dampers between human and exoskeleton (Eqs. 3–4, MODEL.md [I-3]).
/// Table 2 gives one K and one D; the same values serve both straps by default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StrapParams {
    /// Thigh strap stiffness K_hint, N/m. Default 500.
    pub thigh_stiffness_n_m: f64,
    /// Thigh strap damping D_hint, N·s/m. Default 1.25.
    pub thigh_damping_n_s_m: f64,
    /// Shank strap stiffness K_kint, N/m. Default 500.
    pub shank_stiffness_n_m: f64,
    /// Shank strap damping D_kint, N·s/m. Default 1.25.
    pub shank_damping_n_s_m: f64,
}

impl Default for StrapParams {
    fn default() -> Self {
        Self {
            thigh_stiffness_n_m: 500.0,
            thigh_damping_n_s_m: 1.25,
            shank_stiffness_n_m: 500.0,
            shank_damping_n_s_m: 1.25,
        }
    }
}

/// Stribeck friction of each exoskeleton joint (Eq. 19, MODEL.md [I-6]); the same
/// values for hip and knee. The literal reading of the paper is
/// `stribeck_exponent = -1.38`, `stribeck_velocity_rad_s = 107.17`
/// (`scenarios/variants/literal-friction.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrictionParams {
    /// Coulomb level f_c, N·m. Default 4.27.
    pub coulomb_nm: f64,
    /// Static (break-away) level f_s, N·m. Default 11.55.
    pub static_nm: f64,
    /// Viscous coefficient f_v, N·m·s/rad (dissipative sign, MODEL.md [I-6]). Default 0.067.
    pub viscous_nm_s_rad: f64,
    /// Stribeck velocity θ_s, rad/s. Default 1.8705 (= 107.17 °/s).
    pub stribeck_velocity_rad_s: f64,
    /// Stribeck exponent α. Default +1.38.
    pub stribeck_exponent: f64,
    /// ε of the smoothed sign tanh(v/ε), rad/s, in the plant and every model-based
    /// compensation. Default 0.02.
    pub sign_smoothing_rad_s: f64,
}

impl Default for FrictionParams {
    fn default() -> Self {
        Self {
            coulomb_nm: 4.27,
            static_nm: 11.55,
            viscous_nm_s_rad: 0.067,
            stribeck_velocity_rad_s: 107.17 * std::f64::consts::PI / 180.0,
            stribeck_exponent: 1.38,
            sign_smoothing_rad_s: 0.02,
        }
    }
}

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
    /// The file's fitted series, filled by [`Scenario::resolve`] (never in a file).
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

/// How the required torque τ_crt of Eq. (15) is computed (MODEL.md [I-4]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RequiredTorque {
    /// Computed-torque form with PD feedback on q_d − q_h (default).
    ComputedTorque,
    /// Plain inverse dynamics on the reference (variant "pure inverse dynamics").
    PureInverseDynamics,
}

/// Start-up ramp of the patient's participation (MODEL.md [I-9]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ramp {
    /// r(t) = (1 − cos(π t / T_r)) / 2 for t < T_r, then 1 (default).
    Cosine,
    /// r(t) = 1 from t = 0 (variant "no ramp").
    None,
}

/// The simulated wearer (MODEL.md [I-4], [I-9]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PatientParams {
    /// Form of the required torque τ_crt. Default `computed-torque`.
    pub required_torque: RequiredTorque,
    /// Position gain K_P of the computed-torque form, 1/s². Default 100.
    pub kp_1_s2: f64,
    /// Velocity gain K_D of the computed-torque form, 1/s. Default 20.
    pub kd_1_s: f64,
    /// Participation ramp. Default `cosine`.
    pub ramp: Ramp,
    /// Ramp duration T_r, s. Default 0.5.
    pub ramp_s: f64,
}

impl Default for PatientParams {
    fn default() -> Self {
        Self {
            required_torque: RequiredTorque::ComputedTorque,
            kp_1_s2: 100.0,
            kd_1_s: 20.0,
            ramp: Ramp::Cosine,
            ramp_s: 0.5,
        }
    }
}

/// Time discretisation of the HTMO (MODEL.md [I-5]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObserverDiscretisation {
    /// Trapezoidal (Tustin) rule (default).
    Tustin,
    /// Forward Euler (variant).
    Euler,
}

/// The HTMO (Eqs. 9–14, MODEL.md [I-5]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverParams {
    /// Observer gain ℓ per joint [hip, knee], 1/s. Default [100, 100] (variants 50, 200).
    pub ell_1_s: [f64; 2],
    /// Discretisation. Default `tustin`.
    pub discretisation: ObserverDiscretisation,
    /// Time constant of an optional first-order low-pass on T_o, s; 0 = off (default).
    pub output_lowpass_s: f64,
}

impl Default for ObserverParams {
    fn default() -> Self {
        Self { ell_1_s: [100.0, 100.0], discretisation: ObserverDiscretisation::Tustin, output_lowpass_s: 0.0 }
    }
}

/// How the target trajectory q_ed is advanced between samples (MODEL.md [I-10]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetIntegrator {
    /// RK4 (2 × Δt/2) with first-order-hold inputs (default).
    Rk4Foh,
    /// q_ed += Δt · q̇_ed (variant "Euler Eq. 17").
    Euler,
}

/// Target trajectory and the tracking laws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    /// τ_con = u − τ_Je (true, default) or τ_con = u (variant), MODEL.md [I-8].
    pub interaction_feedforward: bool,
    /// Integrator of Eq. (17). Default `rk4-foh`.
    pub target_integrator: TargetIntegrator,
    /// Time constant of the low-pass on the finite-difference q̈_ed, s. Default 0.005.
    pub target_accel_filter_s: f64,
    /// APC gains.
    pub apc: ApcParams,
    /// LQR weights and the paper's printed gains.
    pub lqr: LqrParams,
    /// AANSMC gains.
    pub aansmc: AansmcParams,
    /// The device-grade APC (`apc-robust`, MODEL.md [I-15]).
    pub apc_robust: ApcRobustParams,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            interaction_feedforward: true,
            target_integrator: TargetIntegrator::Rk4Foh,
            target_accel_filter_s: 0.005,
            apc: ApcParams::default(),
            lqr: LqrParams::default(),
            aansmc: AansmcParams::default(),
            apc_robust: ApcRobustParams::default(),
        }
    }
}

/// APC gains (Eqs. 27–32, MODEL.md [I-7]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ApcParams {
    /// Hip position gain k_ph, N·m/rad. Default 500.
    pub kp_hip_nm_rad: f64,
    /// Hip velocity gain k_dh, N·m·s/rad. Default 50.
    pub kd_hip_nm_s_rad: f64,
    /// Knee position gain k_pk, N·m/rad. Default 100.
    pub kp_knee_nm_rad: f64,
    /// Knee velocity gain k_dk, N·m·s/rad. Default 25.
    pub kd_knee_nm_s_rad: f64,
    /// Hip adaptation weights Π_h (diagonal, 5 entries). Default [1e4, 1e4, 1e3, 1e2, 1e3].
    pub pi_hip: [f64; 5],
    /// Knee adaptation weights Π_k (diagonal, 4 entries). Default [10, 10, 10, 10].
    pub pi_knee: [f64; 4],
}

impl Default for ApcParams {
    fn default() -> Self {
        Self {
            kp_hip_nm_rad: 500.0,
            kd_hip_nm_s_rad: 50.0,
            kp_knee_nm_rad: 100.0,
            kd_knee_nm_s_rad: 25.0,
            pi_hip: [1e4, 1e4, 1e3, 1e2, 1e3],
            pi_knee: [10.0; 4],
        }
    }
}

/// LQR (Eqs. 35–37, MODEL.md [I-11]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LqrParams {
    /// State weight Q = diag(q) for x = [e1, e2, ė1, ė2]. Default [2000, 2000, 2, 2].
    pub q_diag: [f64; 4],
    /// Input weight R = diag(r). Default [0.1, 0.1].
    pub r_diag: [f64; 2],
    /// The gains printed in the paper (used by `lqr-paper`), rows = joints.
    pub paper_gains: [[f64; 4]; 2],
}

impl Default for LqrParams {
    fn default() -> Self {
        Self {
            q_diag: [2000.0, 2000.0, 2.0, 2.0],
            r_diag: [0.1, 0.1],
            paper_gains: [[5458.8, 1.6, 0.51, 0.28], [0.15, 1045.3, -0.3, 0.75]],
        }
    }
}

/// AANSMC gains (Eq. 38, MODEL.md [I-12]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AansmcParams {
    /// K_p = diag, 1/s². Default [850, 660].
    pub kp_1_s2: [f64; 2],
    /// K_v = diag, 1/s. Default [5, 20].
    pub kv_1_s: [f64; 2],
    /// ρ = diag, rad/s². Default [0.5, 0.5].
    pub rho_rad_s2: [f64; 2],
}

impl Default for AansmcParams {
    fn default() -> Self {
        Self { kp_1_s2: [850.0, 660.0], kv_1_s: [5.0, 20.0], rho_rad_s2: [0.5, 0.5] }
    }
}

/// How `apc-robust` sets its feedback gains (MODEL.md [I-15]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GainDesign {
    /// K_p = M̂_e ω², K_d = M̂_e 2ζω: every direction of the exoskeleton gets the
    /// bandwidth ω, whatever its inertia (default).
    Sampled,
    /// The paper's diagonal gains of `[controller.apc]` (ablation).
    Paper,
}

/// Where `apc-robust`'s regressor is evaluated (MODEL.md [I-15]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RegressorInput {
    /// On the target (q_ed, q̇_ed, q̈_ed): no measured signal in the feed-forward (default).
    Desired,
    /// On the measured exoskeleton state, as the paper's Eq. (25) (ablation).
    Measured,
}

/// The device-grade APC (`apc-robust`): the APC of Eqs. (27)–(32) with its structure
/// kept and each change a key (MODEL.md [I-15]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ApcRobustParams {
    /// Feedback gain design. Default `sampled`.
    pub gains: GainDesign,
    /// Tracking bandwidth ω / 2π of the `sampled` design [hip, knee] with clean
    /// readings, Hz. Default [22, 25].
    pub bandwidth_hz: [f64; 2],
    /// The same with noisy readings (scheduled by the estimator's measured noise,
    /// `estimator.schedule_noise_rad`), Hz. Default [16, 18].
    pub bandwidth_noisy_hz: [f64; 2],
    /// Damping ratio ζ of the `sampled` design. Default 0.8.
    pub damping_ratio: f64,
    /// Regressor input. Default `desired`.
    pub regressor: RegressorInput,
    /// ε of the regressor's friction sign tanh(q̇_ed / ε), rad/s. Default 0.05.
    pub friction_sign_smoothing_rad_s: f64,
    /// Hip adaptation weights Π_h (diagonal). Default the paper's [1e4, 1e4, 1e3, 1e2, 1e3].
    pub pi_hip: [f64; 5],
    /// Knee adaptation weights Π_k (diagonal). Default the paper's [10, 10, 10, 10].
    pub pi_knee: [f64; 4],
    /// σ-modification: the estimates leak towards their initial values at this rate,
    /// 1/s; 0 = off. Default 0.05.
    pub leakage_1_s: f64,
    /// Dead zone on the velocity error driving the adaptation, rad/s; 0 = off.
    /// Default 0.01.
    pub dead_zone_rad_s: f64,
    /// Projection: every estimate stays within [lo, hi] × its initial value; [0, ∞]
    /// would be no projection. Default [0.5, 2].
    pub estimate_bounds: [f64; 2],
    /// Time constant of a first-order low-pass on τ_Jhd before Eq. (17), s; 0 = off.
    /// Default 0.
    pub tau_jhd_lowpass_s: f64,
    /// Bandwidth of the target shaper: Eq. (17)'s q_ed through the same white-jerk
    /// filter as the estimator, whose outputs (q_ed, q̇_ed, q̈_ed) the law tracks, Hz;
    /// 0 = off (the law takes Eq. (17)'s rate and the filtered difference). Default 15.
    pub target_filter_hz: f64,
    /// λ of the Tikhonov-regularised solve of Eq. (17), N·m·s/rad; 0 = the paper's
    /// solve. Γ's small singular value is ≈ 0.0075 (the strap's soft direction), its
    /// large one ≈ 0.5. Default 0.02.
    pub target_regularisation_nm_s_rad: f64,
    /// The feedback torque is the mean of this sample's and the previous one's (a zero
    /// at the Nyquist frequency, 500 Hz at 1 kHz), so no sample-to-sample alternation
    /// can pass the loop. Default true.
    pub nyquist_zero: bool,
    /// After the plant held the exoskeleton (safe mode), the target catches up with
    /// Eq. (17)'s q_ed at most this fast relative to the wearer [hip, knee], rad/s (Eq. 17
    /// alone would pull it from the held pose at K/D = 400 1/s, and the exoskeleton
    /// over-speeds on re-arming); once caught up (1 mrad) it follows freely.
    /// Default [0.25, 0.25].
    pub target_speed_rad_s: [f64; 2],
}

impl Default for ApcRobustParams {
    fn default() -> Self {
        Self {
            gains: GainDesign::Sampled,
            bandwidth_hz: [22.0, 25.0],
            bandwidth_noisy_hz: [16.0, 18.0],
            damping_ratio: 0.8,
            regressor: RegressorInput::Desired,
            friction_sign_smoothing_rad_s: 0.05,
            pi_hip: [1e4, 1e4, 1e3, 1e2, 1e3],
            pi_knee: [10.0; 4],
            leakage_1_s: 0.05,
            dead_zone_rad_s: 0.01,
            estimate_bounds: [0.5, 2.0],
            tau_jhd_lowpass_s: 0.0,
            target_filter_hz: 15.0,
            target_regularisation_nm_s_rad: 0.05,
            nyquist_zero: true,
            target_speed_rad_s: [0.25, 0.25],
        }
    }
}

/// When the joint-state estimator runs (MODEL.md [I-15]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorMode {
    /// On for `apc-robust`, off for the paper's laws (default).
    Auto,
    /// On for every controller.
    On,
    /// Off for every controller.
    Off,
}

/// The joint-state estimator: a steady-state Kalman filter per joint angle on a
/// white-jerk model (`exo_shared::estimator`, MODEL.md [I-15]), set by its bandwidth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorParams {
    /// When it runs. Default `auto`.
    pub mode: EstimatorMode,
    /// Bandwidth of the wearer's angle filters with clean readings (the observer's: the
    /// HTMO's input, filtered consistently, MODEL.md [I-15]), Hz. Default 8.
    pub human_bandwidth_hz: f64,
    /// The same with noisy readings (scheduled like the exoskeleton's), Hz. Default 2.
    pub human_bandwidth_noisy_hz: f64,
    /// Bandwidth of the controller's own wearer filters (for τ_crt and Eq. 17, which
    /// need the wearer's motion with little lag), Hz. Default 5.
    pub controller_human_bandwidth_hz: f64,
    /// Bandwidth of the exoskeleton's angle filters with clean readings, Hz. Default 60.
    pub exo_bandwidth_hz: f64,
    /// Bandwidth of the exoskeleton's angle filters with noisy readings, Hz. Default 26.
    pub exo_bandwidth_noisy_hz: f64,
    /// The measured reading noise (rad, standard deviation, estimated from the wearer's
    /// angles) at which the clean and the noisy settings apply [clean, noisy]; in
    /// between they are blended on a log scale. Default [1e-5, 1e-4].
    pub schedule_noise_rad: [f64; 2],
    /// The controller's exoskeleton filters predict with the nominal exoskeleton model
    /// under the torque it applied (true, default) or kinematically (false).
    pub exo_model: bool,
    /// ε of the friction sign tanh(q̇/ε) in that prediction, rad/s. Default 0.05 (the
    /// plant's 0.02 turned the estimate's noise near zero velocity into chatter).
    pub friction_sign_smoothing_rad_s: f64,
}

impl Default for EstimatorParams {
    fn default() -> Self {
        Self {
            mode: EstimatorMode::Auto,
            human_bandwidth_hz: 8.0,
            human_bandwidth_noisy_hz: 2.0,
            controller_human_bandwidth_hz: 5.0,
            exo_bandwidth_hz: 60.0,
            exo_bandwidth_noisy_hz: 26.0,
            schedule_noise_rad: [1e-5, 1e-4],
            exo_model: true,
            friction_sign_smoothing_rad_s: 0.05,
        }
    }
}

/// Plant integration and plant-only model mismatch (MODEL.md [I-13]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantParams {
    /// RK4 sub-step h, s; must divide the control period. Default 40e-6 (25 per ms).
    pub substep_s: f64,
    /// Factor on the human's masses and inertias in the plant only. Default 1.
    pub human_mass_scale: f64,
    /// Factor on the exoskeleton's masses and inertias in the plant only. Default 1.
    pub exo_mass_scale: f64,
    /// A state component beyond this magnitude (rad, rad/s) counts as divergence
    /// (MODEL.md [I-14]). Default 1e4.
    pub divergence_limit: f64,
}

impl Default for PlantParams {
    fn default() -> Self {
        Self { substep_s: 40e-6, human_mass_scale: 1.0, exo_mass_scale: 1.0, divergence_limit: 1e4 }
    }
}

/// Where measured joint velocities come from (MODEL.md [I-13]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VelocitySource {
    /// The true velocities (default: ideal sensors).
    Exact,
    /// A dirty derivative (first-order filtered finite difference) of the measured angles.
    DirtyDerivative,
}

/// Measurement model (MODEL.md [I-13]). The default is ideal sensors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorParams {
    /// Standard deviation of the Gaussian noise on every measured joint angle, rad.
    /// Default 0 (no noise).
    pub angle_noise_std_rad: f64,
    /// Seed of the noise generator (same seed → same noise). Default 1.
    pub noise_seed: u64,
    /// Velocity measurement. Default `exact`.
    pub velocity: VelocitySource,
    /// Time constant of the dirty derivative, s. Default 0.002.
    pub velocity_filter_s: f64,
    /// Counts per revolution of the joint encoders (MODEL.md [I-16]): every measured
    /// angle is the noisy angle rounded to the grid of Δ = 2π / counts rad (65 536 →
    /// 9.6e-5 rad per count). 0 to 4 294 967 296 (32 bits); default 0: continuous, no
    /// quantisation. An integer; signed so that a negative value is refused by name.
    pub encoder_counts_per_rev: i64,
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            angle_noise_std_rad: 0.0,
            noise_seed: 1,
            velocity: VelocitySource::Exact,
            velocity_filter_s: 0.002,
            encoder_counts_per_rev: 0,
        }
    }
}

/// Deadlines, budgets and the miss policy of the multi-process pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineParams {
    /// Time from the start of a plant cycle (state published) within which the
    /// command answering it must arrive, µs; must be below the period. Default 500.
    pub command_budget_us: f64,
    /// The observer's own compute budget per sample, µs. Default 200.
    pub observer_budget_us: f64,
    /// The controller's own compute budget per sample, µs. Default 300.
    pub controller_budget_us: f64,
    /// A plant cycle whose timer wakes later than this after its nominal start counts
    /// as a late start, µs. Default 200.
    pub late_start_us: f64,
    /// Consecutive missing cycles after which the plant enters safe mode; fewer are
    /// bridged by holding the last good command. Default 3.
    pub safe_after_misses: u32,
    /// Consecutive fresh, settled commands that re-arm the plant after safe mode.
    /// Default 100 (100 ms).
    pub rearm_after_cycles: u32,
    /// Ramp from the applied torque to the safe torque on entering safe mode, s.
    /// Default 0.01: the last tracking torque, held open loop, accelerates the joint
    /// (a 50 ms ramp let a 22-cycle outage drive the knee to 6.4 rad/s; see
    /// tests/tests/outage.rs).
    pub safe_ramp_s: f64,
    /// Ramp from the safe torque back to the controller's on re-arming, s. Default 0.05.
    pub rearm_ramp_s: f64,
    /// Joint damping of the safe torque τ_safe = G_e(q_e) − d q̇_e, N·m·s/rad, [hip, knee].
    /// Default [2.0, 1.0].
    pub safe_damping_nm_s_rad: [f64; 2],
    /// Commands a (re)started controller flags as settling (not counted for re-arming),
    /// and samples an observer needs after (re)start to settle. Default 50.
    pub settle_cycles: u32,
    /// How long the plant waits for its peers (observer, controller) to be ready, s.
    /// Default 30.
    pub ready_timeout_s: f64,
    /// Lock-step: how long the plant waits for one command before giving up, s.
    /// Default 10.
    pub lockstep_timeout_s: f64,
}

impl Default for PipelineParams {
    fn default() -> Self {
        Self {
            command_budget_us: 500.0,
            observer_budget_us: 200.0,
            controller_budget_us: 300.0,
            late_start_us: 200.0,
            safe_after_misses: 3,
            rearm_after_cycles: 100,
            safe_ramp_s: 0.01,
            rearm_ramp_s: 0.05,
            safe_damping_nm_s_rad: [2.0, 1.0],
            settle_cycles: 50,
            ready_timeout_s: 30.0,
            lockstep_timeout_s: 10.0,
        }
    }
}

/// The safety envelope of the plant's actuator path (defaults and their sources are in
/// `plant/src/envelope.rs` and the README).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyParams {
    /// Torque limit per joint [hip, knee], N·m (the applied torque is clamped). Default [60, 60].
    pub torque_limit_nm: [f64; 2],
    /// Slew limit per joint, N·m/s. Default [50 000, 50 000] (50 N·m per 1 ms cycle).
    pub slew_limit_nm_s: [f64; 2],
    /// Commands beyond this are invalid (treated as missing), N·m; ≥ the torque limit.
    /// Default [180, 180].
    pub command_range_nm: [f64; 2],
    /// Exoskeleton hip range of motion [min, max], rad (90° = thigh hanging).
    /// Default [1.05, 3.67] (60°–210°).
    pub hip_range_rad: [f64; 2],
    /// Exoskeleton knee range of motion [min, max], rad (negative = flexion).
    /// Default [−2.09, 0.05].
    pub knee_range_rad: [f64; 2],
    /// Exoskeleton joint velocity limit [hip, knee], rad/s. Default [5, 6].
    pub velocity_limit_rad_s: [f64; 2],
    /// Beyond the range of motion by more than this is fatal (stop), rad. Default 0.17.
    pub hard_margin_rad: f64,
    /// Non-fatal envelope faults (range, velocity) within `escalate_window_s` that make a
    /// fatal one. Default 3.
    pub escalate_after: u32,
    /// The escalation window, s. Default 10.
    pub escalate_window_s: f64,
}

impl Default for SafetyParams {
    fn default() -> Self {
        Self {
            torque_limit_nm: [60.0, 60.0],
            slew_limit_nm_s: [50_000.0, 50_000.0],
            command_range_nm: [180.0, 180.0],
            hip_range_rad: [1.05, 3.67],
            knee_range_rad: [-2.09, 0.05],
            velocity_limit_rad_s: [5.0, 6.0],
            hard_margin_rad: 0.17,
            escalate_after: 3,
            escalate_window_s: 10.0,
        }
    }
}

/// Why a scenario was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario file {path}: {reason}")]
    Read {
        /// The file.
        path: String,
        /// The OS error.
        reason: String,
    },
    /// The TOML did not parse or had unknown keys / wrong types.
    #[error("scenario {origin}: {message}")]
    Parse {
        /// File name or "<string>".
        origin: String,
        /// The parser's message (names the key).
        message: String,
    },
    /// The gait file of a `source = "file"` reference could not be used.
    #[error("scenario reference file {path}: {message}")]
    Reference {
        /// The gait file.
        path: String,
        /// What is wrong (names the column, row, time or limit).
        message: String,
    },
    /// A value is outside its allowed range.
    #[error("scenario key `{key}` = {value}: {allowed}")]
    Invalid {
        /// Dotted key name, e.g. `model.human.thigh_mass_kg`.
        key: String,
        /// The offending value, formatted.
        value: String,
        /// What is allowed.
        allowed: String,
    },
}

impl Scenario {
    /// Parses, validates and resolves a scenario from TOML text; a relative
    /// `reference.file.path` is relative to the current directory.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        Self::parse_in(text, origin, Path::new(""))
    }

    /// Reads, parses, validates and resolves a scenario file; a relative
    /// `reference.file.path` is relative to the scenario file's folder.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError::Read { path: path.display().to_string(), reason: e.to_string() })?;
        Self::parse_in(&text, &path.display().to_string(), path.parent().unwrap_or(Path::new("")))
    }

    fn parse_in(text: &str, origin: &str, base: &Path) -> Result<Self, ScenarioError> {
        let mut scenario: Scenario = toml::from_str(text)
            .map_err(|e| ScenarioError::Parse { origin: origin.to_owned(), message: e.to_string() })?;
        let file = &mut scenario.reference.file;
        if !file.path.is_empty() && Path::new(&file.path).is_relative() && !base.as_os_str().is_empty() {
            file.path = base.join(&file.path).display().to_string();
        }
        scenario.validate()?;
        scenario.resolve()?;
        Ok(scenario)
    }

    /// Reads and fits the gait file of a `source = "file"` reference (MODEL.md [I-17]) and
    /// checks that the fitted trajectory stays inside the safety envelope's range of
    /// motion; a no-op for the paper's series. Every scenario read from TOML is resolved;
    /// call this after building one in code with `source = "file"`.
    pub fn resolve(&mut self) -> Result<(), ScenarioError> {
        if self.reference.source != ReferenceSource::File {
            self.reference.fitted = None;
            return Ok(());
        }
        let path = Path::new(&self.reference.file.path);
        let (_, fit) = crate::model::gait_file::load(path, &self.reference.file)
            .map_err(|e| ScenarioError::Reference { path: self.reference.file.path.clone(), message: e.to_string() })?;
        self.reference.fitted = Some(fit);
        self.check_range_of_motion()
    }

    /// The fitted reference, sampled every millisecond over one cycle, against
    /// `safety.hip_range_rad` / `safety.knee_range_rad`: the error names the joint, the
    /// time and the limit.
    fn check_range_of_motion(&self) -> Result<(), ScenarioError> {
        let gait = crate::model::GaitReference::new(&self.reference);
        let limits = [("hip", self.safety.hip_range_rad), ("knee", self.safety.knee_range_rad)];
        let steps = (gait.period_s() / 1e-3).ceil() as usize;
        for k in 0..=steps {
            let t = k as f64 * 1e-3;
            let q = gait.at(t).q;
            for (j, (joint, [lo, hi])) in limits.into_iter().enumerate() {
                if !(q[j] >= lo && q[j] <= hi) {
                    let (bound, limit) = if q[j] < lo { ("below", lo) } else { ("above", hi) };
                    return Err(ScenarioError::Reference {
                        path: self.reference.file.path.clone(),
                        message: format!(
                            "the fitted {joint} angle {:.3} rad ({:.1}°) at t = {t:.3} s is {bound} the range of \
                             motion safety.{joint}_range_rad = [{lo}, {hi}] (limit {limit} rad, {:.1}°); \
                             check the column mapping (reference.file.{joint}_map_offset_deg / _map_sign)",
                            q[j],
                            q[j].to_degrees(),
                            limit.to_degrees()
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// One line on the fitted gait file for start-up logs: the file, samples, period,
    /// harmonics and the fit's RMS residual per joint; `None` for the paper's series.
    pub fn reference_summary(&self) -> Option<String> {
        let fit = self.reference.fitted.as_ref()?;
        let f = &self.reference.file;
        Some(format!(
            "reference {}: {} samples, period {:.3} s, {} harmonics, fit RMS residual hip {:.3}° ({}) knee {:.3}° ({})",
            f.path,
            fit.samples,
            fit.period_s,
            fit.series.n,
            fit.residual_deg[0],
            f.hip_column,
            fit.residual_deg[1],
            f.knee_column
        ))
    }

    /// The scenario as TOML (every key, for run directories and documentation).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises")
    }

    /// Whether the joint-state estimator runs for `controller` (MODEL.md [I-15]).
    pub fn estimator_active(&self, controller: ControllerKind) -> bool {
        match self.estimator.mode {
            EstimatorMode::Auto => controller == ControllerKind::ApcRobust,
            EstimatorMode::On => true,
            EstimatorMode::Off => false,
        }
    }

    /// Number of control samples in the run: duration / Δt, rounded.
    pub fn steps(&self) -> u64 {
        (self.run.duration_s / self.run.control_period_s).round() as u64
    }

    /// Number of plant sub-steps per control period.
    pub fn substeps(&self) -> u32 {
        (self.run.control_period_s / self.plant.substep_s).round() as u32
    }

    /// Checks every range a scenario must respect; the error names the key.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let mut v = Validator::default();
        let r = &self.run;
        v.range("run.patient", r.patient, 0.0, 1.0);
        v.positive("run.duration_s", r.duration_s);
        v.range("run.duration_s", r.duration_s, 0.0, 1e6);
        v.range("run.control_period_s", r.control_period_s, 1e-5, 0.1);
        let m = &self.model;
        v.positive("model.gravity_m_s2", m.gravity_m_s2);
        if let Some(a) = &m.human_anthropometry {
            v.range("model.human.body_mass_kg", a.body_mass_kg, 20.0, 250.0);
            v.range("model.human.height_m", a.height_m, 1.0, 2.3);
        }
        for (name, leg) in [("human", &m.human), ("exo", &m.exo)] {
            v.positive(&format!("model.{name}.thigh_length_m"), leg.thigh_length_m);
            v.positive(&format!("model.{name}.thigh_com_m"), leg.thigh_com_m);
            v.positive(&format!("model.{name}.thigh_mass_kg"), leg.thigh_mass_kg);
            v.positive(&format!("model.{name}.thigh_inertia_kg_m2"), leg.thigh_inertia_kg_m2);
            v.positive(&format!("model.{name}.shank_length_m"), leg.shank_length_m);
            v.positive(&format!("model.{name}.shank_com_m"), leg.shank_com_m);
            v.positive(&format!("model.{name}.shank_mass_kg"), leg.shank_mass_kg);
            v.positive(&format!("model.{name}.shank_inertia_kg_m2"), leg.shank_inertia_kg_m2);
        }
        let s = &m.strap;
        v.positive("model.strap.thigh_stiffness_n_m", s.thigh_stiffness_n_m);
        v.positive("model.strap.thigh_damping_n_s_m", s.thigh_damping_n_s_m);
        v.positive("model.strap.shank_stiffness_n_m", s.shank_stiffness_n_m);
        v.positive("model.strap.shank_damping_n_s_m", s.shank_damping_n_s_m);
        let f = &m.friction;
        v.non_negative("model.friction.coulomb_nm", f.coulomb_nm);
        v.non_negative("model.friction.static_nm", f.static_nm);
        v.non_negative("model.friction.viscous_nm_s_rad", f.viscous_nm_s_rad);
        v.positive("model.friction.stribeck_velocity_rad_s", f.stribeck_velocity_rad_s);
        v.finite("model.friction.stribeck_exponent", f.stribeck_exponent);
        v.positive("model.friction.sign_smoothing_rad_s", f.sign_smoothing_rad_s);
        let g = &self.reference;
        v.positive("reference.omega_rad_s", g.omega_rad_s);
        v.finite("reference.hip_offset_deg", g.hip_offset_deg);
        v.finite("reference.knee_offset_deg", g.knee_offset_deg);
        if g.source == ReferenceSource::File {
            let f = &g.file;
            if f.path.is_empty() {
                v.fail_text("reference.file.path", "\"\"", "must name the gait file when reference.source = \"file\"");
            }
            v.range(
                "reference.file.harmonics",
                f64::from(f.harmonics),
                1.0,
                crate::model::gait_file::MAX_HARMONICS as f64,
            );
            v.range("reference.file.hip_component", f64::from(f.hip_component), 0.0, 2.0);
            v.range("reference.file.knee_component", f64::from(f.knee_component), 0.0, 2.0);
            v.finite("reference.file.hip_map_offset_deg", f.hip_map_offset_deg);
            v.finite("reference.file.knee_map_offset_deg", f.knee_map_offset_deg);
            for (key, sign) in
                [("reference.file.hip_map_sign", f.hip_map_sign), ("reference.file.knee_map_sign", f.knee_map_sign)]
            {
                if sign != 1.0 && sign != -1.0 {
                    v.fail(key, sign, "must be 1 or -1");
                }
            }
            if let Some(t) = f.period_s {
                v.positive("reference.file.period_s", t);
            }
            v.positive("reference.file.max_fit_residual_deg", f.max_fit_residual_deg);
        }
        for (key, arr) in [
            ("reference.hip_sin_deg", &g.hip_sin_deg),
            ("reference.hip_cos_deg", &g.hip_cos_deg),
            ("reference.knee_sin_deg", &g.knee_sin_deg),
            ("reference.knee_cos_deg", &g.knee_cos_deg),
        ] {
            for (i, x) in arr.iter().enumerate() {
                v.finite(&format!("{key}[{i}]"), *x);
            }
        }
        let p = &self.patient;
        v.non_negative("patient.kp_1_s2", p.kp_1_s2);
        v.non_negative("patient.kd_1_s", p.kd_1_s);
        v.positive("patient.ramp_s", p.ramp_s);
        let o = &self.observer;
        for (i, ell) in o.ell_1_s.iter().enumerate() {
            v.positive(&format!("observer.ell_1_s[{i}]"), *ell);
        }
        v.non_negative("observer.output_lowpass_s", o.output_lowpass_s);
        let c = &self.controller;
        v.positive("controller.target_accel_filter_s", c.target_accel_filter_s);
        let a = &c.apc;
        v.positive("controller.apc.kp_hip_nm_rad", a.kp_hip_nm_rad);
        v.positive("controller.apc.kd_hip_nm_s_rad", a.kd_hip_nm_s_rad);
        v.positive("controller.apc.kp_knee_nm_rad", a.kp_knee_nm_rad);
        v.positive("controller.apc.kd_knee_nm_s_rad", a.kd_knee_nm_s_rad);
        for (i, x) in a.pi_hip.iter().enumerate() {
            v.positive(&format!("controller.apc.pi_hip[{i}]"), *x);
        }
        for (i, x) in a.pi_knee.iter().enumerate() {
            v.positive(&format!("controller.apc.pi_knee[{i}]"), *x);
        }
        let ar = &c.apc_robust;
        for j in 0..2 {
            v.range(
                &format!("controller.apc_robust.bandwidth_hz[{j}]"),
                ar.bandwidth_hz[j],
                0.01,
                0.25 / r.control_period_s,
            );
            v.range(
                &format!("controller.apc_robust.bandwidth_noisy_hz[{j}]"),
                ar.bandwidth_noisy_hz[j],
                0.01,
                0.25 / r.control_period_s,
            );
        }
        v.range("controller.apc_robust.damping_ratio", ar.damping_ratio, 0.05, 10.0);
        v.positive("controller.apc_robust.friction_sign_smoothing_rad_s", ar.friction_sign_smoothing_rad_s);
        for (i, x) in ar.pi_hip.iter().enumerate() {
            v.positive(&format!("controller.apc_robust.pi_hip[{i}]"), *x);
        }
        for (i, x) in ar.pi_knee.iter().enumerate() {
            v.positive(&format!("controller.apc_robust.pi_knee[{i}]"), *x);
        }
        v.non_negative("controller.apc_robust.leakage_1_s", ar.leakage_1_s);
        v.non_negative("controller.apc_robust.dead_zone_rad_s", ar.dead_zone_rad_s);
        v.range("controller.apc_robust.estimate_bounds[0]", ar.estimate_bounds[0], 0.0, 1.0);
        if ar.estimate_bounds[1].is_nan() || ar.estimate_bounds[1] < 1.0 {
            v.fail("controller.apc_robust.estimate_bounds[1]", ar.estimate_bounds[1], "must be ≥ 1 (or inf)");
        }
        v.non_negative("controller.apc_robust.tau_jhd_lowpass_s", ar.tau_jhd_lowpass_s);
        v.non_negative("controller.apc_robust.target_regularisation_nm_s_rad", ar.target_regularisation_nm_s_rad);
        for j in 0..2 {
            v.positive(&format!("controller.apc_robust.target_speed_rad_s[{j}]"), ar.target_speed_rad_s[j]);
        }
        if ar.target_filter_hz != 0.0 {
            v.range("controller.apc_robust.target_filter_hz", ar.target_filter_hz, 0.1, 0.5 / r.control_period_s);
        }
        let l = &c.lqr;
        for (i, x) in l.q_diag.iter().enumerate() {
            v.non_negative(&format!("controller.lqr.q_diag[{i}]"), *x);
        }
        for (i, x) in l.r_diag.iter().enumerate() {
            v.positive(&format!("controller.lqr.r_diag[{i}]"), *x);
        }
        for (i, row) in l.paper_gains.iter().enumerate() {
            for (j, x) in row.iter().enumerate() {
                v.finite(&format!("controller.lqr.paper_gains[{i}][{j}]"), *x);
            }
        }
        let s = &c.aansmc;
        for i in 0..2 {
            v.positive(&format!("controller.aansmc.kp_1_s2[{i}]"), s.kp_1_s2[i]);
            v.positive(&format!("controller.aansmc.kv_1_s[{i}]"), s.kv_1_s[i]);
            v.non_negative(&format!("controller.aansmc.rho_rad_s2[{i}]"), s.rho_rad_s2[i]);
        }
        let pl = &self.plant;
        v.range("plant.substep_s", pl.substep_s, 1e-7, r.control_period_s);
        v.positive("plant.human_mass_scale", pl.human_mass_scale);
        v.positive("plant.exo_mass_scale", pl.exo_mass_scale);
        v.positive("plant.divergence_limit", pl.divergence_limit);
        if v.first.is_none() && pl.substep_s > 0.0 {
            let n = r.control_period_s / pl.substep_s;
            if (n - n.round()).abs() > 1e-9 * n.max(1.0) {
                v.fail(
                    "plant.substep_s",
                    pl.substep_s,
                    "must divide run.control_period_s into a whole number of sub-steps",
                );
            }
        }
        let pp = &self.pipeline;
        let period_us = r.control_period_s * 1e6;
        v.range("pipeline.command_budget_us", pp.command_budget_us, 1.0, period_us * 0.999_999);
        v.range("pipeline.observer_budget_us", pp.observer_budget_us, 1.0, period_us * 0.999_999);
        v.range("pipeline.controller_budget_us", pp.controller_budget_us, 1.0, period_us * 0.999_999);
        v.range("pipeline.late_start_us", pp.late_start_us, 1.0, 1e6);
        v.range("pipeline.safe_after_misses", f64::from(pp.safe_after_misses), 1.0, 1000.0);
        v.range("pipeline.rearm_after_cycles", f64::from(pp.rearm_after_cycles), 1.0, 1e6);
        v.range("pipeline.safe_ramp_s", pp.safe_ramp_s, 0.0, 10.0);
        v.range("pipeline.rearm_ramp_s", pp.rearm_ramp_s, 0.0, 10.0);
        for (i, d) in pp.safe_damping_nm_s_rad.iter().enumerate() {
            v.range(&format!("pipeline.safe_damping_nm_s_rad[{i}]"), *d, 0.0, 100.0);
        }
        v.range("pipeline.settle_cycles", f64::from(pp.settle_cycles), 0.0, 1e6);
        v.range("pipeline.ready_timeout_s", pp.ready_timeout_s, 0.1, 3600.0);
        v.range("pipeline.lockstep_timeout_s", pp.lockstep_timeout_s, 0.1, 3600.0);
        let sf = &self.safety;
        for j in 0..2 {
            v.positive(&format!("safety.torque_limit_nm[{j}]"), sf.torque_limit_nm[j]);
            v.positive(&format!("safety.slew_limit_nm_s[{j}]"), sf.slew_limit_nm_s[j]);
            v.positive(&format!("safety.command_range_nm[{j}]"), sf.command_range_nm[j]);
            if v.first.is_none() && sf.command_range_nm[j] < sf.torque_limit_nm[j] {
                v.fail(
                    &format!("safety.command_range_nm[{j}]"),
                    sf.command_range_nm[j],
                    "must be ≥ safety.torque_limit_nm",
                );
            }
            v.positive(&format!("safety.velocity_limit_rad_s[{j}]"), sf.velocity_limit_rad_s[j]);
        }
        for (key, r) in [("safety.hip_range_rad", sf.hip_range_rad), ("safety.knee_range_rad", sf.knee_range_rad)] {
            v.finite(&format!("{key}[0]"), r[0]);
            v.finite(&format!("{key}[1]"), r[1]);
            if v.first.is_none() && r[0] >= r[1] {
                v.fail(key, r[0], "needs [min, max] with min < max");
            }
        }
        v.non_negative("safety.hard_margin_rad", sf.hard_margin_rad);
        v.range("safety.escalate_after", f64::from(sf.escalate_after), 1.0, 1e6);
        v.positive("safety.escalate_window_s", sf.escalate_window_s);
        let se = &self.sensor;
        v.non_negative("sensor.angle_noise_std_rad", se.angle_noise_std_rad);
        v.positive("sensor.velocity_filter_s", se.velocity_filter_s);
        // At most a 32-bit encoder (2^32 counts per revolution).
        v.range("sensor.encoder_counts_per_rev", se.encoder_counts_per_rev as f64, 0.0, 4_294_967_296.0);
        let es = &self.estimator;
        let nyquist_hz = 0.5 / r.control_period_s;
        v.range("estimator.human_bandwidth_hz", es.human_bandwidth_hz, 0.1, nyquist_hz);
        v.range("estimator.human_bandwidth_noisy_hz", es.human_bandwidth_noisy_hz, 0.1, nyquist_hz);
        v.range("estimator.exo_bandwidth_hz", es.exo_bandwidth_hz, 0.1, nyquist_hz);
        v.positive("estimator.friction_sign_smoothing_rad_s", es.friction_sign_smoothing_rad_s);
        v.range("estimator.controller_human_bandwidth_hz", es.controller_human_bandwidth_hz, 0.1, nyquist_hz);
        v.range("estimator.exo_bandwidth_noisy_hz", es.exo_bandwidth_noisy_hz, 0.1, nyquist_hz);
        v.positive("estimator.schedule_noise_rad[0]", es.schedule_noise_rad[0]);
        if v.first.is_none()
            && (es.schedule_noise_rad[1].is_nan() || es.schedule_noise_rad[1] <= es.schedule_noise_rad[0])
        {
            v.fail("estimator.schedule_noise_rad[1]", es.schedule_noise_rad[1], "must be > schedule_noise_rad[0]");
        }
        v.first.map_or(Ok(()), Err)
    }
}

/// Checks a command-line override: finite and within [lo, hi]; the error names the flag,
/// the value and the range.
pub fn check_flag(flag: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<(), String> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(format!("{flag} {v}: must be between {lo} and {hi}{unit}"))
    }
}

/// Checks the usual overrides of a run (`--patient`, `--duration-s`).
pub fn check_run_flags(patient: Option<f64>, duration_s: Option<f64>) -> Result<(), String> {
    if let Some(p) = patient {
        check_flag("--patient", p, 0.0, 1.0, " (the wearer's share of the required torque)")?;
    }
    if let Some(d) = duration_s {
        check_flag("--duration-s", d, 0.001, 1e6, " s")?;
    }
    Ok(())
}

/// Collects the first range violation.
#[derive(Default)]
struct Validator {
    first: Option<ScenarioError>,
}

impl Validator {
    fn fail(&mut self, key: &str, value: f64, allowed: &str) {
        if self.first.is_none() {
            self.first = Some(ScenarioError::Invalid {
                key: key.to_owned(),
                value: value.to_string(),
                allowed: allowed.to_owned(),
            });
        }
    }
    fn fail_text(&mut self, key: &str, value: &str, allowed: &str) {
        if self.first.is_none() {
            self.first = Some(ScenarioError::Invalid {
                key: key.to_owned(),
                value: value.to_owned(),
                allowed: allowed.to_owned(),
            });
        }
    }
    fn finite(&mut self, key: &str, x: f64) {
        if !x.is_finite() {
            self.fail(key, x, "must be a finite number");
        }
    }
    fn positive(&mut self, key: &str, x: f64) {
        if !(x.is_finite() && x > 0.0) {
            self.fail(key, x, "must be a finite number > 0");
        }
    }
    fn non_negative(&mut self, key: &str, x: f64) {
        if !(x.is_finite() && x >= 0.0) {
            self.fail(key, x, "must be a finite number ≥ 0");
        }
    }
    fn range(&mut self, key: &str, x: f64, lo: f64, hi: f64) {
        if !(x.is_finite() && x >= lo && x <= hi) {
            self.fail(key, x, &format!("must be between {lo} and {hi}"));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_gives_the_documented_defaults() {
        let s = Scenario::from_toml_str("", "<empty>").unwrap();
        assert_eq!(s, Scenario::default());
        assert_eq!(s.steps(), 10_000);
        assert_eq!(s.substeps(), 25);
    }

    #[test]
    fn unknown_key_is_rejected_with_its_name() {
        let err = Scenario::from_toml_str("[model.human]\nthigh_mass = 3.0\n", "t").unwrap_err();
        assert!(err.to_string().contains("thigh_mass"), "{err}");
    }

    #[test]
    fn negative_mass_is_rejected_with_its_key() {
        let err = Scenario::from_toml_str("[model.exo]\nthigh_mass_kg = -1.0\n", "t").unwrap_err();
        match err {
            ScenarioError::Invalid { key, .. } => assert_eq!(key, "model.exo.thigh_mass_kg"),
            other => panic!("{other}"),
        }
    }

    #[test]
    fn a_partial_leg_table_keeps_the_other_table_2_values() {
        let s = Scenario::from_toml_str("[model.human]\nthigh_mass_kg = 9.5\n", "t").unwrap();
        assert_eq!(s.model.human.thigh_mass_kg, 9.5);
        assert_eq!(s.model.human.shank_mass_kg, LegParams::HUMAN.shank_mass_kg);
        assert_eq!(s.model.exo, LegParams::EXO);
    }

    #[test]
    fn a_budget_as_long_as_the_period_is_refused() {
        let err = Scenario::from_toml_str("[pipeline]\ncommand_budget_us = 1000\n", "t").unwrap_err();
        assert!(err.to_string().contains("pipeline.command_budget_us"), "{err}");
    }

    #[test]
    fn round_trips_through_toml() {
        let s = Scenario::default();
        let back = Scenario::from_toml_str(&s.to_toml_string(), "rt").unwrap();
        assert_eq!(s, back);
    }

    const MALE_73: &str = "[model.human]\nbody_mass_kg = 73.0\nheight_m = 1.741\nsex = \"male\"\n";

    #[test]
    fn a_wearer_from_anthropometry_is_derived_from_de_leva() {
        let s = Scenario::from_toml_str(MALE_73, "t").unwrap();
        let a = Anthropometry { body_mass_kg: 73.0, height_m: 1.741, sex: Sex::Male };
        assert_eq!(s.model.human_anthropometry(), Some(a));
        assert_eq!(s.model.human, a.leg());
        assert_eq!(s.model.exo, LegParams::EXO);
        assert_eq!(Scenario::default().model.human_anthropometry(), None);
        let mut d = Scenario::default();
        d.model.set_human_anthropometry(a);
        assert_eq!(d, s);
    }

    #[test]
    fn an_anthropometric_wearer_round_trips_in_that_form() {
        let s = Scenario::from_toml_str(MALE_73, "t").unwrap();
        let text = s.to_toml_string();
        let table: toml::Table = toml::from_str(&text).unwrap();
        let human = table["model"]["human"].as_table().unwrap();
        let mut keys: Vec<&str> = human.keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(keys, ["body_mass_kg", "height_m", "sex"], "{text}");
        let back = Scenario::from_toml_str(&text, "rt").unwrap();
        assert_eq!(back, s);
        assert_eq!(back.to_toml_string(), text);
        // A leg changed after the derivation is written as the values it now has.
        let mut edited = s.clone();
        edited.model.human.thigh_mass_kg += 1.0;
        let back = Scenario::from_toml_str(&edited.to_toml_string(), "rt").unwrap();
        assert_eq!(back.model.human, edited.model.human);
        assert_eq!(back.model.human_anthropometry(), None);
    }

    #[test]
    fn the_default_scenario_serialises_as_before() {
        let text = Scenario::default().to_toml_string();
        let table: toml::Table = toml::from_str(&text).unwrap();
        let human: LegParams = table["model"]["human"].clone().try_into().unwrap();
        assert_eq!(human, LegParams::HUMAN);
        assert!(!text.contains("body_mass_kg"), "{text}");
    }

    #[test]
    fn both_forms_at_once_are_refused_naming_the_keys() {
        let text = "[model.human]\nbody_mass_kg = 73.0\nheight_m = 1.741\nsex = \"male\"\nshank_mass_kg = 4.0\n";
        let err = Scenario::from_toml_str(text, "t").unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, ScenarioError::Parse { .. }), "{msg}");
        for key in ["body_mass_kg", "height_m", "sex", "shank_mass_kg"] {
            let key = format!("model.human.{key}");
            assert!(msg.contains(&key), "{key}: {msg}");
        }
    }

    #[test]
    fn an_incomplete_anthropometry_names_what_is_missing() {
        for (text, missing, given) in [
            ("body_mass_kg = 70.0\nsex = \"female\"\n", "model.human.height_m` missing", "body_mass_kg ="),
            ("height_m = 1.7\nsex = \"female\"\n", "model.human.body_mass_kg` missing", "height_m ="),
            ("body_mass_kg = 70.0\nheight_m = 1.7\n", "model.human.sex` missing", "sex ="),
        ] {
            let err = Scenario::from_toml_str(&format!("[model.human]\n{text}"), "t").unwrap_err();
            assert!(err.to_string().contains(missing), "{given}: {err}");
        }
        let err = Scenario::from_toml_str("[model.human]\nbody_mass_kg = 70.0\nheight_m = 1.7\nsex = \"x\"\n", "t")
            .unwrap_err();
        assert!(err.to_string().contains("unknown variant `x`"), "{err}");
    }

    #[test]
    fn anthropometry_out_of_range_is_refused_with_its_key() {
        for (mass, height, key) in [
            (19.0, 1.7, "model.human.body_mass_kg"),
            (251.0, 1.7, "model.human.body_mass_kg"),
            (f64::NAN, 1.7, "model.human.body_mass_kg"),
            (70.0, 0.9, "model.human.height_m"),
            (70.0, 2.4, "model.human.height_m"),
        ] {
            let text = format!("[model.human]\nbody_mass_kg = {mass:?}\nheight_m = {height:?}\nsex = \"male\"\n");
            match Scenario::from_toml_str(&text.replace("NaN", "nan"), "t").unwrap_err() {
                ScenarioError::Invalid { key: k, .. } => assert_eq!(k, key),
                other => panic!("{other}"),
            }
        }
    }

    #[test]
    fn the_exo_table_refuses_anthropometry() {
        for key in ["body_mass_kg = 70.0", "height_m = 1.7", "sex = \"male\""] {
            let err = Scenario::from_toml_str(&format!("[model.exo]\n{key}\n"), "t").unwrap_err();
            let name = key.split(' ').next().unwrap();
            assert!(err.to_string().contains(&format!("unknown field `{name}`")), "{err}");
        }
    }

    #[test]
    fn substep_must_divide_the_period() {
        let err = Scenario::from_toml_str("[plant]\nsubstep_s = 3e-4\n", "t").unwrap_err();
        assert!(err.to_string().contains("plant.substep_s"), "{err}");
    }
}
