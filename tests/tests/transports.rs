//! The plant's loop ([`exo_plant::cycle::run`]) over both transports — the pipeline's
//! iceoryx2 services (with socket and with futex events) and the benchmark's Unix
//! datagrams — through one scripted run of
//! stalls and faults: the miss accounting is the same on both, cycle for cycle.
//!
//! The answering side is a thread running the observer and the controller in process
//! ([`StagedLoop::answer`]), which follows a script: some answers are not sent (missing),
//! one is sent a cycle late (late, re-classified), one carries a non-finite torque
//! (invalid). The plant itself is stalled 2 ms right after two publications: their
//! commands arrive in time but are taken after the budget, so they are late and never
//! applied (the rule `PlantStage::expire` enforces, which the benchmark's copy of the loop
//! once lacked).
//!
//! Both threads run as the pipeline's stages do: on CPU 1 under SCHED_FIFO, the answering
//! side above the plant (where the OS refuses, they warn and run as they are). With the
//! command budget raised to 900 µs, this shared machine's scheduling noise does not add
//! misses of its own to the scripted ones; late starts and budget overruns, which are
//! timing noise by nature, are not compared.

use exo_plant::cycle::{self, Ports, Script, Timing};
use exo_plant::stage::PlantStage;
use exo_services::bench::uds::{Addr, Dgram, Fanout};
use exo_services::staged::{Cut, StagedLoop};
use exo_shared::ipc::{self, EventVariant, Ipc};
use exo_shared::params::Scenario;
use exo_shared::rt;
use exo_shared::services::{COMMAND, STATE};
use exo_shared::stage::{EventLog, Heartbeat};
use exo_shared::transport::{Discard, InputStats, Receiver, Sender, WaitMode, next_input};
use exo_shared::wire::{JointState, MissKind, ProcessKind, TorqueCommand};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

const CYCLES: u64 = 1200;
/// Answers not sent.
const DROPPED: [u64; 2] = [400, 401];
/// Answer sent after the next state arrived (300 µs before that state's own answer).
const DELAYED: u64 = 600;
/// Answer with τ_con = NaN.
const NAN: u64 = 700;
/// The plant sleeps 2 ms after publishing these.
const STALLED: [u64; 2] = [800, 1000];

fn scenario() -> Scenario {
    let mut s = Scenario::default();
    s.run.patient = 0.7;
    s.pipeline.command_budget_us = 900.0;
    s.validate().unwrap();
    s
}

/// The stages' placement on this 2-CPU machine: CPU 1, SCHED_FIFO at `priority`.
fn placement(priority: i32) -> rt::RtConfig {
    rt::RtConfig { cpu: Some(1.min(rt::online_cpus() - 1)), fifo_priority: Some(priority), ..rt::RtConfig::default() }
}

struct Stall;

