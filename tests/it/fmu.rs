//! The plant as an FMU (docs/fmu.md): the instance against the model and the reference
//! controller bit for bit, its refusals, its resources; then the packed .fmu in fmpy
//! (validation, `simulate`'s CSV, a Python skyhook loop). The fmpy part needs the shared
//! library (`cargo build --release -p collector-hil-fmu`) and python3 with fmpy: it skips
//! without them unless COLLECTOR_HIL_REQUIRE_FMU=1 (.ci/run sets it).

use std::path::{Path, PathBuf};
use std::process::Command;

use collector_hil::config::Config;
use collector_hil::controller::SkyhookController;
use collector_hil::fmu::{FmuPlant, Kind, Resources, StepEnd, Value};
use collector_hil::hil::rt::plant::SpeedOverride;
use collector_hil::model::{Model, StepInputs};

use super::preset;

/// The demo plant with the offline step equal to the tick (1 ms, 10 RK4 substeps), so
/// `simulate` and the plant integrate alike.
const SAME_STEP: [&str; 2] = ["integrator.step=\"1 ms\"", "integrator.substeps=10"];
/// 52.5 mph, the first resonance, in m/s as both sides parse it.
const RESONANCE: f64 = 23.4696;

fn demo() -> Config {
    preset("closed-loop-demo.toml", &SAME_STEP)
}

fn vr(p: &FmuPlant, name: &str) -> u32 {
    p.variables().iter().find(|v| v.name == name).unwrap().vr
}

fn get(p: &FmuPlant, name: &str) -> f64 {
    match p.get(vr(p, name), Kind::Float64).unwrap() {
        Value::F64(x) => x,
        v => panic!("{name}: {v:?}"),
    }
}

fn started(cfg: &Config, speed: f64) -> FmuPlant {
    let mut p = FmuPlant::new(cfg).unwrap();
    p.set(vr(&p, "speed"), Value::F64(speed), true).unwrap();
    p
}

fn step(p: &mut FmuPlant, ticks: u64) -> StepEnd {
    let dt = p.tick_period();
    p.do_step(p.time(), ticks as f64 * dt).unwrap()
}

#[test]
fn passive_fmu_outputs_equal_the_models_bit_for_bit() {
    let cfg = demo();
    let mut fmu = started(&cfg, RESONANCE);
    let mut model = Model::<1>::new(cfg.model.clone(), cfg.integration);
    for k in 0..2000 {
        // Communication steps of 1 and of 7 ticks: the result must not depend on them.
        let n = if k % 2 == 0 { 1 } else { 7 };
        assert_eq!(step(&mut fmu, n), StepEnd::Completed);
        for _ in 0..n {
            model.step(&StepInputs::passive(RESONANCE));
        }
        let o = model.outputs();
        let want = [
            ("position", o.position),
            ("collector_disp", o.collector_disp),
            ("collector_vel", o.collector_vel),
            ("collector_acc", o.collector_acc),
            ("rail_upper_under", o.rail_under[0]),
            ("rail_lower_midspan", o.rail_midspan[1]),
            ("brush_upper_pressure", o.brush_pressure[0]),
            ("brush_lower_pressure", o.brush_pressure[1]),
            ("span_phase", o.span_phase),
        ];
        for (name, x) in want {
            assert_eq!(get(&fmu, name).to_bits(), x.to_bits(), "{name} at step {k}");
        }
    }
}

/// The window model behind the FMU: on one simply supported span (0 + 1 + 0) it is the
/// report model's system in other coordinates, so the two FMUs agree to rounding.
#[test]
fn the_window_model_fmu_on_one_simply_supported_span_equals_the_report_model_fmu() {
    // Both with the linear contact the window model has.
    let report = preset(
        "closed-loop-demo.toml",
        &[SAME_STEP[0], SAME_STEP[1], "collector.contact=linear"],
    );
    let window = preset(
        "closed-loop-demo.toml",
        &[
            SAME_STEP[0],
            SAME_STEP[1],
            "rail_model.kind=\"window\"",
            "rail_model.support=\"simple\"",
            // The window model has linear contact only; the preset's is one-sided.
            "collector.contact=linear",
        ],
    );
    assert!(
        window.rail_model.is_some(),
        "the window model is configured"
    );
    let mut a = started(&report, RESONANCE);
    let mut b = started(&window, RESONANCE);
    let names = [
        "collector_disp",
        "collector_vel",
        "brush_upper_pressure",
        "brush_lower_pressure",
        "rail_upper_midspan",
    ];
    // Largest difference and largest magnitude of each output over the run.
    let mut diff = [0.0f64; 5];
    let mut size = [0.0f64; 5];
    for _ in 0..2000 {
        assert_eq!(step(&mut a, 1), StepEnd::Completed);
        assert_eq!(step(&mut b, 1), StepEnd::Completed);
        for (k, name) in names.iter().enumerate() {
            let (x, y) = (get(&a, name), get(&b, name));
            assert!(y.is_finite(), "{name}: {y}");
            diff[k] = diff[k].max((x - y).abs());
            size[k] = size[k].max(x.abs());
        }
    }
    // Other coordinates, other roundings: equal to the bit would mean the report model ran.
    assert!(
        diff.iter().any(|&d| d > 0.0),
        "bit for bit the report model's: the window model did not run"
    );
    // The window model's own test holds it to 1e-11 of the report model
    // (`it::rail_window`); through the plant and the FMU, the same bound with room.
    for k in 0..names.len() {
        assert!(size[k] > 0.0, "{}: all zero", names[k]);
        assert!(
            diff[k] <= 1e-8 * size[k],
            "{}: differs by {:e} of {:e}",
            names[k],
            diff[k],
            size[k]
        );
    }
}

