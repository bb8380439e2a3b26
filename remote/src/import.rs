//! The watching host's side of the tunnel: the iceoryx2 link's own `Link` over the Zenoh
//! carrier, mirroring the loop's exported services as local services of the same prefix.
//!
//! **Settings.** What the loop's host offers carries a service's name and layout, not its
//! settings; a mirror the link creates gets the local configuration's defaults, which no
//! exo-aan opener accepts (the truth service's 4096-sample monitor buffer, the slots
//! reserved for monitors). So [`Mirrors`] creates every service of the run first, with the
//! per-prefix configuration and the settings of `exo_shared::services` — the ones
//! `exo-monitor` asks for — and the link, whose defaults are set to the least
//! ([`link_config`]), opens those.
//!
//! **Never onto a live loop.** Mirroring a run into a host where that run's stages live
//! would publish remote samples into the real services; [`refuse_local_run`] stops that.
//!
//! The link is polled every [`POLL`] and also woken by every arrival: the carrier keeps
//! at most 64 frames per service, 64 ms of a 1 kHz stream. Discovery of new services
//! runs every [`DISCOVERY_PERIOD`]. What is published here into a mirror is offered back
//! by the link — and dropped on the loop's host, which receives nothing
//! ([`crate::export`]).

use anyhow::{anyhow, bail};
use exo_shared::ipc::{Held, Ipc};
use exo_shared::services::{COMMAND, ESTIMATE, HEALTH, STATE, TRUTH};
use exo_shared::wire::{Health, JointState, PlantTruth, TorqueCommand, TorqueEstimate};
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link::Link;
use iceoryx2_link_tunnel::Tunnel;
use std::time::{Duration, Instant};

/// How often the link looks for services that appeared or went on either side.
pub const DISCOVERY_PERIOD: Duration = Duration::from_millis(100);

/// The longest the link waits between two propagations.
pub const POLL: Duration = Duration::from_millis(1);

/// The importing link of a run.
pub type Importer = Link<ipc::Service, Tunnel<ZenohCarrier>>;

/// The run's services, created here with the settings every exo-aan opener expects and
/// held for as long as the tunnel runs (field order = drop order: services, then node).
#[derive(Debug)]
pub struct Mirrors {
    _state: Held<JointState>,
    _estimate: Held<TorqueEstimate>,
    _command: Held<TorqueCommand>,
    _truth: Held<PlantTruth>,
    _health: Held<Health>,
    _ipc: Ipc,
}

impl Mirrors {
    /// Creates (or opens) the five services of `prefix`.
    pub fn create(prefix: &str) -> anyhow::Result<Self> {
        let ipc = Ipc::new(prefix, "exo-tunnel-mirrors")?;
        Ok(Self {
            _state: ipc.hold(&STATE)?,
            _estimate: ipc.hold(&ESTIMATE)?,
            _command: ipc.hold(&COMMAND)?,
            _truth: ipc.hold(&TRUTH)?,
            _health: ipc.hold(&HEALTH)?,
            _ipc: ipc,
        })
    }
}

/// The link's configuration: the run's, with every publish-subscribe default at its least,
/// so that what the link asks for when it opens a mirror is always within the settings
/// [`Mirrors`] created it with.
pub fn link_config(prefix: &str) -> anyhow::Result<Config> {
    let mut cfg = exo_shared::ipc::config(prefix)?;
    let d = &mut cfg.defaults.publish_subscribe;
    d.max_subscribers = 1;
    d.max_publishers = 1;
    d.max_nodes = 1;
    d.subscriber_max_buffer_size = 1;
    d.subscriber_max_borrowed_samples = 1;
    d.publisher_history_size = 0;
    d.enable_safe_overflow = true;
    Ok(cfg)
}

/// Refuses when a process of the run (other than a monitor or a tunnel) is alive on this
/// host: the run is local, and mirroring it here would write into its services.
pub fn refuse_local_run(prefix: &str) -> anyhow::Result<()> {
    let local: Vec<String> = exo_shared::ipc::list_nodes(prefix)?
        .into_iter()
        .filter(|n| n.alive == Some(true))
        .filter_map(|n| n.name)
        .filter(|n| !matches!(n.as_str(), "exo-monitor" | "exo-tunnel" | "exo-tunnel-mirrors" | "exo-tunnel-probe"))
        .collect();
    if !local.is_empty() {
        bail!(
            "the run `{prefix}` is running on this host ({}): attach to it directly, without --remote",
            local.join(", ")
        );
    }
    Ok(())
}

/// A link that mirrors only the services of `prefix`, on a node of the [`link_config`].
pub fn importer(carrier: ZenohCarrier, prefix: &str) -> anyhow::Result<Importer> {
    let cfg = link_config(prefix)?;
    let node = exo_shared::ipc::node(&cfg, "exo-tunnel")?;
    let under = format!("{prefix}/");
    Ok(Link::new(node, Tunnel::new(carrier, &cfg))
        .with_filter(move |name: &ServiceName| name.as_str().starts_with(&under)))
}

/// Runs the link until SIGINT/SIGTERM.
pub fn run(link: &mut Importer) -> anyhow::Result<()> {
    let wake = link.listener().map_err(|e| anyhow!("the link's wake listener: {e:?}"))?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("the wait set: {e:?}"))?;
    let _guard = waitset.attach_notification(&wake).map_err(|e| anyhow!("attaching the wake: {e:?}"))?;
    let mut next_discovery = Instant::now();
    while !exo_shared::shutdown::termination_requested() {
        if Instant::now() >= next_discovery {
            if let Err(e) = link.discover() {
                tracing::warn!("discovery: {e}");
            }
            next_discovery = Instant::now() + DISCOVERY_PERIOD;
        }
        let _ = wake.try_wait(|_| {});
        if let Err(e) = link.propagate() {
            tracing::warn!("propagation: {e}");
        }
        // A wake, the poll period or a signal ends the wait; either way propagate again.
        let _ = waitset.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, POLL);
    }
    Ok(())
}
