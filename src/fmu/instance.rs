//! One FMU instance: the plant of `hil::rt::plant` (command validation, watchdog,
//! actuator, report or window model), fed its inputs as the bus would feed it frames.

use super::vars::{CAN_MESSAGES, Input, Kind, Output, Role, Value, Variable, variables};
use crate::can::{self, Frame, VEHICLE_MOTION};
use crate::config::Config;
use crate::hil::Setup;
use crate::hil::rt::plant::{Plant, SpeedOverride};
use crate::model::{LOWER, UPPER};
use crate::units::{MAX_SPEED, MM_PER_M};

/// Most ticks one `doStep` may take (10⁷: hours of plant time at 1 kHz, seconds of CPU).
pub const MAX_STEP_TICKS: u64 = 10_000_000;

/// A call the instance refuses, with the reason for the importer's log.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct FmuError(pub String);

/// How a `doStep` ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepEnd {
    /// All its ticks done.
    Completed,
    /// The model state went non-finite at this tick; the instance stops there.
    Diverged(u64),
}

/// The inputs as last set.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Inputs {
    speed: f64,
    mode: i32,
    force: f64,
    coefficient: f64,
    sent: bool,
    heave_disp: f64,
    heave_vel: f64,
}

/// The plant behind one FMU instance.
pub struct FmuPlant {
    setup: Setup,
    plant: Plant,
    vars: Vec<Variable>,
    /// Index into `vars` by value reference.
    by_vr: Vec<Option<usize>>,
    dt: f64,
    start: Inputs,
    inputs: Inputs,
    counter: u8,
    heave_counter: u8,
    /// The last frame of each of `CAN_MESSAGES` the plant sent.
    last: [Option<Frame>; 4],
}

impl FmuPlant {
    /// The instance for a validated config, at tick 0 with the start values.
    pub fn new(cfg: &Config) -> Result<FmuPlant, FmuError> {
        let setup = cfg.setup();
        let plant = setup
            .plant()
            .map_err(|e| FmuError(format!("[rail_model] in {}: {e}", cfg.source.display())))?;
        let vars = variables(cfg, plant.reads_vehicle_motion());
        let top = vars.iter().map(|v| v.vr as usize).max().unwrap_or(0);
        let mut by_vr = vec![None; top + 1];
        for (i, v) in vars.iter().enumerate() {
            by_vr[v.vr as usize] = Some(i);
        }
        let start_f = |name: &str| match vars.iter().find(|v| v.name == name).and_then(|v| v.start)
        {
            Some(Value::F64(x)) => x,
            _ => 0.0,
        };
        let start = Inputs {
            speed: start_f("speed"),
            mode: 0,
            force: 0.0,
            coefficient: 0.0,
            sent: true,
            heave_disp: 0.0,
            heave_vel: 0.0,
        };
        Ok(FmuPlant {
            dt: setup.hil.integration.dt,
            setup,
            plant,
            vars,
            by_vr,
            start,
            inputs: start,
            counter: 0,
            heave_counter: 0,
            last: [None; 4],
        })
    }

    /// The variables, as the model description lists them.
    pub fn variables(&self) -> &[Variable] {
        &self.vars
    }

    /// The plant tick, s (the FMU's internal step; a communication step is a multiple).
    pub fn tick_period(&self) -> f64 {
        self.dt
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.plant.ticks() as f64 * self.dt
    }

    /// The plant (counters, contact statistics).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Back to tick 0 and the start values (`fmi3Reset`).
    pub fn reset(&mut self) -> Result<(), FmuError> {
        self.plant = self.setup.plant().map_err(|e| FmuError(e.to_string()))?;
        self.inputs = self.start;
        self.counter = 0;
        self.heave_counter = 0;
        self.last = [None; 4];
        Ok(())
    }

    fn var(&self, vr: u32) -> Result<&Variable, FmuError> {
        self.by_vr
            .get(vr as usize)
            .copied()
            .flatten()
            .map(|i| &self.vars[i])
            .ok_or_else(|| FmuError(format!("no variable has value reference {vr}")))
    }

    /// The value of variable `vr`, which must be of type `kind`.
    pub fn get(&self, vr: u32, kind: Kind) -> Result<Value, FmuError> {
        let v = self.var(vr)?;
        if v.kind != kind {
            return Err(FmuError(format!(
                "{} is {:?}, not {kind:?}",
                v.name, v.kind
            )));
        }
        let i = &self.inputs;
        let o = self.plant.outputs();
        let f = Value::F64;
        Ok(match v.role {
            Role::Time => f(self.time()),
            Role::Parameter(p) => p,
            Role::Input(x) => match x {
                Input::Speed => f(i.speed),
                Input::DamperMode => Value::I32(i.mode),
                Input::DamperForce => f(i.force),
                Input::DamperCoefficient => f(i.coefficient),
                Input::CommandSent => Value::Bool(i.sent),
                Input::HeaveDisp => f(i.heave_disp),
                Input::HeaveVel => f(i.heave_vel),
            },
            Role::Output(x) => match x {
                Output::Position => f(o.position),
                Output::Speed => f(o.speed),
                Output::SpanIndex => {
                    Value::I32(o.span_index.clamp(i32::MIN as i64, i32::MAX as i64) as i32)
                }
                Output::SpanPhase => f(o.span_phase),
                Output::CollectorDisp => f(o.collector_disp),
                Output::CollectorVel => f(o.collector_vel),
                Output::CollectorAcc => f(o.collector_acc),
                Output::RailUnder(k) => f(o.rail_under[k]),
                Output::RailMidspan(k) => f(o.rail_midspan[k]),
                Output::BrushPressure(k) => f(o.brush_pressure[k]),
                Output::ContactLost(k) => Value::Bool(o.contact_lost(k)),
                Output::BrushGap(k) => Value::F64(o.brush_gap[k]),
                Output::AppliedForce => f(self.plant.applied().damper_force),
                Output::AppliedDamping => f(self.plant.applied().brush_damping.unwrap_or(0.0)),
                Output::CommandStale => Value::Bool(self.plant.command_stale()),
            },
            Role::Can(m, s) => f(
                self.last[m].map_or(0.0, |fr| can::decode(&CAN_MESSAGES[m].signals[s], &fr.data))
            ),
        })
    }

