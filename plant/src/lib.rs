//! The plant: the coupled human + exoskeleton system of Eqs. (1), (6), (7), (18),
//! integrated by classical RK4 with h = 40 µs sub-steps under a zero-order-held motor
//! torque (MODEL.md [I-13]), and its sensors.
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | x = [q_h, q̇_h, q_e, q̇_e] | the 8 states | rad, rad/s |
//! | τ_con | motor torque, held over one control period | N·m |
//! | τ_h = p r(t) τ_crt | the patient's own torque, evaluated inside the integration | N·m |
//! | h | RK4 sub-step | s |
//! | Δt | control period | s |
//!
//! The plant is the only place that knows the true state; the controller side sees the
//! [`Measurement`] only.
#![warn(missing_docs)]
#![allow(non_snake_case)]

pub mod cycle;
pub mod envelope;
pub mod ledger;
pub mod policy;
mod sensor;
pub mod stage;

pub use sensor::{Measurement, Sensor};

use exo_shared::Command;
use exo_shared::model::{InitialState, InitialStateError, Model, RefSample, Trig};
use exo_shared::params::Scenario;
use exo_shared::trace::{PlantMode, TraceRow};
use nalgebra::{SVector, Vector2};

/// The 8 plant states [q_h, q̇_h, q_e, q̇_e].
pub type State = SVector<f64, 8>;

/// Views of the state vector.
#[inline]
fn split(x: &State) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>, Vector2<f64>) {
    (Vector2::new(x[0], x[1]), Vector2::new(x[2], x[3]), Vector2::new(x[4], x[5]), Vector2::new(x[6], x[7]))
}

/// What the plant knows and a real device could not measure, at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Gait reference q_d, rad.
    pub q_d: Vector2<f64>,
    /// The patient's own torque τ_h, N·m.
    pub tau_h: Vector2<f64>,
    /// Interaction torque on the human τ_Jh, N·m.
    pub tau_Jh: Vector2<f64>,
    /// Interaction torque on the exoskeleton τ_Je, N·m.
    pub tau_Je: Vector2<f64>,
    /// The required torque of the plant's (true) human model, N·m.
    pub tau_crt: Vector2<f64>,
}

/// The run left the physical range: a state became non-finite or larger than the limit
/// (MODEL.md [I-14]).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("plant diverged at t = {t_s} s")]
pub struct Diverged {
    /// Simulated time of the first diverged state, s.
    pub t_s: f64,
}

/// The simulated human + exoskeleton.
#[derive(Debug, Clone)]
pub struct Plant {
    /// The plant's model (masses possibly scaled away from the nominal one).
    model: Model,
    /// Participation p.
    p: f64,
    /// True state at sample k.
    x: State,
    /// Sample index k (t = k Δt).
    k: u64,
    /// Δt, s.
    dt: f64,
    /// h, s.
    h: f64,
    /// Sub-steps per period.
    n_sub: usize,
    /// cos, sin of ω j h/2 for j = 0..=2 n_sub: the reference at the RK4 stage times of a
    /// period follows from sin_cos(ω t_k) by angle addition.
    phase_steps: Vec<(f64, f64)>,
    /// The reference at the 2 n_sub + 1 stage times of the current period (preallocated).
    refs: Vec<RefSample>,
    /// Divergence limit.
    limit: f64,
    /// Measurement model.
    sensor: Sensor,
}

impl Plant {
    /// A plant at the initial state of MODEL.md [I-9]. The scenario is taken as
    /// validated ([`Scenario::validate`]); the initial pose comes from the nominal model,
    /// as the controller computes it.
    pub fn new(s: &Scenario) -> Result<Self, InitialStateError> {
        let ic = InitialState::solve(&Model::nominal(s))?;
        let x = State::from_column_slice(&[
            ic.q_h[0], ic.q_h[1], ic.dq_h[0], ic.dq_h[1], ic.q_e[0], ic.q_e[1], ic.dq_e[0], ic.dq_e[1],
        ]);
        Ok(Self::from_state(s, x))
    }

