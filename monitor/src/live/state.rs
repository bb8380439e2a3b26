//! What the monitor knows about a run: [`MonitorState`], updated sample by sample from
//! the pipeline's services and read by the TUI, the headless JSON lines and the summary.
//!
//! Everything here is plain data and pure updates (no clock, no I/O): the caller passes
//! the monotonic time in, so tests build any state they want.
//!
//! | shown | from |
//! |---|---|
//! | state, cycles, misses, rate | heartbeats (`health`, 10 Hz per process) |
//! | stalled / dead | heartbeat age (> [`STALLED_AFTER_NS`] / > [`DEAD_AFTER_NS`]) or the process's iceoryx2 node dead or gone |
//! | sense→actuate percentiles | `truth.sense_to_actuate_ns`, every cycle, last [`LATENCY_WINDOW_S`] s |
//! | observer / controller compute | `estimate.compute_ns` / `command.compute_ns`, every sample, last [`LATENCY_WINDOW_S`] s |
//! | plant compute, input latencies | the latest heartbeat's 100 ms window |
//! | charts, tracking RMS, lost samples | `truth`: one trace row per cycle |

use crate::live::seq::{SeqEvent, SeqTracker};
use crate::live::window::SlidingLatency;
use exo_shared::ipc::NodeInfo;
use exo_shared::timing::Latency;
use exo_shared::trace::PlantMode;
use exo_shared::wire::{
    Health, JointState, LatencySummary, PlantTruth, ProcessKind, StageState, TorqueCommand, TorqueEstimate,
};
use std::collections::VecDeque;

/// A heartbeat older than this marks its process stalled, ns (5 missed heartbeats).
pub const STALLED_AFTER_NS: u64 = 500_000_000;
/// A heartbeat older than this marks its process dead, ns.
pub const DEAD_AFTER_NS: u64 = 1_000_000_000;
/// Rates are computed over the heartbeats of this long, ns.
pub const RATE_WINDOW_NS: u64 = 1_000_000_000;
/// Sliding window of the latency percentiles, s.
pub const LATENCY_WINDOW_S: u64 = 5;
/// Simulated time the charts show, s.
pub const CHART_SPAN_S: f64 = 10.0;
/// The charts keep every n-th cycle (100 Hz of a 1 kHz run).
pub const CHART_DECIMATION: u64 = 10;
/// The tracking RMS counts samples from this simulated time on, s (the metrics' t ≥ 1 s,
/// MODEL.md [I-14]: the first second is the wearer's start-up transient).
pub const RMS_FROM_S: f64 = 1.0;

/// The loop stages, in the order the monitor shows them.
pub const STAGES: [ProcessKind; 3] = ProcessKind::STAGES;

/// What a process is doing, as the monitor sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Liveness {
    /// No heartbeat seen yet.
    Absent,
    /// Heartbeat says starting.
    Starting,
    /// Heartbeat says ready (waiting for peers or input).
    Ready,
    /// Heartbeat says running.
    Running,
    /// Plant in safe mode.
    Safe,
    /// Heartbeat says stopping.
    Stopping,
    /// No heartbeat for more than [`STALLED_AFTER_NS`].
    Stalled,
    /// No heartbeat for more than [`DEAD_AFTER_NS`], or its node is dead or gone without
    /// a stopping heartbeat.
    Dead,
    /// Said it was stopping and is gone.
    Stopped,
}

impl Liveness {
    /// The name shown and written in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Self::Absent => "absent",
            Self::Starting => "starting",
            Self::Ready => "ready",
            Self::Running => "running",
            Self::Safe => "safe",
            Self::Stopping => "stopping",
            Self::Stalled => "stalled",
            Self::Dead => "dead",
            Self::Stopped => "stopped",
        }
    }

    /// Running or in safe mode (cycling).
    pub fn is_active(self) -> bool {
        matches!(self, Self::Running | Self::Safe)
    }
}

/// What the node list says about a process (matched by pid).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NodeSeen {
    /// Not listed yet since its last heartbeat.
    #[default]
    Unknown,
    /// Its node is alive.
    Alive,
    /// Its node is dead (the process died without cleaning up).
    Dead,
    /// Its node is gone (the process ended, or died and was cleaned up).
    Gone,
}

