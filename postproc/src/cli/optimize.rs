//! `robomach optimize JOB`: re-place the workpiece, schedule the feed (published Eq. 16/17 and
//! robomach's model-based way), compensate the deflection; writes the setup, the programs and a
//! before/after table.

use crate::cli::progress::Bars;
use crate::cli::{Finished, feasibility_failure, job_stem, load_job, output_dir, outputs_text};
use crate::inputs::load_job_inputs;
use crate::outputs::optimize_files::write_optimize_files;
use crate::outputs::text::{before_after_text, verdict_text};
use crate::pipeline::optimize::optimize;
use crate::pipeline::program_edits::optimized_programs;
use crate::pipeline::report_maps::optimization_maps;
use crate::pipeline::verdict::optimization_verdict;
use std::path::Path;

/// Optimize the job file `job_path` and write the outputs into `out` (default: the job's);
/// `max_cycle_time_ratio` overrides the job's bound on the cycle-time growth of the schedule.
/// Fails after writing them when the recommended plan has points the robot cannot follow, unless
/// `allow_unreachable` (the initial plan may: re-placing it is what `optimize` is for).
pub fn run(
    job_path: &Path,
    out: Option<&Path>,
    max_cycle_time_ratio: Option<f64>,
    progress: bool,
    allow_unreachable: bool,
) -> Result<Finished, String> {
    let mut job = load_job(job_path)?;
    if let Some(r) = max_cycle_time_ratio {
        if r.is_nan() || r < 1.0 {
            return Err(format!("--max-cycle-time-ratio: expected a ratio >= 1 (1 = no longer than programmed), got {r}"));
        }
        job.optimize.limits.max_cycle_time_ratio = r;
    }
    let inputs = load_job_inputs(&job)?;
    let o = optimize(&job, &inputs, &Bars { enabled: progress })?;
    let dir = output_dir(out, &job);
    let (scheduled, compensated) = optimized_programs(&job, &inputs, &o)?;
    let maps = if job.report { optimization_maps(&job, &o) } else { None };
    let w = write_optimize_files(&job, &inputs, &o, &scheduled, compensated.as_ref(), maps, &dir, &job_stem(job_path))?;
    let notes: String = w.notes.iter().map(|n| format!("note: {n}\n")).collect();
    let verdict = optimization_verdict(&job, &o);
    Ok(Finished {
        text: format!("{}\n{}{notes}{}{}", job.title, before_after_text(&o), outputs_text(&w.files), verdict_text(&verdict)),
        failure: feasibility_failure(&format!("{}: the optimized plan", job_path.display()), &o.ours.summary, allow_unreachable),
    })
}
