//! One live job: what to redo when some of its files change.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use serde::Serialize;
use sketchface_core::{Error, ParamSpec, ParamValue, Params, Progress, Registry, Result, Stroke};
use sketchface_pipeline::{Job, JobResult, Session};
use sketchface_script::LoadedJob;

/// A step of the method whose plugin takes parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Step {
    /// The correspondence strategy.
    Strategy,
    /// F1, the landmark fit.
    Fit,
    /// F2, the deformer.
    Deformer,
}

impl Step {
    /// The three, in the method's order.
    pub const ALL: [Step; 3] = [Step::Strategy, Step::Fit, Step::Deformer];

    /// The job's plugin id for this step.
    pub fn id(self, job: &Job) -> &str {
        match self {
            Step::Strategy => &job.strategy,
            Step::Fit => &job.fit,
            Step::Deformer => &job.deformer,
        }
    }

    /// The job's parameters for this step.
    pub fn params(self, job: &Job) -> &Params {
        match self {
            Step::Strategy => &job.strategy_params,
            Step::Fit => &job.f1_params,
            Step::Deformer => &job.deformer_params,
        }
    }

    fn params_mut(self, job: &mut Job) -> &mut Params {
        match self {
            Step::Strategy => &mut job.strategy_params,
            Step::Fit => &mut job.f1_params,
            Step::Deformer => &mut job.deformer_params,
        }
    }

    /// What the step's plugin declares it takes.
    ///
    /// # Errors
    /// [`Error::UnknownPlugin`] when the job names one not registered.
    pub fn declared(self, job: &Job, registry: &Registry) -> Result<Vec<ParamSpec>> {
        let id = self.id(job);
        Ok(match self {
            Step::Strategy => registry.correspondence(id)?.params().to_vec(),
            Step::Fit => registry.fit(id)?.params().to_vec(),
            Step::Deformer => registry.deformer(id)?.params().to_vec(),
        })
    }
}

/// Parameters the monitor changes live, over the script's values.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Overrides {
    /// A correspondence strategy id (`correspond.fast`, ...).
    pub strategy: Option<String>,
    /// Numbers set for a step's plugin (`(Fit, "alpha", 5.0)`), checked
    /// against what the plugin declares when applied.
    pub numbers: Vec<(Step, String, f64)>,
}

impl Overrides {
    /// Whether nothing is overridden.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// Sets (or replaces) a step's number.
    pub fn set(&mut self, step: Step, name: &str, value: f64) {
        self.numbers.retain(|(s, n, _)| !(*s == step && n == name));
        self.numbers.push((step, name.to_owned(), value));
    }

    /// The number set for a step's parameter, if any.
    pub fn number(&self, step: Step, name: &str) -> Option<f64> {
        self.numbers.iter().find(|(s, n, _)| *s == step && n == name).map(|(_, _, v)| *v)
    }

    fn apply(&self, job: &mut Job, registry: &Registry) -> Result<()> {
        if let Some(s) = &self.strategy {
            registry.correspondence(s)?;
            job.strategy = s.clone();
        }
        for (step, name, value) in &self.numbers {
            let declared = step.declared(job, registry)?;
            // A number for another plugin of the step (the strategy was
            // changed under it) is dropped, not an error.
            if !declared.iter().any(|p| p.name == name) {
                continue;
            }
            let id = step.id(job).to_owned();
            let p = step.params_mut(job);
            *p = p.clone().with(name, ParamValue::Number(*value));
            p.validate(&id, &declared).map_err(|e| match e {
                Error::Invalid { context, message, fix } => Error::invalid("live parameters", format!("{context}: {message}"), fix),
                other => other,
            })?;
        }
        Ok(())
    }
}

/// What a run had to redo.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Redo {
    /// Evaluated the script again and rebuilt the job (the rig comes from
    /// the cache unless the script names another).
    Script,
    /// Read the stroke files again; the rest of the job was reused.
    Strokes,
    /// Ran the same job again (parameters changed).
    Run,
}

/// Wall times of one update, in milliseconds.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Latency {
    /// Script and/or stroke files.
    pub reload_ms: f64,
    /// The pipeline.
    pub run_ms: f64,
    /// Writing result.obj, result.glb, weights.json and report.json.
    pub write_ms: f64,
    /// Then report.png (written after the other four).
    pub png_ms: f64,
    pub total_ms: f64,
}

/// A successful update.
#[derive(Clone)]
pub struct Outcome {
    /// The job as run (overrides applied).
    pub job: Job,
    pub result: JobResult,
    pub redo: Redo,
    /// Which files (or what) caused it.
    pub trigger: String,
    pub latency: Latency,
    /// Where the outputs went (`None` when outputs are not written).
    pub out_dir: Option<PathBuf>,
}

