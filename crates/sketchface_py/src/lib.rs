//! sketchface for Python (`import sketchface`): the native module
//! `sketchface._native`, re-exported by the package's `__init__.py`.
//!
//! - [`PyRig`] (`sketchface.Rig`): a rig loaded through sketchface's mesh IO
//!   (`Rig.load`) or made from numpy arrays (`Rig.from_arrays`: a Blender
//!   mesh and its shape keys, in the host's own vertex order).
//! - [`PySession`] (`sketchface.Session`): keeps the prepared solvers between
//!   runs (the warm path of `sketchface watch`); `run` takes a job as a dict
//!   with the keys of a Rhai job script, or a job script's path, and solves
//!   with the GIL released.
//! - [`PyResult_`] (`sketchface.Result`): weights, positions (numpy), F1's
//!   positions, the report as a dict; `write(dir)` writes what
//!   `sketchface run` writes.
//! - sketchface's errors are `sketchface.SketchfaceError`, whose text is the
//!   same message and `fix:` line the CLI prints (`.fix` holds the fix).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use sketchface::App;
use sketchface_core::progress::NoProgress;
use sketchface_core::{Error, LengthUnit, Mesh, Rig, RigReadOptions, Shape, Stroke, Topology, UnitSource, Vec2, Vec3};
use sketchface_pipeline::{Job, JobResult, Session};

create_exception!(
    sketchface,
    SketchfaceError,
    PyException,
    "An error of sketchface: what was wrong, where, and a `fix:` line (also in `.fix`)."
);

/// A sketchface error as a Python exception with the same text; `.fix` and
/// `.context` hold its parts where the error has them.
fn py_err(e: Error) -> PyErr {
    let text = e.to_string();
    Python::attach(|py| {
        let err = SketchfaceError::new_err(text.clone());
        let value = err.value(py);
        let fix = text.split_once("\n  fix: ").map(|(_, f)| f.to_owned());
        let _ = value.setattr("fix", fix);
        let context = match &e {
            Error::Invalid { context, .. } => Some(context.clone()),
            Error::Io { path, .. } | Error::Parse { path, .. } => Some(path.display().to_string()),
            _ => None,
        };
        let _ = value.setattr("context", context);
        err
    })
}

fn invalid(context: &str, message: impl Into<String>, fix: impl Into<String>) -> PyErr {
    py_err(Error::invalid(context, message, fix))
}

/// `numpy.asarray(obj, dtype)`: no copy when `obj` already is such an array.
fn as_array<'py>(obj: &Bound<'py, PyAny>, dtype: &str) -> PyResult<Bound<'py, PyAny>> {
    let np = obj.py().import("numpy")?;
    let kwargs = PyDict::new(obj.py());
    kwargs.set_item("dtype", dtype)?;
    np.getattr("ascontiguousarray")?.call((obj,), Some(&kwargs))
}

/// An `(n, 3)` array of positions (any numeric dtype), as points.
fn points3(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Vec3>> {
    let arr = as_array(obj, "float64")
        .map_err(|e| invalid(what, format!("is not an array of numbers: {e}"), "pass an (n, 3) numpy array or list of [x, y, z]"))?;
    let arr = arr
        .cast_into::<PyArray2<f64>>()
        .map_err(|_| invalid(what, "is not a 2-D array", "pass an (n, 3) array: one row [x, y, z] per vertex"))?;
    let ro = arr.readonly();
    let shape = ro.shape();
    if shape[1] != 3 {
        return Err(invalid(what, format!("has shape ({}, {}), not (n, 3)", shape[0], shape[1]), "pass one row [x, y, z] per vertex"));
    }
    let view = ro.as_array();
    let mut out = Vec::with_capacity(shape[0]);
    for (i, row) in view.rows().into_iter().enumerate() {
        let p = Vec3::new(row[0], row[1], row[2]);
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return Err(invalid(
                what,
                format!("row {i} is not finite ({}, {}, {})", p.x, p.y, p.z),
                "every coordinate must be a finite number",
            ));
        }
        out.push(p);
    }
    Ok(out)
}

fn to_numpy3<'py>(py: Python<'py>, points: &[Vec3]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = points.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    // Moves the buffer into numpy (no copy).
    Array2::from_shape_vec((points.len(), 3), flat).expect("n x 3 values").into_pyarray(py)
}

