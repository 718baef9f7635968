//! Offline studies of the window model: `compare-rails` (single span versus
//! spans ahead and continuous rail, one and two collectors, over a speed range) and a
//! Monte Carlo over random rail irregularity (N seeds per speed, bands of the
//! contact-force statistics). Parallel over cores with rayon; no I/O here except the
//! CSV writers, which take any `Write`.

use std::io::Write;
use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use super::rail_case::{RailCase, RailPoint, standard_cases};
use super::rail_lanes::{self, Profiles};
pub use crate::model::rail::IrregularitySpec;
use crate::model::rail::{LANES, RailError, RailProfile, VehicleHeave, WindowModel};
use crate::model::{
    EitherLost, IntegrationParameters, LOWER, ModelParams, Running, StepInputs, UPPER,
};
use crate::units::to_mph;

/// Run one case at one speed for `duration` s, statistics over the last `window` s.
pub fn run_point(
    params: &ModelParams,
    case: &RailCase,
    integration: IntegrationParameters,
    speed: f64,
    duration: f64,
    window: f64,
    profiles: [Option<Arc<RailProfile>>; 2],
) -> Result<RailPoint, RailError> {
    let m = WindowModel::new(params.clone(), case.window.clone(), integration, profiles)?;
    Ok(run_model(m, case, speed, duration, window))
}

/// As [`run_point`] from a model at its initial state (built once per case and cloned:
/// a long continuous window's eigenproblem costs more than a short run).
pub fn run_model(
    mut m: WindowModel,
    case: &RailCase,
    speed: f64,
    duration: f64,
    window: f64,
) -> RailPoint {
    let integration = m.integration();
    let steps = (duration / integration.dt).round() as u64;
    let from = steps.saturating_sub((window / integration.dt).round() as u64);
    let inputs = StepInputs::passive(speed);
    let (mut yc, mut mid) = (Running::default(), Running::default());
    let mut under_max = 0.0f64;
    let mut brush = [Running::default(); 2];
    let mut trailing = [Running::default(); 2];
    let (mut either, mut trailing_either) = (EitherLost::default(), EitherLost::default());
    for k in 0..steps {
        m.step(&inputs, VehicleHeave::default());
        if k < from {
            continue;
        }
        let o = m.outputs();
        yc.push(o.lead.collector_disp);
        mid.push(o.lead.rail_midspan[LOWER]);
        under_max = under_max.max(o.lead.rail_under[LOWER].abs());
        either.push(o.lead.brush_pressure);
        for i in 0..2 {
            brush[i].push(o.lead.brush_pressure[i]);
            if let Some(t) = &o.trailing {
                trailing[i].push(t.brush_pressure[i]);
            }
        }
        if let Some(t) = &o.trailing {
            trailing_either.push(t.brush_pressure);
        }
    }
    let two = case.window.second_collector.is_some();
    RailPoint {
        case: case.name.clone(),
        speed,
        collector_osc: yc.half_range(),
        rail_midspan_osc: mid.half_range(),
        rail_under_max: under_max,
        brush: [brush[0].contact_summary(), brush[1].contact_summary()],
        contact_lost_either_percent: either.percent(),
        trailing_brush: two.then(|| [trailing[0].contact_summary(), trailing[1].contact_summary()]),
        trailing_contact_lost_either_percent: two.then(|| trailing_either.percent()),
    }
}

/// Up to [`LANES`] runs of `case` ([`rail_lanes::run_points`]'s arguments): through the
/// lane kernel if `lanes`, else one [`run_point`] after another (an x86-64 without AVX2),
/// the same numbers either way.
#[allow(clippy::too_many_arguments)]
pub fn run_runs(
    lanes: bool,
    params: &ModelParams,
    case: &RailCase,
    integration: IntegrationParameters,
    speeds: &[f64],
    duration: f64,
    window: f64,
    profiles: &[Profiles],
) -> Result<Vec<RailPoint>, RailError> {
    if lanes {
        return rail_lanes::run_points(
            params,
            case,
            integration,
            speeds,
            duration,
            window,
            profiles,
        );
    }
    speeds
        .iter()
        .enumerate()
        .map(|(l, &v)| {
            let p = profiles[l.min(profiles.len() - 1)].clone();
            run_point(params, case, integration, v, duration, window, p)
        })
        .collect()
}

