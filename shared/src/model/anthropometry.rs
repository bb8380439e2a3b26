//! A wearer from body mass, height and sex: the 2-DOF leg of MODEL.md [I-2] (hip → knee
//! thigh, knee → ankle shank with the foot lumped into it) from a published segment
//! table, MODEL.md [I-18]. Beyond the paper, whose wearer is Table 2.
//!
//! **Source.** P. de Leva (1996), "Adjustments to Zatsiorsky-Seluyanov's segment inertia
//! parameters", J. Biomech. 29(9):1223–1230, **Table 4**, its primary endpoint rows
//! (thigh HJC–KJC, shank KJC–LMAL, foot HEEL–TTIP; HJC/KJC = hip/knee joint centre,
//! LMAL = lateral malleolus, HEEL = pternion, TTIP = tip of the longest toe). Values
//! used (checked against public transcriptions of Table 4):
//!
//! | segment | sex | length of the reference subjects, mm | mass, % of body mass | CoM, % of length from the proximal end | r_trans, % of length (r_sag) |
//! |---|---|---|---|---|---|
//! | thigh | female | 368.5 | 14.78 | 36.12 | 36.4 (36.9) |
//! | shank | female | 432.3 | 4.81 | 44.16 | 26.7 (27.1) |
//! | foot  | female | 228.3 | 1.29 | 40.14 | 27.9 (29.9) |
//! | thigh | male   | 422.2 | 14.16 | 40.95 | 32.9 (32.9) |
//! | shank | male   | 434.0 | 4.33 | 44.59 | 24.9 (25.5) |
//! | foot  | male   | 258.1 | 1.37 | 44.15 | 24.5 (25.7) |
//!
//! Reference subjects: female 61.9 kg, stature 1.735 m; male 73.0 kg, stature 1.741 m.
//!
//! **Which radius of gyration.** The model's legs rotate in the sagittal plane, about
//! mediolateral axes. De Leva's "sagittal" radius is about the sagittal (anteroposterior)
//! axis and his "transverse" radius about the transverse (mediolateral) one: only that
//! reading fits his own numbers (the upper trunk, wider than deep, has r_sag 71.6 % and
//! r_trans 45.4 %; the head, deeper than wide, 36.2 % and 37.6 %). So the inertias here use
//! **r_trans**; r_sag is shown in brackets above (the thigh's differ by at most 0.5 % of
//! its length, the foot's, the largest, by 2 %).
//!
//! **Scaling.** With body mass M (kg), height H (m) and the table's reference stature
//! H_ref, every length is the reference subject's times H / H_ref, every mass its fraction
//! of M, and every inertia about the segment's own CoM is m (r L)².
//!
//! **Thigh** (hip → knee): L1 = ℓ_thigh H / H_ref, l1 = c_thigh L1, m1 = μ_thigh M,
//! J1 = m1 (r_thigh L1)².
//!
//! **Shank with the foot lumped.** The paper's leg has no ankle joint: the foot moves
//! with the shank, so its mass and inertia load the knee and the hip as part of the shank
//! (the paper's model lumps them: it has no foot segment). The shank
//! (knee → ankle) is L2 = ℓ_shank H / H_ref, m_s = μ_shank M, its CoM c_s = c_shank L2 from
//! the knee, J_s = m_s (r_shank L2)². The foot, L_f = ℓ_foot H / H_ref, m_f = μ_foot M,
//! J_f = m_f (r_foot L_f)², is placed with its CoM **at the ankle** (the shank's distal
//! end, L2 from the knee on the shank axis): Table 4 measures the foot from heel to toe
//! and does not locate the ankle on it, so the few centimetres between the ankle and the
//! foot's CoM are neglected. Its own inertia J_f is kept and moved to the lumped CoM by
//! the parallel-axis theorem:
//!
//! ```text
//! shank_mass_kg        m2 = m_s + m_f
//! shank_com_m          l2 = (m_s c_s + m_f L2) / m2
//! shank_inertia_kg_m2  J2 = J_s + m_s (l2 − c_s)² + J_f + m_f (L2 − l2)²
//! shank_length_m       L2 (knee to ankle; not used by the dynamics)
//! ```
//!
//! so that the lumped shank has the parts' total mass and the same first and second
//! moments about the knee.