/// One process of the loop.
#[derive(Debug, Clone)]
pub struct ProcessView {
    /// Which one.
    pub kind: ProcessKind,
    /// Its latest heartbeat.
    pub last: Option<Health>,
    /// Heartbeats received.
    pub heartbeats: u64,
    /// Its node in the latest node list.
    pub node: NodeSeen,
    /// (stamp, cycles) of the heartbeats of the last [`RATE_WINDOW_NS`].
    history: VecDeque<(u64, u64)>,
    /// Compute time per sample (observer, controller: from their samples), sliding.
    pub compute: SlidingLatency,
    /// Compute time per sample since attaching.
    pub compute_total: Latency,
    /// Its data stream (state, estimate or command).
    pub stream: SeqTracker,
}

impl ProcessView {
    /// A process not seen yet.
    pub fn new(kind: ProcessKind) -> Self {
        Self {
            kind,
            last: None,
            heartbeats: 0,
            node: NodeSeen::Unknown,
            history: VecDeque::new(),
            compute: SlidingLatency::new(LATENCY_WINDOW_S),
            compute_total: Latency::new(),
            stream: SeqTracker::default(),
        }
    }

    /// Takes one heartbeat.
    pub fn on_health(&mut self, h: &Health) {
        if self.last.is_some_and(|l| l.pid != h.pid) {
            // Another process of the same kind (a restart): its counters start again.
            self.history.clear();
            self.node = NodeSeen::Unknown;
        }
        if self.last.is_some_and(|l| l.pid == h.pid && h.stamp_ns < l.stamp_ns) {
            return; // an older heartbeat (history delivered after a newer one)
        }
        self.heartbeats += 1;
        self.last = Some(*h);
        self.history.push_back((h.stamp_ns, h.cycles));
        while self.history.front().is_some_and(|(s, _)| s + RATE_WINDOW_NS < h.stamp_ns) {
            self.history.pop_front();
        }
    }

    /// Takes a node list made at `listed_ns`.
    pub fn on_nodes(&mut self, nodes: &[NodeInfo], listed_ns: u64) {
        let Some(h) = self.last else { return };
        self.node = match nodes.iter().find(|n| n.pid == Some(h.pid)) {
            Some(n) if n.alive == Some(true) => NodeSeen::Alive,
            Some(n) if n.alive == Some(false) => NodeSeen::Dead,
            Some(_) => NodeSeen::Unknown,
            // The node exists before the first heartbeat, so a list made after a heartbeat
            // without the node means the process has ended since.
            None if listed_ns > h.stamp_ns => NodeSeen::Gone,
            None => NodeSeen::Unknown,
        };
    }

    /// Age of the latest heartbeat at `now_ns`, ns.
    pub fn age_ns(&self, now_ns: u64) -> Option<u64> {
        self.last.map(|h| now_ns.saturating_sub(h.stamp_ns))
    }

    /// What it is doing at `now_ns`.
    pub fn liveness(&self, now_ns: u64) -> Liveness {
        let Some(h) = self.last else { return Liveness::Absent };
        let age = now_ns.saturating_sub(h.stamp_ns);
        let stopping = h.stage_state() == Some(StageState::Stopping);
        match self.node {
            NodeSeen::Dead => return Liveness::Dead,
            NodeSeen::Gone => return if stopping { Liveness::Stopped } else { Liveness::Dead },
            NodeSeen::Unknown | NodeSeen::Alive => {}
        }
        if stopping {
            return if age > STALLED_AFTER_NS { Liveness::Stopped } else { Liveness::Stopping };
        }
        if age > DEAD_AFTER_NS {
            return Liveness::Dead;
        }
        if age > STALLED_AFTER_NS {
            return Liveness::Stalled;
        }
        match h.stage_state() {
            Some(StageState::Starting) | None => Liveness::Starting,
            Some(StageState::Ready) => Liveness::Ready,
            Some(StageState::Running) => Liveness::Running,
            Some(StageState::Safe) => Liveness::Safe,
            Some(StageState::Stopping) => Liveness::Stopping,
        }
    }

    /// Cycles per second over the last [`RATE_WINDOW_NS`] of heartbeats; 0 when the process
    /// is stalled, dead or stopped; `None` before two heartbeats.
    pub fn rate_hz(&self, now_ns: u64) -> Option<f64> {
        match self.liveness(now_ns) {
            Liveness::Absent => return None,
            Liveness::Stalled | Liveness::Dead | Liveness::Stopped => return Some(0.0),
            _ => {}
        }
        let (&(s0, c0), &(s1, c1)) = (self.history.front()?, self.history.back()?);
        if s1 <= s0 {
            return None;
        }
        Some(c1.saturating_sub(c0) as f64 / ((s1 - s0) as f64 * 1e-9))
    }