/// Every case at every speed, in parallel; points ordered by case, then speed.
pub fn compare(
    params: &ModelParams,
    integration: IntegrationParameters,
    cases: &[RailCase],
    speeds: &[f64],
    duration: f64,
    window: f64,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<RailPoint>, RailError> {
    for c in cases {
        c.window.validate(params)?;
    }
    // Up to LANES speeds of one case per job, through the lane model.
    let jobs: Vec<(usize, &[f64])> = (0..cases.len())
        .flat_map(|c| speeds.chunks(LANES).map(move |v| (c, v)))
        .collect();
    let runs = jobs
        .par_iter()
        .map(|&(c, v)| {
            let p = run_runs(
                rail_lanes::available(),
                params,
                &cases[c],
                integration,
                v,
                duration,
                window,
                &[[None, None]],
            );
            v.iter().for_each(|_| progress());
            p
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(runs.into_iter().flatten().collect())
}

/// CSV of a comparison: one row per case and speed.
pub fn write_compare_csv(w: &mut dyn Write, points: &[RailPoint]) -> std::io::Result<()> {
    writeln!(
        w,
        "case,speed_mph,collector_osc_m,rail_midspan_osc_m,rail_under_max_m,\
upper_mean_n,upper_std_n,upper_min_n,lower_mean_n,lower_std_n,lower_min_n,\
contact_lost_upper_percent,contact_lost_lower_percent,contact_lost_either_percent,\
trailing_lower_std_n,trailing_lower_min_n,trailing_contact_lost_upper_percent,\
trailing_contact_lost_lower_percent,trailing_contact_lost_either_percent"
    )?;
    for p in points {
        let (ts, tm, tl) = match (&p.trailing_brush, p.trailing_contact_lost_either_percent) {
            (Some(t), Some(either)) => (
                format!("{:.4}", t[LOWER].std_n),
                format!("{:.4}", t[LOWER].min_n.min(t[UPPER].min_n)),
                format!(
                    "{:.3},{:.3},{either:.3}",
                    t[UPPER].contact_lost_percent, t[LOWER].contact_lost_percent
                ),
            ),
            _ => (String::new(), String::new(), ",,".to_string()),
        };
        let b = &p.brush;
        writeln!(
            w,
            "{},{:.2},{:.6e},{:.6e},{:.6e},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.3},{:.3},{:.3},{ts},{tm},{tl}",
            p.case,
            to_mph(p.speed),
            p.collector_osc,
            p.rail_midspan_osc,
            p.rail_under_max,
            b[UPPER].mean_n,
            b[UPPER].std_n,
            b[UPPER].min_n,
            b[LOWER].mean_n,
            b[LOWER].std_n,
            b[LOWER].min_n,
            b[UPPER].contact_lost_percent,
            b[LOWER].contact_lost_percent,
            p.contact_lost_either_percent,
        )?;
    }
    Ok(())
}

/// Side-by-side summary: per case, the largest rail and collector amplitudes over all
/// speeds and inside `band` (m/s, e.g. the rail resonant band), the worst brush σ of the
/// first collector and, with two collectors, of the trailing one.
pub fn compare_summary(points: &[RailPoint], band: (f64, f64)) -> String {
    let mut names: Vec<&str> = Vec::new();
    for p in points {
        if !names.contains(&p.case.as_str()) {
            names.push(&p.case);
        }
    }
    let mut out = format!(
        "{:<15} {:>22} {:>20} {:>22} {:>17} {:>17}\n",
        "case",
        "peak rail midspan osc",
        "rail osc in band",
        "peak collector osc",
        "max brush σ",
        "trailing σ"
    );
    let in_band = |p: &&RailPoint| p.speed >= band.0 && p.speed <= band.1;
    let reference = points
        .iter()
        .filter(|p| p.case == "report")
        .filter(in_band)
        .map(|p| p.rail_midspan_osc)
        .fold(0.0, f64::max);
    let peak = |f: &dyn Fn(&RailPoint) -> f64, pts: &[&RailPoint]| {
        pts.iter()
            .map(|p| (f(p), p.speed))
            .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
    };
    for name in names {
        let of: Vec<&RailPoint> = points.iter().filter(|p| p.case == name).collect();
        let rail = peak(&|p| p.rail_midspan_osc, &of);
        let banded: Vec<&RailPoint> = of.iter().copied().filter(in_band).collect();
        let rb = if banded.is_empty() {
            "no speed in band".to_string()
        } else {
            let rb = peak(&|p| p.rail_midspan_osc, &banded);
            let ratio = if reference > 0.0 {
                format!("×{:.2}", rb.0 / reference)
            } else {
                String::new()
            };
            format!("{:.4} in {ratio:>6}", rb_in(rb.0))
        };
        let col = peak(&|p| p.collector_osc, &of);
        let sigma = peak(&|p| p.worst_brush().std_n, &of);
        let trailing = peak(
            &|p| {
                p.trailing_brush
                    .map_or(0.0, |t| t[UPPER].std_n.max(t[LOWER].std_n))
            },
            &of,
        );
        let trailing = if of.iter().any(|p| p.trailing_brush.is_some()) {
            format!("{:.2} N @{:>5.1}", trailing.0, to_mph(trailing.1))
        } else {
            "–".to_string()
        };
        out += &format!(
            "{:<15} {:>9.4} in @{:>5.1} mph {:>20} {:>9.4} in @{:>5.1} mph {:>7.2} N @{:>5.1} {:>17}\n",
            name,
            rb_in(rail.0),
            to_mph(rail.1),
            rb,
            rb_in(col.0),
            to_mph(col.1),
            sigma.0,
            to_mph(sigma.1),
            trailing,
        );
    }
    out
}

fn rb_in(m: f64) -> f64 {
    crate::units::to_inch(m)
}

/// Quantiles of one statistic over the seeds at one speed.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Bands {
    /// Smallest.
    pub min: f64,
    /// 10th percentile.
    pub p10: f64,
    /// Median.
    pub median: f64,
    /// 90th percentile.
    pub p90: f64,
    /// Largest.
    pub max: f64,
}

impl Bands {
    /// Bands of `xs` (linear interpolation between order statistics).
    pub fn of(xs: &mut [f64]) -> Bands {
        xs.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let t = p * (xs.len() - 1) as f64;
            let i = t.floor() as usize;
            let j = (i + 1).min(xs.len() - 1);
            xs[i] + (xs[j] - xs[i]) * (t - i as f64)
        };
        Bands {
            min: xs[0],
            p10: q(0.1),
            median: q(0.5),
            p90: q(0.9),
            max: xs[xs.len() - 1],
        }
    }
}

/// Monte Carlo result at one speed for one case.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MonteCarloPoint {
    /// Case name.
    pub case: String,
    /// Speed, m/s.
    pub speed: f64,
    /// Seeds run.
    pub seeds: usize,
    /// σ of the worse brush's pressure, N.
    pub std_n: Bands,
    /// Smallest pressure of either brush, N.
    pub min_n: Bands,
    /// Contact lost at the upper brush, % of the window's steps.
    pub contact_lost_upper_percent: Bands,
    /// Contact lost at the lower brush, % of the window's steps.
    pub contact_lost_lower_percent: Bands,
    /// Contact lost at either brush (one or both), % of the window's steps.
    pub contact_lost_either_percent: Bands,
}