use crate::params::LegParams;
use serde::{Deserialize, Serialize};

/// Which of de Leva's tables applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sex {
    /// De Leva's female table (reference subject 61.9 kg, 1.735 m).
    Female,
    /// De Leva's male table (reference subject 73.0 kg, 1.741 m).
    Male,
}

impl Sex {
    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Female => "female",
            Self::Male => "male",
        }
    }

    /// De Leva's Table 4 for this sex.
    pub fn table(self) -> &'static SegmentTable {
        match self {
            Self::Female => &DE_LEVA_FEMALE,
            Self::Male => &DE_LEVA_MALE,
        }
    }
}

/// One segment row of de Leva's Table 4, fractions as printed / 100.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentRow {
    /// Mean segment length of the reference subjects, m.
    pub length_m: f64,
    /// Segment mass / body mass.
    pub mass_fraction: f64,
    /// CoM distance from the proximal endpoint / segment length.
    pub com_fraction: f64,
    /// Radius of gyration about the mediolateral axis through the CoM (de Leva's
    /// transverse r) / segment length.
    pub gyration_fraction: f64,
}

/// The rows of de Leva's Table 4 this model uses, for one sex.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentTable {
    /// Stature of the reference subjects, m.
    pub stature_m: f64,
    /// Body mass of the reference subjects, kg (for documentation; masses scale by
    /// fraction, not by this).
    pub body_mass_kg: f64,
    /// Thigh, HJC–KJC.
    pub thigh: SegmentRow,
    /// Shank, KJC–LMAL.
    pub shank: SegmentRow,
    /// Foot, HEEL–TTIP.
    pub foot: SegmentRow,
}

/// De Leva (1996) Table 4, female and male: stature m, body mass kg, then the thigh,
/// shank and foot rows as [length m, mass, CoM, gyration fractions].
const TABLE_4: [(f64, f64, [[f64; 4]; 3]); 2] = [
    (1.735, 61.9, [[0.3685, 0.1478, 0.3612, 0.364], [0.4323, 0.0481, 0.4416, 0.267], [0.2283, 0.0129, 0.4014, 0.279]]),
    (1.741, 73.0, [[0.4222, 0.1416, 0.4095, 0.329], [0.4340, 0.0433, 0.4459, 0.249], [0.2581, 0.0137, 0.4415, 0.245]]),
];

impl SegmentTable {
    /// Row `i` of [`TABLE_4`] (0 female, 1 male).
    const fn table_4(i: usize) -> Self {
        let (stature_m, body_mass_kg, rows) = TABLE_4[i];
        Self {
            stature_m,
            body_mass_kg,
            thigh: SegmentRow::of(rows[0]),
            shank: SegmentRow::of(rows[1]),
            foot: SegmentRow::of(rows[2]),
        }
    }
}

impl SegmentRow {
    /// A row from [length m, mass, CoM, gyration fractions].
    const fn of(r: [f64; 4]) -> Self {
        Self { length_m: r[0], mass_fraction: r[1], com_fraction: r[2], gyration_fraction: r[3] }
    }
}

/// De Leva (1996) Table 4, female.
pub const DE_LEVA_FEMALE: SegmentTable = SegmentTable::table_4(0);

/// De Leva (1996) Table 4, male.
pub const DE_LEVA_MALE: SegmentTable = SegmentTable::table_4(1);

/// The wearer as a lab knows them: `[model.human] body_mass_kg`, `height_m`, `sex`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Anthropometry {
    /// Body mass M, kg (20–250).
    pub body_mass_kg: f64,
    /// Height (stature) H, m (1.0–2.3).
    pub height_m: f64,
    /// Selects de Leva's table.
    pub sex: Sex,
}

/// One segment scaled to a subject: length, mass, CoM from the proximal end, inertia
/// about its own CoM.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Length, m.
    pub length_m: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// CoM distance from the proximal end, m.
    pub com_m: f64,
    /// Inertia about the CoM (mediolateral axis), kg·m².
    pub inertia_kg_m2: f64,
}

