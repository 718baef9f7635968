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
//! that uses `anyhow`.

pub mod can;
pub mod config;
pub mod controller;
pub mod fmu;
pub mod hil;
pub mod model;
pub mod offline;
pub mod report;
pub mod scenario;
pub mod units;
