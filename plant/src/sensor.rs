//! Joint sensors (MODEL.md [I-13]): ideal by default; optionally seeded Gaussian noise on
//! the measured angles and velocities from a dirty derivative of the measured angles.
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | σ | angle noise standard deviation | rad |
//! | τ_v | dirty-derivative time constant | s |
//! | Δt | sample period | s |
//!
//! Dirty derivative, the backward-Euler discretisation of s / (τ_v s + 1):
//! v_k = (τ_v v_{k−1} + (q_k − q_{k−1})) / (τ_v + Δt).

use exo_shared::params::{SensorParams, VelocitySource};
use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// What the sensors report at one sample.
pub use exo_shared::JointMeasurement as Measurement;

/// The measurement model with its state (noise generator, filter memory).
#[derive(Debug, Clone)]
pub struct Sensor {
    noise: Option<(ChaCha8Rng, Normal<f64>)>,
    velocity: VelocitySource,
    tau_v: f64,
    dt: f64,
    /// Previous measured angles [q_h, q_e] and filtered velocities [q̇_h, q̇_e].
    prev_q: [Vector2<f64>; 2],
    v: [Vector2<f64>; 2],
    /// The first sample primes the filter with the true velocities.
    primed: bool,
}

impl Sensor {
    /// A sensor for the given parameters and sample period; `x0` = [q_h, q̇_h, q_e, q̇_e]
    /// at the first sample.
    pub fn new(p: &SensorParams, dt: f64, x0: [Vector2<f64>; 4]) -> Self {
        let noise = (p.angle_noise_std_rad > 0.0).then(|| {
            (
                ChaCha8Rng::seed_from_u64(p.noise_seed),
                Normal::new(0.0, p.angle_noise_std_rad).expect("σ validated finite and ≥ 0"),
            )
        });
        Self {
            noise,
            velocity: p.velocity,
            tau_v: p.velocity_filter_s,
            dt,
            prev_q: [x0[0], x0[2]],
            v: [x0[1], x0[3]],
            primed: false,
        }
    }

    /// Measures the true state x = [q_h, q̇_h, q_e, q̇_e].
    pub fn measure(&mut self, x: [Vector2<f64>; 4]) -> Measurement {
        let mut q = [x[0], x[2]];
        if let Some((rng, normal)) = &mut self.noise {
            for leg in &mut q {
                for a in leg.iter_mut() {
                    *a += normal.sample(rng);
                }
            }
        }
        let v = match self.velocity {
            VelocitySource::Exact => [x[1], x[3]],
            VelocitySource::DirtyDerivative => {
                if self.primed {
                    for j in 0..2 {
                        self.v[j] = (self.tau_v * self.v[j] + (q[j] - self.prev_q[j])) / (self.tau_v + self.dt);
                    }
                } else {
                    self.v = [x[1], x[3]];
                }
                self.v
            }
        };
        self.prev_q = q;
        self.primed = true;
        Measurement { q_h: q[0], dq_h: v[0], q_e: q[1], dq_e: v[1] }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn x(t: f64) -> [Vector2<f64>; 4] {
        let q = Vector2::new(t.sin(), 0.5 * t.cos());
        let dq = Vector2::new(t.cos(), -0.5 * t.sin());
        [q, dq, q, dq]
    }

    #[test]
    fn ideal_sensor_reports_the_truth() {
        let mut s = Sensor::new(&SensorParams::default(), 1e-3, x(0.0));
        let m = s.measure(x(0.3));
        assert_eq!((m.q_h, m.dq_h, m.q_e, m.dq_e), (x(0.3)[0], x(0.3)[1], x(0.3)[2], x(0.3)[3]));
    }

    #[test]
    fn noise_is_seeded_and_has_the_configured_spread() {
        let p = SensorParams { angle_noise_std_rad: 0.01, noise_seed: 7, ..SensorParams::default() };
        let run = || {
            let mut s = Sensor::new(&p, 1e-3, x(0.0));
            (0..4000).map(|_| s.measure(x(0.0)).q_h[0] - x(0.0)[0][0]).collect::<Vec<_>>()
        };
        let (a, b) = (run(), run());
        assert_eq!(a, b, "same seed, same noise");
        let std = (a.iter().map(|e| e * e).sum::<f64>() / a.len() as f64).sqrt();
        assert!((std - 0.01).abs() < 0.0005, "{std}");
    }

    #[test]
    fn dirty_derivative_tracks_a_smooth_velocity() {
        let p = SensorParams { velocity: VelocitySource::DirtyDerivative, ..SensorParams::default() };
        let mut s = Sensor::new(&p, 1e-3, x(0.0));
        let mut m = s.measure(x(0.0));
        for k in 1..=1000 {
            m = s.measure(x(k as f64 * 1e-3));
        }
        // A first-order filter lags by ≈ τ_v + Δt/2 = 2.5 ms: error ≈ 2.5e-3 |q̈|.
        let err = (m.dq_h - x(1.0)[1]).amax();
        assert!(err < 3e-3 && err > 1e-5, "{err}");
    }
}
