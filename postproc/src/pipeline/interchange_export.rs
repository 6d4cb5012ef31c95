//! `robomach export-excel`: a program of any dialect plus a job's settings (robot, cell, tool,
//! material, one operation's cutting conditions) -> the Excel interchange workbook of the
//! published workflow ([`crate::inputs::excel_interchange`], `docs/nc-formats.md` section 7);
//! written by [`crate::outputs::interchange_workbook`].
//!
//! The program is read and simulated exactly as by `simulate` ([`build_toolpath`],
//! [`simulate_toolpath`]): toolpath in the part frame, IK along the path, milling forces, and the
//! quasi-static deviation. Written per toolpath point:
//! - sheet `process` (the published layout, read back by
//!   [`read_interchange`](crate::inputs::excel_interchange::read_interchange)): `time [s]`, the six
//!   controller joint angles `S..T [deg]` and the mean cutting force on the tool over a tooth
//!   period in the robot base `Fx Fy Fz [N]`. The time advances along feed moves at their feed
//!   (`ds / v`); rapid and joint moves take no time (their duration depends on the controller).
//!   Points without an IK solution are left out (counted in the warnings).
//! - sheet `deviation` (added for the user; the reader ignores it): the same time, the
//!   predicted tool deviation in the robot base (period mean) `dx dy dz [mm]`, `|d| [mm]`, and
//!   the source motion and line of each row.
//!
//! Simulating the written `process` sheet gives the same deviations as simulating the program
//! (the forces are the ones the deviations were computed with).

use crate::inputs::excel_interchange::InterchangeTable;
use crate::inputs::job::{Job, Operation};
use crate::inputs::job_inputs::{JobInputs, OperationInput};
use crate::pipeline::simulate::{Simulation, simulate_toolpath};
use crate::pipeline::toolpath::build_toolpath;
use crate::pipeline::{NoProgress, RunError};
use robomach::toolpath::{ClPoint, MotionKind};
use std::path::Path;

/// The interchange rows of a simulated toolpath: for every point with joint values, the time
/// along the path at `feed` (per point, m/s), its joint angles and mean base-frame force; and the
/// indices of the points written. `sim.points[i]` belongs to `points[i]`.
pub fn interchange_from_simulation(points: &[ClPoint], feed: &[f64], sim: &Simulation) -> (InterchangeTable, Vec<usize>) {
    let mut t = InterchangeTable::default();
    let mut rows = Vec::new();
    let mut time = 0.0;
    for (i, d) in sim.points.iter().enumerate().take(points.len().min(feed.len())) {
        if i > 0 && points[i].kind == MotionKind::Feed && feed[i] > 0.0 {
            time += (points[i].position - points[i - 1].position).norm() / feed[i];
        }
        if !d.q.iter().all(|v| v.is_finite()) {
            continue;
        }
        t.time.push(time);
        t.q.push(d.q);
        t.force.push(d.force_base.mean);
        rows.push(i);
    }
    (t, rows)
}

/// An exported program.
#[derive(Debug, Clone)]
pub struct ExcelExport {
    /// The `process` rows.
    pub table: InterchangeTable,
    /// Index into `simulation.points` of each row.
    pub rows: Vec<usize>,
    /// The simulation the rows come from.
    pub simulation: Simulation,
}

/// Simulate the program read from `program` (`input`) with the settings of `job` and its
/// operation `operation` (0-based; the operation's own program is replaced by this one).
pub fn export_program(job: &Job, program: &Path, input: OperationInput, operation: usize) -> Result<ExcelExport, RunError> {
    let Some(op) = job.operations.get(operation) else {
        return Err(RunError(format!(
            "{}: operation {} does not exist: the job has {} operation(s)",
            job.source.display(),
            operation + 1,
            job.operations.len()
        )));
    };
    if matches!(input, OperationInput::Interchange(_)) {
        return Err(already_interchange(program));
    }
    let mut job = job.clone();
    job.operations = vec![Operation { program: program.to_path_buf(), ..op.clone() }];
    let inputs = JobInputs { operations: vec![input], user_links: Vec::new() };
    let toolpath = build_toolpath(&job, &inputs)?;
    let mut simulation = simulate_toolpath(&job, &job.cell, &toolpath, &NoProgress)?;
    let feed: Vec<f64> = toolpath.points.iter().map(|p| p.feed).collect();
    let (table, rows) = interchange_from_simulation(&toolpath.points, &feed, &simulation);
    let dropped = toolpath.points.len() - rows.len();
    if dropped > 0 {
        simulation.warnings.push(format!("{dropped} toolpath points have no IK solution and are not in the interchange"));
    }
    if table.is_empty() {
        return Err(RunError(format!("{}: no reachable toolpath point to export", program.display())));
    }
    Ok(ExcelExport { table, rows, simulation })
}

/// The error for a program that is already an interchange workbook.
pub fn already_interchange(program: &Path) -> RunError {
    RunError(format!("{}: already an Excel interchange workbook: expected a robot program or toolpath", program.display()))
}
