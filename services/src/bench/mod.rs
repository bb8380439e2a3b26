//! The latency benchmark behind `services/bench`: the real pipeline against its floors
//! and another transport, in one run, with ratios and goal verdicts.
//!
//! ```text
//! services/bench [--quick] [--out DIR]      (the script builds, then runs exo-bench)
//!   → DIR/BENCHMARKS.md   tables, ratios, goal verdicts with reasons, how to reproduce
//!   → DIR/latency.json    every figure (schema in [`report`])
//!   → DIR/latency_cdf.png the CDFs of the key configurations, floors and UDS ([`plot`])
//!   → DIR/raw/<configuration>/<process>.{json,log}   what every process said
//! ```
//!
//! - [`plan`]: which configurations, in which order, for how long (the 10-minute budget:
//!   60 s for the key configurations, 7 s for the rest of the factorial);
//! - [`run`]: starts each configuration's processes, stops them by pid, reads their
//!   summaries; holds the machine-wide lock of the multi-process tests throughout;
//! - [`node`]: the benchmark's own processes (`exo-bench-node`): the pipeline's stages
//!   over Unix datagrams ([`uds`]), the bare iceoryx2 chain, the bare timer, the stages as
//!   function calls, a read-only attach, the built-in stressor;
//! - [`report`], [`plot`]: `latency.json`, `BENCHMARKS.md`, `latency_cdf.png`;
//! - [`stats`]: percentiles and CDF points.
//!
//! Exit codes of `exo-bench`: 0 the report was written (goals missed are results, not
//! errors; a configuration that failed is named in the report), 1 the report could not
//! be written or the run was interrupted, 2 bad command line or declaration.

pub mod futex_chain;
pub mod node;
pub mod plan;
pub mod plot;
pub mod report;
pub mod run;
pub mod stats;
pub mod uds;

use crate::declaration::Declaration;
use exo_shared::child::{LOCK_PATH, Lock};
use plan::{Durations, Placement, names};
use std::path::PathBuf;
use std::time::Instant;

/// The command line of `exo-bench`.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "exo-bench",
    version,
    about = "The exo-aan pipeline latency benchmark (use services/bench, which builds first)"
)]
pub struct BenchArgs {
    /// Shrink every configuration (≤ 1 minute in all): a smoke test, not a measurement.
    #[arg(long)]
    pub quick: bool,
    /// Output directory (created; must be empty) [default: runs/bench-<UTC yyyymmdd-hhmmss>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Directory of the release binaries [default: this executable's directory].
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
    /// The supervisor's declaration, whose placement is "the default".
    #[arg(long, value_name = "FILE", default_value = "services/pipeline.toml", env = "EXO_PIPELINE_DECLARATION")]
    pub declaration: PathBuf,
    /// CPU stressor of the stressed configurations.
    #[arg(long, value_enum, default_value = "auto")]
    pub stressor: run::StressorChoice,
    /// The criterion executable of the control-step benchmark (`cargo bench -p exo-tests
    /// --bench control_step --no-run` builds it; the script passes it) [default: time the
    /// step in process].
    #[arg(long, value_name = "FILE")]
    pub criterion_exe: Option<PathBuf>,
    /// Do not take the machine-wide lock of the multi-process tests.
    #[arg(long)]
    pub no_lock: bool,
    /// Only the configurations whose name contains this (development aid).
    #[arg(long, value_name = "TEXT")]
    pub only: Option<String>,
}

fn default_out() -> PathBuf {
    let stamp = humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string();
    let stamp: String = stamp.chars().filter(|c| c.is_ascii_digit() || *c == 'T').collect::<String>().replace('T', "-");
    let base = PathBuf::from("runs").join(format!("bench-{stamp}"));
    if !base.exists() {
        return base;
    }
    (1..).map(|i| PathBuf::from("runs").join(format!("bench-{stamp}-{i}"))).find(|p| !p.exists()).expect("a free name")
}

