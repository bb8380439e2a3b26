//! The pipeline's stage roles over either transport: the stages' own loops.

use super::{NodeArgs, NodeError, Transport, cycles_of, ports, rt_json, write};
use crate::bench::stats::cdf_json;
use crate::bench::uds::{Addr, Dgram, Fanout};
use exo_controller::process::Paired;
use exo_controller::stage::ControllerStage;
use exo_observer::stage::ObserverStage;
use exo_plant::cycle::{self, Ports, Timing, Unscripted};
use exo_plant::stage::PlantStage;
use exo_shared::Scenario;
use exo_shared::ipc::Ipc;
use exo_shared::rt;
use exo_shared::serve::{NoHook, Responder, ServeConfig, serve};
use exo_shared::services::{COMMAND, ESTIMATE, STATE};
use exo_shared::stage::{EventLog, Heartbeat, exit};
use exo_shared::transport::{Discard, Receiver, Sender};
use exo_shared::wire::{JointState, ProcessKind, TorqueCommand, TorqueEstimate};

/// The receivers' addresses of a socket port.
fn addrs(args: &NodeArgs, to: &[&str]) -> Result<Vec<Addr>, NodeError> {
    Ok(to.iter().map(|p| Addr::new(&args.prefix, p)).collect::<Result<_, _>>()?)
}

/// The plant: [`exo_plant::cycle::run`], the loop of `exo-plant`, over either transport,
/// with its truth samples and heartbeats discarded (nobody reads them here; the
/// heartbeat's bookkeeping is kept).
pub(super) fn plant(args: &NodeArgs, s: &Scenario) -> Result<u8, NodeError> {
    match args.transport {
        Transport::Iox => {
            let ipc = Ipc::with_events(&args.prefix, "bench-plant", s.pipeline.event)?;
            let states = ipc.publisher::<JointState>(&STATE)?;
            let commands = ipc.subscriber::<TorqueCommand>(&COMMAND, 1)?;
            plant_over(args, s, &states, &commands)
        }
        Transport::Uds => {
            let commands = Dgram::bind(&Addr::new(&args.prefix, ports::COMMAND)?)?;
            // The controller's copy goes first: it is only read when the estimate arrives,
            // while the observer's copy wakes the observer, which preempts this process at
            // once under the default priorities (iceoryx2 likewise delivers to every
            // subscriber before it notifies any listener).
            let states = Fanout::new(addrs(args, &[ports::CONTROLLER_STATE, ports::OBSERVER_STATE])?)?;
            plant_over(args, s, &states, &commands)
        }
        Transport::Futex => Err(futex_is_chain_only()),
    }
}

fn futex_is_chain_only() -> NodeError {
    NodeError("--transport futex (bare futex edges) is for the chain roles; the stages run over iox or uds".into())
}

fn plant_over<S: Sender<JointState>, R: Receiver<TorqueCommand>>(
    args: &NodeArgs,
    s: &Scenario,
    states: &S,
    commands: &R,
) -> Result<u8, NodeError> {
    let mut stage = PlantStage::new(s).map_err(|e| NodeError(format!("initial state: {e}")))?;
    let timing = Timing::new(s, false, cycles_of(args, s.period_ns()));
    let mut hb = Heartbeat::with_sender(Discard, ProcessKind::Plant);
    let (_rt, report) = rt::apply(&args.rt());
    let mut log = EventLog::start("bench-plant");
    let started = rt::now_ns();
    let ports = Ports { states, commands, truth: &Discard };
    let (end, stats) = cycle::run(timing, ports, &mut stage, &mut hb, &mut log, None, &mut Unscripted);
    let wall_s = (rt::now_ns() - started) as f64 * 1e-9;
    let mut v = cycle::summary(&stage, &stats, end, false, wall_s);
    v["transport"] = args.transport.name().into();
    v["cdf"] = cdf_json(&stats.s2a.total);
    v["hop_cdf"] = cdf_json(&stats.hop.total);
    v["rt"] = rt_json(&report);
    write(args, &v)?;
    Ok(end.code())
}