/// A job script kept loaded between runs.
pub struct LiveJob {
    pub path: PathBuf,
    pub out_dir: PathBuf,
    write_outputs: bool,
    app: sketchface::App,
    session: Session,
    loaded: Option<LoadedJob>,
    /// The job as the script and stroke files describe it (no overrides).
    job: Option<Job>,
    overrides: Overrides,
    /// Files whose change means re-evaluating the script (itself, imports).
    script_files: Vec<PathBuf>,
    /// Stroke files (they may not exist yet).
    stroke_files: Vec<PathBuf>,
    /// The rig's file, or its folder of files (a change there reloads the
    /// rig and rebuilds the job).
    rig_files: Vec<PathBuf>,
    /// Which of `rig_files` are folders (decided when the rig is loaded, not
    /// on every file event).
    rig_is_dir: Vec<bool>,
    /// What the last full run's search found: a preview searches only the
    /// region being drawn, the others held at it.
    last_search: Option<Arc<sketchface_pipeline::HeldSearch>>,
}

/// `path` with its folder made canonical (the file itself need not exist),
/// so it compares equal to the paths the file watcher reports.
pub fn canonical(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    match (path.parent(), path.file_name()) {
        (Some(dir), Some(name)) => {
            let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
            dir.canonicalize().map(|d| d.join(name)).unwrap_or_else(|_| path.to_owned())
        }
        _ => path.to_owned(),
    }
}

/// The default output folder of a job: `<stem>-out` beside the script.
pub fn default_out_dir(job: &Path) -> PathBuf {
    let stem = job.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "job".into());
    job.parent().unwrap_or(Path::new(".")).join(format!("{stem}-out"))
}

impl LiveJob {
    /// A job not loaded yet, on `app`'s plugins and rig cache; the first
    /// [`LiveJob::update`] loads it.
    pub fn new(app: &sketchface::App, path: &Path, out_dir: PathBuf, write_outputs: bool) -> Self {
        Self {
            path: path.to_owned(),
            out_dir,
            write_outputs,
            app: app.clone(),
            session: app.session(),
            loaded: None,
            job: None,
            overrides: Overrides::default(),
            script_files: vec![canonical(path)],
            stroke_files: Vec::new(),
            rig_files: Vec::new(),
            rig_is_dir: Vec::new(),
            last_search: None,
        }
    }

    /// Every file whose change should re-run the job (a rig read from a
    /// folder stands for every file in it).
    pub fn dependencies(&self) -> Vec<PathBuf> {
        // (A file in the folder, so that the folder is the one watched.)
        let rig_dirs = self.rig_files.iter().zip(&self.rig_is_dir).filter(|(_, d)| **d).map(|(p, _)| p.join(".rig"));
        self.script_files.iter().chain(&self.stroke_files).chain(&self.rig_files).cloned().chain(rig_dirs).collect()
    }

    /// Whether `changed` (a path as the watcher reports it) matters here:
    /// one of its files, a file of its rig's folder, or a folder one of its
    /// files is in (gone or back).
    pub fn depends_on(&self, changed: &Path) -> bool {
        let files = || self.script_files.iter().chain(&self.stroke_files).chain(&self.rig_files);
        files().any(|p| p == changed || p.parent() == Some(changed)) || self.rig_changed(changed)
    }

    /// Whether `changed` is the rig's file or a file in the rig's folder.
    fn rig_changed(&self, changed: &Path) -> bool {
        self.rig_files.iter().zip(&self.rig_is_dir).any(|(r, &dir)| r == changed || (dir && changed.parent() == Some(r.as_path())))
    }

    /// Sets the live parameters (the next update applies them).
    pub fn set_overrides(&mut self, overrides: Overrides) {
        self.overrides = overrides;
    }

    /// The job script, then the scripts it imports.
    pub fn script_files(&self) -> Vec<PathBuf> {
        self.script_files.clone()
    }

    /// Each region's stroke file, as the script names it.
    pub fn region_stroke_files(&self) -> Vec<(String, Option<PathBuf>)> {
        self.loaded.as_ref().map(sketchface_script::stroke_files).unwrap_or_default()
    }

    /// Forgets everything prepared (after a panic inside a run).
    pub fn reset(&mut self) {
        self.session = self.app.session();
        self.loaded = None;
        self.job = None;
        self.last_search = None;
    }

