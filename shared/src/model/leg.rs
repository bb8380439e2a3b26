//! Rigid-body model of one 2-DOF leg, human or exoskeleton: Eqs. (1)–(2), (5), (20),
//! MODEL.md [I-2].
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | θ1, θ2 (`q`) | absolute thigh angle from the horizontal y axis (90° = hanging), relative knee angle | rad |
//! | θ̇ (`dq`) | joint velocities | rad/s |
//! | L1 | thigh length | m |
//! | l1, l2 | hip → thigh COM, knee → shank COM | m |
//! | m1, m2 | segment masses | kg |
//! | J1, J2 | segment inertias about their own COM | kg·m² |
//! | n1, n2, n3 | grouped inertias m1 l1² + m2 L1² + J1, m2 l2² + J2, m2 L1 l2 | kg·m² |
//! | g | gravity, along +x (down) | m/s² |
//!
//! The x axis points down along gravity and y is horizontal, so that Eq. (2)'s G,
//! Eq. (5)'s kinematics and Eq. (20)'s energy agree ([I-2]).
#![allow(non_snake_case)]

use crate::params::{CoriolisForm, LegParams};
use nalgebra::{Matrix2, Vector2};

/// The trigonometric terms of one configuration, computed once and shared by every term
/// of the model (S_i, C_i of the paper's notation; 12 = θ1 + θ2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trig {
    /// sin θ1
    pub s1: f64,
    /// cos θ1
    pub c1: f64,
    /// sin θ2
    pub s2: f64,
    /// cos θ2
    pub c2: f64,
    /// sin(θ1 + θ2)
    pub s12: f64,
    /// cos(θ1 + θ2)
    pub c12: f64,
}

impl Trig {
    /// Two `sin_cos` and the angle-addition formulas.
    #[inline]
    pub fn of(q: &Vector2<f64>) -> Self {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        Self::from_parts(s1, c1, s2, c2)
    }

    #[inline]
    fn from_parts(s1: f64, c1: f64, s2: f64, c2: f64) -> Self {
        Self { s1, c1, s2, c2, s12: s1 * c2 + c1 * s2, c12: c1 * c2 - s1 * s2 }
    }

    /// The trigonometry of q + δ from that of q, for the small δ of an RK4 stage
    /// (|δ| = h/2 · |q̇| ≈ 1e-5 rad at gait speeds): sin δ and cos δ by their Taylor
    /// series, then angle addition. For |δ| < 1e-2 the first omitted terms,
    /// δ⁷/5040 < 2e-18 and δ⁸/40320 < 3e-21, are below half an ulp of 1, so the result
    /// is as accurate as `sin_cos` (a few ulp); larger shifts fall back to `sin_cos`.
    /// This replaces three of every four `sin_cos` calls of the plant's RK4.
    #[inline]
    pub fn shifted(&self, q: &Vector2<f64>, delta: &Vector2<f64>) -> Self {
        /// Largest shift handled by the series, rad.
        const MAX_SHIFT: f64 = 1e-2;
        if delta[0].abs() >= MAX_SHIFT || delta[1].abs() >= MAX_SHIFT {
            return Self::of(&(q + delta));
        }
        let rot = |s: f64, c: f64, d: f64| {
            let d2 = d * d;
            let sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0));
            let cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0));
            (s * cd + c * sd, c * cd - s * sd)
        };
        let (s1, c1) = rot(self.s1, self.c1, delta[0]);
        let (s2, c2) = rot(self.s2, self.c2, delta[1]);
        Self::from_parts(s1, c1, s2, c2)
    }
}

/// Contact points (segment centres of mass) and their Jacobians at one configuration,
/// Eq. (5), MODEL.md [I-2]/[I-3]. Index 0 = thigh, 1 = shank.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contacts {
    /// p_1 = [l1 S1, l1 C1], p_2 = [L1 S1 + l2 S12, L1 C1 + l2 C12], m.
    pub p: [Vector2<f64>; 2],
    /// J_j = ∂p_j/∂q, m/rad.
    pub J: [Matrix2<f64>; 2],
}

