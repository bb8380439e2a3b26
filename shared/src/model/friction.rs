//! Exoskeleton joint friction: Eq. (19) with MODEL.md [I-6] (dissipative signs, standard
//! Stribeck reading by default, smoothed sign).
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | v (θ̇_ej) | joint velocity | rad/s |
//! | f_c, f_s | Coulomb and static levels | N·m |
//! | f_v | viscous coefficient | N·m·s/rad |
//! | v_s (θ_js) | Stribeck velocity | rad/s |
//! | α | Stribeck exponent | 1 |
//! | ε | smoothing of sgn(v) as tanh(v/ε) | rad/s |

use crate::params::FrictionParams;

/// Stribeck friction law of one joint (both joints use the same values).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    /// f_c, N·m.
    pub f_c: f64,
    /// f_s, N·m.
    pub f_s: f64,
    /// f_v, N·m·s/rad.
    pub f_v: f64,
    /// v_s, rad/s.
    pub v_s: f64,
    /// α.
    pub alpha: f64,
    /// ε, rad/s.
    pub eps: f64,
}

impl Friction {
    /// From the scenario's friction table.
    pub fn new(p: &FrictionParams) -> Self {
        Self {
            f_c: p.coulomb_nm,
            f_s: p.static_nm,
            f_v: p.viscous_nm_s_rad,
            v_s: p.stribeck_velocity_rad_s,
            alpha: p.stribeck_exponent,
            eps: p.sign_smoothing_rad_s,
        }
    }

    /// Smoothed sign tanh(v/ε), MODEL.md [I-6].
    #[inline]
    pub fn sgn(&self, v: f64) -> f64 {
        (v / self.eps).tanh()
    }

    /// Friction magnitude f_c + (f_s − f_c) exp(−|v/v_s|^α): the n4 / n6 of Eq. (23)'s
    /// regressor, read per joint (MODEL.md [I-6]), N·m.
    #[inline]
    pub fn magnitude(&self, v: f64) -> f64 {
        self.f_c + (self.f_s - self.f_c) * (-(v / self.v_s).abs().powf(self.alpha)).exp()
    }

    /// τ_f(v) = [f_c + (f_s − f_c) exp(−|v/v_s|^α)] tanh(v/ε) + f_v v, N·m
    /// (Eq. 19 with the dissipative signs of MODEL.md [I-6]).
    #[inline]
    pub fn torque(&self, v: f64) -> f64 {
        self.magnitude(v) * self.sgn(v) + self.f_v * v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_friction_is_static_at_rest_and_decays_toward_coulomb() {
        let f = Friction::new(&FrictionParams::default());
        assert_eq!(f.magnitude(0.0), 11.55);
        // MODEL.md: the level varies between ≈ 9 and 11.55 N·m over the gait (|v| ≤ 1.01 rad/s).
        let m = f.magnitude(1.01);
        assert!(m > 8.5 && m < 10.0, "{m}");
        assert!(f.magnitude(50.0) - 4.27 < 1e-9);
    }

    #[test]
    fn friction_always_dissipates() {
        let f = Friction::new(&FrictionParams::default());
        for i in -200..=200 {
            let v = i as f64 * 0.013;
            assert!(f.torque(v) * v >= 0.0, "v = {v}");
        }
        assert_eq!(f.torque(0.0), 0.0);
    }

    /// MODEL.md [I-6]: the literal reading (α = −1.38, v_s = 107.17 rad/s) is exactly
    /// Coulomb + viscous at gait speeds.
    #[test]
    fn literal_reading_is_pure_coulomb_at_gait_speeds() {
        let f = Friction::new(&FrictionParams {
            stribeck_exponent: -1.38,
            stribeck_velocity_rad_s: 107.17,
            ..FrictionParams::default()
        });
        for v in [0.0, 1e-6, 0.3, 1.01, -0.64] {
            assert!((f.magnitude(v) - 4.27).abs() < 1e-30, "v = {v}: {}", f.magnitude(v));
        }
    }
}
