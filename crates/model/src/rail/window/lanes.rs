//! The window model over several runs at once: [`LaneSet`] is the number type of its
//! state (`f64` for one run, [`Lanes`] for `L` runs in vector registers), and
//! [`WindowLanes`] is the model over [`LANES`] runs with their own speeds and rail
//! profiles.
//!
//! Every lane does the same IEEE operations in the same order as the scalar
//! [`WindowModel`](super::WindowModel) does for its run: the two are one generic
//! implementation, so a lane equals the scalar model bit for bit (a test holds it
//! to that). Only what differs between lanes (support crossings, window shifts, the
//! span a trailing collector is in, rail profiles) is done lane by lane.

use crate::{Lanes, Real};

/// Runs per [`WindowLanes`].
pub const LANES: usize = 8;

/// Largest lane count a [`LaneSet`] may have (per-lane scratch lives on the stack).
pub(super) const MAX_LANES: usize = 8;

/// A bit per lane.
pub(super) type Mask = u32;

/// `f64` (one lane) or [`Lanes`]: what the window model's state is made of.
pub trait LaneSet: Real + Default + std::fmt::Debug {
    /// Lanes in one value.
    const LANES: usize;
    /// Lane `l`.
    fn lane(&self, l: usize) -> f64;
    /// Set lane `l`.
    fn set_lane(&mut self, l: usize, x: f64);
    /// A value from its lanes.
    fn from_lanes(f: impl Fn(usize) -> f64) -> Self;
    /// Per lane: `a` where `mask` has the lane's bit, else `b`.
    fn select(mask: Mask, a: Self, b: Self) -> Self;
}

impl LaneSet for f64 {
    const LANES: usize = 1;
    #[inline(always)]
    fn lane(&self, _: usize) -> f64 {
        *self
    }
    #[inline(always)]
    fn set_lane(&mut self, _: usize, x: f64) {
        *self = x;
    }
    #[inline(always)]
    fn from_lanes(f: impl Fn(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn select(mask: Mask, a: Self, b: Self) -> Self {
        if mask & 1 != 0 { a } else { b }
    }
}

impl<const L: usize> Default for Lanes<L> {
    fn default() -> Self {
        Lanes::splat(0.0)
    }
}

impl<const L: usize> LaneSet for Lanes<L> {
    const LANES: usize = L;
    #[inline(always)]
    fn lane(&self, l: usize) -> f64 {
        self.0[l]
    }
    #[inline(always)]
    fn set_lane(&mut self, l: usize, x: f64) {
        self.0[l] = x;
    }
    #[inline(always)]
    fn from_lanes(f: impl Fn(usize) -> f64) -> Self {
        Lanes(std::array::from_fn(f))
    }
    #[inline(always)]
    fn select(mask: Mask, a: Self, b: Self) -> Self {
        Lanes(std::array::from_fn(|i| {
            if mask & (1 << i) != 0 { a.0[i] } else { b.0[i] }
        }))
    }
}

/// Every lane's bit.
#[inline(always)]
pub(super) fn all_lanes<T: LaneSet>() -> Mask {
    (1 << T::LANES) - 1
}

/// The window model over [`LANES`] runs (speeds, rail profiles) at once.
pub type WindowLanes = super::WindowCore<Lanes<LANES>>;
