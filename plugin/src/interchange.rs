//! `robomach.read_interchange` / `robomach.write_interchange`: the published workflow's Excel
//! interchange workbook (sheet `process`: time, six joint angles, three cutting forces) through
//! `robomach_postproc::inputs::excel_interchange::read_interchange_with_names` and
//! `outputs::interchange_workbook::write_interchange`. SI units in memory (s, rad, N); the
//! workbook holds degrees.

use crate::arrays::float_array;
use crate::errors::{Failure, Kind, to_py_err};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use robomach::robot::Joints;
use robomach_postproc::inputs::excel_interchange::{
    DEFAULT_JOINT_NAMES, InterchangeError, InterchangeTable, read_interchange_with_names,
};
use robomach_postproc::outputs::atomic_write::{OutputCause, OutputError};
use robomach_postproc::outputs::interchange_workbook::write_interchange as write_workbook;
use std::path::PathBuf;

impl From<InterchangeError> for Failure {
    /// `InputFileError` naming the workbook (the sheet and cell are in the message).
    fn from(e: InterchangeError) -> Self {
        Failure {
            kind: Kind::InputFile,
            message: e.message.clone(),
            ..Failure::other(e.to_string(), Some(e.path.display().to_string()))
        }
    }
}

/// A writer's error: bad data raise `ValueError`, the rest (file system, workbook) `RobomachError`.
fn output_err(py: Python<'_>, e: OutputError) -> PyErr {
    match &e.cause {
        OutputCause::Invalid(m) => PyValueError::new_err(format!("{}: {m}", e.path.display())),
        _ => to_py_err(py, Failure::other(e.to_string(), Some(e.path.display().to_string()))),
    }
}

fn names(joint_names: &Option<Vec<String>>) -> PyResult<[&str; 6]> {
    match joint_names {
        None => Ok(DEFAULT_JOINT_NAMES),
        Some(v) => {
            let v: Vec<&str> = v.iter().map(String::as_str).collect();
            v.try_into().map_err(|v: Vec<&str>| PyValueError::new_err(format!("joint_names: expected 6 names, got {}", v.len())))
        }
    }
}

/// Read an interchange workbook: `{"time": (N,) s, "joints": (N, 6) rad, "force": (N, 3) N}`
/// (force on the tool, robot base). `joint_names` are recognised as joint headers besides the
/// defaults (S L U R B T, q1.., A1.., J1..). Raises `InputFileError` naming the sheet and cell.
#[pyfunction]
#[pyo3(signature = (path, joint_names=None))]
pub fn read_interchange<'py>(py: Python<'py>, path: PathBuf, joint_names: Option<Vec<String>>) -> PyResult<Bound<'py, PyDict>> {
    let n = names(&joint_names)?;
    let t = py.detach(|| read_interchange_with_names(&path, &n)).map_err(|e| to_py_err(py, e))?;
    let rows = t.len();
    let d = PyDict::new(py);
    d.set_item("time", PyArray1::from_slice(py, &t.time))?;
    let q: Vec<f64> = t.q.iter().flat_map(|q| q.iter().copied()).collect();
    d.set_item("joints", PyArray1::from_vec(py, q).reshape([rows, 6])?)?;
    let f: Vec<f64> = t.force.iter().flat_map(|f| f.iter().copied()).collect();
    d.set_item("force", PyArray1::from_vec(py, f).reshape([rows, 3])?)?;
    Ok(d)
}

/// Write an interchange workbook (atomically) at `path`: `time` (N,) [s] non-decreasing,
/// `joints` (N, 6) [rad] (written in degrees), `force` (N, 3) [N]; headers `time [s]`,
/// `<name> [deg]` for `joint_names` (default S L U R B T), `Fx [N]`... Bad data raise ValueError.
#[pyfunction]
#[pyo3(signature = (path, time, joints, force, joint_names=None))]
pub fn write_interchange(
    py: Python<'_>,
    path: PathBuf,
    time: &Bound<'_, PyAny>,
    joints: &Bound<'_, PyAny>,
    force: &Bound<'_, PyAny>,
    joint_names: Option<Vec<String>>,
) -> PyResult<()> {
    let n = names(&joint_names)?;
    let (t, q, f) = (float_array(time)?, float_array(joints)?, float_array(force)?);
    let rows = t.len();
    if t.shape() != [rows] || q.shape() != [rows, 6] || f.shape() != [rows, 3] {
        return Err(PyValueError::new_err(format!(
            "expected time (N,), joints (N, 6), force (N, 3) with one N, got {:?}, {:?}, {:?}",
            t.shape(),
            q.shape(),
            f.shape()
        )));
    }
    let slice = |a: &numpy::PyReadonlyArrayDyn<'_, f64>| -> PyResult<Vec<f64>> {
        a.as_slice().map(<[f64]>::to_vec).map_err(|e| PyValueError::new_err(e.to_string()))
    };
    let (tv, qv, fv) = (slice(&t)?, slice(&q)?, slice(&f)?);
    let table = InterchangeTable {
        time: tv,
        q: qv.chunks_exact(6).map(Joints::from_column_slice).collect(),
        force: fv.chunks_exact(3).map(nalgebra::Vector3::from_column_slice).collect(),
    };
    py.detach(|| write_workbook(&path, &table, &n)).map_err(|e| output_err(py, e))
}
