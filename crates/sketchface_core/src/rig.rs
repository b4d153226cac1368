//! Blendshape rigs: `B(w) = B_0 + sum_k w_k (B_k - B_0)`.
//!
//! The neutral `B_0` is a [`Mesh`]; each shape stores only the vertices it
//! moves, as sparse `f32` deltas (the precision OBJ and glTF carry). Named
//! landmark chains and vertex groups travel with the rig.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::Vec3;
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::mesh::Topology;
use crate::units::{LengthUnit, UnitSource};
use crate::weld::Weld;
use std::sync::Arc;

/// The default sparsity threshold of shapes built from full meshes: the
/// `f32` precision of the mesh's largest coordinate
/// (`f32::EPSILON * max |coordinate|`). See
/// [`crate::RigReadOptions::delta_epsilon`].
pub fn default_delta_epsilon(mesh: &Mesh) -> f64 {
    let max = mesh.positions.iter().flat_map(|p| p.iter().map(|c| c.abs())).fold(0.0, f64::max);
    f32::EPSILON as f64 * max
}

/// One blendshape as sparse per-vertex deltas from the neutral.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    /// Name, e.g. `jawOpen`; unique in its rig.
    pub name: String,
    indices: Vec<u32>,
    deltas: Vec<[f32; 3]>,
    /// The largest delta length (F1's prior asks for it on every fit it
    /// prepares: kept, not recomputed over the deltas each time).
    max_displacement: f64,
}

/// The largest length of `deltas` (one root of the largest squared length).
fn largest(deltas: &[[f32; 3]]) -> f64 {
    deltas.iter().map(|d| (d[0] as f64).powi(2) + (d[1] as f64).powi(2) + (d[2] as f64).powi(2)).fold(0.0, f64::max).sqrt()
}

/// How much a shape moves the mesh.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ShapeStats {
    pub name: String,
    /// Vertices with a non-zero delta.
    pub moved_vertices: usize,
    /// Largest delta length, in the rig's units.
    pub max_displacement: f64,
}

impl Shape {
    /// Builds a shape from sparse entries. Indices must be strictly
    /// increasing; zero deltas are dropped.
    ///
    /// # Errors
    /// [`Error::Invalid`] when indices are unsorted, repeated, or lengths differ.
    pub fn from_sparse(name: impl Into<String>, indices: Vec<u32>, deltas: Vec<[f32; 3]>) -> Result<Self> {
        let name = name.into();
        if indices.len() != deltas.len() {
            return Err(Error::invalid(
                format!("shape `{name}`"),
                format!("{} indices for {} deltas", indices.len(), deltas.len()),
                "give one delta per index",
            ));
        }
        if let Some(w) = indices.windows(2).find(|w| w[0] >= w[1]) {
            return Err(Error::invalid(
                format!("shape `{name}`"),
                format!("vertex indices not strictly increasing ({} then {})", w[0], w[1]),
                "sort the sparse entries and merge repeated vertices",
            ));
        }
        if let Some(d) = deltas.iter().find(|d| !d.iter().all(|c| c.is_finite())) {
            return Err(Error::invalid(
                format!("shape `{name}`"),
                format!("non-finite delta {d:?}"),
                "every coordinate must be a finite number",
            ));
        }
        let (indices, deltas): (Vec<u32>, Vec<[f32; 3]>) =
            indices.into_iter().zip(deltas).filter(|(_, d)| d.iter().any(|&c| c != 0.0)).unzip();
        let max_displacement = largest(&deltas);
        Ok(Self { name, indices, deltas, max_displacement })
    }

