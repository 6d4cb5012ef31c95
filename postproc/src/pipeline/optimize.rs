//! The `optimize` job (`docs/model.md` section 6): re-place the workpiece and schedule the
//! feed, the published way (Eq. 16 + stiffness maps, Eq. 17) and robomach's way (model-based
//! placement, linear-force time-optimal schedule), compensate the deflection, and compare
//! everything with the initial plan in a table like the published one.
//!
//! The CLI and the Python plugin call [`optimize`]; the outputs are written by
//! [`crate::outputs::optimize_files`]; the algorithms live in the core crate (`placement`,
//! `feed_schedule`, `compensation`).

use crate::inputs::job::Job;
use crate::inputs::job_inputs::JobInputs;
use crate::pipeline::feed_remedies::{Remedy, ScheduleTrial, remedies, schedule_trials};
use crate::pipeline::simulate::{Simulation, simulate_toolpath};
use crate::pipeline::toolpath::{JobToolpath, build_toolpath};
use crate::pipeline::{NoProgress, Progress, RunError};
use robomach::cell::Cell;
use robomach::compensation::{Compensation, compensate};
use robomach::deviation::DeviationSummary;
use robomach::feed_schedule::{FeedSchedule, PublishedSettings, linear_schedule, process_time, published_schedule, with_feeds};
use robomach::milling_forces::MillingMode;
use robomach::placement::{
    Candidate, Evaluation, Objective, PlacementBounds, PlacementProblem, derived_bounds, footprint_radius, on_search_edge,
    optimize_placement, published_placement,
};
use robomach::quasi_static::{DeviationModel, poses_along_path, summarize};
use robomach::toolpath::ClPoint;
use serde::{Deserialize, Serialize};

/// One plan: a setup, a feed per point, and its prediction.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plan {
    /// Name shown in tables.
    pub name: String,
    /// The cell (placement and tool spin).
    pub cell: Cell,
    /// Feed per toolpath point [m/s].
    pub feed: Vec<f64>,
    /// Prediction.
    pub simulation: Simulation,
    /// Summary against the upper tolerance.
    pub summary: DeviationSummary,
    /// Machining time of the feed moves [s].
    pub process_time: f64,
}

/// The result of an optimization run (serde: the Python plugin pickles it).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Optimization {
    /// The toolpath (part frame) all plans share.
    pub points: Vec<ClPoint>,
    /// The job as given.
    pub initial: Plan,
    /// Published method: Eq. 16 + maps placement, Eq. 17 schedule (None if no feasible placement).
    pub published: Option<Plan>,
    /// robomach: model-based placement and linear-force schedule.
    pub ours: Plan,
    /// The compensated toolpath of our plan (if requested).
    pub compensation: Option<Compensation>,
    /// Notes and warnings.
    pub notes: Vec<String>,
    /// The schedules tried at the robomach placement: points out of tolerance vs cycle time.
    #[serde(default)]
    pub schedule_trials: Vec<ScheduleTrial>,
    /// Where feed alone leaves points out of tolerance: the other remedies, each predicted.
    #[serde(default)]
    pub remedies: Vec<Remedy>,
}

impl Optimization {
    /// The plans in table order: initial, published (if any), robomach.
    pub fn plans(&self) -> Vec<&Plan> {
        let mut v = vec![&self.initial];
        if let Some(p) = &self.published {
            v.push(p);
        }
        v.push(&self.ours);
        v
    }
}

/// The plan of `feed` [m/s per point] at `cell`, re-simulated against the upper tolerance.
pub(crate) fn plan(job: &Job, name: &str, cell: Cell, toolpath: &JobToolpath, feed: Vec<f64>) -> Result<Plan, RunError> {
    let scheduled = JobToolpath {
        points: toolpath.points.iter().zip(&feed).map(|(p, &f)| ClPoint { feed: f, ..*p }).collect(),
        ..toolpath.clone()
    };
    let simulation = simulate_toolpath(job, &cell, &scheduled, &NoProgress)?;
    let summary = summarize(&simulation.points, job.optimize.upper, job.tolerance_metric);
    let process_time = process_time(&toolpath.points, &feed);
    Ok(Plan { name: name.to_string(), cell, feed, simulation, summary, process_time })
}

fn cell_of(job: &Job, c: &Candidate) -> Cell {
    Cell { placement: c.placement, tool_spin: c.tool_spin, ..job.cell }
}

