//! The toon head: an anime character's head generated in code, built as
//! VRoid Studio builds its faces, so that the project owns stylized test
//! data (`toon`), and a low-poly avatar with painted features
//! (`toon-lowpoly`).
//!
//! `toon` (about 6,000 vertices, centimetres, looking toward +z, y up, its
//! left +x) is made of parts, each a connected piece, named as VRoid names
//! its primitives ([`RigPart`]):
//!
//! * `Face`: the skin, a constrained Delaunay triangulation (spade) of the
//!   front of the head in a sinusoidal (equal-area) map of longitude and
//!   latitude, cut open at the two lid openings and a small mouth slit;
//!   anime proportions (a large cranium, big eyes at the head's middle, a
//!   small nose and mouth, a pointed chin). The face primitive also holds
//!   three accessories of its own, not joined to the skin: two hair balls,
//!   two blush patches and two earrings;
//! * `FaceEyeline`, `FaceEyelash`: the thick upper-lid line and three
//!   lashes, strips just in front of the upper lid;
//! * `EyeWhite`, `EyeIris`, `EyeHighlight`: painted eyes behind the lid
//!   openings; the iris and the highlight are rings with a hole in the
//!   middle (holes that are not eyes);
//! * `FaceBrow`: the brows, strips of three rows in front of the forehead;
//! * `FaceMouth`: the inside of the mouth, behind the slit;
//! * `Hair`: a cap and a fringe whose strands hang in front of the brows.
//!
//! Shapes: ARKit names (`eyeBlinkLeft` closes the lid over the painted
//! eye, the eyeline with it, `jawOpen`, `mouthSmileLeft`, `browInnerUp`,
//! ...), VRoid presets (`Fcl_EYE_Close_L` a wink, `Fcl_EYE_Joy_L` a closed
//! happy arc, `Fcl_MTH_A`, `Fcl_ALL_Joy`, ...: blends of the ARKit ones,
//! some exact, most near) and toggles (`Fcl_EYE_Iris_Hide`,
//! `Fcl_EYE_Highlight_Hide`, `HideHairBalls`, `HideBlush`, `HdieEarRings`,
//! spelled as a low-poly avatar spells it).
//!
//! `toon-lowpoly` (a face of about 600 vertices) has the eyes, brows and mouth
//! painted on the skin: no openings, no eye or brow parts; the painted
//! outlines are lines of vertices the VRM presets move (`a`, `i`, `u`,
//! `e`, `o`, `blink`, `blink_l`, `blink_r`, `joy`, `angry`, `sorrow`,
//! `fun`), and the three toggles.
//!
//! Landmark sets are the generator's own lines, the lines an artist draws:
//! `mouth` (the slit's outline, or the painted lips' outline, corners at the
//! mouth corners), `eye_l`, `eye_r` (the lid openings' outlines), `brow_l`,
//! `brow_r` (the brow strips' middle rows, or the painted brow lines).
//! Groups: `skin` (the face skin and the brows: what strokes lift onto),
//! `face` (the same: F2's region).

use std::collections::BTreeMap;
use std::sync::Arc;

use sketchface_core::{Camera, LandmarkSet, Mesh, Projection, Result, Rig, RigPart, Shape, Topology, Vec3};
use spade::{AngleLimit, ConstrainedDelaunayTriangulation, Point2, RefinementParameters, Triangulation};

/// The word that selects the toon head wherever a rig path is accepted.
pub const TOON: &str = "toon";
/// The word that selects the low-poly toon head with painted features.
pub const TOON_LOWPOLY: &str = "toon-lowpoly";

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn gauss(x: f64) -> f64 {
    (-x * x).exp()
}

/// The head's surface at longitude `phi` and latitude `theta` (degrees),
/// before the features' sculpting.
fn base(phi: f64, theta: f64) -> Vec3 {
    let (p, t) = (phi.to_radians(), theta.to_radians());
    let lower = smoothstep(0.0, -90.0, theta);
    let rx = 7.4 * (1.0 - 0.55 * lower.powf(1.6));
    let ry = if theta >= 0.0 { 9.2 } else { 10.6 };
    let rz = 7.0 * (1.0 - 0.22 * lower);
    Vec3::new(rx * t.cos() * p.sin(), ry * t.sin(), rz * t.cos() * p.cos())
}

/// The eyes' centre latitude, and the mouth's.
const EYE_THETA: f64 = -5.0;
const MOUTH_THETA: f64 = -38.0;

/// How far the sculpting moves the surface out along its normal.
fn sculpt(phi: f64, theta: f64) -> f64 {
    let nose = 0.45 * gauss(phi / 5.0) * gauss((theta + 24.0) / 6.0);
    let sockets = -0.22 * (gauss((phi - 24.0) / 14.0) + gauss((phi + 24.0) / 14.0)) * gauss((theta - EYE_THETA) / 12.0);
    let mouth = 0.12 * gauss(phi / 12.0) * gauss((theta - MOUTH_THETA) / 6.0);
    nose + sockets + mouth
}

fn base_normal(phi: f64, theta: f64) -> Vec3 {
    let h = 1e-3;
    let du = base(phi + h, theta) - base(phi - h, theta);
    let dv = base(phi, theta + h) - base(phi, theta - h);
    let n = du.cross(&dv);
    if n.norm() > 1e-12 { n.normalize() } else { Vec3::new(0.0, theta.signum(), 0.0) }
}

/// The sculpted skin.
fn skin(phi: f64, theta: f64) -> Vec3 {
    base(phi, theta) + base_normal(phi, theta) * sculpt(phi, theta)
}

/// The skin's outward normal.
fn normal(phi: f64, theta: f64) -> Vec3 {
    let h = 1e-3;
    let du = skin(phi + h, theta) - skin(phi - h, theta);
    let dv = skin(phi, theta + h) - skin(phi, theta - h);
    let n = du.cross(&dv);
    if n.norm() > 1e-12 { n.normalize() } else { base_normal(phi, theta) }
}

/// The two features' outline curves across `t` in [0, 1].
#[derive(Clone, Copy)]
struct Eye {
    /// +1 for the character's left (+x), -1 for its right.
    side: f64,
}

impl Eye {
    fn phi(&self, t: f64) -> f64 {
        self.side * (10.0 + 28.0 * t)
    }
    /// `t` across the eye at longitude `phi` (not clamped).
    fn t_of(&self, phi: f64) -> f64 {
        (self.side * phi - 10.0) / 28.0
    }
    fn corner_line(&self, t: f64) -> f64 {
        EYE_THETA - 1.0 + 2.5 * t
    }
    fn upper(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, 1.0);
        self.corner_line(t) + 9.5 * (std::f64::consts::PI * t).sin().powf(0.55) * (1.0 - 0.25 * t)
    }
    fn lower(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, 1.0);
        self.corner_line(t) - 6.0 * (std::f64::consts::PI * t).sin().powf(0.8)
    }
    /// How much a lid motion reaches a point beyond the eye's corners.
    fn lateral(&self, phi: f64) -> f64 {
        let t = self.t_of(phi);
        let beyond = if t < 0.0 {
            -t
        } else if t > 1.0 {
            t - 1.0
        } else {
            0.0
        };
        1.0 - smoothstep(0.0, 0.22, beyond)
    }
    fn centre(&self) -> (f64, f64) {
        (self.side * 24.0, EYE_THETA + 1.0)
    }
}

