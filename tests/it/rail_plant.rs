//! Issue 11 in the real-time plant: the window model behind the same bus, heave from
//! `VehicleMotion` frames, rail faults on the window, and `run --record` → `replay` on it.

use std::process::Command;

use collector_hil::can::{self, Frame, VEHICLE_MOTION, encode_message};
use collector_hil::config::Config;
use collector_hil::hil::fault::{FaultTimeline, TimedFault};
use collector_hil::hil::rt::plant::Plant;
use collector_hil::model::{LOWER, UPPER};

use super::preset;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// The n = 2 resonance of the undamped collector at 1 kHz: plenty of rail motion.
fn cfg(extra: &[&str]) -> Config {
    let mut o = vec!["run.speed=\"52.5 mph\"", "hil.rate=\"1 kHz\""];
    o.extend_from_slice(extra);
    preset("tacrv-1972.toml", &o)
}

fn window_cfg(extra: &[&str]) -> Config {
    let mut o = vec!["rail_model.kind=\"window\""];
    o.extend_from_slice(extra);
    cfg(&o)
}

fn vehicle_motion(id: u16, disp_m: f64, vel_m_s: f64, counter: u8) -> Frame {
    encode_message(
        &VEHICLE_MOTION,
        id,
        &[disp_m * 1e3, vel_m_s * 1e3, counter as f64],
    )
    .0
}

/// Every signal of `a` and `b` decoded, the largest difference in LSBs.
fn max_lsb_difference(a: &Frame, b: &Frame) -> f64 {
    assert_eq!(a.id, b.id);
    let m = can::MESSAGES
        .iter()
        .find(|m| m.default_id == a.id)
        .expect("a contract message");
    m.signals
        .iter()
        .map(|s| (can::decode(s, &a.data) - can::decode(s, &b.data)).abs() / s.factor)
        .fold(0.0, f64::max)
}

#[test]
fn one_simply_supported_span_in_the_plant_sends_the_report_plants_frames() {
    let report = cfg(&[]);
    let window = window_cfg(&[]);
    assert!(report.rail_model.is_none() && window.rail_model.is_some());
    let mut a: Plant = report.setup().plant().unwrap();
    let mut b: Plant = window.setup().plant().unwrap();
    assert!(!a.is_window_model() && b.is_window_model());
    let ids = report.hil.plant.ids;
    let (mut frames, mut worst, mut scale) = (0, 0.0f64, 0.0f64);
    for t in 0..3000u64 {
        // A force command sweeping both signs, so the actuator path is exercised too.
        let cmd = can::damper_command(
            ids.damper_command,
            1,
            t as u8,
            300.0 * (t as f64 * 0.01).sin(),
            0.0,
        );
        a.on_frame(&cmd);
        b.on_frame(&cmd);
        let (fa, fb) = (a.tick(), b.tick());
        for (x, y) in fa.iter().zip(fb.iter()) {
            worst = worst.max(max_lsb_difference(x, y));
            frames += 1;
        }
        let (oa, ob) = (a.outputs(), b.outputs());
        assert_eq!(oa.span_index, ob.span_index, "tick {t}");
        for (x, y) in [
            (oa.collector_disp, ob.collector_disp),
            (oa.brush_pressure[UPPER], ob.brush_pressure[UPPER]),
            (oa.rail_under[LOWER], ob.rail_under[LOWER]),
        ] {
            scale = scale.max((x - y).abs() / x.abs().max(1e-6));
        }
    }
    println!("{frames} frames, largest difference {worst} LSB; outputs {scale:.1e} relative");
    assert!(frames >= 9000);
    // The window model equals the report model to 1e-11 of each output (it_rail_window);
    // through the codec that is at most one LSB where a value sits on a rounding edge.
    assert!(worst <= 1.0, "{worst} LSB");
    assert!(scale < 1e-9, "{scale:e}");
}

#[test]
fn continuous_rail_in_the_plant_differs_from_the_report_and_stays_finite() {
    let report = cfg(&[]);
    let window = window_cfg(&[
        "rail_model.support=\"continuous\"",
        "rail_model.spans_behind=3",
        "rail_model.spans_ahead=4",
    ]);
    let mut a: Plant = report.setup().plant().unwrap();
    let mut b: Plant = window.setup().plant().unwrap();
    let mut differs = 0.0f64;
    for _ in 0..2000 {
        a.tick();
        b.tick();
        let (oa, ob) = (a.outputs(), b.outputs());
        assert!(ob.brush_pressure.iter().all(|p| p.is_finite()));
        differs = differs.max((oa.rail_under[UPPER] - ob.rail_under[UPPER]).abs());
    }
    // Continuous rail under the brush differs from a simply supported span by a
    // visible fraction of the report's deflection (here, mm scale).
    println!("largest rail-under difference {:.3} mm", differs * 1e3);
    assert!(differs > 1e-5, "{differs}");
    assert_eq!(b.diverged_at(), None);
}

