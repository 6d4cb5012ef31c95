//! Progress bars that appear only when a stage takes longer than a second (indicatif, stderr):
//! the CLI's [`Progress`](crate::pipeline::Progress) for the pipeline.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Delay before the bar is drawn.
const SHOW_AFTER: Duration = Duration::from_secs(1);

/// A progress bar for one stage; hidden until the stage has run for [`SHOW_AFTER`].
#[derive(Debug)]
pub struct DelayedProgress {
    bar: ProgressBar,
    start: Instant,
    shown: AtomicBool,
    enabled: bool,
}

impl DelayedProgress {
    /// A bar labelled `stage` over `total` items; `enabled = false` never draws (quiet mode).
    pub fn new(stage: &str, total: usize, enabled: bool) -> Self {
        let bar = ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::hidden());
        if let Ok(style) = ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} points ({per_sec}, eta {eta})") {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_message(stage.to_string());
        DelayedProgress { bar, start: Instant::now(), shown: AtomicBool::new(false), enabled }
    }

    /// Report `done` of `total` (callable from worker threads).
    pub fn update(&self, done: usize, _total: usize) {
        if self.enabled
            && !self.shown.load(Ordering::Relaxed)
            && self.start.elapsed() > SHOW_AFTER
            && !self.shown.swap(true, Ordering::Relaxed)
        {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
        }
        self.bar.set_position(done as u64);
    }

    /// Finish the bar (clears it if it was shown).
    pub fn finish(&self) {
        if self.shown.load(Ordering::Relaxed) {
            self.bar.finish_and_clear();
        }
    }
}

impl crate::pipeline::StageProgress for DelayedProgress {
    fn update(&self, done: usize, total: usize) {
        DelayedProgress::update(self, done, total);
    }
    fn finish(&self) {
        DelayedProgress::finish(self);
    }
}

/// Progress bars on stderr for the pipeline's long stages (none when `enabled` is false).
#[derive(Debug, Clone, Copy)]
pub struct Bars {
    /// Whether bars are drawn (`--quiet` turns them off).
    pub enabled: bool,
}

impl crate::pipeline::Progress for Bars {
    fn start(&self, stage: &str, total: usize) -> Box<dyn crate::pipeline::StageProgress + '_> {
        Box::new(DelayedProgress::new(stage, total, self.enabled))
    }
}
