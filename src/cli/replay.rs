//! `replay` and what `run --record` keeps of the config.

use std::path::PathBuf;

use anyhow::{Context, Result};

use collector_hil::config::{Config, ConfigError};
use collector_hil::hil::daemon::RecordRequest;
use collector_hil::hil::recording::{self, ConfigSource};
use collector_hil::hil::replay;

use super::args::{ConfigArgs, ReplayArgs};

/// What a recording keeps of this config: file (absolute), text, overrides, every resolved value.
pub fn record_request(
    args: &ConfigArgs,
    cfg: &Config,
    dir: PathBuf,
    command: &str,
) -> Result<RecordRequest> {
    // A preset built into the binary has no file: read it the way the config was loaded.
    let text = collector_hil::config::presets::read(&args.config)
        .with_context(|| format!("reading {}", args.config.display()))?;
    Ok(RecordRequest {
        dir,
        command: command.to_string(),
        config: ConfigSource {
            source: std::path::absolute(&args.config).unwrap_or_else(|_| args.config.clone()),
            text,
            overrides: args.overrides.clone(),
            resolved: serde_json::to_value(cfg).context("serialising the resolved config")?,
        },
        scenario: None,
        replace: false,
        simulated_clock: false,
    })
}

/// A replay that differs from its recording where it should not (exit status 1).
#[derive(Debug, thiserror::Error)]
#[error("replay differs from the recording: {0}")]
pub struct ReplayDiffers(pub String);

/// The config a replay runs: `--config FILE` with `--set`, or the recorded text with the
/// recorded overrides and then `--set`, its relative paths anchored where it was recorded.
#[derive(Clone)]
enum ReplayConfig {
    /// `--config FILE` and `--set`.
    File(PathBuf, Vec<String>),
    /// The recorded text, where it was recorded, the recorded overrides and `--set`.
    Recorded(String, PathBuf, Vec<String>),
}

impl ReplayConfig {
    fn of(rec: &recording::Recording, args: &ReplayArgs) -> Result<ReplayConfig> {
        let m = &rec.manifest;
        Ok(match &args.config {
            Some(file) => ReplayConfig::File(file.clone(), args.overrides.clone()),
            None => {
                let path = rec.dir.join(&m.config.file);
                let text = std::fs::read_to_string(&path)
                    .with_context(|| format!("reading {}", path.display()))?;
                let mut all = m.config.overrides.clone();
                all.extend(args.overrides.iter().cloned());
                ReplayConfig::Recorded(text, PathBuf::from(&m.config.source), all)
            }
        })
    }

    /// The config, with `extra` (recorded live `set`s) on top of every other override.
    fn load(&self, extra: &[String]) -> Result<Config, ConfigError> {
        match self {
            ReplayConfig::File(file, o) => {
                let all: Vec<String> = o.iter().chain(extra).cloned().collect();
                Config::load_with_overrides(file, &all)
            }
            ReplayConfig::Recorded(text, source, o) => {
                let all: Vec<String> = o.iter().chain(extra).cloned().collect();
                Config::parse_with_overrides(text, source, &all)
            }
        }
    }
}

/// `replay DIR [--config FILE] [--set KEY=VALUE]… [-o OUT]`, or `replay DIR --scenario S.toml` (re-judge).
pub fn replay(args: ReplayArgs) -> Result<()> {
    if let Some(scenario) = &args.scenario {
        return super::scenario::rejudge(&args.dir, scenario);
    }
    let rec = recording::load_recording(&args.dir)?;
    let changed = args.config.is_some() || !args.overrides.is_empty();
    let recipe = ReplayConfig::of(&rec, &args)?;
    let cfg = recipe.load(&[])?;
    let rate = rec.manifest.rate_hz;
    if (cfg.hil.plant.rate_hz - rate).abs() > 1e-9 * rate {
        anyhow::bail!(
            "the config runs at {} Hz, the recording at {rate} Hz: replay needs the recorded rate (hil.rate)",
            cfg.hil.plant.rate_hz
        );
    }
    // Recorded live `set`s are re-validated on the replayed config, as the run's socket did.
    let validate = cfg.live_validator(move |extra: &[String]| recipe.load(extra));
    let result = replay::replay_with(&rec, &cfg.setup(), Some(&*validate))?;
    let out = args.output.unwrap_or_else(|| args.dir.join("replay"));
    // The plots and replay.md say what was changed, not only that something was.
    let changes: Vec<String> = args
        .config
        .iter()
        .map(|c| format!("config {}", c.display()))
        .chain(args.overrides.iter().cloned())
        .collect();
    let what_if = format!("what-if: {}", changes.join(", "));
    let (names, title) = if changed {
        (
            ["recorded", what_if.as_str()],
            format!(
                "What-if replay of {} ({})",
                args.dir.display(),
                changes.join(", ")
            ),
        )
    } else {
        (
            ["recorded", "replayed"],
            format!("Replay of {}", args.dir.display()),
        )
    };
    let recorded = replay::recorded_trace(&rec);
    let files = replay::write_comparison(&out, &title, names, [&recorded, &result.trace], &result)
        .with_context(|| format!("writing the comparison to {}", out.display()))?;
    for w in &result.warnings {
        println!("warning: {w}");
    }
    match &result.first_difference {
        None => println!(
            "identical: {} ticks, {} frames compared byte for byte",
            result.ticks, result.frames_compared
        ),
        Some(d) => println!(
            "differs: first at {d}; {} of {} ticks differ",
            result.ticks_differing, result.ticks
        ),
    }
    println!("wrote {} in {}", files.join(", "), out.display());
    match &result.first_difference {
        Some(d) if !changed => Err(ReplayDiffers(d.to_string()).into()),
        _ => Ok(()),
    }
}
