//! `Config`: the validated configuration, from a file or preset name, TOML text, or a
//! Python dict (turned into TOML, then read exactly as the file would be).

use std::path::{Path, PathBuf};

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use collector_hil::config::{Config as Cfg, presets};

use crate::error;

/// A validated configuration (the same checks and messages as the command line).
#[pyclass(frozen, module = "collector_hil._native")]
pub struct Config {
    pub(crate) inner: Cfg,
}

/// What `Config.parse` takes again when unpickling: text, name, overrides.
type ParseArgs = (String, String, Vec<String>);

/// A Python value as TOML: dicts, lists, str, bool, int, float (NaN and infinities kept,
/// for the validation to refuse by key). `at` names the key in errors.
fn to_toml(v: &Bound<'_, PyAny>, at: &str) -> PyResult<toml::Value> {
    let bad = |what: &str| error(format!("<dict>: key `{at}`: {what}"));
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k.extract().map_err(|_| {
                bad(&format!(
                    "keys must be strings, not {}",
                    k.repr().map_or("?".into(), |r| r.to_string())
                ))
            })?;
            let path = if at.is_empty() {
                k.clone()
            } else {
                format!("{at}.{k}")
            };
            t.insert(k, to_toml(&x, &path)?);
        }
        Ok(toml::Value::Table(t))
    } else if v.is_instance_of::<PyBool>() {
        Ok(toml::Value::Boolean(v.extract()?))
    } else if v.is_instance_of::<PyInt>() {
        let i: i64 = v
            .extract()
            .map_err(|_| bad("integer does not fit in 64 bits"))?;
        Ok(toml::Value::Integer(i))
    } else if v.is_instance_of::<PyFloat>() {
        Ok(toml::Value::Float(v.extract()?))
    } else if v.is_instance_of::<PyString>() {
        Ok(toml::Value::String(v.extract()?))
    } else if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items = v
            .try_iter()?
            .enumerate()
            .map(|(i, x)| to_toml(&x?, &format!("{at}[{i}]")))
            .collect::<PyResult<Vec<_>>>()?;
        Ok(toml::Value::Array(items))
    } else {
        let t = v.get_type().name().map_or("?".into(), |n| n.to_string());
        Err(bad(&format!(
            "{t} is not a TOML value (use dict, list, str, bool, int or float)"
        )))
    }
}

#[pymethods]
impl Config {
    /// Read a file, or a name looked up as the command line does (./, ./hil-config/,
    /// /etc/collector-hil/, the presets built in), with `key=value` overrides (`--set`).
    #[staticmethod]
    #[pyo3(signature = (path = "tacrv-1972".to_string(), overrides = Vec::new()))]
    fn load(path: String, overrides: Vec<String>) -> PyResult<Config> {
        let found = presets::locate(&path).map_err(error)?;
        let inner = Cfg::load_with_overrides(&found, &overrides).map_err(error)?;
        Ok(Config { inner })
    }

    /// Parse TOML text; `name` stands for the file in errors and anchors relative paths.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<text>".to_string(), overrides = Vec::new()))]
    fn parse(text: &str, name: String, overrides: Vec<String>) -> PyResult<Config> {
        let inner = Cfg::parse_with_overrides(text, Path::new(&name), &overrides).map_err(error)?;
        Ok(Config { inner })
    }

    /// From a dict shaped like the TOML file (`{"collector": {"damping_ratio": 0.1}}`).
    #[staticmethod]
    #[pyo3(signature = (d, name = "<dict>".to_string(), overrides = Vec::new()))]
    fn from_dict(d: &Bound<'_, PyDict>, name: String, overrides: Vec<String>) -> PyResult<Config> {
        let toml::Value::Table(t) = to_toml(d.as_any(), "")? else {
            unreachable!("a dict is a table")
        };
        let text = toml::to_string(&t).map_err(|e| error(format!("{name}: {e}")))?;
        Config::parse(&text, name, overrides)
    }

    /// This config with more `key=value` overrides, validated again.
    fn with_overrides(&self, overrides: Vec<String>) -> PyResult<Config> {
        let mut all = self.inner.origin.overrides.to_vec();
        all.extend(overrides);
        let inner = Cfg::parse_with_overrides(&self.inner.origin.text, &self.inner.source, &all)
            .map_err(error)?;
        Ok(Config { inner })
    }

    /// The file (or name) it came from.
    #[getter]
    fn source(&self) -> PathBuf {
        self.inner.source.clone()
    }

    /// The file's description.
    #[getter]
    fn description(&self) -> String {
        self.inner.description.clone()
    }

    /// The text it was read from.
    #[getter]
    fn text(&self) -> String {
        self.inner.origin.text.to_string()
    }

    /// The overrides applied.
    #[getter]
    fn overrides(&self) -> Vec<String> {
        self.inner.origin.overrides.to_vec()
    }

    /// The resolved config (SI values) as JSON.
    fn resolved_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.inner).map_err(error)
    }

    /// Pickle as the text, name and overrides (a cluster's workers validate it again).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, ParseArgs)> {
        let c = &slf.get().inner;
        Ok((
            slf.get_type().getattr("parse")?,
            (
                c.origin.text.to_string(),
                c.source.display().to_string(),
                c.origin.overrides.to_vec(),
            ),
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "Config({:?}, overrides={:?})",
            self.inner.source.display().to_string(),
            self.inner.origin.overrides
        )
    }
}
