//! Offline research: the report's closed-form analysis, single runs, the batched
//! sweep kernel and its window statistics, speed sweeps and the Table 2 study, and
//! the rail comparisons of the window model (`rails`: compare-rails, Monte Carlo; their
//! cases and points in `rail_case`, shared with the lane runners `rail_lanes`) and
//! the convergence checks of its window (`converge`); what those comparisons are run
//! with, from their options (`rail_setup`: cases, speed grid, spectrum) and whether a
//! Monte Carlo's runs are long enough to settle (`settling`); sharded
//! studies (`shard`) and the parts they write for `merge` (`part`).
//!
//! May import: `model`, `report`, `units`. Never the real-time layers or `config`.
//! The batch kernels (`batch`, `rail_lanes`) and the types they share (`rail_case`,
//! `window`) are the crate `crates/kernels`, re-exported here.

pub use collector_hil_kernels::{batch, rail_case, rail_lanes, window};

pub mod analysis;
pub mod contact;
pub mod converge;
pub mod part;
pub mod rail_setup;
pub mod rails;
pub mod settling;
pub mod shard;
pub mod simulate;
pub mod study;
pub mod sweep;
