//! What a job script returns, and how it becomes a pipeline job.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;
use sketchface_core::{Camera, Error, LandmarkSet, ParamValue, Params, Registry, Result, Rig, Stroke, Vec3};
use sketchface_lift::DepthMode;
use sketchface_pipeline::{Job, RegionJob};

use crate::LoadedJob;

/// The rig of a job.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigSpec {
    /// `builtin`, a path inside the job's folder, or the host's data folder.
    pub path: String,
    #[serde(default)]
    pub neutral: Option<String>,
    /// Set by `ict_rig()`: the path is the host's data folder.
    #[serde(default)]
    pub data: bool,
    /// The shapes F1 may use (a job's own `shapes` wins).
    #[serde(default)]
    pub shapes: Option<sketchface_core::ShapeSelection>,
}

/// A number written either way in a script (`falloff: 0` is an integer to
/// Rhai, `falloff: 0.4` a float).
fn opt_number<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Option<f64>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Number {
        Float(f64),
        Int(i64),
    }
    Ok(Option::<Number>::deserialize(d)?.map(|n| match n {
        Number::Float(x) => x,
        Number::Int(i) => i as f64,
    }))
}

/// A plugin a job names: its id (`"deform.lse"`, or the short `"lse"`), or
/// a map of its parameters with an optional id
/// (`#{ id: "deform.lse", falloff: 0.4, reach: 8 }`; without `id`, the
/// default plugin of that step).
#[derive(Clone, Debug, PartialEq)]
pub struct PluginSpec {
    pub id: Option<String>,
    pub params: Params,
}

impl<'de> Deserialize<'de> for PluginSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = PluginSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a plugin id (\"deform.lse\") or a map of its id and parameters (#{ id: \"deform.lse\", falloff: 0.4 })")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<PluginSpec, E> {
                Ok(PluginSpec { id: Some(v.to_owned()), params: Params::new() })
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> std::result::Result<PluginSpec, A::Error> {
                let mut out = PluginSpec { id: None, params: Params::new() };
                while let Some(key) = map.next_key::<String>()? {
                    let value: ParamValue = map
                        .next_value()
                        .map_err(|_| serde::de::Error::custom(format!("parameter `{key}` must be a number, true/false or text")))?;
                    if key == "id" {
                        let ParamValue::Text(id) = value else {
                            return Err(serde::de::Error::custom("`id` must be a plugin id as text (\"deform.lse\")"));
                        };
                        out.id = Some(id);
                    } else {
                        out.params.0.insert(key, value);
                    }
                }
                Ok(out)
            }
        }
        d.deserialize_any(V)
    }
}

/// A camera: a preset (`builtin`, `ict`, `front`), a perspective look-at
/// (`fov`: the vertical field of view in degrees) or an orthographic one
/// (`ortho`: the view's height in the rig's units).
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum CameraSpec {
    Preset { preset: String },
    LookAt { eye: [f64; 3], target: [f64; 3], up: [f64; 3], fov: f64, width: u32, height: u32 },
    Ortho { eye: [f64; 3], target: [f64; 3], up: [f64; 3], ortho: f64, width: u32, height: u32 },
}

/// A set of vertices.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum VertexSpec {
    Group {
        group: String,
    },
    Range {
        range: [u32; 2],
    },
    List {
        vertices: Vec<u32>,
    },
    /// Runs `[a, b]` (end exclusive): a large set written compactly.
    Spans {
        spans: Vec<[u32; 2]>,
    },
}

/// A landmark chain: a set of the rig, explicit vertices, or picks walked
/// along mesh edges.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum LandmarkSpec {
    Set {
        set: String,
    },
    Chain {
        picks: Vec<RawIndex>,
        closed: bool,
        #[serde(default)]
        corners: Vec<RawIndex>,
        #[serde(default)]
        within: Option<VertexSpec>,
    },
    Vertices {
        vertices: Vec<RawIndex>,
        #[serde(default)]
        closed: bool,
        #[serde(default)]
        corners: Vec<RawIndex>,
    },
}

/// A vertex index as a script wrote it: anything is accepted here, so a
/// bad entry (negative, fractional, text) is reported by region and
/// position instead of as an unmatched variant.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum RawIndex {
    Int(i64),
    Float(f64),
    Text(String),
    Other(serde::de::IgnoredAny),
}

