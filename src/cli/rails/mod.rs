//! `compare-rails` and `monte-carlo`: the window model over a speed range,
//! CSV + SVG + a printed summary (docs/continuous-rail.md).

mod args;
mod charts;
mod common;
mod compare;
mod monte_carlo;

pub use args::{CompareRailsArgs, MonteCarloArgs};
pub use compare::{CompareData, ComparePlan, compare_rails, write_compare};
pub use monte_carlo::{McPlan, monte_carlo_cmd, write_mc};
