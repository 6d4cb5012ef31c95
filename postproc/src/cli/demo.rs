//! `robomach demo`: the whole pipeline on the embedded default (GP225 cell, R390 D16 in
//! Al 7075, the generated circle-diamond-square finishing toolpath); needs no files.

use crate::cli::progress::Bars;
use crate::cli::{load_job, outputs_text};
use crate::inputs::demo::{NOT_TO_STANDARD, TestPart, demo_gcode, demo_job_toml};
use crate::inputs::load_job_inputs;
use crate::outputs::atomic_write::write_atomic_bytes;
use crate::outputs::simulation_files::write_simulation_files;
use crate::outputs::text::{summary_text, verdict_text};
use crate::pipeline::report_maps::simulation_maps;
use crate::pipeline::simulate::simulate;
use crate::pipeline::verdict::simulation_verdict;
use std::path::Path;

/// Write the demo program and job into `out`, run them, write the outputs.
pub fn run(out: &Path, progress: bool) -> Result<String, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create the output directory: {e}", out.display()))?;
    let program = out.join("demo-part.nc");
    write_atomic_bytes(&program, demo_gcode(&TestPart::default(), 8.0).as_bytes())
        .map_err(|e| format!("{}: {e}", program.display()))?;
    let job_path = out.join("demo-job.toml");
    let toml = demo_job_toml("demo-part.nc");
    write_atomic_bytes(&job_path, toml.as_bytes()).map_err(|e| format!("{}: {e}", job_path.display()))?;
    let mut job = load_job(&job_path)?;
    job.notes.push(NOT_TO_STANDARD.to_string());
    let inputs = load_job_inputs(&job)?;
    let sim = simulate(&job, &inputs, &Bars { enabled: progress })?;
    let maps = if job.report { simulation_maps(&job, &sim) } else { None };
    let mut files = vec![program, job_path];
    files.extend(write_simulation_files(&job, &sim, maps, out, "demo-deviation")?);
    let verdict = verdict_text(&simulation_verdict(&job, &sim));
    Ok(format!("{}{}\n{}{verdict}", summary_text(&job, &sim), NOT_TO_STANDARD, outputs_text(&files)))
}