    /// The compute-time percentiles shown for it: the sliding window of its samples
    /// (observer, controller), else its latest heartbeat's 100 ms window (plant). Returns
    /// the summary and its window in seconds.
    pub fn compute_summary(&self, now_ns: u64) -> (LatencySummary, f64) {
        let s = self.compute.summary(now_ns);
        if s.count > 0 || self.kind != ProcessKind::Plant {
            (s, self.compute.span_s() as f64)
        } else {
            (self.last.map(|h| h.compute).unwrap_or_default(), 0.1)
        }
    }
}

/// Which services the monitor has opened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Attached {
    /// `state`.
    pub state: bool,
    /// `estimate`.
    pub estimate: bool,
    /// `command`.
    pub command: bool,
    /// `truth`.
    pub truth: bool,
    /// `health`.
    pub health: bool,
}

impl Attached {
    /// Every service is open.
    pub fn all(&self) -> bool {
        self.state && self.estimate && self.command && self.truth && self.health
    }

    /// As JSON booleans by service name.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "state": self.state, "estimate": self.estimate, "command": self.command,
            "truth": self.truth, "health": self.health,
        })
    }
}

/// Root-mean-square tracking errors over the samples received with t ≥ [`RMS_FROM_S`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingRms {
    /// Σ (q_e − q_ed)², per joint.
    pub exo_sq: [f64; 2],
    /// Σ (q_h − q_d)², per joint.
    pub human_sq: [f64; 2],
    /// Samples counted.
    pub n: u64,
}

impl TrackingRms {
    /// Counts one sample.
    pub fn add(&mut self, t: &PlantTruth) {
        if t.t_sim_s < RMS_FROM_S {
            return;
        }
        for j in 0..2 {
            self.exo_sq[j] += (t.q_e_rad[j] - t.q_ed_rad[j]).powi(2);
            self.human_sq[j] += (t.q_h_rad[j] - t.q_d_rad[j]).powi(2);
        }
        self.n += 1;
    }

    /// (exo [hip, knee], human [hip, knee]) in rad, once a sample was counted.
    pub fn rms(&self) -> Option<([f64; 2], [f64; 2])> {
        if self.n == 0 {
            return None;
        }
        let n = self.n as f64;
        let r = |a: [f64; 2]| [(a[0] / n).sqrt(), (a[1] / n).sqrt()];
        Some((r(self.exo_sq), r(self.human_sq)))
    }
}

/// One chart point: the signals of the charts at one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChartPoint {
    /// t, s.
    pub t_s: f64,
    /// Gait reference q_d, rad.
    pub q_d: [f64; 2],
    /// Human angle q_h, rad.
    pub q_h: [f64; 2],
    /// Exoskeleton angle q_e, rad.
    pub q_e: [f64; 2],
    /// Target trajectory q_ed, rad.
    pub q_ed: [f64; 2],
    /// HTMO estimate T_o, N·m.
    pub t_o: [f64; 2],
    /// True patient torque τ_h, N·m.
    pub tau_h: [f64; 2],
    /// True interaction torque τ_Jh, N·m.
    pub tau_jh: [f64; 2],
    /// Desired interaction torque τ_Jhd, N·m.
    pub tau_jhd: [f64; 2],
}

impl ChartPoint {
    /// The point of a truth sample.
    pub fn of(t: &PlantTruth) -> Self {
        Self {
            t_s: t.t_sim_s,
            q_d: t.q_d_rad,
            q_h: t.q_h_rad,
            q_e: t.q_e_rad,
            q_ed: t.q_ed_rad,
            t_o: t.tau_hat_nm,
            tau_h: t.tau_h_nm,
            tau_jh: t.tau_jh_nm,
            tau_jhd: t.tau_jhd_nm,
        }
    }
}

/// The four chart kinds, each an actual signal against what it should follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChartKind {
    /// q_h vs q_d.
    Human,
    /// q_e vs q_ed.
    Exo,
    /// T_o vs τ_h.
    Htmo,
    /// τ_Jh vs τ_Jhd.
    Interaction,
}

impl ChartKind {
    /// Every kind, in display order.
    pub const ALL: [ChartKind; 4] = [Self::Human, Self::Exo, Self::Htmo, Self::Interaction];

