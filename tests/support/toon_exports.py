# Exports the toon head (the glb `sketchface convert toon toon.glb` writes,
# one primitive) as VRoid Studio and UniVRM write avatars:
#
# * OUT/toon_vrm0.vrm: VRM 0.x. Facing -Z (the head turned 180 degrees
#   about +Y in its vertex data, as UniVRM 0.x writes Unity's forward);
#   the face one mesh with a primitive per part (`N00_000_00_Face_00_SKIN`,
#   `..._FaceEyeline_00_FACE`, ..., `..._EyeIris_00_EYE`), every primitive
#   carrying every target (zeros where a target leaves it), the names in
#   each primitive's extras.targetNames; the hair a mesh of its own; the
#   extension's blend-shape groups binding the Fcl_ presets (a, i, u, e, o,
#   blink, blink_l, blink_r, joy, angry, sorrow, and custom groups for the
#   surprised preset and the toggles), weights 0-100.
# * OUT/toon_vrm1.vrm: VRM 1.0. Facing +Z, the same meshes, the
#   VRMC_vrm expressions (aa, ih, ou, ee, oh, blink, blinkLeft, blinkRight,
#   happy, angry, sad, surprised presets; custom toggles), weights 0-1.
#
# The vertex order stays the rig's: primitives in part order, the hair last.
# Usage: python3 toon_exports.py IN.glb PARTS.json OUT_DIR
import json
import os
import struct
import sys

src, parts_path, out_dir = sys.argv[-3], sys.argv[-2], sys.argv[-1]

data = open(src, "rb").read()
jlen = struct.unpack("<I", data[12:16])[0]
gltf = json.loads(data[20:20 + jlen])
bin_chunk = data[20 + jlen + 8:]


def view_bytes(index):
    v = gltf["bufferViews"][index]
    off = v.get("byteOffset", 0)
    return bin_chunk[off:off + v["byteLength"]]


def read_vec3(acc_index):
    a = gltf["accessors"][acc_index]
    n = a["count"]
    out = [[0.0, 0.0, 0.0] for _ in range(n)]
    if "bufferView" in a:
        raw = view_bytes(a["bufferView"])[a.get("byteOffset", 0):]
        vals = struct.unpack("<%df" % (3 * n), raw[:12 * n])
        out = [list(vals[3 * i:3 * i + 3]) for i in range(n)]
    sp = a.get("sparse")
    if sp:
        k = sp["count"]
        ict = sp["indices"]["componentType"]
        fmt, size = {5121: ("B", 1), 5123: ("H", 2), 5125: ("I", 4)}[ict]
        iraw = view_bytes(sp["indices"]["bufferView"])[sp["indices"].get("byteOffset", 0):]
        idx = struct.unpack("<%d%s" % (k, fmt), iraw[:size * k])
        vraw = view_bytes(sp["values"]["bufferView"])[sp["values"].get("byteOffset", 0):]
        vals = struct.unpack("<%df" % (3 * k), vraw[:12 * k])
        for j, i in enumerate(idx):
            out[i] = list(vals[3 * j:3 * j + 3])
    return out


mesh = gltf["meshes"][0]
prim = mesh["primitives"][0]
names = mesh["extras"]["targetNames"]
positions = read_vec3(prim["attributes"]["POSITION"])
ia = gltf["accessors"][prim["indices"]]
iraw = view_bytes(ia["bufferView"])[ia.get("byteOffset", 0):]
fmt, size = {5121: ("B", 1), 5123: ("H", 2), 5125: ("I", 4)}[ia["componentType"]]
indices = struct.unpack("<%d%s" % (ia["count"], fmt), iraw[:size * ia["count"]])
targets = [read_vec3(t["POSITION"]) for t in prim["targets"]]
parts = json.load(open(parts_path))["meshes"]

KIND = {"Face": "SKIN", "FaceEyeline": "FACE", "FaceEyelash": "FACE", "FaceBrow": "FACE", "FaceMouth": "FACE",
        "EyeWhite": "EYE", "EyeIris": "EYE", "EyeHighlight": "EYE", "Hair": "HAIR"}


