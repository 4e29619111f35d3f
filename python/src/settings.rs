//! Keyword settings. Every settings struct is built from the library's `Default` and then the
//! keywords a caller gave are set by name, so fields the library adds later keep their
//! defaults. A value comes from Python (a keyword argument) or from JSON (the settings stored
//! in a map file); unknown keywords are a `TypeError` listing the accepted ones, values of the
//! wrong type or outside an enum's choices a `ValueError` naming the keyword.

use clap::ValueEnum;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// One setting's value, from Python or from a map file's JSON.
pub enum Value<'a, 'py> {
    /// A keyword argument.
    Py(&'a Bound<'py, PyAny>),
    /// A field of stored JSON settings.
    Json(&'a serde_json::Value),
}

impl Value<'_, '_> {
    /// A float.
    pub fn f64(&self, name: &str) -> PyResult<f64> {
        match self {
            Value::Py(v) => v
                .extract::<f64>()
                .map_err(|_| bad_type(name, "a number", v)),
            Value::Json(v) => v.as_f64().ok_or_else(|| {
                PyValueError::new_err(format!("{name}: expected a number, got {v}"))
            }),
        }
    }

    /// A non-negative integer.
    pub fn usize(&self, name: &str) -> PyResult<usize> {
        match self {
            Value::Py(v) => v
                .extract::<usize>()
                .map_err(|_| bad_type(name, "a non-negative integer", v)),
            Value::Json(v) => v
                .as_u64()
                .and_then(|u| usize::try_from(u).ok())
                .ok_or_else(|| {
                    PyValueError::new_err(format!("{name}: expected an integer, got {v}"))
                }),
        }
    }

    /// A non-negative integer or `None` (`null` in JSON).
    pub fn optional_usize(&self, name: &str) -> PyResult<Option<usize>> {
        match self {
            Value::Py(v) if v.is_none() => Ok(None),
            Value::Json(serde_json::Value::Null) => Ok(None),
            _ => self.usize(name).map(Some),
        }
    }

    /// A boolean.
    pub fn bool(&self, name: &str) -> PyResult<bool> {
        match self {
            Value::Py(v) => v.extract::<bool>().map_err(|_| bad_type(name, "a bool", v)),
            Value::Json(v) => v
                .as_bool()
                .ok_or_else(|| PyValueError::new_err(format!("{name}: expected a bool, got {v}"))),
        }
    }

    /// A string.
    pub fn text(&self, name: &str) -> PyResult<String> {
        match self {
            Value::Py(v) => v
                .extract::<String>()
                .map_err(|_| bad_type(name, "a string", v)),
            Value::Json(v) => v.as_str().map(str::to_string).ok_or_else(|| {
                PyValueError::new_err(format!("{name}: expected a string, got {v}"))
            }),
        }
    }

    /// One of an enum's choices, by its command-line name (case ignored).
    pub fn choice<E: ValueEnum>(&self, name: &str) -> PyResult<E> {
        let text = self.text(name)?;
        E::from_str(&text, true).map_err(|_| {
            PyValueError::new_err(format!(
                "{name}: {text:?} is not one of {}",
                choices::<E>().join(", ")
            ))
        })
    }
}

/// The command-line names of an enum's choices.
pub fn choices<E: ValueEnum>() -> Vec<String> {
    E::value_variants()
        .iter()
        .filter_map(|v| v.to_possible_value())
        .map(|v| v.get_name().to_string())
        .collect()
}

/// The command-line name of one enum value.
pub fn choice_name<E: ValueEnum>(value: &E) -> String {
    value
        .to_possible_value()
        .map_or_else(String::new, |v| v.get_name().to_string())
}

fn bad_type(name: &str, expected: &str, value: &Bound<'_, PyAny>) -> PyErr {
    let found = value
        .get_type()
        .name()
        .map_or_else(|_| "?".to_string(), |n| n.to_string());
    PyValueError::new_err(format!("{name}: expected {expected}, got {found}"))
}

/// Calls `set(name, value)` for every keyword in `kwargs`; `set` returns `false` for a name it
/// does not know, which becomes a `TypeError` naming `owner` and the `accepted` keywords.
pub fn apply_kwargs(
    kwargs: Option<&Bound<'_, PyDict>>,
    owner: &str,
    accepted: &[&str],
    mut set: impl FnMut(&str, Value<'_, '_>) -> PyResult<bool>,
) -> PyResult<()> {
    let Some(kwargs) = kwargs else {
        return Ok(());
    };
    for (key, value) in kwargs.iter() {
        let name: String = key.extract()?;
        if !set(&name, Value::Py(&value))? {
            return Err(PyTypeError::new_err(format!(
                "{owner}() got an unexpected keyword argument '{name}' (accepted: {})",
                accepted.join(", ")
            )));
        }
    }
    Ok(())
}
