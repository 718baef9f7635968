//! The recording's inputs besides the frames: its fault timeline and its live requests.

use std::path::Path;

use super::ReplayError;
use crate::hil::fault::FaultTimeline;
use crate::hil::live;
use crate::hil::recording::Recording;
use crate::hil::rt::plant::{LiveParams, SpeedOverride};

/// A recorded live input (`events.csv`), applied at the boundary before tick `tick + 1`
/// the way the loop applied it ([`link::apply`]).
pub(super) enum LiveInput {
    /// `fault-start`: what, and for how many ticks.
    FaultStart(crate::hil::fault::FaultSpec, Option<u64>),
    /// `fault-stop`: a slot, or all.
    FaultStop(Option<u8>),
    /// `speed`: the speed source override.
    Speed(SpeedOverride),
    /// `set`: the live parameters the change gave (re-validated like the run did).
    Params(Box<LiveParams>),
}

/// Checks a recorded live `set` the way the run did (the CLI builds it from the
/// recording's config).
pub type SetValidator<'a> = &'a dyn live::ParamValidator;

/// Why a `speed` row's value was refused.
#[derive(Debug, thiserror::Error)]
enum SpeedRowError {
    #[error("`{0}` is not a speed in m/s (a finite number >= 0)")]
    NotASpeed(String),
    #[error("expected `config`, `bus` or `constant <speed> m/s`")]
    Form,
}

/// A `speed` row's value as `event_row` writes it: `config`, `bus` or `constant V m/s`.
fn parse_speed(value: &str) -> Result<SpeedOverride, SpeedRowError> {
    let words: Vec<&str> = value.split_whitespace().collect();
    match words.as_slice() {
        ["config"] => Ok(SpeedOverride::Config),
        ["bus"] => Ok(SpeedOverride::Bus),
        ["constant", v, "m/s"] => match v.parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 0.0 => Ok(SpeedOverride::Constant(v)),
            _ => Err(SpeedRowError::NotASpeed(v.to_string())),
        },
        _ => Err(SpeedRowError::Form),
    }
}

/// The recording's fault timeline (manifest) and its live inputs (`events.csv`, in tick
/// order; rows of one tick in file order). `set` rows are re-validated by `validate` in
/// order, each on top of the ones before it, as the control socket did.
pub(super) fn recorded_inputs(
    rec: &Recording,
    rate_hz: f64,
    validate: Option<SetValidator<'_>>,
) -> Result<(FaultTimeline, Vec<(u64, LiveInput)>), ReplayError> {
    use crate::hil::fault::{FaultDuration, TimedFault};
    let manifest = rec.dir.join(crate::hil::recording::files::MANIFEST);
    let events_file = rec.dir.join(crate::hil::recording::files::EVENTS);
    let err = |file: &Path, fault: &str, problem: String| ReplayError::Fault {
        file: file.display().to_string(),
        fault: fault.to_string(),
        problem,
    };
    let entries = rec
        .manifest
        .faults
        .iter()
        .map(|t| TimedFault::parse(t).map_err(|e| err(&manifest, t, e.to_string())))
        .collect::<Result<Vec<_>, _>>()?;
    let timeline = FaultTimeline::new(entries, rate_hz)
        .map_err(|e| err(&manifest, "faults", e.to_string()))?;
    let mut events = Vec::new();
    let mut overrides: Vec<(String, String)> = Vec::new();
    for e in &rec.events {
        let bad = |problem: String| ReplayError::Event {
            file: events_file.display().to_string(),
            tick: e.tick,
            kind: e.kind.clone(),
            value: e.value.clone(),
            problem,
        };
        match e.kind.as_str() {
            "fault-start" => {
                let t = TimedFault::parse(&e.value)
                    .map_err(|x| err(&events_file, &e.value, x.to_string()))?;
                let ticks = match t.duration {
                    None => None,
                    Some(FaultDuration::Ticks(n)) => Some(n),
                    Some(FaultDuration::Time(s)) => Some(((s * rate_hz).round() as u64).max(1)),
                };
                events.push((e.tick, LiveInput::FaultStart(t.spec, ticks)));
            }
            "fault-stop" => {
                let slot = match e.value.as_str() {
                    "all" => None,
                    v => Some(v.parse::<u8>().map_err(|_| {
                        err(&events_file, v, "expected a fault id or `all`".into())
                    })?),
                };
                events.push((e.tick, LiveInput::FaultStop(slot)));
            }
            "speed" => events.push((
                e.tick,
                LiveInput::Speed(parse_speed(&e.value).map_err(|x| bad(x.to_string()))?),
            )),
            "set" => {
                let (key, value) = e
                    .value
                    .split_once('=')
                    .map(|(k, v)| (k.trim(), v))
                    .filter(|(k, _)| !k.is_empty())
                    .ok_or_else(|| bad("expected KEY=VALUE".into()))?;
                let v = validate.ok_or_else(|| {
                    bad("a live parameter change is re-validated against the recording's config: replay it with `collector-hil replay` (or give `replay_with` a validator)".into())
                })?;
                let all = live::overrides_with(&overrides, key, value);
                let params = v.validate(&all).map_err(|e| bad(e.to_string()))?;
                overrides = all;
                events.push((e.tick, LiveInput::Params(Box::new(params))));
            }
            // Marks and recording start/stop change nothing in the plant.
            "mark" | "record-start" | "record-stop" => {}
            other => {
                return Err(bad(format!(
                    "unknown event kind `{other}` (expected set, speed, fault-start, fault-stop, mark, record-start or record-stop)"
                )));
            }
        }
    }
    events.sort_by_key(|e| e.0);
    Ok((timeline, events))
}
