//! The FMU's variables, one table for both sides: `modelDescription.xml` is written from
//! it, and the instance answers `fmi3Get*`/`fmi3Set*` from it, so the two cannot differ.

use crate::can::{PLANT_FORCES, PLANT_MOTION, PLANT_RAILS, PLANT_STATUS};
use crate::config::Config;
use crate::model::{LOWER, UPPER};

/// A variable's FMI type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `fmi3Float64`.
    Float64,
    /// `fmi3Int32`.
    Int32,
    /// `fmi3Boolean`.
    Boolean,
}

/// A value of one of the [`Kind`]s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// A `Float64` value.
    F64(f64),
    /// An `Int32` value.
    I32(i32),
    /// A `Boolean` value.
    Bool(bool),
}

impl Value {
    /// The value's type.
    pub fn kind(&self) -> Kind {
        match self {
            Value::F64(_) => Kind::Float64,
            Value::I32(_) => Kind::Int32,
            Value::Bool(_) => Kind::Boolean,
        }
    }
}

/// An input the importer sets between steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Input {
    /// Vehicle speed, m/s.
    Speed,
    /// `DamperCommand.Mode` (0 passive, 1 force, 2 damping).
    DamperMode,
    /// `DamperCommand.DamperForce`, N.
    DamperForce,
    /// `DamperCommand.DamperCoeff`, N·s/m.
    DamperCoefficient,
    /// Whether the controller sends a `DamperCommand` each tick (false: the watchdog runs out).
    CommandSent,
    /// `VehicleMotion.HeaveDisp`, m (window model with heave from the bus only).
    HeaveDisp,
    /// `VehicleMotion.HeaveVel`, m/s (window model with heave from the bus only).
    HeaveVel,
}

/// An output in SI, exactly the model's value (as `simulate` writes it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    /// Vehicle position, m.
    Position,
    /// Vehicle speed in the last step, m/s.
    Speed,
    /// Span holding the collector.
    SpanIndex,
    /// Position in the span, 0..1.
    SpanPhase,
    /// Collector displacement, m.
    CollectorDisp,
    /// Collector velocity, m/s.
    CollectorVel,
    /// Collector acceleration, m/s².
    CollectorAcc,
    /// Rail displacement under the collector, m (rail index).
    RailUnder(usize),
    /// Rail displacement at midspan, m (rail index).
    RailMidspan(usize),
    /// Brush contact pressure, N (brush index).
    BrushPressure(usize),
    /// Contact lost at a brush (brush index).
    ContactLost(usize),
    /// How far a brush is off its rail, m (one-sided contact; 0 while on).
    BrushGap(usize),
    /// Damper force the actuator applied, N.
    AppliedForce,
    /// Brush damping coefficient the actuator applied, N·s/m (0 unless in damping mode).
    AppliedDamping,
    /// The plant runs passive because commands are stale (watchdog or resync).
    CommandStale,
}

/// What a variable is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Role {
    /// The independent variable `time`, s.
    Time,
    /// An input.
    Input(Input),
    /// An SI output.
    Output(Output),
    /// A signal of a plant message as the CAN contract delivers it (`message`, `signal`
    /// index into [`CAN_MESSAGES`]), from the last frame of it the plant sent.
    Can(usize, usize),
    /// A parameter: the config's value (fixed; see docs/fmu.md).
    Parameter(Value),
}

/// The plant messages whose signals are outputs, in order.
pub const CAN_MESSAGES: [&crate::can::Message; 4] =
    [&PLANT_FORCES, &PLANT_MOTION, &PLANT_RAILS, &PLANT_STATUS];

/// One variable of the model description.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    /// Name.
    pub name: String,
    /// Value reference.
    pub vr: u32,
    /// What it is.
    pub role: Role,
    /// Type.
    pub kind: Kind,
    /// Unit (a name of [`UNITS`]), or "" for none.
    pub unit: &'static str,
    /// Description.
    pub description: String,
    /// Start value (inputs and parameters).
    pub start: Option<Value>,
}

