//! The five chains of a rig it has never seen, in the order of trust:
//! holes' boundary loops (open eyes and mouth), then what the shapes do
//! (the vertices blink, jaw-open, smile and brow shapes move most), then
//! the geometry around what was found.

use sketchface_core::{Rig, Vec3};

use crate::names::{Action, Side};

/// The cosine of the widest angle between a vertex's normal and its view ray
/// for [`Scene::facing_ring`] to count it as facing the camera.
const FACING: f64 = 0.17;

/// A chain found for one region.
#[derive(Clone, Debug, PartialEq)]
pub struct FoundChain {
    /// `mouth`, `eye_l`, `eye_r`, `brow_l`, `brow_r`.
    pub region: String,
    /// The picks written into the script (walked along mesh edges on the skin).
    pub picks: Vec<u32>,
    pub closed: bool,
    /// The mouth corners (on the chain).
    pub corners: Vec<u32>,
    /// How it was found, for the script's comment.
    pub how: String,
    /// Whether it walks on the skin (else on the whole mesh).
    pub on_skin: bool,
}

/// A shape of the rig by what it does, with the side it acts on.
pub struct Cue<'a> {
    pub name: &'a str,
    pub shape: usize,
    pub action: Action,
    /// The side its name says (`None`: both, e.g. ARKit's `jawOpen`).
    pub side: Option<Side>,
}

/// The rig's shapes with a recognised action.
pub fn cues(rig: &Rig) -> Vec<Cue<'_>> {
    let mut cues: Vec<Cue<'_>> = rig
        .shapes
        .iter()
        .enumerate()
        .filter_map(|(k, s)| {
            let (stem, side) = crate::names::split_side(&s.name);
            crate::names::action(&stem).map(|action| Cue { name: &s.name, shape: k, action, side })
        })
        .collect();
    // VRM presets where no ARKit, ICT, Blender or FACS name tells the same.
    let vrm: Vec<Cue<'_>> = rig
        .shapes
        .iter()
        .enumerate()
        .filter_map(|(k, s)| {
            let (stem, side) = crate::names::split_side(&s.name);
            crate::names::vrm_action(&stem).map(|action| Cue { name: &s.name, shape: k, action, side })
        })
        .filter(|c| !cues.iter().any(|d| d.action == c.action))
        .collect();
    cues.extend(vrm);
    cues
}

/// The face's frame: the face looks toward +z with y up, so the
/// character's own left is +x of the face's centre line.
pub struct Frame {
    pub centre_x: f64,
    pub size: f64,
}

impl Frame {
    pub fn side_of(&self, p: &Vec3) -> Side {
        if p.x >= self.centre_x { Side::Left } else { Side::Right }
    }
    pub fn sign(side: Side) -> f64 {
        match side {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }
}

/// Everything the finders look at.
pub struct Scene<'a> {
    pub rig: &'a Rig,
    pub skin: &'a [bool],
    pub loops: &'a [Vec<u32>],
    /// Per loop: 0 for a hole of the mesh itself, 1 for a hole of what the
    /// camera sees (tried second).
    pub tiers: &'a [u8],
    pub frame: Frame,
    pub cues: Vec<Cue<'a>>,
    /// Where the front view looks from, and the vertex normals of the
    /// welded surface.
    pub view_from: Vec3,
    pub normals: Vec<Vec3>,
}

