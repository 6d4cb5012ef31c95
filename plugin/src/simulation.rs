//! `robomach.simulate` and its `Simulation` result: the quasi-static Digital-Model along a job
//! (`robomach_postproc::pipeline::simulate::simulate`, with the GIL released), the per-point
//! results as numpy arrays in SI units, and the writers of `robomach simulate` (the same
//! sequence as `robomach_postproc::cli::simulate`).

use crate::errors::to_py_err;
use crate::job::PyJob;
use crate::progress::PyProgress;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use robomach::deviation::{AxisSummary, DeviationSummary, PointDeviation, PointStatus};
use robomach_postproc::outputs::simulation_files::write_simulation_files;
use robomach_postproc::outputs::text::summary_text;
use robomach_postproc::pipeline::report_maps::simulation_maps;
use robomach_postproc::pipeline::simulate::{Simulation, simulate};
use std::path::PathBuf;

/// The point statuses, by code (`Simulation.status` holds the index into this).
pub const STATUS_NAMES: [&str; 4] = ["ok", "near_singularity", "out_of_limits", "unreachable"];

fn status_code(s: PointStatus) -> i8 {
    match s {
        PointStatus::Ok => 0,
        PointStatus::NearSingularity => 1,
        PointStatus::OutOfLimits => 2,
        PointStatus::Unreachable => 3,
    }
}

/// An (N, k) float64 array of `f(point)` rows.
pub fn rows<'py, const K: usize>(
    py: Python<'py>,
    points: &[PointDeviation],
    f: impl Fn(&PointDeviation) -> [f64; K],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = points.iter().flat_map(&f).collect();
    PyArray1::from_vec(py, flat).reshape([points.len(), K])
}

fn v3(v: &nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn axis_items(d: &Bound<'_, PyDict>, prefix: &str, a: &AxisSummary) -> PyResult<()> {
    let py = d.py();
    d.set_item(format!("{prefix}_max_abs"), PyTuple::new(py, v3(&a.max_abs))?)?;
    d.set_item(format!("{prefix}_mean_abs"), PyTuple::new(py, v3(&a.mean_abs))?)?;
    d.set_item(format!("{prefix}_max_norm"), a.max_norm)?;
    d.set_item(format!("{prefix}_mean_norm"), a.mean_norm)?;
    d.set_item(format!("{prefix}_max_mean_abs"), PyTuple::new(py, v3(&a.max_mean_abs))?)?;
    d.set_item(format!("{prefix}_max_peak_norm"), a.max_peak_norm)?;
    Ok(())
}

/// The summary dict of a `DeviationSummary` (SI: m; counts as int).
pub fn summary_dict<'py>(py: Python<'py>, s: &DeviationSummary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in [
        ("points", s.points),
        ("cutting_points", s.cutting_points),
        ("ok", s.ok),
        ("near_singularity", s.near_singularity),
        ("out_of_limits", s.out_of_limits),
        ("unreachable", s.unreachable),
        ("above_tolerance", s.above_tolerance),
    ] {
        d.set_item(k, v)?;
    }
    axis_items(&d, "base", &s.base)?;
    axis_items(&d, "part", &s.part)?;
    d.set_item("sle_max_abs", s.sle_max_abs)?;
    d.set_item("sle_mean_abs", s.sle_mean_abs)?;
    Ok(d)
}

/// A simulation's pickle bytes (CBOR of the serde model: keeps NaN, unlike JSON).
pub fn to_cbor<T: serde::Serialize>(v: &T) -> PyResult<Vec<u8>> {
    let mut out = Vec::new();
    ciborium::into_writer(v, &mut out).map_err(|e| PyValueError::new_err(format!("cannot serialize: {e}")))?;
    Ok(out)
}

/// The value of [`to_cbor`] bytes.
pub fn from_cbor<T: serde::de::DeserializeOwned>(b: &[u8]) -> PyResult<T> {
    ciborium::from_reader(b).map_err(|e| PyValueError::new_err(format!("not a robomach result: {e}")))
}

/// The result of `simulate(job)`: one row per toolpath point (all operations, in order), SI units.
#[pyclass(frozen, module = "robomach._native", name = "Simulation")]
#[derive(Debug)]
pub struct PySimulation {
    /// The pipeline's result.
    pub sim: Simulation,
}

/// Rebuild a simulation from its pickle bytes.
#[pyfunction]
pub fn _simulation_from_bytes(b: &[u8]) -> PyResult<PySimulation> {
    Ok(PySimulation { sim: from_cbor(b)? })
}

