"""The Python module `keysmith` (clients/python): numpy in and out, the
command line's defaults, results and errors.

  PYTHONPATH=build/python /usr/bin/python3 tests/python/test_module.py --keysmith build/tools/keysmith [--data DIR]

The MakeHuman -> ICT face case reads the characters of data/ (--data)."""
import argparse
import json
import re
import os
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import numpy as np

import keysmith

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
EXAMPLE = os.path.join(ROOT, "examples", "ict_face")
ARGS = None


def cli(*args):
    return subprocess.run([ARGS.keysmith, *args], check=True, capture_output=True, text=True).stdout


def diagonal(v):
    return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))


class Module(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.source = keysmith.load(os.path.join(EXAMPLE, "source.glb"))
        cls.target = keysmith.load(os.path.join(EXAMPLE, "target.glb"))

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def path(self, name):
        return os.path.join(self.tmp.name, name)

    def test_version_is_the_command_lines(self):
        self.assertEqual(cli("--version").split()[-1], keysmith.__version__)

    def test_a_loaded_set_is_read_only_numpy_views(self):
        s = self.source
        self.assertEqual(s.vertices.shape, (s.vertices.shape[0], 3))
        self.assertEqual(s.deltas.shape, (len(s.names), s.vertices.shape[0], 3))
        self.assertEqual(s.triangles.dtype, np.int32)
        self.assertFalse(s.deltas.flags.writeable)
        # the same memory each time: a view, not a copy
        self.assertTrue(np.shares_memory(s.deltas, s.deltas))
        np.testing.assert_array_equal(s.shape(3), s.vertices + s.deltas[3])

    def test_deltas_given_as_float64_are_read_in_place(self):
        s = self.source
        deltas = np.ascontiguousarray(s.deltas, dtype=np.float64)
        b = keysmith.Blendshapes(s.vertices, s.triangles, s.names, deltas)
        self.assertTrue(np.shares_memory(b.deltas, deltas))
        converted = keysmith.Blendshapes(s.vertices, s.triangles, s.names, s.deltas.astype(np.float32))
        np.testing.assert_allclose(converted.deltas, s.deltas, atol=1e-6)

    def test_retarget_writes_the_command_lines_bytes(self):
        out = self.path("cli.glb")
        cli("retarget", "-q", "--source", os.path.join(EXAMPLE, "source.glb"), "--target",
            os.path.join(EXAMPLE, "target.glb"), "--out", out)
        res = keysmith.retarget(self.source, self.target)
        res.save(self.path("py.glb"))
        with open(out, "rb") as a, open(self.path("py.glb"), "rb") as b:
            self.assertEqual(a.read(), b.read())
        self.assertEqual(res.failed, {})

    def test_transfer_from_paths_equals_the_command_line(self):
        out = self.path("cli_transfer.glb")
        cli("transfer", "-q", "--source", os.path.join(EXAMPLE, "source.glb"), "--target",
            os.path.join(EXAMPLE, "target.glb"), "--out", out)
        res = keysmith.transfer(os.path.join(EXAMPLE, "source.glb"), os.path.join(EXAMPLE, "target.glb"))
        ref = keysmith.load(out)
        self.assertEqual(res.names, ref.names)
        self.assertLess(np.abs(res.deltas - ref.deltas).max(), 1e-6 * diagonal(ref.vertices))

    def test_a_model_applied_in_two_batches_equals_one_retarget(self):
        whole = keysmith.retarget(self.source, self.target)
        model = keysmith.RetargetModel(self.source, self.target)
        s = self.source
        half = len(s.names) // 2
        parts = [keysmith.Blendshapes(s.vertices, s.triangles, s.names[a:b], np.ascontiguousarray(s.deltas[a:b]))
                 for a, b in ((0, half), (half, len(s.names)))]
        applied = [model.apply(p) for p in parts]
        self.assertEqual(applied[0].names + applied[1].names, whole.names)
        np.testing.assert_array_equal(np.concatenate([a.deltas for a in applied]), whole.deltas)
        # the examples come back exactly as the artist sculpted them
        for name in self.target.names:
            k, t = whole.shapes.find(name), self.target.find(name)
            np.testing.assert_array_equal(whole.shapes.shape(k), self.target.shape(t))

    def test_another_neutral_is_refused_by_a_model(self):
        model = keysmith.RetargetModel(self.source, self.target)
        moved = keysmith.Blendshapes(self.source.vertices + 1.0, self.source.triangles)
        with self.assertRaises(keysmith.InputError):
            model.apply(moved)

    def test_errors_name_the_file_and_carry_the_exit_code(self):
        missing = self.path("missing.glb")
        with self.assertRaises(keysmith.InputError) as e:
            keysmith.load(missing)
        self.assertIn(missing, str(e.exception))
        self.assertEqual(e.exception.exit_code, 2)
        with self.assertRaises(keysmith.UsageError) as e:
            keysmith.retarget(self.source, self.target, pose_space=2)
        self.assertIn("pose_space", str(e.exception))
        self.assertEqual(e.exception.exit_code, 1)
        with self.assertRaises(keysmith.UsageError):
            keysmith.retarget(self.source, self.target, mirror="sideways")
        with self.assertRaises(keysmith.InputError):
            keysmith.Blendshapes(self.source.vertices, self.source.triangles, ["a"], np.zeros((2, 3, 3)))
        with self.assertRaises(keysmith.InputError):
            keysmith.Blendshapes(self.source.vertices, self.source.triangles + 10**6)
        self.assertTrue(issubclass(keysmith.InputError, keysmith.Error))
        self.assertTrue(issubclass(keysmith.Error, RuntimeError))

    def test_defaults_are_the_command_lines(self):
        help_text = cli("retarget", "--help")
        for option, value in (("pose-space", "0.5"), ("soft-border", "0.3"), ("region-count", "18"),
                              ("keep-rest", "0.01"), ("batch", "32")):
            block = re.search(r"^  --%s .*?(?=^  -|\Z)" % option, help_text, re.M | re.S).group(0)
            self.assertIn("default " + value, block, option)
        doc = keysmith.retarget.__doc__
        # the signature's defaults are the C++ options' (RetargetOptions)
        for kw in ("pose_space: float = 0.5", "soft_border: float = 0.3", "region_count: int = 18",
                   "keep_rest: float = 0.01", "batch: int = 32", "mirror: str = 'own'"):
            self.assertIn(kw, doc)

    def test_progress_is_reported_and_its_exception_stops_the_call(self):
        seen = []
        keysmith.retarget(self.source, self.target, batch=4, progress=lambda done, total: seen.append((done, total)))
        self.assertEqual(seen[-1], (len(self.source.names), len(self.source.names)))
        self.assertEqual([d for d, _ in seen], sorted(d for d, _ in seen))

        class Stop(Exception):
            pass

        def stop(done, total):
            raise Stop()

        with self.assertRaises(Stop):
            keysmith.retarget(self.source, self.target, batch=4, progress=stop)

    def test_the_gil_is_released_while_keysmith_computes(self):
        ticks, running = [0], [True]

        def count():
            while running[0]:
                ticks[0] += 1
                time.sleep(0.001)

        counter = threading.Thread(target=count)
        counter.start()
        time.sleep(0.01)
        before = ticks[0]
        t0 = time.time()
        keysmith.retarget(self.source, self.target, threads=1)
        elapsed = time.time() - t0
        during = ticks[0] - before
        running[0] = False
        counter.join()
        # a held GIL would leave the counter at a handful of ticks
        self.assertGreater(during, elapsed * 100)

    def test_the_report_has_a_format_version(self):
        report = keysmith.retarget(self.source, self.target).report
        self.assertIn("format_version", report)
        import jsonschema
        with open(os.path.join(ROOT, "docs", "schemas", "job-report.schema.json")) as f:
            jsonschema.Draft202012Validator(json.load(f)).validate(report)
        self.assertEqual(len(report["shapes"]), len(self.source.names))

    def test_evaluate_matches_the_command_line(self):
        res = keysmith.retarget(self.source, self.target)
        out = self.path("eval_result.glb")
        res.save(out)
        report = self.path("eval.json")
        cli("evaluate", "--result", out, "--reference", os.path.join(EXAMPLE, "reference.glb"), "--report", report)
        with open(report) as f:
            expected = json.load(f)
        # the saved file scores as the command line scores it; the result in
        # memory (double, not yet float32 as in the file) within float32's rounding
        for given, places in ((out, 12), (res, 6)):
            got = keysmith.evaluate(given, os.path.join(EXAMPLE, "reference.glb"))
            self.assertEqual(got["format_version"], expected["format_version"])
            self.assertEqual([s["name"] for s in got["result"]["shapes"]],
                             [s["name"] for s in expected["result"]["shapes"]])
            for a, b in zip(got["result"]["shapes"], expected["result"]["shapes"]):
                self.assertAlmostEqual(a["mean_percent"], b["mean_percent"], places=places)


class RealCharacters(unittest.TestCase):
    def test_makehuman_to_ict_face_equals_the_command_line(self):
        d = ARGS.data
        src, tgt = os.path.join(d, "makehuman", "makehuman_head.glb"), os.path.join(d, "ict", "ict_face.glb")
        markers = os.path.join(d, "markers_makehuman_head_to_ict_face.txt")
        pairs = os.path.join(d, "pairs_makehuman_head_to_ict.tsv")
        self.assertTrue(os.path.exists(src), "the test data is missing: " + d)
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "cli.glb")
            cli("retarget", "-q", "--source", src, "--target", tgt, "--markers", markers, "--pairs", pairs, "--out", out)
            ref = keysmith.load(out)
        res = keysmith.retarget(src, tgt, markers=markers, pairs=pairs)
        self.assertEqual(res.names, ref.names)
        gap = np.abs(res.deltas - ref.deltas).max() / diagonal(ref.vertices)
        self.assertLess(gap, 1e-6)


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--keysmith", required=True)
    parser.add_argument("--data", default=os.path.join(ROOT, "data"))
    ARGS, rest = parser.parse_known_args()
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
