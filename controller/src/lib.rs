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
pub mod care;
pub mod lqr;
pub mod process;
pub mod stage;
pub mod target;

use exo_shared::model::{InitialState, InitialStateError, Model, Trig};
use exo_shared::params::{ControllerKind, Scenario};
use exo_shared::{Command, JointMeasurement};
use nalgebra::Vector2;
pub use target::SingularTarget;
use target::{TargetGenerator, TargetInputs};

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

/// The tracking law in use.
#[derive(Debug, Clone)]
pub enum Law {
    /// APC, Eqs. (27)–(32).
    Apc(apc::Apc),
    /// LQR, Eqs. (36)–(37) (CARE or printed gains).
    Lqr(lqr::Lqr),
    /// AANSMC, Eq. (38).
    Aansmc(aansmc::Aansmc),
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
        };
        let target = TargetGenerator::new(model, c.target_integrator, c.target_accel_filter_s, dt, q_ed0);
        Ok(Self { model, kind, law, target, feedforward: c.interaction_feedforward, dt })
    }

    /// After lost samples: the target trajectory forgets its sample history (see
    /// [`TargetGenerator::forget_history`]).
    pub fn skip(&mut self) {
        self.target.forget_history();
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
        let model = &self.model;
        let r = model.gait.at(k as f64 * self.dt);
        let (t_h, t_e) = (Trig::of(&m.q_h), Trig::of(&m.q_e));
        let tau_crt = model.patient.required_torque(&model.human, &r, &t_h, &m.q_h, &m.dq_h);
        let tau_Jhd = tau_crt - t_o;
        let d = self.target.step(&TargetInputs { q_h: m.q_h, dq_h: m.dq_h, tau_Jhd })?;
        let u = match &mut self.law {
            Law::Apc(law) => law.step(m, &t_e, &d, if applied { self.dt } else { 0.0 }),
            Law::Lqr(law) => law.step(m, &d),
            Law::Aansmc(law) => law.step(m, &t_e, &d),
        };
        let tau_con = if self.feedforward { u - model.interaction(&t_h, &m.dq_h, &t_e, &m.dq_e).tau_Je } else { u };
        Ok(Command { tau_con, u, q_ed: d.q_ed, dq_ed: d.dq_ed, ddq_ed: d.ddq_ed, tau_Jhd, tau_crt, t_o: *t_o })
    }
}