/// The mouth: corners at `±MOUTH_HALF` longitude.
const MOUTH_HALF: f64 = 9.0;

fn mouth_line(phi: f64) -> f64 {
    let t = (phi / MOUTH_HALF).clamp(-1.0, 1.0);
    MOUTH_THETA + 1.0 * t * t
}

/// Half the slit's opening at `phi` (degrees).
fn mouth_open(phi: f64) -> f64 {
    let t = ((phi + MOUTH_HALF) / (2.0 * MOUTH_HALF)).clamp(0.0, 1.0);
    0.7 * (std::f64::consts::PI * t).sin()
}

/// The brows' middle line, `t` from the inner end (0) to the outer (1).
fn brow_phi(side: f64, t: f64) -> f64 {
    side * (8.0 + 32.0 * t)
}
fn brow_theta(t: f64) -> f64 {
    EYE_THETA + 16.5 + 3.5 * (std::f64::consts::PI * t.clamp(0.0, 1.0).powf(0.8)).sin() - 1.5 * t
}
fn brow_half_width(t: f64) -> f64 {
    0.9 * (0.35 + 0.65 * (std::f64::consts::PI * t.clamp(0.0, 1.0)).sin().powf(0.5))
}

/// What a vertex belongs to (the shapes move each kind its own way).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Skin,
    Eyeline,
    Lash,
    White,
    Iris,
    Highlight,
    Brow,
    MouthInside,
    Hair,
    HairBall,
    Blush,
    Earring,
}

/// A vertex: where it lies on the head (longitude, latitude, out along
/// the normal) and what it belongs to; `anchor` is the point a part of
/// its own is centred on (hair balls, earrings: a small solid there).
#[derive(Clone, Copy, Debug)]
struct V {
    phi: f64,
    theta: f64,
    off: f64,
    kind: Kind,
    /// A solid accessory: its centre's (phi, theta, off) and its local offset.
    solid: Option<Vec3>,
}

impl V {
    fn on(phi: f64, theta: f64, off: f64, kind: Kind) -> Self {
        Self { phi, theta, off, kind, solid: None }
    }
    fn position(&self) -> Vec3 {
        self.moved(0.0, 0.0, 0.0)
    }
    /// Its position moved by `dphi`, `dtheta` on the surface and `doff` along the normal.
    fn moved(&self, dphi: f64, dtheta: f64, doff: f64) -> Vec3 {
        let (phi, theta) = (self.phi + dphi, (self.theta + dtheta).clamp(-89.9, 89.9));
        skin(phi, theta) + normal(phi, theta) * (self.off + doff) + self.solid.unwrap_or_else(Vec3::zeros)
    }
}

/// Which build.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Style {
    Parts,
    Painted,
}

/// The mesh being built: vertices, triangles, parts, chains.
struct Build {
    v: Vec<V>,
    tris: Vec<[u32; 3]>,
    parts: Vec<RigPart>,
    landmarks: BTreeMap<String, LandmarkSet>,
}

impl Build {
    fn begin(&mut self, name: &str) -> u32 {
        self.parts.push(RigPart { name: name.to_owned(), first: self.v.len() as u32, count: 0, skinned: false, shapes: 0 });
        self.v.len() as u32
    }
    fn end(&mut self) {
        let n = self.v.len() as u32;
        if let Some(p) = self.parts.last_mut() {
            p.count = n - p.first;
        }
    }
    fn push(&mut self, v: V) -> u32 {
        self.v.push(v);
        self.v.len() as u32 - 1
    }
    /// A triangle, wound so that its normal points out of the head.
    fn tri(&mut self, a: u32, b: u32, c: u32) {
        let (pa, pb, pc) = (self.v[a as usize].position(), self.v[b as usize].position(), self.v[c as usize].position());
        let n = (pb - pa).cross(&(pc - pa));
        let centre = self.v[a as usize];
        if n.dot(&normal(centre.phi, centre.theta)) >= 0.0 { self.tris.push([a, b, c]) } else { self.tris.push([a, c, b]) }
    }
    /// A quad strip between two rows of vertices.
    fn strip(&mut self, lower: &[u32], upper: &[u32]) {
        for k in 0..lower.len().min(upper.len()) - 1 {
            self.tri(lower[k], lower[k + 1], upper[k + 1]);
            self.tri(lower[k], upper[k + 1], upper[k]);
        }
    }
    /// A grid of `cols x rows` vertices from `f(u, v)` (both in [0, 1]).
    fn grid(&mut self, cols: usize, rows: usize, f: impl Fn(f64, f64) -> V) -> Vec<Vec<u32>> {
        let mut idx = Vec::new();
        for j in 0..rows {
            let row: Vec<u32> = (0..cols).map(|i| self.push(f(i as f64 / (cols - 1) as f64, j as f64 / (rows - 1) as f64))).collect();
            idx.push(row);
        }
        for j in 0..rows - 1 {
            let (a, b) = (idx[j].clone(), idx[j + 1].clone());
            self.strip(&a, &b);
        }
        idx
    }
    /// A ring of `rings x segments` vertices around `(phi, theta)`, radii
    /// `r_phi`, `r_theta` (degrees), from `inner` of the radius to all of
    /// it: a disc with a hole.
    #[allow(clippy::too_many_arguments)]
    fn annulus(&mut self, c: (f64, f64), r: (f64, f64), inner: f64, rings: usize, segments: usize, off: f64, kind: Kind) {
        let mut idx: Vec<Vec<u32>> = Vec::new();
        for j in 0..rings {
            let s = inner + (1.0 - inner) * j as f64 / (rings - 1) as f64;
            let ring = (0..segments)
                .map(|i| {
                    let a = std::f64::consts::TAU * i as f64 / segments as f64;
                    self.push(V::on(c.0 + s * r.0 * a.cos(), c.1 + s * r.1 * a.sin(), off, kind))
                })
                .collect();
            idx.push(ring);
        }
        for j in 0..rings - 1 {
            for i in 0..segments {
                let i1 = (i + 1) % segments;
                let (a, b, c2, d) = (idx[j][i], idx[j][i1], idx[j + 1][i1], idx[j + 1][i]);
                self.tri(a, b, c2);
                self.tri(a, c2, d);
            }
        }
    }
    /// A small closed solid (a squashed UV sphere of `radius`) centred on
    /// the head's point `(phi, theta)` lifted `off` out of the skin.
    fn solid(&mut self, phi: f64, theta: f64, off: f64, radius: (f64, f64), kind: Kind) {
        let (rings, segs) = (5, 8);
        let top = self.push(V { solid: Some(Vec3::new(0.0, radius.1, 0.0)), ..V::on(phi, theta, off, kind) });
        let mut idx: Vec<Vec<u32>> = Vec::new();
        for j in 1..rings {
            let a = std::f64::consts::PI * j as f64 / rings as f64;
            let ring = (0..segs)
                .map(|i| {
                    let b = std::f64::consts::TAU * i as f64 / segs as f64;
                    let local = Vec3::new(radius.0 * a.sin() * b.cos(), radius.1 * a.cos(), radius.0 * a.sin() * b.sin());
                    self.push(V { solid: Some(local), ..V::on(phi, theta, off, kind) })
                })
                .collect();
            idx.push(ring);
        }
        let bottom = self.push(V { solid: Some(Vec3::new(0.0, -radius.1, 0.0)), ..V::on(phi, theta, off, kind) });
        // Wound by hand: outward from the solid's own centre.
        let out = |a: u32, b: u32, c: u32, tris: &mut Vec<[u32; 3]>| {
            let (pa, pb, pc) = (self.v[a as usize].solid.unwrap(), self.v[b as usize].solid.unwrap(), self.v[c as usize].solid.unwrap());
            let n = (pb - pa).cross(&(pc - pa));
            if n.dot(&(pa + pb + pc)) >= 0.0 { tris.push([a, b, c]) } else { tris.push([a, c, b]) }
        };
        let mut tris = Vec::new();
        for i in 0..segs {
            let i1 = (i + 1) % segs;
            out(top, idx[0][i], idx[0][i1], &mut tris);
            out(bottom, idx[rings - 2][i1], idx[rings - 2][i], &mut tris);
            for j in 0..rings - 2 {
                out(idx[j][i], idx[j + 1][i], idx[j + 1][i1], &mut tris);
                out(idx[j][i], idx[j + 1][i1], idx[j][i1], &mut tris);
            }
        }
        self.tris.extend(tris);
    }
}

