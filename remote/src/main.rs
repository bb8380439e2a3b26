//! `exo-tunnel`: the live loop beyond one machine, over Zenoh.
//!
//! - `exo-tunnel export --prefix P [--listen tcp/ADDR:PORT]` on the loop's host (started
//!   by `services/supervise --remote`): sends every sample of the run's services to the
//!   peers and receives nothing ([`exo_remote::export`]).
//! - `exo-tunnel import --prefix P --connect tcp/ADDR:PORT` on the watching host (started
//!   by `exo-monitor --remote`): mirrors them there as local iceoryx2 services
//!   ([`exo_remote::import`]).
//!
//! Exit codes: 0 stopped by SIGINT/SIGTERM, 1 a runtime failure, 2 bad input.

use clap::{Args, Parser, Subcommand};
use exo_remote::endpoint::{Endpoint, Side, session_config};
use exo_remote::export::Exporter;
use exo_shared::rt::{self, RtConfig};
use exo_shared::services::DEFAULT_REMOTE_ENDPOINT;
use std::path::PathBuf;
use std::process::ExitCode;

/// The exo-aan tunnel.
#[derive(Parser, Debug)]
#[command(name = "exo-tunnel", version, about = "The exo-aan loop's iceoryx2 services across hosts over Zenoh")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// On the loop's host: send the run's samples to the peers, accept nothing from them.
    Export(ExportArgs),
    /// On the watching host: mirror the run's services from the loop's host.
    Import(ImportArgs),
}

#[derive(Args, Debug)]
struct Common {
    /// Run prefix (the stages' --prefix).
    #[arg(long, default_value = exo_shared::services::DEFAULT_PREFIX)]
    prefix: String,
    /// Pin to this CPU (the one the loop does not use).
    #[arg(long, value_name = "N")]
    cpu: Option<usize>,
    /// Write what was moved and the CPU time used to this JSON file at exit.
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
    /// Log filter (RUST_LOG wins).
    #[arg(long, default_value = "info,zenoh=warn,zenoh_transport=warn,zenoh_link_tcp=warn")]
    log: String,
}

#[derive(Args, Debug)]
struct ExportArgs {
    #[command(flatten)]
    common: Common,
    /// Zenoh endpoint to listen on; anything but loopback lets whoever reaches it watch.
    #[arg(long, value_name = "tcp/ADDR:PORT", default_value = DEFAULT_REMOTE_ENDPOINT)]
    listen: String,
    /// How often the run's services are read, µs.
    #[arg(long, value_name = "US", default_value_t = 1000, value_parser = clap::value_parser!(u64).range(100..=100_000))]
    poll_us: u64,
}

#[derive(Args, Debug)]
struct ImportArgs {
    #[command(flatten)]
    common: Common,
    /// Zenoh endpoint of the loop's host (its `--remote`).
    #[arg(long, value_name = "tcp/ADDR:PORT")]
    connect: String,
}

