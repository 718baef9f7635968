//! Sharded studies (`--shard K/N`, Slurm job arrays) and `merge`: the merged files equal
//! the unsharded run's byte for byte, and merge refuses parts that do not make one study.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use collector_hil::model::rail::IrregularitySpec;
use collector_hil::model::rail::irregularity::{Band, Psd};
use collector_hil::offline::rails::{compare, monte_carlo, standard_cases};
use collector_hil::offline::sweep::{sweep, sweep_window};
use collector_hil::units::MPH;

use super::preset;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    for v in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_MAX",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_ARRAY_TASK_STEP",
    ] {
        c.env_remove(v);
    }
    c
}

fn ok(out: Output) -> String {
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{err}");
    err
}

fn fails(out: Output) -> String {
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(2), "expected a refusal: {err}");
    err
}

/// Every file under `dir` (relative name → bytes), part files left out.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().to_string();
            if p.is_dir() {
                stack.push(p);
            } else if !name.ends_with(".part.json") {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

/// Run `args` unsharded and as `n` shards (each into its own folder), merge, and
/// require the merged folder to equal the unsharded one file for file, byte for byte.
fn sharded_equals_unsharded(args: &[&str], n: usize, expect: &[&str]) {
    let root = tempfile::tempdir().unwrap();
    let whole = root.path().join("whole");
    ok(bin().args(args).arg("-o").arg(&whole).output().unwrap());
    let mut parts = Vec::new();
    for k in 1..=n {
        let dir = root.path().join(format!("part{k}"));
        ok(bin()
            .args(args)
            .args(["--shard", &format!("{k}/{n}"), "-o"])
            .arg(&dir)
            .output()
            .unwrap());
        parts.push(dir);
    }
    let merged = root.path().join("merged");
    ok(bin()
        .arg("merge")
        .args(&parts)
        .arg("-o")
        .arg(&merged)
        .output()
        .unwrap());
    let (a, b) = (files(&whole), files(&merged));
    let names: Vec<_> = a.iter().map(|f| f.0.clone()).collect();
    assert_eq!(
        names,
        b.iter().map(|f| f.0.clone()).collect::<Vec<_>>(),
        "the same files"
    );
    for e in expect {
        assert!(names.iter().any(|n| n == Path::new(e)), "{e}: {names:?}");
    }
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x == y,
            "{}: merged differs from the unsharded run",
            name.display()
        );
    }
}

const SWEEP: &[&str] = &[
    "sweep",
    "--from",
    "100 mph",
    "--to",
    "300 mph",
    "--step",
    "10 mph",
    "--duration",
    "1 s",
    "--window",
    "0.5 s",
];

#[test]
fn sweep_sharded_equals_unsharded() {
    // 21 speeds: three lane blocks; four shards leave one empty.
    sharded_equals_unsharded(
        SWEEP,
        4,
        &[
            "sweep.csv",
            "sweep.svg",
            "sweep-dc.svg",
            "sweep-acceleration.svg",
        ],
    );
}

#[test]
fn window_model_sweep_sharded_equals_unsharded() {
    let mut args = vec![
        "sweep",
        "--from",
        "150 mph",
        "--to",
        "320 mph",
        "--step",
        "10 mph",
        "--duration",
        "0.5 s",
        "--window",
        "0.25 s",
    ];
    for s in [
        "rail_model.kind=\"window\"",
        "rail_model.support=\"continuous\"",
        "rail_model.spans_behind=1",
        "rail_model.spans_ahead=1",
    ] {
        args.extend(["--set", s]);
    }
    sharded_equals_unsharded(&args, 3, &["sweep.csv", "sweep-convergence.txt"]);
}

#[test]
fn study_sharded_equals_unsharded() {
    sharded_equals_unsharded(
        &[
            "study",
            "--parameter",
            "span",
            "--from",
            "100 mph",
            "--to",
            "200 mph",
            "--step",
            "50 mph",
            "--duration",
            "1 s",
            "--window",
            "0.5 s",
        ],
        3,
        &["study.csv", "span-speed.svg", "sweeps/span-12.5.csv"],
    );
}