def build(turn):
    """The new document and its binary: a mesh per Face/Hair, a primitive per part."""
    sign = -1.0 if turn else 1.0
    blob = bytearray()
    accessors, views = [], []

    def add_view(raw, target=None):
        while len(blob) % 4:
            blob.append(0)
        v = {"buffer": 0, "byteOffset": len(blob), "byteLength": len(raw)}
        if target:
            v["target"] = target
        blob.extend(raw)
        views.append(v)
        return len(views) - 1

    def add_vec3(vals, zero_ok=False):
        if zero_ok and all(c == 0.0 for p in vals for c in p):
            accessors.append({"componentType": 5126, "count": len(vals), "type": "VEC3", "min": [0.0] * 3, "max": [0.0] * 3})
            return len(accessors) - 1
        raw = struct.pack("<%df" % (3 * len(vals)), *[c for p in vals for c in p])
        lo = [min(p[c] for p in vals) for c in range(3)]
        hi = [max(p[c] for p in vals) for c in range(3)]
        accessors.append({"bufferView": add_view(raw, 34962), "componentType": 5126, "count": len(vals), "type": "VEC3", "min": lo, "max": hi})
        return len(accessors) - 1

    def turned(p):
        return [sign * p[0], p[1], sign * p[2]]

    tris = [indices[3 * k:3 * k + 3] for k in range(len(indices) // 3)]
    meshes, materials = [], []
    face_prims, hair_prims = [], []
    for part in parts:
        first, count, name = part["first"], part["count"], part["name"]
        mine = [[i - first for i in t] for t in tris if first <= t[0] < first + count]
        pos = [turned(positions[v]) for v in range(first, first + count)]
        pa = add_vec3(pos)
        flat = [i for t in mine for i in t]
        ix = add_view(struct.pack("<%dI" % len(flat), *flat), 34963)
        accessors.append({"bufferView": ix, "componentType": 5125, "count": len(flat), "type": "SCALAR"})
        materials.append({"name": "N00_000_00_%s_00_%s" % (name, KIND.get(name, "FACE")), "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1]}})
        p = {"attributes": {"POSITION": pa}, "indices": len(accessors) - 1, "material": len(materials) - 1}
        if name == "Hair":
            hair_prims.append(p)
        else:
            p["targets"] = [{"POSITION": add_vec3([turned(t[v]) for v in range(first, first + count)], zero_ok=True)} for t in targets]
            p["extras"] = {"targetNames": names}
            face_prims.append(p)
    meshes.append({"name": "Face", "primitives": face_prims})
    meshes.append({"name": "Hair", "primitives": hair_prims})
    doc = {
        "asset": {"version": "2.0", "generator": "sketchface tests (toon_exports.py)"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"name": "Face", "mesh": 0}, {"name": "Hair", "mesh": 1}],
        "meshes": meshes,
        "materials": materials,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob)}],
    }
    return doc, bytes(blob)