    /// (actual, reference) series names.
    pub fn names(self) -> (&'static str, &'static str) {
        match self {
            Self::Human => ("q_h", "q_d"),
            Self::Exo => ("q_e", "q_ed"),
            Self::Htmo => ("T_o", "τ_h"),
            Self::Interaction => ("τ_Jh", "τ_Jhd"),
        }
    }

    /// Unit of both series.
    pub fn unit(self) -> &'static str {
        match self {
            Self::Human | Self::Exo => "rad",
            Self::Htmo | Self::Interaction => "N·m",
        }
    }

    /// (actual, reference) of joint `j` at a point.
    pub fn values(self, p: &ChartPoint, j: usize) -> (f64, f64) {
        match self {
            Self::Human => (p.q_h[j], p.q_d[j]),
            Self::Exo => (p.q_e[j], p.q_ed[j]),
            Self::Htmo => (p.t_o[j], p.tau_h[j]),
            Self::Interaction => (p.tau_jh[j], p.tau_jhd[j]),
        }
    }
}

/// The last [`CHART_SPAN_S`] of simulated time, every [`CHART_DECIMATION`]-th cycle.
#[derive(Debug, Clone, Default)]
pub struct ChartBuffer {
    /// Oldest first.
    pub points: VecDeque<ChartPoint>,
}

impl ChartBuffer {
    /// Adds a point and drops those older than the span.
    pub fn push(&mut self, p: ChartPoint) {
        self.points.push_back(p);
        while self.points.front().is_some_and(|f| f.t_s < p.t_s - CHART_SPAN_S) {
            self.points.pop_front();
        }
    }
}

/// Everything the monitor shows.
#[derive(Debug, Clone)]
pub struct MonitorState {
    /// The run prefix.
    pub prefix: String,
    /// CLOCK_MONOTONIC when the monitor started, ns.
    pub started_ns: u64,
    /// CLOCK_MONOTONIC of the latest update, ns (what "now" is for ages and windows).
    pub now_ns: u64,
    /// Services open.
    pub attached: Attached,
    /// plant, observer, controller.
    pub processes: [ProcessView; 3],
    /// The truth stream (one trace row per cycle): received and lost samples.
    pub truth: SeqTracker,
    /// Heartbeats received (all processes).
    pub heartbeats: u64,
    /// The latest truth sample.
    pub latest: Option<PlantTruth>,
    /// Tracking errors so far (of the current plant run).
    pub rms: TrackingRms,
    /// Chart data.
    pub chart: ChartBuffer,
    /// Sense→actuate latency from the truth samples, sliding.
    pub sense_to_actuate: SlidingLatency,
    /// Sense→actuate latency since attaching.
    pub sense_to_actuate_total: Latency,
    /// When the latest node list was made, ns.
    pub nodes_listed_ns: Option<u64>,
    /// The last IPC problem (a service that could not be opened or read), for display.
    pub last_error: Option<String>,
}

impl MonitorState {
    /// A monitor of `prefix` started at `now_ns` that has seen nothing yet.
    pub fn new(prefix: &str, now_ns: u64) -> Self {
        Self {
            prefix: prefix.to_owned(),
            started_ns: now_ns,
            now_ns,
            attached: Attached::default(),
            processes: STAGES.map(ProcessView::new),
            truth: SeqTracker::default(),
            heartbeats: 0,
            latest: None,
            rms: TrackingRms::default(),
            chart: ChartBuffer::default(),
            sense_to_actuate: SlidingLatency::new(LATENCY_WINDOW_S),
            sense_to_actuate_total: Latency::new(),
            nodes_listed_ns: None,
            last_error: None,
        }
    }

    /// A process by kind.
    pub fn process(&self, kind: ProcessKind) -> &ProcessView {
        &self.processes[Self::index(kind)]
    }

    fn process_mut(&mut self, kind: ProcessKind) -> &mut ProcessView {
        &mut self.processes[Self::index(kind)]
    }

    fn index(kind: ProcessKind) -> usize {
        STAGES.iter().position(|k| *k == kind).unwrap_or(0)
    }

    /// Seconds since the monitor started.
    pub fn wall_s(&self) -> f64 {
        self.now_ns.saturating_sub(self.started_ns) as f64 * 1e-9
    }