/// One Monte Carlo run (a case, a speed, a seed): the statistics its bands are taken over.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct MonteCarloSample {
    /// Case name.
    pub case: String,
    /// Speed, m/s.
    pub speed: f64,
    /// The irregularity's seed.
    pub seed: u64,
    /// σ of the worse brush's pressure, N.
    pub std_n: f64,
    /// Smallest pressure of either brush, N.
    pub min_n: f64,
    /// Contact lost at the upper brush, % of the window's steps.
    pub contact_lost_upper_percent: f64,
    /// Contact lost at the lower brush, % of the window's steps.
    pub contact_lost_lower_percent: f64,
    /// Contact lost at either brush (one or both), % of the window's steps.
    pub contact_lost_either_percent: f64,
}

impl MonteCarloSample {
    fn of(p: &RailPoint, seed: u64) -> MonteCarloSample {
        MonteCarloSample {
            case: p.case.clone(),
            speed: p.speed,
            seed,
            std_n: p.worst_brush().std_n,
            min_n: p.brush[UPPER].min_n.min(p.brush[LOWER].min_n),
            contact_lost_upper_percent: p.brush[UPPER].contact_lost_percent,
            contact_lost_lower_percent: p.brush[LOWER].contact_lost_percent,
            contact_lost_either_percent: p.contact_lost_either_percent,
        }
    }
}

