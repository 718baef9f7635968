//! The part a shard writes, and the checks `merge` makes before it joins parts.
//!
//! A part file is two lines: an envelope `{"format", "bytes", "sha256"}` and the body,
//! one JSON object whose SHA-256 and length the envelope holds, so a truncated or edited
//! body is found. The body says what ran (command, its arguments, the program, the
//! config's hashes and text), which shard it is and which units it holds, and the data.
//! Numbers are JSON with every f64 written shortest-round-trip and read back exactly
//! (serde_json's `float_roundtrip`), so merged output is the unsharded run's bit for bit.

use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::shard::Shard;
use crate::report::output::write_atomically;

/// The format tag of a part; other formats are refused. 2: the contact-loss figures per
/// brush and for either brush (1 had one figure whose meaning differed by command).
pub const FORMAT: &str = "collector-hil-part/2";

/// The largest part file read (bytes): a 10 000-speed study part is far below it.
pub const MAX_PART_BYTES: u64 = 256 << 20;

/// The program that wrote a part.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProgramId {
    /// Crate name.
    pub name: String,
    /// Crate version.
    pub version: String,
    /// Git revision of the build, when known.
    pub git_revision: Option<String>,
}

/// What identifies the configuration a part ran with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConfigId {
    /// The file it was loaded from, as named (titles show it).
    pub source: String,
    /// `--set` overrides, in order.
    pub overrides: Vec<String>,
    /// SHA-256 of the file's text, hex.
    pub text_sha256: String,
    /// SHA-256 of every resolved value (as compact JSON), hex.
    pub resolved_sha256: String,
    /// Data files the config names: key and SHA-256 of the bytes.
    pub inputs: Vec<(String, String)>,
}

/// The body of a part.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PartBody {
    /// The command (`sweep`, `study`, `compare-rails`, `monte-carlo`).
    pub command: String,
    /// The command's arguments after defaults, without `--shard` and `--output`.
    pub arguments: String,
    /// The program.
    pub program: ProgramId,
    /// The configuration.
    pub config: ConfigId,
    /// The config's text, so `merge` rebuilds the plots from the same values.
    pub config_text: String,
    /// Which shard.
    pub shard: Shard,
    /// Units of work in the whole study (speeds, or a study's sweeps).
    pub units: usize,
    /// The units this part holds.
    pub range: Range<usize>,
    /// What the command's output needs beyond the data (titles, names), the same in every part.
    pub plan: serde_json::Value,
    /// The results of this part's units.
    pub data: serde_json::Value,
}

/// A part read and verified.
#[derive(Clone, Debug)]
pub struct Part {
    /// The file.
    pub path: PathBuf,
    /// Its body.
    pub body: PartBody,
}

/// A part that cannot be used, or parts that do not make one study.
#[derive(Debug, thiserror::Error)]
pub enum PartError {
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not a usable part.
    #[error("{}: {problem}", path.display())]
    Bad {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// Parts that do not belong to one study, or an incomplete set.
    #[error("{0}")]
    Set(String),
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The part file's name for `shard`.
pub fn file_name(shard: Shard) -> String {
    format!("shard-{}-of-{}.part.json", shard.index, shard.count)
}

/// Whether `name` looks like a part file.
pub fn is_part_name(name: &str) -> bool {
    name.starts_with("shard-") && name.ends_with(".part.json")
}

/// Write `body` to `dir`/[`file_name`] atomically (no half-written part is ever seen).
pub fn write_part(dir: &Path, body: &PartBody) -> Result<PathBuf, PartError> {
    let path = dir.join(file_name(body.shard));
    let text = serde_json::to_vec(body).map_err(|e| PartError::Bad {
        path: path.clone(),
        problem: format!("cannot serialise: {e}"),
    })?;
    let envelope = serde_json::json!({
        "format": FORMAT,
        "bytes": text.len(),
        "sha256": sha256_hex(&text),
    });
    write_atomically(&path, |w| {
        writeln!(w, "{envelope}")?;
        w.write_all(&text)?;
        writeln!(w)
    })
    .map_err(|source| PartError::Io {
        path: path.clone(),
        source,
    })?;
    Ok(path)
}

/// Read and verify one part file: size, format, length and hash of the body.
pub fn read_part(path: &Path) -> Result<Part, PartError> {
    let bad = |problem: String| PartError::Bad {
        path: path.to_path_buf(),
        problem,
    };
    let io = |source| PartError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::symlink_metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(bad(
            "not a regular file (a part is one; symlinks and devices are refused)".into(),
        ));
    }
    if meta.len() > MAX_PART_BYTES {
        return Err(bad(format!(
            "{} bytes: larger than any part ({MAX_PART_BYTES} bytes at most)",
            meta.len()
        )));
    }
    let bytes = std::fs::read(path).map_err(io)?;
    let Some(nl) = bytes.iter().position(|&b| b == b'\n') else {
        return Err(bad("no envelope line: not a part, or truncated".into()));
    };
    #[derive(Deserialize)]
    struct Envelope {
        format: String,
        bytes: usize,
        sha256: String,
    }
    let env: Envelope =
        serde_json::from_slice(&bytes[..nl]).map_err(|e| bad(format!("envelope (line 1): {e}")))?;
    if env.format != FORMAT {
        return Err(bad(format!(
            "format `{}`, this program reads `{FORMAT}`",
            env.format
        )));
    }
    let rest = &bytes[nl + 1..];
    let body = rest.strip_suffix(b"\n").unwrap_or(rest);
    if body.len() != env.bytes {
        return Err(bad(format!(
            "body is {} bytes, the envelope says {}: truncated or edited",
            body.len(),
            env.bytes
        )));
    }
    let sha = sha256_hex(body);
    if sha != env.sha256 {
        return Err(bad(format!(
            "body's SHA-256 is {sha}, the envelope says {}: edited or corrupted",
            env.sha256
        )));
    }
    let body: PartBody = serde_json::from_slice(body).map_err(|e| bad(format!("body: {e}")))?;
    if body.range.start > body.range.end || body.range.end > body.units {
        return Err(bad(format!(
            "units {:?} outside 0..{}",
            body.range, body.units
        )));
    }
    Ok(Part {
        path: path.to_path_buf(),
        body,
    })
}

/// The part files named: files as given, folders' `shard-*.part.json` (sorted by name).
pub fn find_parts(paths: &[PathBuf]) -> Result<Vec<PathBuf>, PartError> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|source| PartError::Io {
                    path: p.clone(),
                    source,
                })?
                .flatten()
                .filter(|e| e.file_name().to_str().is_some_and(is_part_name))
                .map(|e| e.path())
                .collect();
            if found.is_empty() {
                return Err(PartError::Bad {
                    path: p.clone(),
                    problem: "holds no part files (shard-K-of-N.part.json)".into(),
                });
            }
            found.sort();
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// The first line where two texts differ, as `a` vs `b`.
fn first_difference(a: &str, b: &str) -> String {
    let (mut la, mut lb) = (a.lines(), b.lines());
    loop {
        match (la.next(), lb.next()) {
            (Some(x), Some(y)) if x == y => continue,
            (x, y) => {
                return format!(
                    "`{}` vs `{}`",
                    x.unwrap_or("(end)").trim(),
                    y.unwrap_or("(end)").trim()
                );
            }
        }
    }
}

