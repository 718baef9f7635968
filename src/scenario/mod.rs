//! Test scenarios: a TOML file naming the plant config it starts from, overrides, the
//! speed input, the duration, actuator settings, a fault timeline (`[[fault]]`, see
//! docs/faults.md) and the
//! acceptance criteria. [`Scenario::load`] validates it into SI values or a
//! [`ScenarioError`] naming the file, key and value; [`judge`] measures the criteria
//! on a run's per-tick samples and gives a [`Verdict`].
//!
//! ```toml
//! description = "Resonance crossing, 40 → 65 mph through 52.5 mph"
//! config = "../closed-loop-demo.toml"        # relative to this file
//! set = ["collector.damping_ratio=0.0"]      # --set style overrides
//! duration = "25 s"
//! speed_profile = "../demo-profile.csv"      # or speed = "52.5 mph" | "bus" | [[speed]] points
//! [actuator]                                  # hil.actuator keys
//! lag = "1 ms"
//! [[criterion]]
//! quantity = "oscillation_amplitude"
//! from = "5 s"
//! to = "20 s"
//! compare = "<="
//! limit = "5 mm"
//! ```

pub mod criteria;
pub mod fault_span;
pub mod folders;
pub mod judge;
pub mod lockstep;
pub mod outcome;
pub mod output;
pub mod report;
pub mod run;

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::config::Config;
use crate::hil::rt::plant::SpeedSource;
use crate::model::SpeedProfile;
use crate::units::{Kind, parse_quantity};

pub use criteria::{Brush, Compare, Criterion, Quantity};
pub use judge::{CriterionResult, TickSample, Verdict, judge, read_ticks_csv};
pub use outcome::{Inconclusive, Outcome, RunTiming};

/// A scenario problem, naming the file (the scenario or one it refers to), the dotted key
/// (e.g. `criterion[2].limit`) and the value: the same shape as a config error.
pub type ScenarioError = crate::config::ConfigError;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    description: Option<String>,
    config: Option<String>,
    #[serde(default)]
    set: Vec<String>,
    duration: Option<toml::Value>,
    settle: Option<toml::Value>,
    realtime_tolerance: Option<toml::Value>,
    speed: Option<toml::Value>,
    speed_profile: Option<String>,
    #[serde(default)]
    actuator: toml::Table,
    #[serde(default)]
    fault: Vec<toml::Table>,
    #[serde(default)]
    criterion: Vec<toml::Table>,
}

/// Where the scenario's speed comes from (the plant's [`SpeedSource`], with what was written).
#[derive(Clone, Debug, PartialEq)]
pub enum SpeedInput {
    /// Constant, m/s.
    Constant(f64),
    /// A profile CSV file (resolved path).
    ProfileFile(PathBuf),
    /// Inline `[[speed]]` points.
    Points,
    /// `SpeedCommand` frames from the bus.
    Bus,
    /// What the plant config's `[run]` says.
    FromConfig,
}

/// A validated scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Short name: the file stem.
    pub name: String,
    /// The scenario file.
    pub source: PathBuf,
    /// Free text.
    pub description: String,
    /// The plant config it starts from.
    pub config_path: PathBuf,
    /// Overrides applied to that config, in order (`set`, then `actuator`, then the speed source).
    pub overrides: Vec<String>,
    /// The resolved plant config (the speed source already set).
    pub config: Config,
    /// Speed input as written.
    pub speed: SpeedInput,
    /// Plant time to run, s.
    pub duration: f64,
    /// Settle time before this scenario when run after another, s.
    pub settle: f64,
    /// Overruns or skipped ticks above this share of the ticks (a fraction) make a
    /// real-time run INCONCLUSIVE (`realtime_tolerance`, default [`crate::hil::rt::HEALTH_THRESHOLD`]).
    pub realtime_tolerance: f64,
    /// Acceptance criteria, one per verdict row (a brush criterion without `brush` is two).
    pub criteria: Vec<Criterion>,
    /// The `[[fault]]` timeline, resolved to ticks at the config's rate.
    pub faults: crate::hil::fault::FaultTimeline,
}

/// Longest scenario accepted, s (the per-tick samples of a run are kept in memory).
pub const MAX_DURATION_S: f64 = 3600.0;
/// Settle time when a scenario gives none, s.
pub const DEFAULT_SETTLE_S: f64 = 1.0;

pub(crate) struct Ctx<'a> {
    pub(crate) file: &'a Path,
}