/// One leg's constants, grouped as the paper groups them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    /// Thigh length L1, m.
    pub L1: f64,
    /// Hip → thigh COM l1, m.
    pub l1: f64,
    /// Knee → shank COM l2, m.
    pub l2: f64,
    /// m1 l1² + m2 L1² + J1, kg·m².
    pub n1: f64,
    /// m2 l2² + J2, kg·m².
    pub n2: f64,
    /// m2 L1 l2, kg·m².
    pub n3: f64,
    /// g (m1 l1 + m2 L1), N·m: the hip gravity coefficient.
    pub g1: f64,
    /// g m2 l2, N·m: the knee gravity coefficient.
    pub g2: f64,
    /// m1, kg (energy only).
    pub m1: f64,
    /// m2, kg (energy only).
    pub m2: f64,
    /// J1, kg·m² (energy only).
    pub J1: f64,
    /// J2, kg·m² (energy only).
    pub J2: f64,
    /// g, m/s² (energy only).
    pub g: f64,
}

impl Leg {
    /// Groups Table-2 parameters into the model's constants.
    pub fn new(p: &LegParams, g: f64) -> Self {
        let (L1, l1, m1, J1) = (p.thigh_length_m, p.thigh_com_m, p.thigh_mass_kg, p.thigh_inertia_kg_m2);
        let (l2, m2, J2) = (p.shank_com_m, p.shank_mass_kg, p.shank_inertia_kg_m2);
        Self {
            L1,
            l1,
            l2,
            n1: m1 * l1 * l1 + m2 * L1 * L1 + J1,
            n2: m2 * l2 * l2 + J2,
            n3: m2 * L1 * l2,
            g1: g * (m1 * l1 + m2 * L1),
            g2: g * m2 * l2,
            m1,
            m2,
            J1,
            J2,
            g,
        }
    }

    /// Inertia matrix M(q), Eq. (2) (identical in MODEL.md [I-2]), kg·m².
    ///
    /// M = [[n1 + n2 + 2 n3 C2, n2 + n3 C2], [n2 + n3 C2, n2]]
    #[inline]
    pub fn mass(&self, t: &Trig) -> Matrix2<f64> {
        let m12 = self.n2 + self.n3 * t.c2;
        Matrix2::new(self.n1 + self.n2 + 2.0 * self.n3 * t.c2, m12, m12, self.n2)
    }

    /// Solves M(q) a = b in closed form (M is 2×2 symmetric positive definite).
    #[inline]
    pub fn solve_mass(&self, t: &Trig, b: &Vector2<f64>) -> Vector2<f64> {
        let m12 = self.n2 + self.n3 * t.c2;
        let m11 = self.n1 + self.n2 + 2.0 * self.n3 * t.c2;
        let m22 = self.n2;
        let inv_det = 1.0 / (m11 * m22 - m12 * m12);
        Vector2::new((m22 * b[0] - m12 * b[1]) * inv_det, (m11 * b[1] - m12 * b[0]) * inv_det)
    }

    /// Coriolis matrix C(q, q̇), N·m·s/rad, in the requested form (MODEL.md [I-2]), h = n3 S2:
    ///
    /// Christoffel: C = [[−h θ̇2, −h (θ̇1 + θ̇2)], [h θ̇1, 0]]  (Ṁ − 2C skew-symmetric)
    /// paper, Eq. (2): C = [[−2h θ̇2, −h θ̇2], [h θ̇1, 0]]     (same C q̇, not skew)
    #[inline]
    pub fn coriolis(&self, form: CoriolisForm, t: &Trig, dq: &Vector2<f64>) -> Matrix2<f64> {
        let h = self.n3 * t.s2;
        match form {
            CoriolisForm::Christoffel => Matrix2::new(-h * dq[1], -h * (dq[0] + dq[1]), h * dq[0], 0.0),
            CoriolisForm::Paper => Matrix2::new(-2.0 * h * dq[1], -h * dq[1], h * dq[0], 0.0),
        }
    }

