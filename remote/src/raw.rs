//! The run's publish-subscribe services as bytes: found by listing the prefix's services,
//! opened with the payload and header layout each was created with (so the tunnel needs no
//! type of the pipeline and forwards whatever a service carries, unchanged).
//!
//! Opening never creates: a service the loop has not made does not exist for the tunnel.

use anyhow::{Context, anyhow};
use iceoryx2::config::Config;
use iceoryx2::node::Node;
use iceoryx2::prelude::*;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern as StaticPattern;
use iceoryx2_link_backend::service_description::{PublishSubscribeSettings, ServiceDescription};
use iceoryx2_link_backend::wire::publish_subscribe::{Header, Payload, Publisher, Subscriber};

/// The port factory of a service opened as bytes.
pub type RawService = iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Payload, Header>;

/// The publish-subscribe services whose name is under `prefix/`, as the loop created them.
pub fn list_pubsub(cfg: &Config, prefix: &str) -> anyhow::Result<Vec<ServiceDescription>> {
    let under = format!("{prefix}/");
    let mut out = Vec::new();
    ipc::Service::list(cfg, |details| {
        let sc = &details.static_details;
        if sc.name().as_str().starts_with(&under)
            && matches!(sc.messaging_pattern(), StaticPattern::PublishSubscribe(_))
            && let Ok(d) = ServiceDescription::try_from(sc)
        {
            out.push(d);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow!("listing the services of `{prefix}`: {e:?}"))?;
    out.sort_by_key(|d| d.name().to_string());
    Ok(out)
}

/// Opens the existing service `d` with its own layout and settings.
pub fn open(node: &Node<ipc::Service>, d: &ServiceDescription) -> anyhow::Result<RawService> {
    let iceoryx2_link_backend::service_description::ServiceTypes::PublishSubscribe(types) = d.types() else {
        return Err(anyhow!("{} is not a publish-subscribe service", d.name()));
    };
    let iceoryx2_link_backend::service_description::PatternSettings::PublishSubscribe(settings) = &d.settings().pattern
    else {
        return Err(anyhow!("{} is not a publish-subscribe service", d.name()));
    };
    let (payload, header) =
        types.type_details().map_err(|e| anyhow!("{}: its types cannot be laid out: {e:?}", d.name()))?;
    // SAFETY: the type details are those the service was created with (read from its own
    // static configuration), so the untyped byte markers stand for the real types and every
    // sample read through them has exactly the layout described.
    let builder = unsafe {
        node.service_builder(&d.name())
            .publish_subscribe::<Payload>()
            .user_header::<Header>()
            .__internal_set_user_header_type_details(&header)
            .__internal_set_payload_type_details(&payload)
    };
    with_settings(builder, settings).open().map_err(|e| anyhow!("opening {}: {e:?}", d.name()))
}

fn with_settings(
    b: iceoryx2::service::builder::publish_subscribe::Builder<Payload, Header, ipc::Service>,
    s: &PublishSubscribeSettings,
) -> iceoryx2::service::builder::publish_subscribe::Builder<Payload, Header, ipc::Service> {
    b.max_subscribers(s.max_subscribers)
        .max_publishers(s.max_publishers)
        .max_nodes(s.max_nodes)
        .history_size(s.history_size)
        .subscriber_max_buffer_size(s.subscriber_max_buffer_size)
        .subscriber_max_borrowed_samples(s.subscriber_max_borrowed_samples)
        .enable_safe_overflow(s.safe_overflow)
}

/// A subscriber with the largest buffer the service allows (a monitor's: on the truth
/// service 4 s of rows), so a tunnel that falls behind for a moment loses nothing.
pub fn subscriber(service: &RawService, d: &ServiceDescription) -> anyhow::Result<Subscriber<ipc::Service>> {
    let buffer = match &d.settings().pattern {
        iceoryx2_link_backend::service_description::PatternSettings::PublishSubscribe(s) => {
            s.subscriber_max_buffer_size
        }
        _ => 1,
    };
    service
        .subscriber_builder()
        .buffer_size(buffer)
        .create()
        .map_err(|e| anyhow!("{e:?}"))
        .with_context(|| format!("subscribing to {}", d.name()))
}

/// A publisher (the probe's injection on the watching host).
pub fn publisher(service: &RawService, d: &ServiceDescription) -> anyhow::Result<Publisher<ipc::Service>> {
    service
        .publisher_builder()
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()
        .map_err(|e| anyhow!("{e:?}"))
        .with_context(|| format!("publishing on {}", d.name()))
}

/// The payload size of a service's samples, bytes.
pub fn payload_size(d: &ServiceDescription) -> usize {
    match d.types() {
        iceoryx2_link_backend::service_description::ServiceTypes::PublishSubscribe(t) => t.payload.size,
        _ => 0,
    }
}