/// A Python value as JSON (dicts, lists, tuples, numbers, text, None, numpy
/// arrays and scalars, paths).
fn to_json(obj: &Bound<'_, PyAny>, at: &str) -> PyResult<serde_json::Value> {
    use serde_json::Value;
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return Ok(match obj.extract::<i64>() {
            Ok(i) => Value::from(i),
            Err(_) => Value::from(obj.extract::<f64>()?),
        });
    }
    if obj.is_instance_of::<PyFloat>() {
        let x: f64 = obj.extract()?;
        return serde_json::Number::from_f64(x)
            .map(Value::Number)
            .ok_or_else(|| invalid("job", format!("`{at}` is {x}"), "give finite numbers"));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Value::String(obj.extract()?));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = serde_json::Map::new();
        for (k, v) in d.iter() {
            let key: String = k.extract().map_err(|_| invalid("job", format!("a key of `{at}` is not text ({k})"), "use text keys"))?;
            let value = to_json(&v, &format!("{at}.{key}"))?;
            map.insert(key, value);
        }
        return Ok(Value::Object(map));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (k, item) in obj.try_iter()?.enumerate() {
            out.push(to_json(&item?, &format!("{at}[{k}]"))?);
        }
        return Ok(Value::Array(out));
    }
    // numpy arrays and scalars.
    if obj.hasattr("tolist")? {
        return to_json(&obj.call_method0("tolist")?, at);
    }
    let os = obj.py().import("os")?;
    if obj.is_instance(&os.getattr("PathLike")?)? {
        return Ok(Value::String(os.getattr("fspath")?.call1((obj,))?.extract()?));
    }
    Err(invalid(
        "job",
        format!("`{at}` is a {}, which a job cannot hold", obj.get_type().name()?),
        "use dicts, lists, numbers, text, True/False and numpy arrays",
    ))
}

/// A region's strokes as Python gives them: an `(m, 2)` array or list of
/// `[x, y]` pixels, a dict `{"points": .., "closed": bool}`, or a list of
/// those (several strokes, joined as a job script's would be).
fn strokes_from_py(obj: &Bound<'_, PyAny>, region: &str) -> PyResult<Vec<Stroke>> {
    let ctx = format!("region `{region}`'s strokes");
    if let Ok(d) = obj.cast::<PyDict>() {
        let points = d
            .get_item("points")?
            .ok_or_else(|| invalid(&ctx, "a stroke dict without `points`", "give {\"points\": (m, 2) pixels, \"closed\": bool}"))?;
        let closed = match d.get_item("closed")? {
            Some(c) => c.extract::<bool>().map_err(|_| invalid(&ctx, "`closed` is not True/False", "give closed: True or False"))?,
            None => false,
        };
        for key in d.keys() {
            let k: String = key.extract()?;
            if k != "points" && k != "closed" {
                return Err(invalid(&ctx, format!("unknown key `{k}` in a stroke"), "a stroke is {\"points\": .., \"closed\": ..}"));
            }
        }
        return Ok(vec![Stroke { region: region.to_owned(), points: points2(&points, &ctx)?, closed }]);
    }
    // One stroke of points?
    if let Ok(points) = points2(obj, &ctx) {
        return Ok(vec![Stroke { region: region.to_owned(), points, closed: false }]);
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for item in obj.try_iter()? {
            out.extend(strokes_from_py(&item?, region)?);
        }
        if out.is_empty() {
            return Err(invalid(&ctx, "no stroke", "draw the region's stroke"));
        }
        return Ok(out);
    }
    Err(invalid(&ctx, "are not strokes", "give an (m, 2) array of pixels, a dict {\"points\", \"closed\"}, or a list of them"))
}

fn points2(obj: &Bound<'_, PyAny>, ctx: &str) -> PyResult<Vec<Vec2>> {
    let arr = as_array(obj, "float64")?;
    let arr = arr.cast_into::<PyArray2<f64>>().map_err(|_| invalid(ctx, "not a 2-D array", "give (m, 2) pixels"))?;
    let ro = arr.readonly();
    if ro.shape()[1] != 2 {
        return Err(invalid(ctx, format!("points of shape ({}, {})", ro.shape()[0], ro.shape()[1]), "give (m, 2) pixels: x right, y down"));
    }
    Ok(ro.as_array().rows().into_iter().map(|r| Vec2::new(r[0], r[1])).collect())
}

/// The module's App: its plugins and its one rig cache, shared by every
/// `Rig.load`, `Session` and function of the module. `sketchface`'s own
/// wheel uses the shipped plugins; a studio's wheel hands its own App to
/// [`module_with`].
static APP: std::sync::OnceLock<App> = std::sync::OnceLock::new();

fn registry_app() -> App {
    APP.get_or_init(App::default).clone()
}

/// A blendshape rig: a neutral mesh, its shapes and (when read from a file
/// or the built-in) landmark sets and vertex groups.
#[pyclass(name = "Rig", module = "sketchface", frozen)]
#[derive(Clone)]
pub struct PyRig {
    rig: Arc<Rig>,
}

#[pymethods]
impl PyRig {
    /// Loads a rig as `sketchface` does: `"builtin"`, a folder of OBJ files
    /// (with `neutral`, the neutral's file name), an `.obj`, `.gltf` or `.glb`.
    #[staticmethod]
    #[pyo3(signature = (path, neutral=None))]
    fn load(py: Python<'_>, path: PathBuf, neutral: Option<String>) -> PyResult<Self> {
        let app = registry_app();
        let text = path.display().to_string();
        let options = RigReadOptions { neutral, ..Default::default() };
        let rig = py.detach(|| app.load_rig(&text, &options, &NoProgress)).map_err(py_err)?;
        Ok(Self { rig: Arc::new(rig) })
    }