/// Run the quasi-static Digital-Model of `job` (`pipeline::simulate::simulate`, GIL released).
/// `progress(stage, done, total)` is called about every 1 % of a stage; its first exception is
/// raised after the run. Raises RobomachError when a stage fails.
#[pyfunction]
#[pyo3(name = "simulate", signature = (job, progress = None))]
pub fn simulate_job(py: Python<'_>, job: &PyJob, progress: Option<Py<PyAny>>) -> PyResult<PySimulation> {
    let progress = PyProgress::new(progress.filter(|p| !p.is_none(py)));
    let result = py.detach(|| simulate(&job.job, &job.inputs, &progress));
    if let Some(e) = progress.take_error() {
        return Err(e);
    }
    result.map(|sim| PySimulation { sim }).map_err(|e| to_py_err(py, e))
}

/// Write what `robomach simulate JOB --out DIRECTORY` writes (the report's stiffness maps when
/// the job has a report, then the workbook, CSV files and report as `[output]` asks) with the
/// file stem `stem` (default `<job file stem>-deviation`); returns the paths written.
#[pyfunction]
#[pyo3(signature = (job, sim, directory, stem = None))]
pub fn write_simulation_outputs(
    py: Python<'_>,
    job: &PyJob,
    sim: &PySimulation,
    directory: PathBuf,
    stem: Option<String>,
) -> PyResult<Vec<String>> {
    let stem = stem.unwrap_or_else(|| format!("{}-deviation", job.stem()));
    let (job, sim) = (&job.job, &sim.sim);
    let files = py
        .detach(|| {
            let maps = if job.report { simulation_maps(job, sim) } else { None };
            write_simulation_files(job, sim, maps, &directory, &stem)
        })
        .map_err(|e| to_py_err(py, e))?;
    Ok(files.iter().map(|p| p.display().to_string()).collect())
}

#[pymethods]
impl PySimulation {
    /// Number of points N.
    fn __len__(&self) -> usize {
        self.sim.points.len()
    }

