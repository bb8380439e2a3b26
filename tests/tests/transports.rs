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
//! side above the plant (where the OS refuses, they warn and run as they are). The command
//! budget is raised to 900 µs, so this shared machine's scheduling noise seldom adds a miss
//! of its own. Seldom is not never: a CI run once saw one more late command than scripted,
//! at a cycle the script leaves alone (a VM stall of ≈ 1 ms). So the books are compared
//! cycle by cycle: every scripted cycle (and the one after the delayed answer) must show
//! exactly its scripted change on every transport, and any other cycle whose books differ
//! from "one more in time" is timing noise — allowed only as a late or missing command (never
//! an invalid one), and only a few times per run. Late starts and budget overruns, timing
//! noise by nature, are not compared.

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

/// The script's stalls, and the books [in time, late, missing, invalid] at each
/// publication: entry k holds every cycle before k.
struct Stall {
    books: Vec<[i64; 4]>,
}

impl Stall {
    fn new() -> Self {
        Self { books: Vec::with_capacity(CYCLES as usize + 1) }
    }
}

impl Script for Stall {
    fn published(&mut self, k: u64, stage: &PlantStage) {
        self.books.push(books(stage));
        if STALLED.contains(&k) {
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
    }
}

/// A stage's books, signed (a cycle's change may take one back: missing → late).
fn books(stage: &PlantStage) -> [i64; 4] {
    accounting(stage).map(|n| n as i64)
}

/// A cycle whose command was taken in time.
const IN_TIME: [i64; 4] = [1, 0, 0, 0];

/// What cycle `k` must add to the books, per the script.
fn scripted(k: u64) -> [i64; 4] {
    match k {
        k if DROPPED.contains(&k) => [0, 0, 1, 0],
        DELAYED => [0, 0, 1, 0],
        // The delayed answer arrives: the missing one becomes late; this cycle is in time.
        k if k == DELAYED + 1 => [1, 1, -1, 0],
        NAN => [0, 0, 0, 1],
        k if STALLED.contains(&k) => [0, 1, 0, 0],
        _ => IN_TIME,
    }
}

/// At most this many cycles per run may show timing noise (1 in 300).
const NOISE_MAX: usize = 4;

/// Checks a run's books (one entry per publication, then the end's) cycle by cycle
/// against the script; returns the noisy cycles.
fn check_books(what: &str, books: &[[i64; 4]]) -> Vec<u64> {
    assert_eq!(books.len() as u64, CYCLES + 1, "{what}: one entry per publication, and the end's");
    assert_eq!(books[0], [0; 4], "{what}: the books start empty");
    let mut noise = Vec::new();
    for (k, w) in books.windows(2).enumerate() {
        let k = k as u64;
        let delta: [i64; 4] = std::array::from_fn(|i| w[1][i] - w[0][i]);
        if scripted(k) != IN_TIME {
            assert_eq!(delta, scripted(k), "{what}: cycle {k}'s [in time, late, missing, invalid]");
        } else if delta != IN_TIME {
            // Late instead of in time; missing; or the answer after a missing one, late.
            let timing = [[0, 1, 0, 0], [0, 0, 1, 0], [1, 1, -1, 0]];
            assert!(timing.contains(&delta), "{what}: cycle {k} added {delta:?}: not a timing miss");
            noise.push(k);
        }
    }
    assert!(
        noise.len() <= NOISE_MAX,
        "{what}: {} cycles off the script ({noise:?}): more than timing noise",
        noise.len()
    );
    if !noise.is_empty() {
        eprintln!("{what}: cycles off the script by timing noise (a late or missing command): {noise:?}");
    }
    noise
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

/// The plant's loop over one transport with the script; returns the stage and its books
/// at each publication and at the end.
fn plant<S, R>(
    states: &S,
    commands: &R,
    answering: std::thread::JoinHandle<()>,
    stop: &AtomicBool,
) -> (PlantStage, Vec<[i64; 4]>)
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
    let mut script = Stall::new();
    let (end, _) = cycle::run(Timing::new(&s, false, CYCLES), ports, &mut stage, &mut hb, &mut log, None, &mut script);
    stop.store(true, Ordering::Release);
    answering.join().unwrap();
    assert_eq!(end, cycle::End::Completed);
    script.books.push(books(&stage));
    (stage, script.books)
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

    // The script: 2 missing, 1 delayed + 2 stalled = 3 late, 1 invalid — cycle by cycle,
    // and in the totals when no cycle was noisy.
    let runs = std::iter::once(("unix datagrams".to_string(), uds))
        .chain(iox.into_iter().map(|(event, p)| (format!("iceoryx2, {event:?} events"), p)));
    for (what, (p, books)) in runs {
        let noise = check_books(&what, &books);
        let got = accounting(&p);
        assert_eq!(got[3], 1, "{what}: one invalid command");
        if noise.is_empty() {
            assert_eq!(got, [CYCLES - 6, 3, 2, 1], "{what}: [in time, late, missing, invalid]");
            assert_eq!(p.policy().safe_entries(), 0, "two misses in a row are bridged");
        }
        assert_eq!(p.counts().published, CYCLES);
    }
}
