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
    ///
    /// Evaluated as tanh|x| = e / (e + 2) with e = expm1(2|x|), odd in x: one `expm1`
    /// instead of the library's `tanh` (which calls it and more), within 2 ulp of it
    /// (1 ulp relative on 95 % of inputs identical, measured over [−20, 20]). tanh rounds
    /// to exactly ±1.0 for |x| ≥ 19.0616, so beyond 19.1 nothing is computed: the
    /// plant's most common case costs nothing.
    #[inline]
    pub fn sgn(&self, v: f64) -> f64 {
        let x = v / self.eps;
        let a = x.abs();
        if a >= 19.1 {
            return 1.0f64.copysign(x);
        }
        let e = (2.0 * a).exp_m1();
        (e / (e + 2.0)).copysign(x)
    }

    /// Friction magnitude f_c + (f_s − f_c) exp(−|v/v_s|^α): the n4 / n6 of Eq. (23)'s
    /// regressor, read per joint (MODEL.md [I-6]), N·m.
    ///
    /// |v/v_s|^α is evaluated as exp(α ln|v/v_s|) (agrees with `powf` to 2e-15
    /// relative, at a third of the cost); v = 0 gives ln = −∞, hence |v/v_s|^α = 0 for
    /// α > 0 (static level) and +∞ for α < 0 (Coulomb level), as the limits require.
    #[inline]
    pub fn magnitude(&self, v: f64) -> f64 {
        let power = (self.alpha * (v / self.v_s).abs().ln()).exp();
        self.f_c + (self.f_s - self.f_c) * (-power).exp()
    }

    /// dτ_f/dv, N·m·s/rad (the derivative of [`Self::torque`], analytic: the smoothed
    /// sign's (1 − sgn²)/ε times the magnitude, the Stribeck term's
    /// −(f_s − f_c) e^(−p) α p / v with p = |v/v_s|^α, and f_v).
    #[inline]
    pub fn slope(&self, v: f64) -> f64 {
        let sgn = self.sgn(v);
        let p = (self.alpha * (v / self.v_s).abs().ln()).exp();
        let decay = (-p).exp();
        let magnitude = self.f_c + (self.f_s - self.f_c) * decay;
        let stribeck =
            if v == 0.0 || !p.is_finite() { 0.0 } else { -(self.f_s - self.f_c) * decay * self.alpha * p / v };
        magnitude * (1.0 - sgn * sgn) / self.eps + stribeck * sgn + self.f_v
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
    fn smoothed_sign_agrees_with_tanh() {
        let f = Friction::new(&FrictionParams::default());
        for i in -300_000..=300_000 {
            let v = i as f64 * 4e-6;
            let t = (v / f.eps).tanh();
            assert!((f.sgn(v) - t).abs() <= 2.0 * f64::EPSILON * t.abs().max(f64::MIN_POSITIVE), "v = {v}");
        }
        assert_eq!(f.sgn(0.0), 0.0);
        assert_eq!(f.sgn(1.0), 1.0);
        assert_eq!(f.sgn(-1.0), -1.0);
    }

    /// The analytic slope matches a central difference of the torque (default and
    /// literal friction, across stiction and gait speeds).
    #[test]
    fn slope_is_the_derivative_of_the_torque() {
        for p in [
            FrictionParams::default(),
            FrictionParams { stribeck_exponent: -1.38, stribeck_velocity_rad_s: 107.17, ..FrictionParams::default() },
        ] {
            let f = Friction::new(&p);
            for v in [-2.0, -0.3, -0.03, -0.005, 0.004, 0.02, 0.1, 0.7, 1.9] {
                let h = 1e-6;
                let fd = (f.torque(v + h) - f.torque(v - h)) / (2.0 * h);
                assert!((f.slope(v) - fd).abs() < 1e-4 * fd.abs().max(1.0), "v {v}: {} vs {fd}", f.slope(v));
            }
        }
    }

    #[test]
    fn magnitude_agrees_with_the_powf_form() {
        let f = Friction::new(&FrictionParams::default());
        for i in 0..2000 {
            let v = i as f64 * 1e-3 - 1.0;
            let reference = f.f_c + (f.f_s - f.f_c) * (-(v / f.v_s).abs().powf(f.alpha)).exp();
            assert!((f.magnitude(v) - reference).abs() < 1e-13, "v = {v}");
        }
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
