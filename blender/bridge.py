"""What passes between Blender and sketchface, without any UI: the rig from a
mesh's shape keys, the camera in the face's own coordinates, Grease Pencil
strokes as camera pixels, chains, and the result as shape keys.

Everything works in the face object's local coordinates (its mesh data, in
Blender's own vertex order): a face imported from OBJ keeps the file's
coordinates and carries the axis change in its object matrix, so a job here
solves the same numbers `sketchface run` solves on the files.
"""

from __future__ import annotations

import json

import bpy
import numpy as np
from mathutils import Matrix

CHAINS_PROPERTY = "sketchface_chains"


class BridgeError(Exception):
    """A problem with the scene, said so that the artist can fix it."""


# ---------------------------------------------------------------- the rig


def output_key_names(key_name: str) -> tuple[str, str]:
    """The shape keys a Sketch writes: the result, and F1 alone."""
    return key_name, f"{key_name}_f1"


def _points(block):
    # `points` (Blender 4.1+) reads as one array; `data` item by item.
    return getattr(block, "points", None) or block.data


def rig_arrays(face: bpy.types.Object, skip: tuple[str, ...]) -> dict:
    """The face's mesh as a rig: the Basis (reference key) is the neutral,
    every other shape key a shape (as its delta from the key it is relative
    to), but the keys a Sketch wrote (`skip`)."""
    if face is None or face.type != "MESH":
        raise BridgeError("choose the face: a mesh object whose shape keys are the rig")
    me = face.data
    keys = me.shape_keys
    if keys is None or len(keys.key_blocks) < 2:
        raise BridgeError(f"`{face.name}` has no shape keys: its shape keys are the rig (the Basis is the neutral)")
    n = len(me.vertices)
    basis = keys.reference_key
    blocks = [b for b in keys.key_blocks if b != basis and b.name not in skip]
    if not blocks:
        raise BridgeError(f"`{face.name}` has only the Basis and sketchface's own keys: add the rig's shape keys")
    # Every key's positions in one array: the Basis first.
    co = np.empty((len(blocks) + 1, n, 3), dtype=np.float32)
    _points(basis).foreach_get("co", co[0].ravel())
    for k, b in enumerate(blocks, 1):
        _points(b).foreach_get("co", co[k].ravel())
    row = {basis.name: 0, **{b.name: k for k, b in enumerate(blocks, 1)}}
    shapes = {}
    for k, b in enumerate(blocks, 1):
        rel = b.relative_key if b.relative_key is not None else basis
        if rel.name not in row:  # relative to one of sketchface's own keys
            raise BridgeError(f"shape key `{b.name}` is relative to `{rel.name}`, a key sketchface wrote: make it relative to the Basis")
        shapes[b.name] = co[k] - co[row[rel.name]]
    sizes = np.empty(len(me.polygons), dtype=np.int32)
    me.polygons.foreach_get("loop_total", sizes)
    indices = np.empty(len(me.loops), dtype=np.int32)
    corner = me.attributes.get(".corner_vert")
    (corner.data.foreach_get("value", indices) if corner is not None else me.loops.foreach_get("vertex_index", indices))
    names = tuple((b.name, (b.relative_key or basis).name) for b in blocks)
    return {"neutral": co[0], "co": co, "names": names, "shapes": shapes, "sizes": sizes, "indices": indices}


def same_rig(a: dict | None, b: dict) -> bool:
    """Whether two reads of a face are the same rig (a key sculpted, added
    or renamed makes another)."""
    return (
        a is not None
        and a["names"] == b["names"]
        and np.array_equal(a["co"], b["co"])
        and np.array_equal(a["sizes"], b["sizes"])
        and np.array_equal(a["indices"], b["indices"])
    )


def write_key(face: bpy.types.Object, name: str, positions: np.ndarray, value: float) -> bpy.types.ShapeKey:
    """Adds the shape key `name` (or replaces its positions when it exists)."""
    if face.data.shape_keys is None:
        face.shape_key_add(name="Basis", from_mix=False)
    block = face.data.shape_keys.key_blocks.get(name)
    if block is None:
        block = face.shape_key_add(name=name, from_mix=False)
    _points(block).foreach_set("co", np.ascontiguousarray(positions, dtype=np.float32).ravel())
    block.value = value
    face.data.update()
    return block


# ---------------------------------------------------------------- the camera


