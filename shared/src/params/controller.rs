//! `[controller]`: the target trajectory and the tracking laws (APC, LQR, AANSMC,
//! `apc-robust`), and `[estimator]`, the joint-state estimator they read.

use super::Validator;
use serde::{Deserialize, Serialize};

/// How the target trajectory q_ed is advanced between samples (MODEL.md [I-10]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetIntegrator {
    /// RK4 (2 × Δt/2) with first-order-hold inputs (default).
    Rk4Foh,
    /// q_ed += Δt · q̇_ed (variant "Euler Eq. 17").
    Euler,
}

/// Target trajectory and the tracking laws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    /// τ_con = u − τ_Je (true, default) or τ_con = u (variant), MODEL.md [I-8].
    pub interaction_feedforward: bool,
    /// Integrator of Eq. (17). Default `rk4-foh`.
    pub target_integrator: TargetIntegrator,
    /// Time constant of the low-pass on the finite-difference q̈_ed, s. Default 0.005.
    pub target_accel_filter_s: f64,
    /// APC gains.
    pub apc: ApcParams,
    /// LQR weights and the paper's printed gains.
    pub lqr: LqrParams,
    /// AANSMC gains.
    pub aansmc: AansmcParams,
    /// The device-grade APC (`apc-robust`, MODEL.md [I-15]).
    pub apc_robust: ApcRobustParams,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            interaction_feedforward: true,
            target_integrator: TargetIntegrator::Rk4Foh,
            target_accel_filter_s: 0.005,
            apc: ApcParams::default(),
            lqr: LqrParams::default(),
            aansmc: AansmcParams::default(),
            apc_robust: ApcRobustParams::default(),
        }
    }
}

/// APC gains (Eqs. 27–32, MODEL.md [I-7]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ApcParams {
    /// Hip position gain k_ph, N·m/rad. Default 500.
    pub kp_hip_nm_rad: f64,
    /// Hip velocity gain k_dh, N·m·s/rad. Default 50.
    pub kd_hip_nm_s_rad: f64,
    /// Knee position gain k_pk, N·m/rad. Default 100.
    pub kp_knee_nm_rad: f64,
    /// Knee velocity gain k_dk, N·m·s/rad. Default 25.
    pub kd_knee_nm_s_rad: f64,
    /// Hip adaptation weights Π_h (diagonal, 5 entries). Default [1e4, 1e4, 1e3, 1e2, 1e3].
    pub pi_hip: [f64; 5],
    /// Knee adaptation weights Π_k (diagonal, 4 entries). Default [10, 10, 10, 10].
    pub pi_knee: [f64; 4],
}

impl Default for ApcParams {
    fn default() -> Self {
        Self {
            kp_hip_nm_rad: 500.0,
            kd_hip_nm_s_rad: 50.0,
            kp_knee_nm_rad: 100.0,
            kd_knee_nm_s_rad: 25.0,
            pi_hip: [1e4, 1e4, 1e3, 1e2, 1e3],
            pi_knee: [10.0; 4],
        }
    }
}

/// LQR (Eqs. 35–37, MODEL.md [I-11]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LqrParams {
    /// State weight Q = diag(q) for x = [e1, e2, ė1, ė2]. Default [2000, 2000, 2, 2].
    pub q_diag: [f64; 4],
    /// Input weight R = diag(r). Default [0.1, 0.1].
    pub r_diag: [f64; 2],
    /// The gains printed in the paper (used by `lqr-paper`), rows = joints.
    pub paper_gains: [[f64; 4]; 2],
}

impl Default for LqrParams {
    fn default() -> Self {
        Self {
            q_diag: [2000.0, 2000.0, 2.0, 2.0],
            r_diag: [0.1, 0.1],
            paper_gains: [[5458.8, 1.6, 0.51, 0.28], [0.15, 1045.3, -0.3, 0.75]],
        }
    }
}

/// AANSMC gains (Eq. 38, MODEL.md [I-12]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AansmcParams {
    /// K_p = diag, 1/s². Default [850, 660].
    pub kp_1_s2: [f64; 2],
    /// K_v = diag, 1/s. Default [5, 20].
    pub kv_1_s: [f64; 2],
    /// ρ = diag, rad/s². Default [0.5, 0.5].
    pub rho_rad_s2: [f64; 2],
}

