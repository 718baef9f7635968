//! Fault insertion: what can go wrong between the plant and the controller under
//! test, on a timeline, applied by the plant inside its tick.
//!
//! A [`FaultSpec`] says what a fault does; a [`TimedFault`] adds when it starts and
//! how long it lasts. Faults come from three places through the same parser: a
//! scenario's `[[fault]]` tables ([`TimedFault::from_table`]), `run --fault '…'`
//! ([`TimedFault::parse`], the same keys as `key=value` words), and the live control
//! socket ([`FaultEngine::start`] / [`FaultEngine::stop`] between ticks).
//!
//! Here: the types (this file), the parser and text form (`parse.rs`) and the
//! [`FaultTimeline`] (`timeline.rs`). The [`FaultEngine`] that applies them inside the
//! tick is real-time code and lives in `hil::rt::fault_engine`. See `docs/faults.md`.
//!
//! [`FaultEngine`]: crate::hil::rt::fault_engine::FaultEngine
//! [`FaultEngine::start`]: crate::hil::rt::fault_engine::FaultEngine::start
//! [`FaultEngine::stop`]: crate::hil::rt::fault_engine::FaultEngine::stop
//! [`FaultEngine::active_kinds`]: crate::hil::rt::fault_engine::FaultEngine::active_kinds

mod parse;
mod timeline;

pub use timeline::FaultTimeline;

use std::fmt;

use crate::can::{
    self, Ids, Message, PLANT_CONTACT, PLANT_FORCES, PLANT_MOTION, PLANT_RAILS, PLANT_STATUS,
};
pub use crate::model::{DefectShape, RailDefect};
use crate::model::{ModelParams, rk4_stability_margin};
use crate::units::Kind;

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
    /// `PlantContact` (one-sided contact only).
    Contact = 4,
}

/// The plant's output messages: the most frames one tick sends.
pub const PLANT_MESSAGES: usize = 5;

const OUTPUT: [(PlantMessage, Message); PLANT_MESSAGES] = [
    (PlantMessage::Forces, PLANT_FORCES),
    (PlantMessage::Motion, PLANT_MOTION),
    (PlantMessage::Rails, PLANT_RAILS),
    (PlantMessage::Status, PLANT_STATUS),
    (PlantMessage::Contact, PLANT_CONTACT),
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
            PlantMessage::Contact => ids.plant_contact,
        }
    }

    fn from_name(s: &str) -> Option<PlantMessage> {
        OUTPUT.iter().find(|(_, m)| m.name == s).map(|(p, _)| *p)
    }

    /// The output message sent under `id`, if any.
    pub(crate) fn of_id(id: u16, ids: &Ids) -> Option<PlantMessage> {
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
    /// With `window_model` (the window of spans) sag and stiffness changes are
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
pub enum FaultDuration {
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
    /// How long the fault lasts.
    pub duration: Option<FaultDuration>,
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

/// The category bits (`FaultFrames`, `FaultSignal`, `FaultActuator`, `FaultRail`) for
/// `PlantStatus`, from [`FaultEngine::active_kinds`].
pub fn status_bits(kinds: u32) -> [bool; 4] {
    let c = categories(kinds);
    [c & 1 != 0, c & 2 != 0, c & 4 != 0, c & 8 != 0]
}
