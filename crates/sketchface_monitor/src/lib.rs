//! The sketchface monitor (egui): every live job with its state, stage,
//! timings and last error; a viewport with the face (drawn as triangles on
//! the GPU, or in software with the "GPU" box off;
//! orbit and zoom; neutral / F1 only / final), the strokes and landmarks;
//! drawing a region's stroke with the mouse (saved to the region's stroke
//! file, which the watch loop picks up); alpha, beta and the strategy
//! changed live; the metrics of the current result.
//!
//! [`Monitor`] is plain egui (`Monitor::ui`), so tests drive it headless
//! with egui_kittest; [`run_native`] opens it in a window with eframe.

mod native;
mod view;
mod worker;

use std::path::PathBuf;
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use egui::{Color32, Pos2, Stroke as Pen};
use sketchface_core::{Result, Stroke, Vec2};
use sketchface_live::{JobStatus, Live, LiveOptions, Overrides, Phase, Step};

pub use native::{clear_color, native_options, run_native, software_opengl};
pub use view::{Orbit, Shown};

/// The job the monitor opens when none is named: the built-in demo job.
pub fn default_job() -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/builtin-surprise/job.rhai")
}

/// What a drag in the viewport does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tool {
    /// Drag turns the view, scroll zooms.
    Orbit,
    /// Drag draws the selected region's stroke (in the job's camera).
    Draw,
    /// Hover shows a vertex's id; a click adds it to the region's picks.
    Pick,
}

/// The face on screen.
struct Cached {
    key: worker::Key,
    /// The face: a texture the software renderer drew, or a mesh the GPU
    /// draws (pixel coordinates of `camera`; placed on screen each frame).
    face: Face,
    camera: sketchface_core::Camera,
    /// The run it shows: the landmarks and strokes drawn over it are this
    /// run's, so they stay on the face while a newer one renders.
    outcome: Arc<sketchface_live::Outcome>,
    render_ms: f64,
}

enum Face {
    Texture(egui::TextureHandle),
    Mesh(Arc<egui::Mesh>),
}

/// The monitor's state.
pub struct Monitor {
    live: Live,
    repaint: Arc<OnceLock<egui::Context>>,
    /// The job shown.
    pub selected: usize,
    pub shown: Shown,
    pub orbit: Orbit,
    pub tool: Tool,
    /// Region the mouse draws for.
    pub region: Option<String>,
    drawing: Vec<Vec2>,
    cached: Option<Cached>,
    /// Renders the face off the UI thread.
    renderer: worker::RenderWorker,
    /// The face asked of the renderer and not yet shown.
    pending: Option<worker::Key>,
    /// The last face whose render failed (not asked for again).
    unrenderable: Option<worker::Key>,
    /// Whether the face is drawn by the GPU as triangles (egui's meshes,
    /// back to front) rather than rendered in software into a texture.
    pub gpu: bool,
    /// Whether the panels paint their background (egui's default). Off,
    /// they leave it to the window's clear colour, which must then be the
    /// panels' fill ([`clear_color`]): the window as before, with a third
    /// of the pixels to fill on a software renderer.
    pub panel_fills: bool,
    /// Last message (saved strokes, errors of saving).
    pub message: Option<String>,
    /// Live parameters being edited, per job.
    edits: Vec<Overrides>,
    strategies: Vec<String>,
    /// The plugins' declarations the parameter sliders come from.
    registry: sketchface::core::Registry,
    /// Frame times (ms) of the last frames, for the status line.
    frame_ms: std::collections::VecDeque<f64>,
    viewport_rect: Option<egui::Rect>,
    /// The view is being dragged: render at half resolution meanwhile.
    orbiting: bool,
    /// The face's size while a stroke is drawn, a fraction of the displayed
    /// size ([`next_draw_scale`]).
    draw_scale: f64,
    /// The vertex under the pointer (Pick tool).
    pub hovered: Option<u32>,
    /// Vertices picked per region, in order (Pick tool), until saved.
    pub picks: std::collections::BTreeMap<String, Vec<u32>>,
    /// Strokes saved from the monitor, per job, newest last: what Undo
    /// restores; what it undid, for Redo.
    undo: Vec<Vec<Edit>>,
    redo: Vec<Vec<Edit>>,
}

