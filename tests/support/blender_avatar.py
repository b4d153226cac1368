# Makes a full-body avatar the way a studio's DCC exports one, with
# Blender's own glTF exporter (bpy, PyPI): the built-in head (an OBJ folder
# written by `sketchface convert builtin DIR`, vertex order kept) with its
# shapes under ARKit names plus five visemes that are blends of them, a body
# (torso and neck, no shapes), a hair cap with a `hide_hair` shape that
# shrinks it away, two eyeballs, all skinned to an armature whose object is
# scaled 0.01 (the head is modelled in centimetres: the skin folds the scale
# in, as Mixamo-style and VRoid exports do).
#
# Usage: python3 blender_avatar.py OBJ_DIR OUT.glb [--sculpted]
import json
import math
import os
import sys

import bpy

args = [a for a in sys.argv[1:] if a != "--sculpted"]
src, out = args[-2], args[-1]

ARKIT = {
    "jawOpen": "jawOpen",
    "mouthSmile_L": "mouthSmileLeft",
    "mouthSmile_R": "mouthSmileRight",
    "mouthFrown_L": "mouthFrownLeft",
    "mouthFrown_R": "mouthFrownRight",
    "mouthPucker": "mouthPucker",
    "mouthWide": "mouthStretch",
    "eyeBlink_L": "eyeBlinkLeft",
    "eyeBlink_R": "eyeBlinkRight",
    "eyeWide_L": "eyeWideLeft",
    "eyeWide_R": "eyeWideRight",
    "browUp_L": "browOuterUpLeft",
    "browUp_R": "browOuterUpRight",
    "browDown_L": "browDownLeft",
    "browDown_R": "browDownRight",
}
# Visemes as Oculus/ReadyPlayerMe name them, each a blend of the shapes above.
VISEMES = {
    "viseme_aa": {"jawOpen": 0.7, "mouthStretch": 0.2},
    "viseme_O": {"jawOpen": 0.4, "mouthPucker": 0.8},
    "viseme_PP": {"mouthPucker": 0.5, "mouthFrownLeft": 0.2, "mouthFrownRight": 0.2},
    "viseme_I": {"mouthSmileLeft": 0.5, "mouthSmileRight": 0.5, "jawOpen": 0.15},
    "viseme_SS": {"mouthStretch": 0.5, "mouthSmileLeft": 0.3, "mouthSmileRight": 0.3},
}


def read_obj(path):
    vs, fs = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                vs.append(tuple(float(x) for x in line.split()[1:4]))
            elif line.startswith("f "):
                fs.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    return vs, fs


def to_blender(p):
    # glTF (x, y, z), +Y up  ->  Blender (x, -z, y), +Z up.
    return (p[0], -p[2], p[1])


bpy.ops.wm.read_factory_settings(use_empty=True)
neutral, faces = read_obj(os.path.join(src, "neutral.obj"))
me = bpy.data.meshes.new("Head")
me.from_pydata([to_blender(p) for p in neutral], [], faces)
me.shade_smooth()
me.update()
head = bpy.data.objects.new("Head", me)
bpy.context.collection.objects.link(head)
head.shape_key_add(name="Basis", from_mix=False)
deltas = {}
for name in sorted(os.listdir(src)):
    stem = name[:-4]
    if not name.endswith(".obj") or stem == "neutral" or stem not in ARKIT:
        continue
    vs, _ = read_obj(os.path.join(src, name))
    k = head.shape_key_add(name=ARKIT[stem], from_mix=False)
    for i, p in enumerate(vs):
        k.data[i].co = to_blender(p)
    deltas[ARKIT[stem]] = [(b[0] - a[0], b[1] - a[1], b[2] - a[2]) for a, b in zip(neutral, vs)]
# --sculpted: visemes sculpted from the ARKit shapes, as
# a web avatar's are, not exact blends: each also pushes the lips forward by
# 0.6 of how far its blend moves them (a least-squares residual of about
# half), and a sixth, viseme_CH, smiles with a little jaw.
sculpted = "--sculpted" in sys.argv
if sculpted:
    VISEMES["viseme_CH"] = {"mouthSmileLeft": 0.5, "mouthSmileRight": 0.5, "jawOpen": 0.3}
for vname, mix in VISEMES.items():
    k = head.shape_key_add(name=vname, from_mix=False)
    for i, p in enumerate(neutral):
        q = list(p)
        for s, w in mix.items():
            d = deltas[s][i]
            q = [q[c] + w * d[c] for c in range(3)]
        if sculpted:
            moved = sum((q[c] - p[c]) ** 2 for c in range(3)) ** 0.5
            q[2] += 0.6 * moved
        k.data[i].co = to_blender(q)

# Extent of the head (glTF frame, cm).
ys = [p[1] for p in neutral]
zs = [p[2] for p in neutral]
xs = [p[0] for p in neutral]
top, bottom = max(ys), min(ys)
width = max(xs) - min(xs)
cz = 0.5 * (max(zs) + min(zs))


def add_mesh(name, verts, faces):
    m = bpy.data.meshes.new(name)
    m.from_pydata([to_blender(p) for p in verts], [], faces)
    m.update()
    o = bpy.data.objects.new(name, m)
    bpy.context.collection.objects.link(o)
    return o


