//! Reading a recording folder back: the manifest, the per-tick table and the frames.
//!
//! [`super::load_recording`] verifies the folder first ([`super::verify`]); [`load_unverified`]
//! reads what is on disk (a recording that was never closed). Either way every row count
//! and tick number is checked against the manifest while the rows are read, so a table
//! that claims more than the manifest (an extra row, a tick number of 10^12) is refused
//! before it costs memory or replay time.

use std::path::{Path, PathBuf};

use super::EventRow;
use super::files;
use super::manifest::{FORMAT, FORMAT_1, Manifest, RUNNING};
use super::table::{FrameRow, TickRow};

/// A recording that cannot be read, naming the file (and the row when it is one).
#[derive(Debug, thiserror::Error)]
#[error("{}{}: {problem}", file.display(), row.map(|r| format!(":{r}")).unwrap_or_default())]
pub struct LoadError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line in the file, when a row is at fault.
    pub row: Option<u64>,
    /// What is wrong.
    pub problem: String,
}

/// A recording read back.
#[derive(Clone, Debug)]
pub struct Recording {
    /// Its folder.
    pub dir: PathBuf,
    /// `manifest.json`.
    pub manifest: Manifest,
    /// `ticks.csv`, in tick order.
    pub ticks: Vec<TickRow>,
    /// `frames.csv`, in the order the loop handled them.
    pub frames: Vec<FrameRow>,
    /// `events.csv` (live inputs: faults, parameter changes, marks), empty when absent.
    pub events: Vec<EventRow>,
    /// Every file was checked against the manifest's sizes and hashes.
    pub verified: bool,
}

impl Recording {
    /// Every record of the run made it to disk and the run stopped cleanly.
    pub fn is_complete(&self) -> bool {
        self.manifest.records.complete
    }

    /// The run was never closed (killed, or still going): the files have no hashes.
    pub fn is_closed(&self) -> bool {
        self.manifest.exit_reason != RUNNING
    }
}

fn read(dir: &Path, name: &str) -> Result<(PathBuf, String), LoadError> {
    let file = dir.join(name);
    let text = std::fs::read_to_string(&file).map_err(|e| LoadError {
        file: file.clone(),
        row: None,
        problem: format!("cannot read: {e}"),
    })?;
    Ok((file, text))
}

/// Rows of a CSV table, at most `max` (`None`: no bound), exactly `max` when `exact`. A
/// last line without its newline (a write cut short) is ignored when `torn_ok`, refused
/// otherwise.
fn rows<T: serde::de::DeserializeOwned>(
    file: &Path,
    text: &str,
    max: Option<u64>,
    exact: bool,
    torn_ok: bool,
) -> Result<Vec<T>, LoadError> {
    let err = |row: Option<u64>, problem: String| LoadError {
        file: file.to_path_buf(),
        row,
        problem,
    };
    let whole = match text.rfind('\n') {
        Some(k) => &text[..=k],
        None => "",
    };
    if whole.len() < text.len() && !torn_ok {
        let line = whole.bytes().filter(|&b| b == b'\n').count() as u64 + 1;
        return Err(err(
            Some(line),
            "ends in a torn line (no newline): a closed recording ends at a whole row".into(),
        ));
    }
    let mut r = csv::Reader::from_reader(whole.as_bytes());
    let mut out = Vec::new();
    for (k, row) in r.deserialize().enumerate() {
        let line = k as u64 + 2;
        if max.is_some_and(|m| k as u64 >= m) {
            return Err(err(
                Some(line),
                format!(
                    "more rows than the manifest's {} (records in manifest.json)",
                    max.unwrap_or(0)
                ),
            ));
        }
        out.push(row.map_err(|e| err(Some(line), e.to_string()))?);
    }
    if let Some(m) = max
        && exact
        && (out.len() as u64) < m
    {
        return Err(err(
            None,
            format!("{} rows, the manifest says {m}", out.len()),
        ));
    }
    Ok(out)
}

/// Read `manifest.json` of `dir` (format 1 or 2).
pub fn read_manifest(dir: &Path) -> Result<Manifest, LoadError> {
    let (file, text) = read(dir, files::MANIFEST)?;
    let manifest: Manifest = serde_json::from_str(&text).map_err(|e| LoadError {
        file: file.clone(),
        row: None,
        problem: format!("not a recording manifest: {e}"),
    })?;
    if manifest.format != FORMAT && manifest.format != FORMAT_1 {
        return Err(LoadError {
            file,
            row: None,
            problem: format!(
                "format `{}`, this program reads `{FORMAT}` (and `{FORMAT_1}` unverified)",
                manifest.format
            ),
        });
    }
    Ok(manifest)
}