impl Default for AansmcParams {
    fn default() -> Self {
        Self { kp_1_s2: [850.0, 660.0], kv_1_s: [5.0, 20.0], rho_rad_s2: [0.5, 0.5] }
    }
}

/// The speed at which `apc-robust`'s Stribeck friction entries are evaluated
/// (MODEL.md [I-19]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrictionSpeed {
    /// The estimated exoskeleton speed q̂̇_e: the magnitude m(q̂̇_e) the joint meets now,
    /// so a sticking joint gets its break-away torque f_s without a tracking error
    /// building up first, and a sliding one the curve's value at its speed, falling
    /// towards the Coulomb level f_c. MODEL.md [I-19]; the filter's lag lets a break-away
    /// run on at f_s for several milliseconds.
    Estimate,
    /// The target's speed q̇_ed (ablation; before MODEL.md [I-19]).
    Target,
    /// The speed v_r of the raw angle readings over `governor_window_s` (MODEL.md
    /// [I-20]), or the estimate while there is none: the entry falls with the joint's
    /// speed as it breaks away, without the filter's lag (default).
    Readings,
}

/// How `apc-robust` sets its feedback gains (MODEL.md [I-15]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GainDesign {
    /// K_p = M̂_e ω², K_d = M̂_e 2ζω: every direction of the exoskeleton gets the
    /// bandwidth ω, whatever its inertia (default).
    Sampled,
    /// The paper's diagonal gains of `[controller.apc]` (ablation).
    Paper,
}

/// Where `apc-robust`'s regressor is evaluated (MODEL.md [I-15]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RegressorInput {
    /// On the target (q_ed, q̇_ed, q̈_ed): no measured signal in the feed-forward (default).
    Desired,
    /// On the measured exoskeleton state, as the paper's Eq. (25) (ablation).
    Measured,
}

/// The shape of `apc-robust`'s friction regressor entries ψ_h4, ψ_k3 (MODEL.md [I-15]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrictionRegressor {
    /// The nominal Stribeck curve: ψ = (m(q̇_ed) / f_s) tanh(q̇_ed / ε), the estimate
    /// starting at f_s, so the nominal friction is compensated at every speed (default).
    Stribeck,
    /// A constant magnitude, as Eq. (25): ψ = tanh(q̇_ed / ε), the estimate starting at
    /// the magnitude at the initial target speed (ablation).
    Coulomb,
}