/// `seeds` random irregularities per speed and case, in parallel.
#[allow(clippy::too_many_arguments)]
pub fn monte_carlo(
    params: &ModelParams,
    integration: IntegrationParameters,
    cases: &[RailCase],
    spec: &IrregularitySpec,
    speeds: &[f64],
    seeds: usize,
    base_seed: u64,
    duration: f64,
    window: f64,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<MonteCarloPoint>, RailError> {
    let runs = monte_carlo_samples(
        params,
        integration,
        cases,
        spec,
        speeds,
        seeds,
        base_seed,
        duration,
        window,
        progress,
    )?;
    Ok(runs.chunks(seeds).map(bands_of).collect())
}

/// The runs of [`monte_carlo`], one per case, speed and seed (seed `base_seed + k`,
/// k < `seeds`), ordered by case, speed, then seed. Each run's numbers do not depend on
/// which other runs share its lanes (the lane model equals the scalar run bit for bit),
/// so runs over parts of the speeds or seeds, joined by [`monte_carlo_bands`], give
/// [`monte_carlo`]'s points exactly.
#[allow(clippy::too_many_arguments)]
pub fn monte_carlo_samples(
    params: &ModelParams,
    integration: IntegrationParameters,
    cases: &[RailCase],
    spec: &IrregularitySpec,
    speeds: &[f64],
    seeds: usize,
    base_seed: u64,
    duration: f64,
    window: f64,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<MonteCarloSample>, RailError> {
    for c in cases {
        c.window.validate(params)?;
    }
    if !(1..=10_000).contains(&seeds) {
        return Err(RailError::Irregularity(format!(
            "{seeds} Monte Carlo seeds: 1..=10000"
        )));
    }
    // Up to LANES seeds × speeds of one case per job, through the lane model.
    let per_case: Vec<(usize, usize)> = (0..speeds.len())
        .flat_map(|v| (0..seeds).map(move |s| (v, s)))
        .collect();
    // Jobs case-minor: rayon splits the list in halves, and a case-major list gives one
    // thread the light (simply supported) cases and the other the heavy (continuous) ones;
    // interleaved, each half holds a like share. The results are put back in case, speed,
    // seed order below; each job's lanes are the same either way.
    let chunks: Vec<&[(usize, usize)]> = per_case.chunks(LANES).collect();
    let jobs: Vec<(usize, usize)> = (0..chunks.len())
        .flat_map(|j| (0..cases.len()).map(move |c| (c, j)))
        .collect();
    let mut runs = jobs
        .par_iter()
        .map(|&(c, j)| {
            let chunk = chunks[j];
            let spacing = cases[c].window.second_collector.unwrap_or(0.0);
            let lane_speeds: Vec<f64> = chunk.iter().map(|&(v, _)| speeds[v]).collect();
            let seed = |s: usize| base_seed.wrapping_add(s as u64);
            let profiles = chunk
                .iter()
                .map(|&(v, s)| {
                    let length = speeds[v].abs() * duration + spacing + 2.0 * params.span;
                    // The same seed at every speed and case: the bands compare like with like.
                    spec.profiles(params.span, length, seed(s))
                })
                .collect::<Result<Vec<_>, _>>()?;
            let p = run_runs(
                rail_lanes::available(),
                params,
                &cases[c],
                integration,
                &lane_speeds,
                duration,
                window,
                &profiles,
            );
            chunk.iter().for_each(|_| progress());
            p.map(|points| {
                points
                    .iter()
                    .zip(chunk)
                    .map(|(p, &(_, s))| MonteCarloSample::of(p, seed(s)))
                    .collect::<Vec<_>>()
            })
            .map(|samples| ((c, j), samples))
        })
        .collect::<Result<Vec<_>, _>>()?;
    runs.sort_by_key(|&(key, _)| key);
    Ok(runs.into_iter().flat_map(|(_, samples)| samples).collect())
}

/// Join runs into [`monte_carlo`]'s points: one per run of consecutive samples of the
/// same case and speed (order the samples by case, then speed; seeds in any order, the
/// bands are order statistics).
pub fn monte_carlo_bands(samples: &[MonteCarloSample]) -> Vec<MonteCarloPoint> {
    samples
        .chunk_by(|a, b| a.case == b.case && a.speed.to_bits() == b.speed.to_bits())
        .map(bands_of)
        .collect()
}

/// The bands of one case and speed's runs.
fn bands_of(runs: &[MonteCarloSample]) -> MonteCarloPoint {
    let pick = |f: fn(&MonteCarloSample) -> f64| runs.iter().map(f).collect::<Vec<f64>>();
    MonteCarloPoint {
        case: runs[0].case.clone(),
        speed: runs[0].speed,
        seeds: runs.len(),
        std_n: Bands::of(&mut pick(|r| r.std_n)),
        min_n: Bands::of(&mut pick(|r| r.min_n)),
        contact_lost_upper_percent: Bands::of(&mut pick(|r| r.contact_lost_upper_percent)),
        contact_lost_lower_percent: Bands::of(&mut pick(|r| r.contact_lost_lower_percent)),
        contact_lost_either_percent: Bands::of(&mut pick(|r| r.contact_lost_either_percent)),
    }
}

/// CSV of a Monte Carlo: one row per case and speed, the bands of each statistic.
pub fn write_monte_carlo_csv(w: &mut dyn Write, points: &[MonteCarloPoint]) -> std::io::Result<()> {
    let cols = |name: &str| {
        ["min", "p10", "median", "p90", "max"]
            .map(|q| format!("{name}_{q}"))
            .join(",")
    };
    writeln!(
        w,
        "case,speed_mph,seeds,{},{},{},{},{}",
        cols("std_n"),
        cols("min_n"),
        cols("contact_lost_upper_percent"),
        cols("contact_lost_lower_percent"),
        cols("contact_lost_either_percent")
    )?;
    for p in points {
        let b = |b: &Bands| {
            format!(
                "{:.4},{:.4},{:.4},{:.4},{:.4}",
                b.min, b.p10, b.median, b.p90, b.max
            )
        };
        writeln!(
            w,
            "{},{:.2},{},{},{},{},{},{}",
            p.case,
            to_mph(p.speed),
            p.seeds,
            b(&p.std_n),
            b(&p.min_n),
            b(&p.contact_lost_upper_percent),
            b(&p.contact_lost_lower_percent),
            b(&p.contact_lost_either_percent)
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_are_order_statistics() {
        let mut xs = [5.0, 1.0, 4.0, 2.0, 3.0];
        let b = Bands::of(&mut xs);
        assert_eq!((b.min, b.median, b.max), (1.0, 3.0, 5.0));
        assert!((b.p10 - 1.4).abs() < 1e-12 && (b.p90 - 4.6).abs() < 1e-12);
    }
}
