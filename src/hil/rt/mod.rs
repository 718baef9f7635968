//! The real-time path: everything the loop thread runs once the loop has started.
//!
//! The executive ([`run_loop`]) paces ticks at absolute deadlines ([`pacer`], [`clock`]),
//! moves frames between the bus and the [`plant`] (the model plus command validation,
//! watchdog, actuator and frame codec, with the [`fault_engine`] inside its tick), answers
//! live requests at the tick boundary ([`link`]) and pushes its records into the
//! wait-free ring ([`record`]). Everything else in `hil` runs on ordinary threads.
//!
//! Rules for this folder:
//! - It may import `can`, `model`, `units` and the fault types (`hil::fault`), nothing
//!   else of the crate: no `config`, no `hil::live`, `hil::session` or other non-real-time
//!   module (they import this one).
//! - Nothing here allocates after construction: buffers, rings and histograms are sized
//!   before the loop starts and the tick moves data through fixed arrays (summaries,
//!   warnings and errors are formatted outside the tick).
//! - The tick takes no lock and makes no syscall but the bus's send/receive and the clock
//!   (and, only while the bus is down, its reopen). `tests/tick_alloc.rs`,
//!   `tests/fault_alloc.rs`, `tests/live_alloc.rs` and the futex test hold this.

pub mod clock;
mod executive;
pub mod fault_engine;
pub mod link;
pub mod pacer;
pub mod plant;
pub mod record;
pub mod roundtrip;

pub use clock::{Clock, MonotonicClock, Nanos, SimClock};
pub use executive::{
    BusLink, HEALTH_THRESHOLD, LoopError, LoopParams, OverrunPolicy, TickHook, Timing,
    apply_rt_options, period_ns, run_loop,
};
pub use pacer::{Pacer, Wake};