    /// Builds a shape from a full target mesh: keeps the vertices whose delta
    /// from the neutral is longer than `epsilon`.
    ///
    /// `neutral` and `target` are #V positions each.
    pub fn from_target(name: impl Into<String>, neutral: &[Vec3], target: &[Vec3], epsilon: f64) -> Self {
        let mut indices = Vec::new();
        let mut deltas = Vec::new();
        for (i, (a, b)) in neutral.iter().zip(target).enumerate() {
            let d = b - a;
            if d.norm() > epsilon {
                indices.push(i as u32);
                deltas.push([d.x as f32, d.y as f32, d.z as f32]);
            }
        }
        let max_displacement = largest(&deltas);
        Self { name: name.into(), indices, deltas, max_displacement }
    }

    /// Vertex indices this shape moves, ascending.
    pub fn indices(&self) -> &[u32] {
        &self.indices
    }

    /// The deltas, one per entry of [`Shape::indices`].
    pub fn deltas(&self) -> &[[f32; 3]] {
        &self.deltas
    }

    /// `(vertex, delta)` pairs.
    pub fn iter(&self) -> impl Iterator<Item = (usize, Vec3)> + '_ {
        self.indices.iter().zip(&self.deltas).map(|(&i, d)| (i as usize, Vec3::new(d[0] as f64, d[1] as f64, d[2] as f64)))
    }

    /// The delta of one vertex (zero where the shape does not move it).
    pub fn delta(&self, vertex: usize) -> Vec3 {
        match self.indices.binary_search(&(vertex as u32)) {
            Ok(k) => {
                let d = self.deltas[k];
                Vec3::new(d[0] as f64, d[1] as f64, d[2] as f64)
            }
            Err(_) => Vec3::zeros(),
        }
    }

    /// The largest delta length, in the rig's units.
    pub fn max_displacement(&self) -> f64 {
        self.max_displacement
    }

    /// Moved vertex count and largest displacement.
    pub fn stats(&self) -> ShapeStats {
        ShapeStats { name: self.name.clone(), moved_vertices: self.indices.len(), max_displacement: self.max_displacement }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        self.name.capacity() + self.indices.capacity() * 4 + self.deltas.capacity() * 12
    }
}

/// An ordered chain of landmark vertices (the paper's "attention vertices").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LandmarkSet {
    /// Vertex indices in chain order.
    pub vertices: Vec<u32>,
    /// Whether the chain is a closed loop (eye, lip outline) or open (brow).
    #[serde(default)]
    pub closed: bool,
    /// Corner vertices (e.g. the two mouth corners); each is in `vertices`.
    #[serde(default)]
    pub corners: Vec<u32>,
}

impl LandmarkSet {
    /// Checks the set against a vertex count.
    ///
    /// # Errors
    /// [`Error::Invalid`] for an empty or too short chain, an out-of-range or
    /// repeated vertex, or a corner that is not on the chain.
    pub fn validate(&self, name: &str, vertex_count: usize) -> Result<()> {
        let ctx = format!("landmark set `{name}`");
        let min = if self.closed { 3 } else { 2 };
        if self.vertices.len() < min {
            return Err(Error::invalid(
                ctx,
                format!("{} vertices; a {} chain needs at least {min}", self.vertices.len(), if self.closed { "closed" } else { "open" }),
                "list more vertices",
            ));
        }
        for (k, &v) in self.vertices.iter().enumerate() {
            if v as usize >= vertex_count {
                return Err(Error::invalid(
                    ctx,
                    format!("vertex {v} (entry {k}) is out of range: the mesh has {vertex_count} vertices"),
                    "use 0-based vertex indices of this rig",
                ));
            }
            if self.vertices[..k].contains(&v) {
                return Err(Error::invalid(ctx, format!("vertex {v} appears twice"), "list each vertex once"));
            }
        }
        for c in &self.corners {
            if !self.vertices.contains(c) {
                return Err(Error::invalid(
                    ctx,
                    format!("corner {c} is not one of the chain's vertices"),
                    "a corner must be a vertex of the chain",
                ));
            }
        }
        Ok(())
    }
}

