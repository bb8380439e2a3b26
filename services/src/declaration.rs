//! The process set of a pipeline, as data (`services/pipeline.toml`): which binaries,
//! where and at which priority they run, their budgets and restart policies, and the
//! edges between them. Parsed with unknown keys refused and checked before anything
//! starts.

use exo_shared::rt::RtConfig;
use exo_shared::services::LOOP_ORDER;
use serde::Deserialize;
use std::path::Path;

/// What a process is in the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// The HTMO.
    Observer,
    /// Target trajectory and tracking law.
    Controller,
    /// The simulation and clock.
    Plant,
    /// The live monitor (optional, foreground).
    Monitor,
    /// The export-only tunnel to other hosts (optional, with `--remote`).
    Tunnel,
}

impl Role {
    /// From the declared name.
    pub fn from_name(n: &str) -> Option<Self> {
        match n {
            "observer" => Some(Self::Observer),
            "controller" => Some(Self::Controller),
            "plant" => Some(Self::Plant),
            "monitor" => Some(Self::Monitor),
            "tunnel" => Some(Self::Tunnel),
            _ => None,
        }
    }

    /// The declared name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Observer => "observer",
            Self::Controller => "controller",
            Self::Plant => "plant",
            Self::Monitor => "monitor",
            Self::Tunnel => "tunnel",
        }
    }
}

/// What to do when a process dies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    /// Never restart (its death ends the run).
    Never,
    /// Restart when it exits with a failure or is killed.
    OnFailure,
    /// Restart whenever it exits before the run ends.
    Always,
}

/// Supervisor settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupervisorSettings {
    /// Readiness timeout per process, s.
    pub ready_timeout_s: f64,
    /// Grace after SIGTERM before SIGKILL, s.
    pub stop_timeout_s: f64,
    /// On stop: wait for the plant to be in safe mode after the controller is gone, s.
    pub safe_wait_s: f64,
    /// A running stage without a heartbeat this long is reported stalled, s.
    pub stall_timeout_s: f64,
}

/// One declared process.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessDecl {
    /// Role name: observer, controller, plant, monitor.
    pub name: String,
    /// Binary name in the build directory.
    pub binary: String,
    /// Processes that must be ready first.
    pub needs: Vec<String>,
    /// CPU to pin to.
    #[serde(default)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority.
    #[serde(default)]
    pub fifo_priority: Option<i32>,
    /// mlockall.
    pub mlockall: bool,
    /// Hold /dev/cpu_dma_latency at 0.
    pub dma_latency: bool,
    /// Own compute budget (observer, controller) or command budget (plant), µs.
    #[serde(default)]
    pub budget_us: Option<f64>,
    /// Restart policy.
    pub restart: Restart,
    /// Restarts allowed within the window.
    pub max_restarts: u32,
    /// The restart window, s.
    pub restart_window_s: f64,
    /// First restart delay, s.
    pub backoff_initial_s: f64,
    /// Longest restart delay, s.
    pub backoff_max_s: f64,
    /// Extra arguments.
    #[serde(default)]
    pub args: Vec<String>,
}

impl ProcessDecl {
    /// The role this process plays.
    pub fn role(&self) -> Role {
        Role::from_name(&self.name).expect("validated")
    }

    /// Its real-time settings.
    pub fn rt(&self) -> RtConfig {
        RtConfig {
            cpu: self.cpu,
            fifo_priority: self.fifo_priority,
            mlockall: self.mlockall,
            dma_latency_zero: self.dma_latency,
        }
    }

    /// The command-line flags of its real-time settings.
    pub fn rt_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(c) = self.cpu {
            a.extend(["--cpu".to_owned(), c.to_string()]);
        }
        if let Some(p) = self.fifo_priority {
            a.extend(["--fifo".to_owned(), p.to_string()]);
        }
        if self.mlockall {
            a.push("--mlockall".to_owned());
        }
        if self.dma_latency {
            a.push("--dma-latency".to_owned());
        }
        a
    }
}

/// One declared edge.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeDecl {
    /// Service name under the prefix.
    pub service: String,
    /// Producer (`*` = every process).
    pub from: String,
    /// Consumers.
    pub to: Vec<String>,
}

/// The whole declaration.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Declaration {
    /// Supervisor settings.
    pub supervisor: SupervisorSettings,
    /// The processes.
    pub process: Vec<ProcessDecl>,
    /// The edges.
    #[serde(default)]
    pub edge: Vec<EdgeDecl>,
}

