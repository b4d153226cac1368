"""One Blender session of the extension's tests, run under the bpy module in
a process of its own (BLENDER_USER_RESOURCES set by the caller):

1. installs the extension zip as an artist does (Install from Disk);
2. builds the face: the built-in rig from sketchface's arrays, or ICT-FaceKit
   through Blender's own OBJ importer (the neutral, then every shape file as
   a shape key), placed with an object transform;
3. places a camera that sees the face as the job's camera sees the rig, and
   draws the job's strokes on Grease Pencil layers (one per region) through
   the data API;
4. presses Sketch twice (cold, then warm), and writes what it got.

    python blender_case.py --zip Z --case builtin|ict --strokes S --rig-script R --out OUT.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from pathlib import Path

import bpy
import numpy as np
from mathutils import Matrix, Vector


def install(zip_path: str) -> str:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
    assert result == {"FINISHED"}, result
    name = "bl_ext.user_default.sketchface"
    assert name in bpy.context.preferences.addons, list(bpy.context.preferences.addons.keys())
    return name


def face_from_arrays(sketchface, rig, name: str) -> bpy.types.Object:
    """A Blender mesh with shape keys from a sketchface rig's arrays."""
    me = bpy.data.meshes.new(name)
    sizes, indices = rig.polygons
    n = rig.vertex_count
    me.vertices.add(n)
    me.vertices.foreach_set("co", rig.neutral.astype(np.float32).ravel())
    me.loops.add(len(indices))
    me.loops.foreach_set("vertex_index", indices.astype(np.int32))
    me.polygons.add(len(sizes))
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int32)
    me.polygons.foreach_set("loop_start", starts)
    me.polygons.foreach_set("loop_total", sizes.astype(np.int32))
    me.update(calc_edges=True)
    me.validate()
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    ob.shape_key_add(name="Basis", from_mix=False)
    for s in rig.shape_names:
        k = ob.shape_key_add(name=s, from_mix=False)
        k.data.foreach_set("co", (rig.neutral + rig.shape_deltas(s)).astype(np.float32).ravel())
        k.value = 0.0  # (bpy 5.0 adds keys at 1)
    return ob


def face_from_obj_folder(folder: Path) -> bpy.types.Object:
    """ICT-FaceKit as an artist brings it in: Blender's OBJ importer for the
    neutral, and each shape's OBJ joined as a shape key."""
    bpy.ops.wm.obj_import(filepath=str(folder / "generic_neutral_mesh.obj"))
    face = bpy.context.selected_objects[0]
    face.shape_key_add(name="Basis", from_mix=False)
    n = len(face.data.vertices)
    co = np.empty(n * 3, dtype=np.float32)
    for f in sorted(folder.glob("*.obj")):
        if f.name == "generic_neutral_mesh.obj":
            continue
        bpy.ops.wm.obj_import(filepath=str(f))
        shape = bpy.context.selected_objects[0]
        assert len(shape.data.vertices) == n, f
        shape.data.vertices.foreach_get("co", co)
        key = face.shape_key_add(name=f.stem, from_mix=False)
        key.points.foreach_set("co", co)
        key.value = 0.0  # (bpy 5.0 adds keys at 1)
        bpy.data.objects.remove(shape)
    return face


def place_camera(cam_job: dict, face: bpy.types.Object) -> bpy.types.Object:
    """A camera that sees the face as `cam_job` (in the face's coordinates) sees the rig."""
    m = face.matrix_world
    eye = m @ Vector(cam_job["eye"])
    target = m @ Vector(cam_job["target"])
    up = (m.to_3x3() @ Vector(cam_job["up"])).normalized()
    back = (eye - target).normalized()
    right = up.cross(back).normalized()
    true_up = back.cross(right)
    rot = Matrix((right, true_up, back)).transposed()
    data = bpy.data.cameras.new("camera")
    data.sensor_fit = "VERTICAL"
    data.angle_y = math.radians(cam_job["fov"])
    cam = bpy.data.objects.new("camera", data)
    bpy.context.scene.collection.objects.link(cam)
    cam.matrix_world = Matrix.Translation(eye) @ rot.to_4x4()
    scene = bpy.context.scene
    scene.camera = cam
    scene.render.resolution_x = cam_job["width"]
    scene.render.resolution_y = cam_job["height"]
    scene.render.resolution_percentage = 100
    return cam


