"""Per-shape speed of the Python module against the command line, on the
bench's full head (BENCHMARKS.md, "Python module"): ICT identity 000's 57
expressions (26,719 vertices, 52,220 triangles) retargeted onto ICT's generic
head with the bench's 5 examples, each way end to end (read the source, run,
write the GLB), best of --repeat runs, in one process each for the command
line and in this one for the module.
  PYTHONPATH=build/python /usr/bin/python3 scripts/bench_python.py [--keysmith build/tools/keysmith]
        [--data data] [--repeat 5] [--backend cpu]"""
import argparse
import os
import subprocess
import tempfile
import time

import numpy as np

import keysmith

EXAMPLES = ["jawOpen", "eyeBlink_L", "mouthSmile_L", "mouthPucker", "browInnerUp_L"]


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ap = argparse.ArgumentParser()
    ap.add_argument("--keysmith", default=os.path.join(root, "build", "tools", "keysmith"))
    ap.add_argument("--data", default=os.environ.get("KEYSMITH_DATA", os.path.join(root, "data")))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--backend", default="cpu")
    a = ap.parse_args()
    source_path = os.path.join(a.data, "ict", "ict_identity000.glb")
    full = keysmith.load(os.path.join(a.data, "ict", "ict.glb"))
    keep = [full.find(n) for n in EXAMPLES]
    target = keysmith.Blendshapes(full.vertices, full.triangles, EXAMPLES, np.ascontiguousarray(full.deltas[keep]))
    with tempfile.TemporaryDirectory() as tmp:
        target_path = os.path.join(tmp, "target.glb")
        target.save(target_path)
        cli_out, py_out = os.path.join(tmp, "cli.glb"), os.path.join(tmp, "python.glb")
        cli, py = [], []
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            subprocess.run([a.keysmith, "retarget", "-q", "--backend", a.backend, "--source", source_path,
                            "--target", target_path, "--out", cli_out], check=True)
            cli.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            result = keysmith.retarget(keysmith.load(source_path), keysmith.load(target_path), backend=a.backend)
            result.save(py_out)
            py.append(time.perf_counter() - t0)
        with open(cli_out, "rb") as f, open(py_out, "rb") as g:
            same = f.read() == g.read()
    shapes = len(result.names)
    print("%d shapes, backend %s, best of %d" % (shapes, result.backend, a.repeat))
    print("| way | best s | shapes/s | ms/shape |")
    print("|---|---|---|---|")
    for name, times in (("command line", cli), ("Python module", py)):
        best = min(times)
        print("| %s | %.3f | %.1f | %.2f |" % (name, best, shapes / best, 1000 * best / shapes))
    print("Python / command line time: %.3f; same bytes: %s" % (min(py) / min(cli), "yes" if same else "no"))


if __name__ == "__main__":
    main()