impl Ctx<'_> {
    pub(crate) fn err(
        &self,
        key: &str,
        value: impl fmt::Display,
        problem: impl Into<String>,
    ) -> ScenarioError {
        ScenarioError {
            file: self.file.to_path_buf(),
            key: key.to_string(),
            value: value.to_string(),
            problem: problem.into(),
        }
    }

    /// A quantity written as a string with its unit.
    pub(crate) fn quantity(
        &self,
        key: &str,
        v: &toml::Value,
        kind: Kind,
    ) -> Result<f64, ScenarioError> {
        match v {
            toml::Value::String(s) => {
                parse_quantity(s, kind).map_err(|e| self.err(key, v, e.to_string()))
            }
            toml::Value::Integer(_) | toml::Value::Float(_) => Err(self.err(
                key,
                v,
                format!(
                    "missing unit: write {} as a string with its unit, e.g. \"{v} …\"",
                    kind.describe()
                ),
            )),
            _ => Err(self.err(
                key,
                v,
                format!("expected {} as a string like \"1 s\"", kind.describe()),
            )),
        }
    }
}

impl Scenario {
    /// Read and validate a scenario file (and the plant config it names).
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            file: path.to_path_buf(),
            key: String::new(),
            value: String::new(),
            problem: format!("cannot read: {e}"),
        })?;
        Scenario::parse(&text, path)
    }

    /// Parse and validate scenario text; `path` names it in errors and anchors relative paths.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        let ctx = Ctx { file: path };
        let raw: RawScenario = toml::from_str(text)
            .map_err(|e: toml::de::Error| ctx.err("", "", e.to_string().trim().to_string()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let config_rel = raw
            .config
            .as_deref()
            .ok_or_else(|| ctx.err("config", "", "missing: give the plant config's path (relative to this file), e.g. config = \"../tacrv-1972.toml\""))?;
        let relative = base.join(config_rel);
        let bare_name = !config_rel.contains('/') && !config_rel.ends_with(".toml");
        let config_path = if relative.is_file() {
            relative
        } else if bare_name {
            // `config = "aerotrain-preload"`: a preset, found as `--config` finds it.
            crate::config::presets::locate(config_rel)
                .map_err(|e| ctx.err("config", format!("\"{config_rel}\""), e.to_string()))?
        } else {
            let names: Vec<&str> = crate::config::presets::PRESETS
                .iter()
                .map(|(n, _)| *n)
                .collect();
            return Err(ctx.err(
                "config",
                format!("\"{config_rel}\""),
                format!(
                    "no such file: {} (relative to this scenario's folder); or name a preset: {}",
                    std::path::absolute(&relative).unwrap_or(relative).display(),
                    names.join(", ")
                ),
            ));
        };

        let mut overrides = raw.set.clone();
        for (i, o) in raw.set.iter().enumerate() {
            if !o.contains('=') {
                return Err(ctx.err(
                    &format!("set[{i}]"),
                    format!("\"{o}\""),
                    "expected KEY=VALUE",
                ));
            }
        }
        for (k, v) in &raw.actuator {
            overrides.push(format!("hil.actuator.{k}={v}"));
        }

        // Speed input: exactly one of speed / speed_profile.
        let mut points = None;
        let speed = match (&raw.speed, &raw.speed_profile) {
            (Some(_), Some(_)) => {
                return Err(ctx.err(
                    "speed_profile",
                    "",
                    "give either `speed` (a speed, \"bus\" or [[speed]] points) or `speed_profile`, not both",
                ));
            }
            (None, Some(p)) => SpeedInput::ProfileFile(base.join(p)),
            (None, None) => SpeedInput::FromConfig,
            (Some(toml::Value::String(s)), None) if s == "bus" => {
                overrides.push("hil.speed_source=\"bus\"".into());
                SpeedInput::Bus
            }
            (Some(toml::Value::Array(list)), None) => {
                let mut pts = Vec::with_capacity(list.len());
                for (i, p) in list.iter().enumerate() {
                    let key = format!("speed[{i}]");
                    let t = p.as_table().ok_or_else(|| {
                        ctx.err(&key, p, "expected a table with `time` and `speed`")
                    })?;
                    if let Some(extra) = t.keys().find(|k| *k != "time" && *k != "speed") {
                        return Err(ctx.err(
                            &format!("{key}.{extra}"),
                            &t[extra],
                            "unknown key: a speed point has `time` and `speed`",
                        ));
                    }
                    let get = |name: &str, kind| match t.get(name) {
                        Some(x) => ctx.quantity(&format!("{key}.{name}"), x, kind),
                        None => Err(ctx.err(&format!("{key}.{name}"), "", "missing")),
                    };
                    let time = get("time", Kind::Time)?;
                    let sp = get("speed", Kind::Speed)?;
                    if sp < 0.0 {
                        return Err(ctx.err(
                            &format!("{key}.speed"),
                            &t["speed"],
                            "must not be negative",
                        ));
                    }
                    pts.push((time, sp));
                }
                points = Some(
                    SpeedProfile::from_points(pts)
                        .map_err(|p| ctx.err("speed", "", p.to_string()))?,
                );
                SpeedInput::Points
            }
            (Some(v), None) => {
                let sp = ctx.quantity("speed", v, Kind::Speed).map_err(|mut e| {
                    e.problem = format!(
                        "expected a speed such as \"52.5 mph\", \"bus\", or [[speed]] points: {}",
                        e.problem
                    );
                    e
                })?;
                if sp < 0.0 {
                    return Err(ctx.err("speed", v, "must not be negative"));
                }
                SpeedInput::Constant(sp)
            }
        };

        let mut config = Config::load_with_overrides(&config_path, &overrides).map_err(|e| {
            // Name the scenario key that caused it when it came from the scenario.
            let key = if let Some(k) = e.key.strip_prefix("hil.actuator.") {
                format!("actuator.{k}")
            } else if let Some(i) = raw.set.iter().position(|o| {
                o.split('=').next().map(str::trim) == Some(e.key.as_str()) || *o == e.key
            }) {
                format!("set[{i}]")
            } else {
                "config".into()
            };
            ctx.err(&key, "", e.to_string())
        })?;

        let profile_end;
        match &speed {
            SpeedInput::Constant(v) => {
                config.hil.plant.speed = SpeedSource::Constant(*v);
                profile_end = None;
            }
            SpeedInput::ProfileFile(p) => {
                let prof = crate::config::load_profile(p).map_err(|e| {
                    ctx.err(
                        "speed_profile",
                        format!("\"{}\"", raw.speed_profile.as_deref().unwrap_or_default()),
                        e.to_string(),
                    )
                })?;
                profile_end = Some(prof.end_time());
                config.hil.plant.speed = SpeedSource::Profile(prof);
            }
            SpeedInput::Points => {
                let prof = points.expect("points parsed above");
                profile_end = Some(prof.end_time());
                config.hil.plant.speed = SpeedSource::Profile(prof);
            }
            SpeedInput::Bus => profile_end = None,
            SpeedInput::FromConfig => {
                profile_end = match &config.hil.plant.speed {
                    SpeedSource::Profile(p) => Some(p.end_time()),
                    _ => None,
                }
            }
        }

        let duration = match &raw.duration {
            Some(v) => ctx.quantity("duration", v, Kind::Time)?,
            None => match profile_end.or(config.run.duration) {
                Some(d) => d,
                None => {
                    return Err(ctx.err(
                        "duration",
                        "",
                        "missing: give the plant time to run, e.g. duration = \"20 s\"",
                    ));
                }
            },
        };
        if !(duration > 0.0 && duration <= MAX_DURATION_S) {
            return Err(ctx.err(
                "duration",
                show(&raw.duration),
                format!("must be within 0 s (exclusive) ..= {MAX_DURATION_S} s"),
            ));
        }
        let settle = match &raw.settle {
            Some(v) => ctx.quantity("settle", v, Kind::Time)?,
            None => DEFAULT_SETTLE_S,
        };
        if !(0.0..=60.0).contains(&settle) {
            return Err(ctx.err("settle", show(&raw.settle), "must be within 0 s ..= 60 s"));
        }

        let realtime_tolerance = match &raw.realtime_tolerance {
            None => crate::hil::rt::HEALTH_THRESHOLD,
            Some(v) => {
                let pct = match v {
                    toml::Value::Integer(n) => Some(*n as f64),
                    toml::Value::Float(x) => Some(*x),
                    toml::Value::String(s) => s
                        .trim()
                        .strip_suffix('%')
                        .and_then(|n| n.trim().parse::<f64>().ok()),
                    _ => None,
                }
                .ok_or_else(|| {
                    ctx.err(
                        "realtime_tolerance",
                        v,
                        "expected a percentage of the ticks like \"0.1 %\"",
                    )
                })?;
                if !(0.0..=100.0).contains(&pct) {
                    return Err(ctx.err("realtime_tolerance", v, "must be within 0..=100 %"));
                }
                pct / 100.0
            }
        };

        // The fault timeline: one parser for scenario tables, `--fault` and the socket.
        let fault_err = |i: Option<usize>, e: crate::hil::fault::FaultError| {
            let key = match (i, e.key.as_str()) {
                (Some(i), "") => format!("fault[{i}]"),
                (Some(i), k) => format!("fault[{i}].{k}"),
                (None, "") => "fault".to_string(),
                (None, k) => k.to_string(),
            };
            ctx.err(&key, &e.value, e.problem)
        };
        let mut entries = Vec::with_capacity(raw.fault.len());
        for (i, t) in raw.fault.iter().enumerate() {
            let f =
                crate::hil::fault::TimedFault::from_table(t).map_err(|e| fault_err(Some(i), e))?;
            f.spec
                .check_against(
                    &config.model,
                    config.hil.integration.h(),
                    config.rail_model.is_some(),
                )
                .map_err(|e| fault_err(Some(i), e))?;
            entries.push(f);
        }
        let faults = crate::hil::fault::FaultTimeline::new(entries, config.hil.plant.rate_hz)
            .map_err(|e| fault_err(None, e))?;
        faults_within_the_run(
            &ctx,
            &raw.fault,
            &faults,
            duration,
            config.hil.plant.rate_hz,
        )?;

        let mut criteria = Vec::new();
        for (i, t) in raw.criterion.iter().enumerate() {
            criteria.extend(criteria::parse(&ctx, i, t, duration)?);
        }
        if criteria.is_empty() {
            return Err(ctx.err(
                "criterion",
                "",
                "no [[criterion]]: a scenario needs at least one acceptance criterion",
            ));
        }

        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| "scenario".into());
        Ok(Scenario {
            name,
            source: path.to_path_buf(),
            description: raw.description.unwrap_or_default(),
            config_path,
            overrides,
            config,
            speed,
            duration,
            settle,
            realtime_tolerance,
            criteria,
            faults,
        })
    }

    /// Ticks the scenario runs at the config's rate.
    pub fn ticks(&self) -> u64 {
        (self.duration * self.config.hil.plant.rate_hz).round() as u64
    }
}

