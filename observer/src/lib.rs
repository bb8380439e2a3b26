//! The human torque-momentum observer (HTMO): Eqs. (9)–(14), MODEL.md [I-5].
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | P = M_h(q_h) q̇_h | the human's generalised momentum, Eq. (9) | N·m·s |
//! | P̂ | its estimate, Eq. (11) | N·m·s |
//! | T_o = ℓ (P − P̂) | the residual = estimate of τ_htotal, Eq. (12) | N·m |
//! | b = τ_Jh − G_h + C_hᵀ q̇_h | the known part of Ṗ, Eq. (10) | N·m |
//! | ℓ | observer gain per joint | 1/s |
//! | Δt | sample period | s |
//!
//! With exact data T_o obeys Ṫ_o = ℓ (τ_htotal − T_o) (Eq. 13): a first-order lag of
//! time constant 1/ℓ on the patient's torque. The observer uses the nominal human model,
//! the measured states and τ_Jh from the strap model: no force sensor.
#![warn(missing_docs)]
#![allow(non_snake_case)]

pub mod stage;

use exo_shared::JointMeasurement;
use exo_shared::estimator::{JointFilter, ScheduledDesign};
use exo_shared::model::{Model, Trig};
use exo_shared::params::{ObserverDiscretisation, ObserverParams};
use nalgebra::Vector2;

/// The HTMO with its state.
#[derive(Debug, Clone)]
pub struct Htmo {
    model: Model,
    ell: Vector2<f64>,
    discretisation: ObserverDiscretisation,
    /// Time constant τ of the output low-pass, s (0 = off).
    lowpass_s: f64,
    dt: f64,
    /// Memory: P̂_{k−1}, T_o,{k−1} (unfiltered), b_{k−1}, filtered output.
    p_hat: Vector2<f64>,
    t_o: Vector2<f64>,
    b: Vector2<f64>,
    out: Vector2<f64>,
    started: bool,
    /// The consistent filter of b (with an estimator in front, MODEL.md [I-15]): the
    /// running integral B = Σ Δt b_k and the estimator's filter that B goes through.
    b_filter: Option<(JointFilter, Vector2<f64>)>,
    /// The estimator's wearer designs [clean, noisy].
    b_designs: Option<ScheduledDesign>,
}

impl Htmo {
    /// An observer on the nominal model, sampling every `dt` seconds.
    pub fn new(model: Model, p: &ObserverParams, dt: f64) -> Self {
        Self {
            model,
            ell: Vector2::from(p.ell_1_s),
            discretisation: p.discretisation,
            lowpass_s: p.output_lowpass_s,
            dt,
            p_hat: Vector2::zeros(),
            t_o: Vector2::zeros(),
            b: Vector2::zeros(),
            out: Vector2::zeros(),
            started: false,
            b_filter: None,
            b_designs: None,
        }
    }

    /// The HTMO behind a joint-state estimator whose wearer filter is `design`
    /// (MODEL.md [I-15]). The estimated momentum P = M_h q̂̇_h is the true one seen
    /// through the filter's velocity response H_v; b is put through the same H_v (its
    /// running integral B is filtered like an angle and the filter's rate taken), so
    /// that the residual is H_v (Ṗ − b) = H_v τ_htotal: T_o estimates the wearer's
    /// torque through ℓ/(s + ℓ) · H_v. Without this, the part of τ_Jh that the filter's
    /// lag hides from P but not from b, (1 − H_v) τ_Jh, leaks into T_o and, through
    /// τ_Jhd = τ_crt − T_o and the strap, feeds back positively.
    ///
    /// `designs` is the estimator's wearer filter design, scheduled from clean to noisy
    /// readings; b's filter follows the estimator's schedule ([`Self::schedule`]),
    /// starting noisy as the estimator does.
    pub fn behind_estimator(model: Model, p: &ObserverParams, dt: f64, designs: ScheduledDesign) -> Self {
        let z = Vector2::zeros();
        let mut f = JointFilter::new(designs.clean(), &z, &z);
        designs.apply(&mut f, 1.0);
        Self { b_filter: Some((f, z)), b_designs: Some(designs), ..Self::new(model, p, dt) }
    }

    /// Follows the estimator's schedule s (0 clean … 1 noisy) in b's filter.
    pub fn schedule(&mut self, s: f64) {
        if let (Some((f, _)), Some(d)) = (&mut self.b_filter, &self.b_designs) {
            d.apply(f, s);
        }
    }