impl RawIndex {
    fn describe(&self) -> String {
        match self {
            Self::Int(i) => i.to_string(),
            Self::Float(x) => x.to_string(),
            Self::Text(t) => format!("\"{t}\""),
            Self::Other(_) => "a non-number".into(),
        }
    }
}

/// Checks a list of vertex indices of region `region` (`what`: picks,
/// vertices, corners): integers in `0..n`, each once when `distinct`.
fn indices(raw: &[RawIndex], n: usize, region: &str, what: &str, distinct: bool, script: &Path) -> Result<Vec<u32>> {
    let ctx = || script.display().to_string();
    let mut out: Vec<u32> = Vec::with_capacity(raw.len());
    for (k, r) in raw.iter().enumerate() {
        let v = match r {
            RawIndex::Int(i) => Some(*i),
            RawIndex::Float(x) if x.fract() == 0.0 && x.is_finite() => Some(*x as i64),
            _ => None,
        };
        let Some(v) = v else {
            return Err(Error::invalid(
                ctx(),
                format!("region `{region}`: {what} entry {k} is {}, not a vertex index", r.describe()),
                "vertex indices are whole numbers from 0 (look them up with `sketchface info` or the monitor's picking)",
            ));
        };
        if v < 0 || v as usize >= n {
            return Err(Error::invalid(
                ctx(),
                format!("region `{region}`: {what} entry {k} is vertex {v}, outside the rig's 0..{n}"),
                format!("use 0-based vertex indices below {n}"),
            ));
        }
        let v = v as u32;
        if distinct && let Some(first) = out.iter().position(|&u| u == v) {
            return Err(Error::invalid(
                ctx(),
                format!("region `{region}`: {what} entry {k} repeats vertex {v} (entry {first})"),
                format!("list each vertex once; remove entry {k}"),
            ));
        }
        out.push(v);
    }
    Ok(out)
}

/// One region of a job script.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionSpec {
    pub name: String,
    pub landmarks: LandmarkSpec,
    /// Stroke file for this region (else the job's `strokes`).
    #[serde(default)]
    pub strokes: Option<String>,
    /// The stroke covers part of the feature (see `RegionJob::partial`).
    #[serde(default)]
    pub partial: Option<bool>,
}

