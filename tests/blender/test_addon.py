"""The Blender add-on (clients/blender) against the command line: installed
from its zip into Debian's Blender 3.4 (headless), with the bundled example's
source and target imported as objects, the panel's Retarget must give the
target the shape keys `keysmith retarget` writes for the same shapes, at the
same positions (1e-5 of the diagonal), matched by vertex index, both
in-process through the Python module (--python-module DIR on Blender's
PYTHONPATH) and through the command line (without it); a target
with a loose vertex (which the glTF export drops) is refused before keysmith
runs, and a result that does not fit the object's faces is refused, each
naming the object.

  python3 tests/blender/test_addon.py --keysmith build/tools/keysmith [--python-module build/python] [--blender blender]
Exit 0: passed; 1: failed; 77: Blender is missing (a failure under CI)."""
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
from glb_files import EXAMPLE, blender_check_arguments, read_shapes  # noqa: E402

SHAPES = "jawOpen,eyeBlink_L,eyeBlink_R,mouthSmile_L,mouthSmile_R,mouthFrown_L"


def main():
    a, missing = blender_check_arguments(keep=False)
    if missing is not None:
        return missing
    keysmith = os.path.abspath(a.keysmith)
    work = tempfile.mkdtemp(prefix="keysmith_addon_")
    try:
        zip_path = subprocess.run(["bash", os.path.join(ROOT, "clients", "blender", "make_zip.sh"),
                                   os.path.join(work, "keysmith_blender.zip")],
                                  check=True, stdout=subprocess.PIPE, text=True).stdout.strip()
        cli = os.path.join(work, "cli.glb")
        subprocess.run([keysmith, "retarget", "--source", os.path.join(EXAMPLE, "source.glb"), "--target",
                        os.path.join(EXAMPLE, "target.glb"), "--only", SHAPES, "--out", cli, "--quiet"], check=True)
        neutral, expected = read_shapes(cli)
        diagonal = np.linalg.norm(neutral.max(axis=0) - neutral.min(axis=0))

        failures = []
        engines = [("command line", None)] + ([("module", os.path.abspath(a.python_module))] if a.python_module else [])
        for engine, module_dir in engines:
            out = os.path.join(work, "addon.json")
            # A scripts folder of its own: installing the add-on touches no user's Blender.
            env = dict(os.environ, KEYSMITH=keysmith, BLENDER_USER_SCRIPTS=os.path.join(work, "scripts"))
            env.pop("PYTHONPATH", None)
            if module_dir:
                env["PYTHONPATH"] = module_dir
            p = subprocess.run([a.blender, "-b", "--factory-startup", "--python",
                                os.path.join(HERE, "blender_addon.py"), "--", zip_path, EXAMPLE, SHAPES, out],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            if p.returncode != 0 or not os.path.exists(out):
                print(p.stdout)
                print(f"FAIL  Blender did not finish the add-on's run ({engine})")
                return 1
            got = json.load(open(out))
            os.remove(out)
            print(f"-- through the {got['engine']}")
            if got["engine"] != engine:
                failures.append(f"ran through the {got['engine']}, not the {engine}")
            if got["result"] != ["FINISHED"]:
                failures.append(f"the operator returned {got['result']} ({engine})")
            for name, positions in expected.items():
                if name not in got["keys"]:
                    failures.append(f"no shape key '{name}' on the target ({engine})")
                    continue
                worst = np.linalg.norm(np.array(got["keys"][name]) - positions, axis=1).max() / diagonal
                print(("ok    " if worst < 1e-5 else "FAIL  ") + f"{name}: {worst:.2e} of the diagonal from the CLI's")
                if worst >= 1e-5:
                    failures.append(f"{name} ({engine})")
            refusals = [("loose vertex", got["loose"][1], ["'Loose'", "1 loose vertex"]),
                        ("other faces", got["faces"], ["'Holed'", "other faces"])]
            for what, message, words in refusals:
                good = all(w in message for w in words)
                print(("ok    " if good else "FAIL  ") + f"{what}: {message or 'not refused'}")
                if not good:
                    failures.append(f"{what} ({engine})")
        print("passed" if not failures else "failed: " + ", ".join(failures))
        return 1 if failures else 0
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