    /// Brings the job up to date after `changed` files changed (empty:
    /// parameters changed or a first run) and runs it; writes the outputs
    /// when configured. On error the previous outputs stay as they are.
    ///
    /// # Errors
    /// The script's, the stroke readers', the pipeline's and the writers'
    /// errors.
    pub fn update(&mut self, changed: &[PathBuf], progress: &dyn Progress) -> Result<Outcome> {
        let t0 = Instant::now();
        let touches = |list: &[PathBuf]| changed.iter().any(|c| list.contains(c));
        // A folder of the job's files that went or came back, or the rig's
        // files: everything is read again.
        let folder = changed.iter().any(|c| self.script_files.iter().chain(&self.stroke_files).any(|f| f.parent() == Some(c.as_path())));
        let rig = changed.iter().any(|c| self.rig_changed(c));
        let redo = if self.job.is_none() || folder || rig || touches(&self.script_files) {
            Redo::Script
        } else if touches(&self.stroke_files) {
            Redo::Strokes
        } else {
            Redo::Run
        };
        match redo {
            Redo::Script => self.reload_script(progress)?,
            Redo::Strokes => self.reload_strokes()?,
            Redo::Run => {}
        }
        let reload_ms = ms(t0);
        let mut job = self.job.clone().ok_or_else(|| Error::invalid(self.path.display().to_string(), "no job", "report this bug"))?;
        self.overrides.apply(&mut job, self.app.registry())?;
        let t = Instant::now();
        let result = self.session.run(&job, progress)?;
        self.last_search = result.search.clone();
        let run_ms = ms(t);
        let (out_dir, times) = if self.write_outputs {
            progress.event(sketchface_core::ProgressEvent::Stage { name: "outputs".into() });
            (Some(self.out_dir.clone()), sketchface_outputs::write_outputs_timed(self.app.registry(), &job, &result, &self.out_dir)?)
        } else {
            (None, Default::default())
        };
        let trigger = if changed.is_empty() { "parameters".to_owned() } else { crate::names(changed) };
        Ok(Outcome {
            job,
            result,
            redo,
            trigger,
            latency: Latency { reload_ms, run_ms, write_ms: times.core_ms, png_ms: times.png_ms, total_ms: ms(t0) },
            out_dir,
        })
    }

    /// Runs the loaded job with `stroke` in place of its region's stroke,
    /// writing nothing (a stroke being drawn).
    ///
    /// # Errors
    /// When no job is loaded yet, the stroke names no region of it, or the
    /// run fails.
    pub fn preview(&mut self, stroke: Stroke, progress: &dyn Progress) -> Result<Outcome> {
        let t0 = Instant::now();
        let mut job = self
            .job
            .clone()
            .ok_or_else(|| Error::invalid(self.path.display().to_string(), "the job is not loaded", "fix the job script first"))?;
        self.overrides.apply(&mut job, self.app.registry())?;
        let region = job.regions.iter_mut().find(|r| r.name == stroke.region).ok_or_else(|| {
            Error::invalid(
                self.path.display().to_string(),
                format!("no region `{}` to preview", stroke.region),
                "draw for one of the job's regions",
            )
        })?;
        let name = stroke.region.clone();
        region.stroke = stroke;
        region.notes.clear();
        // Only the drawn region is searched; the others keep what the last
        // full run found (the full job runs again when the stroke is saved).
        job.preview_of = self.last_search.clone().map(|held| (name, held));
        let t = Instant::now();
        let result = self.session.run(&job, progress)?;
        let run_ms = ms(t);
        Ok(Outcome {
            job,
            result,
            redo: Redo::Run,
            trigger: "preview".into(),
            latency: Latency { reload_ms: 0.0, run_ms, write_ms: 0.0, png_ms: 0.0, total_ms: ms(t0) },
            out_dir: None,
        })
    }

    fn reload_script(&mut self, progress: &dyn Progress) -> Result<()> {
        progress.event(sketchface_core::ProgressEvent::Stage { name: "script".into() });
        // A search found on another rig or script is no preview's to hold.
        self.last_search = None;
        let mut loaded = sketchface_script::load_job(&self.path, Arc::new(AtomicBool::new(false)))?;
        // From here on the new script's files are the ones to watch, even
        // if building the job fails (a missing stroke file appears later).
        self.script_files = loaded.files.iter().map(|p| canonical(p)).collect();
        self.stroke_files = sketchface_script::stroke_files(&loaded).into_iter().filter_map(|(_, f)| f).map(|f| canonical(&f)).collect();
        self.stroke_files.dedup();
        let mut rig_files = Vec::new();
        let app = &self.app;
        let built = sketchface_script::build_job(&mut loaded, app.registry(), &mut |p, n| {
            if !sketchface::is_built_in(p) {
                rig_files.push(canonical(Path::new(p)));
            }
            app.rig(p, n, progress)
        });
        self.rig_is_dir = rig_files.iter().map(|p| p.is_dir()).collect();
        self.rig_files = rig_files;
        let job = built?;
        self.loaded = Some(loaded);
        self.job = Some(job);
        Ok(())
    }

    fn reload_strokes(&mut self) -> Result<()> {
        let (Some(loaded), Some(job)) = (self.loaded.as_mut(), self.job.as_mut()) else {
            return Err(Error::invalid(self.path.display().to_string(), "the job is not loaded", "report this bug"));
        };
        let strokes = sketchface_script::read_region_strokes(loaded, self.app.registry())?;
        for (region, (stroke, notes)) in job.regions.iter_mut().zip(strokes) {
            region.stroke = stroke;
            region.notes = notes;
        }
        Ok(())
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
