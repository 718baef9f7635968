//! Convergence checks of the window's truncation for `compare-rails` and `sweep`: the
//! same runs with a window about 1.5× longer (spans behind and ahead) on a few speeds,
//! and the largest relative difference of the outputs (docs/continuous-rail.md).
//!
//! Only continuous rail is checked: simply supported spans are uncoupled, so a longer
//! window changes nothing there (tested in `it::rail_window`).

use rayon::prelude::*;

use super::rails::{RailCase, RailPoint, run_model};
use super::sweep::sweep_point_from;
use super::window::SweepPoint;
use crate::model::rail::beam::MAX_ELEMENTS;
use crate::model::rail::{
    CONVERGENCE_BOUND, MAX_SPANS, RailError, RailSetup, SupportKind, WindowModel, WindowParams,
};
use crate::model::{IntegrationParameters, LOWER, ModelParams, UPPER};
use crate::units::to_mph;

/// Speeds a check re-runs: at most this many, spread evenly over the grid (ends included).
pub const CHECK_SPEEDS: usize = 5;

/// Outputs below these are not compared (a relative difference of nothing means nothing):
/// displacements, m.
const FLOOR_M: f64 = 1e-12;
/// Forces, N.
const FLOOR_N: f64 = 1e-9;

/// The window the check compares with: spans behind and ahead × 1.5 rounded up, within
/// [`MAX_SPANS`] and the beam's element limit; `None` when that leaves no room for at
/// least 1.25× the spans.
pub fn longer_window(w: &WindowParams) -> Option<WindowParams> {
    let max = MAX_SPANS.min(MAX_ELEMENTS / w.elements_per_span.max(1));
    let (mut b, mut a) = (
        (3 * w.spans_behind).div_ceil(2),
        (3 * w.spans_ahead).div_ceil(2),
    );
    while b + 1 + a > max {
        if a >= b { a -= 1 } else { b -= 1 }
    }
    let spans = b + 1 + a;
    (4 * spans >= 5 * w.spans()).then(|| WindowParams {
        spans_behind: b,
        spans_ahead: a,
        ..w.clone()
    })
}

/// Up to [`CHECK_SPEEDS`] speeds of `speeds`, evenly spread, first and last included.
pub fn check_speeds(speeds: &[f64]) -> Vec<f64> {
    let n = speeds.len();
    if n <= CHECK_SPEEDS {
        return speeds.to_vec();
    }
    let mut out: Vec<f64> = (0..CHECK_SPEEDS)
        .map(|k| speeds[(k * (n - 1) + (CHECK_SPEEDS - 1) / 2) / (CHECK_SPEEDS - 1)])
        .collect();
    out.dedup();
    out
}

/// One output's difference between the run and the same run with the longer window.
#[derive(Clone, Debug, PartialEq)]
pub struct Difference {
    /// Case (`compare-rails`) or `sweep`.
    pub case: String,
    /// Which output.
    pub quantity: &'static str,
    /// Speed, m/s.
    pub speed: f64,
    /// With the run's window.
    pub value: f64,
    /// With the longer window.
    pub longer: f64,
    /// `|value − longer| / |longer|`.
    pub relative: f64,
}

/// What a convergence check ran and found.
#[derive(Clone, Debug, PartialEq)]
pub struct ConvergenceCheck {
    /// Per checked case: its name, the run's window and the longer one.
    pub windows: Vec<(String, WindowParams, WindowParams)>,
    /// Cases not checked and why.
    pub skipped: Vec<(String, &'static str)>,
    /// Speeds re-run, m/s.
    pub speeds: Vec<f64>,
    /// The largest relative difference over every checked case, output and speed.
    pub largest: Option<Difference>,
}

impl ConvergenceCheck {
    /// True when the largest difference is above [`CONVERGENCE_BOUND`].
    pub fn exceeds_bound(&self) -> bool {
        self.largest
            .as_ref()
            .is_some_and(|d| d.relative > CONVERGENCE_BOUND)
    }

