//! Keyword settings. Every settings struct is built from the library's `Default` and then the
//! keywords a caller gave are set by name, so fields the library adds later keep their
//! defaults (`LoopDetector`'s keywords go through the library's own `LoopSettings::with_changes`
//! instead, in `loops.rs`); unknown keywords are a `TypeError` listing the accepted ones, values of the
//! wrong type or outside an enum's choices a `ValueError` naming the keyword.

use clap::ValueEnum;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// One setting's value: a keyword argument.
pub struct Value<'a, 'py>(&'a Bound<'py, PyAny>);

impl<'py> Value<'_, 'py> {
    /// The object itself (an array the caller converts).
    pub fn object(&self) -> Bound<'py, PyAny> {
        self.0.clone()
    }

    /// A float.
    pub fn f64(&self, name: &str) -> PyResult<f64> {
        let v = self.0;
        v.extract::<f64>()
            .map_err(|_| bad_type(name, "a number", v))
    }

    /// A non-negative integer.
    pub fn usize(&self, name: &str) -> PyResult<usize> {
        let v = self.0;
        v.extract::<usize>()
            .map_err(|_| bad_type(name, "a non-negative integer", v))
    }

    /// A non-negative integer or `None`.
    pub fn optional_usize(&self, name: &str) -> PyResult<Option<usize>> {
        if self.0.is_none() {
            Ok(None)
        } else {
            self.usize(name).map(Some)
        }
    }

    /// A boolean.
    pub fn bool(&self, name: &str) -> PyResult<bool> {
        let v = self.0;
        v.extract::<bool>().map_err(|_| bad_type(name, "a bool", v))
    }

    /// A string.
    pub fn text(&self, name: &str) -> PyResult<String> {
        let v = self.0;
        v.extract::<String>()
            .map_err(|_| bad_type(name, "a string", v))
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
        if !set(&name, Value(&value))? {
            return Err(PyTypeError::new_err(format!(
                "{owner}() got an unexpected keyword argument '{name}' (accepted: {})",
                accepted.join(", ")
            )));
        }
    }
    Ok(())
}