/// Runs the benchmark; returns the exit code.
pub fn main(args: BenchArgs) -> u8 {
    let started = Instant::now();
    let started_utc = humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string();
    let decl = match Declaration::from_file(&args.declaration) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("bench: {e}");
            return 2;
        }
    };
    let out = args.out.clone().unwrap_or_else(default_out);
    if out.exists() && std::fs::read_dir(&out).map(|mut d| d.next().is_some()).unwrap_or(true) {
        eprintln!("bench: --out {}: the directory exists and is not empty", out.display());
        return 2;
    }
    let bin_dir = args.bin_dir.clone().unwrap_or_else(|| {
        std::env::current_exe().ok().and_then(|p| p.parent().map(PathBuf::from)).unwrap_or_else(|| PathBuf::from("."))
    });
    for b in ["exo-plant", "exo-observer", "exo-controller", "exo-bench-node"] {
        if !bin_dir.join(b).is_file() {
            eprintln!("bench: {} not found in {} (cargo build --release --bins)", b, bin_dir.display());
            return 2;
        }
    }
    if let Err(e) = exo_shared::shutdown::install() {
        eprintln!("bench: installing the signal handler: {e}");
        return 1;
    }
    let opts = run::Options {
        quick: args.quick,
        out: out.clone(),
        bin_dir,
        declaration: args.declaration.clone(),
        stressor: args.stressor,
        criterion_exe: args.criterion_exe.clone(),
        take_lock: !args.no_lock,
        only: args.only.clone(),
    };
    let waiting = format!("bench: waiting for {LOCK_PATH} (a multi-process test or another benchmark runs)");
    let lock = if opts.take_lock { Lock::machine_unless_held(Some(&waiting)) } else { Ok(Lock::none()) };
    let _lock = match lock {
        Ok(l) => l,
        Err(e) => {
            eprintln!("bench: {e}");
            return 1;
        }
    };
    let machine = run::machine();
    let mut bench = match run::Bench::new(opts.clone(), &decl) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("bench: {e}");
            return 1;
        }
    };
    let durations = if args.quick { Durations::quick() } else { Durations::full() };
    let default = Placement::default_of(&decl);
    let mut configs = plan::plan(&default, &durations);
    if let Some(only) = &args.only {
        configs.retain(|c| c.name.contains(only.as_str()));
    }
    let planned: f64 = configs.iter().filter(|c| c.same_as.is_none()).map(|c| c.duration_s).sum();
    eprintln!(
        "bench: {} configurations ({} measured, {planned:.0} s of measurement), output {}",
        configs.len(),
        configs.iter().filter(|c| c.same_as.is_none()).count(),
        out.display()
    );
    let mut outcomes = Vec::new();
    let mut stressor = None;
    for c in &configs {
        if exo_shared::shutdown::termination_requested() {
            break;
        }
        if c.stress && stressor.is_none() {
            match bench.start_stressor() {
                Ok(k) => {
                    eprintln!("bench: stressor: {k}");
                    stressor = Some(k);
                }
                Err(e) => {
                    eprintln!("bench: the stressor did not start: {e}");
                    stressor = Some(format!("failed: {e}"));
                }
            }
        }
        if c.same_as.is_some() {
            outcomes.push(run::Outcome {
                config: c.clone(),
                summaries: Default::default(),
                error: None,
                wall_s: 0.0,
                cpu_busy_pct: Vec::new(),
                cpu_steal_pct: Vec::new(),
                monitor: None,
                stressor: None,
            });
            continue;
        }
        let t = Instant::now();
        let o = bench.run(c);
        let f = report::figures(&o);
        eprintln!(
            "bench: {:<40} p50 {:>7} p99 {:>7} max {:>8} µs, {:>6.0} misses/10^6, {:.1} s{}",
            c.name,
            report::fmt_us(f.p.p50 as f64),
            report::fmt_us(f.p.p99 as f64),
            report::fmt_us(f.p.max as f64),
            f.mpm(),
            t.elapsed().as_secs_f64(),
            o.error.as_ref().map_or(String::new(), |e| format!("  FAILED: {e}"))
        );
        outcomes.push(o);
    }
    bench.stop_stressor();
    if exo_shared::shutdown::termination_requested() {
        eprintln!("bench: interrupted; no report written ({} has the raw summaries)", out.join("raw").display());
        return 1;
    }
    let lockstep = bench.lockstep(&default, &durations);
    eprintln!(
        "bench: lock-step {} steps/s",
        lockstep["steps_per_s"].as_f64().map_or("—".into(), |v| format!("{v:.0}"))
    );
    let math_step = bench.math_step();
    eprintln!("bench: math step: {}", math_step["source"].as_str().unwrap_or(""));
    let command = if args.quick { "services/bench --quick" } else { "services/bench" };
    let info = report::RunInfo {
        quick: args.quick,
        durations,
        machine,
        stressor: stressor.clone(),
        monitor: bench.monitor_kind().map(str::to_owned),
        started_utc,
        wall_s: started.elapsed().as_secs_f64(),
        math_step,
        lockstep,
        command: command.into(),
    };
    let rep = report::build(&outcomes, &info);
    let lines = figure_lines(&rep.json);
    let title = format!(
        "exo-aan sense→actuate latency, {}{}",
        machine_title(&rep.json),
        if args.quick { " (--quick: not a measurement)" } else { "" }
    );
    let mut json = rep.json;
    let mut markdown = rep.markdown;
    match plot::write(&out.join("latency_cdf.png"), &title, &lines) {
        Ok(true) => {}
        Ok(false) => markdown.push_str(&format!(
            "- The figure has no text: the font {} is missing (Debian fonts-dejavu-core).\n",
            plot::FONT
        )),
        Err(e) => {
            eprintln!("bench: {e}");
            return 1;
        }
    }
    json["wall_s"] = started.elapsed().as_secs_f64().into();
    let write = |name: &str, text: String| std::fs::write(out.join(name), text).map_err(|e| format!("{name}: {e}"));
    if let Err(e) = write("latency.json", serde_json::to_string_pretty(&json).expect("JSON") + "\n")
        .and_then(|_| write("BENCHMARKS.md", markdown))
    {
        eprintln!("bench: {e}");
        return 1;
    }
    eprintln!(
        "bench: wrote {}/BENCHMARKS.md, latency.json, latency_cdf.png in {:.0} s",
        out.display(),
        started.elapsed().as_secs_f64()
    );
    println!("{}", out.display());
    0
}

