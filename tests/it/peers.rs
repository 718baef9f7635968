//! The sweep against its independent peer in `benches/peers/`: SciPy's `solve_ivp` (DOP853,
//! the supports as events), which shares only Table 1's parameters with it. Needs python3
//! with numpy and scipy (`.ci/run` installs them).

use std::process::Command;

use collector_hil::offline::sweep::sweep;
use collector_hil::units::{INCH, MPH};

use super::preset;

fn python() -> String {
    std::env::var("COLLECTOR_HIL_PYTHON").unwrap_or_else(|_| "python3".into())
}

fn peer() -> String {
    format!(
        "{}/benches/peers/sweep_solve_ivp.py",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// Bound on the relative difference of the collector and rail midspan amplitudes between
/// the sweep (RK4, 0.1 ms) and the peer (DOP853, rtol 1e-10). Seen: at most 4.6e-7 over 60
/// speeds of the default grid, 10 s each, which is the 7 digits of the sweep's CSV
/// (BENCHMARKS.md, "Default sweep versus its peers"); ten times that for a margin.
const BOUND: f64 = 1e-5;

#[test]
fn the_solve_ivp_peer_agrees_with_the_sweep_at_three_speeds() {
    // The first-order resonance (52.5 mph), a quiet speed and the top of the grid; 3 s runs
    // keep the peer to seconds (the long comparison is scripts/bench-sweep).
    let mph = [52.5, 150.0, 300.0];
    let (duration, window) = (3.0, 1.0);
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("ivp.csv");
    let out = Command::new(python())
        .arg(peer())
        .args([
            "--speeds",
            "52.5,150,300",
            "--duration",
            "3",
            "--window",
            "1",
            "--csv",
        ])
        .arg(&csv)
        .output()
        .expect("python3 with numpy and scipy (pip install numpy scipy; .ci/run installs them)");
    assert!(
        out.status.success(),
        "{}: {}",
        peer(),
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 3, "{text}");

    let cfg = preset("tacrv-1972.toml", &[]);
    let speeds: Vec<f64> = mph.iter().map(|s| s * MPH).collect();
    let points = sweep(
        &cfg.model,
        cfg.integration,
        &speeds,
        duration,
        window,
        &|| {},
    );
    for ((p, row), s) in points.iter().zip(&rows).zip(mph) {
        assert_eq!(row[0], s, "{text}");
        for (what, rust, peer) in [
            ("collector", p.collector_osc / INCH, row[1]),
            ("upper rail midspan", p.rail_midspan_osc[0] / INCH, row[2]),
        ] {
            let rel = (peer - rust).abs() / rust.abs();
            assert!(
                rel <= BOUND,
                "{what} amplitude at {s} mph: sweep {rust:e} in, solve_ivp {peer:e} in, \
                 relative difference {rel:.2e} > {BOUND:e}"
            );
        }
    }
}

#[test]
fn the_peer_refuses_bad_flags_naming_them() {
    for (args, names) in [
        (&["--speeds", "fast"][..], "--speeds 'fast'"),
        (&["--speeds", "0,-5"], "every speed must be above 0"),
        (&["--step", "1e-12"], "more than 10000000 steps"),
        (&["--rtol", "nan"], "--rtol nan"),
        (
            &["--csv", "/nonexistent-folder/x.csv"],
            "no folder /nonexistent-folder",
        ),
    ] {
        let out = Command::new(python())
            .arg(peer())
            .args(args)
            .output()
            .expect("python3");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(names), "{args:?}: {err}");
    }
}
