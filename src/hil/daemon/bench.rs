//! `bench-loop`: the real loop on the in-process bus, reported like cyclictest.

use super::{DaemonError, Result, io};
use crate::can::InProcessBus;
use crate::hil::Setup;
use crate::hil::live;
use crate::hil::qos::CpuDmaLatency;
use crate::hil::rt::MonotonicClock;
use crate::hil::session::{LiveOptions, RealTime, Session};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// `bench-loop`: the real loop on the in-process bus for `ticks` ticks, reported like cyclictest.
///
/// `live`: with the live link attached and exercised the way a bench uses it — telemetry
/// into the dashboard history, and every 50 ms a status, a statistics reply, a metrics
/// scrape and a request through the rings (a speed-source switch that keeps the speed) —
/// so the figures show what live operation costs the loop.
///
/// `faults`: a fault timeline in the plant (`bench-loop --fault`), so the figures show what
/// active faults cost the tick.
pub fn bench_loop(
    cfg: &Setup,
    ticks: u64,
    with_live: bool,
    faults: crate::hil::fault::FaultTimeline,
) -> Result<String> {
    let h = &cfg.hil;
    let (mut bus, _peer) = InProcessBus::pair(1 << 16);
    let fault_texts: Vec<String> = crate::hil::faultlog::FaultBook::from_timeline(&faults)
        .entries()
        .into_iter()
        .map(|e| e.text)
        .collect();
    let rt_opts = RealTime::of(cfg);
    let never = Arc::new(AtomicBool::new(false));
    let mut session = Session::new(cfg, faults, never)?.realtime(rt_opts);
    let done = Arc::new(AtomicBool::new(false));
    let mut driver = None;
    if with_live {
        let (s, hub) = session.serve_live(LiveOptions::default(), "in-process".into())?;
        session = s;
        let done = done.clone();
        driver = Some(std::thread::spawn(move || {
            let reg = live::metrics::registry(hub.clone());
            let mut requests = 0u64;
            while !done.load(Ordering::Relaxed) {
                let _ = hub.status();
                let _ = hub.statistics();
                let _ = live::metrics::scrape(&reg);
                let r = hub.handle(&live::Request::SpeedSource {
                    source: "config".into(),
                });
                requests += (r["ok"] == true) as u64;
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
            requests
        }));
    }
    let out = session.run(&mut bus, &mut MonotonicClock, Some(ticks), &mut ())?;
    done.store(true, Ordering::Relaxed);
    let requests = match driver {
        Some(d) => Some(d.join().map_err(|_| DaemonError::Panicked("driver"))?),
        None => None,
    };
    if let Some(e) = out.sink_error {
        return Err(io("draining telemetry")(e));
    }
    let t = out.timing?;
    let plant = out.plant;
    let qos = out
        .qos
        .unwrap_or_else(|| CpuDmaLatency::request(None).outcome().clone());
    let us = |x: u64| x as f64 / 1e3;
    let row = |name: &str, hist: &hdrhistogram::Histogram<u64>| {
        format!(
            "{name:<8} min {:8.1}  avg {:8.1}  p50 {:8.1}  p90 {:8.1}  p99 {:8.1}  p99.9 {:8.1}  max {:8.1} µs",
            us(hist.min()),
            hist.mean() / 1e3,
            us(hist.value_at_quantile(0.5)),
            us(hist.value_at_quantile(0.9)),
            us(hist.value_at_quantile(0.99)),
            us(hist.value_at_quantile(0.999)),
            us(hist.max())
        )
    };
    let refused = out.rt_refused;
    let granted = |asked: bool, what: &str| {
        if !asked {
            format!("{what} not asked")
        } else if refused.iter().any(|w| w.starts_with(what)) {
            format!("{what} REFUSED")
        } else {
            format!("{what} granted")
        }
    };
    let rt_line = format!(
        "real-time: {}, {}, {}",
        match h.fifo_priority {
            Some(p) => format!("{} (priority {p})", granted(true, "SCHED_FIFO")),
            None => "SCHED_FIFO not asked".into(),
        },
        granted(h.mlockall, "mlockall"),
        qos
    );
    let health = t
        .health_warning(plant.ticks())
        .map(|w| format!("{w}\n"))
        .unwrap_or_default();
    let faults_line = if fault_texts.is_empty() {
        "faults: none".to_string()
    } else {
        format!(
            "faults: {} ({} started, {} frames dropped, {} falsified signals saturated)",
            fault_texts.join("; "),
            plant.fault_counters().started,
            plant.fault_counters().tx_dropped,
            plant.fault_counters().signal_saturations
        )
    };
    Ok(format!(
        "bench-loop: {} ticks at {:.0} Hz, {} RK4 substep(s) per tick, {} rail mode(s){}\n{faults_line}\n{rt_line}\n{}\n{}\noverruns {} ({:.3} %), skipped ticks {}\n{health}",
        plant.ticks(),
        h.plant.rate_hz,
        h.integration.substeps,
        cfg.model.modes,
        match requests {
            Some(n) => format!(", live link on ({n} requests applied, telemetry, metrics scrapes)"),
            None => String::new(),
        },
        row("latency", &t.latency),
        row("compute", &t.compute),
        t.overruns,
        100.0 * t.overruns as f64 / plant.ticks().max(1) as f64,
        t.skipped_ticks
    ))
}
