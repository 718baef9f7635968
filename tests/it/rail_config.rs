//! `[rail_model]`: the report model stays the default; the window model's switches are
//! read with units and ranges; every bad value is named with its file and key.

use std::path::Path;

use collector_hil::config::Config;
use collector_hil::model::rail::irregularity::Psd;
use collector_hil::model::rail::{SupportKind, TrackSource};

const GOOD: &str = include_str!("../../hil-config/tacrv-1972.toml");

fn parse(extra: &str) -> Result<Config, String> {
    Config::parse(&format!("{GOOD}\n{extra}"), Path::new("bench.toml")).map_err(|e| e.to_string())
}

fn error_for(extra: &str, parts: &[&str]) {
    let m = match parse(extra) {
        Ok(_) => panic!("accepted:\n{extra}"),
        Err(m) => m,
    };
    for p in parts {
        assert!(m.contains(p), "error `{m}` does not mention `{p}`");
    }
}

#[test]
fn no_section_and_kind_report_are_the_report_model() {
    assert!(parse("").unwrap().rail_model.is_none());
    let c = parse("[rail_model]\nkind = \"report\"\n").unwrap();
    assert!(c.rail_model.is_none());
    assert_eq!(c.model, parse("").unwrap().model);
}

#[test]
fn window_switches_are_read_with_units() {
    let c = parse(
        "[rail_model]\nkind = \"window\"\nsupport = \"continuous\"\nspans_behind = 6\n\
         spans_ahead = 4\nelements_per_span = 6\njoint_every = 4\nsecond_collector = \"30 ft\"\n\
         suspension_stiffness = \"50 lbf/in\"\n\
         [rail_model.irregularity]\npsd = \"fra-4\"\nseed = 9\nsupport_scatter = \"1 mm\"\n\
         min_wavelength = \"2 m\"\nmax_wavelength = \"60 m\"\nspacing = \"0.25 m\"\n",
    )
    .unwrap();
    let s = c.rail_model.unwrap();
    let w = &s.window;
    assert_eq!(w.support, SupportKind::Continuous);
    assert_eq!(
        (w.spans_behind, w.spans_ahead, w.elements_per_span),
        (6, 4, 6)
    );
    assert_eq!(w.joint_every, Some(4));
    assert!((w.second_collector.unwrap() - 30.0 * 0.3048).abs() < 1e-12);
    assert!((w.suspension_stiffness - 50.0 * 4.448_221_615_260_5 / 0.0254).abs() < 1e-6);
    assert_eq!(s.irregularity.seed, 9);
    assert!((s.irregularity.support_sigma - 1e-3).abs() < 1e-15);
    match s.irregularity.track {
        TrackSource::Random { psd, band, dx } => {
            assert_eq!(psd, Psd::FraClass(4));
            assert_eq!(
                (band.min_wavelength, band.max_wavelength, dx),
                (2.0, 60.0, 0.25)
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn measured_profile_and_heave_files_are_read_relative_to_the_config() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("track.csv"),
        "position_m,height_mm\n0,0\n10,1.5\n20,-0.5\n",
    )
    .unwrap();
    std::fs::write(dir.path().join("heave.csv"), "time_s,heave_mm\n0,0\n1,2\n").unwrap();
    let text = format!(
        "{GOOD}\n[rail_model]\nkind = \"window\"\nspans_ahead = 2\nsuspension_stiffness = \"20 lbf/in\"\n\
         heave_profile = \"heave.csv\"\n[rail_model.irregularity]\nmeasured = \"track.csv\"\n"
    );
    let cfg = dir.path().join("rail.toml");
    std::fs::write(&cfg, &text).unwrap();
    let s = Config::load(&cfg).unwrap().rail_model.unwrap();
    let [up, _] = s.irregularity.profiles(3.81, 100.0).unwrap();
    assert!((up.unwrap().at(5.0).0 - 0.75e-3).abs() < 1e-12);
    let h = s.heave.unwrap();
    assert!((h.at(0.5) - 1e-3).abs() < 1e-12);
    // A bad row names the file and the line.
    std::fs::write(
        dir.path().join("track.csv"),
        "position_m,height_mm\n0,0\n0,1\n",
    )
    .unwrap();
    let m = Config::load(&cfg).unwrap_err().to_string();
    for p in [
        "rail.toml",
        "rail_model.irregularity.measured",
        "track.csv",
        "line 3",
    ] {
        assert!(m.contains(p), "{m} lacks {p}");
    }
    std::fs::remove_file(dir.path().join("heave.csv")).unwrap();
    std::fs::write(
        dir.path().join("track.csv"),
        "position_m,height_mm\n0,0\n1,1\n",
    )
    .unwrap();
    let m = Config::load(&cfg).unwrap_err().to_string();
    assert!(
        m.contains("rail_model.heave_profile") && m.contains("cannot read"),
        "{m}"
    );
}

#[test]
fn bad_rail_model_values_are_named() {
    error_for(
        "[rail_model]\nkind = \"windows\"\n",
        &["bench.toml", "rail_model.kind", "\"windows\""],
    );
    error_for(
        "[rail_model]\nspans_ahead = 2\n",
        &["rail_model.spans_ahead", "kind = \"window\""],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\nsupport = \"welded\"\n",
        &["rail_model.support", "\"welded\""],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\nspans_ahead = 80\n",
        &["rail_model.spans_ahead", "80", "0..=71"],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\nspans_behind = 40\nspans_ahead = 40\n",
        &["rail_model.spans_ahead", "81 spans"],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\njoint_every = 2\n",
        &["rail_model.joint_every", "continuous rail only"],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\nsupport = \"continuous\"\nelements_per_span = 1\n",
        &["rail_model.elements_per_span", "2..=32"],
    );
    // Continuous rail: 20 ft (1.6 spans) fits 3 spans behind but comes within 3 spans of
    // the window's clamped rear end.
    error_for(
        "[rail_model]\nkind = \"window\"\nsupport = \"continuous\"\nspans_behind = 3\n\
         second_collector = \"20 ft\"\n",
        &[
            "rail_model.second_collector",
            "20 ft",
            "clamped rear end",
            "(3 − 3) × 3.810 m = 0.000 m",
            "raise rail_model.spans_behind to at least 5",
        ],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\nspans_behind = 1\nsecond_collector = \"20 ft\"\n",
        &["rail_model.second_collector", "20 ft", "3.810 m"],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\nsecond_collector = 5\n",
        &["rail_model.second_collector", "missing unit"],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\nheave_profile = \"h.csv\"\n",
        &["rail_model.heave_profile", "no path"],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\n[rail_model.irregularity]\npsd = \"fra-7\"\n",
        &["rail_model.irregularity.psd", "\"fra-7\"", "fra-1"],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\n[rail_model.irregularity]\npsd = \"power-law\"\n",
        &[
            "rail_model.irregularity.power_law_level_m2_per_rad_per_m",
            "missing",
        ],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\n[rail_model.irregularity]\npsd = \"fra-4\"\nspacing = \"0.8 m\"\n",
        &[
            "rail_model.irregularity.spacing",
            "0.8 m",
            "half the shortest",
        ],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\n[rail_model.irregularity]\npsd = \"fra-4\"\nmin_wavelength = \"50 m\"\nmax_wavelength = \"20 m\"\n",
        &["rail_model.irregularity.psd", "wavelength band"],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\n[rail_model.irregularity]\nsupport_scatter = \"8 cm\"\n",
        &["rail_model.irregularity.support_scatter", "8 cm", "50 mm"],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\n[rail_model.irregularity]\nmeasured = \"a.csv\"\npsd = \"fra-4\"\n",
        &["rail_model.irregularity.psd", "not both"],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\nspan_ahead = 1\n",
        &["unknown field", "span_ahead"],
    );
}

#[test]
fn rail_correlation_and_heave_from_the_bus_are_read_and_checked() {
    let c = parse(
        "[rail_model]\nkind = \"window\"\nsuspension_stiffness = \"40 lbf/in\"\nheave_from_bus = true\n\
         [rail_model.irregularity]\npsd = \"fra-4\"\ncorrelation = 0.8\n",
    )
    .unwrap();
    let r = c.rail_model.unwrap();
    assert!(r.heave_from_bus && r.heave.is_none());
    assert_eq!(r.irregularity.correlation, 0.8);
    error_for(
        "[rail_model]\nkind = \"window\"\n[rail_model.irregularity]\npsd = \"fra-4\"\ncorrelation = 1.5\n",
        &[
            "bench.toml",
            "rail_model.irregularity.correlation",
            "1.5",
            "0..=1",
        ],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\n[rail_model.irregularity]\nsupport_scatter = \"1 mm\"\ncorrelation = 0.5\n",
        &["rail_model.irregularity.correlation", "PSD-generated"],
    );
    error_for(
        "[rail_model]\nkind = \"window\"\nsuspension_stiffness = \"40 lbf/in\"\nheave_from_bus = true\nheave_profile = \"h.csv\"\n",
        &["rail_model.heave_from_bus", "not both"],
    );
    error_for(
        "[rail_model]\nheave_from_bus = true\n",
        &["rail_model.heave_from_bus", "window model only"],
    );
    error_for(
        "[hil.ids]\nvehicle_motion = 0x200\n",
        &[
            "hil.ids",
            "0x200",
            "two messages: hil.ids.damper_command and hil.ids.vehicle_motion",
        ],
    );
}
