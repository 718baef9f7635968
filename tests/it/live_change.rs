//! A live parameter change stays: across every support crossing after it, through the
//! plant's live path, in the recording and its replay; and it is validated against the
//! config text the run started with, not the file as it is later.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use collector_hil::hil::live::{Live, Request, StatusInfo, control};
use collector_hil::hil::rt::link;
use collector_hil::hil::rt::plant::{Plant, SpeedOverride};
use collector_hil::hil::rt::{LoopParams, SimClock, run_loop};
use collector_hil::model::{Model, StepInputs};

const STIFF: &str = "rails.natural_frequency=\"160 rad/s\"";

#[test]
fn a_swapped_parameter_holds_across_many_spans() {
    let cfg = super::preset("closed-loop-demo.toml", &[]);
    let stiff = super::preset("closed-loop-demo.toml", &[STIFF]);
    let mut m = Model::<1>::new(cfg.model.clone(), cfg.integration);
    let built = Model::<1>::new(stiff.model.clone(), cfg.integration);
    let go = StepInputs::passive(100.0 / 3.6);
    for _ in 0..1000 {
        m.step(&go);
    }
    let mut p = stiff.model.clone();
    m.swap_params(&mut p);
    assert_eq!(p, cfg.model, "the old parameters come back");
    let mut spans = 0;
    for _ in 0..100_000 {
        m.step(&go);
        if m.outputs().span_entered {
            spans += 1;
            // The rates at this state are the ones of a model built with the new parameters.
            for phase in [0.0, 0.3, 0.7] {
                assert_eq!(
                    m.rates(m.state(), phase, &go),
                    built.rates(m.state(), phase, &go),
                    "span {spans}, phase {phase}"
                );
            }
        }
    }
    assert!(spans > 50, "{spans} spans");
}

/// Largest |rail deflection under the upper brush| over the last 5000 of 20000 ticks at
/// 100 km/h (about 100 spans after the change).
fn late_rail_peak(plant: &mut Plant) -> f64 {
    link::apply(
        plant,
        link::Action::Speed(SpeedOverride::Constant(100.0 / 3.6)),
    );
    let mut peak: f64 = 0.0;
    for t in 0..20_000 {
        plant.tick();
        if t >= 15_000 {
            peak = peak.max(plant.outputs().rail_under[0].abs());
        }
    }
    peak
}

#[test]
fn a_live_set_through_the_hub_holds_over_many_spans() {
    let cfg = super::preset("closed-loop-demo.toml", &[]);
    let h = &cfg.hil;
    let new_plant = |c: &collector_hil::config::Config| {
        Plant::new(c.model.clone(), c.hil.integration, c.hil.plant.clone())
    };
    let mut plant = new_plant(&cfg);
    let (mut end, client, stats) = link::link(&h.plant.ids);
    let live = Arc::new(
        Live::new(
            client,
            stats,
            StatusInfo {
                rate_hz: 1000.0,
                ..Default::default()
            },
        )
        .with_validator(Box::new(cfg.live_validator())),
    );
    let stop = Arc::new(AtomicBool::new(false));
    let driver = {
        let (live, stop) = (live.clone(), stop.clone());
        std::thread::spawn(move || {
            let r = live.handle(&Request::Set {
                key: "rails.natural_frequency".into(),
                value: "160 rad/s".into(),
            });
            stop.store(true, Ordering::Relaxed);
            r
        })
    };
    let (mut bus, _peer) = collector_hil::can::InProcessBus::pair(1 << 16);
    let params = LoopParams {
        period_ns: 1_000_000,
        overrun: h.overrun,
        max_ticks: Some(50_000_000),
    };
    run_loop(
        &mut plant,
        &mut bus,
        &mut SimClock::new(|_| 1000),
        params,
        &stop,
        None,
        &mut (),
        Some(&mut end),
    )
    .unwrap();
    let r = driver.join().unwrap();
    assert_eq!(r["ok"], true, "{r}");
    let changed = late_rail_peak(&mut plant);
    let stiff = late_rail_peak(&mut new_plant(&super::preset(
        "closed-loop-demo.toml",
        &[STIFF],
    )));
    let soft = late_rail_peak(&mut new_plant(&cfg));
    // The stiffer rail sags less (about (100/160)² of it): the changed plant is the stiff
    // one, not back on the config's rail.
    assert!(stiff < 0.6 * soft, "stiff {stiff} vs soft {soft}");
    assert!(
        (changed - stiff).abs() < 0.1 * (soft - stiff),
        "changed {changed}, stiff {stiff}, soft {soft}"
    );
}

/// `collector-hil run` on a copy of the demo config in `dir`, with a control socket and a
/// recording; killed on drop.
struct Run {
    child: Child,
    socket: PathBuf,
}