impl Scene<'_> {
    fn pos(&self, v: u32) -> Vec3 {
        self.rig.neutral.positions[v as usize]
    }

    /// The skin vertex a shape moves most on `side` (the character's), and
    /// its displacement; shapes whose name names the other side are skipped.
    fn peak(&self, action: Action, side: Side) -> Option<(u32, Vec3, &str)> {
        let mut best: Option<(u32, Vec3, &str, f64)> = None;
        for cue in self.cues.iter().filter(|c| c.action == action && c.side.is_none_or(|s| s == side)) {
            for (i, d) in self.rig.shapes[cue.shape].iter() {
                if !self.skin[i] || self.frame.side_of(&self.pos(i as u32)) != side {
                    continue;
                }
                let m = d.norm();
                if best.as_ref().is_none_or(|b| m > b.3) {
                    best = Some((i as u32, d, cue.name, m));
                }
            }
        }
        best.map(|(v, d, n, _)| (v, d, n))
    }

    fn loop_centre(&self, lp: &[u32]) -> Vec3 {
        lp.iter().map(|&v| self.pos(v)).sum::<Vec3>() / lp.len() as f64
    }

    fn loop_diameter(&self, lp: &[u32]) -> f64 {
        let pts: Vec<Vec3> = lp.iter().map(|&v| self.pos(v)).collect();
        let (lo, hi) = sketchface_core::mesh::bounds(&pts);
        (hi - lo).norm()
    }

    /// The ring just outside a hole's loop: per loop vertex, its skin
    /// neighbour off the loop farthest from the hole's centre (in order).
    fn outer_ring(&self, lp: &[u32]) -> Vec<u32> {
        let c = self.loop_centre(lp);
        let (off, nb) = self.rig.method_topology().vertex_neighbors();
        let mut ring: Vec<u32> = Vec::new();
        for &v in lp {
            let best = nb[off[v as usize] as usize..off[v as usize + 1] as usize]
                .iter()
                .copied()
                .filter(|u| self.skin[*u as usize] && !lp.contains(u))
                .max_by(|a, b| (self.pos(*a) - c).norm().total_cmp(&(self.pos(*b) - c).norm()));
            if let Some(u) = best {
                if ring.last() != Some(&u) && !ring.contains(&u) {
                    ring.push(u);
                }
            }
        }
        if ring.len() < 3 { lp.to_vec() } else { ring }
    }

    /// The first ring outward from a hole's loop that faces the camera (at
    /// least 80 % of its vertices within 60 degrees of the view ray): where
    /// the viewer sees the opening's outline, not the inner lip or lid that
    /// turns away into it (and which F1 cannot place in depth). At most 8
    /// rings out; the loop itself when it already faces the camera.
    fn facing_ring(&self, lp: &[u32]) -> Vec<u32> {
        let facing = |ring: &[u32]| {
            let ok = ring.iter().filter(|&&v| self.normals[v as usize].dot(&(self.view_from - self.pos(v)).normalize()) > FACING).count();
            5 * ok >= 4 * ring.len()
        };
        let mut ring = lp.to_vec();
        for _ in 0..8 {
            if facing(&ring) {
                break;
            }
            let next = self.outer_ring(&ring);
            if next == ring {
                break;
            }
            ring = next;
        }
        ring
    }

    fn mean_edge(&self, lp: &[u32]) -> f64 {
        let n = lp.len();
        (0..n).map(|k| (self.pos(lp[(k + 1) % n]) - self.pos(lp[k])).norm()).sum::<f64>() / n.max(1) as f64
    }

    fn distance_to_loop(&self, p: &Vec3, lp: &[u32]) -> f64 {
        lp.iter().map(|&v| (self.pos(v) - p).norm()).fold(f64::INFINITY, f64::min)
    }

    /// Holes small enough to be a feature (under a third of the face).
    fn feature_loops(&self, tier: u8) -> impl Iterator<Item = &Vec<u32>> {
        self.loops
            .iter()
            .zip(self.tiers)
            .filter(move |(l, t)| **t == tier && l.len() >= 6 && self.loop_diameter(l) < 0.33 * self.frame.size)
            .map(|(l, _)| l)
    }

    /// The skin vertex nearest a point, seen from the front (x, y), among
    /// those nearest the viewer.
    fn nearest_front(&self, p: Vec3) -> Option<u32> {
        let pts = &self.rig.neutral.positions;
        (0..pts.len() as u32).filter(|&v| self.skin[v as usize]).min_by(|&a, &b| {
            let da = (pts[a as usize].xy() - p.xy()).norm_squared() - 1e-3 * pts[a as usize].z;
            let db = (pts[b as usize].xy() - p.xy()).norm_squared() - 1e-3 * pts[b as usize].z;
            da.total_cmp(&db)
        })
    }

    fn nearest(&self, p: Vec3) -> Option<u32> {
        let pts = &self.rig.neutral.positions;
        (0..pts.len() as u32)
            .filter(|&v| self.skin[v as usize])
            .min_by(|&a, &b| (pts[a as usize] - p).norm_squared().total_cmp(&(pts[b as usize] - p).norm_squared()))
    }
}

