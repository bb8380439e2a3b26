//! The benchmark's ratios and goals as tables ([`RATIOS`], [`GOALS`]), evaluated by one
//! loop each ([`verdicts`]).
//!
//! A goal names what it measures (a [`Figure`]), its threshold ([`Target`]) and how the
//! measurement is held against it ([`Rule`]); its reason is one of two text templates
//! (met, missed) whose `{name}` placeholders are filled with the goal's facts (formatted
//! figures of the run), `{met}` in the missed text standing for the filled met text. A
//! goal whose figure is not measured is "not measured".

use super::{Figures, fmt_ratio, fmt_us, ratio};
use crate::bench::plan::names::{
    DEFAULT_IDLE as K1, DEFAULT_IDLE_REPEAT as REPEAT, DEFAULT_STRESS, FLOOR_A as FA, FLOOR_B as FB, FLOOR_B_STRESS,
    FLOOR_C as FC, FLOOR_C_STRESS, FLOOR_D as FD, IOX_BUSY, IOX_SOCKET as SOCKET, MONITOR, UDS_BUSY, UDS_IDLE,
};
use crate::bench::stats::per_million;
use serde_json::{Value, json};
use std::collections::BTreeMap;

/// A figure of the run, read from the configurations' [`Figures`] (a configuration that
/// failed or recorded nothing has none).
#[derive(Debug, Clone, Copy)]
pub enum Figure {
    /// A percentile (`p50` … `max`) of a configuration's main latency, ns.
    P(&'static str, &'static str),
    /// A configuration's deadline misses per 10^6 cycles.
    Misses(&'static str),
    /// A configuration's two busy-polled hops (plant → observer + observer → controller)
    /// at a percentile, ns.
    SpinHops(&'static str, &'static str),
    /// A configuration's first hop (plant → observer) at a percentile, ns.
    FirstHop(&'static str, &'static str),
    /// A configuration's second hop (observer → controller) at a percentile, ns.
    SecondHop(&'static str, &'static str),
    /// The sum of two figures.
    Sum(&'static Figure, &'static Figure),
    /// The mean of two figures, or the first alone when the second is missing.
    MeanOr(&'static Figure, &'static Figure),
    /// One figure over another (none when the denominator is not positive).
    Over(&'static Figure, &'static Figure),
    /// One of [`RATIOS`], by key.
    Ratio(&'static str),
}

/// One ratio of `latency.json`'s `"ratios"` and of the report's table.
#[derive(Debug, Clone, Copy)]
pub struct RatioSpec {
    /// The key in `latency.json`.
    pub key: &'static str,
    /// The report's label.
    pub label: &'static str,
    /// Its value (always a [`Figure::Over`]).
    pub value: Figure,
}

/// The threshold of a goal, `latency.json`'s `"target"`.
#[derive(Debug, Clone, Copy)]
pub enum Target {
    /// A fixed number.
    Value(f64),
    /// Another figure of the same run (`null` when it is not measured).
    Figure(Figure),
}

/// How a goal's measurement is held against its target.
#[derive(Debug, Clone, Copy)]
pub enum Rule {
    /// measured ≤ target.
    AtMost,
    /// measured ≥ target.
    AtLeast,
    /// |measured − 1| ≤ this (a ratio that may move either way; the target is 1 + this).
    NearOne(f64),
    /// At each of these percentiles, the goal's configuration is no slower than `than`
    /// (the measured ratio is the first percentile's, for the table).
    NoSlowerThan {
        /// The configuration compared with.
        than: &'static str,
        /// The percentiles.
        at: &'static [&'static str],
    },
}

/// The configurations a missed goal's "closest" is searched among (pipelines that ran).
#[derive(Debug, Clone, Copy)]
pub enum Among {
    /// Every one.
    All,
    /// The unstressed.
    Idle,
    /// Those with at least 10^4 cycles (a p99.99 that is not the max).
    LongRuns,
    /// The unstressed with at least 10^4 cycles.
    LongIdleRuns,
}

/// What a missed goal's "closest" configuration minimises.
#[derive(Debug, Clone, Copy)]
pub enum By {
    /// A percentile of sense→actuate, ns.
    P(&'static str),
    /// A percentile over the same percentile of another configuration.
    POver(&'static str, &'static str),
    /// Deadline misses per 10^6 cycles.
    Misses,
}

/// The configuration that came closest to a missed goal.
#[derive(Debug, Clone, Copy)]
pub struct Closest {
    /// Minimised.
    pub by: By,
    /// Among.
    pub among: Among,
}

/// The formatted figures a goal's reason templates are filled with.
pub type Facts = Vec<(&'static str, String)>;

/// One goal of the benchmark.
#[derive(Debug, Clone, Copy)]
pub struct GoalSpec {
    /// `"id"`, stable (scripts key on it).
    pub id: &'static str,
    /// `"goal"`, the goal in words.
    pub goal: &'static str,
    /// `"configuration"` the goal is measured on.
    pub configuration: &'static str,
    /// `"measured"`.
    pub measured: Figure,
    /// `"unit"` of measured and target (`ns`, `per …`, or a ratio).
    pub unit: &'static str,
    /// `"target"`.
    pub target: Target,
    /// How measured is held against target.
    pub rule: Rule,
    /// Where `"closest"` is searched when the goal is missed (`None`: `null`).
    pub closest: Option<Closest>,
    /// The reason when met.
    pub met: &'static str,
    /// The reason when missed (`{met}`: the filled met text).
    pub missed: &'static str,
    /// The templates' facts.
    pub facts: fn(&Ctx<'_>) -> Facts,
}

/// The ratios, in `latency.json`'s and the report's order.
pub const RATIOS: [RatioSpec; 20] = [
    RatioSpec {
        key: "pipeline_over_floor_d_p50",
        label: "pipeline (futex events) / floor (d), the bare futex chain, p50",
        value: Figure::Over(&Figure::P(K1, "p50"), &Figure::P(FD, "p50")),
    },
    RatioSpec {
        key: "floor_b_over_floor_d_p50",
        label: "floor (b), bare iceoryx2 chain (socket events) / floor (d), bare futex chain, p50",
        value: Figure::Over(&Figure::P(FB, "p50"), &Figure::P(FD, "p50")),
    },
    RatioSpec {
        key: "futex_over_socket_events_p50",
        label: "pipeline: futex events / socket events, p50",
        value: Figure::Over(&Figure::P(K1, "p50"), &Figure::P(SOCKET, "p50")),
    },
    RatioSpec {
        key: "futex_over_socket_events_p99",
        label: "pipeline: futex events / socket events, p99",
        value: Figure::Over(&Figure::P(K1, "p99"), &Figure::P(SOCKET, "p99")),
    },
    RatioSpec {
        key: "pipeline_over_floor_b_p50",
        label: "pipeline / floor (b), p50 (idle)",
        value: Figure::Over(&Figure::P(K1, "p50"), &Figure::P(FB, "p50")),
    },
    RatioSpec {
        key: "pipeline_over_floor_b_p99",
        label: "pipeline / floor (b), p99 (idle)",
        value: Figure::Over(&Figure::P(K1, "p99"), &Figure::P(FB, "p99")),
    },
    RatioSpec {
        key: "pipeline_over_floor_b_stress_p50",
        label: "pipeline / floor (b), p50 (stressed)",
        value: Figure::Over(&Figure::P(DEFAULT_STRESS, "p50"), &Figure::P(FLOOR_B_STRESS, "p50")),
    },
    RatioSpec {
        key: "pipeline_over_floor_b_stress_p99",
        label: "pipeline / floor (b), p99 (stressed)",
        value: Figure::Over(&Figure::P(DEFAULT_STRESS, "p99"), &Figure::P(FLOOR_B_STRESS, "p99")),
    },
    RatioSpec {
        key: "pipeline_over_floor_a_plus_b_p50",
        label: "pipeline / (floor (a) + floor (b)), p50",
        value: Figure::Over(&Figure::P(K1, "p50"), &Figure::Sum(&Figure::P(FA, "p50"), &Figure::P(FB, "p50"))),
    },
    RatioSpec {
        key: "pipeline_over_uds_p50",
        label: "pipeline / UDS pipeline, p50",
        value: Figure::Over(&Figure::P(K1, "p50"), &Figure::P(UDS_IDLE, "p50")),
    },
    RatioSpec {
        key: "pipeline_over_uds_p99",
        label: "pipeline / UDS pipeline, p99",
        value: Figure::Over(&Figure::P(K1, "p99"), &Figure::P(UDS_IDLE, "p99")),
    },
    RatioSpec {
        key: "pipeline_misses_over_timer_misses",
        label: "pipeline misses / timer-floor misses (idle)",
        value: Figure::Over(&Figure::Misses(K1), &Figure::Misses(FC)),
    },
    RatioSpec {
        key: "pipeline_misses_over_timer_misses_stress",
        label: "pipeline misses / timer-floor misses (stressed)",
        value: Figure::Over(&Figure::Misses(DEFAULT_STRESS), &Figure::Misses(FLOOR_C_STRESS)),
    },
    // Detached / attached / detached: the attached run against the mean of the detached
    // runs on either side of it (cancels a drift of the machine across the three), and
    // the two detached runs against each other (what two identical runs differ by).
    RatioSpec {
        key: "monitor_attached_over_detached_p50",
        label: "monitor attached / detached (mean of the runs before and after), p50",
        value: Figure::Over(&Figure::P(MONITOR, "p50"), &DETACHED_P50),
    },
    RatioSpec {
        key: "monitor_attached_over_detached_p99",
        label: "monitor attached / detached (mean of the runs before and after), p99",
        value: Figure::Over(&Figure::P(MONITOR, "p99"), &DETACHED_P99),
    },
    RatioSpec {
        key: "detached_repeat_over_detached_p50",
        label: "detached repeat / detached (two identical runs: the noise), p50",
        value: Figure::Over(&Figure::P(REPEAT, "p50"), &Figure::P(K1, "p50")),
    },
    RatioSpec {
        key: "detached_repeat_over_detached_p99",
        label: "detached repeat / detached (two identical runs: the noise), p99",
        value: Figure::Over(&Figure::P(REPEAT, "p99"), &Figure::P(K1, "p99")),
    },
    RatioSpec {
        key: "busy_poll_uds_over_iox_hop_p50",
        label: "busy-poll: UDS / iceoryx2, busy-polled hops, p50",
        value: Figure::Over(&Figure::SpinHops(UDS_BUSY, "p50"), &Figure::SpinHops(IOX_BUSY, "p50")),
    },
    RatioSpec {
        key: "busy_poll_uds_over_iox_hop_p99",
        label: "busy-poll: UDS / iceoryx2, busy-polled hops, p99",
        value: Figure::Over(&Figure::SpinHops(UDS_BUSY, "p99"), &Figure::SpinHops(IOX_BUSY, "p99")),
    },
    RatioSpec {
        key: "busy_poll_uds_over_iox_p50",
        label: "busy-poll: UDS / iceoryx2, sense→actuate p50",
        value: Figure::Over(&Figure::P(UDS_BUSY, "p50"), &Figure::P(IOX_BUSY, "p50")),
    },
];

/// The detached runs around the monitor run, p50 and p99.
const DETACHED_P50: Figure = Figure::MeanOr(&Figure::P(K1, "p50"), &Figure::P(REPEAT, "p50"));
const DETACHED_P99: Figure = Figure::MeanOr(&Figure::P(K1, "p99"), &Figure::P(REPEAT, "p99"));

/// The goals, in the order.
pub const GOALS: [GoalSpec; 13] = [
    GoalSpec {
        id: "p50_within_1.3x_floor_d",
        goal: "sense→actuate p50 (iceoryx2, futex events) ≤ 1.3 × floor (d), the bare three-hop futex chain",
        configuration: K1,
        measured: Figure::Ratio("pipeline_over_floor_d_p50"),
        unit: "ratio",
        target: Target::Value(1.3),
        rule: Rule::AtMost,
        closest: Some(Closest { by: By::POver("p50", FD), among: Among::Idle }),
        met: "sense→actuate p50 {p50} µs against the bare futex chain's {chain_p50} µs",
        missed: "{met}: the bare futex chain computes nothing, the pipeline adds the observer's and the controller's compute ({compute_p50} µs p50 in one process, floor a), iceoryx2's loan/send/receive and its notifier's per-notify bookkeeping; floor (a) + floor (d) = {a_plus_d} µs",
        facts: |c| {
            let (fa, fd) = (c.p(FA, "p50"), c.p(FD, "p50"));
            vec![
                ("p50", c.us(K1, "p50")),
                ("chain_p50", c.us(FD, "p50")),
                ("compute_p50", c.us(FA, "p50")),
                ("a_plus_d", us(fa.zip(fd).map(|(a, b)| a + b))),
            ]
        },
    },
    GoalSpec {
        id: "hop_state_p50_within_2us",
        goal: "state → observer hop p50 ≤ 2 µs (futex events)",
        configuration: K1,
        measured: Figure::FirstHop(K1, "p50"),
        unit: "ns",
        target: Target::Value(2_000.0),
        rule: Rule::AtMost,
        closest: None,
        met: "state → observer p50 {hop} µs (socket events {socket_hop} µs, UDS {uds_hop} µs, bare futex chain {chain_hop} µs)",
        missed: "{met}. The hop is stamped at publication: it includes the rest of the plant's send (iceoryx2 delivers to every subscriber, then the notifier's bookkeeping, then the wake) and the observer's wake-up on the same vCPU",
        facts: |c| {
            let fig = |f: Figure| us(c.eval(&f));
            vec![
                ("hop", fig(Figure::FirstHop(K1, "p50"))),
                ("socket_hop", fig(Figure::FirstHop(SOCKET, "p50"))),
                ("uds_hop", fig(Figure::FirstHop(UDS_IDLE, "p50"))),
                ("chain_hop", fig(Figure::FirstHop(FD, "p50"))),
            ]
        },
    },
    GoalSpec {
        id: "hop_estimate_p50_within_2us",
        goal: "observer → controller hop p50 ≤ 2 µs (futex events)",
        configuration: K1,
        measured: Figure::SecondHop(K1, "p50"),
        unit: "ns",
        target: Target::Value(2_000.0),
        rule: Rule::AtMost,
        closest: None,
        met: "observer → controller p50 {hop} µs (socket events {socket_hop} µs, UDS {uds_hop} µs, bare futex chain {chain_hop} µs)",
        missed: "{met}. As for the first hop: publication to the controller's first instruction after the wake-up, on one vCPU",
        facts: |c| {
            let fig = |f: Figure| us(c.eval(&f));
            vec![
                ("hop", fig(Figure::SecondHop(K1, "p50"))),
                ("socket_hop", fig(Figure::SecondHop(SOCKET, "p50"))),
                ("uds_hop", fig(Figure::SecondHop(UDS_IDLE, "p50"))),
                ("chain_hop", fig(Figure::SecondHop(FD, "p50"))),
            ]
        },
    },
    GoalSpec {
        id: "p99_within_35us_repeat",
        goal: "sense→actuate p99 ≤ 35 µs in the detached repeat",
        configuration: REPEAT,
        measured: Figure::P(REPEAT, "p99"),
        unit: "ns",
        target: Target::Value(35_000.0),
        rule: Rule::AtMost,
        closest: None,
        met: "p99 {p99} µs (the key run: {k1_p99} µs)",
        missed: "{met}; the bare 1 kHz timer wakes up to {timer_p99} µs late at p99 in the same run (floor c)",
        facts: |c| vec![("p99", c.us(REPEAT, "p99")), ("k1_p99", c.us(K1, "p99")), ("timer_p99", c.us(FC, "p99"))],
    },
    GoalSpec {
        id: "p9999_within_250us_repeat",
        goal: "sense→actuate p99.99 ≤ 250 µs in the detached repeat",
        configuration: REPEAT,
        measured: Figure::P(REPEAT, "p9999"),
        unit: "ns",
        target: Target::Value(250_000.0),
        rule: Rule::AtMost,
        closest: None,
        met: "p99.99 {p9999} µs (the key run: {k1_p9999} µs)",
        missed: "{met}; timer lateness p99.99 {timer_p9999} µs, max {timer_max} µs in the same run: the VM's stalls decide this tail",
        facts: |c| {
            vec![
                ("p9999", c.us(REPEAT, "p9999")),
                ("k1_p9999", c.us(K1, "p9999")),
                ("timer_p9999", c.us(FC, "p9999")),
                ("timer_max", c.us(FC, "max")),
            ]
        },
    },
    GoalSpec {
        id: "misses_within_socket_events",
        goal: "deadline misses (late commands included) with futex events ≤ with socket events (per 10^6 cycles)",
        configuration: K1,
        measured: Figure::Misses(K1),
        unit: "per 10^6 cycles",
        target: Target::Figure(Figure::Misses(SOCKET)),
        rule: Rule::AtMost,
        closest: None,
        met: "{misses} misses per 10^6 cycles with futex events against {socket_misses} with socket events",
        missed: "{met}: the two runs are separate minutes on a VM whose stalls come in bursts; the bare timer missed {timer_misses} per 10^6 in the same run",
        facts: |c| {
            let n = |v: Option<f64>| format!("{:.0}", v.unwrap_or(0.0));
            vec![
                ("misses", n(c.eval(&Figure::Misses(K1)))),
                ("socket_misses", n(c.eval(&Figure::Misses(SOCKET)))),
                ("timer_misses", n(c.eval(&Figure::Misses(FC)))),
            ]
        },
    },
    GoalSpec {
        id: "p50_within_1.3x_floor_b",
        goal: "sense→actuate p50 ≤ 1.3 × floor (b), the bare three-hop iceoryx2 chain",
        configuration: K1,
        measured: Figure::Ratio("pipeline_over_floor_b_p50"),
        unit: "ratio",
        target: Target::Value(1.3),
        rule: Rule::AtMost,
        closest: Some(Closest { by: By::POver("p50", FB), among: Among::Idle }),
        met: "sense→actuate p50 {p50} µs against the bare chain's {chain_p50} µs",
        missed: "the bare chain (floor b, {chain_p50} µs p50) computes nothing; the pipeline adds the observer's and the controller's compute ({compute_p50} µs p50 as measured in the stages; {floor_a_p50} µs in one process, floor a) and the controller's read of the state service: floor (a) + floor (b) = {a_plus_b_p50} µs against the pipeline's {p50} µs (ratio {over_a_plus_b}). With compute at {compute_pct} % of the chain, 1.3 × the chain is out of reach for any placement; what is left over the sum is the stages' cold caches after each 1 ms gap",
        facts: |c| {
            let compute50 = c.get(K1).and_then(|f| f.compute.as_ref()).map(|x| (x[0].p50 + x[1].p50) as f64);
            let (fa, fb) = (c.p(FA, "p50"), c.p(FB, "p50"));
            vec![
                ("p50", c.us(K1, "p50")),
                ("chain_p50", c.us(FB, "p50")),
                ("compute_p50", us(compute50)),
                ("floor_a_p50", c.us(FA, "p50")),
                ("a_plus_b_p50", us(fa.zip(fb).map(|(a, b)| a + b))),
                ("over_a_plus_b", fmt_ratio(c.ratio("pipeline_over_floor_a_plus_b_p50"))),
                ("compute_pct", format!("{:.0}", fa.zip(fb).map_or(0.0, |(a, b)| 100.0 * a / b))),
            ]
        },
    },
    GoalSpec {
        id: "p99_within_35us",
        goal: "sense→actuate p99 ≤ 35 µs",
        configuration: K1,
        measured: Figure::P(K1, "p99"),
        unit: "ns",
        target: Target::Value(35_000.0),
        rule: Rule::AtMost,
        closest: Some(Closest { by: By::P("p99"), among: Among::All }),
        met: "p99 {p99} µs",
        missed: "{met}; the bare chain's own p99 is {chain_p99} µs and the bare 1 kHz timer wakes up to {timer_p99} µs late at p99 (floor c): the stages sleep ≈ 1 ms between samples, and on this VM a wake-up after an idle gap, and every wake-up of another process, can cost tens of µs (a halted vCPU is woken through the hypervisor: ≈ 36 µs cross-core, measured on this VM). The sum of three such hops and two computations sets the 99th percentile",
        facts: |c| vec![("p99", c.us(K1, "p99")), ("chain_p99", c.us(FB, "p99")), ("timer_p99", c.us(FC, "p99"))],
    },
    GoalSpec {
        id: "p9999_within_250us",
        goal: "sense→actuate p99.99 ≤ 250 µs",
        configuration: K1,
        measured: Figure::P(K1, "p9999"),
        unit: "ns",
        target: Target::Value(250_000.0),
        rule: Rule::AtMost,
        closest: Some(Closest { by: By::P("p9999"), among: Among::LongRuns }),
        met: "p99.99 {p9999} µs",
        missed: "{met}; the same run's floors at p99.99: bare chain {chain_p9999} µs, timer lateness {timer_p9999} µs (max {timer_max} µs): the hypervisor stalls the vCPU now and then (5–40 ms, measured on this VM), and a stall inside the sense→actuate window lands in its tail, whatever the pipeline does",
        facts: |c| {
            vec![
                ("p9999", c.us(K1, "p9999")),
                ("chain_p9999", c.us(FB, "p9999")),
                ("timer_p9999", c.us(FC, "p9999")),
                ("timer_max", c.us(FC, "max")),
            ]
        },
    },
    GoalSpec {
        id: "misses_within_timer_floor",
        goal: "deadline misses ≤ the bare timer floor's (per 10^6 cycles)",
        configuration: K1,
        measured: Figure::Misses(K1),
        unit: "per 10^6 cycles",
        target: Target::Figure(Figure::Misses(FC)),
        rule: Rule::AtMost,
        closest: Some(Closest { by: By::Misses, among: Among::LongIdleRuns }),
        met: "{misses} misses per 10^6 cycles against the bare timer's {timer_misses} ({kinds})",
        missed: "{misses} misses per 10^6 cycles ({kinds}) against the bare timer's {timer_misses} per 10^6 wake-ups > 200 µs late: the pipeline's late starts alone are {late_starts} per 10^6 (the timer's own kind; the two runs are separate minutes on a VM whose stalls come in bursts), the rest are cycles whose command came after the 500 µs budget — a stall that hits between publication and command",
        facts: |c| {
            let k1 = c.get(K1);
            let kinds = k1.map(|f| {
                f.misses.iter().filter(|(_, v)| **v > 0).map(|(k, v)| format!("{v} {k}")).collect::<Vec<_>>().join(", ")
            });
            let late = k1.map(|f| per_million(f.misses.get("late_start").copied().unwrap_or(0), f.cycles));
            let n = |v: Option<f64>| format!("{:.0}", v.unwrap_or(0.0));
            vec![
                ("misses", n(c.eval(&Figure::Misses(K1)))),
                ("timer_misses", n(c.eval(&Figure::Misses(FC)))),
                ("kinds", kinds.unwrap_or_default()),
                ("late_starts", n(late)),
            ]
        },
    },
    GoalSpec {
        id: "iceoryx2_not_slower_than_uds_event",
        goal: "iceoryx2 (futex events) at least as fast as UDS at p50 and p99, event mode",
        configuration: K1,
        measured: Figure::Over(&Figure::P(K1, "p50"), &Figure::P(UDS_IDLE, "p50")),
        unit: "ratio iceoryx2 / UDS p50 (p99 in the reason)",
        target: Target::Value(1.0),
        rule: Rule::NoSlowerThan { than: UDS_IDLE, at: &["p50", "p99"] },
        closest: None,
        met: "iceoryx2 p50 {iox_p50} / p99 {iox_p99} µs, UDS {uds_p50} / {uds_p99} µs; hops p50 iceoryx2 vs UDS (state, estimate, command): {hops} µs",
        missed: "{met}. With futex events an iceoryx2 hop is a futex wake-up plus the sample in shared memory and the notifier port's per-notify bookkeeping (connection update, deadline check, event-id bit set); the 100-byte payload copy that shared memory saves is worth nanoseconds",
        facts: |c| {
            let hop = |n: &str, i: usize| c.get(n).and_then(|f| f.hops.as_ref()).map(|h| h[i].p50 as f64);
            let hops = (0..3).map(|i| format!("{} vs {}", us(hop(K1, i)), us(hop(UDS_IDLE, i)))).collect::<Vec<_>>();
            vec![
                ("iox_p50", c.us(K1, "p50")),
                ("iox_p99", c.us(K1, "p99")),
                ("uds_p50", c.us(UDS_IDLE, "p50")),
                ("uds_p99", c.us(UDS_IDLE, "p99")),
                ("hops", hops.join(", ")),
            ]
        },
    },
    GoalSpec {
        id: "iceoryx2_10x_uds_busy_poll",
        goal: "iceoryx2 ≥ 10 × faster than UDS in busy-poll mode (busy-polled hops, p50)",
        configuration: IOX_BUSY,
        measured: Figure::Ratio("busy_poll_uds_over_iox_hop_p50"),
        unit: "ratio UDS / iceoryx2",
        target: Target::Value(10.0),
        rule: Rule::AtLeast,
        closest: None,
        met: "the two busy-polled hops (state → observer, estimate → controller) p50 sum: iceoryx2 {iox_hops} µs, UDS {uds_hops} µs ({hops_ratio}×; p99 {hops_ratio_p99}×); end to end {iox_p50} vs {uds_p50} µs ({e2e_ratio}×). The one hop whose reader spins alone on its CPU, state → observer: iceoryx2 {iox_hop0} µs, UDS {uds_hop0} µs p50 ({hop0_ratio}×)",
        missed: "{met}. Two vCPUs cannot give each spinner and the plant a CPU of its own: the controller spins on the plant's CPU, so the estimate → controller and command → plant hops are context switches between the plant and the spinner on one vCPU (≈ 10–15 µs here, against ≈ 3 µs for an event wake-up between SCHED_FIFO stages that never spin), and the stamps include the publisher's own send (iceoryx2: loan, write, send and the notification's datagrams). Busy-polling only pays off with a core per spinner; on this VM, with ≈ 5–10 % of each vCPU stolen by the host, even the lone spinner's hop stays in the µs range (a bare iceoryx2 busy-poll hop measured ≈ 0.4 µs on an idle host)",
        facts: |c| {
            let fig = |f: Figure| us(c.eval(&f));
            vec![
                ("iox_hops", fig(Figure::SpinHops(IOX_BUSY, "p50"))),
                ("uds_hops", fig(Figure::SpinHops(UDS_BUSY, "p50"))),
                ("hops_ratio", fmt_ratio(c.ratio("busy_poll_uds_over_iox_hop_p50"))),
                ("hops_ratio_p99", fmt_ratio(c.ratio("busy_poll_uds_over_iox_hop_p99"))),
                ("iox_p50", c.us(IOX_BUSY, "p50")),
                ("uds_p50", c.us(UDS_BUSY, "p50")),
                ("e2e_ratio", fmt_ratio(c.ratio("busy_poll_uds_over_iox_p50"))),
                ("iox_hop0", fig(Figure::FirstHop(IOX_BUSY, "p50"))),
                ("uds_hop0", fig(Figure::FirstHop(UDS_BUSY, "p50"))),
                (
                    "hop0_ratio",
                    fmt_ratio(
                        c.eval(&Figure::Over(&Figure::FirstHop(UDS_BUSY, "p50"), &Figure::FirstHop(IOX_BUSY, "p50"))),
                    ),
                ),
            ]
        },
    },
    GoalSpec {
        id: "monitor_changes_p99_within_5pct",
        goal: "attaching the monitor changes sense→actuate p99 by ≤ 5 %",
        configuration: MONITOR,
        measured: Figure::Ratio("monitor_attached_over_detached_p99"),
        unit: "ratio attached / detached p99",
        target: Target::Value(1.05),
        rule: Rule::NearOne(0.05),
        closest: None,
        met: "p99 attached {mon_p99} µs against {detached_p99} µs, the mean of the detached runs before ({k1_p99} µs) and after it ({repeat_p99} µs): {change_p99} %; p50 {mon_p50} vs {detached_p50} µs ({change_p50} %). The two detached runs differ from each other by {noise} at p99 — the run-to-run noise of this machine, against which a {change_p99} % change is {against_noise}. CPU busy (cpu0/cpu1 %): attached {mon_busy}, detached {k1_busy} / {repeat_busy}",
        missed: "{met}. The monitor runs on the other CPU as an ordinary process and only polls (no listener, no notifier); on the loop's CPU it adds one more subscriber queue to each publication",
        facts: |c| {
            let change = |r: Option<f64>| 100.0 * (r.unwrap_or(1.0) - 1.0);
            let r7 = c.ratio("monitor_attached_over_detached_p99");
            let noise = c.ratio("detached_repeat_over_detached_p99");
            let busy = |n: &str| {
                c.get(n)
                    .map(|f| f.cpu_busy_pct.iter().map(|v| format!("{v:.0}")).collect::<Vec<_>>().join("/"))
                    .unwrap_or_default()
            };
            vec![
                ("mon_p99", c.us(MONITOR, "p99")),
                ("detached_p99", us(c.eval(&DETACHED_P99))),
                ("k1_p99", c.us(K1, "p99")),
                ("repeat_p99", c.us(REPEAT, "p99")),
                ("change_p99", format!("{:+.1}", change(r7))),
                ("mon_p50", c.us(MONITOR, "p50")),
                ("detached_p50", us(c.eval(&DETACHED_P50))),
                ("change_p50", format!("{:+.1}", change(c.ratio("monitor_attached_over_detached_p50")))),
                ("noise", noise.map_or("— (no repeat)".into(), |a| format!("{:+.1} %", 100.0 * (a - 1.0)))),
                (
                    "against_noise",
                    match noise {
                        Some(a) if (r7.unwrap_or(1.0) - 1.0).abs() <= (a - 1.0).abs() => "within that noise",
                        Some(_) => "larger than that noise",
                        None => "not comparable",
                    }
                    .to_owned(),
                ),
                ("mon_busy", busy(MONITOR)),
                ("k1_busy", busy(K1)),
                ("repeat_busy", busy(REPEAT)),
            ]
        },
    },
];

/// The goal ids of [`GOALS`], in order.
pub const fn goal_ids() -> [&'static str; GOALS.len()] {
    let mut ids = [""; GOALS.len()];
    let mut i = 0;
    while i < ids.len() {
        ids[i] = GOALS[i].id;
        i += 1;
    }
    ids
}

/// The ratio keys of [`RATIOS`], in order.
pub const fn ratio_keys() -> [&'static str; RATIOS.len()] {
    let mut keys = [""; RATIOS.len()];
    let mut i = 0;
    while i < keys.len() {
        keys[i] = RATIOS[i].key;
        i += 1;
    }
    keys
}

fn us(v: Option<f64>) -> String {
    v.map_or("—".to_owned(), fmt_us)
}

mod eval;
pub use eval::{Ctx, Verdicts, verdicts};