    /// The Coriolis/centrifugal torque C(q, q̇) q̇ (the same for both forms), N·m:
    /// [−h (2 θ̇1 θ̇2 + θ̇2²), h θ̇1²].
    #[inline]
    pub fn coriolis_torque(&self, t: &Trig, dq: &Vector2<f64>) -> Vector2<f64> {
        let h = self.n3 * t.s2;
        Vector2::new(-h * dq[1] * (2.0 * dq[0] + dq[1]), h * dq[0] * dq[0])
    }

    /// Cᵀ(q, q̇) q̇, N·m, the term of the momentum observer, Eq. (10):
    /// Christoffel [0, −h θ̇1 (θ̇1 + θ̇2)], paper [−h θ̇1 θ̇2, −h θ̇1 θ̇2].
    #[inline]
    pub fn coriolis_transpose_torque(&self, form: CoriolisForm, t: &Trig, dq: &Vector2<f64>) -> Vector2<f64> {
        let h = self.n3 * t.s2;
        match form {
            CoriolisForm::Christoffel => Vector2::new(0.0, -h * dq[0] * (dq[0] + dq[1])),
            CoriolisForm::Paper => Vector2::new(-h * dq[0] * dq[1], -h * dq[0] * dq[1]),
        }
    }

    /// Gravity torque G(q), Eq. (2), N·m: [−g1 C1 − g2 C12, −g2 C12].
    #[inline]
    pub fn gravity(&self, t: &Trig) -> Vector2<f64> {
        Vector2::new(-self.g1 * t.c1 - self.g2 * t.c12, -self.g2 * t.c12)
    }

    /// Contact points and Jacobians, Eq. (5), MODEL.md [I-2].
    #[inline]
    pub fn contacts(&self, t: &Trig) -> Contacts {
        let (L1, l1, l2) = (self.L1, self.l1, self.l2);
        let p1 = Vector2::new(l1 * t.s1, l1 * t.c1);
        let p2 = Vector2::new(L1 * t.s1 + l2 * t.s12, L1 * t.c1 + l2 * t.c12);
        let J1 = Matrix2::new(l1 * t.c1, 0.0, -l1 * t.s1, 0.0);
        let J2 = Matrix2::new(L1 * t.c1 + l2 * t.c12, l2 * t.c12, -L1 * t.s1 - l2 * t.s12, -l2 * t.s12);
        Contacts { p: [p1, p2], J: [J1, J2] }
    }

    /// Kinetic energy T = ½ q̇ᵀ M q̇, J (MODEL.md [I-2]).
    pub fn kinetic_energy(&self, t: &Trig, dq: &Vector2<f64>) -> f64 {
        0.5 * dq.dot(&(self.mass(t) * dq))
    }

