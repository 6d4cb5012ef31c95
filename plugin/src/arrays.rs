//! numpy argument handling: inputs as C-contiguous float64 (copied only when they are not
//! already), record shapes `(..., 6)` / `(..., 4, 4)`, outputs allocated by numpy and filled
//! in place.

use numpy::{PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A float64 C-contiguous view of `obj` (an ndarray as is, anything else through
/// `numpy.ascontiguousarray(obj, dtype=float64)`).
pub fn float_array<'py>(obj: &Bound<'py, PyAny>) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>()
        && a.is_c_contiguous()
    {
        return Ok(a.readonly());
    }
    let py = obj.py();
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let a = py.import("numpy")?.getattr("ascontiguousarray")?.call((obj,), Some(&kwargs))?;
    Ok(a.cast_into::<PyArrayDyn<f64>>()?.readonly())
}

/// The leading (batch) shape of an array whose trailing shape must be `record`.
pub fn batch_shape(what: &str, shape: &[usize], record: &[usize]) -> PyResult<Vec<usize>> {
    let k = record.len();
    if shape.len() < k || shape[shape.len() - k..] != *record {
        let rec: Vec<String> = record.iter().map(usize::to_string).collect();
        return Err(PyValueError::new_err(format!(
            "{what}: expected shape ({}) or (N, {}), got {shape:?}",
            rec.join(", "),
            rec.join(", ")
        )));
    }
    Ok(shape[..shape.len() - k].to_vec())
}

/// A new zero-filled float64 array of shape `batch + record`.
pub fn zeros<'py>(py: Python<'py>, batch: &[usize], record: &[usize]) -> Bound<'py, PyArrayDyn<f64>> {
    let mut dims = batch.to_vec();
    dims.extend_from_slice(record);
    PyArrayDyn::<f64>::zeros(py, dims, false)
}

/// The output array: `out` if given (a C-contiguous, writeable float64 array of exactly shape
/// `batch + record`, filled in place: no allocation), else a new one.
pub fn output<'py>(
    py: Python<'py>,
    what: &str,
    out: Option<&Bound<'py, PyAny>>,
    batch: &[usize],
    record: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let Some(o) = out.filter(|o| !o.is_none()) else { return Ok(zeros(py, batch, record)) };
    let a = o.cast::<PyArrayDyn<f64>>().map_err(|_| PyTypeError::new_err(format!("{what}: expected a float64 numpy array")))?;
    let mut want = batch.to_vec();
    want.extend_from_slice(record);
    if a.shape() != want.as_slice() || !a.is_c_contiguous() {
        return Err(PyValueError::new_err(format!(
            "{what}: expected a C-contiguous float64 array of shape {want:?}, got shape {:?}",
            a.shape()
        )));
    }
    Ok(a.clone())
}
