"""SketchFace for Blender: draw the mouth, eye and brow outlines you want on
Grease Pencil layers through the camera, press Sketch, and get a new shape
key whose features lie on the strokes (sketchface: Direct-Manipulation
Blendshapes, then Laplacian Surface Editing).

The face's shape keys are the rig (the Basis is the neutral); each Grease
Pencil layer named after a region (`mouth`, `eye_l`, `eye_r`, `brow_l`,
`brow_r`, or a rig script's own) is that region's stroke.
"""

import json
import time

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, PointerProperty, StringProperty

from . import bridge

try:  # the wheel inside the extension (or sketchface on sys.path)
    import sketchface
except ImportError as e:  # pragma: no cover - shown in the panel
    sketchface = None
    IMPORT_ERROR = str(e)
else:
    IMPORT_ERROR = ""


def _declared():
    """Plugin ids and parameter defaults as sketchface declares them."""
    out = {"correspondence": [], "deformer": [], "params": {}}
    if sketchface is None:
        return out
    for p in sketchface.plugins():
        if p["kind"] in ("correspondence", "deformer"):
            out[p["kind"]].append((p["id"], p["id"], p["description"][:200]))
        out["params"][p["id"]] = {q["name"]: q for q in p["params"]}
    return out


DECLARED = _declared()

# What an operator reports instead of raising: the scene's problems and
# sketchface's errors, each with its fix.
ERRORS = (bridge.BridgeError, OSError) + ((sketchface.SketchfaceError,) if sketchface is not None else ())


def _default(plugin: str, name: str, fallback):
    return DECLARED["params"].get(plugin, {}).get(name, {}).get("default", fallback)


# The job defaults (a job script that says nothing).
DEFAULT_STRATEGY = "correspond.refine"
DEFAULT_DEFORMER = "deform.lse"
ALPHA = _default("fit.dmb", "alpha", 0.1)
BETA = _default(DEFAULT_STRATEGY, "beta", 0.01)
PRIOR = _default("fit.dmb", "prior", "animator")


def _is_mesh(_self, ob):
    return ob.type == "MESH"


def _is_camera(_self, ob):
    return ob.type == "CAMERA"


def _is_grease_pencil(_self, ob):
    return ob.type == "GREASEPENCIL"


class SketchFaceSettings(bpy.types.PropertyGroup):
    face: PointerProperty(name="Face", type=bpy.types.Object, poll=_is_mesh, description="The mesh whose shape keys are the rig (the Basis is the neutral)")
    camera: PointerProperty(name="Camera", type=bpy.types.Object, poll=_is_camera, description="The camera the strokes are drawn through (default: the scene's)")
    strokes: PointerProperty(name="Strokes", type=bpy.types.Object, poll=_is_grease_pencil, description="The Grease Pencil object: one layer per region")
    chains: EnumProperty(
        name="Chains",
        items=[
            ("SCRIPT", "Rig script", "The landmark chains of a rig script (the mesh must be that rig's)"),
            ("OBJECT", "On the face", "Chains saved on the face: found by rig init, or picked in Edit Mode"),
        ],
        default="SCRIPT",
    )
    rig_script: StringProperty(name="Rig script", default="rigs/builtin", description="A rig script (.rhai), or a shipped one: rigs/ict, rigs/builtin")
    strategy: EnumProperty(name="Strategy", items=DECLARED["correspondence"] or [(DEFAULT_STRATEGY,) * 3], default=DEFAULT_STRATEGY if DECLARED["correspondence"] else 0)
    deformer: EnumProperty(name="Deformer", items=DECLARED["deformer"] or [(DEFAULT_DEFORMER,) * 3], default=DEFAULT_DEFORMER if DECLARED["deformer"] else 0)
    alpha: FloatProperty(name="Alpha", default=ALPHA, min=0.0, soft_max=10.0, precision=4, description="F1's regularisation (fit.dmb alpha)")
    beta: FloatProperty(name="Beta", default=BETA, min=0.0, soft_max=1.0, precision=4, description="The correspondence's bend weight (eq. 2's beta)")
    prior: EnumProperty(
        name="Prior",
        items=[("animator", "Animator", "Few shapes, each paying for the motion it makes"), ("plain", "Plain", "The paper's alpha alone")],
        default=PRIOR if PRIOR in ("animator", "plain") else "animator",
    )
    parallel: BoolProperty(
        name="Regions in parallel",
        default=False,
        description="Search every region against the last pass at once, on all cores (faster with several regions; the energy can be a little higher)",
    )
    key_name: StringProperty(name="Shape key", default="sketch", description="The shape key the result is written to (replaced on each Sketch)")
    region: StringProperty(name="Region", default="mouth", description="The region a chain picked in Edit Mode is saved for")
    closed: BoolProperty(name="Closed", default=False, description="The picked chain is a closed loop (mouth, eyes)")
    status: StringProperty(name="Status", default="")
    progress: FloatProperty(name="Progress", default=0.0, min=0.0, max=1.0)