    /// Potential energy V = −g [m1 l1 S1 + m2 (L1 S1 + l2 S12)], J (x axis down).
    pub fn potential_energy(&self, t: &Trig) -> f64 {
        -self.g * (self.m1 * self.l1 * t.s1 + self.m2 * (self.L1 * t.s1 + self.l2 * t.s12))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn human() -> Leg {
        Leg::new(&LegParams::HUMAN, 9.8)
    }
    fn exo() -> Leg {
        Leg::new(&LegParams::EXO, 9.8)
    }

    /// Finite-difference step for derivatives, rad. Central differences have error
    /// O(δ²) ≈ 1e-10 relative here.
    const FD_STEP: f64 = 1e-5;

    #[test]
    fn grouped_parameters_match_model_md() {
        let h = human();
        assert!((h.n1 - 1.19093).abs() < 1e-5 && (h.n2 - 0.26336).abs() < 1e-5 && (h.n3 - 0.293284).abs() < 1e-6);
        let e = exo();
        assert!((e.n1 - 0.2124857).abs() < 1e-7 && (e.n2 - 0.04212).abs() < 1e-6 && (e.n3 - 0.064828).abs() < 1e-6);
    }

    #[test]
    fn shifted_trig_is_as_accurate_as_sin_cos() {
        let mut worst: f64 = 0.0;
        for i in 0..2000 {
            let q = Vector2::new(i as f64 * 0.0031 - 3.1, 2.0 - i as f64 * 0.0017);
            let base = Trig::of(&q);
            for d in [1e-9, -3e-6, 2.5e-5, -4e-4, 9.9e-3] {
                let delta = Vector2::new(d, -0.7 * d);
                let a = base.shifted(&q, &delta);
                let b = Trig::of(&(q + delta));
                for (x, y) in [(a.s1, b.s1), (a.c1, b.c1), (a.s2, b.s2), (a.c2, b.c2), (a.s12, b.s12), (a.c12, b.c12)] {
                    worst = worst.max((x - y).abs());
                }
            }
        }
        // A few ulp of 1 (ulp = 2.2e-16): as close as two correctly rounded results get.
        assert!(worst < 1.2e-15, "{worst:e}");
    }

    #[test]
    fn solve_mass_inverts_mass() {
        let leg = human();
        let t = Trig::of(&Vector2::new(1.7, -0.6));
        let b = Vector2::new(3.0, -1.5);
        let a = leg.solve_mass(&t, &b);
        assert!((leg.mass(&t) * a - b).norm() < 1e-13);
    }

    fn mass_rate(leg: &Leg, q: Vector2<f64>, dq: Vector2<f64>) -> Matrix2<f64> {
        let mp = leg.mass(&Trig::of(&(q + dq * FD_STEP)));
        let mm = leg.mass(&Trig::of(&(q - dq * FD_STEP)));
        (mp - mm) / (2.0 * FD_STEP)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        /// M is symmetric positive definite for every configuration; the smallest
        /// eigenvalue stays above MODEL.md's 200-sample minima (0.1034 human, 0.01144 exo)
        /// less a 1 % margin for other samples.
        #[test]
        fn mass_is_symmetric_positive_definite(q1 in -3.2f64..3.2, q2 in -3.2f64..3.2) {
            for (leg, floor) in [(human(), 0.1034 * 0.99), (exo(), 0.01144 * 0.99)] {
                let m = leg.mass(&Trig::of(&Vector2::new(q1, q2)));
                prop_assert_eq!(m[(0, 1)], m[(1, 0)]);
                let eig = m.symmetric_eigenvalues();
                prop_assert!(eig.min() > floor, "min eig {} ≤ {}", eig.min(), floor);
            }
        }

        /// Ṁ − 2C is skew-symmetric for the Christoffel C (|N + Nᵀ| at the level of the
        /// finite-difference error, < 1e-8) and not for the paper's C (> 1e-3 unless the
        /// velocities are tiny).
        #[test]
        fn mdot_minus_2c_is_skew_only_for_christoffel(
            q1 in -3.2f64..3.2, q2 in -3.2f64..3.2, v1 in -3.0f64..3.0, v2 in -3.0f64..3.0,
        ) {
            let leg = human();
            let q = Vector2::new(q1, q2);
            let dq = Vector2::new(v1, v2);
            let t = Trig::of(&q);
            let md = mass_rate(&leg, q, dq);
            let n = md - 2.0 * leg.coriolis(CoriolisForm::Christoffel, &t, &dq);
            prop_assert!((n + n.transpose()).amax() < 1e-8, "christoffel |N+Nᵀ| = {}", (n + n.transpose()).amax());
            // For the paper's C, N + Nᵀ = [[4h θ̇2, −2h θ̇1], [−2h θ̇1, 0]] (h = n3 S2):
            // the finite-difference Ṁ reproduces exactly that, so it is not skew.
            let np = md - 2.0 * leg.coriolis(CoriolisForm::Paper, &t, &dq);
            let h = leg.n3 * t.s2;
            let expected = Matrix2::new(4.0 * h * v2, -2.0 * h * v1, -2.0 * h * v1, 0.0);
            prop_assert!((np + np.transpose() - expected).amax() < 1e-8);
        }

        /// C q̇ is the same for both forms and equal to `coriolis_torque`, to rounding.
        #[test]
        fn coriolis_torque_is_the_same_for_both_forms(
            q1 in -3.2f64..3.2, q2 in -3.2f64..3.2, v1 in -5.0f64..5.0, v2 in -5.0f64..5.0,
        ) {
            let leg = exo();
            let dq = Vector2::new(v1, v2);
            let t = Trig::of(&Vector2::new(q1, q2));
            let a = leg.coriolis(CoriolisForm::Christoffel, &t, &dq) * dq;
            let b = leg.coriolis(CoriolisForm::Paper, &t, &dq) * dq;
            let c = leg.coriolis_torque(&t, &dq);
            prop_assert!((a - b).amax() < 1e-14 && (a - c).amax() < 1e-14);
            for form in [CoriolisForm::Christoffel, CoriolisForm::Paper] {
                let ct = leg.coriolis(form, &t, &dq).transpose() * dq;
                prop_assert!((ct - leg.coriolis_transpose_torque(form, &t, &dq)).amax() < 1e-14);
            }
        }

        /// G = ∂V/∂q (central differences; MODEL.md reports 8e-9 as the residual).
        #[test]
        fn gravity_is_the_gradient_of_the_potential(q1 in -3.2f64..3.2, q2 in -3.2f64..3.2) {
            for leg in [human(), exo()] {
                let q = Vector2::new(q1, q2);
                let g = leg.gravity(&Trig::of(&q));
                for i in 0..2 {
                    let mut dq = Vector2::zeros();
                    dq[i] = FD_STEP;
                    let dv = (leg.potential_energy(&Trig::of(&(q + dq)))
                        - leg.potential_energy(&Trig::of(&(q - dq)))) / (2.0 * FD_STEP);
                    prop_assert!((g[i] - dv).abs() < 1e-8, "G[{}] = {} vs dV = {}", i, g[i], dv);
                }
            }
        }

        /// The Jacobians are the derivatives of the contact points.
        #[test]
        fn jacobians_are_derivatives_of_contact_points(q1 in -3.2f64..3.2, q2 in -3.2f64..3.2) {
            let leg = human();
            let q = Vector2::new(q1, q2);
            let c = leg.contacts(&Trig::of(&q));
            for i in 0..2 {
                let mut d = Vector2::zeros();
                d[i] = FD_STEP;
                let cp = leg.contacts(&Trig::of(&(q + d)));
                let cm = leg.contacts(&Trig::of(&(q - d)));
                for j in 0..2 {
                    let fd = (cp.p[j] - cm.p[j]) / (2.0 * FD_STEP);
                    prop_assert!((fd - c.J[j].column(i)).amax() < 1e-9);
                }
            }
        }
    }

    /// At a gait-like state the paper's C is far from skew (MODEL.md: |N + Nᵀ| = 0.73 for
    /// the human at its test point): the HTMO and APC derivations need the Christoffel C.
    #[test]
    fn paper_coriolis_breaks_skew_symmetry_at_a_gait_state() {
        let leg = human();
        let q = Vector2::new(1.7, -0.8);
        let dq = Vector2::new(0.6, -1.0);
        let md = mass_rate(&leg, q, dq);
        let t = Trig::of(&q);
        let np = md - 2.0 * leg.coriolis(CoriolisForm::Paper, &t, &dq);
        let nc = md - 2.0 * leg.coriolis(CoriolisForm::Christoffel, &t, &dq);
        assert!((np + np.transpose()).amax() > 0.3, "{}", (np + np.transpose()).amax());
        assert!((nc + nc.transpose()).amax() < 1e-8);
    }

    /// The Lagrangian kinetic energy equals the one of the segment formula
    /// T = ½ (m1 l1² + J1) θ̇1² + ½ m2 |ṗ2|² + ½ J2 (θ̇1 + θ̇2)².
    #[test]
    fn kinetic_energy_matches_segment_formula() {
        let leg = human();
        let q = Vector2::new(1.9, -0.4);
        let dq = Vector2::new(0.7, -1.3);
        let t = Trig::of(&q);
        let c = leg.contacts(&t);
        let v2 = c.J[1] * dq;
        let seg = 0.5 * (leg.m1 * leg.l1 * leg.l1 + leg.J1) * dq[0] * dq[0]
            + 0.5 * leg.m2 * v2.norm_squared()
            + 0.5 * leg.J2 * (dq[0] + dq[1]).powi(2);
        assert!((seg - leg.kinetic_energy(&t, &dq)).abs() < 1e-13);
    }
}
