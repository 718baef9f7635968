//! The plant: the model plus what stands between it and the bus — command
//! validation, the watchdog, the actuator (saturation, rate limit, lag, transport
//! delay), the speed source, contact statistics, and the frame codec.
//!
//! Pure like the model: no I/O, no clock (time is the tick count), and no
//! allocation after [`Plant::new`]. The real-time loop hands it received frames
//! and sends what [`Plant::tick`] writes.

use crate::hil::fault::{
    ActuatorFault, FaultCounters, FaultEngine, FaultError, FaultSlot, FaultSpec, FaultTimeline,
    status_bits,
};
use crate::can::{
    self, DAMPER_COMMAND, Frame, Ids, MODE_DAMPING, MODE_FORCE, MODE_PASSIVE, PLANT_FORCES,
    PLANT_MOTION, PLANT_RAILS, PLANT_STATUS, encode_message,
};
use crate::model::IntegrationParameters;
use crate::model::SpeedProfile;
use crate::model::rail::{MAX_HEAVE, RailError, RailSetup, VehicleHeave, WindowModel};
use crate::model::{ContactSummary, Running};
use crate::model::{LOWER, Model, ModelParams, Outputs, StepInputs, UPPER};
use crate::model::{MAX_SPAN_CHANGES, SpanChange};
use crate::units::{KMH_PER_M_PER_S, MM_PER_M};

/// The actuator between the damper command and the plant.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ActuatorParams {
    /// Force capacity, N; larger demands saturate (counted).
    pub max_force: f64,
    /// Force slew limit, N/s.
    pub rate_limit: f64,
    /// First-order lag time constant, s (0: none).
    pub lag: f64,
    /// Transport delay, ticks.
    pub delay_ticks: u32,
    /// Largest collector–brush damping coefficient, N·s/m; larger demands saturate (counted).
    pub max_coefficient: f64,
    /// Commands beyond this force magnitude are rejected as out of range, N.
    pub command_force_limit: f64,
}

/// Where the vehicle speed comes from.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum SpeedSource {
    /// Constant, m/s.
    Constant(f64),
    /// A profile over plant time.
    Profile(SpeedProfile),
    /// `SpeedCommand` frames; held when stale.
    Bus,
}

/// A live override of the speed source (the control socket's `speed-source` / `set-speed`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum SpeedOverride {
    /// The configured source ([`PlantParams::speed`]).
    #[default]
    Config,
    /// `SpeedCommand` frames.
    Bus,
    /// A constant speed, m/s.
    Constant(f64),
}

impl SpeedOverride {
    /// 0 config, 1 bus, 2 constant (for counters).
    pub fn code(&self) -> u64 {
        match self {
            SpeedOverride::Config => 0,
            SpeedOverride::Bus => 1,
            SpeedOverride::Constant(_) => 2,
        }
    }
}

/// What the plant needs beyond the model: rate, ids, watchdog, actuator, speed.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PlantParams {
    /// Tick rate, Hz.
    pub rate_hz: f64,
    /// Frame ids.
    pub ids: Ids,
    /// `PlantStatus` every this many ticks.
    pub status_every: u32,
    /// Ticks without a valid command before falling back to passive.
    pub watchdog_ticks: u32,
    /// Consecutive advancing commands that restore active mode after a fallback.
    pub resync_commands: u32,
    /// Actuator model.
    pub actuator: ActuatorParams,
    /// Speed source.
    pub speed: SpeedSource,
}

impl PlantParams {
    /// The CAN layout (ids, rate, status interval) this plant uses, for the DBC.
    pub fn layout(&self) -> crate::can::dbc::Layout {
        crate::can::dbc::Layout {
            ids: self.ids,
            rate_hz: self.rate_hz,
            status_every: self.status_every,
        }
    }
}

/// What the plant may change between ticks while running.
#[derive(Clone, Debug, PartialEq)]
pub struct LiveParams {
    /// The physical model (same mode count and span as at the start).
    pub model: ModelParams,
    /// The actuator (same transport delay as at the start).
    pub actuator: ActuatorParams,
    /// Watchdog, ticks.
    pub watchdog_ticks: u32,
    /// Advancing commands that restore active mode after a fallback.
    pub resync_commands: u32,
}

