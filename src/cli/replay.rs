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
    // The text the config was loaded from, not the file now: what runs is what is recorded.
    let text = cfg.origin.text.to_string();
    Ok(RecordRequest {
        dir,
        command: command.to_string(),
        config: ConfigSource {
            // An embedded preset keeps its `<embedded>/` name: its profile resolves next to it.
            source: collector_hil::config::inputs::source_path(&args.config),
            inputs: collector_hil::config::inputs::read_inputs(
                &text,
                &args.config,
                &args.overrides,
            ),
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
                // The data files the config names are read from their copies in the
                // recording (an embedded preset's profile, a file moved since).
                let user_keys: Vec<&str> = args
                    .overrides
                    .iter()
                    .map(|o| o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim())
                    .collect();
                for i in &m.config.inputs {
                    let alternative = match i.key.as_str() {
                        "run.profile" => "run.speed",
                        "rail_model.irregularity.measured" => "rail_model.irregularity.psd",
                        k => k,
                    };
                    if user_keys.contains(&i.key.as_str()) || user_keys.contains(&alternative) {
                        continue;
                    }
                    let copy = std::path::absolute(rec.dir.join(&i.file))
                        .unwrap_or_else(|_| rec.dir.join(&i.file));
                    all.push(format!(
                        "{}={}",
                        i.key,
                        toml::Value::String(copy.display().to_string())
                    ));
                }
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

/// The folder `replay` writes into: `-o`, else `out/replay/NAME` (never the evidence folder).
fn output_dir(args: &ReplayArgs) -> PathBuf {
    args.output.clone().unwrap_or_else(|| {
        let name = std::path::absolute(&args.dir)
            .ok()
            .and_then(|d| d.file_name().map(|n| n.to_os_string()))
            .unwrap_or_else(|| "recording".into());
        PathBuf::from("out/replay").join(name)
    })
}

/// Read the recording: verified, or (`--no-verify`) as it is on disk, saying so.
fn load(args: &ReplayArgs) -> Result<recording::Recording> {
    if !args.no_verify {
        let rec = recording::load_recording(&args.dir).map_err(|e| {
            anyhow::anyhow!(
                "refused: {e}\n(the evidence does not verify against its manifest; `--no-verify` replays it anyway, unverified)"
            )
        })?;
        println!(
            "verified: {} files of {} against manifest.json (sizes, SHA-256)",
            rec.manifest.files.len(),
            args.dir.display()
        );
        return Ok(rec);
    }
    println!(
        "warning: --no-verify: the evidence is UNVERIFIED (its files are not checked against the manifest)"
    );
    if let Err(e) = recording::verify(&args.dir) {
        println!("warning: it would not verify: {e}");
    }
    Ok(recording::load_unverified(&args.dir)?)
}

/// The recorded run's tick rows as the judge's samples.
fn samples(rec: &recording::Recording) -> Vec<collector_hil::scenario::TickSample> {
    rec.ticks
        .iter()
        .map(|r| collector_hil::scenario::TickSample {
            tick: r.tick,
            time_s: r.time_s,
            speed_m_per_s: r.speed_m_per_s,
            collector_disp_m: r.collector_disp_m,
            brush_upper_n: r.brush_upper_n,
            brush_lower_n: r.brush_lower_n,
            commanded_force_n: r.commanded_force_n,
            applied_force_n: r.applied_force_n,
            command_stale: r.command_stale,
            rejected_commands: r.rejected_commands,
            watchdog_fallbacks: r.watchdog_fallbacks,
            overruns: r.overruns,
            latency_ns: r.latency_ns,
            compute_ns: r.compute_ns,
        })
        .collect()
}

/// Replay `rec` through its recorded config (or `--config`/`--set`).
fn run_replay(rec: &recording::Recording, args: &ReplayArgs) -> Result<replay::ReplayResult> {
    let recipe = ReplayConfig::of(rec, args)?;
    let cfg = recipe.load(&[])?;
    let rate = rec.manifest.rate_hz;
    if (cfg.hil.plant.rate_hz - rate).abs() > 1e-9 * rate {
        anyhow::bail!(
            "the config runs at {} Hz, the recording at {rate} Hz: replay needs the recorded rate (hil.rate)",
            cfg.hil.plant.rate_hz
        );
    }
    // Recorded live `set`s are re-validated on the replayed config, as the run's socket did.
    let validate = cfg.live_validator();
    Ok(replay::replay_with(rec, &cfg.setup(), Some(&validate))?)
}

/// `replay DIR --scenario S.toml`: re-judge the recorded ticks against the scenario's
/// criteria, once the files verify and the replay reproduces them; the verdict files go
/// to the output folder.
fn rejudge(args: &ReplayArgs, scenario: &std::path::Path) -> Result<()> {
    use collector_hil::scenario::{Scenario, judge, output::write_outputs, run::ScenarioRunInfo};
    let sc = Scenario::load(scenario)?;
    let rec = load(args)?;
    let m = &rec.manifest;
    if let Some(why) = &m.incomplete_reason
        && m.write_failure.is_some()
        && !args.no_verify
    {
        anyhow::bail!(
            "refused: the recording is incomplete ({why}): a verdict on part of a run is not one; `--no-verify` judges the rows there are"
        );
    }
    let result = run_replay(&rec, args)?;
    if let Some(d) = result.describe_difference() {
        anyhow::bail!(
            "refused: the recording's files do not match their replay, first at {d}; not judged"
        );
    }
    let samples = samples(&rec);
    let rate = m.rate_hz;
    let mut v = judge(&sc, &samples, rate);
    // The run's timing as the manifest kept it: a re-judged real-time run that was not
    // faithful stays INCONCLUSIVE.
    if let Some(t) = &m.timing {
        v.set_timing(collector_hil::scenario::RunTiming::of_manifest(
            t,
            m.ticks,
            m.command.contains("--lockstep"),
            0,
        ));
    }
    if let Some(n) = m.counters["speed_commands"].as_u64() {
        v.set_speed_commands(n);
    }
    if let Some(why) = &m.incomplete_reason {
        v.set_evidence_incomplete(why.clone());
    }
    if !rec.verified {
        v.notes
            .insert(0, "UNVERIFIED evidence (replay --no-verify)".into());
    }
    let out = output_dir(args);
    let ticks = rec.ticks.last().map_or(0, |t| t.tick);
    let info = ScenarioRunInfo {
        scenario: sc.name.clone(),
        interface: m.interface.clone(),
        controller: format!("recorded in {} (re-judged)", args.dir.display()),
        lockstep: m.command.contains("lockstep"),
        rate_hz: rate,
        ticks,
        sim_seconds: ticks as f64 / rate,
        wall_seconds: 0.0,
        realtime_factor: f64::INFINITY,
        lockstep_misses: 0,
        lockstep_matched: 0,
        samples_dropped: m.records.dropped.ticks,
        timing: m
            .timing
            .as_ref()
            .map(|t| {
                format!(
                    "{} overruns, {} skipped ticks (recorded)",
                    t.overruns, t.skipped_ticks
                )
            })
            .unwrap_or_default(),
        counters: result.counters,
        tx_dropped: m.timing.as_ref().map_or(0, |t| t.tx_dropped),
        recording: Some(args.dir.clone()),
        faults: vec![],
    };
    write_outputs(&out, &sc, &v, &info, &samples)
        .with_context(|| format!("writing {}", out.display()))?;
    println!(
        "re-judged {} ({} ticks) against {}: {} ({})",
        args.dir.display(),
        samples.len(),
        scenario.display(),
        v.outcome.label(),
        if rec.verified {
            "verified, replayed identical"
        } else {
            "UNVERIFIED"
        },
    );
    print!("{}", v.table());
    println!(
        "wrote summary.json, junit.xml, report.html in {}",
        out.display()
    );
    super::scenario::conclude(&[(sc.name.clone(), v.outcome.clone())])
}

/// `replay DIR [--config FILE] [--set KEY=VALUE]… [-o OUT]`, or `replay DIR --scenario S.toml` (re-judge).
pub fn replay(args: ReplayArgs) -> Result<()> {
    if let Some(scenario) = &args.scenario {
        return rejudge(&args, &scenario.clone());
    }
    let rec = load(&args)?;
    if let Some(why) = &rec.manifest.incomplete_reason {
        println!(
            "warning: the recording is INCOMPLETE: {why}; replaying the {} tick rows it holds",
            rec.ticks.len()
        );
    }
    let changed = args.config.is_some() || !args.overrides.is_empty();
    let result = run_replay(&rec, &args)?;
    let out = output_dir(&args);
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
    match result.describe_difference() {
        None => println!("identical: {}", result.compared()),
        Some(d) => println!(
            "differs: first at {d}; {} of {} ticks differ in their frames, {} of {} rows in their outputs",
            result.ticks_differing, result.ticks, result.rows_differing, result.rows_compared
        ),
    }
    println!("wrote {} in {}", files.join(", "), out.display());
    match result.describe_difference() {
        Some(d) if !changed => Err(ReplayDiffers(d).into()),
        _ => Ok(()),
    }
}