    /// Set variable `vr` (an input; a parameter only to the config's value, and only
    /// `before_start`, i.e. before `fmi3ExitInitializationMode`).
    pub fn set(&mut self, vr: u32, value: Value, before_start: bool) -> Result<(), FmuError> {
        let v = self.var(vr)?;
        if v.kind != value.kind() {
            return Err(FmuError(format!(
                "{} is {:?}, not {:?}",
                v.name,
                v.kind,
                value.kind()
            )));
        }
        let name = v.name.clone();
        let finite = |x: f64, lo: f64, hi: f64| -> Result<f64, FmuError> {
            if x.is_finite() && (lo..=hi).contains(&x) {
                Ok(x)
            } else {
                Err(FmuError(format!("{name} = {x}: outside {lo} ..= {hi}")))
            }
        };
        let input = match v.role {
            Role::Input(i) => i,
            Role::Parameter(p) if p == value && before_start => return Ok(()),
            Role::Parameter(p) => {
                return Err(FmuError(format!(
                    "{name} is the config's value {p:?} (resources/config.toml); to run with \
                     {value:?}, build the FMU again: collector-hil fmu -c CONFIG --set {name}=..."
                )));
            }
            _ => return Err(FmuError(format!("{name} is not an input"))),
        };
        let x = match value {
            Value::F64(x) => x,
            _ => 0.0,
        };
        let i = &mut self.inputs;
        match (input, value) {
            (Input::Speed, _) => i.speed = finite(x, 0.0, MAX_SPEED)?,
            (Input::DamperMode, Value::I32(m)) => {
                i.mode = finite(m as f64, 0.0, 255.0)? as i32;
            }
            // The plant judges the value (range, command_force_limit) as it would a frame's.
            (Input::DamperForce, _) => i.force = finite(x, -f64::MAX, f64::MAX)?,
            (Input::DamperCoefficient, _) => i.coefficient = finite(x, -f64::MAX, f64::MAX)?,
            (Input::CommandSent, Value::Bool(b)) => i.sent = b,
            (Input::HeaveDisp, _) => i.heave_disp = finite(x, -f64::MAX, f64::MAX)?,
            (Input::HeaveVel, _) => i.heave_vel = finite(x, -f64::MAX, f64::MAX)?,
            _ => unreachable!("kinds checked above"),
        }
        Ok(())
    }

    /// Advance from `t` by `h` seconds: a whole number of ticks, `t` the instance's time.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<StepEnd, FmuError> {
        if let Some(k) = self.plant.diverged_at() {
            return Err(FmuError(format!(
                "the model diverged at tick {k}; reset the instance"
            )));
        }
        let now = self.time();
        if !t.is_finite() || (t - now).abs() > 1e-6 * self.dt {
            return Err(FmuError(format!(
                "doStep at t = {t} s, but the instance is at {now} s"
            )));
        }
        let n = (h / self.dt).round();
        if !(h.is_finite() && n >= 1.0 && (h - n * self.dt).abs() <= 1e-6 * self.dt) {
            return Err(FmuError(format!(
                "communication step {h} s: must be a positive whole number of plant ticks \
                 ({} s)",
                self.dt
            )));
        }
        if n > MAX_STEP_TICKS as f64 {
            return Err(FmuError(format!(
                "communication step {h} s is {n} ticks, more than the {MAX_STEP_TICKS} one \
                 doStep takes"
            )));
        }
        self.plant
            .set_speed_override(SpeedOverride::Constant(self.inputs.speed));
        let ids = self.plant.ids();
        let heave = self.plant.reads_vehicle_motion();
        let i = self.inputs;
        for _ in 0..n as u64 {
            if i.sent {
                self.counter = self.counter.wrapping_add(1);
                let mode = i.mode.clamp(0, 255) as u8;
                let f = can::damper_command(
                    ids.damper_command,
                    mode,
                    self.counter,
                    i.force,
                    i.coefficient,
                );
                self.plant.on_frame(&f);
            }
            if heave {
                self.heave_counter = self.heave_counter.wrapping_add(1);
                let (f, _) = can::encode_message(
                    &VEHICLE_MOTION,
                    ids.vehicle_motion,
                    &[
                        i.heave_disp * MM_PER_M,
                        i.heave_vel * MM_PER_M,
                        self.heave_counter as f64,
                    ],
                );
                self.plant.on_frame(&f);
            }
            let frames = self.plant.tick();
            for f in frames.iter() {
                let m = [
                    ids.plant_forces,
                    ids.plant_motion,
                    ids.plant_rails,
                    ids.plant_status,
                ]
                .iter()
                .position(|&id| id == f.id);
                if let Some(m) = m {
                    self.last[m] = Some(*f);
                }
            }
            if let Some(k) = self.plant.diverged_at() {
                return Ok(StepEnd::Diverged(k));
            }
        }
        Ok(StepEnd::Completed)
    }

    /// The brush contact pressures, upper and lower, N (for tests).
    pub fn brush_pressure(&self) -> [f64; 2] {
        let o = self.plant.outputs();
        [o.brush_pressure[UPPER], o.brush_pressure[LOWER]]
    }
}