/// The units the variables use: name and SI base-unit exponents (kg, m, s, rad) and factor.
pub const UNITS: [(&str, [i32; 4], f64); 16] = [
    ("s", [0, 0, 1, 0], 1.0),
    ("Hz", [0, 0, -1, 0], 1.0),
    ("m", [0, 1, 0, 0], 1.0),
    ("mm", [0, 1, 0, 0], 1e-3),
    ("m/s", [0, 1, -1, 0], 1.0),
    ("mm/s", [0, 1, -1, 0], 1e-3),
    ("km/h", [0, 1, -1, 0], 1.0 / 3.6),
    ("m/s2", [0, 1, -2, 0], 1.0),
    ("m/s^2", [0, 1, -2, 0], 1.0),
    ("kg", [1, 0, 0, 0], 1.0),
    ("kg/m", [1, -1, 0, 0], 1.0),
    ("N", [1, 1, -2, 0], 1.0),
    ("N/s", [1, 1, -3, 0], 1.0),
    ("N/m", [1, 0, -2, 0], 1.0),
    ("N.s/m", [1, 0, -1, 0], 1.0),
    ("rad/s", [0, 0, -1, 1], 1.0),
];

/// Value reference of the first CAN output and of the first parameter.
const CAN_VR: u32 = 200;
const PARAM_VR: u32 = 1000;

