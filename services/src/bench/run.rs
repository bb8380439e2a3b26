//! Runs the plan: starts each configuration's processes (the real stage binaries, or the
//! bench node's roles), waits for the clocked one to finish its duration, stops the others
//! by pid, removes the run's iceoryx2 leftovers and collects every process's summary JSON.
//!
//! Every process runs in its own process group (a Ctrl-C at the terminal reaches only the
//! benchmark, which then stops what it started); the processes are
//! [`exo_shared::child::Child`]ren, stopped when dropped. The whole benchmark holds the
//! machine-wide lock of the multi-process tests ([`exo_shared::child::LOCK_PATH`]) so that
//! no test pipeline runs meanwhile.
//!
//! Its parts: this file (the options, the outcome, the stressor, one configuration's run),
//! [`start`] (which processes each kind of configuration starts, with which arguments),
//! [`finish`] (waiting for the clocked process, stopping the rest, reading the summaries),
//! [`math`] (the math step's time per law), [`machine`] (facts about the machine: CPU
//! load, the tools present).

mod finish;
mod machine;
mod math;
mod start;

pub use machine::machine;

use crate::bench::plan::{Config, What};
use crate::declaration::{Declaration, Role};
use exo_shared::child::{Child, Output};
use exo_shared::params::Scenario;
use machine::{busy_pct, cpu_times, monitor_has_headless, stress_ng_runs};
use serde_json::Value;
use std::collections::BTreeMap;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Which CPU stressor to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StressorChoice {
    /// stress-ng if it runs, else the built-in one.
    Auto,
    /// `stress-ng --cpu <nproc>` (fails if missing).
    StressNg,
    /// `exo-bench-node --role stress`: one busy thread per CPU.
    Builtin,
}

/// What the user asked for.
#[derive(Debug, Clone)]
pub struct Options {
    /// Shrink everything (≤ 1 minute).
    pub quick: bool,
    /// Output directory.
    pub out: PathBuf,
    /// Where the binaries are.
    pub bin_dir: PathBuf,
    /// The supervisor's declaration (the default placement).
    pub declaration: PathBuf,
    /// The stressor.
    pub stressor: StressorChoice,
    /// The criterion executable of `tests/benches/control_step.rs` (else the math step
    /// is timed in process).
    pub criterion_exe: Option<PathBuf>,
    /// Take the machine-wide lock ([`exo_shared::child::Lock::machine_unless_held`]:
    /// unless the caller holds it).
    pub take_lock: bool,
    /// Run only the configurations whose name contains this (development aid; the report
    /// then lacks the others).
    pub only: Option<String>,
}

/// One configuration's raw results.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The configuration.
    pub config: Config,
    /// Every process's summary JSON, by process name (`plant`, `observer`, …).
    pub summaries: BTreeMap<String, Value>,
    /// A failure (a process that did not finish or wrote no summary).
    pub error: Option<String>,
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// How busy each CPU was during the run, % (all processes and steal, from /proc/stat).
    pub cpu_busy_pct: Vec<f64>,
    /// How much of each vCPU's time the hypervisor stole during the run, %.
    pub cpu_steal_pct: Vec<f64>,
    /// The monitor attached, if any: `exo-monitor` or `bench-attach`.
    pub monitor: Option<String>,
    /// The stressor running, if any: `stress-ng` or `builtin`.
    pub stressor: Option<String>,
}

/// The result of one run: every summary read, or a failure with what was read.
type Run = Result<BTreeMap<String, Value>, (BTreeMap<String, Value>, String)>;

/// How long a process is given to exit on SIGTERM before SIGKILL.
const STOP_GRACE: Duration = Duration::from_secs(5);

/// Starts `program args` as `name` in a process group of its own, its output in `log`.
fn spawn(name: &str, program: &Path, args: &[String], log: &Path) -> Result<Child, String> {
    let mut cmd = Command::new(program);
    cmd.args(args).process_group(0);
    Child::spawn(name, &mut cmd, Output::Create(log)).map_err(|e| e.to_string())
}

/// The running benchmark.
#[derive(Debug)]
pub struct Bench {
    opts: Options,
    raw: PathBuf,
    scenario_path: PathBuf,
    /// The same scenario with `pipeline.event = "socket"`.
    socket_scenario_path: PathBuf,
    /// The configuration being run uses iceoryx2's socket events (its processes get
    /// [`Self::socket_scenario_path`]: the stages learn the variant from their scenario).
    socket_events: bool,
    counter: u32,
    monitor_kind: Option<String>,
    stressor: Option<Child>,
    stressor_kind: Option<String>,
}

