//! Every file a job names, read into values: each operation's program (any dialect, through
//! [`crate::nc`]) or Excel-interchange workbook, and the files of the user's own links
//! (`[[dynamics.link]]`: Gmsh meshes or saved superelements). After [`load_job_inputs`] the
//! [`pipeline`](crate::pipeline) needs no file: the CLI, the Python plugin and the CAM adapters
//! read once and run the pipeline on the values.

use crate::inputs::dynamics::{DynamicsSettings, UserLinkSource};
use crate::inputs::excel_interchange::{InterchangeError, InterchangeTable, read_interchange};
use crate::inputs::job::Job;
use crate::inputs::link_meshes::{load_superelement, read_link_mesh};
use crate::nc::registry::{ProgramReadError, read_program};
use crate::nc::{NcOptions, NcProgram};
use robomach::craig_bampton::{LinkModel, Superelement};
use std::path::Path;

/// What one operation machines: a program of a dialect, or the joint-space rows of an
/// Excel-interchange workbook.
#[derive(Debug, Clone)]
pub enum OperationInput {
    /// A robot program or toolpath (INFORM, KRL, RAPID, Fanuc LS, G-code, APT), with its files.
    Program(Box<NcProgram>),
    /// Time, joint angles and forces per row (the published workflow's workbook).
    Interchange(InterchangeTable),
}

/// A user link's file as read (index-aligned with `DynamicsSettings::user_links`).
#[derive(Debug, Clone)]
pub enum UserLinkData {
    /// A meshed link (metres, interfaces at the given positions or the group centroids), to be
    /// reduced by Craig-Bampton.
    Mesh(Box<LinkModel>),
    /// A saved superelement.
    Superelement(Box<Superelement>),
}

/// The contents of every file a job names.
#[derive(Debug, Clone)]
pub struct JobInputs {
    /// One per `[[operation]]`, in order.
    pub operations: Vec<OperationInput>,
    /// One per `[[dynamics.link]]`, in order.
    pub user_links: Vec<UserLinkData>,
}

/// Why a job's file could not be read (the message names the file, and for text formats the
/// line and column).
#[derive(Debug)]
pub enum InputError {
    /// A program: unreadable, of no known dialect, or with syntax errors.
    Program(ProgramReadError),
    /// An Excel-interchange workbook.
    Interchange(InterchangeError),
    /// A user link's mesh or superelement.
    Link(String),
}

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            InputError::Program(e) => write!(f, "{e}"),
            InputError::Interchange(e) => write!(f, "{e}"),
            InputError::Link(e) => f.write_str(e),
        }
    }
}
impl std::error::Error for InputError {}

impl From<InputError> for String {
    fn from(e: InputError) -> String {
        e.to_string()
    }
}

/// Whether a program path is an Excel-interchange workbook (by extension).
pub fn is_interchange(path: &Path) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("xlsx") || e.eq_ignore_ascii_case("xlsm"))
}

/// Reads one operation's file: a workbook by its extension, else a program of the dialect its
/// extension or content names (called files are read beside it).
pub fn load_operation(path: &Path, options: &NcOptions) -> Result<OperationInput, InputError> {
    if is_interchange(path) {
        return read_interchange(path).map(OperationInput::Interchange).map_err(InputError::Interchange);
    }
    read_program(path, options).map(|p| OperationInput::Program(Box::new(p))).map_err(InputError::Program)
}

/// Reads the files of the user links of `settings` (meshes and superelements); errors name the file.
pub fn load_user_links(settings: &DynamicsSettings) -> Result<Vec<UserLinkData>, InputError> {
    settings
        .user_links
        .iter()
        .map(|u| match &u.source {
            UserLinkSource::Mesh { path, settings } => read_link_mesh(path, settings).map(|m| UserLinkData::Mesh(Box::new(m))),
            UserLinkSource::Superelement(path) => load_superelement(path).map(|s| UserLinkData::Superelement(Box::new(s))),
        })
        .collect::<Result<_, _>>()
        .map_err(InputError::Link)
}

/// Reads every file `job` names: the operations' programs and workbooks, and the user links'
/// files when the job has `[[dynamics.link]]` entries.
pub fn load_job_inputs(job: &Job) -> Result<JobInputs, InputError> {
    let operations =
        job.operations.iter().map(|op| load_operation(&op.program, &job.nc_options)).collect::<Result<Vec<_>, _>>()?;
    Ok(JobInputs { operations, user_links: load_user_links(&job.dynamics)? })
}
