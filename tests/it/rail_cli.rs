//! `compare-rails` and `monte-carlo` end to end on a small range, and their bad inputs.

use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn csv_rows(path: &std::path::Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn compare_rails_writes_csv_plot_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args([
            "compare-rails",
            "--from",
            "100 mph",
            "--to",
            "120 mph",
            "--step",
            "10 mph",
            "--duration",
            "1 s",
            "--window",
            "0.5 s",
            "--behind",
            "6",
            "--ahead",
            "1",
            "--elements-per-span",
            "4",
            "--cases",
            "report,simple,continuous-2c",
            "-o",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = csv_rows(&dir.path().join("compare.csv"));
    assert_eq!(rows[0][0], "case");
    assert_eq!(rows.len(), 1 + 3 * 3, "three cases × three speeds");
    let cases: Vec<&str> = rows[1..].iter().map(|r| r[0].as_str()).collect();
    assert_eq!(cases.iter().filter(|c| **c == "continuous-2c").count(), 3);
    let col = |name: &str| rows[0].iter().position(|c| c == name).unwrap();
    let trailing = col("trailing_lower_std_n");
    // Only the two-collector case fills the trailing columns.
    for r in &rows[1..] {
        assert_eq!(r[0] == "continuous-2c", !r[trailing].is_empty(), "{r:?}");
    }
    // One collector on simply supported spans equals the report model (spans ahead are
    // not excited before the collector reaches them): same CSV numbers.
    let of = |case: &str| -> Vec<Vec<String>> {
        rows[1..]
            .iter()
            .filter(|r| r[0] == case)
            .map(|r| r[1..trailing].to_vec())
            .collect()
    };
    assert_eq!(of("report"), of("simple"));
    assert_ne!(of("report"), of("continuous-2c"));
    let svg = std::fs::read_to_string(dir.path().join("compare.svg")).unwrap();
    assert_eq!(svg.matches("<svg ").count(), 1 + 6, "six panels");
    assert!(svg.contains("continuous-2c") && svg.contains("rail 271.3–278.6 mph"));
    let summary = std::fs::read_to_string(dir.path().join("summary.txt")).unwrap();
    assert!(stdout.contains(&summary), "the summary is printed");
    for name in ["report", "simple", "continuous-2c", "trailing σ"] {
        assert!(summary.contains(name), "{summary}");
    }
    // The convergence check: the continuous case again with 1.5× the spans, the
    // simply supported ones skipped with the reason.
    for line in [
        "convergence check",
        "continuous-2c: 6 + 1 + 1 spans → 9 + 1 + 2",
        "simple: not checked (simply supported spans are uncoupled",
        "3 speeds, 100.0–120.0 mph",
        "largest difference",
    ] {
        assert!(summary.contains(line), "{line}: {summary}");
    }
}

#[test]
fn sweep_with_continuous_rail_reports_its_convergence_check() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args([
            "sweep", "--from", "150 mph", "--to", "160 mph", "--step", "10 mph",
        ])
        .args(["--duration", "0.5 s", "--window", "0.25 s"])
        .args(["--set", "rail_model.kind=\"window\""])
        .args(["--set", "rail_model.support=\"continuous\""])
        .args(["--set", "rail_model.spans_behind=1"])
        .args(["--set", "rail_model.spans_ahead=1"])
        .arg("-o")
        .arg(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let text = std::fs::read_to_string(dir.path().join("sweep-convergence.txt")).unwrap();
    assert!(stderr.contains(&text), "the check is printed: {stderr}");
    assert!(
        text.contains("sweep: 1 + 1 + 1 spans → 2 + 1 + 2"),
        "{text}"
    );
    assert!(text.contains("2 speeds, 150.0–160.0 mph"), "{text}");
    // Three spans of continuous rail are far from converged: the check must say so.
    assert!(text.contains("WARNING: above the 3 % bound"), "{text}");
    assert!(
        stderr.contains("warning: sweep: the convergence check"),
        "{stderr}"
    );
}

#[test]
fn monte_carlo_writes_bands_per_speed() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args([
            "monte-carlo",
            "--from",
            "150 mph",
            "--to",
            "160 mph",
            "--step",
            "10 mph",
            "--duration",
            "1 s",
            "--window",
            "0.5 s",
            "--seeds",
            "3",
            "--psd",
            "fra-4",
            "--behind",
            "1",
            "--ahead",
            "1",
            "--elements-per-span",
            "4",
            "-o",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = csv_rows(&dir.path().join("monte-carlo.csv"));
    assert_eq!(rows.len(), 1 + 2 * 2, "two cases × two speeds");
    let col = |name: &str| rows[0].iter().position(|c| c == name).unwrap();
    for r in &rows[1..] {
        assert_eq!(r[col("seeds")], "3");
        let q = |n: &str| r[col(n)].parse::<f64>().unwrap();
        assert!(q("std_n_min") <= q("std_n_median") && q("std_n_median") <= q("std_n_max"));
        // A rough rail makes the contact force fluctuate more than the smooth one does.
        assert!(q("std_n_min") > 0.0, "{r:?}");
    }
    let svg = std::fs::read_to_string(dir.path().join("monte-carlo.svg")).unwrap();
    assert!(svg.contains("simple median") && svg.contains("continuous p90"));
    assert!(dir.path().join("summary.txt").exists());
}

#[test]
fn bad_rail_command_inputs_exit_2_and_say_why() {
    let run = |args: &[&str]| {
        let out = bin().args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?} was accepted");
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let e = run(&["compare-rails", "--cases", "welded"]);
    assert!(e.contains("welded") && e.contains("continuous-2c"), "{e}");
    let e = run(&["compare-rails", "--from", "200 mph", "--to", "100 mph"]);
    assert!(e.contains("--to"), "{e}");
    let e = run(&["compare-rails", "--behind", "1", "--spacing", "40 ft"]);
    assert!(e.contains("--spacing") && e.contains("--behind"), "{e}");
    // The default 2.5-span spacing comes within 3 spans of a 3-span window's rear end.
    let e = run(&["compare-rails", "--behind", "3", "--cases", "continuous-2c"]);
    assert!(
        e.contains("--spacing") && e.contains("--behind 3") && e.contains("clamped rear end"),
        "{e}"
    );
    let e = run(&["compare-rails", "--spacing=-3 m"]);
    assert!(e.contains("--spacing"), "{e}");
    let e = run(&["compare-rails", "--ahead", "60"]);
    assert!(e.contains("72"), "{e}");
    let e = run(&["monte-carlo", "--psd", "fra-9"]);
    assert!(
        e.contains("--psd") && e.contains("FRA track class 9"),
        "{e}"
    );
    let e = run(&["monte-carlo", "--psd", "power-law:1e-7,1"]);
    assert!(e.contains("three numbers"), "{e}");
    let e = run(&["monte-carlo", "--correlation", "2"]);
    assert!(e.contains("--correlation") && !e.contains("--psd"), "{e}");
    let e = run(&["compare-rails", "--behind", "1000"]);
    assert!(e.contains("--behind") && e.contains("72"), "{e}");
    let e = run(&["monte-carlo", "--seeds", "0"]);
    assert!(e.contains("--seeds"), "{e}");
    let e = run(&["monte-carlo", "--dx", "2 m"]);
    assert!(e.contains("--dx") || e.contains("spacing"), "{e}");
    let e = run(&["compare-rails", "--duration", "1 s", "--window", "2 s"]);
    assert!(e.contains("--window"), "{e}");
}

/// `monte-carlo` on one speed, one seed, the report case: `(stderr, summary.txt)`.
fn tiny_monte_carlo(set: &[&str], duration: &str, window: &str) -> (String, String) {
    let dir = tempfile::tempdir().unwrap();
    let mut cmd = bin();
    cmd.args([
        "monte-carlo",
        "--from",
        "150 mph",
        "--to",
        "150 mph",
        "--seeds",
        "1",
        "--psd",
        "fra-4",
        "--cases",
        "report",
        "--duration",
        duration,
        "--window",
        window,
    ]);
    for s in set {
        cmd.args(["--set", s]);
    }
    let out = cmd.arg("-o").arg(dir.path()).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{stderr}");
    let summary = std::fs::read_to_string(dir.path().join("summary.txt")).unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains(&summary));
    (stderr, summary)
}

#[test]
fn monte_carlo_warns_when_its_runs_cannot_settle_or_are_too_short() {
    // Table 1: ξc = 0 and no vehicle damper, so no run length converges.
    let (stderr, summary) = tiny_monte_carlo(&[], "0.5 s", "0.25 s");
    for text in [&stderr, &summary] {
        assert!(
            text.contains("WARNING: the collector mode has no damping"),
            "{text}"
        );
    }
    assert!(summary.contains("collector mode undamped"), "{summary}");
    // ξc = 0.5: 1/(ξc ωc) = 2 M_c/(C_1 + C_2) = 36 ms, so a run needs the 0.25 s window
    // plus 5 × 36 ms = 0.43 s.
    let damped = ["collector.damping_ratio=0.5"];
    let (stderr, summary) = tiny_monte_carlo(&damped, "0.5 s", "0.25 s");
    assert!(
        !stderr.contains("WARNING") && !summary.contains("WARNING"),
        "{stderr}{summary}"
    );
    assert!(
        summary.contains("collector mode 0.036 s") && summary.contains("a run needs ≥ 0.430 s"),
        "{summary}"
    );
    let (stderr, summary) = tiny_monte_carlo(&damped, "0.3 s", "0.25 s");
    for text in [&stderr, &summary] {
        assert!(
            text.contains("WARNING: --duration 0.3 s is shorter than the 0.430 s"),
            "{text}"
        );
    }
}
