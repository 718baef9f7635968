//! What one-sided contact changes in a sweep: where the report's linear model has a brush
//! in tension (a pull no brush can make), and what the same sweep gives when brushes can
//! leave the rail. `reproduce` writes it beside fig 9.

use super::window::SweepPoint;
use crate::model::{LOWER, UPPER};
use crate::units::{INCH, to_mph};

/// A sweep with the report's linear contact against the same sweep with one-sided contact.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ContactComparison {
    /// Speed ranges (mph, first and last grid speed) where the linear model's smallest
    /// brush pressure in the window is below zero: the brush would pull the rail.
    pub tension_mph: Vec<(f64, f64)>,
    /// Grid speeds in those ranges, and in all.
    pub tension_speeds: (usize, usize),
    /// The linear model's smallest brush pressure, N, and its speed, mph.
    pub linear_min_n: (f64, f64),
    /// Largest collector amplitude (half peak-to-peak), in, and its speed, mph: linear.
    pub linear_peak_in: (f64, f64),
    /// The same with one-sided contact.
    pub one_sided_peak_in: (f64, f64),
    /// Largest share of the window with contact lost at either brush, %, one-sided, and
    /// its speed, mph.
    pub one_sided_lost: (f64, f64),
}

impl ContactComparison {
    /// Compare two sweeps of the same speed grid (`linear` and `one_sided` in grid order).
    pub fn of(linear: &[SweepPoint], one_sided: &[SweepPoint]) -> ContactComparison {
        let min_pressure = |p: &SweepPoint| p.brush_min[UPPER].min(p.brush_min[LOWER]);
        let mut tension_mph = Vec::new();
        let mut open: Option<(f64, f64)> = None;
        for p in linear {
            let mph = to_mph(p.speed);
            if min_pressure(p) < 0.0 {
                open = Some(open.map_or((mph, mph), |(a, _)| (a, mph)));
            } else if let Some(r) = open.take() {
                tension_mph.push(r);
            }
        }
        tension_mph.extend(open);
        let peak =
            |v: &[SweepPoint], f: &dyn Fn(&SweepPoint) -> f64| {
                v.iter().map(|p| (f(p), to_mph(p.speed))).fold(
                    (f64::NEG_INFINITY, f64::NAN),
                    |a, b| if b.0 > a.0 { b } else { a },
                )
            };
        let lowest = linear
            .iter()
            .map(|p| (min_pressure(p), to_mph(p.speed)))
            .fold(
                (f64::INFINITY, f64::NAN),
                |a, b| if b.0 < a.0 { b } else { a },
            );
        ContactComparison {
            tension_speeds: (
                linear.iter().filter(|p| min_pressure(p) < 0.0).count(),
                linear.len(),
            ),
            tension_mph,
            linear_min_n: lowest,
            linear_peak_in: peak(linear, &|p| p.collector_osc / INCH),
            one_sided_peak_in: peak(one_sided, &|p| p.collector_osc / INCH),
            one_sided_lost: peak(one_sided, &|p| p.contact_lost_either_percent),
        }
    }

    /// The section of `summary.md`.
    pub fn summary(&self) -> String {
        let ranges = if self.tension_mph.is_empty() {
            "none".to_string()
        } else {
            self.tension_mph
                .iter()
                .map(|(a, b)| {
                    if a == b {
                        format!("{a:.1}")
                    } else {
                        format!("{a:.1}–{b:.1}")
                    }
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        format!(
            "\n## Contact: where the report's brushes would pull\n\n\
             The report assumes that the brushes do not separate from the rail: its brush force \
             stays linear through zero pressure. In the undamped sweep above a brush is in tension \
             (pressure below zero somewhere in the final window) at {} of {} speeds: {} mph. \
             The lowest pressure is {:.0} N at {:.1} mph, against a preload that a brush can only \
             push with. `sweep-one-sided.csv` is the same sweep with one-sided contact \
             (`collector.contact = \"unilateral\"`: a brush that would pull leaves the rail and \
             comes back when the gap closes).\n\n\
             | | linear (the report's) | one-sided |\n|---|---|---|\n\
             | largest collector amplitude | {:.3} in at {:.1} mph | {:.3} in at {:.1} mph |\n\
             | contact lost, largest share of the window (either brush) | (pressure ≤ 0, counted, not modelled) | {:.1} % at {:.1} mph |\n\n\
             The sweep's largest resonance is bounded once brushes can leave the rail: a \
             brush off the rail transmits no force, so for part of each cycle the coupling through \
             which the passing spans pump the collector is cut, and the amplitude levels off \
             instead of growing with the pull. `contact-fig9.svg` shows both sweeps.\n",
            self.tension_speeds.0,
            self.tension_speeds.1,
            ranges,
            self.linear_min_n.0,
            self.linear_min_n.1,
            self.linear_peak_in.0,
            self.linear_peak_in.1,
            self.one_sided_peak_in.0,
            self.one_sided_peak_in.1,
            self.one_sided_lost.0,
            self.one_sided_lost.1,
        )
    }
}
