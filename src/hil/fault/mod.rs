//! Fault insertion: what can go wrong between the plant and the controller under
//! test, on a timeline, applied by the plant inside its tick.
//!
//! A [`FaultSpec`] says what a fault does; a [`TimedFault`] adds when it starts and
//! how long it lasts. Faults come from three places through the same parser: a
//! scenario's `[[fault]]` tables ([`TimedFault::from_table`]), `run --fault '…'`
//! ([`TimedFault::parse`], the same keys as `key=value` words), and the live control
//! socket ([`FaultEngine::start`] / [`FaultEngine::stop`] between ticks).
//!
//! The engine is allocation-free after construction: specs are `Copy`, the slots and
//! the delay line are fixed arrays, the noise generator is a seeded xoshiro256++ per
//! fault (so a run is repeatable bit for bit). See `docs/faults.md`.

use std::fmt;

use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{RngCore, SeedableRng};

use crate::can::{
    self, Frame, Ids, Message, PLANT_FORCES, PLANT_MOTION, PLANT_RAILS, PLANT_STATUS,
};
pub use crate::model::{DefectShape, RailDefect};
use crate::model::{MAX_SPAN_CHANGES, ModelParams, SpanChange, rk4_stability_margin};
use crate::units::{Quantity as Kind, parse_quantity};

/// Most faults active at once (timeline and live together).
pub const MAX_FAULTS: usize = 32;
/// Most entries in a timeline; their slots are `0..n` in timeline order.
pub const MAX_TIMELINE: usize = 24;
/// Longest output delay, ticks.
pub const MAX_DELAY_TICKS: u32 = 64;

/// The kinds of fault; `bit()` is the kind's bit in [`FaultEngine::active_kinds`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum FaultKind {
    /// Drop output frames.
    Drop = 0,
    /// Delay output frames.
    Delay = 1,
    /// Hold a signal at its last value.
    Freeze = 2,
    /// Add a constant to a signal.
    Offset = 3,
    /// Multiply a signal.
    Scale = 4,
    /// Add seeded Gaussian noise to a signal.
    Noise = 5,
    /// The damper actuator holds its last force.
    ActuatorStuck = 6,
    /// The damper actuator is cut: passive, no force.
    ActuatorPassive = 7,
    /// Nothing sent, nothing received.
    Silence = 8,
    /// A step or kink in rail height.
    RailDefect = 9,
    /// Rail sag changed over a range of spans.
    RailSag = 10,
    /// Support (span) stiffness changed over a range of spans.
    SupportStiffness = 11,
    /// The `Speed` signal the controller reads is wrong.
    SpeedSensor = 12,
}

impl FaultKind {
    /// Every kind, in bit order.
    pub const ALL: [FaultKind; 13] = [
        FaultKind::Drop,
        FaultKind::Delay,
        FaultKind::Freeze,
        FaultKind::Offset,
        FaultKind::Scale,
        FaultKind::Noise,
        FaultKind::ActuatorStuck,
        FaultKind::ActuatorPassive,
        FaultKind::Silence,
        FaultKind::RailDefect,
        FaultKind::RailSag,
        FaultKind::SupportStiffness,
        FaultKind::SpeedSensor,
    ];

    /// The name in the text and TOML forms.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Drop => "drop",
            FaultKind::Delay => "delay",
            FaultKind::Freeze => "freeze",
            FaultKind::Offset => "offset",
            FaultKind::Scale => "scale",
            FaultKind::Noise => "noise",
            FaultKind::ActuatorStuck => "actuator-stuck",
            FaultKind::ActuatorPassive => "actuator-passive",
            FaultKind::Silence => "silence",
            FaultKind::RailDefect => "rail-defect",
            FaultKind::RailSag => "rail-sag",
            FaultKind::SupportStiffness => "support-stiffness",
            FaultKind::SpeedSensor => "speed-sensor",
        }
    }

    /// This kind's bit.
    pub fn bit(self) -> u32 {
        1 << self as u32
    }

    /// Which `PlantStatus` fault bit reports it.
    pub fn category(self) -> Category {
        match self {
            FaultKind::Drop | FaultKind::Delay | FaultKind::Silence => Category::Frames,
            FaultKind::Freeze
            | FaultKind::Offset
            | FaultKind::Scale
            | FaultKind::Noise
            | FaultKind::SpeedSensor => Category::Signal,
            FaultKind::ActuatorStuck | FaultKind::ActuatorPassive => Category::Actuator,
            FaultKind::RailDefect | FaultKind::RailSag | FaultKind::SupportStiffness => {
                Category::Rail
            }
        }
    }

    fn from_name(s: &str) -> Option<FaultKind> {
        FaultKind::ALL.into_iter().find(|k| k.name() == s)
    }
}

