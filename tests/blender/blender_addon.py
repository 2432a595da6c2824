"""Run inside Blender (blender -b --factory-startup --python THIS -- ADDON_ZIP
EXAMPLE_DIR SHAPES OUT.json): installs the keysmith add-on from its zip as a
user would, imports the example's source and target, presses the panel's
Retarget for SHAPES, and writes the target's shape keys (glTF axes) and the
operator's result to OUT.json; then what the add-on says of a target with a
loose vertex, and of a result applied to an object with other faces."""
import json
import sys

import numpy

numpy.bool = bool  # Blender 3.4's glTF importer on Debian's numpy 1.24
import addon_utils  # noqa: E402
import bmesh  # noqa: E402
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
import keysmith_blender  # noqa: E402

engine = keysmith_blender.last_engine
keys = {}
for key in target.data.shape_keys.key_blocks[1:]:
    # Blender's Z-up back to glTF's Y-up: (x, y, z) -> (x, z, -y).
    keys[key.name] = [[p.co.x, p.co.z, -p.co.y] for p in key.data]


def edited_copy(obj, name, edit):
    """A copy of `obj` (its own mesh) with `edit(bm)` applied through bmesh."""
    copy = obj.copy()
    copy.data = obj.data.copy()
    copy.name = name
    bpy.context.collection.objects.link(copy)
    bm = bmesh.new()
    bm.from_mesh(copy.data)
    edit(bm)
    bm.to_mesh(copy.data)
    bm.free()
    return copy


# A target with a loose vertex at the origin: refused before keysmith runs.
settings.target = edited_copy(target, "Loose", lambda bm: bm.verts.new((0.0, 0.0, 0.0)))
try:
    loose = [sorted(bpy.ops.keysmith.retarget()), ""]
except RuntimeError as e:  # an operator's ERROR report, raised in background mode
    loose = [["CANCELLED"], str(e)]
# A result onto an object with the same vertices and one face fewer: refused, naming it.

holed = edited_copy(target, "Holed",
                    lambda bm: bmesh.ops.delete(bm, geom=[list(bm.faces)[0]], context="FACES_ONLY"))
try:
    keysmith_blender.apply_result(example + "/target.glb", holed)
    faces = ""
except keysmith_blender.MismatchError as e:
    faces = str(e)
with open(out, "w") as f:
    json.dump({"result": sorted(result), "engine": engine, "keys": keys, "loose": loose, "faces": faces}, f)
