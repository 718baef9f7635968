//! The recording folder at a start: what an earlier recording left there and may be
//! replaced, what this start creates (so a refused start removes exactly that), and the
//! config, scenario and input files it copies in whole.

use std::path::{Path, PathBuf};

use super::lines;
use super::manifest::{InputInfo, ScenarioInfo};
use super::{InputFile, RecordError, RecordingHeader, files};

/// What one attempt to start a recording created: its files and the folders it made.
/// A refused attempt removes exactly these, so nothing it left stands in a retry's way,
/// and nothing that was there before is touched.
#[derive(Default)]
pub(super) struct Created {
    pub(super) files: Vec<PathBuf>,
    /// Folders made for it, outermost first (removed only while empty).
    dirs: Vec<PathBuf>,
}

impl Created {
    /// Make `dir` and its missing parents, remembering which were made.
    pub(super) fn make_dirs(dir: &Path) -> Result<Created, RecordError> {
        let mut missing: Vec<PathBuf> = dir
            .ancestors()
            .take_while(|a| !a.as_os_str().is_empty() && std::fs::symlink_metadata(a).is_err())
            .map(Path::to_path_buf)
            .collect();
        missing.reverse();
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        Ok(Created {
            files: Vec::new(),
            dirs: missing,
        })
    }

    /// Remove the files, then the folders that are empty now (innermost first).
    pub(super) fn remove(&self) {
        for f in self.files.iter().rev() {
            let _ = std::fs::remove_file(f);
        }
        for d in self.dirs.iter().rev() {
            let _ = std::fs::remove_dir(d);
        }
    }
}

pub(super) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RecordError + '_ {
    move |cause| RecordError {
        path: path.to_path_buf(),
        cause,
    }
}

/// Names a recording writes (or leaves behind when killed) besides its inputs.
const OWN: [&str; 10] = [
    files::BUS_LOG,
    files::FRAMES,
    files::TICKS,
    files::MF4,
    files::MANIFEST,
    files::CONFIG,
    files::SCENARIO,
    files::EVENTS,
    files::RESERVE,
    files::MF4_TMP,
];

/// Whether `name` is a file a recording writes, or an earlier one killed midway left
/// (what [`Recorder::create`] replaces).
pub fn is_recording_file(name: &str) -> bool {
    OWN.contains(&name)
        || name.starts_with("input.")
        || (name.starts_with(".manifest.json.") && name.ends_with(".tmp"))
}

/// Remove the regular files an earlier recording left in `dir`; refuse anything else
/// under those names (a link, a FIFO, a folder), naming it.
pub(super) fn tidy(dir: &Path) -> Result<(), RecordError> {
    let entries = std::fs::read_dir(dir).map_err(io_err(dir))?;
    for e in entries {
        let e = e.map_err(io_err(dir))?;
        let name = e.file_name();
        let Some(name) = name.to_str().filter(|n| is_recording_file(n)) else {
            continue;
        };
        let path = dir.join(name);
        let meta = std::fs::symlink_metadata(&path).map_err(io_err(&path))?;
        if !meta.is_file() {
            return Err(RecordError {
                path,
                cause: std::io::Error::new(
                    std::io::ErrorKind::AlreadyExists,
                    format!(
                        "is {}; a recording writes only regular files it creates (remove it)",
                        lines::kind(&meta)
                    ),
                ),
            });
        }
        std::fs::remove_file(&path).map_err(io_err(&path))?;
    }
    Ok(())
}

/// One entry of `dir` (the first by name, with what it is), if it has any; `None` for a
/// folder that is missing or empty.
pub(super) fn first_entry(dir: &Path) -> Result<Option<(String, std::fs::Metadata)>, RecordError> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_err(dir)(e)),
    };
    let mut names = Vec::new();
    for e in entries {
        names.push(e.map_err(io_err(dir))?.file_name());
    }
    let Some(name) = names.into_iter().min() else {
        return Ok(None);
    };
    let path = dir.join(&name);
    let meta = std::fs::symlink_metadata(&path).map_err(io_err(&path))?;
    Ok(Some((name.to_string_lossy().into_owned(), meta)))
}

/// The files a recording copies whole at its start: what each was, and its hash.
pub(super) struct Copies {
    /// Name, size, SHA-256 of each.
    pub(super) copies: Vec<(String, u64, String)>,
    pub(super) config_sha: String,
    pub(super) config_inputs: Vec<InputInfo>,
    pub(super) scenario: Option<ScenarioInfo>,
}

/// Copy the config, the scenario and their input files into `dir` (each a new file,
/// remembered in `created`).
pub(super) fn copy_sources(
    dir: &Path,
    info: &RecordingHeader,
    created: &mut Created,
) -> Result<Copies, RecordError> {
    let mut copies = Vec::new();
    let mut copy = |name: &str, bytes: &[u8]| -> Result<String, RecordError> {
        let path = dir.join(name);
        let (size, sha) = lines::write_new(&path, bytes)?;
        created.files.push(path);
        copies.push((name.to_string(), size, sha.clone()));
        Ok(sha)
    };
    type CopyFn<'a> = dyn FnMut(&str, &[u8]) -> Result<String, RecordError> + 'a;
    let copy_inputs =
        |inputs: &[InputFile], copy: &mut CopyFn<'_>| -> Result<Vec<InputInfo>, RecordError> {
            inputs
                .iter()
                .map(|i| {
                    let file = files::input(&i.key, &i.source);
                    Ok(InputInfo {
                        key: i.key.clone(),
                        source: i.source.display().to_string(),
                        sha256: copy(&file, &i.bytes)?,
                        file,
                    })
                })
                .collect()
        };
    let config_sha = copy(files::CONFIG, info.config.text.as_bytes())?;
    let config_inputs = copy_inputs(&info.config.inputs, &mut copy)?;
    let scenario = match &info.scenario {
        Some(s) => {
            let sha256 = copy(files::SCENARIO, s.text.as_bytes())?;
            Some(ScenarioInfo {
                source: s.source.display().to_string(),
                file: files::SCENARIO.into(),
                sha256,
                inputs: copy_inputs(&s.inputs, &mut copy)?,
            })
        }
        None => None,
    };
    Ok(Copies {
        copies,
        config_sha,
        config_inputs,
        scenario,
    })
}
