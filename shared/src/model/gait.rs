//! The gait reference q_d(t): Eqs. (33)–(34), MODEL.md [I-1] (coefficients in degrees,
//! the sum index i = I, output in radians, analytic derivatives).
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | ω | fundamental frequency | rad/s |
//! | a_h, b_h, a_k, b_k | Fourier coefficients (converted to rad) | rad |
//! | q_h0, q_k0 | offsets (the hip's includes the constant 90°) | rad |
//! | q_d, q̇_d, q̈_d | reference angle, rate, acceleration [hip, knee] | rad, rad/s, rad/s² |
//!
//! A recorded gait (MODEL.md [I-17]) is the same series with up to 16 harmonics.

use crate::model::gait_file::{FourierSeries, MAX_HARMONICS};
use crate::params::{ReferenceParams, ReferenceSource};
use nalgebra::Vector2;

/// The reference and its first two derivatives at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefSample {
    /// q_d, rad.
    pub q: Vector2<f64>,
    /// q̇_d, rad/s.
    pub dq: Vector2<f64>,
    /// q̈_d, rad/s².
    pub ddq: Vector2<f64>,
}

/// Eqs. (33)–(34) in radians, with `n` harmonics: the paper's four, or up to
/// [`MAX_HARMONICS`] from a fitted gait file (MODEL.md [I-17]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitReference {
    /// ω, rad/s.
    pub omega: f64,
    /// (90° + q_h0) in rad.
    q_h0: f64,
    /// q_k0 in rad.
    q_k0: f64,
    /// Harmonics in use (4 for the paper's series).
    n: usize,
    /// Hip: a_h[i], b_h[i] in rad, i = 1..n; the hip sum enters with a minus sign.
    a_h: [f64; MAX_HARMONICS],
    b_h: [f64; MAX_HARMONICS],
    /// Knee: a_k[i], b_k[i] in rad.
    a_k: [f64; MAX_HARMONICS],
    b_k: [f64; MAX_HARMONICS],
}

impl GaitReference {
    /// The scenario's reference: the paper's series from its degree coefficients, or the
    /// fitted gait file.
    ///
    /// # Panics
    /// With `source = "file"` on a scenario that was not resolved (every scenario read by
    /// [`crate::params::Scenario::from_file`] or `from_toml_str` is).
    pub fn new(p: &ReferenceParams) -> Self {
        match p.source {
            ReferenceSource::Fourier => Self::paper(p),
            ReferenceSource::File => {
                let fit = p.fitted.expect("a `source = \"file\"` reference is fitted when the scenario is resolved");
                Self::from_series(&fit.series)
            }
        }
    }

    /// Eqs. (33)–(34) from the degree coefficients of the scenario.
    fn paper(p: &ReferenceParams) -> Self {
        let r = std::f64::consts::PI / 180.0;
        let widen = |x: [f64; 4]| {
            let mut out = [0.0; MAX_HARMONICS];
            for (o, v) in out.iter_mut().zip(x) {
                *o = v * r;
            }
            out
        };
        Self {
            omega: p.omega_rad_s,
            q_h0: (90.0 + p.hip_offset_deg) * r,
            q_k0: p.knee_offset_deg * r,
            n: 4,
            a_h: widen(p.hip_sin_deg),
            b_h: widen(p.hip_cos_deg),
            a_k: widen(p.knee_sin_deg),
            b_k: widen(p.knee_cos_deg),
        }
    }

    /// A fitted series q_j = c_0 + Σ (a sin + b cos), MODEL.md [I-17]: the hip's
    /// coefficients are negated (exactly) because Eq. (33) subtracts its sum.
    pub fn from_series(f: &FourierSeries) -> Self {
        Self {
            omega: f.omega,
            q_h0: f.c0[0],
            q_k0: f.c0[1],
            n: f.n.clamp(1, MAX_HARMONICS),
            a_h: f.a[0].map(|x| -x),
            b_h: f.b[0].map(|x| -x),
            a_k: f.a[1],
            b_k: f.b[1],
        }
    }

    /// The period 2π/ω, s.
    pub fn period_s(&self) -> f64 {
        std::f64::consts::TAU / self.omega
    }