impl Anthropometry {
    /// The subject's thigh, shank (without the foot) and foot, scaled from the table.
    pub fn segments(&self) -> [Segment; 3] {
        let t = self.sex.table();
        let scale = self.height_m / t.stature_m;
        let seg = |r: &SegmentRow| {
            let length_m = r.length_m * scale;
            let mass_kg = r.mass_fraction * self.body_mass_kg;
            let radius = r.gyration_fraction * length_m;
            Segment { length_m, mass_kg, com_m: r.com_fraction * length_m, inertia_kg_m2: mass_kg * radius * radius }
        };
        [seg(&t.thigh), seg(&t.shank), seg(&t.foot)]
    }

    /// The model's leg: the thigh as scaled, the shank with the foot lumped at the ankle
    /// (module documentation).
    pub fn leg(&self) -> LegParams {
        let [thigh, shank, foot] = self.segments();
        let L2 = shank.length_m;
        let m2 = shank.mass_kg + foot.mass_kg;
        let l2 = (shank.mass_kg * shank.com_m + foot.mass_kg * L2) / m2;
        let (ds, df) = (l2 - shank.com_m, L2 - l2);
        let J2 = shank.inertia_kg_m2 + shank.mass_kg * ds * ds + foot.inertia_kg_m2 + foot.mass_kg * df * df;
        LegParams {
            thigh_length_m: thigh.length_m,
            thigh_com_m: thigh.com_m,
            thigh_mass_kg: thigh.mass_kg,
            thigh_inertia_kg_m2: thigh.inertia_kg_m2,
            shank_length_m: L2,
            shank_com_m: l2,
            shank_mass_kg: m2,
            shank_inertia_kg_m2: J2,
        }
    }