/// The map a job script returns.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobSpec {
    pub rig: RigSpec,
    pub camera: CameraSpec,
    /// The shapes F1 may use: `#{ only: [..], exclude: ["viseme_*"] }`
    /// (names or glob patterns); default the rig script's, else all.
    #[serde(default)]
    pub shapes: Option<sketchface_core::ShapeSelection>,
    #[serde(default)]
    pub lifting_surface: Option<VertexSpec>,
    #[serde(default)]
    pub roi: Option<VertexSpec>,
    pub regions: Vec<RegionSpec>,
    /// One stroke file for every region (strokes named by region).
    #[serde(default)]
    pub strokes: Option<String>,
    /// The correspondence strategy: an id, or `#{ id, parameters.. }`.
    #[serde(default)]
    pub strategy: Option<PluginSpec>,
    #[serde(default, deserialize_with = "opt_number")]
    pub beta: Option<f64>,
    #[serde(default)]
    pub spacing: Option<String>,
    /// F1, the landmark fit: an id (default `fit.dmb`), or
    /// `#{ id, parameters.. }`.
    #[serde(default)]
    pub fit: Option<PluginSpec>,
    #[serde(default, deserialize_with = "opt_number")]
    pub alpha: Option<f64>,
    /// F1's prior: `animator` or `plain` (the paper's alpha alone).
    #[serde(default)]
    pub prior: Option<String>,
    /// The animator prior's cost of motion (`deform.dmb`'s `sparsity`).
    #[serde(default, deserialize_with = "opt_number")]
    pub sparsity: Option<f64>,
    #[serde(default)]
    pub bounded: Option<bool>,
    /// F2, the deformer: an id (default `deform.lse`), or
    /// `#{ id, parameters.. }`.
    #[serde(default)]
    pub deformer: Option<PluginSpec>,
    #[serde(default)]
    pub laplacian: Option<String>,
    /// F2's rotation-refinement passes (`deform.lse`'s `refine`, default 1).
    #[serde(default)]
    pub refine: Option<u32>,
    /// How far F2's correction reaches, in multiples of the rig's length
    /// scale (`deform.lse`'s `falloff`, default 0.4; 0: no limit).
    #[serde(default, deserialize_with = "opt_number")]
    pub falloff: Option<f64>,
    /// How far F2's reach follows the correction (`deform.lse`'s `spread`,
    /// default 2: a falloff of at least twice the largest correction of
    /// each group of landmarks; 0: `falloff` everywhere).
    #[serde(default, deserialize_with = "opt_number")]
    pub spread: Option<f64>,
    #[serde(default)]
    pub depth: Option<String>,
    #[serde(default)]
    pub samples: Option<u32>,
    /// Pin landmarks where they meet the stroke with the least motion
    /// (default true; see `Job::settle`).
    #[serde(default)]
    pub settle: Option<bool>,
    /// With `settle`: the least gap between neighbouring landmarks along
    /// the stroke, as a share of their gap under F1 (default 0.7, 0: off;
    /// see `Job::min_gap`).
    #[serde(default, deserialize_with = "opt_number")]
    pub min_gap: Option<f64>,
    /// After F2: the widest patch, in rings, around a fold that is made as
    /// rigid as possible against F1 (default 8, 0: off; see `Job::repair`).
    #[serde(default, deserialize_with = "opt_number")]
    pub repair: Option<f64>,
    /// Where the correspondence search runs with rays: `screen` (default)
    /// or `lifted` (the lifted 3D strokes, as the paper).
    #[serde(default)]
    pub search: Option<String>,
    /// What partial strokes leave: `follow` (F1, default) or `stay`.
    #[serde(default)]
    pub rest: Option<String>,
    /// How each pass of the correspondence search visits the regions:
    /// `in_turn` (default: each against the targets the regions before it
    /// just chose) or `parallel` (each against the previous pass's, on all
    /// cores).
    #[serde(default)]
    pub region_passes: Option<String>,
}

fn inside(job_dir: &Path, rel: &str, what: &str, script: &Path) -> Result<PathBuf> {
    let p = job_dir.join(rel);
    let canon = p.canonicalize().map_err(|e| Error::io(&p, "cannot open the file the job script names", e))?;
    let root = job_dir.canonicalize().map_err(|e| Error::io(job_dir, "cannot open the job folder", e))?;
    if !canon.starts_with(&root) {
        return Err(Error::invalid(
            script.display().to_string(),
            format!("the {what} `{rel}` is outside the job's folder {}", root.display()),
            "keep the job's files (strokes, rigs) in the job's folder",
        ));
    }
    Ok(canon)
}

fn vertices(spec: &VertexSpec, rig: &Rig, script: &Path, what: &str) -> Result<Vec<u32>> {
    let ctx = || script.display().to_string();
    match spec {
        VertexSpec::Group { group } => rig.groups.get(group).cloned().ok_or_else(|| {
            Error::invalid(
                ctx(),
                format!("{what}: the rig has no vertex group `{group}`"),
                format!("groups: {}", rig.groups.keys().cloned().collect::<Vec<_>>().join(", ")),
            )
        }),
        VertexSpec::Range { range: [a, b] } => {
            if a >= b || *b as usize > rig.vertex_count() {
                return Err(Error::invalid(
                    ctx(),
                    format!("{what}: range {a}..{b} is empty or beyond the rig's {} vertices", rig.vertex_count()),
                    "use range(a, b) with a < b <= the vertex count",
                ));
            }
            Ok((*a..*b).collect())
        }
        VertexSpec::List { vertices } => Ok(vertices.clone()),
        VertexSpec::Spans { spans } => {
            let mut out = Vec::new();
            for (k, [a, b]) in spans.iter().enumerate() {
                if a >= b || *b as usize > rig.vertex_count() {
                    return Err(Error::invalid(
                        ctx(),
                        format!("{what}: span {k} is {a}..{b}, empty or beyond the rig's {} vertices", rig.vertex_count()),
                        "write spans as [a, b] with a < b <= the vertex count",
                    ));
                }
                out.extend(*a..*b);
            }
            Ok(out)
        }
    }
}