/// Sinusoidal (equal-area) map coordinates of `(phi, theta)`, and back.
fn to_map(phi: f64, theta: f64) -> (f64, f64) {
    (phi * theta.to_radians().cos(), theta)
}
fn from_map(x: f64, y: f64) -> (f64, f64) {
    let c = y.to_radians().cos();
    (if c > 1e-9 { x / c } else { 0.0 }, y)
}

fn inside(poly: &[(f64, f64)], p: (f64, f64)) -> bool {
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a.1 > p.1) != (b.1 > p.1) && p.0 < a.0 + (p.1 - a.1) / (b.1 - a.1) * (b.0 - a.0) {
            inside = !inside;
        }
    }
    inside
}

/// An outline in (phi, theta): upper curve from one corner to the other,
/// then the lower curve back (corners once), `n_up` and `n_low` steps.
fn outline(
    corner0: f64,
    corner1: f64,
    upper: impl Fn(f64) -> f64,
    lower: impl Fn(f64) -> f64,
    n_up: usize,
    n_low: usize,
) -> Vec<(f64, f64)> {
    let phi = |t: f64| corner0 + (corner1 - corner0) * t;
    let mut pts: Vec<(f64, f64)> = (0..=n_up).map(|k| k as f64 / n_up as f64).map(|t| (phi(t), upper(t))).collect();
    pts.extend((1..n_low).rev().map(|k| k as f64 / n_low as f64).map(|t| (phi(t), lower(t))));
    pts
}

/// The face skin: the front of the head triangulated around the feature
/// outlines; `holes` are cut out, `lines` (closed or open) are kept as
/// edges of the mesh. Returns each outline's and line's vertices.
fn face_skin(b: &mut Build, holes: &[Vec<(f64, f64)>], lines: &[(Vec<(f64, f64)>, bool)], max_area: f64) -> (Vec<Vec<u32>>, Vec<Vec<u32>>) {
    let mut cdt: ConstrainedDelaunayTriangulation<Point2<f64>> = ConstrainedDelaunayTriangulation::new();
    // The domain: from the chin's tip (latitude -90) up the jaw to below
    // the ears, up the sides (longitude ±100) to the forehead (latitude 72).
    let mut boundary: Vec<(f64, f64)> = Vec::new();
    let (side, top, jaw) = (100.0, 72.0, -55.0);
    for k in 0..=20 {
        let t = k as f64 / 20.0;
        boundary.push((-side + 2.0 * side * t, top));
    }
    for k in 1..=24 {
        boundary.push((side, top + (jaw - top) * k as f64 / 24.0));
    }
    for k in 1..12 {
        let t = k as f64 / 12.0;
        boundary.push((side * (1.0 - t), jaw + (-90.0 - jaw) * t));
    }
    boundary.push((0.0, -90.0));
    for k in 1..12 {
        let t = 1.0 - k as f64 / 12.0;
        boundary.push((-side * (1.0 - t), jaw + (-90.0 - jaw) * t));
    }
    for k in 0..24 {
        boundary.push((-side, jaw + (top - jaw) * k as f64 / 24.0));
    }
    let insert_loop = |cdt: &mut ConstrainedDelaunayTriangulation<Point2<f64>>, pts: &[(f64, f64)], closed: bool| {
        let hs: Vec<_> = pts
            .iter()
            .map(|&(p, t)| {
                let (x, y) = to_map(p, t);
                cdt.insert(Point2::new(x, y)).expect("finite point")
            })
            .collect();
        let segs = if closed { hs.len() } else { hs.len() - 1 };
        for k in 0..segs {
            cdt.add_constraint(hs[k], hs[(k + 1) % hs.len()]);
        }
        hs
    };
    insert_loop(&mut cdt, &boundary, true);
    let hole_handles: Vec<_> = holes.iter().map(|h| insert_loop(&mut cdt, h, true)).collect();
    let line_handles: Vec<_> = lines.iter().map(|(l, closed)| insert_loop(&mut cdt, l, *closed)).collect();
    let params = RefinementParameters::<f64>::new()
        .keep_constraint_edges()
        .with_max_allowed_area(max_area)
        .with_angle_limit(AngleLimit::from_deg(25.0))
        .with_max_additional_vertices(20_000);
    cdt.refine(params);
    let map_poly = |pts: &[(f64, f64)]| -> Vec<(f64, f64)> { pts.iter().map(|&(p, t)| to_map(p, t)).collect() };
    let domain = map_poly(&boundary);
    let hole_polys: Vec<Vec<(f64, f64)>> = holes.iter().map(|h| map_poly(h)).collect();
    let mut index = vec![u32::MAX; cdt.num_vertices()];
    let first = b.v.len() as u32;
    let mut faces = Vec::new();
    for f in cdt.inner_faces() {
        let vs = f.vertices();
        let c = vs.iter().fold((0.0, 0.0), |a, v| (a.0 + v.position().x / 3.0, a.1 + v.position().y / 3.0));
        if !inside(&domain, c) || hole_polys.iter().any(|h| inside(h, c)) {
            continue;
        }
        faces.push(vs.map(|v| v.fix().index()));
    }
    // Vertices in order of first use by a kept face.
    let all: Vec<(f64, f64)> = cdt.vertices().map(|v| (v.position().x, v.position().y)).collect();
    for f in &faces {
        for &i in f {
            if index[i] == u32::MAX {
                let (phi, theta) = from_map(all[i].0, all[i].1);
                index[i] = b.push(V::on(phi, theta, 0.0, Kind::Skin));
            }
        }
    }
    let _ = first;
    for f in &faces {
        let [a, c, d] = f.map(|i| index[i]);
        b.tri(a, c, d);
    }
    let ids = |hs: &Vec<spade::handles::FixedVertexHandle>| hs.iter().map(|h| index[h.index()]).collect::<Vec<u32>>();
    (hole_handles.iter().map(ids).collect(), line_handles.iter().map(ids).collect())
}

