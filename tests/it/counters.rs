//! Every plant counter reaches every place that shows it, each with its own value: the
//! metrics text, the `ctl stats` reply, `ticks.csv`, the MDF channels, the manifest (and
//! so `summary.json`, which serialises the same `Counters`) and the run's summary line.

use std::collections::HashMap;
use std::sync::Arc;

use collector_hil::hil::live::{Live, StatusInfo as LiveInfo, metrics};
use collector_hil::hil::recording::{self, ConfigSource, Recorder, RecordingHeader};
use collector_hil::hil::ring::RecordSink;
use collector_hil::hil::rt::link::link;
use collector_hil::hil::rt::plant::{COUNTER_COUNT, COUNTERS, Counters, Metric, ValueKind};
use collector_hil::hil::rt::record::{Dropped, Record, TickRecord};
use serde_json::json;

const RATE_HZ: f64 = 1000.0;

/// Each counter a value no other has (a flag can only be 1: no count is 1).
fn distinct() -> Counters {
    let v: [u64; COUNTER_COUNT] = std::array::from_fn(|k| match COUNTERS[k].kind {
        ValueKind::Flag => 1,
        ValueKind::Count | ValueKind::Signed => 1000 + 37 * k as u64,
    });
    Counters::from_values(&v)
}

/// The series a counter is exported as. The naming rule is stated here, apart from the
/// declaration, so a declaration that swaps two metric names fails too: a metric is
/// named as its counter, but for these pinned few.
fn series(name: &str, metric: Metric) -> String {
    let pinned = [
        (
            "rejected_length",
            "commands_rejected_total{reason=\"length\"}",
        ),
        (
            "rejected_counter",
            "commands_rejected_total{reason=\"counter\"}",
        ),
        (
            "rejected_range",
            "commands_rejected_total{reason=\"range\"}",
        ),
        (
            "rejected_not_finite",
            "commands_rejected_total{reason=\"not_finite\"}",
        ),
        ("speed_rejected", "speed_commands_rejected_total"),
        ("contact_lost_ticks", "contact_lost_seconds"),
    ];
    let s = match pinned.iter().find(|(n, _)| *n == name) {
        Some((_, s)) => s.to_string(),
        None => match metric {
            Metric::Counter(_) => format!("{name}_total"),
            _ => name.to_string(),
        },
    };
    format!("collector_hil_{s}")
}

#[test]
fn every_counter_reaches_metrics_stats_ticks_csv_mdf_manifest_and_summary_with_its_value() {
    let c = distinct();
    let values = c.values();

    // Live: the loop's store, then a scrape and the stats reply.
    let ids = collector_hil::can::Ids::default();
    let (_end, client, stats) = link(&ids);
    stats.store_counters(&c);
    let live = Arc::new(Live::new(
        client,
        stats,
        LiveInfo {
            rate_hz: RATE_HZ,
            ..Default::default()
        },
    ));
    let text = metrics::scrape(&metrics::registry(live.clone()));
    let scraped: HashMap<&str, f64> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| l.rsplit_once(' '))
        .map(|(n, v)| (n, v.parse().unwrap()))
        .collect();
    let statistics = live.statistics();

    // Recording: one tick with these counters, closed with them.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    let mut rec = Recorder::create(
        &dir,
        RecordingHeader {
            command: "test".into(),
            interface: "inprocess".into(),
            can_fd: false,
            rate_hz: RATE_HZ,
            period_ns: 1_000_000,
            clock_origin_ns: 0,
            start_unix_ns: 0,
            config: ConfigSource::default(),
            scenario: None,
            ring_capacity: 16,
        },
    )
    .unwrap();
    rec.record(&Record::Tick(TickRecord {
        tick: 1,
        wake_ns: 0,
        latency_ns: 0,
        compute_ns: 0,
        overruns: 0,
        fault: false,
        command_stale: false,
        commanded_force: 0.0,
        faults: 0,
        applied: collector_hil::model::StepInputs::passive(1.0),
        outputs: Default::default(),
        counters: c,
    }))
    .unwrap();
    let manifest = rec.close("test", None, &c, Dropped::default(), 1).unwrap();
    let mut csv = csv::Reader::from_path(dir.join(recording::files::TICKS)).unwrap();
    let header = csv.headers().unwrap().clone();
    let row = csv.records().next().unwrap().unwrap();
    let loaded = recording::load_recording(&dir).unwrap();
    assert_eq!(loaded.ticks.len(), 1);
    assert_eq!(loaded.ticks[0].counters(), c);
    let mdf = mf4_rs::api::mdf::MDF::from_file(dir.join("ticks.mf4").to_str().unwrap()).unwrap();

    let summary = collector_hil::hil::daemon::counters_summary(&c);
    let summary: HashMap<&str, &str> = summary
        .strip_prefix("counters: ")
        .unwrap()
        .split(", ")
        .map(|p| p.split_once(' ').unwrap())
        .collect();

    let mut seen_series = Vec::new();
    for (info, v) in values {
        let name = info.name;
        let json_value = match info.kind {
            ValueKind::Flag => json!(v == 1),
            ValueKind::Count => json!(v),
            ValueKind::Signed => json!(v as i64),
        };
        let number = info.as_f64(v);

        let s = series(name, info.metric);
        let want = match info.metric {
            Metric::TickSeconds(_) => number / RATE_HZ,
            _ => number,
        };
        assert_eq!(
            scraped.get(s.as_str()),
            Some(&want),
            "{name}: {s} in\n{text}"
        );
        seen_series.push(s);

        assert_eq!(statistics[name], json_value, "{name} in stats {statistics}");

        let col = header.iter().position(|h| h == name);
        let col = col.unwrap_or_else(|| panic!("{name} not a ticks.csv column: {header:?}"));
        assert_eq!(&row[col], info.show(v), "{name} in ticks.csv");

        let ch = mdf.channel(name);
        let ch = ch.unwrap_or_else(|| panic!("{name} not an MDF channel"));
        assert_eq!(ch.values_as_f64().unwrap(), [number], "{name} in ticks.mf4");
        assert_eq!(ch.unit().unwrap().unwrap_or_default(), info.unit, "{name}");

        assert_eq!(
            manifest.counters[name], json_value,
            "{name} in the manifest"
        );
        assert_eq!(summary.get(name), Some(&info.show(v).as_str()), "{name}");
    }
    seen_series.sort();
    seen_series.dedup();
    assert_eq!(
        seen_series.len(),
        COUNTER_COUNT,
        "two counters share a series"
    );
    // summary.json's `run.counters` is this same serialisation.
    assert_eq!(loaded.manifest.counters, serde_json::to_value(c).unwrap());
}
