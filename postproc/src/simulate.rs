//! The `simulate` job: read each operation's program, run the quasi-static Digital-Model
//! (robomach core) in-process, and write the outputs. The CLI and the Python plugin both call
//! [`simulate`] and [`write_outputs`]; nothing here computes physics itself.

use crate::excel_interchange::read_interchange;
use crate::job::Job;
use crate::nc::motion_toolpath::{ToolpathContext, motions_to_toolpath};
use crate::nc::registry::read_program;
use crate::progress::DelayedProgress;
use crate::results_output::{RunInfo, write_deviation_csv, write_deviation_workbook, write_summary_csv};
use robomach::deviation::{DeviationSummary, PointDeviation};
use robomach::milling_forces::{CuttingConditions, force_history};
use robomach::quasi_static::{
    DeviationModel, OperationForces, deviations, deviations_for_joint_series, poses_along_path, summarize,
};
use robomach::toolpath::{ClPoint, MotionKind, resample};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Error of a run: names the file or the stage that failed.
#[derive(Debug)]
pub struct RunError(pub String);

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for RunError {}

/// The result of a quasi-static simulation.
#[derive(Debug, Clone)]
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

/// Whether a program is the Excel interchange (by extension).
fn is_interchange(path: &Path) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("xlsx") || e.eq_ignore_ascii_case("xlsm"))
}

/// The toolpath of a job: CL points of the programs (all operations, in order) with their
/// cutting models, and the joint-space rows of Excel-interchange operations.
#[derive(Debug, Clone)]
pub struct JobToolpath {
    /// CL points (part frame) of the program operations.
    pub points: Vec<ClPoint>,
    /// Cutting model per operation (`None` for interchange operations).
    pub operations: Vec<Option<OperationForces>>,
    /// Interchange operations: (operation index, table).
    pub joint_series: Vec<(usize, crate::excel_interchange::InterchangeTable)>,
    /// Reader warnings.
    pub warnings: Vec<String>,
}

/// Read every operation's program and build the cutting models (no physics yet).
pub fn build_toolpath(job: &Job) -> Result<JobToolpath, RunError> {
    let mut t = JobToolpath { points: Vec::new(), operations: Vec::new(), joint_series: Vec::new(), warnings: Vec::new() };
    for (i, op) in job.operations.iter().enumerate() {
        if is_interchange(&op.program) {
            let table = read_interchange(&op.program).map_err(|e| RunError(e.to_string()))?;
            t.joint_series.push((i, table));
            t.operations.push(None);
            continue;
        }
        // Every program (robot programs, G-code, APT) through the motion model of its dialect,
        // converted with the robot and the cell.
        let program = read_program(&op.program, &job.nc_options).map_err(|e| RunError(e.to_string()))?;
        t.warnings.extend(program.warnings.iter().map(|w| w.to_string()));
        let chain = robomach::kinematics::Chain::new(&job.robot);
        let ctx = ToolpathContext { chain: &chain, tcp: job.cell.tcp_frame(), part_in_base: job.cell.part_in_base() };
        let mut vertices = motions_to_toolpath(&program, &ctx, job.chord_tolerance).map_err(|e| RunError(e.to_string()))?;
        if let Some(f) = op.feed_override {
            for v in vertices.iter_mut().filter(|v| v.kind == MotionKind::Feed) {
                v.feed = f;
            }
        }
        let nominal_feed = vertices.iter().filter(|v| v.kind == MotionKind::Feed).map(|v| v.feed).fold(0.0, f64::max);
        let conditions = CuttingConditions {
            tool: job.tool.clone(),
            material: job.material.clone(),
            engagement: op.engagement,
            feed_per_tooth: if nominal_feed > 0.0 {
                nominal_feed * 60.0 / (op.spindle_rpm * job.tool.teeth as f64)
            } else {
                1e-4
            },
        };
        conditions
            .validate()
            .map_err(|e| RunError(format!("{}: operation {} ({}): {e}", job.source.display(), i + 1, op.name)))?;
        t.operations.push(Some(OperationForces {
            history: force_history(&conditions, op.samples, op.slices),
            spindle_rpm: op.spindle_rpm,
            teeth: job.tool.teeth,
        }));
        t.points.extend(resample(&vertices, job.sample_spacing, i));
    }
    Ok(t)
}

/// Run the quasi-static Digital-Model for every operation of `job`.
pub fn simulate(job: &Job, show_progress: bool) -> Result<Simulation, RunError> {
    let toolpath = build_toolpath(job)?;
    simulate_toolpath(job, &job.cell, &toolpath, show_progress)
}