/// The built-in reference controller in lock-step with the plant, collector displacement per tick.
fn reference_skyhook(cfg: &Config, speed: f64, ticks: usize) -> Vec<f64> {
    let mut plant = cfg.setup().plant().unwrap();
    plant.set_speed_override(SpeedOverride::Constant(speed));
    let ids = plant.ids();
    let mut ctl = SkyhookController::new(2000.0, cfg.hil.plant.actuator.max_force);
    (0..ticks)
        .map(|_| {
            plant.on_frame(&ctl.command(&ids));
            for f in plant.tick().iter() {
                ctl.on_frame(&ids, f);
            }
            plant.outputs().collector_disp
        })
        .collect()
}

/// The skyhook law over the FMU's inputs and CAN outputs, as tests/fmu/check_fmu.py runs it.
fn fmu_skyhook(cfg: &Config, speed: f64, ticks: usize, controlled: bool) -> Vec<f64> {
    let mut p = started(cfg, speed);
    let max = cfg.hil.plant.actuator.max_force;
    (0..ticks)
        .map(|_| {
            if controlled {
                let vel = get(&p, "PlantMotion.CollectorVel") / 1000.0;
                p.set(vr(&p, "damper_mode"), Value::I32(1), false).unwrap();
                let force = (-2000.0 * vel).clamp(-max, max);
                p.set(vr(&p, "damper_force"), Value::F64(force), false)
                    .unwrap();
            }
            step(&mut p, 1);
            get(&p, "collector_disp")
        })
        .collect()
}

fn half_range(x: &[f64]) -> f64 {
    let (lo, hi) = x
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    0.5 * (hi - lo)
}

#[test]
fn the_skyhook_over_the_fmu_equals_the_reference_controller_and_damps_the_resonance() {
    let cfg = demo();
    let ticks = 3000;
    let reference = reference_skyhook(&cfg, RESONANCE, ticks);
    let active = fmu_skyhook(&cfg, RESONANCE, ticks, true);
    for (k, (a, b)) in active.iter().zip(&reference).enumerate() {
        assert_eq!(a.to_bits(), b.to_bits(), "tick {k}: FMU {a}, reference {b}");
    }
    let passive = fmu_skyhook(&cfg, RESONANCE, ticks, false);
    let (p, a) = (half_range(&passive[2000..]), half_range(&active[2000..]));
    assert!(a < 0.5 * p, "skyhook {a} m against passive {p} m");
}

#[test]
fn bad_inputs_and_steps_are_refused_and_leave_the_instance_usable() {
    let cfg = demo();
    let mut p = started(&cfg, 10.0);
    let dt = p.tick_period();
    let speed = vr(&p, "speed");
    for bad in [f64::NAN, f64::INFINITY, -1.0, 301.0] {
        let e = p.set(speed, Value::F64(bad), false).unwrap_err();
        assert!(e.0.contains("speed"), "{e}");
    }
    let force = vr(&p, "damper_force");
    assert!(p.set(force, Value::F64(f64::NAN), false).is_err());
    assert!(
        p.set(force, Value::I32(1), false)
            .unwrap_err()
            .0
            .contains("Float64")
    );
    assert!(
        p.set(9999, Value::F64(0.0), false)
            .unwrap_err()
            .0
            .contains("9999")
    );
    for h in [0.0, -dt, f64::NAN, f64::INFINITY, 1.5 * dt, 1e9] {
        let e = p.do_step(0.0, h).unwrap_err();
        assert!(e.0.contains("communication step"), "h = {h}: {e}");
    }
    assert!(p.do_step(0.5, dt).unwrap_err().0.contains("instance is at"));
    assert_eq!(p.time(), 0.0);
    // Outputs are not inputs; parameters take only the config's value, before the start.
    let disp = vr(&p, "collector_disp");
    assert!(p.set(disp, Value::F64(0.0), true).is_err());
    let span = vr(&p, "rails.span");
    let value = p.get(span, Kind::Float64).unwrap();
    assert_eq!(value, Value::F64(cfg.model.span));
    p.set(span, value, true).unwrap();
    let e = p.set(span, Value::F64(1.0), true).unwrap_err();
    assert!(e.0.contains("--set rails.span"), "{e}");
    assert!(p.set(span, value, false).is_err());
    assert_eq!(step(&mut p, 5), StepEnd::Completed);
    assert_eq!(p.time(), 5.0 * dt);
}

