//! Runs the exo-aan stages. [`supervisor`] launches the process set declared in
//! `services/pipeline.toml` ([`declaration`]). [`sim`] is the in-process closed loop behind `exo-sim`:
//! plant → observer → controller in one plain loop, no IPC, the reference the
//! multi-process pipeline is compared against.
#![warn(missing_docs)]

pub mod bench;
pub mod declaration;
pub mod sim;
pub mod supervisor;
