//! `bench-loop`: the real loop on the in-process bus, reported like cyclictest.

use super::{DaemonError, Result, io};
use crate::can::InProcessBus;
use crate::hil::Setup;
use crate::hil::live;
use crate::hil::qos::CpuDmaLatency;
use crate::hil::ring::{self};
use crate::hil::rt::{self, LoopParams, MonotonicClock};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use tracing::warn;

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
    live: bool,
    faults: crate::hil::fault::FaultTimeline,
) -> Result<String> {
    crate::dispatch_modes!(cfg.model.modes, bench_loop_n(cfg, ticks, live, faults))
}

pub(super) fn bench_loop_n<const N: usize>(
    cfg: &Setup,
    ticks: u64,
    with_live: bool,
    faults: crate::hil::fault::FaultTimeline,
) -> Result<String> {
    let h = &cfg.hil;
    let (mut bus, _peer) = InProcessBus::pair(1 << 16);
    let mut plant = cfg.plant::<N>()?;
    let fault_texts: Vec<String> = crate::hil::faultlog::FaultBook::from_timeline(&faults)
        .entries()
        .into_iter()
        .map(|e| e.text)
        .collect();
    plant.set_faults(faults)?;
    let refused = rt::apply_rt_options(h.fifo_priority, h.mlockall, h.cpu);
    for w in &refused {
        warn!("{w}; running without it");
    }
    let qos = CpuDmaLatency::request(h.cpu_dma_latency_us);
    let params = LoopParams {
        period_ns: rt::period_ns(h.plant.rate_hz),
        overrun: h.overrun,
        max_ticks: Some(ticks),
    };
    let (mut end, client, stats) = live::link(&h.plant.ids);
    let hub = Arc::new(live::Live::new(
        client,
        stats,
        live::RunInfo {
            rate_hz: h.plant.rate_hz,
            ..Default::default()
        },
    ));
    let (mut tx, rx) = ring::ring(h.telemetry_capacity);
    let done = Arc::new(AtomicBool::new(false));
    let workers = with_live.then(|| {
        let (driver, done) = (hub.clone(), done.clone());
        let mut sink = live::LiveSink(hub.clone());
        let tap = std::thread::spawn(move || ring::drain(rx, &mut [&mut sink]));
        let driver = std::thread::spawn(move || {
            let reg = live::metrics::registry(driver.clone());
            let mut requests = 0u64;
            while !done.load(Ordering::Relaxed) {
                let _ = driver.status();
                let _ = driver.statistics();
                let _ = live::metrics::scrape(&reg);
                let r = driver.handle(&live::Request::SpeedSource {
                    source: "config".into(),
                });
                requests += (r["ok"] == true) as u64;
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
            requests
        });
        (tap, driver)
    });
    let t = rt::run_loop(
        &mut plant,
        &mut bus,
        &mut MonotonicClock,
        params,
        &AtomicBool::new(false),
        with_live.then_some(&mut tx),
        &mut (),
        with_live.then_some(&mut end),
    )?;
    drop(tx);
    done.store(true, Ordering::Relaxed);
    let requests = match workers {
        Some((tap, driver)) => {
            tap.join()
                .map_err(|_| DaemonError::Panicked("telemetry"))?
                .map_err(io("draining telemetry"))?;
            Some(driver.join().map_err(|_| DaemonError::Panicked("driver"))?)
        }
        None => None,
    };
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
        qos.outcome()
    );
    drop(qos);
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
        N,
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
