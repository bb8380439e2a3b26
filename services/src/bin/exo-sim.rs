//! `exo-sim`: the in-process closed loop (no IPC) and the paper's controller matrix.
//!
//!   exo-sim run --controller apc --patient 0.35 --duration-s 10 [--config FILE]
//!               [--trace TRACE.csv] [--metrics METRICS.json]
//!   exo-sim matrix --out DIR [--config FILE] [--duration-s 10] [--traces]
//!
//! Exit codes: 0 success (a diverged run is a result, not an error), 1 a run could not
//! be made or a file could not be written, 2 bad command line or scenario.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use exo_services::sim::{PAPER_PATIENTS, matrix_table, simulate};
use exo_shared::metrics::{MetricsFile, RunRecord};
use exo_shared::params::{ControllerKind, Scenario};
use exo_shared::trace::write_trace;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(name = "exo-sim", version, about = "In-process closed loop of the AAN exoskeleton controller (no IPC)")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// One closed-loop run.
    Run {
        /// Tracking law: apc, lqr, lqr-paper or aansmc [default: the scenario's, apc].
        #[arg(long, value_parser = parse_controller)]
        controller: Option<ControllerKind>,
        /// Patient participation p in [0, 1] [default: the scenario's, 0.70].
        #[arg(long, allow_negative_numbers = true)]
        patient: Option<f64>,
        /// Simulated duration, s [default: the scenario's, 10].
        #[arg(long = "duration-s", allow_negative_numbers = true)]
        duration_s: Option<f64>,
        /// Scenario TOML file [default: the built-in defaults of MODEL.md].
        #[arg(long)]
        config: Option<PathBuf>,
        /// Write the trace CSV here.
        #[arg(long)]
        trace: Option<PathBuf>,
        /// Write the metrics JSON here.
        #[arg(long)]
        metrics: Option<PathBuf>,
    },
    /// The paper's matrix: 4 controllers × patient 0.35 / 0.70 / 1.00.
    Matrix {
        /// Output directory (metrics.json, table.md, and traces/ with --traces).
        #[arg(long)]
        out: PathBuf,
        /// Scenario TOML file for everything but controller and patient.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Simulated duration of each run, s.
        #[arg(long = "duration-s", default_value_t = 10.0, allow_negative_numbers = true)]
        duration_s: f64,
        /// Also write every run's trace to DIR/traces/<controller>_p<patient>.csv.
        #[arg(long)]
        traces: bool,
    },
}

fn parse_controller(s: &str) -> Result<ControllerKind, String> {
    ControllerKind::from_name(s)
        .ok_or_else(|| format!("unknown controller `{s}` (allowed: apc, lqr, lqr-paper, aansmc)"))
}

/// A usage error: exit code 2.
#[derive(Debug)]
struct Usage(String);

fn load(config: Option<&Path>) -> std::result::Result<Scenario, Usage> {
    match config {
        Some(p) => Scenario::from_file(p).map_err(|e| Usage(e.to_string())),
        None => Ok(Scenario::default()),
    }
}

fn checked(s: Scenario) -> std::result::Result<Scenario, Usage> {
    s.validate().map_err(|e| Usage(e.to_string()))?;
    Ok(s)
}

