//! The recorder's files: created without following a link and without blocking on a
//! FIFO, written only in whole lines, hashed as they are written (so closing a long
//! recording does not read it back), and cut back to the last whole row when a write
//! fails.

use std::fs::{File, OpenOptions};
use std::io::{Seek, SeekFrom, Write};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;

use sha2::{Digest, Sha256};

use super::RecordError;

/// What kind of thing `meta` is, for a refusal that names it.
pub fn kind(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_symlink() {
        "a symbolic link"
    } else if t.is_dir() {
        "a folder"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_block_device() || t.is_char_device() {
        "a device"
    } else {
        "a file"
    }
}

/// Create `path` as a new regular file: `O_EXCL` (nothing already there, a link or FIFO
/// included, is opened), `O_NOFOLLOW`, `O_NONBLOCK` (an open never waits for a reader).
pub fn create_new(path: &Path) -> Result<File, RecordError> {
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK | libc::O_CLOEXEC)
        .open(path)
        .map_err(|e| {
            let cause = match std::fs::symlink_metadata(path) {
                Ok(m) if e.kind() == std::io::ErrorKind::AlreadyExists => std::io::Error::new(
                    e.kind(),
                    format!(
                        "exists already ({}); a recording never writes through or over it",
                        kind(&m)
                    ),
                ),
                _ => e,
            };
            RecordError {
                path: path.to_path_buf(),
                cause,
            }
        })
}

/// Write `bytes` as the new file `path` ([`create_new`]); its size and SHA-256.
pub fn write_new(path: &Path, bytes: &[u8]) -> Result<(u64, String), RecordError> {
    let mut f = create_new(path)?;
    f.write_all(bytes).map_err(|cause| RecordError {
        path: path.to_path_buf(),
        cause,
    })?;
    Ok((bytes.len() as u64, super::manifest::sha256_hex(bytes)))
}

/// Size and SHA-256 of the regular file `path`, read in blocks (never through a link).
pub fn hash_file(path: &Path) -> std::io::Result<(u64, String)> {
    let mut f = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK | libc::O_CLOEXEC)
        .open(path)?;
    let meta = f.metadata()?;
    if !meta.is_file() {
        return Err(std::io::Error::other(format!(
            "is {}, not a file",
            kind(&meta)
        )));
    }
    let mut h = Sha256::new();
    let mut n = 0u64;
    let mut block = vec![0u8; 1 << 16];
    loop {
        let k = std::io::Read::read(&mut f, &mut block)?;
        if k == 0 {
            break;
        }
        h.update(&block[..k]);
        n += k as u64;
    }
    Ok((n, super::table::hex(&h.finalize()).to_ascii_lowercase()))
}

/// Rows buffered in memory and written to their file at line boundaries only.
pub(super) struct Lines {
    /// Name in the folder.
    pub name: &'static str,
    file: File,
    /// Whole lines not written yet.
    pub buf: Vec<u8>,
    /// Rows in `buf`.
    pub pending_rows: u64,
    /// Rows in the file.
    pub rows: u64,
    /// Bytes in the file (every one of them in whole lines).
    len: u64,
    hash: Sha256,
}

impl Lines {
    /// Create the file `name` in `dir` ([`create_new`]).
    pub fn create(dir: &Path, name: &'static str) -> Result<Lines, RecordError> {
        let path = dir.join(name);
        Ok(Lines {
            name,
            file: create_new(&path)?,
            buf: Vec::with_capacity(super::FLUSH_BYTES),
            pending_rows: 0,
            rows: 0,
            len: 0,
            hash: Sha256::new(),
        })
    }

    /// Write the buffer. On an error the file is cut back to the rows written before
    /// (whole lines), and the buffer is dropped.
    pub fn flush(&mut self) -> std::io::Result<()> {
        if self.buf.is_empty() {
            return Ok(());
        }
        let r = self.file.write_all(&self.buf);
        match r {
            Ok(()) => {
                self.hash.update(&self.buf);
                self.len += self.buf.len() as u64;
                self.rows += self.pending_rows;
            }
            Err(_) => {
                // A partial write leaves a torn line: cut it off (this needs no space).
                let _ = self.file.set_len(self.len);
                let _ = self.file.seek(SeekFrom::Start(self.len));
            }
        }
        self.buf.clear();
        self.pending_rows = 0;
        r
    }

    /// Drop what is buffered (after a failure nothing more is written).
    pub fn discard(&mut self) {
        self.buf.clear();
        self.pending_rows = 0;
    }

    /// Flush to the device.
    pub fn sync(&self) -> std::io::Result<()> {
        self.file.sync_all()
    }

    /// Size and SHA-256 of what is in the file.
    pub fn digest(&self) -> (u64, String) {
        let h = self.hash.clone().finalize();
        (self.len, super::table::hex(&h).to_ascii_lowercase())
    }
}

/// A CSV file of serde rows, written through [`Lines`].
pub(super) struct CsvLines {
    /// The file.
    pub lines: Lines,
}

impl CsvLines {
    /// Create it with its header line.
    pub fn create(dir: &Path, name: &'static str, header: &str) -> Result<CsvLines, RecordError> {
        let mut lines = Lines::create(dir, name)?;
        lines.buf.extend_from_slice(header.as_bytes());
        lines.buf.push(b'\n');
        Ok(CsvLines { lines })
    }

    /// Buffer one row.
    pub fn row(&mut self, row: &impl serde::Serialize) -> std::io::Result<()> {
        // A writer per row over the line buffer, flushed at once: `buf` only ever
        // holds complete lines.
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .buffer_capacity(512)
            .from_writer(&mut self.lines.buf);
        w.serialize(row).map_err(std::io::Error::other)?;
        w.flush()?;
        self.lines.pending_rows += 1;
        Ok(())
    }
}