fn landmarks(spec: &LandmarkSpec, rig: &Rig, region: &str, script: &Path) -> Result<LandmarkSet> {
    let ctx = || script.display().to_string();
    let set = match spec {
        LandmarkSpec::Set { set } => rig.landmarks.get(set).cloned().ok_or_else(|| {
            Error::invalid(
                ctx(),
                format!("region `{region}` names landmark set `{set}`, which the rig does not have"),
                format!("sets: {}", rig.landmarks.keys().cloned().collect::<Vec<_>>().join(", ")),
            )
        })?,
        LandmarkSpec::Vertices { vertices, closed, corners } => {
            let n = rig.vertex_count();
            LandmarkSet {
                vertices: indices(vertices, n, region, "vertices", true, script)?,
                closed: *closed,
                corners: indices(corners, n, region, "corners", true, script)?,
            }
        }
        LandmarkSpec::Chain { picks, closed, corners, within } => {
            let n = rig.vertex_count();
            let picks = indices(picks, n, region, "picks", true, script)?;
            let corners = indices(corners, n, region, "corners", true, script)?;
            // Walked on the welded surface (split copies are one vertex).
            let picks = rig.representatives(&picks);
            let corners = rig.representatives(&corners);
            let allowed =
                within.as_ref().map(|w| vertices(w, rig, script, "chain `within`").map(|a| rig.representatives(&a))).transpose()?;
            let chain =
                sketchface_geometry::chain::walk_chain(rig.method_topology(), &rig.neutral.positions, &picks, *closed, allowed.as_deref())
                    .map_err(|e| Error::invalid(ctx(), format!("region `{region}`: {e}"), "check the picked vertices"))?;
            LandmarkSet { vertices: chain, closed: *closed, corners }
        }
    };
    // Chains name representatives of split copies (see `Rig::weld`).
    let set = LandmarkSet { vertices: rig.representatives(&set.vertices), corners: rig.representatives(&set.corners), ..set };
    set.validate(region, rig.vertex_count())
        .map_err(|e| Error::invalid(ctx(), format!("region `{region}`: {e}"), "fix the region's landmarks"))?;
    Ok(set)
}

/// A camera that needs no rig (all but the `front` preset).
pub(crate) fn camera_without_rig(spec: &CameraSpec, context: &str) -> Result<Camera> {
    if matches!(spec, CameraSpec::Preset { preset } if preset == "front") {
        return Err(Error::invalid(context, "the `front` preset frames a rig", "give the camera of the job's rig, or a look-at"));
    }
    camera(spec, None, Path::new(context))
}

fn camera(spec: &CameraSpec, rig: Option<&Rig>, script: &Path) -> Result<Camera> {
    let cam = match spec {
        CameraSpec::Preset { preset } => match preset.as_str() {
            "ict" => Camera::ict_framing(),
            "builtin" => sketchface_rig_builtin::builtin_camera(),
            "toon" => sketchface_rig_builtin::toon_camera(),
            "front" => {
                let Some(rig) = rig else {
                    return Err(Error::invalid(script.display().to_string(), "the `front` preset frames a rig", "give a look-at camera"));
                };
                Camera::facing_framing(&rig.neutral.positions, &rig.facing(), 1024, 1024)
            }
            other => {
                return Err(Error::invalid(
                    script.display().to_string(),
                    format!("unknown camera preset `{other}`"),
                    "use `builtin`, `toon`, `ict` or `front`, or a look-at map",
                ));
            }
        },
        CameraSpec::LookAt { eye, target, up, fov, width, height } => Camera::look_at(
            Vec3::from(*eye),
            Vec3::from(*target),
            Vec3::from(*up),
            sketchface_core::Projection::Perspective { fov_y_degrees: *fov },
            *width,
            *height,
        )
        .map_err(|e| Error::invalid(script.display().to_string(), e.to_string(), "fix the camera"))?,
        CameraSpec::Ortho { eye, target, up, ortho, width, height } => Camera::look_at(
            Vec3::from(*eye),
            Vec3::from(*target),
            Vec3::from(*up),
            sketchface_core::Projection::Orthographic { height: *ortho },
            *width,
            *height,
        )
        .map_err(|e| Error::invalid(script.display().to_string(), e.to_string(), "fix the camera"))?,
    };
    Ok(cam)
}

