//! Core of sketchface: the shared data types and the plugin traits.
//!
//! Everything a plugin implements is defined here and nowhere else:
//!
//! | trait | what it does | ids |
//! |---|---|---|
//! | [`MeshIo`] | reads and writes rigs and meshes (OBJ folders, glTF) | `io.obj`, `io.gltf` |
//! | [`SketchSource`] | reads an artist's 2D strokes (SVG, JSON) | `sketch.svg`, `sketch.json` |
//! | [`CorrespondenceStrategy`] | decides which stroke point each landmark goes to | `correspond.*` |
//! | [`Fit`] | the method's F1: blendshape weights whose landmarks reach targets (points, rays, the image plane) | `fit.*` |
//! | [`Deformer`] | moves the mesh so landmarks reach targets (prepare once, solve many) | `deform.*` |
//!
//! Plugins register under stable string ids in a [`Registry`]; see
//! [`registry`] for the explicit registration model.

/// The small dense linear algebra of every crate (re-exported for tests and plugins).
pub use nalgebra;

pub mod atomic;
pub mod camera;
pub mod correspond;
pub mod deform;
pub mod error;
pub mod facing;
pub mod fit;
pub mod io;
pub mod mesh;
pub mod panic_report;
pub mod params;
pub mod progress;
pub mod registry;
pub mod rig;
pub mod selection;
pub mod shape_names;
pub mod sketch;
pub mod testing;
pub mod tidy;
pub mod toggles;
pub mod units;
pub mod weld;

pub use camera::{Camera, Projection, Projector, Ray, ScreenPlane};
pub use correspond::{Correspondence, CorrespondenceProblem, CorrespondenceStrategy, LandmarkFit, LiftedStroke, LinearFit};
pub use deform::{DeformResult, DeformSetup, Deformer, PreparedDeform};
pub use error::{Error, Result};
pub use fit::{Fit, FitSetup, FitTargets, PreparedFit};
pub use io::{IoMode, MeshIo, RigReadOptions};
pub use mesh::{Mesh, Topology};
pub use params::{ParamDefault, ParamKind, ParamSpec, ParamValue, Params};
pub use progress::{Progress, ProgressEvent};
pub use registry::{Listed, Plugin, Registry};
pub use rig::{LandmarkSet, Rig, RigPart, Shape, ShapeStats};
pub use selection::ShapeSelection;
pub use sketch::{SketchSource, Stroke};
pub use units::{LengthUnit, UnitSource};

/// 3D vector of `f64`, the precision every solver works in.
pub type Vec3 = nalgebra::Vector3<f64>;
/// 2D vector of `f64` (pixels on the screen).
pub type Vec2 = nalgebra::Vector2<f64>;
