//! `[plant]`: the plant's integration and its deviation from the nominal model.

use super::Validator;
use serde::{Deserialize, Serialize};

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

impl PlantParams {
    /// `[plant]`'s part of [`super::Scenario::validate`]; the sub-step must divide the
    /// control period `run.control_period_s`.
    pub(super) fn validate(&self, v: &mut Validator, control_period_s: f64) {
        v.range("plant.substep_s", self.substep_s, 1e-7, control_period_s);
        v.positive("plant.human_mass_scale", self.human_mass_scale);
        v.positive("plant.exo_mass_scale", self.exo_mass_scale);
        v.positive("plant.divergence_limit", self.divergence_limit);
        if v.first.is_none() && self.substep_s > 0.0 {
            let n = control_period_s / self.substep_s;
            if (n - n.round()).abs() > 1e-9 * n.max(1.0) {
                v.fail(
                    "plant.substep_s",
                    self.substep_s,
                    "must divide run.control_period_s into a whole number of sub-steps",
                );
            }
        }
    }
}
