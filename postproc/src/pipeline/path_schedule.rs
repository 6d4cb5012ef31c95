//! A feed schedule for a path given move by move (the RoboDK adapter records a post's MoveL
//! calls and asks for one speed per move): the moves become path vertices in the job's part
//! frame, the quasi-static model predicts the deviation along them, and the linear-force
//! time-optimal schedule (`robomach::feed_schedule::linear_schedule`, `docs/model.md` 6.3)
//! gives a feed per point; each move gets the smallest feed of its points, so that no part of it
//! runs faster than the schedule.

use crate::inputs::job::Job;
use crate::pipeline::RunError;
use crate::pipeline::toolpath::{JobToolpath, operation_toolpath};
use nalgebra::{Unit, Vector3};
use robomach::deviation::DeviationSummary;
use robomach::feed_schedule::{FeedLimit, linear_schedule, process_time};
use robomach::quasi_static::{DeviationModel, deviations, poses_along_path, summarize};
use robomach::toolpath::{MotionKind, PathVertex};

/// One recorded move, in the job's part frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathMove {
    /// Tool tip at the end of the move [m].
    pub position: Vector3<f64>,
    /// Tool axis (from the tip toward the spindle) [unit].
    pub tool_axis: Vector3<f64>,
    /// The tool's x axis where the program fixes the full orientation (robot posts do).
    pub tool_x: Option<Vector3<f64>>,
    /// Programmed TCP speed [m/s]; 0 for a joint move (not cutting, no time in the schedule).
    pub feed: f64,
    /// A cutting move (linear or circular), else a joint/positioning move.
    pub cutting: bool,
}

/// The schedule of a recorded path.
#[derive(Debug, Clone)]
pub struct PathSchedule {
    /// Per move: the scheduled TCP speed [m/s] (the programmed one for joint moves).
    pub speeds: Vec<f64>,
    /// Per move: whether the tool's minimum feed per tooth binds somewhere in it (the feed alone
    /// cannot bring that move into tolerance).
    pub at_minimum_feed: Vec<bool>,
    /// Deviation summary with the programmed feeds.
    pub before: DeviationSummary,
    /// Deviation summary with the scheduled feeds.
    pub after: DeviationSummary,
    /// Feed-move time with the programmed and the scheduled feeds [s].
    pub process_time: (f64, f64),
}

