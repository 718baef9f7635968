//! Running statistics: contact-force summary and min/max/mean windows.

use serde::{Deserialize, Serialize};

/// Welford mean/variance with min, max, a count of non-positive samples (contact lost),
/// and the runs of them: how many losses, and the longest.
#[derive(Clone, Copy, Debug, Default)]
pub struct Running {
    n: u64,
    mean: f64,
    m2: f64,
    min: f64,
    max: f64,
    non_positive: u64,
    /// Runs of non-positive samples begun (a loss at the first sample counts).
    losses: u64,
    /// Length of the run in progress, samples.
    run: u64,
    /// Longest run, samples.
    longest: u64,
}

impl Running {
    /// Add one sample.
    #[inline]
    pub fn push(&mut self, x: f64) {
        if self.n == 0 {
            self.min = x;
            self.max = x;
        } else {
            self.min = self.min.min(x);
            self.max = self.max.max(x);
        }
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
        if x <= 0.0 {
            self.non_positive += 1;
            if self.run == 0 {
                self.losses += 1;
            }
            self.run += 1;
            self.longest = self.longest.max(self.run);
        } else {
            self.run = 0;
        }
    }

    /// Contact losses: runs of samples at or below zero.
    pub fn losses(&self) -> u64 {
        self.losses
    }

    /// The longest loss, samples.
    pub fn longest_loss(&self) -> u64 {
        self.longest
    }

    /// Number of samples.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// Mean (0 if empty).
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Population standard deviation.
    pub fn std(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            (self.m2 / self.n as f64).sqrt()
        }
    }

    /// Smallest sample.
    pub fn min(&self) -> f64 {
        self.min
    }

    /// Largest sample.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// Half of max − min.
    pub fn half_range(&self) -> f64 {
        0.5 * (self.max - self.min)
    }

    /// Percentage of samples at or below zero.
    pub fn percent_non_positive(&self) -> f64 {
        percent(self.non_positive, self.n)
    }

    /// The contact-force summary of these samples (N).
    pub fn contact_summary(&self) -> ContactSummary {
        ContactSummary {
            samples: self.n,
            mean_n: self.mean(),
            std_n: self.std(),
            max_n: self.max,
            min_n: self.min,
            mean_minus_3sigma_n: self.mean() - 3.0 * self.std(),
            mean_plus_3sigma_n: self.mean() + 3.0 * self.std(),
            contact_lost_percent: self.percent_non_positive(),
            losses: self.losses,
            longest_loss_samples: self.longest,
        }
    }
}

/// `count` of `n` samples, % (0 if empty): one formula for the per-brush and the
/// either-brush figures, so equal counts give equal bits.
fn percent(count: u64, n: u64) -> f64 {
    if n == 0 {
        0.0
    } else {
        100.0 * count as f64 / n as f64
    }
}

/// Steps with contact lost at either brush of one collector: the count kept beside the
/// two per-brush [`Running`]s, whose counts cannot give it (a step with both brushes off
/// is in both).
#[derive(Clone, Copy, Debug, Default)]
pub struct EitherLost {
    steps: u64,
    lost: u64,
}

impl EitherLost {
    /// Add one step's brush pressures (upper, lower), N.
    #[inline]
    pub fn push(&mut self, pressure: [f64; 2]) {
        use crate::state::contact_lost;
        self.steps += 1;
        self.lost += u64::from(contact_lost(pressure[0]) || contact_lost(pressure[1]));
    }

    /// Steps with contact lost at either brush, % of the steps pushed (0 if none).
    pub fn percent(&self) -> f64 {
        percent(self.lost, self.steps)
    }
}

/// Brush contact-force statistics over a run.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct ContactSummary {
    /// Samples (steps).
    pub samples: u64,
    /// Mean pressure, N.
    pub mean_n: f64,
    /// Standard deviation, N.
    pub std_n: f64,
    /// Largest pressure, N.
    pub max_n: f64,
    /// Smallest pressure, N.
    pub min_n: f64,
    /// Mean − 3σ, N.
    pub mean_minus_3sigma_n: f64,
    /// Mean + 3σ, N.
    pub mean_plus_3sigma_n: f64,
    /// Share of steps with contact lost (pressure ≤ 0), %.
    pub contact_lost_percent: f64,
    /// Contact losses: runs of steps with pressure ≤ 0.
    #[serde(default)]
    pub losses: u64,
    /// The longest loss, steps.
    #[serde(default)]
    pub longest_loss_samples: u64,
}

impl std::fmt::Display for ContactSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "mean {:.2} N, σ {:.2} N, max {:.2} N, min {:.2} N, mean±3σ {:.2}…{:.2} N, contact lost {:.3} % of {} steps ({} losses, longest {} steps)",
            self.mean_n,
            self.std_n,
            self.max_n,
            self.min_n,
            self.mean_minus_3sigma_n,
            self.mean_plus_3sigma_n,
            self.contact_lost_percent,
            self.samples,
            self.losses,
            self.longest_loss_samples
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_matches_direct_formulas() {
        let xs = [3.0, -1.0, 4.0, 1.0, -5.0, 9.0];
        let mut r = Running::default();
        xs.iter().for_each(|&x| r.push(x));
        let mean = xs.iter().sum::<f64>() / 6.0;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 6.0;
        assert!((r.mean() - mean).abs() < 1e-12);
        assert!((r.std() - var.sqrt()).abs() < 1e-12);
        assert_eq!((r.min(), r.max()), (-5.0, 9.0));
        assert!((r.percent_non_positive() - 100.0 * 2.0 / 6.0).abs() < 1e-12);
        assert_eq!((r.losses(), r.longest_loss()), (2, 1));
    }

    #[test]
    fn losses_are_runs_of_non_positive_samples() {
        let mut r = Running::default();
        [0.0, -1.0, 2.0, 3.0, -1.0, -2.0, -3.0, 1.0, 0.0]
            .iter()
            .for_each(|&x| r.push(x));
        // A loss at the first sample, one of three samples, one at the end.
        assert_eq!((r.losses(), r.longest_loss()), (3, 3));
    }

    #[test]
    fn either_counts_a_step_with_both_brushes_off_once() {
        let mut e = EitherLost::default();
        for p in [[1.0, 1.0], [0.0, 1.0], [1.0, -2.0], [-1.0, -1.0]] {
            e.push(p);
        }
        // Three of four steps, not the per-brush 2 + 2.
        assert_eq!(e.percent(), 75.0);
        assert_eq!(EitherLost::default().percent(), 0.0);
    }
}
