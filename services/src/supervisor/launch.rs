//! Starting a run: placement preflight, each process's arguments and log, the start
//! order with readiness (heartbeats), the tunnel first.

use super::{Managed, Outcome, Supervisor, say, tunnel};
use crate::declaration::{ProcessDecl, Role};
use exo_shared::child::{Child, Output};
use exo_shared::wire::StageState;
use std::os::unix::process::CommandExt;
use std::process::Command;
use std::time::{Duration, Instant};

impl Supervisor {
    /// Tries each process's placement on a short-lived thread, to warn before starting.
    pub(super) fn preflight(&self) {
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

    pub(super) fn args_for(&self, d: &ProcessDecl) -> Vec<String> {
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

    pub(super) fn spawn(&self, d: &ProcessDecl) -> Result<Child, String> {
        let mut cmd = Command::new(self.o.bin_dir.join(&d.binary));
        cmd.args(self.args_for(d));
        let log = self.dir.join("logs").join(format!("{}.log", d.name));
        let output = if d.role() == Role::Monitor {
            // Foreground: it owns the terminal.
            Output::Inherit
        } else {
            // Own process group: a Ctrl-C at the terminal reaches only the supervisor,
            // which stops the stages in the safe order.
            cmd.process_group(0);
            Output::Append(&log)
        };
        Child::spawn(&d.name, &mut cmd, output).map_err(|e| e.to_string())
    }

    pub(super) fn start_all(&mut self) -> Result<(), Outcome> {
        if self.o.remote.is_some() {
            self.start_tunnel()?;
        }
        let order: Vec<ProcessDecl> = self.decl.start_order().expect("checked").into_iter().cloned().collect();
        for d in order {
            if matches!(d.role(), Role::Monitor | Role::Tunnel) {
                continue;
            }
            if exo_shared::shutdown::termination_requested() {
                return Err(Outcome::Signal);
            }
            let child = self.spawn(&d).map_err(Outcome::NotReady)?;
            say(&format!("started {} (pid {})", d.name, child.pid()));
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
            if exo_shared::shutdown::termination_requested() {
                return Err(Outcome::Signal);
            }
            if let Some(i) = self.index(Role::Plant)
                && self.reap(i).is_some()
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
            say(&format!("monitor attached (pid {}); quitting it detaches, the run goes on", child.pid()));
            self.procs.push(Managed::new(d, child, true));
        }
        Ok(())
    }

    /// Starts the tunnel and checks that it still runs [`tunnel::STARTED_AFTER`] later.
    pub(super) fn start_tunnel(&mut self) -> Result<(), Outcome> {
        let d = self.decl.get(Role::Tunnel).cloned().expect("checked in prepare");
        let child = self.spawn(&d).map_err(Outcome::NotReady)?;
        say(&format!(
            "started tunnel (pid {}): exporting on {} (read-only for the far side)",
            child.pid(),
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
        if let Some(st) = self.reap(i) {
            return Err(Outcome::NotReady(format!(
                "the tunnel exited at start ({st}); see {}",
                self.dir.join("logs").join("tunnel.log").display()
            )));
        }
        Ok(())
    }

    pub(super) fn wait_ready(&mut self, i: usize) -> Result<(), Outcome> {
        let timeout = Duration::from_secs_f64(self.decl.supervisor.ready_timeout_s);
        let name = self.procs[i].decl.name.clone();
        while self.procs[i].started.elapsed() < timeout {
            self.drain_health();
            if self.procs[i].ready {
                say(&format!("{name} ready"));
                return Ok(());
            }
            if let Some(st) = self.reap(i) {
                return Err(Outcome::NotReady(format!(
                    "{name} exited before becoming ready ({st}); see {}",
                    self.dir.join("logs").join(format!("{name}.log")).display()
                )));
            }
            if exo_shared::shutdown::termination_requested() {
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
}
