//! A Python callable `(stage: str, done: int, total: int)` as the pipeline's
//! [`Progress`]: called with the GIL re-acquired about every 1 % of a stage's items (and at its
//! start and end), from whichever thread reports. Exceptions of the callable do not stop the
//! run: the first is kept and raised when the run returns ([`PyProgress::take_error`]).

use pyo3::prelude::*;
use robomach_postproc::pipeline::{Progress, StageProgress};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The pipeline's progress forwarded to an optional Python callable.
#[derive(Debug)]
pub struct PyProgress {
    callback: Option<Py<PyAny>>,
    error: Mutex<Option<PyErr>>,
}

impl PyProgress {
    /// `callback`: a callable or None (then nothing is reported and the GIL is never taken).
    pub fn new(callback: Option<Py<PyAny>>) -> Self {
        PyProgress { callback, error: Mutex::new(None) }
    }

    fn call(&self, stage: &str, done: usize, total: usize) {
        let Some(cb) = &self.callback else { return };
        Python::attach(|py| {
            if let Err(e) = cb.call1(py, (stage, done, total))
                && let Ok(mut first) = self.error.lock()
                && first.is_none()
            {
                *first = Some(e);
            }
        });
    }

    /// The first exception the callable raised, if any (raise it after the run).
    pub fn take_error(&self) -> Option<PyErr> {
        self.error.lock().ok().and_then(|mut e| e.take())
    }
}

/// One stage: reports when `done` passes the next 1 % step.
struct Stage<'a> {
    owner: &'a PyProgress,
    name: String,
    step: usize,
    next: AtomicUsize,
    total: usize,
}

impl StageProgress for Stage<'_> {
    fn update(&self, done: usize, total: usize) {
        let next = self.next.load(Ordering::Relaxed);
        if done < next {
            return;
        }
        // One thread wins the step; the others skip it.
        if self.next.compare_exchange(next, done + self.step, Ordering::Relaxed, Ordering::Relaxed).is_ok() {
            self.owner.call(&self.name, done, total);
        }
    }

    fn finish(&self) {
        if self.next.swap(usize::MAX, Ordering::Relaxed) != usize::MAX {
            self.owner.call(&self.name, self.total, self.total);
        }
    }
}

impl Progress for PyProgress {
    fn start(&self, stage: &str, total: usize) -> Box<dyn StageProgress + '_> {
        self.call(stage, 0, total);
        let step = (total / 100).max(1);
        Box::new(Stage { owner: self, name: stage.to_string(), step, next: AtomicUsize::new(step), total })
    }
}