/// The landmark chains of a job script's regions, by name (without
/// reading any stroke file).
///
/// # Errors
/// As [`build_job`] for landmarks.
pub fn region_chains(loaded: &LoadedJob, rig: &Rig) -> Result<Vec<(String, LandmarkSet)>> {
    loaded.spec.regions.iter().map(|r| Ok((r.name.clone(), landmarks(&r.landmarks, rig, &r.name, &loaded.path)?))).collect()
}

/// A job script's camera.
///
/// # Errors
/// For an unknown preset or a degenerate camera.
pub fn job_camera(loaded: &LoadedJob, rig: &Rig) -> Result<Camera> {
    camera(&loaded.spec.camera, Some(rig), &loaded.path)
}

/// Where a job's rig is: `builtin`, the host's data folder, or the path
/// inside the job's folder the script names, resolved.
///
/// # Errors
/// [`Error::Io`] when it does not exist; [`Error::Invalid`] when it is
/// outside the job's folder.
pub fn job_rig_path(loaded: &LoadedJob) -> Result<String> {
    let spec = &loaded.spec;
    if sketchface_rig_builtin::is_built_in(&spec.rig.path) || spec.rig.data {
        return Ok(spec.rig.path.clone());
    }
    let job_dir = loaded.path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_owned();
    Ok(inside(&job_dir, &spec.rig.path, "rig", &loaded.path)?.display().to_string())
}

/// One step's plugin and parameters: the id the script names (a
/// registered id as is, else `prefix` + a short form), else `default`; the
/// flat keys' `aliases`, over which the map's own parameters win; checked
/// against what the plugin declares.
#[allow(clippy::too_many_arguments)]
fn choose(
    ctx: &str,
    key: &str,
    prefix: &str,
    default: &str,
    spec: Option<&PluginSpec>,
    aliases: Params,
    declared: &dyn Fn(&str) -> Result<Vec<sketchface_core::ParamSpec>>,
) -> Result<(String, Params)> {
    let id = match spec.and_then(|s| s.id.as_deref()) {
        Some(named) if declared(named).is_ok() || named.starts_with(prefix) => named.to_owned(),
        Some(short) => format!("{prefix}{short}"),
        None => default.to_owned(),
    };
    let specs = declared(&id).map_err(|e| Error::invalid(ctx, format!("`{key}`: {e}"), format!("name a registered {key}")))?;
    let mut params = aliases;
    if let Some(s) = spec {
        params.0.extend(s.params.0.clone());
    }
    params.validate(&id, &specs).map_err(|e| match e {
        Error::Invalid { context, message, fix } => Error::invalid(ctx, format!("`{key}` ({context}): {message}"), fix),
        other => other,
    })?;
    Ok((id, params))
}

/// Turns an evaluated job script into a pipeline job: loads the rig through
/// `load_rig(path, neutral)` (the caller caches), resolves landmark chains
/// and reads the stroke files (recorded in `loaded.files`).
///
/// # Errors
/// [`Error::Invalid`] naming the script for unknown sets, groups, presets
/// or strategies, paths outside the job folder; the readers' errors for
/// missing or malformed stroke files.
pub fn build_job(
    loaded: &mut LoadedJob,
    registry: &Registry,
    load_rig: &mut dyn FnMut(&str, Option<&str>) -> Result<Arc<Rig>>,
) -> Result<Job> {
    let script = loaded.path.clone();
    let spec = loaded.spec.clone();
    let rig_path = job_rig_path(loaded)?;
    let rig = load_rig(&rig_path, spec.rig.neutral.as_deref())?;
    let mut job = build_job_from_parts(&spec, &script, rig, registry, &mut || read_region_strokes(loaded, registry))?;
    job.truth = read_truth(&script, &job.rig)?;
    Ok(job)
}

/// The lifting surface and region of interest a job script names, on
/// `rig` (`None` where it names none).
///
/// # Errors
/// As [`build_job`] for groups and ranges.
pub fn job_surfaces(loaded: &LoadedJob, rig: &Rig) -> Result<(Option<Vec<u32>>, Option<Vec<u32>>)> {
    let spec = &loaded.spec;
    let lift = spec.lifting_surface.as_ref().map(|v| vertices(v, rig, &loaded.path, "lifting_surface")).transpose()?;
    let roi = spec.roi.as_ref().map(|v| vertices(v, rig, &loaded.path, "roi")).transpose()?;
    Ok((lift, roi))
}

