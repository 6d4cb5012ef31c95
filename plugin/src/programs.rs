//! `robomach.read_program` and `robomach.Program`: robot and NC programs of every dialect
//! (INFORM, KRL, RAPID, Fanuc LS, ISO G-code, APT CLDATA), read through
//! `robomach_postproc::nc::registry::read_program`, rewritten offline (new feeds, a new
//! placement, pages) through `pipeline::rewrite::rewrite_edits` and
//! `pipeline::program_edits::rewrite_program`, and written with the policy of
//! `outputs::programs::write_rewritten`: the same calls, in the same order, as
//! `robomach rewrite` (`postproc/src/cli/rewrite.rs`).

use crate::errors::{Failure, to_py_err};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use robomach_postproc::inputs::job::{Job, ProgramSpec, nc_options, urdf_loader};
use robomach_postproc::nc::program_label::label_program;
use robomach_postproc::nc::registry::ProgramReadError;
use robomach_postproc::nc::{Feed, Interpolation, NcOptions, NcProgram, SourceFile, Target};
use robomach_postproc::outputs::programs::{Destination, file_name_of, write_rewritten};
use robomach_postproc::pipeline::program_edits::rewrite_program;
use robomach_postproc::pipeline::rewrite::{NumberRange, RewriteEdits, rewrite_edits, rewrite_label};
use std::path::{Path, PathBuf};

impl From<ProgramReadError> for Failure {
    /// Parse errors keep their diagnostics (file, line, column); a file that cannot be read or
    /// has no reader names the file.
    fn from(e: ProgramReadError) -> Self {
        match e {
            ProgramReadError::Parse(d) => Failure::from(d),
            ProgramReadError::Io(ref p, _) | ProgramReadError::UnknownDialect(ref p) => {
                Failure { kind: crate::errors::Kind::InputFile, ..Failure::other(e.to_string(), Some(p.display().to_string())) }
            }
        }
    }
}

/// A job file (`Job::load`, the loader of `robomach --job`), its errors as `JobError`. `path` is
/// anything `os.fspath` accepts (a `str`, a `pathlib.Path`, or an object with `__fspath__`).
pub fn load_job_file(py: Python<'_>, path: &Path) -> PyResult<Job> {
    let loader = urdf_loader();
    Job::load(path, &loader).map_err(|e| to_py_err(py, e))
}

/// The controller settings `options` names: `None` the documented defaults, a dict of the job
/// file's `[program]` keys (plus `chord_tolerance_mm`, the job's `[path]` key), or a job file
/// (its `[program]` and `[path]` settings).
fn options_from(py: Python<'_>, options: Option<&Bound<'_, PyAny>>) -> PyResult<NcOptions> {
    let Some(o) = options.filter(|o| !o.is_none()) else { return Ok(NcOptions::default()) };
    let Ok(d) = o.cast::<PyDict>() else {
        let path: PathBuf = o.extract().map_err(|_| PyTypeError::new_err("options: expected None, a dict or a job file path"))?;
        return Ok(load_job_file(py, &path)?.nc_options);
    };
    let mut spec = ProgramSpec::default();
    let mut chord_mm = NcOptions::default().chord_tolerance * 1e3;
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        let bad = |e: PyErr| PyValueError::new_err(format!("options[{key:?}]: {e}"));
        match key.as_str() {
            "inform_speed_unit" => spec.inform_speed_unit = Some(v.extract().map_err(bad)?),
            "inform_pulses_per_degree" => spec.inform_pulses_per_degree = Some(v.extract().map_err(bad)?),
            "fanuc_frame_register" => spec.fanuc_frame_register = Some(v.extract().map_err(bad)?),
            "g93" => spec.g93 = Some(v.extract().map_err(bad)?),
            "default_units" => spec.default_units = Some(v.extract().map_err(bad)?),
            "krl_config_dat" => spec.krl_config_dat = Some(v.extract().map_err(bad)?),
            "chord_tolerance_mm" => chord_mm = v.extract().map_err(bad)?,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "options: unknown key {key:?}: expected inform_speed_unit, inform_pulses_per_degree, fanuc_frame_register, g93, default_units, krl_config_dat, chord_tolerance_mm"
                )));
            }
        }
    }
    if !(chord_mm.is_finite() && chord_mm > 0.0) {
        return Err(PyValueError::new_err(format!("options[\"chord_tolerance_mm\"]: expected a number > 0, got {chord_mm}")));
    }
    // a relative krl_config_dat is relative to the working directory
    nc_options(&spec, chord_mm * 1e-3, Path::new("")).map_err(PyValueError::new_err)
}

