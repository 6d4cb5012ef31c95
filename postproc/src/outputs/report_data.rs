//! Builds the HTML report's data ([`ReportData`]) from the results of `simulate` and `optimize`
//! (with the stiffness maps of [`crate::pipeline::report_maps`], when computed) and writes the
//! report beside the other outputs.

use crate::inputs::job::Job;
use crate::outputs::html_report::{CellSketch, DynamicTable, ModalTable, ModeRow, ReportData, ReportPlan, write_html_report};
use crate::pipeline::RunError;
use crate::pipeline::dynamic_simulation::{DynamicSimulation, PoseModes};
use crate::pipeline::optimize::{Optimization, Plan};
use crate::pipeline::report_maps::{Footprint, StiffnessMaps, convex_hull};
use crate::pipeline::simulate::Simulation;
use crate::pipeline::verdict::{optimization_verdict, simulation_verdict};
use robomach::cell::Cell;
use robomach::deviation::PointDeviation;
use std::path::{Path, PathBuf};

/// Table radius drawn when the job gives none [m].
const NOMINAL_TABLE_RADIUS: f64 = 0.5;

/// Footprint (convex hull of the cutting points) in the robot base frame [m].
fn footprint_base(points: &[PointDeviation]) -> Vec<[f64; 2]> {
    let pts: Vec<[f64; 2]> = points.iter().filter(|p| p.cutting).map(|p| [p.position_base.x, p.position_base.y]).collect();
    convex_hull(&pts)
}

fn cell_sketch(job: &Job, plans: &[(&str, &[PointDeviation])]) -> CellSketch {
    let t = job.cell.table.frame().p;
    CellSketch {
        robot: job.robot.name.clone(),
        table_centre: [t.x, t.y],
        table_radius: job.table_diameter.map_or(NOMINAL_TABLE_RADIUS, |d| d / 2.0),
        table_radius_nominal: job.table_diameter.is_none(),
        footprints: plans.iter().map(|(n, p)| Footprint { plan: n.to_string(), outline: footprint_base(p) }).collect(),
    }
}

fn setup_text(cell: &Cell) -> String {
    let p = &cell.placement;
    format!(
        "x {:.1} mm, y {:.1} mm, z {:.1} mm, rotation {:.2} deg, tool spin {:.2} deg",
        crate::outputs::tidy(p.x * 1e3, 1),
        crate::outputs::tidy(p.y * 1e3, 1),
        crate::outputs::tidy(p.z * 1e3, 1),
        crate::outputs::tidy(p.rotation.to_degrees(), 2),
        crate::outputs::tidy(cell.tool_spin.to_degrees(), 2)
    )
}

fn run_info(job: &Job) -> Vec<(String, String)> {
    vec![
        ("robot".into(), job.robot.name.clone()),
        ("tool".into(), format!("{} (D {} mm, {} teeth)", job.tool.name, job.tool.diameter * 1e3, job.tool.teeth)),
        ("material".into(), format!("{} ({})", job.material.id, job.material.origin)),
        ("job file".into(), job.source.display().to_string()),
    ]
}

/// The report data of a simulation, with the stiffness maps `stiffness` (if computed:
/// [`crate::pipeline::report_maps::simulation_maps`]).
pub fn simulation_report<'a>(job: &Job, sim: &'a Simulation, stiffness: Option<StiffnessMaps>) -> ReportData<'a> {
    simulation_report_with_dynamics(job, sim, None, stiffness)
}

/// [`simulation_report`] with the dynamic run `dynamic` beside the quasi-static one: the
/// dynamic table (its peaks next to the quasi-static bound) and the natural frequencies.
pub fn simulation_report_with_dynamics<'a>(
    job: &Job,
    sim: &'a Simulation,
    dynamic: Option<&DynamicSimulation>,
    stiffness: Option<StiffnessMaps>,
) -> ReportData<'a> {
    let plan = ReportPlan {
        name: "as programmed".into(),
        points: &sim.points,
        feed: sim.feed.as_deref(),
        summary: sim.summary,
        process_time: sim.process_time,
        setup: setup_text(&job.cell),
    };
    ReportData {
        title: job.title.clone(),
        run_info: run_info(job),
        tolerance: job.tolerance,
        metric: job.tolerance_metric,
        colour: job.report_colour,
        plans: vec![plan],
        stiffness,
        cell: Some(cell_sketch(job, &[("as programmed", &sim.points)])),
        modal: dynamic.and_then(|d| d.modes.as_ref()).map(modal_table),
        dynamic: dynamic.map(|d| DynamicTable {
            mode: d.mode.as_str().to_string(),
            quasi_static: sim.summary,
            dynamic: d.summary,
        }),
        warnings: sim.warnings.clone(),
        notes: job.notes.iter().chain(dynamic.iter().flat_map(|d| d.notes.iter())).cloned().collect(),
        verdict: Some(simulation_verdict(job, sim)),
        ..Default::default()
    }
}