/// The four `PlantStatus` fault bits (`FaultFrames`, `FaultSignal`, `FaultActuator`, `FaultRail`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    /// Output frames dropped, delayed, or the bus silenced.
    Frames = 0,
    /// An output signal falsified.
    Signal = 1,
    /// The damper actuator stuck or cut.
    Actuator = 2,
    /// The rail changed.
    Rail = 3,
}

/// Category bits of a kind mask: bit 0 frames, 1 signal, 2 actuator, 3 rail.
pub fn categories(kinds: u32) -> u8 {
    let mut c = 0u8;
    for k in FaultKind::ALL {
        if kinds & k.bit() != 0 {
            c |= 1 << k.category() as u8;
        }
    }
    c
}

/// The plant's output messages, in the order the plant's tick writes them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlantMessage {
    /// `PlantForces`.
    Forces = 0,
    /// `PlantMotion`.
    Motion = 1,
    /// `PlantRails`.
    Rails = 2,
    /// `PlantStatus`.
    Status = 3,
}

const OUTPUT: [(PlantMessage, Message); 4] = [
    (PlantMessage::Forces, PLANT_FORCES),
    (PlantMessage::Motion, PLANT_MOTION),
    (PlantMessage::Rails, PLANT_RAILS),
    (PlantMessage::Status, PLANT_STATUS),
];

impl PlantMessage {
    /// The contract's message.
    pub fn message(self) -> &'static Message {
        &OUTPUT[self as usize].1
    }

    /// Its id under `ids`.
    pub fn id(self, ids: &Ids) -> u16 {
        match self {
            PlantMessage::Forces => ids.plant_forces,
            PlantMessage::Motion => ids.plant_motion,
            PlantMessage::Rails => ids.plant_rails,
            PlantMessage::Status => ids.plant_status,
        }
    }

    fn from_name(s: &str) -> Option<PlantMessage> {
        OUTPUT.iter().find(|(_, m)| m.name == s).map(|(p, _)| *p)
    }

    fn of_id(id: u16, ids: &Ids) -> Option<PlantMessage> {
        OUTPUT.iter().map(|(p, _)| *p).find(|p| p.id(ids) == id)
    }
}

/// One signal of a plant output message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SignalRef {
    /// The message.
    pub message: PlantMessage,
    /// Index into the message's signal table.
    pub index: u8,
}

impl SignalRef {
    /// `PlantRails.Speed`, the speed the controller reads.
    pub const SPEED: SignalRef = SignalRef {
        message: PlantMessage::Rails,
        index: 3,
    };

    /// The contract's signal.
    pub fn signal(self) -> &'static can::Signal {
        &self.message.message().signals[self.index as usize]
    }

    /// `Message.Signal`, or a signal name unique among the plant's messages.
    pub fn parse(s: &str) -> Option<SignalRef> {
        let find = |m: PlantMessage, name: &str| {
            m.message()
                .signals
                .iter()
                .position(|x| x.name == name)
                .map(|i| SignalRef {
                    message: m,
                    index: i as u8,
                })
        };
        if let Some((m, sig)) = s.split_once('.') {
            return find(PlantMessage::from_name(m)?, sig);
        }
        let mut hits = OUTPUT.iter().filter_map(|(p, _)| find(*p, s));
        let first = hits.next()?;
        hits.next().is_none().then_some(first)
    }

    /// Physical units per SI unit, and the SI kind, for a quantity string on this signal.
    fn unit_scale(self) -> Option<(Kind, f64)> {
        match self.signal().unit {
            "mm" => Some((Kind::Length, 1e3)),
            "mm/s" => Some((Kind::Speed, 1e3)),
            "km/h" => Some((Kind::Speed, 3.6)),
            "N" => Some((Kind::Force, 1.0)),
            _ => None,
        }
    }
}

impl fmt::Display for SignalRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}", self.message.message().name, self.signal().name)
    }
}