/// Why commands were refused, and other events the status frame and summary report.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counters {
    /// `DamperCommand` frames received.
    pub commands_received: u64,
    /// Rejected: length not 8.
    pub rejected_length: u64,
    /// Rejected: counter did not advance by one.
    pub rejected_counter: u64,
    /// Rejected: mode or value out of range.
    pub rejected_range: u64,
    /// Rejected: NaN or infinite force.
    pub rejected_not_finite: u64,
    /// Falls back to passive after the watchdog expired.
    pub watchdog_fallbacks: u64,
    /// Actuator force or coefficient saturations (ticks).
    pub actuator_saturations: u64,
    /// Output signals saturated by the codec's range (signals).
    pub encode_saturations: u64,
    /// Ticks with contact lost at either brush.
    pub contact_lost_ticks: u64,
    /// `SpeedCommand` frames taken.
    pub speed_commands: u64,
    /// `SpeedCommand` frames refused (length, range).
    pub speed_rejected: u64,
    /// `VehicleMotion` frames taken (window model reading heave from the bus).
    pub vehicle_motion: u64,
    /// `VehicleMotion` frames refused (length, range).
    pub vehicle_motion_rejected: u64,
    /// Times the heave from the bus went stale (no valid `VehicleMotion` for the watchdog
    /// time): its velocity is then taken as 0 and its displacement held.
    pub vehicle_motion_stale: u64,
    /// Frames with ids the plant does not read.
    pub unknown_frames: u64,
    /// The bus is down (the loop reopens it; the plant runs passive).
    pub bus_down: bool,
    /// Bus outages so far (as the loop counts them).
    pub bus_outages: u64,
    /// OS error number of the last bus error (0: none).
    pub last_bus_errno: i32,
}

impl Counters {
    /// All rejected damper commands.
    pub fn rejected_commands(&self) -> u64 {
        self.rejected_length
            + self.rejected_counter
            + self.rejected_range
            + self.rejected_not_finite
    }
}

#[derive(Clone, Copy, Debug)]
struct Command {
    mode: u8,
    force: f64,
    coefficient: f64,
}

/// Frames one tick sends, at most four; a fixed array so the tick does not allocate.
#[derive(Clone, Copy, Debug, Default)]
pub struct TickFrames {
    frames: [Option<Frame>; 4],
}

impl TickFrames {
    /// The frames in send order.
    pub fn iter(&self) -> impl Iterator<Item = &Frame> {
        self.frames.iter().flatten()
    }
}

/// Track length a random irregularity is generated for in the plant, m; the profile
/// repeats after it (a generated profile is periodic, so without a seam).
pub const PLANT_TRACK_LENGTH: f64 = 20_000.0;

/// The rail model a plant integrates.
// The report model stays inline (its tick chases no pointer); there is one plant per run.
#[allow(clippy::large_enum_variant)]
enum RailModel<const N: usize> {
    /// The report's: one span, the rail modes reset on entering the next.
    Report(Model<N>),
    /// Issue 11's window of spans (persistent rail modes, continuous rail, second
    /// collector, irregularity, heave).
    Window {
        /// The model (boxed: its state is on the heap anyway).
        model: Box<WindowModel>,
        /// Where heave comes from (a profile, the bus, or none).
        setup: RailSetup,
    },
}

impl<const N: usize> RailModel<N> {
    fn params(&self) -> &ModelParams {
        match self {
            RailModel::Report(m) => m.params(),
            RailModel::Window { model, .. } => model.params(),
        }
    }
    fn integration(&self) -> IntegrationParameters {
        match self {
            RailModel::Report(m) => m.integration(),
            RailModel::Window { model, .. } => model.integration(),
        }
    }
    fn outputs(&self) -> &Outputs {
        match self {
            RailModel::Report(m) => m.outputs(),
            RailModel::Window { model, .. } => &model.outputs().lead,
        }
    }
}

