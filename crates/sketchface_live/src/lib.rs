//! Live sketch jobs: `sketchface watch` and the monitor.
//!
//! A [`Live`] owns one worker thread that keeps every job loaded
//! ([`LiveJob`]), watches the folders of each job's script, its imports and
//! its stroke files (`notify`), and re-runs a job when one of its files
//! changes:
//!
//! * editors save in several events (write to a temporary file, rename,
//!   touch): events are gathered until none came for the debounce time, then
//!   each job runs once for everything that changed;
//! * a stroke file change re-reads the strokes only: the rig, the landmark
//!   chains, the lifting BVH and the prepared F2 factorisation are reused;
//!   a script change re-evaluates the script (the rig comes from the cache
//!   when the path is the same);
//! * a broken edit (syntax error, half-saved SVG) fails that run with the
//!   error's file and position; the last good outputs stay;
//! * a panic inside a run is caught and reported; the job starts afresh at
//!   its next change.
//!
//! Whoever starts it (CLI, monitor, tests) hears of it through
//! [`LiveEvent`]s and reads [`Live::status`].

mod job;
mod picks;
mod strokes;

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use notify::Watcher;
use sketchface_core::{Error, Progress, ProgressEvent, Result, Stroke};

pub use job::{Latency, LiveJob, Outcome, Overrides, Redo, Step, canonical, default_out_dir};
pub use picks::save_region_picks;
pub use strokes::{HISTORY, history, history_dir, save_region_stroke};

/// Where a job is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Not run yet.
    Waiting,
    /// Running (see [`JobStatus::stage`]).
    Running,
    /// The last run succeeded.
    Ready,
    /// The last run failed (see [`JobStatus::error`]); the outputs are the
    /// last good ones.
    Failed,
}

/// A job as the outside sees it.
#[derive(Clone)]
pub struct JobStatus {
    pub path: PathBuf,
    pub out_dir: PathBuf,
    pub phase: Phase,
    /// The stage running now (`script`, `lift`, `correspond`, `F1`, `F2`,
    /// `metrics`, `outputs`).
    pub stage: Option<String>,
    /// The last run's error (file, line and column when a script is at
    /// fault); cleared by a good run.
    pub error: Option<String>,
    /// Successful and failed runs so far.
    pub runs: u64,
    pub failures: u64,
    /// The last good run.
    pub last: Option<Arc<Outcome>>,
    pub overrides: Overrides,
    /// Each region's stroke file.
    pub stroke_files: Vec<(String, Option<PathBuf>)>,
    /// The job script, then the scripts it imports.
    pub script_files: Vec<PathBuf>,
}

impl JobStatus {
    /// A run (from files or a preview) finished with `outcome`.
    fn finished(&mut self, outcome: &Arc<job::Outcome>) {
        self.phase = Phase::Ready;
        self.stage = None;
        self.error = None;
        self.runs += 1;
        self.last = Some(Arc::clone(outcome));
    }
}

/// What happened, as it happens.
#[derive(Clone)]
pub enum LiveEvent {
    /// A job starts a run.
    Started { job: usize, trigger: String },
    /// A stage of a run begins.
    Stage { job: usize, name: String },
    /// A run succeeded (outputs written).
    Finished { job: usize, outcome: Arc<Outcome> },
    /// A run failed; the message names the file and position.
    Failed { job: usize, error: String },
    /// The watcher could not watch a folder, or reported an error.
    WatchError { message: String },
}

/// How [`Live`] works.
#[derive(Clone, Debug)]
pub struct LiveOptions {
    /// Quiet time after the last file event before the jobs run.
    pub debounce: Duration,
    /// Longest wait while events keep coming.
    pub max_wait: Duration,
    /// Write each job's outputs after a good run.
    pub write_outputs: bool,
}

impl Default for LiveOptions {
    fn default() -> Self {
        Self { debounce: Duration::from_millis(25), max_wait: Duration::from_millis(500), write_outputs: true }
    }
}

enum Command {
    Fs(notify::Result<notify::Event>),
    Overrides(usize, Overrides),
    Rerun(usize),
    /// A stroke being drawn: run with it in memory, write nothing.
    Preview(usize, Stroke),
    Stop,
}

type Sink = Arc<dyn Fn(&LiveEvent) + Send + Sync>;

/// Jobs kept up to date by a worker thread. Dropping it stops the thread.
pub struct Live {
    /// Writes strokes back (each stroke file's own format).
    registry: sketchface_core::Registry,
    tx: Sender<Command>,
    status: Arc<Mutex<Vec<JobStatus>>>,
    thread: Option<JoinHandle<()>>,
}

