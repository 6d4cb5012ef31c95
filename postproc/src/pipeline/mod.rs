//! The pipeline: values in, values out. Each stage takes what the readers of [`crate::inputs`]
//! produced (a [`Job`](crate::inputs::job::Job) and its [`JobInputs`](crate::inputs::job_inputs::JobInputs)),
//! runs the Digital-Model of the `robomach` core and returns plain values that the writers of
//! [`crate::outputs`] turn into files. Nothing here opens, reads or writes a file: the CLI, the
//! Python plugin and the CAM adapters all call these functions, and a test runs them in a
//! read-only directory after the input files are gone.
//!
//! Stages, in the order data flows: [`toolpath`] (programs -> CL points and cutting models),
//! [`simulate`] (quasi-static deviation), [`dynamic_model`] and [`dynamic_simulation`] (the
//! multibody model along the path), [`modal`] (modes and FRF at a pose), [`stiffness`] (one pose,
//! and maps on a grid), [`report_maps`] (the report's stiffness maps), [`optimize`] (placement,
//! feed schedules, compensation) with [`feed_remedies`] (schedule trade-off, remedies),
//! [`program_edits`] (the edits that write a plan back into its program), [`rewrite`] (offline
//! edits of one program), [`interchange_export`] (the Excel interchange of a program) and
//! [`verdict`] (what the planner should do with a run).

pub mod dynamic_model;
pub mod dynamic_simulation;
pub mod feed_remedies;
pub mod interchange_export;
pub mod link_reduction;
pub mod modal;
pub mod optimize;
pub mod path_schedule;
pub mod program_edits;
pub mod report_maps;
pub mod rewrite;
pub mod simulate;
pub mod stiffness;
pub mod toolpath;
pub mod verdict;

/// `v` rounded to `decimals` decimals, and `-0` as `0`: what every output writes, so that no file
/// shows `-0.000000` or `1900.0000000000002`. Non-finite values pass through (writers leave them
/// empty or write N/A).
pub fn tidy(v: f64, decimals: i32) -> f64 {
    if !v.is_finite() {
        return v;
    }
    let scale = 10f64.powi(decimals);
    let r = (v * scale).round() / scale;
    if r == 0.0 { 0.0 } else { r }
}

/// Error of a pipeline stage: names the file, operation or stage that failed.
#[derive(Debug, Clone, PartialEq)]
pub struct RunError(pub String);

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for RunError {}

impl From<RunError> for String {
    fn from(e: RunError) -> String {
        e.0
    }
}

/// Progress of the long stages (deviations along the path, placement search, maps). The CLI
/// draws bars on stderr; the Python plugin forwards to a callback; [`NoProgress`] says nothing.
pub trait Progress: Sync {
    /// A stage named `stage` with `total` items begins.
    fn start(&self, stage: &str, total: usize) -> Box<dyn StageProgress + '_>;
}

/// One running stage of a [`Progress`] (updated from worker threads).
pub trait StageProgress: Sync {
    /// `done` of `total` items are finished.
    fn update(&self, done: usize, total: usize);
    /// The stage is over.
    fn finish(&self);
}

/// Reports nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl StageProgress for NoProgress {
    fn update(&self, _done: usize, _total: usize) {}
    fn finish(&self) {}
}

impl Progress for NoProgress {
    fn start(&self, _stage: &str, _total: usize) -> Box<dyn StageProgress + '_> {
        Box::new(NoProgress)
    }
}
