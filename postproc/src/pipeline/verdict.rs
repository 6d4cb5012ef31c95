//! The verdict of a run (`docs/model.md` section 7): what a planner reads first. In tolerance or
//! not, whether the robot can follow the plan at all, the out-of-tolerance stretches by program
//! line and motion with their cause from the model, the recommended action and the next command
//! to run. [`crate::outputs::text`] prints it last; the HTML report shows it on its first screen.
//!
//! Causes are decided by simple rules on quantities the simulation already has, per stretch of
//! consecutive out-of-tolerance cutting points (`docs/model.md` 7.2):
//! 1. **near a singularity**: a point of the stretch lies within the `[path.singularity]`
//!    thresholds;
//! 2. **force peak**: the stretch's largest tooth-period-mean force |F| is at least
//!    [`FORCE_PEAK_RATIO`] times the median |F| over all cutting points with a deviation;
//! 3. **low stiffness along the force**: the stretch's largest apparent compliance |d| / |F|
//!    (deviation per newton, the arm's compliance seen in the force direction) is at least
//!    [`SOFT_DIRECTION_RATIO`] times the median over all cutting points with a deviation;
//! 4. otherwise **the cut is too heavy for the arm here**: force and compliance are typical of the
//!    path, the whole path is loaded beyond what the arm holds within the tolerance.

use crate::inputs::job::Job;
use crate::pipeline::optimize::{Optimization, Plan};
use crate::pipeline::simulate::Simulation;
use robomach::deviation::{DeviationSummary, PointDeviation, PointStatus, ToleranceMetric};
use serde::{Deserialize, Serialize};

/// A stretch's force counts as a peak at this multiple of the path's median |F|.
pub const FORCE_PEAK_RATIO: f64 = 1.5;
/// A stretch counts as soft along the force at this multiple of the path's median |d| / |F|.
pub const SOFT_DIRECTION_RATIO: f64 = 1.2;
/// At most this many stretches are listed (the worst first); the others are counted.
pub const MAX_STRETCHES: usize = 5;

/// Why a stretch is out of tolerance (or cannot be cut), by the rules of the module doc.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Cause {
    /// The robot has no pose inside the joint limits here (unreachable or out of limits).
    NoPose,
    /// A point of the stretch is near a singularity.
    NearSingularity,
    /// The force is `ratio` times the path's median.
    ForcePeak { ratio: f64 },
    /// The arm's compliance along the force is `ratio` times the path's median.
    LowStiffnessAlongForce { ratio: f64 },
    /// Typical force and compliance: the whole cut is too heavy for the arm here.
    HeavyCut,
}

impl Cause {
    /// The cause in words.
    pub fn describe(&self) -> String {
        match self {
            Cause::NoPose => "no pose: the robot cannot reach these points inside its joint limits".into(),
            Cause::NearSingularity => "near a singularity: the arm's pose is uncertain and soft here".into(),
            Cause::ForcePeak { ratio } => format!("force peak: the cutting force is {ratio:.1}x the path's median"),
            Cause::LowStiffnessAlongForce { ratio } => {
                format!("low stiffness along the force: the arm yields {ratio:.1}x the path's median per newton")
            }
            Cause::HeavyCut => "the cut is too heavy for the arm: force and stiffness are typical of the whole path".into(),
        }
    }
    /// The action this cause calls for.
    pub fn action(&self) -> &'static str {
        match self {
            Cause::NoPose => {
                "move the part or the table within reach ([table] position_mm, [placement]); `robomach optimize` searches a reachable placement"
            }
            Cause::NearSingularity => {
                "re-place the part or change the tool orientation to keep the wrist and elbow away from the singularity"
            }
            Cause::ForcePeak { .. } => {
                "lower the feed on these lines or reduce the radial depth there (`robomach optimize` schedules the feed)"
            }
            Cause::LowStiffnessAlongForce { .. } => {
                "re-place or rotate the part so that the force pushes along a stiffer direction (`robomach optimize`)"
            }
            Cause::HeavyCut => {
                "reduce the depths of cut, or re-place the part and compensate the deflection (`robomach optimize`, compensate = true)"
            }
        }
    }
}

