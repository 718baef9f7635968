//! The plant: the model plus what stands between it and the bus — command
//! validation, the watchdog, the actuator (saturation, rate limit, lag, transport
//! delay), the speed source, contact statistics, and the frame codec.
//!
//! Pure like the model: no I/O, no clock (time is the tick count), and no
//! allocation after [`Plant::new`]. The real-time loop hands it received frames
//! and sends what [`Plant::tick`] writes.

mod actuator;
mod command;
mod counters;
mod frames;
mod params;
mod report;

pub(crate) use counters::with_counters;
pub use counters::{
    COUNTER_COUNT, COUNTERS, CounterInfo, CounterValue, Counters, Metric, ValueKind,
};
pub use frames::{TICK_FRAMES, TickFrames};
pub use params::{ActuatorParams, LiveParams, PlantParams, SpeedOverride, SpeedSource};

use super::fault_engine::{FaultCounters, FaultEngine, FaultSlot};
use crate::can::{MODE_FORCE, MODE_PASSIVE};
use crate::hil::fault::{FaultError, FaultSpec, FaultTimeline};
use crate::model::IntegrationParameters;
use crate::model::rail::{RailError, RailSetup, VehicleHeave, WindowModel};
use crate::model::{ContactSummary, Running};
use crate::model::{LOWER, ModelParams, Outputs, StepInputs, UPPER};
use crate::model::{MAX_SPAN_CHANGES, SpanChange};
use report::ReportModel;

/// A valid damper command as the actuator takes it.
#[derive(Clone, Copy, Debug)]
struct Command {
    mode: u8,
    force: f64,
    coefficient: f64,
}

/// Track length a random irregularity is generated for in the plant, m; the profile
/// repeats after it (a generated profile is periodic, so without a seam).
pub const PLANT_TRACK_LENGTH: f64 = 20_000.0;

/// The rail model a plant integrates.
// The report model stays inline (its tick chases no pointer); there is one plant per run.
#[allow(clippy::large_enum_variant)]
enum RailModel {
    /// The report's: one span, the rail modes reset on entering the next.
    Report(ReportModel),
    /// The window of spans (persistent rail modes, continuous rail, second
    /// collector, irregularity, heave).
    Window {
        /// The model (boxed: its state is on the heap anyway).
        model: Box<WindowModel>,
        /// Where heave comes from (a profile, the bus, or none).
        setup: RailSetup,
    },
}

impl RailModel {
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
    /// Lift-offs so far per brush (the window model has linear contact only: none).
    fn lift_offs(&self) -> [u64; 2] {
        match self {
            RailModel::Report(m) => m.lift_offs(),
            RailModel::Window { .. } => [0; 2],
        }
    }
}

/// The plant emulator, for any rail-mode count (the model's, `ModelParams::modes`).
pub struct Plant {
    model: RailModel,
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
    /// One-sided contact: send `PlantContact` every tick.
    contact_frames: bool,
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
    /// The `Counter` of the command `on_frame` last accepted, until the loop takes it.
    accepted: Option<u8>,
    /// The tick being stepped (`tick` before it advances), for the fault engine.
    stepping: u64,
    /// Heave from the last valid `VehicleMotion` frame (held when stale).
    bus_heave: VehicleHeave,
    /// Tick (plus skipped ticks) of the last valid `VehicleMotion` frame.
    last_heave_tick: Option<u64>,
    /// The bus heave is stale (velocity zeroed until the next valid frame).
    heave_stale: bool,
}

impl Plant {
    /// A plant at tick 0. `integration.dt` must equal `1 / rate_hz` (config validation ensures it).
    pub fn new(
        model: ModelParams,
        integration: IntegrationParameters,
        params: PlantParams,
    ) -> Plant {
        let delay_line = vec![0.0; params.actuator.delay_ticks as usize + 1];
        let faults = FaultEngine::new(params.ids);
        Plant {
            contact_frames: model.contact != crate::model::ContactModel::Linear,
            model: RailModel::Report(ReportModel::new(model, integration)),
            dt: integration.dt,
            params,
            tick: 0,
            latest: None,
            last_counter: None,
            accepted: None,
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
    ) -> Result<Plant, RailError> {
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
        let now = self.tick + self.skipped;
        self.watch_commands(now);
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
                        now.saturating_sub(t) <= self.params.watchdog_periods as u64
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
            for (k, f) in out.frames.iter_mut().enumerate() {
                if k != frames::STATUS_SLOT {
                    *f = None;
                }
            }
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
        std::mem::swap(&mut self.params.watchdog_periods, &mut p.watchdog_periods);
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