/// A stroke saved from the monitor: the region's stroke before and after.
#[derive(Clone)]
struct Edit {
    before: Stroke,
    after: Stroke,
}

impl Monitor {
    /// Starts the jobs (script, output folder) and their watcher, on
    /// `app`'s plugins (its strategies are the ones offered, its deformers
    /// and readers serve the jobs) and rig cache.
    ///
    /// # Errors
    /// When no job is given or the watcher cannot start.
    pub fn start(app: &sketchface::App, jobs: Vec<(PathBuf, PathBuf)>, options: LiveOptions) -> Result<Self> {
        let repaint: Arc<OnceLock<egui::Context>> = Arc::new(OnceLock::new());
        let r = Arc::clone(&repaint);
        let n = jobs.len();
        let live = Live::start(app, jobs, options, move |_| {
            if let Some(ctx) = r.get() {
                ctx.request_repaint();
            }
        })?;
        let strategies = app.registry().correspondence_ids();
        let renderer = worker::RenderWorker::start(Arc::clone(&repaint))?;
        Ok(Self {
            live,
            repaint,
            renderer,
            pending: None,
            unrenderable: None,
            selected: 0,
            shown: Shown::Final,
            orbit: Orbit::default(),
            tool: Tool::Orbit,
            region: None,
            drawing: Vec::new(),
            cached: None,
            gpu: true,
            panel_fills: true,
            message: None,
            edits: vec![Overrides::default(); n],
            strategies,
            registry: app.registry().clone(),
            frame_ms: std::collections::VecDeque::new(),
            viewport_rect: None,
            orbiting: false,
            draw_scale: 0.5,
            hovered: None,
            picks: std::collections::BTreeMap::new(),
            undo: vec![Vec::new(); n],
            redo: vec![Vec::new(); n],
        })
    }

    /// The jobs now.
    pub fn status(&self) -> Vec<JobStatus> {
        self.live.status()
    }

    /// Mean time (ms) the last frames took to build, and the last viewport
    /// render's time.
    pub fn frame_times(&self) -> (f64, f64) {
        let mean = if self.frame_ms.is_empty() { 0.0 } else { self.frame_ms.iter().sum::<f64>() / self.frame_ms.len() as f64 };
        (mean, self.cached.as_ref().map_or(0.0, |c| c.render_ms))
    }

    /// The run whose face is on screen (its count of runs), once one is.
    /// The face is rendered off the UI thread, so it can be a run or a
    /// frame behind [`JobStatus::runs`].
    pub fn shown_run(&self) -> Option<u64> {
        self.cached.as_ref().map(|c| c.key.1)
    }

    /// The face's size while drawing, as a fraction of the displayed size
    /// (it follows the render's time: [`next_draw_scale`]).
    pub fn draw_scale(&self) -> f64 {
        self.draw_scale
    }

    /// Whether the face on screen is the one the last frame asked for (the
    /// run, mesh, view and size); false while the newer one renders.
    pub fn face_is_current(&self) -> bool {
        self.cached.is_some() && self.pending.is_none()
    }

    /// Where the face was drawn in the last frame (screen points).
    pub fn viewport_rect(&self) -> Option<egui::Rect> {
        self.viewport_rect
    }

