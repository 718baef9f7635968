//! Where `test` writes each scenario (`OUT/<file stem>/`), and which folders it may
//! replace: checked for every scenario before the first one runs, so evidence is never
//! replaced half-way through a suite.
//!
//! A folder is replaced only when it is missing or empty, or when it holds the output of
//! an earlier `test` of the same scenario file and nothing else (re-running a scenario
//! replaces its own evidence, as docs/scenarios.md says). Everything else is refused:
//! two scenarios of one invocation with the same stem, a `run --record` recording, the
//! output of `test` of another scenario file, a file no test writes.

use std::path::{Path, PathBuf};

use super::Scenario;
use crate::hil::recording::{files, is_recording_file};

/// Why `test` will not write a scenario's folder.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// Two scenarios of one invocation map to the same folder.
    #[error(
        "scenarios {} and {} would both write into {} (a scenario's folder is named by its file stem), the second replacing the first's evidence: rename one, or run them in separate `test` invocations with different -o",
        first.display(), second.display(), dir.display()
    )]
    Shared {
        /// The scenario named first on the command line.
        first: PathBuf,
        /// The other one.
        second: PathBuf,
        /// Their folder.
        dir: PathBuf,
    },
    /// The folder holds something that `test` of this scenario did not write.
    #[error(
        "output folder {} for scenario {}: {problem}; refusing to replace it (choose another -o, or remove the folder)",
        dir.display(), scenario.display()
    )]
    NotOurs {
        /// The folder.
        dir: PathBuf,
        /// The scenario that would write it.
        scenario: PathBuf,
        /// What is in it.
        problem: String,
    },
    /// The folder could not be read.
    #[error("output folder {}: {cause}", dir.display())]
    Io {
        /// The folder or the file in it.
        dir: PathBuf,
        /// The OS error.
        cause: std::io::Error,
    },
}

/// Whether `name` is a file a `test` folder holds: the recording, the verdict files, or
/// their temporaries (`.summary.json.XXXXXX.tmp`, left by a kill during the write;
/// `ticks.csv` is rewritten by the verdict files' writer too).
fn is_test_output(name: &str) -> bool {
    let temporary_of = |f: &str| {
        name.strip_prefix('.')
            .and_then(|n| n.strip_prefix(f))
            .is_some_and(|rest| rest.starts_with('.') && rest.ends_with(".tmp"))
    };
    is_recording_file(name)
        || files::DERIVED.contains(&name)
        || files::DERIVED
            .iter()
            .chain([&files::TICKS])
            .any(|f| temporary_of(f))
}

/// The folder of each scenario under `out`, in order; refused (naming both scenario files
/// and the folder) when two share one, or when a folder holds anything but the output of
/// an earlier `test` of the same scenario ([`check_replaceable`]).
pub fn output_folders(out: &Path, scenarios: &[Scenario]) -> Result<Vec<PathBuf>, FolderError> {
    let dirs: Vec<PathBuf> = scenarios.iter().map(|s| out.join(&s.name)).collect();
    for (j, d) in dirs.iter().enumerate() {
        if let Some(i) = dirs[..j].iter().position(|e| e == d) {
            return Err(FolderError::Shared {
                first: scenarios[i].source.clone(),
                second: scenarios[j].source.clone(),
                dir: d.clone(),
            });
        }
    }
    for (d, s) in dirs.iter().zip(scenarios) {
        check_replaceable(d, &s.source)?;
    }
    Ok(dirs)
}

/// Refuse `dir` unless it is missing, empty, or holds only the output of an earlier
/// `test` of `scenario` (its manifest's command `test…`, its scenario the same file).
pub fn check_replaceable(dir: &Path, scenario: &Path) -> Result<(), FolderError> {
    let refuse = |problem: String| FolderError::NotOurs {
        dir: dir.to_path_buf(),
        scenario: scenario.to_path_buf(),
        problem,
    };
    let io = |dir: &Path| {
        let dir = dir.to_path_buf();
        move |cause| FolderError::Io { dir, cause }
    };
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io(dir)(e)),
    };
    let mut names = Vec::new();
    for e in entries {
        names.push(
            e.map_err(io(dir))?
                .file_name()
                .to_string_lossy()
                .into_owned(),
        );
    }
    names.sort();
    if let Some(other) = names.iter().find(|n| !is_test_output(n)) {
        return Err(refuse(format!(
            "it holds `{other}`, which `test` does not write"
        )));
    }
    let manifest = dir.join(files::MANIFEST);
    if !names.iter().any(|n| n == files::MANIFEST) {
        // A test killed before its first manifest: only test files, nothing to keep.
        return Ok(());
    }
    let text = std::fs::read_to_string(&manifest).map_err(io(&manifest))?;
    let m: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| refuse(format!("its manifest.json is not a recording's ({e})")))?;
    let command = m["command"].as_str().unwrap_or_default();
    if command != "test" && !command.starts_with("test ") {
        return Err(refuse(format!(
            "it holds a recording made by `{command}` (manifest.json), not by `test`"
        )));
    }
    let recorded = m["scenario"]["source"].as_str().unwrap_or_default();
    if !same_file(Path::new(recorded), scenario) {
        return Err(refuse(format!(
            "it holds the output of `test` of another scenario file, {recorded}"
        )));
    }
    Ok(())
}

/// Whether `a` and `b` name the same file (both resolved when they exist; else as written).
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_outputs_and_their_temporaries_are_known_and_nothing_else() {
        for n in [
            "summary.json",
            ".summary.json.a1B2c3.tmp",
            "report.html",
            "junit.xml",
            "ticks.csv",
            "input.speed_profile.csv",
            "manifest.reserve",
        ] {
            assert!(is_test_output(n), "{n}");
        }
        for n in [
            "README",
            "notes.txt",
            ".summary.jsonx.tmp",
            "summary.json.tmp",
        ] {
            assert!(!is_test_output(n), "{n}");
        }
    }
}
