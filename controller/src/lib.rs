//! The controller stage: the assist-as-needed target trajectory (Eqs. 15–17) and the
//! tracking laws that make the exoskeleton follow it: APC (the paper's), LQR and AANSMC
//! (its baselines), with the interaction feed-forward of MODEL.md [I-8].
//!
//! One [`Controller::step`] per sample k:
//!
//! 1. τ_crt from the measured human state (nominal model, MODEL.md [I-4]);
//! 2. τ_Jhd = τ_crt − T_o (Eq. 15);
//! 3. q̇_ed, q̈_ed at k, q_ed advanced to k+1 (Eq. 17, [I-10]);
//! 4. u from the tracking law; τ_con = u − τ_Je (Eq. 18, [I-8]).
#![warn(missing_docs)]
#![allow(non_snake_case)]

pub mod aansmc;
pub mod apc;
pub mod apc_robust;
pub mod care;
pub mod lqr;
pub mod process;
pub mod stage;
pub mod target;

use exo_shared::estimator::{AngleFilterDesign, JointFilter, StateEstimator};
use exo_shared::model::{Friction, InitialState, InitialStateError, Model, Trig};
use exo_shared::params::{ControllerKind, Scenario};
use exo_shared::{Command, JointMeasurement};
use nalgebra::Vector2;
pub use target::SingularTarget;
use target::{TargetGenerator, TargetInputs, TargetSample};

/// The controller could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// The initial target pose did not solve.
    #[error(transparent)]
    InitialState(#[from] InitialStateError),
    /// The LQR Riccati equation had no stabilising solution.
    #[error(transparent)]
    Care(#[from] care::CareError),
}

/// The tracking law in use (the variants hold their state inline: no allocation, and a
/// controller is built once).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Law {
    /// APC, Eqs. (27)–(32).
    Apc(apc::Apc),
    /// LQR, Eqs. (36)–(37) (CARE or printed gains).
    Lqr(lqr::Lqr),
    /// AANSMC, Eq. (38).
    Aansmc(aansmc::Aansmc),
    /// The device-grade APC, MODEL.md [I-15].
    ApcRobust(apc_robust::ApcRobust),
}

/// The whole controller stage.
#[derive(Debug, Clone)]
pub struct Controller {
    model: Model,
    kind: ControllerKind,
    law: Law,
    target: TargetGenerator,
    feedforward: bool,
    dt: f64,
    /// The joint-state estimator on the encoder angles, when active for this law
    /// (MODEL.md [I-15]).
    estimator: Option<StateEstimator>,
    /// β = Δt / (τ + Δt) and state of the low-pass on τ_Jhd (`apc-robust`), when on.
    tau_jhd_lowpass: Option<(f64, Option<Vector2<f64>>)>,
    /// The target shaper (`apc-robust`) and the last sample it took, when on.
    shaper: Option<(JointFilter, Option<u64>)>,
    /// The shaper's input: Eq. (17)'s q_ed moving at most `target_speed` (rad/s,
    /// [hip, knee], `target_speed_rad_s`), rad.
    shaper_in: Vector2<f64>,
    target_speed: Vector2<f64>,
    /// Whether the shaper's input is still catching up with Eq. (17)'s q_ed after the
    /// plant held the exoskeleton (only then is its speed limited).
    catching_up: bool,
    /// The motor torque of the previous sample, when the estimator predicts the
    /// exoskeleton with it (`estimator.exo_model`), N·m.
    last_tau_con: Option<Vector2<f64>>,
    exo_model: bool,
    /// Whether the estimator's wearer filters predict with the nominal wearer model
    /// (`estimator.human_model`), and the observer's T_o of the previous sample, N·m.
    human_model: bool,
    last_t_o: Option<Vector2<f64>>,
    /// ε of the friction sign in that prediction, rad/s.
    estimator_friction_eps: f64,
    /// `apc-robust`'s saturation, N·m.
    torque_limit: Option<[f64; 2]>,
}

impl Controller {
    /// The controller of `kind` for the scenario (nominal model, initial conditions of
    /// MODEL.md [I-9]).
    pub fn new(s: &Scenario, kind: ControllerKind) -> Result<Self, ControllerError> {
        let ic = InitialState::solve(&Model::nominal(s))?;
        Self::starting_at(s, kind, ic.q_ed, ic.dq_h)
    }

