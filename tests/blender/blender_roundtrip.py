"""Run inside Blender (blender -b --factory-startup --python THIS -- IN.glb
OUT.glb SUMMARY.json): imports IN.glb as an artist would, writes what Blender
made of it to SUMMARY.json, and exports the scene with the exporter's
defaults to OUT.glb."""
import json
import sys

import numpy

numpy.bool = bool  # Blender 3.4's glTF importer on Debian's numpy 1.24
import bpy  # noqa: E402

source, exported, summary_path = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=source)
objects = []
for o in bpy.context.scene.objects:
    if o.type != "MESH":
        continue
    me = o.data
    objects.append({
        "object": o.name,
        "mesh": me.name,
        "vertices": len(me.vertices),
        "shape_keys": [k.name for k in me.shape_keys.key_blocks] if me.shape_keys else [],
        "smooth": all(p.use_smooth for p in me.polygons),
        "custom_normals": me.has_custom_normals,
        "location": list(o.matrix_world.translation),
        "scale": list(o.matrix_world.to_scale()),
    })
with open(summary_path, "w") as f:
    json.dump({"objects": objects}, f, indent=1)
bpy.ops.export_scene.gltf(filepath=exported)