/// A 1-based range from `A-B` / `A` text, one number or a `(first, last)` pair.
fn number_range(what: &str, v: Option<&Bound<'_, PyAny>>) -> PyResult<Option<NumberRange>> {
    let Some(v) = v.filter(|v| !v.is_none()) else { return Ok(None) };
    let text = if let Ok(s) = v.extract::<String>() {
        s
    } else if let Ok(n) = v.extract::<i64>() {
        n.to_string()
    } else if let Ok((a, b)) = v.extract::<(i64, i64)>() {
        format!("{a}-{b}")
    } else {
        return Err(PyTypeError::new_err(format!("{what}: expected \"A-B\", a number or a (first, last) pair")));
    };
    NumberRange::parse(what, &text).map(Some).map_err(PyValueError::new_err)
}

fn kind_name(i: &Interpolation) -> &'static str {
    match i {
        Interpolation::Rapid => "rapid",
        Interpolation::Joint => "joint",
        Interpolation::Linear => "linear",
        Interpolation::Circular { .. } => "circular",
        Interpolation::Spline => "spline",
        Interpolation::Helical { .. } => "helical",
    }
}

/// Per motion: position [m], tool axis, joints [rad] (see `PyProgram::rows`).
type TargetRows = (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<[f64; 6]>);

/// A program read from disk with the files it calls: the untouched sources and the motion model.
/// Immutable: `rewrite` returns new texts and `write` writes them.
#[pyclass(frozen, module = "robomach._native", name = "Program")]
#[derive(Debug)]
pub struct PyProgram {
    program: NcProgram,
    /// The main file as given.
    path: PathBuf,
    /// The controller settings it was read with.
    options: NcOptions,
}

/// Read the program at `path` (the dialect by extension; called files beside it) with the
/// controller settings `options` (see `options_from`). Parse errors raise `InputFileError`
/// with file, line and column.
#[pyfunction]
#[pyo3(signature = (path, options=None))]
pub fn read_program(py: Python<'_>, path: PathBuf, options: Option<&Bound<'_, PyAny>>) -> PyResult<PyProgram> {
    let options = options_from(py, options)?;
    let program = py.detach(|| robomach_postproc::nc::registry::read_program(&path, &options)).map_err(|e| to_py_err(py, e))?;
    Ok(PyProgram { program, path, options })
}

impl PyProgram {
    /// The rewritten files as `(file name, text)` pairs back into `SourceFile`s: a name of the
    /// program's files takes that file's name and path (so that `write` can tell unchanged and
    /// in-place files), any other is a new file (a page).
    fn source_files(&self, rewritten: Vec<(String, String)>) -> Vec<SourceFile> {
        rewritten
            .into_iter()
            .map(|(name, text)| match self.program.files.iter().find(|f| file_name_of(f) == name) {
                Some(f) => SourceFile { name: f.name.clone(), path: f.path.clone(), text },
                None => SourceFile { name, path: None, text },
            })
            .collect()
    }

    /// The motion targets as rows: Cartesian position [m] and tool axis (tip toward spindle),
    /// or joints [rad]; NaN where the target is of the other kind.
    fn rows(&self) -> TargetRows {
        let nan3 = [f64::NAN; 3];
        let mut p = Vec::with_capacity(self.program.motions.len());
        let (mut a, mut j) = (Vec::with_capacity(p.capacity()), Vec::with_capacity(p.capacity()));
        for m in &self.program.motions {
            match &m.target {
                Target::Pose { pose, .. } => {
                    let t = pose.translation.vector;
                    let z = pose.rotation * nalgebra::Vector3::z();
                    p.push([t.x, t.y, t.z]);
                    a.push([-z.x, -z.y, -z.z]);
                    j.push([f64::NAN; 6]);
                }
                Target::ToolAxis { position, axis } => {
                    p.push([position.x, position.y, position.z]);
                    a.push([axis.x, axis.y, axis.z]);
                    j.push([f64::NAN; 6]);
                }
                Target::Joints(q) => {
                    p.push(nan3);
                    a.push(nan3);
                    j.push(std::array::from_fn(|i| q[i]));
                }
            }
        }
        (p, a, j)
    }
}

