//! numpy arrays in and out. [`float64`] reads any array-like as float64: a float64 ndarray is
//! borrowed as it is (C or Fortran order, no copy), arrays of other real dtypes (float16/32,
//! integers) and nested sequences are converted by `numpy.asarray`, and anything else
//! (complex, bool, object, strings) is a `ValueError` naming the argument. Rows and columns
//! are then handed to the library as slices, copied only when they are not contiguous.

use numpy::ndarray::{Array2, ArrayView1, ArrayView2, Ix1, Ix2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods,
    PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::borrow::Cow;

/// `obj` as a read-only float64 array with `ndim` dimensions; `what` names it in errors.
pub fn float64<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
    ndim: usize,
) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    let array = match obj.cast::<PyArrayDyn<f64>>() {
        Ok(array) => array.clone(),
        Err(_) => convert(obj, what)?,
    };
    if array.ndim() != ndim {
        return Err(PyValueError::new_err(format!(
            "{what} must be a {ndim}-D array, got shape {:?}",
            array.shape()
        )));
    }
    array
        .try_readonly()
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

/// Converts a non-float64 array-like with `numpy.asarray(obj, "float64")`, refusing dtypes
/// that are not real numbers.
fn convert<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if let Ok(array) = obj.cast::<PyUntypedArray>() {
        let dtype = array.dtype();
        if !matches!(dtype.kind(), b'f' | b'i' | b'u') {
            return Err(PyValueError::new_err(format!(
                "{what}: dtype {dtype} is not a real number type; pass float64 (or another \
                 float or integer dtype)"
            )));
        }
    }
    let numpy = obj.py().import("numpy")?;
    let converted = numpy
        .call_method1("asarray", (obj, "float64"))
        .map_err(|e| {
            PyValueError::new_err(format!("{what}: cannot be read as a float64 array: {e}"))
        })?;
    converted
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

/// A 2-D view of a read-only array (its dimensionality checked by [`float64`]).
pub fn matrix<'a>(
    array: &'a PyReadonlyArrayDyn<'_, f64>,
    what: &str,
) -> PyResult<ArrayView2<'a, f64>> {
    array
        .as_array()
        .into_dimensionality::<Ix2>()
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

/// A 1-D view of a read-only array (its dimensionality checked by [`float64`]).
pub fn vector<'a>(
    array: &'a PyReadonlyArrayDyn<'_, f64>,
    what: &str,
) -> PyResult<ArrayView1<'a, f64>> {
    array
        .as_array()
        .into_dimensionality::<Ix1>()
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

/// A 1-D view as a slice: borrowed when contiguous, copied otherwise.
pub fn slice<'a>(view: ArrayView1<'a, f64>) -> Cow<'a, [f64]> {
    match view.to_slice() {
        Some(values) => Cow::Borrowed(values),
        None => Cow::Owned(view.to_vec()),
    }
}

/// Every row of `view` as an owned vector (for library calls that take `&[Vec<f64>]`).
pub fn owned_rows(view: ArrayView2<'_, f64>) -> Vec<Vec<f64>> {
    view.rows().into_iter().map(|row| row.to_vec()).collect()
}

/// A vector as a new 1-D numpy array (the vector moves, no copy).
pub fn to_numpy1(py: Python<'_>, values: Vec<f64>) -> Bound<'_, PyArray1<f64>> {
    PyArray1::from_vec(py, values)
}

/// `rows` vectors of `cols` values each as a new `rows × cols` numpy array.
pub fn to_numpy2(
    py: Python<'_>,
    rows: usize,
    cols: usize,
    data: Vec<f64>,
) -> PyResult<Bound<'_, PyArray2<f64>>> {
    Array2::from_shape_vec((rows, cols), data)
        .map(|array| array.into_pyarray(py))
        .map_err(|e| PyValueError::new_err(e.to_string()))
}
