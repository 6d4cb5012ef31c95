//! `robomach.stiffness_map`, `robomach.modes`, `robomach.frf`: the analyses of one cell or one
//! pose, as numpy arrays, through the functions `robomach stiffness-map`, `robomach modes` and
//! `robomach frf` call: `cli::stiffness_map::{map_inputs, map_grid}` +
//! `pipeline::stiffness::stiffness_map_run`, and `cli::dynamic_model_options::load_pose_model` +
//! `robomach::modal_analysis::modal_analysis` / `pipeline::modal::receptance_sweep`. The
//! computations run with the GIL released. SI units (m, N/m, Hz, m/N).

use crate::errors::{Failure, to_py_err};
use numpy::{Complex64, PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use robomach::modal_analysis::modal_analysis;
use robomach_postproc::cli::dynamic_model_options::{ModelOptions, load_pose_model};
use robomach_postproc::cli::stiffness_map::{map_grid, map_inputs};
use robomach_postproc::outputs::stiffness_map_tables::status_str;
use robomach_postproc::pipeline::NoProgress;
use robomach_postproc::pipeline::modal::{PoseModel, Sweep, receptance_sweep};
use robomach_postproc::pipeline::stiffness::stiffness_map_run;
use std::path::PathBuf;

/// `frf`'s result: frequencies [Hz] and the receptances [m/N].
type FrfResult<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray3<Complex64>>);

fn rows<'py, const N: usize>(py: Python<'py>, it: impl Iterator<Item = [f64; N]>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = it.flatten().collect();
    let n = flat.len() / N;
    PyArray1::from_vec(py, flat).reshape([n, N])
}

fn other(py: Python<'_>, message: String) -> PyErr {
    to_py_err(py, Failure::other(message, None))
}

/// The Eq. 15 stiffness map of the box `box_mm` = (xmin, xmax, ymin, ymax, zmin, zmax) [mm]
/// (table frame) every `spacing_mm` [mm]; robot, cell and path settings from the job file
/// `job_path` (else the GP225 demo cell); `best_spin`: the best of that many rotations about the
/// tool axis per point. Returns a dict: `points` (P, 3) [m] table frame, `points_base` (P, 3) [m]
/// robot base, `stiffness` (P, 3) [N/m] (K_x, K_y, K_z; NaN unless ok), `principal_stiffness`
/// (P, 3) [N/m] (eigen-stiffnesses, ascending), `eq15_inflated` (P, 3) bool (K_i above the
/// largest principal stiffness: d_i near 0, not a stiffness of the arm), `status` (P,) str
/// ("ok", "out_of_limits", "unreachable"), `q` (P, 6) [rad], `spin` (P,) [rad], `counts`
/// (nx, ny, nz) (x fastest), `seconds`.
#[pyfunction]
#[pyo3(signature = (job_path=None, box_mm=(-500.0, 500.0, -500.0, 500.0, 0.0, 500.0), spacing_mm=100.0, best_spin=None))]
pub fn stiffness_map<'py>(
    py: Python<'py>,
    job_path: Option<PathBuf>,
    box_mm: (f64, f64, f64, f64, f64, f64),
    spacing_mm: f64,
    best_spin: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let b = [box_mm.0, box_mm.1, box_mm.2, box_mm.3, box_mm.4, box_mm.5];
    let run = py.detach(|| -> Result<_, String> {
        let (robot, cell, path) = map_inputs(job_path.as_deref())?;
        let grid = map_grid(&b, spacing_mm)?;
        let run = stiffness_map_run(&robot, &cell, &path, &grid, best_spin, &NoProgress)?;
        Ok((grid.counts(), run))
    });
    let (counts, run) = run.map_err(|m| other(py, m))?;
    let p = &run.points;
    let d = PyDict::new(py);
    d.set_item("points", rows(py, p.iter().map(|x| x.position_table.into()))?)?;
    d.set_item("points_base", rows(py, p.iter().map(|x| x.position_base.into()))?)?;
    d.set_item("stiffness", rows(py, p.iter().map(|x| x.stiffness.into()))?)?;
    d.set_item("principal_stiffness", rows(py, p.iter().map(|x| x.principal_stiffness.into()))?)?;
    let inflated: Vec<[bool; 3]> = p.iter().map(|x| [0, 1, 2].map(|i| x.eq15_inflated(i))).collect();
    d.set_item("eq15_inflated", py.import("numpy")?.getattr("array")?.call1((inflated,))?)?;
    let status: Vec<&str> = p.iter().map(|x| status_str(x.status)).collect();
    d.set_item("status", py.import("numpy")?.getattr("array")?.call1((status, "U13"))?)?;
    d.set_item("q", rows(py, p.iter().map(|x| x.q.into()))?)?;
    d.set_item("spin", PyArray1::from_iter(py, p.iter().map(|x| x.spin)))?;
    d.set_item("counts", counts)?;
    d.set_item("seconds", run.seconds)?;
    Ok(d)
}

