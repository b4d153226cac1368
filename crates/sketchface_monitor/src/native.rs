//! The monitor in a window (eframe, OpenGL through glow).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use sketchface_core::{Error, Result};
use sketchface_live::{LiveOptions, Phase};

use crate::Monitor;

struct App {
    monitor: Monitor,
    screenshot: Option<PathBuf>,
    requested: bool,
    done: Arc<AtomicBool>,
    saved: Arc<std::sync::Mutex<Option<std::result::Result<(), String>>>>,
    frames_ready: u32,
}

impl eframe::App for App {
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        clear_color(visuals)
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.monitor.ui(ui);
        let Some(path) = self.screenshot.clone() else { return };
        let ctx = ui.ctx().clone();
        if self.done.load(Ordering::SeqCst) {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            return;
        }
        // Once every job has run and its face is on screen (and a few
        // frames have settled), take the screenshot, save it, and close.
        // The face renders off the UI thread: wait for it too (a job that
        // never ran has none to wait for).
        let status = self.monitor.status();
        let shown = status.get(self.monitor.selected).is_none_or(|s| s.last.is_none()) || self.monitor.face_is_current();
        let settled = shown && status.iter().all(|s| matches!(s.phase, Phase::Ready | Phase::Failed));
        self.frames_ready = if settled { self.frames_ready + 1 } else { 0 };
        if self.frames_ready > 5 && !self.requested {
            self.requested = true;
            let done = Arc::clone(&self.done);
            let saved = Arc::clone(&self.saved);
            let repaint = ctx.clone();
            ctx.send_viewport_cmd(egui::ViewportCommand::Screenshot(egui::ScreenshotCallback::new(move |image| {
                let [w, h] = image.size;
                let rgba: Vec<u8> = image.pixels.iter().flat_map(|p| p.to_array()).collect();
                let r = match image::RgbaImage::from_raw(w as u32, h as u32, rgba) {
                    Some(img) => {
                        let mut bytes = Vec::new();
                        img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
                            .map_err(|e| e.to_string())
                            .and_then(|()| sketchface_core::atomic::write_bytes_atomic(&path, &bytes).map_err(|e| e.to_string()))
                    }
                    None => Err("the screenshot had the wrong size".into()),
                };
                if let Ok(mut s) = saved.lock() {
                    *s = Some(r);
                }
                done.store(true, Ordering::SeqCst);
                repaint.request_repaint();
            })));
        }
        ctx.request_repaint();
    }
}

/// Whether the OpenGL renderer eframe opened is a software one (Mesa's
/// llvmpipe or softpipe, as under Xvfb; SwiftShader): there, drawing the
/// face's triangles each frame costs more than showing the software
/// render as a texture (ICT while dragging a stroke under Xvfb: 15.5
/// frames a second against 25.5, BENCHMARKS.md).
pub fn software_opengl(cc: &eframe::CreationContext<'_>) -> bool {
    use eframe::glow::HasContext;
    let Some(gl) = cc.gl.as_ref() else { return false };
    // SAFETY: eframe made this context current for the app's creation;
    // glGetString(GL_RENDERER) only reads a static string.
    let renderer = unsafe { gl.get_parameter_string(eframe::glow::RENDERER) }.to_lowercase();
    ["llvmpipe", "softpipe", "swiftshader", "software"].iter().any(|s| renderer.contains(s))
}

/// The window's clear colour for a monitor without panel fills
/// ([`Monitor::panel_fills`] off): the panels' own fill, so the window looks
/// as with them.
pub fn clear_color(visuals: &egui::Visuals) -> [f32; 4] {
    visuals.panel_fill.to_normalized_gamma_f32()
}

/// The monitor's window options: its title and size, and no dithering
/// (the face is an 8-bit image already; on a software renderer the
/// dithering was a fifth of a frame, BENCHMARKS.md issue 23).
pub fn native_options(title: &str) -> eframe::NativeOptions {
    eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default().with_title(title).with_inner_size([1400.0, 860.0]),
        dithering: false,
        ..Default::default()
    }
}

/// Opens the monitor on `jobs` (script, output folder), run with `plugins`
/// (the command line's [`sketchface::App`]). With `screenshot`,
/// saves a PNG of the window once every job has run, then quits.
///
/// # Errors
/// When the jobs cannot start, no display is available, or the screenshot
/// cannot be written.
pub fn run_native(plugins: &sketchface::App, jobs: Vec<(PathBuf, PathBuf)>, screenshot: Option<PathBuf>) -> Result<()> {
    let monitor = Monitor::start(plugins, jobs, LiveOptions::default())?;
    let saved = Arc::new(std::sync::Mutex::new(None));
    let app = App {
        monitor,
        screenshot: screenshot.clone(),
        requested: false,
        done: Arc::new(AtomicBool::new(false)),
        saved: Arc::clone(&saved),
        frames_ready: 0,
    };
    eframe::run_native(
        "sketchface monitor",
        native_options("sketchface monitor"),
        Box::new(|cc| {
            let mut app = app;
            app.monitor.gpu = !software_opengl(cc);
            app.monitor.panel_fills = false;
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| {
        Error::invalid(
            "monitor",
            format!("cannot open the window: {e}"),
            "run it on a desktop, or under Xvfb (xvfb-run sketchface monitor)",
        )
    })?;
    if let Some(path) = screenshot {
        match saved.lock().ok().and_then(|mut s| s.take()) {
            Some(Ok(())) => {}
            Some(Err(e)) => {
                return Err(Error::invalid(path.display().to_string(), format!("cannot save the screenshot: {e}"), "check the folder"));
            }
            None => {
                return Err(Error::invalid(
                    path.display().to_string(),
                    "the window closed before the screenshot",
                    "let it run until the jobs finish",
                ));
            }
        }
    }
    Ok(())
}
