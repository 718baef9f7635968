//! The validation context: errors that carry the file, the key and the value, and
//! quantity readers that name them. Shared by `validate` and `rail`.

use std::fmt;
use std::path::Path;

use super::error::ConfigError;
use crate::units::{Kind, parse_quantity};

/// Builds errors that carry the file name.
pub(super) struct Ctx<'a> {
    pub(super) file: &'a Path,
}

impl Ctx<'_> {
    pub(super) fn err(
        &self,
        key: &str,
        value: impl fmt::Display,
        problem: impl Into<String>,
    ) -> ConfigError {
        ConfigError {
            file: self.file.to_path_buf(),
            key: key.to_string(),
            value: value.to_string(),
            problem: problem.into(),
        }
    }

    pub(super) fn quantity(
        &self,
        key: &str,
        value: &toml::Value,
        kind: Kind,
    ) -> Result<f64, ConfigError> {
        match value {
            toml::Value::String(s) => {
                parse_quantity(s, kind).map_err(|e| self.err(key, value, e.to_string()))
            }
            toml::Value::Integer(_) | toml::Value::Float(_) => Err(self.err(
                key,
                value,
                format!(
                    "missing unit: write {} as a string with its unit, e.g. \"{} …\"",
                    kind.describe(),
                    value
                ),
            )),
            _ => Err(self.err(
                key,
                value,
                format!("expected {} as a string like \"1 m\"", kind.describe()),
            )),
        }
    }

    pub(super) fn opt_quantity(
        &self,
        key: &str,
        value: &Option<toml::Value>,
        kind: Kind,
    ) -> Result<Option<f64>, ConfigError> {
        value
            .as_ref()
            .map(|v| self.quantity(key, v, kind))
            .transpose()
    }

    pub(super) fn required(
        &self,
        key: &str,
        value: &Option<toml::Value>,
        kind: Kind,
    ) -> Result<f64, ConfigError> {
        self.opt_quantity(key, value, kind)?
            .ok_or_else(|| self.err(key, "", format!("missing: give {}", kind.describe())))
    }

    pub(super) fn positive(
        &self,
        key: &str,
        raw: &Option<toml::Value>,
        v: f64,
    ) -> Result<f64, ConfigError> {
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, show(raw), "must be greater than zero"))
        }
    }

    pub(super) fn non_negative(
        &self,
        key: &str,
        raw: &Option<toml::Value>,
        v: f64,
    ) -> Result<f64, ConfigError> {
        if v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, show(raw), "must not be negative"))
        }
    }

    pub(super) fn ratio(&self, key: &str, v: f64, max: f64) -> Result<f64, ConfigError> {
        if v.is_finite() && (0.0..=max).contains(&v) {
            Ok(v)
        } else {
            Err(self.err(
                key,
                v,
                format!("damping ratio out of range: must be within 0..={max}"),
            ))
        }
    }
}

pub(super) fn show(raw: &Option<toml::Value>) -> String {
    raw.as_ref().map(|v| v.to_string()).unwrap_or_default()
}
