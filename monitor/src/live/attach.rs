//! Attaching to a run: the monitor's iceoryx2 node (`exo-monitor`), one polled
//! subscriber per service — no listener, no notifier, no publisher: nothing the loop
//! waits on or reads — and the node list, read on a thread of its own.
//!
//! Services are opened only once they exist (checked every [`RETRY_NS`]), so a monitor
//! started before its pipeline never creates one; it then opens them with the one set of
//! settings of [`exo_shared::services`] through [`Ipc::poller`], in a subscriber slot
//! the services reserve for monitors ([`exo_shared::services::MONITOR_SLOTS`]). A
//! pipeline that stops and starts again on the same prefix is followed: the services
//! live on while the monitor holds them, and the truth stream's `seq` restarting is seen
//! as a new run. Detaching is dropping the ports (on exit).

use crate::live::record::RecordError;
use crate::live::state::MonitorState;
use exo_shared::ipc::{Ipc, IpcError, NodeInfo, Poll, Wire, list_nodes};
use exo_shared::rt;
use exo_shared::services::{
    COMMAND, ESTIMATE, HEALTH, MONITOR_BUFFER, STATE, ServiceSpec, TRUTH, TRUTH_MONITOR_BUFFER,
};
use exo_shared::wire::{Health, JointState, PlantTruth, TorqueCommand, TorqueEstimate};
use iceoryx2::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// The monitor's iceoryx2 node name.
pub const NODE_NAME: &str = "exo-monitor";
/// How often missing services are looked for, ns.
pub const RETRY_NS: u64 = 200_000_000;
/// How often the node list is read, ns.
pub const NODE_LIST_PERIOD_NS: u64 = 500_000_000;

/// The monitor's subscribers. (Field order = drop order: the ports before the node.)
pub struct Ports {
    health: Option<Poll<Health>>,
    truth: Option<Poll<PlantTruth>>,
    state: Option<Poll<JointState>>,
    estimate: Option<Poll<TorqueEstimate>>,
    command: Option<Poll<TorqueCommand>>,
    next_try_ns: u64,
    cfg: iceoryx2::config::Config,
    ipc: Ipc,
}

impl std::fmt::Debug for Ports {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ports").field("prefix", &self.ipc.prefix()).finish_non_exhaustive()
    }
}

/// True when the publish-subscribe service exists (created by a stage).
fn exists(cfg: &iceoryx2::config::Config, prefix: &str, spec: &ServiceSpec) -> bool {
    let Ok(name) = ServiceName::new(&spec.full_name(prefix)) else { return false };
    ipc::Service::does_exist(&name, cfg, MessagingPattern::PublishSubscribe).unwrap_or(false)
}

fn open<T: Wire>(
    ipc: &Ipc,
    cfg: &iceoryx2::config::Config,
    slot: &mut Option<Poll<T>>,
    spec: &ServiceSpec,
    buffer: usize,
    error: &mut Option<String>,
) -> bool {
    if slot.is_none() && exists(cfg, ipc.prefix(), spec) {
        match ipc.poller::<T>(spec, buffer) {
            Ok(p) => *slot = Some(p),
            Err(e) => *error = Some(e.to_string()),
        }
    }
    slot.is_some()
}

impl Ports {
    /// Creates the monitor's node in the run `prefix` (no service is opened yet).
    pub fn new(prefix: &str) -> Result<Self, IpcError> {
        let cfg = exo_shared::ipc::config(prefix)?;
        let ipc = Ipc::new(prefix, NODE_NAME)?;
        Ok(Self { health: None, truth: None, state: None, estimate: None, command: None, next_try_ns: 0, cfg, ipc })
    }

    /// Opens the services that exist now and are not open yet (at most every
    /// [`RETRY_NS`]); records in `st` which are open.
    pub fn attach(&mut self, now_ns: u64, st: &mut MonitorState) {
        if st.attached.all() || now_ns < self.next_try_ns {
            return;
        }
        self.next_try_ns = now_ns + RETRY_NS;
        let (ipc, cfg, e) = (&self.ipc, &self.cfg, &mut st.last_error);
        st.attached.health = open(ipc, cfg, &mut self.health, &HEALTH, MONITOR_BUFFER, e);
        st.attached.truth = open(ipc, cfg, &mut self.truth, &TRUTH, TRUTH_MONITOR_BUFFER, e);
        st.attached.state = open(ipc, cfg, &mut self.state, &STATE, MONITOR_BUFFER, e);
        st.attached.estimate = open(ipc, cfg, &mut self.estimate, &ESTIMATE, MONITOR_BUFFER, e);
        st.attached.command = open(ipc, cfg, &mut self.command, &COMMAND, MONITOR_BUFFER, e);
    }