fn eye_outline(e: Eye, n_up: usize, n_low: usize) -> Vec<(f64, f64)> {
    outline(e.phi(0.0), e.phi(1.0), |t| e.upper(t), |t| e.lower(t), n_up, n_low)
}

fn mouth_outline(n: usize) -> Vec<(f64, f64)> {
    outline(
        -MOUTH_HALF,
        MOUTH_HALF,
        |t| mouth_line(-MOUTH_HALF + 2.0 * MOUTH_HALF * t) + mouth_open(-MOUTH_HALF + 2.0 * MOUTH_HALF * t),
        |t| mouth_line(-MOUTH_HALF + 2.0 * MOUTH_HALF * t) - mouth_open(-MOUTH_HALF + 2.0 * MOUTH_HALF * t),
        n,
        n,
    )
}

/// Builds the head's mesh (see the module docs).
fn build(style: Style) -> Build {
    let mut b = Build { v: Vec::new(), tris: Vec::new(), parts: Vec::new(), landmarks: BTreeMap::new() };
    let eyes = [Eye { side: 1.0 }, Eye { side: -1.0 }];
    b.begin("Face");
    let (n_up, n_low, n_mouth, area) = match style {
        Style::Parts => (20, 16, 14, 3.2),
        Style::Painted => (5, 4, 3, 32.0),
    };
    let eye_loops: Vec<Vec<(f64, f64)>> = eyes.iter().map(|&e| eye_outline(e, n_up, n_low)).collect();
    let mouth = mouth_outline(n_mouth);
    let brow_line = |side: f64, n: usize| -> Vec<(f64, f64)> {
        (0..=n).map(|k| k as f64 / n as f64).map(|t| (brow_phi(side, t), brow_theta(t))).collect()
    };
    let (eye_ids, mouth_ids, brow_ids) = match style {
        Style::Parts => {
            let mut holes = eye_loops.clone();
            holes.push(mouth.clone());
            let (h, _) = face_skin(&mut b, &holes, &[], area);
            (vec![h[0].clone(), h[1].clone()], h[2].clone(), Vec::new())
        }
        Style::Painted => {
            let lines = vec![
                (eye_loops[0].clone(), true),
                (eye_loops[1].clone(), true),
                (mouth.clone(), true),
                (brow_line(1.0, 4), false),
                (brow_line(-1.0, 4), false),
            ];
            let (_, l) = face_skin(&mut b, &[], &lines, area);
            (vec![l[0].clone(), l[1].clone()], l[2].clone(), vec![l[3].clone(), l[4].clone()])
        }
    };
    // Accessories of the face primitive, not joined to the skin.
    for s in [1.0, -1.0] {
        b.solid(s * 58.0, 50.0, 2.2, (1.3, 1.3), Kind::HairBall);
    }
    for s in [1.0, -1.0] {
        b.grid(5, 3, |u, v| V::on(s * (22.0 + 14.0 * u), -24.0 + 5.0 * v, 0.03, Kind::Blush));
    }
    for s in [1.0, -1.0] {
        b.solid(s * 97.0, -24.0, 0.6, (0.45, 0.7), Kind::Earring);
    }
    b.end();
    let corner = |phi: f64| {
        *mouth_ids.iter().min_by(|&&a, &&c| (b.v[a as usize].phi - phi).abs().total_cmp(&(b.v[c as usize].phi - phi).abs())).unwrap()
    };
    let corners = vec![corner(MOUTH_HALF), corner(-MOUTH_HALF)];
    b.landmarks.insert("mouth".into(), LandmarkSet { vertices: mouth_ids.clone(), closed: true, corners });
    b.landmarks.insert("eye_l".into(), LandmarkSet { vertices: eye_ids[0].clone(), closed: true, corners: Vec::new() });
    b.landmarks.insert("eye_r".into(), LandmarkSet { vertices: eye_ids[1].clone(), closed: true, corners: Vec::new() });
    if style == Style::Painted {
        b.landmarks.insert("brow_l".into(), LandmarkSet { vertices: brow_ids[0].clone(), closed: false, corners: Vec::new() });
        b.landmarks.insert("brow_r".into(), LandmarkSet { vertices: brow_ids[1].clone(), closed: false, corners: Vec::new() });
        hair(&mut b);
        return b;
    }
    // The upper-lid line and its lashes, just in front of the lid.
    b.begin("FaceEyeline");
    for e in eyes {
        let n = 22;
        let at = |k: usize| k as f64 / n as f64 * 1.1;
        let wing = |t: f64| if t > 1.0 { 1.6 * (t - 1.0) / 0.1 } else { 0.0 };
        let lower: Vec<u32> = (0..=n).map(&at).map(|t| b.push(V::on(e.phi(t), e.upper(t) + 0.15 + wing(t), 0.05, Kind::Eyeline))).collect();
        let upper: Vec<u32> = (0..=n)
            .map(at)
            .map(|t| {
                let w = 0.5 + 1.3 * (std::f64::consts::PI * t.min(1.0)).sin().powf(0.5);
                b.push(V::on(e.phi(t), e.upper(t) + 0.15 + wing(t) + w, 0.05, Kind::Eyeline))
            })
            .collect();
        b.strip(&lower, &upper);
    }
    b.end();
    b.begin("FaceEyelash");
    for e in eyes {
        for t0 in [0.55, 0.7, 0.83] {
            let rows: Vec<Vec<u32>> = (0..3)
                .map(|j| {
                    let r = j as f64 / 2.0;
                    (0..2)
                        .map(|i| {
                            let t = t0 + 0.04 * i as f64 + 0.05 * r;
                            let w = 0.5 + 1.3 * (std::f64::consts::PI * t.min(1.0)).sin().powf(0.5);
                            b.push(V::on(e.phi(t), e.upper(t.min(1.0)) + 0.15 + w + 2.2 * r, 0.07, Kind::Lash))
                        })
                        .collect()
                })
                .collect();
            for j in 0..2 {
                let (lo, hi) = (rows[j].clone(), rows[j + 1].clone());
                b.strip(&lo, &hi);
            }
        }
    }
    b.end();
    b.begin("EyeWhite");
    for e in eyes {
        let (p0, p1) = (e.phi(-0.08), e.phi(1.08));
        b.grid(12, 8, |u, v| V::on(p0 + (p1 - p0) * u, EYE_THETA - 9.0 + 21.0 * v, -0.45, Kind::White));
    }
    b.end();
    b.begin("EyeIris");
    for e in eyes {
        b.annulus(e.centre(), (7.0, 8.5), 0.35, 3, 16, -0.32, Kind::Iris);
    }
    b.end();
    b.begin("EyeHighlight");
    for e in eyes {
        let (cp, ct) = e.centre();
        b.annulus((cp - e.side * 2.5, ct + 4.0), (2.2, 2.4), 0.45, 2, 10, -0.28, Kind::Highlight);
    }
    b.end();
    b.begin("FaceBrow");
    for (side, name) in [(1.0, "brow_l"), (-1.0, "brow_r")] {
        let n = 15;
        let rows: Vec<Vec<u32>> = [1.0, 0.0, -1.0]
            .iter()
            .map(|&r| {
                (0..=n)
                    .map(|k| {
                        let t = k as f64 / n as f64;
                        b.push(V::on(brow_phi(side, t), brow_theta(t) + r * brow_half_width(t), 0.06, Kind::Brow))
                    })
                    .collect()
            })
            .collect();
        b.strip(&rows[1], &rows[0]);
        b.strip(&rows[2], &rows[1]);
        b.landmarks.insert(name.into(), LandmarkSet { vertices: rows[1].clone(), closed: false, corners: Vec::new() });
    }
    b.end();
    b.begin("FaceMouth");
    b.grid(8, 6, |u, v| V::on(-11.0 + 22.0 * u, MOUTH_THETA - 9.0 + 11.5 * v, -0.45, Kind::MouthInside));
    b.end();
    hair(&mut b);
    b
}

