//! `report.html`: self-contained (inline SVG, no external resources): the outcome as a
//! banner, the verdict table, the run's facts with its fault timeline, and plots versus
//! plant time with every fault interval and live mark shaded.

use std::fmt::Write as _;

use super::Scenario;
use super::criteria::{Brush, Quantity, fmt_num};
use super::fault_span::FaultSpan;
use super::judge::{TickSample, Verdict};
use super::output::xml_escape;
use super::run::ScenarioRunInfo;
use crate::report::plot::{Chart, Series, ShadedBand, Style};

/// Min and max per bucket, so peaks survive decimation to about `buckets` × 2 points.
fn envelope(
    samples: &[TickSample],
    buckets: usize,
    f: impl Fn(&TickSample) -> f64,
) -> Vec<(f64, f64)> {
    let n = samples.len();
    if n <= 2 * buckets {
        return samples.iter().map(|s| (s.time_s, f(s))).collect();
    }
    let per = n.div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets + 2);
    for chunk in samples.chunks(per) {
        let (mut lo, mut hi) = (&chunk[0], &chunk[0]);
        for s in chunk {
            if f(s) < f(lo) {
                lo = s;
            }
            if f(s) > f(hi) {
                hi = s;
            }
        }
        let (a, b) = if lo.tick <= hi.tick {
            (lo, hi)
        } else {
            (hi, lo)
        };
        out.push((a.time_s, f(a)));
        out.push((b.time_s, f(b)));
    }
    out
}

fn line(name: &str, points: Vec<(f64, f64)>) -> Series {
    Series {
        name: name.to_string(),
        points,
        markers: false,
    }
}

/// One series per criterion: its limit over its window, and for a ± limit the mirror
/// line as a second piece of the same series (one colour, one legend row).
fn limit_lines(
    sc: &Scenario,
    end: f64,
    pick: impl Fn(Quantity) -> Option<f64>,
    scale: f64,
) -> Vec<Series> {
    let mut out = Vec::new();
    for c in &sc.criteria {
        let Some(sign) = pick(c.quantity) else {
            continue;
        };
        let (a, b) = (c.from.unwrap_or(0.0), c.to.unwrap_or(end));
        let y = c.limit / scale;
        let mut pts = vec![(a, y), (b, y)];
        let mut label = format!("limit: {} {}", c.name, c.describe_limit());
        if sign < 0.0 {
            pts.extend([(f64::NAN, f64::NAN), (a, -y), (b, -y)]);
            label += " (±)";
        }
        out.push(line(&label, pts));
    }
    out
}

const BUCKETS: usize = 1500;

/// A chart of the report with its limit series (by index) drawn dashed.
struct Plot {
    chart: Chart,
    limits_from: usize,
}

