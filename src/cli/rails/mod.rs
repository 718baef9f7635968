//! `compare-rails` and `monte-carlo`: the window model over a speed range,
//! CSV + SVG + a printed summary (docs/continuous-rail.md).

mod args;
mod charts;
mod common;
mod compare;
mod monte_carlo;

pub use args::{CompareRailsArgs, MonteCarloArgs};
pub use compare::compare_rails;
pub use monte_carlo::monte_carlo_cmd;
