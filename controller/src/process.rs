//! The controller as a serving stage ([`exo_shared::serve`]): each estimate is paired with
//! the joint state it answers, read from the state port when the estimate arrives
//! ([`Paired`]), then answered with a command. [`run`] is the process, shared by
//! `exo-controller` and by test tools that inject faults into its output
//! ([`exo_shared::serve::Hook`]).

use crate::stage::{ControllerStage, StageError};
use exo_shared::ipc::IpcError;
use exo_shared::serve::Responder;
use exo_shared::stage::StageEvent;
use exo_shared::timing::Misses;
use exo_shared::transport::Receiver;
use exo_shared::wire::{JointState, TorqueCommand, TorqueEstimate};

#[cfg(feature = "cli")]
pub use cli::{ProcessArgs, run};

/// Why the controller cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum PairedError {
    /// The law failed (a singular target trajectory, or the build).
    #[error(transparent)]
    Stage(#[from] StageError),
    /// The state port failed.
    #[error(transparent)]
    Transport(#[from] IpcError),
}

/// The controller stage with its state port: the newest state is taken when an
/// estimate arrives (the state was delivered before the observer was woken, so it is
/// there), never waited on.
#[derive(Debug)]
pub struct Paired<'a, R> {
    /// The stage.
    pub stage: &'a mut ControllerStage,
    /// The state port.
    pub states: &'a R,
}

impl<R: Receiver<JointState>> Responder for Paired<'_, R> {
    type Input = TorqueEstimate;
    type Output = TorqueCommand;
    type Error = PairedError;

    fn sent_at(e: &TorqueEstimate) -> u64 {
        e.stamp_ns
    }

    fn answer(&mut self, e: &TorqueEstimate, t_rx_ns: u64) -> Result<Option<TorqueCommand>, PairedError> {
        self.stage.received(t_rx_ns);
        if let Some(s) = self.states.latest()? {
            self.stage.on_state(&s);
        }
        Ok(self.stage.on_estimate(e)?)
    }

    fn computed(&mut self, c: &mut TorqueCommand, t_done_ns: u64) -> u64 {
        self.stage.computed(c, t_done_ns)
    }

    fn stamp(c: &mut TorqueCommand, now_ns: u64) {
        c.stamp_ns = now_ns;
    }

    fn t_sim_s(c: &TorqueCommand) -> f64 {
        c.t_sim_s
    }

    fn first(c: &TorqueCommand) -> StageEvent {
        StageEvent {
            t_sim_s: c.t_sim_s,
            what: "first command sent (state seq, mode)",
            a: c.state_seq,
            b: u64::from(c.mode),
            warn: false,
        }
    }

    fn handled(&self) -> u64 {
        self.stage.handled()
    }

    fn misses(&self) -> &Misses {
        self.stage.misses()
    }
}

/// The process (with the `cli` feature).
#[cfg(feature = "cli")]
mod cli {
    use super::Paired;
    use crate::stage::ControllerStage;
    use anyhow::Result;
    use exo_shared::ipc::Ipc;
    use exo_shared::params::ControllerKind;
    use exo_shared::rt;
    use exo_shared::serve::{Hook, ServeConfig, serve};
    use exo_shared::services::{COMMAND, ESTIMATE, STATE};
    use exo_shared::stage::{EventLog, Heartbeat, StageArgs, exit};
    use exo_shared::wire::{JointState, ProcessKind, StageState, TorqueCommand, TorqueEstimate};
    use exo_shared::{shutdown, stage};

    /// What the controller process is asked to do: `exo-controller`'s command line (also
    /// flattened into the fault-injecting test controller's).
    #[derive(Debug, Clone, clap::Parser)]
    #[command(
        name = "exo-controller",
        version,
        about = "The target-trajectory and tracking-law stage of the exo-aan pipeline"
    )]
    pub struct ProcessArgs {
        #[command(flatten)]
        #[allow(missing_docs)]
        pub stage: StageArgs,
        /// Tracking law: apc, lqr, lqr-paper, aansmc or apc-robust [default: the
        /// scenario's run.controller].
        #[arg(long, value_parser = ControllerKind::parse_flag)]
        pub controller: Option<ControllerKind>,
        /// Busy-poll for estimates (bounded, around each estimate's expected arrival)
        /// instead of sleeping on event wake-ups (benchmarks; refuses SCHED_FIFO).
        #[arg(long)]
        pub spin: bool,
    }

    /// Runs the controller process until SIGINT/SIGTERM; returns the exit code
    /// (`exo_shared::stage::exit`). `name` is the process name in logs and iceoryx2.
    pub fn run(mut cli: ProcessArgs, hook: &mut dyn Hook<TorqueCommand>, name: &str) -> Result<u8> {
        let scenario = match cli.stage.load() {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{name}: {e}");
                return Ok(exit::USAGE);
            }
        };
        let wait = cli.stage.wait_mode(name, cli.spin);
        shutdown::install()?;
        let kind = cli.controller.unwrap_or(scenario.run.controller);
        let cfg = ServeConfig { wait, period_ns: scenario.period_ns() };

        let ipc = Ipc::with_events(&cli.stage.prefix, name, scenario.pipeline.event)?;
        let states = ipc.poller::<JointState>(&STATE, 1)?;
        let estimates = ipc.subscriber::<TorqueEstimate>(&ESTIMATE, 1)?;
        let commands = ipc.publisher::<TorqueCommand>(&COMMAND)?;
        let mut hb = Heartbeat::new(&ipc, ProcessKind::Controller)?;
        hb.update(|h| h.controller = kind.code());
        let mut stage = ControllerStage::new(scenario, kind);
        stage.prepare()?;
        let (_rt, rt_report) = stage::apply_rt(name, &cli.stage.rt());
        let mut log = EventLog::start("controller");
        hb.state(StageState::Ready, rt::now_ns());
        tracing::info!("{name}: {kind} ready on {}/{}", cli.stage.prefix, ESTIMATE.name);

        let mut paired = Paired { stage: &mut stage, states: &states };
        let served = serve(&mut paired, &estimates, &commands, &mut hb, &mut log, hook, cfg);
        hb.state(StageState::Stopping, rt::now_ns());
        tracing::info!(
            "{name}: stopping after {} commands ({} misses): {}",
            stage.handled(),
            stage.misses().total(),
            served.exit()
        );
        if let Some(path) = &cli.stage.summary {
            let mut summary = served.summary(stage.handled(), stage.misses());
            summary["process"] = "controller".into();
            summary["controller"] = kind.name().into();
            stage::add_process_keys(&mut summary, &rt_report, log.dropped());
            stage::write_summary(path, &summary)?;
        }
        Ok(if served.failure.is_some() { exit::FAILURE } else { exit::OK })
    }
}