#[test]
fn the_plant_judges_commands_and_the_watchdog_runs_as_on_the_bus() {
    let cfg = demo();
    let mut p = started(&cfg, 10.0);
    // Mode 7 reaches the plant as a frame and is rejected there, counted in PlantStatus.
    p.set(vr(&p, "damper_mode"), Value::I32(7), false).unwrap();
    step(&mut p, 20);
    assert_eq!(p.plant().counters().rejected_range, 20);
    assert_eq!(get(&p, "PlantStatus.RejectedCommands"), 20.0);
    // Force mode, then the controller falls silent: passive after the watchdog.
    p.set(vr(&p, "damper_mode"), Value::I32(1), false).unwrap();
    p.set(vr(&p, "damper_force"), Value::F64(100.0), false)
        .unwrap();
    step(&mut p, 50);
    assert_eq!(
        p.get(vr(&p, "command_stale"), Kind::Boolean).unwrap(),
        Value::Bool(false)
    );
    assert!(get(&p, "applied_force") > 0.0);
    p.set(vr(&p, "command_sent"), Value::Bool(false), false)
        .unwrap();
    step(&mut p, cfg.hil.plant.watchdog_periods as u64 + 2);
    assert_eq!(
        p.get(vr(&p, "command_stale"), Kind::Boolean).unwrap(),
        Value::Bool(true)
    );
    assert_eq!(p.plant().counters().watchdog_fallbacks, 1);
    // Reset: tick 0, start values.
    p.reset().unwrap();
    assert_eq!(p.time(), 0.0);
    assert_eq!(
        p.get(vr(&p, "command_sent"), Kind::Boolean).unwrap(),
        Value::Bool(true)
    );
}

fn write_resources(res: &Resources, dir: &Path) {
    std::fs::write(dir.join("config.toml"), &res.config).unwrap();
    std::fs::write(dir.join("overrides.json"), res.overrides_json()).unwrap();
    for (name, bytes) in &res.inputs {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
}

#[test]
fn resources_round_trip_and_an_edit_changes_the_token() {
    let cfg = demo();
    let res = Resources::from_config(&cfg);
    // The demo's speed profile travels with it, redirected by an override.
    assert_eq!(res.inputs.len(), 1, "{:?}", res.overrides);
    let dir = tempfile::tempdir().unwrap();
    write_resources(&res, dir.path());
    let back = Resources::read(dir.path()).unwrap();
    assert_eq!(back, res);
    assert_eq!(back.token(), res.token());
    back.load(dir.path()).unwrap();
    // Edited config, edited data file: another token.
    let mut edited = res.clone();
    edited.config.push_str("\n# edited\n");
    assert_ne!(edited.token(), res.token());
    std::fs::write(
        dir.path().join(&res.inputs[0].0),
        b"time_s,speed\n0,1 mph\n",
    )
    .unwrap();
    assert_ne!(Resources::read(dir.path()).unwrap().token(), res.token());
    // Hostile: not UTF-8, not a JSON array, missing.
    std::fs::write(dir.path().join("overrides.json"), b"{\"a\": 1}").unwrap();
    let e = Resources::read(dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("overrides.json") && e.contains("JSON array"),
        "{e}"
    );
    std::fs::write(dir.path().join("config.toml"), b"\xff\xfe").unwrap();
    let e = Resources::read(dir.path()).unwrap_err().to_string();
    assert!(e.contains("config.toml") && e.contains("UTF-8"), "{e}");
    // Huge (sparse: no disk used): refused by size before reading.
    let huge = std::fs::File::create(dir.path().join("config.toml")).unwrap();
    huge.set_len(collector_hil::fmu::MAX_RESOURCE_BYTES + 1)
        .unwrap();
    let e = Resources::read(dir.path()).unwrap_err().to_string();
    assert!(e.contains("config.toml") && e.contains("more than"), "{e}");
    std::fs::remove_file(dir.path().join("config.toml")).unwrap();
    let e = Resources::read(dir.path()).unwrap_err().to_string();
    assert!(e.contains("config.toml"), "{e}");
    // A config that reads but does not validate names its key.
    let mut bad = res.clone();
    bad.overrides.push("rails.span=\"-3 in\"".into());
    let dir2 = tempfile::tempdir().unwrap();
    write_resources(&bad, dir2.path());
    let e = bad.load(dir2.path()).unwrap_err().to_string();
    assert!(e.contains("span"), "{e}");
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_collector-hil"))
}

fn library() -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_collector-hil")).with_file_name("libcollector_hil_fmu.so")
}