    /// Draws the monitor into `ui` (the whole window).
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let t0 = Instant::now();
        let _ = self.repaint.set(ui.ctx().clone());
        let status = self.live.status();
        if status.iter().any(|s| matches!(s.phase, Phase::Running | Phase::Waiting)) {
            ui.ctx().request_repaint_after(Duration::from_millis(50));
        }
        self.selected = self.selected.min(status.len().saturating_sub(1));
        // Ctrl+Shift+Z before Ctrl+Z: the shorter shortcut would take both.
        let (redo, undo) = ui.input_mut(|i| {
            let redo = i.consume_shortcut(&egui::KeyboardShortcut::new(egui::Modifiers::COMMAND | egui::Modifiers::SHIFT, egui::Key::Z));
            (redo, !redo && i.consume_shortcut(&egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, egui::Key::Z)))
        });
        if redo {
            self.redo_stroke();
        } else if undo {
            self.undo_stroke();
        }
        // Without their own fills the panels show the window's clear
        // colour (the same colour): a software OpenGL renderer then fills
        // far fewer pixels a frame.
        let style = ui.style().clone();
        let fill = |frame: egui::Frame| if self.panel_fills { frame } else { frame.fill(Color32::TRANSPARENT) };
        let (side, central) = (fill(egui::Frame::side_top_panel(&style)), fill(egui::Frame::central_panel(&style)));
        egui::Panel::top("toolbar").frame(side).show(ui, |ui| self.toolbar(ui));
        egui::Panel::left("jobs").frame(side).default_size(300.0).show(ui, |ui| self.jobs_panel(ui, &status));
        egui::Panel::right("parameters").frame(side).default_size(300.0).show(ui, |ui| self.side_panel(ui, &status));
        egui::CentralPanel::default().frame(central).show(ui, |ui| self.viewport(ui, &status));
        self.frame_ms.push_back(t0.elapsed().as_secs_f64() * 1e3);
        if self.frame_ms.len() > 60 {
            self.frame_ms.pop_front();
        }
    }

    fn toolbar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.strong("sketchface monitor");
            ui.separator();
            for s in Shown::ALL {
                ui.selectable_value(&mut self.shown, s, s.label());
            }
            ui.separator();
            ui.selectable_value(&mut self.tool, Tool::Orbit, "Orbit");
            if ui.selectable_value(&mut self.tool, Tool::Draw, "Draw").clicked() {
                // Strokes are drawn in the job's own camera.
                self.orbit = Orbit::default();
            }
            ui.selectable_value(&mut self.tool, Tool::Pick, "Pick");
            if ui.button("Reset view").clicked() {
                self.orbit = Orbit::default();
            }
            ui.checkbox(&mut self.gpu, "GPU")
                .on_hover_text("draw the face as triangles on the GPU (off: the software renderer of report.png)");
            let (frame, render) = self.frame_times();
            ui.label(format!("frame {frame:.1} ms, last render {render:.1} ms"));
        });
    }

    fn jobs_panel(&mut self, ui: &mut egui::Ui, status: &[JobStatus]) {
        ui.heading("Jobs");
        for (i, s) in status.iter().enumerate() {
            ui.separator();
            let name = s.path.display().to_string();
            if ui.selectable_label(self.selected == i, &name).clicked() && self.selected != i {
                self.selected = i;
                self.cached = None;
                self.pending = None;
                self.region = None;
            }
            let state = match (&s.phase, &s.stage) {
                (Phase::Waiting, _) => "waiting".to_owned(),
                (Phase::Running, Some(stage)) => format!("running: {stage}"),
                (Phase::Running, None) => "running".to_owned(),
                (Phase::Ready, _) => "ready".to_owned(),
                (Phase::Failed, _) => "FAILED".to_owned(),
            };
            let color = match s.phase {
                Phase::Failed => Color32::from_rgb(235, 90, 80),
                Phase::Ready => Color32::from_rgb(120, 200, 120),
                _ => Color32::from_rgb(230, 190, 90),
            };
            ui.colored_label(color, format!("state: {state}"));
            ui.label(format!("runs: {} ok, {} failed", s.runs, s.failures));
            if let Some(o) = &s.last {
                let l = &o.latency;
                let t = &o.result.timings;
                ui.label(format!("last: {} ({:?}) {:.0} ms", o.trigger, o.redo, l.total_ms));
                ui.label(format!(
                    "reload {:.0} · run {:.0} · write {:.0} ms\nlift {:.1} · correspond {:.1} · F1 {:.1} · F2 {:.1}+{:.1} ms",
                    l.reload_ms, l.run_ms, l.write_ms, t.lift_ms, t.correspond_ms, t.f1_ms, t.f2_prepare_ms, t.f2_solve_ms
                ));
            }
            if let Some(e) = &s.error {
                ui.colored_label(Color32::from_rgb(235, 90, 80), format!("error: {e}"));
                if s.last.is_some() {
                    ui.label("(showing the last good result)");
                }
            }
        }
    }

    fn side_panel(&mut self, ui: &mut egui::Ui, status: &[JobStatus]) {
        let Some(s) = status.get(self.selected) else { return };
        ui.heading("Parameters");
        let edit = &mut self.edits[self.selected];
        let mut changed = false;
        // A slider for every number the job's strategy, fit and deformer
        // declare, within the declared range.
        if let Some(o) = &s.last {
            for step in Step::ALL {
                let Ok(declared) = step.declared(&o.job, &self.registry) else { continue };
                let numbers: Vec<_> = declared.iter().filter_map(|p| slider_range(p).map(|r| (p, r))).collect();
                if numbers.is_empty() {
                    continue;
                }
                egui::CollapsingHeader::new(step.id(&o.job)).id_salt(step).default_open(step != Step::Deformer).show(ui, |ui| {
                    for (p, (lo, hi, log, whole)) in numbers {
                        let script = step.params(&o.job).number("", p.name, f64::NAN).ok().filter(|x| x.is_finite());
                        let default = match p.default {
                            sketchface::core::ParamDefault::Number(x) => Some(x),
                            _ => None,
                        };
                        let Some(start) = edit.number(step, p.name).or(script).or(default) else { continue };
                        let mut v = start;
                        let slider = egui::Slider::new(&mut v, lo..=hi.max(start)).logarithmic(log).text(p.name);
                        let slider = if whole { slider.integer() } else { slider };
                        if ui.add(slider).on_hover_text(p.doc).changed() {
                            edit.set(step, p.name, v);
                            changed = true;
                        }
                    }
                });
            }
        }
        let current = edit.strategy.clone().or_else(|| s.last.as_ref().map(|o| o.job.strategy.clone())).unwrap_or_default();
        let mut strategy = current.clone();
        egui::ComboBox::from_label("strategy").selected_text(&strategy).show_ui(ui, |ui| {
            for id in &self.strategies {
                ui.selectable_value(&mut strategy, id.clone(), id);
            }
        });
        if strategy != current {
            edit.strategy = Some(strategy);
            changed = true;
        }
        if changed {
            self.live.set_overrides(self.selected, edit.clone());
        }
        if ui.button("Back to the script's values").clicked() {
            *edit = Overrides::default();
            self.live.set_overrides(self.selected, Overrides::default());
        }

        ui.separator();
        ui.heading("Draw a stroke");
        let regions: Vec<String> = s.stroke_files.iter().map(|(r, _)| r.clone()).collect();
        if self.region.as_ref().is_none_or(|r| !regions.contains(r)) {
            self.region = regions.first().cloned();
        }
        let mut region = self.region.clone().unwrap_or_default();
        egui::ComboBox::from_label("region").selected_text(&region).show_ui(ui, |ui| {
            for r in &regions {
                ui.selectable_value(&mut region, r.clone(), r);
            }
        });
        self.region = Some(region.clone());
        ui.horizontal(|ui| {
            let (can_undo, can_redo) = (!self.undo[self.selected].is_empty(), !self.redo[self.selected].is_empty());
            if ui.add_enabled(can_undo, egui::Button::new("Undo stroke")).on_hover_text("Ctrl+Z").clicked() {
                self.undo_stroke();
            }
            if ui.add_enabled(can_redo, egui::Button::new("Redo stroke")).on_hover_text("Ctrl+Shift+Z").clicked() {
                self.redo_stroke();
            }
        });

        ui.separator();
        ui.heading("Pick a chain");
        ui.label(match self.hovered {
            Some(v) => format!("hover: vertex {v}"),
            None => "hover: (Pick, then point at the face)".to_owned(),
        });
        let picked = self.picks.get(&region).cloned().unwrap_or_default();
        ui.label(format!("`{region}` picks: {}", if picked.is_empty() { "none".to_owned() } else { format!("{picked:?}") }));
        ui.horizontal(|ui| {
            if ui.button("Undo pick").clicked()
                && let Some(p) = self.picks.get_mut(&region)
            {
                p.pop();
            }
            if ui.button("Clear picks").clicked() {
                self.picks.remove(&region);
            }
        });
        if ui.button("Save picks into the rig script").clicked() {
            self.message = Some(match self.live.save_picks(self.selected, &region, &picked) {
                Ok(file) => {
                    self.picks.remove(&region);
                    format!("saved `{region}`'s picks to {}", file.display())
                }
                Err(e) => format!("picks not saved: {e}"),
            });
        }
        if let Some(m) = &self.message {
            ui.label(m);
        }

        ui.separator();
        ui.heading("Metrics");
        if let Some(o) = &s.last {
            egui::Grid::new("metrics").striped(true).show(ui, |ui| {
                ui.strong("region");
                ui.strong("F1 px²");
                ui.strong("final px²");
                ui.strong("max px");
                ui.end_row();
                for r in &o.result.regions {
                    ui.label(&r.name);
                    ui.label(format!("{:.1}", r.f1.landmark_sq_px));
                    ui.label(format!("{:.4}", r.result.landmark_sq_px));
                    ui.label(format!("{:.2}", r.result.chain_to_stroke_max_px));
                    ui.end_row();
                }
            });
            let d = &o.result.distortion;
            ui.label(format!(
                "edge length change vs F1: mean {:.2}%, max {:.1}%; {} of {} triangles flipped",
                100.0 * d.mean_relative_edge_change,
                100.0 * d.max_relative_edge_change,
                d.flipped_triangles,
                d.triangles
            ));
            if let Some(w) = o.result.fold_warning(&o.job) {
                ui.colored_label(egui::Color32::from_rgb(255, 90, 90), w);
            }
        } else {
            ui.label("no result yet");
        }
    }

    fn viewport(&mut self, ui: &mut egui::Ui, status: &[JobStatus]) {
        let Some(s) = status.get(self.selected) else { return };
        let Some(o) = s.last.clone() else {
            ui.centered_and_justified(|ui| {
                ui.label(if s.error.is_some() { "the job has not run yet: see its error" } else { "running…" })
            });
            return;
        };
        let job = &o.job;
        let avail = ui.available_size();
        let aspect = job.camera.width as f32 / job.camera.height.max(1) as f32;
        let size =
            if avail.x / avail.y.max(1.0) > aspect { egui::vec2(avail.y * aspect, avail.y) } else { egui::vec2(avail.x, avail.x / aspect) };
        if size.x < 8.0 || size.y < 8.0 {
            return;
        }
        // Render at the displayed size in physical pixels (at most 1024),
        // at half that while the view is dragged around, and while a stroke
        // is drawn at the size whose render fits the drawing budget (each
        // preview's result is rendered again: the render, not the preview,
        // set how many a second were shown).
        let ppp = ui.ctx().pixels_per_point();
        let drawing = !self.drawing.is_empty();
        let scale = if drawing {
            self.draw_scale
        } else if self.orbiting {
            0.5
        } else {
            1.0
        };
        let w = ((size.x * ppp * scale as f32).round() as u32).clamp(8, 1024);
        let h = ((w as f32 / aspect).round() as u32).max(8);
        let mut key = (
            self.selected,
            s.runs,
            self.shown,
            [self.orbit.yaw.to_bits(), self.orbit.pitch.to_bits(), self.orbit.zoom.to_bits()],
            [w, h],
            self.gpu,
        );
        if drawing {
            // While drawing, this run's face at any size will do: the size
            // is chosen for a new run only (a face is never rendered twice
            // for a change of size alone).
            let same = |k: &worker::Key| (k.0, k.1, k.2, k.3, k.5) == (key.0, key.1, key.2, key.3, key.5);
            if let Some(k) = self.pending.filter(same).or_else(|| self.cached.as_ref().map(|c| c.key).filter(same)) {
                key.4 = k.4;
            }
        }
        let [w, h] = key.4;
        // The newest face the renderer finished; then, if it is not the one
        // wanted now, ask for that (the UI goes on with the one it has).
        let finished = match self.renderer.take() {
            Some(worker::Done::Face(r)) => Some(r),
            Some(worker::Done::Failed(k)) => {
                if self.pending == Some(k) {
                    self.pending = None;
                }
                self.unrenderable = Some(k);
                self.message = Some("the face could not be rendered (a bug: please report it with the job)".into());
                None
            }
            None => None,
        };
        if let Some(r) = finished.filter(|r| r.key.0 == self.selected) {
            if self.pending == Some(r.key) {
                self.pending = None;
            }
            let face = match r.picture {
                worker::Picture::Image(image) => match self.cached.take().map(|c| c.face) {
                    Some(Face::Texture(mut texture)) => {
                        texture.set(image, egui::TextureOptions::LINEAR);
                        Face::Texture(texture)
                    }
                    _ => Face::Texture(ui.ctx().load_texture("face", image, egui::TextureOptions::LINEAR)),
                },
                worker::Picture::Mesh(mesh) => Face::Mesh(mesh),
            };
            if drawing && !self.gpu {
                self.draw_scale = next_draw_scale(self.draw_scale, r.render_ms);
            }
            self.cached = Some(Cached { key: r.key, face, camera: r.camera, outcome: r.outcome, render_ms: r.render_ms });
        }
        if self.cached.as_ref().is_none_or(|c| c.key != key) && self.pending != Some(key) && self.unrenderable != Some(key) {
            // The GPU lays the mesh out at the displayed size in physical
            // pixels, whatever the drag.
            let (width, height) = if self.gpu {
                let w = ((size.x * ppp).round() as u32).max(8);
                (w, ((w as f32 / aspect).round() as u32).max(8))
            } else {
                (w, h)
            };
            let outcome = Arc::clone(&o);
            self.renderer.request(worker::Request { key, outcome, shown: self.shown, orbit: self.orbit, width, height, gpu: self.gpu });
            self.pending = Some(key);
        }
        if self.cached.as_ref().is_some_and(|c| c.key == key) {
            self.pending = None;
        }
        let Some(c) = &self.cached else {
            ui.centered_and_justified(|ui| ui.label("rendering…"));
            return;
        };
        let sense = egui::Sense::click_and_drag();
        let response = match &c.face {
            Face::Texture(texture) => ui.add(egui::Image::new((texture.id(), size)).sense(sense)),
            Face::Mesh(mesh) => {
                let (rect, response) = ui.allocate_exact_size(size, sense);
                let painter = ui.painter_at(rect);
                let [r, g, b] = sketchface_render::Style::default().background;
                painter.rect_filled(rect, 0.0, Color32::from_rgb(r, g, b));
                let mut placed = (**mesh).clone();
                let scale = rect.width() / c.camera.width as f32;
                for v in &mut placed.vertices {
                    v.pos = rect.min + v.pos.to_vec2() * scale;
                }
                painter.add(egui::Shape::mesh(placed));
                response
            }
        };
        let response = response.on_hover_text("the face: drag to orbit or draw");
        let rect = response.rect;
        self.viewport_rect = Some(rect);
        let camera = c.camera.clone();
        // The run on screen, which the overlays are drawn for.
        let on_screen = Arc::clone(&c.outcome);
        let painter = ui.painter_at(rect);

        // Strokes: the artist's 2D strokes in the job's view; their lifted
        // points (the correspondence targets) when orbiting.
        let orange = Pen::new(2.0, Color32::from_rgb(255, 140, 30));
        for (k, r) in on_screen.job.regions.iter().enumerate() {
            let pts: Vec<Pos2> = if self.orbit.is_home() {
                r.stroke.points.iter().map(|p| view::pixel_to_screen(&job.camera, rect, p)).collect()
            } else {
                on_screen.result.regions[k].targets.iter().map(|p| view::to_screen(&camera, rect, p)).collect()
            };
            let mut pts = pts;
            if r.stroke.closed && !pts.is_empty() {
                pts.push(pts[0]);
            }
            painter.add(egui::Shape::line(pts, orange));
        }
        // Landmarks of the mesh shown.
        let positions = c.key.2.positions(&on_screen);
        for r in &on_screen.job.regions {
            for &v in &r.chain.vertices {
                painter.circle_filled(view::to_screen(&camera, rect, &positions[v as usize]), 2.0, Color32::from_rgb(60, 220, 230));
            }
        }

        // Picks of the selected region, numbered in order.
        if let Some(picked) = self.region.as_ref().and_then(|r| self.picks.get(r)) {
            for (k, &v) in picked.iter().enumerate() {
                let at = view::to_screen(&camera, rect, &positions[v as usize]);
                painter.circle_filled(at, 4.0, Color32::from_rgb(255, 220, 60));
                painter.text(
                    at + egui::vec2(5.0, -5.0),
                    egui::Align2::LEFT_BOTTOM,
                    k.to_string(),
                    egui::FontId::monospace(11.0),
                    Color32::WHITE,
                );
            }
        }

        match self.tool {
            Tool::Pick => {
                self.hovered =
                    response.hover_pos().and_then(|at| view::vertex_at(&camera, rect, positions, job.lifting_surface.as_deref(), at, 10.0));
                if let Some(v) = self.hovered {
                    let at = view::to_screen(&camera, rect, &positions[v as usize]);
                    painter.circle_stroke(at, 6.0, Pen::new(2.0, Color32::WHITE));
                    painter.text(
                        at + egui::vec2(8.0, 8.0),
                        egui::Align2::LEFT_TOP,
                        format!("vertex {v}"),
                        egui::FontId::monospace(12.0),
                        Color32::WHITE,
                    );
                    if response.clicked()
                        && let Some(region) = self.region.clone()
                    {
                        let list = self.picks.entry(region).or_default();
                        if !list.contains(&v) {
                            list.push(v);
                        }
                    }
                }
            }
            Tool::Orbit => {
                if response.dragged() {
                    let d = response.drag_delta();
                    self.orbit.drag(d.x as f64, d.y as f64);
                }
                let was = self.orbiting;
                self.orbiting = response.dragged();
                if was && !self.orbiting {
                    // Released: the full-resolution render comes next frame.
                    ui.ctx().request_repaint();
                }
                if response.hovered() {
                    let scroll = ui.input(|i| i.smooth_scroll_delta.y + (i.zoom_delta() - 1.0) * 200.0);
                    if scroll != 0.0 {
                        self.orbit.scroll(scroll as f64);
                    }
                }
            }
            Tool::Draw => {
                if response.drag_started() {
                    // The drag is recognised once the pointer has moved a
                    // little: the stroke starts where the button went down.
                    self.drawing.clear();
                    if let Some(origin) = ui.input(|i| i.pointer.press_origin()) {
                        self.drawing.push(view::screen_to_pixel(&job.camera, rect, origin));
                    }
                }
                if (response.dragged() || response.drag_started())
                    && let Some(p) = response.interact_pointer_pos()
                {
                    let px = view::screen_to_pixel(&job.camera, rect, p);
                    if self.drawing.last().is_none_or(|q| (q - px).norm() > 0.5) {
                        self.drawing.push(px);
                        // The face follows the pen: each new point asks for a
                        // preview run (the live thread drops the ones it
                        // cannot keep up with).
                        if self.drawing.len() >= 8
                            && let Some(stroke) = self.stroke_so_far(s)
                        {
                            self.live.preview(self.selected, stroke);
                        }
                    }
                }
                if !self.drawing.is_empty() {
                    let pts: Vec<Pos2> = self.drawing.iter().map(|p| view::pixel_to_screen(&job.camera, rect, p)).collect();
                    painter.add(egui::Shape::line(pts, Pen::new(3.0, Color32::from_rgb(255, 220, 60))));
                }
                if response.drag_stopped() {
                    self.finish_stroke(s);
                }
            }
        }
    }

    /// The stroke being drawn, for the chosen region.
    fn stroke_so_far(&self, s: &JobStatus) -> Option<Stroke> {
        let region = self.region.clone()?;
        let closed = s
            .last
            .as_ref()
            .and_then(|o| o.job.regions.iter().find(|r| r.name == region))
            .is_some_and(|r| r.stroke.closed || r.chain.closed);
        Some(Stroke { region, points: self.drawing.clone(), closed })
    }

    /// Saves the stroke just drawn to its region's file.
    fn finish_stroke(&mut self, s: &JobStatus) {
        // (`s.last` may be a preview of this very stroke: what it replaces
        // is read from the file as it is saved.)
        let Some(stroke) = self.stroke_so_far(s) else {
            self.drawing.clear();
            return;
        };
        self.drawing.clear();
        let region = stroke.region.clone();
        self.message = Some(match self.live.save_stroke(self.selected, stroke.clone()) {
            Ok((file, before)) => {
                // A region that had no stroke cannot go back to none.
                if let Some(before) = before {
                    self.undo[self.selected].push(Edit { before, after: stroke });
                    self.redo[self.selected].clear();
                }
                format!("saved `{region}` to {}", file.display())
            }
            Err(e) => format!("not saved: {e}"),
        });
    }

    /// Puts back the stroke the last saved one replaced (Ctrl+Z), saved the
    /// same way (the job runs again).
    pub fn undo_stroke(&mut self) {
        self.replay(true);
    }

    /// Saves again the stroke the last undo took back (Ctrl+Shift+Z).
    pub fn redo_stroke(&mut self) {
        self.replay(false);
    }

    /// Undo (`back`) or redo: the edit moves to the other list once saved.
    fn replay(&mut self, back: bool) {
        let job = self.selected;
        let (from, to) = if back { (&mut self.undo, &mut self.redo) } else { (&mut self.redo, &mut self.undo) };
        let Some(edit) = from.get_mut(job).and_then(Vec::pop) else {
            self.message = Some(format!("nothing to {}", if back { "undo" } else { "redo" }));
            return;
        };
        let stroke = if back { edit.before.clone() } else { edit.after.clone() };
        let region = stroke.region.clone();
        self.message = Some(match self.live.save_stroke(job, stroke) {
            Ok((file, _)) => {
                to[job].push(edit);
                format!("{} `{region}`'s stroke in {}", if back { "undid" } else { "redid" }, file.display())
            }
            Err(e) => {
                from[job].push(edit);
                format!("not {}: {e}", if back { "undone" } else { "redone" })
            }
        });
    }
}

