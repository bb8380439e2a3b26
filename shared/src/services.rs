//! The services of the pipeline, in loop order, with their QoS — the one place where
//! names and settings are written, so that every creator and opener agrees.
//!
//! ```text
//!  exo-plant ──state──▶ exo-observer ──estimate──▶ exo-controller ──command──▶ exo-plant
//!      │                                                                        ▲
//!      └──truth──▶ exo-monitor      every process ──health──▶ exo-monitor, supervisor, exo-plant
//! ```
//!
//! Every data service `<prefix>/<name>` is publish-subscribe with a paired event
//! service of the same name for wake-ups. Control edges use latest-value semantics:
//! safe overflow on (a slow or frozen reader never blocks a writer: its oldest sample is
//! overwritten) and stage subscribers with a buffer of 1. Each service reserves
//! [`MONITOR_SLOTS`] subscriber slots beyond the stages', so attaching monitors can never
//! fail or push a stage out.

/// Subscriber slots every service keeps for monitors (exo-monitor, the supervisor).
pub const MONITOR_SLOTS: usize = 4;

/// Samples a monitor may buffer on the truth service: 4 s at 1 kHz, so a monitor that
/// stalls for up to 4 s loses nothing.
pub const TRUTH_MONITOR_BUFFER: usize = 4096;

/// Samples a monitor buffers on the other data services (it shows the latest).
pub const MONITOR_BUFFER: usize = 64;

/// The settings of one service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceSpec {
    /// Name under the prefix.
    pub name: &'static str,
    /// Publishers: the producing stage, plus one for a restarted producer whose dead
    /// predecessor is not cleaned up yet.
    pub max_publishers: usize,
    /// Subscribers: the consuming stages (twice, for restarts) + [`MONITOR_SLOTS`].
    pub max_subscribers: usize,
    /// Largest buffer a subscriber may ask for (a monitor's).
    pub max_buffer: usize,
    /// Samples kept for late joiners (0 on control edges: a restarted stage must never
    /// act on an old sample).
    pub history: usize,
    /// Listeners on the paired event service.
    pub max_listeners: usize,
    /// Notifiers on the paired event service.
    pub max_notifiers: usize,
}

impl ServiceSpec {
    /// A loop edge with one consumer stage (two publishers and subscribers: a restarted
    /// stage's port may appear before the old one's is cleaned up) plus the monitors'
    /// slots.
    pub const fn one_to_one(name: &'static str) -> Self {
        Self {
            name,
            max_publishers: 2,
            max_subscribers: 2 + MONITOR_SLOTS,
            max_buffer: MONITOR_BUFFER,
            history: 0,
            max_listeners: 2 + MONITOR_SLOTS,
            max_notifiers: 2,
        }
    }

    /// The full service name under `prefix`.
    pub fn full_name(&self, prefix: &str) -> String {
        format!("{prefix}/{}", self.name)
    }
}

/// Joint state: plant → observer, controller, monitor.
pub const STATE: ServiceSpec = ServiceSpec {
    name: "state",
    max_publishers: 2,
    max_subscribers: 4 + MONITOR_SLOTS,
    max_buffer: MONITOR_BUFFER,
    history: 0,
    max_listeners: 2 + MONITOR_SLOTS,
    max_notifiers: 2,
};

/// Human-torque estimate: observer → controller, monitor.
pub const ESTIMATE: ServiceSpec = ServiceSpec::one_to_one("estimate");

/// Torque command: controller → plant, monitor.
pub const COMMAND: ServiceSpec = ServiceSpec::one_to_one("command");

/// Plant truth (one trace row per cycle): plant → monitor only.
pub const TRUTH: ServiceSpec = ServiceSpec {
    name: "truth",
    max_publishers: 2,
    max_subscribers: MONITOR_SLOTS,
    max_buffer: TRUTH_MONITOR_BUFFER,
    history: 0,
    max_listeners: MONITOR_SLOTS,
    max_notifiers: 2,
};