/// [`build_job`] for a host that has the rig and the strokes in hand (a
/// Python session, the Blender extension): `spec` with `rig` (its
/// `shapes` apply, its path does not), `strokes` giving one stroke per
/// region in `spec`'s region order with what was done to it (called once
/// the chains are resolved), and `script` naming the job in errors.
///
/// # Errors
/// As [`build_job`], and [`Error::Invalid`] when the strokes are not one
/// per region.
pub fn build_job_from_parts(
    spec: &JobSpec,
    script: &Path,
    rig: Arc<Rig>,
    registry: &Registry,
    strokes: &mut dyn FnMut() -> Result<Vec<(Stroke, Vec<String>)>>,
) -> Result<Job> {
    let script = script.to_owned();
    let spec = spec.clone();
    let camera = camera(&spec.camera, Some(&rig), &script)?;
    let mut job = Job::new(Arc::clone(&rig), camera);
    job.lifting_surface = spec.lifting_surface.as_ref().map(|v| vertices(v, &rig, &script, "lifting_surface")).transpose()?;
    job.roi = spec.roi.as_ref().map(|v| vertices(v, &rig, &script, "roi")).transpose()?;
    // Each step's plugin: its id (as registered, e.g. a studio's
    // `studio.even`, else the short form of a shipped one), the flat keys
    // as aliases of its parameters, then the map's own (which win).
    let ctx = script.display().to_string();
    let mut strategy_params = Params::new();
    if let Some(b) = spec.beta {
        strategy_params = strategy_params.with("beta", ParamValue::Number(b));
    }
    if let Some(s) = &spec.spacing {
        strategy_params = strategy_params.with("spacing", ParamValue::Text(s.clone()));
    }
    let mut f1 = Params::new();
    if let Some(a) = spec.alpha {
        f1 = f1.with("alpha", ParamValue::Number(a));
    }
    if let Some(b) = spec.bounded {
        f1 = f1.with("bounded", ParamValue::Bool(b));
    }
    if let Some(p) = &spec.prior {
        f1 = f1.with("prior", ParamValue::Text(p.clone()));
    }
    if let Some(x) = spec.sparsity {
        f1 = f1.with("sparsity", ParamValue::Number(x));
    }
    let bounded = match f1.0.get("bounded") {
        None => true,
        Some(v) => *v != ParamValue::Bool(false),
    };
    let mut deformer_params = Params::new();
    if let Some(n) = spec.refine {
        deformer_params = deformer_params.with("refine", ParamValue::Number(n as f64));
    }
    if let Some(f) = spec.falloff {
        deformer_params = deformer_params.with("falloff", ParamValue::Number(f));
    }
    if let Some(f) = spec.spread {
        deformer_params = deformer_params.with("spread", ParamValue::Number(f));
    }
    if let Some(l) = &spec.laplacian {
        deformer_params = deformer_params.with("laplacian", ParamValue::Text(l.clone()));
    }
    let lookup_strategy = |id: &str| registry.correspondence(id).map(|s| s.params().to_vec());
    let lookup_fit = |id: &str| registry.fit(id).map(|f| f.params().to_vec());
    let lookup_deformer = |id: &str| registry.deformer(id).map(|d| d.params().to_vec());
    let (id, p) = choose(&ctx, "strategy", "correspond.", &job.strategy, spec.strategy.as_ref(), strategy_params, &lookup_strategy)?;
    (job.strategy, job.strategy_params) = (id, p);
    // Shapes F1 may not use are held at 0 (bounds 0..0): those the
    // selection leaves out, and the rig's toggles (a part hidden or shrunk,
    // not an expression) unless the selection's `only` names them.
    let unbounded = !bounded || spec.fit.as_ref().and_then(|f| f.params.0.get("bounded")) == Some(&ParamValue::Bool(false));
    let selection = spec.shapes.as_ref().or(spec.rig.shapes.as_ref());
    let mut keep = vec![true; rig.shapes.len()];
    if let Some(sel) = selection.filter(|s| !s.is_all()) {
        keep = sel.resolve(&rig, &ctx)?;
        if unbounded {
            return Err(Error::invalid(
                ctx,
                "`shapes` leaves shapes out, but `bounded: false` solves F1 without bounds",
                "drop `bounded: false`, or the `shapes` selection",
            ));
        }
    }
    if !unbounded {
        for t in rig.toggles() {
            if !selection.is_some_and(|s| s.names_in_only(&rig.shapes[t.shape].name)) {
                keep[t.shape] = false;
            }
        }
    }
    if keep.iter().any(|k| !k) {
        let held: Vec<String> = rig.shapes.iter().zip(&keep).filter(|(_, k)| !**k).map(|(s, _)| format!("{}=0..0", s.name)).collect();
        f1 = f1.with("bounds", ParamValue::Text(held.join(", ")));
    }
    let (id, p) = choose(&ctx, "fit", "fit.", &job.fit, spec.fit.as_ref(), f1, &lookup_fit)?;
    (job.fit, job.f1_params) = (id, p);
    let (id, p) = choose(&ctx, "deformer", "deform.", &job.deformer, spec.deformer.as_ref(), deformer_params, &lookup_deformer)?;
    (job.deformer, job.deformer_params) = (id, p);
    if let Some(d) = &spec.depth {
        job.depth =
            DepthMode::parse(d).map_err(|e| Error::invalid(script.display().to_string(), e.to_string(), "use rays, neutral or relift"))?;
    }
    if let Some(n) = spec.samples {
        job.samples = n as usize;
    }
    if let Some(b) = spec.settle {
        job.settle = b;
    }
    if let Some(g) = spec.min_gap {
        if !(0.0..=1.0).contains(&g) {
            return Err(Error::invalid(
                script.display().to_string(),
                format!("min_gap: {g} is outside 0..1"),
                "give a share of the landmarks' gap under F1 between 0 (off) and 1 (default 0.7)",
            ));
        }
        job.min_gap = g;
    }
    if let Some(r) = spec.repair {
        if !(0.0..=64.0).contains(&r) || r.fract() != 0.0 {
            return Err(Error::invalid(
                script.display().to_string(),
                format!("repair: {r} is not a whole number of rings from 0 to 64"),
                "give the widest patch around a fold in rings (default 8, 0: off)",
            ));
        }
        job.repair = r as usize;
    }
    if let Some(w) = &spec.rest {
        job.rest_stays = match w.as_str() {
            "follow" => false,
            "stay" => true,
            other => {
                return Err(Error::invalid(
                    script.display().to_string(),
                    format!("unknown rest `{other}`"),
                    "use `follow` (default: what a partial stroke leaves follows F1) or `stay`",
                ));
            }
        };
    }
    if let Some(w) = &spec.region_passes {
        job.regions_jacobi = match w.as_str() {
            "in_turn" => false,
            "parallel" => true,
            other => {
                return Err(Error::invalid(
                    script.display().to_string(),
                    format!("unknown region_passes `{other}`"),
                    "use `in_turn` (default: each region against the ones before it) or `parallel` (each against the last pass, on all cores)",
                ));
            }
        };
    }
    if let Some(w) = &spec.search {
        job.search_on_screen = match w.as_str() {
            "screen" => true,
            "lifted" => false,
            other => {
                return Err(Error::invalid(
                    script.display().to_string(),
                    format!("unknown search `{other}`"),
                    "use `screen` (default: the image as a plane) or `lifted` (the lifted 3D strokes, as the paper)",
                ));
            }
        };
    }
    let chains = spec.regions.iter().map(|r| landmarks(&r.landmarks, &rig, &r.name, &script)).collect::<Result<Vec<_>>>()?;
    let strokes = strokes()?;
    if strokes.len() != spec.regions.len() {
        return Err(Error::invalid(
            script.display().to_string(),
            format!("{} strokes for {} regions", strokes.len(), spec.regions.len()),
            "give one stroke (or several to be joined) per region",
        ));
    }
    let job_dir = script.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    for ((r, chain), (stroke, notes)) in spec.regions.iter().zip(chains).zip(strokes) {
        let file = r
            .strokes
            .as_deref()
            .or(spec.strokes.as_deref())
            .map_or_else(|| script.display().to_string(), |f| job_dir.join(f).display().to_string());
        stroke.check_on_picture(job.camera.width, job.camera.height, &file)?;
        job.regions.push(RegionJob { name: r.name.clone(), chain, stroke, notes, partial: r.partial.unwrap_or(false) });
    }
    Ok(job)
}

