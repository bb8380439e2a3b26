//! `[model]`: the human and exoskeleton legs, the straps, the joint friction and gravity
//! (Table 2), and how `[model.human]` is read (segment values or anthropometry).

use super::Validator;
use crate::model::anthropometry::{Anthropometry, Sex};
use serde::{Deserialize, Serialize};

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

/// `[model]` as written in a file (and as
/// [`Scenario::to_toml_string`](super::Scenario::to_toml_string) writes it).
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

impl ModelParams {
    /// `[model]`'s part of [`super::Scenario::validate`].
    pub(super) fn validate(&self, v: &mut Validator) {
        v.positive("model.gravity_m_s2", self.gravity_m_s2);
        if let Some(a) = &self.human_anthropometry {
            v.range("model.human.body_mass_kg", a.body_mass_kg, 20.0, 250.0);
            v.range("model.human.height_m", a.height_m, 1.0, 2.3);
        }
        for (section, leg) in [("model.human", &self.human), ("model.exo", &self.exo)] {
            v.positive_fields(
                section,
                &[
                    ("thigh_length_m", leg.thigh_length_m),
                    ("thigh_com_m", leg.thigh_com_m),
                    ("thigh_mass_kg", leg.thigh_mass_kg),
                    ("thigh_inertia_kg_m2", leg.thigh_inertia_kg_m2),
                    ("shank_length_m", leg.shank_length_m),
                    ("shank_com_m", leg.shank_com_m),
                    ("shank_mass_kg", leg.shank_mass_kg),
                    ("shank_inertia_kg_m2", leg.shank_inertia_kg_m2),
                ],
            );
        }
        let s = &self.strap;
        v.positive_fields(
            "model.strap",
            &[
                ("thigh_stiffness_n_m", s.thigh_stiffness_n_m),
                ("thigh_damping_n_s_m", s.thigh_damping_n_s_m),
                ("shank_stiffness_n_m", s.shank_stiffness_n_m),
                ("shank_damping_n_s_m", s.shank_damping_n_s_m),
            ],
        );
        let f = &self.friction;
        v.non_negative("model.friction.coulomb_nm", f.coulomb_nm);
        v.non_negative("model.friction.static_nm", f.static_nm);
        v.non_negative("model.friction.viscous_nm_s_rad", f.viscous_nm_s_rad);
        v.positive("model.friction.stribeck_velocity_rad_s", f.stribeck_velocity_rad_s);
        v.finite("model.friction.stribeck_exponent", f.stribeck_exponent);
        v.positive("model.friction.sign_smoothing_rad_s", f.sign_smoothing_rad_s);
    }
}
