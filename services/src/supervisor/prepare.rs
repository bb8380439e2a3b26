//! Everything checked before anything starts: flags, declaration, scenario, binaries,
//! the prefix not in use, the run directory.

use super::*;

/// Everything checked before anything starts.
pub(super) struct Prepared {
    pub(super) decl: Declaration,
    pub(super) scenario: Scenario,
    pub(super) dir: PathBuf,
}

pub(super) fn prepare(o: &Options) -> Result<Prepared, String> {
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