/// The job's settings of the published schedule (Eq. 17).
fn published_settings(job: &Job) -> PublishedSettings {
    let s = &job.optimize;
    PublishedSettings {
        upper: s.upper,
        lower: s.lower,
        classes: s.clusters,
        metric: job.tolerance_metric,
        passes: s.published_passes,
    }
}

/// Run the whole optimization of a job (its files read into `inputs`).
pub fn optimize(job: &Job, inputs: &JobInputs, progress: &dyn Progress) -> Result<Optimization, RunError> {
    let toolpath = build_toolpath(job, inputs)?;
    let mut notes = toolpath.warnings.clone();
    if !toolpath.joint_series.is_empty() {
        notes.push(
            "Excel-interchange operations have fixed joint angles: they are predicted but not re-placed or scheduled.".into(),
        );
    }
    let points = toolpath.points.clone();
    if points.is_empty() {
        return Err(RunError(format!("{}: no toolpath to optimize (only joint-space operations)", job.source.display())));
    }
    let nominal: Vec<f64> = points.iter().map(|p| p.feed).collect();
    let initial = plan(job, "initial", job.cell, &toolpath, nominal.clone())?;
    let s = &job.optimize;
    let objective = if s.objective_max { Objective::Max } else { Objective::Mean };
    let problem = PlacementProblem {
        robot: &job.robot,
        cell: &job.cell,
        points: &points,
        operations: &toolpath.operations,
        path: &job.path,
        metric: job.tolerance_metric,
        plate_radius: job.table_diameter.map(|d| d / 2.0),
    };
    let bounds = search_bounds(job)?;
    if !s.xy_given.iter().all(|g| *g) {
        notes.push(format!(
            "Placement search box (table frame) x {:.0} .. {:.0} mm, y {:.0} .. {:.0} mm: derived from {} and the robot's reach.",
            bounds.x[0] * 1e3,
            bounds.x[1] * 1e3,
            bounds.y[0] * 1e3,
            bounds.y[1] * 1e3,
            match job.table_diameter {
                Some(d) => format!("the {:.0} mm table plate", d * 1e3),
                None => "the reach alone (no [table] diameter_mm: the footprint is not checked against a plate)".to_string(),
            }
        ));
    }
    let modes: Vec<Option<MillingMode>> = job.operations.iter().map(|o| Some(o.engagement.mode)).collect();
    let mode = |i: usize| modes.get(i).copied().flatten();
    let err = |e: robomach::robot::RobotError| RunError(format!("robot model: {e}"));
    // Published: Eq. 16 orientation, position from the maps over the footprint, Eq. 17 feeds.
    let published_eval: Option<Evaluation> = published_placement(&problem, &bounds, 5, &mode).map_err(err)?;
    let limits = s.limits;
    let published = match &published_eval {
        Some(e) => {
            let cell = cell_of(job, &e.candidate);
            let model = DeviationModel::new(&job.robot, &cell).map_err(err)?;
            let poses = poses_along_path(&model, &points, &job.path);
            let run = published_schedule(&model, &points, &poses, &toolpath.operations, &published_settings(job), &limits);
            if let (Some(first), Some(last)) = (run.passes.first(), run.passes.last()) {
                notes.push(format!(
                    "Published schedule: {} Eq. 17 passes, points above tolerance {} -> {}, feed-move time {:.2} -> {:.2} s",
                    run.passes.len() - 1,
                    first.above_tolerance,
                    last.above_tolerance,
                    first.process_time,
                    last.process_time
                ));
            }
            let sched: FeedSchedule = run.schedule;
            Some(plan(job, "published (Eq. 16 + maps, Eq. 17)", cell, &toolpath, sched.feed)?)
        }
        None => {
            notes.push("Published placement: no feasible candidate position in the search box.".into());
            None
        }
    };
    // Ours: model-based placement (never worse than the published start), linear-force schedule.
    let bar = progress.start("placement", s.coarse.iter().map(|&n| n.max(1)).product());
    let mut starts = vec![Candidate { placement: job.cell.placement, tool_spin: job.cell.tool_spin }];
    if let Some(e) = &published_eval {
        starts.push(e.candidate);
    }
    let ours_eval = optimize_placement(&problem, &bounds, objective, s.coarse, &starts, &|d, t| bar.update(d, t)).map_err(err)?;
    bar.finish();
    let Some(ours_eval) = ours_eval else {
        return Err(RunError(format!(
            "{}: no feasible placement in the search box (every toolpath point must be reachable inside the limits, on one branch, away from singularities{})",
            job.source.display(),
            if problem.plate_radius.is_some() { ", with the part's footprint on the table plate" } else { "" }
        )));
    };
    let mut edges = on_search_edge(&ours_eval.candidate, &bounds);
    if let Some(r) = problem.plate_radius {
        // Pressed against the rim: the plate bounds the search there.
        if footprint_radius(&points, &ours_eval.candidate.placement) >= PLATE_RIM_FRACTION * r {
            edges.push("the table plate's rim");
        }
    }
    if !edges.is_empty() {
        notes.push(format!(
            "warning: the best placement lies on the edge of the search region ({}): a better one may lie outside; widen [optimize] x_range_mm / y_range_mm / rotation_range_deg / tool_spin_range_deg{}.",
            edges.join(", "),
            if job.table_diameter.is_some() && !s.xy_given.iter().all(|g| *g) { " (x and y are bounded by the table plate and the reach)" } else { "" }
        ));
    }
    let cell = cell_of(job, &ours_eval.candidate);
    let model = DeviationModel::new(&job.robot, &cell).map_err(err)?;
    let poses = poses_along_path(&model, &points, &job.path);
    let max_speed: [f64; 6] = std::array::from_fn(|i| job.robot.joints[i].max_speed);
    let sched =
        linear_schedule(&model, &points, &poses, &toolpath.operations, s.upper, job.tolerance_metric, &limits, &max_speed);
    let infeasible =
        sched.limited_by.iter().filter(|l| **l == robomach::feed_schedule::FeedLimit::FeedCannotMeetTolerance).count();
    if infeasible > 0 {
        notes.push(format!(
            "{infeasible} points stay above the tolerance even at the smallest feed that still cuts (tool minimum, minimum chip thickness): feed alone cannot fix them, so they keep the programmed feed; see the remedies."
        ));
    }
    let raised = sched.limited_by.iter().filter(|l| **l == robomach::feed_schedule::FeedLimit::CycleTime).count();
    if raised > 0 {
        notes.push(format!(
            "{raised} points run faster than the tolerance allows, to keep the feed moves within {} times the programmed time ([optimize] max_cycle_time_ratio)",
            s.limits.max_cycle_time_ratio
        ));
    }
    let ours = plan(job, "robomach (model placement, linear schedule)", cell, &toolpath, sched.feed.clone())?;
    let compensation = if s.compensate {
        let scheduled = with_feeds(&points, &sched);
        Some(compensate(&model, &scheduled, &job.path, &toolpath.operations, 1e-7, 30))
    } else {
        None
    };
    let schedule_trials = schedule_trials(job, &toolpath, &ours)?;
    let remedies = remedies(job, inputs, &toolpath, &initial, &ours, compensation.as_ref())?;
    Ok(Optimization { points, initial, published, ours, compensation, notes, schedule_trials, remedies })
}

