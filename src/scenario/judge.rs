//! Measuring the criteria on a run's per-tick samples, and the verdict.
//! Pure: the same samples give the same verdict (so a recording can be re-judged).

use std::io::Write;
use std::path::Path;

use serde::Serialize;

use super::criteria::{Brush, Criterion, Quantity, fmt_num};
use super::outcome::{Outcome, RunTiming};
use super::{Scenario, ScenarioError};
use crate::model::Running;

/// One plant tick as the judge sees it (SI). See docs/scenarios.md for the columns.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct TickSample {
    /// Plant tick after the step (1-based; `PlantForces.Tick`).
    pub tick: u64,
    /// Plant time at the end of the tick, s.
    pub time_s: f64,
    /// Applied vehicle speed, m/s.
    pub speed_m_per_s: f64,
    /// Collector displacement, m.
    pub collector_disp_m: f64,
    /// Upper brush contact pressure, N (≤ 0: contact lost).
    pub brush_upper_n: f64,
    /// Lower brush contact pressure, N.
    pub brush_lower_n: f64,
    /// Force of the command in effect (0 when passive or stale), N.
    pub commanded_force_n: f64,
    /// Actuator force applied to the model, N.
    pub applied_force_n: f64,
    /// The plant ran passive because commands were stale.
    pub command_stale: bool,
    /// Rejected damper commands so far.
    pub rejected_commands: u64,
    /// Watchdog fallbacks so far.
    pub watchdog_fallbacks: u64,
    /// Loop overruns so far.
    pub overruns: u64,
    /// Wake-up latency, ns.
    pub latency_ns: u64,
    /// Compute time, ns.
    pub compute_ns: u64,
}

/// The per-tick CSV header (the columns of [`TickSample`]).
pub const TICKS_HEADER: &str = "tick,time_s,speed_m_per_s,collector_disp_m,brush_upper_n,brush_lower_n,\
commanded_force_n,applied_force_n,command_stale,rejected_commands,watchdog_fallbacks,overruns,latency_ns,compute_ns";

impl TickSample {
    /// Contact lost at the brush (`Either`: at one or the other).
    pub fn contact_lost(&self, b: Brush) -> bool {
        match b {
            Brush::Upper => self.brush_upper_n <= 0.0,
            Brush::Lower => self.brush_lower_n <= 0.0,
            Brush::Either => self.brush_upper_n <= 0.0 || self.brush_lower_n <= 0.0,
        }
    }

    /// One CSV row; floats in shortest round-trip form, so reading back gives the same bits.
    pub fn write_csv(&self, w: &mut dyn Write) -> std::io::Result<()> {
        writeln!(
            w,
            "{},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{},{},{},{},{},{}",
            self.tick,
            self.time_s,
            self.speed_m_per_s,
            self.collector_disp_m,
            self.brush_upper_n,
            self.brush_lower_n,
            self.commanded_force_n,
            self.applied_force_n,
            self.command_stale as u8,
            self.rejected_commands,
            self.watchdog_fallbacks,
            self.overruns,
            self.latency_ns,
            self.compute_ns
        )
    }
}

/// Write samples as CSV with [`TICKS_HEADER`].
pub fn write_ticks_csv(w: &mut dyn Write, samples: &[TickSample]) -> std::io::Result<()> {
    writeln!(w, "{TICKS_HEADER}")?;
    samples.iter().try_for_each(|s| s.write_csv(w))
}

