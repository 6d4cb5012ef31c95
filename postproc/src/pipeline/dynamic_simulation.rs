//! `robomach simulate --dynamic time|harmonic`: the dynamic Digital-Model (robomach core
//! `process_dynamics`) on the same toolpath as the quasi-static run, with per-point statistics in
//! the same records (written by [`crate::outputs::dynamic_files`] in the quasi-static formats),
//! so the two can be compared column by column. Model: the job's `[dynamics]` ([`build_dynamic_model`]); by
//! default rigid links with the GP225 inertial ESTIMATES, joint springs and dampers of the job's
//! robot, motor sides held (as the quasi-static model assumes), so the static limits agree and the
//! outputs differ by dynamics only. Flexible links are softer (larger means); computed-torque
//! drives add the servo compliance.

use crate::inputs::job::Job;
use crate::inputs::job_inputs::JobInputs;
use crate::pipeline::RunError;
use crate::pipeline::dynamic_model::build_dynamic_model;
use crate::pipeline::simulate::Simulation;
use crate::pipeline::toolpath::build_toolpath;
use robomach::deviation::{DeviationSummary, PointDeviation};
use robomach::modal_analysis::modal_analysis;
use robomach::process_dynamics::ModelAtPose;
use robomach::process_dynamics::{harmonic_process, simulate_process};
use robomach::quasi_static::{DeviationModel, poses_along_path, summarize};
use robomach::robot::Frame;
use robomach::toolpath::MotionKind;
use std::time::Instant;

/// Which dynamic analysis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DynamicMode {
    /// Time integration along the whole path (exact state transition).
    Time,
    /// Periodic steady state per point (frequency domain).
    Harmonic,
}

impl DynamicMode {
    /// Parse `time` / `harmonic`.
    pub fn from_name(s: &str) -> Result<DynamicMode, String> {
        match s {
            "time" => Ok(DynamicMode::Time),
            "harmonic" => Ok(DynamicMode::Harmonic),
            _ => Err(format!("--dynamic: expected \"time\" or \"harmonic\", got \"{s}\"")),
        }
    }
    /// Name as in the outputs.
    pub fn as_str(self) -> &'static str {
        match self {
            DynamicMode::Time => "time",
            DynamicMode::Harmonic => "harmonic",
        }
    }
}

/// The result of a dynamic run.
#[derive(Debug, Clone)]
pub struct DynamicSimulation {
    /// The analysis.
    pub mode: DynamicMode,
    /// Per-point records (program operations only; interchange rows have no toolpath in time).
    pub points: Vec<PointDeviation>,
    /// The max/mean table.
    pub summary: DeviationSummary,
    /// Simulated process time [s] (time mode).
    pub process_seconds: f64,
    /// Wall-clock seconds of the dynamic stage.
    pub model_seconds: f64,
    /// Notes for the outputs.
    pub notes: Vec<String>,
    /// Natural frequencies of the dynamic model at the first computed cutting pose (Eq. 7).
    pub modes: Option<PoseModes>,
}

/// Natural modes of the dynamic model at one pose of the path.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseModes {
    /// Where: the toolpath point (1-based) and its joint values [deg].
    pub pose: String,
    /// Undamped natural frequencies [Hz], lowest first.
    pub frequencies_hz: Vec<f64>,
    /// Modal damping ratios [-] (NaN for rigid-body modes).
    pub damping_ratios: Vec<f64>,
    /// Share of each mode in the static tool compliance [-].
    pub compliance_share: Vec<f64>,
}

/// The modes (Eq. 7) of `assembly` at the first cutting point of `points` that has a pose.
fn modes_at_first_cut(
    assembly: &impl ModelAtPose,
    points: &[robomach::toolpath::ClPoint],
    poses: &[robomach::quasi_static::PathPose],
) -> Option<PoseModes> {
    let i = points.iter().zip(poses).position(|(p, s)| p.kind == MotionKind::Feed && s.status.has_deviation())?;
    let m = modal_analysis(&assembly.model_at(&poses[i].q)).ok()?;
    let q: Vec<String> = poses[i].q.iter().map(|v| format!("{:.1}", crate::pipeline::tidy(v.to_degrees(), 1))).collect();
    Some(PoseModes {
        pose: format!("dynamic model at toolpath point {} (q = [{}] deg)", i + 1, q.join(", ")),
        frequencies_hz: m.frequencies_hz,
        damping_ratios: m.damping_ratios,
        compliance_share: m.compliance_share,
    })
}

/// Run the dynamic analysis of `job` (its files read into `inputs`) next to its quasi-static
/// result `sim`.
pub fn simulate_dynamics(
    job: &Job,
    inputs: &JobInputs,
    sim: &Simulation,
    mode: DynamicMode,
) -> Result<DynamicSimulation, RunError> {
    // [dynamics] steps_per_tooth: the force histories at that resolution (one step per sample).
    let toolpath = match job.dynamics.steps_per_tooth {
        Some(n) => {
            let mut j = job.clone();
            for op in j.operations.iter_mut() {
                op.samples = n;
            }
            build_toolpath(&j, inputs)?
        }
        None => build_toolpath(job, inputs)?,
    };
    let n = toolpath.points.len();
    if sim.points.len() < n {
        return Err(RunError(format!("dynamic run: {n} toolpath points but {} quasi-static records", sim.points.len())));
    }
    let quasi = &sim.points[..n];
    let model = DeviationModel::new(&job.robot, &job.cell).map_err(|e| RunError(format!("robot model: {e}")))?;
    let (assembly, description) =
        build_dynamic_model(&job.robot, &Frame::from(&job.cell.tcp), &job.dynamics, &inputs.user_links).map_err(RunError)?;
    let t0 = Instant::now();
    let poses = poses_along_path(&model, &toolpath.points, &job.path);
    let settings = job.dynamics.process_settings();
    let (points, process_seconds) = match mode {
        DynamicMode::Time => {
            let r = simulate_process(&model, &assembly, &toolpath.points, &poses, &toolpath.operations, quasi, &settings)
                .map_err(|e| RunError(format!("dynamic (time) simulation: {e}")))?;
            (r.points, r.duration)
        }
        DynamicMode::Harmonic => {
            let r = harmonic_process(&model, &assembly, &toolpath.points, &poses, &toolpath.operations, quasi, &settings)
                .map_err(|e| RunError(format!("dynamic (harmonic) analysis: {e}")))?;
            (r, 0.0)
        }
    };
    let model_seconds = t0.elapsed().as_secs_f64();
    let modes = modes_at_first_cut(&assembly, &toolpath.points, &poses);
    let summary = summarize(&points, job.tolerance, job.tolerance_metric);
    let mut notes = vec![format!("dynamic analysis: {}", mode.as_str())];
    notes.extend(description.iter().map(|l| format!("dynamic model: {l}")));
    if mode == DynamicMode::Time {
        if let Some(c) = settings.modal_cutoff_hz {
            notes.push(format!("time simulation in the modes up to {c} Hz plus the residual flexibility of the others"));
        }
        notes.push(format!(
            "time simulation from rest over {process_seconds:.2} s of process; cut entries and direction reversals are instantaneous (transients included)"
        ));
    }
    if !toolpath.joint_series.is_empty() {
        notes.push("Excel-interchange operations are not in the dynamic outputs (no toolpath in time)".to_string());
    }
    Ok(DynamicSimulation { mode, points, summary, process_seconds, model_seconds, notes, modes })
}