#[test]
fn heave_from_vehicle_motion_frames_equals_the_same_heave_from_a_profile() {
    let dir = tempfile::tempdir().unwrap();
    // 10 mm of heave from t = 0 and held; a suspension spring gives it a path.
    std::fs::write(
        dir.path().join("heave.csv"),
        "time_s,heave_mm\n0,10\n100,10\n",
    )
    .unwrap();
    let base = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/tacrv-1972.toml"),
    )
    .unwrap();
    let load = |rail: &str| {
        let path = dir.path().join("c.toml");
        std::fs::write(
            &path,
            format!(
                "{base}\n[rail_model]\nkind = \"window\"\nsuspension_stiffness = \"40 lbf/in\"\n{rail}"
            ),
        )
        .unwrap();
        Config::load_with_overrides(
            &path,
            &["run.speed=\"52.5 mph\"".into(), "hil.rate=\"1 kHz\"".into()],
        )
        .unwrap_or_else(|e| panic!("{e}"))
    };
    let from_profile = load("heave_profile = \"heave.csv\"\n");
    let from_bus = load("heave_from_bus = true\n");
    let none = load("");
    let ids = from_bus.hil.plant.ids;
    let mut p: Plant = from_profile.setup().plant().unwrap();
    let mut b: Plant = from_bus.setup().plant().unwrap();
    let mut n: Plant = none.setup().plant().unwrap();
    assert!(b.reads_vehicle_motion() && !p.reads_vehicle_motion());
    let mut shift = 0.0;
    for t in 0..2000u64 {
        let f = vehicle_motion(ids.vehicle_motion, 0.010, 0.0, t as u8);
        b.on_frame(&f);
        // A plant that does not read heave from the bus counts the frame as unknown.
        n.on_frame(&f);
        let (fp, fb) = (p.tick(), b.tick());
        n.tick();
        let same: Vec<_> = fp.iter().zip(fb.iter()).filter(|(x, y)| x == y).collect();
        assert_eq!(same.len(), fp.iter().count(), "tick {t}: frames differ");
        shift = b.outputs().collector_disp - n.outputs().collector_disp;
    }
    // The attachment moved 10 mm down; the collector follows by the suspension's
    // share of the springs around it (not all of it, and not nothing).
    println!("collector shift {:.3} mm for 10 mm of heave", shift * 1e3);
    assert!(shift > 0.1e-3 && shift < 10e-3, "{shift}");
    assert_eq!(b.counters().vehicle_motion, 2000);
    assert_eq!(n.counters().unknown_frames, 2000);
    // A short frame is refused and counted; the held heave carries on.
    let mut short = vehicle_motion(ids.vehicle_motion, 0.2, 0.0, 0);
    short.len = 4;
    b.on_frame(&short);
    assert_eq!(b.counters().vehicle_motion_rejected, 1);
}

#[test]
fn a_rail_defect_fault_acts_on_the_window_and_sag_faults_are_refused_by_name() {
    let window = window_cfg(&["rail_model.spans_behind=1", "rail_model.spans_ahead=1"]);
    let rate = window.hil.plant.rate_hz;
    let timeline =
        |spec: &str| FaultTimeline::new(vec![TimedFault::parse(spec).unwrap()], rate).unwrap();
    // The first tick whose upper brush force the fault changes, on `c`'s plant.
    let first_change = |c: &Config| {
        let mut clean: Plant = c.setup().plant().unwrap();
        let mut faulted: Plant = c.setup().plant().unwrap();
        faulted
            .set_faults(timeline(
                "rail-defect span=1 position=1m shape=step height=5mm",
            ))
            .unwrap_or_else(|e| panic!("{e}"));
        let mut first = None;
        let mut largest = 0.0f64;
        for t in 0..400u64 {
            clean.tick();
            faulted.tick();
            let d = (clean.outputs().brush_pressure[UPPER]
                - faulted.outputs().brush_pressure[UPPER])
                .abs();
            if d > 0.0 {
                first.get_or_insert(t);
            }
            largest = largest.max(d);
        }
        (first.expect("the defect changed nothing"), largest)
    };
    // 52.5 mph reaches 1 m into span 1 (4.81 m) at 0.205 s: the step of tick 204.
    let (w_first, w_largest) = first_change(&window);
    let (r_first, _) = first_change(&cfg(&[]));
    println!("defect first felt at tick {w_first} (report model {r_first}), {w_largest:.1} N");
    assert_eq!(
        w_first, r_first,
        "window and report model place the defect apart"
    );
    assert!((203..=206).contains(&w_first), "{w_first}");
    assert!(w_largest > 10.0, "{w_largest}");
    let mut p: Plant = window.setup().plant().unwrap();
    let e = p
        .set_faults(timeline("rail-sag from_span=0 to_span=3 factor=1.5"))
        .unwrap_err()
        .to_string();
    for part in ["fault[0]", "rail-sag", "report model"] {
        assert!(e.contains(part), "{part} not in: {e}");
    }
}

