//! Verifying a recording folder against its manifest before anything reads it: every
//! file the manifest lists is there, a regular file, with the size and SHA-256 the
//! recorder wrote at close, and nothing else is in the folder. A recording that was
//! never closed (killed) has no hashes and is refused; `replay --no-verify` reads it
//! unverified, by explicit choice.
//!
//! The hashes catch a file changed, cut, replaced or deleted after the close. Someone
//! who also rewrites the manifest's hashes is caught by the replay itself: it recomputes
//! every frame and every per-tick output of `ticks.csv` from the recorded inputs.

use std::path::{Path, PathBuf};

use super::files;
use super::lines::{hash_file, kind};
use super::load::{LoadError, read_manifest};
use super::manifest::{FORMAT_1, Manifest, RUNNING};

/// Why a recording was refused, naming the file.
#[derive(Debug, thiserror::Error)]
#[error("{}: {problem}", file.display())]
pub struct VerifyError {
    /// The file (or the folder).
    pub file: PathBuf,
    /// What is wrong, and what to do.
    pub problem: String,
}

impl From<LoadError> for VerifyError {
    fn from(e: LoadError) -> VerifyError {
        VerifyError {
            problem: match e.row {
                Some(r) => format!("line {r}: {}", e.problem),
                None => e.problem,
            },
            file: e.file,
        }
    }
}

/// A name the manifest may list: a plain file name in the folder.
fn plain(name: &str) -> bool {
    !name.is_empty()
        && name != "."
        && name != ".."
        && !name.contains('/')
        && !name.contains('\0')
        && name != files::MANIFEST
}

/// Why `name`, found in the folder and not in the manifest, is there (a hint).
fn hint(name: &str) -> &'static str {
    if name == files::MF4_TMP || name.ends_with(".tmp") {
        "a temporary file left by a run killed while it closed (SIGKILL); remove it if the listed files verify"
    } else if name == files::RESERVE {
        "space the recorder keeps free while it runs, left by a run that did not close; remove it"
    } else {
        "not part of the recording (the manifest does not list it): something was added; remove it or recreate the recording"
    }
}

/// Check `dir` against its manifest; the manifest, or the first problem found.
pub fn verify(dir: &Path) -> Result<Manifest, VerifyError> {
    let manifest = read_manifest(dir)?;
    let at = |name: &str| dir.join(name);
    let refuse = |file: PathBuf, problem: String| Err(VerifyError { file, problem });
    if manifest.format == FORMAT_1 {
        return refuse(
            at(files::MANIFEST),
            format!(
                "format `{FORMAT_1}` has no file hashes to verify; `replay --no-verify` reads it unverified"
            ),
        );
    }
    if manifest.exit_reason == RUNNING {
        return refuse(
            at(files::MANIFEST),
            "the recording was never closed (the run was killed, or is still going): its files have no hashes; `replay --no-verify` reads what is on disk, unverified".into(),
        );
    }
    let mut listed: Vec<&str> = Vec::new();
    for f in &manifest.files {
        if !plain(&f.name) || listed.contains(&f.name.as_str()) {
            return refuse(
                at(files::MANIFEST),
                format!("lists `{}`, not a file name of a recording", f.name),
            );
        }
        listed.push(&f.name);
        let path = at(&f.name);
        let (Some(size), Some(sha)) = (f.size, f.sha256.as_deref()) else {
            return refuse(
                at(files::MANIFEST),
                format!("lists {} without its size and SHA-256", f.name),
            );
        };
        let meta = match std::fs::symlink_metadata(&path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return refuse(
                    path,
                    format!("missing: the manifest lists it ({size} bytes)"),
                );
            }
            Err(e) => return refuse(path, format!("cannot read: {e}")),
        };
        if !meta.is_file() {
            return refuse(
                path,
                format!("is {}, the recording wrote a regular file", kind(&meta)),
            );
        }
        if meta.len() != size {
            return refuse(
                path,
                format!(
                    "{} bytes, the manifest says {size}: the file was changed after the recording closed",
                    meta.len()
                ),
            );
        }
        let (_, got) = hash_file(&path).map_err(|e| VerifyError {
            file: path.clone(),
            problem: format!("cannot read: {e}"),
        })?;
        if got != sha {
            return refuse(
                path,
                format!(
                    "SHA-256 {got}, the manifest says {sha}: the file was changed after the recording closed"
                ),
            );
        }
    }
    // What the manifest names elsewhere must be among the verified files.
    let mut named: Vec<(&str, &str)> = vec![(
        manifest.config.file.as_str(),
        manifest.config.file_sha256.as_str(),
    )];
    named.extend(
        manifest
            .config
            .inputs
            .iter()
            .map(|i| (i.file.as_str(), i.sha256.as_str())),
    );
    if let Some(s) = &manifest.scenario {
        named.push((s.file.as_str(), s.sha256.as_str()));
        named.extend(
            s.inputs
                .iter()
                .map(|i| (i.file.as_str(), i.sha256.as_str())),
        );
    }
    for name in [files::TICKS, files::FRAMES, files::BUS_LOG] {
        if !listed.contains(&name) {
            return refuse(at(files::MANIFEST), format!("does not list {name}"));
        }
    }
    for (name, sha) in named {
        let entry = manifest.files.iter().find(|f| f.name == name);
        if entry.and_then(|e| e.sha256.as_deref()) != Some(sha) {
            return refuse(
                at(files::MANIFEST),
                format!("names {name} (SHA-256 {sha}), which is not among its verified files"),
            );
        }
    }
    let derived_ok = manifest.command.starts_with("test");
    let entries = std::fs::read_dir(dir).map_err(|e| VerifyError {
        file: dir.to_path_buf(),
        problem: format!("cannot read the folder: {e}"),
    })?;
    let mut extra: Vec<String> = Vec::new();
    for e in entries {
        let e = e.map_err(|e| VerifyError {
            file: dir.to_path_buf(),
            problem: format!("cannot read the folder: {e}"),
        })?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name == files::MANIFEST
            || listed.contains(&name.as_str())
            || (derived_ok && files::DERIVED.contains(&name.as_str()))
        {
            continue;
        }
        extra.push(name);
    }
    extra.sort();
    if let Some(name) = extra.first() {
        return refuse(at(name), hint(name).to_string());
    }
    Ok(manifest)
}

/// Verify the recording in `dir` ([`verify`]), then read it.
pub fn load_recording(dir: &Path) -> Result<super::Recording, VerifyError> {
    let manifest = verify(dir)?;
    let mut rec = super::load::load_with(dir, manifest, true).map_err(VerifyError::from)?;
    rec.verified = true;
    Ok(rec)
}
