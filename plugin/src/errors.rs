//! The Python exception hierarchy and the one mapping of Rust errors onto it.
//!
//! ```text
//! RobomachError(Exception)        file, line, column (None when unknown), message, diagnostics;
//! │                               raised itself for a failed step (pipeline, writer)
//! ├── ModelError                  an invalid or unsupported robot model (core RobotError)
//! └── InputFileError              a user file that cannot be used (reader Diagnostics)
//!     ├── UrdfError               a URDF file (robomach_postproc::inputs::urdf::UrdfError)
//!     └── JobError                a job file (robomach_postproc::inputs::job::JobError)
//! ```
//!
//! Every Rust error becomes a [`Failure`] (`From` impls below) and every `Failure` becomes a
//! Python exception in [`to_py_err`] alone, so the postproc bindings added later only add a
//! `From` impl. `str(exception)` is exactly the text the `robomach` CLI prints on stderr for the
//! same error (see [`cli_text`]); `message` is the bare message of the first error, without place.
//! Bad arguments (shapes, dtypes, values) raise the standard `ValueError` / `TypeError`.

use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use robomach::robot::RobotError;
use robomach_postproc::diagnostics::{Diagnostic, Diagnostics};

pyo3::create_exception!(
    robomach._native,
    RobomachError,
    PyException,
    "Base of every robomach error. Attributes: file, line, column (None when unknown), message (without place), diagnostics (list of dicts for reader errors, else empty). str(e) is what the robomach CLI prints."
);
pyo3::create_exception!(
    robomach._native,
    ModelError,
    RobomachError,
    "An invalid robot model, or one the requested solver does not support."
);
pyo3::create_exception!(
    robomach._native,
    InputFileError,
    RobomachError,
    "A user file (program, job, robot) that cannot be used as written."
);
pyo3::create_exception!(robomach._native, UrdfError, InputFileError, "A URDF robot file that cannot be used.");
pyo3::create_exception!(robomach._native, JobError, InputFileError, "A job file that cannot be used.");

/// Which exception class a [`Failure`] raises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// [`ModelError`].
    Model,
    /// [`InputFileError`].
    InputFile,
    /// `UrdfError`.
    Urdf,
    /// `JobError`.
    Job,
    /// [`RobomachError`] itself: a failed step that is not about one input file (the pipeline's
    /// and the writers' `String` errors; see [`Failure::other`]).
    Other,
}

/// A Rust error on its way to Python: class, CLI text and place.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    /// Exception class.
    pub kind: Kind,
    /// `str(exception)`: what the CLI prints (see [`cli_text`]).
    pub text: String,
    /// The bare message of the (first) error.
    pub message: String,
    /// File the error is in, if any.
    pub file: Option<String>,
    /// 1-based line, if known.
    pub line: Option<usize>,
    /// 1-based column (chars), if known.
    pub column: Option<usize>,
    /// Every diagnostic of a reader error (errors and warnings), in order.
    pub diagnostics: Vec<Diagnostic>,
}

/// The text the `robomach` CLI prints for an error whose `Display` is `display`: it is printed
/// as is when it carries its own `: error:` label (reader diagnostics), else after `error: `
/// (mirrors `postproc/src/main.rs`).
pub fn cli_text(display: &str) -> String {
    if display.contains(": error:") { display.to_owned() } else { format!("error: {display}") }
}

impl Failure {
    /// A [`Kind::Other`] failure from the message a pipeline step or writer returned (what the
    /// CLI prints after `error: `), optionally naming the file it is about.
    pub fn other(message: impl Into<String>, file: Option<String>) -> Self {
        let message = message.into();
        Failure { kind: Kind::Other, text: cli_text(&message), message, file, line: None, column: None, diagnostics: Vec::new() }
    }
}

fn positive(v: usize) -> Option<usize> {
    (v > 0).then_some(v)
}

impl From<RobotError> for Failure {
    fn from(e: RobotError) -> Self {
        Failure {
            kind: Kind::Model,
            text: cli_text(&e.to_string()),
            message: e.0,
            file: None,
            line: None,
            column: None,
            diagnostics: Vec::new(),
        }
    }
}