/// The self-contained HTML report (outcome banner, verdict table, run facts and fault
/// timeline, plots with the faults shaded; no external resources).
pub fn report_html(
    sc: &Scenario,
    verdict: &Verdict,
    info: &ScenarioRunInfo,
    samples: &[TickSample],
) -> String {
    let end = samples.last().map(|s| s.time_s).unwrap_or(sc.duration);
    let faults = if info.faults.is_empty() {
        FaultSpan::of_scenario(sc)
    } else {
        info.faults.clone()
    };
    let bands: Vec<(String, f64, f64)> = faults
        .iter()
        .map(|f| (f.kind().to_string(), f.from_s, f.to_s.unwrap_or(end)))
        .collect();
    let mut plots = Vec::new();
    let mut chart = |title: &str, y: &str, series: Vec<Series>, limits: Vec<Series>| {
        let limits_from = series.len();
        let mut all = series;
        all.extend(limits);
        plots.push(Plot {
            chart: Chart {
                title: title.into(),
                x_label: "plant time (s)".into(),
                y_label: y.into(),
                log_y: false,
                series: all,
                bands: bands
                    .iter()
                    .map(|(name, from, to)| ShadedBand {
                        name: name.clone(),
                        from: *from,
                        to: *to,
                    })
                    .collect(),
            },
            limits_from,
        });
    };
    chart(
        "Speed",
        "speed (mph)",
        vec![line(
            "speed",
            envelope(samples, BUCKETS, |s| s.speed_m_per_s / crate::units::MPH),
        )],
        vec![],
    );
    chart(
        "Collector displacement",
        "displacement (mm)",
        vec![line(
            "collector displacement",
            envelope(samples, BUCKETS, |s| s.collector_disp_m * 1e3),
        )],
        limit_lines(
            sc,
            end,
            |q| match q {
                Quantity::CollectorDisplacementMax | Quantity::OscillationAmplitude => Some(-1.0),
                _ => None,
            },
            1e-3,
        ),
    );
    chart(
        "Brush contact forces",
        "force (N)",
        vec![
            line(
                "upper brush",
                envelope(samples, BUCKETS, |s| s.brush_upper_n),
            ),
            line(
                "lower brush",
                envelope(samples, BUCKETS, |s| s.brush_lower_n),
            ),
        ],
        limit_lines(
            sc,
            end,
            |q| match q {
                Quantity::BrushForceMax
                | Quantity::BrushForceMin
                | Quantity::BrushForceMean
                | Quantity::BrushForceMeanMinus3Sigma => Some(1.0),
                _ => None,
            },
            1.0,
        ),
    );
    chart(
        "Damper force: commanded vs applied",
        "force (N)",
        vec![
            line(
                "commanded",
                envelope(samples, BUCKETS, |s| s.commanded_force_n),
            ),
            line(
                "applied (actuator)",
                envelope(samples, BUCKETS, |s| s.applied_force_n),
            ),
        ],
        vec![],
    );
    chart(
        "Contact loss and stale commands (1 = yes, 0 = no)",
        "flag",
        vec![line(
            "contact lost (either brush)",
            envelope(samples, BUCKETS, |s| {
                s.contact_lost(Brush::Either) as u8 as f64
            }),
        )],
        // Dashed, so it shows where both flags are 1.
        vec![line(
            "command stale (passive)",
            envelope(samples, BUCKETS, |s| s.command_stale as u8 as f64),
        )],
    );
    if !info.lockstep {
        chart(
            "Loop timing",
            "µs",
            vec![
                line(
                    "wake-up latency",
                    envelope(samples, BUCKETS, |s| s.latency_ns as f64 / 1e3),
                ),
                line(
                    "compute",
                    envelope(samples, BUCKETS, |s| s.compute_ns as f64 / 1e3),
                ),
            ],
            vec![],
        );
    }

    let e = xml_escape;
    let mut h = String::new();
    let outcome = &verdict.outcome;
    let (label, class) = (outcome.label(), outcome.key());
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{} — {label}</title>\n<style>\
body{{font-family:sans-serif;margin:2em;max-width:1000px}}table{{border-collapse:collapse}}\
td,th{{border:1px solid #ccc;padding:4px 8px;text-align:left}}td.n{{text-align:right;font-family:monospace}}\
.pass{{color:#1b7f1b;font-weight:bold}}.fail{{color:#c62828;font-weight:bold}}svg{{max-width:100%;height:auto}}\
.note{{background:#fff3cd;padding:6px 10px;border-left:4px solid #e0a800}}\
.banner{{padding:10px 14px;margin:1em 0;font-size:1.1em;border-left:8px solid}}\
.banner.pass{{background:#e8f5e9;border-color:#1b7f1b}}.banner.fail{{background:#ffebee;border-color:#c62828}}\
.banner.inconclusive,.banner.lockstep_miss{{background:#fff3cd;border-color:#e0a800;color:#5d4300}}\
.banner.aborted{{background:#eceff1;border-color:#455a64;color:#263238}}\
td.timing{{font-size:0.9em;color:#5d4300}}.o-pass{{color:#1b7f1b}}.o-fail{{color:#c62828}}\
.o-inconclusive,.o-lockstep_miss{{color:#b26a00}}.o-aborted{{color:#455a64}}</style></head><body>\n",
        e(&sc.name),
    );
    let _ = writeln!(
        h,
        "<h1>{} <span class=\"o-{class}\">{label}</span></h1>\n<p>{}</p>",
        e(&sc.name),
        e(&sc.description)
    );
    let reason = outcome.reason();
    let _ = writeln!(
        h,
        "<div class=\"banner {class}\" id=\"outcome\"><b>{label}</b>{}</div>",
        if reason.is_empty() {
            String::new()
        } else {
            format!(": {}", e(&reason))
        }
    );
    for n in &verdict.notes {
        let _ = writeln!(h, "<p class=\"note\">{}</p>", e(n));
    }
    let _ = writeln!(
        h,
        "<h2>Verdict</h2>\n<table><tr><th>criterion</th><th>window</th><th>measured</th><th>limit</th><th>result</th><th>note</th></tr>"
    );
    for r in &verdict.rows {
        let note = [r.note.as_deref(), r.timing_note.as_deref()]
            .into_iter()
            .flatten()
            .collect::<Vec<_>>()
            .join("; ");
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"{}\">{}</td><td class=\"{}\">{}</td></tr>",
            e(&r.criterion.name),
            e(&r.criterion.describe_window()),
            e(&r.measured_text),
            e(&r.limit_text),
            if r.passed { "pass" } else { "fail" },
            if r.passed { "pass" } else { "FAIL" },
            if r.timing_note.is_some() {
                "timing"
            } else {
                ""
            },
            e(&note)
        );
    }
    h.push_str("</table>\n<h2>Run</h2>\n<table>\n");
    let timing_row = match (&verdict.timing, info.lockstep) {
        (_, true) => format!(
            "simulated clock (lock-step): no wall-clock latency or compute time; {} lock-step misses",
            info.lockstep_misses
        ),
        (Some(t), false) => format!(
            "{}; latency p50 {} µs, p99 {} µs, max {} µs; compute p50 {} µs, p99 {} µs, max {} µs",
            t.describe(),
            us(t.latency_p50_us),
            us(t.latency_p99_us),
            us(t.latency_max_us),
            us(t.compute_p50_us),
            us(t.compute_p99_us),
            us(t.compute_max_us)
        ),
        (None, false) => info.timing.clone(),
    };
    let mut rows: Vec<(String, String)> = vec![
        (
            "outcome".into(),
            if reason.is_empty() {
                label.to_string()
            } else {
                format!("{label}: {reason}")
            },
        ),
        ("scenario file".into(), sc.source.display().to_string()),
        ("plant config".into(), sc.config_path.display().to_string()),
        ("overrides".into(), sc.overrides.join("; ")),
        ("interface".into(), info.interface.clone()),
        ("controller".into(), info.controller.clone()),
        (
            "mode".into(),
            if info.lockstep {
                "lock-step (simulated clock)".into()
            } else {
                "real time".to_string()
            },
        ),
        ("rate".into(), format!("{} Hz", fmt_num(info.rate_hz))),
        ("ticks".into(), info.ticks.to_string()),
        (
            "plant time / wall time".into(),
            format!(
                "{:.2} s / {:.2} s (real-time factor {:.2})",
                info.sim_seconds, info.wall_seconds, info.realtime_factor
            ),
        ),
        ("timing".into(), timing_row),
        (
            "commands".into(),
            format!(
                "{} received, {} rejected, {} watchdog fallbacks, {} actuator saturations",
                info.counters.commands_received,
                info.counters.rejected_commands(),
                info.counters.watchdog_fallbacks,
                info.counters.actuator_saturations
            ),
        ),
        (
            "passive (stale) share".into(),
            format!("{:.2} %", verdict.stale_percent),
        ),
    ];
    if faults.is_empty() {
        rows.push(("faults".into(), "none".into()));
    }
    for f in &faults {
        let src = match (f.mark, f.live) {
            (true, _) => "live mark",
            (false, true) => "live",
            (false, false) => "timeline",
        };
        rows.push((
            format!("fault {}", f.window()),
            format!("{} ({src})", f.text),
        ));
    }
    for (k, v) in rows {
        let class = if k.starts_with("fault ") {
            " class=\"fault\""
        } else {
            ""
        };
        let _ = writeln!(h, "<tr{class}><th>{}</th><td>{}</td></tr>", e(&k), e(&v));
    }
    h.push_str("</table>\n<h2>Plots</h2>\n");
    if !faults.is_empty() {
        h.push_str("<p>Shaded: the interval of every fault (and a line at every live mark), named at its top edge.</p>\n");
    }
    let style = |p: &Plot| Style {
        dashed: (p.limits_from..p.chart.series.len()).collect(),
        band_legend: Some("fault active (shaded)".into()),
        band_labels: true,
    };
    for p in &plots {
        h.push_str("<div>");
        h.push_str(&p.chart.to_svg_styled(&style(p)));
        h.push_str("</div>\n");
    }
    if info.lockstep {
        h.push_str("<p>Loop timing: simulated clock (lock-step), so no wall-clock latency or compute time to plot.</p>\n");
    }
    h.push_str("<p>Per-tick data: <code>ticks.csv</code>; machine-readable verdict: <code>summary.json</code>, <code>junit.xml</code>.");
    if info.recording.is_some() {
        h.push_str(" Recording (replay with <code>collector-hil replay FOLDER</code>): <code>bus.log</code> (candump), <code>frames.csv</code>, <code>ticks.mf4</code> (ASAM MDF 4), <code>manifest.json</code>, copies of the config and scenario.");
    }
    h.push_str("</p>\n</body></html>\n");
    h
}

fn us(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.1}")).unwrap_or_else(|| "—".into())
}
