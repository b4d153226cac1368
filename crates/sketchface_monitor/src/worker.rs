//! The face rendered off the UI thread. The UI asks for the face it wants
//! (a run's outcome, the mesh shown, the orbit, the size) and goes on
//! drawing the last face it got; the worker renders the newest request
//! (older ones waiting are dropped) and asks for a repaint when done. So a
//! frame never waits for a render, and while a stroke is dragged the
//! renders and the previews run beside the UI rather than in its frames.

use std::panic::AssertUnwindSafe;
use std::sync::mpsc::{Receiver, Sender};
use std::sync::{Arc, Mutex, OnceLock};
use std::thread::JoinHandle;
use std::time::Instant;

use sketchface_core::{Camera, Error, Result};
use sketchface_live::Outcome;

use crate::view::{self, Orbit, Shown};

/// What a face is rendered for: the job, its run, the mesh shown, the
/// orbit (bits of yaw, pitch, zoom), the size in pixels and whether the GPU
/// draws it. A face is current when its key is the one the UI wants.
pub(crate) type Key = (usize, u64, Shown, [u64; 3], [u32; 2], bool);

/// A face to render.
pub(crate) struct Request {
    pub key: Key,
    pub outcome: Arc<Outcome>,
    pub shown: Shown,
    pub orbit: Orbit,
    /// The image's size (software) or the size of the pixels the mesh is
    /// laid out in (GPU).
    pub width: u32,
    pub height: u32,
    pub gpu: bool,
}

/// A face rendered: an image, or a mesh for egui's painter.
pub(crate) enum Picture {
    Image(egui::ColorImage),
    Mesh(Arc<egui::Mesh>),
}

pub(crate) struct Rendered {
    pub key: Key,
    /// The run the face shows (its landmarks and strokes are drawn over it).
    pub outcome: Arc<Outcome>,
    pub picture: Picture,
    pub camera: Camera,
    pub render_ms: f64,
}

/// What became of a request: its face, or the key of one whose render
/// panicked (a bug; the UI says so and does not ask for it again).
pub(crate) enum Done {
    Face(Rendered),
    Failed(Key),
}

/// The render thread and the slot its newest face waits in.
pub(crate) struct RenderWorker {
    tx: Option<Sender<Request>>,
    done: Arc<Mutex<Option<Done>>>,
    thread: Option<JoinHandle<()>>,
}

impl RenderWorker {
    /// Starts the thread; `repaint` is the UI's context once known (a
    /// finished face asks it for a frame).
    ///
    /// # Errors
    /// When the thread cannot start.
    pub fn start(repaint: Arc<OnceLock<egui::Context>>) -> Result<Self> {
        let (tx, rx) = std::sync::mpsc::channel::<Request>();
        let done: Arc<Mutex<Option<Done>>> = Arc::new(Mutex::new(None));
        let slot = Arc::clone(&done);
        let thread = std::thread::Builder::new()
            .name("sketchface-render".into())
            .spawn(move || serve(&rx, &slot, &repaint))
            .map_err(|e| Error::invalid("monitor", format!("cannot start the render thread: {e}"), "check the system's limits"))?;
        Ok(Self { tx: Some(tx), done, thread: Some(thread) })
    }

    /// Asks for a face (a newer request replaces one not yet started).
    pub fn request(&self, request: Request) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(request);
        }
    }

    /// The newest face finished (or render failed) since the last call.
    pub fn take(&self) -> Option<Done> {
        self.done.lock().ok().and_then(|mut d| d.take())
    }
}

