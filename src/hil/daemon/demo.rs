//! The closed-loop demo: plant and reference controller, passive then controlled.

use super::sender::controller_on;
use super::{DaemonError, Result, io, open_bus};
use crate::can::{Bus, InProcessBus, SocketCanBus};
use crate::controller::SkyhookController;
use crate::hil::Setup;
use crate::hil::fault::FaultTimeline;
use crate::hil::ring::RecordSink;
use crate::hil::rt::record::Record;
use crate::hil::rt::{self, MonotonicClock, Timing};
use crate::hil::session::Session;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// One demo run: (speed m/s, collector displacement m) per tick, contact statistics, timing.
pub(super) struct DemoRun {
    trace: Vec<(f64, f64)>,
    contact: [crate::model::ContactSummary; 2],
    timing: Timing,
}

pub(super) fn demo_run(
    cfg: &Setup,
    plant_bus: Box<dyn Bus>,
    controller_bus: Option<Box<dyn Bus>>,
    ticks: u64,
) -> Result<DemoRun> {
    let h = cfg.hil.clone();
    let stop = Arc::new(AtomicBool::new(false));
    /// (speed, collector displacement) per tick record.
    struct Trace(Vec<(f64, f64)>);
    impl RecordSink for Trace {
        fn record(&mut self, r: &Record) -> std::io::Result<()> {
            if let Record::Tick(t) = r {
                self.0.push((t.applied.speed, t.outputs.collector_disp));
            }
            Ok(())
        }
    }
    let ctl = controller_bus.map(|mut bus| {
        let stop = stop.clone();
        let ids = h.plant.ids;
        let (c, max_force, rate) = (2000.0, h.plant.actuator.max_force, h.plant.rate_hz);
        std::thread::spawn(move || {
            let mut ctl = SkyhookController::new(c, max_force);
            controller_on(bus.as_mut(), ids, &mut ctl, rate, None, &stop)
        })
    });
    let mut trace = Trace(Vec::new());
    // The demo runs to its end: a signal takes the default action.
    let never = Arc::new(AtomicBool::new(false));
    let mut bus = plant_bus;
    let out = Session::new(cfg, FaultTimeline::default(), never)?
        .sink(&mut trace)
        .run(bus.as_mut(), &mut MonotonicClock, Some(ticks), &mut ())?;
    stop.store(true, Ordering::Relaxed);
    if let Some(t) = ctl {
        t.join().map_err(|_| DaemonError::Panicked("controller"))?;
    }
    if let Some(e) = out.sink_error {
        return Err(io("collecting the demo trace")(e));
    }
    Ok(DemoRun {
        trace: trace.0,
        contact: out.plant.contact_summary(),
        timing: out.timing?,
    })
}

/// The closed-loop demo: plant and reference controller at the configured rate through the
/// config's speed profile, passive then controlled; plot and statistics to `out`.
pub fn demo(cfg: &Setup, out: &std::path::Path, seconds: f64) -> Result<()> {
    let ticks = (seconds * cfg.hil.plant.rate_hz).round() as u64;
    let vcan = SocketCanBus::open(&cfg.hil.interface).is_ok();
    println!(
        "closed-loop demo: {} ticks at {:.0} Hz on {} ({}), passive then skyhook",
        ticks,
        cfg.hil.plant.rate_hz,
        if vcan {
            cfg.hil.interface.as_str()
        } else {
            "the in-process bus"
        },
        if vcan { "SocketCAN" } else { "no vcan0 here" }
    );
    let buses = || -> Result<(Box<dyn Bus>, Box<dyn Bus>)> {
        if vcan {
            Ok((open_bus(&cfg.hil)?, open_bus(&cfg.hil)?))
        } else {
            let (a, b) = InProcessBus::pair(1 << 16);
            Ok((Box::new(a), Box::new(b)))
        }
    };
    // The passive run keeps the controller's end open but silent: it reads and discards
    // what the plant sends, as a silent controller's socket would, so the in-process queue
    // (65,536 frames) does not fill in a long run and count the plant's frames as dropped.
    let (p, silent) = buses()?;
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let reader = {
        let done = done.clone();
        let mut silent = silent;
        std::thread::spawn(move || {
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                while let Ok(Some(_)) = silent.try_recv() {}
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
        })
    };
    let passive_run = demo_run(cfg, p, None, ticks);
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = reader.join();
    let passive_run = passive_run?;
    let (p, c) = buses()?;
    let active_run = demo_run(cfg, p, Some(c), ticks)?;
    let (passive, active) = (&passive_run.trace, &active_run.trace);
    let inch = crate::units::INCH;
    let series = |name: &str, t: &[(f64, f64)]| crate::report::plot::Series {
        name: name.to_string(),
        points: t
            .iter()
            .step_by(10)
            .map(|&(v, y)| (crate::units::to_mph(v), y / inch))
            .collect(),
        markers: false,
    };
    let chart = crate::report::plot::Chart {
        title: format!(
            "Closed loop at {:.0} Hz: collector displacement through the speed profile",
            cfg.hil.plant.rate_hz
        ),
        x_label: "speed (mph)".into(),
        y_label: "collector displacement (in)".into(),
        log_y: false,
        series: vec![
            series("passive (no controller)", passive),
            series(
                if vcan {
                    "skyhook controller over CAN"
                } else {
                    "skyhook controller over the in-process bus"
                },
                active,
            ),
        ],
        bands: vec![],
    };
    let amp = |t: &[(f64, f64)]| t.iter().map(|x| x.1.abs()).fold(0.0, f64::max) / inch;
    let summary = format!(
        "# Closed-loop demo\n\nbus: {}\n\n| run | largest collector displacement | upper brush | timing |\n|---|---|---|---|\n| passive | {:.3} in | {} | {} |\n| skyhook | {:.3} in | {} | {} |\n",
        if vcan {
            cfg.hil.interface.as_str()
        } else {
            "in-process"
        },
        amp(passive),
        passive_run.contact[0],
        passive_run.timing.summary(),
        amp(active),
        active_run.contact[0],
        active_run.timing.summary()
    );
    crate::report::output::write_atomically(&out.join("demo.svg"), |w| {
        w.write_all(chart.to_svg().as_bytes())
    })
    .map_err(io(format!("writing {}", out.join("demo.svg").display())))?;
    crate::report::output::write_atomically(&out.join("summary.md"), |w| {
        w.write_all(summary.as_bytes())
    })
    .map_err(io(format!("writing {}", out.join("summary.md").display())))?;
    println!("{summary}");
    for (name, run) in [("passive", &passive_run), ("skyhook", &active_run)] {
        if let Some(w) = run.timing.health_warning(ticks) {
            println!("{name} run: {w}");
        }
    }
    let period = rt::period_ns(cfg.hil.plant.rate_hz);
    println!(
        "plant time = ticks × period = {ticks} × {:.3} ms = {:.3} s per run\nwrote {}/demo.svg and summary.md",
        period as f64 / 1e6,
        ticks as f64 * period as f64 * 1e-9,
        out.display()
    );
    Ok(())
}
