//! `--remote ENDPOINT`: watching a loop that runs on another host. The monitor starts the
//! far side of the tunnel, `exo-tunnel import` (a process of its own: Zenoh's ≈ 300
//! crates stay out of the monitor's build), which mirrors the run's services here under
//! the same prefix; the monitor then attaches to the mirrors exactly as it attaches on
//! the loop's host. The tunnel is stopped (SIGTERM, then SIGKILL) when the monitor ends.
//!
//! The node list of the loop's host is not visible from here, so liveness comes from the
//! heartbeats alone.
//!
//! `exo-tunnel` is looked for beside `exo-monitor`; when it is missing and the monitor was
//! built from a source tree that has `remote/`, it is built there first (the release
//! profile, into the monitor's own target directory; ≈ 5 minutes on 2 cores, once).

use exo_shared::child::{Child, Output, SpawnError, Stop};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// How long a tunnel that exits at once is waited for, to report why.
const START_CHECK: Duration = Duration::from_millis(500);

/// How long the tunnel is given to exit on SIGTERM when the monitor ends.
const STOP_GRACE: Duration = Duration::from_secs(3);

/// The tunnel could not be started or stopped working.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// The endpoint is not `tcp/IP:PORT`.
    #[error("--remote: {0}")]
    Endpoint(String),
    /// No `exo-tunnel` and no source tree to build it from.
    #[error(
        "--remote needs exo-tunnel beside exo-monitor ({}); build it with `cargo build --release --manifest-path remote/Cargo.toml --target-dir target` in the exo-aan source tree",
        .0.display()
    )]
    Missing(PathBuf),
    /// Building it failed.
    #[error("building exo-tunnel failed ({0}); see the cargo output above")]
    Build(String),
    /// Finding or building it failed.
    #[error("exo-tunnel: {0}")]
    Io(#[from] std::io::Error),
    /// Starting it (or opening its log) failed.
    #[error("exo-tunnel: {0}")]
    Spawn(#[from] SpawnError),
    /// It exited.
    #[error("the tunnel (exo-tunnel import) exited ({status}): {log}")]
    Exited {
        /// Its exit status.
        status: std::process::ExitStatus,
        /// The end of its log.
        log: String,
    },
}

/// The running far side of the tunnel.
#[derive(Debug)]
pub struct RemoteLink {
    child: Child,
    log: PathBuf,
    endpoint: String,
}

/// Where `exo-tunnel` is expected: beside the running binary.
fn tunnel_path() -> std::io::Result<PathBuf> {
    Ok(std::env::current_exe()?.with_file_name("exo-tunnel"))
}

/// Builds `exo-tunnel` from the source tree this monitor was built from, into `bin`'s
/// target directory.
fn build(bin: &Path) -> Result<(), RemoteError> {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("../remote/Cargo.toml");
    let target = bin.parent().and_then(Path::parent);
    let (true, Some(target)) = (manifest.is_file(), target) else {
        return Err(RemoteError::Missing(bin.to_owned()));
    };
    eprintln!(
        "exo-monitor: first use of --remote: building exo-tunnel (Zenoh and iceoryx2's link, release profile); this takes about 5 minutes on an idle 2-core machine, once"
    );
    let st = Command::new("cargo")
        .args(["build", "--release", "--quiet", "--bin", "exo-tunnel", "--manifest-path"])
        .arg(&manifest)
        .arg("--target-dir")
        .arg(target)
        .status()?;
    if !st.success() || !bin.is_file() {
        return Err(RemoteError::Build(st.to_string()));
    }
    Ok(())
}

impl RemoteLink {
    /// Starts `exo-tunnel import --prefix P --connect ENDPOINT` (on `cpu`, if given), its
    /// log in the system's temporary directory.
    pub fn start(endpoint: &str, prefix: &str, cpu: Option<usize>) -> Result<Self, RemoteError> {
        exo_shared::services::validate_endpoint(endpoint).map_err(RemoteError::Endpoint)?;
        let bin = tunnel_path()?;
        if !bin.is_file() {
            build(&bin)?;
        }
        let log = std::env::temp_dir().join(format!("exo-monitor-tunnel-{}.log", std::process::id()));
        let mut cmd = Command::new(&bin);
        cmd.args(["import", "--prefix", prefix, "--connect", endpoint]);
        if let Some(c) = cpu {
            cmd.args(["--cpu", &c.to_string()]);
        }
        let child = Child::spawn("tunnel", &mut cmd, Output::Create(&log))?;
        let mut link = Self { child, log, endpoint: endpoint.to_owned() };
        let until = Instant::now() + START_CHECK;
        while Instant::now() < until {
            link.check()?;
            std::thread::sleep(Duration::from_millis(20));
        }
        eprintln!(
            "exo-monitor: attached to {endpoint} through exo-tunnel import (pid {}, log {})",
            link.pid(),
            link.log.display()
        );
        Ok(link)
    }

    /// The tunnel's process id.
    pub fn pid(&self) -> u32 {
        self.child.pid()
    }

    /// The endpoint it connects to.
    pub fn endpoint(&self) -> &str {
        &self.endpoint
    }

    /// An error once the tunnel has exited.
    pub fn check(&mut self) -> Result<(), RemoteError> {
        let Some(status) = self.child.try_wait() else { return Ok(()) };
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let tail: Vec<&str> = text.lines().rev().take(3).collect();
        let log = tail.into_iter().rev().collect::<Vec<_>>().join(" | ");
        Err(RemoteError::Exited { status, log })
    }
}

impl Drop for RemoteLink {
    /// Stops the tunnel (SIGTERM, then SIGKILL); its log goes when it stopped on SIGTERM
    /// (a tunnel that exited by itself or had to be killed leaves its log to read).
    fn drop(&mut self) {
        if let Stop::Exited(_) = self.child.stop(STOP_GRACE) {
            let _ = std::fs::remove_file(&self.log);
        }
    }
}
