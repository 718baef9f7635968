//! Beyond the report: a window of rail spans around the collector (behind and ahead),
//! simply supported or continuous (welded) over discrete supports, a second collector,
//! vehicle heave and rail irregularity. Pure physics: no I/O, no clock, no allocation
//! in `step` (everything is allocated in `new`).
//!
//! The report model ([`crate::Model`]) stays the default everywhere; this module
//! is used only when a configuration asks for it. Modelling choices, units and bounds:
//! `docs/continuous-rail.md`.

// Index loops run over several parallel arrays (modes, rails, collectors) at once;
// iterator chains would hide which index is which.
#![allow(clippy::needless_range_loop)]

pub mod beam;
pub mod fft;
pub mod irregularity;
pub mod setup;
pub mod window;

pub use irregularity::{Psd, RailProfile, SupportScatter};
pub use setup::{HeaveProfile, Irregularity, IrregularitySpec, MAX_HEAVE, RailSetup, TrackSource};
pub use window::{
    CollectorOutputs, LANES, LaneOutputs, LaneSet, ReprojectionCheck, SupportKind, VehicleHeave,
    WindowCore, WindowLanes, WindowModel, WindowOutputs, WindowParams,
};

/// Largest number of spans in a window (room for the convergence check's 1.5× window
/// around the continuous-rail default).
pub const MAX_SPANS: usize = 72;
/// Continuous rail: spans kept behind the first collector's span by default. With the
/// spans ahead, the smallest window whose rail and collector outputs stay within
/// [`CONVERGENCE_BOUND`] of the long-beam reference (`benches/peers/long_beam.py`,
/// measured in docs/continuous-rail.md, "Convergence").
pub const CONTINUOUS_SPANS_BEHIND: usize = 23;
/// Continuous rail: spans kept ahead of the first collector's span by default.
pub const CONTINUOUS_SPANS_AHEAD: usize = 24;
/// Continuous rail: a second collector stays at least this many spans ahead of the
/// window's clamped rear end (measured against the long-beam reference; closer, its
/// brush force is more than [`CONVERGENCE_BOUND`] off).
pub const REAR_MARGIN_SPANS: usize = 3;
/// Relative truncation bound the continuous-rail default window is chosen for, and the
/// largest difference the convergence checks of `compare-rails` and `sweep` accept.
pub const CONVERGENCE_BOUND: f64 = 0.03;
/// Largest number of beam elements per span.
pub const MAX_ELEMENTS_PER_SPAN: usize = 32;
/// Largest rail-joint interval, in spans.
pub const MAX_JOINT_EVERY: usize = 64;

/// A window, beam or irregularity parameter outside its range, named.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RailError {
    /// Window larger than [`MAX_SPANS`].
    #[error("window of {spans} spans: at most {max}")]
    TooManySpans {
        /// Spans asked for.
        spans: usize,
        /// Limit.
        max: usize,
    },
    /// Rail modes per span outside 1..=8.
    #[error("{modes} rail modes per span: 1..=8")]
    Modes {
        /// Modes asked for.
        modes: usize,
    },
    /// Beam elements per span outside its range.
    #[error("{value} beam elements per span: {min}..={max} (at least the modes per span)")]
    ElementsPerSpan {
        /// Elements asked for.
        value: usize,
        /// Smallest allowed.
        min: usize,
        /// Largest allowed.
        max: usize,
    },
    /// Beam window larger than [`beam::MAX_ELEMENTS`].
    #[error("beam window of {elements} elements: 1..={max}")]
    TooManyElements {
        /// Elements in the window.
        elements: usize,
        /// Limit.
        max: usize,
    },
    /// More modes asked for than the beam has degrees of freedom.
    #[error("{modes} window modes but the beam has {dofs} degrees of freedom")]
    TooFewDofs {
        /// Modes asked for.
        modes: usize,
        /// Free DOFs.
        dofs: usize,
    },
    /// The beam's eigenproblem failed.
    #[error("beam eigenproblem: {0}")]
    Eigen(&'static str),
    /// Joint interval outside 1..=[`MAX_JOINT_EVERY`].
    #[error("rail joint every {value} spans: 1..={max}")]
    JointEvery {
        /// Interval asked for.
        value: usize,
        /// Limit.
        max: usize,
    },
    /// A joint interval given for simply supported spans (every support is a joint there).
    #[error(
        "rail joints apply to continuous rail only (simply supported spans are jointed at every support)"
    )]
    JointsOnSimpleSpans,
    /// The second collector does not stay inside the window.
    #[error(
        "second collector {spacing} m behind the first: must be > 0 and ≤ spans behind × span = {max} m"
    )]
    SecondCollectorSpacing {
        /// Spacing asked for, m.
        spacing: f64,
        /// Largest spacing the window holds, m.
        max: f64,
    },
    /// On continuous rail, the second collector too close to the window's clamped rear end.
    #[error(
        "second collector {spacing} m behind the first: on continuous rail it must stay at least \
         {margin} spans from the window's clamped rear end (closer, its brush force is more than \
         3 % off a long beam), so at most (spans behind − {margin}) × span = {max} m: keep more \
         spans behind"
    )]
    SecondCollectorNearRearEnd {
        /// Spacing asked for, m.
        spacing: f64,
        /// Largest spacing the window allows, m.
        max: f64,
        /// Spans kept from the rear end.
        margin: usize,
    },
    /// Collector–vehicle suspension spring negative or not finite.
    #[error("suspension stiffness {0} N/m: must be finite and ≥ 0")]
    SuspensionStiffness(f64),
    /// Given modal amplitudes have no meaning for the window's beam modes.
    #[error("rail initial state \"given modal amplitudes\" applies to simply supported spans only")]
    GivenInitialOnBeam,
    /// An irregularity parameter outside its range.
    #[error("rail irregularity: {0}")]
    Irregularity(String),
}