/// One mesh of the file a rig was read from (glTF: each drawn mesh).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RigPart {
    /// The mesh's (or its node's) name.
    pub name: String,
    /// Its first vertex in the rig and its vertex count.
    pub first: u32,
    pub count: u32,
    /// Whether it was posed by a skin.
    pub skinned: bool,
    /// How many morph targets it carries.
    pub shapes: usize,
}

/// A blendshape rig.
#[derive(Clone, Debug)]
pub struct Rig {
    /// Display name (the folder or file it came from, or `builtin`).
    pub name: String,
    /// `B_0`.
    pub neutral: Mesh,
    /// `B_1..B_n`, with unique names.
    pub shapes: Vec<Shape>,
    /// Named landmark chains.
    pub landmarks: BTreeMap<String, LandmarkSet>,
    /// Named vertex groups (regions of interest, lifting surfaces, rigid parts).
    pub groups: BTreeMap<String, Vec<u32>>,
    /// The unit the coordinates are in (for IO and display only: the method
    /// uses [`Rig::length_scale`]).
    pub unit: LengthUnit,
    /// Where [`Rig::unit`] came from.
    pub unit_source: UnitSource,
    /// [`crate::units::length_scale`], measured when the rig was built.
    length_scale: f64,
    /// Coincident copies of vertices (UV seams, hard edges), found when the
    /// rig was built.
    weld: Option<Arc<Weld>>,
    /// The meshes it was read from, where the format has several (for
    /// `info`); empty otherwise.
    pub parts: Vec<RigPart>,
    /// What the reader noticed and did not act on (extensions not needed,
    /// names it gave), for `info`.
    pub notes: Vec<String>,
    /// The file the rig was read from, where a result can be written back
    /// into it (glTF); `None` for other rigs and transformed ones.
    pub source: Option<std::path::PathBuf>,
    /// [`Rig::exact_blends`], found on first use.
    exact_blends: std::sync::OnceLock<Arc<Vec<crate::selection::Blend>>>,
    /// [`Rig::near_blends`], found on first use.
    near_blends: std::sync::OnceLock<Arc<Vec<crate::selection::Blend>>>,
    /// Which way the face looks where the file says it (VRM).
    declared_facing: Option<crate::facing::Facing>,
    /// [`Rig::facing`] found from the geometry, on first use.
    found_facing: std::sync::OnceLock<crate::facing::Facing>,
    /// [`Rig::toggles`], found on first use.
    toggles: std::sync::OnceLock<Arc<Vec<crate::toggles::Toggle>>>,
    /// [`Rig::landmark_deltas`], per landmark list asked for.
    landmark_deltas: LandmarkDeltas,
}

/// The shapes' deltas at landmark lists asked for ([`Rig::landmark_deltas`]).
/// A clone starts empty: a rig cloned to be changed never sees deltas of
/// the rig it came from.
#[derive(Default)]
struct LandmarkDeltas(std::sync::Mutex<Vec<KeptDeltas>>);

/// A landmark list and the shapes' deltas at it.
type KeptDeltas = (Vec<u32>, Arc<nalgebra::DMatrix<f64>>);

impl Clone for LandmarkDeltas {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl std::fmt::Debug for LandmarkDeltas {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("LandmarkDeltas")
    }
}

/// The largest residual of a near blend ([`Rig::near_blends`]).
pub const NEAR_BLEND: f64 = 0.6;

/// Landmark lists whose deltas a rig keeps.
const LANDMARK_DELTAS_KEPT: usize = 8;

