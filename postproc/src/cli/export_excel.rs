//! `robomach export-excel PROGRAM --job JOB`: the Excel interchange (time, joint angles, forces;
//! plus the predicted deviations) of a program of any dialect with a job's settings.

use crate::cli::{Finished, feasibility_failure, load_job, outputs_text};
use crate::inputs::job_inputs::{is_interchange, load_operation};
use crate::outputs::interchange_workbook::{default_output, write_excel_export};
use crate::pipeline::interchange_export::{already_interchange, export_program};
use std::path::Path;

/// Export `program` with the settings of the job file `job_path` and its operation `operation`
/// (1-based) to `out` (default: `PROGRAM-interchange.xlsx` beside the program); a KRL program
/// with the controller's `config_dat` (default: the job's, else the one beside the program).
/// Points the robot cannot follow are counted; they fail the run after the file is written
/// unless `allow_unreachable`.
pub fn run(
    program: &Path,
    job_path: &Path,
    out: Option<&Path>,
    operation: usize,
    config_dat: Option<&Path>,
    allow_unreachable: bool,
) -> Result<Finished, String> {
    if operation == 0 {
        return Err("--operation: expected the 1-based number of an [[operation]] of the job, got 0".into());
    }
    let mut job = load_job(job_path)?;
    if let Some(c) = config_dat {
        job.nc_options.krl_config_dat = Some(c.to_path_buf());
    }
    let out = out.map(Path::to_path_buf).unwrap_or_else(|| default_output(program));
    if out.canonicalize().ok().is_some_and(|o| program.canonicalize().ok() == Some(o)) {
        return Err(format!("{}: the output would overwrite the program: expected another -o", out.display()));
    }
    if is_interchange(program) {
        return Err(already_interchange(program).into());
    }
    let input = load_operation(program, &job.nc_options)?;
    let e = export_program(&job, program, input, operation - 1)?;
    write_excel_export(&out, &e).map_err(|e| e.to_string())?;
    let mut t =
        format!("{}: {} rows over {:.3} s\n", program.display(), e.table.len(), e.table.time.last().copied().unwrap_or(0.0));
    let s = &e.simulation.summary;
    t.push_str(&format!(
        "  points: {} ({} cutting), {} unreachable, {} out of joint limits, {} near a singularity\n",
        s.points, s.cutting_points, s.unreachable, s.out_of_limits, s.near_singularity
    ));
    if let Some(c) = crate::pipeline::verdict::coverage_note(s) {
        t.push_str(&format!("  {c}\n"));
    }
    for w in &e.simulation.warnings {
        t.push_str(&format!("  warning: {w}\n"));
    }
    t.push_str(&outputs_text(&[out]));
    Ok(Finished { text: t, failure: feasibility_failure(&program.display().to_string(), s, allow_unreachable) })
}
