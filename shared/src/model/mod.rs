//! The human + exoskeleton model that every stage shares (MODEL.md [I-1]–[I-6], [I-9]).
//!
//! The plant builds it with its own (possibly scaled) masses; every controller-side
//! computation (HTMO, τ_crt, APC, LQR, AANSMC) uses [`Model::nominal`].
#![allow(non_snake_case)]

pub mod anthropometry;
pub mod friction;
pub mod gait;
pub mod gait_file;
pub mod leg;
pub mod patient;
pub mod strap;

pub use friction::Friction;
pub use gait::{GaitReference, RefSample};
pub use leg::{Contacts, Leg, Trig};
pub use patient::PatientLaw;
pub use strap::{Interaction, Straps};

use crate::params::{CoriolisForm, Scenario};
use nalgebra::{Matrix2, Vector2};

/// Every law of the coupled system, in one value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    /// The wearer's leg.
    pub human: Leg,
    /// The exoskeleton's leg.
    pub exo: Leg,
    /// The straps between them.
    pub straps: Straps,
    /// Exoskeleton joint friction.
    pub friction: Friction,
    /// The gait reference q_d(t).
    pub gait: GaitReference,
    /// τ_crt and the participation ramp.
    pub patient: PatientLaw,
    /// Coriolis form of the HTMO and the APC regressor.
    pub coriolis: CoriolisForm,
}

impl Model {
    /// The nominal model: what every controller-side computation uses.
    pub fn nominal(s: &Scenario) -> Self {
        Self::with_scales(s, 1.0, 1.0)
    }

    /// The plant's model: the nominal one with the plant-only mass/inertia scales of
    /// MODEL.md [I-13].
    pub fn plant(s: &Scenario) -> Self {
        Self::with_scales(s, s.plant.human_mass_scale, s.plant.exo_mass_scale)
    }

    fn with_scales(s: &Scenario, human_scale: f64, exo_scale: f64) -> Self {
        let m = &s.model;
        Self {
            human: Leg::new(&m.human.scaled_mass(human_scale), m.gravity_m_s2),
            exo: Leg::new(&m.exo.scaled_mass(exo_scale), m.gravity_m_s2),
            straps: Straps::new(&m.strap),
            friction: Friction::new(&m.friction),
            gait: GaitReference::new(&s.reference),
            patient: PatientLaw::new(&s.patient),
            coriolis: m.coriolis,
        }
    }

    /// Strap interaction torques at measured or true states (MODEL.md [I-3]).
    #[inline]
    pub fn interaction(&self, t_h: &Trig, dq_h: &Vector2<f64>, t_e: &Trig, dq_e: &Vector2<f64>) -> Interaction {
        self.straps.interaction(&self.human.contacts(t_h), dq_h, &self.exo.contacts(t_e), dq_e)
    }
}

/// The start of every run, MODEL.md [I-9].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialState {
    /// q_h(0) = q_d(0), rad.
    pub q_h: Vector2<f64>,
    /// q̇_h(0) = q̇_d(0), rad/s.
    pub dq_h: Vector2<f64>,
    /// q_ed(0): the strap equation (16) solved for τ_Jh = τ_Jhd(0) = τ_crt(0), rad.
    pub q_ed: Vector2<f64>,
    /// q_e(0) = q_ed(0), rad.
    pub q_e: Vector2<f64>,
    /// q̇_e(0) = q̇_h(0), rad/s.
    pub dq_e: Vector2<f64>,
}

/// The strap equation of MODEL.md [I-9] could not be solved.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("the initial exoskeleton pose (strap equation 16) did not converge: residual {residual_nm:.3e} N·m")]
pub struct InitialStateError {
    /// |τ_Jh − τ_Jhd| at the last iterate, N·m.
    pub residual_nm: f64,
}

impl InitialState {
    /// Newton iteration on τ_Jh(q_h, q̇_h, q_ed, q̇_ed = q̇_h) = τ_crt(0), MODEL.md [I-9],
    /// from q_ed = q_h, with a central-difference Jacobian (off the hot path).
    pub fn solve(model: &Model) -> Result<Self, InitialStateError> {
        /// Converged when the torque residual is below this, N·m.
        const TOL_NM: f64 = 1e-12;
        /// Jacobian step, rad.
        const STEP: f64 = 1e-7;
        let r = model.gait.at(0.0);
        let (q_h, dq_h) = (r.q, r.dq);
        let t_h = Trig::of(&q_h);
        let target = model.patient.required_torque(&model.human, &r, &t_h, (&q_h, &dq_h), None);
        let residual = |x: &Vector2<f64>| model.interaction(&t_h, &dq_h, &Trig::of(x), &dq_h).tau_Jh - target;
        let mut x = q_h;
        let mut f = residual(&x);
        for _ in 0..50 {
            if f.amax() < TOL_NM {
                break;
            }
            let mut jac = Matrix2::zeros();
            for i in 0..2 {
                let mut d = Vector2::zeros();
                d[i] = STEP;
                jac.set_column(i, &((residual(&(x + d)) - residual(&(x - d))) / (2.0 * STEP)));
            }
            let Some(step) = jac.lu().solve(&f) else {
                break;
            };
            x -= step;
            f = residual(&x);
        }
        if !f.amax().is_finite() || f.amax() >= 1e-9 {
            return Err(InitialStateError { residual_nm: f.amax() });
        }
        Ok(Self { q_h, dq_h, q_ed: x, q_e: x, dq_e: dq_h })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_strap_torque_equals_the_required_torque() {
        let model = Model::nominal(&Scenario::default());
        let ic = InitialState::solve(&model).unwrap();
        let r = model.gait.at(0.0);
        let t_h = Trig::of(&ic.q_h);
        let target = model.patient.required_torque(&model.human, &r, &t_h, (&ic.q_h, &ic.dq_h), None);
        let tau = model.interaction(&t_h, &ic.dq_h, &Trig::of(&ic.q_e), &ic.dq_e).tau_Jh;
        assert!((tau - target).amax() < 1e-9, "{tau} vs {target}");
        // The exo must sit visibly off the human to produce the full required torque.
        assert!((ic.q_e - ic.q_h).amax() > 0.05, "{}", ic.q_e - ic.q_h);
    }
}