/// Heartbeats: every process → monitor, supervisor, plant. History 1 per publisher, so
/// a new reader sees every live process's last heartbeat at once.
pub const HEALTH: ServiceSpec = ServiceSpec {
    name: "health",
    max_publishers: 8,
    max_subscribers: 2 + MONITOR_SLOTS,
    max_buffer: MONITOR_BUFFER,
    history: 1,
    max_listeners: 2 + MONITOR_SLOTS,
    max_notifiers: 8,
};

/// Every service, in loop order.
pub const LOOP_ORDER: [ServiceSpec; 5] = [STATE, ESTIMATE, COMMAND, TRUTH, HEALTH];

/// The default prefix of a run.
pub const DEFAULT_PREFIX: &str = "exo-aan";

/// Checks a prefix: 1–40 characters of `A-Z a-z 0-9 _ -` (it becomes part of file names).
pub fn validate_prefix(prefix: &str) -> Result<(), String> {
    let ok = !prefix.is_empty()
        && prefix.len() <= 40
        && prefix.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(format!("invalid prefix `{prefix}`: use 1–40 characters of A-Z, a-z, 0-9, `_` and `-`"))
    }
}

/// The Zenoh endpoint of `services/supervise --remote` without a value: this host only.
pub const DEFAULT_REMOTE_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// Checks a tunnel endpoint, `tcp/<ip address>:<port>` (port not 0: both sides must name
/// the same one); returns whether the address is loopback (this host only).
pub fn validate_endpoint(text: &str) -> Result<bool, String> {
    let Some(addr) = text.strip_prefix("tcp/") else {
        return Err(format!("endpoint `{text}`: expected tcp/<ip address>:<port>, e.g. {DEFAULT_REMOTE_ENDPOINT}"));
    };
    let sock: std::net::SocketAddr =
        addr.parse().map_err(|_| format!("endpoint `{text}`: `{addr}` is not <ip address>:<port>"))?;
    if sock.port() == 0 {
        return Err(format!("endpoint `{text}`: port 0 is not a meeting point; give the port both sides use"));
    }
    Ok(sock.ip().is_loopback())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked_and_named_in_errors() {
        assert_eq!(validate_endpoint(DEFAULT_REMOTE_ENDPOINT), Ok(true));
        assert_eq!(validate_endpoint("tcp/192.0.2.7:7447"), Ok(false));
        assert_eq!(validate_endpoint("tcp/[::1]:7447"), Ok(true));
        for (bad, says) in [
            ("udp/127.0.0.1:7447", "expected tcp/"),
            ("tcp/localhost:7447", "is not <ip address>:<port>"),
            ("tcp/127.0.0.1", "is not <ip address>:<port>"),
            ("tcp/127.0.0.1:0", "port 0"),
        ] {
            let msg = validate_endpoint(bad).unwrap_err();
            assert!(msg.contains(bad) && msg.contains(says), "{bad}: {msg}");
        }
    }

    #[test]
    fn names_are_distinct_and_prefixed() {
        let names: Vec<String> = LOOP_ORDER.iter().map(|s| s.full_name("run7")).collect();
        assert_eq!(names, ["run7/state", "run7/estimate", "run7/command", "run7/truth", "run7/health"]);
    }

    #[test]
    fn every_service_keeps_monitor_slots() {
        for s in LOOP_ORDER {
            assert!(s.max_subscribers >= MONITOR_SLOTS, "{}", s.name);
            assert!(s.max_listeners >= MONITOR_SLOTS, "{}", s.name);
        }
        assert_eq!(TRUTH.max_buffer, TRUTH_MONITOR_BUFFER);
    }

    #[test]
    fn prefixes_are_checked() {
        assert!(validate_prefix("exo-aan_test-12").is_ok());
        for bad in ["", "a/b", "a b", "ü", &"x".repeat(41)] {
            assert!(validate_prefix(bad).is_err(), "{bad}");
        }
    }
}
