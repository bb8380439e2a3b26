//! The supervisor: starts the declared process set in dependency order, waits for each
//! stage's readiness (its heartbeat), restarts a stage that dies (backoff, a maximum per
//! time window), stops everything in the safe order, and writes the run directory.
//!
//! Safe stop order: the tunnel (with `--remote`, [`tunnel`]) → controller → the plant,
//! missing its commands, ramps to its safe torque (waited for, up to `safe_wait_s`) →
//! observer → plant → monitor.
//!
//! Exit codes ([`Outcome::code`]):
//!
//! | code | meaning |
//! |---|---|
//! | 0 | the run completed its duration, or was stopped by SIGINT/SIGTERM, in order |
//! | 1 | a runtime failure of the supervisor itself (I/O, IPC) |
//! | 2 | bad command line, declaration or scenario (the key is named); nothing started |
//! | 3 | a process did not start or did not become ready (named); nothing left running |
//! | 4 | a stage died more often than its restart policy allows (crash loop) |
//! | 5 | the plant ended abnormally (crashed, diverged, lost its peers) |

mod tunnel;

use crate::declaration::{Declaration, ProcessDecl, Restart, Role};
use exo_shared::ipc::{self, Ipc, Poll};
use exo_shared::metrics::Metrics;
use exo_shared::params::{ControllerKind, ReferenceSource, Scenario};
use exo_shared::services::{HEALTH, MONITOR_BUFFER, validate_prefix};
use exo_shared::wire::{Health, StageState};
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// What the user asked for.
#[derive(Debug, Clone)]
pub struct Options {
    /// The process-set declaration.
    pub declaration: PathBuf,
    /// Scenario file (default: built-in defaults with a 30 s duration).
    pub scenario: Option<PathBuf>,
    /// Controller override.
    pub controller: Option<ControllerKind>,
    /// Participation override.
    pub patient: Option<f64>,
    /// Duration override, s.
    pub duration_s: Option<f64>,
    /// Lock-step instead of real time.
    pub lockstep: bool,
    /// Start the live monitor in the foreground.
    pub monitor: bool,
    /// Start the export-only tunnel, listening on this Zenoh endpoint.
    pub remote: Option<String>,
    /// Soak mode: a long run without a trace, sampling every process's memory.
    pub soak: bool,
    /// Run directory (default: a new `runs/<UTC time>`).
    pub out: Option<PathBuf>,
    /// Run prefix.
    pub prefix: String,
    /// Where the binaries are.
    pub bin_dir: PathBuf,
}

/// Default duration of a supervised run without a scenario file, s.
pub const DEFAULT_DURATION_S: f64 = 30.0;

/// Default duration of a soak run, s (1 h at 1 kHz).
pub const DEFAULT_SOAK_S: f64 = 3600.0;

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// The plant completed the scenario's duration.
    Completed,
    /// SIGINT/SIGTERM.
    Signal,
    /// Bad input; nothing started.
    Usage(String),
    /// A process did not start or become ready.
    NotReady(String),
    /// A stage exceeded its restarts.
    CrashLoop(String),
    /// The plant ended abnormally.
    PlantFailed(String),
    /// The supervisor failed.
    Failure(String),
}

impl Outcome {
    /// The process exit code.
    pub fn code(&self) -> u8 {
        match self {
            Self::Completed | Self::Signal => 0,
            Self::Failure(_) => 1,
            Self::Usage(_) => 2,
            Self::NotReady(_) => 3,
            Self::CrashLoop(_) => 4,
            Self::PlantFailed(_) => 5,
        }
    }

    /// Short name for summary.json.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::Signal => "signal",
            Self::Usage(_) => "usage",
            Self::NotReady(_) => "not-ready",
            Self::CrashLoop(_) => "crash-loop",
            Self::PlantFailed(_) => "plant-failed",
            Self::Failure(_) => "failure",
        }
    }

    /// The message, if any.
    pub fn message(&self) -> Option<&str> {
        match self {
            Self::Completed | Self::Signal => None,
            Self::Usage(m) | Self::NotReady(m) | Self::CrashLoop(m) | Self::PlantFailed(m) | Self::Failure(m) => {
                Some(m)
            }
        }
    }
}

/// Resident set size of a process, kB (`VmRSS` in /proc/PID/status).
fn rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn say(msg: &str) {
    eprintln!("[supervise] {msg}");
}

