//! End-to-end targets: whole jobs run (`Session::run`: stroke tidying,
//! lifting, the correspondence search, F1, F2, the metrics) on fuzzed
//! stroke files and on fuzzed job scripts, against a fixed small rig.

use std::cell::RefCell;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface_core::progress::NoProgress;
use sketchface_core::{LandmarkSet, Mesh, Rig, Shape, Stroke, Topology, Vec2, Vec3};
use sketchface_pipeline::{Job, Session};
use sketchface_script::LoadedJob;

use crate::Target;

/// Grid points across the small face.
const N: usize = 25;

fn at(i: usize, j: usize) -> u32 {
    (j * N + i) as u32
}

/// The boundary of grid rectangle `i0..=i1` x `j0..=j1`, as a loop.
fn rectangle(i0: usize, i1: usize, j0: usize, j1: usize) -> Vec<u32> {
    let mut v: Vec<u32> = (i0..=i1).map(|i| at(i, j0)).collect();
    v.extend((j0 + 1..=j1).map(|j| at(i1, j)));
    v.extend((i0..i1).rev().map(|i| at(i, j1)));
    v.extend((j0 + 1..j1).rev().map(|j| at(i0, j)));
    v
}

/// A small face the built-in camera frames: a 25 x 25 grid bulging toward
/// +z (12 cm across, in centimetres), with shapes that open and widen the
/// mouth, raise the brows and close the eyes, the built-in rig's region
/// names as landmark chains, and `skin` and `face` groups. A full job on it
/// runs in a few milliseconds.
pub fn small_face() -> Rig {
    let coord = |k: usize| -6.0 + 12.0 * k as f64 / (N - 1) as f64;
    let positions: Vec<Vec3> = (0..N * N)
        .map(|k| {
            let (x, y) = (coord(k % N), coord(k / N));
            Vec3::new(x, y, (144.0 - x * x - y * y).max(0.0).sqrt() - 6.0)
        })
        .collect();
    let mut indices = Vec::new();
    for j in 0..N - 1 {
        for i in 0..N - 1 {
            indices.extend([at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    let sizes = vec![4u32; (N - 1) * (N - 1)];
    let topology = Arc::new(Topology::from_polygons("small face", N * N, &sizes, indices, None).expect("the grid's faces"));
    let mesh = Mesh::new("small face", positions.clone(), topology).expect("the grid");
    // Each shape moves the vertices near a centre by a smooth bump.
    let bump = |name: &str, centre: (f64, f64), radius: f64, motion: Vec3| {
        let target: Vec<Vec3> = positions
            .iter()
            .map(|p| {
                let d2 = ((p.x - centre.0).powi(2) + (p.y - centre.1).powi(2)) / (radius * radius);
                p + motion * (-d2).exp()
            })
            .collect();
        Shape::from_target(name, &positions, &target, 1e-6)
    };
    let shapes = vec![
        bump("jawOpen", (0.0, -4.5), 2.5, Vec3::new(0.0, -1.0, -0.2)),
        bump("mouthSmile_L", (2.0, -3.0), 1.2, Vec3::new(0.5, 0.6, 0.0)),
        bump("mouthSmile_R", (-2.0, -3.0), 1.2, Vec3::new(-0.5, 0.6, 0.0)),
        bump("browUp_L", (2.5, 3.5), 1.5, Vec3::new(0.0, 0.8, 0.1)),
        bump("browUp_R", (-2.5, 3.5), 1.5, Vec3::new(0.0, 0.8, 0.1)),
        bump("eyeClose_L", (2.5, 1.5), 0.8, Vec3::new(0.0, -0.4, 0.0)),
        bump("eyeClose_R", (-2.5, 1.5), 0.8, Vec3::new(0.0, -0.4, 0.0)),
    ];
    let mut landmarks = std::collections::BTreeMap::new();
    let mouth = rectangle(8, 16, 5, 7);
    landmarks.insert("mouth".to_owned(), LandmarkSet { vertices: mouth, closed: true, corners: vec![at(8, 6), at(16, 6)] });
    landmarks.insert("eye_l".to_owned(), LandmarkSet { vertices: rectangle(15, 19, 14, 16), closed: true, corners: Vec::new() });
    landmarks.insert("eye_r".to_owned(), LandmarkSet { vertices: rectangle(5, 9, 14, 16), closed: true, corners: Vec::new() });
    landmarks
        .insert("brow_l".to_owned(), LandmarkSet { vertices: (14..=20).map(|i| at(i, 19)).collect(), closed: false, corners: Vec::new() });
    landmarks
        .insert("brow_r".to_owned(), LandmarkSet { vertices: (4..=10).map(|i| at(i, 19)).collect(), closed: false, corners: Vec::new() });
    let all: Vec<u32> = (0..(N * N) as u32).collect();
    let groups = [("skin".to_owned(), all.clone()), ("face".to_owned(), all)].into_iter().collect();
    Rig::new("small face", mesh, shapes, landmarks, groups)
        .expect("the small face")
        .with_unit(sketchface_core::LengthUnit::Centimetre, sketchface_core::UnitSource::Declared)
}

/// Strokes drawn from the small face posed by `weights` (each region's
/// chain, projected, a little off its vertices).
pub fn small_face_strokes(rig: &Rig, weights: &[f64]) -> Vec<Stroke> {
    let camera = sketchface::builtin_camera();
    let posed = rig.evaluate(weights);
    rig.landmarks
        .iter()
        .map(|(name, set)| Stroke {
            region: name.clone(),
            points: set
                .vertices
                .iter()
                .enumerate()
                .map(|(k, &v)| camera.project(&posed[v as usize]).0 + Vec2::new(0.3 * (k % 3) as f64, 0.2))
                .collect(),
            closed: set.closed,
        })
        .collect()
}

/// The job script every stroke target runs: the small face (whatever rig
/// it names), the five regions, a coarse stroke sampling for speed.
const JOB: &str = r#"#{
    rig: builtin_rig(), camera: camera_preset("builtin"),
    lifting_surface: group("skin"), roi: group("face"),
    strokes: "STROKES",
    regions: [
        #{ name: "mouth", landmarks: landmarks("mouth") },
        #{ name: "eye_l", landmarks: landmarks("eye_l") },
        #{ name: "eye_r", landmarks: landmarks("eye_r") },
        #{ name: "brow_l", landmarks: landmarks("brow_l"), partial: true },
        #{ name: "brow_r", landmarks: landmarks("brow_r") },
    ],
    strategy: "correspond.fast", samples: 48, alpha: 0.1, beta: 0.01,
}"#;

/// What a stroke target keeps between executions: the job as loaded, and a
/// warm session (as `watch` keeps one).
struct Live {
    loaded: LoadedJob,
    job: Job,
    session: Session,
}

fn rig_loader(rig: Arc<Rig>) -> impl FnMut(&str, Option<&str>) -> sketchface_core::Result<Arc<Rig>> {
    move |_, _| Ok(Arc::clone(&rig))
}

/// Whole jobs on fuzzed stroke files (`file` is `strokes.svg` or
/// `strokes.json`): the job is loaded once from good strokes, then each
/// input is written as the stroke file, read again (as `watch` does on a
/// save), run, and its outputs written (result.obj, result.glb,
/// report.json and report.png: drawing a stroke point far off the picture
/// once took hours).
fn strokes_target(name: &'static str, file: &'static str, seeds: Vec<Vec<u8>>, dictionary: Vec<&'static [u8]>) -> Target {
    let rig = Arc::new(small_face());
    let registry = sketchface::App::default().registry().clone();
    let state: RefCell<Option<Live>> = RefCell::new(None);
    let first = seeds.first().cloned().unwrap_or_default();
    Target {
        name,
        seeds,
        dictionary,
        run: Box::new(move |bytes, scratch| {
            let mut state = state.borrow_mut();
            if state.is_none() {
                let script = scratch.file("job.rhai", JOB.replace("STROKES", file).as_bytes());
                scratch.file(file, &first);
                let Ok(mut loaded) = sketchface_script::load_job(&script, Arc::new(AtomicBool::new(false))) else { return false };
                let Ok(job) = sketchface_script::build_job(&mut loaded, &registry, &mut rig_loader(Arc::clone(&rig))) else { return false };
                *state = Some(Live { loaded, job, session: Session::new(sketchface::App::default().registry().clone()) });
            }
            let Some(live) = state.as_mut() else { return false };
            scratch.file(file, bytes);
            let Ok(strokes) = sketchface_script::read_region_strokes(&mut live.loaded, &registry) else { return false };
            let mut job = live.job.clone();
            for (region, (stroke, notes)) in job.regions.iter_mut().zip(strokes) {
                region.stroke = stroke;
                region.notes = notes;
            }
            let Ok(result) = live.session.run(&job, &NoProgress) else { return false };
            sketchface_outputs::write_outputs(&registry, &job, &result, &scratch.path().join("out")).is_ok()
        }),
    }
}

fn svg_seeds(rig: &Rig) -> Vec<Vec<u8>> {
    let camera = sketchface::builtin_camera();
    let zero = vec![0.0; rig.shapes.len()];
    let mut open = zero.clone();
    open[0] = 0.8;
    open[3] = 1.5;
    let mut seeds = vec![
        sketchface_pipeline::demo::strokes_svg(&camera, &small_face_strokes(rig, &zero)).into_bytes(),
        sketchface_pipeline::demo::strokes_svg(&camera, &small_face_strokes(rig, &open)).into_bytes(),
    ];
    // The built-in job's strokes with one point 6.4e12 px off the picture
    // (found by mutation: it hung report.png's drawing), where shared/ has it.
    let far = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/fuzz/far-point-hangs-report.svg");
    seeds.extend(std::fs::read(far));
    seeds
}

fn json_seed(strokes: &[Stroke]) -> Vec<u8> {
    let list: Vec<String> = strokes
        .iter()
        .map(|s| {
            let pts: Vec<String> = s.points.iter().map(|p| format!("[{:.2}, {:.2}]", p.x, p.y)).collect();
            format!("{{\"region\": \"{}\", \"closed\": {}, \"points\": [{}]}}", s.region, s.closed, pts.join(", "))
        })
        .collect();
    format!("{{\"strokes\": [{}]}}", list.join(",\n")).into_bytes()
}

/// Whole jobs on fuzzed SVG stroke files.
pub fn job_svg() -> Target {
    let rig = small_face();
    strokes_target(
        "job-svg",
        "strokes.svg",
        svg_seeds(&rig),
        vec![
            b"<polyline id=\"mouth\" points=\"",
            b"<path d=\"M",
            b" L ",
            b" C ",
            b" Z",
            b"id=\"eye_l\"",
            b"data-region=\"brow_r\"",
            b"transform=\"scale(",
            b"<g>",
            b"</g>",
            b",",
            b" ",
        ],
    )
}

/// Whole jobs on fuzzed JSON stroke files.
pub fn job_json() -> Target {
    let rig = small_face();
    let mut open = vec![0.0; rig.shapes.len()];
    open[1] = 1.0;
    open[2] = 1.0;
    let seeds = vec![json_seed(&small_face_strokes(&rig, &vec![0.0; rig.shapes.len()])), json_seed(&small_face_strokes(&rig, &open))];
    strokes_target(
        "job-json",
        "strokes.json",
        seeds,
        vec![
            b"\"region\": \"mouth\"",
            b"\"closed\": true",
            b"[0, 0]",
            b"[1e9, -1e9]",
            b"], [",
            b"{\"region\": \"brow_l\", \"points\": [[1, 2], [3, 4]]}, ",
        ],
    )
}

/// Fuzzed job scripts, evaluated, built and run on the small face (with
/// good strokes beside them): the sandbox, the job map's checks, and every
/// parameter a script can set reaching the run.
pub fn job_script_run() -> Target {
    let rig = Arc::new(small_face());
    let registry = sketchface::App::default().registry().clone();
    let strokes = svg_seeds(&rig).remove(1);
    let session = RefCell::new(Session::new(sketchface::App::default().registry().clone()));
    let seed = JOB.replace("STROKES", "strokes.svg");
    let variants = [
        seed.replace(
            "strategy: \"correspond.fast\", samples: 48",
            "strategy: \"correspond.refine\", samples: 32, deformer: \"deform.lse\", spread: 2, falloff: 0.4",
        ),
        seed.replace("samples: 48", "samples: 40, prior: \"plain\", depth: \"neutral\", settle: true"),
    ];
    Target {
        name: "job-script-run",
        seeds: std::iter::once(seed.clone()).chain(variants).map(String::into_bytes).collect(),
        dictionary: vec![
            b"samples: ",
            b"alpha: ",
            b"beta: ",
            b"falloff: ",
            b"spread: ",
            b"sparsity: ",
            b"strategy: \"correspond.dp\", ",
            b"deformer: \"deform.arap\", ",
            b"partial: true, ",
            b"chain([",
            b"range(0, ",
            b"landmarks(\"",
            b"-1",
            b"1e300",
            b"0.0",
            b"true",
            b"#{",
            b"}",
        ],
        run: Box::new(move |bytes, scratch| {
            let path = scratch.file("job.rhai", bytes);
            scratch.file("strokes.svg", &strokes);
            let Ok(mut loaded) = sketchface_script::load_job(&path, Arc::new(AtomicBool::new(false))) else { return false };
            let Ok(job) = sketchface_script::build_job(&mut loaded, &registry, &mut rig_loader(Arc::clone(&rig))) else { return false };
            session.borrow_mut().run(&job, &NoProgress).is_ok()
        }),
    }
}