#[test]
fn the_fmu_command_refuses_a_missing_or_wrong_library_and_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plant.fmu");
    let run = |lib: &Path| {
        bin()
            .args(["fmu", "-c", "closed-loop-demo", "-o"])
            .arg(&out)
            .arg("--library")
            .arg(lib)
            .output()
            .unwrap()
    };
    let o = run(&dir.path().join("missing.so"));
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("cargo build --release -p collector-hil-fmu"),
        "{err}"
    );
    std::fs::write(dir.path().join("fake.so"), b"not a library").unwrap();
    let o = run(&dir.path().join("fake.so"));
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not an FMI 3.0 shared library"));
    assert!(!out.exists());
    let o = bin()
        .args(["fmu", "-c", "closed-loop-demo", "-o", "/proc/plant.fmu"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/proc/plant.fmu"));
}

/// Whether the fmpy part can run here; a skip is a failure under COLLECTOR_HIL_REQUIRE_FMU=1.
fn fmpy_ready(python: &str) -> bool {
    let require = std::env::var("COLLECTOR_HIL_REQUIRE_FMU").as_deref() == Ok("1");
    let have_lib = library().exists();
    let have_fmpy = Command::new(python)
        .args(["-c", "import fmpy"])
        .status()
        .is_ok_and(|s| s.success());
    if have_lib && have_fmpy {
        return true;
    }
    let why = format!(
        "library {} {}, fmpy {}",
        library().display(),
        if have_lib {
            "found"
        } else {
            "missing (cargo build --release -p collector-hil-fmu)"
        },
        if have_fmpy {
            "found"
        } else {
            "missing (pip install fmpy==0.3.32)"
        }
    );
    assert!(!require, "COLLECTOR_HIL_REQUIRE_FMU=1: {why}");
    eprintln!("skipped: {why}");
    false
}

fn check(python: &str, args: &[&std::ffi::OsStr]) -> String {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fmu/check_fmu.py");
    let o = Command::new(python)
        .arg(script)
        .args(args)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "check_fmu.py {args:?}: {text}");
    text
}

#[test]
fn fmpy_validates_simulates_and_closes_the_loop_on_the_fmu() {
    let python = std::env::var("COLLECTOR_HIL_PYTHON").unwrap_or_else(|_| "python3".into());
    if !fmpy_ready(&python) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let fmu = dir.path().join("plant.fmu");
    let set: Vec<String> = SAME_STEP
        .iter()
        .flat_map(|s| ["--set".into(), s.to_string()])
        .collect();
    let o = bin()
        .args(["fmu", "-c", "closed-loop-demo", "-o"])
        .arg(&fmu)
        .args(&set)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = dir.path().join("sim.csv");
    let speed = format!("{RESONANCE} m/s");
    let o = bin()
        .args([
            "simulate",
            "-c",
            "closed-loop-demo",
            "--speed",
            &speed,
            "--duration",
            "2 s",
            "-o",
        ])
        .arg(&csv)
        .args(&set)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = check(&python, &["validate".as_ref(), fmu.as_os_str()]);
    assert!(text.contains("0 problems"), "{text}");
    let r = RESONANCE.to_string();
    let text = check(
        &python,
        &[
            "compare".as_ref(),
            fmu.as_os_str(),
            csv.as_os_str(),
            r.as_ref(),
            "2".as_ref(),
        ],
    );
    assert!(text.contains(": 0 differ"), "{text}");
    let trace = dir.path().join("loop.csv");
    check(
        &python,
        &[
            "closed-loop".as_ref(),
            fmu.as_os_str(),
            r.as_ref(),
            "3".as_ref(),
            trace.as_os_str(),
        ],
    );
    let cfg = demo();
    let reference = reference_skyhook(&cfg, RESONANCE, 3000);
    let passive = fmu_skyhook(&cfg, RESONANCE, 3000, false);
    let rows = std::fs::read_to_string(&trace).unwrap();
    let rows: Vec<(f64, f64)> = rows
        .lines()
        .skip(1)
        .map(|l| {
            let (a, b) = l.split_once(',').unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect();
    assert_eq!(rows.len(), 3000);
    for (k, &(p, s)) in rows.iter().enumerate() {
        assert_eq!(p.to_bits(), passive[k].to_bits(), "passive, tick {k}");
        assert_eq!(s.to_bits(), reference[k].to_bits(), "skyhook, tick {k}");
    }
}
