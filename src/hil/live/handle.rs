//! Answering requests: dispatch, speed and parameter changes, live faults.

use serde_json::{Value, json};

use super::{Live, LiveError, LiveEventKind, Request, lock};
use crate::hil::rt::link::{Action, Outcome};

use crate::hil::fault::{FaultDuration, TimedFault};
use crate::hil::faultlog::{BookEntry, text_of};
use crate::hil::rt::plant::SpeedOverride;
use crate::units::{Kind, parse_quantity};

/// Fastest speed `set-speed` accepts: the top of the `SpeedCommand` signal, so a live speed
/// is one a bus could also command.
pub const MAX_SPEED_KMH: f64 = 655.35;

/// The live overrides after `key = value`: `current` without `key`, then `key = value` (a
/// later change of a key replaces the earlier one).
pub fn overrides_with(
    current: &[(String, String)],
    key: &str,
    value: &str,
) -> Vec<(String, String)> {
    let mut all: Vec<(String, String)> =
        current.iter().filter(|(k, _)| k != key).cloned().collect();
    all.push((key.to_string(), value.to_string()));
    all
}

impl Live {
    /// Answer one request (the socket and the dashboard both come here).
    pub fn handle(&self, req: &Request) -> Value {
        match self.try_handle(req) {
            Ok(mut v) => {
                v["ok"] = json!(true);
                v
            }
            Err(e) => json!({"ok": false, "error": e.to_string()}),
        }
    }

    fn try_handle(&self, req: &Request) -> Result<Value, LiveError> {
        match req {
            Request::Status => Ok(self.status()),
            Request::Stats => Ok(self.statistics()),
            Request::SpeedSource { source } => {
                let o = match source.as_str() {
                    "config" => SpeedOverride::Config,
                    "bus" => SpeedOverride::Bus,
                    "constant" => SpeedOverride::Constant(self.stats.speed()),
                    other => {
                        return Err(LiveError::Invalid(format!(
                            "speed source `{other}`: expected config, bus or constant"
                        )));
                    }
                };
                self.set_speed(o)
            }
            Request::SetSpeed { speed } => {
                let v = parse_quantity(speed, Kind::Speed)
                    .map_err(|e| LiveError::Invalid(format!("speed `{speed}`: {e}")))?;
                if !(0.0..=MAX_SPEED_KMH / 3.6).contains(&v) {
                    return Err(LiveError::Invalid(format!(
                        "speed `{speed}`: must be within 0..={MAX_SPEED_KMH} km/h"
                    )));
                }
                self.set_speed(SpeedOverride::Constant(v))
            }
            Request::Set { key, value } => self.set(key, value),
            Request::RecordStart { dir } => {
                let r = lock(&self.recorder)
                    .clone()
                    .ok_or_else(|| LiveError::Unavailable("no recorder in this run".into()))?;
                let tick = self.request(Action::Ping)?.tick();
                let dir = r
                    .start(dir.as_deref(), tick)
                    .map_err(|e| LiveError::Invalid(e.to_string()))?;
                *lock(&self.recording) = Some(dir.clone());
                self.emit(tick, LiveEventKind::RecordStart { dir: dir.clone() });
                Ok(json!({"tick": tick, "dir": dir}))
            }
            Request::RecordStop => {
                let r = lock(&self.recorder)
                    .clone()
                    .ok_or_else(|| LiveError::Unavailable("no recorder in this run".into()))?;
                let tick = self.request(Action::Ping)?.tick();
                self.emit(tick, LiveEventKind::RecordStop);
                let dir = r
                    .stop(tick)
                    .map_err(|e| LiveError::Invalid(e.to_string()))?;
                *lock(&self.recording) = None;
                Ok(json!({"tick": tick, "dir": dir}))
            }
            Request::Mark { label } => {
                if label.len() > 1000 {
                    return Err(LiveError::Invalid(
                        "mark label longer than 1000 bytes".into(),
                    ));
                }
                let tick = self.request(Action::Ping)?.tick();
                self.emit(
                    tick,
                    LiveEventKind::Mark {
                        label: label.clone(),
                    },
                );
                Ok(json!({"tick": tick}))
            }
            Request::FaultStart { spec } => self.fault_start(spec),
            Request::FaultStop { id, all } => self.fault_stop(*id, *all),
            Request::Faults => Ok(self.faults_reply()),
        }
    }