/// What a speed-sensor fault does to `PlantRails.Speed`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SpeedFault {
    /// Reads zero.
    Zero,
    /// Holds its last value.
    Stuck,
    /// Reads `factor ×` the true speed (e.g. a wrong wheel diameter).
    Scale(f64),
    /// Reads a fixed speed, km/h.
    Value(f64),
}

/// What a fault does (no timing). `Copy`: no heap, safe to move into the real-time loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FaultSpec {
    /// Drop output frames: of one message or all, every `every`-th (1: every one).
    Drop {
        /// One message, or all when `None`.
        message: Option<PlantMessage>,
        /// Drop every this many-th frame of the selection.
        every: u32,
    },
    /// Delay output frames of one message or all by `ticks`.
    Delay {
        /// One message, or all when `None`.
        message: Option<PlantMessage>,
        /// Delay, ticks (1..=64).
        ticks: u32,
    },
    /// Hold a signal at its value of the tick before the fault started.
    Freeze {
        /// The signal.
        signal: SignalRef,
    },
    /// Add `value` (the signal's DBC unit) to a signal.
    Offset {
        /// The signal.
        signal: SignalRef,
        /// Offset, in the signal's unit.
        value: f64,
    },
    /// Multiply a signal by `factor`.
    Scale {
        /// The signal.
        signal: SignalRef,
        /// Factor.
        factor: f64,
    },
    /// Add Gaussian noise of standard deviation `sigma` (the signal's unit), seeded.
    Noise {
        /// The signal.
        signal: SignalRef,
        /// Standard deviation, in the signal's unit.
        sigma: f64,
        /// Seed of the fault's generator.
        seed: u64,
    },
    /// The damper actuator holds its last force (or coefficient), ignoring commands.
    ActuatorStuck,
    /// The damper actuator is cut: passive damping, no force, ignoring commands.
    ActuatorPassive,
    /// The bus goes silent both ways: nothing sent, every received frame discarded.
    Silence,
    /// A step or kink in rail height.
    RailDefect(RailDefect),
    /// The rail sag at span entry is `factor ×` the static sag for spans `from..=to`.
    RailSag {
        /// First span.
        from_span: i64,
        /// Last span.
        to_span: i64,
        /// Factor on the span-entry modal amplitudes.
        factor: f64,
    },
    /// The span stiffness (modal `ω²`) is `factor ×` nominal for spans `from..=to`.
    SupportStiffness {
        /// First span.
        from_span: i64,
        /// Last span.
        to_span: i64,
        /// Factor on the modal stiffness.
        factor: f64,
    },
    /// The speed sensor reading the controller sees (`PlantRails.Speed`) is wrong.
    SpeedSensor(SpeedFault),
}

impl FaultSpec {
    /// The fault's kind.
    pub fn kind(&self) -> FaultKind {
        match self {
            FaultSpec::Drop { .. } => FaultKind::Drop,
            FaultSpec::Delay { .. } => FaultKind::Delay,
            FaultSpec::Freeze { .. } => FaultKind::Freeze,
            FaultSpec::Offset { .. } => FaultKind::Offset,
            FaultSpec::Scale { .. } => FaultKind::Scale,
            FaultSpec::Noise { .. } => FaultKind::Noise,
            FaultSpec::ActuatorStuck => FaultKind::ActuatorStuck,
            FaultSpec::ActuatorPassive => FaultKind::ActuatorPassive,
            FaultSpec::Silence => FaultKind::Silence,
            FaultSpec::RailDefect(_) => FaultKind::RailDefect,
            FaultSpec::RailSag { .. } => FaultKind::RailSag,
            FaultSpec::SupportStiffness { .. } => FaultKind::SupportStiffness,
            FaultSpec::SpeedSensor(_) => FaultKind::SpeedSensor,
        }
    }