/// The plant emulator for `N` rail modes.
pub struct Plant<const N: usize> {
    model: RailModel<N>,
    params: PlantParams,
    tick: u64,
    dt: f64,
    // Command path.
    latest: Option<Command>,
    last_counter: Option<u8>,
    last_valid_tick: Option<u64>,
    stale: bool,
    streak: u32,
    // Actuator state.
    delay_line: Vec<f64>,
    delay_pos: usize,
    force: f64,
    coefficient: f64,
    // Speed from the bus.
    bus_speed: f64,
    speed_override: SpeedOverride,
    // The bus speed the last tick ended at (the trapezoid's left end).
    bus_speed_end: f64,
    // Reported.
    counters: Counters,
    contact: [Running; 2],
    overruns: u64,
    fault: bool,
    /// The tick whose model state first went non-finite (latched).
    diverged_at: Option<u64>,
    // The bus failed: passive until it is back (the loop reopens it) and, reported as
    // `State = BusDown`, until a controller has resynchronised after it (`bus_recovering`).
    bus_down: bool,
    bus_recovering: bool,
    // Ticks the executive skipped (overrun re-phasing): the watchdog counts them as time.
    skipped: u64,
    applied: StepInputs,
    commanded_force: f64,
    // Fault insertion (empty unless a timeline or a live start gives it faults).
    faults: FaultEngine,
    /// The tick being stepped (`tick` before it advances), for the fault engine.
    stepping: u64,
    /// Heave from the last valid `VehicleMotion` frame (held when stale).
    bus_heave: VehicleHeave,
    /// Tick (plus skipped ticks) of the last valid `VehicleMotion` frame.
    last_heave_tick: Option<u64>,
    /// The bus heave is stale (velocity zeroed until the next valid frame).
    heave_stale: bool,
}

impl<const N: usize> Plant<N> {
    /// A plant at tick 0. `integration.dt` must equal `1 / rate_hz` (config validation ensures it).
    pub fn new(
        model: ModelParams,
        integration: IntegrationParameters,
        params: PlantParams,
    ) -> Plant<N> {
        let delay_line = vec![0.0; params.actuator.delay_ticks as usize + 1];
        let faults = FaultEngine::new(params.ids);
        Plant {
            model: RailModel::Report(Model::new(model, integration)),
            dt: integration.dt,
            params,
            tick: 0,
            latest: None,
            last_counter: None,
            last_valid_tick: None,
            stale: true,
            streak: 0,
            delay_line,
            delay_pos: 0,
            force: 0.0,
            coefficient: 0.0,
            bus_speed: 0.0,
            speed_override: SpeedOverride::Config,
            bus_speed_end: 0.0,
            counters: Counters::default(),
            contact: [Running::default(); 2],
            overruns: 0,
            fault: false,
            diverged_at: None,
            bus_down: false,
            bus_recovering: false,
            skipped: 0,
            applied: StepInputs::passive(0.0),
            commanded_force: 0.0,
            faults,
            stepping: 0,
            bus_heave: VehicleHeave::default(),
            last_heave_tick: None,
            heave_stale: false,
        }
    }

    /// As [`Plant::new`], integrating the window model of `rail` instead of the report's
    /// (a random irregularity is generated here for [`PLANT_TRACK_LENGTH`]; not for the tick).
    pub fn with_window(
        model: ModelParams,
        integration: IntegrationParameters,
        params: PlantParams,
        rail: &RailSetup,
    ) -> Result<Plant<N>, RailError> {
        let profiles = rail
            .irregularity
            .profiles(model.span, PLANT_TRACK_LENGTH)
            .map_err(|e| match e {
                RailError::Irregularity(m) => RailError::Irregularity(format!(
                    "the plant generates {PLANT_TRACK_LENGTH} m of rail profile \
                     (rail_model.irregularity.spacing sets its sample count): {m}"
                )),
                e => e,
            })?;
        let window = WindowModel::new(model.clone(), rail.window.clone(), integration, profiles)?;
        let mut plant = Plant::new(model, integration, params);
        plant.model = RailModel::Window {
            model: Box::new(window),
            setup: rail.clone(),
        };
        Ok(plant)
    }

    /// Whether the plant integrates the window model (`[rail_model] kind = "window"`).
    pub fn is_window_model(&self) -> bool {
        matches!(self.model, RailModel::Window { .. })
    }

    /// Whether `VehicleMotion` frames drive the heave (window model with `heave_from_bus`).
    pub fn reads_vehicle_motion(&self) -> bool {
        matches!(&self.model, RailModel::Window { setup, .. } if setup.heave_from_bus)
    }

    /// Check a fault against this plant's model (span, RK4 step, window model).
    pub fn check_fault(&self, spec: &FaultSpec) -> Result<(), FaultError> {
        spec.check_against(
            self.model.params(),
            self.model.integration().h(),
            self.is_window_model(),
        )
    }

