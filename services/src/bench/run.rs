//! Runs the plan: starts each configuration's processes (the real stage binaries, or the
//! bench node's roles), waits for the clocked one to finish its duration, stops the others
//! by pid, removes the run's iceoryx2 leftovers and collects every process's summary JSON.
//!
//! Every process runs in its own process group (a Ctrl-C at the terminal reaches only the
//! benchmark, which then stops what it started). The whole benchmark holds the machine-wide
//! lock of the multi-process tests ([`LOCK_PATH`]) so that no test pipeline runs meanwhile.

use crate::bench::plan::{Config, Durations, Placement, What, rt_args};
use crate::declaration::Declaration;
use exo_shared::params::{ControllerKind, Scenario};
use exo_shared::shutdown;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The machine-wide lock of the multi-process tests (`exo_tests::serial`).
pub const LOCK_PATH: &str = "/tmp/exo-aan-multiprocess-tests.lock";

/// Set (to `1`) by a caller that already holds [`LOCK_PATH`] — the smoke test — so that
/// the benchmark does not wait for a lock its own parent holds.
pub const LOCK_HELD_ENV: &str = "EXO_BENCH_LOCK_HELD";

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
    /// Take [`LOCK_PATH`] (unless [`LOCK_HELD_ENV`] says the caller holds it).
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

/// A child process of the benchmark, stopped (SIGTERM, then SIGKILL) when dropped.
#[derive(Debug)]
struct Proc {
    name: String,
    child: Child,
    status: Option<ExitStatus>,
}

impl Proc {
    fn spawn(name: &str, program: &Path, args: &[String], log: &Path) -> Result<Self, String> {
        let out = std::fs::File::create(log).map_err(|e| format!("{}: {e}", log.display()))?;
        let err = out.try_clone().map_err(|e| e.to_string())?;
        let child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .process_group(0)
            .spawn()
            .map_err(|e| format!("starting {name} ({}): {e}", program.display()))?;
        Ok(Self { name: name.to_owned(), child, status: None })
    }

    fn signal(&self, sig: i32) {
        if self.status.is_none() {
            // SAFETY: kill(2) on the pid of a child we started and have not reaped.
            unsafe {
                libc::kill(self.child.id() as libc::pid_t, sig);
            }
        }
    }

    fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none()
            && let Ok(Some(s)) = self.child.try_wait()
        {
            self.status = Some(s);
        }
        self.status
    }

    fn wait_timeout(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.poll() {
                return Some(s);
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        if let Some(s) = self.poll() {
            return Some(s);
        }
        self.signal(libc::SIGTERM);
        if let Some(s) = self.wait_timeout(grace) {
            return Some(s);
        }
        self.signal(libc::SIGKILL);
        self.wait_timeout(Duration::from_secs(5))
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.stop(Duration::from_secs(5));
    }
}

/// Holds [`LOCK_PATH`] while alive.
#[derive(Debug)]
pub struct Lock {
    _file: Option<std::fs::File>,
}

/// Takes the machine-wide lock (blocking, with a message if it has to wait), unless the
/// caller holds it ([`LOCK_HELD_ENV`]) or `take` is false.
pub fn lock(take: bool) -> Result<Lock, String> {
    use std::os::fd::AsRawFd;
    if !take || std::env::var(LOCK_HELD_ENV).is_ok_and(|v| v == "1") {
        return Ok(Lock { _file: None });
    }
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(LOCK_PATH)
        .map_err(|e| format!("{LOCK_PATH}: {e}"))?;
    // SAFETY: flock on a descriptor we own.
    if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
        eprintln!("bench: waiting for {LOCK_PATH} (a multi-process test or another benchmark runs)");
        // SAFETY: as above; blocks until the lock is ours.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX) } != 0 {
            return Err(format!("flock {LOCK_PATH}: {}", std::io::Error::last_os_error()));
        }
    }
    Ok(Lock { _file: Some(file) })
}

/// Per-CPU (busy, total, steal) jiffies from /proc/stat (busy includes steal: time the
/// hypervisor gave the vCPU to someone else).
fn cpu_times() -> Vec<(u64, u64, u64)> {
    let text = std::fs::read_to_string("/proc/stat").unwrap_or_default();
    text.lines()
        .filter(|l| l.starts_with("cpu") && l.as_bytes().get(3).is_some_and(u8::is_ascii_digit))
        .map(|l| {
            let v: Vec<u64> = l.split_whitespace().skip(1).filter_map(|x| x.parse().ok()).collect();
            let total: u64 = v.iter().take(8).sum();
            let idle = v.get(3).copied().unwrap_or(0) + v.get(4).copied().unwrap_or(0);
            (total - idle, total, v.get(7).copied().unwrap_or(0))
        })
        .collect()
}

