//! The five chains of a rig it has never seen, each on the line an artist
//! draws for its feature, found in the face's own frame (looking toward
//! +z, y up, the character's left +x):
//!
//! * **mouth** ([`mouth`]): the lip line. With an opening, the opening's
//!   edge as the camera in front sees it: the boundary of what that camera
//!   sees around the hole (the hole's own edge where the lips meet and are
//!   seen, the lips' contour where they roll in). Without one (a painted
//!   mouth, a strip), where the jaw-open shapes part the lips: the lower
//!   lip's upper edge and the upper lip's lower edge.
//! * **eyes** ([`eye`]): the lid's edge at the opening, where the blink
//!   (a wink, a closed-lid shape) moves the lid most: the hole of the skin
//!   through or next to that vertex, on the eye's own side; without a hole
//!   (a painted eye), the ridge of the blink's motion (the upper lid's
//!   edge) and the line it closes onto. Never an iris or highlight hole
//!   (they are not the skin's, and the blink does not open them), never
//!   the mouth.
//! * **brows** ([`brow`]): the brow's middle line along what the brow
//!   shapes move: the middle of a brow strip of its own (anime brows), else
//!   the ridge of the brow shapes' motion on the skin above the eye.
//!
//! Then [`check`] holds the answer to account: no two chains share a
//! vertex, each eye and brow lies on its own side, the mouth below the
//! eyes and each brow above its eye, no eye on what the mouth shapes move;
//! a chain that fails is left out with a note, never placed on something
//! else.

use sketchface_core::{Rig, Vec3};

use crate::names::{Action, Side};

/// A chain found for one region.
#[derive(Clone, Debug, PartialEq)]
pub struct FoundChain {
    /// `mouth`, `eye_l`, `eye_r`, `brow_l`, `brow_r`.
    pub region: String,
    /// The chain's vertices in order (walked along mesh edges).
    pub picks: Vec<u32>,
    pub closed: bool,
    /// The mouth corners (on the chain).
    pub corners: Vec<u32>,
    /// How it was found, for the script's comment.
    pub how: String,
    /// Whether it walks on the skin (else on the whole mesh).
    pub on_skin: bool,
    /// The connected part it lies on, when that is not the skin (a brow
    /// strip): the part joins the lifting surface and F2's region.
    pub part: Option<u32>,
}

/// A shape of the rig by what it does, with the side it acts on.
pub struct Cue<'a> {
    pub name: &'a str,
    pub shape: usize,
    pub action: Action,
    /// The side its name says (`None`: both, e.g. ARKit's `jawOpen`).
    pub side: Option<Side>,
}

/// The rig's shapes with a recognised action (toggles never are).
pub fn cues(rig: &Rig) -> Vec<Cue<'_>> {
    let toggle: Vec<usize> = rig.toggles().iter().map(|t| t.shape).collect();
    let named = |f: fn(&str) -> Option<Action>| -> Vec<Cue<'_>> {
        rig.shapes
            .iter()
            .enumerate()
            .filter(|(k, _)| !toggle.contains(k))
            .filter_map(|(k, s)| {
                let (stem, side) = crate::names::split_side(&s.name);
                f(&stem).map(|action| Cue { name: &s.name, shape: k, action, side })
            })
            .collect()
    };
    let mut cues = named(crate::names::action);
    // VRM presets where no ARKit, ICT, Blender, FACS or VRoid name tells the same.
    let vrm: Vec<Cue<'_>> = named(crate::names::vrm_action).into_iter().filter(|c| !cues.iter().any(|d| d.action == c.action)).collect();
    cues.extend(vrm);
    cues
}

/// The face's frame: the character's own left is +x of the face's centre
/// line (the rig is turned so that it looks toward +z with y up).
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
    /// The skin as the views from the front see it.
    pub skin: &'a [bool],
    /// The skin as the camera straight in front sees it.
    pub front: &'a [bool],
    pub loops: &'a [Vec<u32>],
    /// Per loop: 0 for a hole of the mesh itself, 1 for a hole of what the
    /// camera sees (tried second).
    pub tiers: &'a [u8],
    /// The boundary loops of what the camera in front sees of the skin.
    pub front_loops: &'a [Vec<u32>],
    pub frame: Frame,
    pub cues: Vec<Cue<'a>>,
    /// Connected parts (split copies joined), and the skin's.
    pub labels: &'a [u32],
    pub skin_label: u32,
    /// Which parts can be seen from the front with only themselves in the
    /// way (a brow under a fringe is): per vertex.
    pub own_seen: &'a [bool],
    /// The welded surface's vertex neighbours (offsets, neighbours).
    pub adjacency: (Vec<u32>, Vec<u32>),
}

/// A line of a rig's surface that a blink or jaw shape moves, as found.
type Peak<'s> = (u32, Vec3, &'s str);

impl<'a> Scene<'a> {
    fn pos(&self, v: u32) -> Vec3 {
        self.rig.neutral.positions[v as usize]
    }

