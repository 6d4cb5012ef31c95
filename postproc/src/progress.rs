//! A progress bar that appears only when a run takes longer than a second (indicatif, stderr).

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
        if self.enabled && !self.shown.load(Ordering::Relaxed) && self.start.elapsed() > SHOW_AFTER && !self.shown.swap(true, Ordering::Relaxed) {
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
