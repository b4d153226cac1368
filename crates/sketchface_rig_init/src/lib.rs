//! Onboarding a rig sketchface has never seen (`sketchface rig init`): the
//! skin strokes lift onto, the region F2 deforms, a camera framing the
//! face, and the five landmark chains (`mouth`, `eye_l`, `eye_r`, `brow_l`,
//! `brow_r`), written as a rig script with the same functions as
//! `scripts/rigs/ict.rhai`.
//!
//! * **Skin**: the connected part the shapes move most (eyeballs, teeth,
//!   tongue, lashes are parts of their own), less what a camera in front
//!   cannot see of it (a mouth bag, inner surfaces): [`surface`].
//! * **Chains**, in the order of trust ([`chains`]): the boundary loops of
//!   holes in the skin where eyes and mouth are open; else what the shapes
//!   do (the vertices `eyeBlink`, `jawOpen`, `mouthSmile`, `browInnerUp`,
//!   `browOuterUp` shapes move most, names matched as ARKit, ICT, Blender
//!   and FACS spell them: [`names`]); geometry as the last resort. Found
//!   in the face's own frame: the rig turned so that its face
//!   ([`Rig::facing`]: as a VRM says, else from the geometry) looks toward
//!   +z with y up; `l` and `r` are the character's own sides.
//! * **Camera**: a front view framing the chains with the face around them.

pub mod chains;
pub mod names;
pub mod surface;

use sketchface_core::facing::Facing;
use sketchface_core::{Camera, Error, Projection, Result, Rig, Vec3};

pub use chains::FoundChain;

/// What `rig init` found.
#[derive(Clone, Debug)]
pub struct RigInit {
    /// Strokes lift onto these vertices; F2 deforms them (sorted).
    pub skin: Vec<u32>,
    /// The five chains, walked along mesh edges on the skin.
    pub chains: Vec<FoundChain>,
    /// The chains' vertices after the walk (same order as `chains`).
    pub walked: Vec<Vec<u32>>,
    pub camera: Camera,
    /// What could not be found, and other things worth checking.
    pub notes: Vec<String>,
    /// Shapes proposed to leave out of F1: blends of the basic ones.
    pub blends: Vec<ProposedBlend>,
    /// Which way the face looks (the chains' `l` and `r` are its own sides).
    pub facing: Facing,
    /// Shapes that toggle a part (hide or shrink it), and why: left out of
    /// F1 (written into the script's exclusion).
    pub toggles: Vec<(String, String)>,
}

/// A shape `rig init` proposes to leave out of F1, and why.
#[derive(Clone, Debug)]
pub struct ProposedBlend {
    pub name: String,
    /// Relative least-squares residual against the basic shapes.
    pub residual: f64,
    /// The basic shapes that explain it most, with their weights.
    pub of: Vec<(String, f64)>,
    /// The family made for another use it belongs to (`viseme_*`,
    /// `Fcl_MTH_*`, `VRM presets`), if any.
    pub family: Option<String>,
}

/// Shapes that are blends of the rig's basic ones (see
/// [`sketchface_core::selection::blends`]): exact blends always; where the
/// rig carries at least 8 shapes a standard names, any shape no standard
/// names that they explain within 35 %, and the members of families made
/// for other uses (visemes, VRM presets, VRoid's `Fcl_` groups) they
/// explain within 60 % ([`Rig::near_blends`]), so F1 fits with the basic
/// shapes first.
pub fn propose_blends(rig: &Rig) -> Vec<ProposedBlend> {
    let basic: Vec<bool> = rig.shapes.iter().map(|s| names::is_standard(&s.name)).collect();
    let standard = basic.iter().filter(|&&b| b).count();
    let exact = sketchface_core::selection::blends(rig, &basic, 0.01);
    let loose = if standard >= 8 { sketchface_core::selection::blends(rig, &basic, 0.35) } else { Vec::new() };
    let toggles: Vec<usize> = rig.toggles().iter().map(|t| t.shape).collect();
    let mut out: Vec<ProposedBlend> = Vec::new();
    for b in exact.iter().chain(loose.iter().filter(|b| !basic[b.shape])).chain(rig.near_blends()) {
        if toggles.contains(&b.shape) || out.iter().any(|o| o.name == rig.shapes[b.shape].name) {
            continue;
        }
        out.push(ProposedBlend {
            name: rig.shapes[b.shape].name.clone(),
            residual: b.residual,
            of: b.of.iter().filter(|(_, w)| w.abs() > 0.05).take(4).map(|&(k, w)| (rig.shapes[k].name.clone(), w)).collect(),
            family: names::runtime_family(&rig.shapes[b.shape].name),
        });
    }
    out.sort_by_key(|b| rig.shape_index(&b.name));
    out
}