/// A declaration that could not be used (exit code 2).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{origin}: {message}")]
pub struct DeclarationError {
    /// The file.
    pub origin: String,
    /// What is wrong (names the key).
    pub message: String,
}

impl Declaration {
    /// Reads and checks a declaration file.
    pub fn from_file(path: &Path) -> Result<Self, DeclarationError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| DeclarationError { origin: origin.clone(), message: format!("cannot read: {e}") })?;
        Self::from_toml_str(&text, &origin)
    }

    /// Parses and checks a declaration.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, DeclarationError> {
        let fail = |message: String| DeclarationError { origin: origin.to_owned(), message };
        let d: Declaration = toml::from_str(text).map_err(|e| fail(e.to_string()))?;
        d.check().map_err(fail)?;
        Ok(d)
    }

    fn check(&self) -> Result<(), String> {
        let s = &self.supervisor;
        for (key, v, lo, hi) in [
            ("supervisor.ready_timeout_s", s.ready_timeout_s, 0.1, 3600.0),
            ("supervisor.stop_timeout_s", s.stop_timeout_s, 0.1, 600.0),
            ("supervisor.safe_wait_s", s.safe_wait_s, 0.0, 60.0),
            ("supervisor.stall_timeout_s", s.stall_timeout_s, 0.2, 600.0),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(format!("`{key}` = {v}: must be between {lo} and {hi}"));
            }
        }
        let mut seen = std::collections::HashSet::new();
        for (i, p) in self.process.iter().enumerate() {
            let at = |key: &str| format!("process[{i}] ({}).{key}", p.name);
            let role = Role::from_name(&p.name).ok_or_else(|| {
                format!(
                    "`{}` = \"{}\": must be one of observer, controller, plant, monitor, tunnel",
                    at("name"),
                    p.name
                )
            })?;
            if !seen.insert(role) {
                return Err(format!("`{}`: process `{}` declared twice", at("name"), p.name));
            }
            if p.binary.is_empty() || p.binary.contains('/') {
                return Err(format!("`{}` = \"{}\": a binary name in the build directory", at("binary"), p.binary));
            }
            if let Some(c) = p.cpu
                && c > 1023
            {
                return Err(format!("`{}` = {c}: not a CPU number", at("cpu")));
            }
            if let Some(f) = p.fifo_priority
                && !(1..=99).contains(&f)
            {
                return Err(format!(
                    "`{}` = {f}: must be between 1 and 99 (omit the key for SCHED_OTHER)",
                    at("fifo_priority")
                ));
            }
            if let Some(b) = p.budget_us
                && !(b.is_finite() && b > 0.0)
            {
                return Err(format!("`{}` = {b}: must be > 0", at("budget_us")));
            }
            if p.budget_us.is_some() && matches!(role, Role::Monitor | Role::Tunnel) {
                return Err(format!("`{}`: the {} has no budget", at("budget_us"), p.name));
            }
            for (key, v) in [
                ("restart_window_s", p.restart_window_s),
                ("backoff_initial_s", p.backoff_initial_s),
                ("backoff_max_s", p.backoff_max_s),
            ] {
                if !(v.is_finite() && v > 0.0 && v <= 3600.0) {
                    return Err(format!("`{}` = {v}: must be > 0 and ≤ 3600", at(key)));
                }
            }
            if p.backoff_max_s < p.backoff_initial_s {
                return Err(format!("`{}` = {}: must be ≥ backoff_initial_s", at("backoff_max_s"), p.backoff_max_s));
            }
            if role == Role::Plant && p.restart != Restart::Never {
                return Err(format!(
                    "`{}`: the plant is the clock and cannot be restarted: use \"never\"",
                    at("restart")
                ));
            }
        }
        for r in [Role::Observer, Role::Controller, Role::Plant] {
            if !seen.contains(&r) {
                return Err(format!(
                    "`process`: no process named `{}` (observer, controller and plant are required)",
                    r.name()
                ));
            }
        }
        let names: Vec<&str> = self.process.iter().map(|p| p.name.as_str()).collect();
        for (i, p) in self.process.iter().enumerate() {
            for n in &p.needs {
                if !names.contains(&n.as_str()) {
                    return Err(format!("`process[{i}] ({}).needs`: unknown process `{n}`", p.name));
                }
            }
        }
        self.start_order().map(|_| ())?;
        let services: Vec<&str> = LOOP_ORDER.iter().map(|s| s.name).collect();
        for (i, e) in self.edge.iter().enumerate() {
            if !services.contains(&e.service.as_str()) {
                return Err(format!(
                    "`edge[{i}].service` = \"{}\": not a service of the pipeline ({services:?})",
                    e.service
                ));
            }
            if e.from != "*" && !names.contains(&e.from.as_str()) {
                return Err(format!("`edge[{i}].from` = \"{}\": unknown process", e.from));
            }
            for t in &e.to {
                if !names.contains(&t.as_str()) {
                    return Err(format!("`edge[{i}].to`: unknown process `{t}`"));
                }
            }
        }
        Ok(())
    }

    /// The processes in start order: each after everything it needs (declaration order
    /// among equals). A cycle is an error.
    pub fn start_order(&self) -> Result<Vec<&ProcessDecl>, String> {
        let mut order: Vec<&ProcessDecl> = Vec::new();
        let mut left: Vec<&ProcessDecl> = self.process.iter().collect();
        while !left.is_empty() {
            let pos = left.iter().position(|p| p.needs.iter().all(|n| order.iter().any(|o| &o.name == n)));
            match pos {
                Some(i) => order.push(left.remove(i)),
                None => {
                    let stuck: Vec<&str> = left.iter().map(|p| p.name.as_str()).collect();
                    return Err(format!("`process.needs` form a cycle among {stuck:?}"));
                }
            }
        }
        Ok(order)
    }

    /// The declared process of a role.
    pub fn get(&self, role: Role) -> Option<&ProcessDecl> {
        self.process.iter().find(|p| p.role() == role)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> String {
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("pipeline.toml")).unwrap()
    }

    #[test]
    fn the_shipped_declaration_is_valid_and_starts_the_plant_after_its_peers() {
        let d = Declaration::from_toml_str(&shipped(), "pipeline.toml").unwrap();
        let order: Vec<&str> = d.start_order().unwrap().iter().map(|p| p.name.as_str()).collect();
        // The tunnel (only with --remote) is started first by the supervisor itself.
        assert_eq!(order, ["observer", "controller", "plant", "monitor", "tunnel"]);
        let t = d.get(Role::Tunnel).unwrap();
        assert_eq!((t.cpu, t.fifo_priority, t.restart), (Some(0), None, Restart::OnFailure));
        assert_eq!(
            d.get(Role::Plant).unwrap().rt_args(),
            ["--cpu", "1", "--fifo", "80", "--mlockall", "--dma-latency"]
        );
    }

    #[test]
    fn bad_declarations_name_the_key() {
        let cases = [
            (shipped().replace("ready_timeout_s = 20.0", "ready_timeout_s = 20.0\nreadiness = 3"), "readiness"),
            (shipped().replace("fifo_priority = 85", "fifo_priority = 120"), "fifo_priority"),
            (shipped().replace("name = \"monitor\"", "name = \"viewer\""), "name"),
            (shipped().replace("needs = [\"observer\", \"controller\"]", "needs = [\"observer\", \"kontroller\"]"), "needs"),
            (shipped().replace("restart = \"never\"\nmax_restarts = 0\nrestart_window_s = 60.0\nbackoff_initial_s = 0.1\nbackoff_max_s = 2.0\nargs = []\n\n[[process]]\nname = \"monitor\"", "restart = \"always\"\nmax_restarts = 0\nrestart_window_s = 60.0\nbackoff_initial_s = 0.1\nbackoff_max_s = 2.0\nargs = []\n\n[[process]]\nname = \"monitor\""), "restart"),
            (shipped().replace("service = \"truth\"", "service = \"truthiness\""), "edge[3].service"),
            (shipped().replace("binary = \"exo-tunnel\"", "binary = \"exo-tunnel\"\nbudget_us = 10.0"), "tunnel).budget_us"),
            (shipped().replacen("needs = []", "needs = [\"plant\"]", 1), "cycle"),
        ];
        for (text, key) in cases {
            assert_ne!(text, shipped(), "case for {key} did not change the file");
            let err = Declaration::from_toml_str(&text, "t").unwrap_err();
            assert!(err.message.contains(key), "{key}: {err}");
        }
    }
}
