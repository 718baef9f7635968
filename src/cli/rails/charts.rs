//! The SVG panels of both commands, with the report's rail and collector bands shaded.

use collector_hil::config::Config;
use collector_hil::model::{LOWER, UPPER};
use collector_hil::offline::analysis;
use collector_hil::offline::rails::{MonteCarloPoint, RailPoint};
use collector_hil::report::plot::{Chart, Series, ShadedBand};
use collector_hil::units::{to_inch, to_mph};

/// The eq 28b rail band and the eq 28a collector band, mph, for shading.
pub(super) fn band_shading(cfg: &Config, to: f64) -> (Vec<ShadedBand>, (f64, f64)) {
    let a = analysis::analyze(&cfg.model, to, to);
    let rail = a
        .bands
        .iter()
        .filter(|b| b.mode.contains("rail"))
        .map(|b| b.speed_mph)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |acc, b| {
            (acc.0.min(b.0), acc.1.max(b.1))
        });
    let collector: Vec<(f64, f64)> = a
        .bands
        .iter()
        .filter(|b| b.mode == "collector")
        .map(|b| b.speed_mph)
        .collect();
    let mut name = "eq 28 resonant bands:".to_string();
    for c in &collector {
        name += &format!(" collector {:.1}–{:.1} mph,", c.0, c.1);
    }
    if rail.0.is_finite() {
        name += &format!(" rail {:.1}–{:.1} mph", rail.0, rail.1);
    }
    let mut shade: Vec<ShadedBand> = collector
        .iter()
        .map(|c| ShadedBand {
            name: name.clone(),
            from: c.0,
            to: c.1,
        })
        .collect();
    if rail.0.is_finite() {
        shade.push(ShadedBand {
            name,
            from: rail.0,
            to: rail.1,
        });
    }
    (shade, rail)
}

fn series(
    points: &[RailPoint],
    case: &str,
    f: impl Fn(&RailPoint) -> Option<f64>,
) -> Vec<(f64, f64)> {
    points
        .iter()
        .filter(|p| p.case == case)
        .filter_map(|p| f(p).map(|y| (to_mph(p.speed), y)))
        .collect()
}

pub(super) fn compare_charts(
    points: &[RailPoint],
    names: &[String],
    shade: &[ShadedBand],
) -> Vec<Chart> {
    let chart = |title: &str, y: &str, log_y: bool, f: &dyn Fn(&RailPoint) -> Option<f64>| Chart {
        title: title.into(),
        x_label: "speed (mph)".into(),
        y_label: y.into(),
        log_y,
        series: names
            .iter()
            .map(|n| Series {
                // The report model is drawn as dots: with one collector `simple` lies on it.
                name: if n == "report" {
                    "report (dots)".into()
                } else {
                    n.clone()
                },
                points: series(points, n, f),
                markers: n == "report",
            })
            .collect(),
        bands: shade
            .iter()
            .map(|b| ShadedBand {
                name: b.name.clone(),
                from: b.from,
                to: b.to,
            })
            .collect(),
    };
    vec![
        chart(
            "Lower rail at midspan of the collector's span",
            "half peak-to-peak (in)",
            true,
            &|p| Some(to_inch(p.rail_midspan_osc)),
        ),
        chart(
            "Collector displacement (first collector)",
            "half peak-to-peak (in)",
            true,
            &|p| Some(to_inch(p.collector_osc)),
        ),
        chart(
            "Brush contact force σ (first collector, worse brush)",
            "standard deviation (N)",
            true,
            &|p| Some(p.worst_brush().std_n),
        ),
        chart(
            "Brush contact force σ (trailing collector, worse brush)",
            "standard deviation (N)",
            true,
            &|p| p.trailing_brush.map(|t| t[UPPER].std_n.max(t[LOWER].std_n)),
        ),
        chart(
            "Smallest brush contact force (either brush, either collector)",
            "minimum over the window (N)",
            false,
            &|p| {
                let mut m = p.brush[UPPER].min_n.min(p.brush[LOWER].min_n);
                if let Some(t) = &p.trailing_brush {
                    m = m.min(t[UPPER].min_n).min(t[LOWER].min_n);
                }
                Some(m)
            },
        ),
        chart(
            "Lower rail under the first collector: largest displacement",
            "largest |displacement| over the window (in)",
            false,
            &|p| Some(to_inch(p.rail_under_max)),
        ),
    ]
}

pub(super) fn mc_charts(
    points: &[MonteCarloPoint],
    names: &[String],
    shade: &[ShadedBand],
) -> Vec<Chart> {
    let chart = |title: &str, y: &str, log_y: bool, f: &dyn Fn(&MonteCarloPoint) -> [f64; 3]| {
        let mut series = Vec::new();
        for n in names {
            let of: Vec<&MonteCarloPoint> = points.iter().filter(|p| &p.case == n).collect();
            for (q, label) in [(0, "p10"), (1, "median"), (2, "p90")] {
                series.push(Series {
                    name: format!("{n} {label}"),
                    points: of.iter().map(|p| (to_mph(p.speed), f(p)[q])).collect(),
                    markers: q != 1,
                });
            }
        }
        Chart {
            title: title.into(),
            x_label: "speed (mph)".into(),
            y_label: y.into(),
            log_y,
            series,
            bands: shade
                .iter()
                .map(|b| ShadedBand {
                    name: b.name.clone(),
                    from: b.from,
                    to: b.to,
                })
                .collect(),
        }
    };
    vec![
        chart(
            "Brush contact force σ (worse brush): p10, median, p90 over the seeds",
            "standard deviation (N)",
            true,
            &|p| [p.std_n.p10, p.std_n.median, p.std_n.p90],
        ),
        chart(
            "Smallest brush contact force: p10, median, p90 over the seeds",
            "minimum over the window (N)",
            false,
            &|p| [p.min_n.p10, p.min_n.median, p.min_n.p90],
        ),
    ]
}