    /// Checks that need the model: the defect position within the span, and a stiffness
    /// factor the RK4 step `h` (s) stays stable with. Not for the tick (it allocates):
    /// call it where the fault is accepted (parsing a timeline, the control socket).
    /// With `window_model` (issue 11's window of spans) sag and stiffness changes are
    /// refused: that model precomputes its modes.
    pub fn check_against(
        &self,
        model: &ModelParams,
        h: f64,
        window_model: bool,
    ) -> Result<(), FaultError> {
        let kind = self.kind();
        if window_model && matches!(kind, FaultKind::RailSag | FaultKind::SupportStiffness) {
            return Err(FaultError::new(
                "kind",
                kind.name(),
                "sag and support-stiffness faults need the report model \
                 (rail_model.kind = \"report\"): the window model precomputes its modes",
            ));
        }
        match self {
            FaultSpec::RailDefect(d) if !(0.0..=model.span).contains(&d.position) => {
                Err(FaultError::new(
                    "position",
                    format!("{:?}m", d.position),
                    format!("must be within the span, 0..={} m", model.span),
                ))
            }
            FaultSpec::SupportStiffness { factor, .. } if *factor > 1.0 => {
                let mut stiff = model.clone();
                for r in &mut stiff.rails {
                    r.omega1 *= factor.sqrt();
                }
                let m = rk4_stability_margin(&stiff, h);
                if m < 1.0 {
                    Err(FaultError::new(
                        "factor",
                        factor,
                        format!(
                            "makes the rail too stiff for the RK4 step (stability margin {m:.2}): \
                             lower the factor, or raise the rate or integrator.substeps"
                        ),
                    ))
                } else {
                    Ok(())
                }
            }
            _ => Ok(()),
        }
    }
}

/// When a fault starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    /// At this plant tick (the tick whose step starts at `tick / rate`).
    Tick(u64),
    /// At this plant time, s (rounded to the nearest tick).
    Time(f64),
}

/// How long a fault lasts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Duration {
    /// Ticks.
    Ticks(u64),
    /// Seconds (rounded to the nearest tick).
    Time(f64),
}

/// A fault with its start and duration (`None`: until stopped or the run ends).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedFault {
    /// Start.
    pub start: Start,
    /// Duration.
    pub duration: Option<Duration>,
    /// What it does.
    pub spec: FaultSpec,
}

/// A fault description that cannot be used, naming the key and its value.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}", self.show())]
pub struct FaultError {
    /// The key (empty for the whole fault).
    pub key: String,
    /// The value as written.
    pub value: String,
    /// What is wrong.
    pub problem: String,
}

impl FaultError {
    fn new(key: &str, value: impl fmt::Display, problem: impl Into<String>) -> FaultError {
        FaultError {
            key: key.to_string(),
            value: value.to_string(),
            problem: problem.into(),
        }
    }

    fn show(&self) -> String {
        match (self.key.is_empty(), self.value.is_empty()) {
            (true, _) => self.problem.clone(),
            (false, true) => format!("`{}`: {}", self.key, self.problem),
            (false, false) => format!("`{}` = {}: {}", self.key, self.value, self.problem),
        }
    }
}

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
            (Some(t), None) => Some(Duration::Time(t)),
            (None, Some(0)) => {
                return Err(FaultError::new("for_ticks", 0, "must be at least 1"));
            }
            (None, t) => t.map(Duration::Ticks),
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
            Some(Duration::Ticks(n)) => write!(f, " for_ticks={n}"),
            Some(Duration::Time(t)) => write!(f, " for={t:?}s"),
        }
    }
}

/// A fault resolved to ticks: active for ticks `start..end`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Resolved {
    start: u64,
    end: Option<u64>,
    spec: FaultSpec,
}

fn ticks_of(seconds: f64, rate_hz: f64) -> u64 {
    (seconds * rate_hz).round() as u64
}

/// A validated fault timeline for one tick rate.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct FaultTimeline {
    entries: Vec<TimedFault>,
    resolved: Vec<Resolved>,
}