    /// A controller that takes over a running system (a restarted controller process):
    /// the target starts at the measured exoskeleton pose, so the tracking error starts
    /// at zero and Eq. (17)'s stable mode (−K/D = −400 1/s) pulls q_ed to the pose that
    /// produces τ_Jhd within ≈ 10 ms; the APC's friction estimates start at the measured
    /// exoskeleton velocity.
    pub fn resume(s: &Scenario, kind: ControllerKind, m: &JointMeasurement) -> Result<Self, ControllerError> {
        Self::starting_at(s, kind, m.q_e, m.dq_e)
    }

    fn starting_at(
        s: &Scenario,
        kind: ControllerKind,
        q_ed0: Vector2<f64>,
        dq_ed0: Vector2<f64>,
    ) -> Result<Self, ControllerError> {
        let model = Model::nominal(s);
        let c = &s.controller;
        let dt = s.run.control_period_s;
        let law = match kind {
            ControllerKind::Apc => Law::Apc(apc::Apc::new(model, &c.apc, dq_ed0)),
            ControllerKind::Lqr => Law::Lqr(lqr::Lqr::new(model, lqr::solve_gains(&model.exo, &c.lqr)?)),
            ControllerKind::LqrPaper => Law::Lqr(lqr::Lqr::new(model, lqr::paper_gains(&c.lqr))),
            ControllerKind::Aansmc => Law::Aansmc(aansmc::Aansmc::new(model, &c.aansmc)),
            ControllerKind::ApcRobust => {
                Law::ApcRobust(apc_robust::ApcRobust::new(model, &c.apc_robust, &c.apc, dq_ed0))
            }
        };
        let lambda = if kind == ControllerKind::ApcRobust { c.apc_robust.target_regularisation_nm_s_rad } else { 0.0 };
        let target =
            TargetGenerator::regularised(model, c.target_integrator, c.target_accel_filter_s, dt, q_ed0, lambda);
        let estimator = s.estimator_active(kind).then(|| StateEstimator::for_controller(&s.estimator, dt));
        let tau = c.apc_robust.tau_jhd_lowpass_s;
        let tau_jhd_lowpass = (kind == ControllerKind::ApcRobust && tau > 0.0).then_some((dt / (tau + dt), None));
        let f_hz = c.apc_robust.target_filter_hz;
        let shaper = (kind == ControllerKind::ApcRobust && f_hz > 0.0)
            .then(|| (JointFilter::new(AngleFilterDesign::new(f_hz, dt), &q_ed0, &dq_ed0), None));
        Ok(Self {
            model,
            kind,
            law,
            target,
            feedforward: c.interaction_feedforward,
            dt,
            estimator,
            tau_jhd_lowpass,
            shaper,
            shaper_in: q_ed0,
            target_speed: Vector2::from(c.apc_robust.target_speed_rad_s),
            catching_up: false,
            last_tau_con: None,
            exo_model: s.estimator.exo_model,
            human_model: s.estimator.human_model,
            last_t_o: None,
            estimator_friction_eps: s.estimator.friction_sign_smoothing_rad_s,
            torque_limit: (kind == ControllerKind::ApcRobust).then_some(s.safety.torque_limit_nm),
        })
    }

    /// After lost samples: the target trajectory forgets its sample history (see
    /// [`TargetGenerator::forget_history`]).
    pub fn skip(&mut self) {
        self.target.forget_history();
        if let Some((_, state)) = &mut self.tau_jhd_lowpass {
            *state = None;
        }
        if let Some((_, last)) = &mut self.shaper {
            *last = None;
        }
        self.last_tau_con = None;
        self.last_t_o = None;
    }

    /// Which law runs.
    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    /// The law and its state.
    pub fn law(&self) -> &Law {
        &self.law
    }

    /// Processes sample k: the measured state and the observer's T_o,k (N·m).
    pub fn step(&mut self, k: u64, m: &JointMeasurement, t_o: &Vector2<f64>) -> Result<Command, SingularTarget> {
        self.step_applied(k, m, t_o, true)
    }