/// The exclusion `rig init` writes for the proposed blends: a family's
/// glob (`viseme_*`) where every shape it matches is proposed, else the
/// names.
fn exclusion(blends: &[ProposedBlend], rig: &Rig) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for b in blends {
        let glob = b.family.as_ref().filter(|f| f.ends_with('*')).filter(|f| {
            let sel = sketchface_core::ShapeSelection { only: Some(vec![(*f).clone()]), exclude: Vec::new() };
            sel.resolve(rig, "")
                .is_ok_and(|m| rig.shapes.iter().zip(m).filter(|(_, m)| *m).all(|(s, _)| blends.iter().any(|p| p.name == s.name)))
        });
        let item = glob.cloned().unwrap_or_else(|| b.name.clone());
        if !out.contains(&item) {
            out.push(item);
        }
    }
    out
}

/// Finds skin, chains and camera.
///
/// # Errors
/// [`Error::Invalid`] when the rig has no faces, or no chain at all could
/// be found (nothing moves and there are no holes).
pub fn init_rig(rig: &Rig) -> Result<RigInit> {
    let facing = rig.facing();
    if facing.is_front() {
        return init_front(rig, facing);
    }
    // Found in the face's own frame (left +x, up +y, looking toward +z),
    // the camera turned back: the vertices are the same.
    let r = facing.to_face_frame();
    let turned = rig.rotated(&r)?;
    let mut init = init_front(&turned, facing)?;
    let back = r.transpose();
    let c = &mut init.camera;
    (c.eye, c.target, c.up) = (back * c.eye, back * c.target, back * c.up);
    Ok(init)
}

