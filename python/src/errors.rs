//! Library errors as Python exceptions. The message is the command line's one-line message
//! (an error and its sources joined by `": "`, as `anyhow`'s `{:#}` prints them, without the
//! `error:` prefix); an error caused by the operating system is an `OSError` (`FileNotFoundError`
//! or `PermissionError` where they apply), every other one a `ValueError`.

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyPermissionError, PyValueError};
use pyo3::PyErr;
use std::error::Error;
use std::io;

/// `error: source: source …` on one line, the way the CLI prints it (its `error_line`): a
/// cause whose text is empty or already ends the line is left out (a message that embeds its
/// source would otherwise print it twice).
pub fn one_line(error: &(dyn Error + 'static)) -> String {
    let mut text = String::new();
    let mut current: Option<&(dyn Error + 'static)> = Some(error);
    while let Some(cause) = current {
        let part = cause.to_string();
        if !part.is_empty() && !text.ends_with(&part) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&part);
        }
        current = cause.source();
    }
    text
}

/// The first `io::Error` in the chain of `error`, if any.
fn io_cause<'a>(error: &'a (dyn Error + 'static)) -> Option<&'a io::Error> {
    let mut current: Option<&(dyn Error + 'static)> = Some(error);
    while let Some(e) = current {
        if let Some(io) = e.downcast_ref::<io::Error>() {
            return Some(io);
        }
        current = e.source();
    }
    None
}

/// The Python exception for `error`, its message prefixed by `context` (as the CLI's
/// `with_context` does) when given.
pub fn to_py(error: &(dyn Error + 'static), context: Option<&str>) -> PyErr {
    let message = match context {
        Some(context) => format!("{context}: {}", one_line(error)),
        None => one_line(error),
    };
    match io_cause(error).map(io::Error::kind) {
        Some(io::ErrorKind::NotFound) => PyFileNotFoundError::new_err(message),
        Some(io::ErrorKind::PermissionDenied) => PyPermissionError::new_err(message),
        Some(_) => PyOSError::new_err(message),
        None => PyValueError::new_err(message),
    }
}

/// Shorthand: a library result as a Python result, without context.
pub trait IntoPy<T> {
    /// Converts the error with [`to_py`].
    fn py(self) -> pyo3::PyResult<T>;
    /// Converts the error with [`to_py`] and a context prefix.
    fn py_context(self, context: impl FnOnce() -> String) -> pyo3::PyResult<T>;
}

impl<T, E: Error + 'static> IntoPy<T> for Result<T, E> {
    fn py(self) -> pyo3::PyResult<T> {
        self.map_err(|e| to_py(&e, None))
    }

    fn py_context(self, context: impl FnOnce() -> String) -> pyo3::PyResult<T> {
        self.map_err(|e| to_py(&e, Some(&context())))
    }
}
