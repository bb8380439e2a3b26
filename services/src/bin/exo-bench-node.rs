//! `exo-bench-node --role ROLE`: one process of the latency benchmark (UDS stages, floors,
//! attach, stressor). See [`exo_services::bench::node`].

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    ExitCode::from(exo_services::bench::node::run(&exo_services::bench::node::NodeArgs::parse()))
}
