//! Runs the exo-aan stages. [`sim`] is the in-process closed loop behind `exo-sim`:
//! plant → observer → controller in one plain loop, no IPC, the reference the
//! multi-process pipeline is compared against.
#![warn(missing_docs)]

pub mod sim;
