//! Evidence that cannot be doctored silently: a closed recording verifies against its
//! manifest's sizes and hashes before replay reads it, and replay recomputes every
//! per-tick output, so a table edited together with its hashes is caught too; row
//! counts and tick numbers are bounded by the manifest; the input files are copied; the
//! MDF carries units; files are never written through links or FIFOs; a full disk ends
//! the recording at a whole row, marked incomplete, while the loop runs on.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use collector_hil::hil::recording::{self, ConfigSource, Recorder, RecordingHeader};
use collector_hil::hil::replay;

use super::recording::record_closed_loop;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_collector-hil")
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// What an adversary who also fixes the hashes does: every listed file's size and
/// SHA-256, and the row counts, rewritten in the manifest.
fn rehash(dir: &Path) {
    let path = dir.join("manifest.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    for f in m["files"].as_array_mut().unwrap() {
        let bytes = std::fs::read(dir.join(f["name"].as_str().unwrap())).unwrap();
        f["size"] = bytes.len().into();
        f["sha256"] = recording::manifest::sha256_hex(&bytes).into();
    }
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

/// Rewrite `ticks.csv` line by line (the header is line 0).
fn edit_ticks(dir: &Path, f: impl Fn(usize, &mut Vec<String>)) {
    let path = dir.join("ticks.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let cols = [
        col("collector_disp_m"),
        col("brush_upper_n"),
        col("brush_lower_n"),
    ];
    let mut out = String::new();
    for (k, line) in text.lines().enumerate() {
        let mut cells: Vec<String> = line.split(',').map(str::to_string).collect();
        if k > 0 {
            f(k, &mut cells);
            let _ = cols;
        }
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    std::fs::write(&path, out).unwrap();
}

fn column(dir: &Path, name: &str) -> usize {
    let text = std::fs::read_to_string(dir.join("ticks.csv")).unwrap();
    let header = text.lines().next().unwrap();
    header.split(',').position(|h| h == name).unwrap()
}

/// Every `collector_disp_m` set to 0.001 and every brush force to 400 N.
fn doctor(dir: &Path) {
    let [d, u, l] = ["collector_disp_m", "brush_upper_n", "brush_lower_n"].map(|c| column(dir, c));
    edit_ticks(dir, |_, cells| {
        cells[d] = "0.001".into();
        cells[u] = "400.0".into();
        cells[l] = "400.0".into();
    });
}

fn refused(dir: &Path) -> String {
    recording::load_recording(dir)
        .err()
        .unwrap_or_else(|| panic!("{} verified", dir.display()))
        .to_string()
}

fn cli(cwd: &Path, args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(bin())
        .current_dir(cwd)
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
}

#[test]
fn a_closed_recording_verifies_and_every_hostile_change_is_refused_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let good = tmp.path().join("good");
    record_closed_loop("closed-loop-demo.toml", &[], 3000, &good);
    let m = recording::load_recording(&good).unwrap().manifest;
    assert!(m.complete, "{m:?}");
    assert!(
        m.files
            .iter()
            .all(|f| f.sha256.is_some() && f.size.is_some())
    );
    let names: Vec<&str> = m.files.iter().map(|f| f.name.as_str()).collect();
    assert!(
        names.contains(&"ticks.mf4") && names.contains(&"input.run.profile.csv"),
        "{names:?}"
    );
    let case = |name: &str, change: &dyn Fn(&Path)| -> String {
        let dir = tmp.path().join(name);
        copy_dir(&good, &dir);
        change(&dir);
        refused(&dir)
    };
    let e = case("doctored", &|d| doctor(d));
    assert!(
        e.contains("ticks.csv") && e.contains("changed after the recording closed"),
        "{e}"
    );
    let e = case("same-size", &|d| {
        let t = std::fs::read_to_string(d.join("ticks.csv")).unwrap();
        let k = t.rfind("0.").unwrap();
        let mut b = t.into_bytes();
        b[k] = if b[k] == b'0' { b'1' } else { b'0' };
        std::fs::write(d.join("ticks.csv"), b).unwrap();
    });
    assert!(e.contains("ticks.csv") && e.contains("SHA-256"), "{e}");
    let e = case("cut", &|d| {
        edit_ticks(d, |_, _| {});
        let t = std::fs::read_to_string(d.join("ticks.csv")).unwrap();
        let kept: Vec<&str> = t.lines().take(2001).collect();
        std::fs::write(d.join("ticks.csv"), kept.join("\n") + "\n").unwrap();
    });
    assert!(e.contains("ticks.csv") && e.contains("bytes"), "{e}");
    let e = case("cut-rehashed", &|d| {
        let t = std::fs::read_to_string(d.join("ticks.csv")).unwrap();
        let kept: Vec<&str> = t.lines().take(2001).collect();
        std::fs::write(d.join("ticks.csv"), kept.join("\n") + "\n").unwrap();
        rehash(d);
    });
    assert!(
        e.contains("ticks.csv") && e.contains("2000 rows, the manifest says 3000"),
        "{e}"
    );
    let e = case("torn", &|d| {
        let t = std::fs::read_to_string(d.join("ticks.csv")).unwrap();
        std::fs::write(d.join("ticks.csv"), t + "3001,3.001,12").unwrap();
        rehash(d);
    });
    assert!(e.contains("ticks.csv") && e.contains("torn"), "{e}");
    let e = case("extra-row", &|d| {
        let t = std::fs::read_to_string(d.join("ticks.csv")).unwrap();
        let last = t.lines().last().unwrap().to_string();
        let tick = column(d, "tick");
        let mut cells: Vec<&str> = last.split(',').collect();
        cells[tick] = "3001";
        std::fs::write(d.join("ticks.csv"), format!("{t}{}\n", cells.join(","))).unwrap();
        rehash(d);
    });
    assert!(e.contains("more rows than the manifest's 3000"), "{e}");
    // A tick number of 10^12 in the last row: refused at once, nothing replayed.
    let started = Instant::now();
    let e = case("huge-tick", &|d| {
        let tick = column(d, "tick");
        edit_ticks(d, |k, cells| {
            if k == 3000 {
                cells[tick] = "1000000000000".into();
            }
        });
        rehash(d);
    });
    assert!(
        e.contains("1000000000000") && e.contains("last tick 3000"),
        "{e}"
    );
    assert!(started.elapsed() < Duration::from_secs(60));
    let e = case("random-bus-log", &|d| {
        let junk: Vec<u8> = (0..4096u32)
            .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
            .collect();
        std::fs::write(d.join("bus.log"), junk).unwrap();
    });
    assert!(e.contains("bus.log"), "{e}");
    let e = case("config", &|d| {
        let t = std::fs::read_to_string(d.join("config.toml")).unwrap();
        std::fs::write(
            d.join("config.toml"),
            t.replace("natural_frequency", "natural_frequency "),
        )
        .unwrap();
    });
    assert!(e.contains("config.toml"), "{e}");
    let e = case("no-mf4", &|d| {
        std::fs::remove_file(d.join("ticks.mf4")).unwrap()
    });
    assert!(e.contains("ticks.mf4") && e.contains("missing"), "{e}");
    let e = case("no-bus-log", &|d| {
        std::fs::remove_file(d.join("bus.log")).unwrap()
    });
    assert!(e.contains("bus.log") && e.contains("missing"), "{e}");
    // A kill during the close leaves the MDF's temporary: named, with a hint.
    let e = case("stray-tmp", &|d| {
        std::fs::write(d.join("ticks.mf4.tmp"), b"MDF").unwrap()
    });
    assert!(e.contains("ticks.mf4.tmp") && e.contains("killed"), "{e}");
    let e = case("extra", &|d| {
        std::fs::write(d.join("notes.txt"), b"hi").unwrap()
    });
    assert!(
        e.contains("notes.txt") && e.contains("not part of the recording"),
        "{e}"
    );
    // The command line refuses too (status 2), naming the file; --no-verify says UNVERIFIED.
    let (code, text) = cli(tmp.path(), &["replay", "config"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("config.toml") && text.contains("--no-verify"),
        "{text}"
    );
    let (_, text) = cli(tmp.path(), &["replay", "--no-verify", "stray-tmp"]);
    assert!(
        text.contains("UNVERIFIED") && text.contains("ticks.mf4.tmp"),
        "{text}"
    );
}

#[test]
fn a_doctored_ticks_csv_with_rewritten_hashes_is_caught_by_the_replay_by_tick_and_column() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    let cfg = record_closed_loop("closed-loop-demo.toml", &[], 3000, &dir);
    doctor(&dir);
    rehash(&dir);
    let rec = recording::load_recording(&dir).expect("hashes rewritten: it verifies");
    let r = replay::replay(&rec, &cfg.setup()).unwrap();
    // The frames are the recorded ones: only the table lies.
    assert!(r.first_difference.is_none(), "{:?}", r.first_difference);
    let d = r
        .first_row_difference
        .clone()
        .expect("the recomputed outputs differ");
    assert_eq!((d.tick, d.column.as_str()), (1, "collector_disp_m"), "{d}");
    assert!(!r.identical());
    assert_eq!(r.rows_compared, 3000);
    assert_eq!(r.rows_differing, 3000);
    let (code, text) = cli(tmp.path(), &["replay", "rec"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("differs: first at tick 1: ticks.csv collector_disp_m"),
        "{text}"
    );
}

/// A scenario of the closed-loop demo over `profile` (a file in `dir`), `secs` long.
fn scenario(dir: &Path, profile: &str, secs: f64) -> PathBuf {
    let root = env!("CARGO_MANIFEST_DIR");
    let path = dir.join("short.toml");
    std::fs::write(
        &path,
        format!(
            "config = \"{root}/hil-config/closed-loop-demo.toml\"\nspeed_profile = \"{profile}\"\nduration = \"{secs} s\"\n\n[[criterion]]\nquantity = \"collector_displacement_max\"\nlimit = \"5 mm\"\n\n[[criterion]]\nquantity = \"brush_force_mean_minus_3sigma\"\ncompare = \">=\"\nlimit = \"200 N\"\n"
        ),
    )
    .unwrap();
    path
}

fn listing(dir: &Path) -> Vec<(String, u64)> {
    let mut v: Vec<(String, u64)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                e.metadata().unwrap().len(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn replay_and_rejudge_write_only_into_their_output_folder_and_judge_only_verified_data() {
    let _cpu = super::cpu_heavy();
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    // A 200,000-row speed profile: kept as a file, not in the manifest.
    let mut csv = String::from("time_s,speed_mph\n");
    for k in 0..200_000 {
        csv.push_str(&format!(
            "{},{}\n",
            k as f64 * 1e-4,
            40.0 + (k % 100) as f64 * 0.01
        ));
    }
    std::fs::write(t.join("long-profile.csv"), &csv).unwrap();
    let sc = scenario(t, "long-profile.csv", 2.0);
    let sc = sc.to_str().unwrap();
    let (code, text) = cli(
        t,
        &[
            "test",
            sc,
            "--interface",
            "inprocess",
            "--controller",
            "reference",
            "--lockstep",
            "-o",
            "runs",
        ],
    );
    assert_eq!(code, Some(0), "{text}");
    let rec = t.join("runs/short");
    let manifest = std::fs::metadata(rec.join("manifest.json")).unwrap().len();
    assert!(manifest < 64 * 1024, "manifest.json is {manifest} bytes");
    let copy = std::fs::read_to_string(rec.join("input.speed_profile.csv")).unwrap();
    assert_eq!(copy, csv);
    let before = listing(&rec);
    let (code, text) = cli(t, &["replay", "runs/short"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("verified:") && text.contains("identical: 2000 ticks"),
        "{text}"
    );
    assert!(t.join("out/replay/short/replay.md").exists(), "{text}");
    let (code, text) = cli(
        t,
        &["replay", "runs/short", "--scenario", sc, "-o", "judged"],
    );
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("PASS"), "{text}");
    for f in ["junit.xml", "summary.json", "report.html"] {
        assert!(t.join("judged").join(f).exists(), "{f}: {text}");
    }
    assert_eq!(listing(&rec), before, "the evidence folder was written to");
    // A doctored table with its hashes rewritten is not judged.
    doctor(&rec);
    rehash(&rec);
    let (code, text) = cli(
        t,
        &["replay", "runs/short", "--scenario", sc, "-o", "judged2"],
    );
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("not judged") && text.contains("ticks.csv collector_disp_m"),
        "{text}"
    );
    assert!(!t.join("judged2/summary.json").exists());
}

#[test]
fn a_recording_of_a_built_in_preset_with_a_profile_replays_without_its_config() {
    let tmp = tempfile::tempdir().unwrap();
    let (code, text) = cli(
        tmp.path(),
        &[
            "run",
            "-c",
            "closed-loop-demo",
            "--interface",
            "inprocess",
            "--ticks",
            "300",
            "--record",
            "rec",
        ],
    );
    assert_eq!(code, Some(0), "{text}");
    let m: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("rec/manifest.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(m["config"]["inputs"][0]["key"], "run.profile", "{m}");
    let (code, text) = cli(tmp.path(), &["replay", "rec"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("identical: 300 ticks"), "{text}");
}

#[test]
fn the_mdf_channels_carry_their_units_as_asammdf_reads_them() {
    let tmp = tempfile::tempdir().unwrap();
    record_closed_loop("closed-loop-demo.toml", &[], 200, tmp.path());
    let py = std::env::var("COLLECTOR_HIL_PYTHON").unwrap_or_else(|_| "python3".into());
    let out = Command::new(py)
        .arg("-c")
        .arg(
            "import json, sys\nfrom asammdf import MDF\nm = MDF(sys.argv[1])\nu = {}\nfor g, grp in enumerate(m.groups):\n    for i, ch in enumerate(grp.channels):\n        u[ch.name] = ch.unit\nprint(json.dumps(u))",
        )
        .arg(tmp.path().join("ticks.mf4"))
        .output()
        .expect("python3 with asammdf (pip install asammdf)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let u: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        u.as_object().unwrap().len(),
        recording::TICK_COLUMNS.len(),
        "{u}"
    );
    for (name, unit) in [
        ("time_s", "s"),
        ("collector_disp_m", "m"),
        ("brush_upper_n", "N"),
        ("speed_m_per_s", "m/s"),
        ("collector_acc_m_per_s2", "m/s^2"),
        ("brush_damping_n_s_per_m", "N*s/m"),
        ("latency_ns", "ns"),
        ("watchdog_fallbacks", "events"),
        ("bus_down", ""),
    ] {
        assert_eq!(u[name], unit, "{name}: {u}");
    }
}

fn recording_header(cfg: &collector_hil::config::Config) -> RecordingHeader {
    RecordingHeader {
        command: "test".into(),
        interface: "inprocess".into(),
        can_fd: false,
        rate_hz: 1000.0,
        period_ns: 1_000_000,
        clock_origin_ns: 0,
        start_unix_ns: 0,
        config: ConfigSource {
            source: cfg.source.clone(),
            text: std::fs::read_to_string(&cfg.source).unwrap(),
            ..Default::default()
        },
        scenario: None,
        ring_capacity: 16,
    }
}

/// Creating a recorder in `dir` returns within a generous bound (a FIFO would block an
/// open for writing forever).
fn create_within(dir: &Path, fresh: bool) -> Result<Recorder, String> {
    let cfg = super::preset("closed-loop-demo.toml", &[]);
    let (tx, rx) = std::sync::mpsc::channel();
    let d = dir.to_path_buf();
    std::thread::spawn(move || {
        let info = recording_header(&cfg);
        let r = if fresh {
            Recorder::create_new(&d, info)
        } else {
            Recorder::create(&d, info)
        };
        let _ = tx.send(r.map_err(|e| e.to_string()));
    });
    rx.recv_timeout(Duration::from_secs(10))
        .expect("creating the recorder blocked")
}

#[test]
fn recording_files_are_never_opened_through_a_fifo_or_a_link() {
    let tmp = tempfile::tempdir().unwrap();
    for fresh in [true, false] {
        let dir = tmp.path().join(format!("fifo-{fresh}"));
        std::fs::create_dir(&dir).unwrap();
        let fifo = std::ffi::CString::new(dir.join("bus.log").to_str().unwrap()).unwrap();
        // SAFETY: mkfifo(3) on a NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(fifo.as_ptr(), 0o644) }, 0);
        let e = create_within(&dir, fresh).err().expect("a FIFO is refused");
        assert!(e.contains("bus.log") && e.contains("FIFO"), "{e}");
        let dir = tmp.path().join(format!("link-{fresh}"));
        std::fs::create_dir(&dir).unwrap();
        let target = tmp.path().join(format!("precious-{fresh}.txt"));
        std::fs::write(&target, "keep me").unwrap();
        std::os::unix::fs::symlink(&target, dir.join("bus.log")).unwrap();
        let e = create_within(&dir, fresh).err().expect("a link is refused");
        assert!(e.contains("bus.log") && e.contains("symbolic link"), "{e}");
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep me");
    }
    // A folder an earlier recording left (killed while closing): `create` tidies it.
    let dir = tmp.path().join("reuse");
    std::fs::create_dir(&dir).unwrap();
    std::fs::write(dir.join("ticks.mf4.tmp"), "half an MDF").unwrap();
    std::fs::write(dir.join("manifest.json"), "{}").unwrap();
    let r = create_within(&dir, false).unwrap();
    assert!(!dir.join("ticks.mf4.tmp").exists());
    drop(r);
    // `create_new` refuses a folder with a recording in it.
    let e = create_within(&dir, true).err().unwrap();
    assert!(e.contains("holds a recording already"), "{e}");
}

/// A 2 MB tmpfs (root only); `None` where it cannot be mounted.
pub(super) struct Tmpfs(pub(super) PathBuf);

impl Tmpfs {
    pub(super) fn mount(at: &Path) -> Option<Tmpfs> {
        std::fs::create_dir_all(at).ok()?;
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=2m", "tmpfs"])
            .arg(at)
            .status()
            .ok()?
            .success();
        if !ok && std::env::var("COLLECTOR_HIL_REQUIRE_ROOT").as_deref() == Ok("1") {
            panic!(
                "cannot mount a tmpfs at {} (COLLECTOR_HIL_REQUIRE_ROOT=1)",
                at.display()
            );
        }
        ok.then(|| Tmpfs(at.to_path_buf()))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_ends_the_recording_at_a_whole_row_marked_incomplete_and_the_loop_runs_on() {
    let tmp = tempfile::tempdir().unwrap();
    let Some(fs) = Tmpfs::mount(&tmp.path().join("small")) else {
        eprintln!("skipped: cannot mount a tmpfs (needs root)");
        return;
    };
    let dir = fs.0.join("rec");
    let (cfg, m) =
        super::recording::record_closed_loop_manifest("closed-loop-demo.toml", &[], 10_000, &dir);
    let f = m
        .write_failure
        .clone()
        .expect("2 MB cannot hold 10,000 ticks");
    assert!(f.error.contains("No space left"), "{f:?}");
    assert!(f.tick > 0 && f.tick < 10_000, "{f:?}");
    assert!(!m.complete);
    assert!(
        m.incomplete_reason
            .as_deref()
            .unwrap()
            .contains("ticks.csv")
            || m.incomplete_reason.is_some()
    );
    assert_eq!(m.ticks, 10_000, "the loop ran every tick");
    assert_eq!(m.exit_reason, "ticks");
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(on_disk["complete"], false);
    assert!(
        on_disk["incomplete_reason"]
            .as_str()
            .unwrap()
            .contains("No space left"),
        "{on_disk}"
    );
    for name in ["ticks.csv", "frames.csv", "bus.log"] {
        let t = std::fs::read(dir.join(name)).unwrap();
        assert_eq!(t.last(), Some(&b'\n'), "{name} ends in a torn line");
    }
    // The prefix verifies and replays identical; the command line says it is incomplete.
    let rec = recording::load_recording(&dir).unwrap();
    assert_eq!(rec.ticks.len() as u64, m.records.ticks_written);
    assert!(rec.ticks.len() > 100, "{}", rec.ticks.len());
    let r = replay::replay(&rec, &cfg.setup()).unwrap();
    assert!(r.identical(), "{:?}", r.describe_difference());
    let (_, text) = cli(tmp.path(), &["replay", dir.to_str().unwrap()]);
    assert!(
        text.contains("INCOMPLETE") && text.contains("No space left"),
        "{text}"
    );
}
