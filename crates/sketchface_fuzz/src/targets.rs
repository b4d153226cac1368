//! The targets: every reader, the job scripts and builder, and geometry.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use arbitrary::{Arbitrary, Unstructured};
use sketchface_core::progress::NoProgress;
use sketchface_core::{Camera, Mesh, Projection, Rig, RigReadOptions, Shape, Topology, Vec2, Vec3};

use crate::Target;

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(path: &str) -> Vec<u8> {
    std::fs::read(root().join(path)).unwrap_or_default()
}

/// A small OBJ: two quads, normals, texture coordinates, a group.
const SMALL_OBJ: &[u8] =
    b"# a test\no head\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\ng skin\nf 1/1/1 2/2/1 3/3/1 4/4/1\nf 2 5 6 3\n";

/// [`SMALL_OBJ`] with one vertex moved: a shape.
const SMALL_OBJ_MOVED: &[u8] =
    b"# a test\no head\nv 0 0 0\nv 1 0 0.5\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\ng skin\nf 1/1/1 2/2/1 3/3/1 4/4/1\nf 2 5 6 3\n";

/// Every target, by name.
pub fn all() -> Vec<Target> {
    vec![
        obj(),
        gltf(),
        svg(),
        stroke_json(),
        rig_json(),
        job_script(),
        geometry(),
        crate::jobs::job_svg(),
        crate::jobs::job_json(),
        crate::jobs::job_script_run(),
    ]
}

/// The target named `name`.
pub fn by_name(name: &str) -> Option<Target> {
    all().into_iter().find(|t| t.name == name)
}