impl Drop for RenderWorker {
    fn drop(&mut self) {
        // Closing the channel ends the thread after its render.
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn serve(rx: &Receiver<Request>, done: &Mutex<Option<Done>>, repaint: &OnceLock<egui::Context>) {
    while let Ok(mut request) = rx.recv() {
        // Only the newest request matters.
        while let Ok(newer) = rx.try_recv() {
            request = newer;
        }
        // A render cannot fail on any mesh (non-finite points are skipped);
        // a panic would be a bug, reported rather than taking the thread.
        let key = request.key;
        let result = match std::panic::catch_unwind(AssertUnwindSafe(|| render(request))) {
            Ok(rendered) => Done::Face(rendered),
            Err(_) => Done::Failed(key),
        };
        if let Ok(mut d) = done.lock() {
            *d = Some(result);
        }
        if let Some(ctx) = repaint.get() {
            ctx.request_repaint();
        }
    }
}

/// Renders a request: in software into an image, or as a mesh for the GPU.
pub(crate) fn render(r: Request) -> Rendered {
    let t = Instant::now();
    let o = &r.outcome;
    let job = &o.job;
    let positions = r.shown.positions(o);
    let style = sketchface_render::Style::default();
    let colors = sketchface_render::rig_colors(&job.rig, &style);
    let triangles = job.rig.neutral.topology.triangles();
    let (picture, camera) = if r.gpu {
        let camera = r.orbit.camera(&job.camera, r.width, r.height);
        (Picture::Mesh(Arc::new(view::face_mesh(&camera, positions, triangles, colors.as_deref(), &style))), camera)
    } else {
        let frame = view::render(&job.camera, &r.orbit, positions, triangles, colors.as_deref(), r.width, r.height);
        (Picture::Image(frame.image), frame.camera)
    };
    Rendered { key: r.key, outcome: r.outcome, picture, camera, render_ms: t.elapsed().as_secs_f64() * 1e3 }
}

#[cfg(test)]
mod tests {
    use std::time::{Duration, Instant};

    use sketchface_core::progress::NoProgress;
    use sketchface_live::{Latency, Redo};
    use sketchface_pipeline::{Session, demo};

    use super::*;

    fn demo_outcome() -> Arc<Outcome> {
        let rig = Arc::new(sketchface::builtin_rig().unwrap());
        let job = demo::demo_job(Arc::clone(&rig), sketchface::builtin_camera());
        let result = Session::new(sketchface::App::default().registry().clone()).run(&job, &NoProgress).unwrap();
        let latency = Latency::default();
        Arc::new(Outcome { job, result, redo: Redo::Run, trigger: "test".into(), latency, out_dir: None })
    }

    fn request(outcome: &Arc<Outcome>, run: u64, width: u32) -> Request {
        let key = (0, run, Shown::Final, [0; 3], [width, width], false);
        let orbit = Orbit::default();
        Request { key, outcome: Arc::clone(outcome), shown: Shown::Final, orbit, width, height: width, gpu: false }
    }

    /// Waits for the worker's next answer.
    fn next(worker: &RenderWorker) -> Done {
        let end = Instant::now() + Duration::from_secs(120);
        loop {
            if let Some(d) = worker.take() {
                return d;
            }
            assert!(Instant::now() < end, "the render worker never answered");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    #[test]
    fn the_newest_request_is_rendered_and_a_render_that_panics_is_reported() {
        let outcome = demo_outcome();
        let worker = RenderWorker::start(Arc::new(OnceLock::new())).unwrap();
        // Three asked at once: whatever renders first, the last answer is
        // the newest request's, at its size, the pixels of a direct render.
        for run in 1..=3 {
            worker.request(request(&outcome, run, 40 + 20 * run as u32));
        }
        let last = loop {
            match next(&worker) {
                Done::Face(r) if r.key.1 == 3 => break r,
                Done::Face(r) => assert!(r.key.1 < 3),
                Done::Failed(k) => panic!("{k:?} failed"),
            }
        };
        let Picture::Image(image) = &last.picture else { panic!("a software render is an image") };
        assert_eq!(image.size, [100, 100]);
        let Picture::Image(direct) = render(request(&outcome, 3, 100)).picture else { unreachable!() };
        assert!(image.pixels == direct.pixels, "the worker's face differs from a render on this thread");
        // An outcome whose positions do not fit its triangles panics the
        // renderer: the worker answers with the key and goes on.
        let mut broken = (*outcome).clone();
        broken.result.positions.truncate(10);
        worker.request(request(&Arc::new(broken), 4, 50));
        assert!(matches!(next(&worker), Done::Failed(k) if k.1 == 4));
        worker.request(request(&outcome, 5, 50));
        assert!(matches!(next(&worker), Done::Face(r) if r.key.1 == 5));
    }
}
