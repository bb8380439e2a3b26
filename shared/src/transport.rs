//! The transport interface of the loop's edges (state, estimate, command, and the
//! heartbeats): what a stage's cycle needs from a port, and nothing else. The cycles
//! (`exo_plant::cycle`, [`crate::serve`]) are generic over it, so the pipeline
//! (iceoryx2, [`crate::ipc::Tx`] / [`crate::ipc::Rx`]) and the benchmark's Unix-datagram
//! baseline run the same code.
//!
//! Semantics every implementation keeps:
//! - [`Receiver::wait`] returns [`Wait::Readable`] when an input may be pending (a
//!   spurious wake-up is allowed: the caller then finds nothing and waits again),
//!   [`Wait::Timeout`] only at or after the absolute `CLOCK_MONOTONIC` deadline, and
//!   [`Wait::Interrupted`] when a signal handler ran (the caller checks
//!   [`crate::shutdown::termination_requested`]);
//! - [`Receiver::latest`] and [`Receiver::drain`] consume the pending wake-up *before* they
//!   take the samples, so a sample that lands meanwhile still wakes the next wait;
//! - [`Receiver::poll`] takes samples without touching the wake-ups (busy polling);
//! - no method allocates, locks or logs.

use crate::ipc::IpcError;
use crate::rt::{self, Wait};

/// The sending end of an edge.
pub trait Sender<T> {
    /// Sends `v` to every receiver of the edge. `Ok(true)` when each was reached;
    /// `Ok(false)` when one was not (not connected yet, or its queue was full); `Err` on
    /// a failure of the transport itself.
    fn send(&self, v: &T) -> Result<bool, IpcError>;
}

/// The receiving end of an edge.
pub trait Receiver<T> {
    /// Waits until an input may be pending or `CLOCK_MONOTONIC` reaches `until_ns`.
    fn wait(&self, until_ns: u64) -> Wait;
    /// The newest pending sample, consuming every pending one and the wake-up.
    fn latest(&self) -> Result<Option<T>, IpcError>;
    /// The newest pending sample without touching the wake-up (busy polling).
    fn poll(&self) -> Result<Option<T>, IpcError>;
    /// Every pending sample, oldest first, after consuming the wake-up; returns how many.
    fn drain(&self, f: impl FnMut(&T)) -> Result<usize, IpcError>;
}

/// A sender that sends nowhere (an output nobody reads in this configuration, e.g. the
/// benchmark's heartbeats); always reports success.
#[derive(Debug, Clone, Copy, Default)]
pub struct Discard;

impl<T> Sender<T> for Discard {
    #[inline]
    fn send(&self, _v: &T) -> Result<bool, IpcError> {
        Ok(true)
    }
}

/// How a stage waits for its input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum WaitMode {
    /// Sleep on the edge's wake-up.
    #[default]
    Event,
    /// Busy-poll in a bounded window around the input's expected arrival
    /// ([`SPIN_GUARD_NS`], [`SPIN_MAX_NS`]), sleeping on the wake-up outside it.
    Spin,
}

impl WaitMode {
    /// The flag value (`event`, `spin`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Event => "event",
            Self::Spin => "spin",
        }
    }
}

/// How early before the expected next input a busy-poller starts spinning, ns.
pub const SPIN_GUARD_NS: u64 = 150_000;
/// The most a busy-poller spins for one input, ns; then it sleeps on the wake-up.
pub const SPIN_MAX_NS: u64 = 400_000;

/// How a stage got its inputs ([`next_input`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InputStats {
    /// Woken by the wake-up before the spin window opened (spin mode).
    pub before_window: u64,
    /// Found while spinning (spin mode).
    pub spun: u64,
    /// Woken by the wake-up (event mode, or after the spin window closed).
    pub on_event: u64,
}

impl InputStats {
    /// The summary object (`{"before_window", "spun", "on_event"}`).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({ "before_window": self.before_window, "spun": self.spun, "on_event": self.on_event })
    }
}

/// Waits for the next input on `rx` and returns the newest pending sample; `None` at
/// `until_ns` or on a signal (the caller checks the termination flag and its
/// heartbeat, then calls again).
///
/// - [`WaitMode::Event`]: sleep on the wake-up until `until_ns`;
/// - [`WaitMode::Spin`]: with a previous input at `last_rx_ns`, sleep on the wake-up until
///   [`SPIN_GUARD_NS`] before the next is due (one `period_ns` later: the plant is
///   periodic), then poll without blocking for at most [`SPIN_MAX_NS`] — checking the
///   termination flag on every turn — then sleep on the wake-up. The spin is bounded per
///   input (≈ 20 % of a CPU at 1 kHz), which is what makes it safe under SCHED_FIFO.
///
/// Hot path: no allocation.
#[inline]
pub fn next_input<T, R: Receiver<T>>(
    rx: &R,
    wait: WaitMode,
    last_rx_ns: Option<u64>,
    period_ns: u64,
    until_ns: u64,
    stats: &mut InputStats,
) -> Result<Option<T>, IpcError> {
    if wait == WaitMode::Spin {
        if let Some(last) = last_rx_ns {
            let open = (last + period_ns).saturating_sub(SPIN_GUARD_NS).min(until_ns);
            while rt::now_ns() < open && !crate::shutdown::termination_requested() {
                if rx.wait(open) == Wait::Readable
                    && let Some(v) = rx.latest()?
                {
                    stats.before_window += 1;
                    return Ok(Some(v));
                }
            }
        }
        let close = rt::now_ns() + SPIN_MAX_NS;
        while !crate::shutdown::termination_requested() {
            if let Some(v) = rx.poll()? {
                stats.spun += 1;
                return Ok(Some(v));
            }
            if rt::now_ns() >= close {
                break;
            }
            std::hint::spin_loop();
        }
    }
    match rx.wait(until_ns) {
        Wait::Readable => {
            let v = rx.latest()?;
            stats.on_event += u64::from(v.is_some());
            Ok(v)
        }
        Wait::Timeout | Wait::Interrupted => Ok(None),
    }
}