    /// Takes a heartbeat (those of unknown or monitor processes are ignored).
    pub fn on_health(&mut self, h: &Health) {
        self.heartbeats += 1;
        if let Some(kind) = h.process_kind().filter(|k| STAGES.contains(k)) {
            self.process_mut(kind).on_health(h);
        }
    }

    /// Takes a truth sample (one cycle). Returns what its `seq` said.
    pub fn on_truth(&mut self, t: &PlantTruth) -> SeqEvent {
        let ev = self.truth.push(t.seq);
        if ev == SeqEvent::Restart {
            // A new plant run on the prefix: its errors and charts start again.
            self.rms = TrackingRms::default();
            self.chart = ChartBuffer::default();
        }
        if t.sense_to_actuate_ns > 0 {
            self.sense_to_actuate.record(t.stamp_ns, t.sense_to_actuate_ns);
            self.sense_to_actuate_total.record(t.sense_to_actuate_ns);
        }
        self.rms.add(t);
        if t.seq.is_multiple_of(CHART_DECIMATION) {
            self.chart.push(ChartPoint::of(t));
        }
        self.latest = Some(*t);
        ev
    }

    /// Takes a joint state (the plant's stream).
    pub fn on_state(&mut self, s: &JointState) {
        self.process_mut(ProcessKind::Plant).stream.push(s.seq);
    }

    /// Takes an estimate (the observer's stream and compute time).
    pub fn on_estimate(&mut self, e: &TorqueEstimate) {
        let p = self.process_mut(ProcessKind::Observer);
        p.stream.push(e.seq);
        p.compute.record(e.stamp_ns, e.compute_ns);
        p.compute_total.record(e.compute_ns);
    }

    /// Takes a command (the controller's stream and compute time).
    pub fn on_command(&mut self, c: &TorqueCommand) {
        let p = self.process_mut(ProcessKind::Controller);
        p.stream.push(c.seq);
        p.compute.record(c.stamp_ns, c.compute_ns);
        p.compute_total.record(c.compute_ns);
    }

    /// Takes a node list made at `listed_ns`.
    pub fn on_nodes(&mut self, nodes: &[NodeInfo], listed_ns: u64) {
        self.nodes_listed_ns = Some(listed_ns);
        for p in &mut self.processes {
            p.on_nodes(nodes, listed_ns);
        }
    }

    /// The plant mode of the latest truth sample.
    pub fn plant_mode(&self) -> Option<PlantMode> {
        self.latest.map(|t| t.row().plant_mode)
    }

