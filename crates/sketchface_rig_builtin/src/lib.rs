//! The built-in rig: a stylised character head generated in code.
//!
//! No data files: the head is a latitude/longitude sphere, shaped into a head
//! and sculpted with smooth displacement fields (nose, eye sockets, lids,
//! brows, cheeks, lips, chin). Grid rows are bent around the eyes and the
//! mouth so that the landmark chains are edge loops of the mesh that follow
//! the feature lines exactly (see [`chart`]). The mouth is a real opening
//! (the lips are split along the mouth line) closed by a mouth bag, so the
//! surface is a closed, consistently oriented 2-manifold and `jawOpen`
//! opens it.
//!
//! Units are centimetres, the face looks toward +z, y is up, the
//! character's left is +x (as in ICT-FaceKit); `_L` shapes move the +x side.
//!
//! Landmark sets: `mouth` (outer lip loop, closed, corners at the two mouth
//! corners), `eye_l`, `eye_r` (lid openings, closed), `brow_l`, `brow_r`
//! (open). Vertex groups: `skin` (all but the mouth bag: the lifting
//! surface), `face` (the front of the head: the default region of interest),
//! `mouth_bag`.

mod chart;
mod shapes;
pub mod toon;

use std::collections::BTreeMap;
use std::sync::Arc;

use sketchface_core::{Camera, LandmarkSet, Mesh, Projection, Result, Rig, Shape, Topology, Vec3};

pub use chart::HeadLayout;
pub use toon::{TOON, TOON_LOWPOLY, toon_camera, toon_lowpoly_rig, toon_rig};

/// The word that selects the built-in rig wherever a rig path is accepted.
pub const BUILTIN: &str = "builtin";

/// Whether a rig argument names a rig built in code (`builtin`, `toon`,
/// `toon-lowpoly`) rather than a path.
pub fn is_built_in(name: &str) -> bool {
    matches!(name, BUILTIN | TOON | TOON_LOWPOLY)
}

/// The rig built in code under `name`, if it names one.
pub fn built_in(name: &str) -> Option<Result<Rig>> {
    match name {
        BUILTIN => Some(builtin_rig()),
        TOON => Some(toon_rig()),
        TOON_LOWPOLY => Some(toon_lowpoly_rig()),
        _ => None,
    }
}

/// The camera made for a rig built in code, if `name` names one.
pub fn built_in_camera(name: &str) -> Option<Camera> {
    match name {
        BUILTIN => Some(builtin_camera()),
        TOON | TOON_LOWPOLY => Some(toon_camera()),
        _ => None,
    }
}

/// Builds the built-in rig (deterministic; a few milliseconds).
///
/// # Errors
/// Never in a released build (the construction is checked by tests); the
/// `Result` carries the core validation of the generated data.
pub fn builtin_rig() -> Result<Rig> {
    let head = chart::Head::new();
    let neutral_positions = head.neutral_positions();
    let topology = Arc::new(Topology::from_polygons("builtin rig", head.vertex_count(), &head.face_sizes(), head.face_indices(), None)?);
    let neutral = Mesh::new("builtin rig", neutral_positions.clone(), topology)?;
    let epsilon = sketchface_core::rig::default_delta_epsilon(&neutral);
    let shapes: Vec<Shape> =
        shapes::all(&head).into_iter().map(|(name, target)| Shape::from_target(name, &neutral_positions, &target, epsilon)).collect();
    let mut landmarks = BTreeMap::new();
    landmarks.insert("mouth".to_owned(), LandmarkSet { vertices: head.mouth_loop(), closed: true, corners: head.mouth_corners().to_vec() });
    for (side, name) in [(1.0, "eye_l"), (-1.0, "eye_r")] {
        landmarks.insert(name.to_owned(), LandmarkSet { vertices: head.eye_loop(side), closed: true, corners: Vec::new() });
    }
    for (side, name) in [(1.0, "brow_l"), (-1.0, "brow_r")] {
        landmarks.insert(name.to_owned(), LandmarkSet { vertices: head.brow_chain(side), closed: false, corners: Vec::new() });
    }
    let mut groups = BTreeMap::new();
    groups.insert("skin".to_owned(), head.skin_vertices());
    groups.insert("face".to_owned(), head.face_vertices());
    groups.insert("mouth_bag".to_owned(), head.bag_vertices());
    // Modelled in centimetres: a 22 cm tall head.
    Ok(Rig::new(BUILTIN, neutral, shapes, landmarks, groups)?
        .with_unit(sketchface_core::LengthUnit::Centimetre, sketchface_core::UnitSource::Declared))
}

/// A camera that frames the built-in head from the front: perspective,
/// eye (0, 0, 60), target the origin, 25 degrees, 1024 x 1024 pixels.
pub fn builtin_camera() -> Camera {
    Camera {
        eye: Vec3::new(0.0, 0.0, 60.0),
        target: Vec3::zeros(),
        up: Vec3::y(),
        projection: Projection::Perspective { fov_y_degrees: 25.0 },
        width: 1024,
        height: 1024,
    }
}

#[cfg(test)]
mod tests;
