"""Run inside Blender (blender -b --factory-startup --python THIS -- ADDON_ZIP
EXAMPLE_DIR SHAPES OUT.json): installs the keysmith add-on from its zip as a
user would, imports the example's source and target, presses the panel's
Retarget for SHAPES, and writes the target's shape keys (glTF axes) and the
operator's result to OUT.json."""
import json
import sys

import numpy

numpy.bool = bool  # Blender 3.4's glTF importer on Debian's numpy 1.24
import addon_utils  # noqa: E402
import bpy  # noqa: E402

addon_zip, example, shapes, out = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.preferences.addon_install(filepath=addon_zip, overwrite=True)
addon_utils.enable("keysmith_blender", default_set=True, handle_error=None)


def import_object(path, name):
    before = set(bpy.data.objects)
    bpy.ops.import_scene.gltf(filepath=path)
    (obj,) = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
    obj.name = name
    return obj


source = import_object(example + "/source.glb", "Source")
target = import_object(example + "/target.glb", "Target")
settings = bpy.context.scene.keysmith
settings.source, settings.target, settings.only = source, target, shapes
result = bpy.ops.keysmith.retarget()
keys = {}
for key in target.data.shape_keys.key_blocks[1:]:
    # Blender's Z-up back to glTF's Y-up: (x, y, z) -> (x, z, -y).
    keys[key.name] = [[p.co.x, p.co.z, -p.co.y] for p in key.data]
with open(out, "w") as f:
    json.dump({"result": sorted(result), "keys": keys}, f)
