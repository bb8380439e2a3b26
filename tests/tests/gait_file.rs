//! A recorded gait as the reference (`[reference] source = "file"`, MODEL.md [I-17]):
//! the paper's gait round-trips through an OpenSim file, bad gait files are refused by
//! name, and a supervised run directory replays its gait on its own.

use exo_services::sim::simulate;
use exo_shared::metrics::Metrics;
use exo_shared::model::GaitReference;
use exo_shared::params::{ControllerKind, ReferenceSource, Scenario};
use exo_shared::trace::{TraceRow, read_trace};
use exo_tests::{Supervised, bin, serial, shipped_declaration, unique_prefix};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// A temporary folder of one test, removed on success.
struct Dir(PathBuf);

impl Dir {
    fn new(name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("exo-aan-gait-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Self(d)
    }
    fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// The paper's gait (Eqs. 33–34), one 5 s period at 100 Hz, as `gait.mot` in `dir`.
fn paper_mot(dir: &Dir) -> PathBuf {
    let p = dir.0.join("gait.mot");
    let gait = GaitReference::new(&Scenario::default().reference);
    exo_services::gait::write_mot(&p, &gait, 100.0, 1, "paper gait").unwrap();
    p
}

const FILE_SCENARIO: &str = "[reference]\nsource = \"file\"\n[reference.file]\npath = \"gait.mot\"\n";

/// Every [I-14] metric of a run, by key.
fn metric_pairs(m: &Metrics) -> Vec<(&'static str, Option<[f64; 2]>)> {
    vec![
        ("exo_err_rms", m.exo_err_rms),
        ("exo_err_max", m.exo_err_max),
        ("human_err_rms", m.human_err_rms),
        ("htmo_err_rms", m.htmo_err_rms),
        ("int_torque_rms", m.int_torque_rms),
        ("int_torque_err_rms", m.int_torque_err_rms),
        ("int_torque_dot_rms", m.int_torque_dot_rms),
        ("int_torque_hp5hz_rms", m.int_torque_hp5hz_rms),
        ("tau_con_peak", m.tau_con_peak),
        ("tau_con_step_rms", m.tau_con_step_rms),
    ]
}

/// The APC's metrics that its 500 Hz limit cycle decides are chaotic at the last bit
/// (MODEL.md [I-17]: one ULP on one Fourier coefficient moves its exo_err_max by up to
/// 29 %, its τ_Jh 5 Hz high-pass by up to 26 % and its dτ_Jh/dt RMS by up to 10 %); they
/// are compared for the LQR only.
const APC_CHAOTIC: [&str; 3] = ["exo_err_max", "int_torque_hp5hz_rms", "int_torque_dot_rms"];

/// The check: the paper's gait written as a `.mot` file and read back with
/// `source = "file"` reproduces the Fourier run's metrics at the paper's three patients,
/// LQR within 1 % (every metric), APC within 5 %.
#[test]
fn the_paper_gait_read_back_from_a_mot_file_reproduces_the_fourier_runs() {
    let dir = Dir::new("roundtrip");
    paper_mot(&dir);
    let scen = dir.write("scenario.toml", FILE_SCENARIO);
    let from_file = Scenario::from_file(&scen).unwrap();
    let fit = from_file.reference.fitted.expect("resolved");
    assert!(fit.residual_deg[0] < 1e-9 && fit.residual_deg[1] < 1e-9, "{:?}", fit.residual_deg);
    assert!((fit.period_s - 5.0).abs() < 1e-12, "{}", fit.period_s);
    // The fitted reference is the paper's to the last few bits.
    let (paper, file) = (GaitReference::new(&Scenario::default().reference), GaitReference::new(&from_file.reference));
    for k in 0..1000 {
        let t = k as f64 * 0.0123;
        let (a, b) = (paper.at(t), file.at(t));
        assert!((a.q - b.q).amax() < 1e-12 && (a.ddq - b.ddq).amax() < 1e-10, "t = {t}: {a:?} vs {b:?}");
    }
    for (controller, tol) in [(ControllerKind::Lqr, 0.01), (ControllerKind::Apc, 0.05)] {
        for patient in [0.35, 0.70, 1.00] {
            let run = |base: &Scenario| {
                let mut s = base.clone();
                s.run.controller = controller;
                s.run.patient = patient;
                simulate(&s).unwrap().metrics
            };
            let (a, b) = (run(&Scenario::default()), run(&from_file));
            assert!(a.diverged_at_s.is_none() && b.diverged_at_s.is_none());
            for ((key, x), (_, y)) in metric_pairs(&a).into_iter().zip(metric_pairs(&b)) {
                if controller == ControllerKind::Apc && APC_CHAOTIC.contains(&key) {
                    continue;
                }
                let (x, y) = (x.expect("a 10 s run has every metric"), y.expect("and so has its replay"));
                for j in 0..2 {
                    let rel = (x[j] - y[j]).abs() / x[j].abs().max(1e-12);
                    assert!(
                        rel <= tol,
                        "{controller} p = {patient} {key}[{j}]: fourier {} vs file {} ({:.2} %)",
                        x[j],
                        y[j],
                        rel * 100.0
                    );
                }
            }
        }
    }
}

/// A gait file with the given rows after a .mot header (degrees).
fn mot(rows: &str) -> String {
    format!("bad\nversion=1\ninDegrees=yes\nendheader\ntime\thip_flexion_r\tknee_angle_r\n{rows}")
}

/// `n` rows of a plausible gait (one cycle of `period_s`), with `edit` applied per row.
fn rows(n: usize, period_s: f64, edit: impl Fn(usize, f64, f64, f64) -> String) -> String {
    (0..n)
        .map(|k| {
            let t = period_s * k as f64 / (n - 1) as f64;
            let ph = std::f64::consts::TAU * t / period_s;
            edit(k, t, 15.0 * ph.sin() + 5.0, -30.0 + 25.0 * ph.cos()) + "\n"
        })
        .collect()
}

/// Every bad gait input exits 2 before anything runs, naming what is wrong — from
/// `exo-sim run`, a stage binary and the supervisor alike.
#[test]
fn bad_gait_files_exit_2_naming_what_is_wrong() {
    let dir = Dir::new("bad");
    let ok = |k: usize, t: f64, h: f64, kn: f64| {
        let _ = k;
        format!("{t}\t{h}\t{kn}")
    };
    let mut cases: Vec<(String, String, &str)> = Vec::new();
    let mut add = |name: &str, gait: Option<String>, extra: &str, expect: &'static str| {
        let gait_name = format!("{name}.mot");
        if let Some(g) = gait {
            dir.write(&gait_name, &g);
        }
        let path_line = if extra.contains("path =") { String::new() } else { format!("path = \"{gait_name}\"\n") };
        let text = format!("[reference]\nsource = \"file\"\n[reference.file]\n{path_line}{extra}");
        cases.push((name.to_owned(), dir.write(&format!("{name}.toml"), &text).display().to_string(), expect));
    };
    add("missing-file", None, "", "missing-file.mot");
    add("missing-column", Some(mot(&rows(200, 5.0, ok))), "knee_column = \"knee_flexion_r\"\n", "knee_flexion_r");
    add("columns-found", Some(mot(&rows(200, 5.0, ok))), "hip_column = \"hip_x\"\n", "hip_flexion_r");
    add(
        "non-monotonic",
        Some(mot(&rows(200, 5.0, |k, t, h, kn| ok(k, if k == 120 { t - 1.0 } else { t }, h, kn)))),
        "",
        "time",
    );
    add("too-short", Some(mot(&rows(6, 5.0, ok))), "", "samples");
    add("nan", Some(mot(&rows(200, 5.0, |k, t, h, kn| ok(k, t, if k == 50 { f64::NAN } else { h }, kn)))), "", "NaN");
    // Knee flexion read with the wrong sign: the fitted knee leaves safety.knee_range_rad.
    add("range-of-motion", Some(mot(&rows(200, 5.0, ok))), "knee_map_sign = -1.0\n", "safety.knee_range_rad");
    // A third harmonic of 5° that one harmonic cannot fit: RMS residual ≈ 3.5° > 1°.
    let third =
        |k: usize, t: f64, h: f64, kn: f64| ok(k, t, h + 5.0 * (3.0 * std::f64::consts::TAU * t / 5.0).sin(), kn);
    add(
        "residual",
        Some(mot(&rows(200, 5.0, third))),
        "harmonics = 1\n",
        "\"hip_flexion_r\" is not fitted well enough",
    );
    add("no-path", None, "path = \"\"\n", "reference.file.path");
    add("sign", Some(mot(&rows(200, 5.0, ok))), "hip_map_sign = 2.0\n", "reference.file.hip_map_sign");
    add("harmonics", Some(mot(&rows(200, 5.0, ok))), "harmonics = 40\n", "reference.file.harmonics");
    add("unit", Some(mot(&rows(200, 5.0, ok))), "in_degrees = \"yes\"\n", "expected true, false or \"auto\"");
    add("no-unit", Some(mot(&rows(200, 5.0, ok)).replace("inDegrees=yes\n", "")), "", "reference.file.in_degrees");
    for (name, path, expect) in &cases {
        let out =
            Command::new(bin("exo-sim")).args(["run", "--duration-s", "0.01", "--config", path]).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: exit {:?}, stderr {err}", out.status.code());
        assert!(err.contains(expect), "{name}: `{expect}` not in: {err}");
    }
    // A stage binary and the supervisor refuse the same file the same way.
    let (_, path, expect) = &cases[1];
    for b in ["exo-plant", "exo-controller"] {
        let out = Command::new(bin(b)).args(["--scenario", path]).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{b}: {err}");
        assert!(err.contains(expect), "{b}: {err}");
    }
    let out = Command::new(bin("exo-supervisor"))
        .args(["--scenario", path, "--prefix", &unique_prefix("gait-bad"), "--declaration"])
        .arg(shipped_declaration())
        .arg("--out")
        .arg(dir.0.join("never-run"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "supervisor: {err}");
    assert!(err.contains(*expect), "supervisor: {err}");
    assert!(!dir.0.join("never-run").exists(), "nothing is written for a refused scenario");
}

/// A supervised lock-step run on a recorded gait: the run directory holds a copy of the
/// gait file and an effective scenario pointing at it, so it replays after the original
/// is gone — and the pipeline's trace equals `exo-sim`'s on that replayed scenario.
#[test]
fn a_supervised_run_directory_replays_its_gait_file_on_its_own() {
    let _l = serial();
    let dir = Dir::new("supervised");
    let gait = paper_mot(&dir);
    let scen = dir.write("scenario.toml", &format!("{FILE_SCENARIO}harmonics = 6\n"));
    let mut sv = Supervised::new("gait-sv");
    sv.start(&["--scenario", scen.to_str().unwrap(), "--lockstep", "--duration-s", "1", "--controller", "lqr"]);
    let code = sv.wait(Duration::from_secs(120));
    let (text, out) = (sv.log(), sv.out.clone());
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("fit RMS residual"), "the supervisor reports the fit: {text}");
    std::fs::remove_file(&gait).unwrap();
    let replay = Scenario::from_file(&out.join("scenario.toml")).expect("the run directory replays on its own");
    assert_eq!(replay.reference.source, ReferenceSource::File);
    assert_eq!(Path::new(&replay.reference.file.path), out.join("gait").join("gait.mot"));
    assert_eq!(replay.reference.fitted.unwrap().series.n, 6);
    let trace = out.join("replay.csv");
    let st = Command::new(bin("exo-sim"))
        .args(["run", "--config"])
        .arg(out.join("scenario.toml"))
        .arg("--trace")
        .arg(&trace)
        .status()
        .unwrap();
    assert!(st.success());
    let bits = |rows: Vec<TraceRow>| -> Vec<[u64; 26]> { rows.iter().map(|r| r.values().map(f64::to_bits)).collect() };
    let (a, b) = (read_trace(&out.join("trace.csv")).unwrap(), read_trace(&trace).unwrap());
    assert_eq!(a.len(), 1000);
    assert!(bits(a) == bits(b), "the lock-step pipeline's trace equals exo-sim's on the run directory's scenario");
    // The report finds the gait file through the run directory and overlays its samples.
    let report = out.join("report");
    let o = Command::new(bin("exo-monitor"))
        .args(["report", "--trace"])
        .arg(out.join("trace.csv"))
        .arg("--out")
        .arg(&report)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    let copy = out.join("gait").join("gait.mot");
    assert!(md.contains(&format!("Dots: the samples of the gait file {}", copy.display())), "{md}");
}

/// The worked example of the README: `scenarios/patient/gait.mot` is what `exo-sim gait`
/// writes for the paper's gait, and `scenarios/patient/patient.toml` (anthropometry, that
/// gait, p = 0.35, her envelope) runs with the exoskeleton inside her envelope.
#[test]
fn the_worked_patient_example_is_generated_here_and_runs_inside_its_envelope() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().join("scenarios/patient");
    let gait = GaitReference::new(&Scenario::default().reference);
    let want = exo_services::gait::mot_text(&gait, 100.0, 1, "exo-aan gait reference (paper, Eqs. 33-34)");
    let got = std::fs::read_to_string(root.join("gait.mot")).unwrap();
    assert!(got == want, "scenarios/patient/gait.mot differs from `exo-sim gait --out …` (regenerate it)");
    let mut s = Scenario::from_file(&root.join("patient.toml")).unwrap();
    assert_eq!(s.reference.source, ReferenceSource::File);
    assert!(s.model.human != Scenario::default().model.human, "the wearer comes from anthropometry");
    s.run.duration_s = 10.0;
    for c in [ControllerKind::Apc, ControllerKind::Lqr, ControllerKind::ApcRobust] {
        s.run.controller = c;
        let r = simulate(&s).unwrap();
        assert!(r.stop.is_none(), "{c}: {:?}", r.stop);
        let sf = &s.safety;
        for row in &r.rows {
            let inside = |q: f64, [lo, hi]: [f64; 2]| q > lo && q < hi;
            assert!(
                inside(row.q_e[0], sf.hip_range_rad) && inside(row.q_e[1], sf.knee_range_rad),
                "{c} t = {}: {:?}",
                row.t_s,
                row.q_e
            );
            assert!(row.dq_e[0].abs() < sf.velocity_limit_rad_s[0] && row.dq_e[1].abs() < sf.velocity_limit_rad_s[1]);
        }
    }
}