/// An output file's directory must exist before any work starts (nothing written half).
fn check_writable(flag: &str, path: &Path) -> std::result::Result<(), Usage> {
    exo_shared::stage::check_output_path(flag, path).map_err(Usage)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Cmd::Run { controller, patient, duration_s, config, trace, metrics } => {
            run(controller, patient, duration_s, config.as_deref(), trace.as_deref(), metrics.as_deref())
        }
        Cmd::Matrix { out, config, duration_s, traces } => matrix(&out, config.as_deref(), duration_s, traces),
    };
    match result {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(Usage(msg))) => {
            eprintln!("exo-sim: {msg}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("exo-sim: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run(
    controller: Option<ControllerKind>,
    patient: Option<f64>,
    duration_s: Option<f64>,
    config: Option<&Path>,
    trace: Option<&Path>,
    metrics: Option<&Path>,
) -> Result<std::result::Result<(), Usage>> {
    if let Err(e) = exo_shared::params::check_run_flags(patient, duration_s) {
        return Ok(Err(Usage(e)));
    }
    let mut s = match load(config) {
        Ok(s) => s,
        Err(u) => return Ok(Err(u)),
    };
    if let Some(c) = controller {
        s.run.controller = c;
    }
    if let Some(p) = patient {
        s.run.patient = p;
    }
    if let Some(d) = duration_s {
        s.run.duration_s = d;
    }
    let s = match checked(s) {
        Ok(s) => s,
        Err(u) => return Ok(Err(u)),
    };
    for (flag, p) in [("--trace", trace), ("--metrics", metrics)] {
        if let Some(p) = p
            && let Err(u) = check_writable(flag, p)
        {
            return Ok(Err(u));
        }
    }
    let started = std::time::Instant::now();
    let r = simulate(&s)?;
    let elapsed = started.elapsed().as_secs_f64();
    if let Some(path) = trace {
        write_trace(path, &r.rows).with_context(|| format!("writing {}", path.display()))?;
    }
    let file = MetricsFile { runs: vec![r.record(&s)] };
    if let Some(path) = metrics {
        std::fs::write(path, serde_json::to_string_pretty(&file)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    let m = &r.metrics;
    let fmt = |v: Option<[f64; 2]>| v.map_or("—".to_owned(), |[h, k]| format!("hip {h:.5}, knee {k:.5}"));
    println!(
        "{} patient {:.2}: {} samples in {:.3} s ({:.0} steps/s)",
        s.run.controller,
        s.run.patient,
        r.rows.len(),
        elapsed,
        r.rows.len() as f64 / elapsed
    );
    println!("  exo tracking error RMS (t ≥ 1 s) [rad]: {}", fmt(m.exo_err_rms));
    println!("  wearer error RMS [rad]:                 {}", fmt(m.human_err_rms));
    println!("  HTMO error RMS [N·m]:                   {}", fmt(m.htmo_err_rms));
    println!("  τ_con step RMS (chatter) [N·m]:         {}", fmt(m.tau_con_step_rms));
    if let Some(stop) = &r.stop {
        println!("  stopped early: {stop}");
    }
    Ok(Ok(()))
}

fn matrix(out: &Path, config: Option<&Path>, duration_s: f64, traces: bool) -> Result<std::result::Result<(), Usage>> {
    if let Err(e) = exo_shared::params::check_run_flags(None, Some(duration_s)) {
        return Ok(Err(Usage(e)));
    }
    if out.exists() && !out.is_dir() {
        return Ok(Err(Usage(format!("--out {}: exists and is not a directory", out.display()))));
    }
    let base = match load(config) {
        Ok(s) => s,
        Err(u) => return Ok(Err(u)),
    };
    let mut scenarios = Vec::new();
    for c in ControllerKind::ALL {
        for p in PAPER_PATIENTS {
            let mut s = base.clone();
            s.run.controller = c;
            s.run.patient = p;
            s.run.duration_s = duration_s;
            match checked(s) {
                Ok(s) => scenarios.push(s),
                Err(u) => return Ok(Err(u)),
            }
        }
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let trace_dir = out.join("traces");
    if traces {
        std::fs::create_dir_all(&trace_dir).with_context(|| format!("creating {}", trace_dir.display()))?;
    }
    // Two workers: the machine has two cores and the runs are independent.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<std::sync::Mutex<Option<Result<RunRecord>>>> =
        scenarios.iter().map(|_| std::sync::Mutex::new(None)).collect();
    let total = scenarios.len();
    std::thread::scope(|scope| {
        for _ in 0..2 {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(s) = scenarios.get(i) else { break };
                    let r = simulate(s).map_err(anyhow::Error::from).and_then(|run| {
                        let mut rec = run.record(s);
                        if traces {
                            let name = format!("{}_p{:03}.csv", s.run.controller, (s.run.patient * 100.0).round());
                            let path = trace_dir.join(&name);
                            write_trace(&path, &run.rows).with_context(|| format!("writing {}", path.display()))?;
                            rec.trace = Some(format!("traces/{name}"));
                        }
                        Ok(rec)
                    });
                    if let Ok(rec) = &r {
                        let e =
                            rec.metrics.exo_err_rms.map_or("—".to_owned(), |[h, k]| format!("{h:.4} / {k:.4} rad"));
                        let d = rec.metrics.diverged_at_s.map_or(String::new(), |t| format!(", diverged at {t:.3} s"));
                        eprintln!(
                            "[{:>2}/{total}] {:<9} p = {:.2}: exo err RMS {e}{d}",
                            i + 1,
                            rec.controller.name(),
                            rec.patient
                        );
                    }
                    *results[i].lock().expect("no worker panics while holding it") = Some(r);
                }
            });
        }
    });
    let mut file = MetricsFile::default();
    for r in results {
        file.runs.push(r.into_inner().expect("worker finished").expect("every run was made")?);
    }
    std::fs::write(out.join("metrics.json"), serde_json::to_string_pretty(&file)? + "\n")?;
    std::fs::write(out.join("table.md"), matrix_table(&file))?;
    println!("wrote {}/metrics.json and {}/table.md", out.display(), out.display());
    Ok(Ok(()))
}