def _similarity(m: Matrix, what: str) -> float:
    """The uniform scale of a similarity transform, or an error."""
    a = np.array(m.to_3x3())
    s = np.linalg.norm(a, axis=0)
    if not np.allclose(s, s[0], rtol=1e-5) or not np.allclose(a.T @ a, np.eye(3) * s[0] ** 2, rtol=1e-5, atol=1e-5 * s[0] ** 2):
        raise BridgeError(f"{what} is scaled unevenly or sheared: apply its scale (Ctrl+A > Scale) so strokes see the face undistorted")
    return float(s[0])


def render_size(scene: bpy.types.Scene) -> tuple[int, int]:
    r = scene.render
    if abs(r.pixel_aspect_x - r.pixel_aspect_y) > 1e-9:
        raise BridgeError("the render's pixel aspect is not 1:1: set Output > Format > Aspect to 1 and 1")
    w = int(round(r.resolution_x * r.resolution_percentage / 100))
    h = int(round(r.resolution_y * r.resolution_percentage / 100))
    return w, h


def camera_job(scene: bpy.types.Scene, camera: bpy.types.Object, face: bpy.types.Object) -> dict:
    """The camera as a job's look-at camera in the face's local coordinates,
    with the render's pixel size: the pixels `world_to_camera_view` gives
    are the pixels this camera sees."""
    if camera is None or camera.type != "CAMERA":
        raise BridgeError("choose a camera (or give the scene one): strokes are read as the camera sees them")
    cam = camera.data
    if abs(cam.shift_x) > 1e-9 or abs(cam.shift_y) > 1e-9:
        raise BridgeError(f"camera `{camera.name}` has a lens shift: set Shift X and Y to 0")
    w, h = render_size(scene)
    scale = _similarity(face.matrix_world, f"the face `{face.name}`")
    _similarity(camera.matrix_world, f"the camera `{camera.name}`")
    # In double precision (mathutils is single): Blender's matrices as
    # stored, and the frame Blender's own projection uses.
    mc = np.array(camera.matrix_world, dtype=np.float64)
    to_local = np.linalg.inv(np.array(face.matrix_world, dtype=np.float64))
    frame = [mc @ np.array([*v, 1.0]) for v in cam.view_frame(scene=scene)]  # tr, br, bl, tl
    top = (frame[0][:3] + frame[3][:3]) / 2
    bottom = (frame[1][:3] + frame[2][:3]) / 2
    eye = mc[:3, 3]
    forward = -mc[:3, 2] / np.linalg.norm(mc[:3, 2])
    up = (top - bottom) / np.linalg.norm(top - bottom)
    point = lambda p: (to_local[:3, :3] @ p + to_local[:3, 3]).tolist()  # noqa: E731
    direction = lambda v: (to_local[:3, :3] @ v / np.linalg.norm(to_local[:3, :3] @ v)).tolist()  # noqa: E731
    d = {"width": w, "height": h, "eye": point(eye), "target": point(eye + forward), "up": direction(up)}
    if cam.type == "PERSP":
        centre = (top + bottom) / 2
        half = np.linalg.norm(top - bottom) / 2
        depth = float((centre - eye) @ forward)
        d["fov"] = float(2 * np.degrees(np.arctan2(half, depth)))
    elif cam.type == "ORTHO":
        d["ortho"] = float(np.linalg.norm(top - bottom) / scale)
    else:
        raise BridgeError(f"camera `{camera.name}` is {cam.type.lower()}: use a perspective or orthographic camera")
    return d


def to_face_space(face: bpy.types.Object, world: np.ndarray) -> np.ndarray:
    """World points (p, 3) in the face's local coordinates (double precision)."""
    m = np.linalg.inv(np.array(face.matrix_world, dtype=np.float64))
    return world @ m[:3, :3].T + m[:3, 3]


# ---------------------------------------------------------------- strokes


def _layer_matrix(gp_object: bpy.types.Object, layer) -> Matrix:
    parent = getattr(layer, "parent", None)
    if parent is not None:
        return parent.matrix_world @ layer.matrix_parent_inverse @ layer.matrix_local
    return gp_object.matrix_world @ layer.matrix_local


def _grease_pencil_types() -> tuple:
    kinds = []
    for name in ("GreasePencil", "GreasePencilv3"):
        t = getattr(bpy.types, name, None)
        if t is not None:
            kinds.append(t)
    return tuple(kinds)


def drawing_arrays(drawing) -> tuple[np.ndarray, list[int], np.ndarray]:
    """A drawing's point positions (layer space, (p, 3)), its strokes'
    offsets into them (strokes + 1) and each stroke's `cyclic`."""
    offsets = [o.value for o in drawing.curve_offsets]
    count = offsets[-1] if offsets else 0
    positions = np.empty(count * 3, dtype=np.float32)
    drawing.attributes["position"].data.foreach_get("vector", positions)
    cyclic = np.zeros(max(len(offsets) - 1, 0), dtype=bool)
    attr = drawing.attributes.get("cyclic")
    if attr is not None and len(cyclic):
        attr.data.foreach_get("value", cyclic)
    return positions.reshape(count, 3).astype(np.float64), offsets, cyclic