    /// A rig from arrays: `neutral` (n, 3) positions; `shapes` a dict
    /// name -> (n, 3) array (deltas from the neutral, or positions with
    /// `shapes_are="positions"`), in order; `faces` an (m, k) array of
    /// vertex indices, a list of polygons, or `(sizes, indices)` (Blender's
    /// `loop_total` and `vertex_index`). `unit`: `"mm"`, `"cm"` or `"m"`
    /// (default: guessed from the face's size).
    #[staticmethod]
    #[pyo3(signature = (neutral, shapes, faces, unit=None, name="python", shapes_are="deltas"))]
    fn from_arrays(
        neutral: &Bound<'_, PyAny>,
        shapes: &Bound<'_, PyDict>,
        faces: &Bound<'_, PyAny>,
        unit: Option<&str>,
        name: &str,
        shapes_are: &str,
    ) -> PyResult<Self> {
        let positions = points3(neutral, "neutral")?;
        let n = positions.len();
        let (sizes, indices) = faces_from_py(faces)?;
        let topology = Topology::from_polygons("faces", n, &sizes, indices, None).map_err(py_err)?;
        let mesh = Mesh::new(name, positions, Arc::new(topology)).map_err(py_err)?;
        let deltas = match shapes_are {
            "deltas" => true,
            "positions" => false,
            other => return Err(invalid("Rig.from_arrays", format!("shapes_are={other:?}"), "use \"deltas\" or \"positions\"")),
        };
        let eps = sketchface_core::rig::default_delta_epsilon(&mesh);
        let mut list = Vec::with_capacity(shapes.len());
        for (k, v) in shapes.iter() {
            let shape_name: String = k.extract().map_err(|_| invalid("shapes", format!("key {k} is not text"), "name each shape"))?;
            let mut target = points3(&v, &format!("shape `{shape_name}`"))?;
            if target.len() != n {
                return Err(invalid(
                    &format!("shape `{shape_name}`"),
                    format!("has {} rows but the neutral has {n}", target.len()),
                    "every shape has the neutral's vertex count, in the same order",
                ));
            }
            if deltas {
                for (t, p) in target.iter_mut().zip(&mesh.positions) {
                    *t += p;
                }
            }
            list.push(Shape::from_target(shape_name, &mesh.positions, &target, eps));
        }
        let rig = Rig::new(name, mesh, list, BTreeMap::new(), BTreeMap::new()).map_err(py_err)?;
        let rig = match unit {
            Some(u) => rig.with_unit(LengthUnit::parse(u).map_err(py_err)?, UnitSource::Declared),
            None => rig,
        };
        Ok(Self { rig: Arc::new(rig) })
    }

    /// Saves the rig as sketchface writes rigs: a `.glb` (morph targets), or a
    /// folder of OBJ files (neutral.obj and one file per shape) for a path
    /// without an extension. Written atomically.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let app = registry_app();
        let rig = Arc::clone(&self.rig);
        py.detach(|| app.save_rig(&rig, &path, &NoProgress)).map_err(py_err)
    }

    #[getter]
    fn name(&self) -> String {
        self.rig.name.clone()
    }

    #[getter]
    fn vertex_count(&self) -> usize {
        self.rig.vertex_count()
    }

    #[getter]
    fn face_count(&self) -> usize {
        self.rig.neutral.topology.faces().len()
    }

    /// The shapes' names, in the rig's order (the order of `weights_array`).
    #[getter]
    fn shape_names(&self) -> Vec<String> {
        self.rig.shapes.iter().map(|s| s.name.clone()).collect()
    }

    /// The neutral's positions, (n, 3).
    #[getter]
    fn neutral<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy3(py, &self.rig.neutral.positions)
    }

    /// The faces as triangles, (t, 3).
    #[getter]
    fn triangles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<u32>> {
        let t = self.rig.neutral.topology.triangles();
        let flat: Vec<u32> = t.iter().flatten().copied().collect();
        Array2::from_shape_vec((t.len(), 3), flat).expect("t x 3").into_pyarray(py)
    }

    /// The faces as `(sizes, indices)`: each polygon's corner count, and
    /// the corners in order (Blender's `loop_total` and `vertex_index`).
    #[getter]
    fn polygons<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<u32>>, Bound<'py, PyArray1<u32>>) {
        let topo = &self.rig.neutral.topology;
        (Array1::from(topo.face_sizes()).into_pyarray(py), Array1::from(topo.face_indices().to_vec()).into_pyarray(py))
    }

    /// One shape's deltas from the neutral, (n, 3).
    fn shape_deltas<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let k = self.rig.shape_index(name).ok_or_else(|| {
            invalid(&format!("rig `{}`", self.rig.name), format!("no shape `{name}`"), format!("shapes: {}", self.shape_names().join(", ")))
        })?;
        let mut d = vec![Vec3::zeros(); self.rig.vertex_count()];
        let mut w = vec![0.0; self.rig.shapes.len()];
        w[k] = 1.0;
        let posed = self.rig.evaluate(&w);
        for (i, (p, q)) in posed.iter().zip(&self.rig.neutral.positions).enumerate() {
            d[i] = p - q;
        }
        Ok(to_numpy3(py, &d))
    }

    /// The mesh at weights (a dict name -> weight, or an array in
    /// `shape_names` order), (n, 3).
    fn evaluate<'py>(&self, py: Python<'py>, weights: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let w = self.weights_vector(weights)?;
        Ok(to_numpy3(py, &self.rig.evaluate(&w)))
    }

    /// Landmark sets the rig carries, name -> {"vertices", "closed", "corners"}.
    #[getter]
    fn landmarks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, set) in &self.rig.landmarks {
            d.set_item(k, chain_dict(py, set)?)?;
        }
        Ok(d)
    }

    /// Vertex groups the rig carries, name -> list of vertices.
    #[getter]
    fn groups(&self) -> BTreeMap<String, Vec<u32>> {
        self.rig.groups.clone()
    }

    /// The unit of the coordinates: "mm", "cm" or "m".
    #[getter]
    fn unit(&self) -> String {
        serde_json::to_value(self.rig.unit).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default()
    }

    /// The length every length parameter of the method is relative to.
    #[getter]
    fn length_scale(&self) -> f64 {
        self.rig.length_scale()
    }

    fn __repr__(&self) -> String {
        format!("<sketchface.Rig `{}`: {} vertices, {} shapes>", self.rig.name, self.rig.vertex_count(), self.rig.shapes.len())
    }
}