/// The observer: [`exo_shared::serve`], the loop of `exo-observer`, over either transport.
pub(super) fn observer(args: &NodeArgs, s: &Scenario) -> Result<u8, NodeError> {
    let mut stage = ObserverStage::for_scenario(s);
    match args.transport {
        Transport::Iox => {
            let ipc = Ipc::with_events(&args.prefix, "bench-observer", s.pipeline.event)?;
            let states = ipc.subscriber::<JointState>(&STATE, 1)?;
            let estimates = ipc.publisher::<TorqueEstimate>(&ESTIMATE)?;
            serve_over(args, s, "observer", &mut stage, &states, &estimates)
        }
        Transport::Uds => {
            let states = Dgram::bind(&Addr::new(&args.prefix, ports::OBSERVER_STATE)?)?;
            let estimates = Fanout::new(addrs(args, &[ports::CONTROLLER_ESTIMATE])?)?;
            serve_over(args, s, "observer", &mut stage, &states, &estimates)
        }
        Transport::Futex => Err(futex_is_chain_only()),
    }
}

/// The controller: [`exo_shared::serve`] with [`Paired`], the loop of `exo-controller`,
/// over either transport.
pub(super) fn controller(args: &NodeArgs, s: &Scenario) -> Result<u8, NodeError> {
    let mut stage = ControllerStage::new(s.clone(), s.run.controller);
    stage.prepare().map_err(|e| NodeError(format!("building the controller: {e}")))?;
    match args.transport {
        Transport::Iox => {
            let ipc = Ipc::with_events(&args.prefix, "bench-controller", s.pipeline.event)?;
            let states = ipc.poller::<JointState>(&STATE, 1)?;
            let estimates = ipc.subscriber::<TorqueEstimate>(&ESTIMATE, 1)?;
            let commands = ipc.publisher::<TorqueCommand>(&COMMAND)?;
            let mut paired = Paired { stage: &mut stage, states: &states };
            serve_over(args, s, "controller", &mut paired, &estimates, &commands)
        }
        Transport::Uds => {
            let states = Dgram::bind(&Addr::new(&args.prefix, ports::CONTROLLER_STATE)?)?;
            let estimates = Dgram::bind(&Addr::new(&args.prefix, ports::CONTROLLER_ESTIMATE)?)?;
            let commands = Fanout::new(addrs(args, &[ports::COMMAND])?)?;
            let mut paired = Paired { stage: &mut stage, states: &states };
            serve_over(args, s, "controller", &mut paired, &estimates, &commands)
        }
        Transport::Futex => Err(futex_is_chain_only()),
    }
}

fn serve_over<A: Responder, R: Receiver<A::Input>, S: Sender<A::Output>>(
    args: &NodeArgs,
    s: &Scenario,
    process: &'static str,
    stage: &mut A,
    rx: &R,
    tx: &S,
) -> Result<u8, NodeError> {
    let kind = if process == "observer" { ProcessKind::Observer } else { ProcessKind::Controller };
    let mut hb = Heartbeat::with_sender(Discard, kind);
    let (_rt, report) = rt::apply(&args.rt());
    let mut log = EventLog::start(process);
    let cfg = ServeConfig { wait: args.wait, period_ns: s.period_ns() };
    let served = serve(stage, rx, tx, &mut hb, &mut log, &mut NoHook, cfg);
    let mut v = served.summary(stage.handled(), stage.misses());
    v["process"] = process.into();
    v["transport"] = args.transport.name().into();
    v["wait"] = args.wait.name().into();
    v["cdf"] = cdf_json(&served.input.total);
    v["rt"] = rt_json(&report);
    write(args, &v)?;
    Ok(if served.failure.is_some() { exit::FAILURE } else { exit::OK })
}
