//! What the benchmark runs, in which order and for how long.
//!
//! The factors of the issue crossed in full — 3 placements × SCHED_FIFO on/off ×
//! `/dev/cpu_dma_latency` held or not × idle/stressed — are 24 configurations; at 60 s
//! each they alone would take 24 minutes. So the run is split in two tiers:
//!
//! - **key configurations** get the full [`Durations::key_s`] (60 s): the supervisor's
//!   default placement (iceoryx2 with the default futex events) idle and stressed, the
//!   same pipeline with iceoryx2's socket events ([`names::IOX_SOCKET`]) and over Unix
//!   sockets, and the default with the monitor attached ([`Durations::monitor_s`], 30 s)
//!   — bracketed by the detached default before and a detached repeat after it
//!   ([`names::DEFAULT_IDLE_REPEAT`], half as long), so that the monitor's effect is
//!   compared against two detached runs and their own difference (the machine's
//!   run-to-run noise) is measured in the same run;
//! - **the rest of the factorial** gets [`Durations::short_s`] (5 s) each.
//!
//! The floors run at the default placement, next to the key configurations they are
//! compared with: (a) compute only, (b) the bare iceoryx2 chain (socket events), (c) the
//! bare timer, (d) the bare futex chain (no iceoryx2); (b) and (c) also under stress.
//! Busy-poll runs once per transport, at the one placement that allows it on two CPUs
//! (see [`Placement::busy_poll`]). Idle configurations run first, then the stressor starts
//! once and every stressed configuration runs under it.
//!
//! To make room for the socket-events key run and floor (d) within ≈ 10 minutes, three
//! runs were shortened (the least informative for the time they took): the monitor run
//! 60 → 30 s (its goal compares p99s, which 3·10^4 cycles resolve), floor (c) 60 → 30 s
//! (misses are counted as rates), and the short factorial cells 7 → 5 s.
//!
//! "All loop stages on one core" with SCHED_FIFO off is the default placement with
//! SCHED_FIFO off (same CPU, same policy): it is measured once and listed under both
//! names ([`Config::same_as`]).

use crate::bench::node::WaitMode;
use crate::declaration::{Declaration, Role};
use exo_shared::rt::RtConfig;
use serde::Serialize;

/// How long each tier runs, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Durations {
    /// Key pipeline configurations.
    pub key_s: f64,
    /// The monitor-attached run (a key configuration, shortened to make room for the
    /// event variants' runs).
    pub monitor_s: f64,
    /// The rest of the factorial.
    pub short_s: f64,
    /// Floor (a), compute only.
    pub compute_s: f64,
    /// Floors (b) and (d) at the default placement, idle.
    pub chain_s: f64,
    /// Floor (c) at the default placement, idle.
    pub timer_s: f64,
    /// Floors (b) and (c) under stress.
    pub floor_stress_s: f64,
    /// The busy-poll runs.
    pub busy_s: f64,
    /// Simulated length of the lock-step run.
    pub lockstep_sim_s: f64,
}

impl Durations {
    /// The full benchmark (≈ 9–10 minutes with start-up and stop of every run).
    pub fn full() -> Self {
        Self {
            key_s: 60.0,
            monitor_s: 30.0,
            short_s: 5.0,
            compute_s: 5.0,
            chain_s: 30.0,
            timer_s: 30.0,
            floor_stress_s: 10.0,
            busy_s: 10.0,
            lockstep_sim_s: 10.0,
        }
    }

    /// `--quick`: everything shrunk for CI (≤ 1 minute); the figures are a smoke test,
    /// not a measurement.
    pub fn quick() -> Self {
        Self {
            key_s: 2.0,
            monitor_s: 1.0,
            short_s: 0.5,
            compute_s: 0.5,
            chain_s: 1.0,
            timer_s: 1.0,
            floor_stress_s: 0.5,
            busy_s: 0.5,
            lockstep_sim_s: 2.0,
        }
    }
}

