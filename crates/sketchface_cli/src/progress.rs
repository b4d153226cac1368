//! The CLI's progress bar (indicatif) behind the core `Progress` trait.

use indicatif::{ProgressBar, ProgressStyle};
use sketchface_core::{Progress, ProgressEvent};

/// A progress bar on stderr; hidden when stderr is not a terminal.
pub struct Bar {
    bar: ProgressBar,
}

impl Bar {
    pub fn new() -> Self {
        let bar = ProgressBar::hidden();
        Self { bar }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Progress for Bar {
    fn event(&self, event: ProgressEvent) {
        match event {
            ProgressEvent::Start { task, total } => {
                self.bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
                self.bar.set_length(total);
                self.bar.set_position(0);
                if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed}") {
                    self.bar.set_style(style.progress_chars("=> "));
                }
                self.bar.set_message(task);
            }
            ProgressEvent::Advance { by } => self.bar.inc(by),
            ProgressEvent::Stage { name } => self.bar.set_message(name),
            ProgressEvent::Finish => self.bar.finish_and_clear(),
        }
    }
}