#[test]
fn compare_rails_sharded_equals_unsharded() {
    sharded_equals_unsharded(
        &[
            "compare-rails",
            "--from",
            "100 mph",
            "--to",
            "190 mph",
            "--step",
            "10 mph",
            "--duration",
            "0.5 s",
            "--window",
            "0.25 s",
            "--behind",
            "6",
            "--ahead",
            "1",
            "--elements-per-span",
            "4",
            "--cases",
            "report,simple,continuous",
        ],
        2,
        &["compare.csv", "compare.svg", "summary.txt"],
    );
}

#[test]
fn monte_carlo_sharded_equals_unsharded() {
    sharded_equals_unsharded(
        &[
            "monte-carlo",
            "--from",
            "100 mph",
            "--to",
            "190 mph",
            "--step",
            "10 mph",
            "--duration",
            "0.5 s",
            "--window",
            "0.25 s",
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
        ],
        2,
        &["monte-carlo.csv", "monte-carlo.svg", "summary.txt"],
    );
}

/// Every bit of `x` (Debug prints each f64 shortest-round-trip: equal text, equal bits).
fn bits<T: std::fmt::Debug + ?Sized>(x: &T) -> String {
    format!("{x:?}")
}

/// What the shard boundaries rest on: a speed's result does not depend on which speeds
/// share its lane kernel, so any subset gives the full run's bits (both models, and
/// Monte Carlo with seeds × speeds not a multiple of the lanes).
#[test]
fn a_subset_of_speeds_computes_the_full_runs_bits() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let speeds: Vec<f64> = (0..21).map(|k| (100.0 + 10.0 * k as f64) * MPH).collect();
    let full = sweep(&cfg.model, cfg.integration, &speeds, 1.0, 0.5, &|| {});
    let part = sweep(
        &cfg.model,
        cfg.integration,
        &speeds[3..14],
        1.0,
        0.5,
        &|| {},
    );
    assert_eq!(bits(&full[3..14]), bits(&part));

    let w = preset(
        "tacrv-1972.toml",
        &[
            "rail_model.kind=\"window\"",
            "rail_model.support=\"continuous\"",
            "rail_model.spans_behind=1",
            "rail_model.spans_ahead=1",
        ],
    );
    let setup = w.rail_model.as_ref().unwrap();
    let s = &speeds[..11];
    let full = sweep_window(&w.model, w.integration, setup, s, 0.5, 0.25, &|| {}).unwrap();
    let part = sweep_window(&w.model, w.integration, setup, &s[5..8], 0.5, 0.25, &|| {}).unwrap();
    assert_eq!(bits(&full[5..8]), bits(&part));

    let cases: Vec<_> = standard_cases(1, 1, 4, None, 0.5 * cfg.model.span)
        .into_iter()
        .filter(|c| c.name == "continuous" || c.name == "simple")
        .collect();
    let full = compare(&cfg.model, cfg.integration, &cases, s, 0.5, 0.25, &|| {}).unwrap();
    let part = compare(
        &cfg.model,
        cfg.integration,
        &cases,
        &s[2..9],
        0.5,
        0.25,
        &|| {},
    )
    .unwrap();
    let of = |pts: &[collector_hil::offline::rails::RailPoint], from: usize, to: usize| {
        let n = pts.len() / cases.len();
        bits(
            &(0..cases.len())
                .flat_map(|c| pts[c * n + from..c * n + to].to_vec())
                .collect::<Vec<_>>(),
        )
    };
    assert_eq!(of(&full, 2, 9), of(&part, 0, 7));

    let spec = IrregularitySpec {
        psd: Psd::FraClass(4),
        band: Band {
            min_wavelength: 1.0,
            max_wavelength: 100.0,
        },
        dx: 0.1,
        support_sigma: 0.0,
        correlation: 0.0,
    };
    let mc = |s: &[f64]| {
        monte_carlo(
            &cfg.model,
            cfg.integration,
            &cases[..1],
            &spec,
            s,
            3,
            1,
            0.5,
            0.25,
            &|| {},
        )
        .unwrap()
    };
    let (full, part) = (mc(&s[..6]), mc(&s[1..4]));
    assert_eq!(bits(&full[1..4]), bits(&part));
}

/// Two shards of the report-model sweep in `dir` (one folder, as a job array writes them).
fn two_parts(dir: &Path, extra2: &[&str]) {
    for (k, extra) in [(1, &[][..]), (2, extra2)] {
        ok(bin()
            .args(SWEEP)
            .args(extra)
            .args(["--shard", &format!("{k}/2"), "-o"])
            .arg(dir)
            .output()
            .unwrap());
    }
}

