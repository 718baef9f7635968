//! `study`: one sweep per parameter value (a unit of work; a shard runs some of them),
//! and the files it writes from the units' results, shared with `reproduce` and `merge`.

use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use collector_hil::config::{Config, SweepParams};
use collector_hil::offline::study::{self, Parameter, StudyRow};
use collector_hil::offline::window::SweepPoint;
use collector_hil::report::output::write_atomically;

use super::args::{ConfigArgs, write_text};
use super::sweep_out::{self, CheckText};

/// The study's units: each parameter's values, in order.
pub fn units(params: &[Parameter]) -> Vec<(Parameter, f64)> {
    params
        .iter()
        .flat_map(|&p| p.values().iter().map(move |&v| (p, v)))
        .collect()
}

/// One unit's sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UnitResult {
    /// The parameter's name.
    pub parameter: String,
    /// Its value, in the parameter's unit.
    pub value: f64,
    /// The sweep.
    pub points: Vec<SweepPoint>,
    /// The window model's convergence check of the sweep.
    pub check: Option<CheckText>,
}

/// The config of one unit: the base overrides, then the parameter's.
fn unit_overrides(base: &[String], param: Parameter, value: f64) -> Vec<String> {
    let mut o = base.to_vec();
    o.push(param.override_for(value));
    o
}

fn stem(param: Parameter, value: f64) -> String {
    format!("{}-{}", param.name(), value)
}

/// Run `units` (all of the study's, or a shard's).
pub fn compute(
    config: &ConfigArgs,
    grid: &SweepParams,
    units: &[(Parameter, f64)],
) -> Result<Vec<UnitResult>> {
    let speeds = grid.speeds();
    units
        .iter()
        .map(|&(param, value)| {
            let o = unit_overrides(&config.overrides, param, value);
            let cfg = Config::load_with_overrides(&config.config, &o)?;
            let stem = stem(param, value);
            let points = sweep_out::compute(&cfg, grid, &speeds, &stem)?;
            let check = sweep_out::convergence(&cfg, grid, &points, &speeds)?;
            Ok(UnitResult {
                parameter: param.name().to_string(),
                value,
                points,
                check,
            })
        })
        .collect()
}

/// `" (--set a=1, b=2)"` for a plot title, or nothing: a plot says what it was run with.
pub fn overrides_note(overrides: &[String]) -> String {
    if overrides.is_empty() {
        String::new()
    } else {
        format!(" (--set {})", overrides.join(", "))
    }
}

/// Write the study's files under `output` from `results` (the units of `params`, in
/// order): each unit's sweep files in `sweeps/`, two SVGs per parameter, `study.csv`.
/// `load` gives the config with the overrides given (the unit's values).
pub fn write(
    load: &dyn Fn(&[String]) -> Result<Config>,
    base_overrides: &[String],
    to: f64,
    params: &[Parameter],
    output: &Path,
    results: &[UnitResult],
) -> Result<Vec<StudyRow>> {
    let mut rows = Vec::new();
    let mut results = results.iter();
    for &param in params {
        for &value in param.values() {
            let r = results
                .next()
                .filter(|r| r.parameter == param.name() && r.value == value)
                .with_context(|| format!("the study's results lack {} = {value}", param.name()))?;
            let cfg = load(&unit_overrides(base_overrides, param, value))?;
            let title = format!(
                "Sweep, {} = {} {}{}",
                param.name(),
                value,
                param.unit(),
                overrides_note(base_overrides)
            );
            sweep_out::write(
                &cfg,
                to,
                &output.join("sweeps"),
                &stem(param, value),
                &title,
                false,
                &r.points,
                r.check.as_ref(),
            )?;
            rows.push(StudyRow::new(param, value, &cfg.model, &r.points, to));
        }
        let [frequency, speed] = study::charts(param, &rows);
        let name = param.name();
        write_text(
            &output.join(format!("{name}-frequency.svg")),
            &frequency.to_svg(),
        )?;
        write_text(&output.join(format!("{name}-speed.svg")), &speed.to_svg())?;
    }
    write_atomically(&output.join("study.csv"), |w| study::write_csv(w, &rows))
        .context("writing study.csv")?;
    Ok(rows)
}

/// Run the whole study and write its files.
pub fn run_study(
    config: &ConfigArgs,
    grid: &SweepParams,
    params: &[Parameter],
    output: &Path,
) -> Result<Vec<StudyRow>> {
    let results = compute(config, grid, &units(params))?;
    let load = |o: &[String]| Ok(Config::load_with_overrides(&config.config, o)?);
    write(&load, &config.overrides, grid.to, params, output, &results)
}
