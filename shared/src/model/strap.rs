//! Strap springs and dampers between wearer and exoskeleton: Eqs. (3)–(7), MODEL.md [I-3].
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | p_hj, p_ej | contact point j (segment COM) of human / exo, j = 1 thigh, 2 shank | m |
//! | J_hj, J_ej | their Jacobians, each at its own leg's configuration | m/rad |
//! | K_j, D_j | strap stiffness / damping | N/m, N·s/m |
//! | F_j | strap force on the human at contact j | N |
//! | τ_Jh | interaction torque on the human, Eq. (6) | N·m |
//! | τ_Je | reaction torque on the exoskeleton, Eq. (7) | N·m |
#![allow(non_snake_case)]

use crate::model::leg::Contacts;
use crate::params::StrapParams;
use nalgebra::{Matrix2, Vector2};

/// The two straps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Straps {
    /// K_j, N/m ([thigh, shank]).
    pub K: [f64; 2],
    /// D_j, N·s/m ([thigh, shank]).
    pub D: [f64; 2],
}

/// Interaction torques of one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interaction {
    /// τ_Jh, on the human, N·m.
    pub tau_Jh: Vector2<f64>,
    /// τ_Je, on the exoskeleton, N·m.
    pub tau_Je: Vector2<f64>,
}

impl Straps {
    /// From the scenario's strap table.
    pub fn new(p: &StrapParams) -> Self {
        Self { K: [p.thigh_stiffness_n_m, p.shank_stiffness_n_m], D: [p.thigh_damping_n_s_m, p.shank_damping_n_s_m] }
    }

    /// Eqs. (3)–(4) with the `y_e1 − y_h1` typo fixed, (6), (7), MODEL.md [I-3]:
    ///
    /// F_j = K_j (p_ej − p_hj) + D_j (J_ej q̇_e − J_hj q̇_h)
    /// τ_Jh = Σ J_hjᵀ F_j,   τ_Je = −Σ J_ejᵀ F_j
    #[inline]
    pub fn interaction(&self, h: &Contacts, dq_h: &Vector2<f64>, e: &Contacts, dq_e: &Vector2<f64>) -> Interaction {
        let mut tau_Jh = Vector2::zeros();
        let mut tau_Je = Vector2::zeros();
        for j in 0..2 {
            let F = self.K[j] * (e.p[j] - h.p[j]) + self.D[j] * (e.J[j] * dq_e - h.J[j] * dq_h);
            tau_Jh += h.J[j].tr_mul(&F);
            tau_Je -= e.J[j].tr_mul(&F);
        }
        Interaction { tau_Jh, tau_Je }
    }

    /// Elastic energy Σ ½ K_j |p_ej − p_hj|², J (for the energy-conservation check).
    pub fn elastic_energy(&self, h: &Contacts, e: &Contacts) -> f64 {
        (0..2).map(|j| 0.5 * self.K[j] * (e.p[j] - h.p[j]).norm_squared()).sum()
    }

    /// Rotational strap stiffness seen by the human, ∂τ_Jh/∂q_e with the velocities held,
    /// N·m/rad, exact when the contacts coincide (MODEL.md [I-3]): Σ K_j J_hjᵀ J_ej.
    pub fn rotational_stiffness(&self, h: &Contacts, e: &Contacts) -> Matrix2<f64> {
        (0..2).map(|j| self.K[j] * h.J[j].tr_mul(&e.J[j])).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::leg::{Leg, Trig};
    use crate::params::LegParams;

    #[test]
    fn coinciding_still_legs_exchange_no_torque() {
        let h = Leg::new(&LegParams::HUMAN, 9.8);
        let e = Leg::new(&LegParams::EXO, 9.8);
        let q = Vector2::new(1.8, -0.3);
        let dq = Vector2::new(0.4, -0.9);
        let s = Straps::new(&StrapParams::default());
        let i = s.interaction(&h.contacts(&Trig::of(&q)), &dq, &e.contacts(&Trig::of(&q)), &dq);
        assert!(i.tau_Jh.amax() < 1e-14 && i.tau_Je.amax() < 1e-14);
    }

    /// Without damping the strap torques are conservative: τ_Jh = −∂U/∂q_h and
    /// τ_Je = −∂U/∂q_e with U the elastic energy (central differences, error ≈ 1e-9).
    #[test]
    fn undamped_strap_torques_are_the_gradient_of_the_elastic_energy() {
        let h = Leg::new(&LegParams::HUMAN, 9.8);
        let e = Leg::new(&LegParams::EXO, 9.8);
        let s = Straps { D: [0.0; 2], ..Straps::new(&StrapParams::default()) };
        let (qh, qe) = (Vector2::new(1.8, -0.3), Vector2::new(1.85, -0.45));
        let zero = Vector2::zeros();
        let i = s.interaction(&h.contacts(&Trig::of(&qh)), &zero, &e.contacts(&Trig::of(&qe)), &zero);
        let u = |qh: Vector2<f64>, qe: Vector2<f64>| {
            s.elastic_energy(&h.contacts(&Trig::of(&qh)), &e.contacts(&Trig::of(&qe)))
        };
        let d = 1e-6;
        for k in 0..2 {
            let mut dk = Vector2::zeros();
            dk[k] = d;
            let du_h = (u(qh + dk, qe) - u(qh - dk, qe)) / (2.0 * d);
            let du_e = (u(qh, qe + dk) - u(qh, qe - dk)) / (2.0 * d);
            assert!((i.tau_Jh[k] + du_h).abs() < 1e-7, "human {k}: {} vs {}", i.tau_Jh[k], -du_h);
            assert!((i.tau_Je[k] + du_e).abs() < 1e-7, "exo {k}: {} vs {}", i.tau_Je[k], -du_e);
        }
        assert!(i.tau_Jh.amax() > 1.0, "offset legs must exchange torque");
    }

    /// MODEL.md [I-3]: at the initial pose ∂τ_Jh/∂q_e ≈ [[199, 57.8], [57.8, 20]] N·m/rad.
    #[test]
    fn rotational_stiffness_at_the_initial_pose_matches_model_md() {
        let h = Leg::new(&LegParams::HUMAN, 9.8);
        let e = Leg::new(&LegParams::EXO, 9.8);
        let q0 = crate::model::gait::GaitReference::new(&Default::default()).at(0.0).q;
        let s = Straps::new(&StrapParams::default());
        let k = s.rotational_stiffness(&h.contacts(&Trig::of(&q0)), &e.contacts(&Trig::of(&q0)));
        let expect = Matrix2::new(199.0, 57.8, 57.8, 20.0);
        assert!((k - expect).amax() < 0.6, "{k}");
    }
}