impl Live {
    /// Starts watching and running `jobs` (script, output folder): each
    /// runs once at the start, then whenever its files change. `sink` hears
    /// every [`LiveEvent`] (on the worker thread).
    ///
    /// # Errors
    /// [`Error::Invalid`] when no job is given or the file watcher cannot
    /// start; a job script that does not load is not an error here (it is
    /// reported as that job's failure, and watched for a fix).
    pub fn start(
        app: &sketchface::App,
        jobs: Vec<(PathBuf, PathBuf)>,
        options: LiveOptions,
        sink: impl Fn(&LiveEvent) + Send + Sync + 'static,
    ) -> Result<Self> {
        if jobs.is_empty() {
            return Err(Error::invalid("watch", "no job scripts", "name one or more JOB.rhai files"));
        }
        let (tx, rx) = mpsc::channel();
        let fs_tx = tx.clone();
        let watcher = notify::recommended_watcher(move |event| {
            let _ = fs_tx.send(Command::Fs(event));
        })
        .map_err(|e| Error::invalid("watch", format!("cannot start the file watcher: {e}"), "check the system's inotify limits"))?;
        let status: Vec<JobStatus> = jobs
            .iter()
            .map(|(path, out_dir)| JobStatus {
                path: path.clone(),
                out_dir: out_dir.clone(),
                phase: Phase::Waiting,
                stage: None,
                error: None,
                runs: 0,
                failures: 0,
                last: None,
                overrides: Overrides::default(),
                stroke_files: Vec::new(),
                script_files: Vec::new(),
            })
            .collect();
        let status = Arc::new(Mutex::new(status));
        let live_jobs: Vec<LiveJob> = jobs.iter().map(|(p, o)| LiveJob::new(app, p, o.clone(), options.write_outputs)).collect();
        let worker = Worker {
            jobs: live_jobs,
            status: Arc::clone(&status),
            sink: Arc::new(sink),
            watcher,
            watched: HashMap::new(),
            moved: Vec::new(),
            options,
        };
        let thread = std::thread::Builder::new()
            .name("sketchface-live".into())
            .spawn(move || worker.run(rx))
            .map_err(|e| Error::invalid("watch", format!("cannot start the worker thread: {e}"), "check the system's limits"))?;
        Ok(Self { registry: app.registry().clone(), tx, status, thread: Some(thread) })
    }

