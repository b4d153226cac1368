//! Frames and updated results a second while a stroke is dragged, in a
//! real window (eframe, OpenGL through glow): on a machine without a GPU,
//! under Xvfb with Mesa's software OpenGL. A result counts once its face
//! is on screen (results that arrive are counted too).
//!
//! `xvfb-run -a -s "-screen 0 1600x1000x24" cargo run --release -p sketchface_tools --example drag_fps [--once] [JOB.rhai]`
//! (default: examples/ict-surprised). Once the job has run, the mouth's
//! stroke is traced 8 pixels higher with synthetic pointer events, one
//! point a frame, back and forth for 4 s (with `--once`: once, from end to
//! end, over the 4 s); then it prints the rates and quits.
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
    /// New results arrived (runs finished, shown or not).
    results: u32,
    last_results: u64,
    /// Each arrived result's time from its request to its result, and its
    /// stages (lift, correspondence, F1, F2's solve, metrics).
    run_ms: Vec<[f64; 6]>,
    frame_ms: Vec<f64>,
    last_frame: Option<Instant>,
    deadline: Instant,
    done: bool,
    /// `--once`: the stroke traced once over the 4 s (else back and forth,
    /// a point a frame).
    once: bool,
    /// When the idle frames began, and how many.
    idle: Option<(Instant, u32)>,
    idle_seconds: f64,
}

const SECONDS: f64 = 4.0;
/// Seconds of frames counted before the drag, nothing changing (default;
/// `--idle SECONDS`).
const IDLE: f64 = 2.0;

/// The point a fraction `t` of the way along `path` (by length).
fn along(path: &[egui::Pos2], t: f64) -> egui::Pos2 {
    let lengths: Vec<f32> = path.windows(2).map(|w| w[0].distance(w[1])).collect();
    let mut left = t as f32 * lengths.iter().sum::<f32>();
    for (w, &l) in path.windows(2).zip(&lengths) {
        if left <= l && l > 0.0 {
            return w[0] + (w[1] - w[0]) * (left / l);
        }
        left -= l;
    }
    path.last().copied().unwrap_or(egui::Pos2::ZERO)
}

impl eframe::App for Drag {
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        sketchface_monitor::clear_color(visuals)
    }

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
        } else if self.once {
            // Once along the stroke in the 4 s, as a hand draws it.
            let t = self.started.map_or(0.0, |t0| t0.elapsed().as_secs_f64() / SECONDS).min(1.0);
            raw.events.push(egui::Event::PointerMoved(along(&self.path, t)));
        } else {
            // Back and forth along the stroke: the pen never rests.
            let n = self.path.len();
            let i = if (self.next / n).is_multiple_of(2) { k } else { n - 1 - k };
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
                // First 2 s of frames with nothing changing: what a frame
                // costs the window alone.
                let now = Instant::now();
                let idle = *self.idle.get_or_insert((now, 0));
                if now.duration_since(idle.0).as_secs_f64() < self.idle_seconds {
                    self.idle = Some((idle.0, idle.1 + 1));
                    return;
                }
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
                    // Every run finished, also those two or more to a frame.
                    self.results += s.runs.saturating_sub(self.last_results) as u32;
                    self.last_results = s.runs;
                    if let Some(o) = &s.last {
                        let t = &o.result.timings;
                        self.run_ms.push([o.latency.total_ms, t.lift_ms, t.correspond_ms, t.f1_ms, t.f2_solve_ms, t.metrics_ms]);
                    }
                }
                if t0.elapsed().as_secs_f64() >= SECONDS && !self.done {
                    self.done = true;
                    let mut ms = self.frame_ms.clone();
                    ms.sort_by(f64::total_cmp);
                    let median = ms.get(ms.len() / 2).copied().unwrap_or(0.0);
                    let medians: Vec<f64> = (0..6)
                        .map(|k| {
                            let mut v: Vec<f64> = self.run_ms.iter().map(|r| r[k]).collect();
                            v.sort_by(f64::total_cmp);
                            v.get(v.len() / 2).copied().unwrap_or(0.0)
                        })
                        .collect();
                    let run_median = medians[0];
                    println!(
                        "dragging for {SECONDS} s: {} frames ({:.1} a second, median frame {median:.1} ms), {} updated results shown ({:.1} a second; {} arrived, each {run_median:.1} ms from request to result, median), GPU face: {}",
                        self.frames,
                        self.frames as f64 / SECONDS,
                        self.updates,
                        self.updates as f64 / SECONDS,
                        self.results,
                        self.monitor.gpu
                    );
                    println!(
                        "the face while drawing: {:.2} of the displayed size, its last render {:.1} ms",
                        self.monitor.draw_scale(),
                        self.monitor.frame_times().1
                    );
                    let idle = self.idle.map_or(0, |i| i.1);
                    let secs = self.idle_seconds;
                    println!("before the drag, nothing changing: {idle} frames in {secs} s ({:.1} a second)", f64::from(idle) / secs);
                    println!(
                        "results' stages, medians: lift {:.1}, correspond {:.1}, F1 {:.1}, F2 solve {:.1}, metrics {:.1} ms",
                        medians[1], medians[2], medians[3], medians[4], medians[5]
                    );
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                }
            }
            None => {}
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let once = args.iter().any(|a| a == "--once");
    let idle_seconds = match args.iter().position(|a| a == "--idle") {
        Some(i) => args.get(i + 1).and_then(|s| s.parse().ok()).ok_or("--idle wants a number of seconds")?,
        None => IDLE,
    };
    let job = args
        .iter()
        .enumerate()
        .find(|(i, a)| !a.starts_with("--") && (*i == 0 || args[i - 1] != "--idle"))
        .map(|(_, a)| a)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/ict-surprised/job.rhai"));
    let out = tempfile::tempdir()?;
    let monitor = Monitor::start(
        &sketchface::App::default(),
        vec![(job, out.path().join("out"))],
        LiveOptions { write_outputs: false, ..Default::default() },
    )?;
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
        once,
        idle: None,
        idle_seconds,
    };
    // The window as `sketchface monitor` opens it (SKETCHFACE_FILLS=1:
    // the panels paint their own backgrounds, and dithering is on, as
    // egui's defaults).
    let defaults = std::env::var("SKETCHFACE_FILLS").is_ok_and(|v| v == "1");
    let mut options = sketchface_monitor::native_options("sketchface drag fps");
    options.dithering = defaults;
    eframe::run_native(
        "sketchface drag fps",
        options,
        Box::new(move |cc| {
            let mut app = app;
            app.monitor.gpu = forced.unwrap_or(!sketchface_monitor::software_opengl(cc));
            app.monitor.panel_fills = defaults;
            Ok(Box::new(app))
        }),
    )?;
    Ok(())
}