    /// Lines for a command's summary (ends with a newline).
    pub fn summary(&self) -> String {
        let mut s = String::from("convergence check (the same runs with a longer window):\n");
        for (name, w, l) in &self.windows {
            s += &format!(
                "  {name}: {} + 1 + {} spans → {} + 1 + {} ({:.2}× the spans)\n",
                w.spans_behind,
                w.spans_ahead,
                l.spans_behind,
                l.spans_ahead,
                l.spans() as f64 / w.spans() as f64
            );
        }
        for (name, why) in &self.skipped {
            s += &format!("  {name}: not checked ({why})\n");
        }
        if let (Some(lo), Some(hi)) = (self.speeds.first(), self.speeds.last()) {
            s += &format!(
                "  {} speeds, {:.1}–{:.1} mph\n",
                self.speeds.len(),
                to_mph(*lo),
                to_mph(*hi)
            );
        }
        let bound = 100.0 * CONVERGENCE_BOUND;
        match &self.largest {
            None => s += "  nothing to compare\n",
            Some(d) => {
                s += &format!(
                    "  largest difference {:.2} % ({}, {} at {:.1} mph: {:.4e} against {:.4e}): {}\n",
                    100.0 * d.relative,
                    d.case,
                    d.quantity,
                    to_mph(d.speed),
                    d.value,
                    d.longer,
                    if self.exceeds_bound() {
                        format!(
                            "WARNING: above the {bound:.0} % bound, the window truncates the rail's \
                             motion: keep more spans behind and ahead"
                        )
                    } else {
                        format!("within the {bound:.0} % bound")
                    }
                );
            }
        }
        s
    }

    /// Keep the larger of the current and a new difference.
    fn offer(&mut self, d: Difference) {
        if self
            .largest
            .as_ref()
            .is_none_or(|l| d.relative > l.relative)
        {
            self.largest = Some(d);
        }
    }

