"""keysmith for Blender: retarget a source face's shape keys onto a target
character from inside Blender.

Pick the source object (the face with many shape keys) and the target object
(the new character, with the few shape keys an artist sculpted as examples)
in the keysmith panel of the 3D view's sidebar, optionally the examples to use
and a markers file (for characters of different topology), and press
Retarget (or Transfer, for plain deformation transfer). When the keysmith
Python module imports (Debian's package installs it where Blender's Python
finds it; or PYTHONPATH), the add-on hands both objects' vertices, triangles
and shape keys to it as numpy arrays, in world coordinates, and writes the
result back, all in-process. Otherwise it exports both objects as GLB files,
runs the keysmith command line on them, shows its progress in the status bar,
and imports the result. Either way the result comes back as shape keys on the
target object, vertex by vertex by index (named as keysmith names them; an
existing key of that name is replaced). keysmith's errors are shown as
Blender reports; an object with loose vertices, or a result that does not fit
the target's vertices and faces, is refused with a report naming the object.

The keysmith program is the one set in the add-on's preferences, else
$KEYSMITH, else `keysmith` on PATH. Install: Edit > Preferences > Add-ons > Install..., and pick the
zip that `bash clients/blender/make_zip.sh` writes."""

bl_info = {
    "name": "keysmith",
    "author": "keysmith",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > keysmith",
    "description": "Character-specific facial shape keys by example-based retargeting (keysmith)",
    "category": "Animation",
}

import os
import re
import shutil
import subprocess
import tempfile

import bpy
from bpy.props import BoolProperty, EnumProperty, PointerProperty, StringProperty

_PROGRESS = re.compile(r"(\d+)/(\d+) shapes")


def _is_mesh(_self, obj):
    return obj.type == "MESH"


class KeysmithPreferences(bpy.types.AddonPreferences):
    bl_idname = __name__
    executable: StringProperty(
        name="keysmith program",
        description="Path of the keysmith executable; empty: `keysmith` on PATH",
        subtype="FILE_PATH",
        default="",
    )

    def draw(self, _context):
        self.layout.prop(self, "executable")


class KeysmithSettings(bpy.types.PropertyGroup):
    source: PointerProperty(name="Source", type=bpy.types.Object, poll=_is_mesh,
                            description="The face whose shape keys are retargeted")
    target: PointerProperty(name="Target", type=bpy.types.Object, poll=_is_mesh,
                            description="The character that receives them; its own shape keys are the examples")
    examples: StringProperty(name="Examples", default="",
                             description="Target shape keys to use as examples, comma separated; empty: every "
                                         "target key named like a source key")
    only: StringProperty(name="Only", default="",
                         description="Source shape keys to retarget, comma separated; empty: all")
    markers: StringProperty(name="Markers", subtype="FILE_PATH", default="",
                            description="Marker pairs (source vertex, target vertex) for characters of different "
                                        "topology; vertex indices as in the exported files (Blender's own order)")
    mode: EnumProperty(name="Method", default="retarget",
                       items=[("retarget", "Retarget", "The full method: learn from the target's examples"),
                              ("transfer", "Transfer", "Plain deformation transfer")])
    keep_files: BoolProperty(name="Keep files", default=False,
                             description="Keep the exported GLBs, the result and keysmith's report (their folder "
                                         "is printed to the console)")


def keysmith_executable(context):
    """The preferences' path, else $KEYSMITH, else `keysmith` on PATH."""
    prefs = context.preferences.addons.get(__name__)
    path = prefs.preferences.executable if prefs else ""
    if path:
        return bpy.path.abspath(path)
    return os.environ.get("KEYSMITH") or shutil.which("keysmith") or "keysmith"


