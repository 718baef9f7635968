//! The data files a config names (speed, heave and irregularity profiles), resolved the
//! way validation resolves them, so a recording can keep copies of them.

use std::path::{Path, PathBuf};

use super::overrides::apply_override;

/// Keys whose value is a data file, relative to the config file's folder.
pub const INPUT_KEYS: [&str; 3] = [
    "run.profile",
    "rail_model.heave_profile",
    "rail_model.irregularity.measured",
];

/// The data files the config `text` (from `path`, with `overrides` applied) names:
/// `(key, resolved path)`, for the keys of [`INPUT_KEYS`] that are set. Text that does
/// not parse names none (validation reports it).
pub fn input_files(text: &str, path: &Path, overrides: &[String]) -> Vec<(String, PathBuf)> {
    let Ok(mut table) = text.parse::<toml::Table>() else {
        return Vec::new();
    };
    for o in overrides {
        let _ = apply_override(&mut table, o);
    }
    let base = path.parent().unwrap_or(Path::new("."));
    INPUT_KEYS
        .iter()
        .filter_map(|key| {
            let mut v: Option<&toml::Value> = None;
            let mut cur = &table;
            for (i, part) in key.split('.').enumerate() {
                let x = cur.get(part)?;
                if i + 1 == key.split('.').count() {
                    v = Some(x);
                } else {
                    cur = x.as_table()?;
                }
            }
            let name = v?.as_str()?;
            Some((key.to_string(), base.join(name)))
        })
        .collect()
}

/// The data files of [`input_files`] with their bytes, for a recording to copy. A file
/// that cannot be read is left out: the config validated, so it does not use it (a
/// profile under `hil.speed_source = "bus"`).
pub fn read_inputs(
    text: &str,
    path: &Path,
    overrides: &[String],
) -> Vec<crate::hil::recording::InputFile> {
    input_files(text, path, overrides)
        .into_iter()
        .filter_map(|(key, p)| read_input(&key, &p).ok())
        .collect()
}

/// One data file for a recording (`key` names it), embedded or on disk.
pub fn read_input(key: &str, path: &Path) -> std::io::Result<crate::hil::recording::InputFile> {
    let bytes = match super::presets::embedded_text(path) {
        Some(t) => t.as_bytes().to_vec(),
        None => std::fs::read(path)?,
    };
    Ok(crate::hil::recording::InputFile {
        key: key.to_string(),
        source: source_path(path),
        bytes,
    })
}

/// The path a recording keeps for `path`: absolute, except a file embedded in the binary
/// (`<embedded>/NAME`), which is the same everywhere.
pub fn source_path(path: &Path) -> PathBuf {
    if super::presets::embedded_text(path).is_some() {
        path.to_path_buf()
    } else {
        std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_are_found_after_the_overrides_and_anchored_at_the_config() {
        let text = "[run]\nprofile = \"p.csv\"\n[rail_model]\nheave_profile = \"h.csv\"\n";
        let got = input_files(text, Path::new("/c/x.toml"), &[]);
        assert_eq!(
            got,
            vec![
                ("run.profile".to_string(), PathBuf::from("/c/p.csv")),
                (
                    "rail_model.heave_profile".to_string(),
                    PathBuf::from("/c/h.csv")
                )
            ]
        );
        // `run.speed` replaces the profile.
        let got = input_files(
            text,
            Path::new("/c/x.toml"),
            &["run.speed=\"1 m/s\"".into()],
        );
        assert_eq!(got.len(), 1);
    }
}