def write(path, doc, blob):
    js = json.dumps(doc).encode()
    while len(js) % 4:
        js += b" "
    while len(blob) % 4:
        blob += b"\0"
    body = struct.pack("<I", len(js)) + b"JSON" + js + struct.pack("<I", len(blob)) + b"BIN\0" + blob
    tmp = path + ".tmp"
    open(tmp, "wb").write(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
    os.replace(tmp, path)


idx = {n: k for k, n in enumerate(names)}


def binds_of(*candidates):
    """The first candidate bind list whose targets all exist (the toon's
    Fcl_ presets, else the low-poly head's own VRM-named shapes)."""
    for c in candidates:
        if all(t in idx for t, _ in c):
            return c
    return None


# VRM 0.x: presets binding VRoid's Fcl_ shapes (or the shapes of those
# names), and custom groups.
groups0 = []
for name, preset, fcl in [
    ("A", "a", [("Fcl_MTH_A", 100)]), ("I", "i", [("Fcl_MTH_I", 100)]), ("U", "u", [("Fcl_MTH_U", 100)]),
    ("E", "e", [("Fcl_MTH_E", 100)]), ("O", "o", [("Fcl_MTH_O", 100)]),
    ("Blink", "blink", [("Fcl_EYE_Close", 100)]), ("Blink_L", "blink_l", [("Fcl_EYE_Close_L", 100)]),
    ("Blink_R", "blink_r", [("Fcl_EYE_Close_R", 100)]), ("Joy", "joy", [("Fcl_ALL_Joy", 100)]),
    ("Angry", "angry", [("Fcl_ALL_Angry", 100)]), ("Sorrow", "sorrow", [("Fcl_BRW_Sorrow", 100), ("mouthFrownLeft", 60), ("mouthFrownRight", 60)]),
    ("Fun", "fun", None),
    ("Surprised", "unknown", [("Fcl_ALL_Surprised", 100)]),
    ("HideHairBalls", "unknown", [("HideHairBalls", 100)]), ("HideBlush", "unknown", [("HideBlush", 100)]),
    ("HdieEarRings", "unknown", [("HdieEarRings", 100)]),
]:
    b = binds_of(*([fcl] if fcl else []), [(preset, 100)])
    if b:
        groups0.append((name, preset, b))
groups0.append(("Neutral", "neutral", []))
doc, blob = build(turn=True)
doc["extensionsUsed"] = ["VRM"]
doc["extensions"] = {"VRM": {
    "exporterVersion": "sketchface-test", "specVersion": "0.0",
    "meta": {"title": "toon", "version": "1", "author": "sketchface tests", "allowedUserName": "Everyone", "licenseName": "CC0"},
    "blendShapeMaster": {"blendShapeGroups": [
        {"name": n, "presetName": p, "binds": [{"mesh": 0, "index": idx[t], "weight": w} for t, w in b], "materialValues": [], "isBinary": False}
        for n, p, b in groups0
    ]},
}}
write(os.path.join(out_dir, "toon_vrm0.vrm"), doc, blob)

# VRM 1.0: expressions, facing +Z.
preset1, custom1 = {}, {}
for key, fcl, vrm0 in [
    ("aa", [("Fcl_MTH_A", 1.0)], "a"), ("ih", [("Fcl_MTH_I", 1.0)], "i"), ("ou", [("Fcl_MTH_U", 1.0)], "u"),
    ("ee", [("Fcl_MTH_E", 1.0)], "e"), ("oh", [("Fcl_MTH_O", 1.0)], "o"), ("blink", [("Fcl_EYE_Close", 1.0)], "blink"),
    ("blinkLeft", [("Fcl_EYE_Close_L", 1.0)], "blink_l"), ("blinkRight", [("Fcl_EYE_Close_R", 1.0)], "blink_r"),
    ("happy", [("Fcl_ALL_Joy", 1.0)], "joy"), ("angry", [("Fcl_ALL_Angry", 1.0)], "angry"),
    ("sad", [("Fcl_BRW_Sorrow", 1.0), ("mouthFrownLeft", 0.6), ("mouthFrownRight", 0.6)], "sorrow"),
    ("relaxed", None, "fun"), ("surprised", [("Fcl_ALL_Surprised", 1.0)], None),
]:
    b = binds_of(*([fcl] if fcl else []), *([[(vrm0, 1.0)]] if vrm0 else []))
    if b:
        preset1[key] = b
preset1["neutral"] = []
for key in ["HideHairBalls", "HideBlush", "HdieEarRings"]:
    if key in idx:
        custom1[key] = [(key, 1.0)]
doc, blob = build(turn=False)
doc["extensionsUsed"] = ["VRMC_vrm"]


def expr(binds):
    return {"morphTargetBinds": [{"node": 0, "index": idx[t], "weight": w} for t, w in binds], "isBinary": False}


doc["extensions"] = {"VRMC_vrm": {
    "specVersion": "1.0", "meta": {"name": "toon", "version": "1", "authors": ["sketchface tests"], "licenseUrl": "https://vrm.dev/licenses/1.0/"},
    "humanoid": {"humanBones": {}},
    "expressions": {"preset": {k: expr(v) for k, v in preset1.items()}, "custom": {k: expr(v) for k, v in custom1.items()}},
}}
write(os.path.join(out_dir, "toon_vrm1.vrm"), doc, blob)
print("SKETCHFACE_EXPORTS toon_vrm0.vrm toon_vrm1.vrm")