impl Run {
    fn start(dir: &Path, ticks: u64) -> Run {
        let socket = dir.join("control.sock");
        let mut child = Command::new(env!("CARGO_BIN_EXE_collector-hil"))
            .args(["run", "-c"])
            .arg(dir.join("demo.toml"))
            .args(["--interface", "inprocess", "--ticks", &ticks.to_string()])
            .arg("--record")
            .arg(dir.join("rec"))
            .arg("--set")
            .arg(format!("hil.control_socket=\"{}\"", socket.display()))
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut err = BufReader::new(child.stderr.take().unwrap());
        let mut seen = String::new();
        while !seen.contains("control socket: ") {
            let mut line = String::new();
            if err.read_line(&mut line).unwrap() == 0 {
                panic!("run exited before serving: {seen}");
            }
            seen.push_str(&line);
        }
        std::thread::spawn(move || std::io::copy(&mut err, &mut std::io::sink()));
        Run { child, socket }
    }

    fn send(&self, req: &Request) -> serde_json::Value {
        let r = control::send(&self.socket, req, Duration::from_secs(10)).unwrap();
        assert_eq!(r["ok"], true, "{req:?}: {r}");
        r
    }

    /// Wait until the plant is past `tick` (bounded: fail rather than hang).
    fn wait_past(&self, tick: u64) {
        let start = Instant::now();
        while self.send(&Request::Status)["tick"].as_u64().unwrap() <= tick {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "stuck before {tick}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn set(&self, key: &str, value: &str) -> u64 {
        let r = self.send(&Request::Set {
            key: key.into(),
            value: value.into(),
        });
        r["tick"].as_u64().unwrap()
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

#[test]
fn a_live_set_holds_in_a_run_and_an_edited_file_does_not_enter() {
    use collector_hil::hil::recording::load_recording;
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config");
    let text = std::fs::read_to_string(root.join("closed-loop-demo.toml")).unwrap();
    std::fs::write(dir.path().join("demo.toml"), &text).unwrap();
    std::fs::copy(
        root.join("demo-profile.csv"),
        dir.path().join("demo-profile.csv"),
    )
    .unwrap();
    let run = Run::start(dir.path(), 6000);
    run.wait_past(100);
    let speed_at = run.send(&Request::SetSpeed {
        speed: "100 km/h".into(),
    })["tick"]
        .as_u64()
        .unwrap();
    run.wait_past(speed_at + 1000);
    let stiff_at = run.set("rails.natural_frequency", "160 rad/s");
    run.wait_past(stiff_at + 1500);
    // An edit of the file while it runs (a stiffer brush spring), then a change of another key.
    let edited = text.replace("\"200 lbf/in\"", "\"600 lbf/in\"");
    assert_ne!(edited, text);
    std::fs::write(dir.path().join("demo.toml"), edited).unwrap();
    let damped_at = run.set("collector.damping_ratio", "0.05");
    let overrides = run.send(&Request::Status)["overrides"].to_string();
    assert!(
        overrides.contains("natural_frequency") && overrides.contains("damping_ratio"),
        "{overrides}"
    );
    let mut run = run;
    let status = run.child.wait().unwrap();
    assert!(status.success(), "{status}");
    assert!(
        damped_at + 1500 < 6000,
        "the run ended too early: {damped_at}"
    );

    let rec = dir.path().join("rec");
    let r = load_recording(&rec).unwrap();
    assert_eq!(
        std::fs::read_to_string(rec.join(&r.manifest.config.file)).unwrap(),
        text,
        "the recording holds the text the run started with"
    );
    let peak = |from: u64, to: u64| {
        r.ticks
            .iter()
            .filter(|x| (from..to).contains(&x.tick))
            .map(|x| x.rail_upper_m.abs())
            .fold(0.0, f64::max)
    };
    let soft = peak(speed_at + 500, stiff_at);
    let stiff = peak(stiff_at + 500, damped_at);
    let after_edit = peak(damped_at + 500, 6000);
    // At 160 rad/s the rail sags about (100/160)² as much, and stays so over the ~70 spans
    // after the change and after the next `set`.
    assert!(stiff < 0.6 * soft, "stiff {stiff} vs soft {soft}");
    assert!(
        after_edit < 0.6 * soft,
        "after the edit {after_edit} vs {soft}"
    );
    // The replay re-validates the recorded sets on the recorded text: identical, so the
    // edited file's spring rate never entered the plant (it did before: the replay then
    // differed from the second `set` on).
    let out = Command::new(env!("CARGO_BIN_EXE_collector-hil"))
        .arg("replay")
        .arg(&rec)
        .output()
        .unwrap();
    let said =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{said}");
    assert!(said.contains("identical: 6000 ticks"), "{said}");
}
