# Turns a glb avatar (tests/support/blender_avatar.py's) into a VRM 0.x
# file as VRoid/UniVRM write one: facing -Z, the head's targets under VRoid's Fcl_
# names, kept in the primitive's extras.targetNames (not the mesh's), and
# the VRM extension's blend-shape groups binding them (presets a i u e o,
# blink, blink_l, blink_r, joy, angry, and a custom Surprised), weights
# 0-100. Prints SKETCHFACE_NAMES: each ARKit name -> the name a VRM reader
# gives its target (the preset of a group binding it alone, else Fcl_).
# Usage: python3 make_vrm.py IN.glb OUT.vrm
import json
import struct
import sys

src, out = sys.argv[-2], sys.argv[-1]
FCL = {
    "browDownLeft": "Fcl_BRW_Angry_L", "browDownRight": "Fcl_BRW_Angry_R",
    "browOuterUpLeft": "Fcl_BRW_Surprised_L", "browOuterUpRight": "Fcl_BRW_Surprised_R",
    "eyeBlinkLeft": "Fcl_EYE_Close_L", "eyeBlinkRight": "Fcl_EYE_Close_R",
    "eyeWideLeft": "Fcl_EYE_Surprised_L", "eyeWideRight": "Fcl_EYE_Surprised_R",
    "jawOpen": "Fcl_MTH_Down", "mouthFrownLeft": "Fcl_MTH_Sorrow_L", "mouthFrownRight": "Fcl_MTH_Sorrow_R",
    "mouthPucker": "Fcl_MTH_U", "mouthSmileLeft": "Fcl_MTH_Joy_L", "mouthSmileRight": "Fcl_MTH_Joy_R",
    "mouthStretch": "Fcl_MTH_Large", "viseme_aa": "Fcl_MTH_A", "viseme_O": "Fcl_MTH_O", "viseme_PP": "Fcl_MTH_PP",
    "viseme_I": "Fcl_MTH_I", "viseme_SS": "Fcl_MTH_E",
}

data = open(src, "rb").read()
jlen = struct.unpack("<I", data[12:16])[0]
gltf = json.loads(data[20:20 + jlen])
rest = data[20 + jlen:]

head = next(i for i, m in enumerate(gltf["meshes"]) if m.get("name") == "Head")
mesh = gltf["meshes"][head]
names = [FCL.get(n, n) for n in mesh["extras"]["targetNames"]]
del mesh["extras"]["targetNames"]
for p in mesh["primitives"]:
    p.setdefault("extras", {})["targetNames"] = names
idx = {n: k for k, n in enumerate(names)}


def bind(*pairs):
    return [{"mesh": head, "index": idx[n], "weight": w} for n, w in pairs]


groups = [
    {"name": "A", "presetName": "a", "binds": bind(("Fcl_MTH_A", 100))},
    {"name": "I", "presetName": "i", "binds": bind(("Fcl_MTH_I", 100))},
    {"name": "U", "presetName": "u", "binds": bind(("Fcl_MTH_U", 100))},
    {"name": "E", "presetName": "e", "binds": bind(("Fcl_MTH_E", 100))},
    {"name": "O", "presetName": "o", "binds": bind(("Fcl_MTH_O", 100))},
    {"name": "Blink", "presetName": "blink", "binds": bind(("Fcl_EYE_Close_L", 100), ("Fcl_EYE_Close_R", 100))},
    {"name": "Blink_L", "presetName": "blink_l", "binds": bind(("Fcl_EYE_Close_L", 100))},
    {"name": "Blink_R", "presetName": "blink_r", "binds": bind(("Fcl_EYE_Close_R", 100))},
    {"name": "Joy", "presetName": "joy", "binds": bind(("Fcl_MTH_Joy_L", 100), ("Fcl_MTH_Joy_R", 100))},
    {"name": "Angry", "presetName": "angry", "binds": bind(("Fcl_BRW_Angry_L", 100), ("Fcl_BRW_Angry_R", 100))},
    {"name": "Surprised", "presetName": "unknown",
     "binds": bind(("Fcl_BRW_Surprised_L", 100), ("Fcl_BRW_Surprised_R", 100), ("Fcl_EYE_Surprised_L", 100), ("Fcl_EYE_Surprised_R", 100))},
    {"name": "Neutral", "presetName": "neutral", "binds": []},
]
for g in groups:
    g.update({"materialValues": [], "isBinary": False})
gltf.setdefault("extensionsUsed", []).append("VRM")
# UniVRM 0.x writes the model facing -Z (Unity's forward): the avatar,
# modelled facing +Z, is turned 180 degrees about +Y under a new root.
scene = gltf["scenes"][gltf.get("scene", 0)]
gltf["nodes"].append({"name": "VRM0 forward", "rotation": [0.0, 1.0, 0.0, 0.0], "children": scene["nodes"]})
scene["nodes"] = [len(gltf["nodes"]) - 1]
gltf.setdefault("extensions", {})["VRM"] = {
    "exporterVersion": "sketchface-test", "specVersion": "0.0",
    "meta": {"title": "test avatar", "version": "1", "author": "sketchface tests", "allowedUserName": "Everyone", "licenseName": "CC0"},
    "blendShapeMaster": {"blendShapeGroups": groups},
}
js = json.dumps(gltf).encode()
while len(js) % 4:
    js += b" "
body = struct.pack("<I", len(js)) + b"JSON" + js + rest
open(out, "wb").write(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
# The names a reader gives: a group binding one target at full weight
# names it by its preset.
final = {}
for arkit, fcl in FCL.items():
    alone = [g["presetName"] for g in groups if len(g["binds"]) == 1 and g["binds"][0]["index"] == idx[fcl] and g["binds"][0]["weight"] == 100]
    final[arkit] = alone[0] if alone else fcl
print("SKETCHFACE_NAMES " + json.dumps(final))