/// Every `step`-th vertex of a loop (at least 8 picks), so the script stays
/// short; the walk between them follows the hole's edge.
fn thin_loop(lp: &[u32]) -> Vec<u32> {
    let step = (lp.len() / 12).max(1);
    lp.iter().step_by(step).copied().collect()
}

/// An eye: the hole nearest the blink peak on that side, or the upper lid
/// margin the blink moves and where it lands, or the hole on that side.
pub fn eye(scene: &Scene<'_>, side: Side) -> Option<FoundChain> {
    let region = format!("eye_{}", if side == Side::Left { 'l' } else { 'r' });
    let peak = scene.peak(Action::Blink, side);
    let on_side =
        |tier: u8| -> Vec<&Vec<u32>> { scene.feature_loops(tier).filter(|l| scene.frame.side_of(&scene.loop_centre(l)) == side).collect() };
    if let Some((v, d, name)) = peak {
        let p = scene.pos(v);
        for tier in [0, 1] {
            let loops = on_side(tier);
            let near = loops.iter().min_by(|a, b| scene.distance_to_loop(&p, a).total_cmp(&scene.distance_to_loop(&p, b)));
            // The lid's edge moves most in a blink, so an eye opening's
            // boundary passes through (or next to) the blink's peak.
            if let Some(lp) = near.filter(|l| scene.distance_to_loop(&p, l) <= 2.0 * scene.mean_edge(l)) {
                return Some(FoundChain {
                    on_skin: true,
                    region,
                    picks: thin_loop(lp),
                    closed: true,
                    corners: Vec::new(),
                    how: format!("the boundary loop of the eye opening nearest the vertex `{name}` moves most ({v})"),
                });
            }
        }
        // No hole: the upper lid's margin is the ridge of the blink's
        // displacement (the lid moves most at its edge and less above and
        // below it), and the lower lid is where the blink puts that edge.
        if let Some(c) = eye_from_blink(scene, side, name, d.norm()) {
            return Some(FoundChain { region, ..c });
        }
    }
    // No blink shape: the largest hole on that side above the face's middle.
    let lp = on_side(0).into_iter().chain(on_side(1)).max_by(|a, b| scene.loop_diameter(a).total_cmp(&scene.loop_diameter(b)))?;
    Some(FoundChain {
        on_skin: true,
        region,
        picks: thin_loop(lp),
        closed: true,
        corners: Vec::new(),
        how: "no blink shape: the largest hole on this side of the face".into(),
    })
}

