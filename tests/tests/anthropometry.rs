//! A wearer from anthropometry (MODEL.md [I-18]): `exo-sim run` shows the derived leg,
//! and a derived wearer with the exoskeleton aligned to it closes the loop.

use exo_services::sim::simulate;
use exo_shared::Scenario;
use exo_shared::model::anthropometry::{Anthropometry, Sex};
use exo_shared::params::ControllerKind;
use exo_tests::{bin, scenario};
use std::process::Command;

#[test]
fn exo_sim_run_prints_the_derived_leg_with_units() {
    let dir = std::env::temp_dir().join(format!("exo-aan-anthropometry-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("wearer.toml");
    std::fs::write(&path, "[model.human]\nbody_mass_kg = 73.0\nheight_m = 1.741\nsex = \"male\"\n").unwrap();
    let out =
        Command::new(bin("exo-sim")).args(["run", "--duration-s", "0.05", "--config"]).arg(&path).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    for line in [
        "wearer from anthropometry: male 73 kg, 1.741 m (de Leva 1996",
        "thigh: length 0.4222 m, CoM 0.1729 m from the hip, mass 10.337 kg, inertia 0.1994 kg·m²",
        "shank: length 0.4340 m, CoM 0.2513 m from the knee, mass 4.161 kg, inertia 0.0848 kg·m²",
        "the straps' contact points do not coincide",
    ] {
        assert!(err.contains(line), "stderr lacks `{line}`:\n{err}");
    }
    // The Table-2 wearer prints no such block.
    let out = Command::new(bin("exo-sim")).args(["run", "--duration-s", "0.05"]).output().unwrap();
    assert!(!String::from_utf8_lossy(&out.stderr).contains("anthropometry"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// De Leva's reference man with the exoskeleton's lengths set to his tracks about as the
/// Table-2 wearer does (MODEL.md [I-18] measures 1.9 / 13.1 mrad for the APC).
#[test]
fn a_derived_wearer_with_an_aligned_exo_is_tracked() {
    for c in [ControllerKind::Apc, ControllerKind::Lqr] {
        let mut s: Scenario = scenario(c, 0.70, 10.0);
        s.model.set_human_anthropometry(Anthropometry { body_mass_kg: 73.0, height_m: 1.741, sex: Sex::Male });
        let h = s.model.human;
        (s.model.exo.thigh_length_m, s.model.exo.thigh_com_m, s.model.exo.shank_com_m) =
            (h.thigh_length_m, h.thigh_com_m, h.shank_com_m);
        let run = simulate(&s).unwrap();
        assert!(run.stop.is_none() && run.metrics.diverged_at_s.is_none(), "{c}: {:?}", run.stop);
        let [hip, knee] = run.metrics.exo_err_rms.unwrap();
        assert!(hip < 0.02 && knee < 0.02, "{c}: exo err RMS hip {hip}, knee {knee}");
        let [h_hip, h_knee] = run.metrics.human_err_rms.unwrap();
        assert!(h_hip < 0.02 && h_knee < 0.02, "{c}: wearer err {h_hip}, {h_knee}");
    }
}
