//! collector-hil: a hardware-in-the-loop plant emulator for power-rail current
//! collectors, built on the collector–rail model of the 1972 report
//! "Simulation of power collection dynamics for simply supported power rail".
//!
//! One folder per layer; the layer order and what each may import is written once,
//! in ARCHITECTURE.md ("Layers"), and held by `tests/layers.rs`:
//! [`scenario`] — test scenarios, verdicts, the `test` runner; [`config`] — TOML →
//! validated, typed SI values; [`hil`] — the real-time side; [`offline`] — analysis,
//! simulation, sweeps; [`controller`] — reference controllers; [`can`] — frames,
//! contract, codec, buses; [`report`] — plots and file output; [`model`] — the pure
//! physics; [`units`] — quantities with dimensions.
//!
//! The command line (`src/cli`, in the binary) sits on top and is the only place
//! that uses `anyhow`. The two bottom layers, `model` and `units`, are the crate
//! `crates/model`, and the offline batch kernels are `crates/kernels`: Cargo holds
//! their imports, and they compile beside the rest of this crate.

pub mod can;
pub mod config;
pub mod controller;
pub mod fmu;
pub mod hil;
pub mod offline;
pub mod report;
pub mod scenario;

pub use collector_hil_model as model;
pub use collector_hil_model::{dispatch_modes, units};
