//! What one hop of the loop costs in its own instructions, without the wake-up: both
//! ends of an edge in one thread, a sample sent and taken back at once, so that nobody
//! sleeps and every cache is warm. Per call, p50 / p99 over 50 000 rounds, for the
//! pipeline's iceoryx2 edge with futex and with socket events and for floor (d)'s bare
//! futex edge:
//!
//! - `send`: loan, write, send, notify (no `FUTEX_WAKE`: nobody sleeps);
//! - `wait`: the wait with a notification already pending;
//! - `latest`: consume the wake-up, take the newest sample.
//!
//! Set against the benchmark's hops (`services/bench`: a hop = publication stamp → the
//! sample received by the next process, after its wake-up), the difference between the
//! transports here is what their code adds; the rest of a hop's difference is what
//! touching their memory after a process switch costs.
//!
//! `cargo run --release -p exo-services --example hop_cost` (pinned to one CPU:
//! `taskset -c 1 target/release/examples/hop_cost`).

use exo_services::bench::futex_chain::Edge;
use exo_shared::ipc::{self, EventVariant, Ipc};
use exo_shared::rt::{self, Wait};
use exo_shared::samples::JointMeasurement;
use exo_shared::services::STATE;
use exo_shared::timing::Latency;
use exo_shared::transport::{Receiver, Sender};
use exo_shared::wire::JointState;

const ROUNDS: usize = 50_000;

/// Times each part of `ROUNDS` hops over one edge; prints one line per part and their
/// p50 sum.
fn hops<S: Sender<JointState>, R: Receiver<JointState>>(what: &str, tx: &S, rx: &R) {
    let state = JointState::new(0, 0.0, 0, &JointMeasurement::zero());
    let mut parts = [Latency::new(), Latency::new(), Latency::new()];
    for i in 0..ROUNDS {
        let t0 = rt::now_ns();
        tx.send(&state).expect("send");
        let t1 = rt::now_ns();
        let woke = rx.wait(t1 + 1_000_000_000);
        let t2 = rt::now_ns();
        let got = rx.latest().expect("latest");
        let t3 = rt::now_ns();
        assert!(woke == Wait::Readable && got.is_some(), "{what}: round {i} found nothing");
        parts[0].record(t1 - t0);
        parts[1].record(t2 - t1);
        parts[2].record(t3 - t2);
    }
    let mut clock = Latency::new();
    for _ in 0..ROUNDS {
        let t = rt::now_ns();
        clock.record(rt::now_ns() - t);
    }
    let clock = clock.summary().p50_ns;
    let mut sum = 0;
    for (name, v) in ["send", "wait", "latest"].iter().zip(parts.iter()) {
        let s = v.summary();
        sum += s.p50_ns.saturating_sub(clock);
        println!("{what:26} {name:7} p50 {:6} ns  p99 {:6} ns", s.p50_ns, s.p99_ns);
    }
    println!("{what:26} a hop's own work ≈ {sum} ns (p50s, less a clock read of {clock} ns each)\n");
}

fn main() {
    let prefix = format!("hopcost{}", std::process::id());
    for event in [EventVariant::Futex, EventVariant::Socket] {
        let a = Ipc::with_events(&prefix, "hop-cost-tx", event).expect("node");
        let b = Ipc::with_events(&prefix, "hop-cost-rx", event).expect("node");
        let tx = a.publisher::<JointState>(&STATE).expect("publisher");
        let rx = b.subscriber::<JointState>(&STATE, 1).expect("subscriber");
        hops(&format!("iceoryx2, {event:?} events"), &tx, &rx);
        drop((tx, rx, a, b));
        let _ = ipc::remove_run_leftovers(&prefix);
    }
    let rx = Edge::open(&prefix, "state", true, 0).expect("edge");
    let tx = Edge::open(&prefix, "state", false, 1000).expect("edge");
    hops("bare futex edge (floor d)", &tx, &rx);
}
