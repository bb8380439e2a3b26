//! `exo-bench`: the pipeline latency benchmark (run it through `services/bench`, which
//! builds the binaries first). See [`exo_services::bench`].

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    ExitCode::from(exo_services::bench::main(exo_services::bench::BenchArgs::parse()))
}
