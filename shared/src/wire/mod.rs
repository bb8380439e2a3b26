//! The wire types of the pipeline: one file per edge of the loop graph, each a
//! `#[repr(C)]`, fixed-size, `ZeroCopySend` payload with a pinned `type_name` (so every
//! binary agrees on the type), units in field names, and on every sample its `seq`, the
//! simulated time it is valid for and its CLOCK_MONOTONIC publish stamp.
//!
//! nalgebra types stay off the wire; conversions live next to each type.

pub mod command;
pub mod estimate;
pub mod health;
pub mod joint_state;
pub mod truth;

pub use command::{CommandMode, TorqueCommand};
pub use estimate::TorqueEstimate;
pub use health::{
    FAULT_SLOTS, FaultKind, Grade, Health, LatencySummary, MISS_SLOTS, MissKind, ProcessKind, StageState,
};
pub use joint_state::JointState;
pub use truth::PlantTruth;

/// `[f64; 2]` from a `Vector2`.
#[inline]
pub(crate) fn arr(v: &nalgebra::Vector2<f64>) -> [f64; 2] {
    [v[0], v[1]]
}

/// `Vector2` from `[f64; 2]`.
#[inline]
pub(crate) fn vec2(a: [f64; 2]) -> nalgebra::Vector2<f64> {
    nalgebra::Vector2::new(a[0], a[1])
}