impl Options {
    /// Whether the run includes a process of `role` (the monitor and the tunnel only when
    /// asked for).
    fn wants(&self, role: Role) -> bool {
        match role {
            Role::Monitor => self.monitor,
            Role::Tunnel => self.remote.is_some(),
            _ => true,
        }
    }
}

/// Everything checked before anything starts.
struct Prepared {
    decl: Declaration,
    scenario: Scenario,
    dir: PathBuf,
}

fn prepare(o: &Options) -> Result<Prepared, String> {
    exo_shared::params::check_run_flags(o.patient, o.duration_s)?;
    let decl = Declaration::from_file(&o.declaration).map_err(|e| e.to_string())?;
    let mut s = match &o.scenario {
        Some(p) => Scenario::from_file(p).map_err(|e| e.to_string())?,
        None => {
            let mut s = Scenario::default();
            s.run.duration_s = DEFAULT_DURATION_S;
            s
        }
    };
    if let Some(c) = o.controller {
        s.run.controller = c;
    }
    if let Some(p) = o.patient {
        s.run.patient = p;
    }
    if let Some(d) = o.duration_s {
        s.run.duration_s = d;
    } else if o.soak {
        s.run.duration_s = DEFAULT_SOAK_S;
    }
    for p in &decl.process {
        if let Some(b) = p.budget_us {
            match p.role() {
                Role::Observer => s.pipeline.observer_budget_us = b,
                Role::Controller => s.pipeline.controller_budget_us = b,
                Role::Plant => s.pipeline.command_budget_us = b,
                Role::Monitor | Role::Tunnel => {}
            }
        }
    }
    s.validate().map_err(|e| format!("scenario (after flags and the declaration's budgets): {e}"))?;
    validate_prefix(&o.prefix).map_err(|e| format!("--prefix: {e}"))?;
    if let Some(e) = &o.remote {
        exo_shared::services::validate_endpoint(e).map_err(|e| format!("--remote: {e}"))?;
        if decl.get(Role::Tunnel).is_none() {
            return Err(format!("--remote: the declaration {} has no `tunnel` process", o.declaration.display()));
        }
    }
    for p in &decl.process {
        if !o.wants(p.role()) {
            continue;
        }
        let bin = o.bin_dir.join(&p.binary);
        if !bin.is_file() {
            let hint =
                if p.role() == Role::Tunnel { tunnel::BUILD_HINT } else { "build it: cargo build --release --bins" };
            return Err(format!("process `{}`: binary {} does not exist ({hint})", p.name, bin.display()));
        }
    }
    let alive: Vec<String> = ipc::list_nodes(&o.prefix)
        .map_err(|e| e.to_string())?
        .into_iter()
        .filter(|n| n.alive == Some(true))
        .map(|n| format!("{} (pid {})", n.name.unwrap_or_default(), n.pid.unwrap_or(0)))
        .collect();
    if !alive.is_empty() {
        return Err(format!(
            "prefix `{}` is in use by running processes: {}; stop them or choose another --prefix",
            o.prefix,
            alive.join(", ")
        ));
    }
    let dir = match &o.out {
        Some(d) => d.clone(),
        None => default_run_dir(),
    };
    if dir.exists() && std::fs::read_dir(&dir).map_err(|e| format!("--out {}: {e}", dir.display()))?.next().is_some() {
        return Err(format!("--out {}: the directory is not empty (a run directory holds one run)", dir.display()));
    }
    std::fs::create_dir_all(dir.join("logs"))
        .and_then(|_| std::fs::create_dir_all(dir.join("processes")))
        .map_err(|e| format!("--out {}: cannot create: {e}", dir.display()))?;
    Ok(Prepared { decl, scenario: s, dir })
}

/// `runs/<UTC yyyymmdd-hhmmss>` (with a suffix if taken).
fn default_run_dir() -> PathBuf {
    let stamp = humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string();
    let stamp: String = stamp.chars().filter(|c| c.is_ascii_digit() || *c == 'T').collect::<String>().replace('T', "-");
    let base = PathBuf::from("runs").join(&stamp);
    if !base.exists() {
        return base;
    }
    (1..).map(|i| PathBuf::from("runs").join(format!("{stamp}-{i}"))).find(|p| !p.exists()).expect("a free name")
}