/// A named placement of the three loop stages (and of an attached monitor).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Placement {
    /// `default`, `one-core`, `plant-alone` or `busy-poll`.
    pub name: &'static str,
    /// The plant's settings.
    pub plant: RtConfig,
    /// The observer's settings.
    pub observer: RtConfig,
    /// The controller's settings.
    pub controller: RtConfig,
    /// Where an attached monitor runs.
    pub monitor_cpu: Option<usize>,
}

fn other_cpu(cpu: Option<usize>) -> usize {
    let n = exo_shared::rt::online_cpus().max(2);
    (cpu.unwrap_or(1) + 1) % n
}

impl Placement {
    /// The supervisor's default, as `services/pipeline.toml` declares it.
    pub fn default_of(decl: &Declaration) -> Self {
        let rt = |r: Role| decl.get(r).map(|d| d.rt()).unwrap_or_default();
        Self {
            name: "default",
            plant: rt(Role::Plant),
            observer: rt(Role::Observer),
            controller: rt(Role::Controller),
            monitor_cpu: decl.get(Role::Monitor).and_then(|d| d.cpu),
        }
    }

    /// All loop stages on the plant's CPU at one and the same SCHED_FIFO priority (the
    /// plant's): a consumer woken by its producer waits until the producer blocks,
    /// instead of preempting it as in the default.
    pub fn one_core(default: &Self) -> Self {
        let mut p = default.clone();
        p.name = "one-core";
        for s in [&mut p.observer, &mut p.controller] {
            s.cpu = default.plant.cpu;
            s.fifo_priority = default.plant.fifo_priority;
        }
        p
    }

    /// The plant alone on its CPU, observer and controller on the other one.
    pub fn plant_alone(default: &Self) -> Self {
        let mut p = default.clone();
        p.name = "plant-alone";
        let other = other_cpu(default.plant.cpu);
        p.observer.cpu = Some(other);
        p.controller.cpu = Some(other);
        p
    }

    /// The busy-poll placement: two spinners on two CPUs, never two on one. The observer
    /// spins on the other CPU at its declared priority; the controller spins on the
    /// plant's CPU below the plant's priority (the plant preempts it when its timer fires,
    /// and sleeps on its command's event, a same-CPU wake-up). Both spin in a window
    /// bounded per input ([`exo_shared::transport::SPIN_MAX_NS`]), which is what allows
    /// SCHED_FIFO. No DMA-latency request: the spinning CPUs do not idle.
    pub fn busy_poll(default: &Self) -> Self {
        let mut p = default.clone();
        p.name = "busy-poll";
        p.plant.dma_latency_zero = false;
        p.observer.cpu = Some(other_cpu(default.plant.cpu));
        p.controller.cpu = default.plant.cpu;
        p.controller.fifo_priority = default.plant.fifo_priority.map(|f| (f - 5).max(1));
        p
    }

    /// The same placement with SCHED_FIFO requested as declared (`true`) or not at all.
    pub fn with_fifo(mut self, on: bool) -> Self {
        if !on {
            for s in [&mut self.plant, &mut self.observer, &mut self.controller] {
                s.fifo_priority = None;
            }
        }
        self
    }

    /// The same placement with the plant holding `/dev/cpu_dma_latency` at 0 (`true`) or
    /// nobody holding it.
    pub fn with_dma(mut self, on: bool) -> Self {
        self.plant.dma_latency_zero = on;
        self.observer.dma_latency_zero = false;
        self.controller.dma_latency_zero = false;
        self
    }
}

/// The command-line flags of a placement's settings (the stages' and the bench node's).
pub fn rt_args(rt: &RtConfig) -> Vec<String> {
    let mut a = Vec::new();
    if let Some(c) = rt.cpu {
        a.extend(["--cpu".to_owned(), c.to_string()]);
    }
    if let Some(p) = rt.fifo_priority {
        a.extend(["--fifo".to_owned(), p.to_string()]);
    }
    if rt.mlockall {
        a.push("--mlockall".to_owned());
    }
    if rt.dma_latency_zero {
        a.push("--dma-latency".to_owned());
    }
    a
}

