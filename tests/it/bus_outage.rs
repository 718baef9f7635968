//! The loop through a bus outage: the plant stays passive and says bus down, I/O resumes after
//! resync; a diverging plant sends a state fault and stops the loop.

use super::preset;
use collector_hil::can::damper_command;
use collector_hil::can::{Bus, Frame, InProcessBus};
use collector_hil::controller::SkyhookController;
use collector_hil::hil::rt::plant::Plant;
use collector_hil::hil::rt::{LoopParams, SimClock, TickHook, Timing, period_ns, run_loop};
use std::sync::atomic::AtomicBool;

use super::hil_loop::*;

/// An in-process bus whose link can be cut: while `down`, every call fails with ENETDOWN
/// and reopening fails; once it is back, reopening works.
struct FlakyBus {
    inner: InProcessBus,
    down: std::sync::Arc<std::sync::atomic::AtomicBool>,
    reopens: u64,
}

impl Bus for FlakyBus {
    fn send(&mut self, f: &Frame) -> Result<bool, collector_hil::can::BusError> {
        self.check()?;
        self.inner.send(f)
    }
    fn try_recv(&mut self) -> Result<Option<Frame>, collector_hil::can::BusError> {
        self.check()?;
        self.inner.try_recv()
    }
    fn describe(&self) -> String {
        "flaky".into()
    }
    fn reopen(&mut self) -> Result<(), collector_hil::can::BusError> {
        self.check()?;
        self.reopens += 1;
        Ok(())
    }
}

impl FlakyBus {
    fn check(&self) -> Result<(), collector_hil::can::BusError> {
        if self.down.load(std::sync::atomic::Ordering::Relaxed) {
            Err(collector_hil::can::BusError::Io {
                interface: "flaky".into(),
                source: std::io::Error::from_raw_os_error(libc::ENETDOWN),
            })
        } else {
            Ok(())
        }
    }
}

#[test]
fn a_bus_outage_keeps_the_plant_running_passive_and_io_resumes() {
    use collector_hil::can::{decode, signal};
    let cfg = resonant();
    let h = &cfg.hil;
    let ids = h.plant.ids;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    let (a, b) = InProcessBus::pair(1 << 16);
    let down = std::sync::Arc::new(AtomicBool::new(false));
    let mut bus = FlakyBus {
        inner: a,
        down: down.clone(),
        reopens: 0,
    };
    // The controller end: commands every tick; the link is down for ticks 1000..1500
    // (plant time), i.e. 0.5 s.
    struct Ctl {
        bus: InProcessBus,
        c: SkyhookController,
        ids: collector_hil::can::Ids,
        down: std::sync::Arc<AtomicBool>,
        status: Vec<(u64, f64, bool)>,
    }
    impl TickHook for Ctl {
        fn after_tick(&mut self, tick: u64, _: &Timing) {
            while let Ok(Some(f)) = self.bus.try_recv() {
                self.c.on_frame(&self.ids, &f);
                if f.id == self.ids.plant_status {
                    self.status.push((
                        tick,
                        decode(signal::STATUS_STATE, &f.data),
                        decode(signal::STATUS_COMMAND_STALE, &f.data) > 0.5,
                    ));
                }
            }
            self.down.store(
                (1000..1500).contains(&tick),
                std::sync::atomic::Ordering::Relaxed,
            );
            let _ = self.bus.send(&self.c.command(&self.ids));
        }
    }
    let mut ctl = Ctl {
        bus: b,
        c: SkyhookController::new(2000.0, h.plant.actuator.max_force),
        ids,
        down,
        status: Vec::new(),
    };
    let params = LoopParams {
        period_ns: period_ns(h.plant.rate_hz),
        overrun: h.overrun,
        max_ticks: Some(3000),
    };
    let timing = run_loop(
        &mut plant,
        &mut bus,
        &mut SimClock::new(|_| 20_000),
        params,
        &AtomicBool::new(false),
        None,
        &mut ctl,
        None,
    )
    .expect("a bus error does not end the loop");
    assert_eq!(plant.ticks(), 3000, "the plant ran through the outage");
    assert_eq!(timing.bus_outages, 1);
    assert!(timing.bus_reconnects >= 1 && bus.reopens >= 1);
    assert!(timing.bus_down_ticks >= 400, "{}", timing.bus_down_ticks);
    assert_eq!(timing.last_bus_errno, libc::ENETDOWN);
    assert!(
        timing.bus_summary().contains("Network is down"),
        "{}",
        timing.bus_summary()
    );
    // Before: running and active. Right after: BusDown (3) while resyncing; then Running.
    let state_at = |range: std::ops::Range<u64>| {
        ctl.status
            .iter()
            .filter(|(t, _, _)| range.contains(t))
            .map(|&(_, s, stale)| (s, stale))
            .collect::<Vec<_>>()
    };
    assert!(
        state_at(500..990)
            .iter()
            .all(|&(s, stale)| s == 1.0 && !stale)
    );
    // Nothing gets through while the link is down; after it, running and active again.
    assert!(state_at(1001..1500).is_empty());
    let after = state_at(1500..3000);
    assert!(
        after.last().is_some_and(|&(s, stale)| s == 1.0 && !stale),
        "{after:?}"
    );
    assert!(!plant.command_stale() && !plant.bus_down());
}