/// Hair, last: a cap and a fringe whose strands hang over the brows.
fn hair(b: &mut Build) {
    b.begin("Hair");
    let segs = 40;
    let rows: Vec<Vec<u32>> = (0..6)
        .map(|j| {
            let theta = 35.0 + 11.0 * j as f64;
            (0..segs).map(|i| b.push(V::on(-180.0 + 360.0 * i as f64 / segs as f64, theta, 1.0, Kind::Hair))).collect()
        })
        .collect();
    let pole = b.push(V::on(0.0, 89.9, 1.0, Kind::Hair));
    for j in 0..5 {
        for i in 0..segs {
            let i1 = (i + 1) % segs;
            let (a, c, d, e) = (rows[j][i], rows[j][i1], rows[j + 1][i1], rows[j + 1][i]);
            b.tri(a, c, d);
            b.tri(a, d, e);
        }
    }
    for i in 0..segs {
        b.tri(rows[5][i], rows[5][(i + 1) % segs], pole);
    }
    for k in 0..9 {
        let phi0 = -44.0 + 11.0 * k as f64;
        let end = EYE_THETA + 14.0 - 3.0 * ((k % 3) as f64);
        b.grid(3, 6, |u, v| {
            let theta = 46.0 + (end - 46.0) * v;
            let width = 10.0 * (1.0 - 0.6 * v);
            V::on(phi0 + width * (u - 0.5), theta, 0.9 + 0.2 * v, Kind::Hair)
        });
    }
    b.end();
}

/// A shape's motion of one vertex: (dphi, dtheta, doff) on the head, and
/// any motion of its own in space.
type Motion = (f64, f64, f64);

/// The lid motion of a closing eye, to latitude `meet(t)` (both lids).
fn close_to(v: &V, e: Eye, meet: impl Fn(f64) -> f64, lower_too: bool) -> Motion {
    if v.phi * e.side <= 0.0 || !matches!(v.kind, Kind::Skin | Kind::Eyeline | Kind::Lash) {
        return (0.0, 0.0, 0.0);
    }
    let t = e.t_of(v.phi);
    let lat = e.lateral(v.phi);
    if lat == 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let (up, low, m) = (e.upper(t), e.lower(t), meet(t.clamp(0.0, 1.0)));
    let middle = 0.5 * (up + low);
    if v.theta >= middle {
        let w = 1.0 - smoothstep(0.0, 9.0, v.theta - up);
        let w = if v.kind == Kind::Skin { w } else { 1.0 };
        (0.0, (m - up) * w * lat, 0.0)
    } else if lower_too {
        let w = 1.0 - smoothstep(0.0, 5.0, low - v.theta);
        (0.0, (m - low) * w * lat, 0.0)
    } else {
        (0.0, 0.0, 0.0)
    }
}

fn blink(v: &V, e: Eye) -> Motion {
    close_to(v, e, |t| e.lower(t) + 0.2 * (e.upper(t) - e.lower(t)), true)
}

/// The happy closed eye: both lids to an arc bowed upward (`^`).
fn eye_joy(v: &V, e: Eye) -> Motion {
    close_to(v, e, |t| e.lower(t) + 0.3 * (e.upper(t) - e.lower(t)) + 2.5 * (std::f64::consts::PI * t).sin(), true)
}

fn eye_wide(v: &V, e: Eye) -> Motion {
    close_to(v, e, |t| e.upper(t) + 0.25 * (e.upper(t) - e.lower(t)), false)
}

/// How much of a brow motion a vertex takes: all of it on the brow strip,
/// 40 % on the skin around it.
fn brow_share(v: &V) -> f64 {
    match v.kind {
        Kind::Brow => 1.0,
        Kind::Skin => 0.4,
        _ => 0.0,
    }
}

/// A brow motion around brow parameter `t0` (all along it with `t0 = None`).
fn brow_move(v: &V, side: f64, t0: Option<f64>, dphi: f64, dtheta: f64) -> Motion {
    let share = brow_share(v);
    if share == 0.0 || v.phi * side <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let t = (side * v.phi - 8.0) / 32.0;
    let along = match t0 {
        Some(t0) => gauss((t - t0) / 0.45),
        None => 1.0 - smoothstep(0.0, 0.3, (-t).max(t - 1.0)),
    };
    let across = gauss((v.theta - brow_theta(t.clamp(0.0, 1.0))) / 7.0);
    let w = share * along * across;
    (side * dphi * w, dtheta * w, 0.0)
}

/// The jaw's share of a vertex (1 below the mouth, 0 above, fading out
/// across the face and toward the ears).
fn jaw_share(v: &V) -> f64 {
    match v.kind {
        Kind::Skin => {}
        Kind::MouthInside => return 0.5,
        _ => return 0.0,
    }
    let inside = v.phi.abs() <= MOUTH_HALF;
    let line = mouth_line(v.phi);
    let half = if inside { mouth_open(v.phi).max(1e-3) } else { 0.4 + 0.3 * (v.phi.abs() - MOUTH_HALF) };
    let below = 1.0 - smoothstep(line - half, line + half, v.theta);
    let lateral = 1.0 - smoothstep(14.0, 48.0, v.phi.abs());
    below * lateral
}

/// A painted mouth opened: the lower lip's line and the skin just below it
/// down by `amount` degrees, the upper lip's up by a third of it, nothing
/// beyond a ring or two (a low-poly avatar's `a`).
fn painted_open(v: &V, amount: f64) -> Motion {
    if v.kind != Kind::Skin {
        return (0.0, 0.0, 0.0);
    }
    let line = mouth_line(v.phi);
    let near = gauss((v.theta - line) / 5.0) * (1.0 - smoothstep(MOUTH_HALF - 2.0, MOUTH_HALF + 5.0, v.phi.abs()));
    let inside = v.phi.abs() <= MOUTH_HALF;
    let half = if inside { mouth_open(v.phi).max(1e-3) } else { 0.4 + 0.3 * (v.phi.abs() - MOUTH_HALF) };
    let below = 1.0 - smoothstep(line - half, line + half, v.theta);
    (0.0, amount * near * (-below + (1.0 - below) / 3.0), 0.0)
}

