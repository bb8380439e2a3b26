//! Bad configuration and bad flags: each is refused with exit code 2 and a message that
//! names the key or flag (and the value), and nothing is started or written.

use exo_tests::{bin, unique_prefix};
use std::path::PathBuf;
use std::process::Command;

struct Case {
    binary: &'static str,
    args: Vec<String>,
    /// A fragment the error message must contain.
    expect: &'static str,
}

fn scenario_file(dir: &std::path::Path, name: &str, text: &str) -> String {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn case(binary: &'static str, args: &[&str], expect: &'static str) -> Case {
    Case { binary, args: args.iter().map(|s| s.to_string()).collect(), expect }
}

#[test]
fn bad_configs_and_flags_exit_2_naming_the_key_and_start_nothing() {
    let dir: PathBuf = std::env::temp_dir().join(format!("exo-aan-bad-input-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let f = |name: &str, text: &str| scenario_file(&dir, name, text);
    let h = |name: &str, text: &str| scenario_file(&dir, name, &format!("[model.human]\n{text}"));
    let a_file = f("plain", "");
    let trace = dir.join("never.csv").display().to_string();
    let scenarios = [
        (f("unknown-key", "[model.human]\nthigh_mass = 9.0\n"), "thigh_mass"),
        (f("wrong-type", "[run]\npatient = \"high\"\n"), "patient = \"high\""),
        (f("negative-mass", "[model.human]\nthigh_mass_kg = -8.0\n"), "model.human.thigh_mass_kg"),
        (f("zero-inertia", "[model.exo]\nshank_inertia_kg_m2 = 0.0\n"), "model.exo.shank_inertia_kg_m2"),
        (f("zero-gain", "[controller.apc]\nkp_hip_nm_rad = 0.0\n"), "controller.apc.kp_hip_nm_rad"),
        (f("negative-pi", "[controller.apc]\npi_knee = [10.0, 10.0, -1.0, 10.0]\n"), "controller.apc.pi_knee[2]"),
        (f("budget-period", "[pipeline]\ncommand_budget_us = 1000.0\n"), "pipeline.command_budget_us"),
        (f("observer-budget", "[pipeline]\nobserver_budget_us = 5000.0\n"), "pipeline.observer_budget_us"),
        (f("substep", "[plant]\nsubstep_s = 0.0003\n"), "plant.substep_s"),
        (f("ell", "[observer]\nell_1_s = [0.0, 100.0]\n"), "observer.ell_1_s[0]"),
        (f("controller-name", "[run]\ncontroller = \"pid\"\n"), "pid"),
        (f("lqr-r", "[controller.lqr]\nr_diag = [0.1, 0.0]\n"), "controller.lqr.r_diag[1]"),
        (f("command-range", "[safety]\ncommand_range_nm = [30.0, 180.0]\n"), "safety.command_range_nm[0]"),
        (f("knee-range", "[safety]\nknee_range_rad = [0.5, -1.0]\n"), "safety.knee_range_rad"),
        (f("eps", "[model.friction]\nsign_smoothing_rad_s = 0.0\n"), "model.friction.sign_smoothing_rad_s"),
        (f("damping", "[model.strap]\nthigh_damping_n_s_m = -1.0\n"), "model.strap.thigh_damping_n_s_m"),
        (f("syntax", "[run\npatient = 0.5\n"), "TOML parse error"),
        (f("patient-range", "[run]\npatient = 1.2\n"), "run.patient"),
        (f("noise", "[sensor]\nangle_noise_std_rad = -0.1\n"), "sensor.angle_noise_std_rad"),
        (f("velocity-source", "[sensor]\nvelocity = \"guess\"\n"), "guess"),
        (f("encoder-counts", "[sensor]\nencoder_counts_per_rev = -1\n"), "sensor.encoder_counts_per_rev"),
        // A wearer from anthropometry (MODEL.md [I-18]): both forms, an incomplete one,
        // values out of range, and the exo table refusing the keys.
        (
            h("anthro-both", "body_mass_kg = 70.0\nheight_m = 1.7\nsex = \"male\"\nthigh_com_m = 0.2\n"),
            "`model.human.thigh_com_m` (segment values)",
        ),
        (h("anthro-no-height", "body_mass_kg = 70.0\nsex = \"male\"\n"), "`model.human.height_m` missing"),
        (h("anthro-no-mass", "height_m = 1.7\nsex = \"male\"\n"), "`model.human.body_mass_kg` missing"),
        (h("anthro-no-sex", "body_mass_kg = 70.0\nheight_m = 1.7\n"), "`model.human.sex` missing"),
        (
            h("anthro-mass", "body_mass_kg = 300.0\nheight_m = 1.7\nsex = \"female\"\n"),
            "`model.human.body_mass_kg` = 300",
        ),
        (h("anthro-height", "body_mass_kg = 70.0\nheight_m = 2.5\nsex = \"female\"\n"), "`model.human.height_m` = 2.5"),
        (h("anthro-sex", "body_mass_kg = 70.0\nheight_m = 1.7\nsex = \"f\"\n"), "unknown variant `f`"),
        (f("anthro-exo", "[model.exo]\nbody_mass_kg = 70.0\n"), "unknown field `body_mass_kg`"),
        (f("event-variant", "[pipeline]\nevent = \"semaphore\"\n"), "unknown variant `semaphore`"),
    ];
    let mut cases: Vec<Case> = Vec::new();
    for (path, key) in &scenarios {
        cases.push(Case { binary: "exo-sim", args: vec!["run".into(), "--config".into(), path.clone()], expect: key });
    }
    // Every stage binary reads the same scenario and refuses it the same way.
    for b in ["exo-plant", "exo-observer", "exo-controller"] {
        cases.push(Case { binary: b, args: vec!["--scenario".into(), scenarios[2].0.clone()], expect: scenarios[2].1 });
    }
    cases.push(Case {
        binary: "exo-supervisor",
        args: vec!["--scenario".into(), scenarios[2].0.clone()],
        expect: scenarios[2].1,
    });
    // A wrong `pipeline.event` stops every process that opens the loop's services.
    let event = scenarios.iter().find(|(p, _)| p.ends_with("event-variant.toml")).unwrap();
    for b in ["exo-plant", "exo-observer", "exo-controller", "exo-supervisor"] {
        cases.push(Case { binary: b, args: vec!["--scenario".into(), event.0.clone()], expect: event.1 });
    }
    let both = scenarios.iter().find(|(p, _)| p.ends_with("anthro-both.toml")).unwrap();
    cases.push(Case { binary: "exo-supervisor", args: vec!["--scenario".into(), both.0.clone()], expect: both.1 });
    cases.extend([
        case("exo-sim", &["run", "--controller", "pid"], "unknown controller `pid`"),
        case("exo-sim", &["run", "--patient", "1.5"], "--patient 1.5"),
        case("exo-sim", &["run", "--patient", "-0.1"], "--patient -0.1"),
        case("exo-sim", &["run", "--duration-s", "0"], "--duration-s 0"),
        case("exo-sim", &["run", "--duration-s", "abc"], "--duration-s"),
        case(
            "exo-sim",
            &["run", "--config", "/nonexistent/scenario.toml"],
            "cannot read scenario file /nonexistent/scenario.toml",
        ),
        case("exo-sim", &["run", "--trace", "/nonexistent-dir/t.csv"], "--trace /nonexistent-dir/t.csv"),
        case("exo-sim", &["run", "--metrics", "/tmp"], "is a directory"),
        case("exo-sim", &["matrix", "--out", &a_file], "--out"),
        case("exo-sim", &["matrix", "--out", "/tmp/x", "--duration-s", "-1"], "--duration-s -1"),
        case("exo-plant", &["--fifo", "120"], "--fifo"),
        case("exo-plant", &["--cpu", "64"], "--cpu 64"),
        case("exo-plant", &["--prefix", "a/b"], "--prefix"),
        case("exo-plant", &["--log", "loud"], "--log loud"),
        case("exo-plant", &["--summary", "/nonexistent-dir/s.json"], "--summary"),
        case("exo-plant", &["--duration-s", "-5"], "--duration-s -5"),
        case("exo-plant", &["--trace", "/nonexistent-dir/t.csv"], "--trace"),
        case("exo-observer", &["--fifo", "0"], "--fifo"),
        case("exo-observer", &["--cpu", "x"], "--cpu"),
        case("exo-controller", &["--controller", "pid"], "unknown controller `pid`"),
        case("exo-controller", &["--scenario", "/nonexistent.toml"], "cannot read scenario file"),
        case("exo-supervisor", &["--patient", "2"], "--patient 2"),
        case("exo-supervisor", &["--duration-s", "0"], "--duration-s 0"),
        case("exo-supervisor", &["--scenario", "/nonexistent.toml"], "cannot read scenario file"),
        case("exo-supervisor", &["--controller", "pid"], "unknown controller"),
        case("exo-supervisor", &["--out", &a_file], "--out"),
        case("exo-supervisor", &["--declaration", "/nonexistent.toml"], "cannot read"),
        case("exo-monitor", &["--prefix", "a/b", "--headless"], "--prefix"),
        case("exo-monitor", &["record", "--prefix", "x"], "--csv"),
        case("exo-monitor", &["report", "--out", "/tmp/x"], "--trace"),
        case("exo-monitor", &["report", "--trace", "/nonexistent.csv", "--out", "/tmp/x"], "/nonexistent.csv"),
    ]);
    assert!(cases.len() >= 30, "{} cases", cases.len());
    for (i, c) in cases.iter().enumerate() {
        let prefix = unique_prefix(&format!("bad{i}"));
        let mut args = c.args.clone();
        let stage = ["exo-plant", "exo-observer", "exo-controller", "exo-supervisor"].contains(&c.binary);
        if stage && !args.iter().any(|a| a == "--prefix") {
            args.extend(["--prefix".into(), prefix.clone()]);
        }
        if c.binary == "exo-supervisor" && !args.iter().any(|a| a == "--out") {
            args.extend(["--out".into(), dir.join(format!("run{i}")).display().to_string()]);
        }
        if c.binary == "exo-supervisor" && !args.iter().any(|a| a == "--declaration") {
            let decl =
                std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().join("services/pipeline.toml");
            args.extend(["--declaration".into(), decl.display().to_string()]);
        }
        if c.binary == "exo-sim" && args[0] == "run" && !args.iter().any(|a| a == "--trace") {
            args.extend(["--trace".into(), trace.clone()]);
        }
        let out = Command::new(bin(c.binary)).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "case {i} {} {args:?}: exit {:?}\n{err}", c.binary, out.status.code());
        assert!(err.contains(c.expect), "case {i} {} {args:?}: message lacks `{}`:\n{err}", c.binary, c.expect);
        assert_eq!(exo_shared::ipc::run_files(&prefix), Vec::<String>::new(), "case {i}: something started");
        assert!(!std::path::Path::new(&trace).exists(), "case {i}: a trace was written");
        assert!(!dir.join(format!("run{i}")).exists(), "case {i}: a run directory was written");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
