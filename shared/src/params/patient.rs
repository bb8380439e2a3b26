//! `[patient]`: the simulated wearer's required torque and participation ramp.

use super::Validator;
use serde::{Deserialize, Serialize};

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

impl PatientParams {
    /// `[patient]`'s part of [`super::Scenario::validate`].
    pub(super) fn validate(&self, v: &mut Validator) {
        v.non_negative("patient.kp_1_s2", self.kp_1_s2);
        v.non_negative("patient.kd_1_s", self.kd_1_s);
        v.positive("patient.ramp_s", self.ramp_s);
    }
}