    fn shape_of(&self, name: &str) -> Option<&'a sketchface_core::Shape> {
        self.cues.iter().find(|c| c.name == name).map(|c| &self.rig.shapes[c.shape])
    }

    /// The vertex of `mask` a shape of `action` moves most on `side` (the
    /// character's), and its displacement: of the shapes named for that
    /// side where there are any, else of those named for neither.
    fn peak_in(&self, action: Action, side: Side, mask: &dyn Fn(usize) -> bool) -> Option<Peak<'a>> {
        let mut best: Option<(u32, Vec3, &str, f64)> = None;
        // Shapes named for this side first (a `mouthSmileLeft` is the
        // corner's; a both-sided preset may move a jaw most).
        let sided = self.cues.iter().any(|c| c.action == action && c.side == Some(side));
        for cue in self.cues.iter().filter(|c| c.action == action && if sided { c.side == Some(side) } else { c.side.is_none() }) {
            for (i, d) in self.rig.shapes[cue.shape].iter() {
                if !mask(i) || self.frame.side_of(&self.pos(i as u32)) != side {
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

    /// [`Scene::peak_in`] on the seen skin.
    fn peak(&self, action: Action, side: Side) -> Option<Peak<'a>> {
        self.peak_in(action, side, &|i| self.skin[i])
    }

    /// Per vertex, the most any shape of `action` moves it on `side`
    /// (`None`: both sides), each shape relative to its own largest.
    fn field(&self, action: Action, side: Option<Side>) -> Vec<f64> {
        let mut m = vec![0.0; self.rig.vertex_count()];
        for cue in self.cues.iter().filter(|c| c.action == action && side.is_none_or(|s| c.side.is_none_or(|cs| cs == s))) {
            let shape = &self.rig.shapes[cue.shape];
            let max = shape.max_displacement();
            if max <= 0.0 {
                continue;
            }
            for (i, d) in shape.iter() {
                if side.is_none_or(|s| self.frame.side_of(&self.pos(i as u32)) == s) {
                    m[i] = f64::max(m[i], d.norm() / max);
                }
            }
        }
        m
    }

    fn centre(&self, lp: &[u32]) -> Vec3 {
        lp.iter().map(|&v| self.pos(v)).sum::<Vec3>() / lp.len().max(1) as f64
    }

    fn diameter(&self, lp: &[u32]) -> f64 {
        let pts: Vec<Vec3> = lp.iter().map(|&v| self.pos(v)).collect();
        let (lo, hi) = sketchface_core::mesh::bounds(&pts);
        (hi - lo).norm()
    }

    fn mean_edge(&self, lp: &[u32]) -> f64 {
        let n = lp.len();
        (0..n).map(|k| (self.pos(lp[(k + 1) % n]) - self.pos(lp[k])).norm()).sum::<f64>() / n.max(1) as f64
    }

    fn distance_to(&self, p: &Vec3, lp: &[u32]) -> f64 {
        lp.iter().map(|&v| (self.pos(v) - p).norm()).fold(f64::INFINITY, f64::min)
    }

    /// Holes small enough to be a feature (under a third of the face), at
    /// six places or more (a loop whose vertices sit on a few points, lips
    /// collapsed onto their corners, outlines nothing).
    fn feature_loops(&self, tier: u8) -> impl Iterator<Item = &Vec<u32>> {
        self.loops
            .iter()
            .zip(self.tiers)
            .filter(move |(l, t)| **t == tier && self.places(l) >= 6 && self.diameter(l) < 0.33 * self.frame.size)
            .map(|(l, _)| l)
    }

    /// How many distinct places a list of vertices sits at (within a
    /// millionth of the face).
    fn places(&self, vs: &[u32]) -> usize {
        let q = 1e-6 * self.frame.size.max(f64::MIN_POSITIVE);
        let mut keys: Vec<[i64; 3]> = vs.iter().map(|&v| self.pos(v).map(|c| (c / q).round() as i64).into()).collect();
        keys.sort_unstable();
        keys.dedup();
        keys.len()
    }

    fn neighbours(&self, v: u32) -> &[u32] {
        let (off, nb) = &self.adjacency;
        &nb[off[v as usize] as usize..off[v as usize + 1] as usize]
    }

    fn nearest_in(&self, p: Vec3, mask: &dyn Fn(u32) -> bool) -> Option<u32> {
        let pts = &self.rig.neutral.positions;
        (0..pts.len() as u32)
            .filter(|&v| mask(v))
            .min_by(|&a, &b| (pts[a as usize] - p).norm_squared().total_cmp(&(pts[b as usize] - p).norm_squared()))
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

    /// A walk along mesh edges through `picks`, inside `allowed`.
    fn walk(&self, picks: &[u32], closed: bool, allowed: &[bool]) -> Option<Vec<u32>> {
        let list: Vec<u32> = (0..allowed.len() as u32).filter(|&v| allowed[v as usize]).collect();
        sketchface_geometry::chain::walk_chain(self.rig.method_topology(), &self.rig.neutral.positions, picks, closed, Some(&list)).ok()
    }

    /// An open walk through a line's picks, thinned until it walks without
    /// crossing itself (all of them, every other, five, the two ends).
    fn walk_line(&self, line: &[u32], allowed: &[bool]) -> Option<Vec<u32>> {
        let n = line.len();
        if n < 2 {
            return None;
        }
        let thin = |k: usize| -> Vec<u32> {
            let mut v: Vec<u32> = (0..k).map(|i| line[i * (n - 1) / (k - 1).max(1)]).collect();
            v.dedup();
            v
        };
        [line.to_vec(), line.iter().step_by(2).copied().chain(std::iter::once(line[n - 1])).collect(), thin(5.min(n)), thin(2)]
            .iter()
            .find_map(|picks| {
                let mut p = picks.clone();
                p.dedup();
                self.walk(&p, false, allowed)
            })
    }

    /// A closed loop made of an upper path through `upper` (one corner to
    /// the other) and a lower path back through `lower`, the lower path
    /// kept off the upper one so that the loop is simple.
    fn two_paths(&self, upper: &[u32], lower: &[u32], allowed: &[bool]) -> Option<Vec<u32>> {
        // Thinned until both paths walk (a line found on a coarse mesh can
        // step back and forth).
        let thinned = |line: &[u32]| -> Vec<Vec<u32>> {
            let n = line.len();
            let pick = |k: usize| -> Vec<u32> {
                let mut v: Vec<u32> = (0..k).map(|i| line[i * (n - 1) / (k - 1).max(1)]).collect();
                v.dedup();
                v
            };
            let mut out = vec![line.to_vec()];
            if n > 3 {
                out.extend([pick(n.div_ceil(2).max(2)), pick(3.min(n))]);
            }
            out
        };
        let lowers =
            if lower.is_empty() { vec![Vec::new()] } else { thinned(lower).into_iter().chain([vec![lower[lower.len() / 2]]]).collect() };
        for up in thinned(upper).into_iter().chain([vec![upper[0], upper[upper.len() - 1]]]) {
            for low in &lowers {
                if let Some(lp) = self.two_paths_once(&up, low, allowed) {
                    return Some(lp);
                }
            }
        }
        None
    }

    fn two_paths_once(&self, upper: &[u32], lower: &[u32], allowed: &[bool]) -> Option<Vec<u32>> {
        let (&a, &b) = (upper.first()?, upper.last()?);
        if a == b {
            return None;
        }
        let top = self.walk(upper, false, allowed)?;
        let mut rest = allowed.to_vec();
        for &v in &top[1..top.len() - 1] {
            rest[v as usize] = false;
        }
        let mut back: Vec<u32> = vec![b];
        back.extend(lower.iter().copied().filter(|v| !top.contains(v)));
        back.push(a);
        let bottom = self.walk(&back, false, &rest)?;
        let mut lp = top;
        lp.extend(&bottom[1..bottom.len() - 1]);
        (lp.len() >= 4).then_some(lp)
    }
}

/// The chain of a loop: every vertex, in order.
fn found_loop(region: &str, lp: &[u32], corners: Vec<u32>, how: String) -> FoundChain {
    FoundChain { region: region.to_owned(), picks: lp.to_vec(), closed: true, corners, how, on_skin: true, part: None }
}

/// The boundary of what the camera in front sees around a hole: the
/// front-seen loop nearest the hole's centre that is about its size (at
/// most half again as large, and at least a third), else the hole itself.
fn as_seen<'s>(scene: &'s Scene<'_>, hole: &'s [u32]) -> &'s [u32] {
    let c = scene.centre(hole);
    let d = scene.diameter(hole);
    scene
        .front_loops
        .iter()
        .filter(|l| l.len() >= 4)
        .filter(|l| {
            let dl = scene.diameter(l);
            dl <= 1.5 * d + 2.0 * scene.mean_edge(hole) && dl >= d / 3.0 && (scene.centre(l) - c).norm() < 0.35 * d
        })
        .min_by(|a, b| (scene.centre(a) - c).norm().total_cmp(&(scene.centre(b) - c).norm()))
        .map_or(hole, |l| l.as_slice())
}

