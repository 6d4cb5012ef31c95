//! The `optimize` job (digital-model.md section 6): re-place the workpiece and schedule the
//! feed, the published way (Eq. 16 + stiffness maps, Eq. 17) and robomach's way (model-based
//! placement, linear-force time-optimal schedule), compensate the deflection, and compare
//! everything with the initial plan in a table like the published one.
//!
//! The CLI and the Python plugin call [`optimize`] and [`write_optimize_outputs`]; the algorithms
//! live in the core crate (`placement`, `feed_schedule`, `compensation`).

use crate::atomic_write::{save_workbook_atomic, write_atomic_bytes};
use crate::excel_interchange::{DEFAULT_JOINT_NAMES, InterchangeTable, write_interchange};
use crate::job::Job;
use crate::program_rewrite::{CompensationEditSettings, FeedEditSettings, write_compensated_programs, write_plan_programs};
use crate::progress::DelayedProgress;
use crate::simulate::{JobToolpath, RunError, Simulation, build_toolpath, simulate_toolpath};
use robomach::cell::Cell;
use robomach::compensation::{Compensation, compensate};
use robomach::deviation::DeviationSummary;
use robomach::feed_schedule::{FeedSchedule, PublishedSettings, linear_schedule, process_time, published_schedule, with_feeds};
use robomach::milling_forces::MillingMode;
use robomach::placement::{Candidate, Evaluation, Objective, PlacementProblem, optimize_placement, published_placement};
use robomach::quasi_static::{DeviationModel, poses_along_path, summarize};
use robomach::toolpath::{ClPoint, MotionKind};
use rust_xlsxwriter::{Format, Workbook};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One plan: a setup, a feed per point, and its prediction.
#[derive(Debug, Clone)]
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

/// The result of an optimization run.
#[derive(Debug, Clone)]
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
}

fn plan(job: &Job, name: &str, cell: Cell, toolpath: &JobToolpath, feed: Vec<f64>) -> Result<Plan, RunError> {
    let scheduled = JobToolpath {
        points: toolpath.points.iter().zip(&feed).map(|(p, &f)| ClPoint { feed: f, ..*p }).collect(),
        ..toolpath.clone()
    };
    let simulation = simulate_toolpath(job, &cell, &scheduled, false)?;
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

/// Run the whole optimization of a job.
pub fn optimize(job: &Job, show_progress: bool) -> Result<Optimization, RunError> {
    let toolpath = build_toolpath(job)?;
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
    };
    let modes: Vec<Option<MillingMode>> = job.operations.iter().map(|o| Some(o.engagement.mode)).collect();
    let mode = |i: usize| modes.get(i).copied().flatten();
    let err = |e: robomach::robot::RobotError| RunError(format!("robot model: {e}"));
    // Published: Eq. 16 orientation, position from the maps over the footprint, Eq. 17 feeds.
    let published_eval: Option<Evaluation> = published_placement(&problem, &s.bounds, 5, &mode).map_err(err)?;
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
    let bar = DelayedProgress::new("placement", s.coarse.iter().map(|&n| n.max(1)).product(), show_progress);
    let mut starts = vec![Candidate { placement: job.cell.placement, tool_spin: job.cell.tool_spin }];
    if let Some(e) = &published_eval {
        starts.push(e.candidate);
    }
    let ours_eval =
        optimize_placement(&problem, &s.bounds, objective, s.coarse, &starts, &|d, t| bar.update(d, t)).map_err(err)?;
    bar.finish();
    let Some(ours_eval) = ours_eval else {
        return Err(RunError(format!(
            "{}: no feasible placement in the search box (every toolpath point must be reachable inside the limits, on one branch, away from singularities)",
            job.source.display()
        )));
    };
    let cell = cell_of(job, &ours_eval.candidate);
    let model = DeviationModel::new(&job.robot, &cell).map_err(err)?;
    let poses = poses_along_path(&model, &points, &job.path);
    let max_speed: [f64; 6] = std::array::from_fn(|i| job.robot.joints[i].max_speed);
    let sched =
        linear_schedule(&model, &points, &poses, &toolpath.operations, s.upper, job.tolerance_metric, &limits, &max_speed);
    let infeasible = sched.limited_by.iter().filter(|l| **l == robomach::feed_schedule::FeedLimit::ToolMinimum).count();
    if infeasible > 0 {
        notes.push(format!(
            "{infeasible} points stay above the tolerance even at the tool's minimum feed: the depths of cut must change there."
        ));
    }
    let ours = plan(job, "robomach (model placement, linear schedule)", cell, &toolpath, sched.feed.clone())?;
    let compensation = if s.compensate {
        let scheduled = with_feeds(&points, &sched);
        Some(compensate(&model, &scheduled, &job.path, &toolpath.operations, 1e-7, 30))
    } else {
        None
    };
    Ok(Optimization { points, initial, published, ours, compensation, notes })
}