    /// Processes sample k and returns T_o,k = τ̂_htotal,k (N·m).
    ///
    /// First sample: P̂_0 = P_0, T_o,0 = 0 (MODEL.md [I-9]). Then, Tustin (default):
    ///
    ///   A_k     = P̂_{k−1} + Δt/2 (T_o,{k−1} + b_{k−1} + b_k)
    ///   T_o,k   = ℓ (P_k − A_k) / (1 + ℓ Δt / 2)
    ///   P̂_k     = A_k + Δt/2 T_o,k
    ///
    /// which is the trapezoidal rule on Eq. (11) solved for T_o,k (implicit in T_o);
    /// Euler (variant): P̂_k = P̂_{k−1} + Δt (T_o,{k−1} + b_{k−1}), T_o,k = ℓ (P_k − P̂_k).
    pub fn step(&mut self, m: &JointMeasurement) -> Vector2<f64> {
        self.step_dt(m, self.dt)
    }

    /// [`Self::step`] over an interval of `dt` seconds since the previous sample (a
    /// pipeline that lost samples steps over the gap; the trapezoidal rule holds for
    /// any interval).
    pub fn step_dt(&mut self, m: &JointMeasurement, dt: f64) -> Vector2<f64> {
        let model = &self.model;
        let (t_h, t_e) = (Trig::of(&m.q_h), Trig::of(&m.q_e));
        let tau_Jh = model.interaction(&t_h, &m.dq_h, &t_e, &m.dq_e).tau_Jh;
        let P = model.human.mass(&t_h) * m.dq_h;
        let mut b =
            tau_Jh - model.human.gravity(&t_h) + model.human.coriolis_transpose_torque(model.coriolis, &t_h, &m.dq_h);
        if let Some((f, sum)) = &mut self.b_filter {
            if self.started {
                *sum += dt * b;
                f.step(sum, (dt / self.dt).round().max(1.0) as u64);
            } else {
                *sum = Vector2::zeros();
                f.restart(sum, &b);
            }
            b = f.dq();
        }
        if !self.started {
            self.started = true;
            self.p_hat = P;
            self.t_o = Vector2::zeros();
            self.b = b;
            self.out = Vector2::zeros();
            return self.out;
        }
        match self.discretisation {
            ObserverDiscretisation::Tustin => {
                let a = self.p_hat + 0.5 * dt * (self.t_o + self.b + b);
                let gain = self.ell.map(|l| l / (1.0 + 0.5 * l * dt));
                self.t_o = gain.component_mul(&(P - a));
                self.p_hat = a + 0.5 * dt * self.t_o;
            }
            ObserverDiscretisation::Euler => {
                self.p_hat += dt * (self.t_o + self.b);
                self.t_o = self.ell.component_mul(&(P - self.p_hat));
            }
        }
        self.b = b;
        self.out = if self.lowpass_s > 0.0 {
            // β = Δt / (τ + Δt): backward-Euler first-order low-pass.
            self.out + (dt / (self.lowpass_s + dt)) * (self.t_o - self.out)
        } else {
            self.t_o
        };
        self.out
    }

    /// Forgets the past: the next sample starts the observer afresh (P̂ = P, T_o = 0).
    pub fn reset(&mut self) {
        self.started = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use exo_shared::model::Leg;
    use exo_shared::params::Scenario;

    /// The human leg alone (the exo measured at the human's state, so the straps are
    /// slack: τ_Jh = 0) under a known torque τ(t), integrated by RK4 at 0.1 ms and
    /// sampled at 1 kHz. Returns (τ_k, T_o,k) per sample.
    fn observe(
        ell: f64,
        disc: ObserverDiscretisation,
        tau: impl Fn(f64) -> Vector2<f64>,
        n: usize,
    ) -> Vec<(Vector2<f64>, Vector2<f64>)> {
        let s = Scenario::default();
        let model = Model::nominal(&s);
        let leg: Leg = model.human;
        let params = ObserverParams { ell_1_s: [ell; 2], discretisation: disc, output_lowpass_s: 0.0 };
        let mut htmo = Htmo::new(model, &params, 1e-3);
        let f = |t: f64, q: Vector2<f64>, dq: Vector2<f64>| {
            let tr = Trig::of(&q);
            let rhs = tau(t) - leg.coriolis_torque(&tr, &dq) - leg.gravity(&tr);
            leg.solve_mass(&tr, &rhs)
        };
        let (mut q, mut dq) = (Vector2::new(1.7, -0.3), Vector2::zeros());
        let h = 1e-4;
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let t = k as f64 * 1e-3;
            let m = JointMeasurement { q_h: q, dq_h: dq, q_e: q, dq_e: dq };
            out.push((tau(t), htmo.step(&m)));
            for i in 0..10 {
                let ti = t + i as f64 * h;
                let (a1, v1) = (f(ti, q, dq), dq);
                let (a2, v2) = (f(ti + h / 2.0, q + h / 2.0 * v1, dq + h / 2.0 * a1), dq + h / 2.0 * a1);
                let (a3, v3) = (f(ti + h / 2.0, q + h / 2.0 * v2, dq + h / 2.0 * a2), dq + h / 2.0 * a2);
                let (a4, v4) = (f(ti + h, q + h * v3, dq + h * a3), dq + h * a3);
                q += h / 6.0 * (v1 + 2.0 * v2 + 2.0 * v3 + v4);
                dq += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
            }
        }
        out
    }