def sphere(cx, cy, cz_, r, seg=16, rings=8, squash=1.0):
    vs = [(cx, cy + r * squash, cz_)]
    for i in range(1, rings):
        t = math.pi * i / rings
        for j in range(seg):
            f = 2 * math.pi * j / seg
            vs.append((cx + r * math.sin(t) * math.cos(f), cy + r * squash * math.cos(t), cz_ + r * math.sin(t) * math.sin(f)))
    vs.append((cx, cy - r * squash, cz_))
    fs = []
    for j in range(seg):
        fs.append([0, 1 + (j + 1) % seg, 1 + j])
    for i in range(rings - 2):
        for j in range(seg):
            a, b = 1 + i * seg + j, 1 + i * seg + (j + 1) % seg
            fs.append([a, b, b + seg, a + seg])
    last = len(vs) - 1
    for j in range(seg):
        a, b = 1 + (rings - 2) * seg + j, 1 + (rings - 2) * seg + (j + 1) % seg
        fs.append([a, b, last])
    return vs, fs


def cylinder(cx, y0, y1, cz_, r, seg=24):
    vs = []
    for y in (y0, y1):
        for j in range(seg):
            f = 2 * math.pi * j / seg
            vs.append((cx + r * math.cos(f), y, cz_ + r * math.sin(f)))
    fs = [[j, (j + 1) % seg, seg + (j + 1) % seg, seg + j] for j in range(seg)]
    fs.append(list(range(seg))[::-1])
    fs.append(list(range(seg, 2 * seg)))
    return vs, fs


# Neck and torso below the head: a body with no shapes.
nv, nf = cylinder(0.0, bottom - 12.0, bottom + 4.0, cz - 2.0, 0.22 * width)
tv, tf = cylinder(0.0, bottom - 70.0, bottom - 12.0, cz - 2.0, 0.8 * width)
body = add_mesh("Body", nv + tv, nf + [[i + len(nv) for i in f] for f in tf])
# A hair cap over the crown, with a shape that shrinks it away (as VRoid's
# "hide hair" does): 20 cm of motion that is not the face's.
hv, hf = sphere(0.0, top - 0.25 * width, cz - 2.0, 0.56 * width, squash=0.75)
hv = [p for p in hv]
hair = add_mesh("Hair", hv, hf)
hair.shape_key_add(name="Basis", from_mix=False)
hide = hair.shape_key_add(name="hide_hair", from_mix=False)
c = (0.0, top - 0.25 * width, cz - 2.0)
for i, p in enumerate(hv):
    hide.data[i].co = to_blender(tuple(c[k] + 0.02 * (p[k] - c[k]) for k in range(3)))
eyes = []
for side in (1.0, -1.0):
    ev, ef = sphere(side * 0.2 * width, 0.5 * (top + bottom) + 0.1 * (top - bottom), cz - 3.0, 1.2)
    eyes.append(add_mesh("Eye_" + ("L" if side > 0 else "R"), ev, ef))

# The armature, its object scaled 0.01: centimetres in, metres drawn.
arm_data = bpy.data.armatures.new("Armature")
arm = bpy.data.objects.new("Armature", arm_data)
bpy.context.collection.objects.link(arm)
bpy.context.view_layer.objects.active = arm
bpy.ops.object.mode_set(mode="EDIT")
bones = {}
for name, a, b, parent in [
    ("Hips", (0, bottom - 70.0, cz), (0, bottom - 40.0, cz), None),
    ("Spine", (0, bottom - 40.0, cz), (0, bottom - 12.0, cz), "Hips"),
    ("Neck", (0, bottom - 12.0, cz), (0, bottom + 2.0, cz), "Spine"),
    ("Head", (0, bottom + 2.0, cz), (0, top, cz), "Neck"),
]:
    eb = arm_data.edit_bones.new(name)
    eb.head = to_blender(a)
    eb.tail = to_blender(b)
    if parent:
        eb.parent = arm_data.edit_bones[parent]
    bones[name] = eb
bpy.ops.object.mode_set(mode="OBJECT")
for obj, bone in [(head, "Head"), (hair, "Head"), (eyes[0], "Head"), (eyes[1], "Head"), (body, "Spine")]:
    g = obj.vertex_groups.new(name=bone)
    g.add(list(range(len(obj.data.vertices))), 1.0, "REPLACE")
    if obj is body:
        # The neck follows the head a little: two joints per vertex.
        ng = obj.vertex_groups.new(name="Neck")
        ng.add(list(range(len(nv))), 0.5, "REPLACE")
    obj.parent = arm
    mod = obj.modifiers.new("Armature", "ARMATURE")
    mod.object = arm
arm.scale = (0.01, 0.01, 0.01)
bpy.context.view_layer.update()
bpy.ops.export_scene.gltf(filepath=out, export_format="GLB", export_morph=True, export_skins=True, export_animations=False)
print("SKETCHFACE_EXPORTED", json.dumps({"head": len(head.data.vertices), "shapes": len(head.data.shape_keys.key_blocks) - 1}))