# One session per face, kept while its rig is unchanged: a second Sketch
# reuses the prepared solvers (the warm path).
_SESSIONS: dict[str, tuple[dict, object]] = {}


def _session(face, skip):
    arrays = bridge.rig_arrays(face, skip)
    cached = _SESSIONS.get(face.name)
    if cached is not None and bridge.same_rig(cached[0], arrays):
        return cached[1], True
    rig = sketchface.Rig.from_arrays(arrays["neutral"], arrays["shapes"], (arrays["sizes"], arrays["indices"]), name=face.name)
    session = sketchface.Session(rig)
    del arrays["shapes"]  # kept: the positions read, to compare the next read with
    _SESSIONS[face.name] = (arrays, session)
    return session, False


def _changed(value: float, default: float) -> bool:
    # Blender keeps floats in single precision: a default read back is not
    # the declared double, and must not count as a setting.
    return abs(value - default) > 1e-6 * max(1.0, abs(default))


def regions_and_chains(scene, settings) -> tuple[list[str], dict, dict]:
    """The regions on offer, their chains (job landmarks) and the surfaces."""
    face = settings.face
    if settings.chains == "SCRIPT":
        # Regions first (no chain resolved), then the chains of those drawn.
        offered = bridge.rig_script(sketchface, settings.rig_script, [])["regions"]
        return offered, None, {}
    chains = bridge.object_chains(face)
    if not chains:
        raise bridge.BridgeError(f"`{face.name}` has no chains saved: press Find chains, or pick them in Edit Mode")
    return sorted(chains), chains, {}


def build_job(context, settings) -> tuple[dict, list[str]]:
    """The job dict of the scene as it is: camera, chains, strokes, settings."""
    if sketchface is None:
        raise bridge.BridgeError(f"the sketchface module is not available ({IMPORT_ERROR}): reinstall the extension")
    scene = context.scene
    face = settings.face
    if face is None:
        raise bridge.BridgeError("choose the face: a mesh object whose shape keys are the rig")
    camera = settings.camera or scene.camera
    regions, chains, _ = regions_and_chains(scene, settings)
    cam = bridge.camera_job(scene, camera, face)
    strokes, notes = bridge.layer_strokes(sketchface, scene, cam, face, settings.strokes, regions)
    # Regions in the order of their layers (the job's region order).
    drawn = list(strokes)
    job = {"camera": cam, "regions": []}
    if chains is None:
        info = bridge.script_chains(sketchface, settings.rig_script, drawn, face)
        chains = info["chains"]
        for key in ("lifting_surface", "roi"):
            if info[key] is not None:
                job[key] = {"vertices": info[key]}
    else:
        if "skin" in chains:
            job["lifting_surface"] = {"vertices": chains["skin"]}
            job["roi"] = {"vertices": chains["skin"]}
    for r in drawn:
        job["regions"].append({"name": r, "landmarks": chains[r], "strokes": strokes[r]})
    job["strategy"] = settings.strategy
    job["deformer"] = settings.deformer
    if _changed(settings.alpha, ALPHA):
        job["alpha"] = settings.alpha
    if _changed(settings.beta, _default(settings.strategy, "beta", BETA)):
        job["beta"] = settings.beta
    if settings.prior != PRIOR:
        job["prior"] = settings.prior
    if settings.parallel:
        job["region_passes"] = "parallel"
    return job, notes


