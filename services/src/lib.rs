//! Runs the exo-aan stages. [`supervisor`] launches the process set declared in
//! `services/pipeline.toml` ([`declaration`]). [`sim`] is the in-process closed loop behind `exo-sim`:
//! plant → observer → controller in one plain loop, no IPC, the reference the
//! multi-process pipeline is compared against; [`sweep`] makes many of its runs at once
//! (`exo-sim sweep`, `exo-sim matrix`), one per thread.
#![warn(missing_docs)]

pub mod bench;
pub mod declaration;
pub mod gait;
pub mod sim;
pub mod staged;
pub mod supervisor;
pub mod sweep;