/// The mouth (see the module docs). Corners: nearest the smile peaks, else
/// the loop's ends across the face.
pub fn mouth(scene: &Scene<'_>) -> Result<FoundChain, String> {
    // Off what the blinks move: a preset such as VRM's `joy` smiles and
    // closes the eyes at once.
    let blink = scene.field(Action::Blink, None);
    let mask = |i: usize| scene.skin[i] && blink[i] < 0.2;
    let smiles = [scene.peak_in(Action::Smile, Side::Left, &mask), scene.peak_in(Action::Smile, Side::Right, &mask)];
    let jaw = scene.peak_in(Action::JawOpen, Side::Left, &mask).or_else(|| scene.peak_in(Action::JawOpen, Side::Right, &mask));
    let corners_of = |lp: &[u32]| -> Vec<u32> {
        let mut c = Vec::new();
        for (k, s) in smiles.iter().enumerate() {
            let sign = if k == 0 { 1.0 } else { -1.0 };
            // The corner is an end of the mouth across the face: the loop
            // vertex nearest the smile's peak among its outer third.
            let xs: Vec<f64> = lp.iter().map(|&v| scene.pos(v).x).collect();
            let (lo, hi) = (xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            let outer = |v: &u32| {
                let x = scene.pos(*v).x;
                if sign > 0.0 { x >= hi - (hi - lo) / 3.0 } else { x <= lo + (hi - lo) / 3.0 }
            };
            let v = match s {
                Some((v, _, _)) => {
                    let p = scene.pos(*v);
                    lp.iter().copied().filter(outer).min_by(|a, b| (scene.pos(*a) - p).norm().total_cmp(&(scene.pos(*b) - p).norm()))
                }
                None => lp.iter().copied().max_by(|a, b| (sign * scene.pos(*a).x).total_cmp(&(sign * scene.pos(*b).x))),
            };
            c.extend(v.filter(|v| !c.contains(v)));
        }
        c
    };
    let how_corners = match &smiles {
        [Some(l), Some(r)] => format!("corners nearest the vertices `{}` and `{}` move most", l.2, r.2),
        _ => "corners at its ends across the face".to_owned(),
    };
    let pick_hole = |tier: u8| -> Option<(Vec<u32>, String)> {
        let loops: Vec<&Vec<u32>> = scene.feature_loops(tier).collect();
        if let [Some(l), Some(r)] = &smiles {
            let score = |lp: &Vec<u32>| scene.distance_to(&scene.pos(l.0), lp) + scene.distance_to(&scene.pos(r.0), lp);
            let best = loops.iter().min_by(|a, b| score(a).total_cmp(&score(b)))?;
            if score(best) < scene.diameter(best) {
                return Some(((*best).clone(), "the hole nearest both smile peaks".to_owned()));
            }
        }
        let (_, _, name) = jaw?;
        let k = scene.cues.iter().find(|c| c.name == name)?.shape;
        let spread = |l: &Vec<u32>| {
            let m: Vec<f64> = l.iter().map(|&v| scene.rig.shapes[k].delta(v as usize).norm()).collect();
            m.iter().copied().fold(0.0, f64::max) - m.iter().copied().fold(f64::INFINITY, f64::min)
        };
        loops
            .iter()
            .filter(|l| (scene.centre(l).x - scene.frame.centre_x).abs() < 0.1 * scene.frame.size && spread(l) > 0.0)
            .max_by(|a, b| spread(a).total_cmp(&spread(b)))
            .map(|l| ((*l).clone(), format!("the centred hole `{name}` opens")))
    };
    if let Some((hole, why)) = pick_hole(0).or_else(|| pick_hole(1)) {
        let lp = as_seen(scene, &hole);
        let seen = if lp.len() == hole.len() && lp.iter().all(|v| hole.contains(v)) {
            "its own edge, seen from the front"
        } else {
            "the edge of what the front camera sees around it"
        };
        let corners = corners_of(lp);
        return Ok(found_loop("mouth", lp, corners, format!("the lip line at the mouth opening ({why}): {seen}; {how_corners}")));
    }
    // No opening: where the jaw-open shapes part the lips.
    let Some((_, d, name)) = jaw else {
        return Err(
            "mouth: not found (no mouth opening, and no shape is named like a jaw-open, `a` or smile shape); pick it in the monitor".into(),
        );
    };
    let shape = scene.shape_of(name).ok_or("mouth: no jaw shape")?;
    let max = d.norm();
    let moved = |v: u32| scene.skin[v as usize] && shape.delta(v as usize).norm() >= 0.5 * max;
    let mut lower: Vec<u32> = Vec::new();
    let mut upper: Vec<u32> = Vec::new();
    for (i, dv) in shape.iter() {
        let v = i as u32;
        if !moved(v) {
            continue;
        }
        for &u in scene.neighbours(v) {
            if scene.skin[u as usize] && !moved(u) && (scene.pos(u) - scene.pos(v)).dot(&dv) < 0.0 {
                lower.push(v);
                upper.push(u);
            }
        }
    }
    // The part of the line around the mouth: within the smile peaks, or the
    // central part of what the jaw parts.
    let (lo_x, hi_x) = match (&smiles[1], &smiles[0]) {
        (Some(r), Some(l)) => (scene.pos(r.0).x, scene.pos(l.0).x),
        _ => {
            let xs: Vec<f64> = lower.iter().map(|&v| scene.pos(v).x).collect();
            let (a, b) = (xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            let half = (0.25 * (b - a)).min(0.15 * scene.frame.size);
            (scene.frame.centre_x - half, scene.frame.centre_x + half)
        }
    };
    let slack = 0.02 * scene.frame.size;
    let keep = |v: &u32| (lo_x - slack..=hi_x + slack).contains(&scene.pos(*v).x);
    lower.retain(keep);
    upper.retain(keep);
    let by_x = |vs: &mut Vec<u32>| {
        vs.sort_by(|a, b| scene.pos(*a).x.total_cmp(&scene.pos(*b).x));
        vs.dedup();
    };
    by_x(&mut lower);
    by_x(&mut upper);
    let count = lower.len() + upper.len();
    if lower.len() < 2 || upper.len() < 2 {
        return Err(format!(
            "mouth: `{name}` parts the lips along only {count} vertices (too few for a chain around the mouth); pick it in the monitor"
        ));
    }
    // Corners: the line's ends across the face, on the upper lip's edge.
    let (a, b) = (upper[0], upper[upper.len() - 1]);
    let mid: Vec<u32> = upper[1..upper.len() - 1].to_vec();
    let mut top = vec![a];
    top.extend(mid.iter().step_by((mid.len() / 6).max(1)));
    top.push(b);
    let mut bottom: Vec<u32> = lower.iter().rev().copied().filter(|v| *v != a && *v != b).collect();
    let step = (bottom.len() / 6).max(1);
    bottom = bottom.into_iter().step_by(step).collect();
    let lp = scene.two_paths(&top, &bottom, scene.skin).ok_or_else(|| {
        format!("mouth: the lip line `{name}` parts ({count} vertices) does not close into a loop on the skin; pick it in the monitor")
    })?;
    let corners = vec![b, a];
    Ok(found_loop(
        "mouth",
        &lp,
        corners,
        format!(
            "no mouth opening: the lip line where `{name}` parts the lips (by half its most or more); corners at its ends across the face"
        ),
    ))
}

/// An eye (see the module docs). `mouth`: the mouth found, which no eye
/// may lie on.
pub fn eye(scene: &Scene<'_>, side: Side, mouth: Option<&FoundChain>) -> Result<FoundChain, String> {
    let region = format!("eye_{}", if side == Side::Left { 'l' } else { 'r' });
    let not_mouth = |l: &Vec<u32>| {
        mouth.is_none_or(|m| {
            !l.iter().any(|v| m.picks.contains(v)) && scene.distance_to(&scene.centre(l), &m.picks) > 0.5 * scene.diameter(l)
        })
    };
    let on_side = |tier: u8| -> Vec<&Vec<u32>> {
        scene.feature_loops(tier).filter(|l| scene.frame.side_of(&scene.centre(l)) == side && not_mouth(l)).collect()
    };
    let Some((v, d, name)) = scene.peak(Action::Blink, side) else {
        // No blink: a hole on this side above the mouth, if the other side
        // has one where the mirror puts it.
        let above = |l: &&Vec<u32>| mouth.is_none_or(|m| scene.centre(l).y > scene.centre(&m.picks).y);
        let mirrored = |l: &&Vec<u32>| {
            let c = scene.centre(l);
            let m = Vec3::new(2.0 * scene.frame.centre_x - c.x, c.y, c.z);
            let other = if side == Side::Left { Side::Right } else { Side::Left };
            scene
                .feature_loops(0)
                .chain(scene.feature_loops(1))
                .any(|o| scene.frame.side_of(&scene.centre(o)) == other && (scene.centre(o) - m).norm() < 0.5 * scene.diameter(l))
        };
        let lp = on_side(0)
            .into_iter()
            .chain(on_side(1))
            .filter(above)
            .filter(mirrored)
            .max_by(|a, b| scene.diameter(a).total_cmp(&scene.diameter(b)));
        return match lp {
            Some(lp) => Ok(found_loop(
                &region,
                lp,
                Vec::new(),
                "no blink shape: the largest hole on this side above the mouth, mirrored by one on the other side".into(),
            )),
            None => Err(format!(
                "{region}: not found (no shape is named like a blink, wink or closed eye, and no hole mirrored across the face above the mouth); pick it in the monitor"
            )),
        };
    };
    let p = scene.pos(v);
    for tier in [0, 1] {
        let loops = on_side(tier);
        let near = loops.iter().min_by(|a, b| scene.distance_to(&p, a).total_cmp(&scene.distance_to(&p, b)));
        // The lid's edge moves most in a blink, so an eye opening's
        // boundary passes through (or next to) the blink's peak.
        if let Some(lp) = near.filter(|l| scene.distance_to(&p, l) <= 2.0 * scene.mean_edge(l)) {
            return Ok(found_loop(
                &region,
                lp,
                Vec::new(),
                format!("the lid's edge: the boundary of the eye opening at the vertex `{name}` moves most ({v})"),
            ));
        }
    }
    // No hole: the upper lid's edge is the ridge of the blink's motion (the
    // lid moves most at its edge and less above and below it), and the
    // lower lid is where the blink puts that edge.
    eye_from_blink(scene, side, name, v, d).map(|c| FoundChain { region: region.clone(), ..c }).ok_or_else(|| {
        format!("{region}: `{name}` moves the lid, but its edge and the line it closes onto do not make a loop on the skin; pick it in the monitor")
    })
}

/// The edge of what a shape moves most among `vs`, column by column: a
/// vertex the shape moves (within `within`, a share) as much as any of
/// `vs` straight above or below it (within a cone of 27 degrees), and the
/// outermost of those (none above it, for `up`, else below it, moving
/// within `within` as much). A lid moves most at its edge and less beyond it; a painted lid
/// moves as a whole, and its edge is the outermost of what moves most. In
/// order of x.
fn ridge(scene: &Scene<'_>, shape: &sketchface_core::Shape, vs: &[u32], up: bool, within: f64) -> Vec<u32> {
    ridge_of(scene, &|v| shape.delta(v as usize).norm(), vs, up, within)
}

/// [`ridge`] of any per-vertex score.
fn ridge_of(scene: &Scene<'_>, mag: &dyn Fn(u32) -> f64, vs: &[u32], up: bool, within: f64) -> Vec<u32> {
    let keep = 1.0 - within;
    let sign = if up { 1.0 } else { -1.0 };
    let column = |v: u32, u: u32| {
        let d = scene.pos(u) - scene.pos(v);
        u != v && d.x.abs() < 0.5 * d.y.abs()
    };
    let mut out: Vec<u32> = vs
        .iter()
        .copied()
        .filter(|&v| {
            let m = mag(v);
            vs.iter().all(|&u| !column(v, u) || mag(u) <= m / keep)
                && !vs.iter().any(|&u| column(v, u) && sign * (scene.pos(u).y - scene.pos(v).y) > 0.0 && mag(u) >= keep * m)
        })
        .collect();
    out.sort_by(|a, b| scene.pos(*a).x.total_cmp(&scene.pos(*b).x));
    out
}

/// An eye without an opening, from a blink shape (see [`eye`]): the upper
/// lid's edge is the ridge of the blink's motion the way its peak moves;
/// the lower lid's, the ridge of a lower lid that rises to meet it (the
/// other way), else where the blink puts the upper lid's edge.
fn eye_from_blink(scene: &Scene<'_>, side: Side, name: &str, peak_vertex: u32, peak: Vec3) -> Option<FoundChain> {
    // A lid moving most at its edge (within 3 %), or a painted lid moving
    // as a whole (within 15 %): the outline the blink closes best, and of
    // two that both close, the outer one.
    let shape = scene.shape_of(name)?;
    let area = |lp: &[u32], posed: bool| {
        let q = |v: u32| scene.pos(v) + if posed { shape.delta(v as usize) } else { Vec3::zeros() };
        let n = lp.len();
        ((0..n)
            .map(|k| {
                let (a, b) = (q(lp[k]), q(lp[(k + 1) % n]));
                a.x * b.y - b.x * a.y
            })
            .sum::<f64>()
            / 2.0)
            .abs()
    };
    let found: Vec<(FoundChain, f64, f64)> = [0.03, 0.15]
        .iter()
        .filter_map(|&w| eye_from_blink_within(scene, side, name, peak_vertex, peak, w))
        .map(|c| {
            let open = area(&c.picks, false);
            let closes = area(&c.picks, true) / open.max(1e-300);
            (c, closes, open)
        })
        .collect();
    found
        .into_iter()
        .min_by(|a, b| {
            let shut = |x: &(FoundChain, f64, f64)| x.1 < 0.1;
            match (shut(a), shut(b)) {
                (true, true) => b.2.total_cmp(&a.2),
                _ => a.1.total_cmp(&b.1),
            }
        })
        .map(|(c, _, _)| c)
}

fn eye_from_blink_within(scene: &Scene<'_>, side: Side, name: &str, peak_vertex: u32, peak: Vec3, within: f64) -> Option<FoundChain> {
    let shape = scene.shape_of(name)?;
    let max = peak.norm();
    let mag = |v: u32| shape.delta(v as usize).norm();
    let with_peak = |v: u32| shape.delta(v as usize).dot(&peak) > 0.0;
    let centre = scene.pos(peak_vertex);
    let near = |v: u32| {
        scene.skin[v as usize] && scene.frame.side_of(&scene.pos(v)) == side && (scene.pos(v) - centre).norm() < 0.2 * scene.frame.size
    };
    let upper_set: Vec<u32> = shape.iter().map(|(i, _)| i as u32).filter(|&v| near(v) && mag(v) >= 0.1 * max && with_peak(v)).collect();
    let mut upper = ridge(scene, shape, &upper_set, true, within);
    if upper.len() < 2 {
        return None;
    }
    let (x0, x1) = (scene.pos(upper[0]).x, scene.pos(upper[upper.len() - 1]).x);
    let lower_set: Vec<u32> = shape
        .iter()
        .map(|(i, _)| i as u32)
        .filter(|&v| near(v) && mag(v) >= 0.05 * max && !with_peak(v) && (x0..=x1).contains(&scene.pos(v).x) && !upper.contains(&v))
        .collect();
    let how_rising =
        format!("no eye opening: the upper lid's edge (where `{name}` moves the lid most) and the lower lid's, which rises to meet it");
    let mut lower = ridge(scene, shape, &lower_set, false, within);
    lower.reverse();
    if !lower.is_empty() {
        // The corners, where the lids meet and nothing moves: a vertex next
        // to both lines' ends, beyond them across the face.
        let common = |a: u32, b: u32, sign: f64, upper: &[u32]| {
            scene
                .neighbours(a)
                .iter()
                .copied()
                .filter(|u| scene.neighbours(b).contains(u) && !upper.contains(u) && !lower.contains(u) && scene.skin[*u as usize])
                .max_by(|p, q| (sign * scene.pos(*p).x).total_cmp(&(sign * scene.pos(*q).x)))
        };
        if let (Some(&u0), Some(&l1)) = (upper.first(), lower.last())
            && let Some(c) = common(u0, l1, -1.0, &upper).filter(|c| scene.pos(*c).x < scene.pos(u0).x)
        {
            upper.insert(0, c);
        }
        if let (Some(&u1), Some(&l0)) = (upper.last(), lower.first())
            && let Some(c) = common(u1, l0, 1.0, &upper).filter(|c| scene.pos(*c).x > scene.pos(u1).x)
        {
            upper.push(c);
        }
        if let Some(lp) = scene.two_paths(&upper, &lower, scene.skin) {
            return Some(found_loop("", &lp, Vec::new(), how_rising));
        }
    }
    // The lower lid stays: where the blink puts the upper lid's edge.
    let mut lower: Vec<u32> = Vec::new();
    for &v in upper[1..upper.len() - 1].iter().rev().filter(|&&v| mag(v) >= 0.5 * max) {
        if let Some(u) = scene.nearest_in(scene.pos(v) + shape.delta(v as usize), &|u| scene.skin[u as usize] && !upper.contains(&u))
            && !lower.contains(&u)
        {
            lower.push(u);
        }
    }
    let mut tries = vec![lower.clone()];
    if lower.len() > 1 {
        tries.push(vec![lower[lower.len() / 2]]);
    }
    let lp = tries.iter().find_map(|low| scene.two_paths(&upper, low, scene.skin))?;
    Some(found_loop(
        "",
        &lp,
        Vec::new(),
        format!("no eye opening: the upper lid's edge (where `{name}` moves the lid most) and the line it closes onto"),
    ))
}

/// The principal direction of points in the image plane (x, y), unit.
fn principal_xy(pts: &[Vec3]) -> (Vec3, Vec3) {
    let c = pts.iter().sum::<Vec3>() / pts.len().max(1) as f64;
    let (mut xx, mut xy, mut yy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p.x - c.x, p.y - c.y);
        xx += dx * dx;
        xy += dx * dy;
        yy += dy * dy;
    }
    let angle = 0.5 * (2.0 * xy).atan2(xx - yy);
    (c, Vec3::new(angle.cos(), angle.sin(), 0.0))
}

/// The middle line of a set of points along their principal direction: in
/// `bins` slices across it, the vertex nearest the middle of each slice's
/// extent across, in order from the inner end (toward the face's centre).
fn middle_line(scene: &Scene<'_>, vs: &[u32], bins: usize, side: Side, score: &dyn Fn(u32) -> f64) -> Vec<u32> {
    let pts: Vec<Vec3> = vs.iter().map(|&v| scene.pos(v)).collect();
    let (c, mut axis) = principal_xy(&pts);
    if axis.x * Frame::sign(side) < 0.0 {
        axis = -axis;
    }
    let across = Vec3::new(-axis.y, axis.x, 0.0);
    let along: Vec<f64> = pts.iter().map(|p| (p - c).dot(&axis)).collect();
    let (lo, hi) = (along.iter().copied().fold(f64::INFINITY, f64::min), along.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    let width = (hi - lo).max(1e-300) / bins as f64;
    let mut out = Vec::new();
    for b in 0..bins {
        let slice: Vec<usize> = (0..vs.len()).filter(|&k| ((along[k] - lo) / width).floor().min(bins as f64 - 1.0) as usize == b).collect();
        if slice.is_empty() {
            continue;
        }
        let a: Vec<f64> = slice.iter().map(|&k| (pts[k] - c).dot(&across)).collect();
        let mid = 0.5 * (a.iter().copied().fold(f64::INFINITY, f64::min) + a.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        let best = slice
            .iter()
            .zip(&a)
            .min_by(|(ka, aa), (kb, ab)| {
                let (sa, sb) = ((*aa - mid).abs() - score(vs[**ka]), (*ab - mid).abs() - score(vs[**kb]));
                sa.total_cmp(&sb)
            })
            .map(|(k, _)| vs[*k]);
        out.extend(best.filter(|v| !out.contains(v)));
    }
    out
}

/// A brow (see the module docs). `eye`: that side's eye, which the brow
/// lies above.
pub fn brow(scene: &Scene<'_>, side: Side, eye: Option<&FoundChain>) -> Result<FoundChain, String> {
    let region = format!("brow_{}", if side == Side::Left { 'l' } else { 'r' });
    let actions = [Action::BrowInnerUp, Action::BrowOuterUp, Action::BrowUp, Action::BrowDown];
    let mut m = vec![0.0f64; scene.rig.vertex_count()];
    let mut names: Vec<&str> = Vec::new();
    for a in actions {
        for (v, x) in scene.field(a, Some(side)).into_iter().enumerate() {
            m[v] = m[v].max(x);
        }
        names.extend(scene.cues.iter().filter(|c| c.action == a && c.side.is_none_or(|s| s == side)).map(|c| c.name));
    }
    // Above the eye: over the eye's top (less a tenth of its height), or
    // the face's upper half without one.
    let floor = match eye {
        Some(e) => {
            let ys: Vec<f64> = e.picks.iter().map(|&v| scene.pos(v).y).collect();
            let (lo, hi) = (ys.iter().copied().fold(f64::INFINITY, f64::min), ys.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            hi - 0.1 * (hi - lo)
        }
        None => {
            let ys: Vec<f64> = scene.skin.iter().enumerate().filter(|(_, s)| **s).map(|(v, _)| scene.pos(v as u32).y).collect();
            0.5 * (ys.iter().copied().fold(f64::INFINITY, f64::min) + ys.iter().copied().fold(f64::NEG_INFINITY, f64::max))
        }
    };
    let n = scene.rig.vertex_count() as u32;
    let above = |v: u32| scene.pos(v).y > floor && scene.frame.side_of(&scene.pos(v)) == side;
    let top = (0..n).filter(|&v| above(v) && scene.own_seen[v as usize]).map(|v| m[v as usize]).fold(0.0, f64::max);
    if top > 0.0 {
        // A brow strip of its own: a part other than the skin that the brow
        // shapes move as much as anything, longer than it is wide.
        let mut best: Option<(u32, f64)> = None;
        for v in 0..n {
            let l = scene.labels[v as usize];
            if l != scene.skin_label && above(v) && m[v as usize] >= 0.5 * top && best.is_none_or(|b| m[v as usize] > b.1) {
                best = Some((l, m[v as usize]));
            }
        }
        if let Some((label, _)) = best {
            let part: Vec<u32> = (0..n).filter(|&v| scene.labels[v as usize] == label).collect();
            let pts: Vec<Vec3> = part.iter().map(|&v| scene.pos(v)).collect();
            let (c, axis) = principal_xy(&pts);
            let across = Vec3::new(-axis.y, axis.x, 0.0);
            let extent = |dir: &Vec3| {
                let s: Vec<f64> = pts.iter().map(|p| (p - c).dot(dir)).collect();
                s.iter().copied().fold(f64::NEG_INFINITY, f64::max) - s.iter().copied().fold(f64::INFINITY, f64::min)
            };
            let on_side = part.iter().all(|&v| scene.frame.side_of(&scene.pos(v)) == side);
            if on_side && extent(&axis) >= 3.0 * extent(&across) && part.len() >= 4 {
                let bins = (part.len() / 3).clamp(3, 24);
                let line = middle_line(scene, &part, bins, side, &|_| 0.0);
                let mask: Vec<bool> = (0..n).map(|v| scene.labels[v as usize] == label).collect();
                if let Some(w) = scene.walk_line(&line, &mask) {
                    let w = crate::straighten(scene.rig, &w, false, &[]);
                    return Ok(FoundChain {
                        region,
                        picks: w,
                        closed: false,
                        corners: Vec::new(),
                        how: format!(
                            "the middle line of the brow strip (a part of its own, {} vertices) `{}` move",
                            part.len(),
                            names.join("`, `")
                        ),
                        on_skin: true,
                        part: Some(label),
                    });
                }
            }
        }
        // On the skin: the ridge of the brow shapes' motion above the eye.
        let moved: Vec<u32> = (0..n).filter(|&v| scene.skin[v as usize] && above(v) && m[v as usize] >= 0.5 * top).collect();
        if moved.len() < 3 {
            return Err(format!(
                "{region}: the brow shapes (`{}`) move only {} vertices of the skin above the eye (too few for a chain); pick it in the monitor",
                names.join("`, `"),
                moved.len()
            ));
        }
        let ridge = ridge_of(scene, &|v| m[v as usize], &moved, true, 0.0);
        // Off the line: a column's top on a coarse mesh that the brow shapes
        // move less than the line beside it (within two edges across).
        let edge = |v: u32| {
            let nb = scene.neighbours(v);
            nb.iter().map(|&u| (scene.pos(u) - scene.pos(v)).norm()).sum::<f64>() / nb.len().max(1) as f64
        };
        let mut line: Vec<u32> = ridge
            .iter()
            .copied()
            .filter(|&v| {
                let (x, h) = (scene.pos(v).x, 2.0 * edge(v));
                let beside = ridge.iter().filter(|&&u| (scene.pos(u).x - x).abs() <= h).map(|&u| m[u as usize]).fold(0.0, f64::max);
                m[v as usize] >= 0.85 * beside
            })
            .collect();
        if side == Side::Right {
            line.reverse();
        }
        // The brow's whole length: where the ridge stops short of the ends of
        // what the brow shapes move (by a fifth of it or more), it is carried
        // on to them, each end the vertex moved most within a tenth of the
        // length of that end.
        let sx = |v: &u32| Frame::sign(side) * scene.pos(*v).x;
        let (lo, hi) = moved.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(sx(v)), b.max(sx(v))));
        let length = hi - lo;
        let end = |near: f64| {
            moved.iter().copied().filter(|v| (sx(v) - near).abs() <= 0.1 * length).max_by(|a, b| m[*a as usize].total_cmp(&m[*b as usize]))
        };
        let mut picks = line.clone();
        if let (Some(&first), Some(&last)) = (line.first(), line.last()) {
            if sx(&first) - lo > 0.2 * length {
                picks.splice(0..0, end(lo));
            }
            if hi - sx(&last) > 0.2 * length {
                picks.extend(end(hi));
            }
        } else {
            picks = end(lo).into_iter().chain(end(hi)).collect();
        }
        picks.dedup();
        // Through a few of them (the ridge's vertices step up and down
        // between columns; the walk between far picks runs straight).
        if picks.len() > 7 {
            let k = picks.len();
            picks = (0..7).map(|i| picks[i * (k - 1) / 6]).collect();
            picks.dedup();
        }
        let how = format!("the ridge of what `{}` move on the skin above the eye, from its inner to its outer end", names.join("`, `"));
        if let Some(w) = (picks.len() >= 2).then(|| scene.walk_line(&picks, scene.skin)).flatten().filter(|w| w.len() >= 3) {
            let w = crate::straighten(scene.rig, &w, false, &[]);
            return Ok(FoundChain { region, picks: w, closed: false, corners: Vec::new(), how, on_skin: true, part: None });
        }
    }
    // Without brow shapes: a line above the eye at half the eye's width.
    let Some(eye) = eye else {
        return Err(format!("{region}: not found (no brow shape, and no eye to place it above); pick it in the monitor"));
    };
    let pts: Vec<Vec3> = eye.picks.iter().map(|&v| scene.pos(v)).collect();
    let (lo, hi) = sketchface_core::mesh::bounds(&pts);
    let w = hi.x - lo.x;
    let (xi, xo) = if side == Side::Left { (lo.x, hi.x) } else { (hi.x, lo.x) };
    let a = scene.nearest_front(Vec3::new(xi, hi.y + 0.5 * w, hi.z)).ok_or("no skin")?;
    let b = scene.nearest_front(Vec3::new(xo, hi.y + 0.45 * w, hi.z)).ok_or("no skin")?;
    let w = scene.walk(&[a, b], false, scene.skin).ok_or_else(|| format!("{region}: the line above the eye does not walk on the skin"))?;
    Ok(FoundChain {
        region,
        picks: w,
        closed: false,
        corners: Vec::new(),
        how: "no brow shape: a line above the eye at half the eye's width".into(),
        on_skin: true,
        part: None,
    })
}

/// Holds the found chains to account (see the module docs): those that
/// fail are left out, each with a note saying why.
pub fn check(scene: &Scene<'_>, found: Vec<FoundChain>) -> (Vec<FoundChain>, Vec<String>) {
    let mut notes = Vec::new();
    let mut kept: Vec<FoundChain> = Vec::new();
    let blink = scene.field(Action::Blink, None);
    let mouthy = scene.field(Action::JawOpen, None);
    let mean = |c: &FoundChain, f: &[f64]| c.picks.iter().map(|&v| f[v as usize]).sum::<f64>() / c.picks.len().max(1) as f64;
    let centre = |c: &FoundChain| scene.centre(&c.picks);
    for c in found {
        let min = if c.closed { 4 } else { 3 };
        if c.picks.len() < min {
            notes.push(format!(
                "{}: found ({}) but only {} vertices long, too few for a chain; pick it in the monitor",
                c.region,
                c.how,
                c.picks.len()
            ));
            continue;
        }
        if let Some(other) = kept.iter().find(|k| k.picks.iter().any(|v| c.picks.contains(v))) {
            notes.push(format!(
                "{}: found ({}) but it shares vertices with `{}`: left out; pick it in the monitor",
                c.region, c.how, other.region
            ));
            continue;
        }
        let side = match c.region.as_str() {
            "eye_l" | "brow_l" => Some(Side::Left),
            "eye_r" | "brow_r" => Some(Side::Right),
            _ => None,
        };
        if let Some(s) = side {
            let wrong = c.picks.iter().filter(|&&v| scene.frame.side_of(&scene.pos(v)) != s).count();
            if 10 * wrong > c.picks.len() {
                notes.push(format!(
                    "{}: found ({}) but {wrong} of its {} vertices lie on the other side of the face: left out",
                    c.region,
                    c.how,
                    c.picks.len()
                ));
                continue;
            }
        }
        if c.region.starts_with("eye") {
            let (b, mo) = (mean(&c, &blink), mean(&c, &mouthy));
            if mo > b {
                notes.push(format!(
                    "{}: found ({}) but the jaw-open shapes move it more than the blink does (it lies on the mouth): left out",
                    c.region, c.how
                ));
                continue;
            }
            if let Some(m) = kept.iter().find(|k| k.region == "mouth")
                && centre(&c).y <= centre(m).y
            {
                notes.push(format!("{}: found ({}) but not above the mouth: left out", c.region, c.how));
                continue;
            }
        }
        if let Some(side) = c.region.strip_prefix("brow_")
            && let Some(e) = kept.iter().find(|k| k.region == format!("eye_{side}"))
            && centre(&c).y <= centre(e).y
        {
            notes.push(format!("{}: found ({}) but not above its eye: left out", c.region, c.how));
            continue;
        }
        kept.push(c);
    }
    (kept, notes)
}
