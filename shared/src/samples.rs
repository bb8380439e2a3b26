#![allow(non_snake_case)]
//! The samples that pass between the stages of one control cycle, as the math sees
//! them (nalgebra vectors, [hip, knee]). The wire types of the multi-process pipeline
//! carry exactly these numbers.

use nalgebra::Vector2;

/// What the joint sensors report at one sample (plant → observer, controller).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointMeasurement {
    /// Human joint angles q_h, rad.
    pub q_h: Vector2<f64>,
    /// Human joint velocities q̇_h, rad/s.
    pub dq_h: Vector2<f64>,
    /// Exoskeleton joint angles q_e, rad.
    pub q_e: Vector2<f64>,
    /// Exoskeleton joint velocities q̇_e, rad/s.
    pub dq_e: Vector2<f64>,
}

impl JointMeasurement {
    /// Every angle and rate 0 (a placeholder sample: benchmarks and tests).
    pub fn zero() -> Self {
        let z = Vector2::zeros();
        Self { q_h: z, dq_h: z, q_e: z, dq_e: z }
    }
}

/// What the controller computes from one sample (controller → plant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Motor torque τ_con to hold over the next period, N·m.
    pub tau_con: Vector2<f64>,
    /// The control law's output u = τ_con + τ_Je (Eq. 18), N·m.
    pub u: Vector2<f64>,
    /// Target exoskeleton trajectory q_ed at this sample, rad.
    pub q_ed: Vector2<f64>,
    /// Its rate q̇_ed (Eq. 17), rad/s.
    pub dq_ed: Vector2<f64>,
    /// Its filtered acceleration q̈_ed, rad/s².
    pub ddq_ed: Vector2<f64>,
    /// Desired interaction torque τ_Jhd = τ_crt − T_o (Eq. 15), N·m.
    pub tau_Jhd: Vector2<f64>,
    /// Required torque τ_crt of the nominal human model, N·m.
    pub tau_crt: Vector2<f64>,
    /// The human-torque estimate T_o this command used, N·m.
    pub t_o: Vector2<f64>,
}
