# Makes a head whose lips meet (a closed slit: no opening to see, no mouth
# bag) from an OBJ folder of the built-in head (`sketchface convert builtin
# DIR`), as many sculpted heads come: the mouth bag is removed and each
# vertex of the lower lip's edge is moved onto the nearest one of the upper
# lip's, so the lips touch along one line of coincident vertices that
# `jawOpen` parts. Shapes keep their names and deltas. Written without
# rig.json (no landmarks, no groups): a rig sketchface has never seen.
# Usage: python3 close_lips.py IN_DIR OUT_DIR
import json
import os
import sys

src, out = sys.argv[-2], sys.argv[-1]


def read(path):
    vs, fs = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                vs.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                fs.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    return vs, fs


rig = json.load(open(os.path.join(src, "rig.json")))
bag = set(rig["groups"]["mouth_bag"])
neutral, faces = read(os.path.join(src, "neutral.obj"))
# The lip edge: vertices off the bag that share a face with it.
edge = set()
for f in faces:
    if any(v in bag for v in f):
        edge.update(v for v in f if v not in bag)
corners = rig["landmarks"]["mouth"]["corners"]
cy = 0.5 * (neutral[corners[0]][1] + neutral[corners[1]][1])
upper = [v for v in edge if neutral[v][1] >= cy or v in corners]
lower = [v for v in edge if v not in upper]
merge = {}
for v in lower:
    merge[v] = min(upper, key=lambda u: (neutral[u][0] - neutral[v][0]) ** 2 + (neutral[u][1] - neutral[v][1]) ** 2)
keep_faces = [f for f in faces if not any(v in bag for v in f)]
used = sorted({v for f in keep_faces for v in f})
index = {v: k for k, v in enumerate(used)}
os.makedirs(out, exist_ok=True)
shapes = [n for n in rig.get("shapes", []) if os.path.exists(os.path.join(src, n + ".obj"))]
for name in ["neutral"] + shapes:
    vs, _ = read(os.path.join(src, name + ".obj"))
    # The lower lip's edge sits on the upper lip's; each keeps its motion.
    pos = {v: list(vs[v]) for v in used}
    for v, u in merge.items():
        pos[v] = [neutral[u][c] + (vs[v][c] - neutral[v][c]) for c in range(3)]
    with open(os.path.join(out, name + ".obj"), "w") as f:
        for v in used:
            f.write("v %.6f %.6f %.6f\n" % tuple(pos[v]))
        for g in keep_faces:
            f.write("f " + " ".join(str(index[v] + 1) for v in g) + "\n")
print("SKETCHFACE_CLOSED " + json.dumps({"vertices": len(used), "merged": len(merge), "shapes": len(shapes)}))
