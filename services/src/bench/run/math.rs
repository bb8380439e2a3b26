//! The math step's time per law: criterion (`tests/benches/control_step.rs`, short
//! settings) when its executable was given and not `--quick`, else timed here in process.

use super::Bench;
use exo_shared::params::{ControllerKind, Scenario};
use serde_json::{Value, json};
use std::process::Command;
use std::time::Instant;

/// The laws timed.
const LAWS: [ControllerKind; 3] = [ControllerKind::Apc, ControllerKind::Lqr, ControllerKind::Aansmc];

impl Bench {
    /// The math step's time per law (see the module doc).
    pub fn math_step(&self) -> Value {
        if let (Some(exe), false) = (&self.opts.criterion_exe, self.opts.quick)
            && let Some(v) = self.criterion(exe)
        {
            return v;
        }
        in_process(if self.opts.quick { 2_000 } else { 20_000 })
    }

    /// The criterion run's medians, if it ran and reported every law (its log says why
    /// not).
    fn criterion(&self, exe: &std::path::Path) -> Option<Value> {
        let home = self.raw.join("criterion");
        let log = self.raw.join("criterion.log");
        let args: Vec<String> = ["--bench", "--warm-up-time", "1", "--measurement-time", "2", "--noplot"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let ran = std::fs::File::create(&log).ok().and_then(|f| {
            let e = f.try_clone().ok()?;
            Command::new(exe).args(&args).env("CRITERION_HOME", &home).stdout(f).stderr(e).status().ok()
        });
        if ran.is_some_and(|s| s.success()) {
            let mut per_law = serde_json::Map::new();
            for k in LAWS {
                let p = home.join("control_step").join(k.name()).join("new").join("estimates.json");
                let v: Option<Value> = std::fs::read_to_string(&p).ok().and_then(|t| serde_json::from_str(&t).ok());
                if let Some(v) = v {
                    let median = v["median"]["point_estimate"].as_f64();
                    per_law.insert(
                        k.name().into(),
                        json!({
                            "ns_per_step": median,
                            "mean_ns": v["mean"]["point_estimate"],
                            "ci95_ns": [v["median"]["confidence_interval"]["lower_bound"], v["median"]["confidence_interval"]["upper_bound"]],
                            "steps_per_s": median.map(|m| 1e9 / m),
                        }),
                    );
                }
            }
            if per_law.len() == LAWS.len() {
                let _ = std::fs::remove_dir_all(&home);
                return Some(
                    json!({ "source": "criterion (tests/benches/control_step.rs, warm-up 1 s, measurement 2 s, median)", "laws": per_law }),
                );
            }
        }
        eprintln!("bench: the criterion run failed (see {}); timing the step in process", log.display());
        None
    }
}

/// Each law's `ClosedLoop::step` timed here: the mean of `steps` steps after 1500 warm-up.
fn in_process(steps: u32) -> Value {
    let mut per_law = serde_json::Map::new();
    for k in LAWS {
        let mut s = Scenario::default();
        s.run.controller = k;
        s.run.patient = 0.7;
        let Ok(mut lp) = crate::sim::ClosedLoop::new(&s) else { continue };
        for _ in 0..1500 {
            let _ = lp.step();
        }
        let t = Instant::now();
        for _ in 0..steps {
            let _ = std::hint::black_box(lp.step());
        }
        let ns = t.elapsed().as_nanos() as f64 / steps as f64;
        per_law.insert(
            k.name().into(),
            json!({ "ns_per_step": ns, "mean_ns": ns, "ci95_ns": null, "steps_per_s": 1e9 / ns }),
        );
    }
    json!({ "source": format!("in process (ClosedLoop::step, mean of {steps} steps after 1500 warm-up)"), "laws": per_law })
}
