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
pub const ESTIMATE: ServiceSpec = ServiceSpec {
    name: "estimate",
    max_publishers: 2,
    max_subscribers: 2 + MONITOR_SLOTS,
    max_buffer: MONITOR_BUFFER,
    history: 0,
    max_listeners: 2 + MONITOR_SLOTS,
    max_notifiers: 2,
};

/// Torque command: controller → plant, monitor.
pub const COMMAND: ServiceSpec = ServiceSpec {
    name: "command",
    max_publishers: 2,
    max_subscribers: 2 + MONITOR_SLOTS,
    max_buffer: MONITOR_BUFFER,
    history: 0,
    max_listeners: 2 + MONITOR_SLOTS,
    max_notifiers: 2,
};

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

#[cfg(test)]
mod tests {
    use super::*;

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