/// Consecutive points of one operation with the same problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stretch {
    /// Operation index (0-based) and name.
    pub operation: usize,
    pub operation_name: String,
    /// Program lines (1-based, of the operation's file) of the first and last point.
    pub lines: (usize, usize),
    /// Motions (1-based, execution order, as `rewrite --motions` counts them).
    pub motions: (usize, usize),
    /// Points in the stretch.
    pub points: usize,
    /// Largest deviation magnitude by the tolerance metric [m] (NaN without a deviation).
    pub worst: f64,
    /// Why.
    pub cause: Cause,
}

/// The verdict of one plan (what the planner should do with it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// Every toolpath point has a pose inside the limits away from singularities.
    pub feasible: bool,
    /// Feasible and no cutting point above the tolerance.
    pub in_tolerance: bool,
    /// One line: "IN TOLERANCE ...", "NOT IN TOLERANCE ...", "INFEASIBLE ...".
    pub headline: String,
    /// Which points the statistics leave out, when any ("max over 412 of 418 ...").
    pub coverage: Option<String>,
    /// The worst stretches (infeasible ones first, then out of tolerance by worst deviation).
    pub stretches: Vec<Stretch>,
    /// Stretches not listed.
    pub more_stretches: usize,
    /// Recommended actions, most important first.
    pub actions: Vec<String>,
    /// The next command to run.
    pub next_command: String,
}

/// Which points the statistics of `s` leave out, in words (None when none is left out).
pub fn coverage_note(s: &DeviationSummary) -> Option<String> {
    let left = s.left_out();
    if left == 0 {
        return None;
    }
    let mut why = Vec::new();
    if s.cutting_unreachable > 0 {
        why.push(format!("{} unreachable", s.cutting_unreachable));
    }
    if s.cutting_out_of_limits > 0 {
        why.push(format!("{} out of joint limits", s.cutting_out_of_limits));
    }
    Some(if s.evaluated == 0 {
        format!(
            "no statistic: none of the {} cutting points has a deviation ({}); shown as N/A",
            s.cutting_points,
            why.join(", ")
        )
    } else {
        format!("statistics over {} of {} cutting points; {} left out", s.evaluated, s.cutting_points, why.join(", "))
    })
}

/// The median of the finite values (NaN for none).
fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The apparent compliance |d| / |F| of a point [m/N] (NaN without force or deviation).
fn compliance(p: &PointDeviation) -> f64 {
    let f = p.force_base.mean.norm();
    if f > 0.0 && p.status.has_deviation() { p.deviation_base.mean.norm() / f } else { f64::NAN }
}

/// Groups `points` (toolpath order) into stretches of consecutive points of one operation for
/// which `bad` holds, each with the cause `cause` gives for its points.
fn stretches(
    job: &Job,
    points: &[PointDeviation],
    metric: ToleranceMetric,
    bad: &dyn Fn(&PointDeviation) -> bool,
    cause: &dyn Fn(&[PointDeviation]) -> Cause,
) -> Vec<Stretch> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < points.len() {
        if !bad(&points[k]) {
            k += 1;
            continue;
        }
        let start = k;
        while k + 1 < points.len() && bad(&points[k + 1]) && points[k + 1].operation == points[start].operation {
            k += 1;
        }
        let run = &points[start..=k];
        let worst =
            run.iter().map(|p| if p.status.has_deviation() { p.magnitude(metric) } else { f64::NAN }).fold(f64::NAN, f64::max);
        let (first, last) = (&run[0], &run[run.len() - 1]);
        let op = first.operation;
        out.push(Stretch {
            operation: op,
            operation_name: job.operations.get(op).map_or_else(String::new, |o| o.name.clone()),
            lines: (first.line.min(last.line), first.line.max(last.line)),
            motions: (first.motion.min(last.motion) + 1, first.motion.max(last.motion) + 1),
            points: run.len(),
            worst,
            cause: cause(run),
        });
        k += 1;
    }
    out
}