/// Per-CPU (busy %, steal %) between two readings.
fn busy_pct(a: &[(u64, u64, u64)], b: &[(u64, u64, u64)]) -> (Vec<f64>, Vec<f64>) {
    let pct = |part: u64, t: u64| if t == 0 { 0.0 } else { 100.0 * part as f64 / t as f64 };
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let t = y.1.saturating_sub(x.1);
            (pct(y.0.saturating_sub(x.0), t), pct(y.2.saturating_sub(x.2), t))
        })
        .unzip()
}

/// The running benchmark.
#[derive(Debug)]
pub struct Bench {
    opts: Options,
    raw: PathBuf,
    scenario_path: PathBuf,
    counter: u32,
    monitor_kind: Option<String>,
    stressor: Option<Proc>,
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
        use crate::declaration::Role;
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
        let monitor_kind =
            Some(if monitor_has_headless(&opts.bin_dir) { "exo-monitor" } else { "bench-attach" }.into());
        Ok(Self { opts, raw, scenario_path, counter: 0, monitor_kind, stressor: None, stressor_kind: None })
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
            Proc::spawn("stress-ng", Path::new("stress-ng"), &args, &log)?
        } else {
            let args: Vec<String> =
                ["--role", "stress", "--prefix", "stress", "--threads", &n].iter().map(|s| s.to_string()).collect();
            Proc::spawn("stress", &self.bin("exo-bench-node"), &args, &log)?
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

    /// Stops the stressor (stress-ng stops its workers on SIGTERM; a group SIGKILL if not).
    pub fn stop_stressor(&mut self) {
        if let Some(mut p) = self.stressor.take()
            && p.stop(Duration::from_secs(5)).is_none()
        {
            // SAFETY: kill(2) of the process group the stressor leads (we created it).
            unsafe {
                libc::kill(-(p.child.id() as libc::pid_t), libc::SIGKILL);
            }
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
        let result = match c.what {
            What::Pipeline { node: false, monitor: m, .. } => {
                if m {
                    monitor = self.monitor_kind.clone();
                }
                self.iox_pipeline(c, &dir, m)
            }
            What::Pipeline { node: true, iceoryx2, .. } => self.node_pipeline(c, &dir, iceoryx2),
            What::Chain => self.chain(c, &dir),
            What::Timer => self.single(c, &dir, "timer", &c.placement.plant),
            What::Compute => self.single(c, &dir, "compute", &c.placement.plant),
        };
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

    fn stage_args(&self, prefix: &str, dir: &Path, name: &str, rt: &exo_shared::rt::RtConfig) -> Vec<String> {
        let mut a: Vec<String> = vec![
            "--scenario".into(),
            self.scenario_path.display().to_string(),
            "--prefix".into(),
            prefix.into(),
            "--summary".into(),
            dir.join(format!("{name}.json")).display().to_string(),
        ];
        a.extend(rt_args(rt));
        a
    }

    fn node_args(
        &self,
        role: &str,
        prefix: &str,
        dir: &Path,
        name: &str,
        rt: &exo_shared::rt::RtConfig,
    ) -> Vec<String> {
        let mut a = vec!["--role".to_owned(), role.to_owned()];
        a.extend(self.stage_args(prefix, dir, name, rt));
        a
    }

    /// `exo-observer`, `exo-controller`, then `exo-plant` for the duration (and the
    /// monitor, before the plant, when attached).
    fn iox_pipeline(&mut self, c: &Config, dir: &Path, monitor: bool) -> Run {
        let prefix = self.prefix();
        let p = &c.placement;
        let mut procs = Vec::new();
        let spawn = |procs: &mut Vec<Proc>, name: &str, bin: PathBuf, args: Vec<String>| -> Result<(), String> {
            procs.push(Proc::spawn(name, &bin, &args, &dir.join(format!("{name}.log")))?);
            Ok(())
        };
        let result = (|| {
            for (name, binary, rt) in
                [("observer", "exo-observer", &p.observer), ("controller", "exo-controller", &p.controller)]
            {
                let mut a = self.stage_args(&prefix, dir, name, rt);
                a.extend(["--log".into(), "warn".into()]);
                spawn(&mut procs, name, self.bin(binary), a)?;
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
                spawn(&mut procs, "monitor", self.bin("exo-monitor"), a)?;
            }
            let mut a = self.stage_args(&prefix, dir, "plant", &p.plant);
            a.extend(["--log".into(), "warn".into(), "--duration-s".into(), c.duration_s.to_string()]);
            spawn(&mut procs, "plant", self.bin("exo-plant"), a)?;
            if monitor && !exo_monitor {
                // The services exist once the stages have opened them.
                std::thread::sleep(Duration::from_millis(200));
                let mut a = vec!["--role".to_owned(), "attach".into()];
                a.extend(mon_args("monitor"));
                spawn(&mut procs, "monitor", self.bin("exo-bench-node"), a)?;
            }
            Ok(())
        })();
        let r = self.finish(result, procs, "plant", c.duration_s, dir);
        let _ = exo_shared::ipc::remove_run_leftovers(&prefix);
        r
    }

    /// The bench node's observer, controller and plant over either transport.
    fn node_pipeline(&mut self, c: &Config, dir: &Path, iceoryx2: bool) -> Run {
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
                procs.push(Proc::spawn(name, &node, &a, &dir.join(format!("{name}.log")))?);
            }
            let mut a = self.node_args("plant", &prefix, dir, "plant", &p.plant);
            a.extend(["--transport".into(), transport.into(), "--duration-s".into(), c.duration_s.to_string()]);
            procs.push(Proc::spawn("plant", &node, &a, &dir.join("plant.log"))?);
            Ok(())
        })();
        let r = self.finish(result, procs, "plant", c.duration_s, dir);
        if iceoryx2 {
            let _ = exo_shared::ipc::remove_run_leftovers(&prefix);
        }
        r
    }

    /// Floor (b): the two hops (at the observer's and controller's settings), then the head
    /// (at the plant's).
    fn chain(&mut self, c: &Config, dir: &Path) -> Run {
        let prefix = self.prefix();
        let p = &c.placement;
        let mut procs = Vec::new();
        let node = self.bin("exo-bench-node");
        let result = (|| {
            for (name, rt) in [("chain-hop1", &p.observer), ("chain-hop2", &p.controller)] {
                let a = self.node_args(name, &prefix, dir, name, rt);
                procs.push(Proc::spawn(name, &node, &a, &dir.join(format!("{name}.log")))?);
            }
            let mut a = self.node_args("chain-head", &prefix, dir, "chain-head", &p.plant);
            a.extend(["--duration-s".into(), c.duration_s.to_string()]);
            procs.push(Proc::spawn("chain-head", &node, &a, &dir.join("chain-head.log"))?);
            Ok(())
        })();
        let r = self.finish(result, procs, "chain-head", c.duration_s, dir);
        let _ = exo_shared::ipc::remove_run_leftovers(&prefix);
        r
    }

    /// A single clocked bench-node role at the plant's settings.
    fn single(&mut self, c: &Config, dir: &Path, role: &str, rt: &exo_shared::rt::RtConfig) -> Run {
        let prefix = self.prefix();
        let mut a = self.node_args(role, &prefix, dir, role, rt);
        a.extend(["--duration-s".into(), c.duration_s.to_string()]);
        let result =
            Proc::spawn(role, &self.bin("exo-bench-node"), &a, &dir.join(format!("{role}.log"))).map(|p| vec![p]);
        match result {
            Ok(procs) => self.finish(Ok(()), procs, role, c.duration_s, dir),
            Err(e) => Err((BTreeMap::new(), e)),
        }
    }

    /// Waits for `clock` (the process that ends by itself after `duration_s`), then stops
    /// the others in reverse start order and reads every summary.
    fn finish(
        &self,
        started: Result<(), String>,
        mut procs: Vec<Proc>,
        clock: &str,
        duration_s: f64,
        dir: &Path,
    ) -> Run {
        let mut error = started.err();
        if error.is_none() {
            // Start-up (readiness, the handshake) + the run + a margin for a slow stop.
            let limit = Instant::now() + Duration::from_secs_f64(duration_s * 1.5 + 45.0);
            let i = procs.iter().position(|p| p.name == clock).expect("the clocked process was started");
            loop {
                if shutdown::termination_requested() {
                    error = Some("interrupted".into());
                    break;
                }
                if let Some(st) = procs[i].poll() {
                    // exo-plant's exit 5: its safety envelope stopped the run (a result of
                    // the configuration, e.g. too many misses in a row): its summary counts.
                    let envelope_stop = clock == "plant" && st.code() == Some(5);
                    if !st.success() && !envelope_stop {
                        error = Some(format!("{clock} exited with {st}"));
                    }
                    break;
                }
                if let Some(p) =
                    procs.iter_mut().filter(|p| p.name != clock).find_map(|p| p.poll().map(|s| (p.name.clone(), s)))
                {
                    error = Some(format!("{} ended early ({})", p.0, p.1));
                    break;
                }
                if Instant::now() >= limit {
                    error = Some(format!("{clock} did not finish within {:.0} s", duration_s * 1.5 + 45.0));
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        for p in procs.iter_mut().rev() {
            if p.stop(Duration::from_secs(5)).is_none() && error.is_none() {
                error = Some(format!("{} did not stop", p.name));
            }
        }
        let mut summaries = BTreeMap::new();
        for p in &procs {
            let path = dir.join(format!("{}.json", p.name));
            match std::fs::read_to_string(&path).ok().and_then(|t| serde_json::from_str::<Value>(&t).ok()) {
                Some(v) => {
                    summaries.insert(p.name.clone(), v);
                }
                None if error.is_none() => error = Some(format!("{} wrote no summary ({})", p.name, path.display())),
                None => {}
            }
        }
        match error {
            None => Ok(summaries),
            Some(e) => Err((summaries, e)),
        }
    }

    /// One lock-step run of the real pipeline at the default placement: the plant's
    /// steps/s.
    pub fn lockstep(&mut self, default: &Placement, d: &Durations) -> Value {
        let c = Config {
            name: "lockstep".into(),
            what: What::Pipeline { iceoryx2: true, node: false, busy_poll: false, monitor: false },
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
                procs.push(Proc::spawn(name, &self.bin(binary), &a, &dir.join(format!("{name}.log")))?);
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

    /// The math step's time per law: criterion (`tests/benches/control_step.rs`, short
    /// settings) when its executable was given and not `--quick`, else timed here in
    /// process.
    pub fn math_step(&self) -> Value {
        let laws = [ControllerKind::Apc, ControllerKind::Lqr, ControllerKind::Aansmc];
        if let (Some(exe), false) = (&self.opts.criterion_exe, self.opts.quick) {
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
                for k in laws {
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
                if per_law.len() == laws.len() {
                    let _ = std::fs::remove_dir_all(&home);
                    return json!({ "source": "criterion (tests/benches/control_step.rs, warm-up 1 s, measurement 2 s, median)", "laws": per_law });
                }
            }
            eprintln!("bench: the criterion run failed (see {}); timing the step in process", log.display());
        }
        let mut per_law = serde_json::Map::new();
        let steps = if self.opts.quick { 2_000 } else { 20_000 };
        for k in laws {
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
}

/// The result of one run: every summary read, or a failure with what was read.
type Run = Result<BTreeMap<String, Value>, (BTreeMap<String, Value>, String)>;

fn monitor_has_headless(bin_dir: &Path) -> bool {
    Command::new(bin_dir.join("exo-monitor"))
        .arg("--help")
        .stdin(Stdio::null())
        .output()
        .is_ok_and(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).contains("--headless"))
}

fn stress_ng_runs() -> bool {
    Command::new("stress-ng")
        .arg("--version")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Facts about the machine for the report.
pub fn machine() -> Value {
    let read = |p: &str| std::fs::read_to_string(p).map(|s| s.trim().to_owned()).ok();
    let model = read("/proc/cpuinfo").and_then(|t| {
        t.lines().find(|l| l.starts_with("model name")).and_then(|l| l.split(':').nth(1)).map(|s| s.trim().to_owned())
    });
    let preempt = read("/sys/kernel/debug/sched/preempt").and_then(|t| {
        t.split_whitespace().find(|w| w.starts_with('(')).map(|w| w.trim_matches(|c| c == '(' || c == ')').to_owned())
    });
    json!({
        "nproc": exo_shared::rt::online_cpus(),
        "kernel": read("/proc/sys/kernel/osrelease"),
        "kernel_version": read("/proc/sys/kernel/version"),
        "cpu_model": model,
        "preemption": preempt,
        "loadavg_at_start": read("/proc/loadavg"),
        // SAFETY: geteuid has no arguments and cannot fail.
        "root": (unsafe { libc::geteuid() }) == 0,
        "sched_rt_runtime_us": read("/proc/sys/kernel/sched_rt_runtime_us"),
    })
}