/// A mouth motion near the corner on `side`.
fn corner(v: &V, side: f64, dphi: f64, dtheta: f64) -> Motion {
    if !matches!(v.kind, Kind::Skin | Kind::MouthInside) {
        return (0.0, 0.0, 0.0);
    }
    let w = gauss((v.phi - side * MOUTH_HALF) / 6.0) * gauss((v.theta - MOUTH_THETA - 0.5) / 5.5);
    (side * dphi * w, dtheta * w, 0.0)
}

fn around_mouth(v: &V) -> f64 {
    if !matches!(v.kind, Kind::Skin | Kind::MouthInside) {
        return 0.0;
    }
    gauss(v.phi / 13.0) * gauss((v.theta - MOUTH_THETA) / 7.0)
}

/// The shapes' target positions by name, from the motions above.
struct Shapes<'a> {
    v: &'a [V],
    neutral: &'a [Vec3],
}

impl Shapes<'_> {
    fn field(&self, f: impl Fn(&V) -> Motion) -> Vec<Vec3> {
        self.v
            .iter()
            .map(|v| {
                let (a, b, c) = f(v);
                if a == 0.0 && b == 0.0 && c == 0.0 { v.position() } else { v.moved(a, b, c) }
            })
            .collect()
    }
    /// The jaw: the lower face turned about a hinge below the ears.
    fn jaw(&self, angle: f64) -> Vec<Vec3> {
        let pivot = Vec3::new(0.0, 0.5, -3.5);
        self.v
            .iter()
            .zip(self.neutral)
            .map(|(v, p)| {
                let w = jaw_share(v);
                if w == 0.0 {
                    return *p;
                }
                let r = sketchface_core::nalgebra::Rotation3::from_axis_angle(&Vec3::x_axis(), (angle * w).to_radians());
                pivot + r * (p - pivot)
            })
            .collect()
    }
    /// Each vertex of `kind` moved to its part's centre (a shrink to nothing).
    fn shrink(&self, kinds: &[Kind]) -> Vec<Vec3> {
        // Parts of one kind are the connected pieces: group by side (sign
        // of longitude).
        let mut centre = std::collections::HashMap::new();
        for (v, p) in self.v.iter().zip(self.neutral) {
            if kinds.contains(&v.kind) {
                let e = centre.entry((v.kind as u8, v.phi > 0.0)).or_insert((Vec3::zeros(), 0.0));
                e.0 += p;
                e.1 += 1.0;
            }
        }
        self.v
            .iter()
            .zip(self.neutral)
            .map(|(v, p)| match centre.get(&(v.kind as u8, v.phi > 0.0)) {
                Some((c, n)) if kinds.contains(&v.kind) => c / *n,
                _ => *p,
            })
            .collect()
    }
    fn translate(&self, kinds: &[Kind], by: Vec3) -> Vec<Vec3> {
        self.v.iter().zip(self.neutral).map(|(v, p)| if kinds.contains(&v.kind) { p + by } else { *p }).collect()
    }
}

/// `sum_k w_k (target_k - neutral)` added to the neutral.
fn mix(neutral: &[Vec3], parts: &[(&[Vec3], f64)]) -> Vec<Vec3> {
    let mut out = neutral.to_vec();
    for (t, w) in parts {
        for (o, (a, n)) in out.iter_mut().zip(t.iter().zip(neutral)) {
            *o += (a - n) * *w;
        }
    }
    out
}

