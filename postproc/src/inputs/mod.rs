//! Readers: files -> values. Nothing here computes the model; every error names the file (and,
//! for text formats, the line and column).
//!
//! [`job::Job::load`] reads a job file; [`job_inputs::load_job_inputs`] then reads every file the
//! job names (the operations' programs and workbooks, the user's link meshes), after which the
//! [`pipeline`](crate::pipeline) needs no file.

pub mod cam_settings;
pub mod demo;
pub mod dynamics;
pub mod excel_interchange;
pub mod job;
pub mod job_inputs;
pub mod link_meshes;
pub mod tool_modes;
pub mod urdf;

pub use job::load_job;
pub use job_inputs::{JobInputs, OperationInput, load_job_inputs};
