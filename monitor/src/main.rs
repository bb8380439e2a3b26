//! `exo-monitor`: looks at the exo-aan loop from outside.
//!
//!   exo-monitor report (--trace FILE... | --matrix METRICS.json) --out DIR [--font FILE.ttf]
//!
//! Exit codes: 0 success; 1 a failure while making the output (a file could not be
//! written, a figure could not be drawn, the default font is not installed); 2 bad
//! command line or input (missing or unreadable file, nothing to plot, output directory
//! not writable, bad --font).

mod cli;

use clap::Parser;
use cli::{Cli, Command};
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Report(args)) => report(args),
        None => {
            eprintln!("exo-monitor: give a subcommand: `exo-monitor report --help` (the live view is not built yet)");
            ExitCode::from(2)
        }
    }
}

fn report(args: cli::ReportArgs) -> ExitCode {
    let cfg = args.into_config();
    let started = std::time::Instant::now();
    match exo_monitor::report::run(&cfg) {
        Ok(summary) => {
            for f in &summary.files {
                println!("wrote {}", f.display());
            }
            println!(
                "report: {} runs, {} figures in {:.2} s",
                summary.runs.len(),
                summary.figures.len(),
                started.elapsed().as_secs_f64()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("exo-monitor: {e}");
            ExitCode::from(if e.is_bad_input() { 2 } else { 1 })
        }
    }
}
