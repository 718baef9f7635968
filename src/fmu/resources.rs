//! What an FMU carries in its `resources/` folder: the config text, the `--set` overrides
//! (the data files it names redirected to copies beside it), and those copies; and the
//! instantiation token that ties a model description to exactly these bytes.

use std::path::Path;

use sha2::{Digest, Sha256};

use crate::config::inputs::{INPUT_KEYS, read_inputs};
use crate::config::{Config, ConfigError};

/// The config file's name in `resources/`.
pub const CONFIG_FILE: &str = "config.toml";
/// The overrides' file name in `resources/` (a JSON array of `KEY=VALUE` strings).
pub const OVERRIDES_FILE: &str = "overrides.json";
/// Largest resource file the FMU reads, bytes (a hostile resources folder cannot make it
/// read without bound).
pub const MAX_RESOURCE_BYTES: u64 = 256 << 20;

/// The contents of an FMU's `resources/` folder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Resources {
    /// The config's TOML text.
    pub config: String,
    /// The overrides, applied in order (the user's, then the data-file redirections).
    pub overrides: Vec<String>,
    /// The data files: name in `resources/` and bytes.
    pub inputs: Vec<(String, Vec<u8>)>,
}

/// A resources folder the FMU cannot use.
#[derive(Debug, thiserror::Error)]
pub enum ResourceError {
    /// A file could not be read.
    #[error("{path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// A file is not what it should be.
    #[error("{path}: {problem}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong.
        problem: String,
    },
    /// The config does not validate.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// The file name a data file of `key` gets in `resources/`.
fn resource_name(key: &str) -> String {
    format!("input-{}.dat", key.replace('.', "-"))
}

impl Resources {
    /// The resources for a validated config: its text, its overrides, and copies of the
    /// data files it names (the overrides point the keys at the copies).
    pub fn from_config(cfg: &Config) -> Resources {
        let text = cfg.origin.text.to_string();
        let mut overrides: Vec<String> = cfg.origin.overrides.to_vec();
        let mut inputs = Vec::new();
        for f in read_inputs(&text, &cfg.source, &overrides) {
            let name = resource_name(&f.key);
            overrides.push(format!("{}={}", f.key, toml::Value::String(name.clone())));
            inputs.push((name, f.bytes));
        }
        Resources {
            config: text,
            overrides,
            inputs,
        }
    }

    /// Read the resources from `dir` (an FMU's unpacked `resources/`).
    pub fn read(dir: &Path) -> Result<Resources, ResourceError> {
        let read = |name: &str| -> Result<Vec<u8>, ResourceError> {
            let path = dir.join(name);
            let shown = path.display().to_string();
            let err = |source| ResourceError::Read {
                path: shown.clone(),
                source,
            };
            let len = std::fs::metadata(&path).map_err(err)?.len();
            if len > MAX_RESOURCE_BYTES {
                return Err(ResourceError::Invalid {
                    path: shown,
                    problem: format!("{len} bytes, more than the {MAX_RESOURCE_BYTES} read"),
                });
            }
            std::fs::read(&path).map_err(err)
        };
        let text = |name: &str| -> Result<String, ResourceError> {
            String::from_utf8(read(name)?).map_err(|_| ResourceError::Invalid {
                path: dir.join(name).display().to_string(),
                problem: "not UTF-8".into(),
            })
        };
        let config = text(CONFIG_FILE)?;
        let overrides: Vec<String> =
            serde_json::from_str(&text(OVERRIDES_FILE)?).map_err(|e| ResourceError::Invalid {
                path: dir.join(OVERRIDES_FILE).display().to_string(),
                problem: format!("expected a JSON array of KEY=VALUE strings: {e}"),
            })?;
        let mut inputs = Vec::new();
        for key in INPUT_KEYS {
            let name = resource_name(key);
            let redirected = format!("{key}={}", toml::Value::String(name.clone()));
            if overrides.contains(&redirected) {
                inputs.push((name.clone(), read(&name)?));
            }
        }
        Ok(Resources {
            config,
            overrides,
            inputs,
        })
    }

    /// Validate the config as the CLI does, its data files resolved in `dir`.
    pub fn load(&self, dir: &Path) -> Result<Config, ConfigError> {
        Config::parse_with_overrides(&self.config, &dir.join(CONFIG_FILE), &self.overrides)
    }

    /// The overrides file's text.
    pub fn overrides_json(&self) -> String {
        serde_json::to_string_pretty(&self.overrides).expect("strings serialise")
    }

    /// The instantiation token: the program version and a SHA-256 of every resource byte,
    /// so an FMU whose resources were edited refuses to instantiate.
    pub fn token(&self) -> String {
        let mut h = Sha256::new();
        let mut part = |b: &[u8]| {
            h.update((b.len() as u64).to_le_bytes());
            h.update(b);
        };
        part(self.config.as_bytes());
        for o in &self.overrides {
            part(o.as_bytes());
        }
        for (name, bytes) in &self.inputs {
            part(name.as_bytes());
            part(bytes);
        }
        let digest = h.finalize();
        let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
        format!("collector-hil-{}-{hex}", env!("CARGO_PKG_VERSION"))
    }
}