/// The device-grade APC (`apc-robust`): the APC of Eqs. (27)–(32) with its structure
/// kept and each change a key (MODEL.md [I-15]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ApcRobustParams {
    /// Feedback gain design. Default `sampled`.
    pub gains: GainDesign,
    /// Tracking bandwidth ω / 2π of the `sampled` design [hip, knee] with clean
    /// readings, Hz. Default [22, 25].
    pub bandwidth_hz: [f64; 2],
    /// The same with noisy readings (scheduled by the estimator's measured noise,
    /// `estimator.schedule_noise_rad`), Hz. Default [12, 14].
    pub bandwidth_noisy_hz: [f64; 2],
    /// Damping ratio ζ of the `sampled` design. Default 0.8.
    pub damping_ratio: f64,
    /// Regressor input. Default `desired`.
    pub regressor: RegressorInput,
    /// ε of the regressor's friction sign tanh(q̇_ed / ε), rad/s. Default 0.05.
    pub friction_sign_smoothing_rad_s: f64,
    /// Shape of the friction regressor entries. Default `stribeck`.
    pub friction_regressor: FrictionRegressor,
    /// Hip adaptation weights Π_h (diagonal). Default the paper's [1e4, 1e4, 1e3, 1e2, 1e3].
    pub pi_hip: [f64; 5],
    /// Knee adaptation weights Π_k (diagonal). Default the paper's [10, 10, 10, 10].
    pub pi_knee: [f64; 4],
    /// σ-modification: the estimates leak towards their initial values at this rate,
    /// 1/s; 0 = off. Default 0.05.
    pub leakage_1_s: f64,
    /// Dead zone on the velocity error driving the adaptation, rad/s; 0 = off.
    /// Default 0.01.
    pub dead_zone_rad_s: f64,
    /// Projection: every estimate stays within [lo, hi] × its initial value; [0, ∞]
    /// would be no projection. Default [0.5, 2].
    pub estimate_bounds: [f64; 2],
    /// Time constant of a first-order low-pass on τ_Jhd before Eq. (17), s; 0 = off.
    /// Default 0.
    pub tau_jhd_lowpass_s: f64,
    /// Bandwidth of the target shaper: Eq. (17)'s q_ed through the same white-jerk
    /// filter as the estimator, whose outputs (q_ed, q̇_ed, q̈_ed) the law tracks, Hz;
    /// 0 = off (the law takes Eq. (17)'s rate and the filtered difference). Default 15.
    pub target_filter_hz: f64,
    /// λ of the Tikhonov-regularised solve of Eq. (17), N·m·s/rad; 0 = the paper's
    /// solve. Γ's small singular value is ≈ 0.0075 (the strap's soft direction), its
    /// large one ≈ 0.5. Default 0.02.
    pub target_regularisation_nm_s_rad: f64,
    /// The feedback torque is the mean of this sample's and the previous one's (a zero
    /// at the Nyquist frequency, 500 Hz at 1 kHz), so no sample-to-sample alternation
    /// can pass the loop. Default true.
    pub nyquist_zero: bool,
    /// After the plant held the exoskeleton (safe mode), the target catches up with
    /// Eq. (17)'s q_ed at most this fast relative to the wearer [hip, knee], rad/s (Eq. 17
    /// alone would pull it from the held pose at K/D = 400 1/s, and the exoskeleton
    /// over-speeds on re-arming); once caught up (1 mrad) it follows freely.
    /// Default [0.25, 0.25].
    pub target_speed_rad_s: [f64; 2],
    /// The speed at which the `stribeck` friction entry takes the curve's magnitude:
    /// the exoskeleton's (the friction the joint meets now: f_s while it sticks, falling
    /// towards f_c as it slides faster), from its raw readings or its estimate, or the
    /// target's. Default `readings` (MODEL.md [I-20]).
    pub friction_speed: FrictionSpeed,
    /// The speed governor (MODEL.md [I-20]): above these exoskeleton speeds [hip, knee]
    /// the law adds a braking torque −M̂_e k_g (|v_r| − v_g)₊ sgn v_r, where v_r is the
    /// speed of the raw angle readings over `governor_window_s`, rad/s. Default
    /// [2.5, 3.0]: half the envelope's default limits, above the ≈ 0.8 / 2.0 rad/s the
    /// gait asks of the exoskeleton.
    pub governor_speed_rad_s: [f64; 2],
    /// The governor's rate k_g, 1/s; 0 = off. Default 200 (k_g Δt = 0.2: a damping
    /// pole well inside the unit circle at 1 ms on every inertia direction).
    pub governor_rate_1_s: f64,
    /// The window of the governor's speed: the difference of the angle readings this
    /// far apart (the filtered estimate lags a 20 ms slip by half its speed), s; rounded
    /// to whole control periods, at least 1 and at most 15. Default 0.003.
    pub governor_window_s: f64,
}

impl Default for ApcRobustParams {
    fn default() -> Self {
        Self {
            gains: GainDesign::Sampled,
            bandwidth_hz: [22.0, 25.0],
            bandwidth_noisy_hz: [12.0, 14.0],
            damping_ratio: 0.8,
            regressor: RegressorInput::Desired,
            friction_sign_smoothing_rad_s: 0.05,
            friction_regressor: FrictionRegressor::Stribeck,
            pi_hip: [1e4, 1e4, 1e3, 1e2, 1e3],
            pi_knee: [10.0; 4],
            leakage_1_s: 0.05,
            dead_zone_rad_s: 0.01,
            estimate_bounds: [0.5, 2.0],
            tau_jhd_lowpass_s: 0.0,
            target_filter_hz: 15.0,
            target_regularisation_nm_s_rad: 0.05,
            nyquist_zero: true,
            target_speed_rad_s: [0.25, 0.25],
            friction_speed: FrictionSpeed::Readings,
            governor_speed_rad_s: [2.5, 3.0],
            governor_rate_1_s: 200.0,
            governor_window_s: 0.003,
        }
    }
}

/// When the joint-state estimator runs (MODEL.md [I-15]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorMode {
    /// On for `apc-robust`, off for the paper's laws (default).
    Auto,
    /// On for every controller.
    On,
    /// Off for every controller.
    Off,
}