/// Run the quasi-static Digital-Model on a built toolpath in `cell` (the job's or a re-placed one).
pub fn simulate_toolpath(
    job: &Job,
    cell: &robomach::cell::Cell,
    toolpath: &JobToolpath,
    show_progress: bool,
) -> Result<Simulation, RunError> {
    let model = DeviationModel::new(&job.robot, cell).map_err(|e| RunError(format!("robot model: {e}")))?;
    let t0 = Instant::now();
    let mut warnings = toolpath.warnings.clone();
    let (points, forces) = (&toolpath.points, &toolpath.operations);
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
    let bar = DelayedProgress::new("deviation", points.len(), show_progress);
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

/// Write the workbook and CSV files of a simulation into `dir`; returns the files written.
pub fn write_outputs(job: &Job, sim: &Simulation, dir: &Path, stem: &str) -> Result<Vec<PathBuf>, RunError> {
    std::fs::create_dir_all(dir).map_err(|e| RunError(format!("{}: cannot create the output directory: {e}", dir.display())))?;
    let mut notes = job.notes.clone();
    notes.extend(sim.warnings.iter().cloned());
    let info = RunInfo {
        title: job.title.clone(),
        robot: job.robot.name.clone(),
        tool: format!(
            "{} (D {} mm, {} teeth, helix {:.1} deg)",
            job.tool.name,
            job.tool.diameter * 1e3,
            job.tool.teeth,
            job.tool.helix.to_degrees()
        ),
        material: format!("{} ({})", job.material.id, job.material.origin),
        job_file: Some(job.source.display().to_string()),
        notes,
        tolerance: job.tolerance,
    };
    // The workbook and the CSV files are independent: write them in parallel.
    let workbook = || -> Result<Vec<PathBuf>, RunError> {
        if !job.workbook {
            return Ok(vec![]);
        }
        let p = dir.join(format!("{stem}.xlsx"));
        write_deviation_workbook(&p, &info, &sim.summary, &sim.points).map_err(|e| RunError(e.to_string()))?;
        Ok(vec![p])
    };
    let csv = || -> Result<Vec<PathBuf>, RunError> {
        if !job.csv {
            return Ok(vec![]);
        }
        let points = dir.join(format!("{stem}-points.csv"));
        write_deviation_csv(&points, &sim.points).map_err(|e| RunError(e.to_string()))?;
        let summary = dir.join(format!("{stem}-summary.csv"));
        write_summary_csv(&summary, &sim.summary).map_err(|e| RunError(e.to_string()))?;
        Ok(vec![points, summary])
    };
    let report = || -> Result<Vec<PathBuf>, RunError> {
        if !job.report {
            return Ok(vec![]);
        }
        Ok(vec![crate::report_data::write_report(&crate::report_data::simulation_report(job, sim, true), dir, stem)?])
    };
    let ((a, b), c) = rayon::join(|| rayon::join(workbook, csv), report);
    let mut files = a?;
    files.extend(b?);
    files.extend(c?);
    Ok(files)
}

/// A short human summary of a run (the CLI prints it).
pub fn summary_text(job: &Job, sim: &Simulation) -> String {
    let s = &sim.summary;
    let mm = |v: f64| v * 1e3;
    let mut t = String::new();
    t.push_str(&format!("{}\n", job.title));
    t.push_str(&format!(
        "  points: {} ({} cutting; {} ok, {} near singularity, {} out of limits, {} unreachable), model time {:.3} s\n",
        s.points, s.cutting_points, s.ok, s.near_singularity, s.out_of_limits, s.unreachable, sim.model_seconds
    ));
    t.push_str("  tool deviation [mm]           X        Y        Z      |d|\n");
    for (name, a) in [("robot base", &s.base), ("part frame", &s.part)] {
        t.push_str(&format!(
            "  {name:<10} max (peak)  {:8.4} {:8.4} {:8.4} {:8.4}\n",
            mm(a.max_abs.x),
            mm(a.max_abs.y),
            mm(a.max_abs.z),
            mm(a.max_norm)
        ));
        t.push_str(&format!(
            "  {name:<10} mean        {:8.4} {:8.4} {:8.4} {:8.4}\n",
            mm(a.mean_abs.x),
            mm(a.mean_abs.y),
            mm(a.mean_abs.z),
            mm(a.mean_norm)
        ));
    }
    t.push_str(&format!("  surface location error [mm]: max {:.4}, mean {:.4}\n", mm(s.sle_max_abs), mm(s.sle_mean_abs)));
    t.push_str(&format!("  points above the {:.3} mm tolerance: {}\n", mm(job.tolerance), s.above_tolerance));
    t.push_str("  (max = quasi-static per-tooth-period peak, an upper bound; |d| columns use the period mean)\n");
    for w in &sim.warnings {
        t.push_str(&format!("  warning: {w}\n"));
    }
    t
}
