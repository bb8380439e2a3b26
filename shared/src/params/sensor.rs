//! `[sensor]`: the measurement model (noise, velocity source, encoder quantisation).

use super::Validator;
use serde::{Deserialize, Serialize};

/// Where measured joint velocities come from (MODEL.md [I-13]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VelocitySource {
    /// The true velocities (default: ideal sensors).
    Exact,
    /// A dirty derivative (first-order filtered finite difference) of the measured angles.
    DirtyDerivative,
}

/// Measurement model (MODEL.md [I-13]). The default is ideal sensors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorParams {
    /// Standard deviation of the Gaussian noise on every measured joint angle, rad.
    /// Default 0 (no noise).
    pub angle_noise_std_rad: f64,
    /// Seed of the noise generator (same seed → same noise). Default 1.
    pub noise_seed: u64,
    /// Velocity measurement. Default `exact`.
    pub velocity: VelocitySource,
    /// Time constant of the dirty derivative, s. Default 0.002.
    pub velocity_filter_s: f64,
    /// Counts per revolution of the joint encoders (MODEL.md [I-16]): every measured
    /// angle is the noisy angle rounded to the grid of Δ = 2π / counts rad (65 536 →
    /// 9.6e-5 rad per count). 0 to 4 294 967 296 (32 bits); default 0: continuous, no
    /// quantisation. An integer; signed so that a negative value is refused by name.
    pub encoder_counts_per_rev: i64,
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            angle_noise_std_rad: 0.0,
            noise_seed: 1,
            velocity: VelocitySource::Exact,
            velocity_filter_s: 0.002,
            encoder_counts_per_rev: 0,
        }
    }
}

impl SensorParams {
    /// `[sensor]`'s part of [`super::Scenario::validate`].
    pub(super) fn validate(&self, v: &mut Validator) {
        v.non_negative("sensor.angle_noise_std_rad", self.angle_noise_std_rad);
        v.positive("sensor.velocity_filter_s", self.velocity_filter_s);
        // At most a 32-bit encoder (2^32 counts per revolution).
        v.range("sensor.encoder_counts_per_rev", self.encoder_counts_per_rev as f64, 0.0, 4_294_967_296.0);
    }
}
