//! The side-by-side comparison of a replay with its recording: statistics, plots.

use std::path::Path;

use super::{ReplayResult, RunStats, TracePoint};

/// Write the side-by-side comparison of two runs into `out`: `replay.md`
/// (statistics table), `replay.json`, and SVG plots of collector displacement,
/// brush pressures and applied force versus time.
pub fn write_comparison(
    out: &Path,
    title: &str,
    names: [&str; 2],
    runs: [&[TracePoint]; 2],
    result: &ReplayResult,
) -> std::io::Result<Vec<String>> {
    let stats = [RunStats::of(runs[0]), RunStats::of(runs[1])];
    let mut written = Vec::new();
    let every = (runs[0].len().max(runs[1].len()) / 4000).max(1);
    let plot = |file: &str,
                y_label: &str,
                value: &dyn Fn(&TracePoint) -> f64|
     -> std::io::Result<String> {
        let series = names
            .iter()
            .zip(runs)
            .map(|(name, t)| crate::report::plot::Series {
                name: name.to_string(),
                points: t
                    .iter()
                    .step_by(every)
                    .map(|p| (p.time_s, value(p)))
                    .collect(),
                markers: false,
            })
            .collect();
        let chart = crate::report::plot::Chart {
            title: format!("{title}: {y_label}"),
            x_label: "plant time (s)".into(),
            y_label: y_label.into(),
            log_y: false,
            series,
            bands: vec![],
        };
        crate::report::output::write_atomically(&out.join(file), |w| {
            w.write_all(chart.to_svg().as_bytes())
        })?;
        Ok(file.to_string())
    };
    written.push(plot(
        "collector_disp.svg",
        "collector displacement (mm)",
        &|p| p.collector_disp_m * 1e3,
    )?);
    written.push(plot("brush_upper.svg", "upper brush pressure (N)", &|p| {
        p.brush_n[0]
    })?);
    written.push(plot("brush_lower.svg", "lower brush pressure (N)", &|p| {
        p.brush_n[1]
    })?);
    written.push(plot(
        "applied_force.svg",
        "applied damper force (N)",
        &|p| p.applied_force_n,
    )?);
    let verdict = match result.describe_difference() {
        None => format!("**identical**: {}", result.compared()),
        Some(d) => format!(
            "**differs** from the recording, first at {d} ({} of {} ticks differ in their frames, {} of {} rows of ticks.csv in their outputs)",
            result.ticks_differing, result.ticks, result.rows_differing, result.rows_compared
        ),
    };
    let mut md = format!("# {title}\n\n{verdict}\n\n");
    for w in &result.warnings {
        md.push_str(&format!("- warning: {w}\n"));
    }
    let row = |label: &str, f: &dyn Fn(&RunStats) -> String| {
        format!("| {label} | {} | {} |\n", f(&stats[0]), f(&stats[1]))
    };
    md.push_str(&format!(
        "\n| statistic | {} | {} |\n|---|---|---|\n",
        names[0], names[1]
    ));
    md.push_str(&row("ticks", &|s| s.ticks.to_string()));
    md.push_str(&row("largest collector displacement (mm)", &|s| {
        format!("{:.3}", s.max_abs_collector_disp_m * 1e3)
    }));
    md.push_str(&row(
        "collector oscillation, half peak-to-peak (mm)",
        &|s| format!("{:.3}", s.collector_osc_m * 1e3),
    ));
    for (i, b) in ["upper", "lower"].iter().enumerate() {
        md.push_str(&row(&format!("{b} brush mean / σ (N)"), &|s| {
            format!("{:.2} / {:.2}", s.contact[i].mean_n, s.contact[i].std_n)
        }));
        md.push_str(&row(&format!("{b} brush min / max (N)"), &|s| {
            format!("{:.2} / {:.2}", s.contact[i].min_n, s.contact[i].max_n)
        }));
        md.push_str(&row(&format!("{b} brush mean − 3σ (N)"), &|s| {
            format!("{:.2}", s.contact[i].mean_minus_3sigma_n)
        }));
        md.push_str(&row(
            &format!("{b} brush contact lost (% of ticks)"),
            &|s| format!("{:.3}", s.contact[i].contact_lost_percent),
        ));
    }
    md.push_str(&row("either brush contact lost (% of ticks)", &|s| {
        format!("{:.3}", s.contact_lost_either_percent)
    }));
    md.push_str(&row("largest applied damper force (N)", &|s| {
        format!("{:.1}", s.max_abs_applied_force_n)
    }));
    md.push('\n');
    for f in &written {
        md.push_str(&format!("![{f}]({f})\n"));
    }
    crate::report::output::write_atomically(&out.join("replay.md"), |w| {
        w.write_all(md.as_bytes())
    })?;
    written.push("replay.md".into());
    let json = serde_json::json!({
        "identical": result.identical(),
        "ticks": result.ticks,
        "frames_compared": result.frames_compared,
        "ticks_differing": result.ticks_differing,
        "first_difference": result.first_difference,
        "rows_compared": result.rows_compared,
        "rows_differing": result.rows_differing,
        "first_row_difference": result.first_row_difference,
        "warnings": result.warnings,
        "runs": { names[0]: stats[0], names[1]: stats[1] },
    });
    crate::report::output::write_atomically(&out.join("replay.json"), |w| {
        w.write_all(
            serde_json::to_string_pretty(&json)
                .unwrap_or_default()
                .as_bytes(),
        )
    })?;
    written.push("replay.json".into());
    Ok(written)
}