    /// [`Self::step`], told whether the plant applies the commands. While it does not
    /// (safe mode after an outage), the controller runs in shadow: the target trajectory
    /// goes on (Eq. 17 depends on the wearer, not on the exoskeleton), but the APC's
    /// adaptation is frozen, so its estimates do not wind up against an exoskeleton that
    /// is not following; when the plant re-arms they are the last good ones.
    pub fn step_applied(
        &mut self,
        k: u64,
        m: &JointMeasurement,
        t_o: &Vector2<f64>,
        applied: bool,
    ) -> Result<Command, SingularTarget> {
        if let Law::ApcRobust(law) = &mut self.law {
            law.read_angles(k, &m.q_e, self.dt);
        }
        let estimate;
        let m = match &mut self.estimator {
            Some(est) => {
                let x = est.current();
                let a_e = match self.last_tau_con {
                    Some(tau) if self.exo_model => {
                        exo_acceleration(&self.model, &x, &tau, self.dt, self.estimator_friction_eps)
                    }
                    _ => Vector2::zeros(),
                };
                let a_h = match self.last_t_o {
                    Some(t_o) if self.human_model => human_acceleration(&self.model, &x, &t_o),
                    _ => Vector2::zeros(),
                };
                self.last_t_o = Some(*t_o);
                estimate = est.step_with_inputs(k, m, &a_h, &a_e);
                if let Law::ApcRobust(law) = &mut self.law {
                    law.schedule(est.schedule());
                }
                &estimate
            }
            None => m,
        };
        let model = &self.model;
        let r = model.gait.at(k as f64 * self.dt);
        let (t_h, t_e) = (Trig::of(&m.q_h), Trig::of(&m.q_e));
        let tau_crt = model.patient.required_torque(&model.human, &r, &t_h, (&m.q_h, &m.dq_h), None);
        let mut tau_Jhd = tau_crt - t_o;
        if let Some((beta, state)) = &mut self.tau_jhd_lowpass {
            // Backward-Euler first-order low-pass, started at the first sample's value.
            let y = state.map_or(tau_Jhd, |y| y + *beta * (tau_Jhd - y));
            *state = Some(y);
            tau_Jhd = y;
        }
        if !applied && self.kind == ControllerKind::ApcRobust {
            // MODEL.md [I-15]: while the plant holds the exoskeleton (safe mode), the
            // target waits at the exoskeleton's pose instead of running away from it, so
            // the shadow commands stay small and re-arming starts as a resumed
            // controller does, at zero error.
            self.target.anchor(&m.q_e);
            self.shaper_in = m.q_e;
            self.catching_up = true;
            if let Some((f, last)) = &mut self.shaper {
                f.restart(&m.q_e, &m.dq_e);
                *last = Some(k);
            }
        }
        let mut d = self.target.step(&TargetInputs { q_h: m.q_h, dq_h: m.dq_h, tau_Jhd })?;
        if let Some((f, last)) = &mut self.shaper {
            // MODEL.md [I-15]: the law tracks Eq. (17)'s q_ed through the white-jerk
            // filter, whose rate and acceleration are consistent and smooth.
            // After the plant held the exoskeleton, the target catches up with Eq. (17)'s
            // q_ed moving away from the wearer's motion by at most `target_speed` per
            // second (Eq. 17 would pull it from the held pose at K/D = 400 1/s, which
            // the shaper would pass on as a fast move), then follows it freely.
            match *last {
                Some(l) if k > l => {
                    let h = self.dt * (k - l) as f64;
                    let step = self.target_speed * h;
                    if self.catching_up {
                        for j in 0..2 {
                            let carried = self.shaper_in[j] + h * m.dq_h[j];
                            let dq = (d.q_ed[j] - carried).clamp(-step[j], step[j]);
                            self.shaper_in[j] = carried + dq;
                        }
                        self.catching_up = (d.q_ed - self.shaper_in).amax() > 1e-3;
                    } else {
                        self.shaper_in = d.q_ed;
                    }
                    f.step(&self.shaper_in, k - l);
                }
                Some(_) => {}
                None => {
                    self.shaper_in = d.q_ed;
                    f.restart(&d.q_ed, &d.dq_ed);
                }
            }
            *last = Some(k);
            d = TargetSample { q_ed: f.q(), dq_ed: f.dq(), ddq_ed: f.ddq() };
        }
        let u = match &mut self.law {
            Law::Apc(law) => law.step(m, &t_e, &d, if applied { self.dt } else { 0.0 }),
            Law::Lqr(law) => law.step(m, &d),
            Law::Aansmc(law) => law.step(m, &t_e, &d),
            Law::ApcRobust(law) => law.step(m, &t_e, &d, if applied { self.dt } else { 0.0 }),
        };
        let mut tau_con = if self.feedforward { u - model.interaction(&t_h, &m.dq_h, &t_e, &m.dq_e).tau_Je } else { u };
        if let Some(limit) = &self.torque_limit {
            // `apc-robust` commands only what the actuator may apply (the envelope's
            // `safety.torque_limit_nm`): a saturated law, never a command the plant refuses.
            for j in 0..2 {
                tau_con[j] = tau_con[j].clamp(-limit[j], limit[j]);
            }
        }
        // The exoskeleton filter's known input: the torque applied over the next period
        // (in safe mode the plant applies its own, unknown here).
        self.last_tau_con = applied.then_some(tau_con);
        Ok(Command { tau_con, u, q_ed: d.q_ed, dq_ed: d.dq_ed, ddq_ed: d.ddq_ed, tau_Jhd, tau_crt, t_o: *t_o })
    }
}

