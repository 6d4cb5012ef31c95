//! # robomach-postproc: file formats, job files, outputs and the robomach CLI
//!
//! The CAM-facing layer around the `robomach` core: it reads job files (TOML), toolpaths
//! (ISO G-code), robots (URDF) and the Excel interchange of the published workflow, runs the
//! core in-process and writes the workbook and CSV outputs. The `robomach` binary and the Python
//! plugin are thin layers over [`cli`] and [`simulate`].
//!
//! Readers of user files report problems as [`diagnostics::Diagnostics`] (file:line:col, the
//! offending line, what was expected).

pub mod atomic_write;
pub mod cli;
pub mod demo;
pub mod diagnostics;
pub mod excel_export;
pub mod excel_interchange;
pub mod gcode;
pub mod job;
pub mod nc;
pub mod optimize;
pub mod progress;
pub mod results_output;
pub mod simulate;
pub mod stiffness_map_output;
pub mod urdf;
