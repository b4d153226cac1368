//! Frames and updated results a second while a stroke is dragged, in a
//! real window (eframe, OpenGL through glow): on a machine without a GPU,
//! under Xvfb with Mesa's software OpenGL. A result counts once its face
//! is on screen (results that arrive are counted too).
//!
//! `xvfb-run -a -s "-screen 0 1600x1000x24" cargo run --release -p sketchface_tools --example drag_fps [JOB.rhai]`
//! (default: examples/ict-surprised). Once the job has run, the mouth's
//! stroke is traced 8 pixels higher with synthetic pointer events, one
//! point a frame, for 4 s; then it prints the rates and quits.
use std::path::PathBuf;
use std::time::{Duration, Instant};

use sketchface_live::{LiveOptions, Phase};
use sketchface_monitor::{Monitor, Tool};

struct Drag {
    monitor: Monitor,
    /// The stroke to trace, in screen points, once known.
    path: Vec<egui::Pos2>,
    next: usize,
    started: Option<Instant>,
    frames: u32,
    /// New faces shown, and the run whose face is on screen.
    updates: u32,
    last_runs: u64,
    /// New results arrived (seen by the UI, shown or not).
    results: u32,
    last_results: u64,
    /// Each arrived result's time from its request to its result.
    run_ms: Vec<f64>,
    frame_ms: Vec<f64>,
    last_frame: Option<Instant>,
    deadline: Instant,
    done: bool,
}

const SECONDS: f64 = 4.0;

impl eframe::App for Drag {
    fn raw_input_hook(&mut self, _ctx: &egui::Context, raw: &mut egui::RawInput) {
        let Some(_) = self.started else { return };
        if self.path.is_empty() {
            return;
        }
        let k = self.next % self.path.len();
        let p = self.path[k];
        if self.next == 0 {
            raw.events.push(egui::Event::PointerMoved(p));
            raw.events.push(egui::Event::PointerButton {
                pos: p,
                button: egui::PointerButton::Primary,
                pressed: true,
                modifiers: egui::Modifiers::NONE,
            });
        } else {
            // Back and forth along the stroke: the pen never rests.
            let n = self.path.len();
            let i = if (self.next / n) % 2 == 0 { k } else { n - 1 - k };
            raw.events.push(egui::Event::PointerMoved(self.path[i]));
        }
        self.next += 1;
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.monitor.ui(ui);
        let ctx = ui.ctx().clone();
        ctx.request_repaint();
        let status = self.monitor.status();
        let Some(s) = status.first() else { return };
        if Instant::now() > self.deadline {
            eprintln!("the job did not run in time: {:?}", s.error);
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            return;
        }
        match self.started {
            None if s.phase == Phase::Ready && self.monitor.viewport_rect().is_some() => {
                let Some(o) = &s.last else { return };
                let Some(mouth) = o.job.regions.iter().position(|r| r.name == "mouth") else { return };
                self.monitor.tool = Tool::Draw;
                self.monitor.region = Some("mouth".into());
                let Some(rect) = self.monitor.viewport_rect() else { return };
                let scale = rect.width() / o.job.camera.width as f32;
                self.path = o.job.regions[mouth]
                    .stroke
                    .points
                    .iter()
                    .map(|p| egui::pos2(rect.min.x + p.x as f32 * scale, rect.min.y + (p.y as f32 - 8.0) * scale))
                    .collect();
                self.started = Some(Instant::now());
                self.last_runs = self.monitor.shown_run().unwrap_or(s.runs);
                self.last_results = s.runs;
            }
            Some(t0) => {
                let now = Instant::now();
                if let Some(last) = self.last_frame {
                    self.frame_ms.push(now.duration_since(last).as_secs_f64() * 1e3);
                }
                self.last_frame = Some(now);
                self.frames += 1;
                // A new result counts once its face is on screen (the face
                // renders off the UI thread); results that arrive and are
                // passed over before their face is drawn do not.
                if let Some(run) = self.monitor.shown_run()
                    && run != self.last_runs
                {
                    self.updates += 1;
                    self.last_runs = run;
                }
                if s.runs != self.last_results {
                    self.results += 1;
                    self.last_results = s.runs;
                    if let Some(o) = &s.last {
                        self.run_ms.push(o.latency.total_ms);
                    }
                }
                if t0.elapsed().as_secs_f64() >= SECONDS && !self.done {
                    self.done = true;
                    let mut ms = self.frame_ms.clone();
                    ms.sort_by(f64::total_cmp);
                    let median = ms.get(ms.len() / 2).copied().unwrap_or(0.0);
                    let mut runs = self.run_ms.clone();
                    runs.sort_by(f64::total_cmp);
                    let run_median = runs.get(runs.len() / 2).copied().unwrap_or(0.0);
                    println!(
                        "dragging for {SECONDS} s: {} frames ({:.1} a second, median frame {median:.1} ms), {} updated results shown ({:.1} a second; {} arrived, each {run_median:.1} ms from request to result, median), GPU face: {}",
                        self.frames,
                        self.frames as f64 / SECONDS,
                        self.updates,
                        self.updates as f64 / SECONDS,
                        self.results,
                        self.monitor.gpu
                    );
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                }
            }
            None => {}
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let job = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/ict-surprised/job.rhai"));
    let out = tempfile::tempdir()?;
    let monitor = Monitor::start(vec![(job, out.path().join("out"))], LiveOptions { write_outputs: false, ..Default::default() })?;
    // SKETCHFACE_GPU=1 or 0 forces the face's drawing; by default the
    // monitor's own choice (software where the OpenGL renderer is).
    let forced = std::env::var("SKETCHFACE_GPU").ok().map(|v| v != "0");
    let app = Drag {
        monitor,
        path: Vec::new(),
        next: 0,
        started: None,
        frames: 0,
        updates: 0,
        last_runs: 0,
        results: 0,
        last_results: 0,
        run_ms: Vec::new(),
        frame_ms: Vec::new(),
        last_frame: None,
        deadline: Instant::now() + Duration::from_secs(180),
        done: false,
    };
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default().with_title("sketchface drag fps").with_inner_size([1400.0, 860.0]),
        ..Default::default()
    };
    eframe::run_native(
        "sketchface drag fps",
        options,
        Box::new(move |cc| {
            let mut app = app;
            app.monitor.gpu = forced.unwrap_or(!sketchface_monitor::software_opengl(cc));
            Ok(Box::new(app))
        }),
    )?;
    Ok(())
}
