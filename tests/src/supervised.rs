//! A supervised run of a test: `exo-supervisor` with a unique prefix and run directory,
//! stopped and cleaned up on drop.

use crate::{Child, bin, bin_dir, spawn, unique_prefix};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// `services/pipeline.toml`, the declaration `services/supervise` uses.
pub fn shipped_declaration() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().join("services/pipeline.toml")
}

/// One supervised run (`exo-supervisor`, what `services/supervise` runs): its prefix, work directory (scenario, supervisor log) and run
/// directory; the supervisor is stopped (SIGTERM, then SIGKILL) and the run's iceoryx2
/// leftovers removed on drop.
#[derive(Debug)]
pub struct Supervised {
    /// The run's unique iceoryx2 prefix.
    pub prefix: String,
    /// The test's work directory (scenario, supervisor log), removed on success.
    pub work: PathBuf,
    /// The run directory (`--out`).
    pub out: PathBuf,
    /// The supervisor, once started.
    pub proc: Option<Child>,
}

impl Supervised {
    /// A run named `name`: a unique prefix and a fresh work directory.
    pub fn new(name: &str) -> Self {
        let prefix = unique_prefix(name);
        let work = std::env::temp_dir().join(format!("exo-aan-sv-{prefix}"));
        let _ = std::fs::remove_dir_all(&work);
        std::fs::create_dir_all(&work).unwrap();
        Self { out: work.join("run"), prefix, work, proc: None }
    }

    /// Writes `text` as the work directory's scenario file.
    pub fn scenario(&self, text: &str) -> PathBuf {
        let p = self.work.join("scenario.toml");
        std::fs::write(&p, text).unwrap();
        p
    }

    /// Starts the supervisor with the shipped declaration and the built binaries.
    pub fn start(&mut self, args: &[&str]) {
        self.start_with(args, &shipped_declaration(), &bin_dir());
    }

    /// Starts the supervisor with `args`, this run's prefix and run directory, a
    /// declaration and a binary directory.
    pub fn start_with(&mut self, args: &[&str], declaration: &Path, bins: &Path) {
        let mut all: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        all.extend([
            "--prefix".into(),
            self.prefix.clone(),
            "--out".into(),
            self.out.display().to_string(),
            "--declaration".into(),
            declaration.display().to_string(),
            "--bin-dir".into(),
            bins.display().to_string(),
        ]);
        self.proc = Some(spawn("supervisor", &bin("exo-supervisor"), &all, &self.work.join("supervisor.log")));
    }

    /// Whether the supervisor still runs.
    pub fn running(&mut self) -> bool {
        self.proc.as_mut().is_some_and(Child::running)
    }

    /// Its exit code, waiting at most `timeout` (panics with the log after that).
    pub fn wait(&mut self, timeout: Duration) -> i32 {
        let st = self.proc.as_mut().unwrap().wait_timeout(timeout);
        st.and_then(|s| s.code()).unwrap_or_else(|| panic!("supervisor did not finish in {timeout:?}\n{}", self.log()))
    }

    /// The supervisor's log.
    pub fn log(&self) -> String {
        std::fs::read_to_string(self.work.join("supervisor.log")).unwrap_or_default()
    }

    /// A stage's log in the run directory.
    pub fn stage_log(&self, name: &str) -> String {
        std::fs::read_to_string(self.out.join("logs").join(format!("{name}.log"))).unwrap_or_default()
    }

    /// The supervisor's log and the tail of every stage's log, for failure messages.
    pub fn logs(&self) -> String {
        let mut s = format!("--- supervisor ---\n{}", self.log());
        for name in ["plant", "controller", "observer"] {
            let log = self.stage_log(name);
            let tail: Vec<&str> = log.lines().rev().take(40).collect();
            s.push_str(&format!("\n--- {name} (last 40 lines) ---\n"));
            for l in tail.iter().rev() {
                s.push_str(l);
                s.push('\n');
            }
        }
        s
    }

    /// The run directory's `summary.json`.
    pub fn summary(&self) -> serde_json::Value {
        let text = std::fs::read_to_string(self.out.join("summary.json"))
            .unwrap_or_else(|e| panic!("summary.json: {e}\n{}", self.logs()));
        serde_json::from_str(&text).unwrap()
    }

    /// `processes/<name>.json` (the last instance of a restarted process).
    pub fn process(&self, name: &str) -> serde_json::Value {
        let p = self.out.join("processes").join(format!("{name}.json"));
        let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}\n{}", p.display(), self.logs()));
        serde_json::from_str(&text).unwrap()
    }

    /// The pid the supervisor reported for the latest start of `name`.
    pub fn pid_of(&self, name: &str) -> Option<u32> {
        self.log()
            .lines()
            .filter_map(|l| {
                let rest = l
                    .split(&format!("started {name} (pid "))
                    .nth(1)
                    .or_else(|| l.split(&format!("restarted {name} (pid ")).nth(1))?;
                rest.split(')').next()?.parse().ok()
            })
            .next_back()
    }

    /// How often the supervisor logged a restart of `name`.
    pub fn restarts_logged(&self, name: &str) -> usize {
        self.log().matches(&format!("restarted {name} (pid ")).count()
    }
}

impl Drop for Supervised {
    fn drop(&mut self) {
        if let Some(p) = self.proc.as_mut() {
            p.stop(Duration::from_secs(20));
        }
        let _ = exo_shared::ipc::remove_run_leftovers(&self.prefix);
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.work);
        }
    }
}