impl FaultTimeline {
    /// Resolve `entries` to ticks at `rate_hz`, keeping their order (entry `i` is slot `i`).
    /// Refuses more than [`MAX_TIMELINE`] entries and two `delay`s that overlap.
    pub fn new(entries: Vec<TimedFault>, rate_hz: f64) -> Result<FaultTimeline, FaultError> {
        if entries.len() > MAX_TIMELINE {
            return Err(FaultError::new(
                "fault",
                entries.len(),
                format!("at most {MAX_TIMELINE} faults in a timeline"),
            ));
        }
        let resolved: Vec<Resolved> = entries
            .iter()
            .map(|e| {
                let start = match e.start {
                    Start::Tick(t) => t,
                    Start::Time(t) => ticks_of(t, rate_hz),
                };
                let end = e.duration.map(|d| {
                    start
                        + match d {
                            Duration::Ticks(n) => n,
                            Duration::Time(t) => ticks_of(t, rate_hz).max(1),
                        }
                });
                Resolved {
                    start,
                    end,
                    spec: e.spec,
                }
            })
            .collect();
        let span_faults = entries
            .iter()
            .filter(|e| {
                matches!(
                    e.spec.kind(),
                    FaultKind::RailSag | FaultKind::SupportStiffness
                )
            })
            .count();
        if span_faults > MAX_SPAN_CHANGES {
            return Err(FaultError::new(
                "fault",
                span_faults,
                format!(
                    "at most {MAX_SPAN_CHANGES} rail-sag/support-stiffness faults in a timeline"
                ),
            ));
        }
        let delays: Vec<(usize, &Resolved)> = resolved
            .iter()
            .enumerate()
            .filter(|(_, r)| r.spec.kind() == FaultKind::Delay)
            .collect();
        for (n, (i, a)) in delays.iter().enumerate() {
            for (j, b) in &delays[n + 1..] {
                let overlap =
                    a.start < b.end.unwrap_or(u64::MAX) && b.start < a.end.unwrap_or(u64::MAX);
                if overlap {
                    return Err(FaultError::new(
                        "fault",
                        format!("{} and {}", i + 1, j + 1),
                        "two delay faults overlap in time; one delay line at a time",
                    ));
                }
            }
        }
        Ok(FaultTimeline { entries, resolved })
    }

    /// The entries as given (for a recording's manifest).
    pub fn entries(&self) -> &[TimedFault] {
        &self.entries
    }

    /// Whether it has no entries.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Start tick and end tick (exclusive, `None`: open) of entry `i`.
    pub fn ticks(&self, i: usize) -> Option<(u64, Option<u64>)> {
        self.resolved.get(i).map(|r| (r.start, r.end))
    }
}

/// A slot in the engine: index `0..MAX_FAULTS`.
pub type FaultSlot = u8;

#[derive(Clone, Debug)]
struct Active {
    spec: FaultSpec,
    start: u64,
    end: Option<u64>,
    /// Whether it was live-started (live slots are freed when they end).
    live: bool,
    /// Running this tick.
    on: bool,
    rng: Xoshiro256PlusPlus,
    /// Frozen raw bits (freeze, stuck speed sensor).
    frozen: Option<u64>,
    /// Frames of the selection seen (drop every k-th).
    seen: u64,
}

/// Which actuator fault applies this tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActuatorFault {
    /// None.
    None,
    /// Hold the last force (or coefficient).
    Stuck,
    /// Cut: passive, no force.
    Passive,
}

/// Counts of what the faults did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct FaultCounters {
    /// Output frames dropped (drop, silence).
    pub tx_dropped: u64,
    /// Delayed frames discarded when their delay fault ended.
    pub tx_delay_discarded: u64,
    /// Received frames discarded (silence).
    pub rx_dropped: u64,
    /// Falsified signals the codec had to saturate.
    pub signal_saturations: u64,
    /// Fault starts (timeline and live).
    pub started: u64,
}

const DELAY_LEN: usize = MAX_DELAY_TICKS as usize + 1;

/// The fault engine: the plant calls it inside its tick. No allocation after `new`.
pub struct FaultEngine {
    ids: Ids,
    timeline: FaultTimeline,
    slots: [Option<Active>; MAX_FAULTS],
    active_slots: u32,
    active_kinds: u32,
    delay: [[Option<Frame>; 4]; DELAY_LEN],
    /// Each output message's data before faults, last tick (for freeze).
    last: [Option<[u8; 8]>; 4],
    counters: FaultCounters,
    rail_changed: bool,
}

impl FaultEngine {
    /// An engine with no faults for a plant sending under `ids`.
    pub fn new(ids: Ids) -> FaultEngine {
        FaultEngine {
            ids,
            timeline: FaultTimeline::default(),
            slots: [const { None }; MAX_FAULTS],
            active_slots: 0,
            active_kinds: 0,
            delay: [[None; 4]; DELAY_LEN],
            last: [None; 4],
            counters: FaultCounters::default(),
            rail_changed: false,
        }
    }

    /// Replace the timeline (before the run; its entries take slots `0..n`).
    pub fn set_timeline(&mut self, timeline: FaultTimeline) {
        for (i, r) in timeline.resolved.iter().enumerate() {
            self.slots[i] = Some(Active::new(r.spec, r.start, r.end, false));
        }
        for s in &mut self.slots[timeline.resolved.len()..MAX_TIMELINE] {
            *s = None;
        }
        self.timeline = timeline;
    }

