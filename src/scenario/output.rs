//! A run's folder: `report.html` (self-contained, inline SVG), `junit.xml` (one
//! testcase per criterion), `summary.json`, and `ticks.csv` (the per-tick samples the
//! verdict was computed from; `replay DIR --scenario` re-judges from it).
//! Every file is written through a temporary and renamed.

use std::fmt::Write as _;
use std::path::Path;

use super::Scenario;
use super::judge::{TickSample, Verdict, write_ticks_csv};
use super::outcome::{Inconclusive, Outcome};
use super::run::ScenarioRunInfo;
use crate::report::output::write_atomically;

pub use super::report::report_html;

/// Escape text for XML/HTML attribute and element content.
pub fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            // XML 1.0 forbids most control characters even escaped.
            c if (c as u32) < 0x20 && !matches!(c, '\n' | '\t' | '\r') => o.push(' '),
            c => o.push(c),
        }
    }
    o
}

/// JUnit XML: one `<testsuite>` per scenario, one `<testcase>` per criterion: `<failure>`
/// when it failed on a faithful run; every case `<skipped>` when the verdict is
/// INCONCLUSIVE (the run could not judge), `<error>` when ABORTED or a LOCK-STEP MISS.
pub fn junit_xml(verdict: &Verdict, wall_seconds: f64) -> String {
    let n = verdict.rows.len();
    let outcome = &verdict.outcome;
    let (failures, errors, skipped) = match outcome {
        Outcome::Pass | Outcome::Fail { .. } => {
            (verdict.rows.iter().filter(|r| !r.passed).count(), 0, 0)
        }
        Outcome::Inconclusive(_) => (0, 0, n),
        Outcome::Aborted { .. } | Outcome::LockstepMiss { .. } => (0, n, 0),
    };
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        s,
        "<testsuites name=\"collector-hil\" tests=\"{n}\" failures=\"{failures}\" errors=\"{errors}\" skipped=\"{skipped}\" time=\"{wall_seconds:.3}\">",
    );
    let _ = writeln!(
        s,
        "  <testsuite name=\"{}\" tests=\"{n}\" failures=\"{failures}\" errors=\"{errors}\" skipped=\"{skipped}\" time=\"{wall_seconds:.3}\">",
        xml_escape(&verdict.scenario),
    );
    let _ = writeln!(
        s,
        "    <properties><property name=\"outcome\" value=\"{}\"/></properties>",
        outcome.key()
    );
    let mut out_text: Vec<String> = Vec::new();
    if !matches!(outcome, Outcome::Pass) {
        out_text.push(format!("{}: {}", outcome.label(), outcome.reason()));
    }
    out_text.extend(verdict.notes.iter().cloned());
    if !out_text.is_empty() {
        let _ = writeln!(
            s,
            "    <system-out>{}</system-out>",
            xml_escape(&out_text.join("\n"))
        );
    }
    let headline = format!("{}: {}", outcome.label(), outcome.reason());
    for r in &verdict.rows {
        let _ = write!(
            s,
            "    <testcase classname=\"collector-hil.{}\" name=\"{}\" time=\"0\">",
            xml_escape(&verdict.scenario),
            xml_escape(&r.criterion.name)
        );
        let notes = [r.note.as_deref(), r.timing_note.as_deref()]
            .into_iter()
            .flatten()
            .map(|n| format!(" ({n})"))
            .collect::<String>();
        let row = format!(
            "{}: measured {}, limit {}: {}{notes}",
            r.criterion.name,
            r.measured_text,
            r.limit_text,
            if r.passed { "pass" } else { "FAIL" },
        );
        let body = format!("{row}\n{}", verdict.notes.join("\n"));
        let element = match outcome {
            Outcome::Pass | Outcome::Fail { .. } if r.passed => None,
            Outcome::Pass | Outcome::Fail { .. } => Some(format!(
                "<failure message=\"{}\" type=\"criterion\">{}</failure>",
                xml_escape(&row.replacen(": FAIL", "", 1)),
                xml_escape(&body)
            )),
            Outcome::Inconclusive(why) => Some(format!(
                "<skipped message=\"{}\" type=\"{}\">{}</skipped>",
                xml_escape(&format!("{headline} — {row}")),
                match why {
                    Inconclusive::NotRealTime { .. } => "inconclusive_not_real_time",
                    Inconclusive::EvidenceIncomplete { .. } => "inconclusive_evidence_incomplete",
                    Inconclusive::NoSpeedInput { .. } => "inconclusive_no_speed_input",
                },
                xml_escape(&body)
            )),
            Outcome::Aborted { .. } | Outcome::LockstepMiss { .. } => Some(format!(
                "<error message=\"{}\" type=\"{}\">{}</error>",
                xml_escape(&format!("{headline} — {row}")),
                outcome.key(),
                xml_escape(&body)
            )),
        };
        match element {
            None => s.push_str("</testcase>\n"),
            Some(el) => {
                let _ = writeln!(s, "\n      {el}\n    </testcase>");
            }
        }
    }
    s.push_str("  </testsuite>\n</testsuites>\n");
    s
}

/// `summary.json`: scenario, outcome (machine-readable, with its reason), the run's timing
/// figures as numbers, the verdict (every row), run facts.
pub fn summary_json(sc: &Scenario, verdict: &Verdict, info: &ScenarioRunInfo) -> serde_json::Value {
    serde_json::json!({
        "scenario": sc.name,
        "source": sc.source.display().to_string(),
        "description": sc.description,
        "config": sc.config_path.display().to_string(),
        "overrides": sc.overrides,
        "duration_s": sc.duration,
        "outcome": verdict.outcome.key(),
        "outcome_reason": verdict.outcome.reason(),
        "passed": verdict.passed(),
        "criteria_passed": verdict.criteria_passed(),
        "failed": verdict.failed(),
        "timing": verdict.timing,
        "realtime_tolerance_percent": 100.0 * verdict.realtime_tolerance,
        "faults": info.faults,
        "verdict": verdict,
        "run": info,
    })
}

/// Write the run's folder `dir` (created if needed).
pub fn write_outputs(
    dir: &Path,
    sc: &Scenario,
    verdict: &Verdict,
    info: &ScenarioRunInfo,
    samples: &[TickSample],
) -> std::io::Result<()> {
    // A recorded run's `ticks.csv` is the recording's (a superset of these columns).
    if info.recording.is_none() {
        write_atomically(&dir.join("ticks.csv"), |w| write_ticks_csv(w, samples))?;
    }
    write_atomically(&dir.join("summary.json"), |w| {
        serde_json::to_writer_pretty(&mut *w, &summary_json(sc, verdict, info))
            .map_err(std::io::Error::other)?;
        writeln!(w)
    })?;
    write_atomically(&dir.join("junit.xml"), |w| {
        w.write_all(junit_xml(verdict, info.wall_seconds).as_bytes())
    })?;
    write_atomically(&dir.join("report.html"), |w| {
        w.write_all(report_html(sc, verdict, info, samples).as_bytes())
    })
}