#[test]
fn run_records_the_window_model_and_replay_reproduces_it() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let sock = format!(
        "hil.control_socket=\"{}\"",
        dir.path().join("c.sock").display()
    );
    let sets = [
        // The window model has linear contact only; `run`'s preset is one-sided.
        "collector.contact=linear",
        "rail_model.kind=\"window\"",
        "rail_model.support=\"continuous\"",
        "rail_model.spans_behind=2",
        "rail_model.spans_ahead=2",
    ];
    let mut run = bin();
    run.args(["run", "--interface", "inprocess", "--ticks", "1500"])
        .args(["--set", &sock]);
    for s in sets {
        run.args(["--set", s]);
    }
    let out = run.arg("--record").arg(&rec).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("rail model: window"), "{text}");
    let replay = bin().arg("replay").arg(&rec).output().unwrap();
    let r = String::from_utf8_lossy(&replay.stdout);
    assert!(replay.status.success(), "{r}");
    assert!(r.contains("identical: 1500 ticks"), "{r}");
    // The same recording on simply supported spans is not the same run: the replay
    // really builds the continuous window from the recorded config.
    let what_if = bin()
        .arg("replay")
        .arg(&rec)
        .args(["--set", "rail_model.support=\"simple\""])
        .args(["-o"])
        .arg(dir.path().join("what-if"))
        .output()
        .unwrap();
    let w = String::from_utf8_lossy(&what_if.stdout);
    assert!(
        what_if.status.success(),
        "{w}\n{}",
        String::from_utf8_lossy(&what_if.stderr)
    );
    assert!(w.contains("differs: first at tick 1"), "{w}");
}