    /// A constant torque switched on at t = 0 is seen through the lag ℓ/(s + ℓ)
    /// (Eq. 14): T_o(t) ≈ τ (1 − e^{−ℓt}). Checked at t = 1/ℓ (63.2 %) and after 8/ℓ.
    #[test]
    fn constant_torque_is_estimated_with_time_constant_one_over_ell() {
        for ell in [50.0, 100.0, 200.0] {
            let tau0 = Vector2::new(4.0, -2.0);
            let run = observe(ell, ObserverDiscretisation::Tustin, |_| tau0, 400);
            let k_tau = (1000.0 / ell).round() as usize;
            for j in 0..2 {
                let frac = run[k_tau].1[j] / tau0[j];
                // Tustin maps the pole to (1 − ℓΔt/2)/(1 + ℓΔt/2) ≈ e^{−ℓΔt}: 0.63245 vs
                // 0.63212 at ℓ = 100; the rest is the trapezoidal quadrature of b.
                assert!((frac - (1.0 - (-1.0f64).exp())).abs() < 0.005, "ℓ = {ell}, joint {j}: {frac}");
            }
            let k_end = (8000.0 / ell).round() as usize;
            let (truth, est) = run[k_end];
            assert!((est - truth).amax() < 0.002 * tau0.amax(), "ℓ = {ell}: {est} vs {truth}");
        }
    }

    /// A sinusoidal torque comes out with the gain ℓ/√(ℓ² + Ω²) and the lag
    /// atan(Ω/ℓ) of Eq. (14): compare with the predicted sinusoid once the start-up
    /// transient has died (t > 10/ℓ).
    #[test]
    fn sinusoidal_torque_is_estimated_with_the_predicted_gain_and_phase() {
        let ell = 100.0;
        let omega = 2.0 * std::f64::consts::PI * 2.0;
        let amp = Vector2::new(3.0, 1.5);
        let tau = move |t: f64| amp * (omega * t).sin();
        let run = observe(ell, ObserverDiscretisation::Tustin, tau, 2000);
        let gain = ell / (ell * ell + omega * omega).sqrt();
        let lag = (omega / ell).atan();
        let mut worst: f64 = 0.0;
        for (k, (_, est)) in run.iter().enumerate().skip(200) {
            let t = k as f64 * 1e-3;
            let predicted = amp * gain * (omega * t - lag).sin();
            worst = worst.max((est - predicted).amax());
        }
        assert!(worst < 0.01 * amp.amax(), "worst deviation {worst}");
        // And the estimate is not simply the input: the lag is visible.
        let no_lag = run.iter().skip(200).map(|(truth, est)| (est - truth).amax()).fold(0.0, f64::max);
        assert!(no_lag > 0.1, "{no_lag}");
    }

    #[test]
    fn euler_variant_also_converges() {
        let tau0 = Vector2::new(4.0, -2.0);
        let run = observe(100.0, ObserverDiscretisation::Euler, |_| tau0, 200);
        let (truth, est) = run[100];
        assert!((est - truth).amax() < 0.01, "{est} vs {truth}");
    }

    #[test]
    fn the_first_sample_gives_zero() {
        let s = Scenario::default();
        let mut htmo = Htmo::new(Model::nominal(&s), &s.observer, 1e-3);
        let q = Vector2::new(1.7, -0.3);
        let m = JointMeasurement { q_h: q, dq_h: Vector2::new(0.3, 0.1), q_e: q, dq_e: Vector2::zeros() };
        assert_eq!(htmo.step(&m), Vector2::zeros());
    }
}
