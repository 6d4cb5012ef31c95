//! `robomach.Job`: a job file read and validated (`robomach_postproc::inputs::job`) with every
//! file it names read once (`inputs::job_inputs::load_job_inputs`), exactly as the CLI's
//! commands start. Also the Python dict -> TOML document conversion of `Job.from_dict`.

use crate::errors::{Failure, to_py_err};
use crate::robot::PyRobot;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use robomach::robot::NJ;
use robomach_postproc::inputs::job::{Job, JobError, urdf_loader};
use robomach_postproc::inputs::job_inputs::{JobInputs, load_job_inputs};
use std::path::{Path, PathBuf};

/// The file name a job from a dict reports in its errors and `source`.
pub const DICT_SOURCE: &str = "<dict>";

/// Where a job came from (what pickling re-loads).
#[derive(Debug, Clone)]
enum Origin {
    /// A job file on disk.
    File(PathBuf),
    /// TOML text (from a dict, or a variant of a job) with the directory its paths resolve against.
    Text { text: String, source: PathBuf, base_dir: PathBuf },
}

/// A loaded job: the validated `Job` (SI units) and the contents of every file it names.
#[pyclass(frozen, module = "robomach._native", name = "Job")]
#[derive(Debug)]
pub struct PyJob {
    /// The job in SI units.
    pub job: Job,
    /// The programs (and other files) it names, read once.
    pub inputs: JobInputs,
    origin: Origin,
}

impl PyJob {
    /// The default stem of the output files: the job file's stem (`job` for a dict).
    pub fn stem(&self) -> String {
        if self.job.source == Path::new(DICT_SOURCE) { "job".into() } else { robomach_postproc::cli::job_stem(&self.job.source) }
    }

    fn with_inputs(py: Python<'_>, job: Job, origin: Origin) -> PyResult<Self> {
        let inputs = py.detach(|| load_job_inputs(&job)).map_err(|e| to_py_err(py, e))?;
        Ok(PyJob { job, inputs, origin })
    }

    fn from_text(text: &str, source: &Path, base_dir: &Path) -> Result<Job, JobError> {
        let loader = urdf_loader();
        Job::from_toml(text, source, base_dir, &loader)
    }

    /// The TOML text of the job (read again from its file, or the stored text).
    fn text(&self, py: Python<'_>) -> PyResult<String> {
        match &self.origin {
            Origin::File(p) => std::fs::read_to_string(p)
                .map_err(|e| to_py_err(py, JobError { file: p.clone(), position: None, message: format!("cannot read: {e}") })),
            Origin::Text { text, .. } => Ok(text.clone()),
        }
    }
}

/// A job from a dict's TOML text: positions refer to the generated text, so they are dropped
/// (the message names the key).
fn dict_error(e: JobError) -> Failure {
    let mut f = Failure::from(e);
    f.line = None;
    f.column = None;
    f
}

/// The TOML value of a Python object; `key` (dotted path) names it in errors.
fn to_toml(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        let v: i64 = obj.extract().map_err(|_| PyValueError::new_err(format!("{key}: integer out of range")))?;
        return Ok(toml::Value::Integer(v));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(obj.extract()?));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(obj.extract()?));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, v) in d.iter() {
            let name: String = k.extract().map_err(|_| PyTypeError::new_err(format!("{key}: keys must be strings")))?;
            let path = if key.is_empty() { name.clone() } else { format!("{key}.{name}") };
            if v.is_none() {
                continue; // None = the key left out (TOML has no null)
            }
            t.insert(name, to_toml(&v, &path)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut a = Vec::new();
        for (i, v) in obj.try_iter()?.enumerate() {
            a.push(to_toml(&v?, &format!("{key}[{i}]"))?);
        }
        return Ok(toml::Value::Array(a));
    }
    let py = obj.py();
    if obj.is_instance(&py.import("os")?.getattr("PathLike")?)? {
        let p = py.import("os")?.getattr("fspath")?.call1((obj,))?;
        return to_toml(&p, key);
    }
    if obj.hasattr("tolist")? {
        // numpy arrays and scalars
        return to_toml(&obj.call_method0("tolist")?, key);
    }
    Err(PyTypeError::new_err(format!(
        "{key}: expected a str, bool, int, float, list or dict (a TOML value), got {}",
        obj.get_type().name()?
    )))
}

/// The TOML document text of a job dict (the keys of a job file).
pub fn dict_to_toml(d: &Bound<'_, PyDict>) -> PyResult<String> {
    let toml::Value::Table(t) = to_toml(d.as_any(), "")? else {
        return Err(PyTypeError::new_err("expected a dict"));
    };
    toml::to_string(&t).map_err(|e| PyValueError::new_err(format!("cannot write the job as TOML: {e}")))
}

/// Rebuild a job from TOML text (the pickle constructor of dict jobs and variants).
#[pyfunction]
pub fn _job_from_text(py: Python<'_>, text: String, source: PathBuf, base_dir: PathBuf) -> PyResult<PyJob> {
    let job = PyJob::from_text(&text, &source, &base_dir)
        .map_err(|e| if source == Path::new(DICT_SOURCE) { to_py_err(py, dict_error(e)) } else { to_py_err(py, e) })?;
    PyJob::with_inputs(py, job, Origin::Text { text, source, base_dir })
}

