//! Panics as users meet them: never a backtrace dump, always an error that
//! says where it happened and asks for a report.
//!
//! [`install`] replaces the default panic hook with one that keeps the
//! panic's message and source location for the thread that panicked;
//! [`describe`] turns a caught panic into one line, with that location.

use std::cell::RefCell;

thread_local! {
    static LAST: RefCell<Option<String>> = const { RefCell::new(None) };
    static STAGE: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// The failpoint set in this process ([`set_failpoint`]).
static FAILPOINT: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

/// Makes every later [`enter`] of `stage` panic in this process (`None`:
/// none), as `SKETCHFACE_FAILPOINT` does from outside; tests clear it to
/// see the next run go clean.
pub fn set_failpoint(stage: Option<&str>) {
    if let Ok(mut f) = FAILPOINT.lock() {
        *f = stage.map(str::to_owned);
    }
}

/// Whether `stage` is a failpoint now: set in the process, named by
/// `SKETCHFACE_FAILPOINT`, or written in the file `SKETCHFACE_FAILPOINT_FILE`
/// names (a running `watch` is cleared by emptying or removing it).
fn failpoint(stage: &str) -> bool {
    FAILPOINT.lock().is_ok_and(|f| f.as_deref() == Some(stage))
        || std::env::var_os("SKETCHFACE_FAILPOINT").is_some_and(|f| f == stage)
        || std::env::var_os("SKETCHFACE_FAILPOINT_FILE")
            .and_then(|p| std::fs::read_to_string(p).ok())
            .is_some_and(|f| f.split_whitespace().any(|s| s == stage))
}

/// Marks that this thread now works in `stage` (what a panic's report
/// names). At a failpoint ([`set_failpoint`], `SKETCHFACE_FAILPOINT` or
/// `SKETCHFACE_FAILPOINT_FILE` naming the stage), panics there: how the
/// tests check that a panic reaches the user as an error.
///
/// # Panics
/// Only at that failpoint.
#[track_caller]
pub fn enter(stage: &str) {
    STAGE.with(|s| *s.borrow_mut() = Some(stage.to_owned()));
    if failpoint(stage) {
        panic!("failpoint `{stage}`");
    }
}

/// Marks that this thread has left its stages.
pub fn leave() {
    STAGE.with(|s| *s.borrow_mut() = None);
}

/// Installs the hook (once per process; later calls do nothing new). With
/// `SKETCHFACE_BACKTRACE=1` the default hook's report is printed as well.
pub fn install() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let default = std::panic::take_hook();
        let verbose = std::env::var_os("SKETCHFACE_BACKTRACE").is_some_and(|v| v == "1");
        std::panic::set_hook(Box::new(move |info| {
            let what = payload_text(info.payload());
            let at = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
            LAST.with(|l| *l.borrow_mut() = Some(format!("{what}{at}")));
            if verbose {
                default(info);
            }
        }));
    });
}

fn payload_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// One line for a panic caught on this thread: its message and, when the
/// hook is installed, where in the source it happened.
pub fn describe(payload: &(dyn std::any::Any + Send)) -> String {
    LAST.with(|l| l.borrow_mut().take()).unwrap_or_else(|| payload_text(payload))
}

/// The error a user sees for a panic in `what` (a command, a run) while
/// working on `input`; the stage the thread was in ([`enter`]) is named.
pub fn internal_error(what: &str, input: &str, payload: &(dyn std::any::Any + Send)) -> crate::Error {
    let stage = STAGE.with(|s| s.borrow_mut().take()).map_or_else(String::new, |s| format!(", stage `{s}`"));
    crate::Error::invalid(
        input,
        format!("internal error in {what}{stage}: {}", describe(payload)),
        "this is a bug in sketchface: please report it with this message and the input files (SKETCHFACE_BACKTRACE=1 prints a backtrace)",
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_caught_panic_names_its_place_and_asks_for_a_report() {
        super::install();
        let caught = std::panic::catch_unwind(|| {
            super::enter("correspond");
            let v: Vec<u32> = Vec::new();
            v[3]
        })
        .unwrap_err();
        let e = super::internal_error("a run", "job.rhai", &*caught).to_string();
        assert!(e.contains("job.rhai") && e.contains("internal error in a run"), "{e}");
        assert!(e.contains("index out of bounds") && e.contains("panic_report.rs:"), "{e}");
        assert!(e.contains("please report") && e.contains("stage `correspond`"), "{e}");
    }
}
