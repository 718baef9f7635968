//! The final-window statistics of a sweep run (amplitudes, offsets, minimum brush
//! pressure), generic over `Real` so the scalar sweep and the batch kernel share them.

use serde::{Deserialize, Serialize};

use crate::model::{IntegrationParameters, LOWER, Lanes, Real, UPPER, contact_lost};

/// Result of one constant-speed run of a sweep: amplitudes over the final window.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct SweepPoint {
    /// Vehicle speed, m/s.
    pub speed: f64,
    /// Collector displacement: half peak-to-peak, m.
    pub collector_osc: f64,
    /// Collector displacement: mean, m.
    pub collector_dc: f64,
    /// Collector acceleration: half peak-to-peak, m/s².
    pub collector_acc_osc: f64,
    /// Upper rail midspan displacement: half peak-to-peak, m.
    pub rail_midspan_osc: [f64; 2],
    /// Rail midspan displacement: mean, m.
    pub rail_midspan_dc: [f64; 2],
    /// Smallest brush pressure in the window, N (upper, lower).
    pub brush_min: [f64; 2],
    /// Share of the window with contact lost at the upper brush, %.
    pub contact_lost_upper_percent: f64,
    /// Share of the window with contact lost at the lower brush, %.
    pub contact_lost_lower_percent: f64,
    /// Share of the window with contact lost at either brush (one or both), %.
    pub contact_lost_either_percent: f64,
}

/// Min, max and sum of one quantity over a sweep's final window.
#[derive(Clone, Copy, Debug)]
struct MinMaxSum<T: Real> {
    min: T,
    max: T,
    sum: T,
}

impl<T: Real> MinMaxSum<T> {
    fn empty() -> MinMaxSum<T> {
        MinMaxSum {
            min: T::from(f64::INFINITY),
            max: T::from(f64::NEG_INFINITY),
            sum: T::zero(),
        }
    }

    #[inline(always)]
    fn push(&mut self, x: T) {
        self.min = self.min.zip_with(x, f64::min);
        self.max = self.max.zip_with(x, f64::max);
        self.sum += x;
    }
}

impl<const L: usize> MinMaxSum<Lanes<L>> {
    fn lane(&self, l: usize) -> MinMaxSum<f64> {
        MinMaxSum {
            min: self.min.0[l],
            max: self.max.0[l],
            sum: self.sum.0[l],
        }
    }
}

impl MinMaxSum<f64> {
    fn half_range(&self) -> f64 {
        0.5 * (self.max - self.min)
    }
}

/// What a sweep measures over the final window of one speed's run (`T = Lanes`: of several).
///
/// Shared by the scalar and the batched sweep, so both give the same bits.
#[derive(Clone, Copy, Debug)]
pub struct SweepWindow<T: Real = f64> {
    n: u64,
    collector: MinMaxSum<T>,
    acc: MinMaxSum<T>,
    midspan: [MinMaxSum<T>; 2],
    brush_min: [T; 2],
    /// Steps with contact lost at each brush (counts; exact in f64 to 2⁵³).
    lost: [T; 2],
    /// Steps with contact lost at either brush (not the sum: a step may lose both).
    lost_either: T,
}

impl<T: Real> Default for SweepWindow<T> {
    fn default() -> Self {
        SweepWindow {
            n: 0,
            collector: MinMaxSum::empty(),
            acc: MinMaxSum::empty(),
            midspan: [MinMaxSum::empty(); 2],
            brush_min: [T::from(f64::INFINITY); 2],
            lost: [T::zero(); 2],
            lost_either: T::zero(),
        }
    }
}

impl<T: Real> SweepWindow<T> {
    /// Add one step's collector displacement and acceleration, rail midspans, brush pressures.
    #[inline(always)]
    pub fn push(&mut self, collector: T, acc: T, midspan: [T; 2], pressure: [T; 2]) {
        self.n += 1;
        self.collector.push(collector);
        self.acc.push(acc);
        for i in 0..2 {
            self.midspan[i].push(midspan[i]);
            self.brush_min[i] = self.brush_min[i].zip_with(pressure[i], f64::min);
            // `Real` maps only pairs: the zero is not used.
            self.lost[i] +=
                pressure[i].zip_with(T::zero(), |p, _| f64::from(u8::from(contact_lost(p))));
        }
        self.lost_either += pressure[UPPER].zip_with(pressure[LOWER], |upper, lower| {
            f64::from(u8::from(contact_lost(upper) || contact_lost(lower)))
        });
    }
}

impl<const L: usize> SweepWindow<Lanes<L>> {
    /// The window of lane `l`.
    pub fn lane(&self, l: usize) -> SweepWindow {
        SweepWindow {
            n: self.n,
            collector: self.collector.lane(l),
            acc: self.acc.lane(l),
            midspan: [self.midspan[0].lane(l), self.midspan[1].lane(l)],
            brush_min: [self.brush_min[0].0[l], self.brush_min[1].0[l]],
            lost: [self.lost[0].0[l], self.lost[1].0[l]],
            lost_either: self.lost_either.0[l],
        }
    }
}

impl SweepWindow {
    /// The sweep point at `speed`.
    pub fn point(&self, speed: f64) -> SweepPoint {
        let n = self.n.max(1) as f64;
        SweepPoint {
            speed,
            collector_osc: self.collector.half_range(),
            collector_dc: self.collector.sum / n,
            collector_acc_osc: self.acc.half_range(),
            rail_midspan_osc: [self.midspan[0].half_range(), self.midspan[1].half_range()],
            rail_midspan_dc: [self.midspan[0].sum / n, self.midspan[1].sum / n],
            brush_min: self.brush_min,
            contact_lost_upper_percent: 100.0 * self.lost[UPPER] / n,
            contact_lost_lower_percent: 100.0 * self.lost[LOWER] / n,
            contact_lost_either_percent: 100.0 * self.lost_either / n,
        }
    }
}

/// Steps of a sweep run and the first step inside the final window.
pub fn sweep_steps(integration: IntegrationParameters, duration: f64, window: f64) -> (u64, u64) {
    let steps = (duration / integration.dt).round() as u64;
    (
        steps,
        steps.saturating_sub((window / integration.dt).round() as u64),
    )
}