/// The variables of the FMU for `cfg`; `heave_inputs` when the plant reads heave from the bus.
pub fn variables(cfg: &Config, heave_inputs: bool) -> Vec<Variable> {
    let mut v = Vec::new();
    let mut push = |vr: u32, name: &str, role, kind, unit, description: &str, start| {
        v.push(Variable {
            name: name.to_string(),
            vr,
            role,
            kind,
            unit,
            description: description.to_string(),
            start,
        })
    };
    use Kind::{Boolean, Float64, Int32};
    push(0, "time", Role::Time, Float64, "s", "Simulated time", None);
    let speed = match &cfg.hil.plant.speed {
        crate::hil::rt::plant::SpeedSource::Constant(s) => *s,
        _ => 0.0,
    };
    let inputs: [(u32, &str, Input, Kind, &str, &str, Value); 5] = [
        (
            1,
            "speed",
            Input::Speed,
            Float64,
            "m/s",
            "Vehicle speed (0 to 300 mph), held over a step",
            Value::F64(speed),
        ),
        (
            2,
            "damper_mode",
            Input::DamperMode,
            Int32,
            "",
            "DamperCommand.Mode: 0 passive, 1 force, 2 damping",
            Value::I32(0),
        ),
        (
            3,
            "damper_force",
            Input::DamperForce,
            Float64,
            "N",
            "DamperCommand.DamperForce (force mode)",
            Value::F64(0.0),
        ),
        (
            4,
            "damper_coefficient",
            Input::DamperCoefficient,
            Float64,
            "N.s/m",
            "DamperCommand.DamperCoeff (damping mode; the contract sends whole N.s/m)",
            Value::F64(0.0),
        ),
        (
            5,
            "command_sent",
            Input::CommandSent,
            Boolean,
            "",
            "A DamperCommand goes to the plant each tick (false: the watchdog runs out)",
            Value::Bool(true),
        ),
    ];
    for (vr, name, i, kind, unit, d, start) in inputs {
        push(vr, name, Role::Input(i), kind, unit, d, Some(start));
    }
    if heave_inputs {
        push(
            6,
            "heave_disp",
            Role::Input(Input::HeaveDisp),
            Float64,
            "m",
            "VehicleMotion.HeaveDisp: vehicle attachment heave",
            Some(Value::F64(0.0)),
        );
        push(
            7,
            "heave_vel",
            Role::Input(Input::HeaveVel),
            Float64,
            "m/s",
            "VehicleMotion.HeaveVel: vehicle attachment heave velocity",
            Some(Value::F64(0.0)),
        );
    }
    let side = ["upper", "lower"];
    let mut outs: Vec<(String, Output, Kind, &str, String)> = vec![
        (
            "position".into(),
            Output::Position,
            Float64,
            "m",
            "Vehicle position".into(),
        ),
        (
            "speed_out".into(),
            Output::Speed,
            Float64,
            "m/s",
            "Vehicle speed in the last step".into(),
        ),
        (
            "span_index".into(),
            Output::SpanIndex,
            Int32,
            "",
            "Span holding the collector".into(),
        ),
        (
            "span_phase".into(),
            Output::SpanPhase,
            Float64,
            "",
            "Position in the span, 0..1".into(),
        ),
        (
            "collector_disp".into(),
            Output::CollectorDisp,
            Float64,
            "m",
            "Collector displacement".into(),
        ),
        (
            "collector_vel".into(),
            Output::CollectorVel,
            Float64,
            "m/s",
            "Collector velocity".into(),
        ),
        (
            "collector_acc".into(),
            Output::CollectorAcc,
            Float64,
            "m/s2",
            "Collector acceleration".into(),
        ),
    ];
    for i in [UPPER, LOWER] {
        let s = side[i];
        outs.push((
            format!("rail_{s}_under"),
            Output::RailUnder(i),
            Float64,
            "m",
            format!("Displacement of the {s} rail under the collector"),
        ));
        outs.push((
            format!("rail_{s}_midspan"),
            Output::RailMidspan(i),
            Float64,
            "m",
            format!("Displacement of the {s} rail at midspan"),
        ));
        outs.push((
            format!("brush_{s}_pressure"),
            Output::BrushPressure(i),
            Float64,
            "N",
            format!("Contact pressure of the {s} brush"),
        ));
        outs.push((
            format!("contact_lost_{s}"),
            Output::ContactLost(i),
            Boolean,
            "",
            format!("The {s} brush lost contact (pressure at or below zero)"),
        ));
        outs.push((
            format!("brush_{s}_gap"),
            Output::BrushGap(i),
            Float64,
            "m",
            format!("How far the {s} brush is off its rail (one-sided contact; 0 while on)"),
        ));
    }
    outs.push((
        "applied_force".into(),
        Output::AppliedForce,
        Float64,
        "N",
        "Damper force the actuator applied (delay, rate limit, lag, saturation)".into(),
    ));
    outs.push((
        "applied_damping".into(),
        Output::AppliedDamping,
        Float64,
        "N.s/m",
        "Brush damping coefficient the actuator applied".into(),
    ));
    outs.push((
        "command_stale".into(),
        Output::CommandStale,
        Boolean,
        "",
        "Passive because commands are stale (watchdog, resync)".into(),
    ));
    for (k, (name, o, kind, unit, d)) in outs.into_iter().enumerate() {
        push(100 + k as u32, &name, Role::Output(o), kind, unit, &d, None);
    }
    let mut vr = CAN_VR;
    for (m, msg) in CAN_MESSAGES.iter().enumerate() {
        for (s, sig) in msg.signals.iter().enumerate() {
            let d = format!(
                "CAN contract {}.{} from the last frame sent",
                msg.name, sig.name
            );
            push(
                vr,
                &format!("{}.{}", msg.name, sig.name),
                Role::Can(m, s),
                Float64,
                sig.unit,
                &d,
                None,
            );
            vr += 1;
        }
    }
    for (k, (name, value, unit, d)) in parameters(cfg).into_iter().enumerate() {
        push(
            PARAM_VR + k as u32,
            &name,
            Role::Parameter(value),
            value.kind(),
            unit,
            &d,
            Some(value),
        );
    }
    v
}

