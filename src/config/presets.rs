//! Finding a configuration by name: the current folder, `/etc/collector-hil/`,
//! then the presets embedded in the binary, so an installed `collector-hil`
//! works from any folder (`--config tacrv-1972`).
//!
//! An embedded preset is named by the path `<embedded>/NAME.toml`; a profile it
//! names (`run.profile = "demo-profile.csv"`) resolves, as for any config, next
//! to it — to `<embedded>/demo-profile.csv`, which is embedded as well.

use std::path::{Path, PathBuf};

/// The folder name that stands for "embedded in the binary".
pub const EMBEDDED: &str = "<embedded>";

/// The system-wide configuration folder.
pub const SYSTEM_DIR: &str = "/etc/collector-hil";

/// The shipped presets (`hil-config/NAME.toml`), by name.
pub const PRESETS: &[(&str, &str)] = &[
    (
        "tacrv-1972",
        include_str!("../../hil-config/tacrv-1972.toml"),
    ),
    (
        "closed-loop-demo",
        include_str!("../../hil-config/closed-loop-demo.toml"),
    ),
    (
        "collector-sag",
        include_str!("../../hil-config/collector-sag.toml"),
    ),
    (
        "aerotrain-preload",
        include_str!("../../hil-config/aerotrain-preload.toml"),
    ),
];

/// Files the presets refer to, by file name.
const FILES: &[(&str, &str)] = &[(
    "demo-profile.csv",
    include_str!("../../hil-config/demo-profile.csv"),
)];

/// The text of an embedded file (`<embedded>/NAME`), if `path` names one.
pub fn embedded_text(path: &Path) -> Option<&'static str> {
    if path.parent() != Some(Path::new(EMBEDDED)) {
        return None;
    }
    let name = path.file_name()?.to_str()?;
    PRESETS
        .iter()
        .find(|(n, _)| name.strip_suffix(".toml") == Some(*n))
        .map(|(_, t)| *t)
        .or_else(|| FILES.iter().find(|(n, _)| *n == name).map(|(_, t)| *t))
}

/// No configuration of that name: the paths tried and the embedded presets.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("no configuration `{name}`: tried {}; embedded presets: {}", tried.join(", "), presets.join(", "))]
pub struct NotFound {
    /// The name asked for.
    pub name: String,
    /// The paths looked at, in order.
    pub tried: Vec<String>,
    /// The presets built into the binary.
    pub presets: Vec<&'static str>,
}

/// Resolve `--config NAME`: an existing path as given; else, for a bare name,
/// `./NAME[.toml]`, `./hil-config/NAME.toml`, `/etc/collector-hil/NAME[.toml]`,
/// then the embedded preset. `hil-config/PRESET.toml` outside the repository
/// also finds the embedded preset. The error lists what was tried.
pub fn locate(name: &str) -> Result<PathBuf, NotFound> {
    let given = Path::new(name);
    if given.is_file() {
        return Ok(given.to_path_buf());
    }
    let stem = name.strip_suffix(".toml").unwrap_or(name);
    let bare = !name.contains('/');
    let mut tried = vec![given.to_path_buf()];
    if bare {
        for c in [
            PathBuf::from(format!("{stem}.toml")),
            PathBuf::from(format!("hil-config/{stem}.toml")),
            Path::new(SYSTEM_DIR).join(name),
            Path::new(SYSTEM_DIR).join(format!("{stem}.toml")),
        ] {
            if c.is_file() {
                return Ok(c);
            }
            tried.push(c);
        }
    }
    let preset = if bare {
        Some(stem)
    } else {
        stem.strip_prefix("hil-config/")
    };
    if let Some(p) = preset.filter(|p| PRESETS.iter().any(|(n, _)| n == p)) {
        return Ok(Path::new(EMBEDDED).join(format!("{p}.toml")));
    }
    let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
    let mut seen = std::collections::BTreeSet::new();
    let tried: Vec<String> = tried
        .iter()
        .map(|p| p.display().to_string())
        .filter(|p| seen.insert(p.clone()))
        .collect();
    Err(NotFound {
        name: name.to_string(),
        tried,
        presets: names,
    })
}

/// Read a config or profile file, or its embedded text.
pub fn read(path: &Path) -> std::io::Result<String> {
    match embedded_text(path) {
        Some(t) => Ok(t.to_string()),
        None => std::fs::read_to_string(path),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_is_embedded_and_valid() {
        for (name, _) in PRESETS {
            let path = locate(name).unwrap();
            let cfg = crate::config::Config::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(!cfg.description.is_empty(), "{name}");
        }
        // Every shipped preset is in the table.
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/hil-config");
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let n = e.file_name().into_string().unwrap();
            if let Some(stem) = n.strip_suffix(".toml") {
                assert!(PRESETS.iter().any(|(p, _)| *p == stem), "{n} not embedded");
            }
        }
    }

    #[test]
    fn embedded_profiles_resolve_next_to_the_preset() {
        let p = Path::new(EMBEDDED).join("closed-loop-demo.toml");
        let cfg = crate::config::Config::load(&p).unwrap();
        match &cfg.run.speed {
            crate::config::RunSpeed::Profile(f) => {
                assert!(embedded_text(f).is_some(), "{}", f.display())
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn unknown_names_list_what_was_tried() {
        let e = locate("no-such-preset").unwrap_err().to_string();
        assert!(
            e.contains("/etc/collector-hil") && e.contains("tacrv-1972"),
            "{e}"
        );
    }
}
