//! Configuration errors: every one names the file (or `--set`), the key and the value.

use std::fmt;
use std::path::PathBuf;

/// A configuration problem, naming the file, the key and the value.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// The file (or `<overrides>`).
    pub file: PathBuf,
    /// Dotted key path, empty for whole-file problems.
    pub key: String,
    /// The offending value as written, empty if none.
    pub value: String,
    /// What is wrong.
    pub problem: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.file.display())?;
        if !self.key.is_empty() {
            write!(f, "`{}`", self.key)?;
            if !self.value.is_empty() {
                write!(f, " = {}", self.value)?;
            }
            write!(f, ": ")?;
        }
        write!(f, "{}", self.problem)
    }
}

impl std::error::Error for ConfigError {}