/// One supervised process.
struct Managed {
    decl: ProcessDecl,
    child: Option<Child>,
    pid: u32,
    started: Instant,
    ready: bool,
    restarts_at: Vec<Instant>,
    restarts: u32,
    restart_due: Option<Instant>,
    last_hb: Option<(Instant, Health)>,
    stalled: bool,
    exit: Option<std::process::ExitStatus>,
}

impl Managed {
    fn new(decl: ProcessDecl, child: Child, ready: bool) -> Self {
        Self {
            decl,
            pid: child.id(),
            child: Some(child),
            started: Instant::now(),
            ready,
            restarts_at: Vec::new(),
            restarts: 0,
            restart_due: None,
            last_hb: None,
            stalled: false,
            exit: None,
        }
    }
}

/// The supervisor of one run.
pub struct Supervisor {
    o: Options,
    decl: Declaration,
    scenario: Scenario,
    dir: PathBuf,
    procs: Vec<Managed>,
    health: Option<Poll<Health>>,
    ipc: Option<Ipc>,
    t0: Instant,
    stop_order: Vec<(String, f64)>,
    stalls: Vec<String>,
    /// Soak mode: memory samples (time, process, RSS in kB).
    rss: Vec<(f64, String, u64)>,
    last_rss: Option<Instant>,
}

impl std::fmt::Debug for Supervisor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Supervisor").field("dir", &self.dir).finish_non_exhaustive()
    }
}

/// Runs the pipeline as `o` asks; returns the outcome and the run directory (if one
/// was made).
pub fn supervise(o: Options) -> (Outcome, Option<PathBuf>) {
    let p = match prepare(&o) {
        Ok(p) => p,
        Err(e) => return (Outcome::Usage(e), None),
    };
    let dir = p.dir.clone();
    match ipc::cleanup_dead_nodes(&o.prefix) {
        Ok((n, failed)) if n + failed > 0 => say(&format!(
            "cleaned {n} dead iceoryx2 node(s) of prefix `{}` left by an earlier crash ({failed} failed)",
            o.prefix
        )),
        Ok(_) => {}
        Err(e) => say(&format!("warning: cleaning dead nodes: {e}")),
    }
    let mut sv = Supervisor {
        decl: p.decl,
        scenario: p.scenario,
        dir: p.dir,
        procs: Vec::new(),
        health: None,
        ipc: None,
        t0: Instant::now(),
        stop_order: Vec::new(),
        stalls: Vec::new(),
        rss: Vec::new(),
        last_rss: None,
        o,
    };
    let outcome = sv.run();
    (outcome, Some(dir))
}

impl Supervisor {
    /// The run directory replays on its own: the effective scenario, the declaration and,
    /// for a recorded gait, a copy of the gait file that the effective scenario points at
    /// (by a path relative to the run directory).
    fn write_effective_inputs(&mut self) -> std::io::Result<()> {
        let file = &mut self.scenario.reference.file;
        if self.scenario.reference.source == ReferenceSource::File {
            let from = PathBuf::from(&file.path);
            let name = from.file_name().map_or_else(|| "gait".into(), |n| n.to_os_string());
            let mut copy = PathBuf::from("gait");
            copy.push(&name);
            std::fs::create_dir_all(self.dir.join("gait"))?;
            std::fs::copy(&from, self.dir.join(&copy))?;
            file.path = copy.display().to_string();
        }
        std::fs::write(self.dir.join("scenario.toml"), self.scenario.to_toml_string())?;
        std::fs::copy(&self.o.declaration, self.dir.join("pipeline.toml")).map(|_| ())
    }