/// Read the recording in `dir` without checking its files against the manifest (a run
/// that was never closed has no hashes). Row counts and ticks are still bounded by the
/// manifest (from above: rows may be missing, and a torn last line is skipped).
pub fn load_unverified(dir: &Path) -> Result<Recording, LoadError> {
    let manifest = read_manifest(dir)?;
    load_with(dir, manifest, false)
}

/// `strict`: the files verified, so the counts are exact and lines whole.
pub(super) fn load_with(
    dir: &Path,
    manifest: Manifest,
    strict: bool,
) -> Result<Recording, LoadError> {
    // A closed recording's counts bound its tables; a running one's manifest lags them.
    let closed = manifest.exit_reason != RUNNING && manifest.format == FORMAT;
    let torn_ok = !(closed && strict);
    let r = &manifest.records;
    let bound = |n: u64| closed.then_some(n);
    let (file, text) = read(dir, files::TICKS)?;
    let ticks: Vec<TickRow> = rows(&file, &text, bound(r.ticks_written), strict, torn_ok)?;
    drop(text);
    check_ticks(&file, &ticks, &manifest, closed)?;
    let (file, text) = read(dir, files::FRAMES)?;
    let frames: Vec<FrameRow> = rows(&file, &text, bound(r.frames_written), strict, torn_ok)?;
    drop(text);
    let last = ticks.last().map_or(0, |t| t.tick).max(manifest.ticks);
    for (k, f) in frames.iter().enumerate() {
        let bad = |problem: String| LoadError {
            file: file.clone(),
            row: Some(k as u64 + 2),
            problem,
        };
        f.frame().map_err(|e| bad(e.to_string()))?;
        if f.tick > last {
            return Err(bad(format!(
                "tick {} after the recording's last tick {last}",
                f.tick
            )));
        }
    }
    let events_listed = manifest.files.iter().any(|f| f.name == files::EVENTS);
    let events: Vec<EventRow> = if events_listed || dir.join(files::EVENTS).exists() {
        let (file, text) = read(dir, files::EVENTS)?;
        let bound = (closed && r.events_written > 0).then_some(r.events_written);
        rows(&file, &text, bound, strict, torn_ok)?
    } else {
        Vec::new()
    };
    Ok(Recording {
        dir: dir.to_path_buf(),
        manifest,
        ticks,
        frames,
        events,
        verified: false,
    })
}

/// Ticks strictly increase, lie within the manifest's run, and leave no more ticks
/// without a row than the loop dropped (a replay steps through every tick up to the last).
fn check_ticks(
    file: &Path,
    ticks: &[TickRow],
    m: &Manifest,
    closed: bool,
) -> Result<(), LoadError> {
    let bad = |row: usize, problem: String| LoadError {
        file: file.to_path_buf(),
        row: Some(row as u64 + 2),
        problem,
    };
    for (k, w) in ticks.windows(2).enumerate() {
        if w[1].tick <= w[0].tick {
            return Err(bad(
                k + 1,
                format!("tick {} after tick {}", w[1].tick, w[0].tick),
            ));
        }
    }
    let (Some(first), Some(last)) = (ticks.first(), ticks.last()) else {
        return Ok(());
    };
    if first.tick == 0 {
        return Err(bad(0, "tick 0: the first tick is 1".into()));
    }
    let rows = ticks.len() as u64;
    if closed && last.tick > m.ticks {
        return Err(bad(
            ticks.len() - 1,
            format!(
                "tick {} after the run's last tick {} (manifest.json)",
                last.tick, m.ticks
            ),
        ));
    }
    if first.tick > m.ticks.max(1) && (closed || first.tick > m.ticks + rows) {
        return Err(bad(
            0,
            format!(
                "first tick {} after the run's last tick {} (manifest.json)",
                first.tick, m.ticks
            ),
        ));
    }
    let missing = last.tick - first.tick + 1 - rows;
    let allowed = if closed {
        m.records.dropped.ticks
    } else {
        // Unknown until the close: not more gaps than rows.
        rows
    };
    if missing > allowed {
        return Err(bad(
            ticks.len() - 1,
            format!(
                "{missing} ticks between {} and {} have no row, more than the {allowed} tick records the manifest says were dropped",
                first.tick, last.tick
            ),
        ));
    }
    Ok(())
}
