//! Progress reporting and cancellation, shared by loaders and solvers.
//!
//! A long operation reports [`ProgressEvent`]s to a [`Progress`] sink (the
//! CLI's progress bar, the monitor, a script's hook) and polls
//! [`Progress::cancelled`] between steps.

/// One step of a long operation.
#[derive(Clone, Debug, PartialEq)]
pub enum ProgressEvent {
    /// A task with `total` units starts.
    Start { task: String, total: u64 },
    /// `by` more units are done (may come from several threads).
    Advance { by: u64 },
    /// The task's next stage begins (`lift`, `correspond`, `F1`, ...).
    Stage { name: String },
    /// The task ended.
    Finish,
}

/// Receives progress; must be usable from several threads at once.
pub trait Progress: Send + Sync {
    /// Called for each event.
    fn event(&self, event: ProgressEvent);
    /// Whether the operation should stop as soon as it can.
    fn cancelled(&self) -> bool {
        false
    }
}

/// Ignores all progress.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn event(&self, _: ProgressEvent) {}
}