    fn fault_start(&self, text: &str) -> Result<Value, LiveError> {
        let check = self.fault_check.as_ref().ok_or_else(|| {
            LiveError::Unavailable("live faults need the run's model (not in this run)".into())
        })?;
        let bad = |e: String| LiveError::Invalid(format!("fault `{text}`: {e}"));
        let t = TimedFault::parse(text).map_err(|e| bad(e.to_string()))?;
        if !matches!(t.start, crate::hil::fault::Start::Tick(0)) {
            return Err(bad(
                "a live fault starts at the next tick: leave out `at`/`at_tick`".into(),
            ));
        }
        check(&t.spec).map_err(|e| bad(e.to_string()))?;
        let duration_ticks = t.duration.map(|d| match d {
            FaultDuration::Ticks(n) => n,
            FaultDuration::Time(s) => ((s * self.info.rate_hz).round() as u64).max(1),
        });
        let (tick, slot) = match self.request(Action::FaultStart {
            spec: t.spec,
            duration_ticks,
        })? {
            Outcome::FaultStarted { tick, slot } => (tick, slot.map_err(|e| bad(e.into()))?),
            other => {
                return Err(bad(format!(
                    "unexpected answer from the loop at tick {}",
                    other.tick()
                )));
            }
        };
        let end = duration_ticks.map(|d| tick + d);
        let fault = text_of(t.spec, tick, end);
        self.faults.add(BookEntry {
            slot,
            start: tick,
            end,
            text: fault.clone(),
            live: true,
        });
        self.emit(
            tick,
            LiveEventKind::FaultStart {
                slot,
                fault: fault.clone(),
            },
        );
        Ok(json!({"tick": tick, "id": slot, "fault": fault}))
    }

    fn fault_stop(&self, id: Option<u8>, all: bool) -> Result<Value, LiveError> {
        let slot = match (id, all) {
            (Some(s), false) => Some(s),
            (None, true) => None,
            _ => {
                return Err(LiveError::Invalid(
                    "fault-stop: give either `id` (a fault's id) or `all`".into(),
                ));
            }
        };
        if slot.is_some_and(|s| s as usize >= crate::hil::fault::MAX_FAULTS) {
            return Err(LiveError::Invalid(format!(
                "fault id {}: ids are 0..{}",
                slot.unwrap_or_default(),
                crate::hil::fault::MAX_FAULTS
            )));
        }
        let (tick, stopped) = match self.request(Action::FaultStop(slot))? {
            Outcome::FaultStopped { tick, stopped } => (tick, stopped),
            other => (other.tick(), false),
        };
        if !stopped {
            return Err(LiveError::Invalid(format!(
                "fault id {}: no such fault active or scheduled",
                slot.unwrap_or_default()
            )));
        }
        let ended: Vec<String> = match slot {
            Some(s) => self
                .faults
                .stop(s, tick)
                .into_iter()
                .map(|e| e.text)
                .collect(),
            None => (0..crate::hil::fault::MAX_FAULTS as u8)
                .filter_map(|s| self.faults.stop(s, tick))
                .map(|e| e.text)
                .collect(),
        };
        self.emit(tick, LiveEventKind::FaultStop { slot });
        Ok(json!({"tick": tick, "stopped": ended}))
    }

    fn set_speed(&self, o: SpeedOverride) -> Result<Value, LiveError> {
        let tick = self.request(Action::Speed(o))?.tick();
        let (source, speed) = match o {
            SpeedOverride::Config => ("config", None),
            SpeedOverride::Bus => ("bus", None),
            SpeedOverride::Constant(v) => ("constant", Some(v)),
        };
        self.emit(
            tick,
            LiveEventKind::SpeedSource {
                source: source.into(),
                speed,
            },
        );
        Ok(json!({"tick": tick, "source": source, "speed_m_per_s": speed}))
    }

    fn set(&self, key: &str, value: &str) -> Result<Value, LiveError> {
        let v = self
            .validator
            .as_ref()
            .ok_or_else(|| LiveError::Unavailable("parameter changes need the config".into()))?;
        let all = overrides_with(&lock(&self.overrides), key, value);
        let params = v
            .validate(&all)
            .map_err(|e| LiveError::Invalid(e.to_string()))?;
        let tick = self.request(Action::Params(Box::new(params)))?.tick();
        *lock(&self.overrides) = all;
        self.emit(
            tick,
            LiveEventKind::Set {
                key: key.into(),
                value: value.into(),
            },
        );
        Ok(json!({"tick": tick, "key": key, "value": value}))
    }
}
