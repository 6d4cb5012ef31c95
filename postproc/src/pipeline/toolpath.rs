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
    /// The joint targets of the programs, as written (checked against the solved path by
    /// [`check_joint_targets`]).
    pub joint_targets: Vec<JointTarget>,
}

/// A motion of a program to controller joint values (KRL axis targets, INFORM pulses, Fanuc
/// joint positions, RAPID jointtargets).
#[derive(Debug, Clone, PartialEq)]
pub struct JointTarget {
    /// Operation index.
    pub operation: usize,
    /// Motion index in the operation's program.
    pub motion: usize,
    /// The joint values as written [rad].
    pub q: robomach::robot::Joints,
    /// `file:line` of the motion.
    pub place: String,
}

/// Largest difference between a joint target and the solved joints at its point that is the
/// same pose on the same branch [rad] (the IK's round-off).
const SAME_JOINTS: f64 = 1e-6;

/// Check that the path's inverse kinematics (`poses`, one per `toolpath.points`, in the job's own
/// cell) put every joint target where it is written: a target solved onto another branch (or
/// another turn of an axis) would simulate another arm pose than the program commands. The error
/// names each target's file and line, the axis and both values.
pub fn check_joint_targets(toolpath: &JobToolpath, poses: &[robomach::quasi_static::PathPose]) -> Result<(), RunError> {
    if toolpath.joint_targets.is_empty() {
        return Ok(());
    }
    let mut last_point = std::collections::HashMap::new();
    for (k, p) in toolpath.points.iter().enumerate() {
        last_point.insert((p.operation, p.motion), k);
    }
    let mut problems = Vec::new();
    for t in &toolpath.joint_targets {
        let Some(pose) = last_point.get(&(t.operation, t.motion)).and_then(|&k| poses.get(k)) else { continue };
        if !pose.status.has_deviation() {
            continue; // reported by the point's status
        }
        let (axis, diff) = (0..6).map(|i| (i, (pose.q[i] - t.q[i]).abs())).fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        if diff > SAME_JOINTS {
            problems.push(format!(
                "{}: joint target solved as another arm pose: axis {} at {:.3} deg on the path's branch {} instead of {:.3} deg as written: expected [path] configuration set to the target's branch, or the program's targets on one branch",
                t.place,
                axis + 1,
                pose.q[axis].to_degrees(),
                pose.configuration.label(),
                t.q[axis].to_degrees()
            ));
        }
    }
    if problems.is_empty() { Ok(()) } else { Err(RunError(problems.join("\n"))) }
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
    let mut t = JobToolpath {
        points: Vec::new(),
        operations: Vec::new(),
        joint_series: Vec::new(),
        warnings: Vec::new(),
        joint_targets: Vec::new(),
    };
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
        for (k, m) in program.motions.iter().enumerate() {
            if let crate::nc::Target::Joints(q) = &m.target {
                let file = program.files.get(m.statement.file).map_or("", |f| f.name.as_str());
                let place = format!("{file}:{}", m.statement.line);
                t.joint_targets.push(JointTarget { operation: i, motion: k, q: *q, place });
            }
        }
        let chain = robomach::kinematics::Chain::new(&job.robot);
        let ctx = ToolpathContext {
            robot: Some(&job.robot),
            chain: &chain,
            tcp: job.cell.tcp_frame(),
            part_in_base: job.cell.part_in_base(),
        };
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
