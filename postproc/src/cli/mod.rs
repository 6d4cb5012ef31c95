//! The commands of the `robomach` binary, one file each: parse what the user typed, read the
//! inputs ([`crate::inputs`]), run the [`pipeline`](crate::pipeline), write the
//! [`outputs`](crate::outputs) and return the text to print. Tests and the CAM adapters call
//! exactly what the CLI runs.

pub mod cam;
pub mod demo;
pub mod dynamic_model_options;
pub mod export_excel;
pub mod frf;
pub mod materials;
pub mod modes;
pub mod optimize;
pub mod progress;
pub mod reduce_link;
pub mod rewrite;
pub mod simulate;
pub mod stiffness;
pub mod stiffness_map;

pub use crate::inputs::job::load_job;
use robomach::deviation::DeviationSummary;
use std::path::PathBuf;

/// What a command prints on stdout, and why it fails (exit 1) after writing its outputs: a plan
/// the robot cannot follow, or a result with no trustworthy numbers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Finished {
    /// The text for stdout.
    pub text: String,
    /// One line for stderr; the command exits non-zero when set.
    pub failure: Option<String>,
}

impl From<String> for Finished {
    fn from(text: String) -> Self {
        Finished { text, failure: None }
    }
}

/// The failure of a run whose plan has points the robot cannot follow (unreachable, out of the
/// joint limits or near a singularity), unless `allow_unreachable`; `what` names the plan.
pub fn feasibility_failure(what: &str, s: &DeviationSummary, allow_unreachable: bool) -> Option<String> {
    if allow_unreachable || s.infeasible() == 0 {
        return None;
    }
    Some(format!(
        "{what}: the robot cannot follow {} of {} points ({} unreachable, {} out of joint limits, {} near a singularity); \
         they are N/A in the outputs. Move the part within reach (`robomach optimize` searches a placement), \
         or pass --allow-unreachable to accept the result",
        s.infeasible(),
        s.points,
        s.unreachable,
        s.out_of_limits,
        s.near_singularity
    ))
}

/// The "outputs:" list the commands print.
pub fn outputs_text(files: &[PathBuf]) -> String {
    let mut t = String::from("outputs:\n");
    for f in files {
        t.push_str(&format!("  {}\n", f.display()));
    }
    t
}

/// Parse `N` comma-separated numbers; errors name the option `what` and its `unit`.
pub fn parse_list<const N: usize>(what: &str, s: &str, unit: &str) -> Result<[f64; N], String> {
    let v: Vec<&str> = s.split(',').map(str::trim).filter(|x| !x.is_empty()).collect();
    if v.len() != N {
        return Err(format!("{what}: expected {N} comma-separated numbers in {unit}, got {} in \"{s}\"", v.len()));
    }
    let mut out = [0.0; N];
    for (i, x) in v.iter().enumerate() {
        out[i] = x
            .parse::<f64>()
            .ok()
            .filter(|f| f.is_finite())
            .ok_or_else(|| format!("{what}: \"{x}\" (item {}) is not a number (expected {N} numbers in {unit})", i + 1))?;
    }
    Ok(out)
}

/// The output directory of a job run: `out` if given, else the job's `[output] directory`.
pub fn output_dir(out: Option<&std::path::Path>, job: &crate::inputs::job::Job) -> PathBuf {
    out.map(std::path::Path::to_path_buf).unwrap_or_else(|| job.output_dir.clone())
}

/// The stem of the output files of a job file: its file name without extension.
pub fn job_stem(job_path: &std::path::Path) -> String {
    job_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "robomach".into())
}
