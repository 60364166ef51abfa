//! Python values as TOML, for configs given as dicts and for `set` and `generate` flags.

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// A Python value as TOML (bool, int, float, str, list or tuple, dict).
pub fn toml_value(v: &Bound<'_, PyAny>) -> Result<toml::Value, String> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(
            v.extract::<bool>().map_err(|e| e.to_string())?,
        ));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(
            v.extract::<i64>().map_err(|e| e.to_string())?,
        ));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(
            v.extract::<f64>().map_err(|e| e.to_string())?,
        ));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(
            v.extract::<String>().map_err(|e| e.to_string())?,
        ));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for item in v.try_iter().map_err(|e| e.to_string())? {
            items.push(toml_value(&item.map_err(|e| e.to_string())?)?);
        }
        return Ok(toml::Value::Array(items));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, v) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| "dictionary keys must be strings".to_string())?;
            table.insert(k, toml_value(&v)?);
        }
        return Ok(toml::Value::Table(table));
    }
    Err(format!(
        "cannot be written as TOML: {}",
        v.get_type().name().map_err(|e| e.to_string())?
    ))
}
