//! collector-hil: a hardware-in-the-loop plant emulator for power-rail current
//! collectors, built on the collector–rail model of the 1972 report
//! "Simulation of power collection dynamics for simply supported power rail".
//!
//! Layers, each depending only on those above it in this list:
//! [`units`] and [`config`] (parse → validate → SI), [`integrator`], [`lanes`] and
//! [`model`] (pure physics), [`analysis`] (the report's closed-form results), the
//! offline drivers [`simulate`], [`batch`], [`study`] with [`plot`] output, and
//! the real-time side: [`can`] (contract, codec, buses), [`plant`] (pure,
//! tick-driven), [`rt`] (the executive) and [`daemon`] (threads, systemd, commands).

pub mod analysis;
pub mod batch;
pub mod can;
pub mod config;
pub mod daemon;
pub mod dbc;
pub mod integrator;
pub mod lanes;
pub mod model;
pub mod plant;
pub mod plot;
pub mod profile;
pub mod rt;
pub mod simulate;
pub mod stats;
pub mod study;
pub mod units;
