//! The tunnel of `--remote`: `exo-tunnel export` beside the loop, so that monitors on other
//! hosts can watch (export only: it holds subscribers, no publisher, and never reads what
//! arrives). It is an ordinary process on the declaration's non-loop CPU, not on the
//! loop's critical path: no stage waits for it, and it has no heartbeat (a monitor's
//! subscriber slot is all it takes). Started first, so that it exports the services as
//! the stages create them, restarted by its policy, and stopped first.

use crate::declaration::ProcessDecl;
use std::path::Path;
use std::time::Duration;

/// A tunnel still running this long after its start counts as started (a refused
/// endpoint, e.g. a port in use, ends it at once).
pub const STARTED_AFTER: Duration = Duration::from_millis(500);

/// `exo-tunnel export`'s arguments.
pub fn args(d: &ProcessDecl, prefix: &str, endpoint: &str, run_dir: &Path) -> Vec<String> {
    let mut a = vec![
        "export".to_owned(),
        "--prefix".to_owned(),
        prefix.to_owned(),
        "--listen".to_owned(),
        endpoint.to_owned(),
        "--summary".to_owned(),
        run_dir.join("processes").join(format!("{}.json", d.name)).display().to_string(),
    ];
    if let Some(c) = d.cpu {
        a.extend(["--cpu".to_owned(), c.to_string()]);
    }
    a.extend(d.args.iter().cloned());
    a
}

/// What `services/supervise` says when the tunnel binary is missing.
pub const BUILD_HINT: &str = "services/supervise --remote builds it (or: cargo build --release --manifest-path remote/Cargo.toml --target-dir target)";