    /// A plant at an arbitrary true state (tests, re-arming studies).
    pub fn from_state(s: &Scenario, x: State) -> Self {
        let model = Model::plant(s);
        let n_sub = s.substeps() as usize;
        let dt = s.run.control_period_s;
        let h = dt / n_sub as f64;
        let phase_steps = (0..=2 * n_sub)
            .map(|j| {
                let (s, c) = (model.gait.omega * j as f64 * 0.5 * h).sin_cos();
                (c, s)
            })
            .collect();
        let refs = vec![model.gait.at(0.0); 2 * n_sub + 1];
        let (q_h, dq_h, q_e, dq_e) = split(&x);
        Self {
            model,
            p: s.run.patient,
            x,
            k: 0,
            dt,
            h,
            n_sub,
            phase_steps,
            refs,
            limit: s.plant.divergence_limit,
            sensor: Sensor::new(&s.sensor, dt, [q_h, dq_h, q_e, dq_e]),
        }
    }

    /// The plant's own model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Sample index k.
    pub fn k(&self) -> u64 {
        self.k
    }

    /// Simulated time of sample k, s (computed as k Δt, never accumulated).
    pub fn time_s(&self) -> f64 {
        self.k as f64 * self.dt
    }

    /// The true state at sample k.
    pub fn state(&self) -> &State {
        &self.x
    }

    /// What the sensors report at sample k. Draws the sample's noise: call it exactly
    /// once per sample.
    pub fn measure(&mut self) -> Measurement {
        let (q_h, dq_h, q_e, dq_e) = split(&self.x);
        self.sensor.measure([q_h, dq_h, q_e, dq_e])
    }

    /// The true torques at sample k.
    pub fn truth(&self) -> Truth {
        let t = self.time_s();
        let r = self.model.gait.at(t);
        let e = self.eval(&self.x, Angles::of(&self.x).trig, &r, self.model.patient.ramp(t), &Vector2::zeros());
        Truth { q_d: r.q, tau_h: e.tau_h, tau_Jh: e.tau_Jh, tau_Je: e.tau_Je, tau_crt: e.tau_crt }
    }

    /// The trace row of sample k: the true state and torques, the command's fields and
    /// the torque actually applied over [k, k+1) in `mode`.
    pub fn trace_row(&self, cmd: &Command, applied: &Vector2<f64>, mode: PlantMode) -> TraceRow {
        let x = &self.x;
        let truth = self.truth();
        TraceRow {
            t_s: self.time_s(),
            q_d: truth.q_d.into(),
            q_h: [x[0], x[1]],
            dq_h: [x[2], x[3]],
            q_e: [x[4], x[5]],
            dq_e: [x[6], x[7]],
            q_ed: cmd.q_ed.into(),
            tau_h: truth.tau_h.into(),
            t_o: cmd.t_o.into(),
            tau_crt: cmd.tau_crt.into(),
            tau_jhd: cmd.tau_Jhd.into(),
            tau_jh: truth.tau_Jh.into(),
            tau_con: (*applied).into(),
            plant_mode: mode,
        }
    }

