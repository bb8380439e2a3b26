//! What every exo-aan stage needs and nothing stage-specific: scenario parameters, the
//! human/exoskeleton model of the paper as MODEL.md settles it, and the trace and
//! metrics formats.
#![warn(missing_docs)]

pub mod metrics;
pub mod model;
pub mod params;
pub mod signals;
pub mod trace;

pub use params::{ControllerKind, Scenario, ScenarioError};
pub use signals::{Command, JointMeasurement};