/// What a configuration runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum What {
    /// The pipeline: `exo-observer`, `exo-controller`, `exo-plant` over iceoryx2, or the
    /// bench node's stage roles over either transport.
    Pipeline {
        /// Samples over iceoryx2 (`false`: Unix datagrams).
        iceoryx2: bool,
        /// iceoryx2's events on the futex variant (`pipeline.event = "futex"`, the
        /// default); `false`: iceoryx2's socket events (and always for UDS).
        futex: bool,
        /// The bench node's stage roles (`false`: the real stage binaries; UDS is always
        /// the node).
        node: bool,
        /// Event-driven or busy-poll.
        busy_poll: bool,
        /// A monitor attached.
        monitor: bool,
    },
    /// Floor (a): the stages as function calls.
    Compute,
    /// Floor (b): the bare iceoryx2 chain.
    Chain,
    /// Floor (c): the bare timer loop.
    Timer,
    /// Floor (d): the bare three-hop futex chain (no iceoryx2).
    FutexChain,
}

impl What {
    /// The report's kind name.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Pipeline { .. } => "pipeline",
            Self::Compute => "floor-a",
            Self::Chain => "floor-b",
            Self::Timer => "floor-c",
            Self::FutexChain => "floor-d",
        }
    }

    /// The wait mode of the observer and controller.
    pub fn wait(&self) -> WaitMode {
        match self {
            Self::Pipeline { busy_poll: true, .. } => WaitMode::Spin,
            _ => WaitMode::Event,
        }
    }
}

/// One configuration of the benchmark.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Config {
    /// Unique name, e.g. `iox-default-fifo-dma-idle`.
    pub name: String,
    /// What runs.
    pub what: What,
    /// Where it runs.
    pub placement: Placement,
    /// SCHED_FIFO requested.
    pub fifo: bool,
    /// `/dev/cpu_dma_latency` held at 0.
    pub dma: bool,
    /// Under the CPU stressor.
    pub stress: bool,
    /// Run length, s.
    pub duration_s: f64,
    /// A key configuration (full length).
    pub key: bool,
    /// Part of the placement × FIFO × DMA × stress factorial.
    pub factorial: bool,
    /// Not run: identical settings to this configuration, whose figures it shares.
    pub same_as: Option<String>,
}

fn on_off(b: bool, on: &str, off: &str) -> String {
    if b { on.to_owned() } else { off.to_owned() }
}

/// The name of a pipeline configuration.
/// (iceoryx2 with the default futex events; [`names::IOX_SOCKET`] is the socket twin).
pub fn pipeline_name(iceoryx2: bool, placement: &str, fifo: bool, dma: bool, stress: bool) -> String {
    format!(
        "{}-{placement}-{}-{}-{}",
        if iceoryx2 { "iox" } else { "uds" },
        on_off(fifo, "fifo", "nofifo"),
        on_off(dma, "dma", "nodma"),
        on_off(stress, "stress", "idle")
    )
}

/// The key configuration names the report is built around.
pub mod names {
    /// The supervisor's default, idle.
    pub const DEFAULT_IDLE: &str = "iox-default-fifo-dma-idle";
    /// The supervisor's default under the stressor.
    pub const DEFAULT_STRESS: &str = "iox-default-fifo-dma-stress";
    /// The same pipeline over Unix datagrams.
    pub const UDS_IDLE: &str = "uds-default-fifo-dma-idle";
    /// The same pipeline with iceoryx2's socket events (`pipeline.event = "socket"`).
    pub const IOX_SOCKET: &str = "iox-socket-default-fifo-dma-idle";
    /// The default with the monitor attached.
    pub const MONITOR: &str = "iox-default-fifo-dma-idle-monitor";
    /// The default, idle, detached again right after the monitor run (the other side of
    /// the detached / attached / detached bracket).
    pub const DEFAULT_IDLE_REPEAT: &str = "iox-default-fifo-dma-idle-repeat";
    /// Busy-poll over iceoryx2 (the bench node's stage roles).
    pub const IOX_BUSY: &str = "iox-busy-poll-idle";
    /// The bench node's stage roles over iceoryx2, event-driven, default placement: checks
    /// that the node's loops match the binaries' (the UDS pipeline runs on them).
    pub const NODE_IOX: &str = "iox-node-default-fifo-dma-idle";
    /// Busy-poll over Unix datagrams.
    pub const UDS_BUSY: &str = "uds-busy-poll-idle";
    /// Floor (a).
    pub const FLOOR_A: &str = "floor-a-compute-default-idle";
    /// Floor (b), idle.
    pub const FLOOR_B: &str = "floor-b-chain-default-idle";
    /// Floor (b), stressed.
    pub const FLOOR_B_STRESS: &str = "floor-b-chain-default-stress";
    /// Floor (c), idle.
    pub const FLOOR_C: &str = "floor-c-timer-default-idle";
    /// Floor (c), stressed.
    pub const FLOOR_C_STRESS: &str = "floor-c-timer-default-stress";
    /// Floor (d), idle: the bare futex chain.
    pub const FLOOR_D: &str = "floor-d-futex-chain-default-idle";
}

