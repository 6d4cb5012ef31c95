//! What the planner weighs after `optimize` schedules the feed: the trade-off between points out
//! of tolerance and cycle time over the schedules tried (robomach's schedule under several
//! bounds on the cycle-time growth, and the programmed feeds), and, where feed alone cannot bring
//! points into tolerance, the other remedies with their effect predicted by the model: the
//! re-placement, a smaller radial depth (two passes), the compensated path and another tool
//! orientation (rotation about the tool axis). Every figure comes from a re-simulation of the
//! quasi-static model (`docs/model.md` sections 4-6), none from a rule of thumb.

use crate::inputs::job::Job;
use crate::inputs::job_inputs::JobInputs;
use crate::pipeline::RunError;
use crate::pipeline::optimize::{Plan, plan};
use crate::pipeline::toolpath::{JobToolpath, build_toolpath};
use robomach::cell::Cell;
use robomach::compensation::Compensation;
use robomach::feed_schedule::{FeedLimits, FeedSchedule, linear_schedule};
use robomach::quasi_static::{DeviationModel, poses_along_path};
use serde::{Deserialize, Serialize};

/// Bounds on the cycle-time growth the trade-off table tries besides the job's own
/// (`INFINITY`: the unbounded, tolerance-optimal schedule).
pub const TRIED_CYCLE_TIME_RATIOS: [f64; 5] = [1.0, 1.25, 2.0, 3.0, f64::INFINITY];

/// One schedule tried, re-simulated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScheduleTrial {
    /// What was tried.
    pub name: String,
    /// The bound on the cycle-time growth (`INFINITY`: none; NaN: the programmed feeds).
    pub max_cycle_time_ratio: f64,
    /// Cutting points above the upper tolerance.
    pub above_tolerance: usize,
    /// Feed-move time [s].
    pub process_time: f64,
    /// Whether this is the schedule robomach chose (the job's bound).
    pub chosen: bool,
}

/// One remedy for points that feed alone cannot bring into tolerance, with its predicted effect.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Remedy {
    /// The action.
    pub action: String,
    /// Cutting points above the upper tolerance with it (predicted).
    pub above_tolerance: usize,
    /// Feed-move time with it [s] (predicted; NaN where it does not apply).
    pub process_time: f64,
    /// How it was evaluated.
    pub detail: String,
}

/// robomach's schedule at `cell` with the cycle-time bound `ratio` (the job's other limits).
fn schedule_at(job: &Job, cell: &Cell, toolpath: &JobToolpath, ratio: f64) -> Result<FeedSchedule, RunError> {
    let model = DeviationModel::new(&job.robot, cell).map_err(|e| RunError(format!("robot model: {e}")))?;
    let poses = poses_along_path(&model, &toolpath.points, &job.path);
    let max_speed: [f64; 6] = std::array::from_fn(|i| job.robot.joints[i].max_speed);
    let limits = FeedLimits { max_cycle_time_ratio: ratio, ..job.optimize.limits };
    let s = &job.optimize;
    Ok(linear_schedule(
        &model,
        &toolpath.points,
        &poses,
        &toolpath.operations,
        s.upper,
        job.tolerance_metric,
        &limits,
        &max_speed,
    ))
}

/// The trade-off table: at the robomach placement `ours`, the programmed feeds and robomach's
/// schedule under each bound of [`TRIED_CYCLE_TIME_RATIOS`] and the job's, sorted by time.
pub fn schedule_trials(job: &Job, toolpath: &JobToolpath, ours: &Plan) -> Result<Vec<ScheduleTrial>, RunError> {
    let chosen_ratio = job.optimize.limits.max_cycle_time_ratio;
    let mut ratios: Vec<f64> = TRIED_CYCLE_TIME_RATIOS.to_vec();
    if !ratios.contains(&chosen_ratio) {
        ratios.push(chosen_ratio);
    }
    let programmed: Vec<f64> = toolpath.points.iter().map(|p| p.feed).collect();
    let base = plan(job, "programmed feeds", ours.cell, toolpath, programmed)?;
    let mut trials = vec![ScheduleTrial {
        name: "programmed feeds".into(),
        max_cycle_time_ratio: f64::NAN,
        above_tolerance: base.summary.above_tolerance,
        process_time: base.process_time,
        chosen: false,
    }];
    for r in ratios {
        let chosen = r == chosen_ratio;
        let (name, above, time) = if chosen {
            ("robomach schedule (the job's bound)".to_string(), ours.summary.above_tolerance, ours.process_time)
        } else {
            let sched = schedule_at(job, &ours.cell, toolpath, r)?;
            let p = plan(job, "trial", ours.cell, toolpath, sched.feed)?;
            ("robomach schedule".to_string(), p.summary.above_tolerance, p.process_time)
        };
        trials.push(ScheduleTrial { name, max_cycle_time_ratio: r, above_tolerance: above, process_time: time, chosen });
    }
    trials.sort_by(|a, b| a.process_time.total_cmp(&b.process_time));
    Ok(trials)
}