impl From<&Diagnostics> for Failure {
    /// Place and message of the first error (else the first diagnostic).
    fn from(d: &Diagnostics) -> Self {
        let first = d.0.iter().find(|x| x.is_error()).or_else(|| d.0.first());
        Failure {
            kind: Kind::InputFile,
            text: cli_text(&d.to_string()),
            message: first.map(|x| x.message.clone()).unwrap_or_default(),
            file: first.map(|x| x.file.clone()),
            line: first.and_then(|x| positive(x.line)),
            column: first.and_then(|x| positive(x.column)),
            diagnostics: d.0.clone(),
        }
    }
}

impl From<Diagnostics> for Failure {
    fn from(d: Diagnostics) -> Self {
        Failure::from(&d)
    }
}

impl From<robomach_postproc::inputs::urdf::UrdfError> for Failure {
    fn from(e: robomach_postproc::inputs::urdf::UrdfError) -> Self {
        Failure {
            kind: Kind::Urdf,
            text: cli_text(&e.to_string()),
            message: e.message.clone(),
            file: Some(e.file.clone()),
            line: e.pos.map(|p| p.0 as usize),
            column: e.pos.map(|p| p.1 as usize),
            diagnostics: Vec::new(),
        }
    }
}

impl From<robomach_postproc::inputs::job::JobError> for Failure {
    fn from(e: robomach_postproc::inputs::job::JobError) -> Self {
        Failure {
            kind: Kind::Job,
            text: cli_text(&e.to_string()),
            message: e.message.clone(),
            file: Some(e.file.display().to_string()),
            line: e.position.map(|p| p.0),
            column: e.position.map(|p| p.1),
            diagnostics: Vec::new(),
        }
    }
}

impl From<robomach_postproc::pipeline::RunError> for Failure {
    fn from(e: robomach_postproc::pipeline::RunError) -> Self {
        Failure {
            kind: Kind::Other,
            text: cli_text(&e.0),
            message: e.0,
            file: None,
            line: None,
            column: None,
            diagnostics: Vec::new(),
        }
    }
}

impl From<robomach_postproc::inputs::job_inputs::InputError> for Failure {
    /// A program's reader diagnostics keep their file, line and column; an unreadable or
    /// unknown file names the file; workbooks name the file (cell in the message).
    fn from(e: robomach_postproc::inputs::job_inputs::InputError) -> Self {
        use robomach_postproc::inputs::job_inputs::InputError;
        use robomach_postproc::nc::registry::ProgramReadError;
        let text = cli_text(&e.to_string());
        let file_error = |file: String, message: String| Failure {
            kind: Kind::InputFile,
            text: text.clone(),
            message,
            file: Some(file),
            line: None,
            column: None,
            diagnostics: Vec::new(),
        };
        match e {
            InputError::Program(ProgramReadError::Parse(d)) => Failure::from(&d),
            InputError::Program(ProgramReadError::Io(p, err)) => {
                file_error(p.display().to_string(), format!("cannot read: {err}"))
            }
            InputError::Program(ProgramReadError::UnknownDialect(p)) => {
                let m = ProgramReadError::UnknownDialect(p.clone()).to_string();
                let m = m.strip_prefix(&format!("{}: ", p.display())).unwrap_or(&m).to_string();
                file_error(p.display().to_string(), m)
            }
            InputError::Interchange(x) => file_error(x.path.display().to_string(), x.message.clone()),
            InputError::Link(m) => {
                Failure { kind: Kind::InputFile, text, message: m, file: None, line: None, column: None, diagnostics: Vec::new() }
            }
        }
    }
}

/// The one mapping of a [`Failure`] to a Python exception (class by [`Kind`], attributes set).
pub fn to_py_err(py: Python<'_>, f: impl Into<Failure>) -> PyErr {
    let f = f.into();
    let err = match f.kind {
        Kind::Model => ModelError::new_err(f.text.clone()),
        Kind::InputFile => InputFileError::new_err(f.text.clone()),
        Kind::Urdf => UrdfError::new_err(f.text.clone()),
        Kind::Job => JobError::new_err(f.text.clone()),
        Kind::Other => RobomachError::new_err(f.text.clone()),
    };
    if let Err(e) = set_attributes(py, &err, &f) {
        return e;
    }
    err
}