/// The lines of `latency_cdf.png`: (configuration, legend, dashed = a floor), every key
/// configuration and every idle floor.
const PLOTTED: &[(&str, &str, bool)] = &[
    (names::DEFAULT_IDLE, "iceoryx2 pipeline, futex events", false),
    (names::MONITOR, "  … with the monitor attached", false),
    (names::DEFAULT_STRESS, "  … under the CPU stressor", false),
    (names::UDS_IDLE, "UDS pipeline", false),
    (names::IOX_BUSY, "iceoryx2 pipeline, busy-poll", false),
    (names::UDS_BUSY, "UDS pipeline, busy-poll", false),
    (names::FLOOR_A, "floor (a): compute only", true),
    (names::FLOOR_B, "floor (b): bare iceoryx2 chain", true),
    (names::FLOOR_C, "floor (c): timer wake-up lateness", true),
    (names::IOX_SOCKET, "iceoryx2 pipeline, socket events", false),
    (names::FLOOR_D, "floor (d): bare futex chain", true),
];

/// The figure's lines ([`PLOTTED`]) from a report's `latency.json`; a configuration
/// without a CDF (not run) is left out.
fn figure_lines(json: &serde_json::Value) -> Vec<plot::Line> {
    let mut lines = Vec::new();
    for &(n, label, dashed) in PLOTTED {
        let c = &json["configurations"][n];
        let Some(pts) = c["cdf"].as_array() else { continue };
        let points: Vec<(f64, u64)> =
            pts.iter().filter_map(|p| Some((p.get(0)?.as_f64()?, p.get(1)?.as_u64()?))).collect();
        let count = c["percentiles"]["count"].as_u64().unwrap_or(0);
        lines.push(plot::Line { label: label.into(), points, count, dashed });
    }
    lines
}

fn machine_title(j: &serde_json::Value) -> String {
    format!(
        "{} vCPU, Linux {}",
        j["machine"]["nproc"].as_u64().unwrap_or(0),
        j["machine"]["kernel"].as_str().unwrap_or("?")
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::plan::{Durations, What, plan, sample_default};

    /// The figure shows every key configuration and every idle floor of the full plan
    /// (the futex chain and the socket-events pipeline among them), and only
    /// configurations the plan runs.
    #[test]
    fn the_figure_plots_every_key_configuration_and_idle_floor() {
        let p = plan(&sample_default(), &Durations::full());
        let plotted: Vec<&str> = PLOTTED.iter().map(|l| l.0).collect();
        for name in &plotted {
            assert!(p.iter().any(|c| c.name == *name), "{name} is plotted but never run");
        }
        let floor = |w: &What| matches!(w, What::Compute | What::Chain | What::Timer | What::FutexChain);
        for c in p.iter().filter(|c| c.key || (floor(&c.what) && !c.stress)) {
            assert!(plotted.contains(&c.name.as_str()), "{} is not in the figure", c.name);
        }
        // Floors are dashed, pipelines solid.
        for (name, _, dashed) in PLOTTED {
            let c = p.iter().find(|c| c.name == *name).unwrap();
            assert_eq!(*dashed, floor(&c.what), "{name}");
        }
    }
}
