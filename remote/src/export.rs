//! The loop host's side of the tunnel: export only.
//!
//! Every publish-subscribe service of the run is read through one polled subscriber (a
//! monitor slot; no listener, so no stage's notify does extra work for it) and each sample
//! is sent to the peers as the iceoryx2 link's tunnel frames it. **Nothing is ever
//! received**: this side holds no publisher and no notifier on any service of the loop,
//! and never asks a relay for what arrived (the carrier's per-channel inbox of arrivals is
//! bounded and simply overflows). So a peer that publishes into a mirror of `command`,
//! `state`, `estimate`, `truth` or `health`, or notifies one of the loop's events, reaches
//! nothing here; and no stage can lose a publisher slot to the tunnel.
//!
//! Event services are not exported: a monitor polls, and a listener on the loop's events
//! would cost every stage's notify one more datagram.

use crate::raw::{self, RawService};
use anyhow::anyhow;
use iceoryx2::config::Config;
use iceoryx2::node::Node;
use iceoryx2::prelude::*;
use iceoryx2::service::service_hash::ServiceHash;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link_backend::relay::{PublishSubscribeRelay, RelayBuilder, RelayFactory};
use iceoryx2_link_backend::service_description::{MessagingPattern, ServiceDescription};
use iceoryx2_link_backend::wire::publish_subscribe::Subscriber;
use iceoryx2_link_backend::{Announcement, Backend};
use iceoryx2_link_tunnel::Tunnel;

type Relay = <Tunnel<ZenohCarrier> as Backend<ipc::Service>>::PublishSubscribeRelay;

/// One exported service.
struct Export {
    hash: ServiceHash,
    name: String,
    /// Samples sent to the peers.
    forwarded: u64,
    /// Samples a relay failed to send.
    failed: u64,
    relay: Relay,
    subscriber: Subscriber<ipc::Service>,
    _service: RawService,
}

/// What one service moved, for the exit report.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Moved {
    /// The service's full name.
    pub service: String,
    /// Samples sent to the peers.
    pub forwarded: u64,
    /// Samples that failed to send.
    pub failed: u64,
}

/// The exporting side: the run's services read, their samples sent, nothing received.
pub struct Exporter {
    exported: Vec<Export>,
    tunnel: Tunnel<ZenohCarrier>,
    prefix: String,
    cfg: Config,
    // Last: the ports above are dropped before the node.
    node: Node<ipc::Service>,
}

impl std::fmt::Debug for Exporter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Exporter").field("prefix", &self.prefix).field("exported", &self.exported.len()).finish()
    }
}

impl Exporter {
    /// An exporter of the run `prefix` over `carrier`; its node is `node` (of that prefix).
    pub fn new(node: Node<ipc::Service>, carrier: ZenohCarrier, prefix: &str) -> anyhow::Result<Self> {
        let cfg = exo_shared::ipc::config(prefix)?;
        Ok(Self { exported: Vec::new(), tunnel: Tunnel::new(carrier, &cfg), prefix: prefix.to_owned(), cfg, node })
    }

    /// Exports the run's services not exported yet; returns the names of those added. A
    /// service that cannot be opened now is tried again at the next call.
    pub fn discover(&mut self) -> anyhow::Result<Vec<String>> {
        let mut added = Vec::new();
        for d in raw::list_pubsub(&self.cfg, &self.prefix)? {
            if self.exported.iter().any(|e| e.hash == d.hash()) {
                continue;
            }
            match self.export(&d) {
                Ok(e) => {
                    added.push(format!("{} ({} B)", e.name, raw::payload_size(&d)));
                    self.exported.push(e);
                }
                Err(e) => tracing::warn!("not exported yet: {}: {e:#}", d.name()),
            }
        }
        Ok(added)
    }

    fn export(&mut self, d: &ServiceDescription) -> anyhow::Result<Export> {
        let MessagingPattern::PublishSubscribe(pattern) = d.messaging_pattern() else {
            return Err(anyhow!("{} is not a publish-subscribe service", d.name()));
        };
        let service = raw::open(&self.node, d)?;
        let subscriber = raw::subscriber(&service, d)?;
        let descriptor = pattern.descriptor();
        let relay = {
            let mut factory = Backend::<ipc::Service>::relay_factory(&mut self.tunnel);
            factory
                .publish_subscribe(pattern, &descriptor)
                .create()
                .map_err(|e| anyhow!("the relay of {}: {e:?}", d.name()))?
        };
        Backend::<ipc::Service>::announce(&mut self.tunnel, Announcement::Offered(d))
            .map_err(|e| anyhow!("offering {}: {e:?}", d.name()))?;
        Ok(Export {
            hash: d.hash(),
            name: d.name().to_string(),
            forwarded: 0,
            failed: 0,
            relay,
            subscriber,
            _service: service,
        })
    }

    /// Sends every pending sample of every exported service; returns how many were sent.
    /// A service whose subscriber fails is dropped (and exported again by the next
    /// [`Self::discover`] if it still exists).
    pub fn forward(&mut self) -> u64 {
        let mut sent = 0;
        let mut broken = Vec::new();
        for (i, e) in self.exported.iter_mut().enumerate() {
            loop {
                match e.subscriber.receive() {
                    Ok(Some(sample)) => match e.relay.send(&sample) {
                        Ok(()) => {
                            e.forwarded += 1;
                            sent += 1;
                        }
                        Err(err) => {
                            if e.failed == 0 {
                                tracing::warn!("sending a sample of {}: {err:?}", e.name);
                            }
                            e.failed += 1;
                        }
                    },
                    Ok(None) => break,
                    Err(err) => {
                        tracing::warn!("reading {}: {err:?}; exporting it again once it is back", e.name);
                        broken.push(i);
                        break;
                    }
                }
            }
        }
        for i in broken.into_iter().rev() {
            let e = self.exported.remove(i);
            let _ = Backend::<ipc::Service>::announce(&mut self.tunnel, Announcement::Withdrawn(e.hash));
        }
        sent
    }

    /// The number of services exported.
    pub fn len(&self) -> usize {
        self.exported.len()
    }

    /// True before the first service is exported.
    pub fn is_empty(&self) -> bool {
        self.exported.is_empty()
    }

    /// What each exported service has moved so far.
    pub fn moved(&self) -> Vec<Moved> {
        self.exported
            .iter()
            .map(|e| Moved { service: e.name.clone(), forwarded: e.forwarded, failed: e.failed })
            .collect()
    }
}
