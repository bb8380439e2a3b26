//! `exo-sim gait`: a scenario's reference q_d written as an OpenSim motion file, the
//! format a motion-capture lab's inverse kinematics produces (MODEL.md [I-17]).
//!
//! The columns follow OpenSim's gait2392 convention, which `[reference.file]`'s default
//! mapping reads back unchanged: `hip_flexion_r` = q_h − 90° (0 = thigh hanging,
//! flexion positive) and `knee_angle_r` = q_k (negative in flexion), in degrees.

use exo_shared::model::GaitReference;
use std::fmt::Write as _;
use std::path::Path;

/// The reference sampled at `rate_hz` from t = 0 to `periods` cycles, both ends included,
/// as the text of an OpenSim `.mot` file (`inDegrees=yes`).
pub fn mot_text(gait: &GaitReference, rate_hz: f64, periods: u32, name: &str) -> String {
    let rows = (f64::from(periods) * gait.period_s() * rate_hz).round() as usize + 1;
    let mut out = String::with_capacity(rows * 40 + 200);
    // `write!` into a String cannot fail.
    let _ = write!(
        out,
        "{name}\nversion=1\nnRows={rows}\nnColumns=3\ninDegrees=yes\nendheader\ntime\thip_flexion_r\tknee_angle_r\n"
    );
    for k in 0..rows {
        let t = k as f64 / rate_hz;
        let q = gait.at(t).q;
        let _ = writeln!(out, "{t}\t{}\t{}", q[0].to_degrees() - 90.0, q[1].to_degrees());
    }
    out
}

/// Writes [`mot_text`] to `path`.
pub fn write_mot(path: &Path, gait: &GaitReference, rate_hz: f64, periods: u32, name: &str) -> std::io::Result<()> {
    std::fs::write(path, mot_text(gait, rate_hz, periods, name))
}

#[cfg(test)]
mod tests {
    use super::*;
    use exo_shared::Scenario;

    #[test]
    fn one_period_at_100_hz_has_both_ends_in_the_gait2392_convention() {
        let gait = GaitReference::new(&Scenario::default().reference);
        let text = mot_text(&gait, 100.0, 1, "paper");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[2], "nRows=501");
        assert_eq!(lines[6], "time\thip_flexion_r\tknee_angle_r");
        assert_eq!(lines.len(), 7 + 501);
        let row = |i: usize| -> Vec<f64> { lines[7 + i].split('\t').map(|v| v.parse().unwrap()).collect() };
        let (first, last) = (row(0), row(500));
        assert_eq!(last[0], 5.0);
        let q0 = gait.at(0.0).q;
        assert!((first[1] - (q0[0].to_degrees() - 90.0)).abs() < 1e-7 && (first[2] - q0[1].to_degrees()).abs() < 1e-7);
        assert!((first[1] - last[1]).abs() < 1e-6 && (first[2] - last[2]).abs() < 1e-6, "{first:?} {last:?}");
    }
}