def draw_strokes(strokes: list[dict], cam: bpy.types.Object, depth: float) -> bpy.types.Object:
    """Grease Pencil layers, one per region, with the strokes drawn so that
    the camera sees them at their pixels."""
    scene = bpy.context.scene
    w, h = scene.render.resolution_x, scene.render.resolution_y
    f = 0.5 * h / math.tan(0.5 * cam.data.angle_y)
    gp = (bpy.data.grease_pencils if hasattr(bpy.data, "grease_pencils") else bpy.data.grease_pencils_v3).new("strokes")
    ob = bpy.data.objects.new("strokes", gp)
    scene.collection.objects.link(ob)
    by_region: dict[str, list[dict]] = {}
    for s in strokes:
        by_region.setdefault(s["region"], []).append(s)
    # A layer that is not a region, which the extension must leave out.
    by_region["notes"] = [{"region": "notes", "points": np.array([[10.0, 10.0], [50.0, 30.0]]), "closed": False}]
    for region, group in by_region.items():
        layer = gp.layers.new(region)
        drawing = layer.frames.new(scene.frame_current).drawing
        drawing.add_strokes([len(s["points"]) for s in group])
        for stroke, s in zip(drawing.strokes, group):
            for point, (px, py) in zip(stroke.points, s["points"]):
                local = Vector(((px - 0.5 * w) / f * depth, (0.5 * h - py) / f * depth, -depth))
                point.position = cam.matrix_world @ local
            stroke.cyclic = bool(s["closed"])
    return ob


def ict_scene(sketchface, ict: Path, strokes: str):
    """ICT-FaceKit imported, its camera, the strokes drawn, the SketchFace
    settings pointed at them (for the benchmark and the README figure).
    Returns (face, camera, Grease Pencil object, settings, import ms)."""
    info = sketchface.rig_script("rigs/ict", [])
    t = time.perf_counter()
    face = face_from_obj_folder(ict)
    import_ms = (time.perf_counter() - t) * 1e3
    bpy.context.view_layer.update()
    cam = place_camera(info["camera"], face)
    bpy.context.view_layer.update()
    depth = 0.5 * (Vector(info["camera"]["eye"]) - Vector(info["camera"]["target"])).length
    gp = draw_strokes(sketchface.read_strokes(strokes), cam, depth)
    s = bpy.context.scene.sketchface
    s.face, s.camera, s.strokes, s.chains, s.rig_script = face, cam, gp, "SCRIPT", "rigs/ict"
    return face, cam, gp, s, import_ms


def gp_digest(ob) -> str:
    h = hashlib.sha256()
    for layer in ob.data.layers:
        h.update(layer.name.encode())
        for frame in layer.frames:
            d = frame.drawing
            offsets = [o.value for o in d.curve_offsets]
            a = np.empty(offsets[-1] * 3, dtype=np.float32)
            d.attributes["position"].data.foreach_get("vector", a)
            h.update(a.tobytes())
            h.update(bytes(offsets[-1:]) + bytes([int(s.cyclic) for s in d.strokes]))
    return h.hexdigest()