def sketch(context, settings) -> tuple[object, list[str], dict]:
    """Runs the scene's sketch job and writes the result keys. Returns the
    result, notes, and timings of the Blender side (ms)."""
    t0 = time.perf_counter()
    job, notes = build_job(context, settings)
    t1 = time.perf_counter()
    face = settings.face
    session, warm = _session(face, bridge.output_key_names(settings.key_name))
    t2 = time.perf_counter()
    result = session.run(job)
    t3 = time.perf_counter()
    key, f1_key = bridge.output_key_names(settings.key_name)
    bridge.write_key(face, f1_key, result.f1_positions, 0.0)
    bridge.write_key(face, key, result.positions, 1.0)
    # F1's weights, for a script or the artist (shape key -> weight).
    face["sketchface_weights"] = json.dumps(result.weights)
    t4 = time.perf_counter()
    ms = lambda a, b: (b - a) * 1e3  # noqa: E731
    return result, notes + result.warnings, {"job_ms": ms(t0, t1), "rig_ms": ms(t1, t2), "solve_ms": ms(t2, t3), "keys_ms": ms(t3, t4), "total_ms": ms(t0, t4), "warm": warm}


class SKETCHFACE_OT_sketch(bpy.types.Operator):
    """Solve the strokes on the region layers into a new shape key"""

    bl_idname = "sketchface.sketch"
    bl_label = "Sketch"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        settings = context.scene.sketchface
        settings.progress = 0.0
        try:
            result, notes, times = sketch(context, settings)
        except ERRORS as e:
            settings.status = str(e).splitlines()[0]
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        for n in notes:
            self.report({"WARNING"} if n.startswith("warning") else {"INFO"}, n)
        settings.progress = 1.0
        regions = result.report["regions"]
        settings.status = f"{len(regions)} regions in {times['total_ms']:.0f} ms"
        self.report({"INFO"}, f"SketchFace: shape key `{settings.key_name}` from {', '.join(r['name'] for r in regions)} in {times['total_ms']:.0f} ms")
        return {"FINISHED"}


def _rhai(value) -> str:
    """A job value as Rhai source."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, dict):
        return "#{ " + ", ".join(f"{k}: {_rhai(v)}" for k, v in value.items()) + " }"
    if hasattr(value, "tolist"):
        return _rhai(value.tolist())
    return "[" + ", ".join(_rhai(v) for v in value) + "]"


def export_job(context, settings, directory: str) -> str:
    """Writes the scene's job for `sketchface run`: strokes.json (the strokes
    as read here, in the camera's pixels) and job.rhai (the camera, chains
    and settings; the rig script's rig, or the face saved as rig/)."""
    import os

    job, _ = build_job(context, settings)
    os.makedirs(directory, exist_ok=True)
    strokes = [
        {"region": r["name"], "closed": s["closed"], "points": s["points"].tolist()} for r in job["regions"] for s in r["strokes"]
    ]
    with open(os.path.join(directory, "strokes.json"), "w") as f:
        json.dump({"strokes": strokes}, f)
    regions = []
    lines = []
    spec = {k: v for k, v in job.items() if k not in ("regions", "lifting_surface", "roi")}
    if settings.chains == "SCRIPT":
        script = settings.rig_script
        if os.path.isfile(bpy.path.abspath(script)):
            script = os.path.relpath(os.path.splitext(bpy.path.abspath(script))[0], directory)
            if script.startswith(".."):
                raise bridge.BridgeError(f"the rig script {settings.rig_script} is outside {directory}: export into its folder (job scripts import only from their own folder)")
        lines.append(f"import {json.dumps(script)} as rig;")
        head = "rig: rig::rig(), "
        body = bridge.rig_script(sketchface, settings.rig_script, [r["name"] for r in job["regions"]])
        if body["lifting_surface"] is not None:
            head += "lifting_surface: rig::skin(), "
        if body["roi"] is not None:
            head += "roi: rig::roi(), "
        regions = [f'#{{ name: "{r["name"]}", landmarks: rig::{r["name"]}() }}' for r in job["regions"]]
    else:
        session, _ = _session(settings.face, bridge.output_key_names(settings.key_name))
        session.rig.save(os.path.join(directory, "rig"))
        head = 'rig: #{ path: "rig" }, '
        for key in ("lifting_surface", "roi"):
            if key in job:
                head += f"{key}: {_rhai(job[key])}, "
        regions = [f'#{{ name: "{r["name"]}", landmarks: {_rhai(r["landmarks"])} }}' for r in job["regions"]]
    lines.append("// Written by SketchFace for Blender: the scene's sketch job, for `sketchface run`.")
    lines.append("#{")
    lines.append(f'    {head}strokes: "strokes.json",')
    for k, v in spec.items():
        lines.append(f"    {k}: {_rhai(v)},")
    lines.append("    regions: [")
    lines.extend(f"        {r}," for r in regions)
    lines.append("    ],")
    lines.append("}")
    path = os.path.join(directory, "job.rhai")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path