/// An eye on a rig without an eye opening, from a blink shape (see [`eye`]).
fn eye_from_blink(scene: &Scene<'_>, side: Side, name: &str, max: f64) -> Option<FoundChain> {
    let shape = &scene.rig.shapes[scene.cues.iter().find(|c| c.name == name)?.shape];
    let (off, nb) = scene.rig.method_topology().vertex_neighbors();
    let mag = |v: u32| shape.delta(v as usize).norm();
    let mut ridge: Vec<u32> = shape
        .iter()
        .map(|(i, _)| i as u32)
        .filter(|&v| scene.skin[v as usize] && mag(v) >= 0.1 * max && scene.frame.side_of(&scene.pos(v)) == side)
        .filter(|&v| {
            let dv = shape.delta(v as usize).normalize();
            let ring = &nb[off[v as usize] as usize..off[v as usize + 1] as usize];
            // Not exceeded by a neighbour along (or against) the motion.
            ring.iter().all(|&u| {
                let e = scene.pos(u) - scene.pos(v);
                let along = e.dot(&dv).abs() > 0.5 * e.norm();
                !along || mag(u) <= mag(v)
            })
        })
        .collect();
    if ridge.len() < 3 {
        return None;
    }
    ridge.sort_by(|a, b| scene.pos(*a).x.total_cmp(&scene.pos(*b).x));
    let step = (ridge.len() / 6).max(1);
    let mut upper: Vec<u32> = ridge.iter().step_by(step).copied().collect();
    if upper.last() != ridge.last() {
        upper.extend(ridge.last());
    }
    let skin: Vec<u32> = (0..scene.skin.len() as u32).filter(|&v| scene.skin[v as usize]).collect();
    let walk = |picks: &[u32], closed: bool| {
        sketchface_geometry::chain::walk_chain(scene.rig.method_topology(), &scene.rig.neutral.positions, picks, closed, Some(&skin))
    };
    let upper_walk = walk(&upper, false).ok()?;
    let mut lower: Vec<u32> = upper[1..upper.len() - 1]
        .iter()
        .rev()
        .filter(|&&v| mag(v) >= 0.5 * max)
        .filter_map(|&v| scene.nearest(scene.pos(v) + shape.delta(v as usize)))
        .collect();
    lower.dedup();
    lower.retain(|v| !upper_walk.contains(v));
    // Fewer lower picks until the loop walks (the middle one last).
    let mut tries: Vec<Vec<u32>> = vec![lower.clone()];
    if lower.len() > 1 {
        tries.push(vec![lower[lower.len() / 2]]);
    }
    for low in tries {
        let mut picks = upper.clone();
        picks.extend(low);
        if picks.len() >= 3 && walk(&picks, true).is_ok() {
            return Some(FoundChain {
                on_skin: true,
                region: String::new(),
                picks,
                closed: true,
                corners: Vec::new(),
                how: format!("no eye opening: the upper lid's edge (where `{name}` moves the lid most) and where the blink puts it"),
            });
        }
    }
    None
}

