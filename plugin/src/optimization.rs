//! `robomach.optimize` and its `Optimization` result (`pipeline::optimize::optimize`, GIL
//! released), and the writers of `robomach optimize` (the same sequence as
//! `robomach_postproc::cli::optimize`).

use crate::errors::to_py_err;
use crate::job::PyJob;
use crate::progress::PyProgress;
use crate::simulation::{PySimulation, from_cbor, summary_dict, to_cbor};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use robomach_postproc::outputs::optimize_files::write_optimize_files;
use robomach_postproc::outputs::text::before_after_text;
use robomach_postproc::pipeline::RunError;
use robomach_postproc::pipeline::optimize::{Optimization, Plan, optimize};
use robomach_postproc::pipeline::program_edits::optimized_programs;
use robomach_postproc::pipeline::report_maps::optimization_maps;
use std::path::PathBuf;

/// The result of `optimize(job)`: the initial, published and robomach plans.
#[pyclass(frozen, module = "robomach._native", name = "Optimization")]
#[derive(Debug)]
pub struct PyOptimization {
    /// The pipeline's result.
    pub opt: Optimization,
}

/// Rebuild an optimization from its pickle bytes.
#[pyfunction]
pub fn _optimization_from_bytes(b: &[u8]) -> PyResult<PyOptimization> {
    Ok(PyOptimization { opt: from_cbor(b)? })
}

/// A plan as a dict: name, placement (x_mm, y_mm, z_mm, rotation_deg, tool_spin_deg), feed
/// (N,) [m/s], summary (as `Simulation.summary`, against the upper tolerance), process_time [s],
/// simulation (a `Simulation`).
fn plan_dict<'py>(py: Python<'py>, p: &Plan) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", &p.name)?;
    let pl = PyDict::new(py);
    let c = &p.cell;
    pl.set_item("x_mm", c.placement.x * 1e3)?;
    pl.set_item("y_mm", c.placement.y * 1e3)?;
    pl.set_item("z_mm", c.placement.z * 1e3)?;
    pl.set_item("rotation_deg", c.placement.rotation.to_degrees())?;
    pl.set_item("tool_spin_deg", c.tool_spin.to_degrees())?;
    d.set_item("placement", pl)?;
    d.set_item("feed", PyArray1::from_slice(py, &p.feed))?;
    d.set_item("summary", summary_dict(py, &p.summary)?)?;
    d.set_item("process_time", p.process_time)?;
    d.set_item("simulation", Py::new(py, PySimulation { sim: p.simulation.clone() })?)?;
    Ok(d)
}

/// Run the optimization of `job` (`pipeline::optimize::optimize`, GIL released); `progress` as
/// in `simulate`. Raises RobomachError when no placement is feasible or a stage fails.
#[pyfunction]
#[pyo3(name = "optimize", signature = (job, progress = None))]
pub fn optimize_job(py: Python<'_>, job: &PyJob, progress: Option<Py<PyAny>>) -> PyResult<PyOptimization> {
    let progress = PyProgress::new(progress.filter(|p| !p.is_none(py)));
    let result = py.detach(|| optimize(&job.job, &job.inputs, &progress));
    if let Some(e) = progress.take_error() {
        return Err(e);
    }
    result.map(|opt| PyOptimization { opt }).map_err(|e| to_py_err(py, e))
}

/// Write what `robomach optimize JOB --out DIRECTORY` writes (scheduled and compensated
/// programs, the report's maps, the before/after table, setup, interchange, workbook, report)
/// with the file stem `stem` (default: the job file's stem); returns `(paths, notes)`.
#[pyfunction]
#[pyo3(signature = (job, opt, directory, stem = None))]
pub fn write_optimize_outputs(
    py: Python<'_>,
    job: &PyJob,
    opt: &PyOptimization,
    directory: PathBuf,
    stem: Option<String>,
) -> PyResult<(Vec<String>, Vec<String>)> {
    let stem = stem.unwrap_or_else(|| job.stem());
    let (inputs, job, o) = (&job.inputs, &job.job, &opt.opt);
    let w = py
        .detach(|| {
            let (scheduled, compensated) = optimized_programs(job, inputs, o).map_err(RunError)?;
            let maps = if job.report { optimization_maps(job, o) } else { None };
            write_optimize_files(job, inputs, o, &scheduled, compensated.as_ref(), maps, &directory, &stem)
        })
        .map_err(|e| to_py_err(py, e))?;
    Ok((w.files.iter().map(|p| p.display().to_string()).collect(), w.notes))
}

#[pymethods]
impl PyOptimization {
    /// The job as given (dict, see `plans`).
    #[getter]
    fn initial<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        plan_dict(py, &self.opt.initial)
    }

    /// The published method's plan (Eq. 16 + maps, Eq. 17), or None when no placement was feasible.
    #[getter]
    fn published<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.opt.published.as_ref().map(|p| plan_dict(py, p)).transpose()
    }

    /// robomach's plan (model-based placement, linear-force schedule).
    #[getter]
    fn robomach<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        plan_dict(py, &self.opt.ours)
    }

    /// The plans in table order (initial, published if any, robomach), each a dict: name,
    /// placement {x_mm, y_mm, z_mm, rotation_deg, tool_spin_deg}, feed (N,) [m/s], summary
    /// (SI, against the upper tolerance), process_time [s], simulation (a `Simulation`).
    #[getter]
    fn plans<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.opt.plans().into_iter().map(|p| plan_dict(py, p)).collect()
    }

    /// The deflection compensation of robomach's plan, or None when not requested: dict with
    /// iterations, converged, max_residual [m], points (N, 3) commanded positions [m, part frame].
    #[getter]
    fn compensation<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(c) = &self.opt.compensation else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("iterations", c.iterations)?;
        d.set_item("converged", c.converged)?;
        d.set_item("max_residual", c.max_residual())?;
        let flat: Vec<f64> = c.points.iter().flat_map(|p| [p.position.x, p.position.y, p.position.z]).collect();
        d.set_item("points", numpy::PyArrayMethods::reshape(&PyArray1::from_vec(py, flat), [c.points.len(), 3])?)?;
        Ok(Some(d))
    }

    /// Notes and warnings of the run.
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.opt.notes.clone()
    }

    /// The before/after table `robomach optimize` prints (`outputs::text::before_after_text`).
    fn before_after_text(&self) -> String {
        before_after_text(&self.opt)
    }

    fn __repr__(&self) -> String {
        format!("Optimization({} plans, {} points)", self.opt.plans().len(), self.opt.points.len())
    }

    /// Pickle support (CBOR bytes of the result).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let f = py.import("robomach._native")?.getattr("_optimization_from_bytes")?;
        Ok((f, PyTuple::new(py, [PyBytes::new(py, &to_cbor(&self.opt)?)])?))
    }
}