/// Check that `parts` are every shard of one study, run by this program, each once;
/// return them in shard order.
pub fn check_set(mut parts: Vec<Part>, this: &ProgramId) -> Result<Vec<Part>, PartError> {
    let Some(first) = parts.first().cloned() else {
        return Err(PartError::Set("no parts given".into()));
    };
    let f = &first.body;
    let name = |p: &Part| p.path.display().to_string();
    for p in &parts[1..] {
        let b = &p.body;
        let differs = |what: &str, detail: String| {
            Err(PartError::Set(format!(
                "{}: {what} differs from {}'s: {detail}; parts of one study share it",
                name(p),
                name(&first)
            )))
        };
        if b.command != f.command {
            return differs("command", format!("`{}` vs `{}`", b.command, f.command));
        }
        if b.program != f.program {
            return differs("program", format!("{:?} vs {:?}", b.program, f.program));
        }
        let (c, d) = (&b.config, &f.config);
        if c.text_sha256 != d.text_sha256 {
            return differs(
                "config file text",
                format!(
                    "SHA-256 {} vs {} ({} vs {})",
                    c.text_sha256, d.text_sha256, c.source, d.source
                ),
            );
        }
        if c.overrides != d.overrides {
            return differs(
                "config --set",
                format!("{:?} vs {:?}", c.overrides, d.overrides),
            );
        }
        if c.inputs != d.inputs {
            return differs(
                "config's data files",
                format!("{:?} vs {:?}", c.inputs, d.inputs),
            );
        }
        if c.resolved_sha256 != d.resolved_sha256 || c.source != d.source {
            return differs(
                "resolved config",
                format!("SHA-256 {} vs {}", c.resolved_sha256, d.resolved_sha256),
            );
        }
        if b.arguments != f.arguments {
            return differs("arguments", first_difference(&b.arguments, &f.arguments));
        }
        if b.shard.count != f.shard.count || b.units != f.units {
            return differs(
                "shard count",
                format!(
                    "{} of {} units vs {} of {} units",
                    b.shard, b.units, f.shard, f.units
                ),
            );
        }
        if b.plan != f.plan {
            return differs("plan", "titles or names differ".into());
        }
    }
    if f.program != *this {
        return Err(PartError::Set(format!(
            "{}: written by {:?}, this is {:?}: merge with the program that ran the shards \
             (its plots and CSV are the ones the unsharded run writes)",
            name(&first),
            f.program,
            this
        )));
    }
    parts.sort_by_key(|p| p.body.shard.index);
    for w in parts.windows(2) {
        if w[0].body.shard.index == w[1].body.shard.index {
            return Err(PartError::Set(format!(
                "shard {} twice: {} and {}; give each shard once",
                w[0].body.shard,
                name(&w[0]),
                name(&w[1])
            )));
        }
    }
    let count = f.shard.count;
    let have: Vec<usize> = parts.iter().map(|p| p.body.shard.index).collect();
    let missing: Vec<String> = (1..=count)
        .filter(|k| !have.contains(k))
        .map(|k| k.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(PartError::Set(format!(
            "missing shard{} {} of {count} (have {} part{}: {})",
            if missing.len() > 1 { "s" } else { "" },
            missing.join(", "),
            have.len(),
            if have.len() > 1 { "s" } else { "" },
            parts.iter().map(name).collect::<Vec<_>>().join(", ")
        )));
    }
    Ok(parts)
}

/// Check that each part holds the units its shard owns (`expected`: the shard's range).
pub fn check_ranges(
    parts: &[Part],
    expected: impl Fn(Shard) -> Range<usize>,
) -> Result<(), PartError> {
    for p in parts {
        let want = expected(p.body.shard);
        if p.body.range != want {
            return Err(PartError::Bad {
                path: p.path.clone(),
                problem: format!(
                    "shard {} holds units {:?}, the shard owns {want:?}",
                    p.body.shard, p.body.range
                ),
            });
        }
    }
    Ok(())
}