/// The mouth: the hole nearest both smile peaks (else the one a jaw shape
/// opens, else the centred one); without a hole, the lip line a jaw shape
/// opens. Corners: nearest the smile peaks, else the loop's ends in x.
pub fn mouth(scene: &Scene<'_>) -> Option<FoundChain> {
    let smiles = [scene.peak(Action::Smile, Side::Left), scene.peak(Action::Smile, Side::Right)];
    let jaw = scene.peak(Action::JawOpen, Side::Left).or_else(|| scene.peak(Action::JawOpen, Side::Right));
    let tiers: Vec<Vec<&Vec<u32>>> = vec![scene.feature_loops(0).collect(), scene.feature_loops(1).collect()];
    let corners_of = |lp: &[u32]| -> Vec<u32> {
        let mut c = Vec::new();
        for (k, s) in smiles.iter().enumerate() {
            let v = match s {
                Some((v, _, _)) => {
                    let p = scene.pos(*v);
                    lp.iter().copied().min_by(|a, b| (scene.pos(*a) - p).norm().total_cmp(&(scene.pos(*b) - p).norm()))
                }
                None => {
                    let sign = if k == 0 { 1.0 } else { -1.0 };
                    lp.iter().copied().max_by(|a, b| (sign * scene.pos(*a).x).total_cmp(&(sign * scene.pos(*b).x)))
                }
            };
            c.extend(v.filter(|v| !c.contains(v)));
        }
        c
    };
    let how_corners = if smiles.iter().all(Option::is_some) {
        format!(
            "corners nearest the vertices `{}` and `{}` move most",
            smiles[0].as_ref().map_or("", |s| s.2),
            smiles[1].as_ref().map_or("", |s| s.2)
        )
    } else {
        "corners at its ends across the face".to_owned()
    };
    let pick_hole = |loops: &[&Vec<u32>]| -> Option<(Vec<u32>, String)> {
        if smiles.iter().all(Option::is_some) {
            let score = |l: &Vec<u32>| smiles.iter().flatten().map(|(v, _, _)| scene.distance_to_loop(&scene.pos(*v), l)).sum::<f64>();
            loops.iter().min_by(|a, b| score(a).total_cmp(&score(b))).filter(|l| score(l) < scene.loop_diameter(l)).map(|l| {
                ((*l).clone(), "the outline of the mouth opening as the camera sees it (the first ring out from the hole nearest both smile peaks that faces the camera)".to_owned())
            })
        } else if let Some((_, _, name)) = jaw {
            let k = scene.cues.iter().find(|c| c.name == name).map(|c| c.shape)?;
            let spread = |l: &Vec<u32>| {
                let m: Vec<f64> = l.iter().map(|&v| scene.rig.shapes[k].delta(v as usize).norm()).collect();
                m.iter().copied().fold(0.0, f64::max) - m.iter().copied().fold(f64::INFINITY, f64::min)
            };
            loops
                .iter()
                .filter(|l| (scene.loop_centre(l).x - scene.frame.centre_x).abs() < 0.1 * scene.frame.size)
                .max_by(|a, b| spread(a).total_cmp(&spread(b)))
                .map(|l| {
                    (
                        (*l).clone(),
                        format!("the outline of the mouth opening as the camera sees it (around the centred hole `{name}` opens)"),
                    )
                })
        } else {
            None
        }
    };
    let hole = pick_hole(&tiers[0]).or_else(|| pick_hole(&tiers[1]));
    if let Some((lp, how)) = hole {
        let lp = &scene.facing_ring(&lp);
        let corners = corners_of(lp);
        let mut picks = thin_loop(lp);
        for c in &corners {
            if !picks.contains(c) {
                // Keep the loop order: insert the corner after its predecessor on the loop.
                let at = lp.iter().position(|v| v == c).unwrap_or(0);
                let before = picks.iter().position(|p| lp.iter().position(|v| v == p).unwrap_or(0) > at).unwrap_or(picks.len());
                picks.insert(before, *c);
            }
        }
        return Some(FoundChain {
            on_skin: true,
            region: "mouth".into(),
            picks,
            closed: true,
            corners,
            how: format!("{how}; {how_corners}"),
        });
    }
    // No hole: the lip line a jaw shape opens (the lower lip's upper edge and
    // the upper lip's lower edge above it).
    let (_, d, name) = jaw?;
    let shape = &scene.rig.shapes[scene.cues.iter().find(|c| c.name == name)?.shape];
    let max = d.norm();
    let moved: Vec<bool> = {
        let mut m = vec![false; scene.rig.vertex_count()];
        for (i, dd) in shape.iter() {
            m[i] = scene.skin[i] && dd.norm() >= 0.5 * max;
        }
        m
    };
    let (off, nb) = scene.rig.method_topology().vertex_neighbors();
    let mut lower: Vec<u32> = Vec::new();
    let mut upper: Vec<u32> = Vec::new();
    for v in 0..moved.len() as u32 {
        if !moved[v as usize] {
            continue;
        }
        let dv = shape.delta(v as usize);
        for &u in &nb[off[v as usize] as usize..off[v as usize + 1] as usize] {
            if scene.skin[u as usize] && !moved[u as usize] && (scene.pos(u) - scene.pos(v)).dot(&dv) < 0.0 {
                lower.push(v);
                upper.push(u);
            }
        }
    }
    // Keep the part of the line around the mouth: within the smile peaks, or
    // the central half of what the jaw moves.
    let (lo_x, hi_x) = match (&smiles[1], &smiles[0]) {
        (Some(r), Some(l)) => (scene.pos(r.0).x, scene.pos(l.0).x),
        _ => {
            let xs: Vec<f64> = lower.iter().map(|&v| scene.pos(v).x).collect();
            let (a, b) = (xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            (scene.frame.centre_x - 0.25 * (b - a), scene.frame.centre_x + 0.25 * (b - a))
        }
    };
    let keep = |v: &u32| (lo_x..=hi_x).contains(&scene.pos(*v).x);
    lower.retain(keep);
    upper.retain(keep);
    let pick = |mut vs: Vec<u32>, ascending: bool| -> Vec<u32> {
        vs.sort_by(|a, b| scene.pos(*a).x.total_cmp(&scene.pos(*b).x));
        vs.dedup();
        if !ascending {
            vs.reverse();
        }
        let step = (vs.len() / 5).max(1);
        vs.into_iter().step_by(step).collect()
    };
    let mut picks = pick(lower, true);
    let up = pick(upper, false);
    let up: Vec<u32> = up.into_iter().filter(|v| !picks.contains(v)).collect();
    picks.extend(up);
    if picks.len() < 4 {
        return None;
    }
    // Corners: the line's ends across the face.
    let by_x = |a: &u32, b: &u32| scene.pos(*a).x.total_cmp(&scene.pos(*b).x);
    let corners = vec![picks.iter().copied().max_by(by_x)?, picks.iter().copied().min_by(by_x)?];
    Some(FoundChain {
        on_skin: true,
        region: "mouth".into(),
        picks,
        closed: true,
        corners,
        how: format!("no mouth opening: the lip line `{name}` opens (by half its most or more); {how_corners}"),
    })
}

/// A brow: from the inner-brow peak through the middle to the outer-brow
/// peak of the brow shapes on that side; without brow shapes, a line above
/// the eye at half the eye's width.
pub fn brow(scene: &Scene<'_>, side: Side, eye: Option<&FoundChain>) -> Option<FoundChain> {
    let region = format!("brow_{}", if side == Side::Left { 'l' } else { 'r' });
    let sign = Frame::sign(side);
    let inner = scene.peak(Action::BrowInnerUp, side);
    let outer = scene.peak(Action::BrowOuterUp, side);
    let down = scene.peak(Action::BrowUp, side).or_else(|| scene.peak(Action::BrowDown, side));
    let from_shapes = match (inner, outer, down) {
        (Some(i), Some(o), _) if i.0 != o.0 => Some((i.0, o.0, format!("from the vertices `{}` and `{}` move most", i.2, o.2))),
        (a, b, Some(d)) => {
            // One brow shape: the ends of what it moves by half its most or more.
            let (v, dd, name) = a.or(b).unwrap_or(d);
            let k = scene.cues.iter().find(|c| c.name == name)?.shape;
            let max = dd.norm();
            let _ = v;
            let region: Vec<u32> = scene.rig.shapes[k]
                .iter()
                .filter(|(i, d)| scene.skin[*i] && d.norm() >= 0.5 * max && scene.frame.side_of(&scene.pos(*i as u32)) == side)
                .map(|(i, _)| i as u32)
                .collect();
            let by_x = |a: &u32, b: &u32| (sign * scene.pos(*a).x).total_cmp(&(sign * scene.pos(*b).x));
            let i = region.iter().copied().min_by(by_x)?;
            let o = region.iter().copied().max_by(by_x)?;
            (i != o).then(|| (i, o, format!("the inner and outer ends of what `{name}` moves")))
        }
        _ => None,
    };
    let (a, b, how) = match from_shapes {
        Some(x) => x,
        None => {
            let eye = eye?;
            let pts: Vec<Vec3> = eye.picks.iter().map(|&v| scene.pos(v)).collect();
            let (lo, hi) = sketchface_core::mesh::bounds(&pts);
            let w = hi.x - lo.x;
            let (xi, xo) = if side == Side::Left { (lo.x, hi.x) } else { (hi.x, lo.x) };
            let a = scene.nearest_front(Vec3::new(xi, hi.y + 0.5 * w, hi.z))?;
            let b = scene.nearest_front(Vec3::new(xo, hi.y + 0.45 * w, hi.z))?;
            (a, b, "no brow shape: a line above the eye at half the eye's width".to_owned())
        }
    };
    let picks = vec![a, b];
    Some(FoundChain { on_skin: true, region, picks, closed: false, corners: Vec::new(), how: format!("the brow {how}") })
}