impl PyRig {
    fn weights_vector(&self, weights: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        if let Ok(d) = weights.cast::<PyDict>() {
            let mut map = BTreeMap::new();
            for (k, v) in d.iter() {
                map.insert(k.extract::<String>()?, v.extract::<f64>()?);
            }
            return self.rig.weights_from_map(&map).map_err(py_err);
        }
        let arr = as_array(weights, "float64")?;
        let arr =
            arr.cast_into::<PyArray1<f64>>().map_err(|_| invalid("weights", "not a 1-D array", "give a dict or one weight per shape"))?;
        let w = arr.readonly().as_slice()?.to_vec();
        if w.len() != self.rig.shapes.len() {
            return Err(invalid(
                "weights",
                format!("{} weights for {} shapes", w.len(), self.rig.shapes.len()),
                "give one weight per shape, in `shape_names` order",
            ));
        }
        Ok(w)
    }
}

fn faces_from_py(faces: &Bound<'_, PyAny>) -> PyResult<(Vec<u32>, Vec<u32>)> {
    let fix = "give an (m, k) array of vertex indices, a list of polygons, or (sizes, indices)";
    // (sizes, indices): two 1-D arrays.
    if let Ok(t) = faces.cast::<PyTuple>() {
        if t.len() == 2 {
            let a = as_array(&t.get_item(0)?, "int64")?;
            let b = as_array(&t.get_item(1)?, "int64")?;
            if let (Ok(a), Ok(b)) = (a.cast::<PyArray1<i64>>(), b.cast::<PyArray1<i64>>()) {
                let sizes = nonneg(a.readonly().as_slice()?, "face sizes")?;
                let indices = nonneg(b.readonly().as_slice()?, "face indices")?;
                let total: u64 = sizes.iter().map(|&s| s as u64).sum();
                if total != indices.len() as u64 {
                    return Err(invalid(
                        "faces",
                        format!("the sizes add up to {total} corners but {} indices are given", indices.len()),
                        fix,
                    ));
                }
                return Ok((sizes, indices));
            }
        }
    }
    if let Ok(arr) = as_array(faces, "int64").and_then(|a| Ok(a.cast_into::<PyArray2<i64>>()?)) {
        let ro = arr.readonly();
        let k = ro.shape()[1] as u32;
        let flat: Vec<i64> = ro.as_array().iter().copied().collect();
        let indices = nonneg(&flat, "face indices")?;
        return Ok((vec![k; ro.shape()[0]], indices));
    }
    // A list of polygons of different sizes.
    let mut sizes = Vec::new();
    let mut indices = Vec::new();
    for (f, poly) in faces.try_iter().map_err(|_| invalid("faces", "not a list of faces", fix))?.enumerate() {
        let corners: Vec<i64> = poly?.extract().map_err(|_| invalid("faces", format!("face {f} is not a list of vertex indices"), fix))?;
        sizes.push(corners.len() as u32);
        indices.extend(nonneg(&corners, &format!("face {f}"))?);
    }
    Ok((sizes, indices))
}

fn nonneg(v: &[i64], what: &str) -> PyResult<Vec<u32>> {
    v.iter()
        .map(|&x| u32::try_from(x).map_err(|_| invalid("faces", format!("{what} holds {x}"), "vertex indices are whole numbers from 0")))
        .collect()
}

fn chain_dict<'py>(py: Python<'py>, set: &sketchface_core::LandmarkSet) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("vertices", set.vertices.clone())?;
    d.set_item("closed", set.closed)?;
    d.set_item("corners", set.corners.clone())?;
    Ok(d)
}

fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(|e| invalid("report", e.to_string(), "report this bug"))?;
    py.import("json")?.getattr("loads")?.call1((text,))
}

/// The result of a run.
#[pyclass(name = "Result", module = "sketchface", frozen)]
pub struct PyResult_ {
    job: Job,
    result: JobResult,
    registry: sketchface_core::Registry,
    positions: Py<PyArray2<f64>>,
    f1_positions: Py<PyArray2<f64>>,
}

#[pymethods]
impl PyResult_ {
    /// F1's weights, shape name -> weight (the rig's order).
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (s, w) in self.job.rig.shapes.iter().zip(&self.result.weights) {
            d.set_item(&s.name, *w)?;
        }
        Ok(d)
    }

    /// F1's weights as an array, in `Rig.shape_names` order.
    #[getter]
    fn weights_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.result.weights.clone().into_pyarray(py)
    }

    /// The final mesh (F1 + F2), (n, 3), in the rig's vertex order.
    #[getter]
    fn positions(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.positions.clone_ref(py)
    }

    /// F1's mesh `B(w)`, (n, 3).
    #[getter]
    fn f1_positions(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.f1_positions.clone_ref(py)
    }

    /// What `report.json` holds: per region the paper's error and the
    /// chain/stroke distances of F1 alone and of the result, distortion,
    /// timings, parameters.
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = sketchface_outputs::report_value(&self.job, &self.result).map_err(py_err)?;
        json_to_py(py, &v)
    }

    /// Warnings a run prints: folds F2 made, and what was done to strokes.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        let mut out: Vec<String> =
            self.result.regions.iter().flat_map(|r| r.stroke_notes.iter().map(move |n| format!("{}: {n}", r.name))).collect();
        out.extend(self.result.fold_warning(&self.job));
        out
    }

    /// Stage timings in milliseconds.
    #[getter]
    fn timings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &serde_json::to_value(&self.result.timings).unwrap_or_default())
    }

    /// Writes result.obj, result.glb, weights.json, report.json and
    /// report.png into `dir`, as `sketchface run` does (each file atomically).
    fn write(&self, py: Python<'_>, dir: PathBuf) -> PyResult<()> {
        py.detach(|| sketchface_outputs::write_outputs(&self.registry, &self.job, &self.result, &dir)).map_err(py_err)
    }

    fn __repr__(&self) -> String {
        format!("<sketchface.Result: {} regions, {:.1} ms>", self.result.regions.len(), self.result.timings.total_ms)
    }
}

struct Inner {
    session: Session,
}

/// Runs sketch jobs on a rig, keeping what a warm edit reuses (the lifting
/// BVH, the search's factors, F2's factorisation) between runs.
#[pyclass(name = "Session", module = "sketchface", frozen)]
pub struct PySession {
    rig: Arc<Rig>,
    app: App,
    inner: Mutex<Inner>,
}

fn take(d: &Bound<'_, PyDict>, key: &str) -> PyResult<Option<Py<PyAny>>> {
    let v = d.get_item(key)?.map(Bound::unbind);
    if v.is_some() {
        d.del_item(key)?;
    }
    Ok(v)
}

#[pymethods]
impl PySession {
    #[new]
    fn new(rig: &PyRig) -> Self {
        let app = registry_app();
        Self { rig: Arc::clone(&rig.rig), inner: Mutex::new(Inner { session: app.session() }), app }
    }

    /// The session's rig.
    #[getter]
    fn rig(&self) -> PyRig {
        PyRig { rig: Arc::clone(&self.rig) }
    }