def key_positions(face, name: str) -> np.ndarray:
    block = face.data.shape_keys.key_blocks[name]
    a = np.empty(len(face.data.vertices) * 3, dtype=np.float32)
    block.data.foreach_get("co", a)
    return a.reshape(-1, 3).astype(np.float64)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--zip", required=True)
    ap.add_argument("--case", choices=["builtin", "ict"], required=True)
    ap.add_argument("--ict", default="")
    ap.add_argument("--strokes", required=True)
    ap.add_argument("--rig-script", required=True)
    ap.add_argument("--strategy", default="")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()

    out: dict = {}
    t = time.perf_counter()
    out["addon"] = install(args.zip)
    out["install_ms"] = (time.perf_counter() - t) * 1e3
    import sketchface  # installed from the wheel inside the extension

    out["sketchface_file"] = sketchface.__file__
    info = sketchface.rig_script(args.rig_script, [])
    cam_job = info["camera"]
    t = time.perf_counter()
    if args.case == "builtin":
        face = face_from_arrays(sketchface, sketchface.Rig.load("builtin"), "face")
        # Placed, turned and scaled as a scene would: the job runs in the face's own coordinates.
        face.matrix_world = Matrix.Translation((3.0, -2.0, 1.5)) @ Matrix.Rotation(0.7, 4, Vector((0.3, 1.0, 0.2)).normalized()) @ Matrix.Scale(0.05, 4)
    else:
        face = face_from_obj_folder(Path(args.ict))
    out["build_face_ms"] = (time.perf_counter() - t) * 1e3
    bpy.context.view_layer.update()
    cam = place_camera(cam_job, face)
    bpy.context.view_layer.update()
    eye_to_target = (Vector(cam_job["eye"]) - Vector(cam_job["target"])).length * face.matrix_world.to_scale()[0]
    gp = draw_strokes(sketchface.read_strokes(args.strokes), cam, 0.5 * eye_to_target)
    before = gp_digest(gp)

    s = bpy.context.scene.sketchface
    s.face, s.camera, s.strokes = face, cam, gp
    s.chains, s.rig_script = "SCRIPT", args.rig_script
    if args.strategy:
        s.strategy = args.strategy
    times = []
    for _ in range(3):
        t = time.perf_counter()
        result = bpy.ops.sketchface.sketch()
        times.append((time.perf_counter() - t) * 1e3)
        assert result == {"FINISHED"}, (result, s.status)
    out["sketch_ms"] = times
    out["status"] = s.status
    out["gp_untouched"] = gp_digest(gp) == before
    out["keys"] = [k.name for k in face.data.shape_keys.key_blocks]
    out["weights"] = json.loads(face["sketchface_weights"])
    np.save(Path(args.out).with_suffix(".sketch.npy"), key_positions(face, "sketch"))
    np.save(Path(args.out).with_suffix(".f1.npy"), key_positions(face, "sketch_f1"))

    out["keys_after_rerun"] = [k.name for k in face.data.shape_keys.key_blocks]
    # The job as the extension ran it, for `sketchface run`.
    export = Path(args.out).with_suffix(".export")
    assert bpy.ops.sketchface.export_job(directory=str(export)) == {"FINISHED"}
    out["export"] = str(export / "job.rhai")
    # The pixels it read are the pixels Blender's own projection gives.
    from bpy_extras.object_utils import world_to_camera_view

    addon = sys.modules[out["addon"]]
    job, notes = addon.build_job(bpy.context, s)
    out["notes"] = notes
    w, h = bpy.context.scene.render.resolution_x, bpy.context.scene.render.resolution_y
    worst = 0.0
    for r in job["regions"]:
        layer = gp.data.layers[r["name"]]
        d = layer.current_frame().drawing
        offsets = [o.value for o in d.curve_offsets]
        pos = np.empty(offsets[-1] * 3, dtype=np.float32)
        d.attributes["position"].data.foreach_get("vector", pos)
        pos = pos.reshape(-1, 3)
        for k, stroke in enumerate(r["strokes"]):
            for p, px in zip(pos[offsets[k] : offsets[k + 1]], stroke["points"]):
                ndc = world_to_camera_view(bpy.context.scene, cam, gp.matrix_world @ Vector(p))
                worst = max(worst, abs(ndc.x * w - px[0]), abs((1 - ndc.y) * h - px[1]))
    out["projection_px"] = worst
    if args.case == "builtin":
        # Chains found by rig init on the mesh, saved on it.
        assert bpy.ops.sketchface.find_chains() == {"FINISHED"}
        out["found_chains"] = sorted(json.loads(face["sketchface_chains"]))
        s.key_name = "sketch_init"
        assert bpy.ops.sketchface.sketch() == {"FINISHED"}
        np.save(Path(args.out).with_suffix(".init.npy"), key_positions(face, "sketch_init"))
        found = Path(args.out).with_suffix(".export-init")
        assert bpy.ops.sketchface.export_job(directory=str(found)) == {"FINISHED"}
        out["export_init"] = str(found / "job.rhai")
        # A chain picked in Edit Mode, vertex by vertex, in the order picked.
        import bmesh

        mouth = sketchface.Rig.load("builtin").landmarks["mouth"]["vertices"]
        picks = mouth[::6]
        bpy.context.view_layer.objects.active = face
        face.select_set(True)
        with bpy.context.temp_override(active_object=face, object=face, edit_object=face, selected_objects=[face]):
            bpy.ops.object.mode_set(mode="EDIT")
            assert face.mode == "EDIT", face.mode
            bm = bmesh.from_edit_mesh(face.data)
            bm.verts.ensure_lookup_table()
            for v in bm.verts:
                v.select = False
            bm.select_history.clear()
            for i in picks:
                bm.verts[i].select = True
                bm.select_history.add(bm.verts[i])
            bmesh.update_edit_mesh(face.data)
            s.region, s.closed = "mouth", True
            assert bpy.ops.sketchface.save_chain() == {"FINISHED"}
            bpy.ops.object.mode_set(mode="OBJECT")
        saved = json.loads(face["sketchface_chains"])["mouth"]
        out["picked"] = {"saved": saved, "picks": list(picks)}
        s.key_name = "sketch_picked"
        assert bpy.ops.sketchface.sketch() == {"FINISHED"}, s.status
        out["picked_walk"] = sketchface.walk_chain(sys.modules[out["addon"]]._SESSIONS[face.name][1].rig, picks, True)
        out["overlay"] = list(bpy.ops.sketchface.overlay())
    # A bad scene is reported, not raised: no camera.
    s.camera = None
    bpy.context.scene.camera = None
    try:
        out["no_camera"] = list(bpy.ops.sketchface.sketch())
    except RuntimeError as e:  # an operator's error report, as Python sees it
        out["no_camera"] = str(e)
    out["no_camera_status"] = s.status
    Path(args.out).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