/// [`init_rig`] on a rig whose face looks toward +z with y up.
fn init_front(rig: &Rig, facing: Facing) -> Result<RigInit> {
    let n = rig.vertex_count();
    if rig.neutral.topology.triangles().is_empty() {
        return Err(Error::invalid(format!("rig `{}`", rig.name), "the mesh has no faces", "give a face mesh with its faces"));
    }
    let labels = surface::components(rig);
    let motion = surface::motion(rig);
    let part = surface::skin_part(&labels, &motion);
    let in_part: Vec<bool> = labels.iter().map(|&l| l == part).collect();
    let p = &rig.neutral.positions;
    let part_points: Vec<Vec3> = (0..n).filter(|&v| in_part[v]).map(|v| p[v]).collect();
    let moving: Vec<Vec3> = (0..n).filter(|&v| in_part[v] && motion[v] > 1e-3).map(|v| p[v]).collect();
    let framing = surface::front_camera(if moving.is_empty() { &part_points } else { &moving }, 0.1);
    let skin_mask = surface::visible(rig, &in_part, &framing);
    let front_mask = surface::visible_straight_on(rig, &in_part, &framing);
    // Holes of the mesh itself first (eye and mouth openings of a face
    // whose eyeballs and mouth are parts of their own), then those of what
    // the camera sees (lips of a face closed by a mouth bag); each loop
    // seen at least in part.
    let mut loops = surface::boundary_loops(rig, &in_part);
    loops.retain(|l| l.iter().any(|&v| skin_mask[v as usize]));
    let mut tiers = vec![0u8; loops.len()];
    let seen = surface::boundary_loops(rig, &skin_mask);
    tiers.extend(std::iter::repeat_n(1u8, seen.len()));
    loops.extend(seen);
    let front_loops = surface::boundary_loops(rig, &front_mask);
    let face_pts = if moving.is_empty() { &part_points } else { &moving };
    let (lo, hi) = sketchface_core::mesh::bounds(face_pts);
    let mut xs: Vec<f64> = face_pts.iter().map(|q| q.x).collect();
    xs.sort_by(f64::total_cmp);
    let frame = chains::Frame { centre_x: xs.get(xs.len() / 2).copied().unwrap_or(0.5 * (lo.x + hi.x)), size: (hi - lo).norm() };
    // What every part shows of itself to the front (a brow under a fringe).
    let everything = vec![true; n];
    let own_seen = surface::visible_behind(rig, &everything, &framing, false);
    let scene = chains::Scene {
        rig,
        skin: &skin_mask,
        front: &front_mask,
        loops: &loops,
        tiers: &tiers,
        front_loops: &front_loops,
        frame,
        cues: chains::cues(rig),
        labels: &labels,
        skin_label: part,
        own_seen: &own_seen,
        adjacency: rig.method_topology().vertex_neighbors(),
    };
    // The skin written for lifting and F2 covers, beyond what the camera
    // sees, every vertex of the part the face's shapes move and a margin
    // around them (twice the largest motion), where the part itself does
    // not hide it: the forehead under a fringe of hair, the chin a dropped
    // jaw reaches. A stroke drawn where a shape can take a feature lands
    // on it; the chains are found on what the camera sees. Parts a chain
    // lies on (brow strips) join it whole.
    let face_shapes = sketchface_core::units::face_shapes(&rig.neutral, &rig.shapes);
    let face: Vec<sketchface_core::Shape> = rig.shapes.iter().zip(&face_shapes).filter(|(_, k)| **k).map(|(s, _)| s.clone()).collect();
    let moved = sketchface_core::units::animated_vertices(n, &face);
    let reach = face.iter().map(|s| s.stats().max_displacement).fold(0.0, f64::max);
    let near = surface::grow(rig, &in_part, &moved, 2.0 * reach);
    let own = surface::visible_behind(rig, &in_part, &framing, false);

    let mut notes = Vec::new();
    let mut found: Vec<FoundChain> = Vec::new();
    let mut take = |c: std::result::Result<FoundChain, String>, notes: &mut Vec<String>| match c {
        Ok(c) => {
            found.push(c.clone());
            Some(c)
        }
        Err(note) => {
            notes.push(note);
            None
        }
    };
    let mouth = take(chains::mouth(&scene), &mut notes);
    let eye_l = take(chains::eye(&scene, names::Side::Left, mouth.as_ref()), &mut notes);
    let eye_r = take(chains::eye(&scene, names::Side::Right, mouth.as_ref()), &mut notes);
    take(chains::brow(&scene, names::Side::Left, eye_l.as_ref()), &mut notes);
    take(chains::brow(&scene, names::Side::Right, eye_r.as_ref()), &mut notes);
    let (checked, more) = chains::check(&scene, found);
    notes.extend(more);
    let strips: Vec<u32> = checked.iter().filter_map(|c| c.part).collect();
    let written: Vec<bool> = (0..n).map(|v| skin_mask[v] || (near[v] && own[v]) || strips.contains(&labels[v])).collect();
    let skin: Vec<u32> = (0..n as u32).filter(|&v| written[v as usize]).collect();
    // Written as every vertex of the straightened chain; one off the skin
    // (lips that meet, lids that close: the line may be hidden from the
    // front) is written without it.
    let mut walked = Vec::new();
    let mut kept = Vec::new();
    for mut c in checked {
        let w = straighten(rig, &c.picks, c.closed, &c.corners);
        c.on_skin = w.iter().all(|&v| written[v as usize]);
        c.picks = w.clone();
        walked.push(w);
        kept.push(c);
    }
    if kept.is_empty() {
        return Err(Error::invalid(
            format!("rig `{}`", rig.name),
            format!(
                "no landmark chain could be found: the skin has no eye or mouth opening and no shape is named like a blink, jaw, smile or brow shape ({})",
                notes.join("; ")
            ),
            "write the chains by hand (scripts/README.md) or pick them in the monitor",
        ));
    }
    let all: Vec<Vec3> = walked.iter().flatten().map(|&v| p[v as usize]).collect();
    let mut camera = surface::front_camera(&all, 0.6);
    camera.projection = Projection::Perspective { fov_y_degrees: 25.0 };
    let toggles = rig.toggles().iter().map(|t| (rig.shapes[t.shape].name.clone(), t.why.clone())).collect();
    Ok(RigInit { skin, chains: kept, walked, camera, notes, blends: propose_blends(rig), facing, toggles })
}