/// The joint-state estimator: a steady-state Kalman filter per joint angle on a
/// white-jerk model (`exo_shared::estimator`, MODEL.md [I-15]), set by its bandwidth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorParams {
    /// When it runs. Default `auto`.
    pub mode: EstimatorMode,
    /// Bandwidth of the wearer's angle filters with clean readings (the observer's: the
    /// HTMO's input, filtered consistently, MODEL.md [I-15]), Hz. Default 8.
    pub human_bandwidth_hz: f64,
    /// The same with noisy readings (scheduled like the exoskeleton's), Hz. Default 2.
    pub human_bandwidth_noisy_hz: f64,
    /// Bandwidth of the controller's own wearer filters (for τ_crt and Eq. 17, which
    /// need the wearer's motion with little lag), Hz. Default 5.
    pub controller_human_bandwidth_hz: f64,
    /// Bandwidth of the exoskeleton's angle filters with clean readings, Hz. Default 150
    /// (MODEL.md [I-20]: at 60 Hz a 20 %-lighter exoskeleton met a 63 Hz oscillation of
    /// the loop through the filter).
    pub exo_bandwidth_hz: f64,
    /// Bandwidth of the exoskeleton's angle filters with noisy readings, Hz. Default 26.
    pub exo_bandwidth_noisy_hz: f64,
    /// The measured reading noise (rad, standard deviation, estimated from the wearer's
    /// angles) at which the clean and the noisy settings apply [clean, noisy]; in
    /// between they are blended on a log scale. Default [1e-6, 1e-4] (MODEL.md [I-20]).
    pub schedule_noise_rad: [f64; 2],
    /// The controller's exoskeleton filters predict with the nominal exoskeleton model
    /// under the torque it applied (true, default) or kinematically (false).
    pub exo_model: bool,
    /// ε of the friction sign tanh(q̇/ε) in that prediction, rad/s. Default 0.05 (the
    /// plant's 0.02 turned the estimate's noise near zero velocity into chatter).
    pub friction_sign_smoothing_rad_s: f64,
    /// The controller's wearer filters predict with the nominal wearer model under the
    /// strap torque and the observer's T_o (true, default) or kinematically (false): the
    /// filter's lag then touches only what the model misses (MODEL.md [I-15]).
    pub human_model: bool,
}

impl Default for EstimatorParams {
    fn default() -> Self {
        Self {
            mode: EstimatorMode::Auto,
            human_bandwidth_hz: 8.0,
            human_bandwidth_noisy_hz: 2.0,
            controller_human_bandwidth_hz: 5.0,
            exo_bandwidth_hz: 150.0,
            exo_bandwidth_noisy_hz: 26.0,
            schedule_noise_rad: [1e-6, 1e-4],
            exo_model: true,
            friction_sign_smoothing_rad_s: 0.05,
            human_model: true,
        }
    }
}

