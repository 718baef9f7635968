//! Lock-step with the built-in reference controller runs it as a call inside the tick; the
//! run must be the one its thread at the far end of an in-process bus gives, tick for tick,
//! frame for frame and byte for byte in the recording's bus log.

use std::path::Path;
use std::time::Duration;

use collector_hil::scenario::Scenario;
use collector_hil::scenario::run::{Controller, RunOutcome, TestOptions, run_scenario};

fn shipped(name: &str) -> Scenario {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("hil-config/scenarios")
        .join(name);
    Scenario::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

fn run(sc: &Scenario, on_thread: bool, record: &Path) -> RunOutcome {
    let opts = TestOptions {
        interface: Some("inprocess".into()),
        controller: Controller::Reference { gain: 2000.0 },
        lockstep: true,
        // A wait no scheduler delay reaches: a miss would be the controller's, not the host's.
        lockstep_timeout: Duration::from_secs(10),
        record_dir: Some(record.to_path_buf()),
        live: None,
        stop: None,
        reference_on_thread: on_thread,
    };
    run_scenario(sc, &opts, None).unwrap_or_else(|e| panic!("{e}"))
}

fn same_run(name: &str) {
    let _cpu = super::cpu_heavy();
    let sc = shipped(name);
    let dir = tempfile::tempdir().unwrap();
    let threaded = run(&sc, true, &dir.path().join("thread"));
    let in_tick = run(&sc, false, &dir.path().join("in-tick"));
    assert_eq!(in_tick.info.ticks, threaded.info.ticks);
    assert_eq!(in_tick.info.lockstep_misses, 0);
    assert_eq!(threaded.info.lockstep_misses, 0);
    assert_eq!(
        in_tick.info.lockstep_matched,
        threaded.info.lockstep_matched
    );
    assert_eq!(in_tick.info.counters, threaded.info.counters);
    assert!(in_tick.info.counters.commands_received > 0);
    if let Some(k) =
        (0..threaded.samples.len()).find(|&k| in_tick.samples[k] != threaded.samples[k])
    {
        panic!(
            "{name}: tick {}: in-tick {:?} vs thread {:?}",
            k + 1,
            in_tick.samples[k],
            threaded.samples[k]
        );
    }
    assert_eq!(in_tick.samples.len(), threaded.samples.len());
    assert_eq!(
        in_tick.rx_log, threaded.rx_log,
        "{name}: the frames the plant read"
    );
    assert_eq!(in_tick.verdict.outcome, threaded.verdict.outcome);
    assert_eq!(in_tick.verdict.table(), threaded.verdict.table());
    // The recording names the same bus and holds the same frames at the same (simulated)
    // times after its start.
    // events.csv exists only when something happened live (nothing here): the same either way.
    let events = |d: &str| std::fs::read(dir.path().join(d).join("events.csv")).ok();
    assert!(
        events("thread") == events("in-tick"),
        "{name}: events.csv differs"
    );
    let manifest_of = |d: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(dir.path().join(d).join("manifest.json")).unwrap())
            .unwrap()
    };
    let manifest = |d: &str| {
        let m = manifest_of(d);
        (
            m["interface"].clone(),
            m["records"]["frames_written"].clone(),
            m["ticks"].clone(),
        )
    };
    let bus_log = |d: &str| {
        let start_us = manifest_of(d)["started_unix_ns"].as_u64().unwrap() as i64 / 1000;
        let text = std::fs::read_to_string(dir.path().join(d).join("bus.log")).unwrap();
        text.lines()
            .map(|l| {
                let (ts, rest) = l.split_once(' ').unwrap();
                let (s, us) = ts.trim_matches(['(', ')']).split_once('.').unwrap();
                let t = s.parse::<i64>().unwrap() * 1_000_000 + us.parse::<i64>().unwrap();
                (t - start_us, rest.to_string())
            })
            .collect::<Vec<_>>()
    };
    let (a, b) = (bus_log("thread"), bus_log("in-tick"));
    assert!(a.len() > 1000, "{name}: {} bus.log lines", a.len());
    assert_eq!(a.len(), b.len(), "{name}: bus.log lines");
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        // Each log starts at a wall-clock instant in ns; its lines are whole µs after it.
        assert!(
            x.1 == y.1 && (x.0 - y.0).abs() <= 1,
            "{name}: bus.log line {}: {x:?} vs {y:?}",
            k + 1
        );
    }
    let (interface, frames, ticks) = manifest("in-tick");
    assert!(interface.is_string() && frames.as_u64() > Some(0) && ticks.as_u64() > Some(0));
    assert_eq!((interface, frames, ticks), manifest("thread"));
}

#[test]
fn lockstep_in_the_tick_equals_the_controller_on_its_own_thread() {
    same_run("resonance-crossing.toml");
}

#[test]
fn lockstep_in_the_tick_equals_the_thread_through_an_actuator_fault() {
    same_run("actuator-cut-at-resonance.toml");
}