/// Every shape of the style, as (name, target positions).
fn shapes(b: &Build, neutral: &[Vec3], style: Style) -> Vec<(String, Vec<Vec3>)> {
    let s = Shapes { v: &b.v, neutral };
    let [el, er] = [Eye { side: 1.0 }, Eye { side: -1.0 }];
    let blink_l = s.field(|v| blink(v, el));
    let blink_r = s.field(|v| blink(v, er));
    let joy_l = s.field(|v| eye_joy(v, el));
    let joy_r = s.field(|v| eye_joy(v, er));
    let wide_l = s.field(|v| eye_wide(v, el));
    let wide_r = s.field(|v| eye_wide(v, er));
    let jaw = s.jaw(10.0);
    let smile_l = s.field(|v| corner(v, 1.0, 1.2, 2.4));
    let smile_r = s.field(|v| corner(v, -1.0, 1.2, 2.4));
    let frown_l = s.field(|v| corner(v, 1.0, 0.3, -2.0));
    let frown_r = s.field(|v| corner(v, -1.0, 0.3, -2.0));
    let pucker = s.field(|v| {
        let w = around_mouth(v);
        (-0.35 * v.phi * w, 0.0, 0.35 * w)
    });
    let wide_mouth = s.field(|v| {
        let w = around_mouth(v);
        (0.25 * v.phi * w, 0.0, 0.0)
    });
    let upper_lip = s.field(|v| {
        let w = around_mouth(v) * smoothstep(MOUTH_THETA - 1.0, MOUTH_THETA + 1.0, v.theta);
        (0.0, 1.2 * w, 0.0)
    });
    let inner_up = s.field(|v| {
        let (a, b1, c) = brow_move(v, 1.0, Some(0.0), 0.0, 3.0);
        let (d, e, f) = brow_move(v, -1.0, Some(0.0), 0.0, 3.0);
        (a + d, b1 + e, c + f)
    });
    let outer_l = s.field(|v| brow_move(v, 1.0, Some(1.0), 0.0, 3.0));
    let outer_r = s.field(|v| brow_move(v, -1.0, Some(1.0), 0.0, 3.0));
    let down_l = s.field(|v| brow_move(v, 1.0, None, -0.8, -2.4));
    let down_r = s.field(|v| brow_move(v, -1.0, None, -0.8, -2.4));
    let n = neutral;
    let toggles = vec![
        ("HideHairBalls".to_owned(), s.shrink(&[Kind::HairBall])),
        ("HideBlush".to_owned(), s.shrink(&[Kind::Blush])),
        ("HdieEarRings".to_owned(), s.translate(&[Kind::Earring], Vec3::new(0.0, 0.0, -4.0))),
    ];
    if style == Style::Painted {
        let open = s.field(|v| painted_open(v, 3.0));
        let mut out: Vec<(String, Vec<Vec3>)> = vec![
            ("a".into(), open.clone()),
            ("i".into(), mix(n, &[(&smile_l, 0.5), (&smile_r, 0.5), (&wide_mouth, 0.8), (&open, 0.2)])),
            ("u".into(), mix(n, &[(&pucker, 1.0), (&open, 0.15)])),
            ("e".into(), mix(n, &[(&open, 0.5), (&wide_mouth, 0.6)])),
            ("o".into(), mix(n, &[(&open, 0.7), (&pucker, 0.6)])),
            ("blink".into(), mix(n, &[(&blink_l, 1.0), (&blink_r, 1.0)])),
            ("blink_l".into(), blink_l),
            ("blink_r".into(), blink_r),
            ("joy".into(), mix(n, &[(&joy_l, 1.0), (&joy_r, 1.0), (&smile_l, 1.0), (&smile_r, 1.0)])),
            ("angry".into(), mix(n, &[(&down_l, 1.0), (&down_r, 1.0), (&frown_l, 0.6), (&frown_r, 0.6)])),
            ("sorrow".into(), mix(n, &[(&inner_up, 1.0), (&frown_l, 0.8), (&frown_r, 0.8)])),
            ("fun".into(), mix(n, &[(&smile_l, 0.8), (&smile_r, 0.8), (&outer_l, 0.5), (&outer_r, 0.5)])),
        ];
        out.extend(toggles);
        return out;
    }
    let look = |dphi: f64, dtheta: f64| {
        s.field(|v| if matches!(v.kind, Kind::Iris | Kind::Highlight) { (dphi, dtheta, 0.0) } else { (0.0, 0.0, 0.0) })
    };
    let close_l = mix(n, &[(&blink_l, 1.0), (&down_l, 0.3), (&smile_l, 0.2)]);
    let close_r = mix(n, &[(&blink_r, 1.0), (&down_r, 0.3), (&smile_r, 0.2)]);
    let iris_hide = s.shrink(&[Kind::Iris]);
    let mth_joy = mix(n, &[(&smile_l, 1.0), (&smile_r, 1.0), (&jaw, 0.3)]);
    let mth_a = mix(n, &[(&jaw, 1.0), (&upper_lip, 0.8), (&wide_mouth, 0.3)]);
    let mth_o = mix(n, &[(&jaw, 0.7), (&pucker, 0.6)]);
    let eye_surprised = mix(n, &[(&wide_l, 1.0), (&wide_r, 1.0), (&iris_hide, 0.12)]);
    let brw_surprised = mix(n, &[(&inner_up, 1.0), (&outer_l, 1.0), (&outer_r, 1.0)]);
    let brw_angry = mix(n, &[(&down_l, 1.0), (&down_r, 1.0)]);
    let mut out: Vec<(String, Vec<Vec3>)> = vec![
        ("eyeBlinkLeft".into(), blink_l.clone()),
        ("eyeBlinkRight".into(), blink_r.clone()),
        ("eyeWideLeft".into(), wide_l.clone()),
        ("eyeWideRight".into(), wide_r.clone()),
        ("eyeLookUpLeft".into(), look(0.0, 3.0)),
        ("eyeLookDownLeft".into(), look(0.0, -3.0)),
        ("jawOpen".into(), jaw.clone()),
        ("mouthSmileLeft".into(), smile_l.clone()),
        ("mouthSmileRight".into(), smile_r.clone()),
        ("mouthFrownLeft".into(), frown_l.clone()),
        ("mouthFrownRight".into(), frown_r.clone()),
        ("mouthPucker".into(), pucker.clone()),
        (
            "mouthStretchLeft".into(),
            s.field(|v| {
                if v.phi > 0.0 {
                    let w = around_mouth(v);
                    (0.25 * v.phi * w, -0.5 * w, 0.0)
                } else {
                    (0.0, 0.0, 0.0)
                }
            }),
        ),
        (
            "mouthStretchRight".into(),
            s.field(|v| {
                if v.phi < 0.0 {
                    let w = around_mouth(v);
                    (0.25 * v.phi * w, -0.5 * w, 0.0)
                } else {
                    (0.0, 0.0, 0.0)
                }
            }),
        ),
        ("browInnerUp".into(), inner_up.clone()),
        ("browOuterUpLeft".into(), outer_l.clone()),
        ("browOuterUpRight".into(), outer_r.clone()),
        ("browDownLeft".into(), down_l.clone()),
        ("browDownRight".into(), down_r.clone()),
        ("Fcl_ALL_Joy".into(), mix(n, &[(&joy_l, 1.0), (&joy_r, 1.0), (&mth_joy, 1.0), (&inner_up, 0.3)])),
        ("Fcl_ALL_Angry".into(), mix(n, &[(&brw_angry, 1.0), (&frown_l, 0.6), (&frown_r, 0.6)])),
        ("Fcl_ALL_Surprised".into(), mix(n, &[(&brw_surprised, 1.0), (&eye_surprised, 1.0), (&mth_o, 0.6)])),
        ("Fcl_BRW_Angry".into(), brw_angry),
        ("Fcl_BRW_Surprised".into(), brw_surprised),
        ("Fcl_BRW_Sorrow".into(), mix(n, &[(&inner_up, 1.0), (&down_l, 0.4), (&down_r, 0.4)])),
        ("Fcl_EYE_Close".into(), mix(n, &[(&blink_l, 1.0), (&blink_r, 1.0)])),
        ("Fcl_EYE_Close_L".into(), close_l),
        ("Fcl_EYE_Close_R".into(), close_r),
        ("Fcl_EYE_Joy_L".into(), joy_l),
        ("Fcl_EYE_Joy_R".into(), joy_r),
        ("Fcl_EYE_Surprised".into(), eye_surprised),
        ("Fcl_EYE_Iris_Hide".into(), iris_hide),
        ("Fcl_EYE_Highlight_Hide".into(), s.shrink(&[Kind::Highlight])),
        ("Fcl_MTH_A".into(), mth_a),
        ("Fcl_MTH_I".into(), mix(n, &[(&smile_l, 0.5), (&smile_r, 0.5), (&wide_mouth, 0.8), (&jaw, 0.2)])),
        ("Fcl_MTH_U".into(), mix(n, &[(&pucker, 1.0), (&jaw, 0.15)])),
        ("Fcl_MTH_E".into(), mix(n, &[(&jaw, 0.5), (&wide_mouth, 0.6)])),
        ("Fcl_MTH_O".into(), mth_o),
        ("Fcl_MTH_Joy".into(), mth_joy),
    ];
    out.extend(toggles);
    out
}

fn rig_of(style: Style, name: &str) -> Result<Rig> {
    let b = build(style);
    let neutral_positions: Vec<Vec3> = b.v.iter().map(V::position).collect();
    let n = neutral_positions.len();
    let topology = Arc::new(Topology::from_triangles(name, n, &b.tris)?);
    let neutral = Mesh::new(name, neutral_positions.clone(), topology)?;
    let epsilon = sketchface_core::rig::default_delta_epsilon(&neutral);
    let shapes: Vec<Shape> = shapes(&b, &neutral_positions, style)
        .into_iter()
        .map(|(name, target)| Shape::from_target(name, &neutral_positions, &target, epsilon))
        .collect();
    let mut skin: Vec<u32> = (0..n as u32).filter(|&v| matches!(b.v[v as usize].kind, Kind::Skin | Kind::Brow)).collect();
    skin.sort_unstable();
    let mut groups = BTreeMap::new();
    groups.insert("skin".to_owned(), skin.clone());
    groups.insert("face".to_owned(), skin);
    let parts = b.parts.clone();
    Ok(Rig::new(name, neutral, shapes, b.landmarks, groups)?
        .with_unit(sketchface_core::LengthUnit::Centimetre, sketchface_core::UnitSource::Declared)
        .with_parts(parts, Vec::new()))
}

/// The toon head (see the module docs; deterministic, a fraction of a second).
///
/// # Errors
/// Never in a released build (the construction is checked by tests).
pub fn toon_rig() -> Result<Rig> {
    rig_of(Style::Parts, TOON)
}