/// The weights of `truth.json` beside a job script (`{"weights": {shape:
/// value}}`, what the stroke generator writes), if there is one.
///
/// # Errors
/// [`Error::Parse`] / [`Error::Invalid`] naming the file for bad JSON or
/// unknown shapes.
fn read_truth(script: &Path, rig: &Rig) -> Result<Option<Vec<f64>>> {
    let path = script.parent().unwrap_or(Path::new(".")).join("truth.json");
    if !path.is_file() {
        return Ok(None);
    }
    #[derive(Deserialize)]
    struct Truth {
        weights: std::collections::BTreeMap<String, f64>,
    }
    let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, "cannot read", e))?;
    let t: Truth = serde_json::from_slice(&bytes)
        .map_err(|e| Error::parse(&path, Some(e.line()), e.to_string(), "truth.json is {\"weights\": {\"<shape>\": value, ...}}"))?;
    rig.weights_from_map(&t.weights)
        .map(Some)
        .map_err(|e| Error::invalid(path.display().to_string(), e.to_string(), "name the rig's shapes in truth.json"))
}

/// Each region's stroke file, as the script names it (per region, else the
/// job's `strokes`), joined to the job's folder; `None` when it names none.
pub fn stroke_files(loaded: &LoadedJob) -> Vec<(String, Option<PathBuf>)> {
    let dir = loaded.path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    loaded
        .spec
        .regions
        .iter()
        .map(|r| (r.name.clone(), r.strokes.as_deref().or(loaded.spec.strokes.as_deref()).map(|f| dir.join(f))))
        .collect()
}

