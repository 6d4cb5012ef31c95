//! The files of a `simulate --dynamic` run: the dynamic points and summary CSV files and the
//! workbook, in the formats of the quasi-static ones (`-dynamic-points.csv`,
//! `-dynamic-summary.csv`, `-dynamic.xlsx`), so the two compare column by column.

use crate::inputs::job::Job;
use crate::outputs::deviation_tables::{RunInfo, write_deviation_csv, write_deviation_workbook, write_summary_csv};
use crate::pipeline::RunError;
use crate::pipeline::dynamic_simulation::DynamicSimulation;
use std::path::{Path, PathBuf};

/// Write the dynamic workbook and CSV files (same formats as the quasi-static ones) into `dir`.
pub fn write_dynamic_files(job: &Job, d: &DynamicSimulation, dir: &Path, stem: &str) -> Result<Vec<PathBuf>, RunError> {
    std::fs::create_dir_all(dir).map_err(|e| RunError(format!("{}: cannot create the output directory: {e}", dir.display())))?;
    let mut files = Vec::new();
    if job.csv {
        let points = dir.join(format!("{stem}-dynamic-points.csv"));
        write_deviation_csv(&points, &d.points).map_err(|e| RunError(e.to_string()))?;
        let summary = dir.join(format!("{stem}-dynamic-summary.csv"));
        write_summary_csv(&summary, &d.summary).map_err(|e| RunError(e.to_string()))?;
        files.extend([points, summary]);
    }
    if job.workbook {
        let mut notes = job.notes.clone();
        notes.extend(d.notes.iter().cloned());
        let info = RunInfo {
            title: format!("{} (dynamic: {})", job.title, d.mode.as_str()),
            robot: job.robot.name.clone(),
            tool: format!("{} (D {} mm, {} teeth)", job.tool.name, job.tool.diameter * 1e3, job.tool.teeth),
            material: format!("{} ({})", job.material.id, job.material.origin),
            job_file: Some(job.source.display().to_string()),
            notes,
            tolerance: job.tolerance,
        };
        let p = dir.join(format!("{stem}-dynamic.xlsx"));
        write_deviation_workbook(&p, &info, &d.summary, &d.points).map_err(|e| RunError(e.to_string()))?;
        files.push(p);
    }
    Ok(files)
}