impl Rig {
    /// Builds a rig, checking names, indices, landmarks and groups.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the shape, set or group at fault.
    pub fn new(
        name: impl Into<String>,
        neutral: Mesh,
        shapes: Vec<Shape>,
        landmarks: BTreeMap<String, LandmarkSet>,
        groups: BTreeMap<String, Vec<u32>>,
    ) -> Result<Self> {
        let name = name.into();
        let n = neutral.vertex_count();
        let mut seen = std::collections::HashSet::new();
        for s in &shapes {
            if !seen.insert(s.name.as_str()) {
                return Err(Error::invalid(
                    format!("rig `{name}`"),
                    format!("two shapes are named `{}`", s.name),
                    "give every shape a unique name",
                ));
            }
            if let Some(&last) = s.indices.last()
                && last as usize >= n
            {
                return Err(Error::invalid(
                    format!("shape `{}`", s.name),
                    format!("moves vertex {last} but the neutral has {n} vertices"),
                    "shapes must have the neutral's vertex count",
                ));
            }
        }
        for (k, set) in &landmarks {
            set.validate(k, n)?;
        }
        for (k, g) in &groups {
            if let Some(v) = g.iter().find(|&&v| v as usize >= n) {
                return Err(Error::invalid(
                    format!("vertex group `{k}`"),
                    format!("vertex {v} is out of range: the mesh has {n} vertices"),
                    "use 0-based vertex indices of this rig",
                ));
            }
        }
        let length_scale = crate::units::length_scale(&neutral, &shapes);
        let unit = LengthUnit::guess(crate::units::face_size(&neutral, &shapes));
        let weld = Weld::find(&neutral, &shapes).map(Arc::new);
        Ok(Self {
            name,
            neutral,
            shapes,
            landmarks,
            groups,
            unit,
            unit_source: UnitSource::Guessed,
            length_scale,
            weld,
            parts: Vec::new(),
            notes: Vec::new(),
            source: None,
            exact_blends: Default::default(),
            near_blends: Default::default(),
            declared_facing: None,
            found_facing: Default::default(),
            toggles: Default::default(),
            landmark_deltas: Default::default(),
        })
    }

    /// The shapes that are exact blends of others (within 1 % by least
    /// squares, the most local shapes kept as the basis: a VRM `blink` of
    /// `blink_l` and `blink_r`, visemes made from ARKit shapes), found once.
    pub fn exact_blends(&self) -> &[crate::selection::Blend] {
        self.exact_blends.get_or_init(|| Arc::new(crate::selection::blends(self, &[], 0.01)))
    }

    /// Shapes of families made for other uses ([`crate::shape_names::runtime_family`]:
    /// visemes, VRM presets, VRoid's `Fcl_` groups) that the rig's basic
    /// shapes ([`crate::shape_names::is_standard`]) explain within 60 %
    /// (relative least-squares residual against all of them), where the rig carries at least 8
    /// basic shapes: near blends, which F1's animator prior makes pay more
    /// than the basic shapes for the same motion. Found once.
    pub fn near_blends(&self) -> &[crate::selection::Blend] {
        self.near_blends.get_or_init(|| {
            let basic: Vec<bool> = self.shapes.iter().map(|s| crate::shape_names::is_standard(&s.name)).collect();
            if basic.iter().filter(|&&b| b).count() < 8 {
                return Arc::new(Vec::new());
            }
            let basis: Vec<usize> = (0..self.shapes.len()).filter(|&k| basic[k]).collect();
            let family: Vec<usize> = (0..self.shapes.len())
                .filter(|&k| !basic[k] && crate::shape_names::runtime_family(&self.shapes[k].name).is_some())
                .collect();
            Arc::new(crate::selection::explained_by(self, &basis, &family).into_iter().filter(|b| b.residual <= NEAR_BLEND).collect())
        })
    }

    /// Which way the face looks: as the file says (VRM 0.x faces -Z, VRM
    /// 1.0 +Z), else found from the geometry ([`crate::facing::find`]),
    /// once.
    pub fn facing(&self) -> crate::facing::Facing {
        match &self.declared_facing {
            Some(f) => f.clone(),
            None => self.found_facing.get_or_init(|| crate::facing::find(&self.neutral, &self.shapes)).clone(),
        }
    }

    /// The same rig with the way its face looks stated (builder style).
    pub fn with_facing(mut self, facing: crate::facing::Facing) -> Self {
        self.declared_facing = Some(facing);
        self
    }