/// How long a face's render may take while a stroke is drawn: about what
/// lets 30 previews a second be shown on a machine whose other core runs
/// the previews (BENCHMARKS.md, issue 23).
pub const DRAW_RENDER_MS: f64 = 10.0;

/// The face's size while drawing (a fraction of the displayed size, 0.25
/// to 1) after a render at `scale` took `render_ms`: a render's time goes
/// as its pixels, so the size that would have taken [`DRAW_RENDER_MS`],
/// half-way there from `scale` (geometrically) so one slow render does not
/// halve the picture.
pub fn next_draw_scale(scale: f64, render_ms: f64) -> f64 {
    if !(render_ms > 0.0 && scale > 0.0) {
        return scale.clamp(0.25, 1.0);
    }
    let fits = scale * (DRAW_RENDER_MS / render_ms).sqrt();
    (scale * fits).sqrt().clamp(0.25, 1.0)
}

/// A slider's range for a declared number: the declared range, cut to
/// four times the default's size above (a range declared to 1000 for
/// safety is no use on a slider), logarithmic where declared so; `None`
/// for what is not a number.
fn slider_range(p: &sketchface::core::ParamSpec) -> Option<(f64, f64, bool, bool)> {
    use sketchface::core::{ParamDefault, ParamKind};
    let size = match p.default {
        ParamDefault::Number(x) => x.abs().max(1.0),
        _ => 1.0,
    };
    match p.kind {
        ParamKind::Number { min, max, log } => {
            let lo = if log { min.max(size * 1e-3).max(1e-6) } else { min.max(-4.0 * size) };
            Some((lo, max.min(if log { size * 100.0 } else { 4.0 * size }), log, false))
        }
        ParamKind::Integer { min, max } => Some((min as f64, (max as f64).min((4.0 * size).max(10.0)), false, true)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_drawing_size_follows_the_render_time_within_its_bounds() {
        // A render on budget keeps its size; four times the budget halves
        // the pixels' side over two renders (half-way each time), a quarter
        // of it doubles it.
        assert_eq!(next_draw_scale(0.5, DRAW_RENDER_MS), 0.5);
        let once = next_draw_scale(0.8, 4.0 * DRAW_RENDER_MS);
        assert!((once - 0.8 / 2f64.sqrt()).abs() < 1e-12, "{once}");
        assert!((next_draw_scale(0.3, DRAW_RENDER_MS / 4.0) - 0.3 * 2f64.sqrt()).abs() < 1e-12);
        // Repeated, it settles where the render fits (time going as pixels).
        let mut s = 1.0;
        for _ in 0..40 {
            s = next_draw_scale(s, DRAW_RENDER_MS * (s / 0.4).powi(2));
        }
        assert!((s - 0.4).abs() < 1e-6, "{s}");
        // Never below a quarter or above the displayed size; nonsense times
        // keep the size.
        assert_eq!(next_draw_scale(0.3, 1e6), 0.25);
        assert_eq!(next_draw_scale(0.9, 1e-6), 1.0);
        assert_eq!(next_draw_scale(0.6, 0.0), 0.6);
        assert_eq!(next_draw_scale(0.6, f64::NAN), 0.6);
    }
}