/// The verdict of a simulation against `tolerance` [m] (the job's, or the optimizer's upper
/// tolerance). `next_if_bad` is the command to suggest when the plan is not good.
pub fn verdict(job: &Job, sim: &Simulation, summary: &DeviationSummary, tolerance: f64, next_if_bad: &str) -> Verdict {
    let metric = job.tolerance_metric;
    let pts = &sim.points;
    let evaluated = |p: &&PointDeviation| p.cutting && p.status.has_deviation();
    let force_median = median(pts.iter().filter(evaluated).map(|p| p.force_base.mean.norm()).collect());
    let compliance_median = median(pts.iter().filter(evaluated).map(compliance).collect());
    let no_pose = |p: &PointDeviation| !p.status.has_deviation();
    let mut list = stretches(job, pts, metric, &no_pose, &|_| Cause::NoPose);
    let singular = |p: &PointDeviation| p.status == PointStatus::NearSingularity;
    list.extend(stretches(job, pts, metric, &singular, &|_| Cause::NearSingularity));
    let above = |p: &PointDeviation| {
        p.cutting && p.status == PointStatus::Ok && p.magnitude(metric).is_finite() && p.magnitude(metric) > tolerance
    };
    let cause_of = |run: &[PointDeviation]| {
        let f = run.iter().map(|p| p.force_base.mean.norm()).fold(0.0, f64::max);
        let c = run.iter().map(compliance).filter(|c| c.is_finite()).fold(0.0, f64::max);
        if force_median > 0.0 && f >= FORCE_PEAK_RATIO * force_median {
            Cause::ForcePeak { ratio: f / force_median }
        } else if compliance_median > 0.0 && c >= SOFT_DIRECTION_RATIO * compliance_median {
            Cause::LowStiffnessAlongForce { ratio: c / compliance_median }
        } else {
            Cause::HeavyCut
        }
    };
    let mut tol = stretches(job, pts, metric, &above, &cause_of);
    tol.sort_by(|a, b| b.worst.total_cmp(&a.worst));
    list.extend(tol);
    let more_stretches = list.len().saturating_sub(MAX_STRETCHES);
    list.truncate(MAX_STRETCHES);

    let feasible = summary.infeasible() == 0;
    let in_tolerance = feasible && summary.above_tolerance == 0 && summary.evaluated > 0;
    let tol_mm = tolerance * 1e3;
    let headline = if !feasible {
        format!(
            "INFEASIBLE: the robot cannot follow {} of {} points ({} unreachable, {} out of joint limits, {} near a singularity)",
            summary.infeasible(),
            summary.points,
            summary.unreachable,
            summary.out_of_limits,
            summary.near_singularity
        )
    } else if summary.evaluated == 0 {
        "NO RESULT: no cutting point to check against the tolerance".to_string()
    } else if summary.above_tolerance > 0 {
        format!(
            "NOT IN TOLERANCE: {} of {} cutting points above {tol_mm:.3} mm (max {:.3} mm)",
            summary.above_tolerance,
            summary.evaluated,
            summary.base.max_norm * 1e3
        )
    } else {
        format!(
            "IN TOLERANCE: all {} cutting points within {tol_mm:.3} mm (max {:.3} mm)",
            summary.evaluated,
            summary.base.max_norm * 1e3
        )
    };
    let mut actions: Vec<String> = Vec::new();
    for s in &list {
        let a = s.cause.action().to_string();
        if !actions.contains(&a) {
            actions.push(a);
        }
    }
    if in_tolerance {
        actions.push("none needed: the plan holds the tolerance".into());
    }
    let next_command = if in_tolerance { "none: load the program".to_string() } else { next_if_bad.to_string() };
    Verdict {
        feasible,
        in_tolerance,
        headline,
        coverage: coverage_note(summary),
        stretches: list,
        more_stretches,
        actions,
        next_command,
    }
}

