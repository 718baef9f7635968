//! Reference controllers, usable by tests, the demo and `collector-hil controller`.
//!
//! May import: `can`, `units`.

mod skyhook;

pub use skyhook::{Observed, SkyhookController};
