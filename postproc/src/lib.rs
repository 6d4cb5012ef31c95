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
pub mod dynamic_model;
pub mod dynamic_simulation;
pub mod excel_export;
pub mod excel_interchange;
pub mod html_report;
pub mod job;
pub mod link_meshes;
pub mod modal_output;
pub mod nc;
pub mod optimize;
pub mod program_rewrite;
pub mod progress;
pub mod report_data;
pub mod results_output;
pub mod rewrite_command;
pub mod simulate;
pub mod stiffness_map_output;
pub mod svg_plot;
pub mod urdf;
pub mod workbook_charts;