impl Script for Stall {
    fn published(&mut self, k: u64) {
        if STALLED.contains(&k) {
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
    }
}

/// The answering side until `stop`: each state answered by the stages, per the script.
fn answer<R: Receiver<JointState>, S: Sender<TorqueCommand>>(rx: &R, tx: &S, stop: &AtomicBool) {
    let _rt = rt::apply(&placement(85));
    let s = scenario();
    let mut staged = StagedLoop::new(&s).unwrap();
    staged.prepare().unwrap();
    let mut held: Option<TorqueCommand> = None;
    let mut stats = InputStats::default();
    while !stop.load(Ordering::Acquire) {
        let Ok(Some(st)) = next_input(rx, WaitMode::Event, None, 0, rt::now_ns() + 10_000_000, &mut stats) else {
            continue;
        };
        if let Some(c) = held.take() {
            // The late command goes first, and alone: a latest-value subscriber (iceoryx2's
            // buffer of 1) would let the fresh answer overwrite it before the plant looks.
            let _ = tx.send(&c);
            std::thread::sleep(std::time::Duration::from_micros(300));
        }
        let Some(mut c) = staged.answer(&st, Cut::NONE) else { continue };
        c.stamp_ns = rt::now_ns();
        match st.seq {
            k if DROPPED.contains(&k) => {}
            DELAYED => held = Some(c),
            NAN => {
                c.tau_con_nm[0] = f64::NAN;
                let _ = tx.send(&c);
            }
            _ => {
                let _ = tx.send(&c);
            }
        }
    }
}

/// The plant's loop over one transport with the script; returns its miss counts.
fn plant<S, R>(states: &S, commands: &R, answering: std::thread::JoinHandle<()>, stop: &AtomicBool) -> PlantStage
where
    S: Sender<JointState>,
    R: Receiver<TorqueCommand>,
{
    let _rt = rt::apply(&placement(80));
    let s = scenario();
    let mut stage = PlantStage::new(&s).unwrap();
    let mut hb = Heartbeat::with_sender(Discard, ProcessKind::Plant);
    let mut log = EventLog::start("plant");
    let ports = Ports { states, commands, truth: &Discard };
    let (end, _) = cycle::run(Timing::new(&s, false, CYCLES), ports, &mut stage, &mut hb, &mut log, None, &mut Stall);
    stop.store(true, Ordering::Release);
    answering.join().unwrap();
    assert_eq!(end, cycle::End::Completed);
    stage
}

/// The command misses of a run.
fn accounting(p: &PlantStage) -> [u64; 4] {
    let m = p.misses();
    [p.counts().in_time, m.get(MissKind::CommandLate), m.get(MissKind::CommandMissing), m.get(MissKind::CommandInvalid)]
}

#[test]
fn both_transports_account_a_scripted_run_alike() {
    let _lock = exo_tests::serial();
    let prefix = exo_tests::unique_prefix("transports");

    // Unix datagrams.
    let stop = Arc::new(AtomicBool::new(false));
    let cmd_rx = Dgram::bind(&Addr::new(&prefix, "command").unwrap()).unwrap();
    let state_to = vec![Addr::new(&prefix, "state").unwrap()];
    let state_tx = Fanout::new(state_to).unwrap();
    let answering = {
        let (stop, prefix) = (stop.clone(), prefix.clone());
        let rx = Dgram::bind(&Addr::new(&prefix, "state").unwrap()).unwrap();
        let tx = Fanout::new(vec![Addr::new(&prefix, "command").unwrap()]).unwrap();
        std::thread::spawn(move || answer(&rx, &tx, &stop))
    };
    let uds = plant(&state_tx, &cmd_rx, answering, &stop);

    // iceoryx2, with each event variant.
    let mut iox = Vec::new();
    for event in [EventVariant::Socket, EventVariant::Futex] {
        let stop = Arc::new(AtomicBool::new(false));
        let ipc = Ipc::with_events(&prefix, "transports-plant", event).unwrap();
        let state_tx = ipc.publisher::<JointState>(&STATE).unwrap();
        let cmd_rx = ipc.subscriber::<TorqueCommand>(&COMMAND, 1).unwrap();
        let answering = {
            let (stop, prefix) = (stop.clone(), prefix.clone());
            std::thread::spawn(move || {
                let ipc = Ipc::with_events(&prefix, "transports-answer", event).unwrap();
                let rx = ipc.subscriber::<JointState>(&STATE, 1).unwrap();
                let tx = ipc.publisher::<TorqueCommand>(&COMMAND).unwrap();
                answer(&rx, &tx, &stop)
            })
        };
        iox.push((event, plant(&state_tx, &cmd_rx, answering, &stop)));
        drop((state_tx, cmd_rx, ipc));
        let _ = ipc::remove_run_leftovers(&prefix);
    }

    // The script: 2 missing, 1 delayed + 2 stalled = 3 late, 1 invalid.
    let want = [CYCLES - 6, 3, 2, 1];
    assert_eq!(accounting(&uds), want, "unix datagrams: [in time, late, missing, invalid]");
    for (event, p) in &iox {
        assert_eq!(accounting(p), want, "iceoryx2, {event:?} events: [in time, late, missing, invalid]");
    }
    for p in std::iter::once(&uds).chain(iox.iter().map(|(_, p)| p)) {
        assert_eq!(p.policy().safe_entries(), 0, "two misses in a row are bridged");
        assert_eq!(p.counts().published, CYCLES);
    }
}