/// The dynamic model options of `modes` / `frf` (as the CLI's `--job --q-deg --drives
/// --bandwidth-hz --links --link-modes`).
fn model_options(
    job_path: Option<PathBuf>,
    q_deg: [f64; 6],
    links: Option<String>,
    drives: Option<String>,
    bandwidth_hz: Option<f64>,
    link_modes: Option<usize>,
) -> ModelOptions {
    let q: Vec<String> = q_deg.iter().map(f64::to_string).collect();
    ModelOptions { job: job_path, q_deg: q.join(","), drives, bandwidth_hz, links, link_modes }
}

fn description(pm: &PoseModel) -> Vec<String> {
    pm.description.clone()
}

/// Natural frequencies and mode shapes (Eq. 7) of the dynamic model at the controller joint
/// values `q_deg` [deg]: robot, tool and `[dynamics]` from the job file `job_path` (default: the
/// GP225 preset, tool 300 mm), `links` ("rigid" / "flexible"), `drives` ("brakes" /
/// "computed-torque"), `bandwidth_hz` [Hz] and `link_modes` replacing its keys. Returns a dict:
/// `frequencies_hz` (n,) [Hz], `damping_ratios` (n,) [-], `tool_shapes` (n, 3) [m per unit
/// modal amplitude] (robot base), `compliance_share` (n,) [-], `shapes` (n, n) (M-normalised
/// columns), `coordinates` (the n coordinate names), `description` (lines).
#[pyfunction]
#[pyo3(signature = (job_path=None, q_deg=[0.0, 30.0, 0.0, 0.0, -60.0, 0.0], links=None, drives=None, bandwidth_hz=None, link_modes=None))]
pub fn modes<'py>(
    py: Python<'py>,
    job_path: Option<PathBuf>,
    q_deg: [f64; 6],
    links: Option<String>,
    drives: Option<String>,
    bandwidth_hz: Option<f64>,
    link_modes: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = model_options(job_path, q_deg, links, drives, bandwidth_hz, link_modes);
    let r = py.detach(|| -> Result<_, String> {
        let pm = load_pose_model(&opts)?;
        let m = modal_analysis(&pm.model).map_err(|e| e.to_string())?;
        Ok((pm, m))
    });
    let (pm, m) = r.map_err(|e| other(py, e))?;
    let n = m.frequencies_hz.len();
    let d = PyDict::new(py);
    d.set_item("frequencies_hz", PyArray1::from_slice(py, &m.frequencies_hz))?;
    d.set_item("damping_ratios", PyArray1::from_slice(py, &m.damping_ratios))?;
    d.set_item("tool_shapes", rows(py, m.tool_shapes.iter().map(|v| (*v).into()))?)?;
    d.set_item("compliance_share", PyArray1::from_slice(py, &m.compliance_share))?;
    let shapes: Vec<f64> =
        (0..n).flat_map(|j| (0..m.shapes.ncols()).map(move |k| (j, k))).map(|(j, k)| m.shapes[(j, k)]).collect();
    d.set_item("shapes", PyArray1::from_vec(py, shapes).reshape([n, m.shapes.ncols()])?)?;
    d.set_item("coordinates", pm.model.dof_names.clone())?;
    d.set_item("description", description(&pm))?;
    Ok(d)
}

/// The 3x3 tool-point receptance H(f) of the dynamic model at `q_deg` (model options as in
/// `modes`) at `points` frequencies from `f_min_hz` to `f_max_hz` [Hz] (logarithmic spacing
/// with `log`). Returns `(f, H)`: `f` (F,) [Hz], `H` (F, 3, 3) complex [m/N], `H[k, i, j]` the
/// displacement along base axis i per force along base axis j.
#[pyfunction]
#[pyo3(signature = (job_path=None, q_deg=[0.0, 30.0, 0.0, 0.0, -60.0, 0.0], links=None, drives=None, bandwidth_hz=None, link_modes=None, f_min_hz=1.0, f_max_hz=200.0, points=400, log=false))]
#[allow(clippy::too_many_arguments)]
pub fn frf<'py>(
    py: Python<'py>,
    job_path: Option<PathBuf>,
    q_deg: [f64; 6],
    links: Option<String>,
    drives: Option<String>,
    bandwidth_hz: Option<f64>,
    link_modes: Option<usize>,
    f_min_hz: f64,
    f_max_hz: f64,
    points: usize,
    log: bool,
) -> PyResult<FrfResult<'py>> {
    let opts = model_options(job_path, q_deg, links, drives, bandwidth_hz, link_modes);
    let sweep = Sweep { f_min_hz, f_max_hz, points, log };
    let r = py.detach(|| -> Result<_, String> {
        sweep.validate()?;
        let pm = load_pose_model(&opts)?;
        receptance_sweep(&pm, &sweep)
    });
    let (f, h) = r.map_err(|e| other(py, e))?;
    let flat: Vec<Complex64> = h
        .iter()
        .flat_map(|m| (0..3).flat_map(move |i| (0..3).map(move |j| Complex64::new(m[(i, j)].re, m[(i, j)].im))))
        .collect();
    Ok((PyArray1::from_vec(py, f), PyArray1::from_vec(py, flat).reshape([h.len(), 3, 3])?))
}
