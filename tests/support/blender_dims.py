# Imports a glTF file with Blender's own importer (bpy) and prints, per mesh object,
# its vertex count, shape keys and world-space bounds (Blender is Z-up,
# metres), whether an armature deforms it, its material count, and the
# largest world-space motion of each shape key at weight 1 (at rest), as one line starting with SKETCHFACE_JSON.
# Used by tests/units.rs and tests/rigs_as_shipped.rs.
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
    motion = {}
    if o.data.shape_keys:
        # At rest the armature deforms nothing: a key's world motion is its
        # mesh-space offset through the object's world matrix.
        basis = o.data.shape_keys.reference_key
        lin = o.matrix_world.to_3x3()
        for k in o.data.shape_keys.key_blocks:
            if k == basis:
                continue
            motion[k.name] = max((lin @ (a.co - b.co)).length for a, b in zip(k.data, basis.data))
    armature = any(m.type == 'ARMATURE' and m.object is not None for m in o.modifiers)
    out.append({"name": o.name, "vertices": len(o.data.vertices), "shape_keys": keys, "min": lo, "max": hi,
                "unit_system": bpy.context.scene.unit_settings.system, "scale_length": bpy.context.scene.unit_settings.scale_length,
                "armature": armature, "materials": len(o.data.materials), "motion": motion})
print("SKETCHFACE_JSON " + json.dumps(out))