#[test]
fn offline_commands_refuse_heave_from_the_bus_by_key() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["simulate", "--duration", "0.1 s", "-o"])
        .arg(dir.path().join("s.csv"))
        .args([
            "--set",
            "rail_model.kind=\"window\"",
            "--set",
            "rail_model.suspension_stiffness=\"40 lbf/in\"",
            "--set",
            "rail_model.heave_from_bus=true",
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(e.contains("rail_model.heave_from_bus"), "{e}");
    assert!(!dir.path().join("s.csv").exists());
    // Without a path for heave into the model, the key is refused at load.
    let e = Config::load_with_overrides(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/tacrv-1972.toml"),
        &[
            "rail_model.kind=\"window\"".into(),
            "rail_model.heave_from_bus=true".into(),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("rail_model.heave_from_bus") && e.contains("no path"),
        "{e}"
    );
}

#[test]
fn a_scenario_runs_on_the_window_model_and_its_folder_replays_identical() {
    let dir = tempfile::tempdir().unwrap();
    let config =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/closed-loop-demo.toml");
    let scenario = |name: &str, set: &str| {
        let path = dir.path().join(format!("{name}.toml"));
        std::fs::write(
            &path,
            format!(
                "config = {:?}\nset = [{set}]\nspeed = \"52.5 mph\"\nduration = \"3 s\"\n\n\
                 [[criterion]]\nquantity = \"collector_displacement_max\"\nlimit = \"5 mm\"\n",
                config.display().to_string()
            ),
        )
        .unwrap();
        path
    };
    let window = scenario(
        "window",
        "\"collector.contact=linear\", \"rail_model.kind=\\\"window\\\"\", \"rail_model.support=\\\"continuous\\\"\", \
         \"rail_model.spans_behind=3\", \"rail_model.spans_ahead=4\"",
    );
    let report = scenario("report", "");
    let out = dir.path().join("out");
    let run = bin()
        .args([
            "test",
            "--interface",
            "inprocess",
            "--controller",
            "reference",
            "--lockstep",
            // Far above any scheduling delay: a miss must not depend on host speed.
            "--lockstep-timeout",
            "10 s",
        ])
        .arg(&window)
        .arg(&report)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let ticks = |name: &str| std::fs::read_to_string(out.join(name).join("ticks.csv")).unwrap();
    let (w, r) = (ticks("window"), ticks("report"));
    assert_eq!(w.lines().count(), r.lines().count());
    assert_ne!(w, r, "the window scenario ran the report model");
    let replay = bin()
        .arg("replay")
        .arg(out.join("window"))
        .output()
        .unwrap();
    let t = String::from_utf8_lossy(&replay.stdout);
    assert!(t.contains("identical: 3000 ticks"), "{t}");
}

#[test]
fn the_kernel_filter_lets_vehicle_motion_through_only_when_the_plant_reads_it() {
    use collector_hil::hil::daemon::plant_filter;
    let ids = cfg(&[]).hil.plant.ids;
    let (d, s, v) = (ids.damper_command, ids.speed_command, ids.vehicle_motion);
    assert_eq!(plant_filter(&cfg(&[]).setup()), vec![d, s]);
    assert_eq!(plant_filter(&window_cfg(&[]).setup()), vec![d, s]);
    let bus_heave = window_cfg(&[
        "rail_model.suspension_stiffness=\"40 lbf/in\"",
        "rail_model.heave_from_bus=true",
    ]);
    assert_eq!(plant_filter(&bus_heave.setup()), vec![d, s, v]);
}

#[test]
fn heave_velocity_from_the_bus_enters_the_vehicle_damper_and_goes_to_zero_when_stale() {
    use collector_hil::model::rail::{VehicleHeave, WindowModel};
    let c = window_cfg(&[
        "collector.vehicle_damping=\"20 lbf*s/in\"",
        "rail_model.heave_from_bus=true",
    ]);
    let ids = c.hil.plant.ids;
    let rail = c.rail_model.clone().unwrap();
    let mut plant: Plant = c.setup().plant().unwrap();
    let mut model = WindowModel::new(
        c.model.clone(),
        rail.window,
        c.hil.integration,
        [None, None],
    )
    .unwrap();
    let watchdog = c.hil.plant.watchdog_periods as u64;
    let (sent, ticks) = (500u64, 700u64);
    let mut moved = 0.0f64;
    for t in 0..ticks {
        if t < sent {
            plant.on_frame(&vehicle_motion(ids.vehicle_motion, 0.002, 0.05, t as u8));
        }
        plant.tick();
        // The last frame came before tick `sent - 1`; past the watchdog the velocity is 0.
        let vel = if t <= sent - 1 + watchdog { 0.05 } else { 0.0 };
        model.step(&plant.applied(), VehicleHeave { disp: 0.002, vel });
        assert_eq!(
            plant.outputs().collector_disp,
            model.outputs().lead.collector_disp,
            "tick {t}"
        );
        moved =
            moved.max((model.outputs().lead.collector_disp - plant.outputs().collector_disp).abs());
    }
    assert_eq!(moved, 0.0);
    assert_eq!(plant.counters().vehicle_motion, sent);
    assert_eq!(plant.counters().vehicle_motion_stale, 1);
    // The velocity did act: without it the collector ends elsewhere.
    let mut still = WindowModel::new(
        c.model.clone(),
        c.rail_model.clone().unwrap().window,
        c.hil.integration,
        [None, None],
    )
    .unwrap();
    let mut fresh: Plant = c.setup().plant().unwrap();
    for _ in 0..sent {
        fresh.tick();
        still.step(
            &fresh.applied(),
            VehicleHeave {
                disp: 0.002,
                vel: 0.0,
            },
        );
    }
    let mut again: Plant = c.setup().plant().unwrap();
    for t in 0..sent {
        again.on_frame(&vehicle_motion(ids.vehicle_motion, 0.002, 0.05, t as u8));
        again.tick();
    }
    let d = (again.outputs().collector_disp - still.outputs().lead.collector_disp).abs();
    println!(
        "heave velocity 50 mm/s moved the collector {:.4} mm",
        d * 1e3
    );
    assert!(d > 1e-6, "{d}");
}
