//! A bus outage is a recorded event: a run whose bus goes down and comes back, recorded
//! through the session, replays identical (the replay feeds the plant the loop's view
//! of the bus per tick, so the passive ticks and their `State = BusDown` frames match).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use collector_hil::can::{Bus, BusError, Frame, InProcessBus};
use collector_hil::controller::SkyhookController;
use collector_hil::hil::recording::{self, ConfigSource};
use collector_hil::hil::replay;
use collector_hil::hil::rt::{SimClock, TickHook, Timing};
use collector_hil::hil::session::{RecordRequest, Session};

use super::preset;

/// An in-process bus whose link is cut while `down` is set (ENETDOWN, as a link down).
struct FlakyBus {
    inner: InProcessBus,
    down: Arc<AtomicBool>,
}

impl FlakyBus {
    fn check(&self) -> Result<(), BusError> {
        if self.down.load(Ordering::Relaxed) {
            Err(BusError::Io {
                interface: "flaky".into(),
                source: std::io::Error::from_raw_os_error(libc::ENETDOWN),
            })
        } else {
            Ok(())
        }
    }
}

impl Bus for FlakyBus {
    fn send(&mut self, f: &Frame) -> Result<bool, BusError> {
        self.check()?;
        self.inner.send(f)
    }
    fn try_recv(&mut self) -> Result<Option<Frame>, BusError> {
        self.check()?;
        self.inner.try_recv()
    }
    fn describe(&self) -> String {
        "flaky".into()
    }
    fn reopen(&mut self) -> Result<(), BusError> {
        self.check()
    }
}

/// The controller end: a command every tick; the link is down for ticks 1000..1500.
struct Ctl {
    bus: InProcessBus,
    c: SkyhookController,
    ids: collector_hil::can::Ids,
    down: Arc<AtomicBool>,
}

impl TickHook for Ctl {
    fn after_tick(&mut self, tick: u64, _: &Timing) {
        while let Ok(Some(f)) = self.bus.try_recv() {
            self.c.on_frame(&self.ids, &f);
        }
        self.down
            .store((1000..1500).contains(&tick), Ordering::Relaxed);
        let _ = self.bus.send(&self.c.command(&self.ids));
    }
}

#[test]
fn a_recorded_bus_outage_replays_identical() {
    let cfg = preset("closed-loop-demo.toml", &["run.speed=\"52.5 mph\""]);
    let h = &cfg.hil;
    let setup = cfg.setup();
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = InProcessBus::pair(1 << 16);
    let down = Arc::new(AtomicBool::new(false));
    let mut bus = FlakyBus {
        inner: a,
        down: down.clone(),
    };
    let mut ctl = Ctl {
        bus: b,
        c: SkyhookController::new(2000.0, h.plant.actuator.max_force),
        ids: h.plant.ids,
        down,
    };
    let text = std::fs::read_to_string(&cfg.source).unwrap();
    let overrides = vec!["run.speed=\"52.5 mph\"".to_string()];
    let out = Session::new(&setup, Default::default(), Arc::new(AtomicBool::new(false)))
        .unwrap()
        .ring_capacity(1 << 16)
        .record(RecordRequest {
            dir: dir.path().to_path_buf(),
            command: "test".into(),
            config: ConfigSource {
                source: cfg.source.clone(),
                inputs: collector_hil::config::inputs::read_inputs(&text, &cfg.source, &overrides),
                text,
                overrides,
                resolved: serde_json::to_value(&cfg).unwrap(),
            },
            scenario: None,
            replace: true,
            simulated_clock: true,
        })
        .unwrap()
        .run(
            &mut bus,
            &mut SimClock::new(|_| 20_000),
            Some(3000),
            &mut ctl,
        )
        .unwrap();
    let timing = out.timing.unwrap();
    assert_eq!(out.plant.ticks(), 3000, "the plant ran through the outage");
    assert_eq!(timing.bus_outages, 1);
    assert!(timing.bus_down_ticks >= 400, "{}", timing.bus_down_ticks);
    let m = out.recording.unwrap().manifest.unwrap();
    assert!(m.records.complete, "{:?}", m.records);
    let rec = recording::load_recording(dir.path()).unwrap();
    assert!(
        rec.ticks.iter().any(|r| r.bus_down),
        "no bus-down row recorded"
    );
    let r = replay::replay(&rec, &setup).unwrap();
    assert!(
        r.identical(),
        "the outage replays differently: {:?}",
        r.describe_difference()
    );
}