/// One row of the before/after table: quantity, unit, value of a plan.
type TableRow = (&'static str, &'static str, fn(&Plan) -> f64);

/// Rows of the before/after table.
fn table_rows() -> Vec<TableRow> {
    vec![
        ("points above the upper tolerance", "", |p| p.summary.above_tolerance as f64),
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

/// Improvement in percent (positive = better = smaller).
fn improvement(initial: f64, optimized: f64) -> f64 {
    if initial.abs() < 1e-300 { 0.0 } else { 100.0 * (initial - optimized) / initial.abs() }
}

fn plans(o: &Optimization) -> Vec<&Plan> {
    let mut v = vec![&o.initial];
    if let Some(p) = &o.published {
        v.push(p);
    }
    v.push(&o.ours);
    v
}

/// The before/after table as text (what the CLI prints).
pub fn before_after_text(o: &Optimization) -> String {
    let mut t = String::new();
    let _ =
        writeln!(t, "{:<36} {:>12}  {:>12} {:>8}  {:>12} {:>8}", "", "initial", "published", "impr. %", "robomach", "impr. %");
    for (name, unit, f) in table_rows() {
        let label = if unit.is_empty() { name.to_string() } else { format!("{name} [{unit}]") };
        let i = f(&o.initial);
        let (pv, pi) = o.published.as_ref().map_or((f64::NAN, f64::NAN), |p| (f(p), improvement(i, f(p))));
        let ov = f(&o.ours);
        let _ = writeln!(t, "{label:<36} {i:>12.4}  {pv:>12.4} {pi:>8.1}  {ov:>12.4} {:>8.1}", improvement(i, ov));
    }
    for p in plans(o) {
        let pl = &p.cell.placement;
        let _ = writeln!(
            t,
            "setup {:<45} x {:8.1} mm, y {:8.1} mm, rotation {:7.2} deg, tool spin {:6.2} deg",
            p.name,
            pl.x * 1e3,
            pl.y * 1e3,
            pl.rotation.to_degrees(),
            p.cell.tool_spin.to_degrees()
        );
    }
    if let Some(c) = &o.compensation {
        let _ = writeln!(
            t,
            "compensation: {} iterations, converged {}, max residual {:.6} mm",
            c.iterations,
            c.converged,
            c.max_residual() * 1e3
        );
    }
    for n in &o.notes {
        let _ = writeln!(t, "note: {n}");
    }
    t
}

/// G-code of a toolpath with per-point feeds (part frame, mm, G1 per point, F in mm/min):
/// the fallback writer for programs that are not rewritten in their own dialect.
pub fn toolpath_gcode(title: &str, points: &[ClPoint], feed: &[f64]) -> String {
    let mut g = String::with_capacity(points.len() * 40);
    let _ = writeln!(g, "%");
    // G-code comments do not nest: keep the title's own parentheses out of the comment.
    let title: String = title
        .chars()
        .map(|c| match c {
            '(' => '[',
            ')' => ']',
            c if c.is_control() => ' ',
            c => c,
        })
        .collect();
    let _ = writeln!(g, "({title})");
    let _ = writeln!(g, "(written by robomach: one block per toolpath point, part frame, mm, feeds mm/min)");
    let _ = writeln!(g, "G21 G90 G94 G17");
    let mut last_f = f64::NAN;
    for (p, &f) in points.iter().zip(feed) {
        let (x, y, z) = (p.position.x * 1e3, p.position.y * 1e3, p.position.z * 1e3);
        if p.kind == MotionKind::Rapid {
            let _ = writeln!(g, "G0 X{x:.4} Y{y:.4} Z{z:.4}");
        } else {
            let fm = (f * 60e3 * 10.0).round() / 10.0;
            if fm != last_f {
                let _ = writeln!(g, "G1 X{x:.4} Y{y:.4} Z{z:.4} F{fm:.1}");
                last_f = fm;
            } else {
                let _ = writeln!(g, "G1 X{x:.4} Y{y:.4} Z{z:.4}");
            }
        }
    }
    let _ = writeln!(g, "M30");
    let _ = writeln!(g, "%");
    g
}

/// The Excel interchange of a plan: time from the feeds, joint angles from its poses, mean
/// forces in the robot base.
pub fn plan_interchange(points: &[ClPoint], p: &Plan) -> InterchangeTable {
    crate::excel_export::interchange_from_simulation(points, &p.feed, &p.simulation).0
}

/// What [`write_optimize_outputs`] wrote.
#[derive(Debug, Clone, Default)]
pub struct OptimizeOutputs {
    /// Files written.
    pub files: Vec<PathBuf>,
    /// What could not be written in the program's own dialect, and why.
    pub notes: Vec<String>,
}

/// Write the optimization outputs into `dir`: the before/after table, the re-placed setup, the
/// scheduled program in its own dialect where it is a dialect program
/// ([`write_plan_programs`], into `<stem>-scheduled/`), else as G-code, the compensated
/// program likewise ([`write_compensated_programs`], into `<stem>-compensated/`, else
/// `<stem>-compensated.nc`), the Excel interchange and the workbook.
pub fn write_optimize_outputs(job: &Job, o: &Optimization, dir: &Path, stem: &str) -> Result<OptimizeOutputs, RunError> {
    std::fs::create_dir_all(dir).map_err(|e| RunError(format!("{}: cannot create the output directory: {e}", dir.display())))?;
    let io = |p: &Path, e: std::io::Error| RunError(format!("{}: {e}", p.display()));
    let mut files = Vec::new();
    // Before/after table (CSV) and the text.
    let mut csv = String::from("quantity,unit,initial,published,published improvement %,robomach,robomach improvement %\n");
    for (name, unit, f) in table_rows() {
        let i = f(&o.initial);
        let (pv, pi) = o
            .published
            .as_ref()
            .map_or((String::new(), String::new()), |p| (format!("{:.6}", f(p)), format!("{:.2}", improvement(i, f(p)))));
        let _ = writeln!(csv, "{name},{unit},{i:.6},{pv},{pi},{:.6},{:.2}", f(&o.ours), improvement(i, f(&o.ours)));
    }
    let p = dir.join(format!("{stem}-before-after.csv"));
    write_atomic_bytes(&p, csv.as_bytes()).map_err(|e| io(&p, e))?;
    files.push(p);
    // Re-placed setup as a job fragment.
    let pl = &o.ours.cell.placement;
    let setup = format!(
        "# robomach optimize: re-placed setup for {}\n# paste into the job file (replaces [placement] and path.tool_spin_deg)\n[placement]\nx_mm = {:.3}\ny_mm = {:.3}\nz_mm = {:.3}\nrotation_deg = {:.4}\n\n[path]\ntool_spin_deg = {:.4}\n",
        job.source.display(),
        pl.x * 1e3,
        pl.y * 1e3,
        pl.z * 1e3,
        pl.rotation.to_degrees(),
        o.ours.cell.tool_spin.to_degrees()
    );
    let p = dir.join(format!("{stem}-setup.toml"));
    write_atomic_bytes(&p, setup.as_bytes()).map_err(|e| io(&p, e))?;
    files.push(p);
    // Scheduled programs in their own dialects (feeds and the new placement); the G-code
    // toolpath writer for the operations that cannot be (and for the compensated toolpath).
    let mut notes = Vec::new();
    let programs = write_plan_programs(
        job,
        &o.points,
        &o.ours.feed,
        &o.ours.cell,
        &dir.join(format!("{stem}-scheduled")),
        &FeedEditSettings::default(),
    )
    .map_err(RunError)?;
    for (_, written) in &programs.written {
        files.extend(written.iter().map(|w| w.path.clone()));
    }
    notes.extend(programs.notes.iter().cloned());
    if programs.written.is_empty() || !programs.not_rewritten.is_empty() {
        let p = dir.join(format!("{stem}-scheduled.nc"));
        write_atomic_bytes(
            &p,
            toolpath_gcode(&format!("{}: feed-scheduled by robomach", job.title), &o.points, &o.ours.feed).as_bytes(),
        )
        .map_err(|e| io(&p, e))?;
        files.push(p);
    }
    if let Some(c) = &o.compensation {
        let compensated = write_compensated_programs(
            job,
            &o.points,
            &c.points,
            &o.ours.feed,
            &o.ours.cell,
            &dir.join(format!("{stem}-compensated")),
            &CompensationEditSettings::default(),
        )
        .map_err(RunError)?;
        for (_, written) in &compensated.written {
            files.extend(written.iter().map(|w| w.path.clone()));
        }
        notes.extend(compensated.notes.iter().map(|n| format!("compensated program: {n}")));
        // G-code for the operations not written in their dialect.
        if compensated.written.is_empty() || !compensated.not_rewritten.is_empty() {
            let p = dir.join(format!("{stem}-compensated.nc"));
            let feeds: Vec<f64> = c.points.iter().map(|p| p.feed).collect();
            write_atomic_bytes(
                &p,
                toolpath_gcode(
                    &format!("{}: feed-scheduled and deflection-compensated by robomach", job.title),
                    &c.points,
                    &feeds,
                )
                .as_bytes(),
            )
            .map_err(|e| io(&p, e))?;
            files.push(p);
        }
    }
    let p = dir.join(format!("{stem}-scheduled-interchange.xlsx"));
    write_interchange(&p, &plan_interchange(&o.points, &o.ours), &DEFAULT_JOINT_NAMES).map_err(|e| RunError(e.to_string()))?;
    files.push(p);
    // Workbook: before/after table, setups, feeds along the path.
    let p = dir.join(format!("{stem}-optimize.xlsx"));
    let mut wb = Workbook::new();
    write_optimize_workbook(&mut wb, o).map_err(|e| RunError(format!("{}: {e}", p.display())))?;
    save_workbook_atomic(&p, &mut wb).map_err(|e| RunError(e.to_string()))?;
    files.push(p);
    if job.report {
        files.push(crate::report_data::write_report(&crate::report_data::optimization_report(job, o, true), dir, stem)?);
    }
    Ok(OptimizeOutputs { files, notes })
}

fn write_optimize_workbook(wb: &mut Workbook, o: &Optimization) -> Result<(), rust_xlsxwriter::XlsxError> {
    let bold = Format::new().set_bold();
    let num = Format::new().set_num_format("0.000");
    let ws = wb.add_worksheet();
    ws.set_name("Before-After")?;
    ws.set_column_width(0, 40)?;
    let heads = ["", "initial", "published", "improvement %", "robomach", "improvement %"];
    for (c, h) in heads.iter().enumerate() {
        ws.write_string_with_format(0, c as u16, *h, &bold)?;
    }
    for (r, (name, unit, f)) in table_rows().into_iter().enumerate() {
        let row = r as u32 + 1;
        let label = if unit.is_empty() { name.to_string() } else { format!("{name} [{unit}]") };
        ws.write_string(row, 0, label)?;
        let i = f(&o.initial);
        ws.write_number_with_format(row, 1, i, &num)?;
        if let Some(p) = &o.published {
            ws.write_number_with_format(row, 2, f(p), &num)?;
            ws.write_number_with_format(row, 3, improvement(i, f(p)), &num)?;
        }
        ws.write_number_with_format(row, 4, f(&o.ours), &num)?;
        ws.write_number_with_format(row, 5, improvement(i, f(&o.ours)), &num)?;
    }
    add_feed_charts(ws, o)?;
    let ws = wb.add_worksheet();
    ws.set_name("Setups")?;
    for (c, h) in ["plan", "x [mm]", "y [mm]", "z [mm]", "rotation [deg]", "tool spin [deg]"].iter().enumerate() {
        ws.write_string_with_format(0, c as u16, *h, &bold)?;
    }
    for (r, p) in plans(o).iter().enumerate() {
        let row = r as u32 + 1;
        let pl = &p.cell.placement;
        ws.write_string(row, 0, &p.name)?;
        for (c, v) in
            [pl.x * 1e3, pl.y * 1e3, pl.z * 1e3, pl.rotation.to_degrees(), p.cell.tool_spin.to_degrees()].iter().enumerate()
        {
            ws.write_number_with_format(row, c as u16 + 1, *v, &num)?;
        }
    }
    let ws = wb.add_worksheet_with_constant_memory()?;
    ws.set_name("Feeds")?;
    let heads = [
        "index",
        "x part [mm]",
        "y part [mm]",
        "z part [mm]",
        "feed initial [mm/min]",
        "feed published [mm/min]",
        "feed robomach [mm/min]",
        "|d| initial [mm]",
        "|d| robomach [mm]",
    ];
    for (c, h) in heads.iter().enumerate() {
        ws.write_string_with_format(0, c as u16, *h, &bold)?;
    }
    for (i, pt) in o.points.iter().enumerate() {
        let row = i as u32 + 1;
        ws.write_number(row, 0, i as f64)?;
        for k in 0..3 {
            ws.write_number(row, 1 + k as u16, pt.position[k] * 1e3)?;
        }
        ws.write_number(row, 4, o.initial.feed[i] * 60e3)?;
        if let Some(p) = &o.published {
            ws.write_number(row, 5, p.feed[i] * 60e3)?;
        }
        ws.write_number(row, 6, o.ours.feed[i] * 60e3)?;
        for (c, plan) in [(7u16, &o.initial), (8, &o.ours)] {
            let d = plan.simulation.points[i].deviation_base.mean.norm() * 1e3;
            if d.is_finite() {
                ws.write_number(row, c, d)?;
            }
        }
    }
    crate::workbook_charts::three_colour_scale(ws, 1, o.points.len() as u32, 7, 8, crate::workbook_charts::SCALE_GOOD_TO_BAD)?;
    Ok(())
}

/// Charts of the "Feeds" sheet's series, on the before/after sheet.
fn add_feed_charts(ws: &mut rust_xlsxwriter::Worksheet, o: &Optimization) -> Result<(), rust_xlsxwriter::XlsxError> {
    use crate::workbook_charts::{ChartData, insert_charts, line_chart};
    if o.points.is_empty() {
        return Ok(());
    }
    let data = ChartData { sheet: "Feeds", first_row: 1, last_row: o.points.len() as u32, x_col: 0 };
    let mut feeds = vec![("initial", 4u16)];
    if o.published.is_some() {
        feeds.push(("published", 5));
    }
    feeds.push(("robomach", 6));
    let charts = [
        line_chart("Feed rate along the toolpath", "point index", "feed [mm/min]", &data, &feeds),
        line_chart(
            "Deviation magnitude before and after",
            "point index",
            "|d| period mean [mm]",
            &data,
            &[("initial", 7), ("robomach", 8)],
        ),
    ];
    insert_charts(ws, 1, 7, &charts)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::demo::{TestPart, demo_gcode};
    use robomach::feed_schedule::published_pass;

    /// The published case 2 (data.md section 5): 10 mm end mill, climb, 15915 rpm, 2500 mm/min,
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

    /// Case 2 (data.md section 5) at table (1700, 0, 700), tolerance 1.5 mm on the period-peak
    /// deviation, lower limit 0.75 mm: the published behaviour (digital-model.md 6.3: violations
    /// fall by about half or more, process time grows, the feed alone cannot remove them all).
    /// - One Eq. 17 pass removes few (211 -> 204): Eq. 17 scales the feed by `F_des / F_app` as if
    ///   the force were proportional to it, but the edge forces (K_te a_p = 277 N per tooth with
    ///   data.md's Al 7075 coefficients) do not scale, so the new force stays above `F_des`.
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
        let tp = build_toolpath(&job).unwrap();
        let initial = plan(&job, "initial", job.cell, &tp, tp.points.iter().map(|p| p.feed).collect()).unwrap();
        let model = DeviationModel::new(&job.robot, &job.cell).unwrap();
        let poses = poses_along_path(&model, &tp.points, &job.path);
        let s = &job.optimize;
        let run = published_schedule(&model, &tp.points, &poses, &tp.operations, &published_settings(&job), &s.limits);
        assert_eq!(run.passes.len(), 1 + crate::job::PUBLISHED_PASSES);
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
        let tp = build_toolpath(&job).unwrap();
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
                assert_eq!(*why, robomach::feed_schedule::FeedLimit::ToolMinimum, "a violation a lower feed could remove");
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
            let tp = build_toolpath(&job).unwrap();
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