/// A walked chain without its turn-backs and stair steps: where the walk
/// steps out and back or squarely sideways (a one-edge zigzag across a
/// triangle strip, consecutive landmarks turning by about 80 degrees or
/// more), the vertex in the step is dropped when
/// its two neighbours share an edge, so the chain still runs along mesh
/// edges (never a vertex of `keep`: the mouth corners). Repeated until
/// none is left, or the chain is 12 vertices long.
pub fn straighten(rig: &Rig, walked: &[u32], closed: bool, keep: &[u32]) -> Vec<u32> {
    let topo = rig.method_topology();
    let (off, nb) = topo.vertex_neighbors();
    let adjacent = |a: u32, b: u32| nb[off[a as usize] as usize..off[a as usize + 1] as usize].contains(&b);
    let p = &rig.neutral.positions;
    let mut w = walked.to_vec();
    // A short chain (a coarse mesh's painted eye, a low-poly mouth) is its
    // line already: every vertex stays.
    let min = 12;
    loop {
        let n = w.len();
        if n <= min {
            break;
        }
        let inner = if closed { 0..n } else { 1..n - 1 };
        let found = inner.into_iter().find(|&i| {
            let (a, b, c) = (w[(i + n - 1) % n], w[i], w[(i + 1) % n]);
            let (u, v) = (p[a as usize] - p[b as usize], p[c as usize] - p[b as usize]);
            // Out and back (under 90 degrees) or a square stair step (up to
            // about 100): either way the two neighbours share an edge.
            u.dot(&v) > -0.2 * u.norm() * v.norm() && adjacent(a, c) && !keep.contains(&b)
        });
        match found {
            Some(i) => {
                w.remove(i);
            }
            None => break,
        }
    }
    w
}

/// Runs `[a, b)` covering a sorted vertex list.
pub fn spans(sorted: &[u32]) -> Vec<[u32; 2]> {
    let mut out: Vec<[u32; 2]> = Vec::new();
    for &v in sorted {
        match out.last_mut() {
            Some(last) if last[1] == v => last[1] = v + 1,
            _ => out.push([v, v + 1]),
        }
    }
    out
}

fn list(v: &[u32]) -> String {
    v.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")
}

fn num(x: f64) -> String {
    let s = format!("{x:.6}");
    if s.contains('.') { s } else { format!("{s}.0") }
}