    /// The shapes that toggle a part ([`crate::toggles`]: shrink it to a
    /// point or move it away), found once.
    pub fn toggles(&self) -> &[crate::toggles::Toggle] {
        self.toggles.get_or_init(|| Arc::new(crate::toggles::toggles(&self.neutral, &self.shapes)))
    }

    /// The shapes' deltas at `landmarks`: shapes x (3 landmarks), landmark
    /// `k`'s x, y, z in columns `3k..3k + 3` (zero where a shape leaves it;
    /// a vertex out of range reads as left). Kept per landmark list: F1
    /// reads them every run, and finding them in each shape's sparse vertex
    /// list is a cache miss per shape and landmark (about 1 ms a run on
    /// ICT's 57 shapes and 68 landmarks).
    pub fn landmark_deltas(&self, landmarks: &[u32]) -> Arc<nalgebra::DMatrix<f64>> {
        if let Ok(kept) = self.landmark_deltas.0.lock()
            && let Some((_, d)) = kept.iter().find(|(l, _)| l.as_slice() == landmarks)
        {
            return d.clone();
        }
        let (n, m) = (self.shapes.len(), landmarks.len());
        let mut dt = nalgebra::DMatrix::zeros(n, 3 * m);
        // Each shape's (sorted) vertices searched for the landmarks in
        // vertex order, each search from where the last one ended.
        let mut order: Vec<usize> = (0..m).collect();
        order.sort_unstable_by_key(|&k| landmarks[k]);
        for (s, shape) in self.shapes.iter().enumerate() {
            let (indices, deltas) = (shape.indices(), shape.deltas());
            let mut from = 0;
            for &k in &order {
                let v = landmarks[k];
                from += indices[from..].partition_point(|&x| x < v);
                if indices.get(from) == Some(&v) {
                    let d = deltas[from];
                    for c in 0..3 {
                        dt[(s, 3 * k + c)] = d[c] as f64;
                    }
                }
            }
        }
        let dt = Arc::new(dt);
        if let Ok(mut kept) = self.landmark_deltas.0.lock() {
            if kept.len() >= LANDMARK_DELTAS_KEPT {
                kept.remove(0);
            }
            kept.push((landmarks.to_vec(), dt.clone()));
        }
        dt
    }

    /// The copies of vertices the exporter split (see [`crate::weld`]).
    pub fn weld(&self) -> Option<&Weld> {
        self.weld.as_deref()
    }

    /// The surface the method works on: the neutral's faces with split
    /// copies welded ([`Weld::topology`]), or the neutral's own.
    pub fn method_topology(&self) -> &Arc<Topology> {
        self.weld.as_ref().map_or(&self.neutral.topology, |w| &w.topology)
    }

    /// The representative of a vertex's copies (itself when it has none).
    pub fn representative(&self, v: u32) -> u32 {
        self.weld.as_ref().and_then(|w| w.rep.get(v as usize).copied()).unwrap_or(v)
    }

    /// Vertices in `set` replaced by their representatives, without repeats,
    /// in order.
    pub fn representatives(&self, set: &[u32]) -> Vec<u32> {
        if self.weld.is_none() {
            return set.to_vec();
        }
        let mut seen = std::collections::HashSet::new();
        set.iter().map(|&v| self.representative(v)).filter(|v| seen.insert(*v)).collect()
    }

    /// Gives every copy its representative's position (#V positions).
    pub fn spread_to_copies(&self, positions: &mut [Vec3]) {
        if let Some(w) = &self.weld {
            for (v, &r) in w.rep.iter().enumerate() {
                if r as usize != v && v < positions.len() {
                    positions[v] = positions[r as usize];
                }
            }
        }
    }