/// The unit of the before/after rows that count points: written as integers, without a unit.
pub const COUNT: &str = "count";

/// A footprint reaching this fraction of the plate radius touches the rim (the edge of the
/// search region).
pub const PLATE_RIM_FRACTION: f64 = 0.99;

/// The placement search box: the job's x and y ranges where given, else the box of the table
/// plate within the robot's reach ([`derived_bounds`]); rotation and tool spin from the job.
pub fn search_bounds(job: &Job) -> Result<PlacementBounds, RunError> {
    let s = &job.optimize;
    let mut b = s.bounds;
    if s.xy_given.iter().all(|g| *g) {
        return Ok(b);
    }
    let Some((x, y)) = derived_bounds(&job.robot, &job.cell, job.table_diameter.map(|d| d / 2.0)) else {
        return Err(RunError(format!(
            "{}: the table plate is out of the robot's reach ([table] position_mm): no placement to search",
            job.source.display()
        )));
    };
    if !s.xy_given[0] {
        b.x = x;
    }
    if !s.xy_given[1] {
        b.y = y;
    }
    Ok(b)
}

/// One row of the before/after table: quantity, unit ([`COUNT`] for counts), value of a plan.
pub type TableRow = (&'static str, &'static str, fn(&Plan) -> f64);

/// The quantities the before/after table compares, per plan.
pub fn table_rows() -> Vec<TableRow> {
    vec![
        ("points above the upper tolerance", COUNT, |p| p.summary.above_tolerance as f64),
        (UNREACHABLE_ROW, COUNT, |p| (p.summary.unreachable + p.summary.out_of_limits) as f64),
        (SINGULAR_ROW, COUNT, |p| p.summary.near_singularity as f64),
        ("process time", "s", |p| p.process_time),
        ("max deviation X", "mm", |p| p.summary.base.max_abs.x * 1e3),
        ("max deviation Y", "mm", |p| p.summary.base.max_abs.y * 1e3),
        ("max deviation Z", "mm", |p| p.summary.base.max_abs.z * 1e3),
        ("mean deviation X", "mm", |p| p.summary.base.mean_abs.x * 1e3),
        ("mean deviation Y", "mm", |p| p.summary.base.mean_abs.y * 1e3),
        ("mean deviation Z", "mm", |p| p.summary.base.mean_abs.z * 1e3),
        ("max |d| (period mean)", "mm", |p| p.summary.base.max_norm * 1e3),
        ("max |d| (period peak)", "mm", |p| {
            p.simulation.points.iter().filter(|d| d.cutting).map(|d| d.peak_norm).filter(|v| v.is_finite()).fold(0.0, f64::max)
                * 1e3
        }),
        ("mean |d| (period mean)", "mm", |p| p.summary.base.mean_norm * 1e3),
    ]
}