/// Remedies where robomach's plan `ours` still leaves points above the tolerance, each
/// re-simulated: the re-placement alone (`initial` is the plan as programmed), a halved radial
/// depth in two passes, the compensated path `compensation`, and the tool turned about its axis
/// (+-20 deg from the plan's spin, the better one). Empty when `ours` is in tolerance.
pub fn remedies(
    job: &Job,
    inputs: &JobInputs,
    toolpath: &JobToolpath,
    initial: &Plan,
    ours: &Plan,
    compensation: Option<&Compensation>,
) -> Result<Vec<Remedy>, RunError> {
    if ours.summary.above_tolerance == 0 {
        return Ok(Vec::new());
    }
    let programmed: Vec<f64> = toolpath.points.iter().map(|p| p.feed).collect();
    let mut out = Vec::new();
    // Re-placement alone: the robomach placement at the programmed feeds.
    let placed = plan(job, "re-placed", ours.cell, toolpath, programmed.clone())?;
    out.push(Remedy {
        action: "re-place the part (the robomach placement, programmed feeds)".into(),
        above_tolerance: placed.summary.above_tolerance,
        process_time: placed.process_time,
        detail: format!("as programmed: {} points above the tolerance", initial.summary.above_tolerance),
    });
    // Smaller radial depth: every operation at half a_e, cut twice (time doubles).
    let mut half = job.clone();
    for op in half.operations.iter_mut() {
        op.engagement.radial_depth *= 0.5;
    }
    let half_path = build_toolpath(&half, inputs)?;
    let sched = schedule_at(&half, &ours.cell, &half_path, job.optimize.limits.max_cycle_time_ratio)?;
    let halved = plan(&half, "half a_e", ours.cell, &half_path, sched.feed)?;
    out.push(Remedy {
        action: "halve the radial depth (two passes), robomach schedule".into(),
        above_tolerance: halved.summary.above_tolerance,
        process_time: 2.0 * halved.process_time,
        detail: format!(
            "a_e {} mm per pass; the time counts both passes",
            job.operations.iter().map(|o| format!("{:.3}", o.engagement.radial_depth * 0.5e3)).collect::<Vec<_>>().join(", ")
        ),
    });
    // Compensation: the residual of the commanded path against the nominal one.
    if let Some(c) = compensation {
        let above = c.residual.iter().filter(|r| r.is_finite() && **r > job.optimize.upper).count();
        out.push(Remedy {
            action: "run the compensated program (robomach placement and schedule)".into(),
            above_tolerance: above,
            process_time: ours.process_time,
            detail: format!(
                "points whose mean position residual after compensation exceeds the tolerance; largest residual {:.4} mm",
                crate::pipeline::tidy(c.max_residual() * 1e3, 4)
            ),
        });
    }
    // Another tool orientation: the spin about the tool axis +-20 deg, robomach schedule.
    let mut best: Option<(f64, Plan)> = None;
    for d in [-20f64, 20.0] {
        let cell = Cell { tool_spin: ours.cell.tool_spin + d.to_radians(), ..ours.cell };
        let sched = schedule_at(job, &cell, toolpath, job.optimize.limits.max_cycle_time_ratio)?;
        let p = plan(job, "spin", cell, toolpath, sched.feed)?;
        if best.as_ref().is_none_or(|(_, b)| p.summary.above_tolerance < b.summary.above_tolerance) {
            best = Some((d, p));
        }
    }
    if let Some((d, p)) = best {
        out.push(Remedy {
            action: format!(
                "turn the tool {d:+.0} deg about its axis (tool spin {:.1} deg), robomach schedule",
                crate::pipeline::tidy(p.cell.tool_spin.to_degrees(), 1)
            ),
            above_tolerance: p.summary.above_tolerance,
            process_time: p.process_time,
            detail: "the other sign was not better".into(),
        });
    }
    Ok(out)
}
