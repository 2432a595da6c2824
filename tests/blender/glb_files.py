"""Small helpers for the Blender and three.js checks, with numpy, so that
the checks read files without keysmith's own reader: the positions of one
mesh and its morph targets (dense or sparse accessors), a copy of a file
with its node replaced (a target placed as a scene places it), and the
command line the Blender checks share."""
import argparse
import json
import os
import shutil
import struct

import numpy as np

EXAMPLE = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "examples",
                       "ict_face")


def blender_check_arguments(keep=False):
    """(arguments, None) for a Blender check (--keysmith, --blender, and with
    `keep` --keep DIR); or (arguments, exit code) when Blender is missing:
    77 (skipped), 1 under CI."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--keysmith", required=True)
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--python-module", help="the keysmith Python module's folder (build/python)")
    if keep:
        ap.add_argument("--keep")
    a = ap.parse_args()
    if shutil.which(a.blender) is None:
        print(f"{a.blender} is not installed (scripts/setup.sh installs Debian's blender)")
        return a, 1 if os.environ.get("CI") else 77
    return a, None


_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}


def read_glb(path):
    """(json dict, BIN chunk bytes) of a GLB file."""
    data = open(path, "rb").read()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    if magic != b"glTF" or version != 2:
        raise ValueError(f"{path}: not a GLB 2 file")
    offset, doc, binary = 12, None, b""
    while offset < length:
        chunk_length, kind = struct.unpack_from("<II", data, offset)
        body = data[offset + 8:offset + 8 + chunk_length]
        if kind == 0x4E4F534A:
            doc = json.loads(body.decode("utf-8"))
        elif kind == 0x004E4942:
            binary = body
        offset += 8 + chunk_length
    return doc, binary


def _view_array(doc, binary, view_index, byte_offset, dtype, count, components):
    view = doc["bufferViews"][view_index]
    start = view.get("byteOffset", 0) + byte_offset
    item = np.dtype(dtype).itemsize * components
    stride = view.get("byteStride", 0) or item
    raw = np.frombuffer(binary, dtype=np.uint8, count=stride * (count - 1) + item, offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, shape=(count, item), strides=(stride, 1))
    return np.ascontiguousarray(rows).view(dtype).reshape(count, components)


def accessor(doc, binary, index):
    """The accessor's values as a float64 array (count x components)."""
    a = doc["accessors"][index]
    components, dtype, count = _COMPONENTS[a["type"]], _DTYPES[a["componentType"]], a["count"]
    if "bufferView" in a:
        values = _view_array(doc, binary, a["bufferView"], a.get("byteOffset", 0), dtype, count, components)
        values = values.astype(np.float64)
    else:
        values = np.zeros((count, components))
    if "sparse" in a:
        s = a["sparse"]
        idx = _view_array(doc, binary, s["indices"]["bufferView"], s["indices"].get("byteOffset", 0),
                          _DTYPES[s["indices"]["componentType"]], s["count"], 1)[:, 0]
        val = _view_array(doc, binary, s["values"]["bufferView"], s["values"].get("byteOffset", 0), dtype,
                          s["count"], components)
        values[idx.astype(np.int64)] = val
    return values


def read_shapes(path, mesh=0):
    """(neutral positions, {name: absolute positions}) of a mesh's first primitive."""
    doc, binary = read_glb(path)
    m = doc["meshes"][mesh]
    prim = m["primitives"][0]
    neutral = accessor(doc, binary, prim["attributes"]["POSITION"])
    names = (m.get("extras") or {}).get("targetNames") or []
    shapes = {}
    for k, target in enumerate(prim.get("targets", [])):
        name = names[k] if k < len(names) else f"target_{k}"
        shapes[name] = neutral + accessor(doc, binary, target["POSITION"])
    return neutral, shapes


def with_node(source, destination, node):
    """Writes `source` to `destination` with node 0 replaced by `node` (its
    mesh set to 0): a name, a transform."""
    doc, binary = read_glb(source)
    doc["nodes"][0] = dict(node, mesh=0)
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    with open(destination, "wb") as f:
        f.write(b"glTF" + struct.pack("<II", 2, 12 + 8 + len(text) + 8 + len(binary)) +
                struct.pack("<II", len(text), 0x4E4F534A) + text +
                struct.pack("<II", len(binary), 0x004E4942) + binary)
