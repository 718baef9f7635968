//! `--shard K/N` on `sweep`, `study`, `compare-rails` and `monte-carlo`: which shard
//! (the flag or a Slurm job array), what identifies the run, and the part it writes.

use std::ops::Range;
use std::path::Path;

use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;

use collector_hil::config::Config;
use collector_hil::hil::recording::manifest::{Program, sha256_hex};
use collector_hil::offline::part::{self, ConfigId, PartBody, ProgramId};
use collector_hil::offline::shard::Shard;

/// `--shard`, flattened into the commands that take it.
#[derive(Args, Clone, Debug, Default)]
pub struct ShardArgs {
    /// Run only shard K of N (K counts from 1) and write OUTPUT/shard-K-of-N.part.json for
    /// `collector-hil merge`; a Slurm job array's SLURM_ARRAY_TASK_ID/_MIN/_COUNT give it
    /// too (docs/cluster.md).
    #[arg(long, value_name = "K/N", value_parser = shard_value)]
    pub shard: Option<Shard>,
}

fn shard_value(s: &str) -> Result<Shard, String> {
    Shard::parse(s).map_err(|e| match e {
        collector_hil::offline::shard::ShardError::Flag { problem, .. } => problem,
        e => e.to_string(),
    })
}

/// The shard this process runs: `--shard`, else the Slurm array's; both must agree.
pub fn resolve(a: &ShardArgs) -> Result<Option<Shard>> {
    Ok(Shard::resolve(a.shard, |k| std::env::var(k).ok())?)
}

/// This build.
pub fn program() -> ProgramId {
    let p = Program::this();
    ProgramId {
        name: p.name,
        version: p.version,
        git_revision: p.git_revision,
    }
}

/// What identifies `cfg`: its file's text, overrides, resolved values and data files.
pub fn config_id(cfg: &Config) -> Result<ConfigId> {
    let text = cfg.origin.text.to_string();
    let overrides: Vec<String> = cfg.origin.overrides.to_vec();
    let resolved = serde_json::to_vec(cfg).context("serialising the resolved config")?;
    let inputs = collector_hil::config::inputs::read_inputs(&text, &cfg.source, &overrides)
        .into_iter()
        .map(|i| (i.key, sha256_hex(&i.bytes)))
        .collect();
    Ok(ConfigId {
        source: cfg.source.display().to_string(),
        overrides,
        text_sha256: sha256_hex(text.as_bytes()),
        resolved_sha256: sha256_hex(&resolved),
        inputs,
    })
}

/// One shard's run: what it ran, and which of the study's units it holds.
pub struct Job<'a> {
    /// Command name.
    pub command: &'static str,
    /// [`arguments`] of the command.
    pub arguments: String,
    /// The config.
    pub cfg: &'a Config,
    /// The shard.
    pub shard: Shard,
    /// Units in the whole study.
    pub units: usize,
    /// This shard's.
    pub range: Range<usize>,
}

/// The command's arguments after defaults as text, for comparing shards (the caller
/// has blanked `--output` and `--shard`, which differ between shards by design).
pub fn arguments(args: &impl std::fmt::Debug) -> String {
    format!("{args:#?}")
}

/// Write the part of `job` into `dir` and say so.
pub fn write_part(
    dir: &Path,
    job: &Job<'_>,
    plan: &impl Serialize,
    data: &impl Serialize,
) -> Result<()> {
    let body = PartBody {
        command: job.command.to_string(),
        arguments: job.arguments.clone(),
        program: program(),
        config: config_id(job.cfg)?,
        config_text: job.cfg.origin.text.to_string(),
        shard: job.shard,
        units: job.units,
        range: job.range.clone(),
        plan: serde_json::to_value(plan)?,
        data: serde_json::to_value(data)?,
    };
    let path = part::write_part(dir, &body)?;
    if job.range.is_empty() {
        eprintln!(
            "{}: shard {} has no work ({} units in {} shards): its part is empty",
            job.command, job.shard, job.units, job.shard.count
        );
    }
    println!(
        "wrote {} (shard {}: units {}..{} of {}); join the parts with `collector-hil merge`",
        path.display(),
        job.shard,
        job.range.start,
        job.range.end,
        job.units
    );
    Ok(())
}
