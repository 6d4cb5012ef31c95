//! `robomach simulate JOB [--dynamic time|harmonic]`: the quasi-static Digital-Model along every
//! operation of a job file (and with `--dynamic`, the dynamic model beside it); writes the
//! workbook, CSV files and report.

use crate::cli::progress::Bars;
use crate::cli::{Finished, feasibility_failure, job_stem, load_job, output_dir, outputs_text};
use crate::inputs::load_job_inputs;
use crate::outputs::dynamic_files::write_dynamic_files;
use crate::outputs::simulation_files::write_simulation_files_with_dynamics;
use crate::outputs::text::{comparison_text, summary_text, verdict_text};
use crate::pipeline::dynamic_simulation::{DynamicMode, simulate_dynamics};
use crate::pipeline::report_maps::simulation_maps;
use crate::pipeline::simulate::simulate;
use crate::pipeline::verdict::simulation_verdict;
use std::path::Path;

/// Run the job file `job_path` and write its outputs into `out` (default: the job's). Fails
/// after writing them when points cannot be followed, unless `allow_unreachable`.
pub fn run(
    job_path: &Path,
    out: Option<&Path>,
    progress: bool,
    dynamic: Option<&str>,
    allow_unreachable: bool,
) -> Result<Finished, String> {
    let mode = dynamic.map(DynamicMode::from_name).transpose()?;
    let job = load_job(job_path)?;
    let inputs = load_job_inputs(&job)?;
    let sim = simulate(&job, &inputs, &Bars { enabled: progress })?;
    let dir = output_dir(out, &job);
    let stem = format!("{}-deviation", job_stem(job_path));
    let maps = if job.report { simulation_maps(&job, &sim) } else { None };
    let dynamic = mode.map(|mode| simulate_dynamics(&job, &inputs, &sim, mode)).transpose()?;
    let mut files = write_simulation_files_with_dynamics(&job, &sim, dynamic.as_ref(), maps, &dir, &stem)?;
    let mut text = summary_text(&job, &sim);
    if let Some(d) = &dynamic {
        files.extend(write_dynamic_files(&job, d, &dir, &stem)?);
        text.push_str(&comparison_text(&sim, d));
    }
    let verdict = simulation_verdict(&job, &sim);
    Ok(Finished {
        text: format!("{text}{}{}", outputs_text(&files), verdict_text(&verdict)),
        failure: feasibility_failure(&job_path.display().to_string(), &sim.summary, allow_unreachable),
    })
}