    /// The same rig with the meshes it came from and the reader's notes
    /// (builder style).
    pub fn with_parts(mut self, parts: Vec<RigPart>, notes: Vec<String>) -> Self {
        self.parts = parts;
        self.notes = notes;
        self
    }

    /// The same rig with its unit stated (builder style).
    pub fn with_unit(mut self, unit: LengthUnit, source: UnitSource) -> Self {
        self.unit = unit;
        self.unit_source = source;
        self
    }

    /// The rig's length scale ([`crate::units::length_scale`]: 1 on
    /// ICT-FaceKit in centimetres), which every length-bearing parameter
    /// of the method is relative to. Measured when the rig was built.
    pub fn length_scale(&self) -> f64 {
        self.length_scale
    }

    /// The face's size in the rig's unit ([`crate::units::face_size`]: the
    /// bounding-box diagonal of what the shapes move).
    pub fn face_size(&self) -> f64 {
        crate::units::face_size(&self.neutral, &self.shapes)
    }

    /// The rig scaled by `factor` about the origin, then moved by
    /// `translation`: positions `factor * p + translation`, deltas `factor *
    /// d` (in `f32`, as stored). Landmarks, groups and the unit are kept;
    /// the length scale is measured again.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a factor that is not finite and positive.
    pub fn transformed(&self, factor: f64, translation: Vec3) -> Result<Self> {
        if !factor.is_finite() || factor <= 0.0 || !translation.iter().all(|c| c.is_finite()) {
            return Err(Error::invalid(
                format!("rig `{}`", self.name),
                format!("scale factor {factor}"),
                "scale by a finite positive factor",
            ));
        }
        let positions = self.neutral.positions.iter().map(|p| p * factor + translation).collect();
        let neutral = Mesh::new(&self.name, positions, self.neutral.topology.clone())?;
        let shapes = self
            .shapes
            .iter()
            .map(|s| {
                let deltas: Vec<[f32; 3]> = s.deltas.iter().map(|d| d.map(|c| (c as f64 * factor) as f32)).collect();
                Shape { name: s.name.clone(), indices: s.indices.clone(), max_displacement: largest(&deltas), deltas }
            })
            .collect();
        let mut rig = self.remade(neutral, shapes)?;
        rig.declared_facing = self.declared_facing.clone();
        Ok(rig)
    }

    /// This rig's name, landmarks, groups, unit, parts and notes on a new
    /// neutral and shapes (measured again).
    fn remade(&self, neutral: Mesh, shapes: Vec<Shape>) -> Result<Self> {
        let mut rig = Self::new(self.name.clone(), neutral, shapes, self.landmarks.clone(), self.groups.clone())?;
        rig.unit = self.unit;
        rig.unit_source = self.unit_source;
        rig.parts = self.parts.clone();
        rig.notes = self.notes.clone();
        Ok(rig)
    }

    /// The rig turned by the rotation `r` about the origin (positions and
    /// deltas `r p`, `r d`, in `f32` as stored; a stated facing turned
    /// with it). Landmarks, groups, the unit and the parts are kept.
    ///
    /// # Errors
    /// [`Error::Invalid`] when `r` is not a rotation (orthonormal, determinant 1).
    pub fn rotated(&self, r: &nalgebra::Matrix3<f64>) -> Result<Self> {
        let orthonormal = (r.transpose() * r - nalgebra::Matrix3::identity()).norm() < 1e-9 && (r.determinant() - 1.0).abs() < 1e-9;
        if !orthonormal {
            return Err(Error::invalid(
                format!("rig `{}`", self.name),
                "the turn is not a rotation",
                "give an orthonormal matrix of determinant 1",
            ));
        }
        let positions = self.neutral.positions.iter().map(|p| r * p).collect();
        let neutral = Mesh::new(&self.name, positions, self.neutral.topology.clone())?;
        let shapes = self
            .shapes
            .iter()
            .map(|s| {
                let deltas: Vec<[f32; 3]> = s
                    .deltas
                    .iter()
                    .map(|d| {
                        let q = r * Vec3::new(d[0] as f64, d[1] as f64, d[2] as f64);
                        [q.x as f32, q.y as f32, q.z as f32]
                    })
                    .collect();
                Shape { name: s.name.clone(), indices: s.indices.clone(), max_displacement: largest(&deltas), deltas }
            })
            .collect();
        let mut rig = self.remade(neutral, shapes)?;
        rig.declared_facing =
            self.declared_facing.as_ref().map(|f| crate::facing::Facing { forward: r * f.forward, up: r * f.up, ..f.clone() });
        Ok(rig)
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.neutral.vertex_count()
    }

