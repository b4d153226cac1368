"""Times SketchFace in Blender (the bpy module, headless) on a five-region
ICT-FaceKit sketch: ICT imported by Blender's OBJ importer, the strokes of
examples/truth-06 drawn on Grease Pencil layers, then Sketch pressed:
cold (the first press: the rig read from the shape keys, prepared, solved),
warm with the same strokes, and warm after a stroke is redrawn (each press
of a redraw moves the mouth stroke by up to a pixel).

    python blender/bench.py --zip blender/dist/sketchface-0.1.0.zip [--ict DIR] [--presses 10] [--parallel]

Run it in a process of its own (it installs the extension into a temporary
Blender user folder).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--zip", required=True)
    ap.add_argument("--ict", default=str(ROOT.parent / "shared" / "data" / "ict-facekit"))
    ap.add_argument("--job", default=str(ROOT / "examples" / "truth-06" / "strokes.svg"))
    ap.add_argument("--presses", type=int, default=10)
    ap.add_argument("--parallel", action="store_true", help="regions in parallel (region_passes: parallel)")
    args = ap.parse_args()
    os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="sketchface-bench-"))
    sys.path.insert(0, str(HERE / "tests"))
    import blender_case as case  # noqa: E402  (imports bpy)
    import bpy
    import numpy as np
    from mathutils import Vector

    case.install(args.zip)
    import sketchface

    face, cam, gp, s, import_ms = case.ict_scene(sketchface, Path(args.ict), args.job)
    s.parallel = args.parallel
    info = sketchface.rig_script("rigs/ict", [])
    depth = 0.5 * (Vector(info["camera"]["eye"]) - Vector(info["camera"]["target"])).length  # where the strokes are drawn

    def press() -> float:
        t = time.perf_counter()
        assert bpy.ops.sketchface.sketch() == {"FINISHED"}, s.status
        return (time.perf_counter() - t) * 1e3

    cold = press()
    same = [press() for _ in range(args.presses)]
    # A redraw: the mouth stroke moved by up to a pixel (in the camera's plane).
    layer = gp.data.layers["mouth"]
    d = layer.current_frame().drawing
    n = d.curve_offsets[len(d.curve_offsets) - 1].value
    pos = np.empty(n * 3, dtype=np.float32)
    d.attributes["position"].data.foreach_get("vector", pos)
    rng = np.random.default_rng(7)
    right = np.array(cam.matrix_world.to_3x3() @ Vector((1, 0, 0)))
    px = depth * 2 * np.tan(0.5 * cam.data.angle_y) / bpy.context.scene.render.resolution_y
    redraw = []
    for _ in range(args.presses):
        moved = pos.reshape(-1, 3) + np.outer(rng.uniform(-1, 1, n), right) * px
        d.attributes["position"].data.foreach_set("vector", moved.astype(np.float32).ravel())
        redraw.append(press())
    out = {
        "import_ict_ms": round(import_ms),
        "cold_ms": round(cold),
        "warm_same_median_ms": round(statistics.median(same)),
        "warm_same_max_ms": round(max(same)),
        "warm_redraw_median_ms": round(statistics.median(redraw)),
        "warm_redraw_max_ms": round(max(redraw)),
        "presses": args.presses,
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
