//! The simulated wearer: the required torque τ_crt (= τ_htotald) of Eq. (15) and the
//! patient's own torque τ_h = p r(t) τ_crt, MODEL.md [I-4], [I-9].
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | τ_crt | torque the trajectory requires of the human joints | N·m |
//! | K_P, K_D | gains of the computed-torque form | 1/s², 1/s |
//! | p | participation (0.35, 0.70, 1.00 in the paper) | 1 |
//! | r(t) | start-up ramp | 1 |
//! | T_r | ramp duration | s |
#![allow(non_snake_case)]

use crate::model::gait::RefSample;
use crate::model::leg::{Leg, Trig};
use crate::params::{PatientParams, Ramp, RequiredTorque};
use nalgebra::Vector2;

/// τ_crt and the participation ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatientLaw {
    /// Form of τ_crt.
    pub form: RequiredTorque,
    /// K_P, 1/s².
    pub K_P: f64,
    /// K_D, 1/s.
    pub K_D: f64,
    /// Ramp kind.
    pub ramp: Ramp,
    /// T_r, s.
    pub T_r: f64,
}

impl PatientLaw {
    /// From the scenario's patient table.
    pub fn new(p: &PatientParams) -> Self {
        Self { form: p.required_torque, K_P: p.kp_1_s2, K_D: p.kd_1_s, ramp: p.ramp, T_r: p.ramp_s }
    }

    /// Required torque, MODEL.md [I-4], on the nominal human model `leg`:
    ///
    /// computed torque (default):
    ///   τ_crt = M_h(q_h) [q̈_d + K_D (q̇_d − q̇_h) + K_P (q_d − q_h)] + C_h q̇_h + G_h(q_h)
    /// pure inverse dynamics (variant):
    ///   τ_crt = M_h(q_d) q̈_d + C_h(q_d, q̇_d) q̇_d + G_h(q_d)
    ///
    /// `known` is (C_h(q_h, q̇_h) q̇_h, G_h(q_h)), N·m, when the caller has them already
    /// (the plant does); `None` computes them here. The result is bit-identical either way.
    #[inline]
    pub fn required_torque(
        &self,
        leg: &Leg,
        r: &RefSample,
        t_h: &Trig,
        (q_h, dq_h): (&Vector2<f64>, &Vector2<f64>),
        known: Option<(&Vector2<f64>, &Vector2<f64>)>,
    ) -> Vector2<f64> {
        match self.form {
            RequiredTorque::ComputedTorque => {
                let a = r.ddq + self.K_D * (r.dq - dq_h) + self.K_P * (r.q - q_h);
                match known {
                    Some((c_h, g_h)) => leg.mass(t_h) * a + c_h + g_h,
                    None => leg.mass(t_h) * a + leg.coriolis_torque(t_h, dq_h) + leg.gravity(t_h),
                }
            }
            RequiredTorque::PureInverseDynamics => {
                let t_d = Trig::of(&r.q);
                leg.mass(&t_d) * r.ddq + leg.coriolis_torque(&t_d, &r.dq) + leg.gravity(&t_d)
            }
        }
    }

    /// Start-up ramp, MODEL.md [I-9]: r(t) = (1 − cos(π t / T_r)) / 2 for t < T_r, then 1.
    #[inline]
    pub fn ramp(&self, t: f64) -> f64 {
        match self.ramp {
            Ramp::Cosine if t < self.T_r => 0.5 * (1.0 - (std::f64::consts::PI * t / self.T_r).cos()),
            _ => 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::gait::GaitReference;
    use crate::params::LegParams;

    #[test]
    fn computed_torque_equals_inverse_dynamics_on_the_reference() {
        let leg = Leg::new(&LegParams::HUMAN, 9.8);
        let g = GaitReference::new(&Default::default());
        let ct = PatientLaw::new(&PatientParams::default());
        let id = PatientLaw { form: RequiredTorque::PureInverseDynamics, ..ct };
        for k in 0..20 {
            let r = g.at(k as f64 * 0.25);
            let t = Trig::of(&r.q);
            let a = ct.required_torque(&leg, &r, &t, (&r.q, &r.dq), None);
            let b = id.required_torque(&leg, &r, &t, (&r.q, &r.dq), None);
            assert!((a - b).amax() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn computed_torque_pushes_back_toward_the_reference() {
        let leg = Leg::new(&LegParams::HUMAN, 9.8);
        let r = GaitReference::new(&Default::default()).at(1.0);
        let law = PatientLaw::new(&PatientParams::default());
        let q = r.q + Vector2::new(0.05, 0.0);
        let t = Trig::of(&q);
        let on = law.required_torque(&leg, &r, &Trig::of(&r.q), (&r.q, &r.dq), None);
        let off = law.required_torque(&leg, &r, &t, (&q, &r.dq), None);
        // Ahead on the hip → less hip torque than the gravity-and-inertia torque there.
        let neutral = leg.mass(&t) * r.ddq + leg.coriolis_torque(&t, &r.dq) + leg.gravity(&t);
        assert!(off[0] < neutral[0], "{off} vs {neutral} (on-reference {on})");
    }

    #[test]
    fn ramp_starts_at_zero_and_reaches_one_smoothly() {
        let law = PatientLaw::new(&PatientParams::default());
        assert_eq!(law.ramp(0.0), 0.0);
        assert!((law.ramp(0.25) - 0.5).abs() < 1e-15);
        assert_eq!(law.ramp(0.5), 1.0);
        assert_eq!(law.ramp(3.0), 1.0);
        let none = PatientLaw { ramp: Ramp::None, ..law };
        assert_eq!(none.ramp(0.0), 1.0);
    }
}
