//! The files of a `simulate` run: the deviation workbook, the points and summary CSV files and
//! the HTML report, written in parallel (each atomically).

use crate::inputs::job::Job;
use crate::outputs::deviation_tables::{RunInfo, write_deviation_csv, write_deviation_workbook, write_summary_csv};
use crate::outputs::report_data::{simulation_report_with_dynamics, write_report};
use crate::pipeline::RunError;
use crate::pipeline::dynamic_simulation::DynamicSimulation;
use crate::pipeline::report_maps::StiffnessMaps;
use crate::pipeline::simulate::Simulation;
use std::path::{Path, PathBuf};

/// Write the workbook, CSV files and HTML report of a simulation into `dir` (as the job's
/// `[output]` asks), the report with the stiffness maps `maps` (if computed,
/// [`crate::pipeline::report_maps::simulation_maps`]); returns the files written.
pub fn write_simulation_files(
    job: &Job,
    sim: &Simulation,
    maps: Option<StiffnessMaps>,
    dir: &Path,
    stem: &str,
) -> Result<Vec<PathBuf>, RunError> {
    write_simulation_files_with_dynamics(job, sim, None, maps, dir, stem)
}

/// [`write_simulation_files`] with the dynamic run `dynamic` (`simulate --dynamic`) beside the
/// quasi-static one in the report: its peaks next to the quasi-static bound, and its natural
/// frequencies.
pub fn write_simulation_files_with_dynamics(
    job: &Job,
    sim: &Simulation,
    dynamic: Option<&DynamicSimulation>,
    maps: Option<StiffnessMaps>,
    dir: &Path,
    stem: &str,
) -> Result<Vec<PathBuf>, RunError> {
    std::fs::create_dir_all(dir).map_err(|e| RunError(format!("{}: cannot create the output directory: {e}", dir.display())))?;
    let mut notes = job.notes.clone();
    notes.extend(sim.warnings.iter().cloned());
    let info = RunInfo {
        title: job.title.clone(),
        robot: job.robot.name.clone(),
        tool: format!(
            "{} (D {} mm, {} teeth, helix {:.1} deg)",
            job.tool.name,
            job.tool.diameter * 1e3,
            job.tool.teeth,
            job.tool.helix.to_degrees()
        ),
        material: format!("{} ({})", job.material.id, job.material.origin),
        job_file: Some(job.source.display().to_string()),
        notes,
        tolerance: job.tolerance,
    };
    // The workbook and the CSV files are independent: write them in parallel.
    let workbook = || -> Result<Vec<PathBuf>, RunError> {
        if !job.workbook {
            return Ok(vec![]);
        }
        let p = dir.join(format!("{stem}.xlsx"));
        write_deviation_workbook(&p, &info, &sim.summary, &sim.points).map_err(|e| RunError(e.to_string()))?;
        Ok(vec![p])
    };
    let csv = || -> Result<Vec<PathBuf>, RunError> {
        if !job.csv {
            return Ok(vec![]);
        }
        let points = dir.join(format!("{stem}-points.csv"));
        write_deviation_csv(&points, &sim.points).map_err(|e| RunError(e.to_string()))?;
        let summary = dir.join(format!("{stem}-summary.csv"));
        write_summary_csv(&summary, &sim.summary).map_err(|e| RunError(e.to_string()))?;
        Ok(vec![points, summary])
    };
    let report = || -> Result<Vec<PathBuf>, RunError> {
        if !job.report {
            return Ok(vec![]);
        }
        Ok(vec![write_report(&simulation_report_with_dynamics(job, sim, dynamic, maps), dir, stem)?])
    };
    let ((a, b), c) = rayon::join(|| rayon::join(workbook, csv), report);
    let mut files = a?;
    files.extend(b?);
    files.extend(c?);
    Ok(files)
}