/// Reads the stroke files of a job script: one stroke per region, in the
/// script's region order (a region drawn in several strokes gets them
/// joined, with a note saying so). The files are added to `loaded.files`.
///
/// # Errors
/// A region without a stroke file or without a stroke, a file
/// outside the job's folder, and the readers' errors (missing, malformed).
pub fn read_region_strokes(loaded: &mut LoadedJob, registry: &Registry) -> Result<Vec<(Stroke, Vec<String>)>> {
    let script = loaded.path.clone();
    let spec = &loaded.spec;
    let job_dir = script.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_owned();
    let names: Vec<&str> = spec.regions.iter().map(|r| r.name.as_str()).collect();
    let mut cache: Vec<(String, Vec<Stroke>)> = Vec::new();
    let mut out = Vec::with_capacity(spec.regions.len());
    for r in &spec.regions {
        // What reading a file for the first time noted (regions the job does
        // not use), kept with the first region that reads it.
        let mut file_notes = Vec::new();
        let file = r.strokes.as_deref().or(spec.strokes.as_deref()).ok_or_else(|| {
            Error::invalid(
                script.display().to_string(),
                format!("region `{}` has no stroke file", r.name),
                "give the region `strokes: \"file.svg\"` or the job a `strokes` file",
            )
        })?;
        let strokes = match cache.iter().find(|(k, _)| k == file) {
            Some((_, s)) => s.clone(),
            None => {
                let path = inside(&job_dir, file, "stroke file", &script)?;
                let strokes = registry.sketch_source_for(&path)?.read(&path)?;
                let unused = sketchface_core::sketch::check_regions(&path.display().to_string(), &strokes, &names)?;
                file_notes = unused;
                if !loaded.files.contains(&path) {
                    loaded.files.push(path);
                }
                cache.push((file.to_owned(), strokes.clone()));
                strokes
            }
        };
        // Several strokes of a region (an upper and a lower lip) are joined
        // in drawing order.
        let mine: Vec<Stroke> = strokes.into_iter().filter(|s| s.region == r.name).collect();
        let (joined, mut notes) = sketchface_core::tidy::join_strokes(mine);
        notes.extend(file_notes);
        let Some(stroke) = joined else {
            return Err(Error::invalid(
                format!("{} ({file})", script.display()),
                format!("region `{}` has no stroke", r.name),
                "draw the region's stroke, with the region's name as its id or data-region",
            ));
        };
        out.push((stroke, notes));
    }
    Ok(out)
}
