//! # robomach-python: the `robomach._native` extension module
//!
//! Thin pyo3 bindings of the robomach core (`native/`): every method converts numpy arguments,
//! releases the GIL and runs a loop of [`kernels`] (pure Rust, parallel over large batches).
//! SI units throughout (m, rad, N, s). Built by maturin as an abi3 wheel (`plugin/pyproject.toml`);
//! the Python package around it is `plugin/python/robomach/`.
//!
//! Layout: [`robot`] (`Robot`), [`errors`] (the exception hierarchy and the one mapping of Rust
//! errors onto it), [`arrays`] (numpy argument handling), [`kernels`] (the vectorized loops).
//! The postproc bindings call the functions of `robomach_postproc` the CLI's commands call, in
//! the same order: [`job`] (`Job`: the job file and its programs read once), [`simulation`]
//! (`simulate`, `Simulation`, `write_simulation_outputs`), [`optimization`] (`optimize`,
//! `Optimization`, `write_optimize_outputs`), [`progress`] (a Python callback as the pipeline's
//! progress), [`programs`] (`read_program`, `Program`: read, rewrite, write), [`interchange`]
//! (the Excel interchange), [`analysis`] (`stiffness_map`, `modes`, `frf`), [`planner`]
//! (`plan_speeds`, the RoboDK adapter's feed schedule). Their errors go through
//! `errors::to_py_err`.

pub mod analysis;
pub mod arrays;
pub mod errors;
pub mod interchange;
pub mod job;
pub mod kernels;
pub mod optimization;
pub mod planner;
pub mod programs;
pub mod progress;
pub mod robot;
pub mod simulation;

use pyo3::prelude::*;
use robomach_postproc::diagnostics::{Diagnostic, Diagnostics, Severity};

/// The exception (returned, not raised) a reader's diagnostics map to: for testing the mapping from Python until
/// the readers are bound. Each entry: `(file, line, column, line_text, message, is_error)`.
#[pyfunction]
fn _diagnostics_error_for_tests(py: Python<'_>, entries: Vec<(String, usize, usize, String, String, bool)>) -> PyErr {
    let d = Diagnostics(
        entries
            .into_iter()
            .map(|(file, line, column, text, message, is_error)| {
                let severity = if is_error { Severity::Error } else { Severity::Warning };
                Diagnostic::new(severity, &file, line, column, &text, message)
            })
            .collect(),
    );
    errors::to_py_err(py, d)
}

/// The extension module.
#[pymodule]
#[pyo3(name = "_native")]
fn native_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<robot::PyRobot>()?;
    m.add_function(wrap_pyfunction!(robot::_robot_from_json, m)?)?;
    m.add_function(wrap_pyfunction!(_diagnostics_error_for_tests, m)?)?;
    m.add_class::<programs::PyProgram>()?;
    m.add_function(wrap_pyfunction!(programs::read_program, m)?)?;
    m.add_function(wrap_pyfunction!(interchange::read_interchange, m)?)?;
    m.add_function(wrap_pyfunction!(interchange::write_interchange, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::stiffness_map, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::modes, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::frf, m)?)?;
    m.add_function(wrap_pyfunction!(planner::plan_speeds, m)?)?;
    m.add("IK_BRANCH_LABELS", robot::branch_labels(m.py())?)?;
    m.add("PARALLEL_MIN_POSES", kernels::PARALLEL_MIN_POSES)?;
    m.add_class::<job::PyJob>()?;
    m.add_class::<simulation::PySimulation>()?;
    m.add_class::<optimization::PyOptimization>()?;
    m.add_function(wrap_pyfunction!(job::_job_from_text, m)?)?;
    m.add_function(wrap_pyfunction!(simulation::_simulation_from_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(optimization::_optimization_from_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(simulation::simulate_job, m)?)?;
    m.add_function(wrap_pyfunction!(simulation::write_simulation_outputs, m)?)?;
    m.add_function(wrap_pyfunction!(optimization::optimize_job, m)?)?;
    m.add_function(wrap_pyfunction!(optimization::write_optimize_outputs, m)?)?;
    m.add("STATUS_NAMES", pyo3::types::PyTuple::new(m.py(), simulation::STATUS_NAMES)?)?;
    errors::register(m)?;
    Ok(())
}