/// The config's values as parameters: name, value, unit, description.
fn parameters(cfg: &Config) -> Vec<(String, Value, &'static str, String)> {
    let m = &cfg.model;
    let h = &cfg.hil;
    let a = &h.plant.actuator;
    let f = |x: f64| Value::F64(x);
    let i = |x: u64| Value::I32(i32::try_from(x).unwrap_or(i32::MAX));
    let mut p: Vec<(String, Value, &'static str, String)> = vec![
        (
            "collector.mass".into(),
            f(m.collector_mass),
            "kg",
            "Collector mass".into(),
        ),
        (
            "collector.weight_fraction_on_rails".into(),
            f(m.weight_fraction),
            "",
            "Share of the collector weight on the rails".into(),
        ),
        (
            "collector.preload".into(),
            f(m.preload),
            "N",
            "Brush preload".into(),
        ),
        (
            "collector.brush_mass".into(),
            f(m.brush_mass),
            "kg",
            "Brush mass".into(),
        ),
        (
            "collector.vehicle_damping".into(),
            f(m.vehicle_damping),
            "N.s/m",
            "Damping between collector and vehicle".into(),
        ),
        (
            "rails.span".into(),
            f(m.span),
            "m",
            "Span between supports".into(),
        ),
        (
            "rails.modes".into(),
            i(m.modes as u64),
            "",
            "Rail modes".into(),
        ),
        (
            "rails.gravity".into(),
            Value::Bool(m.rail_gravity),
            "",
            "Rail sag under gravity".into(),
        ),
    ];
    for k in [UPPER, LOWER] {
        let s = ["upper", "lower"][k];
        let (b, r) = (&m.brushes[k], &m.rails[k]);
        p.push((
            format!("collector.{s}.spring_rate"),
            f(b.spring_rate),
            "N/m",
            format!("Spring rate to the {s} brush"),
        ));
        p.push((
            format!("collector.{s}.damping"),
            f(b.damping),
            "N.s/m",
            format!("Passive damping to the {s} brush"),
        ));
        p.push((
            format!("rails.{s}.natural_frequency"),
            f(r.omega1),
            "rad/s",
            format!("First-mode natural frequency of the {s} rail"),
        ));
        p.push((
            format!("rails.{s}.mass_per_length"),
            f(r.mass_per_length),
            "kg/m",
            format!("Mass per length of the {s} rail"),
        ));
        p.push((
            format!("rails.{s}.damping_ratio"),
            f(r.damping_ratio),
            "",
            format!("Modal damping ratio of the {s} rail"),
        ));
    }
    p.extend([
        (
            "hil.rate".into(),
            f(h.plant.rate_hz),
            "Hz",
            "Plant tick rate (one tick per 1/rate)".into(),
        ),
        (
            "hil.substeps".into(),
            i(h.integration.substeps as u64),
            "",
            "RK4 substeps per tick".into(),
        ),
        (
            "hil.watchdog_periods".into(),
            i(h.plant.watchdog_periods as u64),
            "",
            "Ticks without a valid command before passive".into(),
        ),
        (
            "hil.resync_commands".into(),
            i(h.plant.resync_commands as u64),
            "",
            "Advancing commands that restore active mode".into(),
        ),
        (
            "hil.status_every".into(),
            i(h.plant.status_every as u64),
            "",
            "PlantStatus every this many ticks".into(),
        ),
        (
            "hil.actuator.max_force".into(),
            f(a.max_force),
            "N",
            "Actuator force capacity".into(),
        ),
        (
            "hil.actuator.rate_limit".into(),
            f(a.rate_limit),
            "N/s",
            "Actuator slew limit".into(),
        ),
        (
            "hil.actuator.lag".into(),
            f(a.lag),
            "s",
            "Actuator first-order lag".into(),
        ),
        (
            "hil.actuator.delay_ticks".into(),
            i(a.delay_ticks as u64),
            "",
            "Actuator transport delay, ticks".into(),
        ),
        (
            "hil.actuator.max_coefficient".into(),
            f(a.max_coefficient),
            "N.s/m",
            "Largest brush damping coefficient".into(),
        ),
        (
            "hil.actuator.command_force_limit".into(),
            f(a.command_force_limit),
            "N",
            "Commands beyond this force are rejected".into(),
        ),
    ]);
    p
}