    /// Reads every pending sample of every open service into `st` and the `sink`
    /// (heartbeats first, then the truth rows, then the stages' streams). Returns the
    /// truth samples read. A service that fails to read is closed (and re-opened later).
    pub fn drain(&mut self, st: &mut MonitorState, mut sink: Option<&mut dyn Sink>) -> Result<usize, RecordError> {
        let mut sink_err: Option<RecordError> = None;
        let mut failed: Option<String> = None;
        if let Some(p) = &self.health {
            let r = p.drain(|h| {
                st.on_health(h);
                if let Some(k) = sink.as_deref_mut()
                    && sink_err.is_none()
                    && let Err(e) = k.health(h)
                {
                    sink_err = Some(e);
                }
            });
            if let Err(e) = r {
                failed = Some(e.to_string());
                self.health = None;
                st.attached.health = false;
            }
        }
        let mut n = 0;
        if let Some(p) = &self.truth {
            let r = p.drain(|t| {
                st.on_truth(t);
                if let Some(k) = sink.as_deref_mut()
                    && sink_err.is_none()
                    && let Err(e) = k.truth(t)
                {
                    sink_err = Some(e);
                }
            });
            match r {
                Ok(k) => n = k,
                Err(e) => {
                    failed = Some(e.to_string());
                    self.truth = None;
                    st.attached.truth = false;
                }
            }
        }
        if let Some(p) = &self.state
            && let Err(e) = p.drain(|s| {
                st.on_state(s);
                if let Some(k) = sink.as_deref_mut() {
                    k.state(s);
                }
            })
        {
            failed = Some(e.to_string());
            self.state = None;
            st.attached.state = false;
        }
        if let Some(p) = &self.estimate
            && let Err(e) = p.drain(|s| {
                st.on_estimate(s);
                if let Some(k) = sink.as_deref_mut() {
                    k.estimate(s);
                }
            })
        {
            failed = Some(e.to_string());
            self.estimate = None;
            st.attached.estimate = false;
        }
        if let Some(p) = &self.command
            && let Err(e) = p.drain(|s| {
                st.on_command(s);
                if let Some(k) = sink.as_deref_mut() {
                    k.command(s);
                }
            })
        {
            failed = Some(e.to_string());
            self.command = None;
            st.attached.command = false;
        }
        if failed.is_some() {
            st.last_error = failed;
        }
        match sink_err {
            Some(e) => Err(e),
            None => Ok(n),
        }
    }
}

/// Where the drained samples go besides the monitor's state: the recorder's files
/// ([`Recorder`](crate::live::record::Recorder)) or the Foxglove server (`Bridge`).
/// Called on the drain thread, sample by sample; a sink that can fail (a file) says so
/// through the truth and heartbeat calls.
pub trait Sink {
    /// A truth sample (every cycle).
    fn truth(&mut self, t: &PlantTruth) -> Result<(), RecordError>;
    /// A heartbeat.
    fn health(&mut self, h: &Health) -> Result<(), RecordError>;
    /// A joint state (the plant's stream; only sampled by the monitor).
    fn state(&mut self, _s: &JointState) {}
    /// An estimate (the observer's stream).
    fn estimate(&mut self, _e: &TorqueEstimate) {}
    /// A command (the controller's stream).
    fn command(&mut self, _c: &TorqueCommand) {}
}

/// A node list made at a time (CLOCK_MONOTONIC when the listing started, ns).
pub type NodeList = (u64, Vec<NodeInfo>);

/// Reads the run's node list every [`NODE_LIST_PERIOD_NS`] on its own thread, off the
/// drain path (a listing reads a directory of files).
#[derive(Debug)]
pub struct NodeWatcher {
    latest: Arc<Mutex<Option<NodeList>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl NodeWatcher {
    /// Starts listing the nodes of `prefix`.
    pub fn start(prefix: &str) -> Self {
        let latest = Arc::new(Mutex::new(None));
        let stop = Arc::new(AtomicBool::new(false));
        let (latest_t, stop_t, prefix) = (latest.clone(), stop.clone(), prefix.to_owned());
        let thread = std::thread::Builder::new()
            .name("exo-monitor-nodes".into())
            .spawn(move || {
                let _ = exo_shared::shutdown::block_in_current_thread();
                while !stop_t.load(Ordering::Acquire) {
                    let t = rt::now_ns();
                    if let Ok(list) = list_nodes(&prefix)
                        && let Ok(mut l) = latest_t.lock()
                    {
                        *l = Some((t, list));
                    }
                    let until = t + NODE_LIST_PERIOD_NS;
                    while !stop_t.load(Ordering::Acquire) && rt::now_ns() < until {
                        std::thread::sleep(std::time::Duration::from_millis(20));
                    }
                }
            })
            .ok();
        Self { latest, stop, thread }
    }

    /// The newest list not taken yet.
    pub fn take(&self) -> Option<NodeList> {
        self.latest.lock().ok().and_then(|mut l| l.take())
    }
}

impl Drop for NodeWatcher {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
