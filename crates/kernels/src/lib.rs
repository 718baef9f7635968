//! The offline batch kernels: the sweep ([`batch`]) and the window model ([`rail_lanes`])
//! run over SIMD lanes, one speed per lane, each equal to the scalar model bit for bit.
//!
//! A crate of its own because these kernels are most of the library's machine code (every
//! step inlined, per mode count and instruction set): here they compile beside the rest of
//! the library instead of after it. `collector_hil::offline` re-exports these modules.
//! Imports the model only; no I/O.

// Spelled `crate::model::…` inside, as in the rest of the library.
use collector_hil_model as model;

pub mod batch;
pub mod rail_case;
pub mod rail_lanes;
pub mod window;
