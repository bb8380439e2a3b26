//! Which processes each kind of configuration starts, in which order, with which
//! arguments: the real stage binaries, the bench node's pipeline over either transport, the
//! bare chain (floor b), a single clocked role (floors a and c), and the lock-step run.

use super::{Bench, Run, spawn};
use crate::bench::plan::{Config, Durations, Placement, What, rt_args};
use exo_shared::child::Child;
use exo_shared::rt::RtConfig;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

impl Bench {
    fn stage_args(&self, prefix: &str, dir: &Path, name: &str, rt: &RtConfig) -> Vec<String> {
        let scenario = if self.socket_events { &self.socket_scenario_path } else { &self.scenario_path };
        let mut a: Vec<String> = vec![
            "--scenario".into(),
            scenario.display().to_string(),
            "--prefix".into(),
            prefix.into(),
            "--summary".into(),
            dir.join(format!("{name}.json")).display().to_string(),
        ];
        a.extend(rt_args(rt));
        a
    }

    fn node_args(&self, role: &str, prefix: &str, dir: &Path, name: &str, rt: &RtConfig) -> Vec<String> {
        let mut a = vec!["--role".to_owned(), role.to_owned()];
        a.extend(self.stage_args(prefix, dir, name, rt));
        a
    }

    /// `exo-observer`, `exo-controller`, then `exo-plant` for the duration (and the
    /// monitor, before the plant, when attached).
    pub(super) fn iox_pipeline(&mut self, c: &Config, dir: &Path, monitor: bool) -> Run {
        let prefix = self.prefix();
        let p = &c.placement;
        let mut procs = Vec::new();
        let start = |procs: &mut Vec<Child>, name: &str, bin: PathBuf, args: Vec<String>| -> Result<(), String> {
            procs.push(spawn(name, &bin, &args, &dir.join(format!("{name}.log")))?);
            Ok(())
        };
        let result = (|| {
            for (name, binary, rt) in
                [("observer", "exo-observer", &p.observer), ("controller", "exo-controller", &p.controller)]
            {
                let mut a = self.stage_args(&prefix, dir, name, rt);
                a.extend(["--log".into(), "warn".into()]);
                start(&mut procs, name, self.bin(binary), a)?;
            }
            let exo_monitor = self.monitor_kind.as_deref() == Some("exo-monitor");
            let mon_args = |name: &str| {
                let mut a = vec!["--prefix".to_owned(), prefix.clone()];
                if let Some(cpu) = p.monitor_cpu {
                    a.extend(["--cpu".into(), cpu.to_string()]);
                }
                a.extend(["--summary".into(), dir.join(format!("{name}.json")).display().to_string()]);
                a
            };
            if monitor && exo_monitor {
                let mut a = vec!["--headless".to_owned()];
                a.extend(mon_args("monitor"));
                start(&mut procs, "monitor", self.bin("exo-monitor"), a)?;
            }
            let mut a = self.stage_args(&prefix, dir, "plant", &p.plant);
            a.extend(["--log".into(), "warn".into(), "--duration-s".into(), c.duration_s.to_string()]);
            start(&mut procs, "plant", self.bin("exo-plant"), a)?;
            if monitor && !exo_monitor {
                // The services exist once the stages have opened them.
                std::thread::sleep(Duration::from_millis(200));
                let mut a = vec!["--role".to_owned(), "attach".into()];
                a.extend(mon_args("monitor"));
                start(&mut procs, "monitor", self.bin("exo-bench-node"), a)?;
            }
            Ok(())
        })();
        let r = self.finish(result, procs, "plant", c.duration_s, dir);
        let _ = exo_shared::ipc::remove_run_leftovers(&prefix);
        r
    }

    /// The bench node's observer, controller and plant over either transport.
    pub(super) fn node_pipeline(&mut self, c: &Config, dir: &Path, iceoryx2: bool) -> Run {
        let prefix = self.prefix();
        let p = &c.placement;
        let transport = if iceoryx2 { "iox" } else { "uds" };
        let wait = c.what.wait().name();
        let mut procs = Vec::new();
        let node = self.bin("exo-bench-node");
        let result = (|| {
            for (name, rt) in [("observer", &p.observer), ("controller", &p.controller)] {
                let mut a = self.node_args(name, &prefix, dir, name, rt);
                a.extend(["--transport".into(), transport.into(), "--wait".into(), wait.into()]);
                procs.push(spawn(name, &node, &a, &dir.join(format!("{name}.log")))?);
            }
            let mut a = self.node_args("plant", &prefix, dir, "plant", &p.plant);
            a.extend(["--transport".into(), transport.into(), "--duration-s".into(), c.duration_s.to_string()]);
            procs.push(spawn("plant", &node, &a, &dir.join("plant.log"))?);
            Ok(())
        })();
        let r = self.finish(result, procs, "plant", c.duration_s, dir);
        if iceoryx2 {
            let _ = exo_shared::ipc::remove_run_leftovers(&prefix);
        }
        r
    }