    /// Integrates one control period under the held motor torque τ_con (N·m), from
    /// sample k to k + 1: `n_sub` classical RK4 steps of h (MODEL.md [I-13]).
    pub fn advance(&mut self, tau_con: &Vector2<f64>) -> Result<(), Diverged> {
        let t_k = self.time_s();
        let (s0, c0) = (self.model.gait.omega * t_k).sin_cos();
        for (r, &(cj, sj)) in self.refs.iter_mut().zip(&self.phase_steps) {
            // sin(ωt_k + ωjh/2), cos(ωt_k + ωjh/2) by angle addition.
            *r = self.model.gait.at_phase(s0 * cj + c0 * sj, c0 * cj - s0 * sj);
        }
        let half = 0.5 * self.h;
        let mut x = self.x;
        for i in 0..self.n_sub {
            let t = t_k + i as f64 * self.h;
            let (r0, rm, r1) = (self.refs[2 * i], self.refs[2 * i + 1], self.refs[2 * i + 2]);
            let (ramp0, rampm, ramp1) =
                (self.model.patient.ramp(t), self.model.patient.ramp(t + half), self.model.patient.ramp(t + self.h));
            // The stage angles differ from x's by h/2·q̇ or h·q̇: their trigonometry
            // follows from x's by `Trig::shifted` (one sin_cos per angle per sub-step).
            let base = Angles::of(&x);
            let k1 = self.rhs(&x, base.trig, &r0, ramp0, tau_con);
            let x2 = x + half * k1;
            let k2 = self.rhs(&x2, base.at(&x2), &rm, rampm, tau_con);
            let x3 = x + half * k2;
            let k3 = self.rhs(&x3, base.at(&x3), &rm, rampm, tau_con);
            let x4 = x + self.h * k3;
            let k4 = self.rhs(&x4, base.at(&x4), &r1, ramp1, tau_con);
            x += (self.h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4);
        }
        self.k += 1;
        self.x = x;
        if x.iter().all(|v| v.is_finite() && v.abs() <= self.limit) {
            Ok(())
        } else {
            Err(Diverged { t_s: self.time_s() })
        }
    }

    /// The state derivative ẋ = f(x; τ_con, q_d(t), r(t)); `trig` = (human, exo) of x.
    #[inline(always)]
    fn rhs(&self, x: &State, trig: (Trig, Trig), r: &RefSample, ramp: f64, tau_con: &Vector2<f64>) -> State {
        let e = self.eval(x, trig, r, ramp, tau_con);
        State::from_column_slice(&[x[2], x[3], e.ddq_h[0], e.ddq_h[1], x[6], x[7], e.ddq_e[0], e.ddq_e[1]])
    }

    /// Every term of the coupled dynamics at one state; the trigonometry of each leg is
    /// computed once and shared:
    ///
    /// M_h q̈_h = τ_h + τ_Jh − C_h q̇_h − G_h                     (Eq. 1 with Eq. 6, [I-4])
    /// M_e q̈_e = τ_con + τ_Je − C_e q̇_e − G_e − τ_f(q̇_e)        (Eq. 18, [I-6], [I-8])
    #[inline(always)]
    fn eval(&self, x: &State, (t_h, t_e): (Trig, Trig), r: &RefSample, ramp: f64, tau_con: &Vector2<f64>) -> Eval {
        let m = &self.model;
        let (q_h, dq_h, _, dq_e) = split(x);
        let i = m.interaction(&t_h, &dq_h, &t_e, &dq_e);
        let (c_h, g_h) = (m.human.coriolis_torque(&t_h, &dq_h), m.human.gravity(&t_h));
        let tau_crt = m.patient.required_torque(&m.human, r, &t_h, (&q_h, &dq_h), Some((&c_h, &g_h)));
        let tau_h = (self.p * ramp) * tau_crt;
        let ddq_h = m.human.solve_mass(&t_h, &(tau_h + i.tau_Jh - c_h - g_h));
        let tau_f = Vector2::new(m.friction.torque(dq_e[0]), m.friction.torque(dq_e[1]));
        let rhs_e = tau_con + i.tau_Je - m.exo.coriolis_torque(&t_e, &dq_e) - m.exo.gravity(&t_e) - tau_f;
        let ddq_e = m.exo.solve_mass(&t_e, &rhs_e);
        Eval { ddq_h, ddq_e, tau_h, tau_Jh: i.tau_Jh, tau_Je: i.tau_Je, tau_crt }
    }
}

/// The angles of a sub-step's first stage and their trigonometry.
struct Angles {
    q_h: Vector2<f64>,
    q_e: Vector2<f64>,
    trig: (Trig, Trig),
}

impl Angles {
    #[inline]
    fn of(x: &State) -> Self {
        let (q_h, _, q_e, _) = split(x);
        Self { q_h, q_e, trig: (Trig::of(&q_h), Trig::of(&q_e)) }
    }