/// Read a per-tick CSV (columns by name, so extra columns and another order are fine).
pub fn read_ticks_csv(path: &Path) -> Result<Vec<TickSample>, ScenarioError> {
    let err = |line: usize, problem: String| ScenarioError {
        file: path.to_path_buf(),
        key: if line == 0 {
            String::new()
        } else {
            format!("line {line}")
        },
        value: String::new(),
        problem,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(0, format!("cannot read: {e}")))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| err(0, "empty file".into()))?
        .split(',')
        .map(str::trim)
        .collect();
    let names: Vec<&str> = TICKS_HEADER.split(',').collect();
    let mut col = [0usize; 14];
    for (k, n) in names.iter().enumerate() {
        col[k] = header
            .iter()
            .position(|h| h == n)
            .ok_or_else(|| err(1, format!("no column `{n}`")))?;
    }
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let get = |k: usize| -> Result<&str, ScenarioError> {
            f.get(col[k])
                .map(|s| s.trim())
                .ok_or_else(|| err(i + 2, format!("missing column `{}`", names[k])))
        };
        let fl = |k: usize| -> Result<f64, ScenarioError> {
            let s = get(k)?;
            s.parse::<f64>()
                .map_err(|_| err(i + 2, format!("`{}` = {s}: not a number", names[k])))
        };
        let int = |k: usize| -> Result<u64, ScenarioError> {
            let s = get(k)?;
            s.parse::<u64>()
                .map_err(|_| err(i + 2, format!("`{}` = {s}: not a count", names[k])))
        };
        out.push(TickSample {
            tick: int(0)?,
            time_s: fl(1)?,
            speed_m_per_s: fl(2)?,
            collector_disp_m: fl(3)?,
            brush_upper_n: fl(4)?,
            brush_lower_n: fl(5)?,
            commanded_force_n: fl(6)?,
            applied_force_n: fl(7)?,
            command_stale: match get(8)? {
                "1" | "true" => true,
                "0" | "false" => false,
                s => {
                    return Err(err(
                        i + 2,
                        format!("`command_stale` = {s}: not 0/1/true/false"),
                    ));
                }
            },
            rejected_commands: int(9)?,
            watchdog_fallbacks: int(10)?,
            overruns: int(11)?,
            latency_ns: int(12)?,
            compute_ns: int(13)?,
        });
    }
    Ok(out)
}

/// One verdict row.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CriterionResult {
    /// The criterion.
    pub criterion: Criterion,
    /// Measured value, SI (NaN when nothing could be measured).
    pub measured: f64,
    /// Measured, in the display unit, as text.
    pub measured_text: String,
    /// Limit as text (`<= 5 mm`).
    pub limit_text: String,
    /// Passed.
    pub passed: bool,
    /// Ticks in the window.
    pub samples: u64,
    /// Why it failed beyond the number, if it could not be measured.
    pub note: Option<String>,
    /// Set when the criterion depends on the loop keeping time and the run did not
    /// (not real-time faithful, or lock-step misses): its result tells of the host too.
    pub timing_note: Option<String>,
}

/// The outcome of judging one run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    /// Scenario name.
    pub scenario: String,
    /// One row per criterion.
    pub rows: Vec<CriterionResult>,
    /// Things the reader must know (e.g. no controller answered: the plant ran passive).
    pub notes: Vec<String>,
    /// Ticks judged.
    pub ticks: u64,
    /// Share of ticks the plant ran passive because commands were stale, %.
    pub stale_percent: f64,
    /// What the verdict concludes (PASS, FAIL, INCONCLUSIVE, ABORTED, LOCK-STEP MISS).
    pub outcome: Outcome,
    /// The run's timing figures, when known (`None`: judged on the samples alone).
    pub timing: Option<RunTiming>,
    /// Overruns or skipped ticks above this share of the ticks make a real-time run
    /// INCONCLUSIVE (the scenario's `realtime_tolerance`).
    pub realtime_tolerance: f64,
    /// Ticks the scenario has.
    pub expected_ticks: u64,
    /// Why the evidence is incomplete, when it is.
    pub evidence_incomplete: Option<String>,
    /// The signal that ended the scenario, when one did.
    pub aborted: Option<String>,
    /// The scenario's speed comes from `SpeedCommand` frames on the bus (`speed = "bus"`).
    pub speed_from_bus: bool,
    /// Why the speed from the bus never drove the plant, when it did not.
    pub no_speed_input: Option<String>,
}