    /// A short block describing the derived leg, with units (printed by `exo-sim run`).
    pub fn summary(&self) -> String {
        let p = self.leg();
        let foot = self.segments()[2];
        format!(
            "wearer from anthropometry: {} {} kg, {} m (de Leva 1996, Table 4; foot {:.3} kg lumped at the ankle)\n  \
             thigh: length {:.4} m, CoM {:.4} m from the hip, mass {:.3} kg, inertia {:.4} kg·m²\n  \
             shank: length {:.4} m, CoM {:.4} m from the knee, mass {:.3} kg, inertia {:.4} kg·m²",
            self.sex.name(),
            self.body_mass_kg,
            self.height_m,
            foot.mass_kg,
            p.thigh_length_m,
            p.thigh_com_m,
            p.thigh_mass_kg,
            p.thigh_inertia_kg_m2,
            p.shank_length_m,
            p.shank_com_m,
            p.shank_mass_kg,
            p.shank_inertia_kg_m2
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, what: &str) {
        assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{what}: {a} vs {b}");
    }

    /// The expected leg from de Leva's printed numbers (lengths in mm, the rest in %),
    /// written out here rather than read from the tables above.
    #[allow(clippy::too_many_arguments)]
    fn expected(mass: f64, scale: f64, thigh: [f64; 4], shank: [f64; 4], foot: [f64; 4]) -> LegParams {
        let [tl, tm, tc, tr] = thigh;
        let [sl, sm, sc, sr] = shank;
        let [fl, fm, _, fr] = foot;
        let L1 = tl / 1000.0 * scale;
        let m1 = tm / 100.0 * mass;
        let L2 = sl / 1000.0 * scale;
        let m_s = sm / 100.0 * mass;
        let m_f = fm / 100.0 * mass;
        let c_s = sc / 100.0 * L2;
        let l2 = (m_s * c_s + m_f * L2) / (m_s + m_f);
        let J_s = m_s * (sr / 100.0 * L2).powi(2);
        let J_f = m_f * (fr / 100.0 * fl / 1000.0 * scale).powi(2);
        LegParams {
            thigh_length_m: L1,
            thigh_com_m: tc / 100.0 * L1,
            thigh_mass_kg: m1,
            thigh_inertia_kg_m2: m1 * (tr / 100.0 * L1).powi(2),
            shank_length_m: L2,
            shank_com_m: l2,
            shank_mass_kg: m_s + m_f,
            shank_inertia_kg_m2: J_s + m_s * (l2 - c_s).powi(2) + J_f + m_f * (L2 - l2).powi(2),
        }
    }

    fn check(got: &LegParams, want: &LegParams) {
        close(got.thigh_length_m, want.thigh_length_m, "thigh_length_m");
        close(got.thigh_com_m, want.thigh_com_m, "thigh_com_m");
        close(got.thigh_mass_kg, want.thigh_mass_kg, "thigh_mass_kg");
        close(got.thigh_inertia_kg_m2, want.thigh_inertia_kg_m2, "thigh_inertia_kg_m2");
        close(got.shank_length_m, want.shank_length_m, "shank_length_m");
        close(got.shank_com_m, want.shank_com_m, "shank_com_m");
        close(got.shank_mass_kg, want.shank_mass_kg, "shank_mass_kg");
        close(got.shank_inertia_kg_m2, want.shank_inertia_kg_m2, "shank_inertia_kg_m2");
    }

    #[test]
    fn de_levas_male_reference_subject() {
        // 73.0 kg, 1.741 m: the reference stature, so the lengths are the table's.
        let got = Anthropometry { body_mass_kg: 73.0, height_m: 1.741, sex: Sex::Male }.leg();
        let want =
            expected(73.0, 1.0, [422.2, 14.16, 40.95, 32.9], [434.0, 4.33, 44.59, 24.9], [258.1, 1.37, 44.15, 24.5]);
        check(&got, &want);
        // A few of them by hand, to three or four digits.
        assert!((got.thigh_mass_kg - 10.337).abs() < 5e-4, "{}", got.thigh_mass_kg);
        assert!((got.thigh_com_m - 0.17289).abs() < 5e-5, "{}", got.thigh_com_m);
        assert!((got.shank_mass_kg - 4.161).abs() < 5e-4, "{}", got.shank_mass_kg);
        assert_eq!(got.thigh_length_m, 0.4222);
    }

    #[test]
    fn de_levas_female_table_scaled_to_a_subject() {
        let (mass, height) = (58.0, 1.62);
        let got = Anthropometry { body_mass_kg: mass, height_m: height, sex: Sex::Female }.leg();
        let want = expected(
            mass,
            height / 1.735,
            [368.5, 14.78, 36.12, 36.4],
            [432.3, 4.81, 44.16, 26.7],
            [228.3, 1.29, 40.14, 27.9],
        );
        check(&got, &want);
    }

    #[test]
    fn the_lumped_shank_keeps_mass_and_moments_about_the_knee() {
        for sex in [Sex::Female, Sex::Male] {
            let a = Anthropometry { body_mass_kg: 81.0, height_m: 1.83, sex };
            let [_, s, f] = a.segments();
            let p = a.leg();
            let (m2, l2, L2) = (p.shank_mass_kg, p.shank_com_m, p.shank_length_m);
            close(m2, s.mass_kg + f.mass_kg, "mass");
            close(m2 * l2, s.mass_kg * s.com_m + f.mass_kg * L2, "first moment");
            close(
                p.shank_inertia_kg_m2 + m2 * l2 * l2,
                s.inertia_kg_m2 + s.mass_kg * s.com_m * s.com_m + f.inertia_kg_m2 + f.mass_kg * L2 * L2,
                "inertia about the knee",
            );
            assert!(s.com_m < l2 && l2 < L2, "the foot moves the CoM towards the ankle");
        }
    }

    #[test]
    fn lengths_scale_with_height_masses_with_mass_inertias_with_both() {
        let a = Anthropometry { body_mass_kg: 70.0, height_m: 1.70, sex: Sex::Male }.leg();
        let b = Anthropometry { body_mass_kg: 2.0 * 70.0, height_m: 1.5 * 1.70, sex: Sex::Male }.leg();
        close(b.thigh_length_m, 1.5 * a.thigh_length_m, "L1");
        close(b.shank_com_m, 1.5 * a.shank_com_m, "l2");
        close(b.shank_mass_kg, 2.0 * a.shank_mass_kg, "m2");
        close(b.thigh_inertia_kg_m2, 2.0 * 2.25 * a.thigh_inertia_kg_m2, "J1");
        close(b.shank_inertia_kg_m2, 2.0 * 2.25 * a.shank_inertia_kg_m2, "J2");
    }
}
