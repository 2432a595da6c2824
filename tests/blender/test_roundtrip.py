"""Blender round trip (issue: fits the artist's tools). keysmith's output is
imported into Blender 3.4 and exported again with Blender's defaults, as an
artist who touches the file would; the export must keep keysmith's vertices,
their order and every shape, so that the re-exported file serves as a target
with the original markers and gives the same result as the original file,
and a retarget onto the re-export of a whole result (its shape keys in the
result's order) with the artist's examples gives that result back.
A file without normals, which Blender shades flat and exports split at every
triangle corner, is refused by the markers' round-trip guard (exit 2).

  python3 tests/blender/test_roundtrip.py --keysmith build/tools/keysmith
                                          [--blender blender] [--keep DIR]
Exit 0: passed; 1: failed; 77: Blender is missing (a failure under CI)."""
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from glb_files import EXAMPLE, blender_check_arguments, read_shapes  # noqa: E402

SHAPES = "jawOpen,eyeBlink_L,mouthSmile_L,browInnerUp_L"
failures = []


def check(ok, what):
    print(("ok    " if ok else "FAIL  ") + what)
    if not ok:
        failures.append(what)


def run(args, expect=0):
    p = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if expect is not None and p.returncode != expect:
        sys.stdout.write(p.stdout + p.stderr)
        raise SystemExit(f"FAIL  {' '.join(args)}: exit {p.returncode}, expected {expect}")
    return p


def blender_roundtrip(blender, source, exported, workdir):
    summary = os.path.join(workdir, os.path.basename(exported) + ".summary.json")
    run([blender, "-b", "--factory-startup", "--python", os.path.join(HERE, "blender_roundtrip.py"), "--",
         source, exported, summary])
    return json.load(open(summary))["objects"]


def spread_markers(path, V, count=24):
    """Identity pairs on `count` vertices spread over the face (farthest-point
    order from vertex 0): the two example identities share ICT's topology."""
    chosen = [0]
    distance = np.linalg.norm(V - V[0], axis=1)
    while len(chosen) < count:
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(V - V[chosen[-1]], axis=1))
    with open(path, "w") as f:
        f.write("# identity pairs on spread vertices (same topology)\n")
        for v in chosen:
            f.write(f"{v} {v} spread_{v}\n")


def max_difference(a, b):
    """Largest vertex distance between two files' shapes, over every shape."""
    na, sa = read_shapes(a)
    nb, sb = read_shapes(b)
    if na.shape != nb.shape or sorted(sa) != sorted(sb):
        return float("inf")
    worst = np.linalg.norm(na - nb, axis=1).max()
    for name in sa:
        worst = max(worst, np.linalg.norm(sa[name] - sb[name], axis=1).max())
    return worst


def main():
    a, missing = blender_check_arguments(keep=True)
    if missing is not None:
        return missing
    work = a.keep or tempfile.mkdtemp(prefix="keysmith_blender_")
    os.makedirs(work, exist_ok=True)
    ks = a.keysmith
    src, tgt = os.path.join(EXAMPLE, "source.glb"), os.path.join(EXAMPLE, "target.glb")
    out, flat = os.path.join(work, "retarget.glb"), os.path.join(work, "retarget_flat.glb")
    run([ks, "retarget", "--source", src, "--target", tgt, "--only", SHAPES, "--out", out, "--quiet"])
    run([ks, "retarget", "--source", src, "--target", tgt, "--only", SHAPES, "--out", flat, "--quiet",
         "--no-normals"])
    neutral, shapes = read_shapes(out)
    diagonal = np.linalg.norm(neutral.max(axis=0) - neutral.min(axis=0))

    # Into Blender and out again with its defaults.
    again = os.path.join(work, "blender_export.glb")
    objects = blender_roundtrip(a.blender, out, again, work)
    check(len(objects) == 1, f"Blender made one mesh object ({len(objects)})")
    o = objects[0]
    check(o["smooth"] and o["custom_normals"], "it is smooth-shaded with the file's normals")
    check(o["shape_keys"] == ["Basis"] + list(shapes), f"its shape keys are the file's, in order: {o['shape_keys']}")
    check(o["vertices"] == len(neutral), f"Blender holds {o['vertices']} vertices, the file {len(neutral)}")
    back_neutral, back_shapes = read_shapes(again)
    check(back_neutral.shape == neutral.shape, f"the export keeps the vertex count ({len(back_neutral)})")
    if back_neutral.shape == neutral.shape:
        moved = np.linalg.norm(back_neutral - neutral, axis=1).max() / diagonal
        check(moved < 1e-6, f"... and the vertex order: the neutral moved {moved:.2e} of the diagonal")
        worst = max(np.linalg.norm(back_shapes[n] - shapes[n], axis=1).max() for n in shapes) / diagonal
        check(sorted(back_shapes) == sorted(shapes) and worst < 1e-5,
              f"every shape comes back within 1e-5 of the diagonal ({worst:.2e})")

    # The export as a target with the original markers: the same result.
    markers = os.path.join(work, "markers.txt")
    spread_markers(markers, neutral)
    on_original, on_export = os.path.join(work, "on_original.glb"), os.path.join(work, "on_export.glb")
    for target, result in ((out, on_original), (again, on_export)):
        run([ks, "transfer", "--source", src, "--target", target, "--markers", markers, "--only", SHAPES,
             "--out", result, "--quiet"])
    difference = max_difference(on_original, on_export) / diagonal
    check(difference < 1e-5, f"transfer onto the export equals transfer onto the original ({difference:.2e})")

    # Retarget onto the re-export of a whole result, whose shape keys Blender
    # keeps in the result's order (the source's, not the artist's): with the
    # artist's shapes as the examples, the result comes back.
    whole, whole_again = os.path.join(work, "whole.glb"), os.path.join(work, "whole_export.glb")
    run([ks, "retarget", "--source", src, "--target", tgt, "--out", whole, "--quiet"])
    blender_roundtrip(a.blender, whole, whole_again, work)
    examples = ",".join(read_shapes(tgt)[1])
    again_result = os.path.join(work, "on_whole_export.glb")
    run([ks, "retarget", "--source", src, "--target", whole_again, "--examples", examples, "--out", again_result,
         "--quiet"])
    difference = max_difference(whole, again_result) / diagonal
    check(difference < 1e-5, f"retarget onto the export of a result gives that result ({difference:.2e})")

    # Without normals Blender splits every corner; the markers no longer fit.
    flat_again = os.path.join(work, "blender_export_flat.glb")
    flat_objects = blender_roundtrip(a.blender, flat, flat_again, work)
    split = len(read_shapes(flat_again)[0])
    check(split > len(neutral), f"a file without normals comes back split: {len(neutral)} -> {split} vertices "
          f"(Blender shaded it {'smooth' if flat_objects[0]['smooth'] else 'flat'})")
    p = run([ks, "transfer", "--source", src, "--target", flat_again, "--markers", markers, "--only", SHAPES,
             "--out", os.path.join(work, "refused.glb")], expect=None)
    check(p.returncode == 2 and "the markers do not fit" in p.stderr
          and not os.path.exists(os.path.join(work, "refused.glb")),
          f"keysmith refuses the split file with exit 2 and a reason (exit {p.returncode}: {p.stderr.strip()})")

    if not a.keep:
        shutil.rmtree(work, ignore_errors=True)
    print("passed" if not failures else f"{len(failures)} check(s) failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