    /// The trigonometry of a later stage's angles.
    #[inline]
    fn at(&self, x: &State) -> (Trig, Trig) {
        let (q_h, _, q_e, _) = split(x);
        (self.trig.0.shifted(&self.q_h, &(q_h - self.q_h)), self.trig.1.shifted(&self.q_e, &(q_e - self.q_e)))
    }
}

/// The terms of one evaluation.
struct Eval {
    ddq_h: Vector2<f64>,
    ddq_e: Vector2<f64>,
    tau_h: Vector2<f64>,
    tau_Jh: Vector2<f64>,
    tau_Je: Vector2<f64>,
    tau_crt: Vector2<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use exo_shared::params::FrictionParams;

    /// Total mechanical energy of the coupled system: both legs' T + V and the straps'
    /// elastic energy, J.
    fn energy(p: &Plant) -> f64 {
        let m = p.model();
        let (q_h, dq_h, q_e, dq_e) = split(p.state());
        let (t_h, t_e) = (Trig::of(&q_h), Trig::of(&q_e));
        m.human.kinetic_energy(&t_h, &dq_h)
            + m.human.potential_energy(&t_h)
            + m.exo.kinetic_energy(&t_e, &dq_e)
            + m.exo.potential_energy(&t_e)
            + m.straps.elastic_energy(&m.human.contacts(&t_h), &m.exo.contacts(&t_e))
    }

    /// Frictionless, uncontrolled (τ_con = 0, no patient torque) and undamped (D = 0):
    /// the coupled system conserves energy; RK4 at 40 µs keeps it to far better than
    /// 1e-9 relative over 2 s (MODEL.md reports 1e-14 at 0.1 ms).
    #[test]
    fn frictionless_uncontrolled_undamped_system_conserves_energy() {
        let mut s = Scenario::default();
        s.run.patient = 0.0;
        s.model.friction =
            FrictionParams { coulomb_nm: 0.0, static_nm: 0.0, viscous_nm_s_rad: 0.0, ..s.model.friction };
        s.model.strap.thigh_damping_n_s_m = 0.0;
        s.model.strap.shank_damping_n_s_m = 0.0;
        let mut p = Plant::new(&s).unwrap();
        let e0 = energy(&p);
        let mut worst: f64 = 0.0;
        for _ in 0..2000 {
            p.advance(&Vector2::zeros()).unwrap();
            worst = worst.max(((energy(&p) - e0) / e0).abs());
        }
        assert!(worst < 1e-9, "relative energy drift {worst:e}");
        // The motion is real: the legs swing through more than 0.1 rad.
        let (q_h, ..) = split(p.state());
        let start = Plant::new(&s).unwrap();
        assert!((q_h - split(start.state()).0).amax() > 0.1);
    }

    /// With damping the same system must lose energy: the check above is not vacuous.
    #[test]
    fn strap_damping_dissipates_energy() {
        let mut s = Scenario::default();
        s.run.patient = 0.0;
        s.model.friction =
            FrictionParams { coulomb_nm: 0.0, static_nm: 0.0, viscous_nm_s_rad: 0.0, ..s.model.friction };
        let mut p = Plant::new(&s).unwrap();
        let e0 = energy(&p);
        for _ in 0..2000 {
            p.advance(&Vector2::zeros()).unwrap();
        }
        assert!(energy(&p) < e0 - 1e-3, "{} vs {}", energy(&p), e0);
    }

    #[test]
    fn a_huge_torque_is_reported_as_divergence() {
        let mut p = Plant::new(&Scenario::default()).unwrap();
        let r = (0..100).try_for_each(|_| p.advance(&Vector2::new(1e12, -1e12)));
        assert!(r.is_err());
    }

    #[test]
    fn truth_at_the_start_has_no_patient_torque_and_the_required_strap_torque() {
        let s = Scenario::default();
        let p = Plant::new(&s).unwrap();
        let t = p.truth();
        assert_eq!(t.tau_h, Vector2::zeros(), "ramp starts at 0");
        assert!((t.tau_Jh - t.tau_crt).amax() < 1e-9, "{} vs {}", t.tau_Jh, t.tau_crt);
    }
}