/// The report's table of natural frequencies from the modes of a dynamic run.
fn modal_table(m: &PoseModes) -> ModalTable {
    let modes = m
        .frequencies_hz
        .iter()
        .zip(&m.damping_ratios)
        .zip(&m.compliance_share)
        .map(|((&f, &z), &share)| ModeRow {
            frequency_hz: f,
            damping_ratio: z.is_finite().then_some(z),
            description: if share.is_finite() {
                format!("{:.1} % of the static tool compliance", crate::outputs::tidy(100.0 * share, 1))
            } else {
                "rigid-body mode".into()
            },
        })
        .collect();
    ModalTable { pose: m.pose.clone(), modes }
}

fn report_plan<'a>(p: &'a Plan) -> ReportPlan<'a> {
    ReportPlan {
        name: p.name.clone(),
        points: &p.simulation.points,
        feed: Some(&p.feed),
        summary: p.summary,
        process_time: Some(p.process_time),
        setup: setup_text(&p.cell),
    }
}

/// The report data of an optimization: initial, published (if any) and robomach plans, with the
/// stiffness maps `stiffness` (if computed: [`crate::pipeline::report_maps::optimization_maps`]).
/// `files` are the files the optimization wrote (the report lists them with what to load).
pub fn optimization_report<'a>(
    job: &Job,
    o: &'a Optimization,
    stiffness: Option<StiffnessMaps>,
    files: &[String],
) -> ReportData<'a> {
    let plans: Vec<&Plan> = o.plans();
    let named: Vec<(&str, &[PointDeviation], Cell)> =
        plans.iter().map(|p| (p.name.as_str(), p.simulation.points.as_slice(), p.cell)).collect();
    // Warnings every plan has (reader warnings) once; the others with the plan's name.
    let mut warnings = o.notes.clone();
    for p in &plans {
        for w in &p.simulation.warnings {
            let everywhere = plans.iter().all(|q| q.simulation.warnings.contains(w));
            let w = if everywhere { w.clone() } else { format!("{}: {w}", p.name) };
            if !warnings.contains(&w) {
                warnings.push(w);
            }
        }
    }
    let sketch: Vec<(&str, &[PointDeviation])> = named.iter().map(|(n, p, _)| (*n, *p)).collect();
    ReportData {
        title: format!("{}: optimization", job.title),
        run_info: run_info(job),
        tolerance: job.optimize.upper,
        metric: job.tolerance_metric,
        colour: job.report_colour,
        plans: plans.iter().map(|p| report_plan(p)).collect(),
        stiffness,
        cell: Some(cell_sketch(job, &sketch)),
        modal: None,
        dynamic: None,
        schedule_trials: o.schedule_trials.clone(),
        remedies: o.remedies.clone(),
        compensation: o.compensation.as_ref().map(|c| {
            format!(
                "{} iterations, {}, largest residual of the mean position {:.4} mm against the tolerance {:.3} mm",
                c.iterations,
                if c.converged { "converged" } else { "not converged" },
                crate::outputs::tidy(c.max_residual() * 1e3, 4),
                job.optimize.upper * 1e3
            )
        }),
        files_to_load: files.iter().map(|f| (f.clone(), file_role(f))).collect(),
        warnings,
        notes: job.notes.clone(),
        verdict: Some(optimization_verdict(job, o)),
    }
}

/// What an optimization output is for, from its name (the names of `write_optimize_files`).
fn file_role(path: &str) -> String {
    let name = Path::new(path).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let role = if name.ends_with("-setup.toml") {
        "paste into the job file: the re-placed part and tool spin"
    } else if path.contains("-compensated") {
        "load on the controller: the feed-scheduled and deflection-compensated program (with the new setup)"
    } else if path.contains("-scheduled-interchange") {
        "Excel interchange of the scheduled plan (joint angles, forces)"
    } else if path.contains("-scheduled") {
        "load on the controller: the feed-scheduled program (with the new setup), not compensated"
    } else if name.ends_with("-before-after.csv") {
        "the before/after table"
    } else if name.ends_with("-optimize.xlsx") {
        "workbook: before/after, setups, feeds along the path, schedule trade-off"
    } else {
        "output"
    };
    role.to_string()
}

/// Writes `data` as `<dir>/<stem>-report.html`; returns the path.
pub fn write_report(data: &ReportData<'_>, dir: &Path, stem: &str) -> Result<PathBuf, RunError> {
    let p = dir.join(format!("{stem}-report.html"));
    write_html_report(&p, data).map_err(|e| RunError(e.to_string()))?;
    Ok(p)
}