impl Verdict {
    /// The outcome is PASS: every criterion passed on a faithful, complete run.
    pub fn passed(&self) -> bool {
        self.outcome == Outcome::Pass
    }

    /// Every criterion passed (whatever the outcome).
    pub fn criteria_passed(&self) -> bool {
        self.rows.iter().all(|r| r.passed)
    }

    /// Names of the failed criteria.
    pub fn failed(&self) -> Vec<&str> {
        self.rows
            .iter()
            .filter(|r| !r.passed)
            .map(|r| r.criterion.name.as_str())
            .collect()
    }

    /// A plain-text table: criterion, measured, limit, pass/fail.
    pub fn table(&self) -> String {
        let w = self
            .rows
            .iter()
            .map(|r| r.criterion.name.chars().count())
            .max()
            .unwrap_or(9)
            .max(9);
        let mut s = format!(
            "{:<w$}  {:>16}  {:>16}  result\n",
            "criterion", "measured", "limit"
        );
        for r in &self.rows {
            s += &format!(
                "{:<w$}  {:>16}  {:>16}  {}{}\n",
                r.criterion.name,
                r.measured_text,
                r.limit_text,
                if r.passed { "pass" } else { "FAIL" },
                if r.timing_note.is_some() { "*" } else { "" }
            );
        }
        if let Some(n) = self.rows.iter().find_map(|r| r.timing_note.as_ref()) {
            s += &format!("* {n}\n");
        }
        for n in &self.notes {
            s += &format!("note: {n}\n");
        }
        if self.outcome != Outcome::Pass {
            s += &format!(
                "outcome: {}: {}\n",
                self.outcome.label(),
                self.outcome.reason()
            );
        }
        s
    }
}

/// Measure every criterion of `scenario` on `samples` (ticks at `rate_hz`).
pub fn judge(scenario: &Scenario, samples: &[TickSample], rate_hz: f64) -> Verdict {
    let dt = 1.0 / rate_hz;
    let rows: Vec<CriterionResult> = scenario
        .criteria
        .iter()
        .map(|c| measure(c, samples, dt))
        .collect();
    let stale = samples.iter().filter(|s| s.command_stale).count() as u64;
    let n = samples.len() as u64;
    let stale_percent = if n == 0 {
        0.0
    } else {
        100.0 * stale as f64 / n as f64
    };
    let mut notes = Vec::new();
    if n == 0 {
        notes.push("no samples: nothing was measured".into());
    } else if stale == n {
        notes.push(
            "no controller answered: the plant ran passive after its watchdog for the whole run \
             (PlantStatus.CommandStale = 1 throughout)"
                .into(),
        );
    } else if stale_percent > 1.0 {
        notes.push(format!(
            "the plant ran passive (stale commands, watchdog) for {:.1} % of the run",
            stale_percent
        ));
    }
    let expected = scenario.ticks();
    if n > 0 && n < expected {
        notes.push(format!(
            "only {n} of {expected} ticks were judged (the run stopped early or samples were dropped)"
        ));
    }
    let mut v = Verdict {
        scenario: scenario.name.clone(),
        rows,
        notes,
        ticks: n,
        stale_percent,
        outcome: Outcome::Pass,
        timing: None,
        realtime_tolerance: scenario.realtime_tolerance,
        expected_ticks: expected,
        evidence_incomplete: None,
        aborted: None,
        speed_from_bus: matches!(
            scenario.config.hil.plant.speed,
            crate::hil::rt::plant::SpeedSource::Bus
        ),
        no_speed_input: None,
    };
    if v.speed_from_bus && n > 0 && samples.iter().all(|s| s.speed_m_per_s == 0.0) {
        v.set_no_speed_input(format!(
            "the speed comes from the bus (SpeedCommand) and stayed 0 m/s at all {n} ticks: \
             the controller was tested at standstill only"
        ));
    }
    v.conclude();
    v
}

fn in_window(c: &Criterion, s: &TickSample) -> bool {
    // Tick times are k·dt; a small slack keeps `to = "20 s"` inclusive despite rounding.
    c.from.is_none_or(|f| s.time_s >= f - 1e-9) && c.to.is_none_or(|t| s.time_s <= t + 1e-9)
}

