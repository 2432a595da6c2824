#!/usr/bin/env python3
"""The bad-input corpus: malformed files for every reader and command.

    python3 tests/corpus/make_corpus.py --keysmith build/tools/keysmith OUT_DIR

writes the input files into OUT_DIR and OUT_DIR/cases.json, one entry per
case: the arguments, the exit code keysmith must give, the words its one-line
error must contain, and what (if anything) it may leave in its output folder.
tests/corpus/run_corpus.py runs them. FIFOs are made here too, so the corpus
is generated where the tests run, never stored.

Most inputs are mutations of two small, valid grid faces made here (a
source with six expressions and a target with two artist examples); a few
start from a correspondence file that keysmith itself writes for them.
"""
import argparse
import base64
import json
import math
import os
import shutil
import struct
import subprocess
import sys

# ---------------------------------------------------------------- meshes


def grid(n, sx=1.0, sy=1.0, bump=0.1):
    """An n x n vertex grid in the xy plane with a bump in z, and its triangles."""
    V = []
    for j in range(n):
        for i in range(n):
            x, y = i / (n - 1), j / (n - 1)
            V.append([sx * (x - 0.5), sy * (y - 0.5), bump * math.sin(math.pi * x) * math.sin(math.pi * y)])
    F = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            F.append([a, a + 1, a + n + 1])
            F.append([a, a + n + 1, a + n])
    return V, F


def moved(V, k, amount=0.05):
    """Expression k of a grid: a smooth displacement, different per k."""
    out = []
    for idx, (x, y, z) in enumerate(V):
        phase = (k + 1) * 0.7
        out.append([x + 0.2 * amount * math.sin(phase + 3 * y),
                    y + 0.3 * amount * math.cos(phase + 2 * x),
                    z + amount * math.sin(phase + 4 * x * y + k)])
    return out


SOURCE_SHAPES = ["jawOpen", "smile", "blink_L", "brow", "pucker", "cheek"]
EXAMPLES = ["jawOpen", "smile"]

# ---------------------------------------------------------------- glTF


def pad4(b, fill=b"\0"):
    return b + fill * ((4 - len(b) % 4) % 4)


def gltf_json(V, F, targets, names):
    """The glTF JSON and binary buffer of one mesh with morph targets."""
    blob = bytearray()
    views, accessors = [], []

    def add(data, component, type_, count, target=None, minmax=None):
        offset = len(blob)
        blob.extend(data)
        while len(blob) % 4:
            blob.append(0)
        view = {"buffer": 0, "byteOffset": offset, "byteLength": len(data)}
        if target:
            view["target"] = target
        views.append(view)
        acc = {"bufferView": len(views) - 1, "componentType": component, "count": count, "type": type_}
        if minmax:
            acc["min"], acc["max"] = minmax
        accessors.append(acc)
        return len(accessors) - 1

    def positions(P):
        mins = [min(p[c] for p in P) for c in range(3)]
        maxs = [max(p[c] for p in P) for c in range(3)]
        return add(struct.pack("<%df" % (3 * len(P)), *[c for p in P for c in p]), 5126, "VEC3", len(P),
                   34962, (mins, maxs))

    pos = positions(V)
    idx = add(struct.pack("<%dI" % (3 * len(F)), *[i for f in F for i in f]), 5125, "SCALAR", 3 * len(F), 34963)
    tgt = []
    for T in targets:
        D = [[t[c] - v[c] for c in range(3)] for t, v in zip(T, V)]
        tgt.append({"POSITION": positions(D)})
    prim = {"attributes": {"POSITION": pos}, "indices": idx, "mode": 4}
    if tgt:
        prim["targets"] = tgt
    mesh = {"name": "face", "primitives": [prim]}
    if names:
        mesh["extras"] = {"targetNames": names}
    doc = {
        "asset": {"version": "2.0", "generator": "keysmith corpus"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0, "name": "face"}],
        "meshes": [mesh], "buffers": [{"byteLength": len(blob)}],
        "bufferViews": views, "accessors": accessors,
    }
    return doc, bytes(blob)


def glb_bytes(doc, blob, version=2, json_text=None):
    text = pad4((json_text if json_text is not None else json.dumps(doc, separators=(",", ":"))).encode(), b" ")
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    if blob is not None:
        b = pad4(blob)
        chunks += struct.pack("<II", len(b), 0x004E4942) + b
    return struct.pack("<4sII", b"glTF", version, 12 + len(chunks)) + chunks


def write(path, data, mode="wb"):
    with open(path, mode) as f:
        f.write(data)


def write_obj(path, V, F):
    lines = ["v %.9g %.9g %.9g" % tuple(v) for v in V] + ["f %d %d %d" % (a + 1, b + 1, c + 1) for a, b, c in F]
    write(path, ("\n".join(lines) + "\n").encode())


