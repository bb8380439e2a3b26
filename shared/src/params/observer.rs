//! `[observer]`: the human torque-momentum observer (HTMO).

use super::Validator;
use serde::{Deserialize, Serialize};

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

impl ObserverParams {
    /// `[observer]`'s part of [`super::Scenario::validate`].
    pub(super) fn validate(&self, v: &mut Validator) {
        for (i, ell) in self.ell_1_s.iter().enumerate() {
            v.positive(&format!("observer.ell_1_s[{i}]"), *ell);
        }
        v.non_negative("observer.output_lowpass_s", self.output_lowpass_s);
    }
}