/// Refuse a `[[fault]]` that starts at or after the scenario's end (it would never
/// happen, yet the summary would list it) or that runs past the end (its tail would be
/// cut without a word): as a criterion window past the end is refused. A fault without
/// `for`/`for_ticks` lasts until the end and is accepted.
fn faults_within_the_run(
    ctx: &Ctx<'_>,
    tables: &[toml::Table],
    faults: &crate::hil::fault::FaultTimeline,
    duration: f64,
    rate_hz: f64,
) -> Result<(), ScenarioError> {
    // The run's ticks are 0..end; a fault is active for its ticks start..stop.
    let end = (duration * rate_hz).round() as u64;
    let seconds = |tick: u64| criteria::fmt_num(tick as f64 / rate_hz);
    for (i, t) in tables.iter().enumerate() {
        let Some((start, stop)) = faults.ticks(i) else {
            continue;
        };
        let written = |keys: [&str; 2]| {
            keys.iter()
                .find_map(|k| {
                    t.get(*k)
                        .map(|v| (format!("fault[{i}].{k}"), v.to_string()))
                })
                .unwrap_or_else(|| (format!("fault[{i}]"), String::new()))
        };
        if start >= end {
            let (key, value) = written(["at", "at_tick"]);
            return Err(ctx.err(
                &key,
                value,
                format!(
                    "starts at {} s, at or after the scenario's end ({} s): it would never happen",
                    seconds(start),
                    seconds(end)
                ),
            ));
        }
        if let Some(stop) = stop.filter(|s| *s > end) {
            let (key, value) = written(["for", "for_ticks"]);
            return Err(ctx.err(
                &key,
                value,
                format!(
                    "the fault would last until {} s, past the scenario's end ({} s); shorten \
                     it, or leave out `for` for a fault that lasts until the end",
                    seconds(stop),
                    seconds(end)
                ),
            ));
        }
    }
    Ok(())
}

fn show(v: &Option<toml::Value>) -> String {
    v.as_ref().map(|v| v.to_string()).unwrap_or_default()
}