fn merge(parts: &[&Path], out: &Path) -> Output {
    bin()
        .arg("merge")
        .args(parts)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap()
}

/// Rewrite a part's body with `edit` and seal it again (a consistent, but different, part).
fn reseal(path: &Path, edit: impl Fn(&mut serde_json::Value)) {
    let text = std::fs::read_to_string(path).unwrap();
    let body = text.split_once('\n').unwrap().1.trim_end();
    let mut v: serde_json::Value = serde_json::from_str(body).unwrap();
    edit(&mut v);
    let body = serde_json::to_string(&v).unwrap();
    use sha2::Digest;
    let sha: String = sha2::Sha256::digest(body.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let env = serde_json::json!({"format": collector_hil::offline::part::FORMAT, "bytes": body.len(), "sha256": sha});
    std::fs::write(path, format!("{env}\n{body}\n")).unwrap();
}

#[test]
fn merge_refuses_parts_that_are_not_one_study() {
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    let out = r.join("out");
    let p1 = |d: &Path| d.join("shard-1-of-2.part.json");
    let p2 = |d: &Path| d.join("shard-2-of-2.part.json");

    // A different config (an override on one shard).
    let a = r.join("config");
    two_parts(&a, &["--set", "collector.damping_ratio=0.1"]);
    let e = fails(merge(&[&a], &out));
    assert!(
        e.contains("shard-2-of-2.part.json") && e.contains("config"),
        "{e}"
    );
    assert!(!out.exists(), "nothing written");

    // Different arguments.
    let b = r.join("args");
    two_parts(&b, &["--si"]);
    let e = fails(merge(&[&b], &out));
    assert!(
        e.contains("arguments differs") && e.contains("si: true"),
        "{e}"
    );

    // A good pair, to break in the cases below.
    let good = r.join("good");
    two_parts(&good, &[]);

    // A missing shard.
    let e = fails(merge(&[&p1(&good)], &out));
    assert!(e.contains("missing shard 2 of 2"), "{e}");

    // A duplicate shard.
    let dup = r.join("dup");
    std::fs::create_dir_all(&dup).unwrap();
    std::fs::copy(p1(&good), p1(&dup)).unwrap();
    let e = fails(merge(&[&good, &dup], &out));
    assert!(e.contains("shard 1/2 twice"), "{e}");

    // Another program version (sealed again, so only the version differs).
    let ver = r.join("version");
    std::fs::create_dir_all(&ver).unwrap();
    std::fs::copy(p1(&good), p1(&ver)).unwrap();
    std::fs::copy(p2(&good), p2(&ver)).unwrap();
    reseal(&p2(&ver), |v| v["program"]["version"] = "0.0.1".into());
    let e = fails(merge(&[&ver], &out));
    assert!(e.contains("program differs") && e.contains("0.0.1"), "{e}");
    reseal(&p1(&ver), |v| v["program"]["version"] = "0.0.1".into());
    let e = fails(merge(&[&ver], &out));
    assert!(
        e.contains("merge with the program that ran the shards"),
        "{e}"
    );

    // Truncated and edited parts.
    let cut = r.join("cut");
    std::fs::create_dir_all(&cut).unwrap();
    std::fs::copy(p1(&good), p1(&cut)).unwrap();
    let bytes = std::fs::read(p2(&good)).unwrap();
    std::fs::write(p2(&cut), &bytes[..bytes.len() - 40]).unwrap();
    let e = fails(merge(&[&cut], &out));
    assert!(
        e.contains("shard-2-of-2.part.json") && e.contains("truncated"),
        "{e}"
    );
    let mut edited = bytes.clone();
    let at = edited.len() - 60;
    edited[at] = if edited[at] == b'1' { b'2' } else { b'1' };
    std::fs::write(p2(&cut), &edited).unwrap();
    let e = fails(merge(&[&cut], &out));
    assert!(e.contains("edited or corrupted"), "{e}");

    // Hostile files: huge (sparse), not a part, a symlink, a folder without parts.
    let bad = r.join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::File::create(p2(&bad))
        .unwrap()
        .set_len(300 << 20)
        .unwrap();
    let e = fails(merge(&[&p1(&good), &p2(&bad)], &out));
    assert!(e.contains("larger than any part"), "{e}");
    std::fs::write(p2(&bad), "not json\n{}").unwrap();
    let e = fails(merge(&[&p1(&good), &p2(&bad)], &out));
    assert!(e.contains("envelope"), "{e}");
    std::fs::remove_file(p2(&bad)).unwrap();
    std::os::unix::fs::symlink(p2(&good), p2(&bad)).unwrap();
    let e = fails(merge(&[&p1(&good), &p2(&bad)], &out));
    assert!(e.contains("not a regular file"), "{e}");
    let empty = r.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = fails(merge(&[&empty], &out));
    assert!(e.contains("holds no part files"), "{e}");
    assert!(!out.exists(), "no refusal wrote anything");

    // Merging into a folder that already holds an output replaces its files whole.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("sweep.csv"), "stale").unwrap();
    ok(merge(&[&good], &out));
    let whole = r.join("whole");
    ok(bin().args(SWEEP).arg("-o").arg(&whole).output().unwrap());
    assert_eq!(
        std::fs::read(out.join("sweep.csv")).unwrap(),
        std::fs::read(whole.join("sweep.csv")).unwrap()
    );
}

#[test]
fn slurm_array_variables_pick_the_shard() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("parts");
    let slurm = |id: &str| {
        let mut c = bin();
        c.args(SWEEP)
            .env("SLURM_ARRAY_TASK_ID", id)
            .env("SLURM_ARRAY_TASK_MIN", "0")
            .env("SLURM_ARRAY_TASK_MAX", "1")
            .env("SLURM_ARRAY_TASK_COUNT", "2")
            .arg("-o")
            .arg(&dir);
        c
    };
    // `--array=0-1`: task 0 is shard 1.
    ok(slurm("0").output().unwrap());
    assert!(dir.join("shard-1-of-2.part.json").is_file());
    // The same shard named by the flag too is fine; another is a conflict.
    ok(slurm("1").args(["--shard", "2/2"]).output().unwrap());
    let e = fails(slurm("1").args(["--shard", "1/2"]).output().unwrap());
    assert!(
        e.contains("--shard 1/2") && e.contains("name different shards"),
        "{e}"
    );
    // Inconsistent or partial variables are refused by name.
    let e = fails(
        slurm("0")
            .env_remove("SLURM_ARRAY_TASK_COUNT")
            .output()
            .unwrap(),
    );
    assert!(
        e.contains("SLURM_ARRAY_TASK_COUNT") && e.contains("not set"),
        "{e}"
    );
    let e = fails(
        slurm("0")
            .env("SLURM_ARRAY_TASK_STEP", "2")
            .output()
            .unwrap(),
    );
    assert!(e.contains("SLURM_ARRAY_TASK_STEP=2"), "{e}");
    let e = fails(
        slurm("0")
            .env("SLURM_ARRAY_TASK_MAX", "5")
            .output()
            .unwrap(),
    );
    assert!(e.contains("not contiguous"), "{e}");
    // A bad flag value names the rule.
    let e = fails(bin().args(SWEEP).args(["--shard", "0/2"]).output().unwrap());
    assert!(e.contains("K counts from 1"), "{e}");
}

/// The job script of docs/cluster.md, run as Slurm would for each task of the array,
/// then merged: the unsharded run's files.
#[test]
fn slurm_script_runs_each_task_and_merges() {
    let root = tempfile::tempdir().unwrap();
    let parts = root.path().join("parts");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/cluster/slurm-sweep.sbatch");
    for id in 1..=3 {
        let out = Command::new("bash")
            .arg(&script)
            .args(SWEEP)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .env("COLLECTOR_HIL", env!("CARGO_BIN_EXE_collector-hil"))
            .env("PARTS", &parts)
            .env("SLURM_ARRAY_TASK_ID", id.to_string())
            .env("SLURM_ARRAY_TASK_MIN", "1")
            .env("SLURM_ARRAY_TASK_MAX", "3")
            .env("SLURM_ARRAY_TASK_COUNT", "3")
            .output()
            .unwrap();
        ok(out);
    }
    let merged = root.path().join("merged");
    ok(merge(&[&parts], &merged));
    let whole = root.path().join("whole");
    ok(bin().args(SWEEP).arg("-o").arg(&whole).output().unwrap());
    assert_eq!(files(&whole), files(&merged));
}
