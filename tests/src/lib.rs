//! Helpers shared by the cross-crate and multi-process tests in `tests/tests/`.
#![warn(missing_docs)]

use exo_shared::params::{ControllerKind, Scenario};

/// The default scenario with the given controller, participation and duration.
pub fn scenario(controller: ControllerKind, patient: f64, duration_s: f64) -> Scenario {
    let mut s = Scenario::default();
    s.run.controller = controller;
    s.run.patient = patient;
    s.run.duration_s = duration_s;
    s.validate().expect("test scenarios are valid");
    s
}
