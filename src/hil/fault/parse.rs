//! The fault parser (TOML tables and the `key=value` text form) and the text form back.

use std::fmt;

use super::*;
use crate::units::parse_quantity;

/// Reads keys off a table, remembering which were used so leftovers are refused.
struct Keys<'a> {
    table: &'a toml::Table,
    used: Vec<&'static str>,
}

impl<'a> Keys<'a> {
    fn get(&mut self, key: &'static str) -> Option<&'a toml::Value> {
        self.used.push(key);
        self.table.get(key)
    }

    fn string(&mut self, key: &'static str) -> Result<Option<&'a str>, FaultError> {
        match self.get(key) {
            None => Ok(None),
            Some(toml::Value::String(s)) => Ok(Some(s)),
            Some(v) => Err(FaultError::new(key, v, "must be a string")),
        }
    }

    fn required<T>(&self, key: &'static str, v: Option<T>) -> Result<T, FaultError> {
        v.ok_or_else(|| FaultError::new(key, "", "is required for this fault kind"))
    }

    fn int(&mut self, key: &'static str) -> Result<Option<i64>, FaultError> {
        match self.get(key) {
            None => Ok(None),
            Some(toml::Value::Integer(i)) => Ok(Some(*i)),
            Some(v) => Err(FaultError::new(key, v, "must be an integer")),
        }
    }

    fn non_negative(&mut self, key: &'static str) -> Result<Option<u64>, FaultError> {
        match self.int(key)? {
            Some(i) if i < 0 => Err(FaultError::new(key, i, "must not be negative")),
            i => Ok(i.map(|i| i as u64)),
        }
    }

    fn number(&mut self, key: &'static str) -> Result<Option<f64>, FaultError> {
        let v = match self.get(key) {
            None => return Ok(None),
            Some(toml::Value::Integer(i)) => *i as f64,
            Some(toml::Value::Float(f)) => *f,
            Some(v) => return Err(FaultError::new(key, v, "must be a number")),
        };
        if v.is_finite() {
            Ok(Some(v))
        } else {
            Err(FaultError::new(key, v, "must be finite"))
        }
    }

    fn quantity(&mut self, key: &'static str, kind: Kind) -> Result<Option<f64>, FaultError> {
        match self.get(key) {
            None => Ok(None),
            Some(toml::Value::String(s)) => parse_quantity(s, kind)
                .map(Some)
                .map_err(|e| FaultError::new(key, format!("\"{s}\""), e.to_string())),
            Some(v) => Err(FaultError::new(
                key,
                v,
                format!("needs a unit: {}, as a string", kind.describe()),
            )),
        }
    }

    /// A number in the signal's DBC unit, or a quantity string converted to it.
    fn signal_value(
        &mut self,
        key: &'static str,
        signal: SignalRef,
    ) -> Result<Option<f64>, FaultError> {
        match self.table.get(key) {
            Some(toml::Value::String(s)) => {
                self.used.push(key);
                let Some((kind, scale)) = signal.unit_scale() else {
                    return Err(FaultError::new(
                        key,
                        format!("\"{s}\""),
                        format!(
                            "give a plain number in {}'s unit `{}`",
                            signal,
                            signal.signal().unit
                        ),
                    ));
                };
                parse_quantity(s, kind)
                    .map(|v| Some(v * scale))
                    .map_err(|e| FaultError::new(key, format!("\"{s}\""), e.to_string()))
            }
            _ => self.number(key),
        }
    }

    fn signal(&mut self) -> Result<SignalRef, FaultError> {
        let s = self.string("signal")?;
        let s = self.required("signal", s)?;
        SignalRef::parse(s).ok_or_else(|| {
            FaultError::new(
                "signal",
                format!("\"{s}\""),
                "not a signal of PlantForces/PlantMotion/PlantRails/PlantStatus \
                 (write Message.Signal, e.g. PlantMotion.CollectorVel)",
            )
        })
    }

    fn message(&mut self) -> Result<Option<PlantMessage>, FaultError> {
        match self.string("message")? {
            None | Some("all") => Ok(None),
            Some(s) => PlantMessage::from_name(s).map(Some).ok_or_else(|| {
                FaultError::new(
                    "message",
                    format!("\"{s}\""),
                    "must be all, PlantForces, PlantMotion, PlantRails or PlantStatus",
                )
            }),
        }
    }

    fn spans(&mut self) -> Result<(i64, i64), FaultError> {
        let from = self.int("from_span")?.unwrap_or(0);
        let to = self.int("to_span")?.unwrap_or(from);
        if from < 0 {
            return Err(FaultError::new("from_span", from, "must not be negative"));
        }
        if to < from {
            return Err(FaultError::new(
                "to_span",
                to,
                "must not be below from_span",
            ));
        }
        Ok((from, to))
    }

    fn leftover(&self) -> Result<(), FaultError> {
        for k in self.table.keys() {
            if !self.used.contains(&k.as_str()) {
                return Err(FaultError::new(
                    k,
                    &self.table[k],
                    "unknown key for this fault kind (see docs/faults.md)",
                ));
            }
        }
        Ok(())
    }
}

impl TimedFault {
    /// From one TOML table (a scenario's `[[fault]]`): `kind`, the kind's keys, and
    /// `at`/`at_tick`, `for`/`for_ticks`. Unknown keys are refused.
    pub fn from_table(table: &toml::Table) -> Result<TimedFault, FaultError> {
        let mut k = Keys {
            table,
            used: Vec::new(),
        };
        let name = k.string("kind")?;
        let name = k.required("kind", name)?;
        let kind = FaultKind::from_name(name).ok_or_else(|| {
            let all: Vec<_> = FaultKind::ALL.iter().map(|k| k.name()).collect();
            FaultError::new(
                "kind",
                format!("\"{name}\""),
                format!("unknown fault kind; one of {}", all.join(", ")),
            )
        })?;
        let start = match (k.quantity("at", Kind::Time)?, k.non_negative("at_tick")?) {
            (Some(_), Some(_)) => {
                return Err(FaultError::new(
                    "at_tick",
                    "",
                    "give `at` or `at_tick`, not both",
                ));
            }
            (Some(t), None) if t < 0.0 => {
                return Err(FaultError::new("at", t, "must not be negative"));
            }
            (Some(t), None) => Start::Time(t),
            (None, t) => Start::Tick(t.unwrap_or(0)),
        };
        let duration = match (k.quantity("for", Kind::Time)?, k.non_negative("for_ticks")?) {
            (Some(_), Some(_)) => {
                return Err(FaultError::new(
                    "for_ticks",
                    "",
                    "give `for` or `for_ticks`, not both",
                ));
            }
            (Some(t), None) if t <= 0.0 => {
                return Err(FaultError::new("for", t, "must be greater than zero"));
            }
            (Some(t), None) => Some(FaultDuration::Time(t)),
            (None, Some(0)) => {
                return Err(FaultError::new("for_ticks", 0, "must be at least 1"));
            }
            (None, t) => t.map(FaultDuration::Ticks),
        };
        let spec = match kind {
            FaultKind::Drop => {
                let message = k.message()?;
                let every = k.non_negative("every")?.unwrap_or(1);
                if !(1..=u32::MAX as u64).contains(&every) {
                    return Err(FaultError::new("every", every, "must be at least 1"));
                }
                FaultSpec::Drop {
                    message,
                    every: every as u32,
                }
            }
            FaultKind::Delay => {
                let message = k.message()?;
                let ticks = k.non_negative("ticks")?;
                let ticks = k.required("ticks", ticks)?;
                if !(1..=MAX_DELAY_TICKS as u64).contains(&ticks) {
                    return Err(FaultError::new(
                        "ticks",
                        ticks,
                        format!("must be within 1..={MAX_DELAY_TICKS}"),
                    ));
                }
                FaultSpec::Delay {
                    message,
                    ticks: ticks as u32,
                }
            }
            FaultKind::Freeze => FaultSpec::Freeze {
                signal: k.signal()?,
            },
            FaultKind::Offset => {
                let signal = k.signal()?;
                let value = k.signal_value("value", signal)?;
                FaultSpec::Offset {
                    signal,
                    value: k.required("value", value)?,
                }
            }
            FaultKind::Scale => {
                let signal = k.signal()?;
                let factor = k.number("factor")?;
                FaultSpec::Scale {
                    signal,
                    factor: k.required("factor", factor)?,
                }
            }
            FaultKind::Noise => {
                let signal = k.signal()?;
                let sigma = k.signal_value("sigma", signal)?;
                let sigma = k.required("sigma", sigma)?;
                if sigma < 0.0 {
                    return Err(FaultError::new("sigma", sigma, "must not be negative"));
                }
                let seed = k.non_negative("seed")?.unwrap_or(0);
                FaultSpec::Noise {
                    signal,
                    sigma,
                    seed,
                }
            }
            FaultKind::ActuatorStuck => FaultSpec::ActuatorStuck,
            FaultKind::ActuatorPassive => FaultSpec::ActuatorPassive,
            FaultKind::Silence => FaultSpec::Silence,
            FaultKind::RailDefect => {
                let span = k.int("span")?.unwrap_or(0);
                if span < 0 {
                    return Err(FaultError::new("span", span, "must not be negative"));
                }
                let position = k.quantity("position", Kind::Length)?;
                let position = k.required("position", position)?;
                let height = k.quantity("height", Kind::Length)?;
                let height = k.required("height", height)?;
                let shape = match k.string("shape")? {
                    None | Some("step") => DefectShape::Step,
                    Some("kink") => DefectShape::Kink,
                    Some(s) => {
                        return Err(FaultError::new(
                            "shape",
                            format!("\"{s}\""),
                            "must be step or kink",
                        ));
                    }
                };
                let rails = match k.string("rail")? {
                    None | Some("both") => [true, true],
                    Some("upper") => [true, false],
                    Some("lower") => [false, true],
                    Some(s) => {
                        return Err(FaultError::new(
                            "rail",
                            format!("\"{s}\""),
                            "must be upper, lower or both",
                        ));
                    }
                };
                FaultSpec::RailDefect(RailDefect {
                    span,
                    position,
                    shape,
                    height,
                    rails,
                })
            }
            FaultKind::RailSag | FaultKind::SupportStiffness => {
                let (from_span, to_span) = k.spans()?;
                let factor = k.number("factor")?;
                let factor = k.required("factor", factor)?;
                if kind == FaultKind::RailSag {
                    if factor < 0.0 {
                        return Err(FaultError::new("factor", factor, "must not be negative"));
                    }
                    FaultSpec::RailSag {
                        from_span,
                        to_span,
                        factor,
                    }
                } else {
                    if factor <= 0.0 {
                        return Err(FaultError::new(
                            "factor",
                            factor,
                            "must be greater than zero",
                        ));
                    }
                    FaultSpec::SupportStiffness {
                        from_span,
                        to_span,
                        factor,
                    }
                }
            }
            FaultKind::SpeedSensor => {
                let mode = k.string("mode")?;
                let mode = match k.required("mode", mode)? {
                    "zero" => SpeedFault::Zero,
                    "stuck" => SpeedFault::Stuck,
                    "scale" => {
                        let f = k.number("factor")?;
                        SpeedFault::Scale(k.required("factor", f)?)
                    }
                    "value" => {
                        let v = k.signal_value("value", SignalRef::SPEED)?;
                        let v = k.required("value", v)?;
                        if v < 0.0 {
                            return Err(FaultError::new("value", v, "must not be negative"));
                        }
                        SpeedFault::Value(v)
                    }
                    s => {
                        return Err(FaultError::new(
                            "mode",
                            format!("\"{s}\""),
                            "must be zero, stuck, scale or value",
                        ));
                    }
                };
                FaultSpec::SpeedSensor(mode)
            }
        };
        k.leftover()?;
        Ok(TimedFault {
            start,
            duration,
            spec,
        })
    }

    /// From the text form: `KIND key=value …` with the TOML form's keys, e.g.
    /// `noise signal=PlantMotion.CollectorVel sigma=5 seed=7 at=2s for=1s`.
    /// A value that reads as an integer or a number is one; anything else is a string.
    pub fn parse(text: &str) -> Result<TimedFault, FaultError> {
        let mut words = text.split_whitespace();
        let kind = words
            .next()
            .ok_or_else(|| FaultError::new("", "", "empty fault description"))?;
        let mut table = toml::Table::new();
        table.insert("kind".into(), toml::Value::String(kind.into()));
        for w in words {
            let (key, value) = w.split_once('=').ok_or_else(|| {
                FaultError::new(
                    w,
                    "",
                    "expected key=value (no spaces inside a value: at=2s)",
                )
            })?;
            if key == "kind" || table.contains_key(key) {
                return Err(FaultError::new(key, value, "given twice"));
            }
            let v = if let Ok(i) = value.parse::<i64>() {
                toml::Value::Integer(i)
            } else if let Ok(f) = value.parse::<f64>() {
                toml::Value::Float(f)
            } else {
                toml::Value::String(value.to_string())
            };
            table.insert(key.to_string(), v);
        }
        TimedFault::from_table(&table)
    }
}

impl fmt::Display for TimedFault {
    /// The text form; [`TimedFault::parse`] reads it back to the same value.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.spec.kind().name())?;
        let msg = |m: &Option<PlantMessage>| match m {
            None => "all",
            Some(m) => m.message().name,
        };
        match self.spec {
            FaultSpec::Drop { message, every } => {
                write!(f, " message={} every={every}", msg(&message))?
            }
            FaultSpec::Delay { message, ticks } => {
                write!(f, " message={} ticks={ticks}", msg(&message))?
            }
            FaultSpec::Freeze { signal } => write!(f, " signal={signal}")?,
            FaultSpec::Offset { signal, value } => write!(f, " signal={signal} value={value:?}")?,
            FaultSpec::Scale { signal, factor } => write!(f, " signal={signal} factor={factor:?}")?,
            FaultSpec::Noise {
                signal,
                sigma,
                seed,
            } => write!(f, " signal={signal} sigma={sigma:?} seed={seed}")?,
            FaultSpec::ActuatorStuck | FaultSpec::ActuatorPassive | FaultSpec::Silence => {}
            FaultSpec::RailDefect(d) => {
                let shape = match d.shape {
                    DefectShape::Step => "step",
                    DefectShape::Kink => "kink",
                };
                let rail = match d.rails {
                    [true, false] => "upper",
                    [false, true] => "lower",
                    _ => "both",
                };
                write!(
                    f,
                    " span={} position={:?}m shape={shape} height={:?}m rail={rail}",
                    d.span, d.position, d.height
                )?
            }
            FaultSpec::RailSag {
                from_span,
                to_span,
                factor,
            }
            | FaultSpec::SupportStiffness {
                from_span,
                to_span,
                factor,
            } => write!(
                f,
                " from_span={from_span} to_span={to_span} factor={factor:?}"
            )?,
            FaultSpec::SpeedSensor(m) => match m {
                SpeedFault::Zero => write!(f, " mode=zero")?,
                SpeedFault::Stuck => write!(f, " mode=stuck")?,
                SpeedFault::Scale(k) => write!(f, " mode=scale factor={k:?}")?,
                SpeedFault::Value(v) => write!(f, " mode=value value={v:?}")?,
            },
        }
        match self.start {
            Start::Tick(t) => write!(f, " at_tick={t}")?,
            Start::Time(t) => write!(f, " at={t:?}s")?,
        }
        match self.duration {
            None => Ok(()),
            Some(FaultDuration::Ticks(n)) => write!(f, " for_ticks={n}"),
            Some(FaultDuration::Time(t)) => write!(f, " for={t:?}s"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_form_round_trips() {
        for text in [
            "drop message=PlantMotion every=3 at_tick=1000 for_ticks=500",
            "drop message=all every=1 at=2.0s",
            "delay message=PlantForces ticks=5 at=0.5s for=1.0s",
            "freeze signal=PlantMotion.CollectorVel at_tick=0",
            "offset signal=PlantMotion.CollectorDisp value=0.5 at_tick=10 for_ticks=10",
            "scale signal=PlantForces.BrushForceUpper factor=-1.0 at_tick=0",
            "noise signal=PlantMotion.CollectorVel sigma=5.0 seed=7 at=1.0s for=0.25s",
            "actuator-stuck at_tick=3",
            "actuator-passive at_tick=3 for_ticks=7",
            "silence at=1.0s for=0.1s",
            "rail-defect span=2 position=1.5m shape=kink height=0.002m rail=upper at_tick=0",
            "rail-sag from_span=1 to_span=3 factor=2.0 at_tick=0",
            "support-stiffness from_span=0 to_span=0 factor=0.5 at_tick=0",
            "speed-sensor mode=scale factor=1.1 at_tick=0",
            "speed-sensor mode=value value=100.0 at_tick=0",
        ] {
            let f = TimedFault::parse(text).unwrap_or_else(|e| panic!("{text}: {e}"));
            assert_eq!(f.to_string(), text);
            assert_eq!(TimedFault::parse(&f.to_string()).unwrap(), f);
        }
    }

    #[test]
    fn bad_faults_name_the_key() {
        let err = |t: &str| TimedFault::parse(t).unwrap_err();
        assert_eq!(err("wobble").key, "kind");
        assert_eq!(err("noise signal=Nope sigma=1").key, "signal");
        assert_eq!(err("noise signal=CollectorVel").key, "sigma");
        assert_eq!(err("delay ticks=65").key, "ticks");
        assert_eq!(err("drop every=0").key, "every");
        assert_eq!(err("drop at=2").key, "at");
        assert_eq!(err("drop colour=red").key, "colour");
        assert_eq!(err("rail-defect position=1m").key, "height");
        assert_eq!(
            err("rail-sag from_span=3 to_span=1 factor=2").key,
            "to_span"
        );
        // `Speed` is in PlantRails only among the plant's messages.
        assert!(TimedFault::parse("freeze signal=Speed").is_ok());
        assert_eq!(
            err("offset signal=CollectorAcc value=\"1mm\"").key,
            "value",
            "acceleration has no quantity kind"
        );
    }

    #[test]
    fn quantities_convert_to_the_signal_unit() {
        let f = TimedFault::parse("offset signal=CollectorDisp value=1in").unwrap();
        let FaultSpec::Offset { signal, value } = f.spec else {
            panic!("{f:?}")
        };
        assert_eq!(signal.to_string(), "PlantMotion.CollectorDisp");
        assert!((value - 25.4).abs() < 1e-12, "{value} mm");
    }
}