    fn run(&mut self) -> Outcome {
        if let Err(e) = exo_shared::signal::install() {
            return Outcome::Failure(format!("installing signal handlers: {e}"));
        }
        if let Some(line) = self.scenario.reference_summary() {
            say(&line);
        }
        if let Err(e) = self.write_effective_inputs() {
            return Outcome::Failure(format!("writing {}: {e}", self.dir.display()));
        }
        self.preflight();
        match Ipc::new(&self.o.prefix, "exo-supervisor")
            .and_then(|i| i.poller::<Health>(&HEALTH, MONITOR_BUFFER).map(|p| (i, p)))
        {
            Ok((i, p)) => {
                self.ipc = Some(i);
                self.health = Some(p);
            }
            Err(e) => return Outcome::Failure(e.to_string()),
        }
        let s = &self.scenario;
        say(&format!(
            "run {}: {} patient {:.2}, {} s {}, prefix `{}`",
            self.dir.display(),
            s.run.controller,
            s.run.patient,
            s.run.duration_s,
            if self.o.lockstep { "lock-step" } else { "real time at 1 kHz" },
            self.o.prefix
        ));
        let outcome = match self.start_all() {
            Err(o) => {
                self.stop_in_order(false);
                o
            }
            Ok(()) => {
                let o = self.watch();
                self.stop_in_order(o == Outcome::Signal);
                o
            }
        };
        self.health = None;
        self.ipc = None;
        // Every process of the run is gone: remove what iceoryx2 keeps per prefix.
        if let Err(e) = ipc::remove_run_leftovers(&self.o.prefix) {
            say(&format!("warning: removing the run's iceoryx2 leftovers: {e}"));
        }
        if let Err(e) = self.write_summary(&outcome) {
            say(&format!("writing summary.json: {e}"));
            return Outcome::Failure(format!("writing summary.json: {e}"));
        }
        outcome
    }

    /// Tries each process's placement on a short-lived thread, to warn before starting.
    fn preflight(&self) {
        for p in &self.decl.process {
            if !self.o.wants(p.role()) {
                continue;
            }
            let mut cfg = p.rt();
            cfg.mlockall = false; // process-wide; each process checks it itself
            let name = p.name.clone();
            let warnings =
                std::thread::spawn(move || exo_shared::rt::apply(&cfg).1.warnings).join().unwrap_or_default();
            for w in warnings {
                say(&format!("warning: {name}: {w}"));
            }
        }
    }

    fn args_for(&self, d: &ProcessDecl) -> Vec<String> {
        let dir = &self.dir;
        if let (Role::Tunnel, Some(endpoint)) = (d.role(), &self.o.remote) {
            return tunnel::args(d, &self.o.prefix, endpoint, dir);
        }
        let mut a = vec!["--prefix".to_owned(), self.o.prefix.clone()];
        if d.role() == Role::Monitor {
            a.extend(d.args.iter().cloned());
            return a;
        }
        a.extend([
            "--scenario".to_owned(),
            dir.join("scenario.toml").display().to_string(),
            "--summary".to_owned(),
            dir.join("processes").join(format!("{}.json", d.name)).display().to_string(),
            "--log".to_owned(),
            "info".to_owned(),
        ]);
        a.extend(d.rt_args());
        if d.role() == Role::Plant {
            if !self.o.soak {
                a.extend(["--trace".to_owned(), dir.join("trace.csv").display().to_string()]);
            }
            if self.o.lockstep {
                a.push("--lockstep".to_owned());
            }
        }
        a.extend(d.args.iter().cloned());
        a
    }

    fn spawn(&self, d: &ProcessDecl) -> Result<Child, String> {
        let bin = self.o.bin_dir.join(&d.binary);
        let mut cmd = Command::new(&bin);
        cmd.args(self.args_for(d));
        if d.role() == Role::Monitor {
            // Foreground: it owns the terminal.
            cmd.stdin(Stdio::inherit()).stdout(Stdio::inherit()).stderr(Stdio::inherit());
        } else {
            let log = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(self.dir.join("logs").join(format!("{}.log", d.name)))
                .map_err(|e| format!("log of {}: {e}", d.name))?;
            let err = log.try_clone().map_err(|e| e.to_string())?;
            // Own process group: a Ctrl-C at the terminal reaches only the supervisor,
            // which stops the stages in the safe order.
            cmd.stdin(Stdio::null()).stdout(log).stderr(err).process_group(0);
        }
        cmd.spawn().map_err(|e| format!("starting {} ({}): {e}", d.name, bin.display()))
    }