/// How often an exporter looks for the run's services while some are missing (the
/// stages create them as they start: every row after that is exported), ns.
const DISCOVERY_FAST_NS: u64 = 20_000_000;
/// How often once all are exported, ns.
const DISCOVERY_NS: u64 = 500_000_000;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let common = match &cli.command {
        Command::Export(a) => &a.common,
        Command::Import(a) => &a.common,
    };
    exo_shared::stage::init_logging(&common.log);
    let (side, text) = match &cli.command {
        Command::Export(a) => (Side::Listen, &a.listen),
        Command::Import(a) => (Side::Connect, &a.connect),
    };
    let checked = exo_shared::services::validate_prefix(&common.prefix)
        .map_err(|e| anyhow::anyhow!("--prefix: {e}"))
        .and_then(|()| Endpoint::parse(text));
    let endpoint = match checked {
        Ok(e) => e,
        Err(e) => {
            eprintln!("exo-tunnel: {e:#}");
            return ExitCode::from(2);
        }
    };
    if let Some(c) = common.cpu
        && c >= rt::online_cpus()
    {
        eprintln!("exo-tunnel: --cpu: CPU {c} does not exist ({} online)", rt::online_cpus());
        return ExitCode::from(2);
    }
    if let Err(e) = exo_shared::shutdown::install() {
        eprintln!("exo-tunnel: installing the signal handler: {e}");
        return ExitCode::from(1);
    }
    // Pinned before Zenoh starts its threads, which inherit the placement.
    let _rt = exo_shared::stage::apply_rt("exo-tunnel", &RtConfig { cpu: common.cpu, ..RtConfig::default() });
    let t0 = rt::now_ns();
    let result = match &cli.command {
        Command::Export(a) => export(a, &endpoint, side),
        Command::Import(a) => import(a, &endpoint, side),
    };
    match result {
        Ok(services) => {
            let summary = serde_json::json!({
                "side": if side == Side::Listen { "export" } else { "import" },
                "endpoint": endpoint.as_str(),
                "wall_s": (rt::now_ns() - t0) as f64 * 1e-9,
                "cpu_s": cpu_seconds(),
                "services": services,
            });
            if let Some(p) = &common.summary
                && let Err(e) = exo_shared::stage::write_summary(p, &summary)
            {
                eprintln!("exo-tunnel: writing {}: {e}", p.display());
                return ExitCode::from(1);
            }
            tracing::info!("stopped: {summary}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("exo-tunnel: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn node(prefix: &str) -> anyhow::Result<iceoryx2::node::Node<iceoryx2::prelude::ipc::Service>> {
    Ok(exo_shared::ipc::node(&exo_shared::ipc::config(prefix)?, "exo-tunnel")?)
}

fn carrier(endpoint: &Endpoint, side: Side) -> anyhow::Result<iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier> {
    let cfg = session_config(endpoint, side)?;
    iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier::create(cfg)
        .map_err(|e| anyhow::anyhow!("opening the Zenoh session on {}: {e:?}", endpoint.as_str()))
}

fn export(a: &ExportArgs, endpoint: &Endpoint, side: Side) -> anyhow::Result<serde_json::Value> {
    let prefix = &a.common.prefix;
    if !endpoint.is_loopback() {
        tracing::warn!(
            "listening on {}: whoever reaches it can watch the loop (read-only; nothing they send is accepted)",
            endpoint.as_str()
        );
    }
    let mut exporter = Exporter::new(node(prefix)?, carrier(endpoint, side)?, prefix)?;
    tracing::info!("exporting the services of `{prefix}` on {} (export only)", endpoint.as_str());
    let period = a.poll_us * 1000;
    let (mut next, mut next_discovery) = (rt::now_ns(), 0);
    while !exo_shared::shutdown::termination_requested() {
        let now = rt::now_ns();
        if now >= next_discovery {
            for name in exporter.discover()? {
                tracing::info!("exporting {name}");
            }
            let all = exporter.len() >= exo_shared::services::LOOP_ORDER.len();
            next_discovery = now + if all { DISCOVERY_NS } else { DISCOVERY_FAST_NS };
        }
        exporter.forward();
        next = (next + period).max(now);
        let _ = rt::sleep_until_ns(next);
    }
    exporter.forward();
    Ok(serde_json::to_value(
        exporter
            .moved()
            .iter()
            .map(|m| serde_json::json!({"service": m.service, "forwarded": m.forwarded, "failed": m.failed}))
            .collect::<Vec<_>>(),
    )?)
}

fn import(a: &ImportArgs, endpoint: &Endpoint, side: Side) -> anyhow::Result<serde_json::Value> {
    let prefix = &a.common.prefix;
    exo_remote::import::refuse_local_run(prefix)?;
    let _mirrors = exo_remote::import::Mirrors::create(prefix)?;
    let mut link = exo_remote::import::importer(carrier(endpoint, side)?, prefix)?;
    tracing::info!("mirroring the services of `{prefix}` from {}", endpoint.as_str());
    exo_remote::import::run(&mut link)?;
    Ok(serde_json::Value::Array(Vec::new()))
}

/// User + system CPU time of this process so far, s.
fn cpu_seconds() -> f64 {
    // SAFETY: all-zero is a valid rusage to fill in.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `u` is a live, writable rusage; RUSAGE_SELF is valid.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}