class SKETCHFACE_OT_export_job(bpy.types.Operator):
    """Write the scene's sketch job (job.rhai, strokes.json) for the command line"""

    bl_idname = "sketchface.export_job"
    bl_label = "Export job"

    directory: StringProperty(name="Folder", subtype="DIR_PATH")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        try:
            path = export_job(context, context.scene.sketchface, bpy.path.abspath(self.directory))
        except ERRORS as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"SketchFace: wrote {path}; run it with `sketchface run {path}`")
        return {"FINISHED"}


class SKETCHFACE_OT_find_chains(bpy.types.Operator):
    """Find the mouth, eye and brow chains on the face (sketchface rig init) and save them on it"""

    bl_idname = "sketchface.find_chains"
    bl_label = "Find chains"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        settings = context.scene.sketchface
        try:
            if sketchface is None:
                raise bridge.BridgeError(f"the sketchface module is not available ({IMPORT_ERROR})")
            session, _ = _session(settings.face, bridge.output_key_names(settings.key_name))
            init = sketchface.rig_init(session.rig)
        except ERRORS as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        chains = dict(init["chains"])
        chains["skin"] = init["skin"]
        bridge.save_object_chains(settings.face, chains)
        settings.chains = "OBJECT"
        for n in init["notes"]:
            self.report({"INFO"}, n)
        self.report({"INFO"}, f"SketchFace: chains {', '.join(sorted(init['chains']))} saved on `{settings.face.name}`")
        return {"FINISHED"}


class SKETCHFACE_OT_save_chain(bpy.types.Operator):
    """Save the vertices selected in Edit Mode (in the order picked) as the region's chain"""

    bl_idname = "sketchface.save_chain"
    bl_label = "Save picked chain"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        ob = context.edit_object
        return ob is not None and ob.type == "MESH"

    def execute(self, context):
        import bmesh

        settings = context.scene.sketchface
        ob = context.edit_object
        bm = bmesh.from_edit_mesh(ob.data)
        picked = [e.index for e in bm.select_history if isinstance(e, bmesh.types.BMVert)]
        if len(picked) < 2:
            picked = [v.index for v in bm.verts if v.select]
        if len(picked) < 2:
            self.report({"ERROR"}, "select at least two vertices along the feature (they are joined along mesh edges)")
            return {"CANCELLED"}
        region = settings.region.strip()
        if not region.isidentifier():
            self.report({"ERROR"}, f"region `{region}` is not a name: use letters, digits and _ (mouth, eye_l, ...)")
            return {"CANCELLED"}
        chains = bridge.object_chains(ob)
        chains[region] = {"picks": picked, "closed": bool(settings.closed)}
        bridge.save_object_chains(ob, chains)
        settings.face = ob
        settings.chains = "OBJECT"
        self.report({"INFO"}, f"SketchFace: chain `{region}` of {len(picked)} picks saved on `{ob.name}`")
        return {"FINISHED"}


class SKETCHFACE_OT_add_layers(bpy.types.Operator):
    """Add a Grease Pencil layer for each region that has none"""

    bl_idname = "sketchface.add_layers"
    bl_label = "Add region layers"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        settings = context.scene.sketchface
        gp = settings.strokes
        if gp is None:
            self.report({"ERROR"}, "choose the Grease Pencil object first")
            return {"CANCELLED"}
        try:
            regions, _, _ = regions_and_chains(context.scene, settings)
        except ERRORS as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        have = {layer.name for layer in gp.data.layers}
        for r in regions:
            if r not in have and r != "skin":
                gp.data.layers.new(r)
        return {"FINISHED"}


# ---------------------------------------------------------------- overlay

_OVERLAY = {"handler": None, "points": None}