/// Every configuration, in run order: the idle block, then the stressed block.
pub fn plan(default: &Placement, d: &Durations) -> Vec<Config> {
    let base = |name: &str, what: What, placement: Placement, stress: bool, duration_s: f64, key: bool| Config {
        name: name.to_owned(),
        what,
        fifo: placement.plant.fifo_priority.is_some(),
        dma: placement.plant.dma_latency_zero,
        placement,
        stress,
        duration_s,
        key,
        factorial: false,
        same_as: None,
    };
    let iox = What::Pipeline { iceoryx2: true, futex: true, node: false, busy_poll: false, monitor: false };
    let mut out = Vec::new();
    for stress in [false, true] {
        if !stress {
            out.push(base(names::FLOOR_A, What::Compute, default.clone(), false, d.compute_s, false));
        }
        let mut k = base(names::DEFAULT_IDLE, iox, default.clone(), stress, d.key_s, true);
        k.factorial = true;
        if stress {
            k.name = names::DEFAULT_STRESS.to_owned();
        }
        out.push(k);
        if stress {
            out.push(base(names::FLOOR_B_STRESS, What::Chain, default.clone(), true, d.floor_stress_s, false));
            out.push(base(names::FLOOR_C_STRESS, What::Timer, default.clone(), true, d.floor_stress_s, false));
        } else {
            let mon = What::Pipeline { iceoryx2: true, futex: true, node: false, busy_poll: false, monitor: true };
            out.push(base(names::MONITOR, mon, default.clone(), false, d.monitor_s, true));
            out.push(base(names::DEFAULT_IDLE_REPEAT, iox, default.clone(), false, d.key_s / 2.0, false));
            out.push(base(names::FLOOR_B, What::Chain, default.clone(), false, d.chain_s, false));
            out.push(base(names::FLOOR_D, What::FutexChain, default.clone(), false, d.chain_s, false));
            let socket = What::Pipeline { iceoryx2: true, futex: false, node: false, busy_poll: false, monitor: false };
            out.push(base(names::IOX_SOCKET, socket, default.clone(), false, d.key_s, true));
            let uds = What::Pipeline { iceoryx2: false, futex: false, node: true, busy_poll: false, monitor: false };
            out.push(base(names::UDS_IDLE, uds, default.clone(), false, d.key_s, true));
            let node = What::Pipeline { iceoryx2: true, futex: true, node: true, busy_poll: false, monitor: false };
            out.push(base(names::NODE_IOX, node, default.clone(), false, d.short_s, false));
            out.push(base(names::FLOOR_C, What::Timer, default.clone(), false, d.timer_s, false));
            let busy = Placement::busy_poll(default);
            for (name, iceoryx2) in [(names::IOX_BUSY, true), (names::UDS_BUSY, false)] {
                let w = What::Pipeline { iceoryx2, futex: iceoryx2, node: true, busy_poll: true, monitor: false };
                out.push(base(name, w, busy.clone(), false, d.busy_s, false));
            }
        }
        // The rest of the factorial, short.
        for placement in [default.clone(), Placement::one_core(default), Placement::plant_alone(default)] {
            for fifo in [true, false] {
                for dma in [true, false] {
                    let name = pipeline_name(true, placement.name, fifo, dma, stress);
                    if out.iter().any(|c| c.name == name) {
                        continue;
                    }
                    let p = placement.clone().with_fifo(fifo).with_dma(dma);
                    let mut c = base(&name, iox, p, stress, d.short_s, false);
                    c.factorial = true;
                    if placement.name == "one-core" && !fifo {
                        c.same_as = Some(pipeline_name(true, "default", fifo, dma, stress));
                    }
                    out.push(c);
                }
            }
        }
    }
    out
}