    /// Floors (b) (`transport` `iox`) and (d) (`futex`): the two hops (at the observer's
    /// and controller's settings), then the head (at the plant's).
    pub(super) fn chain(&mut self, c: &Config, dir: &Path, transport: &str) -> Run {
        let prefix = self.prefix();
        let p = &c.placement;
        let mut procs = Vec::new();
        let node = self.bin("exo-bench-node");
        let result = (|| {
            for (name, rt) in [("chain-hop1", &p.observer), ("chain-hop2", &p.controller)] {
                let mut a = self.node_args(name, &prefix, dir, name, rt);
                a.extend(["--transport".into(), transport.into()]);
                procs.push(spawn(name, &node, &a, &dir.join(format!("{name}.log")))?);
            }
            let mut a = self.node_args("chain-head", &prefix, dir, "chain-head", &p.plant);
            a.extend(["--transport".into(), transport.into(), "--duration-s".into(), c.duration_s.to_string()]);
            procs.push(spawn("chain-head", &node, &a, &dir.join("chain-head.log"))?);
            Ok(())
        })();
        let r = self.finish(result, procs, "chain-head", c.duration_s, dir);
        let _ = exo_shared::ipc::remove_run_leftovers(&prefix);
        r
    }

    /// A single clocked bench-node role at the plant's settings.
    pub(super) fn single(&mut self, c: &Config, dir: &Path, role: &str, rt: &RtConfig) -> Run {
        let prefix = self.prefix();
        let mut a = self.node_args(role, &prefix, dir, role, rt);
        a.extend(["--duration-s".into(), c.duration_s.to_string()]);
        match spawn(role, &self.bin("exo-bench-node"), &a, &dir.join(format!("{role}.log"))) {
            Ok(p) => self.finish(Ok(()), vec![p], role, c.duration_s, dir),
            Err(e) => Err((BTreeMap::new(), e)),
        }
    }

    /// One lock-step run of the real pipeline at the default placement: the plant's
    /// steps/s.
    pub fn lockstep(&mut self, default: &Placement, d: &Durations) -> Value {
        let c = Config {
            name: "lockstep".into(),
            what: What::Pipeline { iceoryx2: true, futex: true, node: false, busy_poll: false, monitor: false },
            placement: default.clone(),
            fifo: true,
            dma: true,
            stress: false,
            duration_s: d.lockstep_sim_s,
            key: false,
            factorial: false,
            same_as: None,
        };
        let dir = self.raw.join("lockstep");
        let _ = std::fs::create_dir_all(&dir);
        let prefix = self.prefix();
        let mut procs = Vec::new();
        let result = (|| {
            for (name, binary, rt) in [
                ("observer", "exo-observer", &default.observer),
                ("controller", "exo-controller", &default.controller),
                ("plant", "exo-plant", &default.plant),
            ] {
                let mut a = self.stage_args(&prefix, &dir, name, rt);
                a.extend(["--log".into(), "warn".into()]);
                if name == "plant" {
                    a.extend(["--lockstep".into(), "--duration-s".into(), c.duration_s.to_string()]);
                }
                procs.push(spawn(name, &self.bin(binary), &a, &dir.join(format!("{name}.log")))?);
            }
            Ok(())
        })();
        let r = self.finish(result, procs, "plant", 5.0, &dir);
        let _ = exo_shared::ipc::remove_run_leftovers(&prefix);
        match r {
            Ok(s) => {
                let p = &s["plant"];
                json!({
                    "steps_per_s": p["steps_per_s"],
                    "cycles": p["cycles"],
                    "wall_time_s": p["wall_time_s"],
                    "sense_to_actuate_ns": p["sense_to_actuate_ns"],
                    "placement": "default",
                    "error": null,
                })
            }
            Err((_, e)) => {
                json!({ "steps_per_s": null, "cycles": null, "wall_time_s": null, "sense_to_actuate_ns": null, "placement": "default", "error": e })
            }
        }
    }
}