    /// Give the plant a fault timeline (before the run), each entry checked against the
    /// model (defect inside the span, stiffness the RK4 step stays stable with).
    pub fn set_faults(&mut self, timeline: FaultTimeline) -> Result<(), FaultError> {
        for (i, e) in timeline.entries().iter().enumerate() {
            self.check_fault(&e.spec).map_err(|mut err| {
                err.key = format!("fault[{i}].{}", err.key);
                err
            })?;
        }
        self.faults.set_timeline(timeline);
        Ok(())
    }

    /// Start a fault from the next tick, for `duration_ticks` or until stopped (between
    /// ticks, on the loop thread; no allocation). Check the spec first with
    /// [`FaultSpec::check_against`] where it is accepted.
    pub fn start_fault(
        &mut self,
        spec: FaultSpec,
        duration_ticks: Option<u64>,
    ) -> Result<FaultSlot, &'static str> {
        self.faults.start(self.tick, spec, duration_ticks)
    }

    /// Stop the fault in `slot` from the next tick; whether there was one.
    pub fn stop_fault(&mut self, slot: FaultSlot) -> bool {
        self.faults.stop(self.tick, slot)
    }

    /// Stop every fault (timeline and live) from the next tick.
    pub fn stop_all_faults(&mut self) {
        self.faults.stop_all(self.tick);
    }

    /// The fault engine (active faults, slots, timeline).
    pub fn faults(&self) -> &FaultEngine {
        &self.faults
    }

    /// The fault engine, to start and stop faults between ticks.
    pub fn faults_mut(&mut self) -> &mut FaultEngine {
        &mut self.faults
    }

    /// What the faults did so far.
    pub fn fault_counters(&self) -> &FaultCounters {
        self.faults.counters()
    }

    /// Hand the active rail faults to the model (when they changed).
    fn refresh_track(&mut self) {
        let model = match &mut self.model {
            RailModel::Report(m) => m,
            RailModel::Window { model, .. } => {
                // Span changes are refused for the window model (`check_fault`).
                model.set_rail_defect(self.faults.rail_defect());
                return;
            }
        };
        model.set_rail_defect(self.faults.rail_defect());
        let none = SpanChange {
            from: 0,
            to: -1,
            sag: 1.0,
            stiffness: 1.0,
        };
        let mut changes = [none; MAX_SPAN_CHANGES];
        let n = self.faults.span_changes(&mut changes);
        model.set_span_changes(&changes[..n]);
    }

    /// Take one received frame.
    pub fn on_frame(&mut self, f: &Frame) {
        if !self.faults.admit_rx(self.tick) {
            return;
        }
        let ids = self.params.ids;
        if f.id == ids.damper_command {
            self.on_command(f);
        } else if f.id == ids.speed_command {
            if f.len != 8 {
                self.counters.speed_rejected += 1;
                return;
            }
            let speed = can::decode(can::signal::SPEED_COMMAND_SPEED, &f.data) / KMH_PER_M_PER_S;
            // The 16-bit signal tops out at 655.35 km/h, below MAX_SPEED; the check
            // keeps the bound if the contract ever widens the signal.
            if !(0.0..=crate::units::MAX_SPEED).contains(&speed) {
                self.counters.speed_rejected += 1;
                return;
            }
            self.counters.speed_commands += 1;
            self.bus_speed = speed;
        } else if f.id == ids.vehicle_motion && self.reads_vehicle_motion() {
            let disp = can::decode(can::signal::HEAVE_DISP, &f.data) / MM_PER_M;
            let vel = can::decode(can::signal::HEAVE_VEL, &f.data) / MM_PER_M;
            if f.len != 8 || !(disp.abs() <= MAX_HEAVE && vel.is_finite()) {
                self.counters.vehicle_motion_rejected += 1;
                return;
            }
            self.counters.vehicle_motion += 1;
            self.bus_heave = VehicleHeave { disp, vel };
            self.last_heave_tick = Some(self.tick + self.skipped);
            self.heave_stale = false;
        } else {
            self.counters.unknown_frames += 1;
        }
    }

    fn on_command(&mut self, f: &Frame) {
        self.counters.commands_received += 1;
        if f.len != 8 {
            self.counters.rejected_length += 1;
            return;
        }
        let s = DAMPER_COMMAND.signals;
        let mode = can::decode(&s[0], &f.data) as u8;
        let counter = can::decode(&s[1], &f.data) as u8;
        let coefficient = can::decode(&s[2], &f.data);
        let force = can::decode(&s[3], &f.data);
        if !force.is_finite() {
            self.counters.rejected_not_finite += 1;
            return;
        }
        if mode > MODE_DAMPING || force.abs() > self.params.actuator.command_force_limit {
            self.counters.rejected_range += 1;
            return;
        }
        // While active, the counter must advance by exactly one; after a fallback any
        // counter starts a resync, and `resync_commands` in a row restore active mode.
        match self.last_counter {
            Some(c) if !self.stale && counter != c.wrapping_add(1) => {
                self.counters.rejected_counter += 1;
                return;
            }
            Some(c) if self.stale && self.streak > 0 && counter != c.wrapping_add(1) => {
                self.counters.rejected_counter += 1;
                self.streak = 0;
                self.last_counter = Some(counter);
                return;
            }
            _ => {}
        }
        self.last_counter = Some(counter);
        self.last_valid_tick = Some(self.tick + self.skipped);
        if self.stale {
            self.streak += 1;
            if self.streak >= self.params.resync_commands && !self.bus_down {
                self.stale = false;
                self.bus_recovering = false;
            }
        }
        self.latest = Some(Command {
            mode,
            force,
            coefficient,
        });
    }

    /// The executive reports loop overruns and whether its policy tripped.
    pub fn set_timing(&mut self, overruns: u64, fault: bool) {
        self.overruns = overruns;
        self.fault = fault;
    }

    /// The executive skipped `n` ticks (re-phasing after an overrun). The model does not
    /// advance for them, but the watchdog counts them: it measures wall time in periods
    /// (executed + skipped ticks), so skipped ticks cannot stretch it.
    pub fn skip_ticks(&mut self, n: u64) {
        self.skipped += n;
    }

    /// The executive reports the bus down (`true`: passive, `State = BusDown`) or back.
    /// An outage makes commands stale: after it, `resync_commands` advancing commands
    /// restore active mode, and `State` stays `BusDown` until they have.
    pub fn set_bus_down(&mut self, down: bool) {
        if down && !self.bus_down {
            self.stale = true;
            self.streak = 0;
            self.bus_recovering = true;
        }
        self.bus_down = down;
    }

    /// The executive's view of the bus, each tick: down or up, outages so far, the last
    /// OS error (kept in the counters so every tick record carries them).
    pub fn set_bus_state(&mut self, down: bool, outages: u64, errno: i32) {
        self.set_bus_down(down);
        self.counters.bus_down = down;
        self.counters.bus_outages = outages;
        self.counters.last_bus_errno = errno;
    }

    /// Whether the plant runs passive because the bus is down.
    pub fn bus_down(&self) -> bool {
        self.bus_down
    }

    /// Advance one tick and write this tick's frames.
    pub fn tick(&mut self) -> TickFrames {
        self.stepping = self.tick;
        if self.faults.begin_tick(self.tick) {
            self.refresh_track();
        }
        // Watchdog: a valid command within the last `watchdog_ticks` periods of wall time
        // (executed and skipped ticks) keeps active mode.
        let now = self.tick + self.skipped;
        let fresh = self
            .last_valid_tick
            .is_some_and(|t| now.saturating_sub(t) <= self.params.watchdog_ticks as u64);
        if !fresh && !self.stale {
            self.stale = true;
            self.streak = 0;
            self.counters.watchdog_fallbacks += 1;
        }
        let command = match self.latest {
            Some(c) if !self.stale && !self.fault && !self.bus_down => c,
            _ => Command {
                mode: MODE_PASSIVE,
                force: 0.0,
                coefficient: 0.0,
            },
        };
        self.commanded_force = if command.mode == MODE_FORCE {
            command.force
        } else {
            0.0
        };
        let inputs = self.actuate(command);
        self.applied = inputs;
        match &mut self.model {
            RailModel::Report(m) => m.step(&inputs),
            RailModel::Window { model, setup } => {
                let heave = if setup.heave_from_bus {
                    // As the command watchdog: a bench that stopped sending must not
                    // keep pushing the collector at its last heave velocity.
                    let fresh = self.last_heave_tick.is_some_and(|t| {
                        now.saturating_sub(t) <= self.params.watchdog_ticks as u64
                    });
                    if !fresh && !self.heave_stale {
                        self.heave_stale = true;
                        self.bus_heave.vel = 0.0;
                        self.counters.vehicle_motion_stale += self.last_heave_tick.is_some() as u64;
                    }
                    self.bus_heave
                } else {
                    let t = self.tick as f64 * self.dt;
                    setup.heave_over(t, t + self.dt)
                };
                model.step(&inputs, heave);
            }
        }
        self.tick += 1;
        let o = *self.model.outputs();
        let finite = [o.collector_disp, o.collector_vel, o.collector_acc]
            .into_iter()
            .chain(o.brush_pressure)
            .chain(o.rail_under)
            .all(f64::is_finite);
        if !finite && self.diverged_at.is_none() {
            self.diverged_at = Some(self.tick);
        }
        if self.diverged_at.is_some() {
            // Never send plausible-looking numbers from a diverged state: only the status
            // frame, State = Fault (the loop stops after this tick).
            let mut out = self.frames(&o, MODE_PASSIVE);
            out.frames[..3].iter_mut().for_each(|f| *f = None);
            return out;
        }
        for i in [UPPER, LOWER] {
            self.contact[i].push(o.brush_pressure[i]);
        }
        self.counters.contact_lost_ticks += (o.contact_lost(UPPER) || o.contact_lost(LOWER)) as u64;
        let mut out = self.frames(&o, command.mode);
        self.faults.apply_tx(self.stepping, &mut out.frames);
        out
    }

    /// The tick whose model state first went non-finite, if it did (the plant then sends
    /// only `PlantStatus` with `State = Fault`; the loop stops).
    pub fn diverged_at(&self) -> Option<u64> {
        self.diverged_at
    }

    /// Command → delay → rate limit → lag → saturation, then the model's step inputs.
    fn actuate(&mut self, c: Command) -> StepInputs {
        let a = self.params.actuator;
        let target = if c.mode == MODE_FORCE { c.force } else { 0.0 };
        self.delay_line[self.delay_pos] = target;
        self.delay_pos = (self.delay_pos + 1) % self.delay_line.len();
        let delayed = self.delay_line[self.delay_pos];
        let t = self.tick as f64 * self.dt;
        // The tick's mean speed, so position advances by the distance travelled:
        // exact for a profile (piecewise linear), the trapezoid between the last
        // two bus samples for `SpeedCommand`. A constant speed stays bit for bit.
        let bus_mean = 0.5 * (self.bus_speed_end + self.bus_speed);
        self.bus_speed_end = self.bus_speed;
        let speed = match (self.speed_override, &self.params.speed) {
            (SpeedOverride::Constant(v), _) => v,
            (SpeedOverride::Bus, _) => bus_mean,
            (SpeedOverride::Config, SpeedSource::Constant(v)) => *v,
            (SpeedOverride::Config, SpeedSource::Profile(p)) => p.mean_speed(t, t + self.dt),
            (SpeedOverride::Config, SpeedSource::Bus) => bus_mean,
        };
        match self.faults.actuator() {
            ActuatorFault::None => {}
            // Commands keep flowing through the delay line, but the output does not move.
            ActuatorFault::Stuck => {
                return StepInputs {
                    speed,
                    damper_force: self.force,
                    brush_damping: self.applied.brush_damping,
                };
            }
            // Cut: no force; when it returns it ramps up from zero through the limits.
            ActuatorFault::Passive => {
                self.force = 0.0;
                self.coefficient = 0.0;
                return StepInputs::passive(speed);
            }
        }
        let step = (delayed - self.force).clamp(-a.rate_limit * self.dt, a.rate_limit * self.dt);
        let limited = self.force + step;
        let alpha = if a.lag > 0.0 {
            1.0 - (-self.dt / a.lag).exp()
        } else {
            1.0
        };
        let lagged = self.force + alpha * (limited - self.force);
        self.force = lagged.clamp(-a.max_force, a.max_force);
        let mut saturated = self.force != lagged;
        let brush_damping = if c.mode == MODE_DAMPING {
            let lagged = self.coefficient + alpha * (c.coefficient - self.coefficient);
            self.coefficient = lagged.clamp(0.0, a.max_coefficient);
            saturated |= self.coefficient != lagged;
            Some(self.coefficient)
        } else {
            self.coefficient = 0.0;
            None
        };
        self.counters.actuator_saturations += saturated as u64;
        StepInputs {
            speed,
            damper_force: self.force,
            brush_damping,
        }
    }

    fn frames(&mut self, o: &Outputs, mode: u8) -> TickFrames {
        let ids = self.params.ids;
        let mut out = TickFrames::default();
        let mut sat = 0;
        let mut put = |k: usize, (f, s): (Frame, bool)| {
            out.frames[k] = Some(f);
            sat += s as u64;
        };
        put(
            0,
            encode_message(
                &PLANT_FORCES,
                ids.plant_forces,
                &[
                    o.brush_pressure[UPPER],
                    o.brush_pressure[LOWER],
                    (self.tick as u32) as f64,
                ],
            ),
        );
        put(
            1,
            encode_message(
                &PLANT_MOTION,
                ids.plant_motion,
                &[
                    o.collector_disp * MM_PER_M,
                    o.collector_vel * MM_PER_M,
                    o.collector_acc,
                ],
            ),
        );
        put(
            2,
            encode_message(
                &PLANT_RAILS,
                ids.plant_rails,
                &[
                    o.rail_under[UPPER] * MM_PER_M,
                    o.rail_under[LOWER] * MM_PER_M,
                    o.span_phase,
                    o.speed * KMH_PER_M_PER_S,
                ],
            ),
        );
        if self.tick.is_multiple_of(self.params.status_every as u64) || self.diverged_at.is_some() {
            let c = &self.counters;
            let state = if self.fault || self.diverged_at.is_some() {
                can::STATE_FAULT
            } else if self.bus_down || self.bus_recovering {
                can::STATE_BUS_DOWN
            } else {
                can::STATE_RUNNING
            };
            let lost = o.contact_lost(UPPER) || o.contact_lost(LOWER);
            // 16-bit counters wrap (the DBC says so): a reader takes differences mod 2^16.
            let capped = |x: u64| (x & u16::MAX as u64) as f64;
            let [frames, signal, actuator, rail] = status_bits(self.faults.active_kinds());
            put(
                3,
                encode_message(
                    &PLANT_STATUS,
                    ids.plant_status,
                    &[
                        state as f64,
                        mode as f64,
                        self.stale as u8 as f64,
                        lost as u8 as f64,
                        self.fault as u8 as f64,
                        (c.actuator_saturations + c.encode_saturations > 0) as u8 as f64,
                        capped(self.overruns),
                        capped(c.rejected_commands()),
                        capped(c.contact_lost_ticks),
                        frames as u8 as f64,
                        signal as u8 as f64,
                        actuator as u8 as f64,
                        rail as u8 as f64,
                    ],
                ),
            );
        }
        self.counters.encode_saturations += sat;
        out
    }

    /// Override the speed source from the next tick on.
    pub fn set_speed_override(&mut self, s: SpeedOverride) {
        self.speed_override = s;
    }

    /// The speed source override in force.
    pub fn speed_override(&self) -> SpeedOverride {
        self.speed_override
    }

    /// Swap in new live parameters (model, actuator, watchdog) from the next tick on; `p`
    /// gets the old ones, so nothing is freed here. The state carries on; the actuator's
    /// delay line keeps its length (a changed `delay_ticks` in `p` is ignored).
    pub fn swap_live_params(&mut self, p: &mut LiveParams) {
        // The window model precomputes its modes: the live validator refuses model
        // changes for it, so `p.model` equals its parameters and only the rest swaps.
        if let RailModel::Report(m) = &mut self.model {
            m.swap_params(&mut p.model);
        }
        let delay = self.params.actuator.delay_ticks;
        std::mem::swap(&mut self.params.actuator, &mut p.actuator);
        self.params.actuator.delay_ticks = delay;
        std::mem::swap(&mut self.params.watchdog_ticks, &mut p.watchdog_ticks);
        std::mem::swap(&mut self.params.resync_commands, &mut p.resync_commands);
    }

    /// Ticks done.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// Model outputs after the last tick.
    pub fn outputs(&self) -> &Outputs {
        self.model.outputs()
    }

    /// What the actuator applied in the last tick.
    pub fn applied(&self) -> StepInputs {
        self.applied
    }

    /// Force of the command in effect in the last tick, N (0 when passive, stale or in damping mode).
    pub fn commanded_force(&self) -> f64 {
        self.commanded_force
    }

    /// Event counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Whether the plant runs passive because commands went stale (or never came).
    pub fn command_stale(&self) -> bool {
        self.stale
    }

    /// Contact-force statistics so far (upper, lower).
    pub fn contact_summary(&self) -> [ContactSummary; 2] {
        [
            self.contact[UPPER].contact_summary(),
            self.contact[LOWER].contact_summary(),
        ]
    }
}