def export_object(obj, path):
    """The object alone as a GLB, one vertex per Blender vertex: no normals,
    texture coordinates, colours or materials, which would split vertices;
    shape keys as morph targets, named."""
    view_layer = bpy.context.view_layer
    selected = [o for o in view_layer.objects if o.select_get()]
    active = view_layer.objects.active
    try:
        for o in selected:
            o.select_set(False)
        obj.select_set(True)
        view_layer.objects.active = obj
        bpy.ops.export_scene.gltf(filepath=path, export_format="GLB", use_selection=True, export_apply=False,
                                  export_normals=False, export_texcoords=False, export_colors=False,
                                  export_materials="NONE", export_morph=True, export_morph_normal=False,
                                  export_skins=False, export_animations=False)
    finally:
        obj.select_set(False)
        for o in selected:
            o.select_set(True)
        view_layer.objects.active = active


# Which way the last run went: "module" (in-process) or "command line".
last_engine = ""


def keysmith_module():
    """The keysmith Python module, or None when it does not import (then the
    command line is used)."""
    try:
        import keysmith
    except ImportError:
        return None
    return keysmith


def _world_matrix(obj):
    import numpy as np
    return np.array(obj.matrix_world, dtype=np.float64)


def object_blendshapes(ks, obj):
    """`obj`'s mesh as keysmith.Blendshapes in world coordinates: the basis
    as the neutral, Blender's own triangulation, every other shape key as a
    displacement from the basis."""
    import numpy as np
    mesh = obj.data
    n = len(mesh.vertices)
    keys = list(mesh.shape_keys.key_blocks) if mesh.shape_keys else []
    basis = np.empty(3 * n)
    (keys[0].data if keys else mesh.vertices).foreach_get("co", basis)
    basis = basis.reshape(n, 3)
    m = _world_matrix(obj)
    linear = m[:3, :3].T
    mesh.calc_loop_triangles()
    triangles = np.empty(3 * len(mesh.loop_triangles), dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", triangles)
    deltas = np.empty((max(len(keys) - 1, 0), n, 3))
    co = np.empty(3 * n)
    for k, key in enumerate(keys[1:]):
        key.data.foreach_get("co", co)
        deltas[k] = (co.reshape(n, 3) - basis) @ linear
    return ks.Blendshapes(basis @ linear + m[:3, 3], triangles.reshape(-1, 3), [k.name for k in keys[1:]],
                          deltas, label="'%s'" % obj.name)


def run_module(ks, mode, source, target, only, examples, markers):
    """The retarget (or transfer) in-process; returns (shape key names, warnings)."""
    import numpy as np
    src, tgt = object_blendshapes(ks, source), object_blendshapes(ks, target)
    options = {"only": only, "markers": markers}
    if mode == "retarget":
        result = ks.retarget(src, tgt, examples=examples, **options)
    else:
        result = ks.transfer(src, tgt, **options)
    mesh = target.data
    n = len(mesh.vertices)
    if not mesh.shape_keys:
        target.shape_key_add(name="Basis", from_mix=False)
    basis = np.empty(3 * n)
    mesh.shape_keys.key_blocks[0].data.foreach_get("co", basis)
    to_local = np.linalg.inv(_world_matrix(target)[:3, :3]).T
    deltas = result.deltas
    for k, name in enumerate(result.names):
        block = mesh.shape_keys.key_blocks.get(name) or target.shape_key_add(name=name, from_mix=False)
        block.data.foreach_set("co", (basis.reshape(n, 3) + deltas[k] @ to_local).ravel())
    mesh.update()
    failed = ["%s: %s" % (name, why) for name, why in result.failed.items()]
    return list(result.names), list(result.warnings) + failed


def run_keysmith(args, on_progress):
    """Runs keysmith; returns (exit code, its error lines, its other stderr lines)."""
    env = dict(os.environ, KEYSMITH_PROGRESS_SECONDS="0.5")
    process = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    errors, notes = [], []
    for line in process.stderr:
        line = line.rstrip("\n")
        match = _PROGRESS.search(line)
        if match:
            on_progress(int(match.group(1)), int(match.group(2)))
        elif line.startswith("error: "):
            errors.append(line[len("error: "):])
        elif line:
            notes.append(line)
    return process.wait(), errors, notes


class MismatchError(Exception):
    """The result does not fit the object (another vertex count or topology)."""


def loose_vertex_count(mesh):
    """Vertices in no face: the glTF export drops them, so the result would
    not line up with the object's vertices."""
    used = set()
    for polygon in mesh.polygons:
        used.update(polygon.vertices)
    return len(mesh.vertices) - len(used)


def _edges(mesh):
    return {tuple(sorted(e.vertices)) for e in mesh.edges}


def same_topology(mesh, result):
    """True when `result` (triangles) is `mesh` (any polygons) triangulated,
    vertex for vertex: n - 2 triangles per n-sided polygon, every edge of the
    mesh an edge of the result, and one more edge per polygon corner beyond
    three (the diagonals of its triangulation) and no other."""
    if len(mesh.vertices) != len(result.vertices):
        return False
    if len(result.polygons) != sum(len(p.vertices) - 2 for p in mesh.polygons):
        return False
    edges, result_edges = _edges(mesh), _edges(result)
    diagonals = sum(len(p.vertices) - 3 for p in mesh.polygons)
    return edges <= result_edges and len(result_edges) == len(edges) + diagonals


def apply_result(result_path, target):
    """The result's shape keys onto `target`, vertex by vertex by index: the
    exported GLB keeps Blender's vertex order and keysmith's result the
    target file's, so vertex i of the result is vertex i of the object
    (tests/blender/test_roundtrip.py proves the order survives). Raises
    MismatchError, naming the object, when the result does not fit it."""
    before = set(bpy.data.objects)
    bpy.ops.import_scene.gltf(filepath=result_path)
    imported = [o for o in bpy.data.objects if o not in before]
    try:
        meshes = [o for o in imported if o.type == "MESH" and o.data.shape_keys]
        if len(meshes) != 1:
            raise RuntimeError("keysmith's result has %d meshes with shape keys" % len(meshes))
        result = meshes[0]
        mesh = target.data
        if len(result.data.vertices) != len(mesh.vertices):
            raise MismatchError("'%s' has %d vertices and keysmith's result %d: it does not fit the object"
                                % (target.name, len(mesh.vertices), len(result.data.vertices)))
        if not same_topology(mesh, result.data):
            raise MismatchError("'%s' and keysmith's result have the same vertex count but other faces: "
                                "it does not fit the object" % target.name)
        keys = result.data.shape_keys.key_blocks
        if not mesh.shape_keys:
            target.shape_key_add(name="Basis", from_mix=False)
        names = []
        coordinates = [0.0] * (3 * len(mesh.vertices))
        for key in list(keys)[1:]:
            block = mesh.shape_keys.key_blocks.get(key.name) or target.shape_key_add(name=key.name, from_mix=False)
            key.data.foreach_get("co", coordinates)
            block.data.foreach_set("co", coordinates)
            names.append(key.name)
        mesh.update()
        return names
    finally:
        for o in imported:
            data = o.data
            bpy.data.objects.remove(o, do_unlink=True)
            if data is not None and data.users == 0 and isinstance(data, bpy.types.Mesh):
                bpy.data.meshes.remove(data)


class KEYSMITH_OT_retarget(bpy.types.Operator):
    """Retarget the source's shape keys onto the target with keysmith"""
    bl_idname = "keysmith.retarget"
    bl_label = "Retarget"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        s = context.scene.keysmith
        if not s.source or not s.target:
            self.report({"ERROR"}, "keysmith: choose a source and a target object")
            return {"CANCELLED"}
        if s.source == s.target:
            self.report({"ERROR"}, "keysmith: the source and the target are the same object")
            return {"CANCELLED"}
        for obj in (s.source, s.target):
            loose = loose_vertex_count(obj.data)
            if loose:
                self.report({"ERROR"}, "keysmith: '%s' has %d loose %s (in no face), which the glTF export "
                            "drops, so results could not be matched to its vertices; delete them first "
                            "(Mesh > Clean Up > Delete Loose)" % (obj.name, loose, "vertex" if loose == 1 else "vertices"))
                return {"CANCELLED"}
        if not s.source.data.shape_keys or len(s.source.data.shape_keys.key_blocks) < 2:
            self.report({"ERROR"}, "keysmith: the source '%s' has no shape keys to retarget" % s.source.name)
            return {"CANCELLED"}
        global last_engine
        ks = keysmith_module()
        if ks is not None:
            last_engine = "module"
            split = lambda text: [t for t in text.replace(" ", "").split(",") if t]
            try:
                names, warnings = run_module(ks, s.mode, s.source, s.target, split(s.only), split(s.examples),
                                             bpy.path.abspath(s.markers) if s.markers.strip() else "")
            except ks.Error as e:
                self.report({"ERROR"}, "keysmith: %s" % e)
                return {"CANCELLED"}
            for line in warnings:
                self.report({"WARNING"}, "keysmith: " + line)
            self.report({"INFO"}, "keysmith: %d shape keys on '%s'" % (len(names), s.target.name))
            return {"FINISHED"}
        last_engine = "command line"
        folder = tempfile.mkdtemp(prefix="keysmith_")
        wm = context.window_manager
        try:
            source_path, target_path = os.path.join(folder, "source.glb"), os.path.join(folder, "target.glb")
            result_path, report_path = os.path.join(folder, "result.glb"), os.path.join(folder, "report.json")
            export_object(s.source, source_path)
            export_object(s.target, target_path)
            args = [keysmith_executable(context), s.mode, "--source", source_path, "--target", target_path,
                    "--out", result_path, "--report", report_path]
            if s.only.strip():
                args += ["--only", s.only.replace(" ", "")]
            if s.examples.strip() and s.mode == "retarget":
                args += ["--examples", s.examples.replace(" ", "")]
            if s.markers.strip():
                args += ["--markers", bpy.path.abspath(s.markers)]
            wm.progress_begin(0, 100)

            def progress(done, total):
                wm.progress_update(int(100 * done / max(total, 1)))
                if context.workspace:
                    context.workspace.status_text_set("keysmith: %d of %d shapes" % (done, total))

            try:
                code, errors, notes = run_keysmith(args, progress)
            except OSError as e:
                self.report({"ERROR"}, "keysmith: cannot run %s: %s (set its path in the add-on's preferences)"
                            % (args[0], e.strerror))
                return {"CANCELLED"}
            for line in notes:
                if line.startswith("warning: "):
                    self.report({"WARNING"}, "keysmith: " + line[len("warning: "):])
            if code not in (0, 4) or not os.path.exists(result_path):
                for line in errors or ["keysmith exited with code %d" % code]:
                    self.report({"ERROR"}, "keysmith: " + line)
                return {"CANCELLED"}
            try:
                names = apply_result(result_path, s.target)
            except MismatchError as e:
                self.report({"ERROR"}, "keysmith: %s" % e)
                return {"CANCELLED"}
            for line in errors:  # shapes that failed (exit 4); the others are in
                self.report({"WARNING"}, "keysmith: " + line)
            self.report({"INFO"}, "keysmith: %d shape keys on '%s'" % (len(names), s.target.name))
            return {"FINISHED"}
        finally:
            wm.progress_end()
            if context.workspace:
                context.workspace.status_text_set(None)
            if s.keep_files:
                print("keysmith: files kept in", folder)
            else:
                shutil.rmtree(folder, ignore_errors=True)


class KEYSMITH_PT_panel(bpy.types.Panel):
    bl_label = "keysmith"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "keysmith"

    def draw(self, context):
        s = context.scene.keysmith
        layout = self.layout
        layout.prop(s, "source")
        layout.prop(s, "target")
        layout.prop(s, "mode")
        layout.prop(s, "examples")
        layout.prop(s, "only")
        layout.prop(s, "markers")
        layout.prop(s, "keep_files")
        layout.operator(KEYSMITH_OT_retarget.bl_idname, text=s.mode.capitalize(), icon="SHAPEKEY_DATA")


_CLASSES = (KeysmithPreferences, KeysmithSettings, KEYSMITH_OT_retarget, KEYSMITH_PT_panel)


def register():
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.keysmith = PointerProperty(type=KeysmithSettings)


def unregister():
    del bpy.types.Scene.keysmith
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