impl ControllerParams {
    /// `[controller]`'s part of [`super::Scenario::validate`]; the bandwidths are bounded
    /// by the control period `run.control_period_s`.
    pub(super) fn validate(&self, v: &mut Validator, control_period_s: f64) {
        v.positive("controller.target_accel_filter_s", self.target_accel_filter_s);
        let a = &self.apc;
        v.positive_fields(
            "controller.apc",
            &[
                ("kp_hip_nm_rad", a.kp_hip_nm_rad),
                ("kd_hip_nm_s_rad", a.kd_hip_nm_s_rad),
                ("kp_knee_nm_rad", a.kp_knee_nm_rad),
                ("kd_knee_nm_s_rad", a.kd_knee_nm_s_rad),
            ],
        );
        v.positive_elements("controller.apc.pi_hip", &a.pi_hip);
        v.positive_elements("controller.apc.pi_knee", &a.pi_knee);
        let ar = &self.apc_robust;
        for j in 0..2 {
            v.range(
                &format!("controller.apc_robust.bandwidth_hz[{j}]"),
                ar.bandwidth_hz[j],
                0.01,
                0.25 / control_period_s,
            );
            v.range(
                &format!("controller.apc_robust.bandwidth_noisy_hz[{j}]"),
                ar.bandwidth_noisy_hz[j],
                0.01,
                0.25 / control_period_s,
            );
        }
        v.range("controller.apc_robust.damping_ratio", ar.damping_ratio, 0.05, 10.0);
        v.positive("controller.apc_robust.friction_sign_smoothing_rad_s", ar.friction_sign_smoothing_rad_s);
        v.positive_elements("controller.apc_robust.pi_hip", &ar.pi_hip);
        v.positive_elements("controller.apc_robust.pi_knee", &ar.pi_knee);
        v.non_negative("controller.apc_robust.leakage_1_s", ar.leakage_1_s);
        v.non_negative("controller.apc_robust.dead_zone_rad_s", ar.dead_zone_rad_s);
        v.range("controller.apc_robust.estimate_bounds[0]", ar.estimate_bounds[0], 0.0, 1.0);
        if ar.estimate_bounds[1].is_nan() || ar.estimate_bounds[1] < 1.0 {
            v.fail("controller.apc_robust.estimate_bounds[1]", ar.estimate_bounds[1], "must be ≥ 1 (or inf)");
        }
        v.non_negative("controller.apc_robust.tau_jhd_lowpass_s", ar.tau_jhd_lowpass_s);
        v.non_negative("controller.apc_robust.target_regularisation_nm_s_rad", ar.target_regularisation_nm_s_rad);
        v.positive_elements("controller.apc_robust.target_speed_rad_s", &ar.target_speed_rad_s);
        v.positive_elements("controller.apc_robust.governor_speed_rad_s", &ar.governor_speed_rad_s);
        v.range("controller.apc_robust.governor_rate_1_s", ar.governor_rate_1_s, 0.0, 1.0 / control_period_s);
        v.positive("controller.apc_robust.governor_window_s", ar.governor_window_s);
        if ar.target_filter_hz != 0.0 {
            v.range("controller.apc_robust.target_filter_hz", ar.target_filter_hz, 0.1, 0.5 / control_period_s);
        }
        let l = &self.lqr;
        for (i, x) in l.q_diag.iter().enumerate() {
            v.non_negative(&format!("controller.lqr.q_diag[{i}]"), *x);
        }
        v.positive_elements("controller.lqr.r_diag", &l.r_diag);
        for (i, row) in l.paper_gains.iter().enumerate() {
            for (j, x) in row.iter().enumerate() {
                v.finite(&format!("controller.lqr.paper_gains[{i}][{j}]"), *x);
            }
        }
        let s = &self.aansmc;
        v.positive_elements("controller.aansmc.kp_1_s2", &s.kp_1_s2);
        v.positive_elements("controller.aansmc.kv_1_s", &s.kv_1_s);
        for (i, x) in s.rho_rad_s2.iter().enumerate() {
            v.non_negative(&format!("controller.aansmc.rho_rad_s2[{i}]"), *x);
        }
    }
}

impl EstimatorParams {
    /// `[estimator]`'s part of [`super::Scenario::validate`]; the bandwidths are bounded by
    /// the Nyquist frequency of `run.control_period_s`.
    pub(super) fn validate(&self, v: &mut Validator, control_period_s: f64) {
        let nyquist_hz = 0.5 / control_period_s;
        v.range("estimator.human_bandwidth_hz", self.human_bandwidth_hz, 0.1, nyquist_hz);
        v.range("estimator.human_bandwidth_noisy_hz", self.human_bandwidth_noisy_hz, 0.1, nyquist_hz);
        v.range("estimator.exo_bandwidth_hz", self.exo_bandwidth_hz, 0.1, nyquist_hz);
        v.positive("estimator.friction_sign_smoothing_rad_s", self.friction_sign_smoothing_rad_s);
        v.range("estimator.controller_human_bandwidth_hz", self.controller_human_bandwidth_hz, 0.1, nyquist_hz);
        v.range("estimator.exo_bandwidth_noisy_hz", self.exo_bandwidth_noisy_hz, 0.1, nyquist_hz);
        v.positive("estimator.schedule_noise_rad[0]", self.schedule_noise_rad[0]);
        if v.first.is_none()
            && (self.schedule_noise_rad[1].is_nan() || self.schedule_noise_rad[1] <= self.schedule_noise_rad[0])
        {
            v.fail("estimator.schedule_noise_rad[1]", self.schedule_noise_rad[1], "must be > schedule_noise_rad[0]");
        }
    }
}