#[test]
fn with_the_bus_down_the_plant_is_passive_and_says_bus_down_until_resync() {
    use collector_hil::can::{MODE_FORCE, STATE_BUS_DOWN, decode, signal};
    let cfg = resonant();
    let h = &cfg.hil;
    let mut p = h.plant.clone();
    p.resync_commands = 2;
    p.status_every = 1;
    let id = p.ids.damper_command;
    let status_id = p.ids.plant_status;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, p);
    let state = |frames: collector_hil::hil::rt::plant::TickFrames| {
        let f = frames.iter().find(|f| f.id == status_id).copied().unwrap();
        decode(signal::STATUS_STATE, &f.data)
    };
    let mut k = 0u8;
    let mut cmd = |plant: &mut Plant| {
        plant.on_frame(&damper_command(id, MODE_FORCE, k, 500.0, 0.0));
        k = k.wrapping_add(1);
    };
    for _ in 0..3 {
        cmd(&mut plant);
        plant.tick();
    }
    assert_eq!(plant.applied().damper_force, 500.0);
    plant.set_bus_down(true);
    let s = state(plant.tick());
    assert_eq!(s, STATE_BUS_DOWN as f64);
    assert_eq!(
        plant.applied().damper_force,
        0.0,
        "passive with the bus down"
    );
    plant.set_bus_down(false);
    cmd(&mut plant);
    assert_eq!(
        state(plant.tick()),
        STATE_BUS_DOWN as f64,
        "still resyncing"
    );
    cmd(&mut plant);
    assert_eq!(state(plant.tick()), 1.0, "running after the resync");
    assert_eq!(plant.applied().damper_force, 500.0);
}

/// Issue 8 (matrix: non-finite state): a plant whose state blows up (parameters the
/// config would refuse: a collector 10⁸ times lighter makes RK4 unstable) stops the loop
/// with `Diverged`, after one last `PlantStatus` with `State = Fault` and no motion or
/// force frames carrying non-finite numbers.
#[test]
fn a_diverging_plant_sends_state_fault_and_stops_the_loop() {
    use collector_hil::can::{decode, signal};
    use collector_hil::hil::rt::LoopError;
    let mut cfg = preset("tacrv-1972.toml", &[]);
    cfg.model.collector_mass *= 1e-8;
    let h = &cfg.hil;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    let (mut plant_bus, mut listener) = InProcessBus::pair(1 << 16);
    let mut clock = SimClock::new(|_| 0);
    let params = LoopParams {
        period_ns: period_ns(h.plant.rate_hz),
        overrun: h.overrun,
        max_ticks: Some(10_000),
    };
    let stop = AtomicBool::new(false);
    let r = run_loop(
        &mut plant,
        &mut plant_bus,
        &mut clock,
        params,
        &stop,
        None,
        &mut (),
        None,
    );
    let tick = match r {
        Err(LoopError::Diverged { tick }) => tick,
        other => panic!("expected Diverged, got {other:?}"),
    };
    assert!(
        tick < 10_000 && plant.ticks() == tick,
        "{tick} / {}",
        plant.ticks()
    );
    let mut frames = Vec::new();
    while let Ok(Some(f)) = listener.try_recv() {
        frames.push(f);
    }
    let last = frames.last().expect("no frames");
    assert_eq!(last.id, h.plant.ids.plant_status, "{last:?}");
    assert_eq!(
        decode(signal::STATUS_STATE, &last.data),
        collector_hil::can::STATE_FAULT as f64
    );
    // The diverged tick sent its status frame only: three frames per earlier tick plus their
    // periodic status frames, then that one.
    let normal = tick - 1;
    let every = h.plant.status_every as u64;
    assert_eq!(frames.len() as u64, 3 * normal + normal / every + 1);
}
