//! `sketchface`: sketch-based facial expressions on blendshape rigs.
//!
//! Every command that takes a RIG accepts a folder of OBJ files, an `.obj`,
//! `.gltf` or `.glb` file, or the word `builtin` (the rig that ships inside
//! the program).
//!
//! The whole command line runs on an [`App`] handed in, so a studio's own
//! binary with its plugins in every command is:
//!
//! ```no_run
//! fn main() -> std::process::ExitCode {
//!     let app = sketchface::App::default(); // .add_plugin(studio::plugin)
//!     sketchface_cli::main_with(app)
//! }
//! ```

mod deform;
mod jobs;
mod progress;
mod weights;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use serde::Serialize;
use sketchface::App;
use sketchface::core::{Camera, LengthUnit, Rig, RigReadOptions, UnitSource};

/// The version and the commit it was built from.
const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (commit ", env!("SKETCHFACE_COMMIT"), ")");

#[derive(Parser)]
#[command(name = "sketchface", version = VERSION, about = "Sketch-based facial expressions for blendshape rigs", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Describe a rig: vertices, faces, shapes (moved vertices, largest
    /// displacement), landmark sets and vertex groups.
    Info {
        /// Rig: OBJ folder, .obj, .gltf, .glb, or `builtin`.
        rig: String,
        /// File name of the neutral in an OBJ folder (default neutral.obj).
        #[arg(long)]
        neutral: Option<String>,
        /// The rig's unit (mm, cm or m). OBJ has none: the default is
        /// rig.json's `unit`, else a guess from the face's size (shown by
        /// `info`). glTF is metres; a unit given here converts it.
        #[arg(long, value_parser = parse_unit)]
        unit: Option<LengthUnit>,
        /// Print JSON for scripts instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Convert a rig: to .glb (named morph targets), or to a folder of OBJ
    /// files when OUT has no extension.
    Convert {
        /// Rig: OBJ folder, .obj, .gltf, .glb, or `builtin`.
        rig: String,
        /// Output: a .glb file (always metres), or a folder (no extension)
        /// of OBJ files (in the rig's unit, recorded in rig.json).
        out: PathBuf,
        /// Rescale the rig into this unit first (e.g. `m` to hand an OBJ
        /// folder in cm to a tool that expects metres).
        #[arg(long, value_parser = parse_unit)]
        to_unit: Option<LengthUnit>,
        /// File name of the neutral in an OBJ folder (default neutral.obj).
        #[arg(long)]
        neutral: Option<String>,
        /// The rig's unit (mm, cm or m). OBJ has none: the default is
        /// rig.json's `unit`, else a guess from the face's size (shown by
        /// `info`). glTF is metres; a unit given here converts it.
        #[arg(long, value_parser = parse_unit)]
        unit: Option<LengthUnit>,
    },
    /// Render a rig (neutral or a pose) to PNG: the picture an artist draws
    /// strokes over. Pixels follow the camera convention (origin top-left).
    Render {
        /// Rig: OBJ folder, .obj, .gltf, .glb, or `builtin` (or --job).
        #[arg(required_unless_present = "job")]
        rig: Option<String>,
        /// Render a job's rig from the job's camera (its chains with
        /// --landmarks): the picture to draw the job's strokes over.
        #[arg(long, conflicts_with = "rig")]
        job: Option<PathBuf>,
        /// Output PNG.
        #[arg(long, default_value = "render.png")]
        out: PathBuf,
        /// Pose as {"weights": {"<shape>": value, ...}} (default neutral).
        #[arg(long)]
        weights: Option<PathBuf>,
        /// Camera: `auto` (built-in camera for `builtin`, else a front view
        /// framing the mesh), `ict` (ICT-FaceKit framing) or `front`.
        #[arg(long, value_enum, default_value_t = CameraChoice::Auto)]
        camera: CameraChoice,
        /// Draw the rig's landmark chains.
        #[arg(long)]
        landmarks: bool,
        /// File name of the neutral in an OBJ folder (default neutral.obj).
        #[arg(long)]
        neutral: Option<String>,
        /// The rig's unit (mm, cm or m). OBJ has none: the default is
        /// rig.json's `unit`, else a guess from the face's size (shown by
        /// `info`). glTF is metres; a unit given here converts it.
        #[arg(long, value_parser = parse_unit)]
        unit: Option<LengthUnit>,
    },
    /// Run one deformer alone: move the constrained vertices to targets and
    /// write DIR/result.obj (and, for F1, DIR/weights.json).
    ///
    /// Deformers (registry ids; the `deform.` prefix may be left out):
    /// `deform.dmb` F1, Direct-Manipulation Blendshapes (params alpha=0.1,
    /// bounded=true, lower=0, upper=1, bounds="jawOpen=0..0.6,...");
    /// `deform.lse` F2, Laplacian Surface Editing with implicit transforms
    /// (laplacian=cotangent|uniform, regularization=1e-4, refine=0);
    /// `deform.arap` As-Rigid-As-Possible (iterations=10, laplacian).
    Deform {
        /// Rig: OBJ folder, .obj, .gltf, .glb, or `builtin`.
        rig: String,
        /// Targets as {"targets": {"<vertex index>": [x, y, z], ...}}.
        #[arg(long)]
        targets: PathBuf,
        /// Deformer id: deform.dmb, deform.lse or deform.arap.
        #[arg(long)]
        deformer: String,
        /// Region of interest: `A..B` (end exclusive), a vertex group of the
        /// rig (e.g. `face`), or a JSON file with a list of vertex indices.
        /// Default: the whole mesh.
        #[arg(long)]
        roi: Option<String>,
        /// Starting pose as {"weights": {"<shape>": value, ...}} (default neutral).
        #[arg(long)]
        weights: Option<PathBuf>,
        /// Deformer parameter as key=value (repeatable), e.g. --param alpha=0.05.
        #[arg(long = "param")]
        params: Vec<String>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// File name of the neutral in an OBJ folder (default neutral.obj).
        #[arg(long)]
        neutral: Option<String>,
        /// The rig's unit (mm, cm or m). OBJ has none: the default is
        /// rig.json's `unit`, else a guess from the face's size (shown by
        /// `info`). glTF is metres; a unit given here converts it.
        #[arg(long, value_parser = parse_unit)]
        unit: Option<LengthUnit>,
    },
    /// Run the demo: a multi-region sketch job (mouth, eyes, brows) on the
    /// built-in rig, written to ./sketchface-demo/ (result.obj, result.glb,
    /// weights.json, report.json, report.png, and the strokes as strokes.svg).
    Demo {
        /// Output folder.
        #[arg(long, default_value = "sketchface-demo")]
        out: PathBuf,
    },
    /// Run a Rhai job script: lift its strokes, find the correspondence,
    /// solve F1 and F2, and write result.obj, result.glb, weights.json,
    /// report.json and report.png.
    Run {
        /// The job script (see scripts/README.md).
        job: PathBuf,
        /// Output folder (default: JOB's folder / JOB's name + "-out").
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The paper's comparison for jobs: per region, the sum of squared pixel
    /// distances from landmarks to their stroke points with F1 alone and with
    /// F1 + F2.
    Eval {
        /// Job scripts.
        #[arg(required = true)]
        jobs: Vec<PathBuf>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Watch job scripts: run each, then again whenever its script, an
    /// import or a stroke file changes (a stroke change reuses the loaded
    /// rig and the prepared solvers). A broken edit is reported with its
    /// position and the last good outputs stay. Ctrl-C stops.
    Watch {
        /// Job scripts.
        #[arg(required = true)]
        jobs: Vec<PathBuf>,
        /// Output folder (with several jobs: one sub-folder per job).
        /// Default: each JOB's folder / JOB's name + "-out".
        #[arg(long)]
        out: Option<PathBuf>,
        /// Stop after this many runs in all (for scripts and tests).
        #[arg(long, hide = true)]
        runs: Option<u64>,
    },
    /// The monitor: a window with the jobs' states, timings and errors, the
    /// face (drag to orbit, scroll to zoom; neutral / F1 / final), drawing a
    /// region's stroke with the mouse, live alpha, beta and strategy, and
    /// the current metrics. Jobs hot-reload as with `watch`. (The GUI is
    /// the `monitor` feature: `cargo run --release --features monitor --
    /// monitor`.)
    Monitor {
        /// Job scripts (default: the built-in demo job in examples/).
        jobs: Vec<PathBuf>,
        /// Output folder, as for `watch`.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Save a screenshot of the window to this PNG once every job has
        /// run, then quit.
        #[arg(long)]
        screenshot: Option<PathBuf>,
    },
    /// Write the Rhai definition stubs of the job-script API (for editors).
    ScriptDefs {
        /// Output file (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// List the registered plugins, their ids and the parameters each
    /// takes (a job sets them as `deformer: #{ id: "deform.lse", falloff: 0.4 }`).
    Plugins {
        /// As JSON: every plugin with its parameters' declarations.
        #[arg(long, conflicts_with = "markdown")]
        json: bool,
        /// The parameters as scripts/README.md's Markdown table.
        #[arg(long)]
        markdown: bool,
    },
    /// Rigs: `rig init` writes a rig script for a rig sketchface has never seen.
    Rig {
        #[command(subcommand)]
        command: RigCommand,
    },
}

#[derive(Subcommand)]
enum RigCommand {
    /// Write a rig script (the functions of scripts/rigs/ict.rhai: rig,
    /// camera, skin, roi, mouth, eye_l, eye_r, brow_l, brow_r) for a rig:
    /// the skin and chains are found from its holes (open eyes and mouth),
    /// what its shapes move (blink, jaw, smile, brow shapes), and geometry.
    /// Run it from the job's folder: the rig path is written as given.
    Init {
        /// Rig: OBJ folder, .obj, .gltf or .glb.
        rig: String,
        /// File name of the neutral in an OBJ folder (default neutral.obj).
        #[arg(long)]
        neutral: Option<String>,
        /// The rig's unit (mm, cm or m), as for `info`.
        #[arg(long, value_parser = parse_unit)]
        unit: Option<LengthUnit>,
        /// Where to write the script (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Render the found chains over the face to this PNG.
        #[arg(long)]
        preview: Option<PathBuf>,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum CameraChoice {
    Auto,
    Ict,
    Front,
}

fn parse_unit(text: &str) -> std::result::Result<LengthUnit, String> {
    LengthUnit::parse(text).map_err(|e| e.to_string())
}

fn load(app: &App, rig: &str, neutral: Option<String>, unit: Option<LengthUnit>) -> Result<Rig> {
    let options = RigReadOptions { neutral, unit, ..Default::default() };
    let bar = progress::Bar::new();
    let rig_value = app.load_rig(rig, &options, &bar).with_context(|| format!("loading rig `{rig}`"));
    bar.finish();
    rig_value
}

#[derive(Serialize)]
struct LandmarkInfo {
    vertices: usize,
    closed: bool,
    corners: Vec<u32>,
}

#[derive(Serialize)]
struct Info {
    name: String,
    vertices: usize,
    faces: usize,
    triangles: usize,
    /// The unit coordinates are in, and where that came from.
    unit: LengthUnit,
    unit_source: UnitSource,
    /// Bounding-box diagonal of what the shapes move, in `unit`.
    face_size: f64,
    /// The rig's length scale (1 on ICT in cm): alpha and beta are relative to it.
    length_scale: f64,
    /// Vertices that are coincident copies of another (split at UV seams or
    /// hard edges by an exporter), welded for the method.
    split_copies: usize,
    shapes: Vec<sketchface::core::ShapeStats>,
    landmarks: std::collections::BTreeMap<String, LandmarkInfo>,
    groups: std::collections::BTreeMap<String, usize>,
    memory_bytes: usize,
    /// The meshes the file holds (glTF), and which one is taken as the face.
    meshes: Vec<MeshInfo>,
    /// Which way the face looks (as the file says, or found).
    facing: sketchface::core::facing::Facing,
    /// Shapes that toggle a part (shrink it to a point, move it away):
    /// not expressions, left out of F1 unless a job names them.
    toggles: std::collections::BTreeMap<String, String>,
    /// Shapes that move no vertex of the face's part (accessories, toggles):
    /// they set neither the face size nor the length scale.
    not_face_shapes: Vec<String>,
    /// What the reader noticed (extensions not needed, names it gave).
    notes: Vec<String>,
    /// Shapes that are exact blends of others (F1's animator prior prefers
    /// the others), with their mix.
    blends: std::collections::BTreeMap<String, String>,
}

#[derive(Serialize)]
struct MeshInfo {
    #[serde(flatten)]
    part: sketchface::core::RigPart,
    /// Whether the face's part is (mostly) in this mesh.
    face: bool,
}

fn info(rig: &Rig) -> Info {
    Info {
        name: rig.name.clone(),
        vertices: rig.vertex_count(),
        faces: rig.neutral.topology.face_count(),
        triangles: rig.neutral.topology.triangles().len(),
        unit: rig.unit,
        unit_source: rig.unit_source,
        face_size: rig.face_size(),
        length_scale: rig.length_scale(),
        split_copies: rig.weld().map_or(0, |w| w.copies),
        shapes: rig.shape_stats(),
        landmarks: rig
            .landmarks
            .iter()
            .map(|(k, l)| (k.clone(), LandmarkInfo { vertices: l.vertices.len(), closed: l.closed, corners: l.corners.clone() }))
            .collect(),
        groups: rig.groups.iter().map(|(k, g)| (k.clone(), g.len())).collect(),
        memory_bytes: rig.heap_bytes(),
        meshes: mesh_info(rig),
        facing: rig.facing(),
        toggles: rig.toggles().iter().map(|t| (rig.shapes[t.shape].name.clone(), t.why.clone())).collect(),
        not_face_shapes: {
            let keep = sketchface::core::units::face_shapes(&rig.neutral, &rig.shapes);
            rig.shapes.iter().zip(keep).filter(|(_, k)| !k).map(|(s, _)| s.name.clone()).collect()
        },
        notes: rig.notes.clone(),
        blends: rig
            .exact_blends()
            .iter()
            .map(|b| {
                let mix: Vec<String> = b.of.iter().take(4).map(|&(k, w)| format!("{w:.2} {}", rig.shapes[k].name)).collect();
                (rig.shapes[b.shape].name.clone(), mix.join(" + "))
            })
            .collect(),
    }
}

/// The rig's meshes, the one holding most of what the face's shapes move
/// marked as the face.
fn mesh_info(rig: &Rig) -> Vec<MeshInfo> {
    let keep = sketchface::core::units::face_shapes(&rig.neutral, &rig.shapes);
    let face: Vec<sketchface::core::Shape> = rig.shapes.iter().zip(&keep).filter(|(_, k)| **k).map(|(s, _)| s.clone()).collect();
    let moved = sketchface::core::units::animated_vertices(rig.vertex_count(), &face);
    let count = |p: &sketchface::core::RigPart| (p.first..p.first + p.count).filter(|&v| moved.get(v as usize) == Some(&true)).count();
    let best = rig.parts.iter().enumerate().max_by_key(|(_, p)| count(p)).map(|(k, _)| k);
    rig.parts.iter().enumerate().map(|(k, p)| MeshInfo { part: p.clone(), face: Some(k) == best && count(p) > 0 }).collect()
}

/// Prints `info`'s text; a closed pipe (`| head`) ends it quietly.
fn print_info(i: &Info) -> std::io::Result<()> {
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    writeln!(o, "rig        {}", i.name)?;
    writeln!(o, "vertices   {}", i.vertices)?;
    writeln!(o, "faces      {} ({} triangles)", i.faces, i.triangles)?;
    let source = match i.unit_source {
        UnitSource::Declared => "stated",
        UnitSource::Format => "glTF is metres",
        UnitSource::Guessed => "guessed from the face's size; state it in rig.json (\"unit\": \"cm\") or with --unit",
    };
    writeln!(o, "unit       {} ({source})", i.unit)?;
    writeln!(o, "face size  {:.4} {} ({:.1} cm across what the shapes move)", i.face_size, i.unit, i.face_size * i.unit.metres() * 100.0)?;
    writeln!(o, "scale      {:.6} (alpha and beta are relative to it; 1 on ICT-FaceKit in cm)", i.length_scale)?;
    if i.split_copies > 0 {
        writeln!(o, "copies     {} vertices are split copies of others (seams, hard edges): welded for the method", i.split_copies)?;
    }
    writeln!(o, "memory     {:.1} MB", i.memory_bytes as f64 / 1e6)?;
    writeln!(o, "shapes     {}", i.shapes.len())?;
    let w = i.shapes.iter().map(|s| s.name.len()).max().unwrap_or(4).max(5);
    writeln!(o, "  {:w$}  {:>8}  {:>10}", "shape", "moved", format!("max ({})", i.unit))?;
    for s in &i.shapes {
        writeln!(o, "  {:w$}  {:>8}  {:>10.4}", s.name, s.moved_vertices, s.max_displacement)?;
    }
    writeln!(o, "landmark sets {}", i.landmarks.len())?;
    for (k, l) in &i.landmarks {
        let corners = if l.corners.is_empty() { String::new() } else { format!(", corners {:?}", l.corners) };
        writeln!(o, "  {k}: {} vertices, {}{corners}", l.vertices, if l.closed { "closed" } else { "open" })?;
    }
    writeln!(o, "vertex groups {}", i.groups.len())?;
    for (k, n) in &i.groups {
        writeln!(o, "  {k}: {n} vertices")?;
    }
    if !i.meshes.is_empty() {
        writeln!(o, "meshes     {}", i.meshes.len())?;
        for m in &i.meshes {
            let p = &m.part;
            writeln!(
                o,
                "  {}: vertices {}..{}, {}, {} shapes{}",
                p.name,
                p.first,
                p.first + p.count,
                if p.skinned { "skinned (read in its skin's rest pose)" } else { "placed by its node" },
                p.shapes,
                if m.face { "  <- the face" } else { "" }
            )?;
        }
    }
    let f = &i.facing;
    let dir = sketchface::core::facing::Facing::describe;
    writeln!(o, "facing     toward {}, up {}, its left {} ({})", dir(&f.forward), dir(&f.up), dir(&f.left()), f.how)?;
    for (name, why) in &i.toggles {
        writeln!(o, "toggle     {name}: {why}")?;
    }
    if !i.not_face_shapes.is_empty() {
        writeln!(o, "not face   {} (move no vertex of the face's part: no say in the face size or scale)", i.not_face_shapes.join(", "))?;
    }
    for (name, mix) in &i.blends {
        writeln!(o, "blend      {name} = {mix} (exact: F1's animator prior prefers the basic shapes)")?;
    }
    for n in &i.notes {
        writeln!(o, "note       {n}")?;
    }
    Ok(())
}

fn run(cli: Cli, app: &App) -> Result<()> {
    match cli.command {
        Command::Info { rig, neutral, unit, json } => {
            let rig = load(app, &rig, neutral, unit)?;
            let i = info(&rig);
            if json {
                println!("{}", serde_json::to_string_pretty(&i)?);
            } else {
                if let Err(e) = print_info(&i)
                    && e.kind() != std::io::ErrorKind::BrokenPipe
                {
                    return Err(e.into());
                }
            }
        }
        Command::Convert { rig, out, to_unit, neutral, unit } => {
            let mut r = load(app, &rig, neutral, unit)?;
            if let Some(to) = to_unit {
                r = r.transformed(r.unit.metres() / to.metres(), sketchface::core::Vec3::zeros())?.with_unit(to, UnitSource::Declared);
            }
            let bar = progress::Bar::new();
            let saved = app.save_rig(&r, &out, &bar);
            bar.finish();
            saved.with_context(|| format!("writing `{}`", out.display()))?;
            let unit = if sketchface::core::io::extension(&out).is_some_and(|e| e == "glb") {
                "metres (glTF)".to_owned()
            } else {
                r.unit.to_string()
            };
            eprintln!("wrote {} ({} vertices, {} shapes, in {unit})", out.display(), r.vertex_count(), r.shapes.len());
        }
        Command::Render { rig, job, out, weights, camera, landmarks, neutral, unit } => {
            let from_job = match &job {
                Some(path) => {
                    let loaded = sketchface_script::load_job(path, std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)))
                        .with_context(|| format!("loading `{}`", path.display()))?;
                    let rig_path = sketchface_script::job_rig_path(&loaded)?;
                    Some((loaded, rig_path))
                }
                None => None,
            };
            let rig = match &from_job {
                Some((loaded, rig_path)) => {
                    let n = neutral.clone().or_else(|| loaded.spec.rig.neutral.clone());
                    (rig_path.clone(), n)
                }
                None => (rig.unwrap_or_default(), neutral),
            };
            let made = sketchface::built_in_camera(&rig.0);
            let r = load(app, &rig.0, rig.1, unit)?;
            let w = match &weights {
                Some(path) => weights::read(path, &r)?,
                None => vec![0.0; r.shapes.len()],
            };
            let positions = r.evaluate(&w);
            let job_view = match &from_job {
                Some((loaded, _)) => Some((sketchface_script::job_camera(loaded, &r)?, sketchface_script::region_chains(loaded, &r)?)),
                None => None,
            };
            let cam = match (&job_view, camera) {
                (Some((c, _)), _) => c.clone(),
                (None, CameraChoice::Ict) => Camera::ict_framing(),
                (None, CameraChoice::Auto) if made.is_some() => made.clone().unwrap_or_else(sketchface::builtin_camera),
                _ => Camera::facing_framing(&r.neutral.positions, &r.facing(), 1024, 1024),
            };
            let style = sketchface_render::Style::default();
            let colors = sketchface_render::rig_colors(&r, &style);
            let mut img = sketchface_render::render(&cam, &positions, r.neutral.topology.triangles(), colors.as_deref(), &style);
            if landmarks {
                let sets: Vec<&sketchface::core::LandmarkSet> = match &job_view {
                    Some((_, chains)) => chains.iter().map(|(_, s)| s).collect(),
                    None => r.landmarks.values().collect(),
                };
                for set in sets {
                    let pts: Vec<_> = set.vertices.iter().map(|&v| cam.project(&positions[v as usize]).0).collect();
                    sketchface_render::draw_polyline(&mut img, &pts, set.closed, 2.0, [40, 200, 255]);
                }
            }
            sketchface_render::save_png(&img, &out).with_context(|| format!("writing `{}`", out.display()))?;
            eprintln!("wrote {} ({} x {} px)", out.display(), cam.width, cam.height);
        }
        Command::Deform { rig, targets, deformer, roi, weights, params, out, neutral, unit } => {
            let r = load(app, &rig, neutral, unit)?;
            deform::run(app, r, &targets, &deformer, roi.as_deref(), weights.as_deref(), &params, &out)?;
        }
        Command::Demo { out } => {
            let rig = std::sync::Arc::new(sketchface::builtin_rig()?);
            let camera = sketchface::builtin_camera();
            let job = sketchface_pipeline::demo::demo_job(rig, camera.clone());
            let mut session = sketchface_pipeline::Session::new(app.registry().clone());
            let bar = progress::Bar::new();
            let result = session.run(&job, &bar);
            bar.finish();
            let result = result.context("running the demo job")?;
            sketchface_outputs::write_outputs(app.registry(), &job, &result, &out).with_context(|| format!("writing {}", out.display()))?;
            let strokes: Vec<_> = job.regions.iter().map(|r| r.stroke.clone()).collect();
            sketchface_core::atomic::write_bytes_atomic(
                &out.join("strokes.svg"),
                sketchface_pipeline::demo::strokes_svg(&camera, &strokes).as_bytes(),
            )?;
            println!("{:<8} {:>14} {:>14} {:>12}", "region", "F1 only (px²)", "F1+F2 (px²)", "mean px");
            for r in &result.regions {
                println!(
                    "{:<8} {:>14.1} {:>14.4} {:>12.3}",
                    r.name, r.f1.landmark_sq_px, r.result.landmark_sq_px, r.result.chain_to_stroke_mean_px
                );
            }
            if let Some(w) = result.fold_warning(&job) {
                eprintln!("{w}");
            }
            println!(
                "wrote {} (report.png: neutral | F1 only | final); {:.0} ms: lift {:.1}, correspond {:.1}, F1 {:.1}, F2 prepare {:.1} + solve {:.1}",
                out.display(),
                result.timings.total_ms,
                result.timings.lift_ms,
                result.timings.correspond_ms,
                result.timings.f1_ms,
                result.timings.f2_prepare_ms,
                result.timings.f2_solve_ms
            );
        }
        Command::Run { job, out } => jobs::run(app, &job, out)?,
        Command::Eval { jobs: list, json } => jobs::eval(app, &list, json)?,
        Command::Watch { jobs: list, out, runs } => jobs::watch(app, &list, out, runs)?,
        #[cfg(feature = "monitor")]
        Command::Monitor { jobs: list, out, screenshot } => {
            let list = if list.is_empty() { vec![sketchface_monitor::default_job()] } else { list };
            sketchface_monitor::run_native(app, jobs::out_dirs(&list, out), screenshot)?;
        }
        #[cfg(not(feature = "monitor"))]
        Command::Monitor { .. } => return Err(no_monitor().into()),
        Command::ScriptDefs { out } => {
            let d = sketchface_script::definitions_with(app.registry());
            match out {
                Some(p) => sketchface_core::atomic::write_bytes_atomic(&p, d.as_bytes())?,
                None => print!("{d}"),
            }
        }
        Command::Rig { command: RigCommand::Init { rig, neutral, unit, out, preview } } => {
            let r = load(app, &rig, neutral.clone(), unit)?;
            let t = std::time::Instant::now();
            let init = sketchface_rig_init::init_rig(&r).with_context(|| format!("finding the chains of `{rig}`"))?;
            let found_ms = t.elapsed().as_secs_f64() * 1e3;
            let text = sketchface_rig_init::script(&init, &r, &rig, neutral.as_deref());
            match &out {
                Some(path) => sketchface::core::atomic::write_bytes_atomic(path, text.as_bytes())
                    .with_context(|| format!("writing `{}`", path.display()))?,
                None => print!("{text}"),
            }
            if let Some(png) = &preview {
                let img = sketchface_rig_init::preview(&init, &r);
                sketchface_render::save_png(&img, png).with_context(|| format!("writing `{}`", png.display()))?;
            }
            eprintln!("skin: {} of {} vertices; found in {found_ms:.0} ms:", init.skin.len(), r.vertex_count());
            for (c, w) in init.chains.iter().zip(&init.walked) {
                eprintln!("  {:7} {:3} vertices  {}", c.region, w.len(), c.how);
            }
            for n in &init.notes {
                eprintln!("  note: {n}");
            }
            if let Some(path) = &out {
                eprintln!("wrote {}", path.display());
            }
        }
        Command::Plugins { json, markdown } => {
            let listed = app.registry().listing();
            if json {
                let all: Vec<_> = listed.iter().map(sketchface::core::Listed::to_json).collect();
                println!("{}", serde_json::to_string_pretty(&all)?);
            } else if markdown {
                print!("{}", sketchface::core::registry::parameters_markdown(&listed));
            } else {
                for l in &listed {
                    println!("{:<16} {:<24} {}", l.kind, l.id, l.description);
                    for p in &l.params {
                        println!("{:<16}   {:<22} {}; default {}: {}", "", p.name, p.range_text(), p.default, p.doc);
                    }
                }
            }
        }
    }
    Ok(())
}

/// What `sketchface monitor` says in a build without the GUI (the
/// `monitor` feature is off by default so that a first build has no GUI
/// stack to compile).
#[cfg(not(feature = "monitor"))]
fn no_monitor() -> sketchface_core::Error {
    sketchface_core::Error::invalid(
        "sketchface monitor",
        "this sketchface was built without the monitor (the GUI is the `monitor` feature, off by default)",
        "build it with the feature: `cargo run --release --features monitor -- monitor JOB.rhai`, \
         or `cargo install --path crates/sketchface_cli --features monitor`",
    )
}

/// Runs the command line (the process's arguments) on `app`: every command
/// uses its plugins. A panic becomes an error naming the command.
pub fn main_with(app: App) -> ExitCode {
    sketchface::core::panic_report::install();
    let cli = Cli::parse();
    // A panic is a bug, never a crash in the user's face: it becomes an
    // error naming the command and its input, and asks for a report.
    let command = std::env::args().skip(1).collect::<Vec<_>>().join(" ");
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(cli, &app))).unwrap_or_else(|panic| {
        let stage = format!("`sketchface {}`", command.split_whitespace().next().unwrap_or(""));
        Err(sketchface::core::panic_report::internal_error(&stage, &format!("sketchface {command}"), &*panic).into())
    });
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  {cause}");
            }
            ExitCode::FAILURE
        }
    }
}
