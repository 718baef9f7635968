//! Output for people and tools: SVG plots and atomic file writes.
//!
//! May import: `units` only.

pub mod output;
pub mod plot;