/// The before/after row counting the points without a pose in the limits.
pub const UNREACHABLE_ROW: &str = "unreachable or out-of-limit points";
/// The before/after row counting the points near a singularity.
pub const SINGULAR_ROW: &str = "points near a singularity";

/// Whether two plans' statistics are taken over the same points: both have a pose inside the
/// limits away from singularities at every toolpath point (all plans share the toolpath). A plan
/// that leaves points out can look better only because it leaves them out.
pub fn same_points(a: &DeviationSummary, b: &DeviationSummary) -> bool {
    a.infeasible() == 0 && b.infeasible() == 0
}

/// The improvement [%] of `other` over `initial` in the before/after row `row`; NaN ("N/A")
/// for a statistic over the evaluated points when the plans are not compared on the same points
/// ([`same_points`]). The feasibility counts and the process time (over all points) always compare.
pub fn row_improvement(row: &TableRow, initial: &Plan, other: &Plan) -> f64 {
    let over_all_points = matches!(row.0, UNREACHABLE_ROW | SINGULAR_ROW | "process time");
    if !over_all_points && !same_points(&initial.summary, &other.summary) {
        return f64::NAN;
    }
    improvement((row.2)(initial), (row.2)(other))
}

/// Improvement in percent (positive = better = smaller).
pub fn improvement(initial: f64, optimized: f64) -> f64 {
    if initial.abs() < 1e-300 { 0.0 } else { 100.0 * (initial - optimized) / initial.abs() }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::inputs::demo::{TestPart, demo_gcode};
    use crate::inputs::job_inputs::load_job_inputs;
    use robomach::feed_schedule::published_pass;
    use std::path::Path;

    /// The published case 2 (docs/data.md section 5): 10 mm end mill, climb, 15915 rpm, 2500 mm/min,
    /// a_p 10, a_e 1.5; feed scheduling with the upper tolerance 1.5 mm and the lower limit
    /// 0.75 mm on the quasi-static peak deviation, as the published quasi-static model checks.
    fn case2_job(dir: &Path, table: &str) -> Job {
        std::fs::write(dir.join("part.nc"), demo_gcode(&TestPart::default(), 5.0)).unwrap();
        let toml = format!(
            "tolerance_mm = 1.5\ntolerance_metric = \"peak\"\n[tool]\npreset = \"end-mill-10\"\n[table]\nposition_mm = [{table}]\n[path]\nsample_spacing_mm = 2\n\
             [[operation]]\nprogram = \"part.nc\"\naxial_depth_mm = 10\nradial_depth_mm = 1.5\nmode = \"climb\"\nspindle_rpm = 15915.494\nfeed_mm_min = 2500\n\
             [optimize]\nupper_tolerance_mm = 1.5\nlower_limit_mm = 0.75\ncoarse_steps = [3, 3, 4, 1]\ntool_spin_range_deg = [0, 0]\n"
        );
        let no_urdf =
            |_: &Path, _: Option<&str>, _: Option<[f64; 6]>| -> Result<robomach::robot::Robot, String> { Err("no URDF".into()) };
        Job::from_toml(&toml, &dir.join("case2.toml"), dir, &no_urdf).unwrap()
    }

    /// Case 2 (docs/data.md section 5) at table (1700, 0, 700), tolerance 1.5 mm on the period-peak
    /// deviation, lower limit 0.75 mm: the published behaviour (docs/model.md 6.3: violations
    /// fall by about half or more, process time grows, the feed alone cannot remove them all).
    /// - One Eq. 17 pass removes few (211 -> 204): Eq. 17 scales the feed by `F_des / F_app` as if
    ///   the force were proportional to it, but the edge forces (K_te a_p = 277 N per tooth with
    ///   docs/data.md's Al 7075 coefficients) do not scale, so the new force stays above `F_des`.
    /// - The published loop (8 passes on re-predicted deviations) leaves 54 (-74 %) at +21 %
    ///   time; each pass removes a share of the remaining excess, and a cluster's largest
    ///   deviation approaches the tolerance from above, so some always remain.
    /// - Ours (linear force model, time-optimal) removes all of them and is faster than the
    ///   initial plan (it raises the feed where the deviation allows).
    ///
    /// The pass records are re-checked by re-simulating the schedule through `simulate`.
    #[test]
    fn case2_published_loop_about_halves_violations_and_the_linear_schedule_removes_them() {
        let dir = std::env::temp_dir().join(format!("robomach-case2-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let job = case2_job(&dir, "1700, 0, 700");
        let tp = build_toolpath(&job, &load_job_inputs(&job).unwrap()).unwrap();
        let initial = plan(&job, "initial", job.cell, &tp, tp.points.iter().map(|p| p.feed).collect()).unwrap();
        let model = DeviationModel::new(&job.robot, &job.cell).unwrap();
        let poses = poses_along_path(&model, &tp.points, &job.path);
        let s = &job.optimize;
        let run = published_schedule(&model, &tp.points, &poses, &tp.operations, &published_settings(&job), &s.limits);
        assert_eq!(run.passes.len(), 1 + crate::inputs::job::PUBLISHED_PASSES);
        let n0 = initial.summary.above_tolerance;
        assert_eq!(run.passes[0].above_tolerance, n0);
        assert!(n0 > 100, "case 2 violates the tolerance here: {n0}");
        let (first, last) = (run.passes[1], *run.passes.last().unwrap());
        assert!(
            first.above_tolerance < n0 && first.above_tolerance * 10 > n0 * 9,
            "one pass removes few: {n0} -> {}",
            first.above_tolerance
        );
        assert!(last.above_tolerance * 10 <= n0 * 6, "the loop removes about half or more: {n0} -> {}", last.above_tolerance);
        assert!(last.above_tolerance > 0, "a cluster's largest deviation approaches the tolerance from above");
        let grow = last.process_time / initial.process_time - 1.0;
        assert!((0.05..0.6).contains(&grow), "time grows moderately: {grow}");
        // The records agree with an independent re-simulation of the schedule.
        let after = plan(&job, "eq17", job.cell, &tp, run.schedule.feed.clone()).unwrap();
        assert_eq!(after.summary.above_tolerance, last.above_tolerance);
        assert!((after.process_time - last.process_time).abs() < 1e-9 * last.process_time);
        // A first pass never raises a feed where the deviation is above the tolerance.
        let nominal: Vec<f64> = tp.points.iter().map(|p| p.feed).collect();
        let pass = published_pass(
            &model,
            &tp.points,
            &nominal,
            &initial.simulation.points,
            &tp.operations,
            &published_settings(&job),
            &s.limits,
        );
        for ((d, f), p) in initial.simulation.points.iter().zip(&pass.feed).zip(&tp.points) {
            if d.cutting && d.magnitude(job.tolerance_metric) > s.upper {
                assert!(*f <= p.feed, "never raises a feed above the tolerance");
            }
        }
        // Ours: no violation left, faster than the published loop.
        let max_speed: [f64; 6] = std::array::from_fn(|i| job.robot.joints[i].max_speed);
        let lin =
            linear_schedule(&model, &tp.points, &poses, &tp.operations, s.upper, job.tolerance_metric, &s.limits, &max_speed);
        let ours = plan(&job, "linear", job.cell, &tp, lin.feed).unwrap();
        assert_eq!(ours.summary.above_tolerance, 0);
        assert!(ours.process_time < last.process_time);
        eprintln!(
            "case 2 at (1700, 0, 700): above {n0} -> one pass {} -> {} passes {} (time {:.2} -> {:.2} s); linear {} ({:.2} s)",
            first.above_tolerance,
            run.passes.len() - 1,
            last.above_tolerance,
            initial.process_time,
            last.process_time,
            ours.summary.above_tolerance,
            ours.process_time
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Case 2 where the robot is softer (table (2100, 0, 650), peak deviations up to 2.8 mm): most
    /// of the excess is edge force, so neither schedule can halve the violations; ours removes every
    /// violation a feed can remove (each one left is at the tool's minimum feed per tooth).
    #[test]
    fn case2_on_a_soft_placement_the_violations_left_are_at_the_minimum_feed() {
        let dir = std::env::temp_dir().join(format!("robomach-case2s-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let job = case2_job(&dir, "2100, 0, 650");
        let tp = build_toolpath(&job, &load_job_inputs(&job).unwrap()).unwrap();
        let initial = plan(&job, "initial", job.cell, &tp, tp.points.iter().map(|p| p.feed).collect()).unwrap();
        let model = DeviationModel::new(&job.robot, &job.cell).unwrap();
        let poses = poses_along_path(&model, &tp.points, &job.path);
        let s = &job.optimize;
        let max_speed: [f64; 6] = std::array::from_fn(|i| job.robot.joints[i].max_speed);
        let lin =
            linear_schedule(&model, &tp.points, &poses, &tp.operations, s.upper, job.tolerance_metric, &s.limits, &max_speed);
        let ours = plan(&job, "linear", job.cell, &tp, lin.feed.clone()).unwrap();
        assert!(ours.summary.above_tolerance < initial.summary.above_tolerance);
        assert!(ours.summary.above_tolerance * 2 > initial.summary.above_tolerance);
        for (d, why) in ours.simulation.points.iter().zip(&lin.limited_by) {
            if d.cutting && d.magnitude(job.tolerance_metric) > s.upper {
                assert!(
                    matches!(
                        why,
                        robomach::feed_schedule::FeedLimit::FeedCannotMeetTolerance
                            | robomach::feed_schedule::FeedLimit::CycleTime
                    ),
                    "a violation a lower feed could remove within the cycle-time bound: {why:?}"
                );
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The published schedule's passes on case 2 at several table positions (the table of the
    /// issue-4 notes): `cargo test --release -p robomach-postproc --lib case2_published_passes_by_placement -- --ignored --nocapture`.
    #[test]
    #[ignore = "a table of figures for the notes (about a minute in debug), not a check"]
    fn case2_published_passes_by_placement() {
        let dir = std::env::temp_dir().join(format!("robomach-case2t-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for table in
            ["2100, 0, 650", "2450, 0, 400", "1900, 400, 650", "1800, 0, 650", "1700, 0, 700", "1600, 0, 800", "1500, 0, 900"]
        {
            let job = case2_job(&dir, table);
            let tp = build_toolpath(&job, &load_job_inputs(&job).unwrap()).unwrap();
            let model = DeviationModel::new(&job.robot, &job.cell).unwrap();
            let poses = poses_along_path(&model, &tp.points, &job.path);
            let s = &job.optimize;
            let run = published_schedule(&model, &tp.points, &poses, &tp.operations, &published_settings(&job), &s.limits);
            let t0 = run.passes[0].process_time;
            let passes: Vec<String> = run
                .passes
                .iter()
                .map(|r| format!("{} ({:+.0} %)", r.above_tolerance, 100.0 * (r.process_time / t0 - 1.0)))
                .collect();
            let max_speed: [f64; 6] = std::array::from_fn(|i| job.robot.joints[i].max_speed);
            let lin =
                linear_schedule(&model, &tp.points, &poses, &tp.operations, s.upper, job.tolerance_metric, &s.limits, &max_speed);
            let ours = plan(&job, "linear", job.cell, &tp, lin.feed).unwrap();
            eprintln!(
                "table ({table}): Eq. 17 passes {} | linear {} ({:+.0} %)",
                passes.join(", "),
                ours.summary.above_tolerance,
                100.0 * (ours.process_time / t0 - 1.0)
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