fn rows_array<'py, const N: usize>(py: Python<'py>, rows: &[[f64; N]]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    PyArray1::from_vec(py, flat).reshape([rows.len(), N])
}

#[pymethods]
impl PyProgram {
    /// The dialect, as `robomach rewrite` prints it: "Inform", "Krl", "Rapid", "FanucLs",
    /// "Gcode" or "AptCldata".
    #[getter]
    fn dialect(&self) -> String {
        format!("{:?}", self.program.dialect)
    }

    /// The main file as given to `read_program`.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// The source files, main file first: `(name, path)` pairs (`name` as in diagnostics).
    #[getter]
    fn files<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let items: Vec<(String, Option<PathBuf>)> = self.program.files.iter().map(|f| (f.name.clone(), f.path.clone())).collect();
        PyList::new(py, items)
    }

    /// The exact text of each source file, in the order of `files`.
    #[getter]
    fn texts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, self.program.files.iter().map(|f| f.text.as_str()))
    }

    /// Number of motions (called programs inlined in call order).
    #[getter]
    fn motion_count(&self) -> usize {
        self.program.motions.len()
    }

    fn __len__(&self) -> usize {
        self.program.motions.len()
    }

    /// The reader's warnings (things ignored or assumed), as dicts like `RobomachError.diagnostics`.
    #[getter]
    fn warnings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        crate::errors::diagnostic_list(py, &self.program.warnings)
    }

    /// Interpolation of each motion, shape (M,) str: "rapid", "joint", "linear", "circular",
    /// "spline" or "helical".
    #[getter]
    fn kinds<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let names: Vec<&str> = self.program.motions.iter().map(|m| kind_name(&m.interpolation)).collect();
        py.import("numpy")?.getattr("array")?.call1((names, "U8"))
    }

    /// Tool-tip target of each motion [m] in its frame (the motion's user / work-object frame,
    /// the part frame for CAM exports), shape (M, 3); NaN rows for joint targets.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows_array(py, &self.rows().0)
    }

    /// Tool axis of each Cartesian target (unit, from the tip toward the spindle: minus the
    /// tool frame's z axis) in its frame, shape (M, 3); NaN rows for joint targets.
    #[getter]
    fn tool_axes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows_array(py, &self.rows().1)
    }

    /// Joint targets [rad] (controller values), shape (M, 6); NaN rows for Cartesian targets.
    #[getter]
    fn joints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows_array(py, &self.rows().2)
    }

    /// Programmed TCP speed of each motion [m/s], shape (M,); NaN where the speed is not a TCP
    /// speed (rapid, joint fraction, inverse time, duration).
    #[getter]
    fn feeds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(py, self.program.motions.iter().map(|m| if let Feed::Tcp(v) = m.feed { v } else { f64::NAN }))
    }

    /// 1-based line of each motion's statement in its file, shape (M,) int64.
    #[getter]
    fn lines<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_iter(py, self.program.motions.iter().map(|m| m.statement.line as i64))
    }

    /// Index into `files` of each motion's statement, shape (M,) int64.
    #[getter]
    fn file_indices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_iter(py, self.program.motions.iter().map(|m| m.statement.file as i64))
    }

    /// The program with offline edits (`robomach rewrite`), as `(file name, text)` pairs (every
    /// file of the result; file names without directory). `feed_scale` multiplies, or
    /// `feed_mm_min` [mm/min] sets, the feed of the selected cutting motions (`motions`: 1-based
    /// execution order, `lines`: lines of the main file; each "A-B", one number or a pair);
    /// `placement_mm` (x, y, z) [mm] and `rotation_deg` [deg] re-place the workpiece on the
    /// table (needs `job`); `max_lines_per_page` pages the program. `job`: a job file (str or
    /// path-like): robot, cell, controller settings (the program is read again with them if it
    /// was read with others). `program_name`: a new program name or number (the main file is
    /// renamed with it). Each changed or new file gets robomach's header comment. Same rules
    /// and errors as the CLI.
    #[pyo3(signature = (feed_scale=None, feed_mm_min=None, motions=None, lines=None, placement_mm=None, rotation_deg=None, max_lines_per_page=None, job=None, program_name=None))]
    #[allow(clippy::too_many_arguments)]
    fn rewrite(
        &self,
        py: Python<'_>,
        feed_scale: Option<f64>,
        feed_mm_min: Option<f64>,
        motions: Option<&Bound<'_, PyAny>>,
        lines: Option<&Bound<'_, PyAny>>,
        placement_mm: Option<[f64; 3]>,
        rotation_deg: Option<f64>,
        max_lines_per_page: Option<usize>,
        job: Option<PathBuf>,
        program_name: Option<String>,
    ) -> PyResult<Vec<(String, String)>> {
        let edits = RewriteEdits {
            feed_scale,
            feed_mm_min,
            motions: number_range("motions", motions)?,
            lines: number_range("lines", lines)?,
            placement_mm,
            rotation_deg,
            max_lines_per_page,
        };
        edits.validate().map_err(PyValueError::new_err)?;
        let job = job.map(|p| load_job_file(py, &p)).transpose()?;
        let options = job.as_ref().map_or_else(|| self.options.clone(), |j| j.nc_options.clone());
        let files = py.detach(|| -> Result<Vec<SourceFile>, Box<Failure>> {
            let reread;
            let program = if options == self.options {
                &self.program
            } else {
                reread = robomach_postproc::nc::registry::read_program(&self.path, &options)
                    .map_err(|e| Box::new(Failure::from(e)))?;
                &reread
            };
            let mut e = rewrite_edits(program, &self.path, job.as_ref(), &options, &edits)
                .map_err(|m| Box::new(Failure::other(m, None)))?;
            let label = rewrite_label(&edits, &e.edits, program_name);
            label.make_room(program.dialect, &mut e.edits).map_err(|m| Box::new(Failure::other(m, None)))?;
            let files = rewrite_program(program, &e.edits, &options).map_err(|d| Box::new(Failure::from(d)))?;
            label_program(program.dialect, &program.files, files, &label).map_err(|m| Box::new(Failure::other(m, None)))
        });
        let files = files.map_err(|e| to_py_err(py, *e))?;
        Ok(files.iter().map(|f| (file_name_of(f), f.text.clone())).collect())
    }

    /// Write `rewritten` (the `(file name, text)` pairs of `rewrite`) with the CLI's policy: to
    /// `out` (a file for a one-file result, else a directory, created if missing; never one of
    /// the program's own files), or with `in_place=True` over the originals, each backed up
    /// first (`<file>.bak`, `.bak.1`, ...; only changed files are written; each keeps its mode
    /// and owner; a read-only file only with `force=True`). Returns one `(path, changed, backup)`
    /// per file written (atomically).
    #[pyo3(signature = (rewritten, out=None, in_place=false, force=false))]
    fn write(
        &self,
        py: Python<'_>,
        rewritten: Vec<(String, String)>,
        out: Option<PathBuf>,
        in_place: bool,
        force: bool,
    ) -> PyResult<Vec<(PathBuf, bool, Option<PathBuf>)>> {
        let destination = match (&out, in_place) {
            (Some(_), true) => return Err(PyValueError::new_err("out and in_place=True: expected one of them")),
            (Some(o), false) => Destination::Output(o),
            (None, true) => Destination::InPlace { force },
            (None, false) => {
                return Err(PyValueError::new_err(format!(
                    "{}: expected out (a new file or directory) or in_place=True (overwrites the program, keeping a .bak backup)",
                    self.path.display()
                )));
            }
        };
        let files = self.source_files(rewritten);
        let written = py.detach(|| write_rewritten(&self.program, &files, destination));
        let written = written.map_err(|m| to_py_err(py, Failure::other(m, None)))?;
        Ok(written.into_iter().map(|w| (w.path, w.changed, w.backup)).collect())
    }

    fn __repr__(&self) -> String {
        format!(
            "Program({:?}, dialect={:?}, motions={}, files={})",
            self.path.display().to_string(),
            self.program.dialect,
            self.program.motions.len(),
            self.program.files.len()
        )
    }
}