fn set_attributes(py: Python<'_>, err: &PyErr, f: &Failure) -> PyResult<()> {
    let v = err.value(py);
    v.setattr("file", f.file.clone())?;
    v.setattr("line", f.line)?;
    v.setattr("column", f.column)?;
    v.setattr("message", f.message.clone())?;
    v.setattr("diagnostics", diagnostic_list(py, &f.diagnostics)?)?;
    Ok(())
}

/// Reader diagnostics as Python dicts: file, line, column (None when unknown), severity
/// ("error" / "warning"), message, line_text (the `diagnostics` attribute, program warnings).
pub fn diagnostic_list<'py>(py: Python<'py>, diagnostics: &[Diagnostic]) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for d in diagnostics {
        let item = PyDict::new(py);
        item.set_item("file", &d.file)?;
        item.set_item("line", positive(d.line))?;
        item.set_item("column", positive(d.column))?;
        item.set_item("severity", d.severity.to_string())?;
        item.set_item("message", &d.message)?;
        item.set_item("line_text", &d.line_text)?;
        list.append(item)?;
    }
    Ok(list)
}

/// Register the exception classes in the module, with class-level defaults (so that an
/// exception raised from Python code has the attributes too).
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let base = py.get_type::<RobomachError>();
    base.setattr("file", py.None())?;
    base.setattr("line", py.None())?;
    base.setattr("column", py.None())?;
    base.setattr("message", "")?;
    base.setattr("diagnostics", ())?;
    m.add("RobomachError", base)?;
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add("InputFileError", py.get_type::<InputFileError>())?;
    m.add("UrdfError", py.get_type::<UrdfError>())?;
    m.add("JobError", py.get_type::<JobError>())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use robomach_postproc::diagnostics::Severity;

    #[test]
    fn diagnostics_keep_place_and_cli_text() {
        let d = Diagnostics(vec![
            Diagnostic::warning("part.nc", 3, 1, "G0 X0", "ignored"),
            Diagnostic::error("part.nc", 12, 8, "G1 X10 Y?", "expected a number after 'Y'"),
        ]);
        let f = Failure::from(&d);
        assert_eq!(f.kind, Kind::InputFile);
        assert_eq!((f.file.as_deref(), f.line, f.column), (Some("part.nc"), Some(12), Some(8)));
        assert_eq!(f.message, "expected a number after 'Y'");
        assert_eq!(f.text, d.to_string(), "reader diagnostics carry their own label");
        assert!(f.text.starts_with("part.nc:3:1: warning: ignored"));
        assert_eq!(f.diagnostics[0].severity, Severity::Warning);
    }

    #[test]
    fn model_and_place_less_errors() {
        let f = Failure::from(RobotError("joint 2 (L): stiffness must be > 0 N m/rad, got 0".into()));
        assert_eq!(f.text, "error: joint 2 (L): stiffness must be > 0 N m/rad, got 0");
        assert_eq!((f.file, f.line, f.column), (None, None, None));
        let d = Diagnostics(vec![Diagnostic::error("job.toml", 0, 0, "", "bad option")]);
        let f = Failure::from(d);
        assert_eq!((f.line, f.column), (None, None));
        assert_eq!(f.text, "job.toml: error: bad option\n\n1 error");
    }

    #[test]
    fn input_and_run_errors_name_the_file() {
        use robomach_postproc::inputs::job_inputs::InputError;
        use robomach_postproc::nc::registry::ProgramReadError;
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let f = Failure::from(InputError::Program(ProgramReadError::Io("a/p.nc".into(), io)));
        assert_eq!((f.kind, f.file.as_deref(), f.line), (Kind::InputFile, Some("a/p.nc"), None));
        assert_eq!(f.text, "error: a/p.nc: cannot read: gone");
        assert_eq!(f.message, "cannot read: gone");
        let d = Diagnostics(vec![Diagnostic::error("p.nc", 4, 9, "G1 X10 Y?", "expected a number")]);
        let f = Failure::from(InputError::Program(ProgramReadError::Parse(d)));
        assert_eq!((f.file.as_deref(), f.line, f.column), (Some("p.nc"), Some(4), Some(9)));
        let f = Failure::from(robomach_postproc::pipeline::RunError("job.toml: no toolpath".into()));
        assert_eq!((f.kind, f.text.as_str(), f.file), (Kind::Other, "error: job.toml: no toolpath", None));
    }
}