#[pymethods]
impl PyJob {
    /// Read a job file (TOML: mm, deg, mm/min) and every program it names. Raises JobError
    /// (file, line, column) for the job file, InputFileError / RobomachError for a program.
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let loader = urdf_loader();
        let job = Job::load(&path, &loader).map_err(|e| to_py_err(py, e))?;
        PyJob::with_inputs(py, job, Origin::File(path))
    }

    /// A job from a dict with the keys of a job file (`{"tolerance_mm": 0.1, "operation":
    /// [{"program": "part.nc", ...}]}`), relative paths against `base_dir`. The same errors
    /// as the file (JobError naming the key; line and column are None).
    #[staticmethod]
    #[pyo3(signature = (d, base_dir = PathBuf::from(".")))]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyDict>, base_dir: PathBuf) -> PyResult<Self> {
        let text = dict_to_toml(d)?;
        _job_from_text(py, text, PathBuf::from(DICT_SOURCE), base_dir)
    }

    /// A copy with other joint stiffnesses `k` [N m/rad] (6 values), exactly as if the job
    /// said `[robot] stiffness = k` (k in N m/rad in the file too); the programs are not read again.
    fn with_stiffness(&self, py: Python<'_>, k: [f64; NJ]) -> PyResult<Self> {
        let text = self.text(py)?;
        let mut doc: toml::Table = toml::from_str(&text).map_err(|e| PyValueError::new_err(format!("job text: {e}")))?;
        let robot = doc.entry("robot").or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let toml::Value::Table(robot) = robot else { return Err(PyValueError::new_err("robot: expected a table")) };
        robot.insert("stiffness".into(), toml::Value::Array(k.iter().map(|v| toml::Value::Float(*v)).collect()));
        let text = toml::to_string(&doc).map_err(|e| PyValueError::new_err(format!("cannot write the job as TOML: {e}")))?;
        let (source, base_dir) = match &self.origin {
            Origin::File(p) => (p.clone(), p.parent().map(Path::to_path_buf).unwrap_or_default()),
            Origin::Text { source, base_dir, .. } => (source.clone(), base_dir.clone()),
        };
        let job = PyJob::from_text(&text, &source, &base_dir).map_err(|e| to_py_err(py, dict_error(e)))?;
        Ok(PyJob { job, inputs: self.inputs.clone(), origin: Origin::Text { text, source, base_dir } })
    }

    /// Title (the file's `title`, else its stem).
    #[getter]
    fn title(&self) -> &str {
        &self.job.title
    }

    /// The job file ("<dict>" for a dict).
    #[getter]
    fn source(&self) -> String {
        self.job.source.display().to_string()
    }

    /// Deviation tolerance [mm] (as in the file; `tolerance` is in m).
    #[getter]
    fn tolerance_mm(&self) -> f64 {
        self.job.tolerance * 1e3
    }

    /// Deviation tolerance [m].
    #[getter]
    fn tolerance(&self) -> f64 {
        self.job.tolerance
    }

    /// Output directory of the job (`[output] directory`, resolved).
    #[getter]
    fn output_dir(&self) -> String {
        self.job.output_dir.display().to_string()
    }

    /// The robot model (stiffness overrides applied).
    #[getter]
    fn robot(&self) -> PyRobot {
        PyRobot::from_core(self.job.robot.clone())
    }

    /// Notes of the job (estimates, assumptions).
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.job.notes.clone()
    }

    /// The operations, as dicts: name, program (path), axial_depth_mm, radial_depth_mm, mode
    /// ("climb" / "conventional"), spindle_rpm, feed_mm_min (None: the program's feeds).
    #[getter]
    fn operations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for o in &self.job.operations {
            let d = PyDict::new(py);
            d.set_item("name", &o.name)?;
            d.set_item("program", o.program.display().to_string())?;
            d.set_item("axial_depth_mm", o.engagement.axial_depth * 1e3)?;
            d.set_item("radial_depth_mm", o.engagement.radial_depth * 1e3)?;
            let mode = match o.engagement.mode {
                robomach::milling_forces::MillingMode::Down => "climb",
                robomach::milling_forces::MillingMode::Up => "conventional",
            };
            d.set_item("mode", mode)?;
            d.set_item("spindle_rpm", o.spindle_rpm)?;
            d.set_item("feed_mm_min", o.feed_override.map(|f| f * 60e3))?;
            list.append(d)?;
        }
        Ok(list)
    }

    fn __repr__(&self) -> String {
        format!("Job({:?}, source={:?})", self.job.title, self.job.source.display().to_string())
    }

    /// Pickle support: a file job is re-loaded from its path (the job file and its programs
    /// must be readable at the same path where it is unpickled); a dict job or a variant from
    /// its TOML text (its programs likewise).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let m = py.import("robomach._native")?;
        match &self.origin {
            Origin::File(p) => Ok((m.getattr("Job")?.getattr("from_toml")?, PyTuple::new(py, [p.clone()])?)),
            Origin::Text { text, source, base_dir } => {
                Ok((m.getattr("_job_from_text")?, (text.clone(), source.clone(), base_dir.clone()).into_pyobject(py)?))
            }
        }
    }
}
