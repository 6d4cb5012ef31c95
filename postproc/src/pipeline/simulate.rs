//! The quasi-static Digital-Model along a job's toolpath (`docs/model.md` Eq. 10-11, robomach
//! core [`robomach::quasi_static`]): poses by IK along the path, milling forces, joint
//! compliance and the tool deviation at every point, summarized against the tolerance. The CLI
//! and the Python plugin both call [`simulate`]; the outputs are written by
//! [`crate::outputs::simulation_files`].

use crate::inputs::job::Job;
use crate::inputs::job_inputs::JobInputs;
use crate::pipeline::toolpath::{JobToolpath, build_toolpath, check_joint_targets};
use crate::pipeline::{Progress, RunError};
use robomach::deviation::{DeviationSummary, PointDeviation};
use robomach::quasi_static::{DeviationModel, deviations, deviations_for_joint_series, poses_along_path, summarize};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// The result of a quasi-static simulation (serde: the Python plugin pickles it).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Simulation {
    /// Per-point predictions, in toolpath order over all operations.
    pub points: Vec<PointDeviation>,
    /// The max/mean table.
    pub summary: DeviationSummary,
    /// Reader warnings and model notes for the outputs.
    pub warnings: Vec<String>,
    /// Wall-clock seconds of the model stages (IK + deviations).
    pub model_seconds: f64,
    /// The programmed feed at each point [m/s] and the machining time of the feed moves [s],
    /// when every point comes from a toolpath (Excel-interchange rows carry no feed).
    pub feed: Option<Vec<f64>>,
    pub process_time: Option<f64>,
}

/// Run the quasi-static Digital-Model for every operation of `job` (its files read into `inputs`).
pub fn simulate(job: &Job, inputs: &JobInputs, progress: &dyn Progress) -> Result<Simulation, RunError> {
    let toolpath = build_toolpath(job, inputs)?;
    simulate_toolpath(job, &job.cell, &toolpath, progress)
}

/// Run the quasi-static Digital-Model on a built toolpath in `cell` (the job's or a re-placed one).
pub fn simulate_toolpath(
    job: &Job,
    cell: &robomach::cell::Cell,
    toolpath: &JobToolpath,
    progress: &dyn Progress,
) -> Result<Simulation, RunError> {
    let model = DeviationModel::new(&job.robot, cell).map_err(|e| RunError(format!("robot model: {e}")))?;
    let t0 = Instant::now();
    let mut warnings = toolpath.warnings.clone();
    let (points, forces) = (&toolpath.points, &toolpath.operations);
    if let Some(d) = job.table_diameter {
        let r = robomach::placement::footprint_radius(points, &cell.placement);
        if r > d / 2.0 {
            warnings.push(format!(
                "the part's footprint reaches {:.1} mm from the table axis: it overhangs the {:.0} mm table plate ([placement], [table] diameter_mm)",
                r * 1e3,
                d * 1e3
            ));
        }
    }
    let mut series: Vec<PointDeviation> = Vec::new();
    for (i, table) in &toolpath.joint_series {
        // Joint angles and forces given: one quasi-static point per row.
        let mut d = deviations_for_joint_series(&model, &table.q, &table.force, &job.path.singularity, job.path.limit_margin);
        for p in &mut d {
            p.operation = *i;
        }
        series.extend(d);
    }
    let poses = poses_along_path(&model, points, &job.path);
    if cell == &job.cell {
        // Joint targets do not move with a re-placed cell: checked in the job's own.
        check_joint_targets(toolpath, &poses)?;
    }
    let bar = progress.start("deviation", points.len());
    let mut all = deviations(&model, points, &poses, forces, &|done, total| bar.update(done, total));
    bar.finish();
    let model_seconds = t0.elapsed().as_secs_f64();
    let offset = all.len();
    for (k, p) in series.iter_mut().enumerate() {
        p.index = offset + k;
    }
    all.extend(series);
    let summary = summarize(&all, job.tolerance, job.tolerance_metric);
    if summary.unreachable + summary.out_of_limits > 0 {
        warnings.push(format!(
            "{} points unreachable and {} out of joint limits: see the status column",
            summary.unreachable, summary.out_of_limits
        ));
    }
    if summary.near_singularity > 0 {
        warnings.push(format!(
            "{} points near a singularity (wrist, elbow or shoulder thresholds of [path.singularity])",
            summary.near_singularity
        ));
    }
    let (feed, process_time) = if toolpath.joint_series.is_empty() {
        let feed: Vec<f64> = points.iter().map(|p| p.feed).collect();
        let t = robomach::feed_schedule::process_time(points, &feed);
        (Some(feed), Some(t))
    } else {
        (None, None)
    };
    Ok(Simulation { points: all, summary, warnings, model_seconds, feed, process_time })
}