    /// Runs a job: a dict with the keys of a Rhai job script (`camera`,
    /// `regions`, `strategy`, `alpha`, ...; no `rig`: the session's rig is
    /// used), each region's `strokes` given as data (an (m, 2) array of
    /// pixels, `{"points", "closed"}`, or a list of them) or as a stroke
    /// file; or the path of a job script, run as `sketchface run` runs it
    /// (its own rig), with `strokes` (region -> strokes) replacing its
    /// stroke files when given. The GIL is released while solving.
    #[pyo3(signature = (job, strokes=None))]
    fn run(&self, py: Python<'_>, job: &Bound<'_, PyAny>, strokes: Option<&Bound<'_, PyDict>>) -> PyResult<PyResult_> {
        let registry = self.app.registry().clone();
        let mut given: Vec<(String, Vec<Stroke>)> = Vec::new();
        if let Some(s) = strokes {
            for (k, v) in s.iter() {
                let region: String = k.extract()?;
                given.push((region.clone(), strokes_from_py(&v, &region)?));
            }
        }
        let built: Job = if let Ok(d) = job.cast::<PyDict>() {
            let d = d.copy()?;
            if d.contains("rig")? {
                return Err(invalid(
                    "job",
                    "a session's job has a `rig`",
                    "leave `rig` out: the session's rig is used (choose shapes with `shapes`)",
                ));
            }
            let truth = take(&d, "truth")?;
            let job_strokes = take(&d, "strokes")?;
            let job_file = match &job_strokes {
                Some(s) if s.bind(py).is_instance_of::<PyString>() => Some(s.bind(py).extract::<String>()?),
                _ => None,
            };
            // Per region: data strokes taken out, files kept for the reader.
            let mut region_files: Vec<Option<String>> = Vec::new();
            let regions = d.get_item("regions")?;
            if let Some(list) = &regions {
                let copied = PyList::empty(py);
                for item in list.try_iter()? {
                    let item = item?;
                    let Ok(r) = item.cast::<PyDict>() else {
                        copied.append(item)?;
                        region_files.push(None);
                        continue;
                    };
                    let r = r.copy()?;
                    let name: String = r.get_item("name")?.map(|n| n.extract()).transpose()?.unwrap_or_default();
                    match take(&r, "strokes")? {
                        Some(s) if s.bind(py).is_instance_of::<PyString>() => region_files.push(Some(s.bind(py).extract()?)),
                        Some(s) => {
                            given.push((name.clone(), strokes_from_py(s.bind(py), &name)?));
                            region_files.push(None);
                        }
                        None => region_files.push(None),
                    }
                    copied.append(r)?;
                }
                d.set_item("regions", copied)?;
            }
            if let Some(s) = job_strokes.as_ref().filter(|_| job_file.is_none()) {
                let s = s.bind(py).cast::<PyDict>().map_err(|_| {
                    invalid(
                        "job",
                        "`strokes` is neither a file nor a dict region -> strokes",
                        "give strokes: {\"mouth\": pixels, ...} or a stroke file",
                    )
                })?;
                for (k, v) in s.iter() {
                    let region: String = k.extract()?;
                    given.push((region.clone(), strokes_from_py(&v, &region)?));
                }
            }
            let mut value = to_json(d.as_any(), "job")?;
            if let serde_json::Value::Object(m) = &mut value {
                m.insert("rig".into(), serde_json::json!({ "path": "python" }));
            }
            let spec = sketchface_script::job_from_json(value, "job").map_err(py_err)?;
            let truth = match truth {
                Some(t) => {
                    let t = t
                        .bind(py)
                        .cast::<PyDict>()
                        .map_err(|_| invalid("job", "`truth` is not a dict of weights", "give truth: {shape: weight}"))?;
                    let mut map = BTreeMap::new();
                    for (k, v) in t.iter() {
                        map.insert(k.extract::<String>()?, v.extract::<f64>()?);
                    }
                    Some(self.rig.weights_from_map(&map).map_err(py_err)?)
                }
                None => None,
            };
            let rig = Arc::clone(&self.rig);
            let mut job = py
                .detach(|| {
                    sketchface_script::build_job_from_parts(&spec, Path::new("job"), rig, &registry, &mut || {
                        region_strokes(
                            &spec.regions.iter().map(|r| r.name.clone()).collect::<Vec<_>>(),
                            &given,
                            &region_files,
                            job_file.as_deref(),
                            &registry,
                        )
                    })
                })
                .map_err(py_err)?;
            job.truth = truth;
            job
        } else {
            let path: PathBuf = job.extract().map_err(|_| {
                invalid("job", "is neither a dict nor a job script's path", "give a dict of the job's keys, or the path of a .rhai job")
            })?;
            let app = &self.app;
            py.detach(|| {
                let mut loaded = sketchface_script::load_job(&path, Arc::new(AtomicBool::new(false)))?;
                let mut load = |p: &str, n: Option<&str>| app.rig(p, n, &NoProgress);
                if given.is_empty() {
                    sketchface_script::build_job(&mut loaded, &registry, &mut load)
                } else {
                    let rig_path = sketchface_script::job_rig_path(&loaded)?;
                    let rig = load(&rig_path, loaded.spec.rig.neutral.as_deref())?;
                    let names: Vec<String> = loaded.spec.regions.iter().map(|r| r.name.clone()).collect();
                    // Regions without strokes given keep the script's files.
                    let files: Vec<Option<String>> =
                        sketchface_script::stroke_files(&loaded).into_iter().map(|(_, f)| f.map(|f| f.display().to_string())).collect();
                    let spec = loaded.spec.clone();
                    sketchface_script::build_job_from_parts(&spec, &loaded.path, rig, &registry, &mut || {
                        region_strokes(&names, &given, &files, None, &registry)
                    })
                }
            })
            .map_err(py_err)?
        };
        let inner = &self.inner;
        let result = py
            .detach(|| {
                let mut guard = inner.lock().map_err(|_| Error::invalid("session", "a previous run panicked", "make a new Session"))?;
                guard.session.run(&built, &NoProgress)
            })
            .map_err(py_err)?;
        let positions = to_numpy3(py, &result.positions).unbind();
        let f1_positions = to_numpy3(py, &result.f1_positions).unbind();
        Ok(PyResult_ { job: built, result, registry, positions, f1_positions })
    }

    fn __repr__(&self) -> String {
        format!("<sketchface.Session on `{}`>", self.rig.name)
    }
}