/// The schedule of `moves` cut with the conditions of `job`'s first operation in its cell, to
/// the upper tolerance of its `[optimize]` table.
pub fn schedule_path(job: &Job, moves: &[PathMove]) -> Result<PathSchedule, RunError> {
    if moves.len() < 2 {
        return Err(RunError(format!("a path of {} moves: expected at least two", moves.len())));
    }
    let mut vertices = Vec::with_capacity(moves.len());
    for (k, m) in moves.iter().enumerate() {
        let finite = m.position.iter().chain(m.tool_axis.iter()).all(|v| v.is_finite());
        let axis = Unit::try_new(m.tool_axis, 1e-9).filter(|_| finite);
        let Some(tool_axis) = axis else {
            return Err(RunError(format!("move {}: the tool position and axis must be finite, the axis non-zero", k + 1)));
        };
        if m.cutting && !(m.feed.is_finite() && m.feed > 0.0) {
            return Err(RunError(format!("move {}: a cutting move needs a positive speed, got {} m/s", k + 1, m.feed)));
        }
        vertices.push(PathVertex {
            position: m.position,
            tool_axis,
            tool_x: m.tool_x.and_then(|x| Unit::try_new(x, 1e-9)),
            feed: if m.cutting { m.feed } else { 0.0 },
            kind: if m.cutting { MotionKind::Feed } else { MotionKind::Rapid },
            motion: k,
            line: k + 1,
        });
    }
    let (forces, points) = operation_toolpath(job, 0, vertices)?;
    let toolpath = JobToolpath {
        points,
        operations: vec![Some(forces)],
        joint_series: Vec::new(),
        warnings: Vec::new(),
        joint_targets: Vec::new(),
    };
    let model = DeviationModel::new(&job.robot, &job.cell).map_err(|e| RunError(format!("robot model: {e}")))?;
    let points = &toolpath.points;
    let poses = poses_along_path(&model, points, &job.path);
    let max_speed: [f64; 6] = std::array::from_fn(|i| job.robot.joints[i].max_speed);
    let s = &job.optimize;
    let sched =
        linear_schedule(&model, points, &poses, &toolpath.operations, s.upper, job.tolerance_metric, &s.limits, &max_speed);
    let before = summarize(&deviations(&model, points, &poses, &toolpath.operations, &|_, _| {}), s.upper, job.tolerance_metric);
    let scheduled: Vec<_> = points.iter().zip(&sched.feed).map(|(p, &f)| robomach::toolpath::ClPoint { feed: f, ..*p }).collect();
    let after =
        summarize(&deviations(&model, &scheduled, &poses, &toolpath.operations, &|_, _| {}), s.upper, job.tolerance_metric);
    let nominal: Vec<f64> = points.iter().map(|p| p.feed).collect();
    let mut speeds: Vec<f64> = moves.iter().map(|m| m.feed).collect();
    let mut at_minimum_feed = vec![false; moves.len()];
    let mut seen = vec![false; moves.len()];
    for ((p, &f), why) in points.iter().zip(&sched.feed).zip(&sched.limited_by) {
        let k = p.motion;
        if p.kind != MotionKind::Feed || k >= moves.len() || f <= 0.0 {
            continue;
        }
        speeds[k] = if seen[k] { speeds[k].min(f) } else { f };
        seen[k] = true;
        at_minimum_feed[k] |= *why == FeedLimit::FeedCannotMeetTolerance;
    }
    Ok(PathSchedule {
        speeds,
        at_minimum_feed,
        before,
        after,
        process_time: (process_time(points, &nominal), process_time(points, &sched.feed)),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::inputs::cam_settings::{DEFAULT_SETTINGS, SettingsSource, load_cam_job};
    use std::path::Path;

    /// A straight 200 mm cut along the part x axis at 33 mm/s, approached by a joint move.
    fn moves(feed: f64) -> Vec<PathMove> {
        let down = Vector3::new(0.0, 0.0, 1.0);
        let mut m =
            vec![PathMove { position: Vector3::new(-0.1, 0.0, 0.05), tool_axis: down, tool_x: None, feed: 0.0, cutting: false }];
        for k in 0..=4 {
            m.push(PathMove {
                position: Vector3::new(-0.1 + 0.05 * k as f64, 0.0, 0.0),
                tool_axis: down,
                tool_x: None,
                feed,
                cutting: true,
            });
        }
        m
    }

    #[test]
    fn every_move_gets_the_smallest_scheduled_feed_of_its_points_and_the_tolerance_holds() {
        assert!(DEFAULT_SETTINGS.contains("[[operation]]"));
        let mut job = load_cam_job(Path::new("/robodk/prog.src"), &SettingsSource::Defaults, 0).unwrap();
        let m = moves(0.033);
        // The tolerance at 80 % of the largest predicted deviation: it binds somewhere.
        job.optimize.upper = 1.0;
        let free = schedule_path(&job, &m).unwrap();
        job.optimize.upper = 0.8 * free.before.base.max_norm;
        let s = schedule_path(&job, &m).unwrap();
        assert_eq!(s.speeds.len(), m.len());
        assert_eq!(s.speeds[0], 0.0, "a joint move keeps its speed");
        assert!(s.before.above_tolerance > 0, "the programmed feed violates the tolerance: {:?}", s.before);
        assert!(s.after.above_tolerance < s.before.above_tolerance, "{:?} -> {:?}", s.before, s.after);
        assert!(s.speeds[1..].iter().all(|&v| v > 0.0), "{:?}", s.speeds);
        assert!(s.speeds[1..].iter().any(|&v| v < 0.8 * 0.033), "slower where the robot is soft: {:?}", s.speeds);
        // Re-planned at the scheduled speeds (one per move), no point is above the tolerance
        // unless the tool's minimum feed binds in its move.
        let again: Vec<PathMove> = m.iter().zip(&s.speeds).map(|(m, &v)| PathMove { feed: v, ..*m }).collect();
        let s2 = schedule_path(&job, &again).unwrap();
        assert!(s2.before.above_tolerance <= s.after.above_tolerance || s.at_minimum_feed.iter().any(|&b| b));
        assert!(schedule_path(&job, &m[..1]).is_err());
        let mut bad = m.clone();
        bad[2].feed = 0.0;
        assert!(schedule_path(&job, &bad).unwrap_err().to_string().contains("move 3"));
    }
}