/// `services/pipeline.toml`'s placement, written out (for tests that plan without reading
/// the declaration).
#[cfg(test)]
pub(crate) fn sample_default() -> Placement {
    let rt = |fifo| RtConfig { cpu: Some(1), fifo_priority: Some(fifo), mlockall: true, dma_latency_zero: false };
    Placement {
        name: "default",
        plant: RtConfig { dma_latency_zero: true, ..rt(80) },
        observer: rt(85),
        controller: rt(85),
        monitor_cpu: Some(0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default() -> Placement {
        sample_default()
    }

    #[test]
    fn the_plan_covers_every_factor_once_and_names_are_unique() {
        let p = plan(&default(), &Durations::full());
        let mut names: Vec<&str> = p.iter().map(|c| c.name.as_str()).collect();
        names.sort();
        let n = names.len();
        names.dedup();
        assert_eq!(names.len(), n, "duplicate names");
        // 3 placements × FIFO × DMA × stress.
        assert_eq!(p.iter().filter(|c| c.factorial).count(), 24);
        // one-core without FIFO is the default without FIFO.
        assert_eq!(p.iter().filter(|c| c.same_as.is_some()).count(), 4);
        for c in &p {
            if let Some(t) = &c.same_as {
                let target = p.iter().find(|x| &x.name == t).expect("alias target exists");
                assert_eq!(
                    (target.placement.plant.clone(), target.placement.observer.clone()),
                    (c.placement.plant.clone(), c.placement.observer.clone())
                );
            }
        }
        // Stressed configurations come after every idle one.
        let first_stress = p.iter().position(|c| c.stress).unwrap();
        assert!(p[first_stress..].iter().all(|c| c.stress));
    }

    #[test]
    fn the_full_plan_fits_its_budget() {
        let d = Durations::full();
        let total: f64 = plan(&default(), &d).iter().filter(|c| c.same_as.is_none()).map(|c| c.duration_s).sum();
        // Measurement time; start-up and stop add ≈ 1 s per run.
        assert!(total <= 540.0, "{total}");
        let q: f64 =
            plan(&default(), &Durations::quick()).iter().filter(|c| c.same_as.is_none()).map(|c| c.duration_s).sum();
        assert!(q <= 30.0, "{q}");
    }

    #[test]
    fn busy_poll_never_puts_two_spinners_on_one_cpu_nor_a_spinner_above_the_plant() {
        let b = Placement::busy_poll(&default());
        assert_ne!(b.observer.cpu, b.controller.cpu);
        // The controller shares the plant's CPU below the plant's priority.
        assert_eq!(b.controller.cpu, b.plant.cpu);
        assert!(b.controller.fifo_priority < b.plant.fifo_priority);
        assert!(!b.plant.dma_latency_zero);
    }

    #[test]
    fn placements_differ_as_documented() {
        let d = default();
        let one = Placement::one_core(&d);
        assert_eq!(one.observer.fifo_priority, d.plant.fifo_priority);
        let alone = Placement::plant_alone(&d);
        assert_eq!(alone.observer.cpu, Some(0));
        assert_eq!(alone.plant.cpu, Some(1));
        let off = d.clone().with_fifo(false).with_dma(false);
        assert!(off.plant.fifo_priority.is_none() && !off.plant.dma_latency_zero);
        assert_eq!(rt_args(&d.plant), ["--cpu", "1", "--fifo", "80", "--mlockall", "--dma-latency"]);
    }
}
