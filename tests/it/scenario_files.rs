//! Scenario files: named errors for bad ones (file, key, value), presets as configs, exit 2
//! before anything runs, and the `--controller` argument.

use collector_hil::scenario::run::Controller;
use collector_hil::scenario::{Scenario, ScenarioError};

use super::scenarios::*;

pub(super) fn parse_err(body: &str) -> ScenarioError {
    let path = scenario_path("bad.toml");
    match Scenario::parse(body, &path) {
        Ok(_) => panic!("accepted:\n{body}"),
        Err(e) => {
            println!("{e}");
            e
        }
    }
}

pub(super) const HEAD: &str =
    "config = \"../closed-loop-demo.toml\"\nspeed = \"52.5 mph\"\nduration = \"10 s\"\n";
pub(super) const CRIT: &str = "[[criterion]]\nquantity = \"overruns\"\nlimit = 0\n";

#[test]
fn bad_scenario_files_give_errors_naming_file_key_and_value() {
    let cases: &[(&str, &str, &str)] = &[
        (
            &format!("{HEAD}[[criterion]]\nquantity = \"oscillation_amplitude\"\nlimit = 5\n"),
            "criterion[0].limit",
            "missing unit",
        ),
        (
            &format!(
                "{HEAD}[[criterion]]\nquantity = \"oscillation_amplitude\"\nlimit = \"5 N\"\n"
            ),
            "criterion[0].limit",
            "expected a length",
        ),
        (
            &format!("{HEAD}[[criterion]]\nquantity = \"wobble\"\nlimit = \"5 mm\"\n"),
            "criterion[0].quantity",
            "unknown quantity",
        ),
        (
            &format!(
                "{HEAD}{CRIT}[[criterion]]\nquantity = \"oscillation_amplitude\"\nto = \"12 s\"\nlimit = \"5 mm\"\n"
            ),
            "criterion[1].to",
            "past the scenario's duration",
        ),
        (
            &format!(
                "{HEAD}[[criterion]]\nquantity = \"brush_force_min\"\ncompare = \"=<\"\nlimit = \"0 N\"\n"
            ),
            "criterion[0].compare",
            "expected",
        ),
        (
            &format!(
                "{HEAD}[[criterion]]\nquantity = \"overruns\"\nbrush = \"upper\"\nlimit = 0\n"
            ),
            "criterion[0].brush",
            "not a brush quantity",
        ),
        (
            &format!("{HEAD}[[criterion]]\nquantity = \"overruns\"\nlimit = 0\nlimmit = 3\n"),
            "criterion[0].limmit",
            "unknown key",
        ),
        (
            &format!("{HEAD}[[criterion]]\nquantity = \"rejected_commands\"\nlimit = \"2 N\"\n"),
            "criterion[0].limit",
            "count",
        ),
        (HEAD, "criterion", "at least one"),
        (
            &format!("config = \"../nope.toml\"\nduration = \"1 s\"\n{CRIT}"),
            "config",
            "or name a preset: tacrv-1972",
        ),
        (
            &format!("config = \"no-such-preset\"\nduration = \"1 s\"\n{CRIT}"),
            "config",
            "embedded presets",
        ),
        (&format!("duration = \"1 s\"\n{CRIT}"), "config", "missing"),
        (
            &format!("config = \"../closed-loop-demo.toml\"\nspeed = \"52.5 mph\"\n{CRIT}"),
            "",
            "",
        ),
        (
            &format!("{HEAD}{CRIT}[[fault]]\nkind = \"bus-off\"\n"),
            "fault[0].kind",
            "unknown fault kind",
        ),
        (
            &format!("{HEAD}{CRIT}[actuator]\nlag = \"1 kg\"\n"),
            "actuator.lag",
            "expected a time",
        ),
        (
            &format!(
                "config = \"../closed-loop-demo.toml\"\nduration = \"5 s\"\n[[speed]]\ntime = \"0 s\"\nspeed = \"10 mph\"\n[[speed]]\ntime = 3\nspeed = \"20 mph\"\n{CRIT}"
            ),
            "speed[1].time",
            "missing unit",
        ),
        (
            &format!(
                "config = \"../closed-loop-demo.toml\"\nspeed = \"fast\"\nduration = \"5 s\"\n{CRIT}"
            ),
            "speed",
            "expected a speed",
        ),
        (
            &format!("{HEAD}{CRIT}colour = \"red\"\n"),
            "criterion[0].colour",
            "unknown key",
        ),
        (
            &format!(
                "config = \"../closed-loop-demo.toml\"\nspeed = \"52.5 mph\"\nduration = \"-1 s\"\n{CRIT}"
            ),
            "duration",
            "must be within",
        ),
    ];
    for (body, key, problem) in cases {
        if key.is_empty() && problem.is_empty() {
            // No duration: the config's run.duration (20 s in the demo config) is taken.
            let sc = Scenario::parse(body, &scenario_path("ok.toml")).unwrap();
            assert_eq!(sc.duration, 20.0);
            continue;
        }
        let e = parse_err(body);
        assert!(e.file.ends_with("bad.toml"), "{e}");
        assert_eq!(e.key, *key, "{e}");
        assert!(
            e.to_string().contains(problem),
            "expected `{problem}` in: {e}"
        );
    }
}

/// `config = "PRESET"` names a built-in preset, so a scenario file works from any folder.
#[test]
fn a_scenario_may_name_a_preset_as_its_config() {
    let dir = tempfile::tempdir().unwrap();
    let body =
        format!("config = \"closed-loop-demo\"\nspeed = \"52.5 mph\"\nduration = \"1 s\"\n{CRIT}");
    let sc = Scenario::parse(&body, &dir.path().join("s.toml")).unwrap();
    assert!(
        sc.config_path.ends_with("closed-loop-demo.toml"),
        "{:?}",
        sc.config_path
    );
    assert_eq!(sc.duration, 1.0);
}

#[test]
fn a_bad_scenario_exits_2_before_running_anything() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, format!("config = \"{}/hil-config/closed-loop-demo.toml\"\nduration = \"1 s\"\n[[criterion]]\nquantity = \"overruns\"\nlimit = -1\n", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let out = bin()
        .args(["test", "hil-config/scenarios/resonance-crossing.toml"])
        .arg(&bad)
        .args(["--interface", "inprocess", "-o"])
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("bad.toml") && stderr.contains("criterion[0].limit"),
        "{stderr}"
    );
    assert!(
        !dir.path().join("out").exists(),
        "nothing may run before every scenario loaded"
    );
}

#[test]
fn controller_argument_parses_gains_with_and_without_units() {
    assert_eq!(
        Controller::parse("reference"),
        Ok(Controller::Reference { gain: 2000.0 })
    );
    assert_eq!(
        Controller::parse("reference:3000"),
        Ok(Controller::Reference { gain: 3000.0 })
    );
    assert_eq!(
        Controller::parse("reference:3 kN*s/m"),
        Ok(Controller::Reference { gain: 3000.0 })
    );
    assert!(Controller::parse("reference:-5").is_err());
    assert!(
        Controller::parse("pid")
            .unwrap_err()
            .to_string()
            .contains("expected `reference`")
    );
}
