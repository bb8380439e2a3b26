//! `exo-supervisor`: the engine behind `services/supervise` (use the script: it builds
//! the binaries first and passes the declaration).
//!
//!   services/supervise [--scenario FILE] [--controller apc|lqr|lqr-paper|aansmc]
//!                      [--patient P] [--duration-s S] [--lockstep] [--monitor]
//!                      [--remote [tcp/ADDR:PORT]]
//!                      [--out DIR] [--prefix P] [--help]
//!
//! Exit codes: see `exo_services::supervisor` (0 completed or stopped in order, 1
//! failure, 2 bad input — nothing started, 3 a process not ready, 4 crash loop, 5 the
//! plant ended abnormally).

use clap::Parser;
use exo_services::supervisor::{Options, supervise};
use exo_shared::params::ControllerKind;
use exo_shared::services::{DEFAULT_PREFIX, DEFAULT_REMOTE_ENDPOINT};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "supervise",
    version,
    about = "Launch the exo-aan pipeline (plant, observer, controller; optional live monitor) from its declaration",
    after_help = "Writes DIR/trace.csv, DIR/summary.json and DIR/logs/ (one log per process); prints DIR at the end.\n\
                  Exit codes: 0 completed or stopped by SIGINT/SIGTERM in order, 1 supervisor failure, 2 bad\n\
                  command line / declaration / scenario (nothing started), 3 a process did not start or become\n\
                  ready, 4 a stage died more often than its restart policy allows, 5 the plant ended abnormally."
)]
struct Cli {
    /// Scenario TOML [default: built-in defaults, APC, patient 0.70, 30 s].
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Tracking law (overrides the scenario).
    #[arg(long, value_parser = ControllerKind::parse_flag)]
    controller: Option<ControllerKind>,
    /// Patient participation p in [0, 1] (overrides the scenario).
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    patient: Option<f64>,
    /// Simulated duration, s (overrides the scenario).
    #[arg(long = "duration-s", value_name = "S", allow_negative_numbers = true)]
    duration_s: Option<f64>,
    /// Lock-step instead of real time: as fast as the IPC allows, bit-identical to exo-sim.
    #[arg(long)]
    lockstep: bool,
    /// Start the live monitor in the foreground once the loop runs.
    #[arg(long)]
    monitor: bool,
    /// Export the run to other hosts over Zenoh (read-only for them): start the tunnel,
    /// listening on ENDPOINT [default: tcp/127.0.0.1:7447, this host only]; watch with
    /// `exo-monitor --remote ENDPOINT` there.
    #[arg(long, value_name = "ENDPOINT", num_args = 0..=1, default_missing_value = DEFAULT_REMOTE_ENDPOINT)]
    remote: Option<String>,
    /// Soak: a long real-time run (default 1 h) without a trace, reporting misses by
    /// kind, restarts and each process's memory (peak RSS, growth after warm-up).
    #[arg(long)]
    soak: bool,
    /// Run directory [default: a new runs/<UTC yyyymmdd-hhmmss>].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Run prefix (attach a monitor with `exo-monitor --prefix P`).
    #[arg(long, default_value = DEFAULT_PREFIX)]
    prefix: String,
    /// The process-set declaration.
    #[arg(long, value_name = "FILE", env = "EXO_PIPELINE_DECLARATION", default_value = "services/pipeline.toml")]
    declaration: PathBuf,
    /// Directory of the binaries [default: this executable's directory].
    #[arg(long, value_name = "DIR")]
    bin_dir: Option<PathBuf>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let bin_dir = cli.bin_dir.clone().unwrap_or_else(|| {
        std::env::current_exe().ok().and_then(|e| e.parent().map(PathBuf::from)).unwrap_or_else(|| PathBuf::from("."))
    });
    let (outcome, dir) = supervise(Options {
        declaration: cli.declaration,
        scenario: cli.scenario,
        controller: cli.controller,
        patient: cli.patient,
        duration_s: cli.duration_s,
        lockstep: cli.lockstep,
        monitor: cli.monitor,
        remote: cli.remote,
        soak: cli.soak,
        out: cli.out,
        prefix: cli.prefix,
        bin_dir,
    });
    if let Some(m) = outcome.message() {
        eprintln!("supervise: {m}");
    }
    if let Some(d) = dir {
        let summary = d.join("summary.json");
        if summary.exists() {
            if let Some(line) = one_line(&summary) {
                println!("{line}");
            }
            println!("run directory: {}", d.display());
        }
    }
    ExitCode::from(outcome.code())
}

/// A one-line digest of summary.json for the terminal.
fn one_line(path: &std::path::Path) -> Option<String> {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
    let rms = v
        .pointer("/metrics/exo_err_rms")
        .and_then(|m| m.as_array())
        .map(|a| a.iter().filter_map(|x| x.as_f64()).map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(" / "));
    let misses: u64 = v["misses"].as_object().map_or(0, |m| m.values().filter_map(|x| x.as_u64()).sum());
    Some(format!(
        "{}: {} cycles, {} misses, {} safe-mode entries, sense→actuate p99 {} µs, exo err RMS {} rad",
        v["exit"].as_str().unwrap_or("?"),
        v["cycles"],
        misses,
        v["safe_mode_entries"],
        v.pointer("/sense_to_actuate_ns/p99").and_then(|x| x.as_u64()).map_or("—".into(), |x| (x / 1000).to_string()),
        rms.unwrap_or_else(|| "—".into())
    ))
}
