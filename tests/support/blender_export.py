# Makes a small face rig with Blender's own glTF exporter (bpy), the way a
# studio's file comes out of Blender: a UV sphere "head" (UV seams, so the
# exporter splits vertices) with shape keys, scaled and moved by its object
# transform, and an "eye" sphere without shape keys as a second mesh.
# Usage: python3 blender_export.py OUT.glb
import sys
import bpy

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=0.1, location=(0.0, 0.0, 1.6))
head = bpy.context.active_object
head.name = "head"
head.scale = (0.8, 1.0, 1.2)
head.shape_key_add(name="Basis")
jaw = head.shape_key_add(name="jawOpen", from_mix=False)
for v in jaw.data:
    if v.co.z < -0.02:
        v.co.z -= 0.02 * (-v.co.z / 0.1)
blink = head.shape_key_add(name="eyeBlinkLeft", from_mix=False)
for v in blink.data:
    if v.co.x > 0.02 and v.co.z > 0.02 and v.co.y < -0.05:
        v.co.z -= 0.005
bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, radius=0.012, location=(0.035, -0.085, 1.65))
bpy.context.active_object.name = "eye"
bpy.ops.export_scene.gltf(filepath=sys.argv[-1], export_format='GLB', export_morph=True)
print("SKETCHFACE_EXPORTED", len(head.data.vertices))