    /// q_d, q̇_d, q̈_d at time t (s).
    #[inline]
    pub fn at(&self, t: f64) -> RefSample {
        let (s, c) = (self.omega * t).sin_cos();
        self.at_phase(s, c)
    }

    /// The reference from sin(ωt), cos(ωt): the harmonics follow by angle addition,
    /// so one `sin_cos` serves all n.
    ///
    /// θ_h1 = q_h0 − Σ_i (a_h[i] sin iωt + b_h[i] cos iωt)       (Eq. 33)
    /// θ_h2 = q_k0 + Σ_i (a_k[i] sin iωt + b_k[i] cos iωt)       (Eq. 34)
    /// d/dt (a sin iωt + b cos iωt)   =  iω (a cos iωt − b sin iωt)
    /// d²/dt² (a sin iωt + b cos iωt) = −(iω)² (a sin iωt + b cos iωt)
    #[inline]
    pub fn at_phase(&self, s1: f64, c1: f64) -> RefSample {
        let (mut s, mut c) = (s1, c1);
        let mut hip = [0.0; 3];
        let mut knee = [0.0; 3];
        for i in 0..self.n {
            if i > 0 {
                // sin((i+1)x), cos((i+1)x) from sin(ix), cos(ix) and sin x, cos x.
                (s, c) = (s * c1 + c * s1, c * c1 - s * s1);
            }
            let w = (i + 1) as f64 * self.omega;
            let (hv, hd) = (self.a_h[i] * s + self.b_h[i] * c, self.a_h[i] * c - self.b_h[i] * s);
            let (kv, kd) = (self.a_k[i] * s + self.b_k[i] * c, self.a_k[i] * c - self.b_k[i] * s);
            hip[0] += hv;
            hip[1] += w * hd;
            hip[2] -= w * w * hv;
            knee[0] += kv;
            knee[1] += w * kd;
            knee[2] -= w * w * kv;
        }
        RefSample {
            q: Vector2::new(self.q_h0 - hip[0], self.q_k0 + knee[0]),
            dq: Vector2::new(-hip[1], knee[1]),
            ddq: Vector2::new(-hip[2], knee[2]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gait() -> GaitReference {
        GaitReference::new(&ReferenceParams::default())
    }

    /// MODEL.md [I-1]: hip 82.7°..120.8°, knee −50.4°..−3.1°, peak speeds 0.64 / 1.01 rad/s.
    #[test]
    fn ranges_and_peak_speeds_match_model_md() {
        let g = gait();
        let (mut lo, mut hi, mut vmax) = ([f64::MAX; 2], [f64::MIN; 2], [0.0f64; 2]);
        for k in 0..5000 {
            let r = g.at(k as f64 * 1e-3);
            for j in 0..2 {
                lo[j] = lo[j].min(r.q[j].to_degrees());
                hi[j] = hi[j].max(r.q[j].to_degrees());
                vmax[j] = vmax[j].max(r.dq[j].abs());
            }
        }
        assert!((lo[0] - 82.7).abs() < 0.05 && (hi[0] - 120.8).abs() < 0.05, "hip {lo:?} {hi:?}");
        assert!((lo[1] + 50.4).abs() < 0.05 && (hi[1] + 3.1).abs() < 0.05, "knee {lo:?} {hi:?}");
        assert!((vmax[0] - 0.64).abs() < 0.005 && (vmax[1] - 1.01).abs() < 0.005, "{vmax:?}");
    }

    /// The analytic derivatives agree with central differences of the angle / rate.
    #[test]
    fn derivatives_are_analytic() {
        let g = gait();
        let d = 1e-5;
        for k in 0..50 {
            let t = k as f64 * 0.1;
            let (a, p, m) = (g.at(t), g.at(t + d), g.at(t - d));
            assert!(((p.q - m.q) / (2.0 * d) - a.dq).amax() < 1e-8);
            assert!(((p.dq - m.dq) / (2.0 * d) - a.ddq).amax() < 1e-7);
        }
    }

    #[test]
    fn periodic_with_five_seconds() {
        let g = gait();
        let (a, b) = (g.at(1.234), g.at(6.234));
        assert!((a.q - b.q).amax() < 1e-12 && (a.ddq - b.ddq).amax() < 1e-10);
    }
}
