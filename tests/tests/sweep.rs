//! `exo-sim sweep` and `exo-sim matrix --controllers`, through the built binary: bad
//! keys, values and flags are refused with exit code 2 naming them, before anything is
//! run or written; a tiny real sweep writes its files, records every run's varied values,
//! and a run of it reproduces `exo-sim run` with the same value in a scenario file bit
//! for bit.

use exo_shared::metrics::MetricsFile;
use exo_tests::bin;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh, empty scratch directory for one test (removed on drop).
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("exo-aan-sweep-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn exo_sim(args: &[&str]) -> Output {
    Command::new(bin("exo-sim")).args(args).output().unwrap()
}

/// `exo-sim` with the whitespace-separated `words`, then `tail` (paths) as they are.
fn exo_sim_words(words: &str, tail: &[&str]) -> Output {
    Command::new(bin("exo-sim")).args(words.split_whitespace()).args(tail).output().unwrap()
}

/// A refused sweep: its `--vary` arguments, the flags replacing the defaults, and the
/// fragments its message must contain.
struct Case(Vec<String>, Vec<(&'static str, &'static str)>, Vec<&'static str>);

fn read_metrics(path: &Path) -> MetricsFile {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn bad_sweeps_exit_2_naming_the_key_or_flag_and_run_nothing() {
    let scratch = Scratch::new("bad");
    let out = scratch.0.join("out");
    let out_s = out.display().to_string();
    let a_file = scratch.0.join("a-file");
    std::fs::write(&a_file, "").unwrap();
    let mass = |v: &str| format!("plant.exo_mass_scale={v}");
    let cases: Vec<Case> = vec![
        Case(vec!["plant.exo_mass=[1.0]".into()], vec![], vec!["--vary plant.exo_mass", "unknown scenario key"]),
        Case(vec!["plnt.exo_mass_scale=[1.0]".into()], vec![], vec!["plnt.exo_mass_scale", "no table `plnt`"]),
        Case(vec![mass("[1.0, \"heavy\"]")], vec![], vec!["plant.exo_mass_scale=heavy", "invalid type"]),
        Case(vec!["sensor.velocity=[\"exact\", \"guess\"]".into()], vec![], vec!["sensor.velocity=guess"]),
        Case(vec!["observer.ell_1_s=[50, 100]".into()], vec![], vec!["observer.ell_1_s=50", "array of arrays"]),
        Case(vec![mass("[1.0, -0.5]")], vec![], vec!["plant.exo_mass_scale=-0.5", "must be a finite number > 0"]),
        Case(
            vec!["sensor.angle_noise_std_rad=[0, -1e-4]".into()],
            vec![],
            vec!["sensor.angle_noise_std_rad=-1e-4", "scenario key `sensor.angle_noise_std_rad`"],
        ),
        Case(vec![mass("[]")], vec![], vec!["plant.exo_mass_scale=[]", "empty"]),
        Case(vec![mass("0.8")], vec![], vec!["plant.exo_mass_scale=0.8", "must be a TOML array"]),
        Case(vec![mass("[0.8, 1.0")], vec![], vec!["plant.exo_mass_scale=[0.8, 1.0", "must be a TOML array"]),
        Case(vec!["plant.exo_mass_scale".into()], vec![], vec!["--vary plant.exo_mass_scale", "missing `=`"]),
        Case(vec!["run.patient=[0.5]".into()], vec![], vec!["run.patient", "--patients"]),
        Case(vec![mass("[1.0]"), mass("[1.1]")], vec![], vec!["plant.exo_mass_scale", "twice"]),
        Case(
            vec![mass("[1.0]")],
            vec![("--controllers", "apc,pid")],
            vec!["--controllers", "unknown controller `pid`"],
        ),
        Case(vec![mass("[1.0]")], vec![("--patients", "0,1.5")], vec!["--patients 1.5"]),
        Case(vec![mass("[1.0]")], vec![("--patients", "-0.1")], vec!["--patients -0.1"]),
        Case(vec![mass("[1.0]")], vec![("--patients", "half")], vec!["--patients half"]),
        Case(vec![mass("[1.0]")], vec![("--duration-s", "0")], vec!["--duration-s 0"]),
        Case(vec![mass("[1.0]")], vec![("--jobs", "0")], vec!["--jobs 0"]),
        Case(vec![mass("[1.0]")], vec![("--config", "/nonexistent/s.toml")], vec!["/nonexistent/s.toml"]),
    ];
    for (i, Case(vary, flags, expect)) in cases.iter().enumerate() {
        let mut args: Vec<String> = vec!["sweep".into()];
        for (flag, default) in [("--controllers", "apc,lqr"), ("--patients", "0.5"), ("--duration-s", "1.2")] {
            let given = flags.iter().find(|(f, _)| *f == flag).map_or(default, |(_, v)| *v);
            args.extend([flag.to_owned(), given.to_owned()]);
        }
        for (flag, v) in flags.iter().filter(|(f, _)| !["--controllers", "--patients", "--duration-s"].contains(f)) {
            args.extend([flag.to_string(), v.to_string()]);
        }
        for v in vary {
            args.extend(["--vary".to_owned(), v.clone()]);
        }
        args.extend(["--out".to_owned(), out_s.clone()]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = exo_sim(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "case {i} {args:?}: exit {:?}\n{err}", o.status.code());
        for e in expect {
            assert!(err.contains(e), "case {i} {args:?}: message lacks `{e}`:\n{err}");
        }
        assert!(!err.contains("exo err RMS"), "case {i}: a run was made:\n{err}");
        assert!(!out.exists(), "case {i}: {} was created", out.display());
    }
    // --out that is a file, and matrix's --controllers.
    let o = exo_sim_words(
        "sweep --controllers apc --patients 0.5 --vary plant.exo_mass_scale=[1.0] --out",
        &[&a_file.display().to_string()],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--out"));
    let o = exo_sim(&["matrix", "--controllers", "apc,pid", "--out", &out_s]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown controller `pid`"));
    assert!(!out.exists());
}

#[test]
fn a_tiny_sweep_writes_its_files_and_a_run_of_it_reproduces_exo_sim_run() {
    let scratch = Scratch::new("tiny");
    let out = scratch.0.join("out");
    let o = exo_sim_words(
        "sweep --controllers apc,lqr --patients 0.5 --duration-s 1.2 --vary plant.exo_mass_scale=[0.9,1.1] --jobs 2 --out",
        &[&out.display().to_string()],
    );
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "exit {:?}\n{stdout}\n{stderr}", o.status.code());
    assert_eq!(stderr.lines().filter(|l| l.contains("exo err RMS")).count(), 4, "one progress line per run:\n{stderr}");
    assert!(stdout.contains("4 runs in ") && stdout.contains("over one thread"), "{stdout}");

    for name in ["exo_err_rms", "int_torque_err_rms", "tau_con_peak", "tau_con_step_rms"] {
        let png = std::fs::read(out.join(format!("{name}.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{name}.png");
    }
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert_eq!(table.lines().filter(|l| l.starts_with("| apc ") || l.starts_with("| lqr ")).count(), 4, "{table}");
    assert!(table.contains("`plant.exo_mass_scale`") && table.contains("| 0.9 |"), "{table}");
    let base = std::fs::read_to_string(out.join("scenario.toml")).unwrap();
    assert_eq!(
        exo_shared::params::Scenario::from_toml_str(&base, "scenario.toml").unwrap(),
        exo_shared::params::Scenario::default()
    );

    // Runs in order: controllers innermost, the varied values recorded.
    let file = read_metrics(&out.join("metrics.json"));
    assert_eq!(file.runs.len(), 4);
    let got: Vec<(String, f64, serde_json::Value)> = file
        .runs
        .iter()
        .map(|r| (r.controller.to_string(), r.patient, r.varied["plant.exo_mass_scale"].clone()))
        .collect();
    let expect: Vec<(String, f64, serde_json::Value)> = [("apc", 0.9), ("lqr", 0.9), ("apc", 1.1), ("lqr", 1.1)]
        .iter()
        .map(|(c, v)| (c.to_string(), 0.5, serde_json::json!(v)))
        .collect();
    assert_eq!(got, expect);
    assert!(file.runs.iter().all(|r| r.varied.len() == 1 && r.duration_s == 1.2 && r.metrics.exo_err_rms.is_some()));
    // The mass changes the runs (the varied value reached the plant).
    assert_ne!(file.runs[1].metrics, file.runs[3].metrics);

    // The same setting in a scenario file, through `exo-sim run`: the same metrics, bit
    // for bit.
    let config = scratch.0.join("heavy.toml");
    std::fs::write(&config, "[plant]\nexo_mass_scale = 1.1\n").unwrap();
    let single = scratch.0.join("run.json");
    let o = exo_sim_words(
        "run --controller lqr --patient 0.5 --duration-s 1.2 --config",
        &[&config.display().to_string(), "--metrics", &single.display().to_string()],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run = read_metrics(&single);
    assert_eq!(run.runs.len(), 1);
    assert!(run.runs[0].varied.is_empty());
    assert_eq!(run.runs[0].metrics, file.runs[3].metrics);
    assert_eq!((run.runs[0].controller, run.runs[0].patient), (file.runs[3].controller, file.runs[3].patient));
}

#[test]
fn matrix_controllers_chooses_the_laws_of_the_matrix() {
    let scratch = Scratch::new("matrix");
    let out = scratch.0.join("out");
    let o =
        exo_sim(&["matrix", "--controllers", "lqr,apc", "--duration-s", "1.2", "--out", &out.display().to_string()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let file = read_metrics(&out.join("metrics.json"));
    let runs: Vec<(String, f64)> = file.runs.iter().map(|r| (r.controller.to_string(), r.patient)).collect();
    let expect: Vec<(String, f64)> =
        ["lqr", "apc"].iter().flat_map(|c| [0.35, 0.70, 1.00].map(|p| (c.to_string(), p))).collect();
    assert_eq!(runs, expect);
    assert!(file.runs.iter().all(|r| r.varied.is_empty()));
}