    /// The timeline.
    pub fn timeline(&self) -> &FaultTimeline {
        &self.timeline
    }

    /// Start a fault at the next tick (`now` is the plant's tick count, [`crate::plant::Plant::ticks`]),
    /// for `duration_ticks` or until stopped. Call between ticks; does not allocate.
    pub fn start(
        &mut self,
        now: u64,
        spec: FaultSpec,
        duration_ticks: Option<u64>,
    ) -> Result<FaultSlot, &'static str> {
        if spec.kind() == FaultKind::Delay
            && self
                .slots
                .iter()
                .flatten()
                .any(|a| a.spec.kind() == FaultKind::Delay && a.end.is_none_or(|e| e > now))
        {
            return Err("a delay fault is already active or scheduled (one delay line at a time)");
        }
        if duration_ticks == Some(0) {
            return Err("duration must be at least one tick");
        }
        let free = (MAX_TIMELINE..MAX_FAULTS)
            .find(|&i| self.slots[i].is_none())
            .ok_or("all 8 live fault slots are in use")?;
        self.slots[free] = Some(Active::new(
            spec,
            now,
            duration_ticks.map(|d| now + d),
            true,
        ));
        Ok(free as FaultSlot)
    }

    /// Stop the fault in `slot` from the next tick (a timeline fault does not come back).
    /// Returns whether there was one.
    pub fn stop(&mut self, now: u64, slot: FaultSlot) -> bool {
        match self.slots.get_mut(slot as usize) {
            Some(Some(a)) if a.end.is_none_or(|e| e > now) => {
                a.end = Some(now.max(a.start));
                true
            }
            _ => false,
        }
    }

    /// Stop every fault from the next tick.
    pub fn stop_all(&mut self, now: u64) {
        for s in 0..MAX_FAULTS {
            self.stop(now, s as FaultSlot);
        }
    }

    /// Bit `i` set: slot `i` active in the last tick.
    pub fn active_slots(&self) -> u32 {
        self.active_slots
    }

    /// Bit `kind as u32` set: a fault of that kind active in the last tick.
    pub fn active_kinds(&self) -> u32 {
        self.active_kinds
    }

    /// The fault in `slot`, its start tick and end tick, if any.
    pub fn slot(&self, slot: FaultSlot) -> Option<(FaultSpec, u64, Option<u64>)> {
        self.slots
            .get(slot as usize)
            .and_then(|a| a.as_ref())
            .map(|a| (a.spec, a.start, a.end))
    }

    /// What the faults did so far.
    pub fn counters(&self) -> &FaultCounters {
        &self.counters
    }

    /// At the start of tick `tick`: switch faults on and off. Returns whether a rail fault
    /// changed (the plant then refreshes the model's hooks).
    pub fn begin_tick(&mut self, tick: u64) -> bool {
        let mut slots = 0u32;
        let mut kinds = 0u32;
        self.rail_changed = false;
        for i in 0..MAX_FAULTS {
            let Some(a) = self.slots[i].as_mut() else {
                continue;
            };
            let on = tick >= a.start && a.end.is_none_or(|e| tick < e);
            if on != a.on {
                a.on = on;
                if a.spec.kind().category() == Category::Rail {
                    self.rail_changed = true;
                }
                if on {
                    self.counters.started += 1;
                    a.restart();
                    if a.spec.kind() == FaultKind::Delay {
                        self.delay = [[None; 4]; DELAY_LEN];
                    }
                } else if a.spec.kind() == FaultKind::Delay {
                    let left = self.delay.iter().flatten().flatten().count() as u64;
                    self.counters.tx_delay_discarded += left;
                    self.delay = [[None; 4]; DELAY_LEN];
                }
            }
            if on {
                slots |= 1 << i;
                kinds |= a.spec.kind().bit();
            } else if a.live && a.end.is_some_and(|e| tick >= e) {
                self.slots[i] = None;
            }
        }
        self.active_slots = slots;
        self.active_kinds = kinds;
        self.rail_changed
    }

    fn running(&self) -> impl Iterator<Item = &Active> {
        self.slots.iter().flatten().filter(|a| a.on)
    }

    /// Whether a frame received before tick `tick` reaches the plant (not while the bus
    /// is silenced at that tick).
    pub fn admit_rx(&mut self, tick: u64) -> bool {
        let silent = self.slots.iter().flatten().any(|a| {
            a.spec.kind() == FaultKind::Silence && tick >= a.start && a.end.is_none_or(|e| tick < e)
        });
        if silent {
            self.counters.rx_dropped += 1;
        }
        !silent
    }

    /// The actuator fault this tick (passive wins over stuck).
    pub fn actuator(&self) -> ActuatorFault {
        if self.active_kinds & FaultKind::ActuatorPassive.bit() != 0 {
            ActuatorFault::Passive
        } else if self.active_kinds & FaultKind::ActuatorStuck.bit() != 0 {
            ActuatorFault::Stuck
        } else {
            ActuatorFault::None
        }
    }

    /// The active rail defect (the first by slot), if any.
    pub fn rail_defect(&self) -> Option<RailDefect> {
        self.running().find_map(|a| match a.spec {
            FaultSpec::RailDefect(d) => Some(d),
            _ => None,
        })
    }

    /// The active sag and stiffness faults as the model's span changes (at most
    /// [`MAX_SPAN_CHANGES`]; the count written into `out` is returned).
    pub fn span_changes(&self, out: &mut [SpanChange; MAX_SPAN_CHANGES]) -> usize {
        let mut n = 0;
        for a in self.running() {
            let change = match a.spec {
                FaultSpec::RailSag {
                    from_span,
                    to_span,
                    factor,
                } => SpanChange {
                    from: from_span,
                    to: to_span,
                    sag: factor,
                    stiffness: 1.0,
                },
                FaultSpec::SupportStiffness {
                    from_span,
                    to_span,
                    factor,
                } => SpanChange {
                    from: from_span,
                    to: to_span,
                    sag: 1.0,
                    stiffness: factor,
                },
                _ => continue,
            };
            if n < MAX_SPAN_CHANGES {
                out[n] = change;
                n += 1;
            }
        }
        n
    }

    /// Apply the output faults to this tick's frames (slot `k` holds message `k` or nothing):
    /// signals falsified, then drops, then the delay line, then silence.
    pub fn apply_tx(&mut self, tick: u64, frames: &mut [Option<Frame>; 4]) {
        let ids = self.ids;
        // Remember each message's clean data (freeze holds the value before the fault).
        let mut clean: [Option<[u8; 8]>; 4] = [None; 4];
        for f in frames.iter().flatten() {
            if let Some(m) = PlantMessage::of_id(f.id, &ids) {
                clean[m as usize] = Some(f.data);
            }
        }
        if self.active_kinds == 0 {
            self.remember(&clean);
            return;
        }
        let last = self.last;
        let mut saturations = 0u64;
        let mut dropped = 0u64;
        for a in self.slots.iter_mut().flatten().filter(|a| a.on) {
            let (signal, op) = match a.spec {
                FaultSpec::Freeze { signal } => (signal, SignalOp::Freeze),
                FaultSpec::Offset { signal, value } => (signal, SignalOp::Add(value)),
                FaultSpec::Scale { signal, factor } => (signal, SignalOp::Mul(factor)),
                FaultSpec::Noise { signal, sigma, .. } => {
                    (signal, SignalOp::Add(sigma * gaussian(&mut a.rng)))
                }
                FaultSpec::SpeedSensor(m) => (
                    SignalRef::SPEED,
                    match m {
                        SpeedFault::Zero => SignalOp::Set(0.0),
                        SpeedFault::Stuck => SignalOp::Freeze,
                        SpeedFault::Scale(k) => SignalOp::Mul(k),
                        SpeedFault::Value(v) => SignalOp::Set(v),
                    },
                ),
                _ => continue,
            };
            let m = signal.message as usize;
            let Some(f) = frames
                .iter_mut()
                .flatten()
                .find(|f| f.id == signal.message.id(&ids))
            else {
                continue;
            };
            let s = signal.signal();
            match op {
                SignalOp::Freeze => {
                    let raw = *a
                        .frozen
                        .get_or_insert_with(|| raw_bits(s, &last[m].unwrap_or(f.data)));
                    set_raw(s, &mut f.data, raw);
                }
                SignalOp::Add(x) => {
                    saturations += can::encode(s, can::decode(s, &f.data) + x, &mut f.data) as u64
                }
                SignalOp::Mul(x) => {
                    saturations += can::encode(s, can::decode(s, &f.data) * x, &mut f.data) as u64
                }
                SignalOp::Set(x) => saturations += can::encode(s, x, &mut f.data) as u64,
            }
        }
        for a in self.slots.iter_mut().flatten().filter(|a| a.on) {
            if let FaultSpec::Drop { message, every } = a.spec {
                for slot in frames.iter_mut() {
                    let Some(f) = slot else { continue };
                    if message.is_some_and(|m| m.id(&ids) != f.id) {
                        continue;
                    }
                    a.seen += 1;
                    if a.seen.is_multiple_of(every as u64) {
                        *slot = None;
                        dropped += 1;
                    }
                }
            }
        }
        let delay = self.running().find_map(|a| match a.spec {
            FaultSpec::Delay { message, ticks } => Some((message, ticks)),
            _ => None,
        });
        if let Some((message, n)) = delay {
            let now = (tick % DELAY_LEN as u64) as usize;
            let then = ((tick + DELAY_LEN as u64 - n as u64) % DELAY_LEN as u64) as usize;
            for (k, slot) in frames.iter_mut().enumerate() {
                let selected = match message {
                    None => true,
                    Some(m) => m as usize == k,
                };
                if selected {
                    self.delay[now][k] = slot.take();
                    *slot = self.delay[then][k].take();
                }
            }
        }
        if self.active_kinds & FaultKind::Silence.bit() != 0 {
            for slot in frames.iter_mut() {
                dropped += slot.take().is_some() as u64;
            }
        }
        self.counters.signal_saturations += saturations;
        self.counters.tx_dropped += dropped;
        self.remember(&clean);
    }

    fn remember(&mut self, clean: &[Option<[u8; 8]>; 4]) {
        for (l, c) in self.last.iter_mut().zip(clean) {
            if c.is_some() {
                *l = *c;
            }
        }
    }
}