/// The wearer's acceleration at the estimate `x` of the previous sample (Eq. 1 with
/// Eq. 6 on the nominal model, the patient's torque taken as the observer's T_o, which
/// estimates exactly this equation's residual, Eq. 12), rad/s²: the known input of the
/// controller's wearer filters (MODEL.md [I-15]).
///
///   M_h(q_h) q̈_h = τ_Jh(q_h, q̇_h, q_e, q̇_e) + T_o − C_h(q_h, q̇_h) q̇_h − G_h(q_h)
///
/// With it the filter's lag acts only on what the model misses (the HTMO's lag on the
/// wearer's torque, a wrong M_h), not on the strap torque that moves a passive wearer:
/// a kinematic 5 Hz filter's lag on q̇_h in τ_crt's K_D term made the wearer's loop
/// through Eq. (17) oscillate at ≈ 9 Hz at p = 0 with a 20 % heavier wearer.
fn human_acceleration(model: &Model, x: &JointMeasurement, t_o: &Vector2<f64>) -> Vector2<f64> {
    let (t_h, t_e) = (Trig::of(&x.q_h), Trig::of(&x.q_e));
    let tau_Jh = model.interaction(&t_h, &x.dq_h, &t_e, &x.dq_e).tau_Jh;
    let h = &model.human;
    h.solve_mass(&t_h, &(tau_Jh + t_o - h.coriolis_torque(&t_h, &x.dq_h) - h.gravity(&t_h)))
}

/// The exoskeleton's mean acceleration over one period Δt from the estimate `x` of the
/// previous sample under the motor torque `tau_con` (Eq. 18 on the nominal model),
/// rad/s²: the known input of the estimator's exoskeleton filters (MODEL.md [I-15]).
///
///   (M_e + Δt D_f) Δq̇ = Δt (τ_con + τ_Je − C_e q̇_e − G_e − τ_f(q̇_e)),   a = Δq̇ / Δt
///
/// with D_f = diag(max(0, τ_f′(q̇_e))) and the sign smoothed by `friction_eps` (wider
/// than the plant's ε: the estimated velocity is noisy near zero, and the sign's
/// slope would turn that noise into predicted acceleration): the friction is taken
/// linearly implicit, since
/// its smoothed stiction (slope f_s / ε ≈ 577 N·m·s/rad) on the smallest inertia
/// (0.011 kg·m²) is far too stiff for an explicit step of 1 ms.
fn exo_acceleration(
    model: &Model,
    x: &JointMeasurement,
    tau_con: &Vector2<f64>,
    dt: f64,
    friction_eps: f64,
) -> Vector2<f64> {
    let (t_h, t_e) = (Trig::of(&x.q_h), Trig::of(&x.q_e));
    let tau_Je = model.interaction(&t_h, &x.dq_h, &t_e, &x.dq_e).tau_Je;
    let f = &Friction { eps: friction_eps, ..model.friction };
    let e = &model.exo;
    let tau_f = Vector2::new(f.torque(x.dq_e[0]), f.torque(x.dq_e[1]));
    let rhs = tau_con + tau_Je - e.coriolis_torque(&t_e, &x.dq_e) - e.gravity(&t_e) - tau_f;
    let slope = |v: f64| f.slope(v).max(0.0);
    let mut a = e.mass(&t_e);
    a[(0, 0)] += dt * slope(x.dq_e[0]);
    a[(1, 1)] += dt * slope(x.dq_e[1]);
    a.lu().solve(&rhs).unwrap_or_else(Vector2::zeros)
}