    /// Index of the shape with this name.
    pub fn shape_index(&self, name: &str) -> Option<usize> {
        self.shapes.iter().position(|s| s.name == name)
    }

    /// Shape names in order.
    pub fn shape_names(&self) -> Vec<&str> {
        self.shapes.iter().map(|s| s.name.as_str()).collect()
    }

    /// `B(w)`: the neutral plus weighted deltas. `weights` has one entry per
    /// shape.
    ///
    /// # Panics
    /// If `weights.len() != shapes.len()` (a programming error, not input).
    pub fn evaluate(&self, weights: &[f64]) -> Vec<Vec3> {
        assert_eq!(weights.len(), self.shapes.len(), "one weight per shape");
        let mut p = self.neutral.positions.clone();
        for (s, &w) in self.shapes.iter().zip(weights) {
            if w == 0.0 {
                continue;
            }
            for (i, d) in s.iter() {
                p[i] += w * d;
            }
        }
        p
    }

    /// The full positions of shape `k` (`B_k = B_0 + delta_k`).
    pub fn shape_positions(&self, k: usize) -> Vec<Vec3> {
        let mut p = self.neutral.positions.clone();
        for (i, d) in self.shapes[k].iter() {
            p[i] += d;
        }
        p
    }

    /// Weights from a name → value map; unknown names are an error.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the unknown shape or non-finite value.
    pub fn weights_from_map(&self, map: &BTreeMap<String, f64>) -> Result<Vec<f64>> {
        let mut w = vec![0.0; self.shapes.len()];
        for (name, &v) in map {
            let k = self.shape_index(name).ok_or_else(|| {
                Error::invalid(
                    "weights",
                    format!("rig `{}` has no shape `{name}`", self.name),
                    format!("use one of: {}", self.shape_names().join(", ")),
                )
            })?;
            if !v.is_finite() {
                return Err(Error::invalid("weights", format!("weight of `{name}` is {v}"), "use a finite number"));
            }
            w[k] = v;
        }
        Ok(w)
    }

    /// Moved vertices and largest displacement of every shape.
    pub fn shape_stats(&self) -> Vec<ShapeStats> {
        self.shapes.iter().map(Shape::stats).collect()
    }

