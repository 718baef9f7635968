//! `merge`: join the parts of a sharded `sweep`, `study`, `compare-rails` or
//! `monte-carlo` and write the files the unsharded run writes.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::de::DeserializeOwned;

use collector_hil::config::Config;
use collector_hil::model::rail::LANES;
use collector_hil::offline::part::{self, Part};
use collector_hil::offline::rails::{MonteCarloPoint, RailPoint};
use collector_hil::offline::study::Parameter;

use super::args::check_out_dir;
use super::offline::{StudyPlan, SweepData, SweepPlan};
use super::rails::{CompareData, ComparePlan, McPlan, write_compare, write_mc};
use super::study_out::{self, UnitResult};
use super::{shard, sweep_out};

/// Arguments of `merge`.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Part files, or folders holding them (their shard-K-of-N.part.json).
    #[arg(required = true, value_name = "DIR|PART")]
    pub parts: Vec<PathBuf>,
    /// Output folder (default: the command's own, e.g. out/sweep).
    #[arg(long, short)]
    pub output: Option<PathBuf>,
}

fn decode<T: DeserializeOwned>(p: &Part, what: &str, v: &serde_json::Value) -> Result<T> {
    serde_json::from_value(v.clone())
        .with_context(|| format!("{}: its {what} does not fit the command", p.path.display()))
}

/// Each part's data, checked to hold `per_unit` results per unit of its range.
fn data_of<T: DeserializeOwned>(parts: &[Part], per_unit: usize) -> Result<Vec<(T, usize)>> {
    parts
        .iter()
        .map(|p| {
            let d: T = decode(p, "data", &p.body.data)?;
            Ok((d, per_unit * p.body.range.len()))
        })
        .collect()
}

fn check_len(p: &Part, have: usize, want: usize) -> Result<()> {
    if have != want {
        bail!(
            "{}: holds {have} results, its units {:?} need {want}",
            p.path.display(),
            p.body.range
        );
    }
    Ok(())
}

/// Concatenate by case: every part's points of case `names[0]`, then `names[1]`, …
fn by_case<T: Clone>(parts: &[Vec<T>], names: &[String], case: impl Fn(&T) -> &str) -> Vec<T> {
    let mut out = Vec::new();
    for n in names {
        for p in parts {
            out.extend(p.iter().filter(|x| case(x) == n).cloned());
        }
    }
    out
}

/// `merge`.
pub fn merge(args: MergeArgs) -> Result<()> {
    let files = part::find_parts(&args.parts)?;
    let parts = files
        .iter()
        .map(|f| part::read_part(f))
        .collect::<Result<Vec<_>, _>>()?;
    let parts = part::check_set(parts, &shard::program())?;
    let first = parts[0].body.clone();
    let command = first.command.as_str();
    let by_blocks = |s: collector_hil::offline::shard::Shard| s.block_range(first.units, LANES);
    let by_units = |s: collector_hil::offline::shard::Shard| s.range(first.units);
    match command {
        "study" => part::check_ranges(&parts, by_units)?,
        "sweep" | "compare-rails" | "monte-carlo" => part::check_ranges(&parts, by_blocks)?,
        other => bail!(
            "{}: command `{other}` is not one merge joins",
            parts[0].path.display()
        ),
    }
    // The config again from the text the shards ran, checked to be the same values.
    let source = PathBuf::from(&first.config.source);
    let load = |o: &[String]| -> Result<Config> {
        Ok(Config::parse_with_overrides(
            &first.config_text,
            &source,
            o,
        )?)
    };
    let cfg = load(&first.config.overrides)?;
    let id = shard::config_id(&cfg)?;
    if id != first.config {
        bail!(
            "{}: the config read back from the part is not the one the shards ran \
             (resolved SHA-256 {} vs {}, data files {:?} vs {:?}): a data file it names has \
             changed or is missing here; merge where the shards ran",
            parts[0].path.display(),
            id.resolved_sha256,
            first.config.resolved_sha256,
            id.inputs,
            first.config.inputs
        );
    }
    let output = args
        .output
        .unwrap_or_else(|| Path::new("out").join(command));
    check_out_dir(&output)?;
    let plan_part = &parts[0];
    match command {
        "sweep" => {
            let plan: SweepPlan = decode(plan_part, "plan", &first.plan)?;
            let mut points = Vec::new();
            let mut check = None;
            for (p, (d, want)) in parts.iter().zip(data_of::<SweepData>(&parts, 1)?) {
                check_len(p, d.points.len(), want)?;
                points.extend(d.points);
                check = check.or(d.check);
            }
            if sweep_out::offline_rail(&cfg)?.is_some() && check.is_none() {
                bail!(
                    "{}: the first shard's part lacks the convergence check",
                    plan_part.path.display()
                );
            }
            sweep_out::write(
                &cfg,
                plan.to,
                &output,
                &plan.stem,
                &plan.title,
                plan.si,
                &points,
                check.as_ref(),
            )?;
            println!(
                "wrote {}/sweep.csv, sweep.svg, sweep-dc.svg, sweep-acceleration.svg",
                output.display()
            );
        }
        "study" => {
            let plan: StudyPlan = decode(plan_part, "plan", &first.plan)?;
            let params = plan
                .parameters
                .iter()
                .map(|n| Parameter::parse(n).with_context(|| format!("parameter `{n}`")))
                .collect::<Result<Vec<_>>>()?;
            let mut results = Vec::new();
            for (p, (d, want)) in parts.iter().zip(data_of::<Vec<UnitResult>>(&parts, 1)?) {
                check_len(p, d.len(), want)?;
                results.extend(d);
            }
            study_out::write(
                &load,
                &first.config.overrides,
                plan.to,
                &params,
                &output,
                &results,
            )?;
            println!(
                "wrote {}/study.csv and one SVG per parameter",
                output.display()
            );
        }
        "compare-rails" => {
            let plan: ComparePlan = decode(plan_part, "plan", &first.plan)?;
            let mut all = Vec::new();
            let mut check = None;
            for (p, (d, want)) in parts
                .iter()
                .zip(data_of::<CompareData>(&parts, plan.names.len())?)
            {
                check_len(p, d.points.len(), want)?;
                all.push(d.points);
                check = check.or(d.check);
            }
            let points: Vec<RailPoint> = by_case(&all, &plan.names, |p: &RailPoint| &p.case);
            let check = check.with_context(|| {
                format!(
                    "{}: the first shard's part lacks the convergence check",
                    plan_part.path.display()
                )
            })?;
            write_compare(&cfg, &output, &plan, &points, &check)?;
        }
        _ => {
            let plan: McPlan = decode(plan_part, "plan", &first.plan)?;
            let mut all = Vec::new();
            for (p, (d, want)) in parts
                .iter()
                .zip(data_of::<Vec<MonteCarloPoint>>(&parts, plan.names.len())?)
            {
                check_len(p, d.len(), want)?;
                all.push(d);
            }
            let points = by_case(&all, &plan.names, |p: &MonteCarloPoint| &p.case);
            write_mc(&cfg, &output, &plan, &points)?;
        }
    }
    eprintln!(
        "merge: {} parts of `{command}` ({} units) joined",
        parts.len(),
        first.units
    );
    Ok(())
}