impl Bench {
    /// Prepares the output directory (`raw/` for every process's summary and log) and the
    /// scenario every stage uses: the defaults with the declaration's budgets, as the
    /// supervisor writes it.
    pub fn new(opts: Options, decl: &Declaration) -> Result<Self, String> {
        let raw = opts.out.join("raw");
        std::fs::create_dir_all(&raw).map_err(|e| format!("{}: {e}", raw.display()))?;
        let mut s = Scenario::default();
        if let Some(b) = decl.get(Role::Observer).and_then(|d| d.budget_us) {
            s.pipeline.observer_budget_us = b;
        }
        if let Some(b) = decl.get(Role::Controller).and_then(|d| d.budget_us) {
            s.pipeline.controller_budget_us = b;
        }
        if let Some(b) = decl.get(Role::Plant).and_then(|d| d.budget_us) {
            s.pipeline.command_budget_us = b;
        }
        s.validate().map_err(|e| format!("scenario: {e}"))?;
        let scenario_path = raw.join("scenario.toml");
        std::fs::write(&scenario_path, s.to_toml_string()).map_err(|e| format!("{}: {e}", scenario_path.display()))?;
        s.pipeline.event = exo_shared::ipc::EventVariant::Socket;
        let socket_scenario_path = raw.join("scenario-socket.toml");
        std::fs::write(&socket_scenario_path, s.to_toml_string())
            .map_err(|e| format!("{}: {e}", socket_scenario_path.display()))?;
        let monitor_kind =
            Some(if monitor_has_headless(&opts.bin_dir) { "exo-monitor" } else { "bench-attach" }.into());
        Ok(Self {
            opts,
            raw,
            scenario_path,
            socket_scenario_path,
            socket_events: false,
            counter: 0,
            monitor_kind,
            stressor: None,
            stressor_kind: None,
        })
    }

    /// `exo-monitor` (headless) or `bench-attach` (the bench node's read-only attach).
    pub fn monitor_kind(&self) -> Option<&str> {
        self.monitor_kind.as_deref()
    }

    fn bin(&self, name: &str) -> PathBuf {
        self.opts.bin_dir.join(name)
    }

    fn prefix(&mut self) -> String {
        self.counter += 1;
        format!("b{}-{}", std::process::id(), self.counter)
    }

    /// Starts the CPU stressor (one worker per CPU); returns which one runs.
    pub fn start_stressor(&mut self) -> Result<String, String> {
        let n = exo_shared::rt::online_cpus().to_string();
        let use_ng = match self.opts.stressor {
            StressorChoice::StressNg => true,
            StressorChoice::Builtin => false,
            StressorChoice::Auto => stress_ng_runs(),
        };
        let log = self.raw.join("stressor.log");
        let p = if use_ng {
            let args: Vec<String> = ["--cpu", &n, "--cpu-method", "matrixprod", "--timeout", "3600"]
                .iter()
                .map(|s| s.to_string())
                .collect();
            spawn("stress-ng", Path::new("stress-ng"), &args, &log)?
        } else {
            let args: Vec<String> =
                ["--role", "stress", "--prefix", "stress", "--threads", &n].iter().map(|s| s.to_string()).collect();
            spawn("stress", &self.bin("exo-bench-node"), &args, &log)?
        };
        self.stressor = Some(p);
        // Let the workers start and the load spread over the CPUs.
        std::thread::sleep(Duration::from_millis(500));
        let kind = if use_ng {
            format!("stress-ng --cpu {n} --cpu-method matrixprod")
        } else {
            format!("builtin ({n} busy threads)")
        };
        self.stressor_kind = Some(kind.clone());
        Ok(kind)
    }

    /// Stops the stressor: stress-ng stops its workers on SIGTERM; after the grace, the
    /// SIGKILL goes to its whole process group, workers included.
    pub fn stop_stressor(&mut self) {
        if let Some(mut p) = self.stressor.take() {
            p.stop_group(STOP_GRACE);
        }
        self.stressor_kind = None;
    }

    /// Runs one configuration.
    pub fn run(&mut self, c: &Config) -> Outcome {
        let dir = self.raw.join(&c.name);
        let _ = std::fs::create_dir_all(&dir);
        let t0 = Instant::now();
        let cpu0 = cpu_times();
        let mut monitor = None;
        self.socket_events = matches!(c.what, What::Pipeline { iceoryx2: true, futex: false, .. });
        let result = match c.what {
            What::Pipeline { node: false, monitor: m, .. } => {
                if m {
                    monitor = self.monitor_kind.clone();
                }
                self.iox_pipeline(c, &dir, m)
            }
            What::Pipeline { node: true, iceoryx2, .. } => self.node_pipeline(c, &dir, iceoryx2),
            What::Chain => self.chain(c, &dir, "iox"),
            What::FutexChain => self.chain(c, &dir, "futex"),
            What::Timer => self.single(c, &dir, "timer", &c.placement.plant),
            What::Compute => self.single(c, &dir, "compute", &c.placement.plant),
        };
        self.socket_events = false;
        let (cpu_busy_pct, cpu_steal_pct) = busy_pct(&cpu0, &cpu_times());
        let (summaries, error) = match result {
            Ok(s) => (s, None),
            Err((s, e)) => (s, Some(e)),
        };
        Outcome {
            config: c.clone(),
            summaries,
            error,
            wall_s: t0.elapsed().as_secs_f64(),
            cpu_busy_pct,
            cpu_steal_pct,
            monitor,
            stressor: if c.stress { self.stressor_kind.clone() } else { None },
        }
    }
}