/// OBJ meshes (`io.obj`'s reader).
pub fn obj() -> Target {
    Target {
        name: "obj",
        seeds: vec![SMALL_OBJ.to_vec(), b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf -1 -2 -3\n".to_vec()],
        dictionary: vec![b"v ", b"vt ", b"vn ", b"f ", b"o ", b"g ", b"s off", b"usemtl x", b"mtllib a.mtl", b"/", b"//", b"-4", b"\\\n"],
        run: Box::new(|bytes, scratch| sketchface_io_obj::read_obj(&scratch.file("m.obj", bytes)).is_ok()),
    }
}

/// glTF binaries with morph targets (`io.gltf`'s reader), from the built-in
/// rig's own glb.
pub fn gltf() -> Target {
    let rig = sketchface::builtin_rig().ok();
    let seed = rig.and_then(|r| {
        // A small rig: the built-in mesh's first faces and two shapes keep
        // each execution fast.
        let tri: Vec<u32> = r.neutral.topology.triangles().iter().take(40).flatten().copied().collect();
        let n = tri.iter().max().map_or(0, |m| *m as usize + 1);
        let t = Arc::new(Topology::from_polygons("seed", n, &vec![3; tri.len() / 3], tri, None).ok()?);
        let mesh = Mesh::new("seed", r.neutral.positions[..n].to_vec(), t).ok()?;
        let shapes: Vec<Shape> = r
            .shapes
            .iter()
            .take(2)
            .filter_map(|s| {
                let (i, d): (Vec<u32>, Vec<[f32; 3]>) =
                    s.indices().iter().zip(s.deltas()).filter(|(i, _)| (**i as usize) < n).map(|(i, d)| (*i, *d)).unzip();
                Shape::from_sparse(s.name.clone(), i, d).ok()
            })
            .collect();
        let small = Rig::new("seed", mesh, shapes, Default::default(), Default::default()).ok()?;
        sketchface_io_gltf::glb_bytes(&small).ok()
    });
    Target {
        name: "gltf",
        seeds: seed.into_iter().collect(),
        dictionary: vec![
            b"glTF",
            b"JSON",
            b"BIN\0",
            b"\"accessors\"",
            b"\"bufferView\"",
            b"\"count\":",
            b"\"targets\"",
            b"\"byteOffset\":",
        ],
        run: Box::new(|bytes, scratch| sketchface_io_gltf::read_gltf(&scratch.file("r.glb", bytes), &RigReadOptions::default()).is_ok()),
    }
}

fn strokes_of(name: &str) -> Box<dyn Fn(&[u8], &crate::Scratch) -> bool> {
    let registry = sketchface::App::default().registry().clone();
    let name = name.to_owned();
    Box::new(move |bytes, scratch| {
        let path = scratch.file(&name, bytes);
        registry.sketch_source_for(&path).is_ok_and(|source| source.read(&path).is_ok())
    })
}

/// SVG stroke files (`sketch.svg`), as drawn and as Inkscape writes them.
pub fn svg() -> Target {
    let inkscape = br##"<svg xmlns="http://www.w3.org/2000/svg" xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape" width="100" height="100" viewBox="0 0 50 50"><g inkscape:groupmode="layer" id="layer1" inkscape:label="brow_l"><path d="m 10,20 c 5,-5 10,-5 15,0 z" id="path1"/><path d="M 1 1 L 9 9" id="path2"><title>mouth</title></path></g><g transform="rotate(30) scale(2)"><polyline data-region="eye_l" points="1,2 3,4 5,6"/></g></svg>"##;
    Target {
        name: "svg",
        seeds: vec![read("examples/builtin-surprise/strokes.svg"), inkscape.to_vec()],
        dictionary: vec![
            b"<path d=\"",
            b"<g>",
            b"</g>",
            b"transform=\"matrix(",
            b" id=\"",
            b" data-region=\"",
            b"<title>",
            b"inkscape:label=\"",
            b"M",
            b"c",
            b"z",
            b"<!--",
            b"&amp;",
            b"<![CDATA[",
        ],
        run: strokes_of("s.svg"),
    }
}

/// Stroke JSON files (`sketch.json`).
pub fn stroke_json() -> Target {
    let seed = br#"{"strokes": [{"region": "mouth", "closed": true, "points": [[1, 2], [3.5, 4], [5, 6e1]]}, {"region": "brow_l", "points": [[0, 0], [1, 1]]}]}"#;
    Target {
        name: "stroke-json",
        seeds: vec![seed.to_vec()],
        dictionary: vec![b"\"region\":", b"\"points\":", b"\"closed\":", b"true", b"null", b"[[", b"]]", b"1e999"],
        run: strokes_of("s.json"),
    }
}

/// rig.json beside a small OBJ neutral (`io.obj`'s rig folders).
pub fn rig_json() -> Target {
    let seed = br#"{"neutral": "neutral.obj", "unit": "cm", "landmarks": {"mouth": {"vertices": [0, 1, 2], "closed": true}, "brow": {"vertices": [3, 4]}}, "groups": {"skin": [0, 1, 2, 3], "face": [0, 5]}}"#;
    let io = sketchface::App::default().registry().clone().mesh_io("io.obj").ok();
    Target {
        name: "rig-json",
        seeds: vec![seed.to_vec()],
        dictionary: vec![
            b"\"landmarks\":",
            b"\"groups\":",
            b"\"unit\":",
            b"\"m\"",
            b"\"mm\"",
            b"\"vertices\":",
            b"\"closed\":",
            b"\"neutral\":",
        ],
        run: Box::new(move |bytes, scratch| {
            let dir = scratch.path().join("rig");
            let _ = std::fs::create_dir_all(&dir);
            let _ = std::fs::write(dir.join("neutral.obj"), SMALL_OBJ);
            let _ = std::fs::write(dir.join("smile.obj"), SMALL_OBJ_MOVED);
            let _ = std::fs::write(dir.join("rig.json"), bytes);
            io.as_ref().is_some_and(|io| io.read_rig(&dir, &RigReadOptions::default(), &NoProgress).is_ok())
        }),
    }
}

/// Rhai job scripts, evaluated and built into jobs on the built-in rig
/// (the sandbox, the job map's checks, chains walked, strokes read).
pub fn job_script() -> Target {
    let registry = sketchface::App::default().registry().clone();
    let rig = sketchface::builtin_rig().ok().map(Arc::new);
    let strokes = read("examples/builtin-surprise/strokes.svg");
    Target {
        name: "job-script",
        seeds: vec![
            read("examples/builtin-surprise/job.rhai"),
            br#"#{ rig: builtin_rig(), camera: camera_preset("builtin"), strokes: "strokes.svg", regions: [ #{ name: "mouth", landmarks: chain([10, 200, 400], true) }, #{ name: "brow_l", landmarks: landmarks("brow_l"), partial: true } ], alpha: 0.2, samples: 64, strategy: "correspond.fast" }"#.to_vec(),
        ],
        dictionary: vec![b"chain(", b"loop_with_corners(", b"range(0, ", b"landmarks(\"", b"import \"rigs/builtin\" as rig;", b"rig::", b"#{", b"regions:", b"roi:", b"lifting_surface:", b"-1", b"99999999", b"true", b"loop {}", b"let x = ", b"fn f() {", b"}"],
        run: Box::new(move |bytes, scratch| {
            let path = scratch.file("job.rhai", bytes);
            let _ = std::fs::write(scratch.path().join("strokes.svg"), &strokes);
            let Ok(mut loaded) = sketchface_script::load_job(&path, Arc::new(AtomicBool::new(false))) else { return false };
            let mut rigs = |_: &str, _: Option<&str>| -> sketchface_core::Result<Arc<Rig>> {
                rig.clone().ok_or_else(|| sketchface_core::Error::invalid("fuzz", "no built-in rig", "report this bug"))
            };
            sketchface_script::build_job(&mut loaded, &registry, &mut rigs).is_ok()
        }),
    }
}

/// A random mesh, possibly degenerate or non-manifold, with shapes, a
/// chain of picks, constraints and a stroke.
#[derive(Debug)]
struct Scene {
    vertices: Vec<(i8, i8, i8)>,
    faces: Vec<(u8, u8, u8, Option<u8>)>,
    shape: Vec<(u8, i8, i8, i8)>,
    picks: Vec<u8>,
    closed: bool,
    moves: Vec<(i8, i8, i8)>,
    stroke: Vec<(i16, i16)>,
    scale: u8,
    /// Keep faces that repeat a vertex (for the mesh checks), or drop them
    /// (to reach the solvers with the rest, non-manifold or not).
    raw: bool,
}

impl<'a> Arbitrary<'a> for Scene {
    fn arbitrary(u: &mut Unstructured<'a>) -> arbitrary::Result<Self> {
        // Sizes first, from the front of the bytes, so that most inputs
        // make a mesh of a few dozen vertices and faces.
        let (nv, nf, ns, np, nm, nk) = (
            u.int_in_range(0..=64)?,
            u.int_in_range(0..=96)?,
            u.int_in_range(0..=16)?,
            u.int_in_range(0..=8)?,
            u.int_in_range(0..=8)?,
            u.int_in_range(0..=32)?,
        );
        let list = |k: usize, u: &mut Unstructured<'a>| -> arbitrary::Result<Vec<u8>> { (0..k).map(|_| u.arbitrary()).collect() };
        let picks = list(np, u)?;
        Ok(Self {
            vertices: (0..nv).map(|_| u.arbitrary()).collect::<arbitrary::Result<_>>()?,
            faces: (0..nf).map(|_| u.arbitrary()).collect::<arbitrary::Result<_>>()?,
            shape: (0..ns).map(|_| u.arbitrary()).collect::<arbitrary::Result<_>>()?,
            picks,
            closed: u.arbitrary()?,
            moves: (0..nm).map(|_| u.arbitrary()).collect::<arbitrary::Result<_>>()?,
            stroke: (0..nk).map(|_| u.arbitrary()).collect::<arbitrary::Result<_>>()?,
            scale: u.arbitrary()?,
            raw: u.arbitrary()?,
        })
    }
}

/// Geometry: a mesh from arbitrary bytes, then the rig's checks, a chain
/// walked through picks, F2 prepared and solved, strokes lifted.
pub fn geometry() -> Target {
    Target {
        name: "geometry",
        seeds: {
            // Byte strings long enough for meshes of dozens of faces.
            let mut rng = crate::Rng::new(11);
            let candidates: Vec<Vec<u8>> = (0..64).map(|_| (0..2048).map(|_| rng.next() as u8).collect()).collect();
            // Those that make a valid rig first (the search starts near
            // meshes the solvers run on), then a few that do not.
            let (mut seeds, rest): (Vec<Vec<u8>>, Vec<Vec<u8>>) =
                candidates.into_iter().partition(|b| Scene::arbitrary(&mut Unstructured::new(b)).is_ok_and(|scene| run_scene(&scene)));
            seeds.truncate(8);
            seeds.extend(rest.into_iter().take(2));
            seeds
        },
        dictionary: Vec::new(),
        run: Box::new(|bytes, _| {
            let Ok(scene) = Scene::arbitrary(&mut Unstructured::new(bytes)) else { return false };
            run_scene(&scene)
        }),
    }
}

/// Whether the scene got as far as a valid rig.
fn run_scene(s: &Scene) -> bool {
    let n = s.vertices.len().min(64);
    if n < 3 {
        return false;
    }
    let unit = 10f64.powi(i32::from(s.scale % 7) - 3);
    let positions: Vec<Vec3> =
        s.vertices[..n].iter().map(|&(x, y, z)| Vec3::new(f64::from(x), f64::from(y), f64::from(z)) * unit).collect();
    let mut sizes = Vec::new();
    let mut indices = Vec::new();
    for &(a, b, c, d) in s.faces.iter().take(96) {
        let mut f = vec![u32::from(a) % n as u32, u32::from(b) % n as u32, u32::from(c) % n as u32];
        if let Some(d) = d {
            f.push(u32::from(d) % n as u32);
        }
        if !s.raw && (1..f.len()).any(|i| f[..i].contains(&f[i])) {
            continue;
        }
        sizes.push(f.len() as u32);
        indices.extend(f);
    }
    let Ok(topology) = Topology::from_polygons("fuzz", n, &sizes, indices, None) else { return false };
    let topology = Arc::new(topology);
    let Ok(mesh) = Mesh::new("fuzz", positions.clone(), Arc::clone(&topology)) else { return false };
    let mut entries: Vec<(u32, [f32; 3])> =
        s.shape.iter().map(|&(v, x, y, z)| (u32::from(v) % n as u32, [f32::from(x), f32::from(y), f32::from(z)])).collect();
    entries.sort_by_key(|e| e.0);
    entries.dedup_by_key(|e| e.0);
    let (i, d): (Vec<u32>, Vec<[f32; 3]>) = entries.into_iter().unzip();
    let shapes: Vec<Shape> = Shape::from_sparse("s", i, d).into_iter().collect();
    let Ok(rig) = Rig::new("fuzz", mesh, shapes, Default::default(), Default::default()) else { return false };
    let picks: Vec<u32> = s.picks.iter().take(8).map(|&p| u32::from(p) % n as u32).collect();
    let _ = sketchface::geometry::chain::walk_chain(rig.method_topology(), &positions, &picks, s.closed, None);
    // F2 on the mesh with the picks as constraints.
    let mut cons = picks.clone();
    cons.sort_unstable();
    cons.dedup();
    // Both ways of solving F2's system: the factor, and conjugate gradients
    // (with its fallback to the factor), chosen by the input.
    let solver = if s.closed { sketchface_deform_lse::SystemSolver::Iterative } else { sketchface_deform_lse::SystemSolver::Direct };
    let options = sketchface_deform_lse::LseOptions { refine: 1, falloff: unit, solver, ..Default::default() };
    if let Ok(lse) = sketchface_deform_lse::Lse::new(rig.method_topology(), &positions, &cons, None, &options) {
        let targets: Vec<Vec3> = cons
            .iter()
            .enumerate()
            .map(|(k, &v)| {
                let m = s.moves.get(k).copied().unwrap_or((0, 0, 0));
                positions[v as usize] + Vec3::new(f64::from(m.0), f64::from(m.1), f64::from(m.2)) * unit
            })
            .collect();
        let _ = lse.solve(&positions, &targets);
        // Solved again: the second solve starts the factor on another thread.
        let _ = lse.solve(&positions, &targets);
    }
    // Lifting a stroke onto it.
    let Ok(camera) = Camera::look_at(
        Vec3::new(0.0, 0.0, 400.0 * unit),
        Vec3::zeros(),
        Vec3::y(),
        Projection::Perspective { fov_y_degrees: 30.0 },
        256,
        256,
    ) else {
        return true;
    };
    let Ok(surface) = sketchface_lift::Surface::new(&positions, rig.method_topology().triangles(), None) else { return true };
    let pixels: Vec<Vec2> =
        s.stroke.iter().take(32).map(|&(x, y)| Vec2::new(f64::from(x) / 64.0 + 128.0, f64::from(y) / 64.0 + 128.0)).collect();
    let plane = sketchface_lift::fallback_plane(&camera, &positions);
    let _ = sketchface_lift::lift("fuzz", &surface, &camera, &pixels, s.closed, Some(plane));
    true
}
