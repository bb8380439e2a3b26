//! The live loop beyond one machine: the run's iceoryx2 services carried over Zenoh by
//! the iceoryx2 link's tunnel, one way only.
//!
//! ```text
//!  loop's host                                     watching host
//!  plant ─truth─┐                                 ┌─▶ exo-monitor (any live mode)
//!  stages ──────┼─▶ exo-tunnel export ══Zenoh══▶ exo-tunnel import ─ mirrors of P/…
//!               │   (subscribers only)   TCP     (iceoryx2 Link)
//! ```
//!
//! - [`export`]: the loop's side. Reads every publish-subscribe service of the run and
//!   sends its samples; holds no publisher or notifier on any service and never reads
//!   what arrives, so nothing from the network reaches the loop.
//! - [`import`]: the watching side. Mirrors what is offered as local services of the same
//!   prefix, settings and layout, where the monitor attaches as it does on the loop's host.
//! - [`endpoint`]: the one Zenoh endpoint both meet on; no scouting.
//! - [`raw`]: a service opened with the layout it was created with (bytes, no types).

pub mod endpoint;
pub mod export;
pub mod import;
pub mod raw;