    /// Heap bytes held by the rig (positions, topology, deltas, sets).
    pub fn heap_bytes(&self) -> usize {
        self.neutral.positions.capacity() * std::mem::size_of::<Vec3>()
            + self.neutral.topology.heap_bytes()
            + self.shapes.iter().map(Shape::heap_bytes).sum::<usize>()
            + self.landmarks.values().map(|l| l.vertices.capacity() * 4 + l.corners.capacity() * 4).sum::<usize>()
            + self.groups.values().map(|g| g.capacity() * 4).sum::<usize>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Topology;
    use std::sync::Arc;

    fn tri_rig() -> Rig {
        let t = Arc::new(Topology::from_triangles("t", 3, &[[0, 1, 2]]).unwrap());
        let neutral = Mesh::new("t", vec![Vec3::zeros(), Vec3::x(), Vec3::y()], t).unwrap();
        let up = Shape::from_sparse("up", vec![2], vec![[0.0, 0.0, 1.0]]).unwrap();
        let out = Shape::from_sparse("out", vec![0, 1], vec![[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]).unwrap();
        Rig::new("tri", neutral, vec![up, out], BTreeMap::new(), BTreeMap::new()).unwrap()
    }

    #[test]
    fn evaluate_blends_sparse_deltas() {
        let rig = tri_rig();
        let p = rig.evaluate(&[0.5, 2.0]);
        assert_eq!(p[0], Vec3::new(-2.0, 0.0, 0.0));
        assert_eq!(p[1], Vec3::new(3.0, 0.0, 0.0));
        assert_eq!(p[2], Vec3::new(0.0, 1.0, 0.5));
        assert_eq!(rig.shapes[1].delta(1), Vec3::x());
        assert_eq!(rig.shapes[1].delta(2), Vec3::zeros());
    }

    #[test]
    fn landmark_deltas_are_each_shapes_deltas_kept_per_list_and_not_cloned() {
        let rig = tri_rig();
        // Landmarks out of vertex order, one moved by no shape of the two.
        let landmarks = [2u32, 0, 1];
        let d = rig.landmark_deltas(&landmarks);
        for (s, shape) in rig.shapes.iter().enumerate() {
            for (k, &v) in landmarks.iter().enumerate() {
                let want = shape.delta(v as usize);
                for c in 0..3 {
                    assert_eq!(d[(s, 3 * k + c)], want[c], "shape {s} landmark {k}");
                }
            }
        }
        // Kept: the same matrix again; another list, its own.
        assert!(Arc::ptr_eq(&d, &rig.landmark_deltas(&landmarks)));
        assert_eq!(rig.landmark_deltas(&[1]).ncols(), 3);
        // A clone changed afterwards reads its own deltas, not the kept ones.
        let mut moved = rig.clone();
        moved.shapes[0] = Shape::from_sparse("up", vec![2], vec![[0.0, 0.0, 3.0]]).unwrap();
        assert_eq!(moved.landmark_deltas(&landmarks)[(0, 2)], 3.0);
        assert_eq!(rig.landmark_deltas(&landmarks)[(0, 2)], 1.0);
    }

    #[test]
    fn from_target_keeps_only_moved_vertices() {
        let a = vec![Vec3::zeros(), Vec3::x(), Vec3::y()];
        let mut b = a.clone();
        b[1].z = 0.25;
        b[2].z = 1e-9;
        let s = Shape::from_target("s", &a, &b, 1e-6);
        assert_eq!(s.indices(), &[1]);
        assert_eq!(s.stats().max_displacement, 0.25);
    }

    #[test]
    fn bad_rigs_are_rejected() {
        let rig = tri_rig();
        let dup = Rig::new("x", rig.neutral.clone(), vec![rig.shapes[0].clone(), rig.shapes[0].clone()], BTreeMap::new(), BTreeMap::new());
        assert!(dup.unwrap_err().to_string().contains("two shapes are named `up`"));
        let far = Shape::from_sparse("far", vec![9], vec![[1.0, 0.0, 0.0]]).unwrap();
        let e = Rig::new("x", rig.neutral.clone(), vec![far], BTreeMap::new(), BTreeMap::new()).unwrap_err();
        assert!(e.to_string().contains("moves vertex 9"), "{e}");
        assert!(Shape::from_sparse("u", vec![2, 1], vec![[0.0; 3]; 2]).is_err());
        let mut lm = BTreeMap::new();
        lm.insert("m".to_owned(), LandmarkSet { vertices: vec![0, 1, 5], closed: true, corners: vec![] });
        let e = Rig::new("x", rig.neutral.clone(), vec![], lm, BTreeMap::new()).unwrap_err();
        assert!(e.to_string().contains("vertex 5 (entry 2) is out of range"), "{e}");
        let w = rig.weights_from_map(&[("nope".to_owned(), 1.0)].into_iter().collect());
        assert!(w.unwrap_err().to_string().contains("no shape `nope`"));
    }
}
