//! `robomach.plan_speeds`: the Digital-Model feed schedule of a path recorded move by move (the
//! RoboDK adapter's planner, `robomach.robodk_post.digital_model_planner`), through
//! `robomach_postproc::pipeline::path_schedule::schedule_path` with the job of
//! `inputs::cam_settings` (`find_settings` + `load_cam_job`, as `robomach cam` takes it), whose
//! table is the RoboDK reference frame. Units at this edge are RoboDK's: mm, mm/s.

use crate::arrays::float_array;
use crate::errors::{Failure, Kind, to_py_err};
use crate::kernels::read_pose;
use numpy::{PyArray1, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use robomach::cell::{Placement, RotaryTable};
use robomach::deviation::DeviationSummary;
use robomach::robot::Frame;
use robomach_postproc::inputs::cam_settings::{SettingsSource, find_settings, load_cam_job};
use robomach_postproc::pipeline::path_schedule::{PathMove, schedule_path};
use std::path::PathBuf;

/// The program file name the settings are looked up for in `program_dir` (`find_settings` looks
/// beside it and one folder up) and that the job's operation names.
pub const ROBODK_PROGRAM: &str = "robodk-program";

/// A (4, 4) pose [mm] as a frame [m], if it is a rigid transform.
fn pose_mm(what: &str, obj: &Bound<'_, PyAny>) -> PyResult<Frame> {
    let a = float_array(obj)?;
    if a.shape() != [4, 4] {
        return Err(PyValueError::new_err(format!("{what}: expected a (4, 4) pose [mm], got shape {:?}", a.shape())));
    }
    let s = a.as_slice().map_err(|e| PyValueError::new_err(e.to_string()))?;
    let f = read_pose(s).ok_or_else(|| {
        PyValueError::new_err(format!(
            "{what}: not a rigid transform (rotation orthonormal with det +1, last row 0 0 0 1, within 1e-6)"
        ))
    })?;
    Ok(Frame { r: f.r, p: f.p * 1e-3 })
}

fn summary<'py>(py: Python<'py>, s: &DeviationSummary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("points", s.points)?;
    d.set_item("cutting_points", s.cutting_points)?;
    d.set_item("ok", s.ok)?;
    d.set_item("near_singularity", s.near_singularity)?;
    d.set_item("out_of_limits", s.out_of_limits)?;
    d.set_item("unreachable", s.unreachable)?;
    d.set_item("above_tolerance", s.above_tolerance)?;
    d.set_item("max_deviation_mm", s.base.max_norm * 1e3)?;
    d.set_item("mean_deviation_mm", s.base.mean_norm * 1e3)?;
    d.set_item("max_abs_base_mm", <[f64; 3]>::from(s.base.max_abs * 1e3))?;
    d.set_item("max_abs_part_mm", <[f64; 3]>::from(s.part.max_abs * 1e3))?;
    d.set_item("sle_max_abs_mm", s.sle_max_abs * 1e3)?;
    Ok(d)
}

/// The feed schedule of a recorded path. `moves`: one `(pose, speed_mms, cutting)` per move in
/// program order: `pose` the (4, 4) tool pose [mm] in the reference frame (tool z from the
/// spindle toward the tip, as RoboDK's targets), `speed_mms` the programmed speed [mm/s]
/// (ignored for non-cutting moves), `cutting` True for MoveL / MoveC pieces. `frame_mm`: the
/// reference frame's (4, 4) pose [mm] in the robot base; it becomes the job's table (level, no
/// rotation, the workpiece at its origin), so the part frame is the reference frame. The cell's
/// robot and tool, the material, cutting conditions and tolerance come from `settings` (a
/// robomach.toml), else `robomach.toml` in `program_dir` or the folder above, else the
/// documented defaults. Returns a dict: `speeds_mms` (M,) the scheduled speed of each move
/// [mm/s] (NaN for non-cutting moves), `at_minimum_feed` (M,) bool, `before` / `after` the
/// deviation summaries with the programmed / scheduled speeds, `process_time_s` (programmed,
/// scheduled) [s], `tolerance_mm`, `settings` (where they came from), `notes`.
#[pyfunction]
#[pyo3(signature = (moves, frame_mm, settings=None, program_dir=None))]
pub fn plan_speeds<'py>(
    py: Python<'py>,
    moves: Vec<(Bound<'py, PyAny>, f64, bool)>,
    frame_mm: &Bound<'py, PyAny>,
    settings: Option<PathBuf>,
    program_dir: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let frame = pose_mm("frame_mm", frame_mm)?;
    let mut path = Vec::with_capacity(moves.len());
    for (k, (pose, speed_mms, cutting)) in moves.iter().enumerate() {
        let t = pose_mm(&format!("moves[{k}]"), pose)?;
        let z = t.r.column(2).into_owned();
        path.push(PathMove {
            position: t.p,
            tool_axis: -z,
            tool_x: Some(t.r.column(0).into_owned()),
            feed: if *cutting { speed_mms * 1e-3 } else { 0.0 },
            cutting: *cutting,
        });
    }
    let program = program_dir.unwrap_or_else(|| PathBuf::from(".")).join(ROBODK_PROGRAM);
    let source = find_settings(&program, settings.as_deref());
    let mut job = load_cam_job(&program, &source, 0).map_err(|m| {
        let file = match &source {
            SettingsSource::File(p) => Some(p.display().to_string()),
            SettingsSource::Defaults => None,
        };
        to_py_err(py, Failure { kind: Kind::Job, ..Failure::other(m, file) })
    })?;
    job.cell.table = RotaryTable { pose: frame.to_isometry(), tilt: 0.0, rotation: 0.0 };
    job.cell.placement = Placement::default();
    let s = py.detach(|| schedule_path(&job, &path)).map_err(|e| to_py_err(py, Failure::other(e.0, None)))?;
    let d = PyDict::new(py);
    let speeds = s.speeds.iter().zip(&path).map(|(v, m)| if m.cutting { v * 1e3 } else { f64::NAN });
    d.set_item("speeds_mms", PyArray1::from_iter(py, speeds))?;
    d.set_item("at_minimum_feed", PyArray1::from_slice(py, &s.at_minimum_feed))?;
    d.set_item("before", summary(py, &s.before)?)?;
    d.set_item("after", summary(py, &s.after)?)?;
    d.set_item("process_time_s", s.process_time)?;
    d.set_item("tolerance_mm", job.optimize.upper * 1e3)?;
    d.set_item("settings", source.to_string())?;
    d.set_item("notes", job.notes.clone())?;
    Ok(d)
}