fn measure(c: &Criterion, samples: &[TickSample], dt: f64) -> CriterionResult {
    let start = samples.iter().position(|s| in_window(c, s));
    let win: &[TickSample] = match start {
        Some(a) => {
            let len = samples[a..]
                .iter()
                .position(|s| !in_window(c, s))
                .unwrap_or(samples.len() - a);
            &samples[a..a + len]
        }
        None => &[],
    };
    // Counters are cumulative: the count in the window is the last value minus the one before it.
    let before = start
        .and_then(|a| a.checked_sub(1))
        .map(|k| samples[k])
        .unwrap_or_default();
    let force = |s: &TickSample| match c.brush {
        Some(Brush::Lower) => s.brush_lower_n,
        _ => s.brush_upper_n,
    };
    let running = || {
        let mut r = Running::default();
        win.iter().for_each(|s| r.push(force(s)));
        r
    };
    let measured = if win.is_empty() {
        f64::NAN
    } else {
        match c.quantity {
            Quantity::CollectorDisplacementMax => win
                .iter()
                .map(|s| s.collector_disp_m.abs())
                .fold(0.0, f64::max),
            Quantity::OscillationAmplitude => {
                let (lo, hi) = win.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, s| {
                    (a.0.min(s.collector_disp_m), a.1.max(s.collector_disp_m))
                });
                0.5 * (hi - lo)
            }
            Quantity::BrushForceMean => running().mean(),
            Quantity::BrushForceStd => running().std(),
            Quantity::BrushForceMax => running().max(),
            Quantity::BrushForceMin => running().min(),
            Quantity::BrushForceMeanMinus3Sigma => {
                let r = running();
                r.mean() - 3.0 * r.std()
            }
            Quantity::ContactLostPercent => {
                let b = c.brush.unwrap_or(Brush::Either);
                100.0 * win.iter().filter(|s| s.contact_lost(b)).count() as f64 / win.len() as f64
            }
            Quantity::LongestContactLoss => {
                let b = c.brush.unwrap_or(Brush::Either);
                let (mut run, mut best) = (0u64, 0u64);
                for s in win {
                    run = if s.contact_lost(b) { run + 1 } else { 0 };
                    best = best.max(run);
                }
                best as f64 * dt
            }
            Quantity::ContactLosses => {
                let b = c.brush.unwrap_or(Brush::Either);
                let mut lost_before = false;
                let mut losses = 0u64;
                for s in win {
                    let lost = s.contact_lost(b);
                    losses += (lost && !lost_before) as u64;
                    lost_before = lost;
                }
                losses as f64
            }
            Quantity::StaleCommandTime => {
                win.iter().filter(|s| s.command_stale).count() as f64 * dt
            }
            Quantity::WatchdogFallbacks => {
                win.last()
                    .unwrap()
                    .watchdog_fallbacks
                    .saturating_sub(before.watchdog_fallbacks) as f64
            }
            Quantity::RejectedCommands => {
                win.last()
                    .unwrap()
                    .rejected_commands
                    .saturating_sub(before.rejected_commands) as f64
            }
            Quantity::Overruns => {
                win.last().unwrap().overruns.saturating_sub(before.overruns) as f64
            }
        }
    };
    let passed = c.compare.holds(measured, c.limit);
    let unit = c.quantity.unit();
    let measured_text = if measured.is_nan() {
        "—".into()
    } else if unit.is_empty() {
        fmt_num(measured)
    } else {
        format!("{} {unit}", fmt_num(c.quantity.to_display(measured)))
    };
    CriterionResult {
        criterion: c.clone(),
        measured,
        measured_text,
        limit_text: c.describe_limit(),
        passed,
        samples: win.len() as u64,
        note: win
            .is_empty()
            .then(|| format!("no ticks in the window {}", c.describe_window())),
        timing_note: None,
    }
}
