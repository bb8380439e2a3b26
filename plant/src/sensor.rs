//! Joint sensors (MODEL.md [I-13], [I-16]): ideal by default; optionally seeded Gaussian
//! noise on the measured angles, encoder quantisation of the measured angles, and
//! velocities from a dirty derivative of the measured angles.
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | q | true joint angle | rad |
//! | n | angle noise, Gaussian N(0, σ²), seeded | rad |
//! | σ | angle noise standard deviation | rad |
//! | N | encoder counts per revolution (0: continuous) | 1 |
//! | Δ | one count, 2π / N | rad |
//! | τ_v | dirty-derivative time constant | s |
//! | Δt | sample period | s |
//!
//! Measured angle, [I-16]: q_m = Q(q + n), with Q(x) = Δ · round(x / Δ) when N > 0 (every
//! reading on the count grid, |Q(x) − x| ≤ Δ/2) and Q(x) = x when N = 0, the default
//! (then nothing is computed: the readings are bit-identical to a sensor without the
//! option).
//!
//! Dirty derivative of the measured (noisy, quantised) angles, the backward-Euler
//! discretisation of s / (τ_v s + 1):
//! v_k = (τ_v v_{k−1} + (q_m,k − q_m,k−1)) / (τ_v + Δt).
//! With `velocity = "exact"` the velocities are the true ones, unquantised.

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
    /// One encoder count Δ = 2π / N, rad; `None` for continuous angles (N = 0).
    count_rad: Option<f64>,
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
        let count_rad = (p.encoder_counts_per_rev > 0).then(|| std::f64::consts::TAU / p.encoder_counts_per_rev as f64);
        Self {
            noise,
            count_rad,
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
        if let Some(delta) = self.count_rad {
            for leg in &mut q {
                for a in leg.iter_mut() {
                    *a = quantise(*a, delta);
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

/// Q(x) = Δ · round(x / Δ): the encoder reading of angle x (rad) with one count of Δ rad,
/// MODEL.md [I-16]. Halves round away from zero.
pub fn quantise(x: f64, delta: f64) -> f64 {
    delta * (x / delta).round()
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

    /// 65 536 counts per revolution: Δ = 2π / 65 536 ≈ 9.6e-5 rad.
    const COUNTS: i64 = 65_536;

    /// |x/Δ − round(x/Δ)| for a reading x: 0 up to rounding on the grid. Readings are
    /// below 2 rad, i.e. below 2.1e4 counts, so x/Δ carries ≈ 2.1e4 · 2.2e-16 ≈ 5e-12 of
    /// rounding; 1e-9 leaves margin and is still 1e-9 of a count.
    fn off_grid(x: f64, delta: f64) -> f64 {
        (x / delta - (x / delta).round()).abs()
    }
    const ON_GRID: f64 = 1e-9;

    fn readings(m: &Measurement) -> [f64; 4] {
        [m.q_h[0], m.q_h[1], m.q_e[0], m.q_e[1]]
    }

    #[test]
    fn encoder_readings_lie_on_the_count_grid_within_half_a_count() {
        let p = SensorParams { encoder_counts_per_rev: COUNTS, ..SensorParams::default() };
        let delta = std::f64::consts::TAU / COUNTS as f64;
        assert!((delta - 9.5874e-5).abs() < 1e-9, "{delta}");
        let mut s = Sensor::new(&p, 1e-3, x(0.0));
        let mut worst: f64 = 0.0;
        for k in 0..5000 {
            let truth = x(k as f64 * 1e-3);
            let m = s.measure(truth);
            let t = [truth[0][0], truth[0][1], truth[2][0], truth[2][1]];
            for (r, q) in readings(&m).into_iter().zip(t) {
                assert!(off_grid(r, delta) < ON_GRID, "{r} is {} counts off the grid", off_grid(r, delta));
                // Without noise the error is the rounding alone: at most half a count,
                // plus the last-bit rounding of x/Δ and Δ·n (1e-15 rad ≈ 4 ulp at 2 rad).
                assert!((r - q).abs() <= 0.5 * delta + 1e-15, "{r} vs {q}");
                worst = worst.max((r - q).abs());
            }
            // Exact velocities stay exact: only the angles are quantised.
            assert_eq!((m.dq_h, m.dq_e), (truth[1], truth[3]));
        }
        // Over 5 s of motion the rounding error spans the half count (it is not zero).
        assert!(worst > 0.45 * delta, "{worst} vs Δ/2 = {}", 0.5 * delta);
    }

    #[test]
    fn noisy_encoder_readings_are_on_the_grid_and_seeded() {
        let p = SensorParams {
            encoder_counts_per_rev: COUNTS,
            angle_noise_std_rad: 1e-3,
            noise_seed: 11,
            ..SensorParams::default()
        };
        let delta = std::f64::consts::TAU / COUNTS as f64;
        let run = |p: &SensorParams| {
            let mut s = Sensor::new(p, 1e-3, x(0.0));
            (0..2000).flat_map(|k| readings(&s.measure(x(k as f64 * 1e-3)))).collect::<Vec<_>>()
        };
        let (a, b) = (run(&p), run(&p));
        assert_eq!(a, b, "same seed, same readings");
        assert!(a.iter().all(|r| off_grid(*r, delta) < ON_GRID));
        let other = run(&SensorParams { noise_seed: 12, ..p });
        assert_ne!(a, other, "another seed, other readings");
        // Q(q + n), not Q(q) + n: the noise (σ ≈ 10 counts) moves the readings off Q(q).
        let mut s = Sensor::new(&p, 1e-3, x(0.0));
        let moved = (0..200).filter(|_| s.measure(x(0.0)).q_h[0] != quantise(x(0.0)[0][0], delta)).count();
        assert!(moved > 150, "{moved} of 200 readings moved by the noise");
    }

    #[test]
    fn the_counts_key_is_read_and_a_bad_value_is_refused_by_name() {
        use exo_shared::params::{Scenario, ScenarioError};
        let s = Scenario::from_toml_str("[sensor]\nencoder_counts_per_rev = 65536\n", "t").unwrap();
        assert_eq!(s.sensor.encoder_counts_per_rev, COUNTS);
        for bad in ["-1", "8589934592"] {
            match Scenario::from_toml_str(&format!("[sensor]\nencoder_counts_per_rev = {bad}\n"), "t") {
                Err(ScenarioError::Invalid { key, .. }) => assert_eq!(key, "sensor.encoder_counts_per_rev"),
                other => panic!("{bad}: {other:?}"),
            }
        }
        // Not an integer: a parse error that quotes the line with the key.
        let e = Scenario::from_toml_str("[sensor]\nencoder_counts_per_rev = 4096.5\n", "t").unwrap_err();
        assert!(matches!(e, ScenarioError::Parse { .. }) && e.to_string().contains("encoder_counts_per_rev"), "{e}");
    }

    /// N = 0 is the sensor as it was before the option: noise, then the dirty derivative
    /// of the noisy angles, computed here by hand with the same generator, bit for bit.
    #[test]
    fn zero_counts_is_the_continuous_sensor_bit_for_bit() {
        let p = SensorParams {
            angle_noise_std_rad: 2e-4,
            noise_seed: 3,
            velocity: VelocitySource::DirtyDerivative,
            encoder_counts_per_rev: 0,
            ..SensorParams::default()
        };
        let (dt, tau_v) = (1e-3, p.velocity_filter_s);
        let mut s = Sensor::new(&p, dt, x(0.0));
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let normal = Normal::new(0.0, 2e-4).unwrap();
        let (mut prev, mut v) = ([Vector2::zeros(); 2], [Vector2::zeros(); 2]);
        for k in 0..500 {
            let truth = x(k as f64 * dt);
            let mut q = [truth[0], truth[2]];
            for leg in &mut q {
                for a in leg.iter_mut() {
                    *a += normal.sample(&mut rng);
                }
            }
            for j in 0..2 {
                v[j] = if k == 0 { truth[2 * j + 1] } else { (tau_v * v[j] + (q[j] - prev[j])) / (tau_v + dt) };
            }
            prev = q;
            let m = s.measure(truth);
            assert_eq!((m.q_h, m.dq_h, m.q_e, m.dq_e), (q[0], v[0], q[1], v[1]), "sample {k}");
        }
    }

    /// The dirty derivative differentiates the readings (quantised angles), not the true
    /// angles: a slow ramp on a coarse 4096-count grid (Δ ≈ 1.5 mrad) moves one count every
    /// few samples, so between steps the measured velocity decays towards 0.
    #[test]
    fn the_dirty_derivative_works_on_the_quantised_readings() {
        let p = SensorParams {
            encoder_counts_per_rev: 4096,
            velocity: VelocitySource::DirtyDerivative,
            ..SensorParams::default()
        };
        let (dt, tau_v) = (1e-3, p.velocity_filter_s);
        let delta = std::f64::consts::TAU / 4096.0;
        // q = 0.3 + 0.5 t rad (q̇ = 0.5 rad/s: one count per ≈ 3.1 ms).
        let ramp = |t: f64| {
            let q = Vector2::new(0.3 + 0.5 * t, -0.2 - 0.5 * t);
            let dq = Vector2::new(0.5, -0.5);
            [q, dq, q, dq]
        };
        let mut s = Sensor::new(&p, dt, ramp(0.0));
        let mut prev = s.measure(ramp(0.0));
        let mut v = prev.dq_h;
        let mut spread: f64 = 0.0;
        for k in 1..1000 {
            let m = s.measure(ramp(k as f64 * dt));
            v = (tau_v * v + (m.q_h - prev.q_h)) / (tau_v + dt);
            assert_eq!(m.dq_h, v, "sample {k}: the derivative of the readings");
            assert!(off_grid(m.q_h[0], delta) < ON_GRID);
            if k > 100 {
                spread = spread.max((m.dq_h[0] - 0.5).abs());
            }
            prev = m;
        }
        // On continuous angles the filtered ramp settles at 0.5 rad/s exactly (to
        // rounding); on the readings it keeps rippling by a good part of that.
        assert!(spread > 0.1, "velocity ripple {spread} rad/s");
    }
}
