//! File output that never leaves a half-written file: write an exclusive
//! temporary in the target folder, sync, rename over the target.
//!
//! The temporary is created by the `tempfile` crate with `O_CREAT | O_EXCL` and a
//! random name, so a symlink planted at a predictable name is never followed (a
//! hostile user cannot redirect the write), and two writers never share a temporary.
//! It is opened with mode `0666 & !umask`, so the result is readable as any new file
//! of the user's is.

use std::io::Write;
use std::os::unix::fs::PermissionsExt;
use std::path::Path;

/// The folder a file at `path` lands in (`.` for a bare name).
fn folder(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// Write a file through an exclusive temporary sibling and rename, so no half-written file is left.
pub fn write_atomically(
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let dir = folder(path);
    std::fs::create_dir_all(dir)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".tmp")
        // tempfile's default 0600 would survive the rename and lock the CI user or the
        // web server out of the reports; the kernel applies the umask to this mode.
        .permissions(std::fs::Permissions::from_mode(0o666))
        .tempfile_in(dir)?;
    let mut w = std::io::BufWriter::new(tmp);
    body(&mut w)?;
    w.flush()?;
    let tmp = w.into_inner().map_err(|e| e.into_error())?;
    tmp.as_file().sync_all()?;
    // On error the temporary is removed when `tmp` drops.
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// Check before a long run that `dir` can be created and written to, so a bad
/// output path fails at once (naming it), not after the work is done.
pub fn check_writable_dir(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    tempfile::tempfile_in(dir).map(drop)
}

/// As [`check_writable_dir`] for the folder a file at `path` will be written to.
pub fn check_writable_file(path: &Path) -> std::io::Result<()> {
    if path.is_dir() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "is a folder, expected a file name",
        ));
    }
    check_writable_dir(folder(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 8 defect 11: a symlink at the old predictable temporary name is left alone.
    #[test]
    fn planted_symlinks_are_not_followed() {
        let dir = tempfile::tempdir().unwrap();
        let victim = dir.path().join("victim");
        std::fs::write(&victim, "keep").unwrap();
        let target = dir.path().join("out.csv");
        // Every name the old code could have used, and a few more.
        for pid in [std::process::id(), 1, 2] {
            let _ =
                std::os::unix::fs::symlink(&victim, dir.path().join(format!(".out.csv.tmp{pid}")));
        }
        write_atomically(&target, |w| w.write_all(b"new")).unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        // No temporary left behind.
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(left.is_empty(), "{left:?}");
    }

    #[test]
    fn a_failed_body_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("x.csv");
        let r = write_atomically(&target, |_| Err(std::io::Error::other("boom")));
        assert!(r.is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn unwritable_folders_are_found_before_running() {
        assert!(check_writable_dir(Path::new("/proc/nope")).is_err());
        assert!(check_writable_file(Path::new("/proc/nope/x.csv")).is_err());
        let dir = tempfile::tempdir().unwrap();
        assert!(check_writable_dir(&dir.path().join("a/b")).is_ok());
    }
}