def layer_strokes(sketchface, scene, camera: dict, face, gp_object, regions: list[str]) -> tuple[dict, list[str]]:
    """The current frame's strokes of each layer named after a region, as
    the pixels (x right, y down) the job's `camera` (in the face's
    coordinates, from `camera_job`) sees them at: {region: [{"points",
    "closed"}]}; and notes on layers left out."""
    if gp_object is None or not isinstance(gp_object.data, _grease_pencil_types()):
        raise BridgeError("choose the Grease Pencil object the strokes are drawn in (Grease Pencil v3, Blender 4.3 or later)")
    eye = np.array(camera["eye"])
    forward = np.array(camera["target"]) - eye
    out: dict[str, list] = {}
    notes: list[str] = []
    for layer in gp_object.data.layers:
        if layer.name not in regions:
            notes.append(f"layer `{layer.name}` is not a region ({', '.join(regions)}): ignored")
            continue
        if layer.hide:
            notes.append(f"layer `{layer.name}` is hidden: ignored")
            continue
        frame = layer.current_frame()
        if frame is None or frame.drawing is None or len(frame.drawing.strokes) == 0:
            notes.append(f"layer `{layer.name}` has no strokes on frame {scene.frame_current}")
            continue
        m = np.array(_layer_matrix(gp_object, layer), dtype=np.float64)
        positions, offsets, cyclic = drawing_arrays(frame.drawing)
        local = to_face_space(face, positions @ m[:3, :3].T + m[:3, 3])
        strokes = []
        for k in range(len(offsets) - 1):
            a, b = offsets[k], offsets[k + 1]
            if b - a < 2:
                notes.append(f"layer `{layer.name}`, stroke {k}: a single point, ignored")
                continue
            if "fov" in camera:
                behind = np.flatnonzero((local[a:b] - eye) @ forward <= 0)
                if len(behind):
                    raise BridgeError(f"layer `{layer.name}`, stroke {k}: point {behind[0]} is behind the camera; draw through the camera")
            strokes.append({"points": sketchface.project(camera, local[a:b]), "closed": bool(cyclic[k])})
        if strokes:
            out[layer.name] = strokes
    if not out:
        raise BridgeError(f"no strokes on a region layer of `{gp_object.name}`: draw on layers named {', '.join(regions)}")
    return out, notes


# ---------------------------------------------------------------- chains


def object_chains(face: bpy.types.Object) -> dict:
    """The chains saved on the face (picked in Edit Mode, or found by rig init)."""
    text = face.get(CHAINS_PROPERTY)
    if not text:
        return {}
    try:
        chains = json.loads(text)
    except ValueError as e:
        raise BridgeError(f"`{face.name}`'s `{CHAINS_PROPERTY}` property is not JSON ({e}): find or pick the chains again")
    return chains if isinstance(chains, dict) else {}


def save_object_chains(face: bpy.types.Object, chains: dict) -> None:
    face[CHAINS_PROPERTY] = json.dumps(chains)


_SCRIPTS: dict = {}


def _script_key(script: str, regions) -> tuple:
    import os

    path = bpy.path.abspath(script)
    stamp = os.stat(path).st_mtime_ns if os.path.isfile(path) else None
    return (path, stamp, tuple(regions))


def rig_script(sketchface, script: str, regions: list[str]) -> dict:
    """`sketchface.rig_script`, kept while the script file is unchanged (it
    loads the script's rig: a warm Sketch must not)."""
    key = _script_key(script, regions)
    if key not in _SCRIPTS:
        _SCRIPTS[key] = sketchface.rig_script(key[0], list(regions))
    return _SCRIPTS[key]


def script_chains(sketchface, script: str, regions: list[str], face: bpy.types.Object) -> dict:
    """A rig script's chains, surfaces and regions, checked to be the face's
    own rig (same vertices and faces)."""
    info = rig_script(sketchface, script, regions)
    me = face.data
    if info["vertex_count"] != len(me.vertices) or info["face_count"] != len(me.polygons):
        raise BridgeError(
            f"the rig script's rig `{info['rig']}` has {info['vertex_count']} vertices and {info['face_count']} faces, "
            f"`{face.name}` {len(me.vertices)} and {len(me.polygons)}: a rig script's chains need the rig's own mesh; "
            "use Find chains (rig init) or pick them instead"
        )
    return info
