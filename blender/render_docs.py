"""Renders README's Blender figure with the bpy module (headless, Workbench):
ICT-FaceKit imported by Blender's OBJ importer, the strokes of
examples/truth-06 on Grease Pencil layers seen through the camera (left),
the face with the shape key Sketch made (middle), and both (right).

    python blender/render_docs.py --zip blender/dist/sketchface-0.1.0.zip --out docs/blender-sketch.png

Blender's own UI (the SketchFace tab) cannot be drawn by the bpy module,
which has no windows; this is a render through the camera the strokes are
drawn through.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--zip", required=True)
    ap.add_argument("--ict", default=str(ROOT.parent / "shared" / "data" / "ict-facekit"))
    ap.add_argument("--strokes", default=str(ROOT / "examples" / "truth-06" / "strokes.svg"))
    ap.add_argument("--out", default=str(ROOT / "docs" / "blender-sketch.png"))
    ap.add_argument("--size", type=int, default=512)
    args = ap.parse_args()
    os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="sketchface-render-"))
    sys.path.insert(0, str(HERE / "tests"))
    import blender_case as case  # noqa: E402  (imports bpy)
    import bpy
    import numpy as np
    from mathutils import Vector

    case.install(args.zip)
    import sketchface

    info = sketchface.rig_script("rigs/ict", [])
    face, cam, gp, s, _ = case.ict_scene(sketchface, Path(args.ict), args.strokes)
    depth = 0.5 * (Vector(info["camera"]["eye"]) - Vector(info["camera"]["target"])).length
    gp.data.layers.remove(gp.data.layers["notes"])
    mat = bpy.data.materials.new("stroke")
    bpy.data.materials.create_gpencil_data(mat)
    mat.grease_pencil.color = (1.0, 0.45, 0.0, 1.0)
    gp.data.materials.append(mat)
    for layer in gp.data.layers:
        d = layer.current_frame().drawing
        radius = d.attributes.get("radius") or d.attributes.new("radius", "FLOAT", "POINT")
        radius.data.foreach_set("value", np.full(len(radius.data), 0.06 * depth / 35.0, dtype=np.float32))
    assert bpy.ops.sketchface.sketch() == {"FINISHED"}, s.status

    scene = bpy.context.scene
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "STUDIO"
    scene.display.shading.color_type = "SINGLE"
    scene.display.shading.single_color = (0.85, 0.72, 0.64)
    scene.render.resolution_x = scene.render.resolution_y = info["camera"]["width"]
    scene.render.resolution_percentage = int(100 * args.size / info["camera"]["width"])
    face.data.polygons.foreach_set("use_smooth", np.ones(len(face.data.polygons), dtype=bool))
    face.data.update()
    keys = face.data.shape_keys.key_blocks
    shots = []
    for name, show_gp, value in [("strokes", True, 0.0), ("sketch", False, 1.0), ("both", True, 1.0)]:
        keys["sketch"].value = value
        keys["sketch_f1"].value = 0.0
        gp.hide_render = not show_gp
        bpy.context.view_layer.update()
        path = Path(tempfile.mkdtemp()) / f"{name}.png"
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(str(path))
        px = np.array(img.pixels[:], dtype=np.float32).reshape(img.size[1], img.size[0], 4)
        shots.append(px)
    # The strokes over the result, as a check of the fit, on the right.
    gap = np.ones((shots[0].shape[0], 8, 4), np.float32)
    both = np.concatenate([shots[0], gap, shots[1], gap, shots[2]], axis=1)
    out = bpy.data.images.new("figure", both.shape[1], both.shape[0], alpha=True)
    out.pixels.foreach_set(both.ravel())
    out.filepath_raw = args.out
    out.file_format = "PNG"
    out.save()
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