/// One stroke per region, in `names`' order: the data given for it, else
/// its stroke file, else the job's (read through the registry's sketch
/// sources, relative to the working folder).
fn region_strokes(
    names: &[String],
    given: &[(String, Vec<Stroke>)],
    files: &[Option<String>],
    job_file: Option<&str>,
    registry: &sketchface_core::Registry,
) -> sketchface_core::Result<Vec<(Stroke, Vec<String>)>> {
    for (region, _) in given {
        if !names.contains(region) {
            return Err(Error::invalid(
                "job",
                format!("strokes for `{region}`, which is not a region of the job"),
                format!("the job's regions: {}", names.join(", ")),
            ));
        }
    }
    let mut read: Vec<(String, Vec<Stroke>)> = Vec::new();
    let mut out = Vec::with_capacity(names.len());
    for (k, name) in names.iter().enumerate() {
        let mine: Vec<Stroke> = match given.iter().find(|(r, _)| r == name) {
            Some((_, s)) => s.clone(),
            None => {
                let file = files.get(k).cloned().flatten().or_else(|| job_file.map(str::to_owned)).ok_or_else(|| {
                    Error::invalid(
                        "job",
                        format!("region `{name}` has no strokes"),
                        "give the region `strokes` (pixels, or a stroke file), or the job `strokes: {region: pixels}`",
                    )
                })?;
                if !read.iter().any(|(f, _)| *f == file) {
                    let path = Path::new(&file);
                    let strokes = registry.sketch_source_for(path)?.read(path)?;
                    read.push((file.clone(), strokes));
                }
                read.iter()
                    .find(|(f, _)| *f == file)
                    .map(|(_, s)| s.iter().filter(|s| s.region == *name).cloned().collect())
                    .unwrap_or_default()
            }
        };
        let (joined, notes) = sketchface_core::tidy::join_strokes(mine);
        let stroke = joined.ok_or_else(|| Error::invalid("job", format!("region `{name}` has no stroke"), "draw the region's stroke"))?;
        out.push((stroke, notes));
    }
    Ok(out)
}

/// The built-in rig's camera, as a job's look-at camera dict.
#[pyfunction]
fn builtin_camera<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
    camera_dict(py, &sketchface::builtin_camera())
}

fn camera_dict<'py>(py: Python<'py>, c: &sketchface_core::Camera) -> PyResult<Bound<'py, PyAny>> {
    let mut v = serde_json::json!({
        "eye": [c.eye.x, c.eye.y, c.eye.z], "target": [c.target.x, c.target.y, c.target.z], "up": [c.up.x, c.up.y, c.up.z],
        "width": c.width, "height": c.height,
    });
    match c.projection {
        sketchface_core::Projection::Perspective { fov_y_degrees } => v["fov"] = fov_y_degrees.into(),
        sketchface_core::Projection::Orthographic { height } => v["ortho"] = height.into(),
    }
    json_to_py(py, &v)
}

/// Pixels of world points seen through a job camera dict: (m, 3) -> (m, 2).
#[pyfunction]
fn project<'py>(py: Python<'py>, camera: &Bound<'py, PyAny>, points: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let cam = camera_from_py(camera)?;
    let pts = points3(points, "points")?;
    let flat: Vec<f64> = pts
        .iter()
        .flat_map(|p| {
            let (px, _) = cam.project(p);
            [px.x, px.y]
        })
        .collect();
    Ok(Array2::from_shape_vec((pts.len(), 2), flat).expect("m x 2").into_pyarray(py))
}

fn camera_from_py(camera: &Bound<'_, PyAny>) -> PyResult<sketchface_core::Camera> {
    sketchface_script::camera_from_json(to_json(camera, "camera")?, "camera").map_err(py_err)
}

/// What a rig script (a path, or a shipped `rigs/ict`, `rigs/builtin`) says
/// of its rig for the regions asked: {"regions": names it offers,
/// "chains": {region: {"vertices", "closed", "corners"}}, "lifting_surface",
/// "roi" (vertex lists or None), "camera", "vertex_count", "face_count"} on
/// the script's own rig.
#[pyfunction]
#[pyo3(signature = (script, regions=None))]
fn rig_script<'py>(py: Python<'py>, script: &str, regions: Option<Vec<String>>) -> PyResult<Bound<'py, PyDict>> {
    let regions = regions.unwrap_or_default();
    let app = registry_app();
    let (rs, rig, chains, surfaces, camera) = py
        .detach(|| -> sketchface_core::Result<_> {
            let rs = sketchface_script::rig_script(script, &regions)?;
            let rig_path = sketchface_script::job_rig_path(&rs.job)?;
            let options = RigReadOptions { neutral: rs.job.spec.rig.neutral.clone(), ..Default::default() };
            let rig = app.load_rig(&rig_path, &options, &NoProgress)?;
            let chains = sketchface_script::region_chains(&rs.job, &rig)?;
            let surfaces = sketchface_script::job_surfaces(&rs.job, &rig)?;
            let camera = sketchface_script::job_camera(&rs.job, &rig)?;
            Ok((rs, rig, chains, surfaces, camera))
        })
        .map_err(py_err)?;
    let d = PyDict::new(py);
    d.set_item("regions", rs.regions)?;
    let c = PyDict::new(py);
    for (name, set) in &chains {
        c.set_item(name, chain_dict(py, set)?)?;
    }
    d.set_item("chains", c)?;
    d.set_item("lifting_surface", surfaces.0)?;
    d.set_item("roi", surfaces.1)?;
    d.set_item("camera", camera_dict(py, &camera)?)?;
    d.set_item("vertex_count", rig.vertex_count())?;
    d.set_item("face_count", rig.neutral.topology.faces().len())?;
    d.set_item("rig", rig.name.clone())?;
    Ok(d)
}