/// The low-poly toon head with painted eyes, brows and mouth.
///
/// # Errors
/// As [`toon_rig`].
pub fn toon_lowpoly_rig() -> Result<Rig> {
    rig_of(Style::Painted, TOON_LOWPOLY)
}

/// A camera framing the toon heads from the front: perspective, eye (0,
/// -1, 62), target (0, -1, 0), 25 degrees, 1024 x 1024 pixels.
pub fn toon_camera() -> Camera {
    Camera {
        eye: Vec3::new(0.0, -1.0, 62.0),
        target: Vec3::new(0.0, -1.0, 0.0),
        up: Vec3::y(),
        projection: Projection::Perspective { fov_y_degrees: 25.0 },
        width: 1024,
        height: 1024,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parts_of(rig: &Rig) -> Vec<u32> {
        sketchface_core::units::parts(&rig.neutral)
    }

    #[test]
    fn the_toon_head_is_made_of_the_parts_vroid_makes_and_its_lines_lie_on_them() {
        let rig = toon_rig().unwrap();
        let names: Vec<&str> = rig.parts.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["Face", "FaceEyeline", "FaceEyelash", "EyeWhite", "EyeIris", "EyeHighlight", "FaceBrow", "FaceMouth", "Hair"]);
        let n = rig.vertex_count();
        assert!((4000..9000).contains(&n), "{n} vertices");
        assert_eq!(rig.parts.iter().map(|p| p.count as usize).sum::<usize>(), n);
        // Every triangle lies in one part, and every vertex is used.
        let part_of = |v: u32| rig.parts.iter().position(|p| (p.first..p.first + p.count).contains(&v)).unwrap();
        let mut used = vec![false; n];
        for t in rig.neutral.topology.triangles() {
            assert!(t.iter().all(|&v| part_of(v) == part_of(t[0])), "{t:?} crosses parts");
            for &v in t {
                used[v as usize] = true;
            }
        }
        assert!(used.iter().all(|&u| u));
        // Each edge is used at most twice, by faces wound against each other.
        let mut directed = std::collections::HashSet::new();
        for t in rig.neutral.topology.triangles() {
            for k in 0..3 {
                assert!(directed.insert((t[k], t[(k + 1) % 3])), "edge {:?} twice the same way", (t[k], t[(k + 1) % 3]));
            }
        }
        // The lines: the eye and mouth outlines are holes of the skin (each
        // edge on one triangle), on their own side; the brows the middle
        // rows of the brow strips.
        let label = parts_of(&rig);
        let skin = label[0];
        let p = &rig.neutral.positions;
        for (name, side) in [("eye_l", 1.0), ("eye_r", -1.0), ("mouth", 0.0), ("brow_l", 1.0), ("brow_r", -1.0)] {
            let set = &rig.landmarks[name];
            let x = set.vertices.iter().map(|&v| p[v as usize].x).sum::<f64>() / set.vertices.len() as f64;
            assert!(if side == 0.0 { x.abs() < 0.05 } else { x * side > 2.0 }, "{name} at x = {x}");
            if name.starts_with("brow") {
                assert!(set.vertices.iter().all(|&v| part_of(v) == 6), "{name} off the brow strip");
                continue;
            }
            assert!(set.vertices.iter().all(|&v| label[v as usize] == skin), "{name} off the skin");
            let m = set.vertices.len();
            for k in 0..m {
                let (a, b) = (set.vertices[k], set.vertices[(k + 1) % m]);
                let on = rig.neutral.topology.triangles().iter().filter(|t| t.contains(&a) && t.contains(&b)).count();
                assert_eq!(on, 1, "{name}: edge {a}-{b} is on {on} triangles, not a hole's edge");
            }
        }
        assert_eq!(rig.landmarks["mouth"].corners.len(), 2);
    }

    #[test]
    fn a_blink_closes_the_lid_over_the_painted_eye_and_the_toggles_are_found() {
        let rig = toon_rig().unwrap();
        let p = &rig.neutral.positions;
        let eye = &rig.landmarks["eye_l"];
        let k = rig.shape_index("eyeBlinkLeft").unwrap();
        let closed = rig.shape_positions(k);
        // The upper lid lands on the lower lid: the opening as the front
        // sees it shrinks to nothing.
        let area = |q: &[Vec3]| {
            let m = eye.vertices.len();
            (0..m)
                .map(|k| {
                    let (a, b) = (q[eye.vertices[k] as usize], q[eye.vertices[(k + 1) % m] as usize]);
                    a.x * b.y - b.x * a.y
                })
                .sum::<f64>()
                .abs()
                / 2.0
        };
        assert!(area(&closed) < 0.03 * area(p), "{} against {}", area(&closed), area(p));
        // The eye white, iris and highlight stay: the lid closes over them.
        let white = &rig.parts[3];
        assert!((white.first..white.first + white.count).all(|v| rig.shapes[k].delta(v as usize) == Vec3::zeros()));
        // The right eye does not move.
        assert!(rig.landmarks["eye_r"].vertices.iter().all(|&v| rig.shapes[k].delta(v as usize).norm() < 1e-6));
        let toggles: Vec<&str> = rig.toggles().iter().map(|t| rig.shapes[t.shape].name.as_str()).collect();
        assert_eq!(toggles, ["Fcl_EYE_Iris_Hide", "Fcl_EYE_Highlight_Hide", "HideHairBalls", "HideBlush", "HdieEarRings"]);
        // Toggles set neither the face size nor the scale: the face is the head.
        assert!((15.0..30.0).contains(&rig.face_size()), "{}", rig.face_size());
        let low = toon_lowpoly_rig().unwrap();
        let toggles: Vec<&str> = low.toggles().iter().map(|t| low.shapes[t.shape].name.as_str()).collect();
        assert_eq!(toggles, ["HideHairBalls", "HideBlush", "HdieEarRings"]);
        assert!((15.0..30.0).contains(&low.face_size()), "{}", low.face_size());
    }

    #[test]
    fn the_low_poly_head_paints_its_features_on_a_small_skin() {
        let rig = toon_lowpoly_rig().unwrap();
        let face = &rig.parts[0];
        assert!((500..800).contains(&face.count), "{} face vertices", face.count);
        assert_eq!(rig.shapes.len(), 15);
        // No opening: every edge of the lines is inside the skin (two triangles).
        for name in ["eye_l", "mouth"] {
            let set = &rig.landmarks[name];
            let m = set.vertices.len();
            for k in 0..m {
                let (a, b) = (set.vertices[k], set.vertices[(k + 1) % m]);
                let on = rig.neutral.topology.triangles().iter().filter(|t| t.contains(&a) && t.contains(&b)).count();
                assert_eq!(on, 2, "{name}: edge {a}-{b}");
            }
        }
        // `a` opens the painted mouth: the lower lip line moves down.
        let a = rig.shape_index("a").unwrap();
        let mouth = &rig.landmarks["mouth"];
        let moved = mouth.vertices.iter().filter(|&&v| rig.shapes[a].delta(v as usize).y < -0.05).count();
        assert!(moved >= 2, "{moved} mouth vertices move down");
        let f = rig.facing();
        assert_eq!((f.forward, f.up), (Vec3::z(), Vec3::y()));
    }
}