    fn start_all(&mut self) -> Result<(), Outcome> {
        if self.o.remote.is_some() {
            self.start_tunnel()?;
        }
        let order: Vec<ProcessDecl> = self.decl.start_order().expect("checked").into_iter().cloned().collect();
        for d in order {
            if matches!(d.role(), Role::Monitor | Role::Tunnel) {
                continue;
            }
            if exo_shared::signal::termination_requested() {
                return Err(Outcome::Signal);
            }
            let child = self.spawn(&d).map_err(Outcome::NotReady)?;
            let pid = child.id();
            say(&format!("started {} (pid {pid})", d.name));
            self.procs.push(Managed::new(d.clone(), child, false));
            let i = self.procs.len() - 1;
            self.wait_ready(i)?;
        }
        // The loop runs once the plant's heartbeat says so.
        let deadline = Instant::now() + Duration::from_secs_f64(self.decl.supervisor.ready_timeout_s);
        while Instant::now() < deadline {
            self.drain_health();
            if self.state_of(Role::Plant) == Some(StageState::Running) {
                break;
            }
            if exo_shared::signal::termination_requested() {
                return Err(Outcome::Signal);
            }
            if let Some(i) = self.index(Role::Plant)
                && self.reap(i)
            {
                break; // handled by watch()
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        say("loop running");
        if self.o.monitor
            && let Some(d) = self.decl.get(Role::Monitor).cloned()
        {
            let child = self.spawn(&d).map_err(Outcome::NotReady)?;
            say(&format!("monitor attached (pid {}); quitting it detaches, the run goes on", child.id()));
            self.procs.push(Managed::new(d, child, true));
        }
        Ok(())
    }

    /// Starts the tunnel and checks that it still runs [`tunnel::STARTED_AFTER`] later.
    fn start_tunnel(&mut self) -> Result<(), Outcome> {
        let d = self.decl.get(Role::Tunnel).cloned().expect("checked in prepare");
        let child = self.spawn(&d).map_err(Outcome::NotReady)?;
        say(&format!(
            "started tunnel (pid {}): exporting on {} (read-only for the far side)",
            child.id(),
            self.o.remote.as_deref().unwrap_or_default()
        ));
        let endpoint = self.o.remote.as_deref().unwrap_or_default();
        if exo_shared::services::validate_endpoint(endpoint) == Ok(false) {
            say(&format!(
                "warning: the tunnel listens on {endpoint}, not loopback: anyone who reaches it can watch the loop (read-only, unauthenticated, unencrypted)"
            ));
        }
        self.procs.push(Managed::new(d, child, true));
        let i = self.procs.len() - 1;
        std::thread::sleep(tunnel::STARTED_AFTER);
        if self.reap(i) {
            let st = self.procs[i].exit.expect("reaped");
            return Err(Outcome::NotReady(format!(
                "the tunnel exited at start ({st}); see {}",
                self.dir.join("logs").join("tunnel.log").display()
            )));
        }
        Ok(())
    }

    fn index(&self, role: Role) -> Option<usize> {
        self.procs.iter().position(|m| m.decl.role() == role)
    }

    fn state_of(&self, role: Role) -> Option<StageState> {
        let m = &self.procs[self.index(role)?];
        m.last_hb.as_ref().filter(|(_, h)| h.pid == m.pid).and_then(|(_, h)| h.stage_state())
    }

    fn drain_health(&mut self) {
        let Some(h) = &self.health else { return };
        let now = Instant::now();
        let procs = &mut self.procs;
        let _ = h.drain(|hb| {
            if let Some(m) = procs.iter_mut().find(|m| m.pid == hb.pid) {
                m.last_hb = Some((now, *hb));
                if matches!(hb.stage_state(), Some(StageState::Ready | StageState::Running | StageState::Safe)) {
                    m.ready = true;
                }
            }
        });
    }

    /// Polls the child; records its exit. True when it has exited.
    fn reap(&mut self, i: usize) -> bool {
        let m = &mut self.procs[i];
        if m.exit.is_some() {
            return true;
        }
        match m.child.as_mut().map(|c| c.try_wait()) {
            Some(Ok(Some(st))) => {
                m.exit = Some(st);
                m.child = None;
                true
            }
            Some(Ok(None)) => false,
            _ => m.child.is_none(),
        }
    }

    fn wait_ready(&mut self, i: usize) -> Result<(), Outcome> {
        let timeout = Duration::from_secs_f64(self.decl.supervisor.ready_timeout_s);
        let name = self.procs[i].decl.name.clone();
        while self.procs[i].started.elapsed() < timeout {
            self.drain_health();
            if self.procs[i].ready {
                say(&format!("{name} ready"));
                return Ok(());
            }
            if self.reap(i) {
                let st = self.procs[i].exit.expect("reaped");
                return Err(Outcome::NotReady(format!(
                    "{name} exited before becoming ready ({st}); see {}",
                    self.dir.join("logs").join(format!("{name}.log")).display()
                )));
            }
            if exo_shared::signal::termination_requested() {
                return Err(Outcome::Signal);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        Err(Outcome::NotReady(format!(
            "{name} did not become ready within {} s; see {}",
            timeout.as_secs_f64(),
            self.dir.join("logs").join(format!("{name}.log")).display()
        )))
    }

    /// The run: until the plant ends, a signal, or a crash loop.
    fn watch(&mut self) -> Outcome {
        let stall = Duration::from_secs_f64(self.decl.supervisor.stall_timeout_s);
        loop {
            if exo_shared::signal::termination_requested() {
                say(&format!("signal {} received: stopping in order", exo_shared::signal::which().unwrap_or(0)));
                return Outcome::Signal;
            }
            self.drain_health();
            let now = Instant::now();
            if self.o.soak && self.last_rss.is_none_or(|t| now.duration_since(t) >= Duration::from_secs(1)) {
                self.last_rss = Some(now);
                self.sample_rss();
            }
            for i in 0..self.procs.len() {
                let role = self.procs[i].decl.role();
                if let Some(due) = self.procs[i].restart_due {
                    if now >= due
                        && let Err(o) = self.restart(i)
                    {
                        return o;
                    }
                    continue;
                }
                if self.reap(i) {
                    let st = self.procs[i].exit.expect("reaped");
                    match role {
                        Role::Plant => {
                            return match st.code() {
                                Some(0) => {
                                    say("plant completed the run");
                                    Outcome::Completed
                                }
                                Some(3) => Outcome::PlantFailed("the plant lost its peers (exit 3)".into()),
                                Some(4) => Outcome::PlantFailed("the simulation diverged (plant exit 4)".into()),
                                Some(5) => Outcome::PlantFailed(format!(
                                    "the plant stopped on a fatal safety fault (exit 5): {}",
                                    self.fatal_fault().unwrap_or("see logs/plant.log")
                                )),
                                _ => Outcome::PlantFailed(format!("the plant ended abnormally ({st})")),
                            };
                        }
                        Role::Monitor => {
                            say("monitor detached");
                            self.procs[i].restart_due = None;
                            self.procs[i].decl.restart = Restart::Never;
                            self.procs[i].exit = Some(st);
                        }
                        _ => {
                            let m = &self.procs[i];
                            let wants = match m.decl.restart {
                                Restart::Never => false,
                                Restart::OnFailure => !st.success(),
                                Restart::Always => true,
                            };
                            if !wants {
                                return Outcome::CrashLoop(format!(
                                    "{} exited ({st}) and its restart policy ({:?}) does not restart it: stopping the run",
                                    m.decl.name, m.decl.restart
                                ));
                            }
                            if let Err(o) = self.schedule_restart(i, st) {
                                return o;
                            }
                        }
                    }
                } else if !matches!(role, Role::Monitor | Role::Tunnel) {
                    let m = &mut self.procs[i];
                    let age = m.last_hb.as_ref().map_or(m.started.elapsed(), |(t, _)| t.elapsed());
                    if age > stall && !m.stalled {
                        m.stalled = true;
                        let msg = format!(
                            "{} (pid {}) has sent no heartbeat for {:.1} s: stalled",
                            m.decl.name,
                            m.pid,
                            age.as_secs_f64()
                        );
                        say(&format!("warning: {msg}"));
                        self.stalls.push(msg);
                    } else if age <= stall && m.stalled {
                        m.stalled = false;
                        say(&format!("{} is alive again", m.decl.name));
                    }
                }
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    fn schedule_restart(&mut self, i: usize, st: std::process::ExitStatus) -> Result<(), Outcome> {
        let m = &mut self.procs[i];
        let window = Duration::from_secs_f64(m.decl.restart_window_s);
        let now = Instant::now();
        m.restarts_at.retain(|t| now.duration_since(*t) < window);
        if m.restarts_at.len() as u32 >= m.decl.max_restarts {
            return Err(Outcome::CrashLoop(format!(
                "{} died ({st}) {} times within {} s (max_restarts = {}): crash loop, stopping the run",
                m.decl.name,
                m.restarts_at.len() + 1,
                m.decl.restart_window_s,
                m.decl.max_restarts
            )));
        }
        let n = m.restarts_at.len() as i32;
        let delay = (m.decl.backoff_initial_s * 2f64.powi(n)).min(m.decl.backoff_max_s);
        say(&format!(
            "{} died ({st}); restarting in {delay:.2} s ({} of {} in the window)",
            m.decl.name,
            n + 1,
            m.decl.max_restarts
        ));
        m.restart_due = Some(now + Duration::from_secs_f64(delay));
        m.restarts_at.push(now);
        Ok(())
    }

    fn restart(&mut self, i: usize) -> Result<(), Outcome> {
        let d = self.procs[i].decl.clone();
        let child = self.spawn(&d).map_err(Outcome::NotReady)?;
        let m = &mut self.procs[i];
        m.pid = child.id();
        m.child = Some(child);
        m.exit = None;
        m.ready = false;
        m.started = Instant::now();
        m.restart_due = None;
        m.restarts += 1;
        m.last_hb = None;
        m.stalled = false;
        if d.role() == Role::Tunnel {
            say(&format!("restarted tunnel (pid {})", m.pid));
        } else {
            say(&format!("restarted {} (pid {}); the plant re-arms once its commands flow again", d.name, m.pid));
        }
        Ok(())
    }

    /// Stops every running process in the safe order.
    fn stop_in_order(&mut self, announce: bool) {
        if announce {
            say("stopping: tunnel, controller, then (plant in safe mode) observer, plant, monitor");
        }
        let timeout = Duration::from_secs_f64(self.decl.supervisor.stop_timeout_s);
        for role in [Role::Tunnel, Role::Controller, Role::Observer, Role::Plant, Role::Monitor] {
            let Some(i) = self.index(role) else { continue };
            if role == Role::Observer && self.index(Role::Plant).is_some_and(|p| !self.reap(p)) {
                // The plant is still running without a controller: let it reach its safe
                // torque before its observer goes.
                let deadline = Instant::now() + Duration::from_secs_f64(self.decl.supervisor.safe_wait_s);
                while Instant::now() < deadline && self.state_of(Role::Plant) != Some(StageState::Safe) {
                    self.drain_health();
                    std::thread::sleep(Duration::from_millis(5));
                }
                if self.state_of(Role::Plant) == Some(StageState::Safe) {
                    self.stop_order.push(("plant in safe mode".into(), self.t0.elapsed().as_secs_f64()));
                }
            }
            if self.stop_one(i, timeout) {
                self.stop_order.push((role.name().to_owned(), self.t0.elapsed().as_secs_f64()));
            }
        }
    }

    /// SIGTERM, wait, SIGKILL. True if it was running.
    fn stop_one(&mut self, i: usize, timeout: Duration) -> bool {
        self.procs[i].restart_due = None;
        if self.reap(i) {
            return false;
        }
        let pid = self.procs[i].pid;
        // SAFETY: kill(2) on the pid of a child this supervisor started and has not reaped.
        unsafe {
            libc::kill(pid as libc::pid_t, libc::SIGTERM);
        }
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self.reap(i) {
                return true;
            }
            self.drain_health();
            std::thread::sleep(Duration::from_millis(5));
        }
        say(&format!("{} did not stop within {} s: SIGKILL", self.procs[i].decl.name, timeout.as_secs_f64()));
        if let Some(c) = self.procs[i].child.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
        self.procs[i].child = None;
        true
    }

    /// Records the resident memory of every running stage.
    fn sample_rss(&mut self) {
        let t = self.t0.elapsed().as_secs_f64();
        for m in &self.procs {
            if m.child.is_none() || m.decl.role() == Role::Monitor {
                continue;
            }
            if let Some(kb) = rss_kb(m.pid) {
                self.rss.push((t, m.decl.name.clone(), kb));
            }
        }
    }

    /// The soak report: per process the RSS at the end of the warm-up (the first 10 %
    /// of the run, at most 10 s), at the end, its peak, and the growth after warm-up.
    fn soak_report(&self) -> serde_json::Value {
        let warmup = (self.scenario.run.duration_s * 0.1).min(10.0);
        let mut per = serde_json::Map::new();
        for m in &self.procs {
            let series: Vec<(f64, u64)> =
                self.rss.iter().filter(|(_, n, _)| *n == m.decl.name).map(|(t, _, kb)| (*t, *kb)).collect();
            let Some(&(_, end)) = series.last() else { continue };
            let at_warmup = series.iter().find(|(t, _)| *t >= warmup).map_or(end, |(_, kb)| *kb);
            let peak = series.iter().map(|(_, kb)| *kb).max().unwrap_or(end);
            per.insert(
                m.decl.name.clone(),
                serde_json::json!({
                    "samples": series.len(),
                    "after_warmup_kb": at_warmup,
                    "end_kb": end,
                    "peak_kb": peak,
                    "growth_after_warmup_kb": end as i64 - at_warmup as i64,
                }),
            );
        }
        serde_json::json!({ "warmup_s": warmup, "rss": per })
    }

    /// The fatal fault kind in the plant's last heartbeat, if any.
    fn fatal_fault(&self) -> Option<&'static str> {
        let m = &self.procs[self.index(Role::Plant)?];
        let (_, h) = m.last_hb.as_ref()?;
        exo_shared::wire::FaultKind::ALL
            .into_iter()
            .filter(|k| k.grade() == exo_shared::wire::Grade::Fatal)
            .find(|k| h.faults[*k as usize] > 0)
            .map(|k| k.name())
    }

    fn write_summary(&self, outcome: &Outcome) -> std::io::Result<()> {
        let read = |name: &str| -> Option<serde_json::Value> {
            let p = self.dir.join("processes").join(format!("{name}.json"));
            serde_json::from_str(&std::fs::read_to_string(p).ok()?).ok()
        };
        let plant = read("plant");
        let field = |k: &str| plant.as_ref().and_then(|p| p.get(k)).cloned().unwrap_or(serde_json::Value::Null);
        let s2a = plant.as_ref().and_then(|p| p.get("sense_to_actuate_ns")).map(|v| {
            serde_json::json!({"p50": v["p50"], "p99": v["p99"], "p999": v["p999"], "max": v["max"], "count": v["count"]})
        });
        let trace = self.dir.join("trace.csv");
        let metrics = exo_shared::trace::read_trace(&trace).ok().map(|rows| {
            serde_json::to_value(Metrics::of(&rows, self.scenario.run.control_period_s, None)).expect("serialises")
        });
        let mut restarts = serde_json::Map::new();
        let mut processes = serde_json::Map::new();
        let mut warnings = Vec::new();
        for m in &self.procs {
            restarts.insert(m.decl.name.clone(), m.restarts.into());
            if let Some(v) = read(&m.decl.name) {
                if let Some(w) = v.pointer("/rt/warnings").and_then(|w| w.as_array()) {
                    warnings.extend(w.iter().filter_map(|x| x.as_str()).map(|x| format!("{}: {x}", m.decl.name)));
                }
                processes.insert(m.decl.name.clone(), v);
            }
        }
        for w in &warnings {
            say(&format!("warning: {w}"));
        }
        let summary = serde_json::json!({
            "run_dir": self.dir.display().to_string(),
            "prefix": self.o.prefix,
            "controller": self.scenario.run.controller.name(),
            "patient": self.scenario.run.patient,
            "duration_s": self.scenario.run.duration_s,
            "mode": if self.o.lockstep { "lockstep" } else { "realtime" },
            "exit": outcome.name(),
            "exit_code": outcome.code(),
            "message": outcome.message(),
            "cycles": field("cycles"),
            "in_time": field("in_time"),
            "misses": field("misses"),
            "sense_to_actuate_ns": s2a,
            "safe_mode_entries": field("safe_mode_entries"),
            "faults": field("faults"),
            "rearms": field("rearms"),
            "mode_cycles": field("mode_cycles"),
            "restarts": restarts,
            "metrics": metrics,
            "stop_order": self.stop_order.iter().map(|(n, t)| serde_json::json!({"process": n, "at_s": t})).collect::<Vec<_>>(),
            "stalls": self.stalls,
            "soak": if self.o.soak { self.soak_report() } else { serde_json::Value::Null },
            "rt_warnings": warnings,
            "wall_time_s": self.t0.elapsed().as_secs_f64(),
            "processes": processes,
        });
        if self.o.soak {
            let mut csv = String::from("t_s,process,rss_kb\n");
            for (t, n, kb) in &self.rss {
                csv.push_str(&format!("{t:.3},{n},{kb}\n"));
            }
            std::fs::write(self.dir.join("soak_rss.csv"), csv)?;
            say(&format!(
                "soak: {} s, misses {}, restarts {}, memory {}",
                self.scenario.run.duration_s, summary["misses"], summary["restarts"], summary["soak"]["rss"]
            ));
        }
        exo_shared::stage::write_summary(&self.dir.join("summary.json"), &summary)
    }
}