    /// Every job's status now.
    pub fn status(&self) -> Vec<JobStatus> {
        self.status.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// Changes a job's live parameters; the job runs again.
    pub fn set_overrides(&self, job: usize, overrides: Overrides) {
        let _ = self.tx.send(Command::Overrides(job, overrides));
    }

    /// Runs a job again.
    pub fn rerun(&self, job: usize) {
        let _ = self.tx.send(Command::Rerun(job));
    }

    /// Runs job `job` with `stroke` (for its region, as drawn so far) in
    /// place of the region's stroke from file, without writing outputs: the
    /// face follows the pen while a stroke is dragged. Previews skip the
    /// debounce, and only the latest one per job runs: those that arrive
    /// while a run is going are dropped for the newest. The result comes as
    /// a `Finished` event with trigger `preview` and no output folder.
    pub fn preview(&self, job: usize, stroke: Stroke) {
        let _ = self.tx.send(Command::Preview(job, stroke));
    }

    /// Writes a region's stroke (pixels of the job's camera) into the file
    /// it reads strokes from, in place ([`save_region_stroke`]: the rest of
    /// the file is kept, the old file goes to [`history_dir`]); the watcher
    /// then re-runs the job. Returns the file and the region's stroke it
    /// held before.
    ///
    /// # Errors
    /// When the job has not loaded yet, the region has no stroke file, or
    /// the file cannot be written.
    pub fn save_stroke(&self, job: usize, stroke: Stroke) -> Result<(PathBuf, Option<Stroke>)> {
        let status = self.status();
        let s = status.get(job).ok_or_else(|| Error::invalid("monitor", format!("no job {job}"), "report this bug"))?;
        let last = s.last.as_ref().ok_or_else(|| {
            Error::invalid(s.path.display().to_string(), "the job has not run yet", "fix the job first: its strokes' file is not known")
        })?;
        save_region_stroke(&self.registry, &s.stroke_files, &last.job.camera, stroke)
    }

    /// Writes `picks` as region `region`'s chain into the script that
    /// defines it ([`save_region_picks`]), keeping the chain's closedness
    /// and those of its corners that are picked.
    ///
    /// # Errors
    /// As [`save_region_picks`]; when the job has not run yet.
    pub fn save_picks(&self, job: usize, region: &str, picks: &[u32]) -> Result<PathBuf> {
        let status = self.status();
        let s = status.get(job).ok_or_else(|| Error::invalid("monitor", format!("no job {job}"), "report this bug"))?;
        let last = s.last.as_ref().ok_or_else(|| {
            Error::invalid(s.path.display().to_string(), "the job has not run yet", "fix the job first: its scripts are not known")
        })?;
        let chain = last.job.regions.iter().find(|r| r.name == region).map(|r| r.chain.clone());
        let (closed, corners) = chain.map_or((false, Vec::new()), |c| (c.closed, c.corners));
        save_region_picks(&s.script_files, region, picks, closed, &corners)
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        let _ = self.tx.send(Command::Stop);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

struct Worker {
    jobs: Vec<LiveJob>,
    status: Arc<Mutex<Vec<JobStatus>>>,
    sink: Sink,
    watcher: notify::RecommendedWatcher,
    /// Folders watched: each one a job's file is in (with its inode when
    /// watched, to see it deleted and made again), and for a folder that is
    /// gone, its nearest existing ancestor (`None`), to see it come back.
    watched: HashMap<PathBuf, Option<u64>>,
    /// Folders that went or came back, not yet run for.
    moved: Vec<PathBuf>,
    options: LiveOptions,
}

/// Progress of one job's run: stages go to its status and the sink.
struct StageProgress {
    job: usize,
    status: Arc<Mutex<Vec<JobStatus>>>,
    sink: Sink,
}

impl Progress for StageProgress {
    fn event(&self, event: ProgressEvent) {
        if let ProgressEvent::Stage { name } = event {
            if let Ok(mut s) = self.status.lock()
                && let Some(s) = s.get_mut(self.job)
            {
                s.stage = Some(name.clone());
            }
            (self.sink)(&LiveEvent::Stage { job: self.job, name });
        }
    }
}

fn relevant(kind: &notify::EventKind) -> bool {
    use notify::EventKind;
    use notify::event::{AccessKind, AccessMode};
    match kind {
        EventKind::Create(_) | EventKind::Modify(_) | EventKind::Remove(_) => true,
        EventKind::Access(AccessKind::Close(AccessMode::Write)) => true,
        EventKind::Access(_) | EventKind::Other => false,
        EventKind::Any => true,
    }
}

impl Worker {
    fn run(mut self, rx: Receiver<Command>) {
        self.watch_folders();
        for i in 0..self.jobs.len() {
            self.run_job(i, &[], "start");
        }
        loop {
            let Ok(first) = rx.recv() else { return };
            let mut changed: HashSet<PathBuf> = HashSet::new();
            let mut reruns: HashSet<usize> = HashSet::new();
            let mut previews: HashMap<usize, Stroke> = HashMap::new();
            if !self.absorb(first, &mut changed, &mut reruns, &mut previews) {
                return;
            }
            // A stroke being drawn: take whatever else is queued (the
            // newest preview per job wins, the rest are dropped) and run at
            // once, without waiting for quiet.
            if !previews.is_empty() {
                while let Ok(c) = rx.try_recv() {
                    if !self.absorb(c, &mut changed, &mut reruns, &mut previews) {
                        return;
                    }
                }
                // Files no job depends on (its own outputs being written)
                // do not hold a preview back.
                if !changed.iter().any(|p| self.jobs.iter().any(|j| j.depends_on(p))) && reruns.is_empty() {
                    let mut jobs: Vec<(usize, Stroke)> = previews.into_iter().collect();
                    jobs.sort_by_key(|(i, _)| *i);
                    for (i, stroke) in jobs {
                        self.run_preview(i, stroke);
                    }
                    continue;
                }
            }
            // Debounce: wait for quiet.
            let deadline = Instant::now() + self.options.max_wait;
            loop {
                let now = Instant::now();
                if now >= deadline {
                    break;
                }
                match rx.recv_timeout(self.options.debounce.min(deadline - now)) {
                    Ok(c) => {
                        if !self.absorb(c, &mut changed, &mut reruns, &mut previews) {
                            return;
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => break,
                    Err(RecvTimeoutError::Disconnected) => return,
                }
            }
            // Folders that went or came back count as changes of every
            // file in them.
            self.watch_folders();
            let moved = std::mem::take(&mut self.moved);
            let mut changed: Vec<PathBuf> = changed.into_iter().chain(moved).collect();
            changed.sort();
            changed.dedup();
            for i in 0..self.jobs.len() {
                let mine: Vec<PathBuf> = changed.iter().filter(|p| self.jobs[i].depends_on(p)).cloned().collect();
                let preview = previews.remove(&i);
                if !mine.is_empty() || reruns.contains(&i) {
                    let trigger = if mine.is_empty() { "parameters".to_owned() } else { names(&mine) };
                    self.run_job(i, &mine, &trigger);
                    // A file saved after the preview was asked for (the
                    // stroke, once the pen lifts) is newer: the preview is
                    // dropped. A parameter change keeps it on top.
                    if !mine.is_empty() {
                        continue;
                    }
                }
                if let Some(stroke) = preview {
                    self.run_preview(i, stroke);
                }
            }
        }
    }

    /// Takes one command in; `false` to stop.
    fn absorb(
        &mut self,
        c: Command,
        changed: &mut HashSet<PathBuf>,
        reruns: &mut HashSet<usize>,
        previews: &mut HashMap<usize, Stroke>,
    ) -> bool {
        match c {
            Command::Fs(Ok(event)) => {
                if relevant(&event.kind) {
                    changed.extend(event.paths);
                }
            }
            Command::Fs(Err(e)) => (self.sink)(&LiveEvent::WatchError { message: e.to_string() }),
            Command::Overrides(i, o) => {
                if let Some(j) = self.jobs.get_mut(i) {
                    j.set_overrides(o.clone());
                    self.set_status(i, |s| s.overrides = o);
                    reruns.insert(i);
                }
            }
            Command::Rerun(i) => {
                reruns.insert(i);
            }
            Command::Preview(i, stroke) => {
                if i < self.jobs.len() {
                    previews.insert(i, stroke);
                }
            }
            Command::Stop => return false,
        }
        true
    }

    fn set_status(&self, i: usize, f: impl FnOnce(&mut JobStatus)) {
        if let Ok(mut s) = self.status.lock()
            && let Some(s) = s.get_mut(i)
        {
            f(s);
        }
    }

    /// The stage job `i` is in, as its status says ("loading" before one).
    fn current_stage(&self, i: usize) -> String {
        let stage = self.status.lock().ok().and_then(|s| s.get(i).and_then(|s| s.stage.clone()));
        stage.map_or_else(|| "loading the job".to_owned(), |s| format!("the {s} stage"))
    }

    /// A preview run: the job with one region's stroke in memory, nothing
    /// written; its result shows as the job's latest (a failed preview, a
    /// stroke too short so far, is reported and leaves the last result).
    fn run_preview(&mut self, i: usize, stroke: Stroke) {
        (self.sink)(&LiveEvent::Started { job: i, trigger: "preview".into() });
        let progress = StageProgress { job: i, status: Arc::clone(&self.status), sink: Arc::clone(&self.sink) };
        let job = &mut self.jobs[i];
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job.preview(stroke, &progress)));
        match result {
            Ok(Ok(outcome)) => {
                let outcome = Arc::new(outcome);
                self.set_status(i, |s| s.finished(&outcome));
                (self.sink)(&LiveEvent::Finished { job: i, outcome });
            }
            Ok(Err(e)) => (self.sink)(&LiveEvent::Failed { job: i, error: e.to_string() }),
            Err(panic) => {
                let stage = self.current_stage(i);
                let input = self.jobs[i].path.display().to_string();
                let e = sketchface_core::panic_report::internal_error(&format!("a preview run ({stage})"), &input, &*panic);
                (self.sink)(&LiveEvent::Failed { job: i, error: e.to_string() });
            }
        }
    }

    fn run_job(&mut self, i: usize, changed: &[PathBuf], trigger: &str) {
        self.set_status(i, |s| {
            s.phase = Phase::Running;
            s.stage = None;
        });
        (self.sink)(&LiveEvent::Started { job: i, trigger: trigger.to_owned() });
        let progress = StageProgress { job: i, status: Arc::clone(&self.status), sink: Arc::clone(&self.sink) };
        let job = &mut self.jobs[i];
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job.update(changed, &progress)));
        let result = match result {
            Ok(r) => r.map_err(|e| e.to_string()),
            Err(panic) => {
                job.reset();
                let input = job.path.display().to_string();
                let stage = self.current_stage(i);
                let e = sketchface_core::panic_report::internal_error(&stage, &input, &*panic);
                // The job is loaded afresh at its next change.
                Err(e.to_string())
            }
        };
        let job = &mut self.jobs[i];
        let files = job.region_stroke_files();
        let scripts = job.script_files();
        // Watch the (maybe new) files before anyone hears of the run, so a
        // save right after it is never missed.
        self.watch_folders();
        match result {
            Ok(mut outcome) => {
                outcome.trigger = trigger.to_owned();
                let outcome = Arc::new(outcome);
                self.set_status(i, |s| {
                    s.finished(&outcome);
                    s.stroke_files = files;
                    s.script_files = scripts;
                });
                (self.sink)(&LiveEvent::Finished { job: i, outcome });
            }
            Err(error) => {
                self.set_status(i, |s| {
                    s.phase = Phase::Failed;
                    s.stage = None;
                    s.error = Some(error.clone());
                    s.failures += 1;
                    if !files.is_empty() {
                        s.stroke_files = files;
                    }
                });
                (self.sink)(&LiveEvent::Failed { job: i, error });
            }
        }
    }

    /// Watches (non-recursively) the folder of every file any job depends
    /// on: editors replace files by renaming, which a watch on the file
    /// itself would lose. A folder that is gone (renamed, deleted) is
    /// watched for through its nearest existing ancestor; one that came back
    /// (or was made again: another inode) is watched again. Returns the
    /// folders that went or came back since the last call are kept in
    /// `moved`: the jobs in them run again (failing while their files are
    /// gone, the outputs kept).
    fn watch_folders(&mut self) {
        let folders: HashSet<PathBuf> =
            self.jobs.iter().flat_map(|j| j.dependencies()).filter_map(|p| p.parent().map(Path::to_owned)).collect();
        let mut moved = Vec::new();
        let mut ancestors: HashSet<PathBuf> = HashSet::new();
        let mut folders: Vec<PathBuf> = folders.into_iter().collect();
        folders.sort();
        for f in folders {
            let now = inode(&f);
            match (self.watched.get(&f).copied(), now) {
                // Watched, and the same folder.
                (Some(Some(was)), Some(is)) if was == is => continue,
                (Some(Some(_)), None) => {
                    // Gone: its watch died with it.
                    let _ = self.watcher.unwatch(&f);
                    self.watched.remove(&f);
                    moved.push(f.clone());
                }
                (Some(_), Some(_)) => {
                    // Back, or made again.
                    let _ = self.watcher.unwatch(&f);
                    self.watched.remove(&f);
                    moved.push(f.clone());
                }
                _ => {}
            }
            if now.is_some() {
                match self.watcher.watch(&f, notify::RecursiveMode::NonRecursive) {
                    Ok(()) => {
                        self.watched.insert(f, now);
                    }
                    Err(e) => (self.sink)(&LiveEvent::WatchError { message: format!("cannot watch {}: {e}", f.display()) }),
                }
            } else if let Some(a) = f.ancestors().skip(1).find(|a| a.is_dir()) {
                ancestors.insert(a.to_owned());
            }
        }
        // Ancestors that stand in for a missing folder; drop the ones no
        // longer needed.
        for a in &ancestors {
            if !self.watched.contains_key(a) {
                match self.watcher.watch(a, notify::RecursiveMode::NonRecursive) {
                    Ok(()) => {
                        self.watched.insert(a.clone(), None);
                    }
                    Err(e) => (self.sink)(&LiveEvent::WatchError { message: format!("cannot watch {}: {e}", a.display()) }),
                }
            }
        }
        let stale: Vec<PathBuf> =
            self.watched.iter().filter(|(p, i)| i.is_none() && !ancestors.contains(*p)).map(|(p, _)| p.clone()).collect();
        for p in stale {
            let _ = self.watcher.unwatch(&p);
            self.watched.remove(&p);
        }
        self.moved.extend(moved);
    }
}

/// The folder's inode (any stable identity of it), `None` when it is not
/// a folder now.
fn inode(dir: &Path) -> Option<u64> {
    let meta = std::fs::metadata(dir).ok().filter(|m| m.is_dir())?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        Some(meta.ino())
    }
    #[cfg(not(unix))]
    {
        Some(meta.created().ok().and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok()).map_or(1, |d| d.as_nanos() as u64))
    }
}

fn names(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned()))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests;