    /// Point index in the toolpath, (N,) int64.
    #[getter]
    fn index<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_iter(py, self.sim.points.iter().map(|p| p.index as i64))
    }

    /// Operation index (0-based, job order), (N,) int64.
    #[getter]
    fn operation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_iter(py, self.sim.points.iter().map(|p| p.operation as i64))
    }

    /// Source motion index, (N,) int64.
    #[getter]
    fn motion<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_iter(py, self.sim.points.iter().map(|p| p.motion as i64))
    }

    /// Source program line (1-based), (N,) int64.
    #[getter]
    fn line<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_iter(py, self.sim.points.iter().map(|p| p.line as i64))
    }

    /// Whether the tool cuts at the point, (N,) bool.
    #[getter]
    fn cutting<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_iter(py, self.sim.points.iter().map(|p| p.cutting))
    }

    /// Point status codes, (N,) int8: index into `STATUS_NAMES` (0 ok, 1 near_singularity,
    /// 2 out_of_limits, 3 unreachable).
    #[getter]
    fn status<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i8>> {
        PyArray1::from_iter(py, self.sim.points.iter().map(|p| status_code(p.status)))
    }

    /// Nominal tool tip in the workpiece frame [m], (N, 3).
    #[getter]
    fn position_part<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.sim.points, |p| v3(&p.position_part))
    }

    /// Nominal tool tip in the robot base [m], (N, 3).
    #[getter]
    fn position_base<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.sim.points, |p| v3(&p.position_base))
    }

    /// Controller joint values [rad], (N, 6); NaN where unreachable.
    #[getter]
    fn joints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.sim.points, |p| -> [f64; 6] {
            let nan = p.status == PointStatus::Unreachable;
            std::array::from_fn(|i| if nan { f64::NAN } else { p.q[i] })
        })
    }

    /// IK branch label per point ("front/up/noflip", ...; "" where unreachable).
    #[getter]
    fn configuration(&self) -> Vec<String> {
        self.sim
            .points
            .iter()
            .map(|p| if p.status == PointStatus::Unreachable { String::new() } else { p.configuration.label() })
            .collect()
    }

    /// Singularity proximity per point: wrist [rad], elbow [rad], shoulder [m], (N, 3); NaN
    /// where unreachable.
    #[getter]
    fn singularity<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.sim.points, |p| {
            if p.status == PointStatus::Unreachable {
                [f64::NAN; 3]
            } else {
                [p.singularity.wrist, p.singularity.elbow, p.singularity.shoulder]
            }
        })
    }

    /// Period-mean cutting force on the tool in the robot base [N], (N, 3).
    #[getter]
    fn force_base_mean<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.sim.points, |p| v3(&p.force_base.mean))
    }

    /// Per-axis signed peak of the cutting force over a tooth period [N], (N, 3).
    #[getter]
    fn force_base_peak<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.sim.points, |p| v3(&p.force_base.peak))
    }

    /// Period-mean tool-tip deviation in the robot base [m], (N, 3); NaN where no deviation
    /// was computed (out of limits, unreachable).
    #[getter]
    fn deviation_base_mean<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.sim.points, |p| dev(p, &p.deviation_base.mean))
    }

    /// Per-axis signed peak deviation over a tooth period in the robot base [m], (N, 3) (the
    /// quasi-static upper bound); NaN where not computed.
    #[getter]
    fn deviation_base_peak<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.sim.points, |p| dev(p, &p.deviation_base.peak))
    }

    /// Same as `deviation_base_peak` [m], (N, 3).
    #[getter]
    fn deviation_peak<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.deviation_base_peak(py)
    }

    /// Period-mean tool-tip deviation in the workpiece frame [m], (N, 3); NaN where not computed.
    #[getter]
    fn deviation_part_mean<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.sim.points, |p| dev(p, &p.deviation_part.mean))
    }

    /// Per-axis signed peak deviation in the workpiece frame [m], (N, 3); NaN where not computed.
    #[getter]
    fn deviation_part_peak<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.sim.points, |p| dev(p, &p.deviation_part.peak))
    }

    /// Largest deviation magnitude over the tooth period [m], (N,); NaN where not computed.
    #[getter]
    fn peak_norm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(py, self.sim.points.iter().map(|p| if p.status.has_deviation() { p.peak_norm } else { f64::NAN }))
    }

    /// Surface location error normal to the feed [m] (positive = overcut), (N,); NaN where
    /// the tool does not cut or no deviation was computed.
    #[getter]
    fn sle<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(py, self.sim.points.iter().map(|p| cut(p, p.surface_location_error)))
    }

    /// Period-mean deviation along the wall normal [m] (positive = overcut), (N,); NaN as `sle`.
    #[getter]
    fn wall_normal_mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(py, self.sim.points.iter().map(|p| cut(p, p.wall_normal_mean)))
    }

    /// Programmed feed per point [m/s], (N,) (None when the job has Excel-interchange operations).
    #[getter]
    fn feed<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.sim.feed.as_ref().map(|f| PyArray1::from_slice(py, f))
    }

    /// The max/mean table (SI: deviations in m): counts points, cutting_points, ok,
    /// near_singularity, out_of_limits, unreachable, above_tolerance; `base_max_abs`,
    /// `base_mean_abs`, `part_max_abs`, `part_mean_abs` (x, y, z) tuples; `base_max_norm`,
    /// `base_mean_norm`, `part_max_norm`, `part_mean_norm`; `base_max_mean_abs`, `part_max_mean_abs`
    /// (the largest period-mean components), `base_max_peak_norm`, `part_max_peak_norm` (the largest
    /// period-peak magnitude); `sle_max_abs`, `sle_mean_abs`.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        summary_dict(py, &self.sim.summary)
    }

    /// Reader warnings and model notes.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.sim.warnings.clone()
    }

    /// Wall-clock seconds of the model stages (IK + deviations), the CLI's "model time".
    #[getter]
    fn model_seconds(&self) -> f64 {
        self.sim.model_seconds
    }

    /// Machining time of the feed moves [s] (None as `feed`).
    #[getter]
    fn process_time(&self) -> Option<f64> {
        self.sim.process_time
    }

    /// The text `robomach simulate` prints for this run (`outputs::text::summary_text`).
    fn summary_text(&self, job: &PyJob) -> String {
        summary_text(&job.job, &self.sim)
    }

    /// The points as a pandas DataFrame (SI units, columns named like the points CSV with
    /// SI units). Raises ImportError when pandas is not installed.
    fn to_pandas<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        slf.py().import("robomach._frames")?.getattr("simulation_frame")?.call1((slf,))
    }

    fn __repr__(&self) -> String {
        let s = &self.sim.summary;
        format!(
            "Simulation({} points, {} cutting, max |d| {:.4} mm, {} above tolerance)",
            s.points,
            s.cutting_points,
            s.base.max_norm * 1e3,
            s.above_tolerance
        )
    }

    /// Pickle support (CBOR bytes of the result, NaN kept).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let f = py.import("robomach._native")?.getattr("_simulation_from_bytes")?;
        Ok((f, PyTuple::new(py, [PyBytes::new(py, &to_cbor(&self.sim)?)])?))
    }
}

/// The deviation `v` where one was computed, else NaN.
fn dev(p: &PointDeviation, v: &nalgebra::Vector3<f64>) -> [f64; 3] {
    if p.status.has_deviation() { v3(v) } else { [f64::NAN; 3] }
}

/// `v` where the tool cuts and a deviation was computed, else NaN.
fn cut(p: &PointDeviation, v: f64) -> f64 {
    if p.status.has_deviation() && p.cutting { v } else { f64::NAN }
}