def _overlay_points(context):
    settings = context.scene.sketchface
    face = settings.face
    if face is None or sketchface is None:
        return []
    chains = {}
    if settings.chains == "SCRIPT":
        # Every region function of the script that gives a chain.
        for r in bridge.rig_script(sketchface, settings.rig_script, [])["regions"]:
            try:
                chains[r] = bridge.script_chains(sketchface, settings.rig_script, [r], face)["chains"][r]["vertices"]
            except sketchface.SketchfaceError:
                continue
    else:
        session, _ = _session(face, bridge.output_key_names(settings.key_name))
        for name, c in bridge.object_chains(face).items():
            if name == "skin":
                continue
            # Picks are walked along edges as a job walks them.
            chains[name] = c["vertices"] if "vertices" in c else sketchface.walk_chain(session.rig, c["picks"], c.get("closed", False))
    mw = face.matrix_world
    verts = face.data.vertices
    out = []
    for vs in chains.values():
        out.extend(tuple(mw @ verts[v].co) for v in vs)
    return out


def _draw_overlay():
    import gpu
    from gpu_extras.batch import batch_for_shader

    pts = _OVERLAY["points"]
    if not pts:
        return
    shader = gpu.shader.from_builtin("POINT_UNIFORM_COLOR")
    batch = batch_for_shader(shader, "POINTS", {"pos": pts})
    gpu.state.point_size_set(6.0)
    shader.uniform_float("color", (0.1, 0.9, 0.9, 1.0))
    batch.draw(shader)


class SKETCHFACE_OT_overlay(bpy.types.Operator):
    """Show or hide the landmark chains in the viewport"""

    bl_idname = "sketchface.overlay"
    bl_label = "Show chains"

    def execute(self, context):
        if _OVERLAY["handler"] is not None:
            bpy.types.SpaceView3D.draw_handler_remove(_OVERLAY["handler"], "WINDOW")
            _OVERLAY["handler"] = None
            return {"FINISHED"}
        try:
            _OVERLAY["points"] = _overlay_points(context)
        except ERRORS as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        _OVERLAY["handler"] = bpy.types.SpaceView3D.draw_handler_add(_draw_overlay, (), "WINDOW", "POST_VIEW")
        self.report({"INFO"}, f"SketchFace: {len(_OVERLAY['points'])} chain vertices shown")
        return {"FINISHED"}


# ---------------------------------------------------------------- panel


class VIEW3D_PT_sketchface(bpy.types.Panel):
    bl_label = "SketchFace"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "SketchFace"

    def draw(self, context):
        layout = self.layout
        s = context.scene.sketchface
        if sketchface is None:
            layout.label(text=f"sketchface is missing: {IMPORT_ERROR}", icon="ERROR")
            return
        col = layout.column()
        col.prop(s, "face")
        col.prop(s, "camera")
        col.prop(s, "strokes")
        box = layout.box()
        box.prop(s, "chains")
        if s.chains == "SCRIPT":
            box.prop(s, "rig_script")
        else:
            box.operator(SKETCHFACE_OT_find_chains.bl_idname)
        row = box.row()
        row.prop(s, "region")
        row.prop(s, "closed")
        box.operator(SKETCHFACE_OT_save_chain.bl_idname)
        row = box.row()
        row.operator(SKETCHFACE_OT_overlay.bl_idname, text="Hide chains" if _OVERLAY["handler"] else "Show chains")
        row.operator(SKETCHFACE_OT_add_layers.bl_idname)
        box = layout.box()
        box.label(text="Job")
        box.prop(s, "strategy")
        box.prop(s, "deformer")
        row = box.row()
        row.prop(s, "alpha")
        row.prop(s, "beta")
        box.prop(s, "prior")
        box.prop(s, "parallel")
        layout.prop(s, "key_name")
        row = layout.row()
        row.scale_y = 1.5
        row.operator(SKETCHFACE_OT_sketch.bl_idname, icon="GREASEPENCIL")
        layout.operator(SKETCHFACE_OT_export_job.bl_idname)
        if s.status:
            layout.progress(factor=s.progress, type="BAR", text=s.status)


CLASSES = (
    SketchFaceSettings,
    SKETCHFACE_OT_sketch,
    SKETCHFACE_OT_export_job,
    SKETCHFACE_OT_find_chains,
    SKETCHFACE_OT_save_chain,
    SKETCHFACE_OT_add_layers,
    SKETCHFACE_OT_overlay,
    VIEW3D_PT_sketchface,
)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Scene.sketchface = PointerProperty(type=SketchFaceSettings)


def unregister():
    if _OVERLAY["handler"] is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_OVERLAY["handler"], "WINDOW")
        _OVERLAY["handler"] = None
    del bpy.types.Scene.sketchface
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
    _SESSIONS.clear()