/// What `sketchface rig init` finds on a rig: {"chains": {region:
/// {"vertices", "closed", "corners"}}, "skin": vertices, "camera",
/// "notes"}.
#[pyfunction]
fn rig_init<'py>(py: Python<'py>, rig: &PyRig) -> PyResult<Bound<'py, PyDict>> {
    let r = Arc::clone(&rig.rig);
    let init = py.detach(|| sketchface_rig_init::init_rig(&r)).map_err(py_err)?;
    let d = PyDict::new(py);
    let c = PyDict::new(py);
    for (chain, walked) in init.chains.iter().zip(&init.walked) {
        let set = sketchface_core::LandmarkSet { vertices: walked.clone(), closed: chain.closed, corners: chain.corners.clone() };
        c.set_item(&chain.region, chain_dict(py, &set)?)?;
    }
    d.set_item("chains", c)?;
    d.set_item("skin", init.skin.clone())?;
    d.set_item("camera", camera_dict(py, &init.camera)?)?;
    d.set_item("notes", init.notes.clone())?;
    Ok(d)
}

/// A chain through picked vertices, walked along the mesh's edges (the
/// shortest way between consecutive picks), as a job's `picks` landmarks
/// are.
#[pyfunction]
#[pyo3(signature = (rig, picks, closed=false))]
fn walk_chain(rig: &PyRig, picks: Vec<u32>, closed: bool) -> PyResult<Vec<u32>> {
    let r = &rig.rig;
    if let Some(&bad) = picks.iter().find(|&&v| v as usize >= r.vertex_count()) {
        return Err(invalid("picks", format!("vertex {bad} is outside the rig's 0..{}", r.vertex_count()), "pick vertices of this mesh"));
    }
    let picks = r.representatives(&picks);
    sketchface::geometry::chain::walk_chain(r.method_topology(), &r.neutral.positions, &picks, closed, None)
        .map_err(|e| invalid("picks", e.to_string(), "pick vertices along the feature, in order"))
}

/// The strokes of a stroke file (SVG, JSON) as sketchface reads them:
/// a list of {"region", "points" ((m, 2) pixels), "closed"}.
#[pyfunction]
fn read_strokes<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyList>> {
    let app = registry_app();
    let strokes = app.registry().sketch_source_for(&path).and_then(|s| s.read(&path)).map_err(py_err)?;
    let out = PyList::empty(py);
    for s in strokes {
        let d = PyDict::new(py);
        d.set_item("region", &s.region)?;
        let flat: Vec<f64> = s.points.iter().flat_map(|p| [p.x, p.y]).collect();
        d.set_item("points", Array2::from_shape_vec((s.points.len(), 2), flat).expect("m x 2").into_pyarray(py))?;
        d.set_item("closed", s.closed)?;
        out.append(d)?;
    }
    Ok(out)
}

/// The registered plugins as `sketchface plugins --json` lists them: per
/// plugin its kind, id, description and declared parameters (name, kind,
/// default, range, doc).
#[pyfunction]
fn plugins<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
    let app = registry_app();
    let all: Vec<serde_json::Value> = app.registry().listing().iter().map(sketchface_core::Listed::to_json).collect();
    json_to_py(py, &serde_json::Value::Array(all))
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    module_with(m, App::default())
}

/// Fills `m` with sketchface's Python API running on `app`: how a studio's
/// own wheel (a PyO3 module linking this crate) makes its plugins reach
/// Python, in one line: `sketchface_py::module_with(m, studio::app())`.
/// The first App given is the module's.
///
/// # Errors
/// When a class or function cannot be added.
pub fn module_with(m: &Bound<'_, PyModule>, app: App) -> PyResult<()> {
    let _ = APP.set(app);
    m.add_class::<PyRig>()?;
    m.add_class::<PySession>()?;
    m.add_class::<PyResult_>()?;
    m.add("SketchfaceError", m.py().get_type::<SketchfaceError>())?;
    m.add_function(wrap_pyfunction!(builtin_camera, m)?)?;
    m.add_function(wrap_pyfunction!(project, m)?)?;
    m.add_function(wrap_pyfunction!(rig_script, m)?)?;
    m.add_function(wrap_pyfunction!(rig_init, m)?)?;
    m.add_function(wrap_pyfunction!(plugins, m)?)?;
    m.add_function(wrap_pyfunction!(read_strokes, m)?)?;
    m.add_function(wrap_pyfunction!(walk_chain, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