/// The verdict of `robomach simulate` (and `demo`) on `job`.
pub fn simulation_verdict(job: &Job, sim: &Simulation) -> Verdict {
    let next = format!("robomach optimize {}", job.source.display());
    verdict(job, sim, &sim.summary, job.tolerance, &next)
}

/// The verdict of an optimization: on the recommended plan (robomach's), against the upper
/// tolerance, with the initial plan's feasibility said first when it differs.
pub fn optimization_verdict(job: &Job, o: &Optimization) -> Verdict {
    let plan: &Plan = &o.ours;
    let next =
        format!("robomach stiffness-map --job {} (look for a stiffer region), or change the depths of cut", job.source.display());
    let mut v = verdict(job, &plan.simulation, &plan.summary, job.optimize.upper, &next);
    if v.in_tolerance {
        v.next_command = "none: load the setup and the scheduled (or compensated) program listed above".into();
    }
    let i = &o.initial.summary;
    if i.infeasible() > 0 && v.feasible {
        v.actions.insert(
            0,
            format!(
                "the program as written cannot be followed ({} points unreachable, {} out of limits, {} near a singularity): apply the new setup",
                i.unreachable, i.out_of_limits, i.near_singularity
            ),
        );
    }
    v
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use robomach::deviation::{Configuration, PeriodStats, SingularityProximity};
    use robomach::quasi_static::summarize;

    fn point(i: usize, line: usize, d: f64, f: f64, status: PointStatus) -> PointDeviation {
        PointDeviation {
            index: i,
            operation: 0,
            motion: line - 10,
            line,
            cutting: true,
            position_part: nalgebra::Vector3::zeros(),
            position_base: nalgebra::Vector3::zeros(),
            status,
            q: robomach::robot::Joints::zeros(),
            configuration: Configuration::default(),
            singularity: SingularityProximity::default(),
            force_base: PeriodStats { mean: nalgebra::Vector3::new(f, 0.0, 0.0), peak: nalgebra::Vector3::new(f, 0.0, 0.0) },
            deviation_base: PeriodStats { mean: nalgebra::Vector3::new(d, 0.0, 0.0), peak: nalgebra::Vector3::new(d, 0.0, 0.0) },
            deviation_part: PeriodStats::default(),
            peak_norm: d,
            surface_location_error: 0.0,
            wall_normal_mean: 0.0,
        }
    }

    fn job() -> Job {
        let no_urdf = |_: &std::path::Path, _: Option<&str>, _: Option<[f64; 6]>| -> Result<robomach::robot::Robot, String> {
            Err("no URDF".into())
        };
        let toml = "[[operation]]\nname = \"finish\"\nprogram = \"p.nc\"\naxial_depth_mm = 5\nradial_depth_mm = 1\nspindle_rpm = 10000\n";
        Job::from_toml(toml, std::path::Path::new("/j/job.toml"), std::path::Path::new("/j"), &no_urdf).unwrap()
    }

    fn sim(points: Vec<PointDeviation>, tol: f64) -> Simulation {
        let summary = summarize(&points, tol, ToleranceMetric::PeriodMean);
        Simulation { points, summary, warnings: vec![], model_seconds: 0.0, feed: None, process_time: None }
    }

    /// Consecutive points above the tolerance form one stretch per run, with the program lines of
    /// its ends; the causes follow the rules of the module doc on hand-computed ratios.
    #[test]
    fn stretches_group_consecutive_points_and_take_their_cause_from_the_rules() {
        let job = job();
        let tol = 1e-4;
        // Median force 100 N, median compliance 0.5e-6 m/N (d = 50 um at 100 N).
        let mut p: Vec<PointDeviation> = (0..10).map(|i| point(i, 20 + i, 5e-5, 100.0, PointStatus::Ok)).collect();
        // Lines 22-23: force 300 N (3x the median) -> 150 um: a force peak.
        p[2] = point(2, 22, 1.5e-4, 300.0, PointStatus::Ok);
        p[3] = point(3, 23, 1.6e-4, 300.0, PointStatus::Ok);
        // Line 27: 100 N but 120 um: compliance 1.2e-6 = 2.4x the median: soft along the force.
        p[7] = point(7, 27, 1.2e-4, 100.0, PointStatus::Ok);
        let s = sim(p, tol);
        let v = simulation_verdict(&job, &s);
        assert!(v.feasible && !v.in_tolerance);
        assert!(v.headline.starts_with("NOT IN TOLERANCE: 3 of 10"), "{}", v.headline);
        assert_eq!(v.stretches.len(), 2);
        let peak = &v.stretches[0];
        assert_eq!((peak.lines, peak.motions, peak.points), ((22, 23), (13, 14), 2));
        assert!(matches!(peak.cause, Cause::ForcePeak { ratio } if (ratio - 3.0).abs() < 1e-12), "{:?}", peak.cause);
        assert!((peak.worst - 1.6e-4).abs() < 1e-18);
        let soft = &v.stretches[1];
        assert_eq!(soft.lines, (27, 27));
        assert!(matches!(soft.cause, Cause::LowStiffnessAlongForce { ratio } if (ratio - 2.4).abs() < 1e-9), "{:?}", soft.cause);
        assert_eq!(v.next_command, "robomach optimize /j/job.toml");
        assert_eq!(v.actions.len(), 2);
        // Every point above with typical force and compliance: a heavy cut.
        let s = sim((0..4).map(|i| point(i, 30 + i, 2e-4, 100.0, PointStatus::Ok)).collect(), tol);
        let v = simulation_verdict(&job, &s);
        assert_eq!(v.stretches.len(), 1);
        assert_eq!(v.stretches[0].cause, Cause::HeavyCut);
        assert_eq!(v.stretches[0].points, 4);
        // All within: in tolerance, nothing to do.
        let s = sim((0..4).map(|i| point(i, 30 + i, 2e-5, 100.0, PointStatus::Ok)).collect(), tol);
        let v = simulation_verdict(&job, &s);
        assert!(v.in_tolerance && v.stretches.is_empty() && v.coverage.is_none(), "{v:?}");
        assert!(v.headline.starts_with("IN TOLERANCE: all 4"), "{}", v.headline);
    }

    /// Unreachable points make the plan infeasible, form their own stretch, and are said to be
    /// left out of the statistics.
    #[test]
    fn unreachable_points_make_the_verdict_infeasible_and_are_left_out() {
        let job = job();
        let mut p: Vec<PointDeviation> = (0..6).map(|i| point(i, 40 + i, 2e-5, 100.0, PointStatus::Ok)).collect();
        p[4].status = PointStatus::Unreachable;
        p[5].status = PointStatus::Unreachable;
        let s = sim(p, 1e-4);
        assert_eq!((s.summary.evaluated, s.summary.left_out(), s.summary.cutting_unreachable), (4, 2, 2));
        let v = simulation_verdict(&job, &s);
        assert!(!v.feasible && !v.in_tolerance);
        assert!(v.headline.starts_with("INFEASIBLE: the robot cannot follow 2 of 6 points (2 unreachable"), "{}", v.headline);
        assert_eq!(v.coverage.as_deref(), Some("statistics over 4 of 6 cutting points; 2 unreachable left out"));
        assert_eq!(v.stretches.len(), 1);
        assert_eq!((v.stretches[0].lines, v.stretches[0].cause), ((44, 45), Cause::NoPose));
        assert!(v.stretches[0].worst.is_nan());
        // None reachable: the statistics are not available (NaN), never 0.
        let s = sim((0..3).map(|i| point(i, 40 + i, 2e-5, 100.0, PointStatus::Unreachable)).collect(), 1e-4);
        assert!(s.summary.base.max_norm.is_nan() && s.summary.part.mean_abs.x.is_nan() && s.summary.sle_max_abs.is_nan());
        assert!(coverage_note(&s.summary).unwrap().starts_with("no statistic: none of the 3 cutting points"));
    }
}
