# Imports a glTF file with Blender's own importer (bpy) and prints, per mesh object,
# its vertex count, shape keys and world-space bounds (Blender is Z-up,
# metres), as one line starting with SKETCHFACE_JSON. Used by tests/units.rs.
import sys, json
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=sys.argv[1])
out = []
for o in bpy.context.scene.objects:
    if o.type != 'MESH':
        continue
    keys = [k.name for k in o.data.shape_keys.key_blocks] if o.data.shape_keys else []
    ws = [o.matrix_world @ v.co for v in o.data.vertices]
    lo = [min(p[i] for p in ws) for i in range(3)]
    hi = [max(p[i] for p in ws) for i in range(3)]
    out.append({"name": o.name, "vertices": len(o.data.vertices), "shape_keys": keys, "min": lo, "max": hi, "unit_system": bpy.context.scene.unit_settings.system, "scale_length": bpy.context.scene.unit_settings.scale_length})
print("SKETCHFACE_JSON " + json.dumps(out))
