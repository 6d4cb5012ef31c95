//! The files of an `optimize` run: the before/after table (CSV), the re-placed setup (a job
//! fragment), the scheduled and compensated programs (in their own dialects where possible, else
//! G-code), the Excel interchange of the scheduled plan, the workbook and the HTML report.

use crate::inputs::excel_interchange::{DEFAULT_JOINT_NAMES, InterchangeTable};
use crate::inputs::job::Job;
use crate::inputs::job_inputs::JobInputs;
use crate::outputs::atomic_write::{save_workbook_atomic, write_atomic_bytes};
use crate::outputs::interchange_workbook::write_interchange;
use crate::outputs::programs::{toolpath_gcode, write_plan_programs};
use crate::outputs::report_data::{optimization_report, write_report};
use crate::outputs::{FILE_DECIMALS, tidy};
use crate::pipeline::RunError;
use crate::pipeline::interchange_export::interchange_from_simulation;
use crate::pipeline::optimize::{COUNT, Optimization, Plan, row_improvement, table_rows};
use crate::pipeline::program_edits::PlanPrograms;
use crate::pipeline::report_maps::StiffnessMaps;
use robomach::toolpath::ClPoint;
use rust_xlsxwriter::{Format, Workbook};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The Excel interchange of a plan: time from the feeds, joint angles from its poses, mean
/// forces in the robot base.
pub fn plan_interchange(points: &[ClPoint], p: &Plan) -> InterchangeTable {
    interchange_from_simulation(points, &p.feed, &p.simulation).0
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
/// scheduled program in its own dialect where it is a dialect program (`scheduled`, from
/// [`scheduled_programs`](crate::pipeline::program_edits::scheduled_programs), into
/// `<stem>-scheduled/`), else as G-code, the compensated program likewise (`compensated`, into
/// `<stem>-compensated/`, else `<stem>-compensated.nc`), the Excel interchange, the workbook
/// and the HTML report (with the stiffness maps `maps`, if computed).
#[allow(clippy::too_many_arguments)]
pub fn write_optimize_files(
    job: &Job,
    inputs: &JobInputs,
    o: &Optimization,
    scheduled: &PlanPrograms,
    compensated: Option<&PlanPrograms>,
    maps: Option<StiffnessMaps>,
    dir: &Path,
    stem: &str,
) -> Result<OptimizeOutputs, RunError> {
    std::fs::create_dir_all(dir).map_err(|e| RunError(format!("{}: cannot create the output directory: {e}", dir.display())))?;
    let io = |p: &Path, e: std::io::Error| RunError(format!("{}: {e}", p.display()));
    let mut files = Vec::new();
    // Before/after table (CSV) and the text.
    let mut csv = String::from("quantity,unit,initial,published,published improvement %,robomach,robomach improvement %\n");
    for row in table_rows() {
        let (name, unit, f) = row;
        let decimals = if unit == COUNT { 0 } else { FILE_DECIMALS as usize };
        // Not available (NaN) is an empty field.
        let value = |v: f64| if v.is_finite() { format!("{:.decimals$}", tidy(v, decimals as i32)) } else { String::new() };
        let percent = |v: f64| if v.is_finite() { format!("{:.2}", tidy(v, 2)) } else { String::new() };
        let i = f(&o.initial);
        let (pv, pi) = o
            .published
            .as_ref()
            .map_or((String::new(), String::new()), |p| (value(f(p)), percent(row_improvement(&row, &o.initial, p))));
        let (ov, oi) = (value(f(&o.ours)), percent(row_improvement(&row, &o.initial, &o.ours)));
        let _ = writeln!(csv, "{name},{unit},{},{pv},{pi},{ov},{oi}", value(i));
    }
    let p = dir.join(format!("{stem}-before-after.csv"));
    write_atomic_bytes(&p, csv.as_bytes()).map_err(|e| io(&p, e))?;
    files.push(p);
    // Re-placed setup as a job fragment.
    let pl = &o.ours.cell.placement;
    let setup = format!(
        "# robomach optimize: re-placed setup for {}\n# paste into the job file (replaces [placement] and path.tool_spin_deg)\n[placement]\nx_mm = {:.3}\ny_mm = {:.3}\nz_mm = {:.3}\nrotation_deg = {:.4}\n\n[path]\ntool_spin_deg = {:.4}\n",
        job.source.display(),
        tidy(pl.x * 1e3, 3),
        tidy(pl.y * 1e3, 3),
        tidy(pl.z * 1e3, 3),
        tidy(pl.rotation.to_degrees(), 4),
        tidy(o.ours.cell.tool_spin.to_degrees(), 4)
    );
    let p = dir.join(format!("{stem}-setup.toml"));
    write_atomic_bytes(&p, setup.as_bytes()).map_err(|e| io(&p, e))?;
    files.push(p);
    // Scheduled programs in their own dialects (feeds and the new placement); the G-code
    // toolpath writer for the operations that cannot be (and for the compensated toolpath).
    let mut notes = Vec::new();
    let written = write_plan_programs(inputs, scheduled, &dir.join(format!("{stem}-scheduled"))).map_err(RunError)?;
    for (_, w) in &written {
        files.extend(w.iter().map(|w| w.path.clone()));
    }
    notes.extend(scheduled.notes.iter().cloned());
    if written.is_empty() || !scheduled.not_rewritten.is_empty() {
        let p = dir.join(format!("{stem}-scheduled.nc"));
        write_atomic_bytes(
            &p,
            toolpath_gcode(&format!("{}: feed-scheduled by robomach", job.title), &o.points, &o.ours.feed).as_bytes(),
        )
        .map_err(|e| io(&p, e))?;
        files.push(p);
    }
    if let (Some(c), Some(compensated)) = (&o.compensation, compensated) {
        let written = write_plan_programs(inputs, compensated, &dir.join(format!("{stem}-compensated"))).map_err(RunError)?;
        for (_, w) in &written {
            files.extend(w.iter().map(|w| w.path.clone()));
        }
        notes.extend(compensated.notes.iter().map(|n| format!("compensated program: {n}")));
        // G-code for the operations not written in their dialect.
        if written.is_empty() || !compensated.not_rewritten.is_empty() {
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
    // Workbook: before/after table, setups, feeds along the path, schedule trade-off, remedies.
    let p = dir.join(format!("{stem}-optimize.xlsx"));
    let mut wb = Workbook::new();
    write_optimize_workbook(&mut wb, o, job.tolerance).map_err(|e| RunError(format!("{}: {e}", p.display())))?;
    save_workbook_atomic(&p, &mut wb).map_err(|e| RunError(e.to_string()))?;
    files.push(p);
    if job.report {
        let load: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
        files.push(write_report(&optimization_report(job, o, maps, &load), dir, stem)?);
    }
    Ok(OptimizeOutputs { files, notes })
}

/// The optimize workbook; `tolerance` [m] is drawn as a line on the deviation chart.
fn write_optimize_workbook(wb: &mut Workbook, o: &Optimization, tolerance: f64) -> Result<(), rust_xlsxwriter::XlsxError> {
    let bold = Format::new().set_bold();
    let num = Format::new().set_num_format("0.000");
    let int = Format::new().set_num_format("0");
    let ws = wb.add_worksheet();
    ws.set_name("Before-After")?;
    ws.set_column_width(0, 40)?;
    let heads = ["", "initial", "published", "improvement %", "robomach", "improvement %"];
    for (c, h) in heads.iter().enumerate() {
        ws.write_string_with_format(0, c as u16, *h, &bold)?;
    }
    let cell =
        |ws: &mut rust_xlsxwriter::Worksheet, r: u32, c: u16, v: f64, fmt: &Format| -> Result<(), rust_xlsxwriter::XlsxError> {
            if v.is_finite() {
                ws.write_number_with_format(r, c, tidy(v, FILE_DECIMALS), fmt)?;
            } else {
                ws.write_string(r, c, "N/A")?;
            }
            Ok(())
        };
    for (r, table_row) in table_rows().into_iter().enumerate() {
        let (name, unit, f) = table_row;
        let row = r as u32 + 1;
        let label = if unit == COUNT { name.to_string() } else { format!("{name} [{unit}]") };
        ws.write_string(row, 0, label)?;
        let fmt = if unit == COUNT { &int } else { &num };
        cell(ws, row, 1, f(&o.initial), fmt)?;
        if let Some(p) = &o.published {
            cell(ws, row, 2, f(p), fmt)?;
            cell(ws, row, 3, row_improvement(&table_row, &o.initial, p), &num)?;
        }
        cell(ws, row, 4, f(&o.ours), fmt)?;
        cell(ws, row, 5, row_improvement(&table_row, &o.initial, &o.ours), &num)?;
    }
    let path_length = path_lengths_mm(&o.points);
    add_feed_charts(ws, o, path_length.last().copied().unwrap_or(0.0), tolerance)?;
    let ws = wb.add_worksheet();
    ws.set_name("Setups")?;
    for (c, h) in ["plan", "x [mm]", "y [mm]", "z [mm]", "rotation [deg]", "tool spin [deg]"].iter().enumerate() {
        ws.write_string_with_format(0, c as u16, *h, &bold)?;
    }
    for (r, p) in o.plans().iter().enumerate() {
        let row = r as u32 + 1;
        let pl = &p.cell.placement;
        ws.write_string(row, 0, &p.name)?;
        for (c, v) in
            [pl.x * 1e3, pl.y * 1e3, pl.z * 1e3, pl.rotation.to_degrees(), p.cell.tool_spin.to_degrees()].iter().enumerate()
        {
            ws.write_number_with_format(row, c as u16 + 1, tidy(*v, FILE_DECIMALS), &num)?;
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
        "path length [mm]",
    ];
    for (c, h) in heads.iter().enumerate() {
        ws.write_string_with_format(0, c as u16, *h, &bold)?;
    }
    for (i, pt) in o.points.iter().enumerate() {
        let row = i as u32 + 1;
        ws.write_number(row, 0, crate::outputs::one_based(i) as f64)?;
        for k in 0..3 {
            ws.write_number(row, 1 + k as u16, tidy(pt.position[k] * 1e3, FILE_DECIMALS))?;
        }
        ws.write_number(row, 4, tidy(o.initial.feed[i] * 60e3, FILE_DECIMALS))?;
        if let Some(p) = &o.published {
            ws.write_number(row, 5, tidy(p.feed[i] * 60e3, FILE_DECIMALS))?;
        }
        ws.write_number(row, 6, tidy(o.ours.feed[i] * 60e3, FILE_DECIMALS))?;
        for (c, plan) in [(7u16, &o.initial), (8, &o.ours)] {
            let d = plan.simulation.points[i].deviation_base.mean.norm() * 1e3;
            if d.is_finite() {
                ws.write_number(row, c, tidy(d, FILE_DECIMALS))?;
            }
        }
        ws.write_number(row, FEEDS_PATH_LENGTH_COLUMN, tidy(path_length[i], FILE_DECIMALS))?;
    }
    ws.set_freeze_panes(1, 0)?;
    crate::outputs::workbook_charts::three_colour_scale(
        ws,
        1,
        o.points.len() as u32,
        7,
        8,
        crate::outputs::workbook_charts::SCALE_GOOD_TO_BAD,
    )?;
    write_trade_off_sheet(wb, o)?;
    Ok(())
}

/// "Feeds" sheet column of the distance along the toolpath.
const FEEDS_PATH_LENGTH_COLUMN: u16 = 9;

/// Distance along the toolpath (part frame) to each point [mm].
fn path_lengths_mm(points: &[ClPoint]) -> Vec<f64> {
    let mut along = crate::outputs::deviation_tables::PathLength::default();
    points.iter().map(|p| along.to(p.position) * 1e3).collect()
}

/// The "Trade-off" sheet: every feed schedule tried (points above tolerance against feed-move
/// time, with a scatter chart), then the remedies for what feed alone cannot fix, each with its
/// effect predicted by the model (the same rows as the report's tables).
fn write_trade_off_sheet(wb: &mut Workbook, o: &Optimization) -> Result<(), rust_xlsxwriter::XlsxError> {
    use rust_xlsxwriter::{Chart, ChartType};
    let bold = Format::new().set_bold();
    let num = Format::new().set_num_format("0.000");
    let ws = wb.add_worksheet();
    ws.set_name("Trade-off")?;
    ws.set_column_width(0, 44)?;
    for (c, h) in ["schedule", "cycle-time bound", "points above tolerance", "feed-move time [s]", "chosen"].iter().enumerate() {
        ws.write_string_with_format(0, c as u16, *h, &bold)?;
    }
    for (r, t) in o.schedule_trials.iter().enumerate() {
        let row = r as u32 + 1;
        ws.write_string(row, 0, &t.name)?;
        if t.max_cycle_time_ratio.is_finite() {
            ws.write_number_with_format(row, 1, tidy(t.max_cycle_time_ratio, FILE_DECIMALS), &num)?;
        } else {
            ws.write_string(row, 1, crate::outputs::text::cycle_bound_text(t.max_cycle_time_ratio))?;
        }
        ws.write_number(row, 2, t.above_tolerance as f64)?;
        ws.write_number_with_format(row, 3, tidy(t.process_time, FILE_DECIMALS), &num)?;
        ws.write_string(row, 4, if t.chosen { "yes" } else { "" })?;
    }
    ws.set_freeze_panes(1, 0)?;
    let n = o.schedule_trials.len() as u32;
    if n > 0 {
        let mut chart = Chart::new(ChartType::ScatterStraightWithMarkers);
        chart.title().set_name("Points above tolerance vs feed-move time of the schedules tried");
        chart.x_axis().set_name("feed-move time [s]");
        chart.y_axis().set_name("points above tolerance");
        chart.legend().set_hidden();
        chart.add_series().set_name("schedules").set_categories(("Trade-off", 1, 3, n, 3)).set_values(("Trade-off", 1, 2, n, 2));
        ws.insert_chart(1, 6, &chart)?;
    }
    let first = n + 3;
    ws.write_string_with_format(first, 0, "remedy (where feed alone cannot reach the tolerance)", &bold)?;
    if o.remedies.is_empty() {
        ws.write_string(first + 1, 0, "none needed: the chosen schedule keeps every reachable point in tolerance")?;
        return Ok(());
    }
    for (c, h) in ["points above tolerance", "feed-move time [s]", "how it was evaluated"].iter().enumerate() {
        ws.write_string_with_format(first, c as u16 + 2, *h, &bold)?;
    }
    for (r, m) in o.remedies.iter().enumerate() {
        let row = first + 1 + r as u32;
        ws.write_string(row, 0, &m.action)?;
        ws.write_number(row, 2, m.above_tolerance as f64)?;
        if m.process_time.is_finite() {
            ws.write_number_with_format(row, 3, tidy(m.process_time, FILE_DECIMALS), &num)?;
        } else {
            ws.write_string(row, 3, "N/A")?;
        }
        ws.write_string(row, 4, &m.detail)?;
    }
    Ok(())
}

/// Charts of the "Feeds" sheet's series against the path length, on the before/after sheet; the
/// deviation chart carries the tolerance line (its two points written right of the charts).
fn add_feed_charts(
    ws: &mut rust_xlsxwriter::Worksheet,
    o: &Optimization,
    length_mm: f64,
    tolerance: f64,
) -> Result<(), rust_xlsxwriter::XlsxError> {
    use crate::outputs::workbook_charts::{ChartData, add_tolerance_line, insert_charts, line_chart};
    if o.points.is_empty() {
        return Ok(());
    }
    let data = ChartData { sheet: "Feeds", first_row: 1, last_row: o.points.len() as u32, x_col: FEEDS_PATH_LENGTH_COLUMN };
    let mut feeds = vec![("initial", 4u16)];
    if o.published.is_some() {
        feeds.push(("published", 5));
    }
    feeds.push(("robomach", 6));
    let x = "path length [mm]";
    let mut deviation =
        line_chart("Deviation magnitude before and after", x, "|d| period mean [mm]", &data, &[("initial", 7), ("robomach", 8)]);
    add_tolerance_line(ws, "Before-After", TOLERANCE_LINE_COLUMN, length_mm, tolerance * 1e3, &mut deviation)?;
    let charts = [line_chart("Feed rate along the toolpath", x, "feed [mm/min]", &data, &feeds), deviation];
    insert_charts(ws, 1, 7, &charts)
}

/// "Before-After" sheet column of the tolerance line's two points (right of the charts).
const TOLERANCE_LINE_COLUMN: u16 = 24;