# ---------------------------------------------------------------- the corpus


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keysmith", required=True, help="the keysmith binary (writes the correspondence file)")
    ap.add_argument("out", help="folder for the corpus (emptied first)")
    args = ap.parse_args()
    root = os.path.abspath(args.out)
    shutil.rmtree(root, ignore_errors=True)
    os.makedirs(root)
    P = lambda name: os.path.join(root, name)  # noqa: E731
    cases = []

    def case(id_, argv, exit_code, words=(), leaves=(), max_mib=None, timeout=60, env=None):
        assert not any(c["id"] == id_ for c in cases), id_
        c = {"id": id_, "args": argv, "exit": exit_code, "words": list(words), "leaves": list(leaves)}
        if env:
            c["env"] = env
        if max_mib:
            c["max_mib"] = max_mib
        if timeout != 60:
            c["timeout"] = timeout
        cases.append(c)

    # The valid inputs every case starts from.
    V, F = grid(7)
    src_shapes = [moved(V, k) for k in range(len(SOURCE_SHAPES))]
    doc, blob = gltf_json(V, F, src_shapes, SOURCE_SHAPES)
    write(P("source.glb"), glb_bytes(doc, blob))
    TV, TF = grid(7, sx=1.3, sy=0.9, bump=0.15)
    tgt_shapes = [moved(TV, k, 0.07) for k in range(len(EXAMPLES))]
    tdoc, tblob = gltf_json(TV, TF, tgt_shapes, EXAMPLES)
    write(P("target.glb"), glb_bytes(tdoc, tblob))
    # A target of other topology, for markers and correspondence files.
    OV, OF = grid(6, sx=1.2, sy=1.0, bump=0.12)
    odoc, oblob = gltf_json(OV, OF, [], [])
    write(P("other_target.glb"), glb_bytes(odoc, oblob))
    write(P("markers.txt"), b"0 0 corner_a\n6 5 corner_b\n42 30 corner_c\n48 35 corner_d\n24 14 middle\n")
    os.makedirs(P("obj_source"))
    write_obj(P("obj_source/Neutral.obj"), V, F)
    for name, S in zip(SOURCE_SHAPES, src_shapes):
        write_obj(P("obj_source/%s.obj" % name), S, F)

    def job(kind, source="source.glb", target="target.glb", extra=()):
        return [kind, "--source", P(source), "--target", P(target), "--out", "{OUT}/out.glb", "--backend", "cpu",
                *extra]

    def transfer(source="source.glb", target="target.glb", extra=()):
        return job("transfer", source, target, extra)

    def retarget(source="source.glb", target="target.glb", extra=()):
        return job("retarget", source, target, extra)

    # The valid inputs work: the corpus tests refusals, not a broken base.
    case("good/transfer", transfer(), 0, leaves=["out.glb"])
    case("good/retarget", retarget(), 0, leaves=["out.glb"])
    case("good/obj_source", transfer("obj_source"), 0, leaves=["out.glb"])

    # ------------------------------------------------ GLB container
    def glb_case(id_, data, words, exit_code=2, commands=("inspect",), **kw):
        name = "glb_" + id_.replace("/", "_") + ".glb"
        write(P(name), data)
        for command in commands:
            if command == "inspect":
                case("glb/%s/inspect" % id_, ["inspect", P(name)], exit_code, [name] + list(words), **kw)
            elif command == "source":
                case("glb/%s/source" % id_, transfer(source=name), exit_code, [name] + list(words), **kw)
            elif command == "target":
                case("glb/%s/target" % id_, retarget(target=name), exit_code, [name] + list(words), **kw)

    good = glb_bytes(doc, blob)
    glb_case("empty", b"", ["JSON"], commands=("inspect", "source", "target"))
    glb_case("text", b"hello, I am not a mesh\n", ["JSON"])
    glb_case("short_header", b"glTF\x02\x00\x00", ["too few"])
    glb_case("version1", glb_bytes(doc, blob, version=1), ["version 1"], commands=("inspect", "source"))
    glb_case("length_too_long", good[:8] + struct.pack("<I", len(good) + 100) + good[12:], ["truncated"])
    glb_case("truncated", good[: len(good) // 2], ["truncated"], commands=("inspect", "target"))
    glb_case("json_chunk_type", good[:16] + b"XXXX" + good[20:], ["JSON chunk"])
    bad_bin = bytearray(good)
    json_len = struct.unpack("<I", good[12:16])[0]
    struct.pack_into("<I", bad_bin, 20 + json_len, len(blob) * 4)
    glb_case("bin_past_end", bytes(bad_bin), ["BIN chunk"])
    glb_case("json_array", glb_bytes(None, None, json_text="[1, 2, 3]"), ["not an object"])
    glb_case("json_syntax", glb_bytes(None, None, json_text='{"asset": {"version": "2.0"}, "meshes": [}'), ["parse"])
    deep = '{"asset": {"version": "2.0", "extras": ' + "[" * 20000 + "]" * 20000 + "}}"
    glb_case("json_deep", glb_bytes(None, None, json_text=deep), ["nested"], commands=("inspect", "source"))
    deep_obj = '{"asset": {"version": "2.0"}, "extras": ' + '{"a":' * 5000 + "1" + "}" * 5000 + "}"
    glb_case("json_deep_objects", glb_bytes(None, None, json_text=deep_obj), ["nested"])
    nover = json.loads(json.dumps(doc))
    del nover["asset"]["version"]
    glb_case("no_version", glb_bytes(nover, blob), ["asset.version"])
    nomesh = json.loads(json.dumps(doc))
    del nomesh["meshes"]
    glb_case("no_meshes", glb_bytes(nomesh, blob), ["no mesh"], commands=("inspect", "source"))

    def mutated(edit, base=doc, base_blob=blob):
        d = json.loads(json.dumps(base))
        edit(d)
        return glb_bytes(d, base_blob)

    # Memory bombs: counts far beyond the file, refused before any allocation.
    glb_case("count_huge", mutated(lambda d: d["accessors"][0].update(count=1_000_000_000)), ["accessor 0"],
             commands=("inspect", "source"), max_mib=200)
    tiny = {"asset": {"version": "2.0"}, "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
            "accessors": [{"componentType": 5126, "count": 30_000_000, "type": "VEC3"}]}
    glb_case("no_view_positions", glb_bytes(tiny, None), ["accessor 0", "bufferView"], max_mib=200)
    sparse_bomb = json.loads(json.dumps(tiny))
    sparse_bomb["accessors"][0]["count"] = 700_000_000
    glb_case("no_view_huge", glb_bytes(sparse_bomb, None), ["accessor 0"], max_mib=200)

    def target_no_view(d):
        # A morph target without a bufferView far larger than the mesh.
        acc = d["meshes"][0]["primitives"][0]["targets"][0]["POSITION"]
        d["accessors"][acc] = {"componentType": 5126, "count": 50_000_000, "type": "VEC3"}
    glb_case("target_no_view_huge", mutated(target_no_view), ["accessor"], commands=("inspect", "source"),
             max_mib=200)
    glb_case("view_past_buffer", mutated(lambda d: d["bufferViews"][0].update(byteLength=10**9)),
             ["bufferView 0", "past the end"])
    glb_case("accessor_past_view", mutated(lambda d: d["accessors"][0].update(byteOffset=400)),
             ["accessor 0", "past the end"])
    glb_case("buffer_longer_than_bin", mutated(lambda d: d["buffers"][0].update(byteLength=10**8)), ["BIN chunk"])
    glb_case("stride_odd", mutated(lambda d: d["bufferViews"][0].update(byteStride=6)), ["byteStride"])
    glb_case("position_bytes", mutated(lambda d: d["accessors"][0].update(componentType=5120)), ["float32"])
    glb_case("indices_float", mutated(lambda d: d["accessors"][1].update(componentType=5126)), ["indices"])
    glb_case("bad_component_type", mutated(lambda d: d["accessors"][0].update(componentType=9999)),
             ["componentType"])
    glb_case("mode_lines", mutated(lambda d: d["meshes"][0]["primitives"][0].update(mode=1)), ["triangle"])
    glb_case("missing_accessor", mutated(lambda d: d["meshes"][0]["primitives"][0]["attributes"].update(POSITION=99)),
             ["accessor 99"])

    def index_out_of_range(d):
        b = bytearray(blob)
        off = d["bufferViews"][1]["byteOffset"]
        struct.pack_into("<I", b, off + 8, 5000)
        return glb_bytes(d, bytes(b))
    glb_case("index_out_of_range", index_out_of_range(json.loads(json.dumps(doc))), ["5000"],
             commands=("inspect", "source"))
    glb_case("index_count_not_triangles", mutated(lambda d: d["accessors"][1].update(count=3 * len(F) - 1)),
             ["multiple of 3"])

    def target_count(d):
        d["accessors"][2]["count"] = len(V) - 1
        d["bufferViews"][2]["byteLength"] = 12 * (len(V) - 1)
    glb_case("target_count", mutated(target_count), ["vertices"], commands=("inspect", "source"))

    def with_value(index, value):
        b = bytearray(blob)
        struct.pack_into("<f", b, index * 4, value)
        return glb_bytes(doc, bytes(b))
    glb_case("nan_position", with_value(4, float("nan")), ["non-finite"], commands=("inspect", "source", "target"))
    glb_case("huge_position", with_value(4, 1e36), ["magnitude"], commands=("source", "target"))

    # Sparse accessors: indices strictly increasing and in range (glTF 2.0 §5.1.7).
    def sparse_doc(indices):
        d = json.loads(json.dumps(doc))
        b = bytearray(blob)
        off_i = len(b)
        b.extend(struct.pack("<%dI" % len(indices), *indices))
        off_v = len(b)
        b.extend(struct.pack("<%df" % (3 * len(indices)), *([0.01] * (3 * len(indices)))))
        d["buffers"][0]["byteLength"] = len(b)
        d["bufferViews"] += [{"buffer": 0, "byteOffset": off_i, "byteLength": 4 * len(indices)},
                             {"buffer": 0, "byteOffset": off_v, "byteLength": 12 * len(indices)}]
        nv = len(d["bufferViews"])
        acc = d["meshes"][0]["primitives"][0]["targets"][0]["POSITION"]
        d["accessors"][acc] = {"componentType": 5126, "count": len(V), "type": "VEC3",
                               "sparse": {"count": len(indices),
                                          "indices": {"bufferView": nv - 2, "componentType": 5125},
                                          "values": {"bufferView": nv - 1}}}
        return glb_bytes(d, bytes(b))
    case("glb/sparse_good/inspect", ["inspect", P("glb_sparse_good.glb")], 0)
    write(P("glb_sparse_good.glb"), sparse_doc([1, 5, 9]))
    glb_case("sparse_unsorted", sparse_doc([5, 1, 9]), ["sparse", "increasing"])
    # In a source, one bad morph target fails that shape alone.
    case("glb/sparse_unsorted/source", transfer(source="glb_sparse_unsorted.glb"), 4,
         ["glb_sparse_unsorted.glb", "jawOpen", "increasing"], leaves=["out.glb"])
    glb_case("sparse_duplicate", sparse_doc([1, 5, 5]), ["sparse", "increasing"])
    glb_case("sparse_out_of_range", sparse_doc([1, 5, 4000]), ["sparse index 4000"])

    # Images and other unused parts are never decoded: a broken texture does not
    # make the mesh unreadable.
    def broken_image(d):
        d["images"] = [{"uri": "data:image/png;base64," + base64.b64encode(b"\x89PNG not really").decode()},
                       {"uri": "missing_texture.png"}, {"bufferView": 0, "mimeType": "image/png"}]
        d["textures"] = [{"source": 0}, {"source": 1}]
    write(P("glb_broken_image.glb"), mutated(broken_image))
    case("glb/broken_image/inspect", ["inspect", P("glb_broken_image.glb")], 0)

    # ------------------------------------------------ .gltf and buffer URIs
    def gltf_case(id_, uri, words, exit_code=2, data=None):
        d = json.loads(json.dumps(doc))
        d["buffers"][0]["uri"] = uri
        name = "gltf_%s.gltf" % id_
        write(P(name), json.dumps(d).encode())
        if data is not None:
            write(P(uri), data)
        case("gltf/%s/inspect" % id_, ["inspect", P(name)], exit_code, [name] + list(words))
        if exit_code != 0:
            case("gltf/%s/source" % id_, transfer(source=name), exit_code, [name] + list(words))
    gltf_case("good", "gltf_good.bin", [], 0, data=blob)
    gltf_case("parent_dir", "../../../../../../etc/passwd", ["outside"])
    gltf_case("absolute", "/etc/passwd", ["outside"])
    gltf_case("missing_bin", "no_such_file.bin", ["cannot open"])
    gltf_case("wrong_length", "gltf_short.bin", ["byteLength"], data=blob[:100])
    gltf_case("bad_data_uri", "data:application/octet-stream;base64,@@@@", ["data: URI"])
    os.mkfifo(P("gltf_fifo.bin"))
    gltf_case("fifo_buffer", "gltf_fifo.bin", ["regular file"])
    os.makedirs(P("gltf_folder.bin"))
    gltf_case("folder_buffer", "gltf_folder.bin", ["folder"])

    # ------------------------------------------------ files that are not files
    os.mkfifo(P("fifo.glb"))
    case("file/fifo_glb/inspect", ["inspect", P("fifo.glb")], 2, ["fifo.glb", "regular file"], timeout=20)
    case("file/fifo_glb/source", transfer(source="fifo.glb"), 2, ["fifo.glb", "regular file"], timeout=20)
    os.makedirs(P("folder.glb"))
    case("file/folder_glb", ["inspect", P("folder.glb")], 2, ["folder.glb", "folder"])
    case("file/missing", ["inspect", P("no_such.glb")], 2, ["no_such.glb", "cannot open"])
    case("file/dev_zero", ["inspect", "/dev/zero"], 2, ["/dev/zero"], timeout=20)
    newline_name = "bad\nerror: forged.glb"
    write(P(newline_name), b"not a glb")
    case("file/newline_in_name", ["inspect", P(newline_name)], 2, ["\\n"])
    write(P("extension.txt"), good)
    case("file/unknown_extension", transfer(source="extension.txt"), 2, ["extension.txt"])

    # ------------------------------------------------ OBJ folders
    def obj_folder(id_, files, words, exit_code=2, role="source", leaves=()):
        folder = "obj_" + id_
        os.makedirs(P(folder))
        for name, content in files.items():
            if content is None:
                os.makedirs(P(os.path.join(folder, name)))
            else:
                write(P(os.path.join(folder, name)), content if isinstance(content, bytes) else content.encode())
        argv = transfer(source=folder) if role == "source" else transfer(target=folder)
        case("obj/" + id_, argv, exit_code, list(words), leaves=leaves)

    neutral = open(P("obj_source/Neutral.obj"), "rb").read()
    shape = open(P("obj_source/smile.obj"), "rb").read()
    obj_folder("neutral_is_folder", {"Neutral.obj": None, "smile.obj": shape}, ["Neutral.obj", "folder"])
    obj_folder("no_neutral", {"smile.obj": shape}, ["Neutral.obj"])
    obj_folder("empty_neutral", {"Neutral.obj": b"", "smile.obj": shape}, ["obj_empty_neutral", "no triangles"])
    obj_folder("bad_coordinate", {"Neutral.obj": neutral.replace(b"v ", b"v x", 1), "smile.obj": shape},
               ["Neutral.obj", "line 1"])
    obj_folder("nan_coordinate", {"Neutral.obj": b"v nan 0 0\n" + neutral, "smile.obj": shape},
               ["obj_nan_coordinate", "non-finite"])
    obj_folder("face_out_of_range", {"Neutral.obj": neutral + b"f 1 2 999\n", "smile.obj": shape},
               ["Neutral.obj", "999"])
    obj_folder("face_two_vertices", {"Neutral.obj": neutral + b"f 1 2\n", "smile.obj": shape},
               ["Neutral.obj", "at least 3"])
    # A bad expression file fails that shape alone; the good one beside it is written (exit 4).
    def bad_shape(id_, content, words):
        obj_folder(id_, {"Neutral.obj": neutral, "brow.obj": shape, "smile.obj": content}, ["smile.obj"] + words,
                   exit_code=4, leaves=["out.glb"])
    bad_shape("shape_fewer_vertices", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", ["3 vertices"])
    bad_shape("shape_extra_faces", shape + b"f 1 2 3\n", ["faces differ"])
    bad_shape("shape_other_faces", shape.replace(b"f 1 2 ", b"f 2 1 ", 1), ["faces differ"])
    bad_shape("shape_fewer_faces", shape[: shape.rindex(b"f ")], ["faces differ"])
    bad_shape("shape_bad_number", shape.replace(b"v ", b"v 1.2.3 ", 1), ["line 1"])
    bad_shape("huge_coordinate", shape.replace(b"v ", b"v 1e36 ", 1), ["moves 1e+36"])
    # Every shape unreadable: a bad input (exit 2), nothing written, no state kept.
    obj_folder("every_shape_bad", {"Neutral.obj": neutral, "smile.obj": b"v 0 0 0\n"}, ["every shape"])
    obj_folder("shape_is_folder", {"Neutral.obj": neutral, "smile.obj": None}, ["smile.obj", "folder"])
    obj_folder("no_shapes", {"Neutral.obj": neutral}, ["no morph targets"])

    # ------------------------------------------------ meshes that cannot be solved
    def glb_mesh(name, V_, F_, shapes, names):
        d, b = gltf_json(V_, F_, shapes, names)
        write(P(name), glb_bytes(d, b))
    glb_mesh("collapsed.glb", [[0.5, 0.5, 0.5]] * len(V), F, [[[0.5, 0.5, 0.5]] * len(V)], ["smile"])
    case("mesh/collapsed_source", transfer(source="collapsed.glb"), 2, ["collapsed.glb", "degenerate"])
    case("mesh/collapsed_target", transfer(target="collapsed.glb"), 2, ["collapsed.glb", "degenerate"])
    flat_last = [list(v) for v in V]
    a, b_, c_ = F[-1]
    flat_last[c_] = [(flat_last[a][k] + flat_last[b_][k]) / 2 for k in range(3)]  # the last triangle: a segment
    glb_mesh("degenerate_last.glb", flat_last, F, [moved(flat_last, k) for k in range(3)], SOURCE_SHAPES[:3])
    case("mesh/degenerate_last_triangle", transfer(source="degenerate_last.glb"), 0, leaves=["out.glb"])
    glb_mesh("no_targets.glb", V, F, [], [])
    case("mesh/no_expressions", transfer(source="no_targets.glb"), 2, ["no_targets.glb", "no morph targets"])
    case("mesh/no_examples", retarget(target="no_targets.glb"), 2, ["no_targets.glb"])
    # One expression with extreme values: that shape fails, the others are written (exit 4), on each backend.
    extreme = [moved(V, k) for k in range(4)]
    extreme[2] = [[1e36 * (1 + x), y, z] for x, y, z in V]
    glb_mesh("one_extreme_shape.glb", V, F, extreme, SOURCE_SHAPES[:4])
    for backend in ("cpu", "vulkan", "reference"):
        for kind in ("transfer", "retarget"):
            argv = job(kind, "one_extreme_shape.glb")
            argv[argv.index("--backend") + 1] = backend
            case("mesh/one_extreme_shape/%s/%s" % (kind, backend), argv, 4, ["blink_L", "times the neutral"],
                 leaves=["out.glb"])

    # ------------------------------------------------ text inputs
    def text_case(id_, option, content, words, exit_code=2, command="transfer", target="target.glb", extra=()):
        name = "%s_%s.txt" % (option.strip("-"), id_)
        if content is None:
            os.makedirs(P(name))
        elif content == "fifo":
            os.mkfifo(P(name))
        else:
            write(P(name), content.encode() if isinstance(content, str) else content)
        argv = job(command, target=target, extra=[*extra, option, P(name)])
        case("%s/%s" % (option.strip("-"), id_), argv, exit_code, [name] + list(words), timeout=30)

    for opt, target in (("--markers", "other_target.glb"), ("--pairs", "target.glb"),
                        ("--regions", "target.glb"), ("--correspondence", "other_target.glb")):
        command = "retarget" if opt == "--regions" else "transfer"
        # --correspondence is for a target of other topology: it comes with markers.
        extra = ["--markers", P("markers.txt")] if opt == "--correspondence" else []
        text_case("folder", opt, None, ["folder"], command=command, target=target, extra=extra)
        text_case("fifo", opt, "fifo", ["regular file"], command=command, target=target, extra=extra)
    case("markers/dev_zero", transfer(target="other_target.glb", extra=["--markers", "/dev/zero"]), 2,
         ["/dev/zero", "regular file"], timeout=20)
    text_case("empty", "--markers", "", ["no marker pairs"], target="other_target.glb")
    text_case("not_integer", "--markers", "0 zero nose\n", ["line 1", "'zero'"], target="other_target.glb")
    text_case("out_of_range", "--markers", "0 0 a\n6 5 b\n48 999 c\n", ["line 3", "999"], target="other_target.glb")
    text_case("duplicate", "--markers", "0 0 a\n6 5 b\n6 30 c\n", ["line 3", "already used"],
              target="other_target.glb")
    text_case("binary", "--markers", b"\x00\x01\x02\xff" * 64, ["line 1"], target="other_target.glb")
    text_case("not_integer", "--regions", "0\n" * (len(F) - 1) + "x\n", ["line %d" % len(F)], command="retarget")
    text_case("label_too_large", "--regions", "0\n" * (len(F) - 1) + "99999999999\n", ["99999999999"],
              command="retarget")
    text_case("too_few", "--regions", "0\n" * 5, ["5"], command="retarget")

    # Correspondence files: the one keysmith writes for this pair, then damaged.
    made = P("made_correspondence.txt")
    subprocess.run([args.keysmith, "transfer", "--source", P("source.glb"), "--target", P("other_target.glb"),
                    "--markers", P("markers.txt"), "--correspondence", made, "--out", P("made.glb"), "--quiet",
                    "--backend", "cpu"], check=True, stdout=subprocess.DEVNULL)
    os.remove(P("made.glb"))
    cache = open(made).read().splitlines()

    def corr_case(id_, lines, words):
        name = "correspondence_%s.txt" % id_
        write(P(name), ("\n".join(lines) + "\n").encode())
        argv = transfer(target="other_target.glb", extra=["--markers", P("markers.txt"), "--correspondence", P(name)])
        case("correspondence/" + id_, argv, 2, [name] + list(words))

    def replaced(prefix, value):
        return [value if line.startswith(prefix) else line for line in cache]
    similarity = next(line for line in cache if line.startswith("similarity"))
    fields = similarity.split()
    corr_case("scale_huge", replaced("similarity", " ".join([fields[0], "1e300"] + fields[2:])), ["similarity"])
    corr_case("scale_nan", replaced("similarity", " ".join([fields[0], "nan"] + fields[2:])), ["malformed"])
    corr_case("garbage", ["this is not a correspondence"], ["not a keysmith correspondence"])
    corr_case("truncated", cache[: len(cache) // 2], ["ends early"])
    rows_at = next(i for i, line in enumerate(cache) if line.startswith("rows"))
    corr_case("row_out_of_range", cache[: rows_at + 1] + ["0 99999"] + cache[rows_at + 2:], ["out of range"])

    # ------------------------------------------------ options and output paths
    case("option/soft_border_inf", retarget(extra=["--soft-border", "inf"]), 1, ["--soft-border"])
    case("option/soft_border_nan", retarget(extra=["--soft-border", "nan"]), 1, ["--soft-border"])
    case("option/soft_border_negative", retarget(extra=["--soft-border", "-1"]), 1, ["--soft-border"])
    case("option/pose_space_above_one", retarget(extra=["--pose-space", "1.5"]), 1, ["--pose-space"])
    case("option/pose_space_nan", retarget(extra=["--pose-space", "nan"]), 1, ["--pose-space"])
    case("option/batch_zero", transfer(extra=["--batch", "0"]), 1, ["--batch"])
    case("option/threads_negative", transfer(extra=["--threads", "-2"]), 1, ["--threads"])
    case("option/keep_rest_too_large", transfer(extra=["--keep-rest", "2"]), 1, ["--keep-rest"])
    case("option/unknown", transfer(extra=["--sofft-border", "1"]), 1, ["--sofft-border"])
    case("option/misspelt", retarget(extra=["--sofft-border", "1"]), 1, ["did you mean --soft-border?"])
    case("option/misspelt_flag_last", transfer(extra=["--quite"]), 1, ["did you mean --quiet?"])
    case("option/flag_with_value", transfer(extra=["--quiet=1"]), 1, ["takes no value"])
    case("option/missing_value", ["transfer", "--source"], 1, ["--source"])
    out_missing = transfer()
    out_missing[out_missing.index("--out") + 1] = "{OUT}/no/such/folder/out.glb"
    case("output/out_folder_missing", out_missing, 2, ["no/such/folder"])
    case("output/report_folder_missing", transfer(extra=["--report", "{OUT}/no/such/r.json"]), 2, ["no/such"])
    os.makedirs(P("a_folder.json"))
    case("output/report_is_folder", transfer(extra=["--report", P("a_folder.json")]), 2, ["a_folder.json"])
    case("output/report_is_out", transfer(extra=["--report", "{OUT}/out.glb"]), 2, ["same file"])
    out_folder = transfer()
    out_folder[out_folder.index("--out") + 1] = P("folder.glb")
    case("output/out_is_folder", out_folder, 2, ["folder.glb"])
    out_input = transfer()
    out_input[out_input.index("--out") + 1] = P("source.glb")
    case("output/out_is_input", out_input, 2, ["source.glb"])

    # ------------------------------------------------ the other commands
    junk = P("junk.glb")
    write(junk, b"not a mesh at all")
    os.mkfifo(P("other_fifo.glb"))
    case("evaluate/result_junk", ["evaluate", "--result", junk, "--reference", P("target.glb")], 2, ["junk.glb"])
    case("evaluate/reference_fifo", ["evaluate", "--result", P("target.glb"), "--reference", P("other_fifo.glb")], 2,
         ["other_fifo.glb", "regular file"], timeout=20)
    case("evaluate/report_folder_missing", ["evaluate", "--result", P("target.glb"), "--reference", P("target.glb"),
                                            "--report", "{OUT}/no/such/r.json"], 2, ["no/such"])
    case("markers/command_source_junk", ["markers", "--source", junk, "--target", P("other_target.glb"), "--out",
                                         "{OUT}/m.txt"], 2, ["junk.glb"])
    case("markers/command_seed_folder", ["markers", "--source", P("source.glb"), "--target", P("other_target.glb"),
                                         "--markers", P("folder.glb"), "--out", "{OUT}/m.txt"], 2, ["folder"])
    case("regions/command_target_fifo", ["regions", "--target", P("other_fifo.glb"), "--out", "{OUT}/r.txt"], 2,
         ["other_fifo.glb"], timeout=20)
    case("regions/command_count_zero", ["regions", "--target", P("target.glb"), "--out", "{OUT}/r.txt", "--count",
                                        "0"], 1, ["--count"])
    case("suggest/source_collapsed", ["suggest", "--source", P("collapsed.glb")], 2, ["collapsed.glb", "degenerate"])
    case("suggest/have_unknown", ["suggest", "--source", P("source.glb"), "--have", "noSuchShape"], 2,
         ["source.glb", "noSuchShape"])
    case("merge/part_junk", ["merge", "--out", "{OUT}/m.glb", junk], 2, ["junk.glb"])
    case("merge/part_not_a_shard", ["merge", "--out", "{OUT}/m.glb", P("source.glb")], 2, ["source.glb"])
    case("render/input_junk", ["render", junk, "--out", "{OUT}/r"], 2, ["junk.glb"])
    case("render/size_inf", ["render", P("source.glb"), "--out", "{OUT}/r", "--size", "infxinf"], 1, ["--size"])
    case("render/heat_split_without_reference", ["render", P("source.glb"), "--out", "{OUT}/r", "--heat-split"], 1,
         ["--heat-split", "--reference"])
    case("render/pairs_without_reference", ["render", P("source.glb"), "--out", "{OUT}/r", "--pairs", P("no.tsv")],
         1, ["--pairs", "--reference"])
    case("sheet/pairs_missing", ["sheet", "--columns", "a=" + P("source.glb"), "--pairs", P("no_such_pairs.tsv"),
                                 "--out", "{OUT}/s.png"], 2, ["no_such_pairs.tsv"])
    case("diff/b_fifo", ["diff", P("source.glb"), P("other_fifo.glb")], 2, ["other_fifo.glb"], timeout=20)
    case("sheet/column_missing", ["sheet", "--columns", "a=" + P("no_such.glb"), "--out", "{OUT}/s.png"], 2,
         ["no_such.glb"])
    case("sheet/heat_split_without_heat", ["sheet", "--columns", "a=" + P("source.glb"), "--out", "{OUT}/s.png",
                                           "--heat-split"], 1, ["--heat-split", "--heat"])

    # ------------------------------------------------ batch manifests
    write(P("jobs_syntax.json"), b'{"jobs": [')
    case("batch/syntax", ["batch", P("jobs_syntax.json")], 2, ["jobs_syntax.json"])
    case("batch/folder", ["batch", P("folder.glb")], 2, ["folder.glb", "folder"])
    os.mkfifo(P("jobs_fifo.json"))
    case("batch/fifo", ["batch", P("jobs_fifo.json")], 2, ["jobs_fifo.json", "regular file"], timeout=20)
    write(P("jobs_unknown_key.json"), json.dumps({"jobs": [{"command": "transfer", "source": P("source.glb"),
                                                            "target": P("target.glb"), "out": "{OUT}/o.glb",
                                                            "sofft-border": 1}]}).encode())
    case("batch/unknown_key", ["batch", P("jobs_unknown_key.json")], 2, ["sofft-border"])

    # A job's output, report or state is never an input, the manifest or
    # another job's output, compared as files.
    os.symlink(P("source.glb"), P("source_link.glb"))
    write(P("jobs_out_is_source.json"), json.dumps({"jobs": [
        {"command": "transfer", "source": P("source.glb"), "target": P("target.glb"), "out": "o1.glb"},
        {"command": "transfer", "source": P("source.glb"), "target": P("target.glb"), "out": P("source_link.glb")},
    ]}).encode())
    case("batch/out_is_another_jobs_source", ["batch", P("jobs_out_is_source.json")], 2,
         ["jobs_out_is_source.json", "job 2's out is job 1's source", "the same file"])
    write(P("jobs_report_is_manifest.json"), json.dumps({"jobs": [
        {"command": "transfer", "source": P("source.glb"), "target": P("target.glb"), "out": "o2.glb",
         "report": "jobs_report_is_manifest.json"}]}).encode())
    case("batch/report_is_the_manifest", ["batch", P("jobs_report_is_manifest.json")], 2,
         ["job 1's report is the manifest"])

    # ------------------------------------------------ outputs that would destroy what keysmith did not write
    os.makedirs(P("folder_of_inputs"))
    shutil.copy(P("source.glb"), P("folder_of_inputs/src.glb"))
    shutil.copy(P("target.glb"), P("folder_of_inputs/tgt.glb"))
    case("out/obj_folder_over_its_inputs",
         ["transfer", "--source", P("folder_of_inputs/src.glb"), "--target", P("folder_of_inputs/tgt.glb"),
          "--out", P("folder_of_inputs"), "--backend", "cpu"], 2,
         ["folder_of_inputs", "no keysmith output", "new or empty folder"])
    case("out/obj_folder_is_the_current_folder", transfer()[:-4] + ["--out", ".", "--backend", "cpu"], 2,
         ["current folder"])

    # ------------------------------------------------ the environment, parsed like options
    for id_, variable, value in (("threads_huge", "KEYSMITH_THREADS", "100000"),
                                 ("threads_word", "KEYSMITH_THREADS", "many"),
                                 ("progress_infinite", "KEYSMITH_PROGRESS_SECONDS", "inf"),
                                 ("progress_vanishing", "KEYSMITH_PROGRESS_SECONDS", "1e-300")):
        case("env/" + id_, transfer(), 1, ["$" + variable, value], env={variable: value}, timeout=20)
    case("option/threads_huge", transfer(extra=["--threads", "100000"]), 1, ["--threads", "100000"], timeout=20)
    case("option/batch_huge", transfer(extra=["--batch", "1000000000"]), 1, ["--batch", "1024"], timeout=20)

    with open(P("cases.json"), "w") as f:
        json.dump({"cases": cases}, f, indent=1)
    print("%d cases in %s" % (len(cases), P("cases.json")))


if __name__ == "__main__":
    sys.exit(main())
