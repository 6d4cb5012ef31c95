//! The first stage: each operation's program through the motion model of its dialect
//! ([`crate::nc::motion_toolpath`]) into cutter-location points in the part frame, resampled
//! along the path, with the operation's cutting model (Eq. 14 force histories,
//! [`robomach::milling_forces`]); Excel-interchange operations keep their joint-space rows.

use crate::inputs::excel_interchange::InterchangeTable;
use crate::inputs::job::Job;
use crate::inputs::job_inputs::{JobInputs, OperationInput};
use crate::nc::motion_toolpath::{ToolpathContext, motions_to_toolpath};
use crate::pipeline::RunError;
use robomach::milling_forces::{CuttingConditions, force_history};
use robomach::quasi_static::OperationForces;
use robomach::toolpath::{ClPoint, MotionKind, PathVertex, resample};

/// The toolpath of a job: CL points of the programs (all operations, in order) with their
/// cutting models, and the joint-space rows of Excel-interchange operations.
#[derive(Debug, Clone)]
pub struct JobToolpath {
    /// CL points (part frame) of the program operations.
    pub points: Vec<ClPoint>,
    /// Cutting model per operation (`None` for interchange operations).
    pub operations: Vec<Option<OperationForces>>,
    /// Interchange operations: (operation index, table).
    pub joint_series: Vec<(usize, InterchangeTable)>,
    /// Reader warnings.
    pub warnings: Vec<String>,
}

/// The toolpath of every operation (the programs through the motion model of their dialect,
/// converted with the robot and the cell, sampled every `sample_spacing`) and the cutting
/// models (Eq. 14 force histories) from the operations' conditions; no physics yet.
pub fn build_toolpath(job: &Job, inputs: &JobInputs) -> Result<JobToolpath, RunError> {
    if inputs.operations.len() != job.operations.len() {
        return Err(RunError(format!(
            "{}: {} operation inputs for {} operations",
            job.source.display(),
            inputs.operations.len(),
            job.operations.len()
        )));
    }
    let mut t = JobToolpath { points: Vec::new(), operations: Vec::new(), joint_series: Vec::new(), warnings: Vec::new() };
    for (i, input) in inputs.operations.iter().enumerate() {
        let program = match input {
            OperationInput::Interchange(table) => {
                t.joint_series.push((i, table.clone()));
                t.operations.push(None);
                continue;
            }
            OperationInput::Program(p) => p,
        };
        t.warnings.extend(program.warnings.iter().map(|w| w.to_string()));
        let chain = robomach::kinematics::Chain::new(&job.robot);
        let ctx = ToolpathContext { chain: &chain, tcp: job.cell.tcp_frame(), part_in_base: job.cell.part_in_base() };
        let vertices = motions_to_toolpath(program, &ctx, job.chord_tolerance).map_err(|e| RunError(e.to_string()))?;
        let (forces, points) = operation_toolpath(job, i, vertices)?;
        t.operations.push(Some(forces));
        t.points.extend(points);
    }
    Ok(t)
}

/// One operation's part of the toolpath from its path vertices (part frame, programmed feeds):
/// the operation's feed override applied, its cutting model (Eq. 14 force history at the feed per
/// tooth of the largest programmed feed) and the points resampled every `sample_spacing`.
/// `i` is the operation's index in `job.operations`.
pub fn operation_toolpath(
    job: &Job,
    i: usize,
    mut vertices: Vec<PathVertex>,
) -> Result<(OperationForces, Vec<ClPoint>), RunError> {
    let op = job.operations.get(i).ok_or_else(|| RunError(format!("{}: no operation {}", job.source.display(), i + 1)))?;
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
        feed_per_tooth: if nominal_feed > 0.0 { nominal_feed * 60.0 / (op.spindle_rpm * job.tool.teeth as f64) } else { 1e-4 },
    };
    conditions.validate().map_err(|e| RunError(format!("{}: operation {} ({}): {e}", job.source.display(), i + 1, op.name)))?;
    let forces = OperationForces {
        history: force_history(&conditions, op.samples, op.slices),
        spindle_rpm: op.spindle_rpm,
        teeth: job.tool.teeth,
    };
    Ok((forces, resample(&vertices, job.sample_spacing, i)))
}