/// The rig script: `rig`, `camera`, `skin`, `roi`, and one function per
/// found chain, each chain as picks with a comment saying how it was found.
/// `rig_path` and `neutral` are written as given.
pub fn script(init: &RigInit, rig: &Rig, rig_path: &str, neutral: Option<&str>) -> String {
    let mut s = String::new();
    let esc = |t: &str| t.replace('\\', "\\\\").replace('"', "\\\"");
    s += &format!(
        "// Rig script written by `sketchface rig init` for {rig_path}\n// ({} vertices, {} shapes, unit {}). Check the chains with\n// `sketchface rig init ... --preview chains.png` or `sketchface render --landmarks`;\n// fix one by editing its picks (vertex ids: the monitor shows them on hover).\n// The face looks toward {}, up {} ({}); l and r are the\n// character's own left ({}) and right.\n\n",
        rig.vertex_count(),
        rig.shapes.len(),
        rig.unit,
        Facing::describe(&init.facing.forward),
        Facing::describe(&init.facing.up),
        init.facing.how,
        Facing::describe(&init.facing.left()),
    );
    let call = match neutral {
        Some(nm) => format!("rig(\"{}\", \"{}\")", esc(rig_path), esc(nm)),
        None => format!("rig(\"{}\")", esc(rig_path)),
    };
    if init.blends.is_empty() && init.toggles.is_empty() {
        s += &format!("fn rig() {{ {call} }}\n");
    } else {
        let mut names: Vec<String> = Vec::new();
        if !init.toggles.is_empty() {
            s += "// Shapes left out of F1: toggles, which hide or shrink a part rather than\n// make an expression (F1 leaves them out unless a job's `shapes.only` names them).\n";
            for (name, why) in &init.toggles {
                s += &format!("//   {name}: {why}\n");
                names.push(format!("\"{}\"", esc(name)));
            }
        }
        if !init.blends.is_empty() {
            s += "// Shapes left out of F1: blends of the basic shapes, exact or near (least\n// squares over their deltas; residual relative to the shape), and families made\n// for other uses (visemes, VRM presets, VRoid's Fcl_ groups) the basic shapes\n// nearly make. Delete a name or pattern to let F1 use it.\n";
            for b in &init.blends {
                let mix: Vec<String> = b.of.iter().map(|(n, w)| format!("{w:.2} {n}")).collect();
                let family = b.family.as_ref().map(|f| format!(" [{f}]")).unwrap_or_default();
                s += &format!("//   {}{family}: {} (residual {:.1} %)\n", b.name, mix.join(" + "), 100.0 * b.residual);
            }
            names.extend(exclusion(&init.blends, rig).iter().map(|n| format!("\"{}\"", esc(n))));
        }
        s += &format!("fn rig() {{ let r = {call}; r.shapes = #{{ exclude: [{}] }}; r }}\n", names.join(", "));
    }
    let c = &init.camera;
    let fov = match c.projection {
        Projection::Perspective { fov_y_degrees } => fov_y_degrees,
        Projection::Orthographic { .. } => 25.0,
    };
    s += &format!(
        "// A front view framing the chains.\nfn camera() {{ #{{ eye: [{}, {}, {}], target: [{}, {}, {}], up: [{}, {}, {}], fov: {}, width: {}, height: {} }} }}\n",
        num(c.eye.x),
        num(c.eye.y),
        num(c.eye.z),
        num(c.target.x),
        num(c.target.y),
        num(c.target.z),
        num(c.up.x),
        num(c.up.y),
        num(c.up.z),
        num(fov),
        c.width,
        c.height
    );
    let sp: Vec<String> = spans(&init.skin).iter().map(|[a, b]| format!("[{a}, {b}]")).collect();
    s += &format!(
        "// The skin: the part the shapes move most, as a camera in front sees it\n// ({} vertices; no eyeballs, teeth, tongue, lashes or inner surfaces).\nfn skin() {{ spans([{}]) }}\nfn roi() {{ skin() }}\nfn on_skin(c) {{ c.within = skin(); c }}\n\n",
        init.skin.len(),
        sp.join(", ")
    );
    for name in ["mouth", "eye_l", "eye_r", "brow_l", "brow_r"] {
        match init.chains.iter().find(|c| c.region == name) {
            Some(c) => {
                s += &format!("// {name}: {}.\n", c.how);
                let body = if !c.corners.is_empty() {
                    format!("loop_with_corners([{}], [{}])", list(&c.picks), list(&c.corners))
                } else {
                    format!("chain([{}], {})", list(&c.picks), c.closed)
                };
                if c.on_skin {
                    s += &format!("fn {name}() {{ on_skin({body}) }}\n");
                } else {
                    s += &format!("// (it runs off the skin seen from the front: walked on the whole mesh)\nfn {name}() {{ {body} }}\n");
                }
            }
            None => s += &format!("// {name}: not found; write its function as on_skin(chain([..picks..], closed)).\n"),
        }
    }
    for n in &init.notes {
        // Every line a comment: a note may span lines (an error's `fix:`).
        for (k, line) in n.lines().enumerate() {
            s += &format!("// {}{}\n", if k == 0 { "note: " } else { "      " }, line.trim_start());
        }
    }
    s
}

/// The neutral face from the found camera with the chains in cyan and the
/// mouth corners in orange, for a check by eye.
pub fn preview(init: &RigInit, rig: &Rig) -> sketchface_render::RgbImage {
    let style = sketchface_render::Style::default();
    let p = &rig.neutral.positions;
    let mut img = sketchface_render::render(&init.camera, p, rig.neutral.topology.triangles(), None, &style);
    for (c, w) in init.chains.iter().zip(&init.walked) {
        let pts: Vec<_> = w.iter().map(|&v| init.camera.project(&p[v as usize]).0).collect();
        sketchface_render::draw_polyline(&mut img, &pts, c.closed, 2.0, [40, 200, 255]);
        for &k in &c.corners {
            sketchface_render::draw_disc(&mut img, init.camera.project(&p[k as usize]).0, 5.0, [255, 140, 0]);
        }
    }
    img
}