    fn empty() -> ConvergenceCheck {
        ConvergenceCheck {
            windows: Vec::new(),
            skipped: Vec::new(),
            speeds: Vec::new(),
            largest: None,
        }
    }
}

fn difference(
    case: &str,
    quantity: &'static str,
    speed: f64,
    value: f64,
    longer: f64,
    floor: f64,
) -> Option<Difference> {
    (longer.abs() > floor).then(|| Difference {
        case: case.to_string(),
        quantity,
        speed,
        value,
        longer,
        relative: (value - longer).abs() / longer.abs(),
    })
}

fn rail_differences(case: &str, a: &RailPoint, b: &RailPoint) -> Vec<Difference> {
    let sigma = |p: &RailPoint| p.brush[UPPER].std_n.max(p.brush[LOWER].std_n);
    let trailing = |p: &RailPoint| p.trailing_brush.map(|t| t[UPPER].std_n.max(t[LOWER].std_n));
    let mut out = vec![
        difference(
            case,
            "collector osc (m)",
            a.speed,
            a.collector_osc,
            b.collector_osc,
            FLOOR_M,
        ),
        difference(
            case,
            "rail midspan osc (m)",
            a.speed,
            a.rail_midspan_osc,
            b.rail_midspan_osc,
            FLOOR_M,
        ),
        difference(case, "brush σ (N)", a.speed, sigma(a), sigma(b), FLOOR_N),
    ];
    if let (Some(x), Some(y)) = (trailing(a), trailing(b)) {
        out.push(difference(
            case,
            "trailing brush σ (N)",
            a.speed,
            x,
            y,
            FLOOR_N,
        ));
    }
    out.into_iter().flatten().collect()
}

/// The check for `compare-rails`: every continuous case of `cases` again with the longer
/// window at [`check_speeds`], against its `points`.
#[allow(clippy::too_many_arguments)]
pub fn check_compare(
    params: &ModelParams,
    integration: IntegrationParameters,
    cases: &[RailCase],
    points: &[RailPoint],
    speeds: &[f64],
    duration: f64,
    window: f64,
    progress: &(dyn Fn() + Sync),
) -> Result<ConvergenceCheck, RailError> {
    let mut check = ConvergenceCheck::empty();
    check.speeds = check_speeds(speeds);
    let mut longer = Vec::new();
    for c in cases {
        if c.window.support != SupportKind::Continuous {
            let why = if c.window.spans() == 1 {
                "one span, reset on entry"
            } else {
                "simply supported spans are uncoupled: a longer window changes nothing"
            };
            check.skipped.push((c.name.clone(), why));
            continue;
        }
        match longer_window(&c.window) {
            None => check.skipped.push((
                c.name.clone(),
                "no room for a longer window within the window limits",
            )),
            Some(w) => {
                check
                    .windows
                    .push((c.name.clone(), c.window.clone(), w.clone()));
                longer.push(RailCase {
                    name: c.name.clone(),
                    window: w,
                });
            }
        }
    }
    let models: Vec<WindowModel> = longer
        .par_iter()
        .map(|c| WindowModel::new(params.clone(), c.window.clone(), integration, [None, None]))
        .collect::<Result<_, _>>()?;
    let jobs: Vec<(usize, f64)> = (0..longer.len())
        .flat_map(|c| check.speeds.iter().map(move |&v| (c, v)))
        .collect();
    let runs: Vec<RailPoint> = jobs
        .par_iter()
        .map(|&(c, v)| {
            let p = run_model(models[c].clone(), &longer[c], v, duration, window);
            progress();
            p
        })
        .collect();
    for b in &runs {
        if let Some(a) = points
            .iter()
            .find(|p| p.case == b.case && p.speed == b.speed)
        {
            for d in rail_differences(&b.case, a, b) {
                check.offer(d);
            }
        }
    }
    Ok(check)
}

/// Speeds of a [`check_sweep`]: the sweep's, evenly thinned to [`CHECK_SPEEDS`].
pub fn sweep_check_runs(setup: &RailSetup, speeds: &[f64]) -> usize {
    if setup.window.support == SupportKind::Continuous && longer_window(&setup.window).is_some() {
        check_speeds(speeds).len()
    } else {
        0
    }
}

/// The check for `sweep` with the window model: on continuous rail, the sweep again with
/// the longer window at [`check_speeds`], against its `points`.
#[allow(clippy::too_many_arguments)]
pub fn check_sweep(
    params: &ModelParams,
    integration: IntegrationParameters,
    setup: &RailSetup,
    points: &[SweepPoint],
    speeds: &[f64],
    duration: f64,
    window: f64,
    progress: &(dyn Fn() + Sync),
) -> Result<ConvergenceCheck, RailError> {
    let mut check = ConvergenceCheck::empty();
    let name = "sweep".to_string();
    if setup.window.support != SupportKind::Continuous {
        check.skipped.push((
            name,
            "simply supported spans are uncoupled: a longer window changes nothing",
        ));
        return Ok(check);
    }
    let Some(w) = longer_window(&setup.window) else {
        check
            .skipped
            .push((name, "no room for a longer window within the window limits"));
        return Ok(check);
    };
    check
        .windows
        .push((name.clone(), setup.window.clone(), w.clone()));
    check.speeds = check_speeds(speeds);
    let long = RailSetup {
        window: w,
        ..setup.clone()
    };
    let model = WindowModel::new(
        params.clone(),
        long.window.clone(),
        integration,
        [None, None],
    )?;
    let runs: Vec<SweepPoint> = check
        .speeds
        .par_iter()
        .map(|&v| {
            let p = sweep_point_from(model.clone(), &long, v, duration, window);
            progress();
            p
        })
        .collect::<Result<_, _>>()?;
    for b in &runs {
        let Some(a) = points.iter().find(|p| p.speed == b.speed) else {
            continue;
        };
        let v = b.speed;
        let ds = [
            difference(
                &name,
                "collector osc (m)",
                v,
                a.collector_osc,
                b.collector_osc,
                FLOOR_M,
            ),
            difference(
                &name,
                "upper rail midspan osc (m)",
                v,
                a.rail_midspan_osc[UPPER],
                b.rail_midspan_osc[UPPER],
                FLOOR_M,
            ),
            difference(
                &name,
                "lower rail midspan osc (m)",
                v,
                a.rail_midspan_osc[LOWER],
                b.rail_midspan_osc[LOWER],
                FLOOR_M,
            ),
        ];
        for d in ds.into_iter().flatten() {
            check.offer(d);
        }
    }
    Ok(check)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_longer_window_is_one_and_a_half_times_within_the_limits() {
        let w = WindowParams {
            support: SupportKind::Continuous,
            spans_behind: 12,
            spans_ahead: 16,
            ..WindowParams::report()
        };
        let l = longer_window(&w).unwrap();
        assert_eq!((l.spans_behind, l.spans_ahead), (18, 24));
        let big = WindowParams {
            spans_behind: 20,
            spans_ahead: 20,
            ..w.clone()
        };
        let l = longer_window(&big).unwrap();
        assert!(l.spans() <= MAX_SPANS && 4 * l.spans() >= 5 * big.spans());
        let full = WindowParams {
            spans_behind: 35,
            spans_ahead: 36,
            ..w
        };
        assert_eq!(longer_window(&full), None);
    }

    #[test]
    fn check_speeds_spread_over_the_grid_with_both_ends() {
        let speeds: Vec<f64> = (0..=100).map(f64::from).collect();
        assert_eq!(check_speeds(&speeds), vec![0.0, 25.0, 50.0, 75.0, 100.0]);
        assert_eq!(check_speeds(&[1.0, 2.0]), vec![1.0, 2.0]);
    }
}