    /// Simulated time of the latest truth sample, s.
    pub fn t_sim_s(&self) -> Option<f64> {
        self.latest.map(|t| t.t_sim_s)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use exo_shared::wire::MissKind;

    pub(crate) const S: u64 = 1_000_000_000;

    pub(crate) fn heartbeat(kind: ProcessKind, pid: u32, stamp_ns: u64, cycles: u64, state: StageState) -> Health {
        let mut h = Health::new(kind, pid);
        h.stamp_ns = stamp_ns;
        h.cycles = cycles;
        h.state = state as u32;
        h
    }

    pub(crate) fn truth(seq: u64) -> PlantTruth {
        let t = seq as f64 * 1e-3;
        let mut p = PlantTruth::from_row(seq, 1000 * S + seq * 1_000_000, &Default::default(), [0.0; 2], 20_000);
        p.t_sim_s = t;
        p.q_d_rad = [0.1 * t, -0.2 * t];
        p.q_h_rad = [0.1 * t + 0.001, -0.2 * t];
        p.q_ed_rad = [0.3, 0.4];
        p.q_e_rad = [0.3 + 0.002, 0.4 - 0.004];
        p
    }

    #[test]
    fn heartbeat_age_marks_stalled_then_dead() {
        let mut p = ProcessView::new(ProcessKind::Plant);
        assert_eq!(p.liveness(0), Liveness::Absent);
        assert_eq!(p.rate_hz(0), None);
        for i in 0..=10u64 {
            p.on_health(&heartbeat(ProcessKind::Plant, 7, 10 * S + i * S / 10, i * 100, StageState::Running));
        }
        let last = 11 * S;
        assert_eq!(p.liveness(last + 100_000_000), Liveness::Running);
        let r = p.rate_hz(last + 100_000_000).unwrap();
        assert!((r - 1000.0).abs() < 1e-6, "{r}");
        assert_eq!(p.liveness(last + 600_000_000), Liveness::Stalled);
        assert_eq!(p.rate_hz(last + 600_000_000), Some(0.0));
        assert_eq!(p.liveness(last + 1_100_000_000), Liveness::Dead);
    }

    #[test]
    fn a_dead_or_vanished_node_is_dead_at_once_and_a_stopped_one_stopped() {
        let mut p = ProcessView::new(ProcessKind::Controller);
        p.on_health(&heartbeat(ProcessKind::Controller, 42, 5 * S, 10, StageState::Running));
        let node = |alive| NodeInfo { name: Some("exo-controller".into()), pid: Some(42), alive: Some(alive) };
        p.on_nodes(&[node(true)], 5 * S + 1);
        assert_eq!(p.liveness(5 * S + 2), Liveness::Running);
        p.on_nodes(&[node(false)], 5 * S + 3);
        assert_eq!(p.liveness(5 * S + 4), Liveness::Dead, "dead node, fresh heartbeat");
        // A list made before the heartbeat says nothing about it.
        p.on_nodes(&[], 5 * S - 1);
        assert_eq!(p.liveness(5 * S + 4), Liveness::Running);
        p.on_nodes(&[], 5 * S + 5);
        assert_eq!(p.liveness(5 * S + 6), Liveness::Dead, "gone without saying stopping");
        p.on_health(&heartbeat(ProcessKind::Controller, 42, 6 * S, 10, StageState::Stopping));
        p.on_nodes(&[], 6 * S + 5);
        assert_eq!(p.liveness(6 * S + 6), Liveness::Stopped);
    }

    #[test]
    fn a_restarted_process_starts_its_rate_again() {
        let mut p = ProcessView::new(ProcessKind::Observer);
        p.on_health(&heartbeat(ProcessKind::Observer, 1, S, 5000, StageState::Running));
        p.on_health(&heartbeat(ProcessKind::Observer, 2, S + S / 10, 0, StageState::Running));
        p.on_health(&heartbeat(ProcessKind::Observer, 2, S + S / 5, 100, StageState::Running));
        assert!((p.rate_hz(S + S / 5).unwrap() - 1000.0).abs() < 1e-6);
    }

    #[test]
    fn truth_feeds_rms_charts_latency_and_gap_counts() {
        let mut st = MonitorState::new("p", 0);
        for seq in (0..3000).filter(|s| !(1500..1510).contains(s)) {
            st.on_truth(&truth(seq));
        }
        assert_eq!(st.truth.received, 2990);
        assert_eq!(st.truth.lost, 10);
        let (exo, human) = st.rms.rms().unwrap();
        assert!((exo[0] - 0.002).abs() < 1e-12 && (exo[1] - 0.004).abs() < 1e-12, "{exo:?}");
        assert!((human[0] - 0.001).abs() < 1e-12 && human[1].abs() < 1e-12, "{human:?}");
        assert_eq!(st.rms.n, 2000 - 10, "t ≥ 1 s only");
        assert_eq!(st.chart.points.len(), 299, "every 10th of 3000, one in the gap");
        st.now_ns = 1000 * S + 3 * S;
        let s2a = st.sense_to_actuate.summary(st.now_ns);
        assert!(s2a.count > 0 && (19_900..=20_100).contains(&s2a.p99_ns), "{s2a:?}");
        assert!((st.t_sim_s().unwrap() - 2.999).abs() < 1e-12);
        // A new plant run resets what belongs to a run.
        st.on_truth(&truth(0));
        assert_eq!(st.truth.restarts, 1);
        assert_eq!(st.rms.n, 0);
        assert_eq!(st.chart.points.len(), 1);
    }

    #[test]
    fn misses_come_from_heartbeats() {
        let mut st = MonitorState::new("p", 0);
        let mut h = heartbeat(ProcessKind::Plant, 3, S, 1000, StageState::Safe);
        h.misses[MissKind::CommandMissing as usize] = 4;
        st.on_health(&h);
        st.now_ns = S + 1;
        assert_eq!(st.process(ProcessKind::Plant).last.unwrap().miss(MissKind::CommandMissing), 4);
        assert_eq!(st.process(ProcessKind::Plant).liveness(st.now_ns), Liveness::Safe);
        // A monitor's own heartbeat kind is not a loop stage.
        st.on_health(&heartbeat(ProcessKind::Monitor, 9, S, 0, StageState::Running));
        assert_eq!(st.heartbeats, 2);
    }
}