#[derive(Clone, Copy)]
enum SignalOp {
    Freeze,
    Add(f64),
    Mul(f64),
    Set(f64),
}

impl Active {
    fn new(spec: FaultSpec, start: u64, end: Option<u64>, live: bool) -> Active {
        let seed = match spec {
            FaultSpec::Noise { seed, .. } => seed,
            _ => 0,
        };
        Active {
            spec,
            start,
            end,
            live,
            on: false,
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            frozen: None,
            seen: 0,
        }
    }

    /// Fresh per-run state when the fault switches on (a restarted fault repeats itself).
    fn restart(&mut self) {
        *self = Active {
            on: true,
            ..Active::new(self.spec, self.start, self.end, self.live)
        };
    }
}

/// One standard normal deviate (Box–Muller, one of the pair: two uniforms per draw keep
/// the stream position a function of the tick count alone).
fn gaussian(rng: &mut Xoshiro256PlusPlus) -> f64 {
    let unit = |x: u64| ((x >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64);
    let u1 = unit(rng.next_u64());
    let u2 = unit(rng.next_u64());
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn raw_bits(s: &can::Signal, data: &[u8; 8]) -> u64 {
    let word = u64::from_le_bytes(*data);
    (word >> s.start) & mask(s.len)
}

fn set_raw(s: &can::Signal, data: &mut [u8; 8], raw: u64) {
    let word = u64::from_le_bytes(*data);
    let m = mask(s.len) << s.start;
    *data = ((word & !m) | ((raw << s.start) & m)).to_le_bytes();
}

fn mask(len: u8) -> u64 {
    if len >= 64 {
        u64::MAX
    } else {
        (1u64 << len) - 1
    }
}

/// The category bits (`FaultFrames`, `FaultSignal`, `FaultActuator`, `FaultRail`) for
/// `PlantStatus`, from [`FaultEngine::active_kinds`].
pub fn status_bits(kinds: u32) -> [bool; 4] {
    let c = categories(kinds);
    [c & 1 != 0, c & 2 != 0, c & 4 != 0, c & 8 != 0]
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

    #[test]
    fn overlapping_delays_are_refused() {
        let a = TimedFault::parse("delay ticks=2 at_tick=0 for_ticks=10").unwrap();
        let b = TimedFault::parse("delay ticks=3 at_tick=5").unwrap();
        let c = TimedFault::parse("delay ticks=3 at_tick=10").unwrap();
        assert!(FaultTimeline::new(vec![a, b], 1000.0).is_err());
        assert!(FaultTimeline::new(vec![a, c], 1000.0).is_ok());
    }

    #[test]
    fn gaussian_has_unit_variance() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|_| gaussian(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.02, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "variance {var}");
    }
}
